"""Setpoint limiter, PI speed servo with anti-windup, and the motor's closed loop on the reflected track inertia."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc3_differential.motor import PAPER_INPUT_SPEED, Motor, SpeedServo
from mpc3_differential.speed_limiter import SpeedLimiter

DT = 1.0 / 240.0


@given(st.floats(-1e3, 1e3, allow_nan=False), st.lists(st.floats(0.0, 0.1), min_size=1, max_size=20))
def test_limiter_bounds_speed_and_acceleration(target, dts):
    lim = SpeedLimiter(max_speed=20.0, max_acceleration=60.0)
    prev = 0.0
    for dt in dts:
        value = lim.limit(target, dt)
        assert abs(value) <= 20.0
        assert abs(value - prev) <= 60.0 * dt + 1e-12
        prev = value


def test_limiter_reaches_the_clamped_target_and_without_rate_limit_jumps():
    lim = SpeedLimiter(max_speed=5.0, max_acceleration=10.0)
    for _ in range(100):
        lim.limit(-50.0, 0.01)
    assert lim.value == -5.0
    free = SpeedLimiter(max_speed=5.0, max_acceleration=math.inf)
    assert free.limit(3.0, 0.0) == 3.0


def test_servo_saturates_and_does_not_wind_up():
    servo = SpeedServo(kp=7.2e-3, ki=0.072, torque_limit=0.25)
    for _ in range(2000):            # shaft stalled, large error: saturated for 8 s
        tau = servo.update(12.566, 0.0, DT)
    assert tau == 0.25 and servo.saturated
    # The integral stopped where the output reached the limit (a wound-up one would sit at the limit or beyond).
    assert servo.integral == pytest.approx(0.25 - 7.2e-3 * 12.566)
    # At the setpoint the output leaves the limit at once.
    assert servo.update(12.566, 12.566, DT) < 0.25 and not servo.saturated


def test_servo_zero_dt_integrates_nothing():
    servo = SpeedServo(kp=1.0, ki=100.0, torque_limit=10.0)
    assert servo.update(2.0, 1.0, 0.0) == pytest.approx(1.0)
    assert servo.integral == 0.0


EXCHANGE_DT = 1.0 / 30.0   # the shipped torque exchange: the servo is sampled at control_rate_hz


def _closed_loop(inertia: float, load: float, seconds: float = 3.0, dt: float = EXCHANGE_DT, sub: int = 20):
    """Input shaft with the tracks' inertia reflected to it (kg m^2) and a constant load torque (N m), the servo
    sampled every `dt` at the shipped gains, the shaft integrated `sub` times finer. The worm is self-locking:
    the load cannot turn the shaft backwards."""
    motor = Motor.create()
    w, out = 0.0, []
    for n in range(int(seconds / dt)):
        tau = motor.step(PAPER_INPUT_SPEED, w, dt if n else 0.0)
        for _ in range(sub):
            w = max(w + (tau - load) / inertia * dt / sub, 0.0)
        out.append(w)
    return np.array(out), motor


@pytest.mark.parametrize(("load", "settle_limit", "overshoot_limit"), [(0.0, 0.3, 0.15), (0.086, 0.8, 0.40)])
def test_servo_settles_within_a_second_at_the_shipped_rate(load, settle_limit, overshoot_limit):
    """The 2.2 kg robot on its tracks (J = 8e-5 kg m^2 at the input shaft), on the level and climbing: measured
    0.23 s / 12 % and 0.77 s / 36 % at the 30 Hz exchange."""
    w, motor = _closed_loop(8e-5, load)
    target = PAPER_INPUT_SPEED
    outside = np.nonzero(np.abs(w - target) > 0.02 * target)[0]
    settle = (outside[-1] + 1) * EXCHANGE_DT
    assert settle < settle_limit
    assert w.max() < (1.0 + overshoot_limit) * target
    # No oscillation: after first reaching the target, the error changes sign at most once.
    err = w[np.argmax(w >= 0.98 * target):] - target
    signs = np.sign(err[np.abs(err) > 1e-4])
    assert np.count_nonzero(np.diff(signs)) <= 1
    assert abs(w[-1] - target) < 1e-3 * target
    assert motor.state.position > 0 and not motor.state.saturated
    print(f"load={load:g}: settles in {settle:.3f} s, overshoot {(w.max() / target - 1) * 100:.2f} %")


def test_torque_limit_holds_against_an_overload():
    w, motor = _closed_loop(8e-5, 0.4, seconds=0.5)   # load above the 0.25 N m limit: the shaft stays put
    assert motor.state.saturated and motor.state.effort == pytest.approx(0.25)
    assert w[-1] == 0.0


def test_retune_and_reset():
    motor = Motor.create()
    motor.step(10.0, 0.0, DT)
    motor.tune(kp=0.05, ki=0.1, torque_limit=0.1, max_speed=5.0, max_acceleration=1e6)
    tau = motor.step(10.0, 0.0, DT)
    assert motor.state.setpoint == 5.0 and tau == pytest.approx(0.1)
    motor.reset()
    assert motor.state.position == 0.0 and motor.limiter.value == 0.0 and motor.servo.integral == 0.0


def _ramp_load_error(kii: float, dt: float = 1.0 / 30.0, seconds: float = 20.0) -> float:
    """Speed error (rad/s) at the end of a falling ramp load on the input shaft, sampled like the 30 Hz
    exchange: the paper's gains of config/params/differential.yaml, J = 8e-5 kg m^2, the load falling by
    0.086 N m over 13 s as gravity's share does in the elbow (docs/model.md)."""
    servo = SpeedServo(kp=0.0024, ki=0.1, torque_limit=0.25, kii=kii, angle_time=2.0)
    inertia, rate, w = 8e-5, -0.086 / 13.0, PAPER_INPUT_SPEED
    sub = 20                                   # the shaft integrated finer than the servo samples it
    for n in range(int(seconds / dt)):
        tau = servo.update(PAPER_INPUT_SPEED, w, dt)
        for m in range(sub):
            load = 0.086 + rate * (n * dt + m * dt / sub)
            w += (tau - load) / inertia * dt / sub
    return w - PAPER_INPUT_SPEED


