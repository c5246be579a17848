"""Scenario files (config/scenarios/*.yaml): what to run, with which drivetrain and motor profile, and when to stop."""

from __future__ import annotations

import itertools
import math
import os
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from .base import Length, NonNegative, Positive, StrictModel
from .loader import load_model

RPM = 2.0 * math.pi / 60.0  # rad/s per rpm


class ConstantProfile(StrictModel):
    """omega(t) = speed for t >= start_time, 0 before."""

    kind: Literal["constant"]
    speed: Annotated[float, Field(allow_inf_nan=False, strict=False)]  # rad/s, input shaft
    start_time: NonNegative = 0.0


class RampProfile(StrictModel):
    """omega(t) rises linearly from 0 at start_time to `speed` at start_time + ramp_time, then holds."""

    kind: Literal["ramp"]
    speed: Annotated[float, Field(allow_inf_nan=False, strict=False)]
    ramp_time: Positive
    start_time: NonNegative = 0.0


class StepPoint(StrictModel):
    time: NonNegative  # s, sim time
    speed: Annotated[float, Field(allow_inf_nan=False, strict=False)]  # rad/s


class StepsProfile(StrictModel):
    """Piecewise constant: the speed of the last point whose time has passed (0 before the first)."""

    kind: Literal["steps"]
    points: list[StepPoint] = Field(min_length=1)

    @field_validator("points")
    @classmethod
    def _increasing(cls, points: list[StepPoint]) -> list[StepPoint]:
        times = [p.time for p in points]
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise ValueError(f"step times must increase strictly, got {times}")
        return points


MotorProfile = Annotated[ConstantProfile | RampProfile | StepsProfile, Field(discriminator="kind")]


def profile_speed(profile: ConstantProfile | RampProfile | StepsProfile, t: float) -> float:
    """Input shaft speed setpoint (rad/s) of a motor profile at sim time t (s)."""
    if isinstance(profile, ConstantProfile):
        return profile.speed if t >= profile.start_time else 0.0
    if isinstance(profile, RampProfile):
        x = (t - profile.start_time) / profile.ramp_time
        return profile.speed * min(max(x, 0.0), 1.0)
    speed = 0.0
    for point in profile.points:
        if t >= point.time:
            speed = point.speed
    return speed


class SimSettings(StrictModel):
    """Sim node parameters the scenario sets; one left out keeps the node's own default (mpc3_sim.sim_params)."""

    mode: Literal["lockstep", "realtime"] | None = None
    physics_rate_hz: Positive | None = None
    control_rate_hz: Positive | None = None
    real_time_factor: Positive | None = None
    torque_timeout: Positive | None = None   # s of wall time; None: the runner's LOCKSTEP_TORQUE_TIMEOUT

    @model_validator(mode="after")
    def _rates_divide(self) -> SimSettings:
        if self.physics_rate_hz is None or self.control_rate_hz is None:
            return self               # the node checks its own pair (sim_params.check_together)
        ratio = self.physics_rate_hz / self.control_rate_hz
        if ratio < 1.0 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"control_rate_hz {self.control_rate_hz} must divide physics_rate_hz {self.physics_rate_hz}"
            )
        return self

    def node_parameters(self) -> dict[str, object]:
        """The sim node parameters this scenario sets."""
        return {k: v for k, v in self.model_dump().items() if v is not None}


class StopConditions(StrictModel):
    at_end: bool = True               # stop when the robot's body has left the network (either end)
    max_sim_time: Positive = 120.0    # s of sim time
    stall_time: Positive = 5.0        # s of sim time without `stall_distance` of progress -> stalled
    stall_distance: Length = 0.005    # m
    max_wall_time: Positive = 900.0   # s, a hung run fails rather than blocking a sweep


NodeValue = bool | int | float | str    # a ROS parameter value


class ScenarioConfig(StrictModel):
    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    network: str = "networks/paper.yaml"   # resolved against config/ (resolve_config_path)
    robot: str = "robot.yaml"
    orientation_deg: Annotated[float, Field(ge=0.0, lt=360.0, allow_inf_nan=False, strict=False)] = 0.0
    drivetrain: Literal["ood3", "rigid", "mrinspect", "predefined"] = "ood3"
    design_orientation_deg: Annotated[float, Field(ge=0.0, lt=360.0, allow_inf_nan=False, strict=False)] = 0.0
    motor: MotorProfile
    sim: SimSettings = SimSettings()
    # differential node parameters (name -> value) set over the node's defaults, e.g. the gear ratios k and j;
    # checked against the node's parameter table by the runner (drivetrain and design_orientation_deg: the keys
    # above)
    differential: dict[str, NodeValue] = Field(default_factory=dict)
    stop: StopConditions = StopConditions()
    storage: Literal["mcap", "sqlite3"] = "mcap"


def load_scenario(path: str | os.PathLike[str]) -> ScenarioConfig:
    """Read and validate a scenario file (top-level key `scenario`)."""
    return load_model(path, ScenarioConfig, root_key="scenario")
