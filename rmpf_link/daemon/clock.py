"""Clocks: the daemon's loop takes one (time is an argument everywhere else)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol


class Clock(Protocol):
    def monotonic(self) -> float: ...

    def wall(self) -> float: ...

    def sleep(self, dt_s: float) -> None: ...


class SystemClock:
    """The real clocks: ``time.monotonic`` for the loop, ``time.time`` for UNIX timestamps."""

    def monotonic(self) -> float:
        return time.monotonic()

    def wall(self) -> float:
        return time.time()

    def sleep(self, dt_s: float) -> None:
        time.sleep(max(0.0, dt_s))


@dataclass
class SimClock:
    """A simulated clock for tests and lockstep: advanced explicitly, never by itself."""

    now_s: float = 0.0
    wall_offset_s: float = 1.8e9  # a plausible UNIX time at monotonic 0

    def monotonic(self) -> float:
        return self.now_s

    def wall(self) -> float:
        return self.now_s + self.wall_offset_s

    def advance(self, dt_s: float) -> None:
        self.now_s += dt_s

    def sleep(self, dt_s: float) -> None:
        """Waiting on a simulated clock is advancing it."""
        self.advance(max(0.0, dt_s))
