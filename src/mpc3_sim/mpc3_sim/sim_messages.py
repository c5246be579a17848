"""World snapshots -> ROS messages. Each builder owns its message objects and refills them in place, so the
lockstep loop allocates nothing per step (rclpy copies a message into its serialised form at publish)."""

from __future__ import annotations

import array
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from mpc3_common import interfaces as api
from mpc3_common.interfaces import BODY_FRAME, WORLD_FRAME

from .lockstep import SimClock

PROGRESS_LABELS = api.PROGRESS_LAYOUT.fields


def set_stamp(stamp: Time, stamp_ns: int) -> None:
    stamp.sec, stamp.nanosec = SimClock.split(stamp_ns)


def doubles(values: np.ndarray) -> array.array:
    """A float64 array as the array.array('d') rclpy stores for float64[] fields (one memcpy)."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


class ClockBuilder:
    def __init__(self) -> None:
        self.msg = Clock()

    def build(self, stamp_ns: int) -> Clock:
        set_stamp(self.msg.clock, stamp_ns)
        return self.msg


class JointStateBuilder:
    """/joint_states: all joints in the world's order."""

    def __init__(self, names: Sequence[str]) -> None:
        self.msg = JointState()
        self.msg.name = list(names)

    def build(self, stamp_ns: int, position: np.ndarray, velocity: np.ndarray, effort: np.ndarray) -> JointState:
        set_stamp(self.msg.header.stamp, stamp_ns)
        self.msg.position = doubles(position)
        self.msg.velocity = doubles(velocity)
        self.msg.effort = doubles(effort)
        return self.msg


class ContactBuilder:
    """/mpc3/track_X/contact (WrenchStamped) and /mpc3/track_X/contact_velocity (TwistStamped) of one track."""

    def __init__(self, frame_id: str) -> None:
        self.wrench = WrenchStamped()
        self.wrench.header.frame_id = frame_id
        self.twist = TwistStamped()
        self.twist.header.frame_id = frame_id

    def build(self, stamp_ns: int, contact) -> tuple[WrenchStamped, TwistStamped]:
        """`contact` is a world.TrackContact; a track out of contact reports zero force and its slip as given."""
        set_stamp(self.wrench.header.stamp, stamp_ns)
        set_stamp(self.twist.header.stamp, stamp_ns)
        f = self.wrench.wrench.force
        f.x = float(contact.friction_along)
        f.y = float(contact.friction_across)
        f.z = float(contact.normal_force)
        v = self.twist.twist
        v.linear.x = float(contact.slip_velocity_along)
        v.linear.y = float(contact.slip_velocity_across)
        v.angular.x = float(contact.ground_speed)
        return self.wrench, self.twist


def quaternion_matrix(xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(c) for c in xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


class OdometryBuilder:
    """/odom: body pose in `world`, twist in `base_link` (nav_msgs convention: twist in the child frame)."""

    def __init__(self) -> None:
        self.msg = Odometry()
        self.msg.header.frame_id = WORLD_FRAME
        self.msg.child_frame_id = BODY_FRAME

    def build(self, stamp_ns: int, body) -> Odometry:
        """`body` is a world.BodyState (world-frame velocities)."""
        set_stamp(self.msg.header.stamp, stamp_ns)
        pose = self.msg.pose.pose
        p, q = body.position, body.orientation_xyzw
        pose.position.x, pose.position.y, pose.position.z = float(p[0]), float(p[1]), float(p[2])
        pose.orientation.x, pose.orientation.y = float(q[0]), float(q[1])
        pose.orientation.z, pose.orientation.w = float(q[2]), float(q[3])
        rot_t = quaternion_matrix(q).T
        v = rot_t @ np.asarray(body.linear_velocity, dtype=float)
        w = rot_t @ np.asarray(body.angular_velocity, dtype=float)
        t = self.msg.twist.twist
        t.linear.x, t.linear.y, t.linear.z = float(v[0]), float(v[1]), float(v[2])
        t.angular.x, t.angular.y, t.angular.z = float(w[0]), float(w[1]), float(w[2])
        return self.msg


class ProgressBuilder:
    """/mpc3/progress: data = [s, section_index, mu, offset, stamp]; one layout dim, size 5, labelled with the names.

    Float64MultiArray has no header, so the step's sim time (s) travels as the last element: a bag's analysis
    aligns progress with the stamped topics by it, not by the recorder's receive time."""

    def __init__(self) -> None:
        self.msg = Float64MultiArray()
        self.msg.layout.dim = [MultiArrayDimension(label=",".join(PROGRESS_LABELS), size=len(PROGRESS_LABELS),
                                                   stride=len(PROGRESS_LABELS))]
        self.msg.layout.data_offset = 0

    def build(self, progress, stamp_ns: int) -> Float64MultiArray:
        self.msg.data = array.array("d", (float(progress.s), float(progress.section_index), float(progress.mu),
                                          float(progress.offset), stamp_ns * 1e-9))
        return self.msg


def diagnostics(stamp_ns: int, level: int, message: str, values: dict[str, object]) -> DiagnosticArray:
    """The sim's one DiagnosticStatus (`mpc3_sim: simulator`), with `values` as key/value strings."""
    status = DiagnosticStatus(level=bytes([level]), name=api.SIM_STATUS, message=message,
                              hardware_id=api.SIM_NODE)
    status.values = [KeyValue(key=k, value=_text(v)) for k, v in values.items()]
    msg = DiagnosticArray(status=[status])
    set_stamp(msg.header.stamp, stamp_ns)
    return msg


def _text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


OK = DiagnosticStatus.OK[0] if isinstance(DiagnosticStatus.OK, bytes) else DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN[0] if isinstance(DiagnosticStatus.WARN, bytes) else DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR[0] if isinstance(DiagnosticStatus.ERROR, bytes) else DiagnosticStatus.ERROR
