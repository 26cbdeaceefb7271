"""The audit's and the demo's predicted contact force follow the policy's contact type: a
clamped body part takes the drone's whole mass (issue 14), so the prediction is never the
free-contact one under a clamped policy."""

from __future__ import annotations

import math

import pytest

from profiles import loading
from supervisor.core.capmodel import CapModel
from supervisor.core.force_limit import predicted_force_n


@pytest.mark.parametrize("contact", ["free", "clamped"])
def test_iso_prediction_uses_the_policys_contact(contact: str) -> None:
    regions = loading.load_body_regions_with_hash().model
    frame = loading.load_airframe_with_hash("cognifly-carbon").model
    base = loading.load_policy_with_hash("default", regions).model
    policy = base.model_copy(update={"impact_model": "iso", "contact": contact})
    model = CapModel([frame], regions, policy)
    hand = regions.regions[regions.index("hand")]
    m_r = frame.mass_kg
    m_eff = m_r if contact == "clamped" else 1.0 / (1.0 / hand.effective_mass_kg + 1.0 / m_r)
    expected = 1.0 * math.sqrt(m_eff * hand.spring_constant_n_per_mm * 1000.0)
    got = predicted_force_n(model, 0, 0, "hand", policy, 1.0)
    assert got == pytest.approx(expected, rel=1e-12)
