"""The law of a track's grip across its path (pure Python): the limit follows each roller's slip angle.

A rubber track driven at a slip angle alpha (its contact's sideways velocity over its rolling speed) pushes
sideways with the cornering force C_alpha alpha, up to its grip: a belt that rolls straight hardly resists a
slow sideways creep, one that is dragged sideways grips fully. Bullet's contact is Coulomb stick-slip, with no
creep, so the world sets each roller's friction limit across the track (its anisotropic friction ratio) from
its slip angle every physics step:

    ratio = clip(stiffness |alpha|, min_ratio, max_ratio),  limit across = ratio x friction x N

and lets the ratio follow that with a first-order lag (time_constant), so that a contact which has just stuck
does not lose its grip in the very next step. The ratio is a limit, not a force: Bullet still solves the
contact, so the sideways force never overshoots the slip it opposes, at any stiffness (an explicit force
C_alpha alpha / v would need about 15,000 N s/m here and blow up at 240 Hz; docs/model.md, "Cornering
friction"). Scalar maths on tuples: it runs for nine rollers every physics step, where numpy's per-call cost
would be most of the work.
"""

from __future__ import annotations

from mpc3_common.config.robot import CorneringConfig

from .vec3 import Vec, cross, dot, unit_in_plane

AXLE_IN_WALL_MIN = 1e-9   # length of the axle laid into the wall below which it has no direction


def across_track(axle: Vec, normal: Vec) -> tuple[float, float, float] | None:
    """The unit direction across the track in the wall's plane: the roller's `axle` laid into the plane of the
    unit `normal`; None for an axle along the normal (a roller standing on its face)."""
    return unit_in_plane(axle, normal, AXLE_IN_WALL_MIN)


def roller_slip(lin: Vec, ang: Vec, centre: Vec, contact: Vec, normal: Vec, axle: Vec) -> tuple[float, float]:
    """(across, forward) m/s of one roller (world frame): the velocity of its material at the `contact` point
    over the static wall, along its `axle` laid into the wall's plane (unit `normal`); and the speed at which its
    `centre` moves on across that axle, i.e. how fast it rolls on. `lin`, `ang`: the roller's velocities.
    An axle along the normal (a roller standing on its face) has no direction across: (0, 0)."""
    t = across_track(axle, normal)
    if t is None:
        return 0.0, 0.0
    w = cross(ang, (contact[0] - centre[0], contact[1] - centre[1], contact[2] - centre[2]))
    across = (lin[0] + w[0]) * t[0] + (lin[1] + w[1]) * t[1] + (lin[2] + w[2]) * t[2]
    forward = abs(dot(lin, cross(t, normal)))
    return across, forward


def slip_angle(across: float, forward: float, min_speed: float) -> float:
    """rad (>= 0, the small-angle ratio): |v_across| / max(|v_forward|, min_speed)."""
    return abs(across) / max(abs(forward), min_speed)


def cornering_ratio(alpha: float, law: CorneringConfig) -> float:
    """Across/along friction limit that the slip angle `alpha` calls for: clip(stiffness alpha, min, max)."""
    return min(max(law.stiffness * alpha, law.min_ratio), law.max_ratio)


def follow(ratio: float, target: float, dt: float, law: CorneringConfig) -> float:
    """The ratio after `dt` s of a first-order lag toward `target` (at most reaching it)."""
    return ratio + min(1.0, dt / law.time_constant) * (target - ratio)
