"""The pipe network's centreline: a chain of straight sections and circular bends (pure numpy).

Conventions (docs/configuration.md, "Conventions"): every centreline point has a parallel-transported
frame (t, n, b), b = t x n. A straight keeps the frame; a bend of radius R, angle phi and plane theta turns toward
d = cos(theta) n + sin(theta) b, with its centre of curvature at p + R d, and rotates the frame about its own axis
t x d. Angles about the axis (track orientation mu, wall angles) are measured from n, right-handed about t.
The wall is round at inner_radius except where a wall feature (wall_features) stands in from it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .wall_features import Deposit, Ovality, Reducer, WallFeature, WeldBead, bore_radius, wall_radius

if TYPE_CHECKING:
    from .config.network import FeatureConfig, NetworkConfig

_EPS = 1e-12


@dataclass(frozen=True)
class Frame:
    """A centreline point and its frame: unit tangent t, normal n, binormal b = t x n (world frame)."""

    position: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray
    binormal: np.ndarray

    def rotation(self) -> np.ndarray:
        """3x3 matrix whose columns are t, n, b (maps frame coordinates to world coordinates)."""
        return np.column_stack((self.tangent, self.normal, self.binormal))

    def radial(self, angle: float) -> np.ndarray:
        """Unit vector in the cross-section plane at `angle` from n, right-handed about t."""
        return math.cos(angle) * self.normal + math.sin(angle) * self.binormal

    def advanced(self, distance: float) -> Frame:
        """The same frame moved `distance` along its tangent (the straight-line law)."""
        return Frame(self.position + distance * self.tangent, self.tangent, self.normal, self.binormal)


@dataclass(frozen=True)
class Projection:
    """Nearest centreline point of a query point: arc length s, distance to it, its section and frame."""

    s: float
    distance: float
    section_index: int
    frame: Frame


@dataclass(frozen=True)
class FrictionPatch:
    """A strip of the wall of one section with its own friction coefficient; angles in rad, measured like mu."""

    section: int
    from_angle: float
    to_angle: float
    friction: float

    def contains(self, angle: float) -> bool:
        """Whether the wall angle `angle` (rad, any branch) lies in [from_angle, to_angle] modulo 2 pi."""
        span = self.to_angle - self.from_angle
        if span >= 2.0 * math.pi:
            return True
        return (angle - self.from_angle) % (2.0 * math.pi) <= span


@dataclass(frozen=True)
class StraightSection:
    """A straight pipe of `length` m starting at arc length `s_start` with frame `start`."""

    index: int
    s_start: float
    length: float
    start: Frame
    kind: str = field(default="straight", init=False)

    @property
    def s_end(self) -> float:
        return self.s_start + self.length

    def frame_at_local(self, u: float) -> Frame:
        """Frame at distance u from the section's start (u outside [0, length] extrapolates the line)."""
        return self.start.advanced(u)

    @cached_property
    def end(self) -> Frame:
        return self.frame_at_local(self.length)

    def nearest_local(self, point: np.ndarray) -> tuple[float, float]:
        """(u, distance) of the nearest point of the segment to `point`: the clamped foot of the perpendicular."""
        u = float(np.clip(np.dot(point - self.start.position, self.start.tangent), 0.0, self.length))
        return u, float(np.linalg.norm(point - (self.start.position + u * self.start.tangent)))


