"""The PyBullet world: insertion state, determinism, reset, contacts, and a short vertical climb."""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest

from mpc3_common.config import config_dir, load_network, load_robot
from mpc3_common.geometry import PipeNetwork
from mpc3_sim.robot_model import MODULES, geared_rollers
from mpc3_sim.world import SimWorld, WorldSettings, body_wall_reach

ROBOT = load_robot(config_dir() / "robot.yaml")
TRACK_RATE = 12.0 * 2.0 * math.pi / 60.0      # rad/s: 12 rpm, the 3-OOD's output at 120 rpm input
V_TRACK = TRACK_RATE * 0.04                     # 50.27 mm/s


def network(name: str = "paper") -> PipeNetwork:
    return PipeNetwork.from_config(load_network(config_dir() / "networks" / f"{name}.yaml"))


class MeanAngleServo:
    """Test driver: EQUAL torque on the three tracks, a spring-damper pulling the mean track angle to 12 rpm x t."""

    def __init__(self, stiffness: float = 2.0, damping: float = 0.1, limit: float = 1.5) -> None:
        self.k, self.d, self.limit = stiffness, damping, limit

    def torque(self, t: float, angles: np.ndarray, speeds: np.ndarray) -> float:
        tau = self.k * (TRACK_RATE * t - angles.mean()) + self.d * (TRACK_RATE - speeds.mean())
        return float(np.clip(tau, -self.limit, self.limit))

    def drive(self, world: SimWorld, seconds: float, each=None) -> None:
        end = world.time + seconds
        while world.time < end - 1e-12:
            js = world.joint_state()
            world.step([self.torque(world.time, js.position[:3], js.velocity[:3])] * 3)
            if each is not None:
                each(world)


@pytest.fixture(scope="module")
def paper():
    return network()


@pytest.mark.parametrize("mu_deg", [0.0, 30.0, 200.0])
def test_insertion_state(paper, mu_deg):
    with SimWorld(ROBOT, paper, mu_deg, WorldSettings(settle_time=0.0)) as w:   # as inserted, not yet settled
        pr = w.progress()
        assert pr.s == pytest.approx(0.1, abs=1e-9)
        assert pr.offset == pytest.approx(0.0, abs=1e-9)
        assert math.degrees(pr.mu) == pytest.approx(mu_deg, abs=1e-6)
        js = w.joint_state()
        assert js.names == w.joint_names
        idx = [w.joint_names.index(f"module_{x}_slide") for x in "abc"]
        # preloaded for the round pipe, then each module extended until a roller touches the faceted wall,
        # which lies up to r (1 / cos(pi / facets) - 1) farther out between facet middles
        preload = ROBOT.module.extended_contact_radius - paper.inner_radius
        facet_gap = paper.inner_radius * (1.0 / math.cos(math.pi / WorldSettings().wall_facets) - 1.0)
        assert np.all(js.position[idx] <= preload + 1e-12)
        assert np.all(js.position[idx] >= preload - facet_gap - 1e-9)
        for row in w._rollers:
            gaps = [pt[8] for pipe in w._pipe_ids for j in row
                    for pt in pybullet.getClosestPoints(w._robot, pipe, 0.002, linkIndexA=j,
                                                        physicsClientId=w._client)]
            assert min(gaps) == pytest.approx(0.0, abs=1e-6)
        assert np.all(js.velocity == 0.0)
        assert w.time == 0.0 and w.step_count == 0
        # module A's contact direction is at mu about t from n
        f = paper.frame_at(0.1)
        pos_a = w.module_poses()[0][0]
        d = pos_a - f.position
        assert math.degrees(math.atan2(d @ f.binormal, d @ f.normal)) % 360 == pytest.approx(mu_deg, abs=1e-6)


