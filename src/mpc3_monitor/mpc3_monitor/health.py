"""Health checks of the monitor, pure Python: contact loss (debounced), stall, and the two peers (sim, differential).

Levels follow diagnostic_msgs/DiagnosticStatus: OK 0, WARN 1, ERROR 2, STALE 3.
"""

from __future__ import annotations

from dataclasses import dataclass

OK, WARN, ERROR, STALE = 0, 1, 2, 3
# s: sim times are whole nanoseconds, but as floats a span of exactly the window (5 s of 30 Hz samples) comes out a
# few 1e-15 s either side of it, depending on how each stamp was converted; spans within this count as equal
TIME_TOLERANCE = 1e-6


@dataclass
class ContactLossWatch:
    """Lost when the normal force stayed below `min_force` for longer than `debounce` s (sim time)."""

    min_force: float
    debounce: float
    below_since: float | None = None
    last_t: float | None = None

    def update(self, t: float, normal_force: float) -> None:
        if self.last_t is not None and t < self.last_t:  # sim time went back (reset): start over
            self.below_since = None
        self.last_t = t
        if normal_force >= self.min_force:  # NaN counts as below
            self.below_since = None
        elif self.below_since is None:
            self.below_since = t

    @property
    def lost(self) -> bool:
        return (self.below_since is not None and self.last_t is not None
                and self.last_t - self.below_since > self.debounce)


@dataclass
class StallWatch:
    """Stalled when, with the motor commanded, s advanced less than `distance` over `window` s of sim time."""

    distance: float
    window: float
    anchor: tuple[float, float] | None = None  # (t, s) since when no progress of `distance` was made
    last: tuple[float, float] | None = None

    def update(self, t: float, s: float, commanded: bool) -> None:
        if not commanded or self.last is None or t < self.last[0]:
            self.anchor = (t, s) if commanded else None
        elif self.anchor is None or s - self.anchor[1] >= self.distance:
            self.anchor = (t, s)
        self.last = (t, s)

    def restart(self) -> None:
        """Judge afresh from the next sample (after a node restart: the steps the robot ran limp are no stall)."""
        self.anchor = self.last = None

    @property
    def stalled(self) -> bool:
        return (self.anchor is not None and self.last is not None
                and self.last[0] - self.anchor[0] >= self.window - TIME_TOLERANCE)


@dataclass
class PeerWatch:
    """Wall-clock liveness: `sim` is late when /clock has not advanced for `timeout` s; `differential` when no
    torque command came for `timeout` s while /clock advanced."""

    timeout: float
    started: float
    last_clock_value: int | None = None
    clock_advanced_at: float | None = None
    clock_first_at: float | None = None
    torque_at: float | None = None

    def on_clock(self, now: float, clock_ns: int) -> None:
        if self.last_clock_value is None or clock_ns != self.last_clock_value:
            self.clock_advanced_at = now
            if self.clock_first_at is None:
                self.clock_first_at = now
        self.last_clock_value = clock_ns

    def on_torque(self, now: float) -> None:
        self.torque_at = now

    def sim(self, now: float) -> tuple[int, str]:
        if self.clock_advanced_at is None:
            if now - self.started > self.timeout:
                return ERROR, f"no /clock for {now - self.started:.1f} s"
            return STALE, "waiting for /clock"
        age = now - self.clock_advanced_at
        if age > self.timeout:
            return ERROR, f"/clock has not advanced for {age:.1f} s"
        return OK, "sim time advancing"

    def differential(self, now: float) -> tuple[int, str]:
        clock_running = self.clock_advanced_at is not None and now - self.clock_advanced_at <= self.timeout
        if not clock_running:
            return STALE, "sim time not advancing: nothing to judge"
        since = self.torque_at if self.torque_at is not None else self.clock_first_at
        assert since is not None
        age = now - since
        if self.torque_at is None and age <= self.timeout:
            return STALE, "waiting for /mpc3/track_torque_command"
        if age > self.timeout:
            return ERROR, f"no /mpc3/track_torque_command for {age:.1f} s while sim time advances"
        return OK, "torque commands arriving"


def track_level(state: int | None, slip: float, contact_lost: bool, stalled: bool) -> tuple[int, str]:
    """Level and message of one track from its ContactState code, slip ratio and the two error conditions."""
    from .metrics import ContactState

    if contact_lost:
        return ERROR, "lost contact with the wall"
    if stalled:
        return ERROR, "robot stalled"
    if state is None:
        return STALE, "no data yet"
    if state == ContactState.SLIP:
        return WARN, f"slipping (slip ratio {slip:+.3f})"
    if state == ContactState.DRAG:
        return WARN, f"dragged (slip ratio {slip:+.3f})"
    if state == ContactState.NO_CONTACT:
        return OK, "out of contact (within debounce)"
    return OK, "rolling"
