"""The synthetic contact pulse: exact J, F_max, Δt; several stages; negative excursions."""

from __future__ import annotations

import numpy as np
import pytest

from profiles.trials.paper_rows import ROWS
from profiles.trials.pulse import contact_force, design_stages, rectified_integral


@pytest.mark.parametrize("key", sorted(ROWS))
def test_pulse_meets_the_row(key: str) -> None:
    row = ROWS[key]
    j = row.mass_kg * row.speed_mps * (1 + row.restitution)
    t = np.arange(-0.01, row.duration_s + 0.02, 1 / 6250) + 3.7e-5
    s = contact_force(t, row.f_max_n, j, row.duration_s)
    assert s.max() == pytest.approx(row.f_max_n, rel=1e-6)
    assert rectified_integral(t, s, row.duration_s) == pytest.approx(j, rel=1e-6)
    inside = (t > 0) & (t < row.duration_s)
    assert s[inside].min() < -1.0  # plate ringing: negative excursions during contact
    on = (s > 6.0).astype(int)
    assert np.count_nonzero(np.diff(on) == 1) >= 3  # three stages above the 6 N onset
    assert np.all(np.abs(s[t > row.duration_s + 0.008]) < 0.5)  # quiet after contact


def test_high_fill_uses_flattened_lobes_and_infeasible_is_refused() -> None:
    d = design_stages(0.72)
    assert d.gamma < 1.0 and d.secondary_peak == 1.0
    t = np.arange(-0.005, 0.03, 1 / 6250)
    s = contact_force(t, 97.0, 1.2, 0.0172)
    assert s.max() == pytest.approx(97.0, rel=1e-6)
    assert rectified_integral(t, s, 0.0172) == pytest.approx(1.2, rel=1e-6)
    with pytest.raises(ValueError, match="must be in"):
        design_stages(1.2)