@dataclass(frozen=True)
class BendSection:
    """A circular bend: centreline radius `radius` m, turned `angle` rad toward d = cos(plane) n + sin(plane) b."""

    index: int
    s_start: float
    length: float
    start: Frame
    radius: float
    angle: float
    plane: float
    kind: str = field(default="bend", init=False)

    @property
    def s_end(self) -> float:
        return self.s_start + self.length

    @cached_property
    def inner(self) -> np.ndarray:
        """d: unit vector from the start point toward the centre of curvature (the bend's inner side)."""
        return self.start.radial(self.plane)

    @cached_property
    def centre(self) -> np.ndarray:
        return self.start.position + self.radius * self.inner

    @cached_property
    def axis(self) -> np.ndarray:
        """Unit axis t x d of the bend's circle; the frame rotates about it by u / R."""
        return np.cross(self.start.tangent, self.inner)

    @cached_property
    def _axis_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """K and K^2 (K the cross-product matrix of the axis) and the start frame as columns t, n, b."""
        x, y, z = self.axis
        k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        return k, k @ k, self.start.rotation()

    def frame_at_local(self, u: float) -> Frame:
        """Frame at arc length u from the bend's start, u in [0, length]: the start frame rotated about the axis
        by u / R (Rodrigues: I + sin K + (1 - cos) K^2), i.e. parallel transport along the circle."""
        phi = u / self.radius
        c, s = math.cos(phi), math.sin(phi)
        k, k2, start = self._axis_matrices
        m = (np.eye(3) + s * k + (1.0 - c) * k2) @ start
        position = self.centre + self.radius * (s * self.start.tangent - c * self.inner)
        return Frame(position, m[:, 0], m[:, 1], m[:, 2])

    @cached_property
    def end(self) -> Frame:
        return self.frame_at_local(self.length)

    def nearest_local(self, point: np.ndarray) -> tuple[float, float]:
        """(u, distance) of the nearest arc point: the point's angle about the axis, else the nearer end.

        The distance to a circle point grows with its angular distance from the query's own angle, so the arc's
        minimum is at that angle when it lies on the arc and otherwise at one of the two ends. A point on the
        circle's axis is equidistant from the whole arc; the start is returned.
        """
        w = point - self.centre
        axis = self.axis
        height = float(np.dot(w, axis))
        in_plane = w - height * axis
        phi = math.atan2(float(np.dot(in_plane, self.start.tangent)), float(np.dot(in_plane, -self.inner)))
        phi %= 2.0 * math.pi
        if phi <= self.angle + _EPS:
            rho = float(np.linalg.norm(in_plane))
            return min(phi, self.angle) * self.radius, math.hypot(rho - self.radius, height)
        d_start = float(np.linalg.norm(point - self.start.position))
        d_end = float(np.linalg.norm(point - self.end.position))
        return (0.0, d_start) if d_start <= d_end else (self.length, d_end)


Section = StraightSection | BendSection


