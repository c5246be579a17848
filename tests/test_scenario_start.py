"""The runner resumes the sim only once the differential will get the motor command (command_delivered)."""

from __future__ import annotations

from types import SimpleNamespace

from mpc3_monitor.scenario import COMMAND_TOPIC, command_delivered


class FakeGraph:
    def __init__(self, *subscribers: str):
        self.subscribers = subscribers

    def get_subscriptions_info_by_topic(self, topic: str):
        assert topic == COMMAND_TOPIC
        return [SimpleNamespace(node_name=n) for n in self.subscribers]


class FakePublisher:
    def __init__(self, matched: int):
        self.matched = matched

    def get_subscription_count(self) -> int:
        return self.matched


def test_waits_for_the_differential_in_the_graph():
    assert not command_delivered(FakeGraph(), FakePublisher(0))
    assert not command_delivered(FakeGraph("mpc3_monitor"), FakePublisher(1))


def test_waits_until_the_publisher_matched_every_subscriber_it_sees():
    graph = FakeGraph("mpc3_monitor", "mpc3_differential")
    assert not command_delivered(graph, FakePublisher(1))   # discovered, not yet matched: a command could be lost
    assert command_delivered(graph, FakePublisher(2))
