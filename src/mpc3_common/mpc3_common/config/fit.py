"""Whether a robot fits a pipe: the check that needs both files, made before any node or world is built."""

from __future__ import annotations

from .errors import ConfigError
from .robot import ModuleConfig, RobotConfig


def preload_compression(module: ModuleConfig, contact_radius: float) -> float:
    """m, compression of a module whose track touches a wall `contact_radius` from the robot axis."""
    return module.extended_contact_radius - contact_radius


def robot_fit_problem(robot: RobotConfig, inner_radius: float) -> str | None:
    """Why the robot cannot be inserted into a pipe of this inner radius, or None when it can: every module must
    be pressed onto the wall (compression >= 0) and stay short of its stop."""
    preload = preload_compression(robot.module, inner_radius)
    stop = robot.module.spring.max_compression
    if 0.0 <= preload < stop:
        return None
    return (f"the robot does not fit the pipe: its tracks reach {robot.module.extended_contact_radius:.4f} m from the"
            f" axis extended, against the inner radius {inner_radius:g} m: a compression of {preload * 1e3:.2f} mm,"
            f" allowed [0, {stop * 1e3:.1f}) mm")


def check_robot_fits(robot: RobotConfig, inner_radius: float, network_file: str, robot_file: str) -> None:
    """ConfigError(network file, network.inner_radius, reason naming the robot file) when the robot does not fit."""
    problem = robot_fit_problem(robot, inner_radius)
    if problem is not None:
        raise ConfigError.single(network_file, "network.inner_radius", f"{problem} (robot {robot_file})")
