"""The drivetrains the simulator can be driven with, behind one interface.

Each takes the measured track (output) speeds omega_O (rad/s, track_a..c), the input shaft speed command
(rad/s) and the time step dt (s), and returns the three torques (N m, positive drives the robot forward) it
applies to the tracks. Each owns its virtual shafts and its motor(s), and reports every gear's speed and torque.

- ood3:       the 3-OOD (ood3.py). omega_u = (k/j) mean(omega_O); tau_u from the motor servo on omega_u;
              tau_O = (k / 3j) tau_u - M_eff domega_O/dt (M_eff from the side gear inertias; 0 without them).
- mrinspect:  the cascaded differential (mrinspect.py). omega_u = (k/j)(omega_Z/2 + omega_X/4 + omega_Y/4);
              tau = (k/j) tau_u (1/2, 1/4, 1/4) - M_eff domega_O/dt.
- rigid:      one shaft, no differential. A massless shaft (angle phi, output side) driven by the motor through
              k/j and tied to each track i by a torsion spring-damper, tau_i = K (phi - theta_i) + C (dphi/dt -
              omega_i), theta_i the integrated track angles. Massless, the shaft sits where the three couplings
              balance the motor: phi = mean(theta) + (k/j) tau_u / (3K), so
                  tau_i = (k/j) tau_u / 3 + K (mean(theta) - theta_i) + C (mean(omega) - omega_i),
                  omega_u = (k/j) mean(omega).
              The couplings act through the torque exchange, sampled every dt: K dt^2 / J and C dt / J (J the
              track's own 1.5e-3 kg m^2, when it slips) must stay below about 1, which bounds how rigid it can be.
- predefined: three independently speed-controlled tracks (three motors), setpoints the Kim et al. bend speeds
              for the one design orientation mu_d, computed from the robot's arc length s:
                  omega_i,set = v_i(s, mu_d, v) / r_s,   v = (j/k) omega_u,set r_s,
              each track a PI servo with the input servo's gains reflected to it (x (k/j)^2 / 3) and a third of the
              motor torque limit reflected (x k/j / 3).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mpc3_common import interfaces as api

from .gear_train import GearTrain
from .motor import (
    DEFAULT_ANGLE_TIME,
    DEFAULT_KI,
    DEFAULT_KII,
    DEFAULT_KP,
    DEFAULT_MAX_ACCELERATION,
    DEFAULT_MAX_SPEED,
    DEFAULT_TORQUE_LIMIT,
    Motor,
    MotorState,
    SpeedServo,
)
from .mrinspect import build_mrinspect
from .ood3 import PAPER_J, PAPER_K, build_ood3
from .speed_limiter import SpeedLimiter

DRIVETRAINS = api.DRIVETRAINS
TRACKS = api.TRACK_NAMES
# s: below this (time constant + step) the measured acceleration is left as it is, not differentiated.
MIN_FILTER_WINDOW = 1e-9

# (s in m, v in m/s) -> the three track speeds in m/s
SpeedSchedule = Callable[[float, float], np.ndarray]


@dataclass(frozen=True)
class DrivetrainParams:
    k: float = PAPER_K
    j: float = PAPER_J
    side_gear_inertia: float = 5e-7   # kg m^2, each side gear (a 20 mm, 10 g bevel gear)
    ring_inertia: float = 0.0
    output_inertia: float = 0.0
    input_inertia: float = 0.0
    kp: float = DEFAULT_KP
    ki: float = DEFAULT_KI
    kii: float = DEFAULT_KII
    angle_time: float = DEFAULT_ANGLE_TIME
    torque_limit: float = DEFAULT_TORQUE_LIMIT
    max_speed: float = DEFAULT_MAX_SPEED
    max_acceleration: float = DEFAULT_MAX_ACCELERATION
    acceleration_filter_time_constant: float = 0.01  # s, low-pass on the measured track accelerations
    rigid_stiffness: float = 1.0      # N m/rad, K dt^2 / J = 0.74 at a 30 Hz exchange
    rigid_damping: float = 0.02       # N m s/rad, C dt / J = 0.44
    track_radius: float = 0.040       # m, sprocket radius D_s / 2
    design_orientation: float = 0.0   # rad


@dataclass
class GearReport:
    names: tuple[str, ...]
    speeds: np.ndarray    # rad/s
    torques: np.ndarray   # N m


class Drivetrain(ABC):
    """Measured track speeds + input command + dt -> track torques; owns its shafts and motor(s)."""

    name: str = ""

    def __init__(self, params: DrivetrainParams):
        self.params = params
        self.torques = np.zeros(3)
        self.output_speed_estimate = np.zeros(3)

    @abstractmethod
    def step(self, track_speeds: np.ndarray, command: float, dt: float) -> np.ndarray:
        """Track torques (3,) for this step. dt = 0: the first step after a reset (nothing is integrated)."""

    @abstractmethod
    def reset(self) -> None:
        """Back to rest (the simulator was reset)."""

    @staticmethod
    def held_load(track_torques: np.ndarray) -> np.ndarray | None:
        """The three holding torques as floats, or None where they are not three finite values."""
        tau = np.asarray(track_torques, dtype=float)
        return tau if tau.shape == (3,) and bool(np.all(np.isfinite(tau))) else None

    @abstractmethod
    def start_from_load(self, track_torques: np.ndarray) -> None:
        """Start the servo(s) from the torques (N m, (3,)) that hold the tracks at rest (the sim's drive joint
        efforts at t = 0, after it settled the robot with the tracks held): their integrators are set so that the
        first output holds the same load, as a hoist's drive takes over from its brake. Called at a start
        (before the step with dt = 0); a drivetrain with one motor gives the same total torque in its own split
        (the 3-OOD: their mean on each track). Torques that are not three finite values change nothing."""

    @abstractmethod
    def gear_report(self) -> GearReport:
        """Every gear's speed and torque at the last step."""

    @property
    @abstractmethod
    def motor_state(self) -> MotorState:
        """The input shaft: angle, speed, motor torque, limited setpoint, saturation."""

    @abstractmethod
    def retune(self, params: DrivetrainParams) -> None:
        """Apply new servo gains, limits and filter constant while running (the structure stays as built)."""

    def describe(self) -> str:
        report = self.gear_report()
        lines = [f"drivetrain {self.name}", f"{'gear':<16} {'speed rad/s':>12} {'torque N m':>11}"]
        lines += [f"{n:<16} {w:>12.5f} {t:>11.5f}" for n, w, t in
                  zip(report.names, report.speeds, report.torques, strict=True)]
        return "\n".join(lines)



