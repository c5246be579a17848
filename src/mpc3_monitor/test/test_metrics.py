"""Unit tests of mpc3_monitor.metrics on synthetic data with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc3_common.config import config_dir, load_network
from mpc3_common.geometry import PipeNetwork
from mpc3_monitor import metrics as m


@pytest.fixture(scope="module")
def paper() -> PipeNetwork:
    return PipeNetwork.from_config(load_network(config_dir() / "networks" / "paper.yaml"))


def test_track_surface_speed_uses_the_sprocket_radius():
    # 12 rpm at the tracks: 50.27 mm/s (the paper's derived track speed)
    omega = 12.0 * 2.0 * math.pi / 60.0
    assert m.track_surface_speed(omega) == pytest.approx(0.0502655, rel=1e-5)
    np.testing.assert_allclose(m.track_surface_speed([1.0, -2.0, 0.0], 0.1), [0.05, -0.1, 0.0])


def test_pure_rolling_has_zero_slip_and_rolls():
    v = np.array([0.0337, 0.0585, 0.0585])
    s = m.slip_ratio(v, v)
    np.testing.assert_array_equal(s, 0.0)
    np.testing.assert_array_equal(m.classify_contact(s, [30.0, 30.0, 30.0]), [m.ContactState.ROLL] * 3)


def test_known_slip_and_known_drag():
    # track turns at 0.06 m/s but the module moves at 0.05: s = 0.01 / 0.06 (slip)
    assert m.slip_ratio(0.06, 0.05) == pytest.approx(1.0 / 6.0)
    # track turns at 0.04 but is dragged at 0.05: s = -0.01 / 0.05 (drag)
    assert m.slip_ratio(0.04, 0.05) == pytest.approx(-0.2)
    states = m.classify_contact([1.0 / 6.0, -0.2, 0.01], [10.0, 10.0, 10.0], m.SlipThresholds(slip_ratio=0.05))
    assert list(states) == [m.ContactState.SLIP, m.ContactState.DRAG, m.ContactState.ROLL]


def test_spinning_in_place_is_full_slip_and_standing_still_is_rolling():
    assert m.slip_ratio(0.05, 0.0) == pytest.approx(1.0)
    assert m.slip_ratio(0.0, 0.05) == pytest.approx(-1.0)
    assert m.slip_ratio(0.0, 0.0) == 0.0  # eps keeps it finite


def test_no_contact_below_the_force_threshold_and_for_nan_force():
    states = m.classify_contact([0.5, 0.5, 0.0], [0.2, np.nan, 5.0], m.SlipThresholds(min_normal_force=1.0))
    assert list(states) == [m.ContactState.NO_CONTACT, m.ContactState.NO_CONTACT, m.ContactState.ROLL]


@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_slip_ratio_is_bounded_and_antisymmetric(vt, vg):
    s = float(m.slip_ratio(vt, vg))
    assert -2.0 <= s <= 2.0
    assert float(m.slip_ratio(vg, vt)) == pytest.approx(-s)


def test_thresholds_reject_nonsense():
    with pytest.raises(ValueError, match="slip_ratio"):
        m.SlipThresholds(slip_ratio=-0.1)
    with pytest.raises(ValueError, match="eps"):
        m.SlipThresholds(eps=0.0)


def test_evaluate_tracks_on_a_time_series():
    n = 5
    omega = np.tile([1.25, 1.5, 1.0], (n, 1))  # rad/s -> 0.05, 0.06, 0.04 m/s
    ground = np.full((n, 3), 0.05)
    sx, sy = np.tile([0.0, 0.01, -0.01], (n, 1)), np.tile([0.0, 0.003, 0.0], (n, 1))
    fx, fy = np.tile([0.0, -4.0, 4.0], (n, 1)), np.tile([0.0, -1.0, 0.0], (n, 1))
    res = m.evaluate_tracks(omega, ground, sx, sy, fx, fy, np.full((n, 3), 20.0))
    assert res.slip.shape == (n, 3)
    np.testing.assert_allclose(res.track_speed[0], [0.05, 0.06, 0.04])
    np.testing.assert_allclose(res.slip[0], [0.0, 1.0 / 6.0, -0.2])
    assert list(res.state[0]) == [m.ContactState.ROLL, m.ContactState.SLIP, m.ContactState.DRAG]
    np.testing.assert_allclose(res.skid_speed[0], [0.0, 0.003, 0.0])
    np.testing.assert_allclose(res.sliding_speed[0], [0.0, math.hypot(0.01, 0.003), 0.01])
    np.testing.assert_allclose(res.friction_power[0], [0.0, 0.04 + 0.003, 0.04])


def test_ape():
    np.testing.assert_allclose(m.absolute_percentage_error([33.62, 58.7, 57.8], [33.69, 58.51, 58.51]),
                               [0.07 / 33.69 * 100, 0.19 / 58.51 * 100, 0.71 / 58.51 * 100])
    assert math.isnan(float(m.absolute_percentage_error(1.0, 0.0)))


def test_theory_in_a_bend_matches_kims_numbers(paper):
    v = 0.05024  # mean of the paper's theoretical speeds
    elbow = paper.section_starts[1] + paper.sections[1].length / 2
    cases = {0: [33.69, 58.51, 58.51], 30: [35.91, 64.57, 50.24], 60: [41.96, 66.78, 41.96]}
    for mu_deg, expected in cases.items():
        got = m.theoretical_speeds(paper, elbow, math.radians(mu_deg), v) * 1000
        np.testing.assert_allclose(got, expected, atol=0.02)
        # the same in the U-bend (both bends curve the same way), and v in the straights
        ubend = paper.section_starts[3] + 0.3
        np.testing.assert_allclose(m.theoretical_speeds(paper, ubend, math.radians(mu_deg), v) * 1000,
                                   expected, atol=0.02)
    np.testing.assert_allclose(m.theoretical_speeds(paper, 0.3, 0.0, v), [v, v, v])


def test_theory_vectorised_and_ape_of_a_bend(paper):
    s = np.array([0.3, paper.section_starts[1] + 0.1, paper.section_starts[2] + 0.1])
    theory = m.theoretical_speeds(paper, s, 0.0, 0.05)
    assert theory.shape == (3, 3)
    np.testing.assert_allclose(theory[0], 0.05)
    np.testing.assert_allclose(theory[2], 0.05)
    # the paper's bend means at mu = 0 against Kim's: APE 1.2 % on average over the tracks... per track:
    sim = np.array([33.62, 58.7, 57.8]) / 1000
    ape = m.absolute_percentage_error(sim, m.theoretical_speeds(paper, s[1], 0.0, 0.05024))
    np.testing.assert_allclose(ape, [0.2, 0.33, 1.21], atol=0.03)
    assert m.reference_speed(theory[1]) == pytest.approx(0.05)


def test_traversal_time_and_expectation():
    t = np.linspace(0.0, 10.0, 11)
    s = 0.1 + 0.05 * t
    assert m.crossing_time(t, s, 0.1) == 0.0
    assert m.crossing_time(t, s, 0.325) == pytest.approx(4.5)
    assert m.crossing_time(t, s, 1.0) is None
    assert m.traversal_time(t, s, 0.2, 0.5) == pytest.approx(6.0)
    assert m.traversal_time(t, s, 0.2, 5.0) is None
    assert m.expected_traversal_time(2.82349, 0.05027) == pytest.approx(56.167, rel=1e-4)
    assert m.expected_traversal_time(1.0, 0.0) == math.inf


def test_friction_work_of_a_constant_force_and_speed():
    # 4 N of friction against 0.01 m/s sliding for 10 s: 0.4 J and 0.1 m of sliding, whatever the step
    acc = m.SectionAccumulator()
    for t in np.linspace(0.0, 10.0, 101):
        acc.update(float(t), 0, m.contact_rates([0.01, 0.0, 0.0], [0.0] * 3, [-4.0, 3.0, 0.0], [0.0] * 3))
    totals = acc.totals()
    np.testing.assert_allclose(totals[m.FRICTION_WORK], [0.4, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(totals[m.SLIP_DISTANCE], [0.1, 0.0, 0.0], atol=1e-12)


def test_irregular_dt_and_sections():
    # a rate ramping linearly in time is integrated exactly by the trapezoid rule on any grid
    rng = np.random.default_rng(1)
    t = np.sort(np.concatenate([[0.0, 4.0], rng.uniform(0.0, 4.0, 37)]))
    acc = m.SectionAccumulator(quantities=("x",))
    for tk in t:
        acc.update(float(tk), 0 if tk < 2.0 else 1, {"x": [tk, 2.0 * tk, 1.0]})
    total = acc.totals()["x"]
    np.testing.assert_allclose(total, [8.0, 16.0, 4.0], rtol=1e-12)
    # each interval goes to the section of its first sample: section 0 holds [0, first sample >= 2]
    first_in_1 = t[t >= 2.0][0]
    np.testing.assert_allclose(acc.totals(0)["x"][2], first_in_1, rtol=1e-12)
    assert acc.sections == [0, 1]
    np.testing.assert_allclose(acc.totals([0, 1])["x"], total)


def test_accumulator_skips_backwards_time_gaps_and_nan():
    acc = m.SectionAccumulator(quantities=("x",), max_gap=1.0)
    acc.update(0.0, 0, {"x": 1.0})
    acc.update(0.5, 0, {"x": 1.0})  # +0.5
    acc.update(0.2, 0, {"x": 1.0})  # backwards: restart
    acc.update(0.7, 0, {"x": 1.0})  # +0.5
    acc.update(5.0, 0, {"x": 1.0})  # gap of 4.3 s: not integrated
    acc.update(5.5, 0, {"x": float("nan")})  # invalid: restart
    acc.update(6.0, 0, {"x": 1.0})
    acc.update(6.25, 0, {"x": 1.0})  # +0.25
    np.testing.assert_allclose(acc.totals()["x"], [1.25, 1.25, 1.25])
    assert (acc.skipped_backwards, acc.skipped_gaps, acc.skipped_invalid) == (1, 1, 1)
    acc.reset()
    assert acc.sections == [] and acc.skipped_backwards == 0


def test_integrate_by_section_equals_the_accumulator():
    t = np.array([0.0, 0.1, 0.25, 0.3, 0.7])
    sec = np.array([0, 0, 1, 1, 2])
    rate = np.tile([1.0, 2.0, 3.0], (5, 1))
    acc = m.integrate_by_section(t, sec, {m.SLIP_DISTANCE: rate})
    np.testing.assert_allclose(acc.totals(0)[m.SLIP_DISTANCE], [0.25, 0.5, 0.75])
    np.testing.assert_allclose(acc.totals(1)[m.SLIP_DISTANCE], [0.45, 0.9, 1.35])
    assert 2 not in acc.sections
