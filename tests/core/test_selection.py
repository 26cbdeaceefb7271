"""Which body regions a drone's altitude reaches (supervisor/core/selection.py), at the edges
of the anthropometric bands, on both core paths. Found by mutation testing: no test put a
drone exactly on a band's edge, where the band must count (edges are inclusive)."""

from __future__ import annotations

import pytest

from profiles.models import AltitudeBands, Policy
from supervisor.core.engine import decide_vectorized
from supervisor.core.reasons import Flag
from tests.core.fleet_builders import NOW_NS, Scene, model

# the test regions' bands: face 1.45-1.70 m, chest 1.10-1.45 m, thigh 0.45-0.90 m; the test
# airframe's radius and this policy's margin are 0, so a band reaches exactly its own edges


@pytest.mark.parametrize("path", ["fast", "vectorized"])
@pytest.mark.parametrize(
    "z_m, region",
    [
        (1.45, "face"),  # face's lower edge (and chest's upper): both reached, face stricter
        (1.70, "face"),  # face's upper edge: reached, not "the nearest band"
        (0.90, "thigh"),  # thigh's upper edge
        (0.45, "thigh"),  # thigh's lower edge
    ],
)
def test_a_drone_on_a_bands_edge_is_within_that_band(z_m: float, region: str, path: str) -> None:
    s = Scene(model(Policy(id="alt", region_selection=AltitudeBands(margin_m=0.0))), 1)
    s.pose(0, (0.0, 0.0, z_m))
    s.command(0, (8.0, 0.0, 0.0))
    s.persons([(1.0, 0.0, 0.0)])
    if path == "fast":
        b = s.decide()
    else:
        b = decide_vectorized(s.model, s.fleet, s.det.snapshot(NOW_NS), NOW_NS, s.timeouts)
    assert b.row(0).body_region == region
    assert not b.flags[0] & Flag.REGION_NEAREST_BAND
