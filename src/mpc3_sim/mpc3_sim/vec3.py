"""3-vector helpers on tuples (pure Python): the per-step laws run for nine rollers every physics step, where
numpy's per-call cost would be most of the work."""

from __future__ import annotations

import math
from collections.abc import Sequence

Vec = Sequence[float]


def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def unit_in_plane(v: Vec, normal: Vec, min_length: float) -> tuple[float, float, float] | None:
    """`v` laid into the plane of the unit `normal`, normalised; None where it is shorter than `min_length`
    there (`v` along the normal has no direction in the plane)."""
    vn = dot(v, normal)
    t = (v[0] - vn * normal[0], v[1] - vn * normal[1], v[2] - vn * normal[2])
    norm = math.sqrt(dot(t, t))
    if norm < min_length:
        return None
    return (t[0] / norm, t[1] / norm, t[2] / norm)
