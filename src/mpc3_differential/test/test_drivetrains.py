"""The four drivetrains behind the Drivetrain interface, each closed around a small plant of three tracks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from mpc3_differential.drivetrains import (
    DRIVETRAINS,
    Drivetrain,
    DrivetrainParams,
    PredefinedDrivetrain,
    make_drivetrain,
)
from mpc3_differential.motor import PAPER_INPUT_SPEED

DT = 1.0 / 30.0                    # the shipped torque exchange (config/params/sim.yaml control_rate_hz)
SUB = 20                           # the plant is integrated finer than the drivetrain samples it
J_TRACK = 1.5e-3                   # kg m^2: 3 rollers x 5e-4
W_EQUAL = 12 * 2 * math.pi / 60    # 12 rpm


def fake_schedule(s: float, v: float) -> np.ndarray:
    """Straight before s = 1 m, then a 'bend' with the paper's mu = 0 speed ratios (33.69 / 58.51 of 50.24)."""
    if s < 1.0:
        return np.full(3, v)
    return v * np.array([33.69, 58.51, 58.51]) / 50.24


# Tracks in air reflect a third of the robot-on-wall inertia to the input shaft (4.5e-5 against 8e-5 kg m^2):
# the shipped 30 Hz gains are not stable on that (K_p T / J = 1.8), so the free-track tests, which are about the
# gear train's split of speed and torque and not about the servo, sample at 240 Hz with the gains for that rate.
FREE_DT = 1.0 / 240.0
FREE_GAINS = {"kp": 7.2e-3, "ki": 0.072, "kii": 0.0}


def make(name: str, **kw) -> Drivetrain:
    return make_drivetrain(name, DrivetrainParams(**kw), fake_schedule if name == "predefined" else None)


def run_free(dt_: Drivetrain, loads, seconds=2.0, held=None, command=PAPER_INPUT_SPEED):
    """Three independent tracks (inertia J_TRACK) with constant load torques; `held` tracks stay still."""
    dt_.retune(dataclasses.replace(dt_.params, **FREE_GAINS))
    w = np.zeros(3)
    for n in range(int(seconds / FREE_DT)):
        tau = dt_.step(w.copy(), command, FREE_DT if n else 0.0)
        w = w + (tau - loads) / J_TRACK * FREE_DT
        if held is not None:
            w[held] = 0.0
    return w, dt_.torques.copy()


def run_on_wall(dt_: Drivetrain, load, seconds=4.0):
    """Tracks that cannot slip on a straight wall: one common speed, the robot's mass on them. The worm (k = 20)
    is self-locking: the load cannot turn the tracks backwards."""
    inertia = 3 * J_TRACK + 2.2 * 0.04 ** 2
    w = 0.0
    for n in range(int(seconds / DT)):
        tau = dt_.step(np.full(3, w), PAPER_INPUT_SPEED, DT if n else 0.0)
        for _ in range(SUB):
            w = max(w + (tau.sum() - load) / inertia * DT / SUB, 0.0)
    return w, dt_.torques.copy()


@given(st.sampled_from(DRIVETRAINS),
       st.lists(st.lists(st.floats(-5, 5), min_size=3, max_size=3), min_size=1, max_size=10),
       st.floats(-20, 20), st.floats(0.0, 0.05))
@example("ood3", [[0.0, 0.0, 0.0], [0.0, 0.0, 4.0]], 0.0, 2.2250738585072014e-308)  # dw/dt overflowed once
def test_interface(name, speeds, command, dt):
    d = make(name)
    for i, w in enumerate(speeds):
        tau = d.step(np.array(w), command, dt if i else 0.0)
        assert tau.shape == (3,) and np.all(np.isfinite(tau))
    report = d.gear_report()
    assert len(report.names) == len(report.speeds) == len(report.torques)
    assert np.all(np.isfinite(report.speeds)) and np.all(np.isfinite(report.torques))
    assert d.output_speed_estimate.shape == (3,)
    assert abs(d.motor_state.effort) <= 0.25 * 10 + 1e-9
    assert d.name in d.describe()
    d.reset()
    assert d.motor_state.position == 0.0 and np.all(d.torques == 0.0)


