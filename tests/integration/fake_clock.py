"""A wall clock for tests, advanced only by its spin: a test using it waits on no real time."""

from __future__ import annotations


class FakeWallClock:
    """Callable like time.monotonic; spin(seconds) advances it instead of waiting."""

    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def spin(self, seconds: float) -> None:
        self.now += seconds
