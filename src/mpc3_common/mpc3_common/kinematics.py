"""Theoretical track speeds of a three-track in-pipe robot (Kim et al.), pure numpy.

In a bend of centreline radius R, a track pressed on the wall at angle alpha from the bend's inner side runs on a
path of radius R - r cos(alpha) (r the contact radius); at a common angular rate about the bend's axis its speed
scales with that radius, so v_i = v (R - r cos(mu_i - theta)) / R, v the speed of the robot's centreline.
The law assumes each track touches the wall at its middle; `rigid_row_track_speeds` gives the same speeds for a
straight row of rollers, which touches with its end rollers on the outer half of the wall.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from .geometry import PipeNetwork


TRACK_SPACING = 2.0 * math.pi / 3.0  # rad between neighbouring tracks about the pipe axis


def track_angles(mu: float) -> np.ndarray:
    """(3,) angles of tracks A, B, C about the axis (rad, from n): mu, mu + 2 pi / 3, mu + 4 pi / 3."""
    return float(mu) + TRACK_SPACING * np.arange(3)


def angle_difference_deg(a: float, b: float) -> float:
    """deg, a - b wrapped to (-180, 180] (NaN if either is): how far orientation a is off orientation b."""
    d = (a - b) % 360.0
    return d - 360.0 if d > 180.0 else d


def track_path_radius(bend_radius: float, contact_radius: float, mu: float, plane: float = 0.0) -> np.ndarray:
    """(3,) radius of curvature of each track's contact path on the wall of a bend: R - r cos(mu_i - theta)."""
    if not bend_radius > 0.0:
        raise ValueError(f"bend_radius must be > 0, got {bend_radius}")
    if not contact_radius >= 0.0:
        raise ValueError(f"contact_radius must be >= 0, got {contact_radius}")
    return bend_radius - contact_radius * np.cos(track_angles(mu) - plane)


def kim_track_speeds(
    v: float, bend_radius: float, contact_radius: float, mu: float, plane: float = 0.0
) -> np.ndarray:
    """(3,) Kim et al. track speeds (m/s) in a bend: v (R - r cos(mu_i - plane)) / R."""
    return float(v) * track_path_radius(bend_radius, contact_radius, mu, plane) / bend_radius


def roller_heading(bend_radius: float, contact_radius: float, mu: float, x: float, plane: float = 0.0
                   ) -> np.ndarray:
    """(3,) rad, the heading off its module's axis that a roller `x` m ahead of the module's middle (x < 0:
    behind) needs to roll along its track's path in a bend: atan(x sin(mu_i - theta) / (R - r cos(mu_i - theta))).

    The path (radius R - r cos) turns under the track about the wall normal by sin(mu_i - theta) / (R - r cos)
    rad per metre (its geodesic curvature): zero on the inner and outer side, largest on the flanks. A rigid row of
    rollers has to skid sideways by that angle; the casters of the model steer it (docs/model.md).
    """
    alpha = track_angles(mu) - plane
    return np.arctan(float(x) * np.sin(alpha) / track_path_radius(bend_radius, contact_radius, mu, plane))


