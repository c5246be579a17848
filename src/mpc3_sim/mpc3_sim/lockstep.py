"""Step/reply bookkeeping of the simulator node as pure logic (no rclpy, no pybullet).

- SimClock: exact sim-time stamps (integer nanoseconds) from the physics step count.
- parse_torque_command: a /mpc3/track_torque_command message's names/efforts -> three clamped torques.
- ReplyInbox: lockstep matching of torque replies on the stamp they answer.
- LatestTorques: realtime mode's hold-the-latest-torques-until-too-old rule.
- Decimator: publish a lower-rate topic on its ticks of sim time.
- RateLimiter: at most one log line per period (wall clock), counting what it suppressed.
- RealtimePacer: wall-clock deadlines for sim time at a real-time factor, and the factor achieved.
- SteppingWall: wall time spent stepping, paused spans left out.
"""

from __future__ import annotations

import math
import time
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from mpc3_common.interfaces import TRACK_NAMES

NS_PER_S = 1_000_000_000


def rate_fraction(rate_hz: float) -> Fraction:
    """The rate as an exact fraction (a float like 240.0 or 333.3 becomes its shortest close fraction)."""
    return Fraction(rate_hz).limit_denominator(1_000_000)


def substeps_per_control(physics_rate_hz: float, control_rate_hz: float) -> int | None:
    """Physics steps per control step, or None when the control rate does not divide the physics rate."""
    if physics_rate_hz <= 0.0 or control_rate_hz <= 0.0:
        return None
    ratio = rate_fraction(physics_rate_hz) / rate_fraction(control_rate_hz)
    if ratio.denominator != 1 or ratio < 1:
        return None
    return int(ratio)


class SimClock:
    """Sim time of physics step n: round(n / rate) in integer nanoseconds, exact for any n (no float drift)."""

    def __init__(self, physics_rate_hz: float) -> None:
        rate = rate_fraction(physics_rate_hz)
        self._num = rate.numerator
        self._den = rate.denominator

    def stamp_ns(self, step_count: int) -> int:
        # n * den / num seconds, rounded half up to the nanosecond, in integers.
        return (2 * step_count * NS_PER_S * self._den + self._num) // (2 * self._num)

    @staticmethod
    def split(stamp_ns: int) -> tuple[int, int]:
        """(sec, nanosec) of a builtin_interfaces/Time."""
        return divmod(stamp_ns, NS_PER_S)

    @staticmethod
    def join(sec: int, nanosec: int) -> int:
        return sec * NS_PER_S + nanosec


@dataclass(frozen=True)
class ParsedTorques:
    """The outcome of one torque command: the torques to apply, or why it was refused."""

    torques: np.ndarray | None            # (3,) N m on track_a..c, clamped; None when refused
    error: str | None = None              # why refused
    unknown: tuple[str, ...] = ()         # names that are not drive joints (ignored)
    missing: tuple[str, ...] = ()         # drive joints the message did not name (zero torque)
    clamped: tuple[str, ...] = ()         # drive joints whose torque was clamped to the limit


def parse_torque_command(names: Sequence[str], efforts: Sequence[float], max_torque: float) -> ParsedTorques:
    """Map a JointState's (name, effort) pairs onto track_a..c; refuse non-finite values or mismatched lengths."""
    if len(names) != len(efforts):
        return ParsedTorques(None, f"{len(names)} names but {len(efforts)} efforts")
    torques = np.zeros(3)
    seen = [False, False, False]
    unknown: list[str] = []
    clamped: list[str] = []
    for name, effort in zip(names, efforts, strict=True):
        try:
            index = TRACK_NAMES.index(name)
        except ValueError:
            unknown.append(name)
            continue
        value = float(effort)
        if not math.isfinite(value):
            return ParsedTorques(None, f"{name} effort is not finite ({value})")
        if abs(value) > max_torque:
            value = math.copysign(max_torque, value)
            clamped.append(name)
        torques[index] = value
        seen[index] = True
    missing = tuple(n for n, s in zip(TRACK_NAMES, seen, strict=True) if not s)
    return ParsedTorques(torques, None, tuple(unknown), missing, tuple(clamped))


@dataclass
class ReplyInbox:
    """Lockstep: the sim expects the reply to one stamp; a reply with any other stamp is stale."""

    expected_ns: int | None = None
    torques: np.ndarray | None = None
    replies: int = 0
    stale: int = 0

    def expect(self, stamp_ns: int) -> None:
        self.expected_ns = stamp_ns
        self.torques = None

    def offer(self, stamp_ns: int, torques: np.ndarray) -> bool:
        """True when this reply answers the expected stamp (kept), False when stale (dropped)."""
        if self.expected_ns is None or stamp_ns != self.expected_ns or self.torques is not None:
            self.stale += 1
            return False
        self.torques = torques
        self.replies += 1
        return True

    @property
    def answered(self) -> bool:
        return self.torques is not None

    def clear(self) -> None:
        self.expected_ns = None
        self.torques = None


@dataclass
class LatestTorques:
    """Realtime: the latest accepted torques, held until they are older than the timeout (wall clock)."""

    torques: np.ndarray | None = None
    received_at: float = -math.inf

    def update(self, torques: np.ndarray, now: float) -> None:
        self.torques = torques
        self.received_at = now

    def current(self, now: float, timeout: float) -> np.ndarray | None:
        if self.torques is None or now - self.received_at > timeout:
            return None
        return self.torques

    def clear(self) -> None:
        self.torques = None
        self.received_at = -math.inf


