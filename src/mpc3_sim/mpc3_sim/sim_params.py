"""The simulator node's parameters: one table (type, default, description, range, changeable at run time),
their ParameterDescriptors, and the validation used both at start-up and by the on-set-parameters callback.

Pure apart from the rcl_interfaces message types (no rclpy).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from mpc3_common.executors import EXECUTORS
from mpc3_common.param_table import ParamSpec, by_name, check_all, check_named

from .lockstep import substeps_per_control

MODES = ("lockstep", "realtime")
AT_END = ("hold", "pause", "continue", "shutdown")


SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("robot_config", "robot.yaml",
              "Robot config file (absolute, relative to the cwd, or to share/mpc3_common/config)."),
    ParamSpec("network_config", "networks/paper.yaml",
              "Pipe network config file (absolute, relative to the cwd, or to share/mpc3_common/config)."),
    ParamSpec("orientation_deg", 0.0,
              "Orientation mu of track A about the pipe axis at insertion, measured from the start normal (deg).",
              0.0, 360.0, high_open=True, unit="deg"),
    ParamSpec("mode", "lockstep",
              "lockstep: wait for the torque reply of every control step; realtime: paced by the wall clock.",
              choices=MODES),
    ParamSpec("physics_rate_hz", 240.0, "Physics step rate (Hz); one physics step is 1/rate s of sim time.",
              10.0, 10000.0, unit="Hz"),
    ParamSpec("control_rate_hz", 30.0,
              "Rate of /clock, /joint_states and torque commands (Hz); must divide physics_rate_hz.",
              1.0, 10000.0, unit="Hz"),
    ParamSpec("solver_iterations", 80, "PyBullet constraint solver iterations per physics step.", 1, 1000),
    ParamSpec("solver_residual_threshold", 1e-6,
              "The solver stops iterating once its residual falls below this (Bullet's solverResidualThreshold).",
              1e-12, 1.0),
    ParamSpec("contact_processing_threshold", 3e-5,
              "Contact points of the robot farther than this from the wall stay out of the solver (m).",
              0.0, 1.0, unit="m"),
    ParamSpec("real_time_factor", 1.0, "realtime mode: sim seconds per wall second.", 0.01, 100.0,
              dynamic=True),
    ParamSpec("executor", "events", "rclpy executor: events (C++ EventsExecutor, less overhead per step) or "
              "single_threaded (read-only at run time)", choices=EXECUTORS),
    ParamSpec("torque_timeout", 0.25,
              "Wall-clock seconds: lockstep waits this long for a step's torque reply before stepping limp; "
              "realtime holds torques this long before going limp.", 0.001, 60.0, dynamic=True, unit="s"),
    ParamSpec("state_publish_rate_hz", 30.0,
              "Rate of /odom, contacts and /mpc3/progress in sim time (Hz); at most the control rate.",
              0.0, 10000.0, unit="Hz"),
    ParamSpec("marker_rate_hz", 10.0, "Rate of /mpc3/robot_markers in sim time (Hz); 0 turns them off.",
              0.0, 1000.0, dynamic=True, unit="Hz"),
    ParamSpec("max_track_torque", 5.0, "Commanded track torques are clamped to +-this (N m).", 0.0, 1000.0,
              dynamic=True, unit="N m"),
    ParamSpec("at_end", "hold",
              "What happens once the body has left the pipe (past the far end, or backing out past the near end): "
              "hold (the body is held at the exit, the clock runs on at real time, the tracks are free and "
              "unpowered), pause (the clock stops, as ~/pause), "
              "continue (nothing: the robot rolls or falls on), shutdown (the node exits 0).", choices=AT_END),
    ParamSpec("start_paused", False, "Start paused; call ~/resume to run."),
)
SPEC_BY_NAME: dict[str, ParamSpec] = by_name(SPECS)
# the parameters that are world.WorldSettings fields, under the same names
WORLD_SETTINGS = ("physics_rate_hz", "solver_iterations", "solver_residual_threshold",
                  "contact_processing_threshold")


def world_settings_values(values: Mapping[str, object]) -> dict[str, object]:
    """The WorldSettings keyword arguments among parameter `values` (missing ones: the parameter defaults)."""
    return {name: SPEC_BY_NAME[name].typed(values.get(name, SPEC_BY_NAME[name].default)) for name in WORLD_SETTINGS}


def check_value(name: str, value: object) -> str | None:
    return check_named(SPEC_BY_NAME, name, value)


def check_together(values: Mapping[str, object]) -> list[tuple[str, str]]:
    """Constraints between parameters: (parameter, reason) for each broken one."""
    problems: list[tuple[str, str]] = []
    physics = float(values["physics_rate_hz"])  # type: ignore[arg-type]
    control = float(values["control_rate_hz"])  # type: ignore[arg-type]
    if substeps_per_control(physics, control) is None:
        problems.append(("control_rate_hz", f"{control:g} Hz does not divide physics_rate_hz {physics:g} Hz "
                                            "(physics/control must be a whole number >= 1)"))
    state = float(values["state_publish_rate_hz"])  # type: ignore[arg-type]
    if state > control:
        problems.append(("state_publish_rate_hz", f"{state:g} Hz is above control_rate_hz {control:g} Hz"))
    return problems


@dataclass(frozen=True)
class SimParams:
    """The parameter values the node runs with (validated)."""

    robot_config: str
    network_config: str
    orientation_deg: float
    mode: str
    physics_rate_hz: float
    control_rate_hz: float
    solver_iterations: int
    solver_residual_threshold: float
    contact_processing_threshold: float
    real_time_factor: float
    torque_timeout: float
    state_publish_rate_hz: float
    marker_rate_hz: float
    max_track_torque: float
    at_end: str
    start_paused: bool
    executor: str

    @property
    def substeps(self) -> int:
        n = substeps_per_control(self.physics_rate_hz, self.control_rate_hz)
        assert n is not None, "validated by check_together"
        return n


def validate(values: Mapping[str, object]) -> tuple[SimParams | None, list[tuple[str, str]]]:
    """SimParams from a complete name -> value mapping, or the (parameter, reason) problems."""
    problems = check_all(SPEC_BY_NAME, values)
    if problems:
        return None, problems
    problems = check_together(values)
    if problems:
        return None, problems
    kwargs = {spec.name: spec.typed(values[spec.name]) for spec in SPECS}
    return SimParams(**kwargs), []  # type: ignore[arg-type]
