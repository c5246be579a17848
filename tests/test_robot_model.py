"""URDF text of the MPC-III: joint names of the contract, kinematic tree, axes, limits, masses."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import REPO
from mpc3_sim.config import load_robot
from mpc3_sim.robot_model import joint_names, robot_urdf

ROBOT = load_robot(REPO / "config" / "robot.yaml")


@pytest.fixture(scope="module")
def urdf():
    return ET.fromstring(robot_urdf(ROBOT).split("?>", 1)[1])


def test_joint_names_follow_the_contract():
    names = joint_names(ROBOT)
    assert names[:3] == ("track_a", "track_b", "track_c")
    assert names[3:12] == tuple(f"track_{x}_roller_{k}" for x in "abc" for k in range(3))
    assert names[12:] == tuple(f"module_{x}_{j}" for x in "abc" for j in ("slide", "tilt"))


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
    roller = next(link for link in urdf.iter("link") if link.get("name") == "track_a_roller_1_link")
    assert float(roller.find("inertial/inertia").get("izz")) == pytest.approx(5e-4)
    assert roller.find("collision/geometry/sphere") is not None
    assert float(roller.find("collision/geometry/sphere").get("radius")) == pytest.approx(0.04)
