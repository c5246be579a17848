"""The differential node's parameters: one table (type from the default, range, unit, description, whether it may
change while running) on mpc3_common.param_table, validated here (pure, no rclpy).

The node declares each with the table's ParameterDescriptor and validates every value with `check()` at
start-up and again in its on-set-parameters callback (`param_table.refuse_change`). `dynamic` ones may change
while running; the others shape the drivetrain and are refused at run time (restart the node to change them).
"""

from __future__ import annotations

import math

from mpc3_common import interfaces as api
from mpc3_common.executors import EXECUTORS
from mpc3_common.param_table import ParamSpec, by_name, check_named

from .drivetrains import DrivetrainParams

_D = DrivetrainParams()   # the defaults (the motor's from motor.py)


SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("drivetrain", "ood3", "Drivetrain driving the tracks.", choices=api.DRIVETRAINS),
    ParamSpec("k", _D.k, "Gear ratio input shaft / 2-OD ring gears (worm).", 1.0, 1000.0),
    ParamSpec("j", _D.j, "Gear ratio output / 2-ID ring gear (the output turns j times the ring).", 0.01, 100.0),
    ParamSpec("side_gear_inertia", _D.side_gear_inertia, "Inertia of each side gear S1..S12.", 0.0, 1.0,
              unit="kg m^2"),
    ParamSpec("ring_inertia", _D.ring_inertia, "Inertia of each ring gear R1..R6.", 0.0, 1.0, unit="kg m^2"),
    ParamSpec("output_inertia", _D.output_inertia, "Inertia of each output gear O1..O3.", 0.0, 1.0,
              unit="kg m^2"),
    ParamSpec("input_inertia", _D.input_inertia, "Inertia of the input shaft (motor rotor + worm).", 0.0, 1.0,
              unit="kg m^2"),
    ParamSpec("motor_torque_limit", _D.torque_limit, "Motor torque limit on the input shaft.", 1e-4, 100.0,
              dynamic=True, unit="N m"),
    ParamSpec("max_speed", _D.max_speed, "Limit on |input shaft speed setpoint|.", 0.01, 1000.0,
              dynamic=True, unit="rad/s"),
    ParamSpec("max_acceleration", _D.max_acceleration, "Limit on |d setpoint / dt|.", 0.01, 1e6,
              dynamic=True, unit="rad/s^2"),
    ParamSpec("servo_kp", _D.kp, "Speed servo proportional gain.", 0.0, 10.0, dynamic=True,
              unit="N m s/rad"),
    ParamSpec("servo_ki", _D.ki, "Speed servo integral gain.", 0.0, 1000.0, dynamic=True, unit="N m/rad"),
    ParamSpec("servo_kii", _D.kii, "Speed servo: gain of the leaky second integrator on the lost shaft angle "
              "(answers ramp loads; 0: a plain PI).", 0.0, 1000.0, dynamic=True, unit="N m/(rad s)"),
    ParamSpec("servo_angle_time", _D.angle_time, "Speed servo: leak time constant of the lost-angle "
              "integrator.", 1e-3, 1e4, dynamic=True, unit="s"),
    ParamSpec("acceleration_filter_time_constant", _D.acceleration_filter_time_constant,
              "Low-pass time constant on the measured track accelerations (gear inertia terms).", 0.0, 1.0,
              dynamic=True, unit="s"),
    ParamSpec("rigid_stiffness", _D.rigid_stiffness, "Rigid drivetrain: track-to-shaft stiffness.", 1e-3, 1e5,
              unit="N m/rad"),
    ParamSpec("rigid_damping", _D.rigid_damping, "Rigid drivetrain: track-to-shaft damping.", 0.0, 1e3,
              unit="N m s/rad"),
    ParamSpec("track_radius", _D.track_radius, "Sprocket radius D_s / 2 (predefined speeds).", 1e-3, 1.0,
              unit="m"),
    ParamSpec("design_orientation_deg", 0.0, "Predefined: orientation the bend speeds are computed for.",
              -360.0, 360.0, unit="deg"),
    ParamSpec("command_timeout", 2.0, "Wall-clock seconds without a command before the motor holds zero speed "
              "(0: never).", 0.0, 1e6, dynamic=True, unit="s"),
    ParamSpec("executor", "events", "rclpy executor: events (C++ EventsExecutor, less overhead) or "
              "single_threaded.", choices=EXECUTORS),
    ParamSpec("state_publish_divider", 2, "Publish the motor state and the gear speeds every Nth step.", 1,
              100000, dynamic=True),
)
SPEC = by_name(SPECS)


def check(name: str, value: object) -> str | None:
    """Why `value` is not allowed for parameter `name`, or None when it is (or `name` is not ours)."""
    return check_named(SPEC, name, value)


def drivetrain_params(values: dict[str, object]) -> DrivetrainParams:
    """DrivetrainParams from validated parameter values."""
    v = values
    return DrivetrainParams(
        k=float(v["k"]), j=float(v["j"]), side_gear_inertia=float(v["side_gear_inertia"]),
        ring_inertia=float(v["ring_inertia"]), output_inertia=float(v["output_inertia"]),
        input_inertia=float(v["input_inertia"]), kp=float(v["servo_kp"]), ki=float(v["servo_ki"]),
        kii=float(v["servo_kii"]), angle_time=float(v["servo_angle_time"]),
        torque_limit=float(v["motor_torque_limit"]), max_speed=float(v["max_speed"]),
        max_acceleration=float(v["max_acceleration"]),
        acceleration_filter_time_constant=float(v["acceleration_filter_time_constant"]),
        rigid_stiffness=float(v["rigid_stiffness"]), rigid_damping=float(v["rigid_damping"]),
        track_radius=float(v["track_radius"]),
        design_orientation=math.radians(float(v["design_orientation_deg"])),
    )