def test_leaky_second_integrator_cuts_the_ramp_lag():
    # A PI lags the ramp by -rate / ki; the leaky integrator by -rate / (ki + kii T_a): 7 times less here.
    rate = -0.086 / 13.0
    pi = _ramp_load_error(0.0)
    both = _ramp_load_error(0.3)
    assert pi == pytest.approx(-rate / 0.1, rel=0.05)
    assert both == pytest.approx(-rate / (0.1 + 0.3 * 2.0), rel=0.1)
    assert abs(both) < abs(pi) / 5


def test_leaky_second_integrator_off_is_the_plain_pi():
    a, b = SpeedServo(kp=7.2e-3, ki=0.072, torque_limit=0.25), SpeedServo(7.2e-3, 0.072, 0.25, kii=0.0)
    for n in range(300):
        speed = 12.0 * math.sin(n * 0.05)
        assert a.update(12.566, speed, DT) == b.update(12.566, speed, DT)
    assert b.angle == 0.0 and b.integral2 == 0.0


def test_leaky_second_integrator_holds_while_saturated_and_forgets():
    servo = SpeedServo(kp=0.0024, ki=0.1, torque_limit=0.25, kii=0.3, angle_time=2.0)
    taus = [servo.update(12.566, 0.0, DT) for _ in range(2000)]   # stalled shaft: the output reaches the limit
    assert taus[-1] == 0.25 and servo.saturated and abs(servo.integral2) <= 0.25
    angle, integral2 = servo.angle, servo.integral2   # from here on the lost angle is not piled up
    servo.update(12.566, 0.0, DT)
    assert 0.0 < servo.angle < angle and servo.integral2 == integral2
    for _ in range(int(10.0 / DT)):           # and what was lost leaks away over T_a
        servo.update(12.566, 0.0, DT)
    assert abs(servo.angle) < abs(angle) * 1e-2 and servo.integral2 == integral2


@given(dt=st.floats(0.0, 1e6), error=st.floats(-100.0, 100.0))
def test_leaky_second_integrator_stays_bounded_for_any_dt(dt, error):
    servo = SpeedServo(kp=0.0024, ki=0.1, torque_limit=0.25, kii=0.3, angle_time=2.0)
    for _ in range(3):
        tau = servo.update(error, 0.0, dt)
    assert math.isfinite(tau) and abs(tau) <= 0.25
    assert abs(servo.angle) <= abs(error) * 2.0 + 1e-12 and abs(servo.integral2) <= 0.25
