"""obstacles.feature_crossings on series written here: a bead that the front ends take first, then the rear ends."""

from __future__ import annotations

import numpy as np
import pytest

from mpc3_common.wall_features import WeldBead
from mpc3_monitor import metrics as mt
from mpc3_monitor.analysis.obstacles import feature_crossings

V = 0.05         # m/s
REACH = 0.1      # m


def run(until_s: float, torque: bool = True):
    t = np.arange(0.0, until_s / V, 1.0 / 30.0)
    s = V * t
    bump = lambda x: np.where(np.abs(x) < 0.01, 0.003 * (1 + np.cos(np.pi * x / 0.01)) / 2, 0.0)  # noqa: E731
    front = 0.005 + bump(s - (0.5 - 0.08))[:, None] * np.ones(3)   # the front roller reaches the crest first
    rear = 0.005 + bump(s - (0.5 + 0.08))[:, None] * np.ones(3)
    tilt = np.zeros((t.size, 3))
    speed = np.full((t.size, 3), V)
    speed[(s > 0.45) & (s < 0.46), 1] = V - 0.01                  # track B slows by 10 mm/s on it
    force = np.full((t.size, 3), 30.0)
    rates = {mt.SLIP_DISTANCE: np.where(((s > 0.45) & (s < 0.55))[:, None], 0.002, 0.0) * np.ones(3),
             mt.FRICTION_WORK: np.zeros((t.size, 3))}
    motor = np.full(t.size, 0.1) if torque else None
    return t, s, front, rear, tilt, force, speed, rates, motor


def test_a_bead_crossed_gives_its_height_at_both_ends_the_dip_and_the_slip_in_its_window():
    t, s, front, rear, tilt, force, speed, rates, motor = run(0.9)
    [c] = feature_crossings([WeldBead(0.5, 0.003, 0.012, "joint")], t, s, front, rear, tilt, force, speed, rates,
                            motor, REACH)
    assert c.label == "weld_bead 'joint' at s = 0.500 m" and c.verdict == "passed"
    assert (c.s_from, c.s_to) == pytest.approx((0.394, 0.606))
    np.testing.assert_allclose(c.front_rise, 0.003, atol=2e-5)
    np.testing.assert_allclose(c.rear_rise, 0.003, atol=2e-5)
    np.testing.assert_allclose(c.speed_dip, [0.0, 0.01, 0.0], atol=1e-12)
    np.testing.assert_allclose(c.slip_distance, 0.002 * 0.1 / V, rtol=0.03)      # 2 mm/s for 2 s
    assert c.motor_torque_peak == pytest.approx(0.1)


def test_a_robot_that_stops_at_a_bead_reached_it_and_did_not_pass():
    t, s, front, rear, tilt, force, speed, rates, _ = run(0.45, torque=False)
    [c] = feature_crossings([WeldBead(0.5, 0.003, 0.012)], t, s, front, rear, tilt, force, speed, rates, None, REACH)
    assert c.verdict == "stopped" and np.isnan(c.motor_torque_peak)
    [far] = feature_crossings([WeldBead(0.8, 0.003, 0.012)], t, s, front, rear, tilt, force, speed, rates, None,
                              REACH)
    assert far.verdict == "not reached" and np.all(np.isnan(far.front_rise))