class Decimator:
    """True on the control steps where sim time enters a new 1/rate tick; rate 0 never fires.

    Ticks are counted from the physics step count in exact fractions (not from rounded stamps), so the number
    of messages per sim second is exact when the rate divides the control rate. Time going backwards (a reset)
    restarts the count.
    """

    def __init__(self, rate_hz: float, physics_rate_hz: float) -> None:
        self._physics = rate_fraction(physics_rate_hz)
        self._last_tick: int | None = None
        self.set_rate(rate_hz)

    def set_rate(self, rate_hz: float) -> None:
        self._ratio = rate_fraction(rate_hz) / self._physics if rate_hz > 0.0 else None
        self._last_tick = None

    def due(self, step_count: int) -> bool:
        if self._ratio is None:
            return False
        tick = (step_count * self._ratio.numerator) // self._ratio.denominator
        if tick == self._last_tick:
            return False
        self._last_tick = tick
        return True

    def restart(self) -> None:
        self._last_tick = None


@dataclass
class RateLimiter:
    """At most one event per `period` seconds of `now()`; `suppressed` counts the events dropped since."""

    period: float
    now: Callable[[], float] = time.monotonic
    _last: float = field(default=-math.inf, init=False)
    suppressed: int = field(default=0, init=False)

    def ready(self) -> tuple[bool, int]:
        """(may log now, events suppressed since the last logged one)."""
        t = self.now()
        if t - self._last >= self.period:
            self._last = t
            dropped, self.suppressed = self.suppressed, 0
            return True, dropped
        self.suppressed += 1
        return False, 0


class RealtimePacer:
    """Wall-clock deadline of each sim time at a real-time factor; re-anchors after a rate change or overrun."""

    def __init__(self, real_time_factor: float, now: Callable[[], float] = time.monotonic,
                 max_lag: float = 0.5) -> None:
        self.now = now
        self.max_lag = max_lag
        self.overruns = 0
        self.set_factor(real_time_factor)

    def set_factor(self, real_time_factor: float) -> None:
        self.factor = real_time_factor
        self._anchor_wall: float | None = None
        self._anchor_sim = 0.0

    def anchor(self, sim_time: float) -> None:
        self._anchor_wall = self.now()
        self._anchor_sim = sim_time

    def deadline(self, sim_time: float) -> float:
        """Wall time at which `sim_time` is due; if far behind, re-anchor (no burst to catch up)."""
        if self._anchor_wall is None:
            self.anchor(sim_time)
        due = self._anchor_wall + (sim_time - self._anchor_sim) / self.factor
        if self.now() - due > self.max_lag:
            self.overruns += 1
            self.anchor(sim_time)
            due = self._anchor_wall
        return due


class FactorMeter:
    """Real-time factor achieved: sim time advanced over wall time, over the window since the last read."""

    def __init__(self, now: Callable[[], float] = time.monotonic) -> None:
        self.now = now
        self._wall = now()
        self._sim = 0.0

    def read(self, sim_time: float) -> float:
        wall = self.now()
        dt_wall = wall - self._wall
        factor = (sim_time - self._sim) / dt_wall if dt_wall > 0.0 else 0.0
        self._wall, self._sim = wall, sim_time
        return factor

    def restart(self, sim_time: float) -> None:
        self._wall = self.now()
        self._sim = sim_time


class SteppingWall:
    """Wall time since `start()` with the paused spans left out: the wall the sim spent stepping (its sim time
    over this is the real-time factor of the run, not of the wait for the recorder at the end)."""

    def __init__(self, now: Callable[[], float] = time.monotonic) -> None:
        self.now = now
        self._started: float | None = None
        self._paused_since: float | None = None
        self._paused = 0.0

    @property
    def started(self) -> bool:
        return self._started is not None

    def start(self, paused: bool = False) -> None:
        self._started = self.now()
        self._paused_since = self._started if paused else None
        self._paused = 0.0

    def pause(self) -> None:
        if self._started is not None and self._paused_since is None:
            self._paused_since = self.now()

    def resume(self) -> None:
        if self._paused_since is not None:
            self._paused += self.now() - self._paused_since
            self._paused_since = None

    def seconds(self) -> float:
        """s of wall time stepping so far; 0 before start()."""
        if self._started is None:
            return 0.0
        now = self.now()
        held = self._paused + (now - self._paused_since if self._paused_since is not None else 0.0)
        return now - self._started - held


class RoundTripStats:
    """Wall-clock round trips of the lockstep exchange: /joint_states published -> matching torque reply in hand."""

    def __init__(self) -> None:
        self._samples = array("d")

    def record(self, seconds: float) -> None:
        self._samples.append(seconds)

    def __len__(self) -> int:
        return len(self._samples)

    def percentile_us(self, q: float) -> float:
        """The q-th percentile (0..100) in microseconds; NaN before the first sample."""
        if not self._samples:
            return float("nan")
        return float(np.percentile(np.frombuffer(self._samples, dtype=np.float64), q)) * 1e6

    def summary(self) -> str:
        return (f"lockstep round trip: median {self.percentile_us(50):.0f} us, p99 {self.percentile_us(99):.0f} us "
                f"over {len(self)} steps")
