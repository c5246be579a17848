"""The struct readers of mpc3_monitor.cdr_fields agree with rclpy's serialization, whatever the alignment."""

from __future__ import annotations

import pytest
from geometry_msgs.msg import TwistStamped, WrenchStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from mpc3_monitor import cdr_fields as cdr

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
frame = st.text(alphabet="abcdefgh_/", max_size=13)  # every string length mod 8
stamp = st.tuples(st.integers(0, 2**31 - 1), st.integers(0, 999_999_999))


@settings(deadline=None)
@given(frame, stamp, st.tuples(finite, finite, finite), st.tuples(finite, finite, finite))
def test_wrench_and_twist(frame_id, t, a, b):
    w = WrenchStamped()
    w.header.frame_id, (w.header.stamp.sec, w.header.stamp.nanosec) = frame_id, t
    w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = a
    assert cdr.wrench_stamped_force(serialize_message(w)) == (t[0] + t[1] * 1e-9, a)
    v = TwistStamped()
    v.header.frame_id, (v.header.stamp.sec, v.header.stamp.nanosec) = frame_id, t
    v.twist.linear.x, v.twist.linear.y, v.twist.linear.z = a
    v.twist.angular.x, v.twist.angular.y, v.twist.angular.z = b
    assert cdr.twist_stamped(serialize_message(v)) == (t[0] + t[1] * 1e-9, a, b)


@settings(deadline=None)
@given(frame, st.lists(st.text(alphabet="abc_0123", max_size=9), max_size=5), st.data())
def test_joint_state(frame_id, names, data):
    n = len(names)
    js = JointState(name=names, position=data.draw(st.lists(finite, min_size=n, max_size=n)),
                    velocity=data.draw(st.lists(finite, min_size=0, max_size=n)))
    js.header.frame_id = frame_id
    js.header.stamp.sec = 7
    t, got_names, vel = cdr.joint_state_velocities(serialize_message(js))
    assert (t, got_names, list(vel)) == (7.0, names, list(js.velocity))


def test_clock_and_float64_and_big_endian_refused():
    c = Clock()
    c.clock.sec, c.clock.nanosec = 12, 345
    assert cdr.clock_ns(serialize_message(c)) == 12_000_000_345
    assert cdr.header_stamp(serialize_message(c)) == pytest.approx(12.000000345)
    assert cdr.float64(serialize_message(Float64(data=-12.566))) == -12.566
    with pytest.raises(ValueError):
        cdr.float64(b"\x00\x00\x00\x00" + bytes(8))
