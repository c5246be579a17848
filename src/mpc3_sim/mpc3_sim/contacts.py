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
    return np.asarray(lin, dtype=float) + cross3(np.asarray(ang, dtype=float), point - np.asarray(centre))


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis of length 3 (broadcasting); np.cross's axis handling costs ~40 us a call."""
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx), axis=-1)


def contact_frame(normal: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """(3, 3) columns x, y, z: z the unit normal, x `forward` made orthogonal to it, y = z x x."""
    z = normal / np.linalg.norm(normal)
    x = forward - (forward @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack((x, cross3(z, x), z))


def track_contact(points: Sequence[Sequence[Any]], frame_rot: np.ndarray, frame_state: Sequence[Any],
                  roller_states: Mapping[int, Sequence[Any]], roller_radius: float, make: Any) -> Any:
    """Build a TrackContact (`make`) from getContactPoints rows of one track's rollers (robot = body A).

    `frame_state` / `roller_states` are getLinkStates rows with velocities (index 0 centre of mass, 6 linear
    and 7 angular velocity); `frame_rot` the module frame's rotation (x forward, y radially out, z the axle).
    Vectorised over the contact points: it runs at the sim's state rate, and per-point numpy calls cost more
    than the physics step.
    """
    forward, outward = frame_rot[:, 0], frame_rot[:, 1]
    if points:
        rows = list(zip(*points, strict=True))
        weights = np.array(rows[9], dtype=float)
        where = np.array(rows[6], dtype=float)
        normals = np.array(rows[7], dtype=float)
        friction = (np.array(rows[10], dtype=float) @ np.array(rows[11], dtype=float)
                    + np.array(rows[12], dtype=float) @ np.array(rows[13], dtype=float))
        force = weights @ normals + _FRICTION_ON_A * friction
        w = weights / weights.sum()
        frame = contact_frame(w @ normals, forward)
        links = rows[3]
    else:
        w = np.full(len(roller_states), 1.0 / len(roller_states))
        links = tuple(roller_states)
        centres = np.array([roller_states[j][0] for j in links], dtype=float)
        where = centres + roller_radius * outward
        force = np.zeros(3)
        frame = contact_frame(-outward, forward)
    states = [roller_states[j] for j in links]
    lin = np.array([rs[6] for rs in states], dtype=float)
    ang = np.array([rs[7] for rs in states], dtype=float)
    centre = np.array([rs[0] for rs in states], dtype=float)
    material = w @ (lin + cross3(ang, where - centre))
    ground = w @ (np.asarray(frame_state[6], dtype=float)
                  + cross3(np.asarray(frame_state[7], dtype=float), where - np.asarray(frame_state[0])))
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
        position=w @ where,
        frame=frame,
    )
