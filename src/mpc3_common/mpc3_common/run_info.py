"""The facts of a run, each published once by the node that owns it (latched std_msgs/String, JSON) and read by
every other node, the recorder and the analysis: the sim owns the network, the robot and the orientation, the
differential owns the drivetrain. A by-hand run therefore sets each value once, on its owner."""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Any

from . import interfaces as api
from .config import load_network, resolve_config_path
from .config.errors import ConfigError


class RunInfoError(ValueError):
    """A run-info message that cannot be used; str() names the topic and the reason."""


def _load(text: str, topic: str) -> dict[str, Any]:
    try:
        data = json.loads(text)
    except (TypeError, ValueError) as exc:
        raise RunInfoError(f"{topic}: not JSON ({exc})") from None
    if not isinstance(data, dict):
        raise RunInfoError(f"{topic}: expected a JSON object")
    return data


@dataclass(frozen=True)
class SimRunInfo:
    """What the sim runs: the network (its resolved file and its contents), the robot file, the orientation mu."""

    network_config: str
    robot_config: str
    orientation_deg: float
    network: dict[str, Any]

    @classmethod
    def from_files(cls, network_config: str | os.PathLike[str], robot_config: str | os.PathLike[str],
                   orientation_deg: float) -> SimRunInfo:
        """ConfigError when the network file is broken."""
        net_path = resolve_config_path(network_config)
        cfg = load_network(net_path)
        return cls(str(net_path.resolve()), str(resolve_config_path(robot_config).resolve()), float(orientation_deg),
                   cfg.model_dump(mode="json"))

    def to_json(self) -> str:
        return json.dumps({api.RUN_INFO_NETWORK_CONFIG: self.network_config,
                           api.RUN_INFO_ROBOT_CONFIG: self.robot_config,
                           api.RUN_INFO_ORIENTATION_DEG: self.orientation_deg,
                           api.RUN_INFO_NETWORK: self.network}, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> SimRunInfo:
        data = _load(text, api.SIM_RUN_INFO)
        try:
            mu = float(data[api.RUN_INFO_ORIENTATION_DEG])
            info = cls(str(data[api.RUN_INFO_NETWORK_CONFIG]), str(data[api.RUN_INFO_ROBOT_CONFIG]), mu,
                       dict(data[api.RUN_INFO_NETWORK]))
        except KeyError as exc:
            raise RunInfoError(f"{api.SIM_RUN_INFO}: missing key {exc}") from None
        except (TypeError, ValueError) as exc:
            raise RunInfoError(f"{api.SIM_RUN_INFO}: {exc}") from None
        if not math.isfinite(mu):
            raise RunInfoError(f"{api.SIM_RUN_INFO}: {api.RUN_INFO_ORIENTATION_DEG} is not finite")
        return info

    def pipe_network(self) -> Any:
        """The PipeNetwork the sim runs in (RunInfoError when the contents do not validate)."""
        from .config.network import NetworkConfig, network_problems
        from .geometry import PipeNetwork

        try:
            cfg = NetworkConfig.model_validate(self.network)
        except ValueError as exc:
            raise RunInfoError(f"{api.SIM_RUN_INFO}: network: {str(exc).splitlines()[0]}") from None
        problems = network_problems(cfg)
        if problems:
            raise RunInfoError(f"{api.SIM_RUN_INFO}: network: {ConfigError(self.network_config, problems)}")
        return PipeNetwork.from_config(cfg)


@dataclass(frozen=True)
class DifferentialRunInfo:
    """What the differential runs: the drivetrain and its gear ratios k (the worm) and j (None: a message of a
    bag recorded before they were published)."""

    drivetrain: str
    k: float | None = None
    j: float | None = None

    def to_json(self) -> str:
        return json.dumps({api.RUN_INFO_DRIVETRAIN: self.drivetrain, api.RUN_INFO_K: self.k, api.RUN_INFO_J: self.j},
                          sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> DifferentialRunInfo:
        data = _load(text, api.DIFFERENTIAL_RUN_INFO)
        name = data.get(api.RUN_INFO_DRIVETRAIN)
        if name not in api.DRIVETRAINS:
            raise RunInfoError(f"{api.DIFFERENTIAL_RUN_INFO}: drivetrain {name!r} is not one of "
                               f"{', '.join(api.DRIVETRAINS)}")
        ratios = []
        for key in (api.RUN_INFO_K, api.RUN_INFO_J):
            value = data.get(key)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)
                                      or not math.isfinite(value) or value <= 0.0):
                raise RunInfoError(f"{api.DIFFERENTIAL_RUN_INFO}: {key} {value!r} is not a positive number")
            ratios.append(None if value is None else float(value))
        return cls(str(name), *ratios)
