"""monitor_node.drain records the whole backlog, also when spins serve callbacks that record nothing."""

from __future__ import annotations

from mpc3_monitor.monitor_node import drain

SPIN = 2.0 ** -10          # s, about 1 ms: a binary fraction, so sums of it are exact


class FakeNode:
    messages_recorded = 0


class FakeExecutor:
    """Serves one queued callback per spin: True records a message, False (a use_sim_time clock tick) does not.
    Each spin takes SPIN s of its own clock (`now`), so no test here waits on, or is raced by, real time."""

    def __init__(self, node: FakeNode, events: list[bool]):
        self.node, self.events, self.t = node, list(events), 0.0

    def now(self) -> float:
        return self.t

    def spin_once(self, timeout_sec: float) -> None:
        self.t += SPIN
        if self.events and self.events.pop(0):
            self.node.messages_recorded += 1


def test_a_backlog_interleaved_with_non_recording_callbacks_is_recorded_in_full():
    node = FakeNode()
    backlog = [True, False, False, False] * 500       # 500 messages, each behind three callbacks recording nothing
    executor = FakeExecutor(node, backlog)
    drain(node, executor, timeout=10.0, quiet=3.5 * SPIN, clock=executor.now)
    assert node.messages_recorded == 500


def test_an_idle_node_stops_after_the_quiet_period_and_a_busy_one_at_the_timeout():
    node = FakeNode()
    idle = FakeExecutor(node, [])
    drain(node, idle, timeout=10.0, quiet=0.0, clock=idle.now)   # returns at once: nothing queued
    assert node.messages_recorded == 0 and idle.t == 0.0

    busy = FakeExecutor(node, [True] * 10**6)
    drain(node, busy, timeout=50 * SPIN, quiet=1.0, clock=busy.now)
    assert node.messages_recorded == 50                           # 50 spins: the timeout
