"""Schema of config/robot.yaml: the MPC-III's body, its three spring-loaded track modules and their rollers."""

from __future__ import annotations

import math
import os
from typing import Annotated, Literal

from pydantic import Field, model_validator

from .base import Length, NonNegative, Positive, StrictModel
from .loader import load_model


class BodyConfig(StrictModel):
    """The central body: a box `length` long (L_R, along the pipe axis) and `width` square across."""

    length: Length          # m, L_R = 0.200 in the paper
    width: Length           # m, side of the square cross-section
    mass: Positive          # kg


class SpringConfig(StrictModel):
    """The module's radial suspension: linear springs mounted with a pre-tension, F = F0 + k x (x = compression)."""

    stiffness: Positive          # N/m, k of the module (all its springs together)
    pretension: NonNegative      # N, F0: force at zero compression, held by the extended stop
    damping: NonNegative         # N s/m, viscous friction of the sliding linkages
    max_compression: Length      # m, the stopper (paper: 16 mm)
    tilt_damping: NonNegative    # N m s/rad, viscous friction of the front/rear asymmetric compression
    tilt_friction: NonNegative = 0.0   # N m, dry (Coulomb) friction of the tilt; 0: none


class RollerYawConfig(StrictModel):
    """A passive caster (yaw) joint per roller off the tilt pivot, about the module's radial axis through a pivot
    `trail` ahead of the roller centre. The belt couples the yaws of one track (psi_k = kappa x_k: it bends
    sideways into an arc, it never crabs); a centring spring-damper per roller stands for the belt's lateral
    bending stiffness."""

    stiffness: Positive          # N m/rad per roller
    damping: NonNegative         # N m s/rad per roller
    limit_deg: float = Field(gt=0.0, le=45.0, allow_inf_nan=False, strict=False)   # deg, +- stop
    trail: Length                # m, pivot ahead of the roller centre along the track: the sideways force steers
    fork_mass: Positive          # kg, the link between the pivot and the roller axle
    # where the sideways force acts on the caster: at the sphere's contact (which slides along the roller on a
    # wall curved along the track) or at the foot under the roller centre (every lever = trail; caster_lever.py)
    lever: Literal["contact", "foot"] = "contact"

    @property
    def limit(self) -> float:
        return math.radians(self.limit_deg)


Ratio = Annotated[float, Field(gt=0.0, le=1.0, allow_inf_nan=False, strict=False)]


class CorneringConfig(StrictModel):
    """Friction across the track limited by the roller's slip angle alpha (a rubber track's cornering stiffness):
    the limit across is friction x N x min(max_ratio, stiffness |alpha|), never below min_ratio, and follows
    alpha with the lag `time_constant` (mpc3_sim.cornering)."""

    stiffness: Positive          # 1/rad, across/along limit per rad of slip angle (C_alpha / (friction N))
    max_ratio: Ratio             # the limit across at full slip, over the friction along the track
    min_ratio: Ratio             # the limit across a roller that rolls straight
    time_constant: Positive      # s, the lag of the limit behind the slip angle
    min_speed: Positive          # m/s, slower rollers take their slip angle against this speed

    @model_validator(mode="after")
    def _ordered(self) -> CorneringConfig:
        if self.min_ratio > self.max_ratio:
            raise ValueError(f"min_ratio ({self.min_ratio}) must not exceed max_ratio ({self.max_ratio})")
        return self


