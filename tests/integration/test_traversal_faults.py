"""bench/paper_run.traversal_faults: what bench_physics and the whole-network test call wedging or falling."""

from __future__ import annotations

import numpy as np
from paper_run import COL_OFFSET, COL_S, COL_SPEEDS, COL_T, V_MEAN, PaperRunResult, paper_network, traversal_faults

HALF = 0.06            # m, half the body's length (a round figure: only D_R = length - HALF depends on it)
RATE = 30.0            # Hz, the shipped control rate


def run(speed_of_t=lambda t: np.full_like(t, V_MEAN), tracks=None, finished=True, offset=0.0) -> PaperRunResult:
    """A run at the body speed `speed_of_t` (m/s), tracks at the body's speed unless given, to the far end."""
    net = paper_network()
    dt = 1.0 / RATE
    t = np.arange(1, int(1.5 * net.length / V_MEAN * RATE)) * dt
    s = np.cumsum(speed_of_t(t)) * dt
    end = np.searchsorted(s, net.length - HALF) + 1 if finished else len(t)
    rows = np.zeros((end, 8))
    rows[:, COL_T], rows[:, COL_S], rows[:, COL_OFFSET] = t[:end], s[:end], offset
    rows[:, COL_SPEEDS] = (np.repeat(speed_of_t(t)[:end, None], 3, axis=1) if tracks is None else tracks(t[:end]))
    return PaperRunResult(0.0, t[end - 1], 1.0, end * 8, end, rows, finished, False)


def test_a_run_at_the_paper_speed_has_no_faults():
    assert traversal_faults(run(), paper_network(), HALF) == []


def test_a_one_step_contact_glitch_backwards_is_no_fault():
    def tracks(t):
        v = np.full((len(t), 3), V_MEAN)
        v[len(t) // 2, 0] = -0.212             # the mu = 0 U-bend's one-step glitch, mm/s
        return v

    assert traversal_faults(run(tracks=tracks), paper_network(), HALF) == []


def test_a_body_running_down_the_pipe_has_fallen():
    # 2 s at 3 v in the middle of the run, as the rigid-row variant slides down the U-bend
    faults = traversal_faults(run(lambda t: np.where((t > 30) & (t < 32), 3 * V_MEAN, V_MEAN)), paper_network(), HALF)
    assert len(faults) == 1
    assert faults[0].startswith("fell: the body ran at 3.00 v over 0.5 s from t = 3")


def test_a_track_spinning_backwards_is_the_open_differentials_failure():
    def tracks(t):
        v = np.full((len(t), 3), V_MEAN)
        v[(t > 20) & (t < 21), 1] = -10 * V_MEAN
        return v

    (fault,) = traversal_faults(run(tracks=tracks), paper_network(), HALF)
    assert fault.startswith("track B ran backwards: -")


def test_a_robot_that_stops_short_is_stuck():
    faults = traversal_faults(run(lambda t: np.where(t < 10, V_MEAN, 0.0), finished=False), paper_network(), HALF)
    assert len(faults) == 1 and faults[0].startswith("stuck at s = 0.50")


def test_a_slow_traversal_is_wedging():
    (fault,) = traversal_faults(run(lambda t: np.full_like(t, 0.8 * V_MEAN)), paper_network(), HALF)
    assert "more than 1.15 x D_R / v" in fault


def test_sliding_back_and_leaving_the_centreline_are_told():
    # the body pushed back 50 mm while its tracks turn forward
    faults = traversal_faults(run(lambda t: np.where((t > 5) & (t < 6), -V_MEAN, V_MEAN), offset=0.04,
                                  tracks=lambda t: np.full((len(t), 3), V_MEAN)), paper_network(), HALF)
    assert [f.split()[0] for f in faults] == ["slid", "the"]
    assert faults[0].startswith("slid back 49 mm") and "40 mm" in faults[1]    # t in (5, 6): 29 steps of 1.68 mm
