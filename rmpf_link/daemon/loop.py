"""The daemon's fixed-rate loop on a monotonic clock (the imperative shell around DaemonEngine).

Deadlines are absolute (``next = start + k * period``), so the rate does not drift; a tick
that is late by more than a period skips the missed deadlines (counted in ``overruns``).

Target samples are fused on arrival, on the thread that received them (Zenoh's callback
thread, the UDP reader): :meth:`GuidanceLoop.on_target_datum` is the target link's sink and
hands the datum to :meth:`~rmpf_link.guidance.engine.DaemonEngine.on_target_datum` at once,
under the loop's lock, which every tick also holds. There is no hand-over queue and no wake-up
of the loop thread between a sample and the estimator.

The autopilot link (MAVLink, or IMC to a DUNE vehicle) is drained, not waited on: the loop sleeps
until the next deadline (at most ``MAX_WAIT_S`` at a time, then drains the link so its socket
buffer never fills at low rates), drains once more and ticks. A 50 Hz telemetry stream therefore costs no wake-ups of its own,
and at 10 Hz or faster the loop wakes once a tick: one drain parses the period's frames back to
back on warm caches (two drains a period cost ~0.4 % of a core more at 10 Hz, the interpreter
running cold after each sleep). The pose and heartbeat ages the tick sees are measured from the
drain that received them (at most ``MAX_WAIT_S`` after the frame arrived, well inside the pose
and heartbeat timeouts).
The lateness of every tick against its deadline is recorded; summary.json reports p50, p99, max.
Before the first tick, everything allocated so far is frozen out of the cyclic garbage collector
(``gc.freeze``): its full collections would otherwise pause the loop ~20 ms.
"""

from __future__ import annotations

import gc
import threading
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, Sequence

from rmpf_link.daemon.clock import Clock
from rmpf_link.guidance.engine_base import EngineBase, TickOutput
from rmpf_link.guidance.intake import TargetDatum

MAX_WAIT_S = 0.1  # the default rate's period (config/default.yaml daemon.rate_hz 10)
DEADLINE_SLACK_S = 1e-6  # a deadline this close counts as reached (no sub-microsecond sleeps)


class LogSink(Protocol):
    def write_tick(self, record: dict[str, Any], now_s: float) -> None: ...

    def write_event(self, text: str, now_s: float) -> None: ...

    def log_packets(self, raws: Sequence[bytes], t_unix_s: float) -> None: ...


class AutopilotTransport(Protocol):
    """The autopilot link's transport (rmpf_link.links.mavlink_transport, rmpf_link.links.imc_transport): never blocks.

    ``recv`` gives ``(message, raw)`` per frame, ``(None, raw)`` for one the engine does not read (logged only).
    """

    rejected: int

    def send(self, msg: Any) -> bytes: ...

    def recv(self) -> list[tuple[Any | None, bytes]]: ...

    def close(self) -> None: ...


class TeamLink(Protocol):
    """Where this member's team messages go and the neighbours' come from (rmpf_link.links.team); never blocks."""

    def publish(self, payload: bytes) -> None: ...

    def receive(self) -> list[bytes]: ...


