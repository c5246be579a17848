"""Whether a robot fits a pipe: the check that needs both files, made before any node or world is built."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..wall_features import Reducer
from .errors import ConfigError, ConfigProblem
from .robot import ModuleConfig, RobotConfig

if TYPE_CHECKING:
    from ..geometry import PipeNetwork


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


def reducer_fit_problems(robot: RobotConfig, network: PipeNetwork) -> list[ConfigProblem]:
    """Each reducer whose bore the modules cannot follow: narrower than their stop, or wider than their reach."""
    problems = []
    stop = robot.module.spring.max_compression
    for k, feature in enumerate(network.features):
        if isinstance(feature, Reducer):
            compression = preload_compression(robot.module, feature.to_radius)
            if not 0.0 <= compression < stop:
                problems.append(ConfigProblem(
                    f"network.features[{k}].to_radius",
                    f"the modules cannot follow the {feature.kind} to a bore of {feature.to_radius:g} m: their tracks "
                    f"reach {robot.module.extended_contact_radius:.4f} m from the axis extended, a compression of "
                    f"{compression * 1e3:.2f} mm there, allowed [0, {stop * 1e3:.1f}) mm"))
    return problems


def check_robot_fits(robot: RobotConfig, network: PipeNetwork, network_file: str, robot_file: str) -> None:
    """ConfigError(network file, key, reason naming the robot file) when the robot does not fit the pipe's inner
    radius or cannot follow one of its reducers."""
    problems = []
    problem = robot_fit_problem(robot, network.inner_radius)
    if problem is not None:
        problems.append(ConfigProblem("network.inner_radius", problem))
    problems += reducer_fit_problems(robot, network)
    if problems:
        raise ConfigError(network_file, [ConfigProblem(p.key, f"{p.reason} (robot {robot_file})") for p in problems])
