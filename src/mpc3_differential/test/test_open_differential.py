"""The open-differential law, for one gear set used forwards (2-OD) and backwards (2-ID), and inside a GearTrain."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc3_differential.gear_train import Gear, GearTrain
from mpc3_differential.open_differential import (
    GearPair,
    OpenDifferential,
    open_differential_ring_speed,
    open_differential_side_torques,
)

speed = st.floats(-50.0, 50.0, allow_nan=False)
torque = st.floats(-10.0, 10.0, allow_nan=False)
inertia = st.floats(0.0, 1e-2, allow_nan=False)


@given(speed, speed)
def test_ring_speed_is_the_mean_of_the_side_speeds(a, b):
    assert open_differential_ring_speed(a, b) == pytest.approx((a + b) / 2, abs=1e-12)
    part = OpenDifferential("d", "r", "a", "b")
    row = part.constraint()
    ring = part.ring_speed(a, b)
    assert row["r"] * ring + row["a"] * a + row["b"] * b == pytest.approx(0.0, abs=1e-9)


@given(torque)
def test_side_torques_are_equal_and_sum_to_the_ring_torque(t):
    ta, tb = open_differential_side_torques(t)
    assert ta == tb
    assert ta + tb == pytest.approx(t, abs=1e-12)


def test_roles_change_only_which_gears_a_part_drives():
    od = OpenDifferential("d", "r", "a", "b", "2-OD")
    id_ = OpenDifferential("d", "r", "a", "b", "2-ID")
    assert od.constraint() == id_.constraint()
    assert od.driven_gears() == ("a", "b")
    assert id_.driven_gears() == ("r",)


def _forward_train(side_inertia=0.0, ring_inertia=0.0):
    """Input -> ring (pair, ratio 1/2) -> 2-OD -> two outputs through pairs (ratio 3)."""
    gears = [Gear("u"), Gear("r", ring_inertia), Gear("a", side_inertia), Gear("b", side_inertia),
             Gear("oa"), Gear("ob")]
    parts = [GearPair("in", "u", "r", 0.5), OpenDifferential("od", "r", "a", "b", "2-OD"),
             GearPair("pa", "a", "oa", 3.0), GearPair("pb", "b", "ob", 3.0)]
    return GearTrain(gears, parts, "u", ("oa", "ob"))


def _back_to_back_train(side_inertia=0.0):
    """Input -> 2-OD (sides x, y) -> pairs -> 2-ID (sides s1, s2) -> output: the 3-OOD's path in miniature.

    It has one internal mode (x = +c, y = -c) that moves neither the input nor the output."""
    gears = [Gear("u"), Gear("rf"), Gear("x", side_inertia), Gear("y", side_inertia), Gear("s1", side_inertia),
             Gear("s2", side_inertia), Gear("r"), Gear("o")]
    parts = [GearPair("in", "u", "rf", 1.0), OpenDifferential("od", "rf", "x", "y", "2-OD"),
             GearPair("mx", "x", "s1", 1.0), GearPair("my", "y", "s2", 1.0),
             OpenDifferential("id", "r", "s1", "s2", "2-ID"), GearPair("out", "r", "o", 2.0)]
    return GearTrain(gears, parts, "u", ("o",))


@given(speed, speed, torque, st.floats(-100, 100), st.floats(-100, 100), inertia, inertia)
def test_forward_differential_in_a_train_obeys_the_law(wa, wb, tau_u, acc_a, acc_b, i_side, i_ring):
    train = _forward_train(i_side, i_ring)
    state = train.solve(np.array([wa, wb]), np.array([acc_a, acc_b]), tau_u)
    ring, a, b = (train.index[g] for g in ("r", "a", "b"))
    assert state.speeds[ring] == pytest.approx((state.speeds[a] + state.speeds[b]) / 2, abs=1e-9)
    # The sides are driven with equal torques summing to what the ring passes on (its drive minus I dw/dt).
    passed_on = state.torques[ring] - train.inertia[ring] * state.accelerations[ring]
    assert state.torques[a] == pytest.approx(state.torques[b], abs=1e-9)
    assert state.torques[a] + state.torques[b] == pytest.approx(passed_on, abs=1e-9)
    assert state.torques[ring] == pytest.approx(2.0 * tau_u, abs=1e-9)  # input pair ratio 1/2


@given(speed, torque, st.floats(-100, 100), inertia, st.floats(-5, 5))
def test_backward_differential_in_a_train_obeys_the_law(w, tau_u, acc, i_side, z):
    train = _back_to_back_train(i_side)
    assert train.n_internal == 1
    state = train.solve(np.array([w]), np.array([acc]), tau_u, np.array([z]))
    ring, s1, s2 = (train.index[g] for g in ("r", "s1", "s2"))
    assert state.speeds[ring] == pytest.approx((state.speeds[s1] + state.speeds[s2]) / 2, abs=1e-9)
    # What each side gear delivers into the 2-ID (its drive minus I dw/dt) is equal; the ring gets the sum.
    delivered = [state.torques[i] - train.inertia[i] * state.accelerations[i] for i in (s1, s2)]
    assert delivered[0] == pytest.approx(delivered[1], abs=1e-9)
    assert sum(delivered) == pytest.approx(state.torques[ring], abs=1e-9)
    # The internal mode turns the side gears against each other and nothing else.
    assert state.speeds[train.index["x"]] - state.speeds[train.index["y"]] == pytest.approx(
        2 * z * train.internal_modes()[train.index["x"], 0], abs=1e-9)
    assert state.speeds[train.index["u"]] == pytest.approx(w / 2, abs=1e-9)  # o = 2 r, r = mean(x, y) = rf = u


def test_redundant_or_underdetermined_trains_are_refused():
    gears = [Gear("u"), Gear("r"), Gear("a"), Gear("b")]
    with pytest.raises(ValueError, match="independent"):
        GearTrain(gears, [GearPair("p", "u", "r", 1.0), GearPair("q", "u", "r", 1.0),
                          OpenDifferential("d", "r", "a", "b")], "u", ("a",))
    with pytest.raises(ValueError):
        GearTrain(gears, [GearPair("p", "u", "r", 1.0), OpenDifferential("d", "r", "a", "b")], "u", ("a",))