class SingleMotorDrivetrain(Drivetrain):
    """A drivetrain with one motor on the input shaft."""

    def __init__(self, params: DrivetrainParams):
        super().__init__(params)
        p = params
        self.motor = Motor.create(p.kp, p.ki, p.torque_limit, p.max_speed, p.max_acceleration, p.kii, p.angle_time)

    def retune(self, params: DrivetrainParams) -> None:
        self.params = p = params
        self.motor.tune(p.kp, p.ki, p.torque_limit, p.max_speed, p.max_acceleration, p.kii, p.angle_time)

    @property
    def motor_state(self) -> MotorState:
        return self.motor.state

    @abstractmethod
    def output_gain(self) -> np.ndarray:
        """(3,) track torques per N m of motor torque at rest."""

    def start_from_load(self, track_torques: np.ndarray) -> None:
        tau = self.held_load(track_torques)
        if tau is None:
            return
        g = self.output_gain()
        # the motor torque whose track torques add up to the held ones: together they carry the robot
        self.motor.servo.preload(float(tau.sum()) / float(g.sum()))


class GearTrainDrivetrain(SingleMotorDrivetrain):
    """A differential drivetrain given as a GearTrain: the motor servo on omega_u = g . omega_O."""

    def __init__(self, name: str, train: GearTrain, params: DrivetrainParams):
        super().__init__(params)
        self.name = name
        self.train = train
        self._prev = np.zeros(3)
        self.accelerations = np.zeros(3)
        self.internal = np.zeros(train.n_internal)
        self._started = False

    def step(self, track_speeds: np.ndarray, command: float, dt: float) -> np.ndarray:
        w = track_speeds
        tau = self.params.acceleration_filter_time_constant
        if self._started and dt > 0.0 and tau + dt > MIN_FILTER_WINDOW:
            # First-order low-pass of dw/dt, written as a += (dw/dt - a) dt/(tau + dt) rearranged so that
            # dw/dt is never formed on its own: it overflows for a vanishing dt.
            self.accelerations = (tau * self.accelerations + (w - self._prev)) / (tau + dt)
            if self.train.n_internal:
                self.internal += self.train.internal_accelerations(self.accelerations) * dt
        self._prev[:] = w
        self._started = True
        self.output_speed_estimate[:] = w
        tau_u = self.motor.step(command, self.train.input_speed(w), dt)
        self.torques = self.train.output_torques(tau_u, self.accelerations)
        return self.torques

    def output_gain(self) -> np.ndarray:
        return self.train.output_torques(1.0, np.zeros(3))

    def reset(self) -> None:
        self.motor.reset()
        self._prev[:] = 0.0
        self.accelerations[:] = 0.0
        self.internal[:] = 0.0
        self._started = False
        self.torques = np.zeros(3)

    def state(self):
        return self.train.solve(self._prev, self.accelerations, self.motor.state.effort, self.internal)

    def gear_report(self) -> GearReport:
        s = self.state()
        return GearReport(s.names, s.speeds, s.torques)

    def describe(self) -> str:
        return f"drivetrain {self.name}\n{self.train.table(self.state())}"