def test_unknown_drivetrain_and_a_missing_schedule_are_refused():
    with pytest.raises(ValueError, match="unknown drivetrain"):
        make_drivetrain("tank", DrivetrainParams())
    waiting = make_drivetrain("predefined", DrivetrainParams())   # the network comes later, from the sim
    with pytest.raises(RuntimeError, match="schedule"):
        waiting.step(np.zeros(3), PAPER_INPUT_SPEED, DT)


def test_ood3_equal_loads_run_at_12_rpm_with_equal_torques():
    d = make("ood3", side_gear_inertia=0.0)
    w, tau = run_free(d, np.full(3, 0.05))
    assert np.allclose(w, W_EQUAL, rtol=1e-4)
    assert np.allclose(tau, 20 * d.motor_state.effort / (3 * 2), rtol=1e-12)
    assert np.allclose(tau, 0.05, rtol=1e-4)
    w, _ = run_on_wall(make("ood3"), load=2.2 * 9.81 * 0.04)   # climbing a vertical pipe
    assert w == pytest.approx(W_EQUAL, rel=1e-4)


def test_ood3_held_track_speeds_up_the_others_and_torques_stay_equal():
    d = make("ood3", side_gear_inertia=0.0)
    w, tau = run_free(d, np.full(3, 0.05), held=[0])
    assert w[1] == pytest.approx(1.5 * W_EQUAL, rel=1e-4) and w[2] == pytest.approx(1.5 * W_EQUAL, rel=1e-4)
    assert np.allclose(tau, tau[0]) and tau[0] == pytest.approx(0.05, rel=1e-3)
    assert d.motor_state.velocity == pytest.approx(PAPER_INPUT_SPEED, rel=1e-4)


def test_ood3_servo_sees_the_mean_track_speed_and_torques_stay_equal():
    d = make("ood3", side_gear_inertia=0.0)
    w_o = np.array([1.0, 1.5, 1.27])
    for n in range(480):
        d.step(w_o, PAPER_INPUT_SPEED, DT if n else 0.0)
    assert d.motor_state.velocity == pytest.approx(10 * w_o.mean())
    assert np.ptp(d.torques) < 1e-12


def test_mrinspect_gives_z_half_the_torque_and_equal_speeds_at_12_rpm():
    d = make("mrinspect", side_gear_inertia=0.0)
    w, tau = run_on_wall(d, load=0.5)
    assert w == pytest.approx(W_EQUAL, rel=1e-4)
    assert tau[0] == pytest.approx(2 * tau[1]) and tau[1] == pytest.approx(tau[2])
    assert tau.sum() == pytest.approx(10 * d.motor_state.effort)
    assert d.train.input_speed(np.array([1.0, 0.0, 0.0])) == pytest.approx(5.0)   # (k/j) / 2
    assert d.train.input_speed(np.array([0.0, 1.0, 0.0])) == pytest.approx(2.5)   # (k/j) / 4


def test_rigid_forces_equal_speeds_and_loads_the_held_track():
    d = make("rigid")
    w, tau = run_free(d, np.array([0.0, 0.1, 0.2]))
    assert np.allclose(w, W_EQUAL, rtol=1e-3)
    assert tau[2] > tau[1] > tau[0]
    d = make("rigid")
    w, tau = run_free(d, np.zeros(3), held=[0], seconds=3.0)
    assert tau[0] > 1.0 and tau[0] > 10 * max(abs(tau[1]), abs(tau[2]))
    assert d.motor_state.saturated


