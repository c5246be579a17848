"""What recording every topic needs from rclpy: message classes by type name, QoS conversion and adaptation.

The subscription QoS follows rosbag2's rule: reliable only if every publisher offers reliable, transient local
only if every publisher offers it (so latched messages published before the monitor started are received),
and KEEP_ALL (depth 0) or a deep KEEP_LAST queue: with KEEP_ALL a reliable reader that falls behind makes the
publisher resend instead of dropping samples from its own queue.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Sequence

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

_TYPE_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)/msg/([A-Za-z_][A-Za-z0-9_]*)$")


def message_class(type_name: str) -> type:
    """The Python class of a message type `pkg/msg/Name` (rosidl_runtime_py is not in the PyPI wheels)."""
    match = _TYPE_RE.match(type_name)
    if not match:
        raise ImportError(f"not a message type name: {type_name!r}")
    module = importlib.import_module(f"{match.group(1)}.msg")
    try:
        return getattr(module, match.group(2))
    except AttributeError:
        raise ImportError(f"{match.group(1)}.msg has no {match.group(2)}") from None


def is_hidden(topic: str) -> bool:
    """rosbag2 leaves hidden topics (a name part starting with '_') out unless asked."""
    return any(part.startswith("_") for part in topic.split("/") if part)


def _time(d: Duration) -> QosTime:
    sec, nsec = divmod(int(d.nanoseconds), 1_000_000_000)
    return QosTime(sec, nsec)


def _enum(target, value) -> object:
    name = getattr(value, "name", str(value)).upper()
    return target.__members__.get(name, target.UNKNOWN)


def to_rosbags_qos(profile: QoSProfile) -> Qos:
    """An offered rclpy QoS profile as rosbags' Qos (what rosbag2 writes as offered_qos_profiles)."""
    return Qos(
        history=_enum(QosHistory, profile.history),
        depth=int(profile.depth),
        reliability=_enum(QosReliability, profile.reliability),
        durability=_enum(QosDurability, profile.durability),
        deadline=_time(profile.deadline),
        lifespan=_time(profile.lifespan),
        liveliness=_enum(QosLiveliness, profile.liveliness),
        liveliness_lease_duration=_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def subscription_qos(offered: Sequence[QoSProfile], depth: int) -> QoSProfile:
    """A subscription profile compatible with every offered publisher profile; depth 0 means KEEP_ALL."""
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if depth == 0 else HistoryPolicy.KEEP_LAST, depth=max(depth, 1),
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        liveliness=LivelinessPolicy.AUTOMATIC,
    )
