"""The tests' resend helper: a request lost in the discovery gap is sent again until it is answered."""

from __future__ import annotations

import conftest
import pytest
from fake_clock import FakeWallClock


@pytest.fixture
def clock(monkeypatch) -> FakeWallClock:
    fake = FakeWallClock()
    monkeypatch.setattr(conftest.time, "monotonic", fake)
    return fake


def test_the_first_publishes_lost_the_request_is_sent_again_until_answered(clock):
    sent: list[float] = []
    answered: list[bool] = []

    def publish() -> None:
        sent.append(clock.now)
        if len(sent) == 3:          # the first two fall into the gap
            answered.append(True)

    conftest.publish_until(publish, lambda: bool(answered), 10.0, clock.spin, "the reply", resend=2.0)
    assert len(sent) == 3
    assert sent[1] - sent[0] == pytest.approx(2.0, abs=0.06) and sent[2] - sent[1] == pytest.approx(2.0, abs=0.06)


def test_an_answer_at_once_is_sent_once(clock):
    sent: list[float] = []
    conftest.publish_until(lambda: sent.append(clock.now), lambda: bool(sent), 10.0, clock.spin, "the reply")
    assert sent == [0.0]


def test_never_answered_fails_at_the_timeout_naming_what_it_waited_for(clock):
    sent: list[float] = []
    with pytest.raises(AssertionError, match=r"timed out after 5\.0 s waiting for the reply to stamp 7"):
        conftest.publish_until(lambda: sent.append(clock.now), lambda: False, 5.0, clock.spin,
                               "the reply to stamp 7", resend=2.0)
    assert len(sent) == 3 and clock.now == pytest.approx(5.0, abs=0.06)
