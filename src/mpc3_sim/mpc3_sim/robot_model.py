"""The MPC-III as URDF text, built from a RobotConfig (pure: no pybullet, no rclpy).

Kinematic tree (body frame: x forward along the pipe axis, module i's radial direction at 120 i degrees about x
from y):

    base_link --module_X_slide (prismatic, axis toward the body: position = spring compression)--> module_X_carriage
      --module_X_tilt (revolute about the track's cross axis)--> module_X_frame
        --track_X (drive joint, continuous)--> track_X_roller_m_link: the roller at the tilt pivot (the middle one
            of an odd row) is the sprocket, with its mass and inertia added: same radius D_s/2, same axle
        --track_X_roller_k (continuous)--> track_X_roller_k_link   (the others, geared to the drive by the world;
            sphere collision, radius D_s/2)
      or, with roller_yaw configured, for the rollers off the tilt pivot (caster rollers):
        --track_X_roller_k_yaw (revolute about y, pivot `trail` ahead of the roller centre)--> track_X_roller_k_fork
          --track_X_roller_k (continuous)--> track_X_roller_k_link
      An even row has no roller at the pivot: there the drive joint carries a link track_X_sprocket of its own,
      geared to every roller.

Every module-local frame has x forward, y radially outward and z = x cross y, the roller axle (the track's cross
direction); a positive roller or drive rotation about z drives the robot forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

from mpc3_common import interfaces as api
from mpc3_common.config.robot import RobotConfig


@dataclass(frozen=True)
class ModuleNames:
    """Joint and link names of one module: `module` (module_X) carries track `track` (track_X, the drive joint)."""

    module: str
    track: str

    @property
    def slide(self) -> str:
        return f"{self.module}_slide"

    @property
    def tilt(self) -> str:
        return f"{self.module}_tilt"

    @property
    def drive(self) -> str:
        return self.track

    def roller(self, k: int) -> str:
        return f"{self.track}_roller_{k}"

    @property
    def carriage_link(self) -> str:
        return f"{self.module}_carriage"

    @property
    def frame_link(self) -> str:
        return f"{self.module}_frame"

    @property
    def sprocket_link(self) -> str:
        return f"{self.track}_sprocket"

    def roller_link(self, k: int) -> str:
        return f"{self.track}_roller_{k}_link"

    def roller_yaw(self, k: int) -> str:
        return f"{self.track}_roller_{k}_yaw"

    def roller_fork_link(self, k: int) -> str:
        return f"{self.track}_roller_{k}_fork"


MODULES = tuple(ModuleNames(m, t) for m, t in zip(api.MODULE_NAMES, api.TRACK_NAMES, strict=True))


def module_angle(index: int) -> float:
    """rad, angle of module `index` (0, 1, 2 = A, B, C) about the body x axis, measured from the body y axis."""
    return index * 2.0 * math.pi / 3.0


def pivot_roller(cfg: RobotConfig) -> int | None:
    """Index of the roller at the tilt pivot (the middle one of an odd row), which is the track's sprocket and
    turns on the drive joint; None for an even row. Merging the two is exact (one axle, one radius, geared 1:1)
    and saves the solver a link and a gear constraint per track: a quarter of a physics step (docs/model.md)."""
    t = cfg.module.track
    return t.roller_count // 2 if t.roller_count % 2 == 1 else None


def geared_rollers(cfg: RobotConfig) -> list[int]:
    """Indices of the rollers the world gears to the drive joint: all but the one that turns on it."""
    mid = pivot_roller(cfg)
    return [k for k in range(cfg.module.track.roller_count) if k != mid]


def yawed_rollers(cfg: RobotConfig) -> list[int]:
    """Indices of the rollers with a caster (yaw) joint: those off the tilt pivot, i.e. the geared ones. A roller
    at the pivot runs on the module's own path and needs none (its fork is then rigid); none without
    `roller_yaw`."""
    return [] if cfg.module.track.roller_yaw is None else geared_rollers(cfg)


def roller_centre_radius(cfg: RobotConfig) -> float:
    """m, distance of the roller axles from the body axis at zero compression."""
    return cfg.module.extended_contact_radius - cfg.module.track.roller_radius


def joint_names(cfg: RobotConfig) -> tuple[str, ...]:
    """The /joint_states order: drive joints, then the rollers geared to them track by track (the roller at the
    tilt pivot turns on its drive joint and has none of its own), then slide/tilt module by module, then (caster
    rollers only) the roller yaw joints track by track."""
    drives = [m.drive for m in MODULES]
    rollers = [m.roller(k) for m in MODULES for k in geared_rollers(cfg)]
    modules = [name for m in MODULES for name in (m.slide, m.tilt)]
    yaws = [m.roller_yaw(k) for m in MODULES for k in yawed_rollers(cfg)]
    return (*drives, *rollers, *modules, *yaws)


def _f(x: float) -> str:
    return repr(float(x))


def _inertial(mass: float, ixx: float, iyy: float, izz: float) -> str:
    return (f'<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="{_f(mass)}"/>'
            f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/></inertial>')


def _box_inertial(mass: float, sx: float, sy: float, sz: float) -> str:
    return _inertial(mass, mass * (sy**2 + sz**2) / 12, mass * (sx**2 + sz**2) / 12, mass * (sx**2 + sy**2) / 12)


def _link(name: str, body: str) -> str:
    return f"<link name={quoteattr(name)}>{body}</link>"


def _joint(name: str, kind: str, parent: str, child: str, xyz: tuple[float, float, float],
           rpy: tuple[float, float, float], axis: tuple[float, float, float], limit: str = "") -> str:
    return (f"<joint name={quoteattr(name)} type={quoteattr(kind)}><parent link={quoteattr(parent)}/>"
            f"<child link={quoteattr(child)}/><origin xyz=\"{' '.join(map(_f, xyz))}\" "
            f"rpy=\"{' '.join(map(_f, rpy))}\"/><axis xyz=\"{' '.join(map(_f, axis))}\"/>{limit}</joint>")


def robot_urdf(cfg: RobotConfig) -> str:
    """URDF text of the robot at zero compression (the world sets the insertion compression)."""
    b, m, t, s = cfg.body, cfg.module, cfg.module.track, cfg.module.spring
    rho0 = roller_centre_radius(cfg)
    parts = [f'<?xml version="1.0"?>\n<robot name={quoteattr(cfg.name)}>',
             '<material name="body"><color rgba="0.6 0.6 0.65 1"/></material>',
             '<material name="track"><color rgba="0.1 0.1 0.1 1"/></material>']
    box = f'<box size="{_f(b.length)} {_f(b.width)} {_f(b.width)}"/>'
    parts.append(_link("base_link", _box_inertial(b.mass, b.length, b.width, b.width)
                       + f'<visual><geometry>{box}</geometry><material name="body"/></visual>'
                       + f"<collision><geometry>{box}</geometry></collision>"))
    frame_len = m.roller_span
    roller_vis = (f'<visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="{_f(t.roller_radius)}" '
                  f'length="{_f(0.6 * t.roller_radius)}"/></geometry><material name="track"/></visual>')
    roller_col = f'<collision><geometry><sphere radius="{_f(t.roller_radius)}"/></geometry></collision>'
    for i, names in enumerate(MODULES):
        th = module_angle(i)
        parts.append(_link(names.carriage_link, _box_inertial(m.carriage_mass, 0.5 * frame_len, 0.02, 0.03)))
        parts.append(_joint(
            names.slide, "prismatic", "base_link", names.carriage_link,
            (0.0, rho0 * math.cos(th), rho0 * math.sin(th)), (th, 0.0, 0.0), (0.0, -1.0, 0.0),
            f'<limit lower="0" upper="{_f(s.max_compression)}" effort="1000" velocity="10"/>'))
        parts.append(_link(names.frame_link, _box_inertial(m.frame_mass, frame_len, 0.02, 0.01)
                           + f'<visual><geometry><box size="{_f(frame_len)} 0.02 0.01"/></geometry>'
                           '<material name="body"/></visual>'))
        parts.append(_joint(
            names.tilt, "revolute", names.carriage_link, names.frame_link, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
            (0.0, 0.0, 1.0),
            f'<limit lower="{_f(-m.tilt_limit)}" upper="{_f(m.tilt_limit)}" effort="1000" velocity="10"/>'))
        si = t.sprocket_inertia
        mid = pivot_roller(cfg)
        if mid is None:
            parts.append(_link(names.sprocket_link, _inertial(t.sprocket_mass, si / 2, si / 2, si)))
            parts.append(_joint(names.drive, "continuous", names.frame_link, names.sprocket_link,
                                (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)))
        ri = t.roller_inertia
        yaw = t.roller_yaw
        yawed = yawed_rollers(cfg)
        for k, x in enumerate(cfg.module.track.roller_offsets()):
            mass = t.roller_mass + (yaw.fork_mass if yaw is not None and k not in yawed else 0.0)
            if k == mid:   # the sprocket: the drive joint carries this roller
                body = _inertial(mass + t.sprocket_mass, (ri + si) / 2, (ri + si) / 2, ri + si)
                parts.append(_link(names.roller_link(k), body + roller_vis + roller_col))
                parts.append(_joint(names.drive, "continuous", names.frame_link, names.roller_link(k),
                                    (x, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)))
                continue
            parts.append(_link(names.roller_link(k), _inertial(mass, ri / 2, ri / 2, ri) + roller_vis + roller_col))
            if k not in yawed:
                parts.append(_joint(names.roller(k), "continuous", names.frame_link, names.roller_link(k),
                                    (x, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)))
                continue
            parts.append(_link(names.roller_fork_link(k), _box_inertial(yaw.fork_mass, 0.01, 0.01, 0.01)))
            parts.append(_joint(
                names.roller_yaw(k), "revolute", names.frame_link, names.roller_fork_link(k),
                (x + yaw.trail, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                f'<limit lower="{_f(-yaw.limit)}" upper="{_f(yaw.limit)}" effort="1000" velocity="10"/>'))
            parts.append(_joint(names.roller(k), "continuous", names.roller_fork_link(k), names.roller_link(k),
                                (-yaw.trail, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)))
    parts.append("</robot>\n")
    return "\n".join(parts)
