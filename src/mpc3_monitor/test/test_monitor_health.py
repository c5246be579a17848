"""Pure health checks of the monitor (contact loss, stall, peers) and its QoS adaptation, without DDS."""

from __future__ import annotations

import math

import pytest

from mpc3_monitor.health import ERROR, OK, STALE, WARN, ContactLossWatch, PeerWatch, StallWatch, track_level
from mpc3_monitor.metrics import ContactState


def test_contact_loss_is_debounced_and_reset_by_contact():
    w = ContactLossWatch(min_force=1.0, debounce=0.2)
    w.update(0.0, 0.5)
    w.update(0.2, 0.5)
    assert not w.lost  # exactly the debounce: not longer than it
    w.update(0.25, math.nan)  # NaN counts as no contact
    assert w.lost
    w.update(0.3, 5.0)
    assert not w.lost
    w.update(0.35, 0.0)
    w.update(0.1, 0.0)  # sim time went back: starts over
    assert not w.lost


def test_stall_needs_a_command_and_a_full_window():
    w = StallWatch(distance=0.005, window=1.0)
    for k in range(30):
        w.update(0.1 * k, 0.5, commanded=False)
    assert not w.stalled  # not commanded: never a stall
    for k in range(30, 40):
        w.update(0.1 * k, 0.5 + 0.0001 * k, commanded=True)
    assert not w.stalled  # 0.9 s commanded
    w.update(4.05, 0.5041, commanded=True)
    assert w.stalled
    w.update(4.1, 0.52, commanded=True)  # moved 16 mm: progress
    assert not w.stalled


def test_a_restarted_stall_window_forgets_the_height_lost_before_it():
    w = StallWatch(distance=0.005, window=1.0)
    w.update(0.0, 0.30, commanded=True)
    for k in range(1, 6):
        w.update(0.1 * k, 0.30 - 0.02 * k, commanded=True)     # rolled back 100 mm (limp)
    w.restart()
    for k in range(6, 16):
        w.update(0.1 * k, 0.20 + 0.002 * (k - 6), commanded=True)   # climbing again, still below 0.30
    assert not w.stalled                   # judged from the restart: 18 mm of progress in 0.9 s
    for k in range(16, 28):
        w.update(0.1 * k, 0.218, commanded=True)
    assert w.stalled                       # and a real stall after it is still one


def test_peers_sim_and_differential_levels():
    p = PeerWatch(timeout=1.0, started=100.0)
    assert p.sim(100.5)[0] == STALE and p.sim(101.5)[0] == ERROR
    p.on_clock(102.0, 1)
    assert p.sim(102.5)[0] == OK
    assert p.differential(102.5)[0] == STALE  # no torque yet, within the timeout
    p.on_clock(103.0, 2)
    assert p.differential(103.1)[0] == ERROR  # clock advancing 1.1 s, no torque
    p.on_torque(103.1)
    assert p.differential(103.2)[0] == OK
    p.on_clock(103.5, 2)  # the same clock value: not an advance
    assert p.sim(104.2)[0] == ERROR
    assert p.differential(104.2)[0] == STALE  # the sim is dead: the differential cannot be judged


def test_track_level_priorities():
    assert track_level(ContactState.ROLL, 0.0, False, False)[0] == OK
    assert track_level(ContactState.SLIP, 0.3, False, False) == (WARN, "slipping (slip ratio +0.300)")
    assert track_level(ContactState.DRAG, -0.3, False, False)[0] == WARN
    assert track_level(ContactState.SLIP, 0.3, True, False)[0] == ERROR
    assert track_level(ContactState.ROLL, 0.0, False, True) == (ERROR, "robot stalled")
    assert track_level(None, math.nan, False, False)[0] == STALE


def test_qos_adaptation_and_conversion():
    from rclpy.duration import Infinite
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.interfaces import QosDurability, QosReliability

    from mpc3_monitor.topic_discovery import is_hidden, message_class, subscription_qos, to_rosbags_qos

    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    volatile = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
    q = subscription_qos([latched], depth=0)
    assert (q.reliability, q.durability, q.history) == (ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL,
                                                        HistoryPolicy.KEEP_ALL)
    q = subscription_qos([latched, volatile], depth=50)
    assert (q.reliability, q.durability, q.history, q.depth) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, HistoryPolicy.KEEP_LAST, 50)
    latched.deadline = Infinite
    r = to_rosbags_qos(latched)
    assert r.reliability == QosReliability.RELIABLE and r.durability == QosDurability.TRANSIENT_LOCAL
    assert (r.deadline.sec, r.deadline.nsec) == (9223372036, 854775807)
    assert message_class("sensor_msgs/msg/JointState").__name__ == "JointState"
    assert is_hidden("/_internal/x") and not is_hidden("/mpc3/progress")


@pytest.mark.parametrize("anchor_stamp", [12.133333333, 12.133333333000001])
def test_a_span_of_exactly_the_window_is_a_stall_however_its_stamps_were_rounded(anchor_stamp):
    """On a 30 Hz grid, 150 samples span the 5 s window exactly; as floats the span comes out 5.0 or
    4.999999999999998 depending on how the stamps were converted, and both must give the same verdict (the
    runner's, from /mpc3/progress, and the analysis's, from the bag)."""
    w = StallWatch(distance=0.005, window=5.0)
    w.update(anchor_stamp, 0.5555, commanded=True)
    w.update(17.133333333, 0.5573, commanded=True)
    assert w.stalled