def test_insertion_on_the_exact_wall(paper):
    """wall_contact: exact: each module extended until its nearest roller touches the exact wall
    (mpc3_common.wall_contact), which in the round pipe is the preload itself; each roller's plane lies tangent
    at its touch, where Bullet finds it."""
    with SimWorld(ROBOT, paper, 30.0, WorldSettings(wall_contact="exact", settle_time=0.0)) as w:
        js = w.joint_state()
        idx = [w.joint_names.index(f"module_{x}_slide") for x in "abc"]
        preload = ROBOT.module.extended_contact_radius - paper.inner_radius
        np.testing.assert_allclose(js.position[idx], preload, atol=1e-9)
        touches = dict(zip(w._corner_links, w._roller_touches(), strict=True))
        for row in w._rollers:
            assert min(touches[j].gap for j in row) == pytest.approx(0.0, abs=1e-9)
        for plane, j in zip(w._planes, w._corner_links, strict=True):
            pts = pybullet.getClosestPoints(w._robot, plane, 0.01, linkIndexA=j, physicsClientId=w._client)
            assert len(pts) == 1 and pts[0][8] == pytest.approx(touches[j].gap, abs=1e-9)


def test_same_torques_give_bit_identical_states(paper):
    worlds = [SimWorld(ROBOT, paper, 30.0) for _ in range(2)]
    servo = MeanAngleServo()
    try:
        for _ in range(240):
            js = worlds[0].joint_state()
            tau = servo.torque(worlds[0].time, js.position[:3], js.velocity[:3])
            for w in worlds:
                w.step([tau, tau, tau])
        a, b = (w.joint_state() for w in worlds)
        assert np.array_equal(a.position, b.position) and np.array_equal(a.velocity, b.velocity)
        assert np.array_equal(worlds[0].body_state().position, worlds[1].body_state().position)
        first = worlds[0].joint_state()
        worlds[0].reset()
        assert worlds[0].time == 0.0
        for _ in range(240):
            js = worlds[0].joint_state()
            worlds[0].step([servo.torque(worlds[0].time, js.position[:3], js.velocity[:3])] * 3)
        assert np.array_equal(worlds[0].joint_state().position, first.position)
    finally:
        for w in worlds:
            w.close()


def test_vertical_climb_track_speeds_and_traction(paper):
    with SimWorld(ROBOT, paper, 0.0) as w:
        servo = MeanAngleServo()
        servo.drive(w, 2.0)
        speeds, ground, slip, carried = [], [], [], []

        def sample(world):
            speeds.append(world.joint_state().velocity[:3] * 0.04)
            contacts = world.contacts()
            ground.append([c.ground_speed for c in contacts])
            slip.append([c.slip_velocity_along for c in contacts])
            carried.append(sum(c.friction_along for c in contacts))

        servo.drive(w, 2.0, each=sample)
        mean = np.mean(speeds, axis=0)
        assert mean == pytest.approx([V_TRACK] * 3, rel=0.01)
        # the contact patches move with the tracks (means: a single step's ground speed is +-5 mm/s noisy); with
        # the grip across following the slip angle (cornering) a climbing track creeps back 0.2-0.3 mm/s
        assert np.mean(ground, axis=0) == pytest.approx(mean, rel=0.015)
        # the slip itself: a single step's is up to +-4 mm/s (the solver's contact velocity); its mean is the creep
        assert np.all(np.abs(np.mean(slip, axis=0)) < 5e-4), np.mean(slip, axis=0)
        pr = w.progress()
        assert pr.s == pytest.approx(0.1 + 4.0 * V_TRACK, abs=0.01)
        assert pr.offset < 1e-3
        contacts = w.contacts()
        assert all(c.in_contact for c in contacts)
        # at constant speed the wall's friction carries the weight (a single step's sum is +-4 % noisy: its mean);
        # the springs set the normal force (F0 + k x)
        assert np.mean(carried) == pytest.approx(ROBOT.mass * 9.81, rel=0.01)
        s = ROBOT.module.spring
        js = w.joint_state()
        for i, c in enumerate(contacts):
            q = js.position[w.joint_names.index(f"module_{'abc'[i]}_slide")]
            assert c.normal_force == pytest.approx(s.pretension + s.stiffness * q, rel=0.01)
            assert np.allclose(c.frame.T @ c.frame, np.eye(3), atol=1e-9)
            # z of the contact frame points from the wall toward the axis
            f = paper.frame_at(pr.s)
            radial = c.position - f.position
            radial -= (radial @ f.tangent) * f.tangent
            assert c.frame[:, 2] @ radial / np.linalg.norm(radial) < -0.99


