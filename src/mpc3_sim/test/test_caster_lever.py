"""mpc3_sim.caster_lever: the torque that moves a caster roller's across-track force from its contact to its foot."""

from __future__ import annotations

import numpy as np
import pytest

from mpc3_sim.caster_lever import slide_torque
from mpc3_sim.cornering import across_track

R = 0.04
CENTRE = (0.0, 0.0, 0.0)
YAW = (0.0, 1.0, 0.0)           # the module's radial axis, toward the wall at y = -R below the centre
ACROSS = (0.0, 0.0, 1.0)        # the axle: x is along the track
TRAIL = 0.010                   # the yaw pivot, ahead of the roller centre


def moment_about_pivot(point, force) -> float:
    pivot = np.array([TRAIL, 0.0, 0.0])
    return float(np.cross(np.asarray(point) - pivot, force) @ YAW)


def test_a_contact_under_the_centre_needs_no_correction():
    assert slide_torque((0.0, -R, 0.0), CENTRE, (0.0, 0.0, 7.0), ACROSS, YAW) == pytest.approx(0.0, abs=1e-15)


def test_a_contact_slid_along_the_track_is_moved_back_to_the_foot():
    # the outer wall's contact 5.7 mm behind the foot: the lever about the pivot grows from 10 to 15.7 mm
    f = 8.0
    tau = slide_torque((-0.0057, -R, 0.0), CENTRE, (0.0, 0.0, f), ACROSS, YAW)
    assert tau == pytest.approx(-0.0057 * f)
    assert moment_about_pivot((-0.0057, -R, 0.0), (0.0, 0.0, f)) == pytest.approx((TRAIL + 0.0057) * f)


@pytest.mark.parametrize("seed", range(5))
def test_with_the_correction_every_caster_has_the_lever_of_its_trail(seed):
    """The across force's moment about the yaw pivot, plus the torque, is the force acting at the foot."""
    rng = np.random.default_rng(seed)
    contact = (rng.uniform(-0.008, 0.008), -R + rng.uniform(-1e-3, 0.0), rng.uniform(-0.004, 0.004))
    friction = rng.normal(0.0, 5.0, 3)
    f_across = np.asarray(ACROSS) * (friction @ ACROSS)
    tau = slide_torque(contact, CENTRE, tuple(friction), ACROSS, YAW)
    assert moment_about_pivot(contact, f_across) + tau == pytest.approx(moment_about_pivot((0.0, -R, 0.0), f_across))
    assert moment_about_pivot((0.0, -R, 0.0), f_across) == pytest.approx(TRAIL * (friction @ ACROSS))


def test_forces_along_the_track_or_the_normal_keep_their_moments():
    contact = (-0.0057, -R, 0.002)
    for force in [(9.0, 0.0, 0.0), (0.0, 20.0, 0.0)]:
        assert slide_torque(contact, CENTRE, force, ACROSS, YAW) == 0.0


def test_the_direction_across_is_the_axle_laid_into_the_wall():
    t = across_track((0.0, 0.3, 1.0), (0.0, 1.0, 0.0))
    assert t == pytest.approx((0.0, 0.0, 1.0))
    assert across_track((0.0, 1.0, 0.0), (0.0, 1.0, 0.0)) is None
