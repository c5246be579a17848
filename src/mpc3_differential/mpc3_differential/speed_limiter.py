"""Setpoint limiter for a speed command: bounds on |speed| and |acceleration|, kept apart from the servo.

Like ros2_controllers' SpeedLimiter: it shapes the setpoint only; the servo that follows it knows nothing of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class SpeedLimiter:
    max_speed: float          # rad/s, |setpoint| <= max_speed
    max_acceleration: float   # rad/s^2, |d setpoint / dt| <= max_acceleration (inf: no limit)
    value: float = 0.0        # the last limited setpoint

    def limit(self, target: float, dt: float) -> float:
        """The next setpoint toward `target`: clamped to +-max_speed, then rate-limited over dt (s, >= 0)."""
        clamped = min(max(target, -self.max_speed), self.max_speed)
        if math.isinf(self.max_acceleration):
            self.value = clamped
        else:
            step = self.max_acceleration * max(dt, 0.0)
            self.value = min(max(clamped, self.value - step), self.value + step)
        return self.value

    def reset(self, value: float = 0.0) -> None:
        self.value = value
