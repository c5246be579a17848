"""The PyBullet world of the MPC-III in a pipe network (imports pybullet, never rclpy).

One SimWorld owns one p.DIRECT physics client: the pipe wall as static concave triangle meshes (one per friction
value), the robot from its URDF, the springs applied as joint forces every physics step, and the rollers of each
track geared to its drive joint. Queries read only what they are asked for.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as p

from mpc3_common.config.fit import preload_compression, robot_fit_problem
from mpc3_common.config.robot import RobotConfig
from mpc3_common.geometry import PipeNetwork
from mpc3_common.wall_contact import WallContact

from . import contacts as contact_math
from .caster_lever import slide_torque
from .cornering import across_track, cornering_ratio, follow, roller_slip, slip_angle
from .module_springs import module_spring_force, roller_yaw_torque, tilt_spring_torque
from .pipe_mesh import DIAGONALS, wall_meshes
from .robot_model import MODULES, joint_names, pivot_roller, robot_urdf, yawed_rollers

SEATING_SEARCH = 0.002   # m, how far from a roller _seat_modules looks for the wall
WALL_CONTACTS = ("exact", "mesh")
SETTLE_HOLD_TORQUE = 100.0   # N m, what the held drive joints can resist while the robot settles (a worm: any load)
RATIO_RESOLUTION = 0.01  # a roller's friction ratio across is sent to Bullet when it moved by more than 1 %


@dataclass(frozen=True)
class WorldSettings:
    physics_rate_hz: float = 240.0     # physics step 1/rate
    solver_iterations: int = 80
    solver_residual_threshold: float = 1e-6   # the solver stops before solver_iterations below this residual
    gravity: float = 9.81              # m/s^2, along -z of the world
    # what the rollers touch: "exact", a plane laid tangent to the exact wall under each roller every step
    # (mpc3_common.wall_contact); "mesh", the wall's triangle mesh (the rings' creases shake the tracks)
    wall_contact: str = "mesh"
    # Bullet's implicit friction cone (its default) with the rollers' anisotropic limits lets a loaded roller creep
    # along the track at a seventh of its grip (2 % in the mu = 60 elbow); the pyramid (each friction direction
    # limited by mu N on its own) holds it (docs/model.md, "Friction pyramid")
    friction_cone: bool = False
    settle_time: float = 0.5           # s of physics before t = 0 with the tracks held (SimWorld._settle); 0: none
    wall_facets: int = 48              # polygon sides of the wall mesh
    wall_ring_step: float = 0.02       # m, ring spacing in straights (and the upper bound in bends)
    wall_ring_bend_deg: float = 2.0    # deg of bend between rings
    wall_diagonals: str = "checkerboard"   # quad split of the wall mesh (pipe_mesh.DIAGONALS)
    gear_max_force: float = 1000.0     # N m, strength of the roller gear constraints
    gear_erp: float = 0.2              # position correction of the gear constraints
    # m, contact points of the robot farther from the wall than this stay out of the solver (Bullet's
    # contactProcessingThreshold; its default, a huge value, solves every speculative point of the manifold)
    contact_processing_threshold: float = 3e-5

    def __post_init__(self) -> None:
        checks = [
            ("physics_rate_hz", 10.0 <= self.physics_rate_hz <= 10000.0, "in [10, 10000] Hz"),
            ("solver_iterations", 1 <= self.solver_iterations <= 1000, "in [1, 1000]"),
            ("solver_residual_threshold", 0.0 < self.solver_residual_threshold <= 1.0, "in (0, 1]"),
            ("gravity", 0.0 <= self.gravity <= 100.0, "in [0, 100] m/s^2"),
            ("wall_facets", 8 <= self.wall_facets <= 512, "in [8, 512]"),
            ("wall_ring_step", 0.001 <= self.wall_ring_step <= 0.5, "in [0.001, 0.5] m"),
            ("wall_ring_bend_deg", 0.1 <= self.wall_ring_bend_deg <= 30.0, "in [0.1, 30] deg"),
            ("gear_max_force", self.gear_max_force > 0.0, "> 0"),
            ("gear_erp", 0.0 <= self.gear_erp <= 1.0, "in [0, 1]"),
            ("settle_time", 0.0 <= self.settle_time <= 10.0, "in [0, 10] s"),
            ("contact_processing_threshold", 0.0 <= self.contact_processing_threshold <= 1.0, "in [0, 1] m"),
            ("wall_diagonals", self.wall_diagonals in DIAGONALS, f"one of {DIAGONALS}"),
            ("wall_contact", self.wall_contact in WALL_CONTACTS, f"one of {WALL_CONTACTS}"),
        ]
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"WorldSettings.{name} = {getattr(self, name)!r}: must be {allowed}")


@dataclass(frozen=True)
class JointSnapshot:
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass(frozen=True)
class TrackContact:
    in_contact: bool
    normal_force: float
    friction_along: float
    friction_across: float
    slip_velocity_along: float
    slip_velocity_across: float
    ground_speed: float
    position: np.ndarray
    frame: np.ndarray


@dataclass(frozen=True)
class BodyState:
    position: np.ndarray
    orientation_xyzw: np.ndarray
    linear_velocity: np.ndarray
    angular_velocity: np.ndarray


@dataclass(frozen=True)
class Progress:
    s: float
    section_index: int
    mu: float
    offset: float
    finished: bool          # the body's centre is past the far end
    backed_out: bool = False   # past the near end: the robot drove backwards out of the pipe

    @property
    def out_of_pipe(self) -> bool:
        """The body has left the network at either end: the run is over."""
        return self.finished or self.backed_out


def quaternion_from_matrix(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method, stable for every rotation)."""
    m = np.asarray(rot, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0.0:
        k = 2.0 * math.sqrt(1.0 + tr)
        q = [(m[2, 1] - m[1, 2]) / k, (m[0, 2] - m[2, 0]) / k, (m[1, 0] - m[0, 1]) / k, 0.25 * k]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        k = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * k, (m[0, 1] + m[1, 0]) / k, (m[0, 2] + m[2, 0]) / k, (m[2, 1] - m[1, 2]) / k]
    elif m[1, 1] > m[2, 2]:
        k = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / k, 0.25 * k, (m[1, 2] + m[2, 1]) / k, (m[0, 2] - m[2, 0]) / k]
    else:
        k = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / k, (m[1, 2] + m[2, 1]) / k, 0.25 * k, (m[1, 0] - m[0, 1]) / k]
    qa = np.array(q)
    return qa / np.linalg.norm(qa)


