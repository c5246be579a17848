"""Slip, drag and theory metrics of the three tracks (pure numpy; shared by monitor_node and the analysis).

Every function is vectorised: a per-track quantity is an array whose last axis is the track (A, B, C), so one
control step is shape (3,) and a time series is (N, 3). Units are SI throughout (m, s, m/s, N, J).

Sign conventions (docs/ros_api.md, frame `track_X_contact`: x forward along the track, y across):
- track surface speed v_t = omega * D_s / 2 (what the drivetrain turns the track at),
- ground speed v_g = contact_velocity.angular.x (how fast the module moves over the wall),
- slip ratio s = (v_t - v_g) / max(|v_t|, |v_g|, eps): s > 0 slip (spins faster than it moves),
  s < 0 drag (dragged faster than it turns), 0 pure rolling,
- sliding velocity = contact_velocity.linear.{x,y} (track material over the wall at the patch).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

SPROCKET_DIAMETER = 0.080  # m, D_s of the paper (all three tracks)

SLIP_DISTANCE = "slip_distance"  # m, integral of |sliding speed| dt
FRICTION_WORK = "friction_work"  # J, integral of |friction force . sliding velocity| dt

FloatArray = NDArray[np.float64]


class ContactState(IntEnum):
    """How one track meets the wall at one instant."""

    NO_CONTACT = 0
    ROLL = 1
    SLIP = 2
    DRAG = 3


@dataclass(frozen=True)
class SlipThresholds:
    """Where rolling ends: |slip ratio| above `slip_ratio` is slip or drag; below `min_normal_force` no contact.

    `eps` (m/s) keeps the slip ratio finite when the track is at rest and not moving over the wall.
    """

    slip_ratio: float = 0.05
    min_normal_force: float = 1.0  # N
    eps: float = 1e-3  # m/s

    def __post_init__(self) -> None:
        for name in ("slip_ratio", "min_normal_force", "eps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"SlipThresholds.{name} must be finite and >= 0, got {value!r}")
        if self.eps == 0.0:
            raise ValueError("SlipThresholds.eps must be > 0")


def _f(x: ArrayLike) -> FloatArray:
    return np.asarray(x, dtype=np.float64)


def track_surface_speed(omega: ArrayLike, sprocket_diameter: float = SPROCKET_DIAMETER) -> FloatArray:
    """Surface speed of a track driven at `omega` (rad/s) by a sprocket of diameter D_s: v_t = omega D_s / 2."""
    return _f(omega) * (sprocket_diameter / 2.0)


def slip_ratio(track_speed: ArrayLike, ground_speed: ArrayLike, eps: float = SlipThresholds.eps) -> FloatArray:
    """Longitudinal slip ratio s = (v_t - v_g) / max(|v_t|, |v_g|, eps), in [-2, 2]; > 0 slip, < 0 drag."""
    vt, vg = _f(track_speed), _f(ground_speed)
    return (vt - vg) / np.maximum(np.maximum(np.abs(vt), np.abs(vg)), eps)


def classify_contact(slip: ArrayLike, normal_force: ArrayLike,
                     thresholds: SlipThresholds = SlipThresholds()) -> NDArray[np.int8]:
    """ContactState codes (int8 array, same shape): no contact below the force threshold, else roll/slip/drag."""
    s, fn = np.broadcast_arrays(_f(slip), _f(normal_force))
    state = np.full(s.shape, ContactState.ROLL, dtype=np.int8)
    state[s > thresholds.slip_ratio] = ContactState.SLIP
    state[s < -thresholds.slip_ratio] = ContactState.DRAG
    state[~(fn >= thresholds.min_normal_force)] = ContactState.NO_CONTACT  # NaN force counts as no contact
    return state


def lateral_skid_speed(lateral_sliding_velocity: ArrayLike) -> FloatArray:
    """Speed of sideways sliding of the track over the wall, |linear.y| (m/s)."""
    return np.abs(_f(lateral_sliding_velocity))


def sliding_speed(sliding_x: ArrayLike, sliding_y: ArrayLike) -> FloatArray:
    """Magnitude of the sliding velocity of the track material over the wall at the patch (m/s)."""
    return np.hypot(_f(sliding_x), _f(sliding_y))


def friction_power(force_x: ArrayLike, force_y: ArrayLike, sliding_x: ArrayLike,
                   sliding_y: ArrayLike) -> FloatArray:
    """Power dissipated by friction at the patch: |F_friction . v_sliding| (W)."""
    return np.abs(_f(force_x) * _f(sliding_x) + _f(force_y) * _f(sliding_y))


def contact_rates(sliding_x: ArrayLike, sliding_y: ArrayLike, force_x: ArrayLike,
                  force_y: ArrayLike) -> dict[str, FloatArray]:
    """The integrands of SectionAccumulator: {SLIP_DISTANCE: |v_sliding|, FRICTION_WORK: |F . v_sliding|}."""
    return {SLIP_DISTANCE: sliding_speed(sliding_x, sliding_y),
            FRICTION_WORK: friction_power(force_x, force_y, sliding_x, sliding_y)}


@dataclass(frozen=True)
class TrackMetrics:
    """Every per-track metric of one instant (arrays (3,)) or of a time series (arrays (N, 3))."""

    track_speed: FloatArray  # m/s, v_t
    ground_speed: FloatArray  # m/s, v_g
    slip: FloatArray  # slip ratio
    state: NDArray[np.int8]  # ContactState codes
    skid_speed: FloatArray  # m/s, |lateral sliding|
    sliding_speed: FloatArray  # m/s
    friction_power: FloatArray  # W
    normal_force: FloatArray  # N


def evaluate_tracks(omega: ArrayLike, ground_speed: ArrayLike, sliding_x: ArrayLike, sliding_y: ArrayLike,
                    force_x: ArrayLike, force_y: ArrayLike, normal_force: ArrayLike,
                    thresholds: SlipThresholds = SlipThresholds(),
                    sprocket_diameter: float = SPROCKET_DIAMETER) -> TrackMetrics:
    """All per-track metrics from the raw signals: drive joint velocity, contact wrench and contact velocity."""
    vt = track_surface_speed(omega, sprocket_diameter)
    vg = _f(ground_speed)
    s = slip_ratio(vt, vg, thresholds.eps)
    fn = _f(normal_force)
    return TrackMetrics(
        track_speed=vt, ground_speed=vg, slip=s, state=classify_contact(s, fn, thresholds),
        skid_speed=lateral_skid_speed(sliding_y), sliding_speed=sliding_speed(sliding_x, sliding_y),
        friction_power=friction_power(force_x, force_y, sliding_x, sliding_y), normal_force=fn,
    )


def absolute_percentage_error(simulated: ArrayLike, theoretical: ArrayLike) -> FloatArray:
    """APE = |sim - theory| / |theory| * 100 (%); NaN where the theory is 0."""
    sim, th = _f(simulated), _f(theoretical)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(th != 0.0, np.abs(sim - th) / np.abs(th) * 100.0, np.nan)


def theoretical_speeds(network: Any, s: ArrayLike, mu: ArrayLike, v: ArrayLike,
                       rigid_row: tuple[Sequence[float], float] | None = None) -> FloatArray:
    """Kim et al. track speeds at arc length(s) `s` and orientation(s) `mu` for body speed(s) `v`: (..., 3);
    with `rigid_row` = (roller offsets, roller radius), the rigid-row law's in the bends instead.

    Scalars give (3,); arrays of N samples give (N, 3). The laws themselves live in mpc3_common.kinematics.
    """
    from mpc3_common.kinematics import theoretical_track_speeds

    s_a, mu_a, v_a = np.broadcast_arrays(_f(s), _f(mu), _f(v))
    if s_a.ndim == 0:
        return _f(theoretical_track_speeds(network, float(s_a), float(mu_a), float(v_a), rigid_row))
    flat = [theoretical_track_speeds(network, float(si), float(mi), float(vi), rigid_row)
            for si, mi, vi in zip(s_a.ravel(), mu_a.ravel(), v_a.ravel(), strict=True)]
    return _f(flat).reshape((*s_a.shape, 3))


def reference_speed(track_speeds: ArrayLike) -> FloatArray:
    """Body speed v implied by three track speeds: their mean (Kim's three speeds average to v in any bend)."""
    from mpc3_common.kinematics import mean_track_speed

    return _f(mean_track_speed(_f(track_speeds)))


def expected_traversal_time(path_length: float, speed: float) -> float:
    """Time to travel the robot path D_R at constant speed v: D_R / v (s); inf for v <= 0."""
    return path_length / speed if speed > 0.0 else math.inf


def crossing_time(t: ArrayLike, s: ArrayLike, s_target: float) -> float | None:
    """First time the arc length reaches `s_target` (linear interpolation between samples); None if never."""
    t_a, s_a = _f(t), _f(s)
    reached = np.flatnonzero(s_a >= s_target)
    if reached.size == 0:
        return None
    k = int(reached[0])
    if k == 0:
        return float(t_a[0])
    s0, s1 = s_a[k - 1], s_a[k]
    frac = (s_target - s0) / (s1 - s0) if s1 != s0 else 1.0
    return float(t_a[k - 1] + frac * (t_a[k] - t_a[k - 1]))


def traversal_time(t: ArrayLike, s: ArrayLike, s_start: float, s_end: float) -> float | None:
    """Time between the body centre reaching `s_start` and reaching `s_end`; None if the run never got there."""
    t0, t1 = crossing_time(t, s, s_start), crossing_time(t, s, s_end)
    return None if t0 is None or t1 is None else t1 - t0


@dataclass
class SectionAccumulator:
    """Time integrals of per-track rates, kept per section: slip distance and friction work by default.

    update(t, section, values) takes the rates of one instant ({name: (n_tracks,)} in units per second) and
    integrates them with the trapezoidal rule over the interval since the previous update, whatever its
    length (irregular dt). The interval is booked to the section of its first sample. An update with time
    not after the previous one (a reset of sim time) or with non-finite values starts a new integration
    without booking anything; so does a gap longer than `max_gap` (s). Those events are counted.
    """

    quantities: tuple[str, ...] = (SLIP_DISTANCE, FRICTION_WORK)
    n_tracks: int = 3
    max_gap: float = math.inf
    totals_by_section: dict[int, dict[str, FloatArray]] = field(default_factory=dict)
    skipped_backwards: int = 0
    skipped_invalid: int = 0
    skipped_gaps: int = 0
    _last: tuple[float, int, dict[str, FloatArray]] | None = field(default=None, repr=False)

    def update(self, t: float, section: int, values: Mapping[str, ArrayLike]) -> None:
        rates: dict[str, FloatArray] = {}
        for name in self.quantities:
            rate = np.broadcast_to(_f(values[name]), (self.n_tracks,)).astype(np.float64)
            rates[name] = rate
        if not math.isfinite(t) or not all(np.all(np.isfinite(r)) for r in rates.values()):
            self.skipped_invalid += 1
            self._last = None
            return
        last, self._last = self._last, (float(t), int(section), rates)
        if last is None:
            return
        t0, section0, rates0 = last
        dt = t - t0
        if dt <= 0.0:
            self.skipped_backwards += 1
            return
        if dt > self.max_gap:
            self.skipped_gaps += 1
            return
        book = self.totals_by_section.setdefault(
            section0, {name: np.zeros(self.n_tracks) for name in self.quantities})
        for name in self.quantities:
            book[name] += 0.5 * (rates0[name] + rates[name]) * dt

    @property
    def sections(self) -> list[int]:
        return sorted(self.totals_by_section)

    def totals(self, sections: int | Iterable[int] | None = None) -> dict[str, FloatArray]:
        """Per-track totals (n_tracks,) of one section, of several, or (None) of the whole run."""
        if sections is None:
            chosen: Iterable[int] = self.totals_by_section
        elif isinstance(sections, int | np.integer):
            chosen = [int(sections)]
        else:
            chosen = sections
        out = {name: np.zeros(self.n_tracks) for name in self.quantities}
        for sec in chosen:
            for name, value in self.totals_by_section.get(sec, {}).items():
                out[name] += value
        return out

    def reset(self) -> None:
        self.totals_by_section.clear()
        self._last = None
        self.skipped_backwards = self.skipped_invalid = self.skipped_gaps = 0


def integrate_by_section(t: ArrayLike, section: ArrayLike, rates: Mapping[str, ArrayLike],
                         max_gap: float = math.inf) -> SectionAccumulator:
    """Run a SectionAccumulator over a whole time series: t (N,), section (N,), rates {name: (N, 3)}."""
    t_a, sec_a = _f(t), np.asarray(section)
    arrays = {name: _f(r) for name, r in rates.items()}
    n_tracks = next(iter(arrays.values())).shape[-1] if arrays else 3
    acc = SectionAccumulator(quantities=tuple(arrays), n_tracks=n_tracks, max_gap=max_gap)
    for k in range(t_a.shape[0]):
        acc.update(float(t_a[k]), int(sec_a[k]), {name: a[k] for name, a in arrays.items()})
    return acc
