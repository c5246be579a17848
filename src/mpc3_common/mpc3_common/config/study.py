"""Study files (config/studies/*.yaml): a grid of runs around one or more base scenarios, one axis per parameter a
design question sweeps (drivetrain, orientation, network, motor speed, any robot.yaml key, any differential node
parameter), repeated with small perturbations of the insertion orientation."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from .base import Finite, NonNegative, Positive, StrictModel
from .loader import load_model

MAX_RUNS = 5000                    # a study larger than this is a mistake in its file, not a plan


def _distinct(values: list[Any]) -> list[Any]:
    if len({repr(v) for v in values}) != len(values):
        raise ValueError(f"the values must be distinct, got {values}")
    return values


class StudyAxes(StrictModel):
    """The swept parameters; an axis left out keeps the base scenario's value."""

    drivetrain: Annotated[list[Literal["ood3", "rigid", "mrinspect", "predefined"]], Field(min_length=1)] | None = None
    orientation_deg: Annotated[list[Finite], Field(min_length=1)] | None = None
    network: Annotated[list[str], Field(min_length=1)] | None = None        # network files, as in a scenario
    motor_speed: Annotated[list[Finite], Field(min_length=1)] | None = None  # rad/s, a constant command
    robot: dict[str, Annotated[list[Any], Field(min_length=1)]] = Field(default_factory=dict)  # robot.yaml keys
    # differential node parameters (the gear ratios k and j, the servo gains ...), as a scenario's `differential`
    differential: dict[str, Annotated[list[Any], Field(min_length=1)]] = Field(default_factory=dict)

    @field_validator("drivetrain", "orientation_deg", "network", "motor_speed")
    @classmethod
    def _no_repeats(cls, values: list[Any] | None) -> list[Any] | None:
        return None if values is None else _distinct(values)

    @field_validator("robot")
    @classmethod
    def _robot_keys(cls, axes: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for key, values in axes.items():
            if not key or any(not part for part in key.split(".")):
                raise ValueError(f"{key!r}: a dotted key under `robot` (e.g. module.spring.stiffness)")
            _distinct(values)
        return axes

    @field_validator("differential")
    @classmethod
    def _parameter_names(cls, axes: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for name, values in axes.items():
            if not name.isidentifier():
                raise ValueError(f"{name!r}: a differential node parameter name (e.g. k)")
            _distinct(values)
        return axes

    def swept(self) -> list[tuple[str, list[Any]]]:
        """(axis name, its values) of every axis the file gives, in the order the runs are laid out (the first
        varies slowest); a robot key's axis is named robot.<key>, a node parameter's differential.<name>."""
        out = [(name, values) for name in ("drivetrain", "orientation_deg", "network", "motor_speed")
               if (values := getattr(self, name)) is not None]
        return (out + [(f"robot.{key}", values) for key, values in self.robot.items()]
                + [(f"differential.{name}", values) for name, values in self.differential.items()])


class Repeats(StrictModel):
    """Each grid point `count` times, member k inserted at mu + (k - (count - 1) / 2) orientation_step_deg."""

    count: Annotated[int, Field(ge=1, le=50, strict=True)] = 1
    orientation_step_deg: NonNegative = 0.1


class StudyStop(StrictModel):
    """Stop conditions that replace the base scenario's for every run (None: the base's)."""

    max_sim_time: Positive | None = None
    max_wall_time: Positive | None = None


ScenarioName = Annotated[str, Field(min_length=1)]   # a scenario name (config/scenarios/<name>.yaml) or file


class StudyConfig(StrictModel):
    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    # one base scenario, or a list of them: then the grid's first axis, `scenario`
    base: ScenarioName | Annotated[list[ScenarioName], Field(min_length=1)]
    axes: StudyAxes = StudyAxes()
    repeats: Repeats = Repeats()
    stop: StudyStop = StudyStop()
    # study: docs/studies/<name>.md (tables and figures per axis); results: docs/results.md, the paper comparison
    # that the default sweep writes (its runs: base scenarios of the paper sweep x drivetrains)
    report: Literal["study", "results"] = "study"

    @field_validator("base")
    @classmethod
    def _distinct_bases(cls, base: str | list[str]) -> str | list[str]:
        return base if isinstance(base, str) else _distinct(base)

    @model_validator(mode="after")
    def _not_too_large(self) -> StudyConfig:
        runs = math.prod(self.sizes().values()) * self.repeats.count
        if runs > MAX_RUNS:
            raise ValueError(f"the grid has {runs} runs, more than the {MAX_RUNS} allowed")
        return self

    @model_validator(mode="after")
    def _results_report_runs(self) -> StudyConfig:
        others = [name for name, _ in self.axes.swept() if name != "drivetrain"]
        if self.report == "results" and (others or self.repeats.count > 1):
            raise ValueError("report `results` compares one run per base scenario and drivetrain: the base "
                             "scenarios and a drivetrain axis only, no repeats (got "
                             f"{', '.join(others) or 'no other axis'}; {self.repeats.count} repeats)")
        return self

    @property
    def bases(self) -> list[str]:
        return [self.base] if isinstance(self.base, str) else list(self.base)

    def swept(self) -> list[tuple[str, list[Any]]]:
        """StudyAxes.swept, after the `scenario` axis when there are several base scenarios."""
        return ([("scenario", self.bases)] if isinstance(self.base, list) else []) + self.axes.swept()

    def sizes(self) -> dict[str, int]:
        """Values per axis, in the order the runs are laid out."""
        return {name: len(values) for name, values in self.swept()}


def study_file(text: str) -> Path:
    """A study file: a path (.yaml / .yml), or a name in config/studies/."""
    from .loader import config_dir, resolve_config_path

    p = Path(text)
    return resolve_config_path(p) if p.suffix in (".yaml", ".yml") else config_dir() / "studies" / f"{text}.yaml"


def load_study(path: str | os.PathLike[str]) -> StudyConfig:
    """Read and validate a study file (top-level key `study`)."""
    return load_model(path, StudyConfig, root_key="study")
