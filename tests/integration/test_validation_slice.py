"""Slow: the validation matrix's worst cases (docs/validation.md, `make validate`), their nominal members run again
and judged by the matrix's own rules (bench/validation_matrix.py). A case the model is known to miss is a strict
xfail that names the measured miss: it fails the suite the day the model starts to meet it, so that the mark
goes and the case is judged plainly from then on."""

from __future__ import annotations

import pytest
from validation_matrix import BY_HAND, RUNNER, members_of, run_member

pytestmark = pytest.mark.slow

# (network, mu in deg, start, known miss or None): the worst cases of the matrix, and its closest pass
SLICE = (
    ("paper", 60.0, RUNNER, None),        # the passing case closest to the bend target (a member -1.49 % off the band)
    ("paper", 210.0, BY_HAND, None),      # the by-hand start's closest (a member -1.50 % off the band in the U-bend)
    ("short_radius_elbow", 100.0, RUNNER, "R / r = 2.5 elbow: mu drifts -2.1 deg; track B +1.44 % from the band"),
    ("inclined_u_bend", 100.0, RUNNER, "U-bend: the robot rolls -4.6 deg (gravity across the bend "
     "plane, docs/model.md); track A -1.63 % from the band"),
    ("chain_3d", 100.0, RUNNER, "four bends: the robot rolls up to -8.5 deg; the last bend +4.55 % from the band"),
)

def _case(network: str, mu: float, start: str, miss: str | None):
    marks = [pytest.mark.xfail(strict=True, reason=miss)] if miss else []
    return pytest.param(network, mu, start, marks=marks, id=f"{network}-mu{mu:g}-{start.replace(' ', '_')}")


@pytest.mark.parametrize(("network", "mu_deg", "start"), [_case(*c) for c in SLICE])
def test_the_nominal_member_meets_the_targets(network, mu_deg, start):
    nominal = members_of(network, mu_deg, 5, start)[2]
    result = run_member(nominal)
    assert not result.faults, result.faults
    misses = [f"section {s.index} {s.kind}: band error % {s.error_band.round(2).tolist()}, mu drift "
              f"{s.mu_drift(mu_deg):+.1f} deg" for s in result.sections if not s.passes(mu_deg)]
    assert not misses, misses