class RigidDrivetrain(SingleMotorDrivetrain):
    """One shaft, all three tracks on it through torsion spring-dampers (the sim takes torques, not constraints)."""

    name = "rigid"

    def __init__(self, params: DrivetrainParams):
        super().__init__(params)
        self.ratio = params.k / params.j          # input speed / shaft speed
        self.track_angles = np.zeros(3)
        self.shaft_speed = 0.0
        self._speeds = np.zeros(3)

    def step(self, track_speeds: np.ndarray, command: float, dt: float) -> np.ndarray:
        p = self.params
        w = np.asarray(track_speeds, dtype=float)
        self.track_angles += w * dt
        self._speeds[:] = w
        self.shaft_speed = float(np.mean(w))
        tau_u = self.motor.step(command, self.ratio * self.shaft_speed, dt)
        self.torques = (self.ratio * tau_u / 3.0
                        + p.rigid_stiffness * (float(np.mean(self.track_angles)) - self.track_angles)
                        + p.rigid_damping * (self.shaft_speed - w))
        self.output_speed_estimate[:] = self.shaft_speed
        return self.torques

    def output_gain(self) -> np.ndarray:
        return np.full(3, self.ratio / 3.0)

    def reset(self) -> None:
        self.motor.reset()
        self.track_angles[:] = 0.0
        self.shaft_speed = 0.0
        self._speeds[:] = 0.0
        self.torques = np.zeros(3)

    def gear_report(self) -> GearReport:
        tau_u = self.motor.state.effort
        names = ("input_shaft", "shaft", "coupling_a", "coupling_b", "coupling_c")  # couplings: track side
        speeds = np.array([self.ratio * self.shaft_speed, self.shaft_speed, *self._speeds])
        torques = np.array([tau_u, self.ratio * tau_u, *self.torques])
        return GearReport(names, speeds, torques)


