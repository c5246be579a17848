"""The few fields the metrics need, read straight from serialized CDR (XCDR1) bytes with struct.

rclpy's deserialize_message builds a full Python message (about 50 us each); at thousands of messages per second
that was 40 % of the monitor's time. These readers take 1-3 us. Layout: a 4-byte encapsulation header
(0x00 0x01 little endian), then the fields, each aligned to its size counted from the end of that header.
Big-endian data (never produced by rmw_fastrtps on x86/arm) raises ValueError; callers fall back to rclpy.
"""

from __future__ import annotations

import struct

_I32 = struct.Struct("<i")
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_F64 = struct.Struct("<d")
_3F64 = struct.Struct("<3d")
_ORIGIN = 4  # alignment counts from the end of the encapsulation header


class _Reader:
    __slots__ = ("data", "pos")

    def __init__(self, data: bytes | memoryview):
        if len(data) < 4 or data[1] != 0x01:
            raise ValueError("not little-endian CDR")
        self.data = data
        self.pos = _ORIGIN

    def align(self, n: int) -> None:
        rel = self.pos - _ORIGIN
        self.pos += (-rel) % n

    def u32(self) -> int:
        self.align(4)
        (v,) = _U32.unpack_from(self.data, self.pos)
        self.pos += 4
        return v

    def string(self) -> str:
        n = self.u32()
        text = bytes(self.data[self.pos:self.pos + max(n - 1, 0)]).decode()
        self.pos += n
        return text

    def skip_string(self) -> None:
        n = self.u32()  # not `self.pos += self.u32()`: that adds to the position before the length was read
        self.pos += n

    def stamp_s(self) -> float:
        self.align(4)
        sec, nsec = _STAMP.unpack_from(self.data, self.pos)
        self.pos += 8
        return sec + nsec * 1e-9

    def vector3(self) -> tuple[float, float, float]:
        self.align(8)
        v = _3F64.unpack_from(self.data, self.pos)
        self.pos += 24
        return v

    def f64_sequence(self) -> tuple[float, ...]:
        n = self.u32()
        if n == 0:
            return ()
        self.align(8)
        v = struct.unpack_from(f"<{n}d", self.data, self.pos)
        self.pos += 8 * n
        return v


def header_stamp(data: bytes | memoryview) -> float:
    """header.stamp (s) of any message that starts with a std_msgs/Header (also rosgraph_msgs/Clock.clock)."""
    return _Reader(data).stamp_s()


def clock_ns(data: bytes | memoryview) -> int:
    """rosgraph_msgs/msg/Clock: the clock in ns."""
    r = _Reader(data)
    sec, nsec = _STAMP.unpack_from(r.data, r.pos)
    return sec * 1_000_000_000 + nsec


def float64(data: bytes | memoryview) -> float:
    """std_msgs/msg/Float64: data."""
    r = _Reader(data)
    r.align(8)
    return _F64.unpack_from(r.data, r.pos)[0]


def wrench_stamped_force(data: bytes | memoryview) -> tuple[float, tuple[float, float, float]]:
    """geometry_msgs/msg/WrenchStamped: (header.stamp s, (force.x, force.y, force.z))."""
    r = _Reader(data)
    t = r.stamp_s()
    r.skip_string()
    return t, r.vector3()


def twist_stamped(data: bytes | memoryview) -> tuple[float, tuple[float, float, float], tuple[float, float, float]]:
    """geometry_msgs/msg/TwistStamped: (header.stamp s, linear (x, y, z), angular (x, y, z))."""
    r = _Reader(data)
    t = r.stamp_s()
    r.skip_string()
    return t, r.vector3(), r.vector3()


def joint_state_velocities(data: bytes | memoryview) -> tuple[float, list[str], tuple[float, ...]]:
    """sensor_msgs/msg/JointState: (header.stamp s, names, velocities)."""
    r = _Reader(data)
    t = r.stamp_s()
    r.skip_string()
    names = [r.string() for _ in range(r.u32())]
    r.f64_sequence()  # position
    return t, names, r.f64_sequence()
