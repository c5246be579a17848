"""Per-section statistics of a run, the way the paper reports them (pure numpy).

A section's STEADY window holds the samples where the whole robot body (length L_R, centred at the arc length
s) lies inside the section, trimmed by a settle margin at both ends:
    s - L_R/2 >= start + margin  and  s + L_R/2 <= end - margin.
Its WHOLE window holds the samples whose body centre is in the section (start <= s < end): the paper's min-max
ranges for the bends include the transitions, so bends report both. Groups pool the samples of every section
of one kind (the paper's table has one "straight" and one "bends" row per orientation).
Means are time-weighted (each sample weighs half the time to its neighbours), so irregular sampling is fine.
Given the measured orientation, each window also holds its mean direction and how far the robot rolled in it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .metrics import absolute_percentage_error

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

STRAIGHT = "straight"
BEND = "bend"
GROUP_LABELS = {STRAIGHT: "straights", BEND: "bends"}

# The paper's spring compressions (m): preload of every module in a straight, and the extra compression of the
# inner and outer modules in a bend.
PAPER_PRELOAD_COMPRESSION = 1.25e-3
PAPER_BEND_EXTRA_COMPRESSION = 1.5e-3


@dataclass(frozen=True)
class SectionSpan:
    """One section of the network as an arc-length interval [start, end) of the body centre."""

    index: int
    kind: str
    start: float
    end: float

    @property
    def length(self) -> float:
        return self.end - self.start


def section_spans(network: Any) -> list[SectionSpan]:
    """The sections of a mpc3_common.geometry.PipeNetwork (anything with .sections[i].kind/.length, .section_starts)."""
    starts = np.asarray(network.section_starts, dtype=float)
    return [SectionSpan(i, str(sec.kind), float(starts[i]), float(starts[i] + sec.length))
            for i, sec in enumerate(network.sections)]


def steady_mask(s: ArrayLike, span: SectionSpan, robot_length: float, settle_margin: float = 0.0) -> BoolArray:
    """Samples with the robot body fully inside `span`, `settle_margin` (m) away from both of its ends."""
    s_a = np.asarray(s, dtype=float)
    half = robot_length / 2.0
    return (s_a - half >= span.start + settle_margin) & (s_a + half <= span.end - settle_margin)


def whole_mask(s: ArrayLike, span: SectionSpan, last: bool = False) -> BoolArray:
    """Samples with the body centre in `span` (the last section also keeps s == end)."""
    s_a = np.asarray(s, dtype=float)
    upper = s_a <= span.end if last else s_a < span.end
    return (s_a >= span.start) & upper


def time_weights(t: ArrayLike) -> FloatArray:
    """Weight of each sample in a time average: half the time to the previous plus half to the next sample."""
    t_a = np.asarray(t, dtype=float)
    if t_a.size < 2:
        return np.ones_like(t_a)
    dt = np.diff(t_a)
    dt = np.where(dt > 0.0, dt, 0.0)
    w = np.zeros_like(t_a)
    w[:-1] += dt / 2.0
    w[1:] += dt / 2.0
    return w if w.sum() > 0.0 else np.ones_like(t_a)


@dataclass(frozen=True)
class Spread:
    """How widely the three track speeds swing over a window: (3,) arrays in m/s (NaN where it is empty)."""

    std: FloatArray  # time-weighted standard deviation about the window's mean
    p05: FloatArray  # 5th percentile
    p95: FloatArray  # 95th percentile


def spread(x: FloatArray, w: FloatArray) -> Spread:
    """Spread of the (M, 3) samples x with time weights w (M,)."""
    if x.shape[0] == 0:
        nan3 = np.full(x.shape[-1], np.nan)
        return Spread(nan3, nan3.copy(), nan3.copy())
    mean = np.average(x, axis=0, weights=w)
    std = np.sqrt(np.average((x - mean) ** 2, axis=0, weights=w))
    return Spread(std, np.percentile(x, 5.0, axis=0), np.percentile(x, 95.0, axis=0))


@dataclass(frozen=True)
class Orientation:
    """The measured orientation mu over a window (rad): its time-weighted mean direction, in [0, 2 pi), and how
    far it turned (the roll about the pipe axis: last minus first sample of each contiguous stretch of the window,
    summed). NaN for an empty window or without an orientation series."""

    mean: float = float("nan")
    roll: float = float("nan")


def window_orientation(mask: BoolArray, weights: FloatArray, angle: FloatArray) -> Orientation:
    """Orientation of the samples in `mask`: `angle` (N,) rad, unwrapped or not (each stretch is unwrapped)."""
    idx = np.flatnonzero(mask & np.isfinite(angle))
    if idx.size == 0:
        return Orientation()
    w = weights[idx] if weights[idx].sum() > 0.0 else np.ones(idx.size)
    mean = float(np.angle(np.sum(w * np.exp(1j * angle[idx])))) % (2.0 * np.pi)
    stretches = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    roll = sum(float(np.unwrap(angle[run])[-1] - angle[run][0]) for run in stretches)
    return Orientation(mean, roll)


@dataclass(frozen=True)
class WindowStats:
    """Speeds of the three tracks over one window of samples; arrays are (3,) (NaN where the window is empty)."""

    samples: int
    duration: float  # s
    mean: FloatArray  # m/s
    minimum: FloatArray
    maximum: FloatArray
    theory_mean: FloatArray
    ape: FloatArray  # %, of the means
    extras: dict[str, FloatArray] = field(default_factory=dict)  # time-weighted means of the extra series
    extras_max: dict[str, FloatArray] = field(default_factory=dict)  # maxima of the extra series
    # "raw": of the speeds themselves; other keys: of the speed-like series window_stats was given to spread
    spreads: dict[str, Spread] = field(default_factory=dict)
    orientation: Orientation = Orientation()   # of the measured mu, when window_stats was given it

    @property
    def ape_mean(self) -> float:
        """APE of the row (mean over the three tracks, as the paper quotes one number per row)."""
        return float(np.nanmean(self.ape)) if np.any(np.isfinite(self.ape)) else float("nan")


def window_stats(mask: BoolArray, weights: FloatArray, speed: FloatArray, theory: FloatArray,
                 extras: Mapping[str, FloatArray] | None = None,
                 spread_of: Mapping[str, FloatArray] | None = None,
                 angle: FloatArray | None = None) -> WindowStats:
    """Time-weighted mean, min, max and spread of `speed` (N, 3) and mean of `theory` (N, 3) over the samples in
    `mask`; the means and maxima of `extras`, the spreads of `spread_of` (other (N, 3) speed series, such as
    the speeds smoothed), and the orientation of `angle` (N,), the measured mu in rad."""
    extras = extras or {}
    series = {"raw": speed, **(spread_of or {})}
    idx = np.flatnonzero(mask)
    nan3 = np.full(speed.shape[-1], np.nan)
    if idx.size == 0:
        return WindowStats(0, 0.0, nan3, nan3, nan3, nan3, nan3, {k: nan3.copy() for k in extras},
                           {k: nan3.copy() for k in extras}, {k: spread(v[idx], nan3[:0]) for k, v in series.items()},
                           Orientation())
    w = weights[idx]
    if w.sum() <= 0.0:
        w = np.ones_like(w)

    def mean(a: FloatArray) -> FloatArray:
        return np.average(a[idx], axis=0, weights=w)

    sim_mean, th_mean = mean(speed), mean(theory)
    return WindowStats(
        samples=int(idx.size), duration=float(weights[idx].sum()), mean=sim_mean,
        minimum=np.min(speed[idx], axis=0), maximum=np.max(speed[idx], axis=0), theory_mean=th_mean,
        ape=absolute_percentage_error(sim_mean, th_mean), extras={k: mean(v) for k, v in extras.items()},
        extras_max={k: np.max(v[idx], axis=0) for k, v in extras.items()},
        spreads={k: spread(v[idx], w) for k, v in series.items()},
        orientation=Orientation() if angle is None else window_orientation(mask, weights, angle),
    )


@dataclass(frozen=True)
class SectionStats:
    """Statistics of one section (`indices` of one) or of a group of sections of one kind."""

    label: str  # "0 straight", "1 bend", ..., or "straights" / "bends"
    kind: str
    indices: tuple[int, ...]
    steady: WindowStats
    whole: WindowStats

    @property
    def is_group(self) -> bool:
        return self.label in GROUP_LABELS.values()


def _stats(label: str, kind: str, indices: Sequence[int], steady: BoolArray, whole: BoolArray,
           weights: FloatArray, speed: FloatArray, theory: FloatArray, extras: Mapping[str, FloatArray],
           spread_of: Mapping[str, FloatArray], angle: FloatArray | None) -> SectionStats:
    return SectionStats(label, kind, tuple(indices),
                        window_stats(steady, weights, speed, theory, extras, spread_of, angle),
                        window_stats(whole, weights, speed, theory, extras, spread_of, angle))


def section_statistics(t: ArrayLike, s: ArrayLike, speed: ArrayLike, theory: ArrayLike,
                       spans: Sequence[SectionSpan], robot_length: float, settle_margin: float = 0.0,
                       extras: Mapping[str, ArrayLike] | None = None,
                       include: ArrayLike | None = None,
                       spread_of: Mapping[str, ArrayLike] | None = None,
                       angle: ArrayLike | None = None) -> list[SectionStats]:
    """One SectionStats per section, then one per kind present ("straights", then "bends").

    t, s: (N,); speed, theory: (N, 3) track speeds (m/s); extras: other (N, 3) series whose mean per window is
    wanted too (slip ratio, ground speed, spring compression, normal force ...); include: (N,) bool, the
    samples that may enter any window (e.g. leave out the start-up before the robot is up to speed); spread_of:
    other (N, 3) speed series whose spread per window is wanted beside the speeds' own (WindowStats.spreads);
    angle: (N,) the measured orientation mu in rad (WindowStats.orientation; a group's roll is the sum of its
    sections').
    """
    t_a, s_a = np.asarray(t, dtype=float), np.asarray(s, dtype=float)
    speed_a, theory_a = np.asarray(speed, dtype=float), np.asarray(theory, dtype=float)
    extras_a = {k: np.asarray(v, dtype=float) for k, v in (extras or {}).items()}
    spread_a = {k: np.asarray(v, dtype=float) for k, v in (spread_of or {}).items()}
    angle_a = None if angle is None else np.asarray(angle, dtype=float)
    arrays = (("speed", speed_a), ("theory", theory_a), *extras_a.items(), *spread_a.items(),
              *((("angle", angle_a),) if angle_a is not None else ()))
    for name, a in arrays:
        if a.shape[0] != t_a.shape[0]:
            raise ValueError(f"{name} has {a.shape[0]} samples, t has {t_a.shape[0]}")
    weights = time_weights(t_a)
    allowed = np.ones(t_a.shape[0], bool) if include is None else np.asarray(include, dtype=bool)
    out: list[SectionStats] = []
    steady_by_kind: dict[str, BoolArray] = {}
    whole_by_kind: dict[str, BoolArray] = {}
    indices_by_kind: dict[str, list[int]] = {}
    for k, span in enumerate(spans):
        steady = steady_mask(s_a, span, robot_length, settle_margin) & allowed
        whole = whole_mask(s_a, span, last=k == len(spans) - 1) & allowed
        out.append(_stats(f"{span.index} {span.kind}", span.kind, [span.index], steady, whole, weights,
                          speed_a, theory_a, extras_a, spread_a, angle_a))
        steady_by_kind[span.kind] = steady_by_kind.get(span.kind, np.zeros_like(steady)) | steady
        whole_by_kind[span.kind] = whole_by_kind.get(span.kind, np.zeros_like(whole)) | whole
        indices_by_kind.setdefault(span.kind, []).append(span.index)
    for kind in (STRAIGHT, BEND, *sorted(set(indices_by_kind) - {STRAIGHT, BEND})):
        if kind in indices_by_kind:
            out.append(_stats(GROUP_LABELS.get(kind, kind + "s"), kind, indices_by_kind[kind],
                              steady_by_kind[kind], whole_by_kind[kind], weights, speed_a, theory_a, extras_a,
                              spread_a, angle_a))
    return out


def groups(stats: Iterable[SectionStats]) -> list[SectionStats]:
    """Only the group rows (straights, bends) of section_statistics' result."""
    return [st for st in stats if st.is_group]


def compression_increase(stats: Sequence[SectionStats], key: str = "compression") -> FloatArray:
    """Mean spring compression of each module in the bends minus that in the straights (steady windows), (3,).

    The paper: +1.5 mm for the inner and outer modules (PAPER_BEND_EXTRA_COMPRESSION).
    """
    by_label = {st.label: st for st in stats}
    straight, bend = by_label.get(GROUP_LABELS[STRAIGHT]), by_label.get(GROUP_LABELS[BEND])
    if straight is None or bend is None or key not in straight.steady.extras:
        return np.full(3, np.nan)
    return bend.steady.extras[key] - straight.steady.extras[key]