class PredefinedDrivetrain(Drivetrain):
    """Three speed-controlled tracks following bend speeds computed in advance for one orientation."""

    name = "predefined"

    def __init__(self, params: DrivetrainParams, schedule: SpeedSchedule | None):
        super().__init__(params)
        self.schedule = schedule   # None until the network is known (the sim publishes it)
        self.ratio = params.k / params.j
        self.limiter = SpeedLimiter(params.max_speed, params.max_acceleration)
        gain = self.ratio ** 2 / 3.0
        self.servos = [SpeedServo(params.kp * gain, params.ki * gain, params.torque_limit * self.ratio / 3.0,
                                  params.kii * gain, params.angle_time) for _ in range(3)]
        self.arc_length = 0.0    # m, set from /mpc3/progress
        self.setpoints = np.zeros(3)
        self._motor_state = MotorState()

    def retune(self, params: DrivetrainParams) -> None:
        self.params = params
        gain = self.ratio ** 2 / 3.0
        self.limiter.max_speed, self.limiter.max_acceleration = params.max_speed, params.max_acceleration
        for servo in self.servos:
            servo.retune(params.kp * gain, params.ki * gain, params.torque_limit * self.ratio / 3.0,
                         params.kii * gain, params.angle_time)

    def set_arc_length(self, s: float) -> None:
        if math.isfinite(s):
            self.arc_length = s

    def step(self, track_speeds: np.ndarray, command: float, dt: float) -> np.ndarray:
        if self.schedule is None:
            raise RuntimeError("the predefined drivetrain has no speed schedule yet")
        r = self.params.track_radius
        input_set = self.limiter.limit(command, dt)
        v = input_set / self.ratio * r
        self.setpoints[:] = np.asarray(self.schedule(self.arc_length, v), dtype=float) / r
        for i, servo in enumerate(self.servos):
            self.torques[i] = servo.update(self.setpoints[i], float(track_speeds[i]), dt)
        self.output_speed_estimate[:] = self.setpoints
        m = self._motor_state
        m.velocity = self.ratio * float(np.mean(track_speeds))
        m.position += m.velocity * dt
        m.effort = float(np.sum(self.torques)) / self.ratio   # the power-equivalent single-motor torque
        m.setpoint = input_set
        m.saturated = any(s.saturated for s in self.servos)
        return self.torques

    def start_from_load(self, track_torques: np.ndarray) -> None:
        tau = self.held_load(track_torques)
        if tau is None:
            return
        for servo, t in zip(self.servos, tau, strict=True):
            servo.preload(float(t))

    def reset(self) -> None:
        self.limiter.reset()
        for servo in self.servos:
            servo.reset()
        self.setpoints[:] = 0.0
        self.arc_length = 0.0
        self._motor_state = MotorState()
        self.torques = np.zeros(3)

    def gear_report(self) -> GearReport:
        names = tuple(f"{t}_motor" for t in TRACKS)
        return GearReport(names, self.setpoints.copy(), self.torques.copy())

    @property
    def motor_state(self) -> MotorState:
        return self._motor_state


def make_drivetrain(name: str, params: DrivetrainParams, schedule: SpeedSchedule | None = None) -> Drivetrain:
    """The drivetrain called `name` (one of DRIVETRAINS); `predefined` takes its speed schedule now or later."""
    p = params
    inertias = dict(side_gear_inertia=p.side_gear_inertia, ring_inertia=p.ring_inertia,
                    output_inertia=p.output_inertia, input_inertia=p.input_inertia)
    if name == "ood3":
        return GearTrainDrivetrain("ood3", build_ood3(p.k, p.j, **inertias), p)
    if name == "mrinspect":
        return GearTrainDrivetrain("mrinspect", build_mrinspect(p.k, p.j, **inertias), p)
    if name == "rigid":
        return RigidDrivetrain(p)
    if name == "predefined":
        return PredefinedDrivetrain(p, schedule)
    raise ValueError(f"unknown drivetrain {name!r}: one of {', '.join(DRIVETRAINS)}")


def kim_schedule(network, design_orientation: float) -> SpeedSchedule:
    """The Kim et al. track speeds along `network` (a PipeNetwork), for the fixed orientation (rad)."""
    from mpc3_common.kinematics import theoretical_track_speeds

    def schedule(s: float, v: float) -> np.ndarray:
        return theoretical_track_speeds(network, min(max(s, 0.0), network.length), design_orientation, v)

    return schedule