def test_predefined_follows_the_precomputed_schedule_whatever_the_loads():
    d = make("predefined")
    assert isinstance(d, PredefinedDrivetrain)
    w, _ = run_free(d, np.array([0.0, 0.1, 0.2]))
    assert np.allclose(w, W_EQUAL, rtol=1e-3)
    d.set_arc_length(1.5)
    w, tau = run_free(d, np.array([0.0, 0.1, 0.2]))
    expected = W_EQUAL * np.array([33.69, 58.51, 58.51]) / 50.24
    assert np.allclose(w, expected, rtol=1e-3)
    assert np.allclose(tau, [0.0, 0.1, 0.2], atol=1e-3)   # each track's own motor carries its own load
    d.set_arc_length(float("nan"))
    assert d.arc_length == 1.5
    assert d.motor_state.velocity == pytest.approx(10 * w.mean(), rel=1e-6)


def test_retune_changes_the_torque_limit():
    d = make("ood3")
    d.retune(DrivetrainParams(torque_limit=0.01))
    d.step(np.zeros(3), PAPER_INPUT_SPEED, 0.0)
    d.step(np.zeros(3), PAPER_INPUT_SPEED, 0.1)
    assert d.motor_state.effort == pytest.approx(0.01)


def test_kim_schedule_from_the_network_config():
    from mpc3_common.config import load_network, resolve_config_path
    from mpc3_common.geometry import PipeNetwork
    from mpc3_differential.drivetrains import kim_schedule

    schedule = kim_schedule(PipeNetwork.from_config(load_network(resolve_config_path("networks/paper.yaml"))), 0.0)
    v = 0.05027
    assert np.allclose(schedule(0.1, v), v)                       # in the first straight
    in_elbow = schedule(0.55 + 0.3, v)
    assert in_elbow[0] < v < in_elbow[1] and in_elbow[1] == pytest.approx(in_elbow[2])


@pytest.mark.parametrize("name", DRIVETRAINS)
def test_a_start_from_the_held_load_gives_that_load_in_the_first_step(name):
    """The sim settles the robot with its tracks held and reports the holding torques as their effort at t = 0:
    a drivetrain started from them holds the same load in its first step (with dt = 0 and the command 0), and
    one that can only give equal torques gives their mean."""
    held = np.array([0.29, 0.28, 0.30])
    d = make(name)
    d.start_from_load(held)
    tau = d.step(np.zeros(3), 0.0, 0.0)
    if name == "predefined":
        np.testing.assert_allclose(tau, held, rtol=1e-12)
    else:
        assert tau.sum() == pytest.approx(held.sum(), rel=1e-12)
        if name != "mrinspect":   # its z track takes half of what the other two do
            np.testing.assert_allclose(tau, held.mean(), rtol=1e-12)
    # a load beyond the motor's limit is held as far as the limit goes; not finite, it is left alone
    d = make(name)
    d.start_from_load(np.full(3, 1e3))
    assert np.all(np.isfinite(d.step(np.zeros(3), 0.0, 0.0)))
    assert abs(d.motor_state.effort) <= 0.25 * 10 + 1e-9
    d = make(name)
    d.start_from_load(np.array([math.nan, 0.0, 0.0]))
    assert np.all(d.step(np.zeros(3), 0.0, 0.0) == 0.0)


def test_on_the_wall_a_start_from_the_held_load_does_not_roll_back():
    """The robot's weight on three tracks that cannot slip: started from the holding torque, the tracks never turn
    backwards; started from nothing, they do (the drop of the first control step)."""
    inertia = 3 * J_TRACK + 2.2 * 0.04 ** 2
    load = 2.2 * 9.81 * 0.04   # N m, the weight on 40 mm sprockets

    def slowest(primed: bool) -> float:
        d = make("ood3")
        if primed:
            d.start_from_load(np.full(3, load / 3.0))
        w, low = 0.0, math.inf
        for n in range(int(1.0 / DT)):
            tau = d.step(np.full(3, w), PAPER_INPUT_SPEED, DT if n else 0.0)
            for _ in range(SUB):
                w += (tau.sum() - load) / inertia * DT / SUB
                low = min(low, w)
        return low

    assert slowest(True) >= -1e-9
    assert slowest(False) < -1.0