def test_rollers_stay_geared_through_their_casters_and_the_belt_couples_the_yaws(paper):
    """The JOINT_GEAR constraints couple each roller's spin (relative to its fork) to the drive joint; the yaw
    gears keep front = -rear (the belt bends, it never crabs); the yaw springs report their torque."""
    with SimWorld(ROBOT, paper, 30.0) as w:
        names = w.joint_names
        servo = MeanAngleServo()
        servo.drive(w, 1.0)
        rates = []
        servo.drive(w, 0.5, each=lambda world: rates.append(world.joint_state().velocity))
        mean = np.mean(rates, axis=0)
        before = w.joint_state()      # the springs of a step act on the state at its start
        w.step([0.2, 0.2, 0.2])
        js = w.joint_state()
        for x in "abc":
            drive = names.index(f"track_{x}")
            assert mean[drive] == pytest.approx(TRACK_RATE, rel=0.01)
            for k in geared_rollers(ROBOT):      # the middle roller turns on the drive joint itself
                roller = names.index(f"track_{x}_roller_{k}")
                assert mean[roller] == pytest.approx(mean[drive], rel=5e-3)   # as without casters
                assert js.velocity[roller] == pytest.approx(js.velocity[drive], rel=0.03)
            rear, front = (names.index(f"track_{x}_roller_{k}_yaw") for k in (0, 2))
            # the gear is a soft constraint (erp 0.2): about 1e-4 rad of play on yaws of about 3e-3 rad
            assert js.position[front] == pytest.approx(-js.position[rear], abs=2.5e-4)
            y = ROBOT.module.track.roller_yaw
            assert js.effort[front] == pytest.approx(
                y.stiffness * before.position[front] + y.damping * before.velocity[front], abs=1e-9)


def test_efforts_report_torques_and_spring_forces(paper):
    with SimWorld(ROBOT, paper, 0.0) as w:
        w.step([0.1, 0.2, 0.3], substeps=2)
        assert w.step_count == 2 and w.time == pytest.approx(2 / 240)
        js = w.joint_state()
        assert js.effort[:3] == pytest.approx([0.1, 0.2, 0.3])
        i = w.joint_names.index("module_a_slide")
        assert js.effort[i] > ROBOT.module.spring.pretension


@pytest.mark.parametrize("bad", [[1.0, 2.0], [math.nan, 0.0, 0.0], [0.0, math.inf, 0.0]])
def test_bad_torques_are_refused(paper, bad):
    with SimWorld(ROBOT, paper, 0.0) as w, pytest.raises(ValueError):
        w.step(bad)


def test_pipe_mesh_and_low_friction_patch_bodies():
    net = network("paper_low_friction")
    with SimWorld(ROBOT, net, 0.0, WorldSettings()) as w:
        v, t = w.pipe_mesh()
        assert v.shape[1] == 3 and t.shape[1] == 3 and t.max() < len(v)
        assert len(w._pipe_ids) == 2