def body_wall_reach(robot: RobotConfig, network: PipeNetwork) -> float:
    """m, an upper bound of how far from the centreline the body's box can reach while its modules are on the
    wall: the corner of its square section, plus its ends swinging by the modules' tilt limit, plus the
    centreline's sagitta over half the body in the tightest bend, plus the body's shift off the axis (at most
    twice the spring travel: toward a point between two modules each compresses by half the shift)."""
    b, m = robot.body, robot.module
    half = b.length / 2.0
    corner = math.hypot(b.width / 2.0, b.width / 2.0)
    swing = half * math.sin(m.tilt_limit)
    radii = [sec.radius for sec in network.sections if hasattr(sec, "radius")]
    sagitta = max((r - math.sqrt(max(r * r - half * half, 0.0)) for r in radii), default=0.0)
    return corner + swing + sagitta + 2.0 * m.spring.max_compression


def insertion_rotation(network: PipeNetwork, s: float, mu: float) -> np.ndarray:
    """Body rotation at arc length s: x along the tangent, y (module A) at angle mu from n about t."""
    f = network.frame_at(s)
    y = f.radial(mu)
    return np.column_stack((f.tangent, y, np.cross(f.tangent, y)))


class SimWorld:
    """The robot in the pipe; see docs/architecture.md and docs/model.md."""

    def __init__(self, robot: RobotConfig, network: PipeNetwork, orientation_deg: float,
                 settings: WorldSettings = WorldSettings(), start_s: float | None = None) -> None:
        if not (math.isfinite(orientation_deg)):
            raise ValueError(f"orientation_deg must be finite, got {orientation_deg!r}")
        self.robot = robot
        self.network = network
        self.settings = settings
        self.orientation = math.radians(orientation_deg % 360.0)
        self.start_s = robot.body.length / 2.0 if start_s is None else float(start_s)
        if not 0.0 <= self.start_s <= network.length:
            raise ValueError(f"start_s = {self.start_s} m is outside the network [0, {network.length:.4f}] m")
        fit_problem = robot_fit_problem(robot, network.inner_radius)
        if fit_problem is not None:
            raise ValueError(fit_problem)
        self.preload = preload_compression(robot.module, network.inner_radius)
        self.dt = 1.0 / settings.physics_rate_hz
        self.urdf = robot_urdf(robot)
        self.joint_names: tuple[str, ...] = joint_names(robot)
        self._client = p.connect(p.DIRECT)
        self._meshes = wall_meshes(network, settings.wall_facets, settings.wall_ring_step,
                                   math.radians(settings.wall_ring_bend_deg), settings.wall_diagonals)
        self._last_torques = np.zeros(3)
        nyaw = 3 * len(yawed_rollers(robot))
        self._spring_efforts = np.zeros(6 + nyaw)
        self._build()

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        c = self._client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0.0, 0.0, -self.settings.gravity, physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSolverIterations=self.settings.solver_iterations,
                                    solverResidualThreshold=self.settings.solver_residual_threshold,
                                    enableConeFriction=int(self.settings.friction_cone),
                                    deterministicOverlappingPairs=1, physicsClientId=c)

        exact = self.settings.wall_contact == "exact"
        self._pipe_ids = []
        self._mesh_ids = []
        reach = body_wall_reach(self.robot, self.network) >= self.network.inner_radius
        if not exact or reach:
            for mesh in self._meshes:
                shape = p.createCollisionShape(p.GEOM_MESH, vertices=mesh.vertices.tolist(),
                                               indices=mesh.indices.ravel().tolist(),
                                               flags=p.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=c)
                body = p.createMultiBody(0.0, shape, -1, physicsClientId=c)
                mu = self.robot.wall_friction if mesh.friction is None else mesh.friction
                p.changeDynamics(body, -1, lateralFriction=mu, rollingFriction=0.0, spinningFriction=0.0,
                                 restitution=0.0, physicsClientId=c)
                self._mesh_ids.append(body)
        self._planes: list[int] = []
        self._load_robot()
        self._section = self.network.section_index(self.start_s)
        self.time = 0.0
        self.step_count = 0
        self._last_torques = np.zeros(3)
        self._cache: dict[str, tuple[int, object]] = {}   # query -> (step_count, answer): one read per step
        self._hold: int | None = None                     # the fixed constraint that holds the body, if any
        self._settle()
        self._apply_springs()

    def _settle(self) -> None:
        """Let the robot come to rest on its springs before t = 0 with its tracks held, as the drive holds them at
        rest (the 3-OOD's worm does not back-drive): each drive joint is held at zero speed by Bullet's velocity
        motor for settle_time. The torque that held each track (the mean over the last quarter of the settling) is
        the drive joint's effort at t = 0, the load a servo starts from (Drivetrain.start_from_load); without it
        the robot drops for one control step before the servo answers."""
        steps = round(self.settings.settle_time * self.settings.physics_rate_hz)
        if steps == 0:
            return
        c, rid = self._client, self._robot
        p.setJointMotorControlArray(rid, self._drive, p.VELOCITY_CONTROL, targetVelocities=[0.0] * 3,
                                    forces=[SETTLE_HOLD_TORQUE] * 3, physicsClientId=c)
        held = np.zeros(3)
        tail = max(1, steps // 4)
        for n in range(steps):
            self._physics_step()
            if n >= steps - tail:
                held += [st[3] for st in p.getJointStates(rid, self._drive, physicsClientId=c)]
        p.setJointMotorControlArray(rid, self._drive, p.VELOCITY_CONTROL, forces=[0.0] * 3, physicsClientId=c)
        self._last_torques = held / tail

    def _load_robot(self) -> None:
        c = self._client
        rot = insertion_rotation(self.network, self.start_s, self.orientation)
        pos = self.network.frame_at(self.start_s).position
        fd, path = tempfile.mkstemp(suffix=".urdf", prefix="mpc3_")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(self.urdf)
            self._robot = p.loadURDF(path, pos.tolist(), quaternion_from_matrix(rot).tolist(),
                                     flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        finally:
            os.unlink(path)
        rid = self._robot
        index = {p.getJointInfo(rid, j, physicsClientId=c)[1].decode(): j
                 for j in range(p.getNumJoints(rid, physicsClientId=c))}
        self._joint_index = [index[n] for n in self.joint_names]
        self._drive = [index[m.drive] for m in MODULES]
        self._slides = [index[m.slide] for m in MODULES]
        self._tilts = [index[m.tilt] for m in MODULES]
        nroll = self.robot.module.track.roller_count
        yaw = self.robot.module.track.roller_yaw
        yawed = yawed_rollers(self.robot)
        self._yaws = [index[m.roller_yaw(k)] for m in MODULES for k in yawed]
        # spring joints: slide/tilt module by module, then the roller yaws (the order of _spring_efforts)
        self._springs = [j for pair in zip(self._slides, self._tilts, strict=True) for j in pair] + self._yaws
        # where each spring effort goes in joint_state()
        self._spring_slots = [self.joint_names.index(n) for n in
                              [x for m in MODULES for x in (m.slide, m.tilt)]
                              + [m.roller_yaw(k) for m in MODULES for k in yawed]]
        mid = pivot_roller(self.robot)   # that roller is the sprocket: a link's index is its parent joint's
        self._rollers = [[index[m.drive] if k == mid else index[m.roller(k)] for k in range(nroll)] for m in MODULES]
        self._frames = list(self._tilts)  # a link's index is its parent joint's: module_X_frame
        self._roller_track = {j: i for i, row in enumerate(self._rollers) for j in row}
        self._torque_joints = self._drive + self._springs

        all_joints = list(range(p.getNumJoints(rid, physicsClientId=c)))
        p.setJointMotorControlArray(rid, all_joints, p.VELOCITY_CONTROL, forces=[0.0] * len(all_joints),
                                    physicsClientId=c)
        # Dry friction of the tilt as Bullet's zero-speed motor limited to it: solved with the contacts, it holds
        # below the limit and slides at it (a friction torque applied explicitly would chatter about zero speed).
        tilt_friction = self.robot.module.spring.tilt_friction
        if tilt_friction > 0.0:
            p.setJointMotorControlArray(rid, self._tilts, p.VELOCITY_CONTROL, targetVelocities=[0.0] * 3,
                                        forces=[tilt_friction] * 3, physicsClientId=c)
        t = self.robot.module.track
        for link in [-1, *all_joints]:
            p.changeDynamics(rid, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                             contactProcessingThreshold=self.settings.contact_processing_threshold,
                             physicsClientId=c)
        if body_wall_reach(self.robot, self.network) < self.network.inner_radius:
            # The box cannot reach the wall while the modules hold it (body_wall_reach): its collision pair
            # with the wall would only cost time (about 10 % of a physics step).
            for pipe in self._mesh_ids:
                p.setCollisionFilterPair(rid, pipe, -1, -1, 0, physicsClientId=c)
        insertion_ratios = t.lateral_friction_ratios()
        for row in self._rollers:
            for j, ratio in zip(row, insertion_ratios, strict=True):
                # axle = link z: friction across the track scaled by the lateral ratio (sideways compliance)
                p.changeDynamics(rid, j, lateralFriction=t.friction, rollingFriction=0.0, spinningFriction=0.0,
                                 anisotropicFriction=[1.0, 1.0, ratio], physicsClientId=c)
        self._corner_links = [j for row in self._rollers for j in row]
        if self.settings.wall_contact == "exact":
            self._make_planes()
        self._pipe_ids = self._planes + self._mesh_ids
        self._corner_ratio = insertion_ratios * len(self._rollers)
        self._corner_applied = list(self._corner_ratio)   # what Bullet has: changed when it drifts farther
        self._corner_index = {j: k for k, j in enumerate(self._corner_links)}
        # lever: foot: a caster roller's index in _corner_links -> its yaw joint's place in _yaws
        self._lever_slots: dict[int, int] = {}
        if yaw is not None and yaw.lever == "foot":
            self._lever_slots = {self._corner_index[self._rollers[i][k]]: i * len(yawed) + m
                                 for i in range(3) for m, k in enumerate(yawed)}
        self._lever_torques = [0.0] * len(self._yaws)
        s = self.robot.module.spring
        lim = self.robot.module.tilt_limit
        for j_slide, j_tilt in zip(self._slides, self._tilts, strict=True):
            p.changeDynamics(rid, j_slide, jointLowerLimit=0.0, jointUpperLimit=s.max_compression,
                             physicsClientId=c)
            p.changeDynamics(rid, j_tilt, jointLowerLimit=-lim, jointUpperLimit=lim, physicsClientId=c)
            p.resetJointState(rid, j_slide, self.preload, 0.0, physicsClientId=c)
        self._seat_modules()
        if self._planes:
            self._place_planes()
        for j in self._yaws:
            p.changeDynamics(rid, j, jointLowerLimit=-yaw.limit, jointUpperLimit=yaw.limit, physicsClientId=c)
        self._gears = []
        for i, row in enumerate(self._rollers):
            for j in row:
                if j == self._drive[i]:
                    continue   # the sprocket itself
                g = p.createConstraint(rid, self._drive[i], rid, j, p.JOINT_GEAR, [0.0, 0.0, 1.0],
                                       [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=c)
                p.changeConstraint(g, gearRatio=-1.0, maxForce=self.settings.gear_max_force,
                                   erp=self.settings.gear_erp, physicsClientId=c)
                self._gears.append(g)
        self._yaw_links = []
        if yawed:
            # the belt couples its rollers' yaws: psi_k = psi_0 x_k / x_0 (a lateral bend, never a crab)
            x = np.array(self.robot.module.track.roller_offsets())
            n = len(yawed)
            for i in range(3):
                row = self._yaws[i * n:(i + 1) * n]
                for k in range(1, n):
                    g = p.createConstraint(rid, row[0], rid, row[k], p.JOINT_GEAR, [0.0, 1.0, 0.0],
                                           [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=c)
                    p.changeConstraint(g, gearRatio=float(-x[yawed[0]] / x[yawed[k]]),
                                       maxForce=self.settings.gear_max_force, erp=self.settings.gear_erp,
                                       physicsClientId=c)
                    self._yaw_links.append(g)

    def _make_planes(self) -> None:
        """One static plane per roller, which only that roller collides with; `_place_planes` lays each tangent to
        the exact wall under its roller before every physics step. A mesh kept for the body's box (a body that
        can reach the wall) then collides with the box alone. Roller k and its plane share collision bit k (at most
        27 rollers: bits 0-26); the box, the other links and the mesh have bit 30."""
        c, rid = self._client, self._robot
        self._wall = WallContact(self.network)
        shape = p.createCollisionShape(p.GEOM_PLANE, planeNormal=[0.0, 0.0, 1.0], physicsClientId=c)
        hint = self._wall.start_piece(self.start_s)
        self._plane_hints = [hint] * len(self._corner_links)
        self._plane_friction = [self.robot.wall_friction] * len(self._corner_links)
        links = [-1, *range(p.getNumJoints(rid, physicsClientId=c))]
        rollers = set(self._corner_links)
        for link in links:
            if link not in rollers:   # the body's box (only with a mesh) has the bit of no plane
                p.setCollisionFilterGroupMask(rid, link, 1 << 30, 1 << 30, physicsClientId=c)
        for pipe in self._mesh_ids:
            p.setCollisionFilterGroupMask(pipe, -1, 1 << 30, 1 << 30, physicsClientId=c)
        for k, j in enumerate(self._corner_links):
            body = p.createMultiBody(0.0, shape, -1, physicsClientId=c)
            p.changeDynamics(body, -1, lateralFriction=self.robot.wall_friction, rollingFriction=0.0,
                             spinningFriction=0.0, restitution=0.0, physicsClientId=c)
            p.setCollisionFilterGroupMask(body, -1, 1 << k, 1 << k, physicsClientId=c)
            p.setCollisionFilterGroupMask(rid, j, 1 << k, 1 << k, physicsClientId=c)
            self._planes.append(body)
        self._place_planes()

    def _roller_touches(self) -> list:
        """Each roller's touch of the exact wall (mpc3_common.wall_contact), from the rollers' poses now."""
        c, rid = self._client, self._robot
        a = self.robot.module.track.roller_radius
        states = p.getLinkStates(rid, self._corner_links, computeForwardKinematics=1, physicsClientId=c)
        touches = []
        for k, st in enumerate(states):
            touch = self._wall.touch(st[0], a, self._plane_hints[k])
            self._plane_hints[k] = touch.piece
            touches.append(touch)
        return touches

    def _place_planes(self) -> None:
        c = self._client
        for k, (body, touch) in enumerate(zip(self._planes, self._roller_touches(), strict=True)):
            nx, ny, nz = touch.normal
            w = 1.0 + nz      # the rotation that takes z onto the normal: axis z x n, half angle
            if w > 1e-9:
                norm = math.sqrt(nx * nx + ny * ny + w * w)
                q = (-ny / norm, nx / norm, 0.0, w / norm)
            else:
                q = (1.0, 0.0, 0.0, 0.0)
            p.resetBasePositionAndOrientation(body, touch.point, q, physicsClientId=c)
            if self.network.friction_patches:
                mu = self.network.friction_at(touch.s, touch.angle)
                mu = self.robot.wall_friction if mu is None else mu
                if mu != self._plane_friction[k]:
                    self._plane_friction[k] = mu
                    p.changeDynamics(body, -1, lateralFriction=mu, physicsClientId=c)

    def _seat_modules(self) -> None:
        """Extend each module from the preload until its nearest roller touches the wall (the mesh, or with the
        exact wall the roller's touch).

        The preload is computed for the round pipe; the faceted wall lies up to r (1 / cos(pi / facets) - 1)
        (0.3 mm at 48 facets) farther out between facet middles. A roller left that far off would spring out
        and hit the wall in the first step, since contact points farther than contact_processing_threshold
        are not solved."""
        c, rid = self._client, self._robot
        touches = dict(zip(self._corner_links, self._roller_touches(), strict=True)) if self._planes else {}
        for j_slide, row in zip(self._slides, self._rollers, strict=True):
            if touches:
                gaps = [touches[j].gap for j in row]
            else:
                gaps = [pt[8] for pipe in self._pipe_ids for j in row
                        for pt in p.getClosestPoints(rid, pipe, SEATING_SEARCH, linkIndexA=j, physicsClientId=c)]
            if gaps and min(gaps) > 0.0:
                q = p.getJointState(rid, j_slide, physicsClientId=c)[0]
                p.resetJointState(rid, j_slide, max(q - min(gaps), 0.0), 0.0, physicsClientId=c)

    # ------------------------------------------------------------------ stepping
    def _apply_springs(self) -> None:
        c = self._client
        states = p.getJointStates(self._robot, self._springs, physicsClientId=c)
        m = self.robot.module
        eff = self._spring_efforts
        for i in range(3):
            q, qd = states[2 * i][0], states[2 * i][1]
            a, ad = states[2 * i + 1][0], states[2 * i + 1][1]
            eff[2 * i] = module_spring_force(q, qd, m)
            eff[2 * i + 1] = tilt_spring_torque(a, ad, m)
        for k in range(6, len(states)):
            eff[k] = roller_yaw_torque(states[k][0], states[k][1], m)
        # slide axis points toward the body: the spring pushes the module out, i.e. a negative joint force;
        # tilt and yaw springs restore, i.e. act against the angle
        forces = [*self._last_torques.tolist(), *(-eff).tolist()]
        if self._lever_slots:
            for m, tau in enumerate(self._lever_torques, start=len(forces) - len(self._lever_torques)):
                forces[m] += tau
        p.setJointMotorControlArray(self._robot, self._torque_joints, p.TORQUE_CONTROL, forces=forces,
                                    physicsClientId=c)

    def _apply_cornering(self) -> None:
        """Set each roller's friction limit across the track from its slip angle (mpc3_sim.cornering) at its
        contact (the normal-force-weighted mean of its points); a roller off the wall relaxes toward min_ratio.
        With `roller_yaw.lever: foot` it also sets the casters' lever torques (mpc3_sim.caster_lever) from the
        same contacts, which the next `_apply_springs` adds on the yaw joints (with or without cornering).
        Scalar code: it runs every physics step (about 30 contact points, nine rollers)."""
        law = self.robot.module.track.cornering
        lever = self._lever_slots
        if law is None and not lever:
            return
        c, rid = self._client, self._robot
        index = self._corner_index
        sums: dict[int, list[float]] = {}     # roller -> [N, N x point (3), N x normal (3)(, friction (3))]
        for pipe in self._pipe_ids:
            for cp in p.getContactPoints(bodyA=rid, bodyB=pipe, physicsClientId=c):
                f = cp[9]
                if f <= 0.0:
                    continue
                k = index.get(cp[3])
                if k is None:
                    continue
                pos, nrm = cp[5], cp[7]
                acc = sums.get(k)
                if acc is None:
                    acc = sums[k] = [f, f * pos[0], f * pos[1], f * pos[2], f * nrm[0], f * nrm[1], f * nrm[2]]
                    if lever:
                        acc += (0.0, 0.0, 0.0)
                else:
                    acc[0] += f
                    acc[1] += f * pos[0]
                    acc[2] += f * pos[1]
                    acc[3] += f * pos[2]
                    acc[4] += f * nrm[0]
                    acc[5] += f * nrm[1]
                    acc[6] += f * nrm[2]
                if lever:
                    f1, d1, f2, d2 = cp[10], cp[11], cp[12], cp[13]
                    acc[7] += f1 * d1[0] + f2 * d2[0]
                    acc[8] += f1 * d1[1] + f2 * d2[1]
                    acc[9] += f1 * d1[2] + f2 * d2[2]
        targets = [0.0 if law is None else law.min_ratio] * len(self._corner_links)
        torques = self._lever_torques
        if lever:
            torques[:] = [0.0] * len(torques)
        if sums:
            on = sorted(sums)
            states = p.getLinkStates(rid, [self._corner_links[k] for k in on], computeLinkVelocity=1,
                                     physicsClientId=c)
            casters = [k for k in on if k in lever]
            forks = dict(zip(casters, p.getLinkStates(rid, [self._yaws[lever[k]] for k in casters],
                                                      physicsClientId=c), strict=True)) if casters else {}
            for k, st in zip(on, states, strict=True):
                acc = sums[k]
                w = acc[0]
                norm = math.sqrt(acc[4] * acc[4] + acc[5] * acc[5] + acc[6] * acc[6])
                x, y, z, q = st[5]             # the roller's axle is its link z: the quaternion's third column
                axle = (2.0 * (x * z + q * y), 2.0 * (y * z - q * x), 1.0 - 2.0 * (x * x + y * y))
                point = (acc[1] / w, acc[2] / w, acc[3] / w)
                normal = (acc[4] / norm, acc[5] / norm, acc[6] / norm)
                if law is not None:
                    across, forward = roller_slip(st[6], st[7], st[0], point, normal, axle)
                    targets[k] = cornering_ratio(slip_angle(across, forward, law.min_speed), law)
                fork = forks.get(k)
                if fork is not None:
                    direction = across_track(axle, normal)
                    if direction is not None:
                        x, y, z, q = fork[5]   # the yaw axis is the fork's link y: the quaternion's second column
                        yaw_axis = (2.0 * (x * y - q * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + q * x))
                        torques[lever[k]] = slide_torque(point, st[0], acc[7:10], direction, yaw_axis)
        if law is None:
            return
        ratios, applied = self._corner_ratio, self._corner_applied
        dt = self.dt
        for k, j in enumerate(self._corner_links):
            r = ratios[k] = follow(ratios[k], targets[k], dt, law)
            if abs(r - applied[k]) > RATIO_RESOLUTION * applied[k]:
                applied[k] = r
                p.changeDynamics(rid, j, anisotropicFriction=[1.0, 1.0, r], physicsClientId=c)

    def caster_lever_torques(self) -> np.ndarray:
        """(3, casters): N m added on each caster's yaw joint in the last physics step by `roller_yaw.lever: foot`
        (mpc3_sim.caster_lever), rear to front; zeros with `lever: contact` or for a caster off the wall."""
        return np.array(self._lever_torques).reshape(3, -1)

    def lateral_friction_ratios(self) -> np.ndarray:
        """(3, rollers): each roller's friction limit across the track over the one along it, rear to front, as
        applied in the last physics step (fixed without cornering)."""
        return np.array(self._corner_applied).reshape(3, -1)

    def step(self, track_torques: Sequence[float], substeps: int = 1) -> None:
        """Apply `track_torques` (N m on track_a..c, positive drives forward) for `substeps` physics steps."""
        tau = np.asarray(track_torques, dtype=float).reshape(-1)
        if tau.shape != (3,) or not np.all(np.isfinite(tau)):
            raise ValueError(f"track_torques must be 3 finite values, got {track_torques!r}")
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self._last_torques = tau.copy()
        for _ in range(int(substeps)):
            self._physics_step()
            self.step_count += 1
            self.time = self.step_count * self.dt

    def _physics_step(self) -> None:
        """One physics step with the per-step laws applied: the clock is the caller's (step, or _settle before
        t = 0)."""
        self._apply_cornering()      # first: it sets the casters' lever torques that the springs add
        self._apply_springs()
        if self._planes:
            self._place_planes()
        p.stepSimulation(physicsClientId=self._client)

    def reset(self) -> None:
        """Back to the insertion state at time 0 (the world is rebuilt, so a reset run repeats bit for bit)."""
        self._build()

    def hold_body(self) -> None:
        """Hold the body where it is now (a fixed constraint to the world, its velocity zeroed); the modules, their
        springs and the tracks stay free. Undone by reset()."""
        if self._hold is not None:
            return
        c = self._client
        pos, orn = p.getBasePositionAndOrientation(self._robot, physicsClientId=c)
        p.resetBaseVelocity(self._robot, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=c)
        self._hold = p.createConstraint(self._robot, -1, -1, -1, p.JOINT_FIXED, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0],
                                        pos, childFrameOrientation=orn, physicsClientId=c)
        p.changeConstraint(self._hold, maxForce=1e6, physicsClientId=c)
        self._cache.clear()

    @property
    def body_held(self) -> bool:
        return self._hold is not None

    def close(self) -> None:
        if self._client is not None and p.isConnected(self._client):
            p.disconnect(self._client)
        self._client = None

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ queries
    def _cached(self, key: str) -> object | None:
        hit = self._cache.get(key)
        return hit[1] if hit is not None and hit[0] == self.step_count else None

    def joint_state(self) -> JointSnapshot:
        """Every joint (read once per physics step; the arrays are read-only)."""
        hit = self._cached("joints")
        if hit is not None:
            return hit  # type: ignore[return-value]
        states = p.getJointStates(self._robot, self._joint_index, physicsClientId=self._client)
        pos = np.array([s[0] for s in states])
        vel = np.array([s[1] for s in states])
        eff = np.zeros(len(states))
        eff[:3] = self._last_torques
        eff[self._spring_slots] = self._spring_efforts
        for a in (pos, vel, eff):
            a.setflags(write=False)
        snap = JointSnapshot(self.joint_names, pos, vel, eff)
        self._cache["joints"] = (self.step_count, snap)
        return snap

    def track_speeds(self) -> np.ndarray:
        """m/s, surface speed of each track: drive joint velocity times the sprocket radius."""
        return self.joint_state().velocity[:3] * self.robot.module.track.sprocket_radius

    def body_state(self) -> BodyState:
        c = self._client
        pos, orn = p.getBasePositionAndOrientation(self._robot, physicsClientId=c)
        lin, ang = p.getBaseVelocity(self._robot, physicsClientId=c)
        return BodyState(np.array(pos), np.array(orn), np.array(lin), np.array(ang))

    def module_poses(self) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        states = p.getLinkStates(self._robot, self._frames, physicsClientId=self._client)
        return tuple((np.array(s[4]), np.array(s[5])) for s in states)

    def _project_near(self, pos: np.ndarray) -> tuple[float, float, int]:
        """(s, distance, section) of the nearest centreline point, searched in the sections next to the last
        one found (the body moves a few mm per step), with the straight extensions beyond both ends."""
        net = self.network
        last = len(net.sections) - 1
        best = (math.inf, 0.0, 0)
        for i in range(max(0, self._section - 1), min(last, self._section + 1) + 1):
            sec = net.sections[i]
            u, d = sec.nearest_local(pos)
            if d < best[0]:
                best = (d, sec.s_start + u, i)
        d, s, i = best
        if i == last and s >= net.length:
            beyond = float((pos - net.end.position) @ net.end.tangent)
            if beyond > 0.0:
                s = net.length + beyond
                d = float(np.linalg.norm(pos - net.end.advanced(beyond).position))
        elif i == 0 and s <= 0.0:
            before = float((pos - net.start.position) @ net.start.tangent)
            if before < 0.0:
                s = before
                d = float(np.linalg.norm(pos - net.start.advanced(before).position))
        self._section = i
        return s, d, i

    def progress(self) -> Progress:
        """Where the body is (projected once per physics step)."""
        hit = self._cached("progress")
        if hit is not None:
            return hit  # type: ignore[return-value]
        pos, orn = p.getBasePositionAndOrientation(self._robot, physicsClientId=self._client)
        s, dist, section = self._project_near(np.asarray(pos))
        sec = self.network.sections[section]
        inside = sec.s_start <= s <= sec.s_start + sec.length
        f = sec.frame_at_local(s - sec.s_start) if inside else self.network.frame_at(s)
        rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        y = rot[:, 1]
        mu = math.atan2(float(y @ f.binormal), float(y @ f.normal)) % (2.0 * math.pi)
        pr = Progress(s, section, mu, dist, s > self.network.length, s < 0.0)
        self._cache["progress"] = (self.step_count, pr)
        return pr

    def pipe_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        verts, tris, base = [], [], 0
        for mesh in self._meshes:
            verts.append(mesh.vertices)
            tris.append(mesh.indices + base)
            base += len(mesh.vertices)
        return np.concatenate(verts), np.concatenate(tris)

    def contacts(self) -> tuple[TrackContact, TrackContact, TrackContact]:
        c, rid = self._client, self._robot
        points: list[list[tuple]] = [[], [], []]
        for pipe in self._pipe_ids:
            for cp in p.getContactPoints(bodyA=rid, bodyB=pipe, physicsClientId=c):
                track = self._roller_track.get(cp[3])
                if track is not None and cp[9] > 0.0:
                    points[track].append(cp)
        links = self._corner_links + self._frames   # every roller, then the module frames
        states = p.getLinkStates(rid, links, computeLinkVelocity=1, physicsClientId=c)
        by_link = dict(zip(links, states, strict=True))
        out = []
        for i in range(3):
            fs = by_link[self._frames[i]]
            frame_rot = np.array(p.getMatrixFromQuaternion(fs[5])).reshape(3, 3)
            rollers = {j: by_link[j] for j in self._rollers[i]}
            out.append(contact_math.track_contact(points[i], frame_rot, fs, rollers,
                                                  self.robot.module.track.roller_radius, TrackContact))
        return out[0], out[1], out[2]
