"""Departures of a pipe's wall from its round inner radius: girth-weld beads, deposits, ovality and reducers (pure
numpy).

Each feature gives the depth (m) by which the wall stands in from the nominal inner radius r at arc length s and
at the angle theta about the axis (rad from the frame's n, right-handed about t, as mu is measured): positive
inward. The wall's radius there is r minus the sum of the depths (`wall_radius`). The profiles are raised cosines,
smooth to the first derivative, so a roller rolls over a feature instead of striking an edge; a real bead's or
deposit's exact shape varies, and its height, width and extent are what a roller feels.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def raised_cosine(x: ArrayLike, half_width: float) -> FloatArray:
    """1 at x = 0, falling as (1 + cos(pi x / half_width)) / 2 to 0 at |x| = half_width, 0 beyond."""
    x_a = np.asarray(x, dtype=float)
    inside = np.abs(x_a) < half_width
    return np.where(inside, 0.5 * (1.0 + np.cos(math.pi * np.clip(x_a / half_width, -1.0, 1.0))), 0.0)


def grid(s: ArrayLike, theta: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """s and theta as float arrays broadcast to one shape: every feature's depth has that shape."""
    s_a, theta_a = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(theta, dtype=float))
    return s_a, theta_a


def wrap_angle(a: ArrayLike) -> FloatArray:
    """rad, wrapped to [-pi, pi)."""
    return (np.asarray(a, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class WeldBead:
    """A girth weld: an annular ridge all round the wall, `height` m at its crest at arc length `s`, `width` m
    from foot to foot."""

    s: float
    height: float
    width: float
    name: str = ""

    kind = "weld_bead"

    @property
    def span(self) -> tuple[float, float]:
        return self.s - self.width / 2.0, self.s + self.width / 2.0

    def depth(self, s: ArrayLike, theta: ArrayLike, r: float) -> FloatArray:
        s_a, _ = grid(s, theta)
        return self.height * raised_cosine(s_a - self.s, self.width / 2.0)


@dataclass(frozen=True)
class Deposit:
    """A local bump on the wall: `height` m at its top, centred at arc length `s` and angle `theta` (rad), `length`
    m long along the pipe and `angular_width` rad wide about its axis, foot to foot."""

    s: float
    theta: float
    angular_width: float
    height: float
    length: float
    name: str = ""

    kind = "deposit"

    @property
    def span(self) -> tuple[float, float]:
        return self.s - self.length / 2.0, self.s + self.length / 2.0

    def depth(self, s: ArrayLike, theta: ArrayLike, r: float) -> FloatArray:
        s_a, theta_a = grid(s, theta)
        return (self.height * raised_cosine(s_a - self.s, self.length / 2.0)
                * raised_cosine(wrap_angle(theta_a - self.theta), self.angular_width / 2.0))


@dataclass(frozen=True)
class Ovality:
    """An out-of-round stretch from arc length `s` for `length` m: the cross-section's largest over its smallest
    diameter is `ratio`, the largest along the angle `axis` (rad). r(theta) = r (1 + d cos 2 (theta - axis)) with
    (1 + d) / (1 - d) = ratio, which keeps the mean radius; it blends in and out over `transition` m at both ends."""

    s: float
    length: float
    ratio: float
    axis: float
    transition: float
    name: str = ""

    kind = "ovality"

    @property
    def span(self) -> tuple[float, float]:
        return self.s, self.s + self.length

    @property
    def deviation(self) -> float:
        """d: the radius runs from r (1 - d) to r (1 + d)."""
        return (self.ratio - 1.0) / (self.ratio + 1.0)

    def blend(self, s: ArrayLike) -> FloatArray:
        """0 outside the stretch, 1 inside it past the transitions, a raised cosine across them."""
        s_a = np.asarray(s, dtype=float)
        lo, hi = self.span
        tr = self.transition
        if tr <= 0.0:
            return ((s_a >= lo) & (s_a <= hi)).astype(float)
        rise = np.where(s_a < lo + tr, raised_cosine(s_a - (lo + tr), tr), 1.0)
        fall = np.where(s_a > hi - tr, raised_cosine(s_a - (hi - tr), tr), 1.0)
        return np.where((s_a < lo) | (s_a > hi), 0.0, rise * fall)

    def depth(self, s: ArrayLike, theta: ArrayLike, r: float) -> FloatArray:
        s_a, theta_a = grid(s, theta)
        return -r * self.deviation * np.cos(2.0 * (theta_a - self.axis)) * self.blend(s_a)


@dataclass(frozen=True)
class Reducer:
    """A concentric taper from the bore `from_radius` (m) to `to_radius` over `length` m from arc length `s`; the
    pipe keeps `to_radius` beyond it (a reducer narrows, an expander widens: to_radius > from_radius)."""

    s: float
    length: float
    from_radius: float
    to_radius: float
    name: str = ""

    kind = "reducer"

    @property
    def span(self) -> tuple[float, float]:
        return self.s, self.s + self.length

    def progress(self, s: ArrayLike) -> FloatArray:
        """0 before the taper, 1 past it, (1 - cos(pi x)) / 2 across it (x the fraction of its length)."""
        x = np.clip((np.asarray(s, dtype=float) - self.s) / self.length, 0.0, 1.0)
        return 0.5 * (1.0 - np.cos(math.pi * x))

    def depth(self, s: ArrayLike, theta: ArrayLike, r: float) -> FloatArray:
        s_a, _ = grid(s, theta)
        return (self.from_radius - self.to_radius) * self.progress(s_a)


WallFeature = WeldBead | Deposit | Ovality | Reducer


def bore_radius(features: Sequence[WallFeature], s: ArrayLike, r: float) -> FloatArray:
    """m, the pipe's round bore at arc length s: r changed by the reducers up to s (the local features, beads,
    deposits and ovality, leave it as it is)."""
    total = np.full(np.shape(np.asarray(s, dtype=float)), float(r))
    for feature in features:
        if isinstance(feature, Reducer):
            total = total - feature.depth(s, 0.0, r)
    return total


def wall_depth(features: Sequence[WallFeature], s: ArrayLike, theta: ArrayLike, r: float) -> FloatArray:
    """m, how far the wall stands in from r at (s, theta), all features summed (negative: farther out)."""
    s_a, theta_a = grid(s, theta)
    total = np.zeros(s_a.shape)
    for feature in features:
        total = total + feature.depth(s_a, theta_a, r)
    return total


def wall_radius(features: Sequence[WallFeature], s: ArrayLike, theta: ArrayLike, r: float) -> FloatArray:
    """m, the wall's distance from the centreline at (s, theta): r less the features' depth there."""
    return r - wall_depth(features, s, theta, r)


def feature_label(feature: WallFeature) -> str:
    """Its kind, its name if it has one, and where it is: "weld_bead 'joint 1' at s = 0.400 m"."""
    name = f" '{feature.name}'" if feature.name else ""
    return f"{feature.kind}{name} at s = {feature.s:.3f} m"


def min_wall_radius(feature: WallFeature, r: float) -> float:
    """m, the smallest wall radius the feature makes on its own in a bore of r (its crest, the ovality's short
    axis, or the reducer's narrower end)."""
    if isinstance(feature, Ovality):
        return r * (1.0 - feature.deviation)
    if isinstance(feature, Reducer):
        return min(feature.from_radius, feature.to_radius)
    return r - feature.height


def max_wall_radius(feature: WallFeature, r: float) -> float:
    """m, the largest wall radius the feature makes on its own in a bore of r."""
    if isinstance(feature, Ovality):
        return r * (1.0 + feature.deviation)
    if isinstance(feature, Reducer):
        return max(feature.from_radius, feature.to_radius)
    return r
