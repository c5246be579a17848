"""A sphere's touch of the wall (mpc3_common.wall_contact) against a brute-force search of the wall's surface: in a
straight, in a bend (the torus), across a section boundary, beyond the network's ends, and over a weld bead narrower
than the sphere."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpc3_common.geometry import PipeNetwork, start_frame
from mpc3_common.wall_contact import WallContact
from mpc3_common.wall_features import WeldBead

R = 0.1379     # the paper's inner radius
A = 0.040      # the roller radius


def network(features=()) -> PipeNetwork:
    start = start_frame([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    return PipeNetwork(R, start, [("straight", {"length": 0.5}),
                                  ("bend", {"radius": 0.4, "angle": math.pi / 2, "plane": math.radians(30.0)}),
                                  ("straight", {"length": 0.4})], features=features)


def brute_force(net: PipeNetwork, centre: np.ndarray, s_guess: float, a_guess: float, span: float = 0.08,
                n_s: int = 801, n_a: int = 1201) -> tuple[float, np.ndarray]:
    """(gap, nearest wall point) of a sphere of radius A at `centre`, from the wall sampled on a fine grid about
    (s_guess, a_guess): 0.2 mm along the pipe, 0.07 mm round it."""
    s = np.linspace(s_guess - span, s_guess + span, n_s)
    a = a_guess + np.linspace(-0.3, 0.3, n_a)
    best = (math.inf, None)
    for sv in s:
        f = net.frame_at(float(sv))
        rw = net.wall_radius(sv, a)
        pts = f.position + rw[:, None] * (np.cos(a)[:, None] * f.normal + np.sin(a)[:, None] * f.binormal)
        d = np.linalg.norm(pts - centre, axis=1)
        i = int(np.argmin(d))
        if d[i] < best[0]:
            best = (float(d[i]), pts[i])
    return best[0] - A, best[1]


def sphere_at(net: PipeNetwork, s: float, angle: float, rho: float) -> np.ndarray:
    f = net.frame_at(s)
    return f.position + rho * f.radial(angle)


@pytest.mark.parametrize(("s", "angle"), [(0.2, 0.3), (0.5 + 0.4 * 0.3, 0.0), (0.5 + 0.4 * 0.7, 2.5),
                                          (0.5 + 0.4 * 1.2, -1.9)])
def test_the_touch_of_the_round_wall_is_the_nearest_wall_point(s, angle):
    net = network()
    wall = WallContact(net)
    # pressed 1 mm into the wall, and off the cross-section plane too (moved along the tangent)
    centre = sphere_at(net, s, angle, R - A + 0.001) + 0.004 * net.frame_at(s).tangent
    touch = wall.touch(tuple(centre), A, wall.start_piece(s))
    gap, point = brute_force(net, centre, s, angle)
    assert touch.gap == pytest.approx(-0.001, abs=1e-4)
    assert touch.gap == pytest.approx(gap, abs=1e-7)
    np.testing.assert_allclose(touch.point, point, atol=1e-3)   # the grid's spacing
    # the normal points from the wall into the pipe, through the sphere's centre
    np.testing.assert_allclose(np.asarray(touch.point) + (A + touch.gap) * np.asarray(touch.normal), centre,
                               atol=1e-12)
    assert np.linalg.norm(touch.normal) == pytest.approx(1.0)


def test_the_hint_follows_a_sphere_across_a_section_boundary_and_beyond_the_ends():
    net = network()
    wall = WallContact(net)
    hint = wall.start_piece(0.0)
    for s in np.linspace(-0.3, net.length + 0.3, 400):
        centre = sphere_at(net, float(s), 1.0, R - A)
        touch = wall.touch(tuple(centre), A, hint)
        hint = touch.piece
        assert touch.gap == pytest.approx(0.0, abs=1e-9)
        assert touch.s == pytest.approx(s, abs=1e-9)
    assert hint == len(net.sections) + 1    # the straight extension past the end


def test_the_angle_of_the_touch_is_measured_like_mu():
    net = network()
    net.friction_patches = [object()]   # the angle is worked out only where something depends on it
    wall = WallContact(net)
    for s in (0.2, 0.7, 1.0):
        for angle in (0.0, 1.0, -2.0):
            touch = wall.touch(tuple(sphere_at(net, s, angle, R - A)), A, wall.start_piece(s))
            assert math.remainder(touch.angle - angle, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("ds", [-0.03, -0.012, -0.004, 0.0, 0.003, 0.009, 0.02])
def test_over_a_weld_bead_the_sphere_touches_the_bead_where_it_is_nearest(ds):
    bead = WeldBead(s=0.25, height=0.003, width=0.012)
    net = network([bead])
    wall = WallContact(net)
    # a sphere held where the round wall would leave it 0.5 mm clear
    centre = sphere_at(net, 0.25 + ds, 0.8, R - A - 0.0005)
    touch = wall.touch(tuple(centre), A, wall.start_piece(0.25))
    gap, point = brute_force(net, centre, 0.25 + ds, 0.8, span=0.05, n_s=2001, n_a=201)
    assert touch.gap == pytest.approx(gap, abs=2e-5)
    np.testing.assert_allclose(touch.point, point, atol=5e-4)
    if abs(ds) < 0.006 + A * 0.05:
        assert touch.gap < -0.001      # on the bead, the sphere presses into it
    np.testing.assert_allclose(np.asarray(touch.point) + (A + touch.gap) * np.asarray(touch.normal), centre,
                               atol=1e-9)
