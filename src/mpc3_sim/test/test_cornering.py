"""mpc3_sim.cornering: a roller's slip at its contact, its slip angle, the cornering limit and its lag."""

from __future__ import annotations

import itertools
import math

import pytest

from mpc3_common.config.robot import CorneringConfig
from mpc3_sim.cornering import cornering_ratio, follow, roller_slip, slip_angle

LAW = CorneringConfig(stiffness=12.0, max_ratio=0.6, min_ratio=0.02, time_constant=0.02, min_speed=0.01)
R = 0.04
CENTRE = (0.0, 0.0, R)          # roller on a wall z = 0, normal +z toward the roller, axle along y
CONTACT = (0.0, 0.0, 0.0)
NORMAL = (0.0, 0.0, 1.0)
AXLE = (0.0, 1.0, 0.0)


def test_a_roller_rolling_straight_does_not_slip_across():
    v = 0.05
    across, forward = roller_slip((v, 0.0, 0.0), (0.0, v / R, 0.0), CENTRE, CONTACT, NORMAL, AXLE)
    assert across == pytest.approx(0.0, abs=1e-15)
    assert forward == pytest.approx(v)


def test_a_sideways_drift_is_the_slip_across_whatever_the_spin():
    across, forward = roller_slip((0.05, 0.003, 0.0), (0.0, 1.25, 0.0), CENTRE, CONTACT, NORMAL, AXLE)
    assert across == pytest.approx(0.003)
    assert forward == pytest.approx(0.05)


def test_a_yawing_roller_slips_at_its_contact_not_at_its_centre():
    # turning about the wall normal through a point 10 mm behind the contact: the contact moves sideways
    omega = 0.2
    contact = (0.010, 0.0, 0.0)
    centre = (0.010, 0.0, R)
    lin = (0.0, omega * 0.010, 0.0)      # the centre's velocity about that axis
    across, _ = roller_slip(lin, (0.0, 0.0, omega), centre, contact, NORMAL, AXLE)
    assert across == pytest.approx(omega * 0.010)


def test_an_axle_tilted_out_of_the_wall_is_laid_into_it():
    tilt = math.radians(20.0)
    axle = (0.0, math.cos(tilt), math.sin(tilt))
    across, forward = roller_slip((0.05, 0.002, 0.0), (0.0, 0.0, 0.0), CENTRE, CONTACT, NORMAL, axle)
    assert across == pytest.approx(0.002)
    assert forward == pytest.approx(0.05)


def test_an_axle_along_the_wall_normal_has_no_slip_across():
    # a roller standing on its face: no direction across the track lies in the wall, so no slip and no limit
    across, forward = roller_slip((0.05, 0.002, 0.0), (0.0, 0.0, 1.0), CENTRE, CONTACT, NORMAL, NORMAL)
    assert (across, forward) == (0.0, 0.0)
    assert cornering_ratio(slip_angle(across, forward, LAW.min_speed), LAW) == LAW.min_ratio


def test_slip_angle_is_taken_against_a_floor_speed():
    assert slip_angle(-0.002, 0.05, 0.01) == pytest.approx(0.04)
    assert slip_angle(0.002, 0.0, 0.01) == pytest.approx(0.2)   # a stalled roller dragged sideways


@pytest.mark.parametrize(("alpha", "ratio"), [(0.0, 0.02), (0.001, 0.02), (0.01, 0.12), (0.04, 0.48), (0.2, 0.6)])
def test_the_cornering_limit_is_linear_in_the_slip_angle_between_its_bounds(alpha, ratio):
    assert cornering_ratio(alpha, LAW) == pytest.approx(ratio)


def test_the_limit_follows_with_a_first_order_lag_and_never_overshoots():
    r = 0.02
    steps = []
    for _ in range(48):                                  # 0.2 s at 240 Hz: ten time constants
        r = follow(r, 0.6, 1.0 / 240.0, LAW)
        steps.append(r)
    assert all(b > a for a, b in itertools.pairwise(steps))
    assert steps[-1] < 0.6
    assert steps[-1] == pytest.approx(0.6, rel=1e-4)
    # n steps of dt cover 1 - (1 - dt / tau)^n of the way (-> 1 - exp(-n dt / tau) for small steps)
    a = (1.0 / 240.0) / LAW.time_constant
    assert (steps[4] - 0.02) / 0.58 == pytest.approx(1.0 - (1.0 - a) ** 5)
    assert follow(0.3, 0.02, 1.0, LAW) == pytest.approx(0.02)     # a step longer than tau lands on the target