def rigid_row_contacts(bend_radius: float, pipe_radius: float, alpha: float, offsets: Sequence[float],
                       roller_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Where a straight row of spherical rollers touches the wall of a bend, its module aligned with the
    centreline tangent at the row's middle, in the radial direction at angle `alpha` from the bend's inner side
    (the body on the centreline), pushed out by its spring until its first rollers touch.

    Returns (gaps (n,) m: how far each roller stays off the wall, 0 for the touching ones; radii (n,) m: the
    distance of each roller's nearest wall point from the bend's axis). A roller centre x ahead of the middle and
    d out from the centreline lies at distance sqrt((R - d cos alpha)^2 + x^2) from the bend's axis and
    d sin alpha off its plane; it touches when its distance to the centre circle is r - a.
    """
    big_r, r, a = float(bend_radius), float(pipe_radius), float(roller_radius)
    if not (big_r > r > a > 0.0):
        raise ValueError(f"need bend_radius > pipe_radius > roller_radius > 0, got {big_r}, {r}, {a}")
    ca, sa = math.cos(alpha), math.sin(alpha)
    xs = np.asarray(offsets, dtype=float)

    def off_centre(d: float, x: np.ndarray) -> np.ndarray:  # distance of the roller centres to the centre circle
        return np.hypot(np.hypot(big_r - d * ca, x) - big_r, d * sa)

    lo, hi = 0.0, r - a      # the middle of the row (x = 0) would touch at d = r - a: none can go farther
    for _ in range(64):      # bisection: the row's largest off-centre distance grows with d
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if off_centre(mid, xs).max() <= r - a else (lo, mid)
    dist = off_centre(lo, xs)
    gaps = np.maximum((r - a) - dist, 0.0)
    rho = np.hypot(big_r - lo * ca, xs)
    # the nearest wall point lies on the line from the centre circle through the roller centre, r from the
    # circle: its distance from the bend's axis is R + (rho - R) r / dist (touching: dist + a = r)
    return gaps, big_r + (rho - big_r) * r / dist


def rigid_row_track_speeds(v: float, bend_radius: float, pipe_radius: float, mu: float, offsets: Sequence[float],
                           roller_radius: float, plane: float = 0.0, touch_tol: float = 1e-7) -> np.ndarray:
    """(3,) track speeds (m/s) of three rigid rows of spherical rollers (the paper's 3-roller simplification of a
    track) in a bend, with the robot's body on the centreline and aligned with it, no slip, and the mean of the
    three held at v: each track rolls at the wall's speed under its touching rollers, Omega times their distance
    from the bend's axis (rigid_row_contacts).

    Kim's law assumes each track touches at its middle, on the path of radius R - r cos(mu_i - theta). A straight
    row does so only on the inner (convex) half of the wall; on the outer (concave) half its end rollers touch,
    farther from the bend's axis. The difference is what the simplification itself costs against Kim
    (docs/model.md, "Kim's law and a row of three rollers").
    """
    radii = []
    for alpha in track_angles(mu) - plane:
        gaps, rho = rigid_row_contacts(bend_radius, pipe_radius, float(alpha), offsets, roller_radius)
        radii.append(rho[gaps <= touch_tol].mean())
    radii_arr = np.array(radii)
    return 3.0 * float(v) * radii_arr / radii_arr.sum()


def contact_band_error(measured: ArrayLike, kim: ArrayLike, rigid: ArrayLike) -> np.ndarray:
    """% off the contact band, per track: the band runs between Kim's law (contact at the track's middle) and the
    rigid-row law (contact under the touching rollers). A real track, its casters turning it toward Kim, rolls
    somewhere between the two, so a speed inside the band is no error; outside it, the error is the distance to
    the band's nearer edge over that edge (signed: positive above the band). NaN where an input is NaN."""
    m, a, b = (np.asarray(x, dtype=float) for x in (measured, kim, rigid))
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(m > hi, 100.0 * (m - hi) / hi, np.where(m < lo, 100.0 * (m - lo) / lo, 0.0))
    return np.where(np.isnan(m) | np.isnan(lo) | np.isnan(hi), np.nan, out)


def theoretical_track_speeds(network: PipeNetwork, s: float, mu: float, v: float,
                             rigid_row: tuple[Sequence[float], float] | None = None) -> np.ndarray:
    """(3,) theoretical track speeds at arc length s: v for all three in a straight (and beyond either end),
    Kim's law with the bend's radius and plane in a bend, and the bore there as r (network.bore_radius: the inner
    radius as the reducers leave it). mu is measured from the local frame's n. `rigid_row` = (roller offsets,
    roller radius): in a bend, rigid_row_track_speeds instead of Kim's law."""
    if 0.0 <= s <= network.length:
        sec = network.sections[network.section_index(s)]
        if sec.kind == "bend":
            r = float(network.bore_radius(s)) if network.features else network.inner_radius
            if rigid_row is not None:
                offsets, roller_radius = rigid_row
                return rigid_row_track_speeds(v, sec.radius, r, mu, offsets, roller_radius, sec.plane)
            return kim_track_speeds(v, sec.radius, r, mu, sec.plane)
    return np.full(3, float(v))


def mean_track_speed(track_speeds: np.ndarray) -> np.ndarray | float:
    """The centreline speed that three track speeds imply: their mean (over the last axis).

    Exact for Kim's law, whose three cos(mu_i - theta) terms sum to zero, so the mean of the three is v.
    """
    speeds = np.asarray(track_speeds, dtype=float)
    if speeds.shape[-1:] != (3,):
        raise ValueError(f"expected 3 track speeds on the last axis, got shape {speeds.shape}")
    mean = speeds.mean(axis=-1)
    return float(mean) if mean.ndim == 0 else mean


def robot_path_length(network: PipeNetwork, robot_length: float) -> float:
    """D_R = D_pipe - L_R: the distance the body centre travels from fully inserted to just leaving (m)."""
    if not 0.0 <= robot_length < network.length:
        raise ValueError(f"robot_length must be in [0, {network.length}) m, got {robot_length}")
    return network.length - float(robot_length)
