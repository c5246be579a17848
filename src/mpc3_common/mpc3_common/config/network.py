"""Schema of config/networks/*.yaml (the pipe network) and load_network(path), geometry checks included."""

from __future__ import annotations

import math
import os
import re
from typing import Annotated, Literal

from pydantic import Field, ValidationInfo, field_validator

from .base import Finite, Length, NonNegative, Positive, StrictModel
from .errors import ConfigError, ConfigProblem
from .loader import load_model

# Bounds that keep the geometry finite and the wall mesh buildable (a ring every 20 mm: 1 km of pipe is about
# five million triangles); far beyond any pipe network an in-pipe robot inspects in one run.
MAX_LENGTH = 1000.0          # m, of one section and of the whole network
MIN_RADIUS, MAX_RADIUS = 0.01, 10.0   # m, the pipe's inner radius
MAX_BEND_RADIUS = 1000.0     # m
MAX_COORDINATE = 1.0e6       # m, |x|, |y|, |z| of the start and the components of its direction and normal
MAX_SECTIONS = 1000

Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE, allow_inf_nan=False, strict=False)]
Vector3 = Annotated[tuple[Coordinate, Coordinate, Coordinate], Field(strict=False)]  # YAML lists are accepted
SectionLength = Annotated[Length, Field(le=MAX_LENGTH)]


def _norm(v: tuple[float, float, float]) -> float:
    return math.hypot(*v)


