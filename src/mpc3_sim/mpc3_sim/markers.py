"""visualization_msgs/MarkerArray of the pipe (latched, once) and of the robot (with the state), frame `world`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import Point, Pose
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from mpc3_common.interfaces import WORLD_FRAME

from .sim_messages import set_stamp

FORCE_ARROW_SCALE = 0.004     # m of arrow per N of contact force
PIPE_NS, CENTRELINE_NS = "pipe_wall", "centreline"
BODY_NS, MODULE_NS, FORCE_NS = "body", "modules", "contact_force"


def _color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _points(xyz: np.ndarray) -> list[Point]:
    return [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in np.asarray(xyz, dtype=float)]


def _identity_pose() -> Pose:
    pose = Pose()
    pose.orientation.w = 1.0
    return pose


def pipe_markers(vertices: np.ndarray, triangles: np.ndarray, centreline: np.ndarray) -> MarkerArray:
    """The inner wall as a TRIANGLE_LIST (one point per triangle corner) and the centreline as a LINE_STRIP.

    Stamp zero: the pipe does not move (RViz then uses the latest transform).
    """
    vertices = np.asarray(vertices, dtype=float)
    triangles = np.asarray(triangles, dtype=np.int64)
    wall = Marker(ns=PIPE_NS, id=0, type=Marker.TRIANGLE_LIST, action=Marker.ADD, pose=_identity_pose())
    wall.header.frame_id = WORLD_FRAME
    wall.scale.x = wall.scale.y = wall.scale.z = 1.0
    wall.color = _color(0.6, 0.6, 0.65, 0.35)
    wall.points = _points(vertices[triangles.reshape(-1)])
    line = Marker(ns=CENTRELINE_NS, id=0, type=Marker.LINE_STRIP, action=Marker.ADD, pose=_identity_pose())
    line.header.frame_id = WORLD_FRAME
    line.scale.x = 0.003
    line.color = _color(1.0, 0.8, 0.1)
    line.points = _points(centreline)
    return MarkerArray(markers=[wall, line])


class RobotMarkers:
    """Body box, one box per module, and a contact force arrow per track; refilled in place each tick."""

    TRACK_COLORS = ((0.9, 0.2, 0.2), (0.2, 0.8, 0.2), (0.2, 0.4, 0.95))

    def __init__(self, body_size: Sequence[float], module_size: Sequence[float]) -> None:
        self.body = self._box(BODY_NS, 0, body_size, (0.3, 0.3, 0.3))
        self.modules = [self._box(MODULE_NS, i, module_size, c) for i, c in enumerate(self.TRACK_COLORS)]
        self.arrows = []
        for i, c in enumerate(self.TRACK_COLORS):
            a = Marker(ns=FORCE_NS, id=i, type=Marker.ARROW, action=Marker.ADD, pose=_identity_pose())
            a.header.frame_id = WORLD_FRAME
            a.scale.x, a.scale.y, a.scale.z = 0.006, 0.012, 0.015   # shaft diameter, head diameter, head length
            a.color = _color(*c)
            a.points = [Point(), Point()]
            self.arrows.append(a)
        self.msg = MarkerArray(markers=[self.body, *self.modules, *self.arrows])

    @staticmethod
    def _box(ns: str, marker_id: int, size: Sequence[float], rgb: Sequence[float]) -> Marker:
        m = Marker(ns=ns, id=marker_id, type=Marker.CUBE, action=Marker.ADD, pose=_identity_pose())
        m.header.frame_id = WORLD_FRAME
        m.scale.x, m.scale.y, m.scale.z = (float(v) for v in size)
        m.color = _color(*rgb, 0.9)
        return m

    @staticmethod
    def _set_pose(m: Marker, position: np.ndarray, xyzw: np.ndarray) -> None:
        p, o = m.pose.position, m.pose.orientation
        p.x, p.y, p.z = float(position[0]), float(position[1]), float(position[2])
        o.x, o.y, o.z, o.w = float(xyzw[0]), float(xyzw[1]), float(xyzw[2]), float(xyzw[3])

    def build(self, stamp_ns: int, body, module_poses, contacts) -> MarkerArray:
        """`body` a world.BodyState, `module_poses` (position, xyzw) per module, `contacts` three TrackContacts.

        A track out of contact gets a DELETE for its arrow (RViz hides it) until it touches again.
        """
        for m in self.msg.markers:
            set_stamp(m.header.stamp, stamp_ns)
        self._set_pose(self.body, body.position, body.orientation_xyzw)
        for m, (position, xyzw) in zip(self.modules, module_poses, strict=True):
            self._set_pose(m, position, xyzw)
        for a, c in zip(self.arrows, contacts, strict=True):
            a.action = Marker.ADD if c.in_contact else Marker.DELETE
            force = np.asarray(c.frame, dtype=float) @ np.array(
                [c.friction_along, c.friction_across, c.normal_force], dtype=float)
            start = np.asarray(c.position, dtype=float)
            end = start + FORCE_ARROW_SCALE * force
            p0, p1 = a.points
            p0.x, p0.y, p0.z = float(start[0]), float(start[1]), float(start[2])
            p1.x, p1.y, p1.z = float(end[0]), float(end[1]), float(end[2])
        return self.msg
