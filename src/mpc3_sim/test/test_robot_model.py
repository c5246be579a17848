"""URDF text of the MPC-III: joint names of the contract, kinematic tree, axes, limits, masses."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from mpc3_common.config import config_dir, load_robot
from mpc3_sim.robot_model import joint_names, robot_urdf

ROBOT = load_robot(config_dir() / "robot.yaml")


@pytest.fixture(scope="module")
def urdf():
    return ET.fromstring(robot_urdf(ROBOT).split("?>", 1)[1])


def test_joint_names_follow_the_contract():
    names = joint_names(ROBOT)
    assert names[:3] == ("track_a", "track_b", "track_c")
    # the middle roller is the sprocket and turns on the drive joint: the rear and front rollers are geared to it
    assert names[3:9] == tuple(f"track_{x}_roller_{k}" for x in "abc" for k in (0, 2))
    assert names[9:15] == tuple(f"module_{x}_{j}" for x in "abc" for j in ("slide", "tilt"))
    # caster joints on the rollers off the tilt pivot (the middle roller runs on the module's own path)
    assert names[15:] == tuple(f"track_{x}_roller_{k}_yaw" for x in "abc" for k in (0, 2))


def test_without_casters_the_rollers_hang_on_the_frame():
    track = ROBOT.module.track.model_copy(update={"roller_yaw": None})
    rigid = ROBOT.model_copy(update={"module": ROBOT.module.model_copy(update={"track": track})})
    assert len(joint_names(rigid)) == 15
    root = ET.fromstring(robot_urdf(rigid).split("?>", 1)[1])
    parents = {j.get("name"): j.find("parent").get("link") for j in root.iter("joint")}
    assert parents["track_a_roller_0"] == "module_a_frame"


def test_urdf_has_every_joint_with_its_type(urdf):
    joints = {j.get("name"): j for j in urdf.iter("joint")}
    assert set(joints) == set(joint_names(ROBOT))
    for x in "abc":
        assert joints[f"module_{x}_slide"].get("type") == "prismatic"
        assert joints[f"module_{x}_tilt"].get("type") == "revolute"
        assert joints[f"track_{x}"].get("type") == "continuous"
        lim = joints[f"module_{x}_tilt"].find("limit")
        assert float(lim.get("upper")) == pytest.approx(math.atan2(0.016, 0.16))
        assert float(joints[f"module_{x}_slide"].find("limit").get("upper")) == pytest.approx(0.016)
        for k, x_roller in ((0, -0.08), (2, 0.08)):
            yaw = joints[f"track_{x}_roller_{k}_yaw"]
            assert yaw.get("type") == "revolute"
            assert [float(v) for v in yaw.find("axis").get("xyz").split()] == [0.0, 1.0, 0.0]   # radial
            assert float(yaw.find("limit").get("upper")) == pytest.approx(math.radians(15.0))
            pivot = float(yaw.find("origin").get("xyz").split()[0])
            assert pivot == pytest.approx(x_roller + 0.010)               # the pivot leads the roller: a caster
            spin = joints[f"track_{x}_roller_{k}"]
            assert spin.find("parent").get("link") == f"track_{x}_roller_{k}_fork"
            assert pivot + float(spin.find("origin").get("xyz").split()[0]) == pytest.approx(x_roller)
        drive = joints[f"track_{x}"]   # carries the middle roller: the sprocket and that roller are one body
        assert drive.find("parent").get("link") == f"module_{x}_frame"
        assert drive.find("child").get("link") == f"track_{x}_roller_1_link"
        assert [float(v) for v in drive.find("origin").get("xyz").split()] == [0.0, 0.0, 0.0]   # at the tilt pivot


def test_modules_sit_120_degrees_apart_and_slide_toward_the_axis(urdf):
    joints = {j.get("name"): j for j in urdf.iter("joint")}
    for i, x in enumerate("abc"):
        j = joints[f"module_{x}_slide"]
        xyz = np.array([float(v) for v in j.find("origin").get("xyz").split()])
        assert math.atan2(xyz[2], xyz[1]) % (2 * math.pi) == pytest.approx(i * 2 * math.pi / 3, abs=1e-9)
        assert np.hypot(xyz[1], xyz[2]) == pytest.approx(0.1429 - 0.04)
        assert [float(v) for v in j.find("axis").get("xyz").split()] == [0.0, -1.0, 0.0]


def test_total_mass_and_roller_inertia(urdf):
    masses = {link.get("name"): float(link.find("inertial/mass").get("value")) for link in urdf.iter("link")}
    assert sum(masses.values()) == pytest.approx(2.2)
    links = {link.get("name"): link for link in urdf.iter("link")}
    assert float(links["track_a_roller_0_link"].find("inertial/inertia").get("izz")) == pytest.approx(5e-4)
    # the middle roller carries the sprocket: 5e-4 + 1e-3 kg m^2 and 40 + 10 g
    assert float(links["track_a_roller_1_link"].find("inertial/inertia").get("izz")) == pytest.approx(1.5e-3)
    assert float(links["track_a_roller_1_link"].find("inertial/mass").get("value")) == pytest.approx(0.06)
    assert "track_a_sprocket" not in links
    for k in range(3):
        sphere = links[f"track_a_roller_{k}_link"].find("collision/geometry/sphere")
        assert sphere is not None
        assert float(sphere.get("radius")) == pytest.approx(0.04)


def test_an_even_row_keeps_a_sprocket_geared_to_every_roller():
    track = ROBOT.module.track.model_copy(update={"roller_count": 2, "roller_yaw": None})
    even = ROBOT.model_copy(update={"module": ROBOT.module.model_copy(update={"track": track})})
    names = joint_names(even)
    assert names[3:9] == tuple(f"track_{x}_roller_{k}" for x in "abc" for k in (0, 1))
    root = ET.fromstring(robot_urdf(even).split("?>", 1)[1])
    children = {j.get("name"): j.find("child").get("link") for j in root.iter("joint")}
    assert children["track_a"] == "track_a_sprocket"
