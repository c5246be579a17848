"""The tests' resend helpers: a request lost in the discovery gap is sent again until it is answered."""

from __future__ import annotations

import pytest
from fake_clock import FakeWallClock

import conftest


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


def _drivetrain_diagnostics(name: str = conftest.DIFFERENTIAL_DIAGNOSTICS, **values: str):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    pairs = {"command (rad/s)": "0", "command age (s)": "never", "commands refused": "0",
             "commands clamped": "0", **values}
    status = DiagnosticStatus(name=name, values=[KeyValue(key=k, value=v) for k, v in pairs.items()])
    return DiagnosticArray(status=[status])


@pytest.mark.parametrize(("values", "got"), [
    ({}, False),                                                   # as the node starts: no command yet
    ({"command age (s)": "0.004", "command (rad/s)": "12.566"}, True),
    ({"commands refused": "1"}, True),                             # a NaN first: refused, age still never
    ({"commands clamped": "1", "command age (s)": "0.001"}, True),
])
def test_the_first_command_is_seen_arrived_in_the_differentials_diagnostics(values, got):
    assert conftest.differential_got_a_command([_drivetrain_diagnostics(**values)]) is got


def test_only_the_differentials_own_status_counts():
    other = _drivetrain_diagnostics(name="mpc3_monitor: differential", **{"command age (s)": "0.1"})
    assert not conftest.differential_got_a_command([])
    assert not conftest.differential_got_a_command([other, _drivetrain_diagnostics()])
    assert conftest.differential_got_a_command([other, _drivetrain_diagnostics(), _drivetrain_diagnostics(
        **{"command age (s)": "0.2"})])
