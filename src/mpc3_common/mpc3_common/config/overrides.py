"""A config file with some of its keys set to other values (`module.spring.stiffness=2800`): the one place that
applies them, for the benchmarks' `--set` and the design studies' axes."""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping
from typing import Any

import yaml
from pydantic import ValidationError

from .errors import ConfigError, ConfigProblem
from .loader import read_yaml, validation_problems
from .robot import RobotConfig


def parse_override(item: str) -> tuple[str, Any]:
    """"KEY=VALUE" -> (KEY, the YAML value); ValueError without an "=" or a key."""
    key, sep, text = item.partition("=")
    if not sep or not key:
        raise ValueError(f"override {item!r}: expected KEY=VALUE")
    return key, yaml.safe_load(text)


def with_overrides(doc: Any, root: str, overrides: Mapping[str, Any], source: str) -> Any:
    """A copy of the parsed file `doc` with each dotted key under `root` set to its value (None removes an optional
    part); ConfigError(source, key, reason) for a key whose parent the file does not have."""
    out = copy.deepcopy(doc)
    for key, value in overrides.items():
        *parents, leaf = key.split(".")
        node = out.get(root) if isinstance(out, dict) else None
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        if not isinstance(node, dict):
            raise ConfigError(source, [ConfigProblem(f"{root}.{key}", "no such key in the file to set")])
        node[leaf] = value
    return out


def robot_with_overrides(path: str | os.PathLike[str], overrides: Mapping[str, Any]) -> tuple[RobotConfig, Any]:
    """The robot file at `path` with `overrides` applied: (the validated RobotConfig, the document to write out);
    ConfigError naming the file, the overrides and the key when the result does not validate."""
    source = f"{path} with " + " ".join(f"{k}={v!r}" for k, v in overrides.items()) if overrides else str(path)
    doc = with_overrides(read_yaml(path), "robot", overrides, source)
    try:
        return RobotConfig.model_validate(doc["robot"]), doc
    except ValidationError as exc:
        raise ConfigError(source, validation_problems(exc, ("robot",))) from None
