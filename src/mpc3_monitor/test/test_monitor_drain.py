"""monitor_node.drain records the whole backlog, also when spins serve callbacks that record nothing."""

from __future__ import annotations

from mpc3_monitor.monitor_node import drain


class FakeNode:
    messages_recorded = 0


class FakeExecutor:
    """Serves one queued callback per spin: True records a message, False (a use_sim_time clock tick) does not."""

    def __init__(self, node: FakeNode, events: list[bool]):
        self.node, self.events = node, list(events)

    def spin_once(self, timeout_sec: float) -> None:
        if self.events and self.events.pop(0):
            self.node.messages_recorded += 1


def test_a_backlog_interleaved_with_non_recording_callbacks_is_recorded_in_full():
    node = FakeNode()
    backlog = [True, False, False, False] * 500       # 500 messages, each behind three callbacks recording nothing
    drain(node, FakeExecutor(node, backlog), timeout=10.0, quiet=0.05)
    assert node.messages_recorded == 500


def test_an_idle_node_stops_after_the_quiet_period_and_a_busy_one_at_the_timeout():
    node = FakeNode()
    drain(node, FakeExecutor(node, []), timeout=10.0, quiet=0.0)   # returns at once: nothing queued
    assert node.messages_recorded == 0

    class Endless(FakeExecutor):
        def spin_once(self, timeout_sec: float) -> None:
            self.node.messages_recorded += 1

    drain(node, Endless(node, []), timeout=0.05, quiet=1.0)
    assert node.messages_recorded > 0
