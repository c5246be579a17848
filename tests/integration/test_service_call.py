"""call_service sends an idempotent request again until one copy is answered (a reply lost in discovery)."""

from __future__ import annotations

import pytest
from fake_clock import FakeWallClock

from mpc3_bringup.service_call import ServiceCallError, call_service


class FakeFuture:
    def __init__(self, response):
        self.response = response

    def done(self) -> bool:
        return self.response is not None

    def result(self):
        return self.response


class LossyClient:
    """A client whose first `lost` requests are never answered, and which appears after `ready_after` polls."""

    srv_name = "/mpc3_sim/resume"

    def __init__(self, lost: int, ready_after: int = 0):
        self.lost, self.ready_after, self.sent, self.polls = lost, ready_after, [], 0

    def service_is_ready(self) -> bool:
        self.polls += 1
        return self.polls > self.ready_after

    def call_async(self, request):
        self.sent.append(request)
        return FakeFuture(f"answer to request {len(self.sent)}" if len(self.sent) > self.lost else None)


def test_an_answered_request_is_sent_once():
    clock, client = FakeWallClock(), LossyClient(lost=0)
    assert call_service(client, "req", clock.spin, timeout=30.0, clock=clock) == "answer to request 1"
    assert client.sent == ["req"]
    assert clock.now < 0.1                  # one spin for the reply


def test_a_request_whose_reply_is_lost_is_sent_again_until_answered():
    clock, client = FakeWallClock(), LossyClient(lost=2)
    assert call_service(client, "req", clock.spin, timeout=30.0, resend=2.0, clock=clock) == "answer to request 3"
    assert client.sent == ["req"] * 3
    assert 4.0 <= clock.now < 4.2          # the third copy went out 2 s after the second


def test_a_late_reply_to_an_earlier_copy_also_counts():
    clock, client = FakeWallClock(), LossyClient(lost=1)
    first = FakeFuture(None)
    client.call_async = lambda request: (client.sent.append(request), first if len(client.sent) == 1
                                         else FakeFuture(None))[1]

    def spin(seconds: float) -> None:
        clock.spin(seconds)
        if clock.now > 3.0:
            first.response = "late answer to request 1"

    assert call_service(client, "req", spin, timeout=30.0, resend=2.0, clock=clock) == "late answer to request 1"
    assert len(client.sent) == 2


def test_a_service_that_never_answers_fails_at_the_timeout():
    clock, client = FakeWallClock(), LossyClient(lost=10**6)
    with pytest.raises(ServiceCallError, match=r"/mpc3_sim/resume did not answer 5 request\(s\) in 9 s"):
        call_service(client, "req", clock.spin, timeout=9.0, resend=2.0, clock=clock)
    assert 9.0 <= clock.now < 9.1


def test_a_service_that_never_appears_fails_at_the_timeout_without_a_request():
    clock, client = FakeWallClock(), LossyClient(lost=0, ready_after=10**6)
    with pytest.raises(ServiceCallError, match=r"the service /mpc3_sim/resume did not appear in 3 s"):
        call_service(client, "req", clock.spin, timeout=3.0, clock=clock)
    assert client.sent == []
