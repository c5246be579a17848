"""MarkerArray building (pure message construction, no DDS)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from visualization_msgs.msg import Marker

from mpc3_sim.markers import FORCE_ARROW_SCALE, RobotMarkers, pipe_markers


def test_pipe_markers_one_point_per_triangle_corner():
    vertices = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    triangles = np.array([[0, 1, 2], [0, 2, 3]])
    centreline = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, 1.0]])
    wall, line = pipe_markers(vertices, triangles, centreline).markers
    assert wall.type == Marker.TRIANGLE_LIST and len(wall.points) == 6
    assert [(p.x, p.y, p.z) for p in wall.points[3:]] == [(0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
    assert line.type == Marker.LINE_STRIP and [p.z for p in line.points] == [0.0, 0.5, 1.0]
    assert wall.header.frame_id == line.header.frame_id == "world"


def _contact(in_contact: bool, frame: np.ndarray) -> SimpleNamespace:
    return SimpleNamespace(in_contact=in_contact, normal_force=20.0, friction_along=5.0, friction_across=-1.0,
                           position=np.array([0.1, 0.2, 0.3]), frame=frame)


def test_robot_markers_pose_and_force_arrows():
    markers = RobotMarkers((0.2, 0.1, 0.1), (0.2, 0.02, 0.08))
    body = SimpleNamespace(position=np.array([1.0, 2.0, 3.0]), orientation_xyzw=np.array([0.0, 0.0, 0.0, 1.0]))
    poses = tuple((np.array([float(i), 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0])) for i in range(3))
    rot = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])   # columns x, y, z of the contact frame
    contacts = (_contact(True, rot), _contact(True, np.eye(3)), _contact(False, np.eye(3)))
    msg = markers.build(1_500_000_000, body, poses, contacts)
    assert len(msg.markers) == 7
    assert all(m.header.stamp.sec == 1 and m.header.stamp.nanosec == 500_000_000 for m in msg.markers)
    assert (msg.markers[0].pose.position.x, msg.markers[0].pose.position.z) == (1.0, 3.0)
    assert msg.markers[3].pose.position.x == 2.0
    arrow = msg.markers[4]
    start = np.array([arrow.points[0].x, arrow.points[0].y, arrow.points[0].z])
    end = np.array([arrow.points[1].x, arrow.points[1].y, arrow.points[1].z])
    np.testing.assert_allclose(end - start, FORCE_ARROW_SCALE * (rot @ np.array([5.0, -1.0, 20.0])))
    assert arrow.action == Marker.ADD and msg.markers[6].action == Marker.DELETE
    again = markers.build(2_000_000_000, body, poses, (contacts[2], contacts[0], contacts[1]))
    assert again is msg and again.markers[4].action == Marker.DELETE and again.markers[6].action == Marker.ADD
