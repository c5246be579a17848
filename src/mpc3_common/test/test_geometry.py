"""PipeNetwork against closed-form cases: lengths, end points, frames, projection, 3-D chains, properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from mpc3_common.config import NetworkConfig, config_dir, load_network
from mpc3_common.geometry import PipeNetwork

R_PAPER = 0.4188
R_PIPE = 0.1379


def network(sections: list[dict], start: dict | None = None, r: float = R_PIPE, patches=()) -> PipeNetwork:
    data = {"name": "t", "inner_radius": r, "sections": sections, "friction_patches": list(patches)}
    if start is not None:
        data["start"] = start
    return PipeNetwork.from_config(NetworkConfig.model_validate(data))


def paper() -> PipeNetwork:
    return PipeNetwork.from_config(load_network(config_dir() / "networks" / "paper.yaml"))


def assert_orthonormal(frame) -> None:
    m = frame.rotation()
    np.testing.assert_allclose(m.T @ m, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(np.cross(frame.tangent, frame.normal), frame.binormal, atol=1e-9)


def test_paper_lengths_match_the_paper():
    net = paper()
    assert [s.kind for s in net.sections] == ["straight", "bend", "straight", "bend", "straight"]
    assert net.sections[1].length == pytest.approx(0.65783, abs=1e-4)
    assert net.sections[3].length == pytest.approx(1.31566, abs=1e-4)
    assert net.length == pytest.approx(3.02349, abs=1e-4)
    np.testing.assert_allclose(net.section_starts, [0.0, 0.55, 0.55 + math.pi / 2 * R_PAPER,
                                                    0.9 + math.pi / 2 * R_PAPER, 0.9 + 1.5 * math.pi * R_PAPER])


def test_paper_end_point_and_frame():
    net = paper()
    # up 0.55 + R, over to x = R, along +x 0.35, U-bend down by 2R, back along -x 0.15
    end = net.frame_at(net.length)
    np.testing.assert_allclose(end.position, [R_PAPER + 0.35 - 0.15, 0.0, 0.55 + R_PAPER - 2 * R_PAPER], atol=1e-12)
    np.testing.assert_allclose(end.tangent, [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(end.normal, [0, 0, 1], atol=1e-12)  # still the inner side of both bends
    elbow_end = net.frame_at(net.section_starts[2])
    np.testing.assert_allclose(elbow_end.position, [R_PAPER, 0, 0.55 + R_PAPER], atol=1e-12)
    np.testing.assert_allclose(elbow_end.normal, [0, 0, -1], atol=1e-12)
    # mid-elbow: 45 deg round the centre (R, 0, 0.55)
    mid = net.frame_at(0.55 + math.pi / 4 * R_PAPER)
    c = math.cos(math.pi / 4)
    np.testing.assert_allclose(mid.position, [R_PAPER * (1 - c), 0, 0.55 + R_PAPER * c], atol=1e-12)
    np.testing.assert_allclose(mid.tangent, [c, 0, c], atol=1e-12)


def test_frames_orthonormal_and_continuous_across_boundaries():
    net = network([
        {"type": "straight", "length": 0.3},
        {"type": "bend", "angle_deg": 70, "radius": 0.4, "plane_deg": 30},
        {"type": "bend", "angle_deg": 110, "radius": 0.3, "plane_deg": -120},
        {"type": "straight", "length": 0.2},
        {"type": "bend", "angle_deg": 45, "radius": 0.5, "plane_deg": 200},
    ])
    for s in np.linspace(-0.5, net.length + 0.5, 301):
        assert_orthonormal(net.frame_at(float(s)))
    for s_b in net.section_starts[1:]:
        before, after = net.frame_at(s_b - 1e-9), net.frame_at(s_b + 1e-9)
        for a, b in zip(before.rotation().T, after.rotation().T, strict=True):
            np.testing.assert_allclose(a, b, atol=1e-8)
        np.testing.assert_allclose(before.position, after.position, atol=1e-8)
    # the frame's derivative: dp/ds = t everywhere (central differences)
    for s in np.linspace(0.01, net.length - 0.01, 50):
        dp = (net.frame_at(s + 1e-6).position - net.frame_at(s - 1e-6).position) / 2e-6
        np.testing.assert_allclose(dp, net.frame_at(s).tangent, atol=1e-6)


def test_bend_is_parallel_transport_and_turns_toward_its_plane():
    # start up (z), n = x, b = y. plane 90: turn toward b = +y. n = x lies on the bend's axis and is kept.
    net = network([{"type": "bend", "angle_deg": 90, "radius": 0.5, "plane_deg": 90}])
    end = net.frame_at(net.length)
    np.testing.assert_allclose(end.position, [0, 0.5, 0.5], atol=1e-12)
    np.testing.assert_allclose(end.tangent, [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(end.normal, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(end.binormal, [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(net.sections[0].centre, [0, 0.5, 0], atol=1e-12)


def test_spatial_chain_closed_form():
    # up, elbow toward n (+x), then a 90 deg bend with plane 90: toward b, which after the elbow is +y.
    net = network([
        {"type": "straight", "length": 1.0},
        {"type": "bend", "angle_deg": 90, "radius": 0.5, "plane_deg": 0},
        {"type": "bend", "angle_deg": 90, "radius": 0.5, "plane_deg": 90},
    ])
    mid = net.frame_at(net.section_starts[2])
    np.testing.assert_allclose(mid.position, [0.5, 0, 1.5], atol=1e-12)
    np.testing.assert_allclose(mid.binormal, [0, 1, 0], atol=1e-12)
    end = net.frame_at(net.length)
    np.testing.assert_allclose(end.position, [1.0, 0.5, 1.5], atol=1e-12)
    np.testing.assert_allclose(end.tangent, [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(end.normal, [0, 0, -1], atol=1e-12)  # on the second bend's axis: kept
    assert np.ptp(net.positions(net.sample(0.05)), axis=0).min() > 0.4  # not planar


def test_full_circle_returns_to_start():
    net = network([{"type": "bend", "angle_deg": 360, "radius": 0.3, "plane_deg": 45}],
                  start={"position": [1, 2, 3], "direction": [1, 0, 0], "normal": [0, 0, 1]})
    start, end = net.frame_at(0.0), net.frame_at(net.length)
    assert net.length == pytest.approx(2 * math.pi * 0.3)
    for a, b in zip(start.rotation().T, end.rotation().T, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)
    np.testing.assert_allclose(end.position, [1, 2, 3], atol=1e-12)
    # the whole circle lies in the plane spanned by t and d = cos45 n + sin45 b, through the start
    axis = net.sections[0].axis
    pts = net.positions(net.sample(0.05))
    np.testing.assert_allclose((pts - [1, 2, 3]) @ axis, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(pts - net.sections[0].centre, axis=1), 0.3, atol=1e-12)


def test_frame_extrapolates_straight_beyond_both_ends():
    net = paper()
    f = net.frame_at(-0.1)
    np.testing.assert_allclose(f.position, [0, 0, -0.1], atol=1e-12)
    g = net.frame_at(net.length + 0.2)
    np.testing.assert_allclose(g.position, net.frame_at(net.length).position + np.array([-0.2, 0, 0]), atol=1e-12)
    p = net.project(g.position + np.array([0, 0.05, 0]))
    assert p.s == pytest.approx(net.length + 0.2)
    assert p.section_index == 4
    q = net.project([0.02, 0, -0.3])
    assert q.s == pytest.approx(-0.3)
    assert q.section_index == 0
    assert q.distance == pytest.approx(0.02)


def test_section_index_at_boundaries_and_clamped():
    net = paper()
    starts = net.section_starts
    assert net.section_index(-1.0) == 0
    assert net.section_index(0.0) == 0
    for i, s_b in enumerate(starts):
        assert net.section_index(float(s_b)) == i
        if i:
            assert net.section_index(float(s_b) - 1e-9) == i - 1
    assert net.section_index(net.length) == 4
    assert net.section_index(net.length + 5) == 4


def test_project_recovers_s_for_points_within_the_radius():
    net = paper()
    rng = np.random.default_rng(3)
    for s in np.linspace(0.0, net.length, 157):
        f = net.frame_at(float(s))
        for _ in range(3):
            a, rho = rng.uniform(0, 2 * math.pi), rng.uniform(0, 0.95 * R_PIPE)
            p = net.project(f.position + rho * f.radial(a))
            assert p.s == pytest.approx(s, abs=1e-9)
            assert p.distance == pytest.approx(rho, abs=1e-9)
            assert p.section_index == net.section_index(float(s))


def test_project_on_a_bend_axis_is_any_arc_point():
    net = network([{"type": "bend", "angle_deg": 180, "radius": 0.4}])
    centre = net.sections[0].centre
    p = net.project(centre + 0.1 * net.sections[0].axis)
    assert 0.0 <= p.s <= net.length
    assert p.distance == pytest.approx(math.hypot(0.4, 0.1))


def test_project_outside_the_arc_picks_the_nearer_end():
    net = network([{"type": "bend", "angle_deg": 90, "radius": 0.5}, {"type": "straight", "length": 0.5}],
                  start={"position": [0, 0, 0], "direction": [0, 0, 1], "normal": [1, 0, 0]})
    # behind the start (below z = 0, on the inner side): nearest is the backward extension
    p = net.project([0.3, 0, -0.2])
    assert p.s == pytest.approx(-0.2)
    assert p.distance == pytest.approx(0.3)


def test_wall_point_and_direction():
    net = paper()
    s = 0.55 + 0.3
    f = net.frame_at(s)
    for a in np.linspace(0, 2 * math.pi, 7):
        w = net.wall_point(s, a)
        u = net.wall_direction(s, a)
        assert np.linalg.norm(u) == pytest.approx(1.0)
        assert np.dot(u, f.tangent) == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(w, f.position + R_PIPE * u, atol=1e-12)
    np.testing.assert_allclose(net.wall_direction(s, 0.0), f.normal, atol=1e-12)
    np.testing.assert_allclose(net.wall_direction(s, math.pi / 2), f.binormal, atol=1e-12)
    # angle 0 is the inner side of the elbow: closer to the centre of curvature than angle pi
    c = net.sections[1].centre
    assert np.linalg.norm(net.wall_point(s, 0.0) - c) == pytest.approx(R_PAPER - R_PIPE)
    assert np.linalg.norm(net.wall_point(s, math.pi) - c) == pytest.approx(R_PAPER + R_PIPE)


def test_sample_includes_ends_and_boundaries():
    net = paper()
    s = net.sample(0.1)
    assert s[0] == 0.0
    assert s[-1] == net.length
    assert np.all(np.diff(s) > 0)
    assert np.diff(s).max() <= 0.1 + 1e-12
    for s_b in net.section_starts:
        assert np.min(np.abs(s - s_b)) < 1e-12
    with pytest.raises(ValueError):
        net.sample(0.0)


def test_friction_patches_exposed():
    net = PipeNetwork.from_config(load_network(config_dir() / "networks" / "paper_low_friction.yaml"))
    assert [p.section for p in net.friction_patches] == [1, 3]
    assert net.friction_patches[0].from_angle == pytest.approx(math.radians(-40))
    s_elbow = 0.55 + 0.2
    assert net.friction_at(s_elbow, 0.0) == pytest.approx(0.1)
    assert net.friction_at(s_elbow, math.radians(39)) == pytest.approx(0.1)
    assert net.friction_at(s_elbow, math.radians(-39) + 2 * math.pi) == pytest.approx(0.1)
    assert net.friction_at(s_elbow, math.radians(120)) is None
    assert net.friction_at(0.2, 0.0) is None  # vertical straight: no patch


def test_self_intersection_found_for_a_fold_back():
    fold = network([
        {"type": "straight", "length": 1.0},
        {"type": "bend", "angle_deg": 180, "radius": 0.15},
        {"type": "straight", "length": 0.5},
        {"type": "bend", "angle_deg": 180, "radius": 0.15},  # turns back onto the first straight
        {"type": "straight", "length": 0.3},
    ])
    hits = fold.self_intersections()
    assert hits
    assert min(d for _, _, d in hits) < R_PIPE / 16  # the legs coincide; found to the sampling step
    hairpin = network([  # legs 2R = 0.3 m apart > 2r = 0.2758 m: a tight but valid U
        {"type": "straight", "length": 1.0},
        {"type": "bend", "angle_deg": 180, "radius": 0.15},
        {"type": "straight", "length": 1.0},
    ])
    assert hairpin.self_intersections() == []
    assert paper().self_intersections() == []


def random_sections(draw_count):
    straight = st.fixed_dictionaries({"type": st.just("straight"), "length": st.floats(0.05, 1.0)})
    bend = st.fixed_dictionaries({
        "type": st.just("bend"),
        "angle_deg": st.floats(1.0, 360.0),
        "radius": st.floats(0.15, 1.0),
        "plane_deg": st.floats(-360.0, 360.0),
    })
    return st.lists(st.one_of(straight, bend), min_size=1, max_size=draw_count)


unit_vectors = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1)


@settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sections=random_sections(6), direction=unit_vectors, normal=unit_vectors, u=st.floats(0.0, 1.0))
def test_property_random_networks(sections, direction, normal, u):
    t = np.asarray(direction) / np.linalg.norm(direction)
    assume(np.linalg.norm(np.cross(t, normal)) > 0.1)
    net = network(sections, start={"position": [0.0, 0.0, 0.0], "direction": list(direction),
                                   "normal": list(normal)})
    s = u * net.length
    f = net.frame_at(s)
    assert_orthonormal(f)
    p = net.project(f.position)
    assert p.distance == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(net.frame_at(p.s).position, f.position, atol=1e-9)
    expected_length = sum(x["length"] if x["type"] == "straight" else math.radians(x["angle_deg"]) * x["radius"]
                          for x in sections)
    assert net.length == pytest.approx(expected_length)
    # where the pipe does not come back near itself, the nearest point is unique: s itself
    assume(len(net.self_intersections(step=0.02)) == 0)
    assert p.s == pytest.approx(s, abs=1e-7)