class TrackConfig(StrictModel):
    """One track, simplified (as in the paper's Adams model) into a row of rollers turning together."""

    roller_count: int = Field(ge=2, le=9, strict=True)
    roller_radius: Length            # m, = D_s / 2 so roller surface speed = track speed
    roller_spacing: Length           # m, distance between neighbouring roller centres along the axis
    roller_mass: Positive            # kg, each
    roller_inertia: Positive         # kg m^2 about the axle (the track's inertia reflected to one roller)
    sprocket_radius: Length          # m, D_s / 2: track speed = omega * sprocket_radius
    sprocket_mass: Positive          # kg
    sprocket_inertia: Positive       # kg m^2 about its axle
    friction: Positive               # Coulomb coefficient of the track surface (combined with the wall's by product)
    cornering: CorneringConfig | None = None
    # the friction across the track follows each roller's slip angle; None: the fixed ratio below
    lateral_friction_ratio: Ratio | None = None
    # fixed ratio of friction across the track (along the roller axle) to friction along it (without cornering)
    middle_lateral_friction_ratio: Ratio | None = None
    # the same fixed ratio for the middle roller of an odd row (at the tilt pivot) alone; None: lateral_friction_ratio
    roller_yaw: RollerYawConfig | None = None     # None: rollers fixed in yaw (rigid row)

    @model_validator(mode="after")
    def _rollers_turn_with_the_sprocket(self) -> TrackConfig:
        if not math.isclose(self.roller_radius, self.sprocket_radius, rel_tol=1e-9):
            raise ValueError(f"roller_radius ({self.roller_radius} m) must equal sprocket_radius "
                             f"({self.sprocket_radius} m): the rollers turn 1:1 with the sprocket (the middle one "
                             "is the sprocket), so only then does the wall see the track's speed")
        return self

    @model_validator(mode="after")
    def _one_lateral_model(self) -> TrackConfig:
        if (self.cornering is None) == (self.lateral_friction_ratio is None):
            raise ValueError("give either cornering (the limit across follows the slip angle) or "
                             "lateral_friction_ratio (a fixed one), not both or neither")
        if self.middle_lateral_friction_ratio is not None:
            if self.cornering is not None:
                raise ValueError("middle_lateral_friction_ratio: a fixed ratio, only without cornering")
            if self.roller_count % 2 == 0:
                raise ValueError("middle_lateral_friction_ratio: an even row of rollers has no middle roller")
        return self

    def roller_offsets(self) -> list[float]:
        """m, positions of the roller centres along the module x axis, centred on the tilt pivot."""
        return [(k - (self.roller_count - 1) / 2.0) * self.roller_spacing for k in range(self.roller_count)]

    def rigid_row(self) -> tuple[list[float], float]:
        """(roller offsets, roller radius): the row as kinematics.rigid_row_track_speeds takes it."""
        return self.roller_offsets(), self.roller_radius

    def lateral_friction_ratios(self) -> list[float]:
        """Across/along friction ratio of each roller, rear to front, at insertion (with cornering: min_ratio,
        the ratio of a roller that rolls straight)."""
        if self.cornering is not None:
            return [self.cornering.min_ratio] * self.roller_count
        ratios = [float(self.lateral_friction_ratio)] * self.roller_count   # type: ignore[arg-type]
        if self.middle_lateral_friction_ratio is not None:
            ratios[self.roller_count // 2] = self.middle_lateral_friction_ratio
        return ratios


class ModuleConfig(StrictModel):
    """A track module on a radial prismatic joint (the springs) and a passive tilt joint (asymmetric compression)."""

    carriage_mass: Positive            # kg, the sliding part between the springs and the tilt pivot
    frame_mass: Positive               # kg, the track frame that carries the rollers
    extended_contact_radius: Length    # m, distance of the track surface from the robot axis at zero compression
    spring: SpringConfig
    track: TrackConfig

    @property
    def roller_span(self) -> float:
        """m, distance between the first and the last roller centres."""
        return (self.track.roller_count - 1) * self.track.roller_spacing

    @property
    def tilt_limit(self) -> float:
        """rad, max tilt phi: one end fully compressed (max_compression) with the other extended, over the span."""
        return math.atan2(self.spring.max_compression, self.roller_span)

    @property
    def tilt_stiffness(self) -> float:
        """N m/rad: the module's springs split between its two ends, k/2 each at +-span/2: k_tilt = k span^2 / 4."""
        return self.spring.stiffness * self.roller_span**2 / 4.0

    @property
    def mass(self) -> float:
        t = self.track
        fork = 0.0 if t.roller_yaw is None else t.roller_yaw.fork_mass
        return self.carriage_mass + self.frame_mass + t.sprocket_mass + t.roller_count * (t.roller_mass + fork)


class RobotConfig(StrictModel):
    """The whole robot; every length in m, mass in kg."""

    name: str = Field(min_length=1, strict=True)
    body: BodyConfig
    module: ModuleConfig
    wall_friction: Positive       # Coulomb coefficient of the pipe wall outside the network's friction patches

    @property
    def mass(self) -> float:
        return self.body.mass + 3 * self.module.mass

    @model_validator(mode="after")
    def _fits_together(self) -> RobotConfig:
        m, t = self.module, self.module.track
        inner = m.extended_contact_radius - m.spring.max_compression - 2 * t.roller_radius
        if inner <= 0.0:
            raise ValueError(
                "module.extended_contact_radius: the rollers (diameter 2 roller_radius) do not fit between the axis"
                f" and the fully compressed track surface ({m.extended_contact_radius - m.spring.max_compression:.4f}"
                f" m); need > {2 * t.roller_radius + m.spring.max_compression:.4f} m")
        if m.roller_span + 2 * t.roller_radius > 2.5 * self.body.length:
            raise ValueError("module.track: the roller row is far longer than the body (roller_span > 2.5 L_R)")
        if t.roller_spacing < 2 * t.roller_radius * 0.999:
            raise ValueError("module.track.roller_spacing: neighbouring rollers overlap (< 2 roller_radius)")
        return self


def load_robot(path: str | os.PathLike[str]) -> RobotConfig:
    """Read and validate config/robot.yaml (top-level key `robot`)."""
    return load_model(path, RobotConfig, root_key="robot")