def test_each_roller_touches_its_own_plane_with_the_friction_of_the_wall_under_it():
    """The exact wall: one plane per roller and no wall mesh; a plane under a low-friction patch takes the
    patch's friction, the others the wall's."""
    net = network("paper_low_friction")
    elbow = net.sections[1]
    with SimWorld(ROBOT, net, 0.0, WorldSettings(wall_contact="exact"),
                  start_s=elbow.s_start + elbow.length / 2) as w:   # track A on the patch
        assert w._pipe_ids == w._planes and len(w._planes) == 9
        w.step([0.0, 0.0, 0.0], 24)
        frictions = []
        for plane, touch in zip(w._planes, w._roller_touches(), strict=True):
            patch = net.friction_at(touch.s, touch.angle)
            frictions.append(pybullet.getDynamicsInfo(plane, -1, physicsClientId=w._client)[1])
            assert frictions[-1] == pytest.approx(ROBOT.wall_friction if patch is None else patch)
        assert frictions[:3] == [0.1] * 3 and frictions[3:] == [ROBOT.wall_friction] * 6
        points = pybullet.getContactPoints(bodyA=w._robot, physicsClientId=w._client)
        # every contact is a roller on its own plane
        assert points and all(w._planes[w._corner_links.index(cp[3])] == cp[2] for cp in points)


def test_a_robot_that_does_not_fit_is_refused():
    narrow = network()
    narrow.inner_radius = 0.12
    with pytest.raises(ValueError, match="does not fit"):
        SimWorld(ROBOT, narrow, 0.0)


def test_body_collision_with_the_wall_is_dropped_only_where_it_cannot_happen(paper):
    """The body's box stays 13 mm clear of the paper's wall in the worst case, so its pair is filtered out;
    in a pipe just wide enough for the modules the bound fails and the box keeps colliding."""
    reach = body_wall_reach(ROBOT, paper)
    corner = math.hypot(ROBOT.body.width / 2, ROBOT.body.width / 2)
    assert corner + 2 * ROBOT.module.spring.max_compression < reach < paper.inner_radius
    narrow = network()
    narrow.inner_radius = reach - 1e-3
    assert body_wall_reach(ROBOT, narrow) >= narrow.inner_radius


def test_sim_parameter_defaults_are_the_world_defaults():
    """The sim node's parameter table and WorldSettings state the physics defaults twice (the table is pure, the
    world imports pybullet); they must agree, and a params-file value must reach the world."""
    from mpc3_sim.sim_params import world_settings_values

    assert WorldSettings(**world_settings_values({})) == WorldSettings()
    assert WorldSettings(**world_settings_values({"solver_iterations": 7})).solver_iterations == 7


def test_the_grip_across_each_roller_follows_its_slip_angle(paper):
    law = ROBOT.module.track.cornering
    with SimWorld(ROBOT, paper, 0.0, WorldSettings(settle_time=0.0)) as w:
        assert np.all(w.lateral_friction_ratios() == law.min_ratio)
    with SimWorld(ROBOT, paper, 0.0) as w:
        # settled, the rollers hardly slid sideways while the robot came to rest
        assert w.lateral_friction_ratios().max() < 0.2 * law.max_ratio
        servo = MeanAngleServo()
        servo.drive(w, 1.0)
        rolling = w.lateral_friction_ratios()
        assert rolling.shape == (3, ROBOT.module.track.roller_count)
        # rolling straight up the pipe: little grip across (Bullet's contacts jitter sideways by tenths of a mm/s,
        # which keeps the rollers at 0.03-0.15)
        assert rolling.mean() < 0.2 * law.max_ratio
        assert rolling.max() < 0.4 * law.max_ratio
        # the body shoved sideways at 20 mm/s, along track A's axles (the binormal at mu = 0): A's rollers slide,
        # their slip angle calls for full grip, and within two physics steps the grip has stopped the slide
        sideways = 0.02 * paper.frame_at(w.progress().s).binormal
        pybullet.resetBaseVelocity(w._robot, sideways.tolist(), [0.0, 0.0, 0.0], physicsClientId=w._client)
        servo.drive(w, 1.0 / 240.0)
        # still sliding after the first step (1.6 mm/s; rolling jitters by 0.1-0.3 mm/s)
        assert abs(w.contacts()[0].slip_velocity_across) > 0.001
        servo.drive(w, 1.0 / 240.0)
        assert np.all(w.lateral_friction_ratios()[0] > 0.3 * law.max_ratio)
        servo.drive(w, 1.0 / 240.0)
        assert abs(w.contacts()[0].slip_velocity_across) < 1e-3
        # and, rolling on straight, the grip across relaxes again
        servo.drive(w, 0.2)
        assert w.lateral_friction_ratios()[0].max() < 0.25 * law.max_ratio
        assert np.all(w.lateral_friction_ratios() <= law.max_ratio)


