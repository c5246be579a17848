"""Slow: the whole paper network under equal track torques (an ideal 3-OOD), every 15 degrees of mu."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mpc3_sim.kinematics import theoretical_track_speeds
from mpc3_sim.world import SimWorld
from test_world import ROBOT, V_TRACK, MeanAngleServo, network

pytestmark = pytest.mark.slow


def _run(mu_deg: float, max_time: float = 80.0):
    net = network()
    rows = []
    with SimWorld(ROBOT, net, mu_deg) as w:
        servo = MeanAngleServo()
        while w.time < max_time:
            js = w.joint_state()
            w.step([servo.torque(w.time, js.position[:3], js.velocity[:3])] * 3)
            pr = w.progress()
            rows.append((w.time, pr.s, pr.offset, *(js.velocity[:3] * 0.04)))
            if pr.finished:
                break
    return net, np.array(rows), pr


@pytest.mark.parametrize("mu_deg", [15.0 * k for k in range(24)])
def test_passes_the_whole_network(mu_deg):
    net, rows, last = _run(mu_deg)
    assert last.finished, f"stuck at s = {last.s:.3f} m after {rows[-1, 0]:.1f} s"
    assert rows[:, 2].max() < 0.03                       # never fell off the centreline
    s = rows[:, 1]
    assert np.all(np.maximum.accumulate(s) - s < 0.02)   # never slid back more than 20 mm
    # about the paper's 56 s (D_R / v) without wedging
    assert rows[-1, 0] < 1.15 * (net.length - ROBOT.body.length / 2) / V_TRACK


@pytest.mark.parametrize("mu_deg", [
    0.0,
    pytest.param(30.0, marks=pytest.mark.xfail(reason="measured up to 6 % off in the bends, see sim_physics.md")),
    pytest.param(60.0, marks=pytest.mark.xfail(reason="measured up to 6 % off in the bends, see sim_physics.md")),
])
def test_track_speeds_match_kim_in_the_bends(mu_deg):
    net, rows, _ = _run(mu_deg)
    half = ROBOT.body.length / 2
    for sec in net.sections:
        lo, hi = sec.s_start + half + (0.05 if sec.index == 0 else 0.0), sec.s_end - half
        sel = (rows[:, 1] > lo) & (rows[:, 1] < hi)
        if sel.sum() < 10:   # the last 150 mm straight never holds the whole robot
            continue
        measured = rows[sel, 3:].mean(axis=0)
        theory = theoretical_track_speeds(net, 0.5 * (lo + hi), math.radians(mu_deg), V_TRACK)
        tol = 0.01 if sec.kind == "straight" else 0.015
        assert measured == pytest.approx(theory, rel=tol), f"section {sec.index}"
