"""Kim et al. track speeds against the paper's numbers, the closed-form mean, and the network lookup."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc3_common.config import config_dir, load_network
from mpc3_common.geometry import PipeNetwork
from mpc3_common.interfaces import TRACK_NAMES
from mpc3_common.kinematics import (
    angle_difference_deg,
    contact_band_error,
    kim_track_speeds,
    mean_track_speed,
    rigid_row_contacts,
    rigid_row_track_speeds,
    robot_path_length,
    roller_heading,
    theoretical_track_speeds,
    track_angles,
    track_path_radius,
)

V = 0.05024  # m/s, the paper's mean track speed
R = 0.4188  # m, bend centreline radius
r = 0.1379  # m, contact radius


def paper() -> PipeNetwork:
    return PipeNetwork.from_config(load_network(config_dir() / "networks" / "paper.yaml"))


def test_track_names_and_angles():
    assert TRACK_NAMES == ("track_a", "track_b", "track_c")
    np.testing.assert_allclose(track_angles(0.3), [0.3, 0.3 + 2 * math.pi / 3, 0.3 + 4 * math.pi / 3])


@pytest.mark.parametrize(
    ("mu_deg", "expected_mm_s"),
    [(0, (33.69, 58.51, 58.51)), (30, (35.91, 64.57, 50.24)), (60, (41.96, 66.78, 41.96))],
)
def test_paper_values(mu_deg, expected_mm_s):
    speeds = kim_track_speeds(V, R, r, math.radians(mu_deg)) * 1000.0
    np.testing.assert_allclose(speeds, expected_mm_s, atol=0.02)


def test_path_radius_is_the_track_circle():
    np.testing.assert_allclose(track_path_radius(R, r, 0.0), [R - r, R + r / 2, R + r / 2])
    np.testing.assert_allclose(kim_track_speeds(V, R, r, 0.0), V * track_path_radius(R, r, 0.0) / R)


def test_plane_shifts_the_orientation():
    for mu, plane in [(0.2, 0.5), (1.0, -2.0), (3.0, math.pi)]:
        np.testing.assert_allclose(kim_track_speeds(V, R, r, mu, plane), kim_track_speeds(V, R, r, mu - plane))
    # a bend turning toward b (plane 90 deg) at mu = 90 deg puts track A on its inner side
    np.testing.assert_allclose(kim_track_speeds(V, R, r, math.pi / 2, math.pi / 2)[0], V * (R - r) / R)


def test_roller_heading_follows_the_path_geodesic_turn():
    x = 0.08  # m, the model's front roller
    # inner (A at mu = 0) and outer side (A at mu = 180 deg): the path runs straight under the track
    assert roller_heading(R, r, 0.0, x)[0] == pytest.approx(0.0, abs=1e-15)
    assert roller_heading(R, r, math.pi, x)[0] == pytest.approx(0.0, abs=1e-12)
    # on the flank the path is a circle of radius R about the bend axis, seen face on: atan(x / R), 10.8 deg
    assert roller_heading(R, r, math.pi / 2, x)[0] == pytest.approx(math.atan(x / R))
    assert math.degrees(roller_heading(R, r, math.pi / 2, x)[0]) == pytest.approx(10.82, abs=0.01)
    # the rear roller turns the other way (the track bends into an arc), the plane shifts the orientation
    np.testing.assert_allclose(roller_heading(R, r, 0.7, -x), -roller_heading(R, r, 0.7, x))
    np.testing.assert_allclose(roller_heading(R, r, 1.2, x, plane=0.5), roller_heading(R, r, 0.7, x))
    # independent geometry: a point x ahead on the module's axis moves on a circle about the bend axis; the
    # heading is the angle of that circle's tangent, seen in the wall's tangent plane, off the module's axis
    e_rho, t, b = np.eye(3)[0], np.eye(3)[1], np.eye(3)[2]   # from the bend axis out, travel, the bend axis
    for alpha in np.linspace(0.1, 3.0, 12):
        u = -math.cos(alpha) * e_rho + math.sin(alpha) * b    # toward the track (alpha from the inner side)
        p = R * e_rho + r * u + x * t
        tangent = np.cross(b, p)
        in_plane = tangent - (tangent @ u) * u
        heading = math.atan2(np.linalg.norm(np.cross(t, in_plane)), t @ in_plane)
        assert abs(roller_heading(R, r, alpha, x)[0]) == pytest.approx(heading, rel=1e-9)


@given(
    v=st.floats(-1.0, 1.0), bend=st.floats(0.2, 5.0), contact=st.floats(0.0, 0.19),
    mu=st.floats(-10.0, 10.0), plane=st.floats(-10.0, 10.0),
)
def test_three_tracks_average_to_v(v, bend, contact, mu, plane):
    speeds = kim_track_speeds(v, bend, contact, mu, plane)
    assert mean_track_speed(speeds) == pytest.approx(v, abs=1e-12)
    assert np.all(np.sign(speeds) * np.sign(v) >= 0)  # R > r: no track runs backward


def test_invalid_radii_refused():
    with pytest.raises(ValueError):
        kim_track_speeds(V, 0.0, r, 0.0)
    with pytest.raises(ValueError):
        kim_track_speeds(V, R, -0.1, 0.0)
    with pytest.raises(ValueError):
        mean_track_speed(np.ones(2))


def test_mean_track_speed_vectorised():
    speeds = np.stack([kim_track_speeds(V, R, r, mu) for mu in np.linspace(0, 2, 5)])
    np.testing.assert_allclose(mean_track_speed(speeds), np.full(5, V))


def test_theoretical_speeds_along_the_paper_network():
    net = paper()
    mu = math.radians(30)
    starts = net.section_starts
    np.testing.assert_allclose(theoretical_track_speeds(net, 0.2, mu, V), [V] * 3)
    for s in (starts[1] + 0.1, starts[3] + 0.5):  # elbow and U-bend: same inner side, same speeds
        np.testing.assert_allclose(theoretical_track_speeds(net, s, mu, V) * 1000, [35.91, 64.57, 50.24], atol=0.02)
    np.testing.assert_allclose(theoretical_track_speeds(net, starts[2] + 0.1, mu, V), [V] * 3)
    np.testing.assert_allclose(theoretical_track_speeds(net, net.length + 0.1, mu, V), [V] * 3)
    np.testing.assert_allclose(theoretical_track_speeds(net, -0.1, mu, V), [V] * 3)


ROW = (-0.08, 0.0, 0.08)   # m, the model's roller centres along the module
ROLLER = 0.040             # m, their radius


def test_rigid_row_single_roller_is_kim():
    # one roller at the module's middle touches on the track's own path: Kim's law exactly, at any orientation
    for mu in np.linspace(0.0, 2 * math.pi, 13):
        np.testing.assert_allclose(rigid_row_track_speeds(V, R, r, mu, [0.0], ROLLER),
                                   kim_track_speeds(V, R, r, mu), rtol=1e-12)


def test_rigid_row_touches_in_the_middle_inside_and_at_the_ends_outside():
    # inner side (convex along the track): the middle roller touches on Kim's path, the ends stay off
    gaps, radii = rigid_row_contacts(R, r, 0.0, ROW, ROLLER)
    assert gaps[1] == 0.0 and np.all(gaps[[0, 2]] > 5e-3)
    assert radii[1] == pytest.approx(R - r, rel=1e-12)
    # outer side (concave): the end rollers touch the outer wall circle R + r, the middle one stays off
    gaps, radii = rigid_row_contacts(R, r, math.pi, ROW, ROLLER)
    assert gaps[1] > 5e-3 and np.all(gaps[[0, 2]] < 1e-9)
    np.testing.assert_allclose(radii[[0, 2]], R + r, rtol=1e-9)


def test_rigid_row_contacts_against_brute_force_geometry():
    # independent: push the row out along u until a roller centre gets r - a from the centre circle (a fine
    # grid), and find each sphere's nearest wall point by sampling the torus
    e_rho, t, b = np.eye(3)[0], np.eye(3)[1], np.eye(3)[2]
    xs = np.array(ROW)

    def centres(d, u):
        return R * e_rho + d * u + xs[:, None] * t

    def off_centre(d, u):
        c = centres(d, u)
        return np.hypot(np.hypot(c[:, 0], c[:, 1]) - R, c[:, 2])

    for alpha in (0.4, 1.3, 2.1, 2.9):
        u = -math.cos(alpha) * e_rho + math.sin(alpha) * b
        off = functools.partial(off_centre, u=u)
        ds = np.linspace(0.0, r - ROLLER, 200001)
        d = max(dd for dd in ds[::1000] if off(dd).max() <= r - ROLLER)
        d = max(dd for dd in ds[(ds >= d) & (ds <= d + 1e-3)] if off(dd).max() <= r - ROLLER)
        gaps, radii = rigid_row_contacts(R, r, alpha, ROW, ROLLER)
        np.testing.assert_allclose(gaps, (r - ROLLER) - off(d), atol=2e-6)
        for k, c in enumerate(centres(d, u)):
            theta0, phi0, span = 0.0, math.pi, (0.5, math.pi)
            for _ in range(4):        # a grid over the torus, refined around its nearest point
                theta, phi = np.meshgrid(np.linspace(theta0 - span[0], theta0 + span[0], 201),
                                         np.linspace(phi0 - span[1], phi0 + span[1], 201))
                wall = np.stack([(R + r * np.cos(phi)) * np.cos(theta), (R + r * np.cos(phi)) * np.sin(theta),
                                 r * np.sin(phi)], axis=-1).reshape(-1, 3)
                i = np.argmin(np.linalg.norm(wall - c, axis=1))
                theta0, phi0, span = theta.ravel()[i], phi.ravel()[i], (span[0] / 20, span[1] / 20)
            assert radii[k] == pytest.approx(math.hypot(wall[i, 0], wall[i, 1]), abs=1e-6)


def test_rigid_row_speeds_against_kim():
    for mu in np.linspace(0.0, 2 * math.pi, 25):
        speeds = rigid_row_track_speeds(V, R, r, mu, ROW, ROLLER)
        assert mean_track_speed(speeds) == pytest.approx(V, rel=1e-12)
    # mu = 60 deg: A and C on the inner half touch in the middle, B on the outer meridian at R + r: Kim exactly
    mu = math.radians(60)
    np.testing.assert_allclose(rigid_row_track_speeds(V, R, r, mu, ROW, ROLLER), kim_track_speeds(V, R, r, mu),
                               rtol=1e-9)
    # mu = 0: B and C touch with their ends, farther from the bend's axis than their middles: faster than Kim,
    # and the mean held, A slower
    err = rigid_row_track_speeds(V, R, r, 0.0, ROW, ROLLER) / kim_track_speeds(V, R, r, 0.0) - 1.0
    assert err[0] < -0.005 and err[1] > 0.001 and err[1] == pytest.approx(err[2], rel=1e-9)
    net = paper()
    s = net.section_starts[1] + 0.3
    np.testing.assert_allclose(theoretical_track_speeds(net, s, mu, V, rigid_row=(ROW, ROLLER)),
                               rigid_row_track_speeds(V, R, r, mu, ROW, ROLLER), rtol=1e-6)
    with pytest.raises(ValueError):
        rigid_row_contacts(R, r, 0.0, ROW, r)


def test_robot_path_length_paper():
    net = paper()
    assert robot_path_length(net, 0.200) == pytest.approx(2.82349, abs=1e-4)
    with pytest.raises(ValueError):
        robot_path_length(net, -0.1)
    with pytest.raises(ValueError):
        robot_path_length(net, net.length)


def test_a_speed_inside_the_contact_band_is_no_error_and_beyond_it_counts_from_the_nearer_edge():
    kim, rigid = np.array([0.040, 0.060, 0.050]), np.array([0.041, 0.059, 0.050])
    measured = np.array([0.0405, 0.0606, 0.0495])
    np.testing.assert_allclose(contact_band_error(measured, kim, rigid), [0.0, 1.0, -1.0])
    np.testing.assert_allclose(contact_band_error(measured, rigid, kim), [0.0, 1.0, -1.0])     # either order
    assert np.isnan(contact_band_error([np.nan], [0.05], [0.05])).all()


@pytest.mark.parametrize(("a", "b", "d"), [(359.0, 1.0, -2.0), (1.0, 359.0, 2.0), (180.0, 0.0, 180.0),
                                           (45.4, 45.0, 0.4), (-90.0, 270.0, 0.0)])
def test_an_orientation_difference_wraps_around(a, b, d):
    assert angle_difference_deg(a, b) == pytest.approx(d, abs=1e-12)


def test_an_orientation_difference_with_nan_is_nan():
    assert math.isnan(angle_difference_deg(math.nan, 10.0))