def test_without_cornering_the_ratio_stays_fixed(paper):
    track = ROBOT.module.track.model_copy(update={"cornering": None, "lateral_friction_ratio": 0.3})
    robot = ROBOT.model_copy(update={"module": ROBOT.module.model_copy(update={"track": track})})
    with SimWorld(robot, paper, 0.0) as w:
        MeanAngleServo().drive(w, 0.5)
        assert np.all(w.lateral_friction_ratios() == 0.3)


def with_lever(lever: str, cornering: bool = True):
    yaw = ROBOT.module.track.roller_yaw.model_copy(update={"lever": lever})
    fixed = {} if cornering else {"cornering": None, "lateral_friction_ratio": 0.3}
    track = ROBOT.module.track.model_copy(update={"roller_yaw": yaw, **fixed})
    return ROBOT.model_copy(update={"module": ROBOT.module.model_copy(update={"track": track})})


def expected_lever_torques(w: SimWorld) -> np.ndarray:
    """(3, casters) N m, from the contacts as Bullet reports them (numpy, joint names looked up afresh): each
    caster's across-track friction moved from its contact to the point under its centre, about its fork's y."""
    c, rid = w._client, w._robot
    index = {pybullet.getJointInfo(rid, j, physicsClientId=c)[1].decode(): j
             for j in range(pybullet.getNumJoints(rid, physicsClientId=c))}
    out = np.zeros((3, 2))
    for i, x in enumerate("abc"):
        for m, k in enumerate((0, 2)):
            roller, fork = index[f"track_{x}_roller_{k}"], index[f"track_{x}_roller_{k}_yaw"]
            pts = [cp for cp in pybullet.getContactPoints(bodyA=rid, linkIndexA=roller, physicsClientId=c)
                   if cp[9] > 0.0]
            if not pts:
                continue
            n = np.array([cp[9] for cp in pts])
            point = (n[:, None] * np.array([cp[5] for cp in pts])).sum(0) / n.sum()
            normal = (n[:, None] * np.array([cp[7] for cp in pts])).sum(0)
            normal /= np.linalg.norm(normal)
            friction = sum(cp[10] * np.array(cp[11]) + cp[12] * np.array(cp[13]) for cp in pts)
            rs = pybullet.getLinkState(rid, roller, physicsClientId=c)
            axle = np.array(pybullet.getMatrixFromQuaternion(rs[5])).reshape(3, 3)[:, 2]
            across = axle - (axle @ normal) * normal
            across /= np.linalg.norm(across)
            yaw_axis = np.array(pybullet.getMatrixFromQuaternion(
                pybullet.getLinkState(rid, fork, physicsClientId=c)[5])).reshape(3, 3)[:, 1]
            out[i, m] = -np.cross(point - np.array(rs[0]), across) @ yaw_axis * (friction @ across)
    return out


@pytest.mark.parametrize("cornering", [True, False])
def test_the_foot_lever_moves_each_casters_sideways_force_under_its_centre(paper, cornering):
    """In the elbow at mu = 60, B rides on its casters on the outer wall, whose contacts slide along the rollers:
    the world adds, on each yaw joint, the torque computed from the contacts it stepped from (with the
    cornering law or a fixed ratio across)."""
    with SimWorld(with_lever("foot", cornering), paper, 60.0, start_s=0.85) as w:
        servo = MeanAngleServo()
        servo.drive(w, 0.5)
        for _ in range(10):
            expected = expected_lever_torques(w)
            servo.drive(w, 1.0 / 240.0)
            # rel 1e-5: the world reads the rollers' frames recomputed (with their velocities), the test Bullet's
            # cached ones; the lever is a difference of positions 40 mm apart, so their last digits differ
            assert w.caster_lever_torques() == pytest.approx(expected, rel=1e-5, abs=1e-8)
        # B's casters push sideways at up to several newtons, their contacts mm off the centre
        assert np.abs(w.caster_lever_torques()[1]).max() > 1e-4
    with SimWorld(with_lever("contact", cornering), paper, 60.0, start_s=0.85) as w:
        MeanAngleServo().drive(w, 0.2)
        assert np.all(w.caster_lever_torques() == 0.0)


