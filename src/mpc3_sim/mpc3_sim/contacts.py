"""One track's contact with the wall from PyBullet's contact points and link states (pure numpy).

Frame of a track contact: z the wall normal toward the pipe axis (the normal-force-weighted mean of the points'
normals), x the module's forward axis made orthogonal to z, y = z cross x. Forces are those of the wall on the
track, summed over its rollers. Velocities are normal-force-weighted means over the contact points: the track
material's velocity at the contact (roller point velocity, the wall is static) and the module's own velocity at
the same points (the ground speed v_g).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

# getContactPoints reports lateralFriction1/2 along lateralFrictionDir1/2 as the force on body B; with the robot
# as body A the wall's friction on the track is minus that (checked: a box resting on a slope sums to m g).
_FRICTION_ON_A = 1.0


def point_velocity(lin: Sequence[float], ang: Sequence[float], centre: Sequence[float],
                   point: np.ndarray) -> np.ndarray:
    """Velocity of the rigid-body point `point`: v + omega x (point - centre)."""
    return np.asarray(lin, dtype=float) + np.cross(np.asarray(ang, dtype=float), point - np.asarray(centre))


def contact_frame(normal: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """(3, 3) columns x, y, z: z the unit normal, x `forward` made orthogonal to it, y = z x x."""
    z = normal / np.linalg.norm(normal)
    x = forward - (forward @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))


def track_contact(points: Sequence[Sequence[Any]], frame_rot: np.ndarray, frame_state: Sequence[Any],
                  roller_states: Mapping[int, Sequence[Any]], roller_radius: float, make: Any) -> Any:
    """Build a TrackContact (`make`) from getContactPoints rows of one track's rollers (robot = body A).

    `frame_state` / `roller_states` are getLinkStates rows with velocities (index 0 centre of mass, 6 linear
    and 7 angular velocity); `frame_rot` the module frame's rotation (x forward, y radially out, z the axle).
    """
    forward, outward = frame_rot[:, 0], frame_rot[:, 1]
    if points:
        weights = np.array([cp[9] for cp in points])
        where = np.array([cp[6] for cp in points])
        normals = np.array([cp[7] for cp in points])
        force = (weights[:, None] * normals).sum(axis=0)
        for cp in points:
            force = force + _FRICTION_ON_A * (cp[10] * np.asarray(cp[11]) + cp[12] * np.asarray(cp[13]))
        w = weights / weights.sum()
        frame = contact_frame((w[:, None] * normals).sum(axis=0), forward)
        links = [cp[3] for cp in points]
    else:
        w = np.full(len(roller_states), 1.0 / len(roller_states))
        links = list(roller_states)
        where = np.array([np.asarray(roller_states[j][0]) + roller_radius * outward for j in links])
        force = np.zeros(3)
        frame = contact_frame(-outward, forward)
    material = np.zeros(3)
    ground = np.zeros(3)
    for wi, link, pt in zip(w, links, where, strict=True):
        rs = roller_states[link]
        material += wi * point_velocity(rs[6], rs[7], rs[0], pt)
        ground += wi * point_velocity(frame_state[6], frame_state[7], frame_state[0], pt)
    fx, fy, fz = frame.T @ force
    vx, vy, _ = frame.T @ material
    return make(
        in_contact=bool(points),
        normal_force=max(float(fz), 0.0),
        friction_along=float(fx),
        friction_across=float(fy),
        slip_velocity_along=float(vx),
        slip_velocity_across=float(vy),
        ground_speed=float(frame[:, 0] @ ground),
        position=(w[:, None] * where).sum(axis=0),
        frame=frame,
    )