class StartConfig(StrictModel):
    """Pose of the centreline at s = 0: position (m), unit tangent, and the frame's normal n."""

    position: Vector3 = (0.0, 0.0, 0.0)
    direction: Vector3 = (0.0, 0.0, 1.0)
    normal: Vector3 = (1.0, 0.0, 0.0)

    @field_validator("direction")
    @classmethod
    def _unit_direction(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        n = _norm(v)
        if n < 1e-9:
            raise ValueError("direction must not be the zero vector")
        return (v[0] / n, v[1] / n, v[2] / n)

    @field_validator("normal")
    @classmethod
    def _orthogonal_normal(cls, v: tuple[float, float, float], info: ValidationInfo) -> tuple[float, float, float]:
        t = info.data.get("direction")
        if t is None:  # direction itself was invalid; that error is reported
            return v
        n_len = _norm(v)
        dot = sum(a * b for a, b in zip(v, t, strict=True))
        w = tuple(a - dot * b for a, b in zip(v, t, strict=True))
        w_len = _norm(w)
        if n_len < 1e-9 or w_len < 1e-6 * n_len:
            raise ValueError(f"normal {list(v)} must not be zero or parallel to direction {list(t)}")
        return (w[0] / w_len, w[1] / w_len, w[2] / w_len)


class StraightConfig(StrictModel):
    type: Literal["straight"]
    length: SectionLength  # m


class BendConfig(StrictModel):
    type: Literal["bend"]
    angle_deg: Annotated[Positive, Field(le=360.0)]  # turned angle
    radius: Annotated[Length, Field(le=MAX_BEND_RADIUS)]  # m, centreline radius R
    plane_deg: Finite = 0.0  # turns toward cos(plane) n + sin(plane) b


SectionConfig = Annotated[StraightConfig | BendConfig, Field(discriminator="type")]


class FrictionPatchConfig(StrictModel):
    """A strip of one section's wall, from_deg..to_deg about the axis (measured like mu), with its friction."""

    section: Annotated[int, Field(ge=0)]
    from_deg: Finite
    to_deg: Finite
    friction: NonNegative

    @field_validator("to_deg")
    @classmethod
    def _span(cls, v: float, info: ValidationInfo) -> float:
        start = info.data.get("from_deg")
        if start is not None and not start < v <= start + 360.0:
            raise ValueError(f"to_deg must be in (from_deg, from_deg + 360] = ({start}, {start + 360.0}]")
        return v


MAX_WELD_BEAD_HEIGHT = 0.006     # m, the tallest girth-weld cap the schema takes (caps run 1-6 mm)
MAX_OVALITY_RATIO = 1.3          # largest over smallest diameter; beyond it a pipe is crushed, not oval


class WeldBeadConfig(StrictModel):
    """A girth-weld bead all round the wall (wall_features.WeldBead)."""

    type: Literal["weld_bead"]
    s: NonNegative                                              # m, arc length of the crest
    height: Annotated[NonNegative, Field(le=MAX_WELD_BEAD_HEIGHT)]  # m
    width: Annotated[Length, Field(le=0.1)]                     # m, foot to foot
    name: str = ""


class DepositConfig(StrictModel):
    """A local bump on the wall (wall_features.Deposit); theta_deg measured like mu, from the frame's n."""

    type: Literal["deposit"]
    s: NonNegative                                              # m, arc length of its middle
    theta_deg: Finite
    angular_width_deg: Annotated[Positive, Field(le=360.0)]     # foot to foot
    height: Length                                              # m
    length: Annotated[Length, Field(le=MAX_LENGTH)]             # m, foot to foot
    name: str = ""


class OvalityConfig(StrictModel):
    """An out-of-round stretch (wall_features.Ovality)."""

    type: Literal["ovality"]
    s: NonNegative                                              # m, where it begins
    length: Annotated[Length, Field(le=MAX_LENGTH)]             # m
    ratio: Annotated[float, Field(ge=1.0, le=MAX_OVALITY_RATIO, allow_inf_nan=False, strict=False)]
    axis_deg: Finite = 0.0                                      # the largest diameter's direction, like mu
    transition: NonNegative = 0.05                              # m, blend in and out at both ends
    name: str = ""


class ReducerConfig(StrictModel):
    """A concentric reducer or expander (wall_features.Reducer): the bore tapers to `to_radius` over `length`."""

    type: Literal["reducer"]
    s: NonNegative                                              # m, where the taper begins
    length: Annotated[Length, Field(le=MAX_LENGTH)]             # m
    to_radius: Annotated[Length, Field(ge=MIN_RADIUS, le=MAX_RADIUS)]  # m, the bore beyond it
    name: str = ""


FeatureConfig = Annotated[WeldBeadConfig | DepositConfig | OvalityConfig | ReducerConfig,
                          Field(discriminator="type")]


class NetworkConfig(StrictModel):
    name: Annotated[str, Field(min_length=1)]
    # m, the pipe's inner radius = track contact radius r
    inner_radius: Annotated[Length, Field(ge=MIN_RADIUS, le=MAX_RADIUS)]
    start: StartConfig = StartConfig()
    sections: Annotated[list[SectionConfig], Field(min_length=1, max_length=MAX_SECTIONS)]
    friction_patches: list[FrictionPatchConfig] = Field(default_factory=list)
    features: list[FeatureConfig] = Field(default_factory=list)


ROOT_KEY = "network"

# Pydantic puts the discriminator's tag into the location (sections.1.bend.radius); the user's file has none.
_TAG_IN_KEY = re.compile(r"((?:sections|features)\[\d+\])\.(?:straight|bend|weld_bead|deposit|ovality|reducer)\b")


def feature_problems(cfg: NetworkConfig, total: float) -> list[ConfigProblem]:
    """Every feature inside the network, reducers one after another, and no bead or deposit closing more than half
    the bore (the robot's own travel is judged against the robot, where both are known: fit.feature_fit_problems)."""
    problems: list[ConfigProblem] = []
    r = cfg.inner_radius
    reducer_end = -math.inf
    for k, f in enumerate(cfg.features):
        key = f"{ROOT_KEY}.features[{k}]"
        lo, hi = ((f.s, f.s + f.length) if f.type in ("ovality", "reducer")
                  else (f.s - _extent(f) / 2.0, f.s + _extent(f) / 2.0))
        if lo < 0.0 or hi > total:
            problems.append(ConfigProblem(f"{key}.s", f"the {f.type} spans s = {lo:.4f} .. {hi:.4f} m, outside the "
                                                      f"network's 0 .. {total:.4f} m"))
        if f.type == "ovality" and 2.0 * f.transition > f.length:
            problems.append(ConfigProblem(f"{key}.transition", f"two transitions of {f.transition:g} m do not fit "
                                                               f"in the stretch's length {f.length:g} m"))
        if f.type == "reducer":
            if lo < reducer_end:
                problems.append(ConfigProblem(f"{key}.s", f"the reducer begins at s = {lo:g} m, before the one "
                                                          f"listed ahead of it ends (s = {reducer_end:g} m): list "
                                                          "reducers in order, one after another"))
            reducer_end = hi
        elif f.type != "ovality" and f.height > r / 2.0:
            problems.append(ConfigProblem(f"{key}.height", f"{f.height:g} m closes more than half the bore "
                                                           f"(inner_radius {r:g} m)"))
    return problems


def _extent(f: WeldBeadConfig | DepositConfig) -> float:
    return f.width if f.type == "weld_bead" else f.length


def network_problems(cfg: NetworkConfig) -> list[ConfigProblem]:
    """The checks a single field cannot make: bend radius > r, existing patch sections, no self-intersection."""
    problems: list[ConfigProblem] = []
    r = cfg.inner_radius
    total = sum(sec.length if sec.type == "straight" else sec.radius * math.radians(sec.angle_deg)
                for sec in cfg.sections)
    if total > MAX_LENGTH:
        problems.append(ConfigProblem(f"{ROOT_KEY}.sections",
                                      f"the network is {total:.1f} m long, more than the {MAX_LENGTH:g} m allowed"))
    for i, sec in enumerate(cfg.sections):
        if sec.type == "bend" and not sec.radius > r:
            problems.append(ConfigProblem(
                f"{ROOT_KEY}.sections[{i}].radius",
                f"bend radius {sec.radius:g} m must exceed the pipe's inner radius {r:g} m (the wall would fold)",
            ))
    for k, patch in enumerate(cfg.friction_patches):
        if patch.section >= len(cfg.sections):
            problems.append(ConfigProblem(
                f"{ROOT_KEY}.friction_patches[{k}].section",
                f"no section {patch.section}: the network has sections 0..{len(cfg.sections) - 1}",
            ))
    problems += feature_problems(cfg, total)
    if problems:
        return problems  # a folded bend makes the intersection test meaningless
    from ..geometry import PipeNetwork  # geometry imports nothing from here at run time; keep the layers apart

    network = PipeNetwork.from_config(cfg)
    for s1, s2, d in network.self_intersections():
        problems.append(ConfigProblem(
            f"{ROOT_KEY}.sections",
            f"the pipe intersects itself: the centreline at s = {s1:.3f} m (sections[{network.section_index(s1)}])"
            f" and at s = {s2:.3f} m (sections[{network.section_index(s2)}]) is {d:.3f} m apart, closer than"
            f" 2 * inner_radius = {2 * r:.3f} m",
        ))
    return problems


def load_network(path: str | os.PathLike[str]) -> NetworkConfig:
    """Read and validate a network file; every problem is a ConfigError(file, key, reason)."""
    try:
        cfg = load_model(path, NetworkConfig, ROOT_KEY)
    except ConfigError as exc:
        raise ConfigError(
            exc.file, [ConfigProblem(_TAG_IN_KEY.sub(r"\1", p.key), p.reason) for p in exc.problems]
        ) from None
    problems = network_problems(cfg)
    if problems:
        raise ConfigError(str(path), problems)
    return cfg