class TickViewer(Protocol):
    """Sees every tick after it was sent and logged (rmpf_link.viewing.sink.TickViewer); must not block."""

    def on_tick(self, out: TickOutput, now_s: float) -> None: ...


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
    """Wires an engine to its autopilot link, a clock and a log; ``run_until(stop)`` is the real-time loop.

    ``wait(seconds)`` sleeps between deadlines (default ``clock.sleep``; the daemon passes
    :meth:`~rmpf_link.daemon.stop_signals.StopSignals.wait`, so a stop signal ends the sleep at once). Open the target link with
    :meth:`on_target_datum` as its sink. ``viewer`` (optional) sees each tick's output after it was
    sent and logged: the Foxglove view and ``flight.mcap`` (:mod:`rmpf_link.viewing.sink`).
    """

    def __init__(
        self,
        engine: EngineBase,
        autopilot: AutopilotTransport,
        clock: Clock,
        log: LogSink | None = None,
        on_event: Callable[[str], None] | None = None,
        wait: Callable[[float], object] | None = None,
        viewer: TickViewer | None = None,
    ) -> None:
        self.engine = engine
        self.viewer = viewer
        self.autopilot = autopilot
        self.clock = clock
        self.log = log
        self.on_event = on_event
        self._wait = wait if wait is not None else clock.sleep
        self.period_s = 1.0 / engine.cfg.daemon.rate_hz
        self.stats = LoopStats()
        self.last_output: TickOutput | None = None
        self._lock = threading.Lock()  # the engine is shared by the loop thread and the target link's thread
        self.team_link: TeamLink | None = None  # set when a team is configured (docs/team.md)

    # ------------------------------------------------------------------ inputs
    def on_target_datum(self, d: TargetDatum) -> None:
        """The target link's sink (any thread): validate and fuse the datum now, at its arrival time."""
        offset = self.clock.wall() - self.clock.monotonic()
        with self._lock:
            self.engine.on_target_datum(d, d.arrival_s, offset)

    def pump(self) -> None:
        """Absorb every team message and autopilot message that has arrived, without blocking.

        Team messages are taken here, on the loop's thread, stamped with the time they are taken
        (at most a tick after they came; the coordination uses them at the tick).
        """
        if self.team_link is not None:
            payloads = self.team_link.receive()
            if payloads:
                now = self.clock.monotonic()
                offset = self.clock.wall() - now
                with self._lock:
                    for payload in payloads:
                        self.engine.on_team_bytes(payload, now, offset)
        received = self.autopilot.recv()
        if not received:
            return
        now = self.clock.monotonic()
        with self._lock:
            for msg, _raw in received:
                if msg is not None:
                    self.engine.on_autopilot(msg, now)
        if self.log is not None:
            self.log.log_packets([raw for _msg, raw in received], self.clock.wall())

    def tick(self) -> TickOutput:
        """One control tick at the current time: compute, send, log."""
        now = self.clock.monotonic()
        wall = self.clock.wall()
        with self._lock:
            out = self.engine.tick(now, wall - now)
        if out.team_payload is not None and self.team_link is not None:
            self.team_link.publish(out.team_payload)
        for msg in out.messages:
            self._send(msg, wall)
        if self.log is not None:
            self.log.write_tick(out.record, now)
            for line in out.log_lines:
                self.log.write_event(line, now)
        if self.on_event is not None:
            for line in out.log_lines:
                self.on_event(line)
        if self.viewer is not None:
            self.viewer.on_tick(out, now)
        self.stats.ticks += 1
        self.last_output = out
        return out

    def _send(self, msg: Any, wall: float) -> None:
        raw = self.autopilot.send(msg)
        if self.log is not None:
            self.log.log_packets((raw,), wall)

    def stop(self) -> None:
        """Send what the engine sends when the daemon stops (a DUNE vehicle's loops released)."""
        wall = self.clock.wall()
        with self._lock:
            messages = self.engine.stop(self.clock.monotonic())
        for msg in messages:
            self._send(msg, wall)

    # ------------------------------------------------------------------ real time
    def run_until(self, should_stop: Callable[[], bool]) -> None:
        # What start-up allocated (modules, config, links: ~90k objects) goes to the permanent
        # generation, so a full collection during the loop scans only what the loop made since:
        # a pause of ~0 ms instead of ~20 ms, which at 50 Hz is a missed deadline.
        gc.freeze()
        start = self.clock.monotonic()
        k = 0
        while not should_stop():
            deadline = start + k * self.period_s
            while True:
                remaining = deadline - self.clock.monotonic()
                if remaining <= DEADLINE_SLACK_S:
                    break
                self._wait(min(remaining, MAX_WAIT_S))
                if should_stop():
                    return
                if deadline - self.clock.monotonic() > DEADLINE_SLACK_S:
                    self.pump()  # a drain between deadlines (low rates); the tick's own drain follows
            now = self.clock.monotonic()
            if len(self.stats.lateness_s) < self.stats.max_kept:
                self.stats.lateness_s.append(now - deadline)
            self.pump()
            self.tick()
            k += 1
            behind = int((self.clock.monotonic() - start) / self.period_s) - k
            if behind > 0:
                self.stats.overruns += behind
                k += behind
