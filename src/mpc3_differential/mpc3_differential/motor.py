"""The input-shaft motor: a speed servo (PI with anti-windup) and a torque limit, fed by a separate setpoint limiter.

The servo acts on the input shaft only. In the differential drivetrains the input shaft speed is not measured
directly: it follows from the track speeds through the gear train's constraint (omega_u = (k/j) mean(omega_O) for
the 3-OOD).

    e = omega_set - omega_u,   tau_u = sat(K_p e + x + y),   dx/dt = K_i e  (held while it would deepen saturation)
    d theta/dt = e - theta / T_a,   dy/dt = K_ii theta  (e and y held while the output is saturated)

The second, leaky integrator (K_ii, T_a; off with K_ii = 0) answers a ramp load. A PI lags a load that changes at
d tau/dt by e = (d tau/dt) / K_i; with it the lag is (d tau/dt) / (K_i + K_ii T_a). theta is the angle the shaft
has lost to the setpoint, forgotten over T_a, so a start or a stall is not made up for later as a position loop
would. Continuous-time stability (J s^3 + K_p s^2 + K_i s + K_ii, no leak): K_ii < K_p K_i / J.

Default gains, for the sim's 30 Hz torque exchange (the servo is sampled at that rate, T = 1/30 s): the input shaft
sees the tracks' inertia reflected through the gears, J_u = (j/k)^2 sum(J_track + m r^2 / 3) = 4.5e-5 kg m^2
(three 1.5e-3 kg m^2 tracks in air) to 8e-5 kg m^2 (with the 2.2 kg robot on them). K_p = 2.4e-3 N m s/rad and
K_i = 0.1 N m/rad give K_p T / J = 1.0 and K_i T^2 / J = 1.4 for J = 8e-5, inside the discrete PI's stability
region (K_i 0.2-0.3 oscillated, 100 mm/s step to step). On the tracks in free air (J = 4.5e-5, K_p T / J = 1.8)
these gains are not stable: they are for the robot in the pipe. A PI lags a ramp load by (d tau/dt) / K_i: +0.6 %
on the mean track speed in the elbow, where gravity's share of the load falls; K_ii = 0.3 (a tenth of the bound
K_p K_i / J = 3.0) with T_a = 2 s cuts that lag to 1/7 of it and forgets a start or a stall.
Torque limit 0.25 N m: 2.5 N m at the tracks through k/j = 10, about 2.8 times the 0.86 N m a 2.2 kg robot needs to
climb a vertical pipe on 40 mm sprockets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .speed_limiter import SpeedLimiter

DEFAULT_KP = 2.4e-3         # N m s/rad
DEFAULT_KI = 0.1            # N m/rad
DEFAULT_KII = 0.3           # N m/(rad s): the leaky second integrator
DEFAULT_ANGLE_TIME = 2.0    # s, its leak time constant T_a
DEFAULT_TORQUE_LIMIT = 0.25  # N m
DEFAULT_MAX_SPEED = 20.0    # rad/s (191 rpm)
DEFAULT_MAX_ACCELERATION = 60.0  # rad/s^2: 0 -> 120 rpm in 0.21 s
PAPER_INPUT_SPEED = 4.0 * math.pi  # 120 rpm


@dataclass
class SpeedServo:
    """PI speed controller (plus an optional leaky second integrator for ramp loads, see the module docstring)
    with a symmetric output limit; anti-windup: the integrals stop at the limit."""

    kp: float
    ki: float
    torque_limit: float
    kii: float = 0.0            # off unless given: a plain PI
    angle_time: float = DEFAULT_ANGLE_TIME
    integral: float = 0.0
    angle: float = 0.0        # rad, the leaky angle error theta
    integral2: float = 0.0    # N m, y = K_ii * integral of theta
    saturated: bool = False

    def update(self, setpoint: float, speed: float, dt: float) -> float:
        """Torque (N m) for this step; dt = 0 updates nothing but the proportional part."""
        error = setpoint - speed
        limit = self.torque_limit
        if self.kii > 0.0 and dt > 0.0:
            # exact for an error held over the step, so any dt leaves theta bounded by |e| T_a; the leak runs
            # always, the error and the integral only pile up while the output is not at its limit
            decay = math.exp(-dt / self.angle_time)
            self.angle *= decay
            if not self.saturated:
                self.angle += error * self.angle_time * (1.0 - decay)
                self.integral2 = min(max(self.integral2 + self.kii * self.angle * dt, -limit), limit)
        rest = self.kp * error + self.integral2   # the output but for the first integral
        candidate = self.integral + self.ki * error * dt
        # Anti-windup: integrate no further than the point where the output reaches its limit.
        if candidate > self.integral:
            candidate = min(candidate, max(self.integral, limit - rest))
        else:
            candidate = max(candidate, min(self.integral, -limit - rest))
        self.integral = min(max(candidate, -limit), limit)
        unsat = rest + self.integral
        torque = min(max(unsat, -limit), limit)
        self.saturated = abs(unsat) >= limit * (1.0 - 1e-9)  # at the limit or beyond it
        return torque

    def retune(self, kp: float, ki: float, torque_limit: float, kii: float, angle_time: float) -> None:
        """New gains and limit while running; the integrals are clamped to the new limit."""
        self.kp, self.ki, self.torque_limit, self.kii, self.angle_time = kp, ki, torque_limit, kii, angle_time
        self.integral = min(max(self.integral, -torque_limit), torque_limit)
        self.integral2 = min(max(self.integral2, -torque_limit), torque_limit)

    def reset(self) -> None:
        self.integral = self.angle = self.integral2 = 0.0
        self.saturated = False

    def preload(self, torque: float) -> None:
        """Start from rest holding `torque` (N m, clipped to the limit): the first integral carries it."""
        self.reset()
        self.integral = min(max(torque, -self.torque_limit), self.torque_limit)


@dataclass
class MotorState:
    position: float = 0.0   # rad, the input shaft angle (integrated)
    velocity: float = 0.0   # rad/s
    effort: float = 0.0     # N m, motor torque
    setpoint: float = 0.0   # rad/s, the limited setpoint the servo followed
    saturated: bool = False


@dataclass
class Motor:
    """Setpoint limiter -> PI servo -> torque limit, on one shaft."""

    limiter: SpeedLimiter
    servo: SpeedServo
    state: MotorState = field(default_factory=MotorState)

    @classmethod
    def create(cls, kp: float = DEFAULT_KP, ki: float = DEFAULT_KI, torque_limit: float = DEFAULT_TORQUE_LIMIT,
               max_speed: float = DEFAULT_MAX_SPEED, max_acceleration: float = DEFAULT_MAX_ACCELERATION,
               kii: float = DEFAULT_KII, angle_time: float = DEFAULT_ANGLE_TIME) -> Motor:
        return cls(SpeedLimiter(max_speed, max_acceleration), SpeedServo(kp, ki, torque_limit, kii, angle_time))

    def tune(self, kp: float, ki: float, torque_limit: float, max_speed: float, max_acceleration: float,
             kii: float = DEFAULT_KII, angle_time: float = DEFAULT_ANGLE_TIME) -> None:
        """New gains and limits while running (the servo's integrals are clamped to the new limit)."""
        self.servo.retune(kp, ki, torque_limit, kii, angle_time)
        self.limiter.max_speed, self.limiter.max_acceleration = max_speed, max_acceleration

    def step(self, command: float, shaft_speed: float, dt: float) -> float:
        """Motor torque (N m) following `command` (rad/s) with the shaft at `shaft_speed`; dt in s."""
        setpoint = self.limiter.limit(command, dt)
        torque = self.servo.update(setpoint, shaft_speed, dt)
        s = self.state
        s.position += shaft_speed * dt
        s.velocity = shaft_speed
        s.effort = torque
        s.setpoint = setpoint
        s.saturated = self.servo.saturated
        return torque

    def reset(self) -> None:
        self.limiter.reset()
        self.servo.reset()
        self.state = MotorState()
