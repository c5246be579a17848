"""Theoretical track speeds of a three-track in-pipe robot (Kim et al.), pure numpy.

In a bend of centreline radius R, a track pressed on the wall at angle alpha from the bend's inner side runs on a
path of radius R - r cos(alpha) (r the contact radius); at a common angular rate about the bend's axis its speed
scales with that radius, so v_i = v (R - r cos(mu_i - theta)) / R, v the speed of the robot's centreline.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .geometry import PipeNetwork

TRACK_NAMES = ("track_a", "track_b", "track_c")
TRACK_SPACING = 2.0 * math.pi / 3.0  # rad between neighbouring tracks about the pipe axis


def track_angles(mu: float) -> np.ndarray:
    """(3,) angles of tracks A, B, C about the axis (rad, from n): mu, mu + 2 pi / 3, mu + 4 pi / 3."""
    return float(mu) + TRACK_SPACING * np.arange(3)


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
    rollers has to skid sideways by that angle; the casters of the model steer it (docs/sim_physics.md).
    """
    alpha = track_angles(mu) - plane
    return np.arctan(float(x) * np.sin(alpha) / track_path_radius(bend_radius, contact_radius, mu, plane))


def theoretical_track_speeds(network: PipeNetwork, s: float, mu: float, v: float) -> np.ndarray:
    """(3,) theoretical track speeds at arc length s: v for all three in a straight (and beyond either end),
    Kim's law with the bend's radius and plane in a bend. mu is measured from the local frame's n."""
    if 0.0 <= s <= network.length:
        sec = network.sections[network.section_index(s)]
        if sec.kind == "bend":
            return kim_track_speeds(v, sec.radius, network.inner_radius, mu, sec.plane)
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