def test_the_robot_settles_with_its_tracks_held_and_reports_the_holding_torques(paper):
    """Before t = 0 the robot comes to rest on its springs with its tracks held: in the vertical pipe each track
    holds a third of the weight on its sprocket, reported as the drive joint's effort at t = 0. Driven with those
    torques it does not drop (unsettled and unpowered, it falls at about 0.1 m/s within one control step)."""
    with SimWorld(ROBOT, paper, 30.0) as w:
        c, rid = w._client, w._robot
        mass = sum(pybullet.getDynamicsInfo(rid, link, physicsClientId=c)[0]
                   for link in range(-1, pybullet.getNumJoints(rid, physicsClientId=c)))
        weight_share = mass * 9.81 * ROBOT.module.track.sprocket_radius / 3.0
        assert w.time == 0.0 and w.step_count == 0
        js = w.joint_state()
        # together the tracks carry the weight; each its share, as the contacts on the facets divide it
        assert js.effort[:3].sum() == pytest.approx(3 * weight_share, rel=0.02)
        np.testing.assert_allclose(js.effort[:3], weight_share, rtol=0.1)
        assert np.linalg.norm(w.body_state().linear_velocity) < 1e-3
        assert w.progress().s == pytest.approx(0.1, abs=1e-3)
        w.step(js.effort[:3], 8)
        assert np.all(w.track_speeds() > 0.0)
    with SimWorld(ROBOT, paper, 30.0, WorldSettings(settle_time=0.0)) as w:
        w.step([0.0, 0.0, 0.0], 8)
        assert np.all(w.track_speeds() < -0.05)


def with_tilt_friction(torque: float):
    spring = ROBOT.module.spring.model_copy(update={"tilt_friction": torque})
    return ROBOT.model_copy(update={"module": ROBOT.module.model_copy(update={"spring": spring})})


def tilt_rates(robot, paper) -> np.ndarray:
    """(steps, 3) rad/s, each module's tilt rate over 1 s of driving through the mu = 60 elbow."""
    with SimWorld(robot, paper, 60.0, start_s=0.85) as w:
        servo = MeanAngleServo()
        servo.drive(w, 0.2)
        slots = [w.joint_names.index(m.tilt) for m in MODULES]
        rates: list[np.ndarray] = []
        servo.drive(w, 1.0, each=lambda world: rates.append(world.joint_state().velocity[slots]))
    return np.array(rates)


def test_the_tilts_dry_friction_holds_it_through_the_rings_snags(paper):
    """In the mu = 60 elbow the rings' snags rock every frictionless tilt; with the shipped 0.1 N m of dry
    friction A's and C's tilts (on their middle rollers) stand still and B's (on its casters, on the outer wall)
    rocks far less."""
    assert ROBOT.module.spring.tilt_friction == pytest.approx(0.1)     # robot.yaml: the shipped robot has it
    free = tilt_rates(with_tilt_friction(0.0), paper)
    held = tilt_rates(ROBOT, paper)
    still = 1e-3                                                        # rad/s
    assert np.all(np.mean(np.abs(free[:, [0, 2]]) < still, axis=0) < 0.2)
    assert np.all(np.mean(np.abs(held[:, [0, 2]]) < still, axis=0) > 0.95)
    assert np.sqrt(np.mean(held[:, 1] ** 2)) < np.sqrt(np.mean(free[:, 1] ** 2)) / 3.0
