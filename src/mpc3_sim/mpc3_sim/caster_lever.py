"""Where a caster roller's sideways force acts (pure Python): at the sphere's contact, or at the roller's foot.

A caster steers through its trail: its sideways force, at `trail` behind the yaw pivot, turns the roller onto
its path. The rollers are spheres, and a sphere touches the wall where the wall's normal passes through its
centre. On a wall curved along the track (a bend's outer or inner wall) that point slides along the roller, by
about radius x offset / (radius of curvature): +-5.7 mm at the end rollers on the paper's outer wall, so the
front caster's lever there was measured at 3.9 mm and the rear's at 16 mm, where both are meant to be 10. The
coupled pair (front = -rear) balances its self-aligning moments only with the short one skidding at its grip
limit, which turns the body (docs/model.md, "Why B's front roller skids"). The belt the rollers stand for
meets them under their centres, at the same lever fore and aft.

With `roller_yaw.lever: foot` the world adds, on each caster's yaw joint, the torque that moves the roller's
across-track friction from its contact to the foot under its centre (`slide_torque`); the contact's normal and
along-track forces keep their moments. `contact` (the default) leaves the sphere's contact as it is.
"""

from __future__ import annotations

from .vec3 import Vec, cross, dot


def slide_torque(contact: Vec, centre: Vec, friction: Vec, across: Vec, yaw_axis: Vec) -> float:
    """N m about the unit `yaw_axis` that cancels the moment of the across-track part of `friction` (N, along
    the unit `across`) from the `contact` point's offset off the roller's `centre` (world frame, m). The offset
    along the yaw axis has no moment about it, so the foot below the centre and the centre are the same here."""
    f_across = dot(friction, across)
    d = (contact[0] - centre[0], contact[1] - centre[1], contact[2] - centre[2])
    return -dot(cross(d, across), yaw_axis) * f_across