def _unit(v: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    norm = float(np.linalg.norm(a))
    if a.shape != (3,) or not math.isfinite(norm) or norm < _EPS:
        raise ValueError(f"{what} must be a finite non-zero 3-vector, got {v!r}")
    return a / norm


def start_frame(position: Sequence[float], direction: Sequence[float], normal: Sequence[float]) -> Frame:
    """The frame at s = 0: t = direction normalised, n = normal made orthogonal to t (Gram-Schmidt), b = t x n."""
    t = _unit(direction, "direction")
    n_raw = np.asarray(normal, dtype=float) - float(np.dot(normal, t)) * t
    n = _unit(n_raw, "normal (its part orthogonal to direction)")
    return Frame(np.asarray(position, dtype=float), t, n, np.cross(t, n))


def _features(configs: Sequence[FeatureConfig], inner_radius: float) -> list[WallFeature]:
    """The wall features of a network file; each reducer starts from the bore the reducers before it left."""
    out: list[WallFeature] = []
    bore = inner_radius
    for cfg in configs:
        if cfg.type == "weld_bead":
            out.append(WeldBead(cfg.s, cfg.height, cfg.width, cfg.name))
        elif cfg.type == "deposit":
            out.append(Deposit(cfg.s, math.radians(cfg.theta_deg), math.radians(cfg.angular_width_deg), cfg.height,
                               cfg.length, cfg.name))
        elif cfg.type == "ovality":
            out.append(Ovality(cfg.s, cfg.length, cfg.ratio, math.radians(cfg.axis_deg), cfg.transition, cfg.name))
        else:
            out.append(Reducer(cfg.s, cfg.length, bore, cfg.to_radius, cfg.name))
            bore = cfg.to_radius
    return out


class PipeNetwork:
    """A chain of sections joined with continuous position and frame; s is the arc length from the start."""

    def __init__(
        self,
        inner_radius: float,
        start: Frame,
        sections: Sequence[tuple[str, dict[str, float]]],
        friction_patches: Sequence[FrictionPatch] = (),
        name: str = "",
        features: Sequence[WallFeature] = (),
    ):
        """Build from `(kind, params)` pairs: ("straight", {length}) or ("bend", {radius, angle, plane})."""
        if not sections:
            raise ValueError("a pipe network needs at least one section")
        if not inner_radius > 0.0:
            raise ValueError(f"inner_radius must be > 0, got {inner_radius}")
        self.name = name
        self.inner_radius = float(inner_radius)
        built: list[Section] = []
        frame, s = start, 0.0
        for i, (kind, p) in enumerate(sections):
            sec: Section
            if kind == "straight":
                sec = StraightSection(i, s, float(p["length"]), frame)
            elif kind == "bend":
                radius, angle = float(p["radius"]), float(p["angle"])
                sec = BendSection(i, s, radius * angle, frame, radius, angle, float(p.get("plane", 0.0)))
            else:
                raise ValueError(f"section {i}: unknown kind {kind!r}")
            if not sec.length > 0.0:
                raise ValueError(f"section {i}: length must be > 0")
            built.append(sec)
            frame, s = sec.end, s + sec.length
        self.sections: list[Section] = built
        self.section_starts = np.array([sec.s_start for sec in built])
        self.length = float(s)
        self.friction_patches: list[FrictionPatch] = list(friction_patches)
        self.features: list[WallFeature] = list(features)

    @classmethod
    def from_config(cls, cfg: NetworkConfig) -> PipeNetwork:
        sections: list[tuple[str, dict[str, float]]] = []
        for sec in cfg.sections:
            if sec.type == "straight":
                sections.append(("straight", {"length": sec.length}))
            else:
                sections.append(
                    ("bend", {"radius": sec.radius, "angle": math.radians(sec.angle_deg),
                              "plane": math.radians(sec.plane_deg)})
                )
        patches = [
            FrictionPatch(p.section, math.radians(p.from_deg), math.radians(p.to_deg), p.friction)
            for p in cfg.friction_patches
        ]
        start = start_frame(cfg.start.position, cfg.start.direction, cfg.start.normal)
        return cls(cfg.inner_radius, start, sections, patches, cfg.name, _features(cfg.features, cfg.inner_radius))

    @property
    def start(self) -> Frame:
        return self.sections[0].start

    @cached_property
    def end(self) -> Frame:
        return self.sections[-1].end

    def section_index(self, s: float) -> int:
        """Index of the section containing s; a boundary belongs to the section it starts; clamped outside."""
        i = int(np.searchsorted(self.section_starts, s, side="right")) - 1
        return min(max(i, 0), len(self.sections) - 1)

    def frame_at(self, s: float) -> Frame:
        """Frame at arc length s; before 0 and beyond `length` the end frames are extended along straight lines."""
        if s < 0.0:
            return self.start.advanced(s)
        if s > self.length:
            return self.end.advanced(s - self.length)
        sec = self.sections[self.section_index(s)]
        return sec.frame_at_local(min(s - sec.s_start, sec.length))

    def project(self, point: Sequence[float] | np.ndarray) -> Projection:
        """Nearest point of the centreline, extended by straight lines before 0 and beyond `length`.

        Exact per section (segment: clamped perpendicular foot; arc: angle about the circle's axis); the global
        minimum wins, ties go to the smaller s. An extension is taken only where it is nearer and the network's
        own nearest point is that end or lies farther than inner_radius away: a point inside the pipe stays on
        the pipe even where an extension line passes through it (the paper's last leg, extended, crosses the
        first one).
        """
        q = np.asarray(point, dtype=float)
        best_s, best_d = 0.0, math.inf
        for sec in self.sections:
            u, d = sec.nearest_local(q)
            if d < best_d - _EPS:
                best_s, best_d = sec.s_start + u, d
        inside = best_d <= self.inner_radius
        before = float(np.dot(q - self.start.position, self.start.tangent))
        if before < 0.0 and (best_s <= _EPS or not inside):
            d = float(np.linalg.norm(q - self.start.advanced(before).position))
            if d < best_d - _EPS:
                best_s, best_d = before, d
        beyond = float(np.dot(q - self.end.position, self.end.tangent))
        if beyond > 0.0 and (best_s >= self.length - _EPS or not inside):
            d = float(np.linalg.norm(q - self.end.advanced(beyond).position))
            if d < best_d - _EPS:
                best_s, best_d = self.length + beyond, d
        return Projection(best_s, best_d, self.section_index(best_s), self.frame_at(best_s))

    def sample(self, step: float) -> np.ndarray:
        """Arc lengths from 0 to `length`, every section boundary included, no gap wider than `step`."""
        if not step > 0.0:
            raise ValueError(f"step must be > 0, got {step}")
        parts = [
            sec.s_start + np.linspace(0.0, sec.length, max(1, math.ceil(sec.length / step - 1e-9)) + 1)[:-1]
            for sec in self.sections
        ]
        return np.concatenate([*parts, [self.length]])

    def positions(self, s_values: Sequence[float] | np.ndarray) -> np.ndarray:
        """(N, 3) centreline points at the given arc lengths."""
        return np.array([self.frame_at(float(s)).position for s in s_values]).reshape(-1, 3)

    def wall_direction(self, s: float, angle: float) -> np.ndarray:
        """Unit radial vector from the axis toward the wall at `angle` (from n, right-handed about t)."""
        return self.frame_at(s).radial(angle)

    def wall_point(self, s: float, angle: float) -> np.ndarray:
        """Point of the inner wall at arc length s and `angle` about the axis."""
        frame = self.frame_at(s)
        return frame.position + self.inner_radius * frame.radial(angle)

    def wall_radius(self, s: ArrayLike, angle: ArrayLike) -> np.ndarray:
        """m, the wall's distance from the centreline at arc length(s) s and angle(s) about the axis: the inner
        radius less the wall features' depth there (wall_features)."""
        return wall_radius(self.features, s, angle, self.inner_radius)

    def bore_radius(self, s: ArrayLike) -> np.ndarray:
        """m, the round bore at arc length(s) s: the inner radius as the reducers up to s leave it (the contact
        radius r of Kim's law)."""
        return bore_radius(self.features, s, self.inner_radius)

    def features_near(self, s: float, reach: float) -> list[WallFeature]:
        """The wall features whose extent along the pipe comes within `reach` m of arc length s."""
        return [f for f in self.features if f.span[0] - reach <= s <= f.span[1] + reach]

    def friction_at(self, s: float, angle: float) -> float | None:
        """Friction coefficient of the patch covering the wall at (s, angle), or None (the default wall)."""
        i = self.section_index(s)
        if s < 0.0 or s > self.length:
            return None
        for patch in self.friction_patches:
            if patch.section == i and patch.contains(angle):
                return patch.friction
        return None

    def self_intersections(self, step: float | None = None) -> list[tuple[float, float, float]]:
        """Pairs (s1, s2, distance) of non-neighbouring centreline points closer than 2 r: a tube fold.

        Criterion (conservative, see docs/configuration.md): with every bend radius R > r,
        Schur's comparison theorem bounds the chord of any arc of length l <= pi R by the circle's,
        2 R sin(l / 2R), which is >= 2 r once l >= pi r. So points closer than pi r along the path are the
        tube's own neighbourhood, and two points farther apart along it but closer than 2 r in space mean the
        balls of radius r about them overlap: the pipe folds onto itself. Sampled every `step` (default r / 16);
        overlaps deeper than `step` are always
        found. At most one pair per section pair is reported (its closest).
        """
        r = self.inner_radius
        h = step if step is not None else r / 16.0
        s = self.sample(h)
        p = self.positions(s)
        idx = np.array([self.section_index(x) for x in s])
        found: dict[tuple[int, int], tuple[float, float, float]] = {}
        # Only points in the same or a neighbouring cube of side 2 r can be closer than 2 r: compare those blocks
        # (linear in the number of points, where all pairs would be quadratic).
        cells = np.floor(p / (2.0 * r)).astype(np.int64)
        keys, inverse = np.unique(cells, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        members = np.split(np.argsort(inverse, kind="stable"), np.cumsum(np.bincount(inverse))[:-1])
        where = {tuple(k): m for k, m in zip(keys.tolist(), members, strict=True)}
        offsets = [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)]
        for key, a in where.items():
            for dx, dy, dz in offsets:
                b = where.get((key[0] + dx, key[1] + dy, key[2] + dz))
                if b is None:
                    continue
                dist = np.linalg.norm(p[a][:, None, :] - p[b][None, :, :], axis=2)
                keep = (a[:, None] < b[None, :]) & (np.abs(s[a][:, None] - s[b][None, :]) > math.pi * r) \
                    & (dist < 2.0 * r * (1.0 - 1e-9))
                for i, j in np.argwhere(keep):
                    ia, jb = int(a[i]), int(b[j])
                    pair, d = (int(idx[ia]), int(idx[jb])), float(dist[i, j])
                    if pair not in found or d < found[pair][2]:
                        found[pair] = (float(s[ia]), float(s[jb]), d)
        return sorted(found.values())
