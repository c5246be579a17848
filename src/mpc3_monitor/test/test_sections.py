"""Section statistics (mpc3_monitor.sections) on synthetic runs with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpc3_common.config import config_dir, load_network
from mpc3_common.geometry import PipeNetwork
from mpc3_monitor import metrics as m
from mpc3_monitor import sections as sx

L_R = 0.200
V = 0.05


@pytest.fixture(scope="module")
def paper() -> PipeNetwork:
    return PipeNetwork.from_config(load_network(config_dir() / "networks" / "paper.yaml"))


def _run(network, mu, rate=50.0, factor=None):
    t = np.arange(0.0, (network.length - L_R) / V, 1.0 / rate)
    s = L_R / 2 + V * t
    theory = m.theoretical_speeds(network, s, mu, V)
    speed = theory * (1.0 if factor is None else factor(t, s))
    return t, s, theory, speed


def test_spans_of_the_paper_network(paper):
    spans = sx.section_spans(paper)
    assert [sp.kind for sp in spans] == ["straight", "bend", "straight", "bend", "straight"]
    assert spans[0].start == 0.0 and spans[0].end == pytest.approx(0.55)
    assert spans[1].length == pytest.approx(0.4188 * math.pi / 2)
    assert spans[-1].end == pytest.approx(paper.length)


def test_steady_window_keeps_the_body_inside():
    span = sx.SectionSpan(1, "bend", 1.0, 2.0)
    s = np.array([1.05, 1.1, 1.5, 1.9, 1.95])
    np.testing.assert_array_equal(sx.steady_mask(s, span, 0.2), [False, True, True, True, False])
    np.testing.assert_array_equal(sx.steady_mask(s, span, 0.2, settle_margin=0.05), [0, 0, 1, 0, 0])
    np.testing.assert_array_equal(sx.whole_mask(s, span), [1, 1, 1, 1, 1])
    assert not sx.whole_mask([2.0], span)[0] and sx.whole_mask([2.0], span, last=True)[0]


def test_pure_rolling_at_mu0_gives_kims_speeds_and_zero_ape(paper):
    t, s, theory, speed = _run(paper, 0.0)
    stats = sx.section_statistics(t, s, speed, theory, sx.section_spans(paper), L_R)
    labels = [st.label for st in stats]
    assert labels == ["0 straight", "1 bend", "2 straight", "3 bend", "4 straight", "straights", "bends"]
    bends = stats[-1]
    kim = m.theoretical_speeds(paper, paper.section_starts[1] + 0.3, 0.0, V)
    np.testing.assert_allclose(bends.steady.mean, kim, rtol=1e-12)
    np.testing.assert_allclose(bends.steady.ape, 0.0, atol=1e-9)
    np.testing.assert_allclose(stats[-2].steady.mean, V)
    np.testing.assert_allclose(stats[1].whole.maximum, kim, rtol=1e-12)


def test_whole_bend_range_includes_the_transitions(paper):
    # tracks keep v until the body is fully inside the bend (a transition the steady window leaves out)
    t, s, theory, _ = _run(paper, 0.0)
    spans = sx.section_spans(paper)
    inside = sx.steady_mask(s, spans[1], L_R) | sx.steady_mask(s, spans[3], L_R)
    speed = np.where(inside[:, None], theory, V)
    stats = sx.section_statistics(t, s, speed, theory, spans, L_R)
    kim = m.theoretical_speeds(paper, paper.section_starts[1] + 0.3, 0.0, V)
    assert stats[1].whole.maximum[0] == pytest.approx(V) and stats[1].steady.maximum[0] == pytest.approx(kim[0])
    assert stats[1].whole.minimum[1] == pytest.approx(V) and stats[1].steady.minimum[1] == pytest.approx(kim[1])
    np.testing.assert_allclose(stats[-1].steady.ape, 0.0, atol=1e-9)
    assert stats[-1].whole.ape[0] > 1.0
    # the last straight (150 mm) is shorter than the body: no steady samples
    assert stats[4].steady.samples == 0 and math.isnan(stats[4].steady.mean[0])
    assert stats[4].whole.samples > 0
    # steady duration of the elbow: (arc - L_R) / v
    assert stats[1].steady.duration == pytest.approx((paper.sections[1].length - L_R) / V, abs=0.05)


def test_known_error_gives_the_right_ape(paper):
    # track B runs 3 % fast everywhere: APE 3 % for B, 0 for A and C, row APE 1 %
    t, s, theory, speed = _run(paper, math.radians(30), factor=lambda t, s: np.array([1.0, 1.03, 1.0]))
    stats = sx.section_statistics(t, s, speed, theory, sx.section_spans(paper), L_R)
    for st in sx.groups(stats):
        np.testing.assert_allclose(st.steady.ape, [0.0, 3.0, 0.0], atol=1e-9)
        assert st.steady.ape_mean == pytest.approx(1.0)


def test_extras_and_compression_increase(paper):
    t, s, theory, speed = _run(paper, 0.0)
    kinds = np.array([paper.sections[paper.section_index(x)].kind for x in s])
    comp = np.full((t.size, 3), sx.PAPER_PRELOAD_COMPRESSION)
    comp[kinds == "bend", 1:] += sx.PAPER_BEND_EXTRA_COMPRESSION
    slip = np.tile([0.0, 0.1, -0.1], (t.size, 1))
    stats = sx.section_statistics(t, s, speed, theory, sx.section_spans(paper), L_R,
                                  extras={"compression": comp, "slip": slip})
    np.testing.assert_allclose(sx.compression_increase(stats), [0.0, 1.5e-3, 1.5e-3], atol=1e-12)
    np.testing.assert_allclose(stats[0].steady.extras["slip"], [0.0, 0.1, -0.1])
    np.testing.assert_allclose(stats[0].steady.extras_max["compression"], 1.25e-3)


def test_time_weighted_means_with_irregular_sampling():
    # dense samples at one value must not outweigh sparse samples of another over the same time
    t = np.concatenate([np.linspace(0.0, 1.0, 101), [2.0]])
    speed = np.where(t[:, None] <= 1.0, 1.0, 3.0) * np.ones((1, 3))
    w = sx.time_weights(t)
    assert w.sum() == pytest.approx(2.0)
    st = sx.window_stats(np.ones(t.size, bool), w, speed, speed)
    # trapezoid weights: 1 s at 1.0 + the half second either side of the last interval
    assert st.mean[0] == pytest.approx((1.0 * 1.0 + 0.5 * 1.0 + 0.5 * 3.0) / 2.0, rel=1e-12)


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError, match="speed has 2 samples"):
        sx.section_statistics([0.0, 1.0, 2.0], [0.0, 1.0, 2.0], np.zeros((2, 3)), np.zeros((3, 3)),
                              [sx.SectionSpan(0, "straight", 0.0, 3.0)], 0.2)


def test_the_spread_of_a_sine_and_of_its_smoothed_copy():
    # 30 Hz samples of a 3.4 Hz swing of amplitude a about 50 mm/s: sd = a / sqrt(2), and the 5-95 % range is
    # +-a sin(0.45 pi), as P(sin <= x) = 1/2 + asin(x) / pi
    t = np.arange(0.0, 20.0, 1.0 / 30.0)
    a = 0.006
    speed = 0.05 + a * np.sin(2.0 * math.pi * 3.4 * t)[:, None] * np.array([1.0, 0.5, 0.0])
    smooth = np.full_like(speed, 0.05)
    w = sx.time_weights(t)
    st = sx.window_stats(np.ones(t.size, bool), w, speed, speed, spread_of={"smoothed": smooth})
    raw = st.spreads["raw"]
    np.testing.assert_allclose(raw.std, [a / math.sqrt(2.0), 0.5 * a / math.sqrt(2.0), 0.0], rtol=0.02, atol=1e-12)
    edge = a * math.sin(0.45 * math.pi)
    np.testing.assert_allclose(raw.p95 - 0.05, [edge, edge / 2.0, 0.0], rtol=0.03, atol=1e-12)
    np.testing.assert_allclose(0.05 - raw.p05, [edge, edge / 2.0, 0.0], rtol=0.03, atol=1e-12)
    np.testing.assert_allclose(st.spreads["smoothed"].std, 0.0, atol=1e-12)
    empty = sx.window_stats(np.zeros(t.size, bool), w, speed, speed, spread_of={"smoothed": smooth})
    assert all(np.isnan(getattr(sp, k)).all() for sp in empty.spreads.values() for k in ("std", "p05", "p95"))


def test_the_orientation_of_each_window_and_its_roll(paper):
    # mu 359 deg in the first straight, rolling +4 deg (through 0) along the first bend, then held at 3 deg
    t, s, theory, speed = _run(paper, 0.0)
    bend = sx.section_spans(paper)[1]
    along = np.clip((s - bend.start) / bend.length, 0.0, 1.0)
    mu = np.radians(359.0 + 4.0 * along) % (2.0 * math.pi)     # wrapped, as a raw angle would be
    stats = sx.section_statistics(t, s, speed, theory, sx.section_spans(paper), L_R, angle=mu)
    by_label = {st.label: st.steady.orientation for st in stats}
    straight, elbow = by_label["0 straight"], by_label["1 bend"]
    assert math.degrees(straight.mean) == pytest.approx(359.0, abs=1e-9) and straight.roll == pytest.approx(0.0)
    # the steady window leaves out half the body length at either end: it sees the middle of the roll
    inside = (bend.length - L_R) / bend.length
    assert math.degrees(elbow.roll) == pytest.approx(4.0 * inside, rel=1e-2)
    assert math.degrees(elbow.mean) == pytest.approx(1.0, abs=0.05)       # 359 + 2 deg, across the wrap
    # a group's roll adds its sections' (the U-bend does not roll)
    assert by_label["bends"].roll == pytest.approx(elbow.roll + by_label["3 bend"].roll, abs=1e-12)
    assert by_label["3 bend"].roll == pytest.approx(0.0, abs=1e-12)


def test_no_orientation_without_an_angle(paper):
    t, s, theory, speed = _run(paper, 0.0)
    stats = sx.section_statistics(t, s, speed, theory, sx.section_spans(paper), L_R)
    assert all(math.isnan(st.steady.orientation.mean) and math.isnan(st.steady.orientation.roll) for st in stats)
