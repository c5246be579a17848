"""bench/paper_run.largest_turn: how bench_physics tells a yaw transition inside a bend's steady part from noise."""

from __future__ import annotations

import numpy as np
import pytest
from paper_run import largest_turn

S = np.arange(0.0, 1.0, 0.002)     # m: one sample per 2 mm of travel


def test_a_snap_is_found_where_it_starts_with_its_sign():
    # the mu = 60 elbow's shape: steady, then +80 mrad over 40 mm from s = 0.92 m, then steady again
    angle = np.clip((S - 0.92) / 0.04, 0.0, 1.0) * 0.080
    change, at = largest_turn(S, angle, 0.6, 1.0, span=0.05)
    assert change == pytest.approx(0.080, abs=1e-9)
    assert 0.87 <= at <= 0.92 + 1e-9           # a 50 mm stretch that holds the whole 40 mm ramp


def test_a_turn_back_is_negative():
    angle = 0.05 - np.clip((S - 0.5) / 0.01, 0.0, 1.0) * 0.030
    change, _ = largest_turn(S, angle, 0.1, 0.9)
    assert change == pytest.approx(-0.030, abs=1e-9)


def test_only_the_window_counts():
    angle = np.where(S < 0.3, S, 0.3)           # turns before the window, constant inside it
    change, at = largest_turn(S, angle, 0.4, 0.9)
    assert change == 0.0
    assert 0.4 < at < 0.9


def test_a_slow_steady_lag_change_stays_below_the_span_budget():
    angle = 0.02 * S                            # 20 mrad per metre: 1 mrad per 50 mm
    change, _ = largest_turn(S, angle, 0.2, 0.8, span=0.05)
    assert change == pytest.approx(0.001, abs=1e-4)


def test_fewer_than_two_samples_in_the_window_give_none():
    assert largest_turn(S, np.zeros_like(S), 0.5, 0.501) is None
