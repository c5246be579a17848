"""Pure bookkeeping of the sim node: stamps, torque parsing, reply matching, decimation, pacing, parameters."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc3_sim.lockstep import (
    Decimator,
    LatestTorques,
    RateLimiter,
    RealtimePacer,
    ReplyInbox,
    SimClock,
    parse_torque_command,
    substeps_per_control,
)
from mpc3_sim.sim_params import SPECS, check_value, validate


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


@given(st.integers(min_value=0, max_value=10**12), st.sampled_from([240.0, 1000.0, 120.0, 333.0, 500.0]))
def test_stamp_is_exact_rounded_nanoseconds(n, rate):
    exact = Fraction(n) / Fraction(rate) * 10**9
    assert abs(SimClock(rate).stamp_ns(n) - exact) <= Fraction(1, 2)


def test_stamp_does_not_drift_where_floats_do():
    clock = SimClock(240.0)
    n = 240 * 3600 * 24            # one day of sim time
    assert clock.stamp_ns(n) == 86400 * 10**9
    assert clock.stamp_ns(1) == 4166667 and clock.stamp_ns(3) == 12500000
    assert SimClock.split(clock.stamp_ns(241)) == (1, 4166667)
    assert SimClock.join(*SimClock.split(123456789012)) == 123456789012


def test_substeps():
    assert substeps_per_control(240.0, 240.0) == 1
    assert substeps_per_control(240.0, 120.0) == 2
    assert substeps_per_control(1000.0, 250.0) == 4
    assert substeps_per_control(240.0, 100.0) is None
    assert substeps_per_control(240.0, 480.0) is None


def test_parse_torques_maps_names_and_clamps():
    p = parse_torque_command(["track_c", "track_a", "track_b"], [3.0, -1.0, 9.0], max_torque=5.0)
    np.testing.assert_array_equal(p.torques, [-1.0, 5.0, 3.0])
    assert p.clamped == ("track_b",) and p.error is None and p.unknown == () and p.missing == ()


def test_parse_torques_unknown_and_missing_names():
    p = parse_torque_command(["track_a", "input_shaft"], [1.0, 2.0], max_torque=5.0)
    np.testing.assert_array_equal(p.torques, [1.0, 0.0, 0.0])
    assert p.unknown == ("input_shaft",) and p.missing == ("track_b", "track_c")


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_parse_torques_refuses_non_finite(bad):
    p = parse_torque_command(["track_a", "track_b", "track_c"], [1.0, bad, 0.0], max_torque=5.0)
    assert p.torques is None and "track_b" in p.error


def test_parse_torques_refuses_length_mismatch():
    assert parse_torque_command(["track_a", "track_b"], [1.0], 5.0).torques is None


def test_inbox_matches_on_stamp_only():
    inbox = ReplyInbox()
    assert not inbox.offer(5, np.ones(3))           # nothing expected yet: stale
    inbox.expect(10)
    assert not inbox.offer(9, np.ones(3))           # an older step
    assert not inbox.answered
    assert inbox.offer(10, np.full(3, 2.0))
    assert not inbox.offer(10, np.full(3, 7.0))     # a duplicate keeps the first
    np.testing.assert_array_equal(inbox.torques, [2.0, 2.0, 2.0])
    assert inbox.stale == 3 and inbox.replies == 1
    inbox.expect(11)
    assert not inbox.answered


def test_decimator_counts_exactly_per_sim_second():
    for rate, expected in ((60.0, 60), (10.0, 10), (240.0, 240), (1000.0, 240), (0.0, 0), (7.0, 7)):
        d = Decimator(rate, 240.0)
        fired = sum(d.due(n) for n in range(240, 480))
        assert fired == expected, rate


def test_decimator_restarts_after_time_goes_back():
    d = Decimator(10.0, 240.0)
    assert d.due(0)
    assert not d.due(1)
    assert d.due(24)
    assert d.due(0)                                 # after a reset, t = 0 publishes again


def test_rate_limiter_counts_suppressed():
    now = FakeClock()
    limiter = RateLimiter(2.0, now)
    assert limiter.ready() == (True, 0)
    now.t = 1.0
    assert limiter.ready() == (False, 0)
    assert limiter.ready() == (False, 0)
    now.t = 2.5
    assert limiter.ready() == (True, 2)


def test_latest_torques_go_stale():
    latest = LatestTorques()
    assert latest.current(0.0, 0.1) is None
    latest.update(np.ones(3), 1.0)
    assert latest.current(1.05, 0.1) is not None
    assert latest.current(1.2, 0.1) is None


def test_pacer_deadlines_and_reanchor():
    now = FakeClock()
    pacer = RealtimePacer(2.0, now, max_lag=0.5)
    assert pacer.deadline(0.0) == 0.0
    assert pacer.deadline(1.0) == pytest.approx(0.5)      # 2x real time: 1 sim s in 0.5 wall s
    now.t = 10.0                                          # far behind: no burst, start again from now
    assert pacer.deadline(1.5) == pytest.approx(10.0)
    assert pacer.overruns == 1
    pacer.set_factor(1.0)
    assert pacer.deadline(2.0) == pytest.approx(10.0)
    assert pacer.deadline(3.0) == pytest.approx(11.0)


def _defaults() -> dict[str, object]:
    return {s.name: s.default for s in SPECS}


def test_defaults_validate():
    params, problems = validate(_defaults())
    assert problems == [] and params.substeps == 8   # 240 Hz physics, 30 Hz exchange


@pytest.mark.parametrize("name,value", [("orientation_deg", 360.0), ("orientation_deg", -1.0),
                                        ("mode", "fast"), ("physics_rate_hz", math.nan),
                                        ("torque_timeout", 0.0), ("robot_config", " ")])
def test_bad_values_are_refused_with_the_range(name, value):
    reason = check_value(name, value)
    assert reason is not None
    values = _defaults() | {name: value}
    params, problems = validate(values)
    assert params is None and problems[0][0] == name


def test_rates_must_fit_together():
    _, problems = validate(_defaults() | {"control_rate_hz": 100.0})
    assert problems[0][0] == "control_rate_hz" and "divide" in problems[0][1]
    _, problems = validate(_defaults() | {"control_rate_hz": 120.0, "state_publish_rate_hz": 200.0})
    assert problems[0][0] == "state_publish_rate_hz"


def test_round_trip_stats_percentiles_in_microseconds():
    from mpc3_sim.lockstep import RoundTripStats

    stats = RoundTripStats()
    assert math.isnan(stats.percentile_us(50))
    for us in range(1, 101):           # 1 .. 100 us
        stats.record(us * 1e-6)
    assert len(stats) == 100
    assert stats.percentile_us(50) == pytest.approx(50.5)
    assert stats.percentile_us(99) == pytest.approx(99.01)
    assert stats.summary() == "lockstep round trip: median 50 us, p99 99 us over 100 steps"


def test_stepping_wall_leaves_the_paused_spans_out():
    from mpc3_sim.lockstep import SteppingWall

    now = [100.0]
    wall = SteppingWall(now=lambda: now[0])
    assert not wall.started and wall.seconds() == 0.0
    wall.pause()                      # before the start: nothing to leave out
    wall.start()
    now[0] = 110.0
    wall.pause()
    now[0] = 112.0
    assert wall.seconds() == 10.0     # paused now: the span so far is left out
    wall.pause()                      # a pause sent again changes nothing
    now[0] = 113.0
    wall.resume()
    now[0] = 120.0
    wall.resume()                     # so does a resume sent again
    assert wall.seconds() == 17.0
    wall.start(paused=True)           # a reset while paused counts from the next resume
    now[0] = 125.0
    wall.resume()
    now[0] = 126.0
    assert wall.seconds() == 1.0
