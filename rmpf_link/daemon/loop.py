"""The daemon's fixed-rate loop on a monotonic clock (the imperative shell around DaemonEngine).

Deadlines are absolute (``next = start + k * period``), so the rate does not drift; a tick
that is late by more than a period skips the missed deadlines (counted in ``overruns``).
Between deadlines the loop waits in ``select`` on the MAVLink and target file descriptors,
so a target sample reaches the estimator as soon as it arrives, not at the next tick.
The lateness of every tick against its deadline is recorded; summary.json reports p50, p99, max.
"""

from __future__ import annotations

import selectors
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from rmpf_link.daemon.clock import Clock
from rmpf_link.daemon.engine import DaemonEngine, TickOutput
from rmpf_link.links.mavlink_transport import MavlinkTransport
from rmpf_link.links.target_sources import SenderClockAnchor, sample_from_mavlink
from rmpf_link.links.target_sub import TargetDatum


class TargetSource(Protocol):
    def fileno(self) -> int: ...  # readable when data may be waiting; -1 if none

    def drain(self) -> list[TargetDatum]: ...  # never blocks

    def close(self) -> None: ...


class LogSink(Protocol):
    def write_tick(self, record: dict[str, Any], now_s: float) -> None: ...

    def write_event(self, text: str, now_s: float) -> None: ...

    def log_mavlink(self, raw: bytes, t_unix_s: float) -> None: ...


@dataclass
class LoopStats:
    ticks: int = 0
    overruns: int = 0
    lateness_s: list[float] = field(default_factory=list)  # each tick's start minus its deadline
    max_kept: int = 100_000

    def summary(self) -> dict[str, Any]:
        """Tick count, overruns and the lateness of ticks against their deadlines (ms)."""
        out: dict[str, Any] = {"ticks": self.ticks, "overruns": self.overruns}
        if self.lateness_s:
            late = sorted(1e3 * e for e in self.lateness_s)
            out["lateness_ms"] = {
                "p50": round(late[len(late) // 2], 3),
                "p99": round(late[min(len(late) - 1, int(0.99 * len(late)))], 3),
                "max": round(late[-1], 3),
            }
        return out


class GuidanceLoop:
    """Wires an engine to its links, a clock and a log; ``run_until(stop)`` is the real-time loop."""

    def __init__(
        self,
        engine: DaemonEngine,
        mavlink: MavlinkTransport,
        target: TargetSource,
        clock: Clock,
        log: LogSink | None = None,
        on_event: Callable[[str], None] | None = None,
    ) -> None:
        self.engine = engine
        self.mavlink = mavlink
        self.target = target
        self.clock = clock
        self.log = log
        self.on_event = on_event
        self.period_s = 1.0 / engine.cfg.daemon.rate_hz
        self.stats = LoopStats()
        self.last_output: TickOutput | None = None
        self._anchor = SenderClockAnchor()

    # ------------------------------------------------------------------ one step of work
    def pump(self) -> None:
        """Absorb everything that has arrived (MAVLink and target), without blocking."""
        now = self.clock.monotonic()
        for msg, raw in self.mavlink.recv():
            self.engine.on_mavlink(msg, now)
            if self.log is not None:
                self.log.log_mavlink(raw, self.clock.wall())
        data = self.target.drain()
        if data:
            offset = self.clock.wall() - self.clock.monotonic()
            for d in data:
                if d.wire is not None:
                    self.engine.on_target_bytes(d.wire, d.arrival_s, offset)
                elif d.mavlink is not None:
                    t_unix = self._anchor.to_unix(d.mavlink.time_ms, d.arrival_s + offset)
                    sample = sample_from_mavlink(d.mavlink, t_unix, self.engine.guidance.last_target_heading_rad())
                    self.engine.on_target_sample(sample, d.arrival_s, offset, authenticated=d.mavlink.signed)

    def tick(self) -> TickOutput:
        """One control tick at the current time: compute, send, log."""
        now = self.clock.monotonic()
        out = self.engine.tick(now)
        wall = self.clock.wall()
        for msg in out.messages:
            raw = self.mavlink.send(msg)
            if self.log is not None:
                self.log.log_mavlink(raw, wall)
        if self.log is not None:
            self.log.write_tick(out.record, now)
            for line in out.log_lines:
                self.log.write_event(line, now)
        if self.on_event is not None:
            for line in out.log_lines:
                self.on_event(line)
        self.stats.ticks += 1
        self.last_output = out
        return out

    # ------------------------------------------------------------------ real time
    def run_until(self, should_stop: Callable[[], bool]) -> None:
        sel = selectors.DefaultSelector()
        for src in (self.mavlink, self.target):
            fd = src.fileno()
            if fd is not None and fd >= 0:
                sel.register(fd, selectors.EVENT_READ)
        start = self.clock.monotonic()
        k = 0
        try:
            while not should_stop():
                deadline = start + k * self.period_s
                while True:
                    remaining = deadline - self.clock.monotonic()
                    if remaining <= 0.0:
                        break
                    sel.select(min(remaining, 0.05) if sel.get_map() else min(remaining, 0.005))
                    self.pump()
                    if should_stop():
                        return
                now = self.clock.monotonic()
                err = now - deadline
                if len(self.stats.lateness_s) < self.stats.max_kept:
                    self.stats.lateness_s.append(err)
                self.pump()
                self.tick()
                k += 1
                behind = int((self.clock.monotonic() - start) / self.period_s) - k
                if behind > 0:
                    self.stats.overruns += behind
                    k += behind
        finally:
            sel.close()

