"""The differential node's parameters: type, default, range, unit, description; validated here (pure, no rclpy).

The node declares each with a ParameterDescriptor built from this table and validates every value with
`check()` at start-up and again in its on-set-parameters callback. `runtime` ones may change while running;
the others shape the drivetrain and are refused at run time (restart the node to change them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mpc3_sim.executors import EXECUTORS

from .drivetrains import DRIVETRAINS, DrivetrainParams
from .motor import DEFAULT_KI, DEFAULT_KP, DEFAULT_MAX_ACCELERATION, DEFAULT_MAX_SPEED, DEFAULT_TORQUE_LIMIT

_D = DrivetrainParams()


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: float | int | str
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    runtime: bool = False

    @property
    def kind(self) -> type:
        return type(self.default)

    def allowed(self) -> str:
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.kind is str:
            return "a path"
        return f"{self.kind.__name__} in [{self.low:g}, {self.high:g}]"


SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("drivetrain", "ood3", "drivetrain driving the tracks", choices=DRIVETRAINS),
    ParamSpec("k", _D.k, "gear ratio input shaft / 2-OD ring gears (worm), -", 1.0, 1000.0),
    ParamSpec("j", _D.j, "gear ratio output / 2-ID ring gear (output turns j times the ring), -", 0.01, 100.0),
    ParamSpec("side_gear_inertia", _D.side_gear_inertia, "inertia of each side gear S1..S12, kg m^2", 0.0, 1.0),
    ParamSpec("ring_inertia", _D.ring_inertia, "inertia of each ring gear R1..R6, kg m^2", 0.0, 1.0),
    ParamSpec("output_inertia", _D.output_inertia, "inertia of each output gear O1..O3, kg m^2", 0.0, 1.0),
    ParamSpec("input_inertia", _D.input_inertia, "inertia of the input shaft (motor rotor + worm), kg m^2",
              0.0, 1.0),
    ParamSpec("motor_torque_limit", DEFAULT_TORQUE_LIMIT, "motor torque limit on the input shaft, N m",
              1e-4, 100.0, runtime=True),
    ParamSpec("max_speed", DEFAULT_MAX_SPEED, "limit on |input shaft speed setpoint|, rad/s", 0.01, 1000.0,
              runtime=True),
    ParamSpec("max_acceleration", DEFAULT_MAX_ACCELERATION, "limit on |d setpoint/dt|, rad/s^2", 0.01, 1e6,
              runtime=True),
    ParamSpec("servo_kp", DEFAULT_KP, "speed servo proportional gain, N m s/rad", 0.0, 10.0, runtime=True),
    ParamSpec("servo_ki", DEFAULT_KI, "speed servo integral gain, N m/rad", 0.0, 1000.0, runtime=True),
    ParamSpec("acceleration_filter_time_constant", _D.acceleration_filter_time_constant,
              "low-pass time constant on the measured track accelerations (gear inertia terms), s", 0.0, 1.0,
              runtime=True),
    ParamSpec("rigid_stiffness", _D.rigid_stiffness, "rigid drivetrain: track-to-shaft stiffness, N m/rad",
              1e-3, 1e5),
    ParamSpec("rigid_damping", _D.rigid_damping, "rigid drivetrain: track-to-shaft damping, N m s/rad",
              0.0, 1e3),
    ParamSpec("track_radius", _D.track_radius, "sprocket radius D_s / 2 (predefined speeds), m", 1e-3, 1.0),
    ParamSpec("design_orientation_deg", 0.0, "predefined: orientation the bend speeds are computed for, deg",
              -360.0, 360.0),
    ParamSpec("network_config", "networks/paper.yaml",
              "predefined: pipe network config (absolute, or relative to the cwd or the config dir)"),
    ParamSpec("command_timeout", 2.0, "wall-clock s without a command before the motor holds zero speed "
              "(0: never)", 0.0, 1e6, runtime=True),
    ParamSpec("executor", "events", "rclpy executor: events (C++ EventsExecutor, less overhead) or "
              "single_threaded", choices=EXECUTORS),
    ParamSpec("state_publish_divider", 1, "publish motor state and gear speeds every Nth step, -", 1, 100000,
              runtime=True),
)
SPEC = {s.name: s for s in SPECS}


def check(name: str, value: object) -> str | None:
    """Why `value` is not allowed for parameter `name`, or None when it is."""
    spec = SPEC.get(name)
    if spec is None:
        return None  # not ours (use_sim_time etc.)
    kind = spec.kind
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or isinstance(value, bool):
        return f"expected {kind.__name__}, got {type(value).__name__} {value!r}; allowed: {spec.allowed()}"
    if spec.choices and value not in spec.choices:
        return f"{value!r} is not allowed; allowed: {spec.allowed()}"
    if kind is str and not spec.choices and not value:
        return "empty; allowed: " + spec.allowed()
    if kind in (float, int):
        if isinstance(value, float) and not math.isfinite(value):
            return f"{value!r} is not finite; allowed: {spec.allowed()}"
        if not spec.low <= value <= spec.high:
            return f"{value!r} is out of range; allowed: {spec.allowed()}"
    return None


def drivetrain_params(values: dict[str, object]) -> DrivetrainParams:
    """DrivetrainParams from validated parameter values."""
    v = values
    return DrivetrainParams(
        k=float(v["k"]), j=float(v["j"]), side_gear_inertia=float(v["side_gear_inertia"]),
        ring_inertia=float(v["ring_inertia"]), output_inertia=float(v["output_inertia"]),
        input_inertia=float(v["input_inertia"]), kp=float(v["servo_kp"]), ki=float(v["servo_ki"]),
        torque_limit=float(v["motor_torque_limit"]), max_speed=float(v["max_speed"]),
        max_acceleration=float(v["max_acceleration"]),
        acceleration_filter_time_constant=float(v["acceleration_filter_time_constant"]),
        rigid_stiffness=float(v["rigid_stiffness"]), rigid_damping=float(v["rigid_damping"]),
        track_radius=float(v["track_radius"]),
        design_orientation=math.radians(float(v["design_orientation_deg"])),
    )
