"""What every autopilot link's engine shares: the target side, the team, the tick's output (no I/O).

An engine is the daemon's logic between its links: :class:`EngineBase` takes the target link's
datums (wire bytes, MAVLink target positions, NMEA sentences, samples decoded by their link) and
the team's messages, and builds the parts of a tick that do not depend on the autopilot's
protocol: the transition and rejection reports, the team message, the flight-log record.
:class:`~rmpf_link.guidance.engine.DaemonEngine` speaks MAVLink to ArduPilot and PX4,
:class:`~rmpf_link.guidance.dune_engine.DuneEngine` IMC to a DUNE vehicle;
:func:`rmpf_link.guidance.factory.make_engine` picks one by ``autopilot_link.uri``. The daemon loop (:mod:`rmpf_link.daemon.loop`) and the
lockstep worlds drive either through the same calls: ``on_autopilot``, ``on_target_datum``,
``on_team_bytes``, ``tick``, ``stop``, ``summary``.

MAVLink targets (FOLLOW_TARGET / GLOBAL_POSITION_INT) carry the sender's boot-time clock, not
UNIX time: :class:`~rmpf_link.mavlink.target_messages.SenderClockAnchor` maps it onto the
daemon's clock at the first message (re-anchoring when the sender's clock jumps back, i.e. it
rebooted), so ordering and duplicate checks still work on the sender's own timestamps. They
carry no sequence number either, so the intake counts no losses for them.

Rejected target samples are reported, not only counted: at the first tick after a rejection,
then at most every ``REJECTION_REPORT_PERIOD_S``, a log line and an operator message (MAVLink
STATUSTEXT, IMC LogBookEntry) give the count by reason since the last report and the last
reason's detail (e.g. a clock skew shows as ``future``, a spoofer without the key as ``bad_tag``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Literal

import numpy as np

from rmpf_link.codec.target_uri import parse_target_uri
from rmpf_link.codec.wire import TargetSample
from rmpf_link.config import Config
from rmpf_link.control.frame3d import HeadingCommand
from rmpf_link.guidance.intake import TargetDatum, Verdict
from rmpf_link.guidance.record import tick_record
from rmpf_link.guidance.tick import Guidance
from rmpf_link.guidance.tick_io import TickResult, VehicleStatus
from rmpf_link.mavlink.target_messages import SenderClockAnchor, sample_from_mavlink
from rmpf_link.safety.states import State

if TYPE_CHECKING:  # loaded only for a marine feed (pyais, pynmeagps)
    from rmpf_link.codec.marine import MarineFeed

REJECTION_REPORT_PERIOD_S = 10.0
Severity = Literal["info", "warning", "critical"]


@dataclass
class TickOutput:
    """What one tick produced; ``record`` (the flight-log line) is built on first access and kept.

    Building the record is a third of a tick's work, and a lockstep run that keeps no log never
    needs it. Everything it is built from is fixed at the tick (counters are copied), so reading
    it later gives the same record. ``messages`` are the autopilot link's (pymavlink or IMC
    message objects).
    """

    messages: list[Any]
    result: TickResult
    log_lines: list[str]  # human-readable events (transitions, engage)
    build_record: Callable[[], dict[str, Any]] = field(repr=False)
    team_payload: bytes | None = None  # this member's team message to publish now (docs/team.md), if one is due

    @functools.cached_property
    def record(self) -> dict[str, Any]:
        return self.build_record()


class EngineBase:
    """The target side, the team and the reports of an engine; subclasses speak to the autopilot.

    Subclasses set ``client`` (with ``heartbeat_age_s(now)`` and ``view.origin``) and implement
    :meth:`on_autopilot`, :meth:`tick`, :meth:`operator_texts` (an operator message in the link's
    own form) and :meth:`autopilot_summary`.
    """

    client: Any

    def __init__(self, cfg: Config, hmac_key: bytes | None = None, auto_engage: bool | None = None,
                 team_key: bytes | None = None) -> None:  # fmt: skip
        self.cfg = cfg
        self.guidance = Guidance(cfg, hmac_key=hmac_key, team_key=team_key)
        self.team = self.guidance.team
        uri = parse_target_uri(cfg.target_link.uri)
        # only our wire format numbers its samples: no losses are counted from other feeds' seq
        self.guidance.intake.sequenced = uri.feed == "rmpf"
        self.marine: MarineFeed | None = None  # AIS / NMEA sentences -> samples
        if uri.is_nmea:  # pyais and pynmeagps load only for a marine feed
            from rmpf_link.codec.marine import MarineFeed

            self.marine = MarineFeed.for_uri(uri)
        self._feed_identity = self.target_feed()
        self._sender_clock = SenderClockAnchor()  # a MAVLink target's boot-time clock onto UNIX time
        self.auto_engage = cfg.daemon.auto_engage if auto_engage is None else auto_engage
        self._pending_lines: list[str] = []
        self._reported_rejections = dict(self.guidance.intake.rejected)
        self._next_rejection_report_s = -math.inf
        self._last_rejection: Verdict | None = None
        self.refusal: str | None = None  # the vehicle is not supported: the daemon stops (exit 3)
        self._progress_logged = self._progress_told = False  # the start-up report (control/progress.py)

    # ------------------------------------------------------------------ the autopilot link
    def on_autopilot(self, msg: Any, now_s: float) -> None:
        raise NotImplementedError

    def tick(self, now_s: float, wall_minus_mono_s: float = 0.0) -> TickOutput:
        raise NotImplementedError

    def operator_texts(self, text: str, severity: Severity, now_unix_s: float) -> list[Any]:
        """``text`` for the operator in the link's own form (STATUSTEXT, LogBookEntry)."""
        raise NotImplementedError

    def autopilot_summary(self) -> dict[str, Any]:
        raise NotImplementedError

    def stop(self, now_s: float) -> list[Any]:
        """What to send when the daemon stops (nothing by default: the autopilot's own timeout holds the vehicle)."""
        return []

    # ------------------------------------------------------------------ target input
    def on_target_datum(self, datum: TargetDatum, now_s: float, wall_minus_mono_s: float) -> Verdict:
        """A datum from the target link, arrived at ``now_s``: validate it and fuse it now.

        ``now_s`` is the arrival time on the daemon's monotonic clock (the loop passes
        ``datum.arrival_s``, which the link read from that clock). Wire bytes go to
        :meth:`on_target_bytes`, a sample its link decoded (IMC) to :meth:`on_target_sample`. A
        MAVLink target position is stamped on the daemon's UNIX clock by the sender-clock anchor
        (at its first message, or when the sender rebooted), takes the estimated heading when it
        reports none, and counts as authenticated when its signature was checked.
        """
        if datum.nmea is not None:
            return self.on_target_sentences(datum.nmea, now_s, wall_minus_mono_s)
        if datum.sample is not None:
            return self.on_target_sample(datum.sample, now_s, wall_minus_mono_s)
        pos = datum.mavlink
        if pos is None:
            if datum.wire is None:
                raise ValueError("a target datum carries wire bytes, a sample or a MAVLink target position")
            return self.on_target_bytes(datum.wire, now_s, wall_minus_mono_s)
        t_unix_s = self._sender_clock.to_unix(pos.time_ms, now_s + wall_minus_mono_s)
        sample = sample_from_mavlink(pos, t_unix_s, self.guidance.last_target_heading_rad())
        return self.on_target_sample(sample, now_s, wall_minus_mono_s, authenticated=pos.signed)

    def on_target_sentences(self, lines: bytes, now_s: float, wall_minus_mono_s: float) -> Verdict:
        """NMEA 0183 lines (AIS or GPS) arrived at ``now_s``: decode them, then validate and fuse each sample.

        Returns the last sample's verdict (``reason`` ``"no_sample"`` when the lines gave none;
        the lines' own rejections are counted by the marine feed). The vessel's identity
        (MMSI, name) goes to the flight log when it changes.
        """
        if self.marine is None:
            raise ValueError(f"NMEA sentences on a {self.cfg.target_link.uri!r} target link")
        from rmpf_link.codec.marine import OriginShift

        heading = self.guidance.last_target_heading_rad() if self.guidance.intake.accepted else None
        verdict = Verdict(None, "no_sample")
        for item in self.marine.payload(lines, now_s + wall_minus_mono_s, heading):
            if isinstance(item, OriginShift):  # the hull centre, from the antenna: move what holds the old point
                psi = self.guidance.last_target_heading_rad()
                d = np.array([item.forward_m * math.cos(psi) - item.starboard_m * math.sin(psi),
                              item.forward_m * math.sin(psi) + item.starboard_m * math.cos(psi)])  # fmt: skip
                self.guidance.estimator.translate(d)
                self.guidance.intake.shift_reference(d)
                self._pending_lines.append(f"target feed: reference moved to the hull centre ({item.forward_m:+.1f} m forward, "
                                           f"{item.starboard_m:+.1f} m starboard of the antenna)")  # fmt: skip
                continue
            verdict = self.on_target_sample(item, now_s, wall_minus_mono_s)
        identity = self.target_feed()
        if identity != self._feed_identity:
            self._feed_identity = identity
            self._pending_lines.append(f"target feed: {identity['kind']}, MMSI {identity['mmsi']}, name {identity['name']!r}")
        return verdict

    def target_feed(self) -> dict[str, Any]:
        """Which feed and which vessel the target is: ``{"kind", "mmsi", "name"}`` (docs/marine.md)."""
        if self.marine is not None:
            return self.marine.identity()
        return {"kind": parse_target_uri(self.cfg.target_link.uri).feed, "mmsi": None, "name": None}

    def on_target_bytes(self, payload: bytes, now_s: float, wall_minus_mono_s: float) -> Verdict:
        return self._noted(self.guidance.on_target_bytes(payload, now_s, wall_minus_mono_s))

    def on_target_sample(
        self, sample: TargetSample, now_s: float, wall_minus_mono_s: float, authenticated: bool = False
    ) -> Verdict:
        return self._noted(self.guidance.on_target_sample(sample, now_s, wall_minus_mono_s, authenticated))

    def _noted(self, verdict: Verdict) -> Verdict:
        if verdict.measurement is None:
            self._last_rejection = verdict
        return verdict

    def on_team_bytes(self, payload: bytes, now_s: float, wall_minus_mono_s: float) -> str | None:
        """A team message arrived at ``now_s``: held for the coordination (None) or rejected (the reason)."""
        if self.team is None:
            return "no_team"
        return self.team.on_bytes(payload, now_s, wall_minus_mono_s)

    # ------------------------------------------------------------------ pieces of a tick
    def _take_lines(self) -> list[str]:
        lines, self._pending_lines = self._pending_lines, []
        return lines

    def _report_transition(self, result: TickResult, now_unix_s: float, messages: list[Any], lines: list[str]) -> None:
        if result.transition is None:
            return
        t = result.transition
        lines.append(f"{t.old.value} -> {t.new.value}: {t.reason}")
        severity: Severity = "warning" if t.new in (State.COASTING, State.TARGET_LOST, State.HOLDING, State.DISCONNECTED) else "info"
        messages.extend(self.operator_texts(f"RMPF {t.new.value}: {t.reason}", severity, now_unix_s))

    def _report_progress(self, now_unix_s: float, heard: bool, messages: list[Any], lines: list[str]) -> None:
        """The start-up report of (5)'s rates (feasibility, lowering, k_eta): logged at the first tick, told
        to the operator (warnings only) when the vehicle is first heard, so the message reaches it."""
        notes = self.guidance.progress.notes
        if not self._progress_logged:
            self._progress_logged = True
            lines.extend(f"{'warning: ' if kind == 'warning' else ''}{text}" for kind, text in notes)
        if heard and not self._progress_told:
            self._progress_told = True
            for kind, text in notes:
                if kind == "warning":
                    messages.extend(self.operator_texts(f"RMPF {text}", "warning", now_unix_s))

    def _report_rejections(self, now_s: float, now_unix_s: float, messages: list[Any], lines: list[str]) -> None:
        rejected = self.guidance.intake.rejected
        if now_s < self._next_rejection_report_s or rejected == self._reported_rejections:
            return
        new = {r: n - self._reported_rejections[r] for r, n in rejected.items() if n > self._reported_rejections[r]}
        self._reported_rejections = dict(rejected)
        self._next_rejection_report_s = now_s + REJECTION_REPORT_PERIOD_S
        counts = ", ".join(f"{r} {n}" for r, n in new.items())
        last = self._last_rejection
        detail = f" (last: {last.reason}: {last.detail})" if last is not None and last.detail else ""
        lines.append(f"target samples rejected: {counts}{detail}")
        messages.extend(self.operator_texts(f"RMPF target rejected: {counts}", "warning", now_unix_s))

    def _output(self, now_s: float, wall_minus_mono_s: float, vehicle: VehicleStatus, result: TickResult,
                messages: list[Any], lines: list[str], heading_cmd: HeadingCommand | None = None) -> TickOutput:  # fmt: skip
        """The tick's output: the team message if one is due, and the record built on demand."""
        g = self.guidance
        link = {"accepted": g.intake.accepted, "rejected": g.intake.rejected_total, "lost_seq": g.intake.lost_seq}
        team_payload = team_part = None
        if self.team is not None and result.step is not None and result.team_pos_m is not None:
            s = result.step
            team_payload = self.team.outgoing(now_s, wall_minus_mono_s, s.gamma, s.gamma_dot, result.team_pos_m, s.e_norm_m, True)
            team_part = (self.team.last,)
        record = functools.partial(tick_record, now_s, vehicle, result, link, heading_cmd, team_part)
        return TickOutput(messages, result, lines, record, team_payload)

    def _sentence_counts(self) -> dict[str, Any]:
        """Lines of a marine feed: how many, how many gave samples, the rejected ones by reason (non-zero)."""
        m = self.marine
        if m is None:
            return {"lines": 0, "samples": 0, "rejected": {}}
        return {"lines": m.lines, "samples": m.samples, "rejected": {r: n for r, n in m.rejected.items() if n}}

    def summary(self, duration_s: float) -> dict[str, Any]:
        """The ``summary.json`` of a run."""
        g = self.guidance
        return {
            "duration_s": duration_s,
            "setpoints_sent": g.setpoints,
            "target_samples_accepted": g.intake.accepted,
            "target_samples_rejected": g.intake.rejected_total,
            "target_rejections": dict(g.intake.rejected),
            "target_feed": self.target_feed(),
            "target_sentences": self._sentence_counts(),
            "estimator_counters": dict(g.estimator.counters),
            "coasting": g.coasting.summary(),
            "time_in_state_s": {k: round(v, 3) for k, v in g.time_in_state_s.items()},
            "final_state": g.state.value,
            "mpf_error_m": g.mpf_error_summary(),
            "transitions": [{"from": t.old.value, "to": t.new.value, "reason": t.reason} for t in g.transitions],
            "standoff_overrides": g.standoff_overrides,
            "actuation_ticks": dict(g.actuation_ticks),
            "law": g.law_summary(),
            "progress": g.progress.summary(),
            "smoothness": g.smoothness.figures(),
            "team": self.team.summary() if self.team is not None else None,
            "autopilot": self.autopilot_summary(),
        }

