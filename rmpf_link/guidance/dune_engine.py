"""The daemon's logic for a DUNE vehicle over IMC, without I/O (docs/imc.md).

:class:`DuneEngine` owns :class:`~rmpf_link.guidance.tick.Guidance` (through
:class:`~rmpf_link.guidance.engine_base.EngineBase`, with the target side) and
:class:`~rmpf_link.imc.dune_client.DuneClient`; the daemon loop drives it exactly as the MAVLink
engine. What differs from MAVLink:

- There is no arming and no mode to select: the vehicle is "armed" while its Heartbeat is fresh,
  and "guided" while it reports EXTERNAL after this daemon enabled its loops. Between enabling
  and EXTERNAL (~2 s on DUNE) the guidance is ENGAGING and streams the law's references already,
  since DUNE switches only after loops and references have flowed.
- Engaging: with ``--auto-engage``, once, at start-up, when the vehicle is in SERVICE, its pose
  is fresh and the target is tracked; without it, when an operator asks (a PlanControl START
  addressed to the daemon, e.g. from Neptus). A take-over (MANEUVER, ERROR, an operator's plan,
  an Abort), a refusal or a timeout ends it for good: only an operator's request engages again.
- The setpoint is DesiredSpeed (the law's forward speed), DesiredHeadingRate (the yaw-rate
  setpoint, scheduled for a fin-steered vehicle as for a rudder boat) and DesiredZ (the configured
  depth), with a PathControlState (controlled point -> p_d) for Neptus.
- Operator messages are LogBookEntry (Neptus shows them); on stop the loops are released (0x588).
- The vehicle's steering class comes from its Announce (an LAUV is fin-steered: ``rudder``;
  :func:`~rmpf_link.control.steering.identify_imc`); a non-vehicle is refused (exit 3).
"""

from __future__ import annotations

from typing import Any

from rmpf_link.config import Config
from rmpf_link.control import steering as steering_id
from rmpf_link.guidance.engine_base import EngineBase, Severity, TickOutput
from rmpf_link.guidance.tick_io import TickResult, VehicleStatus
from rmpf_link.imc.dune_client import DuneClient
from rmpf_link.imc.messages import ImcMessage
from rmpf_link.imc.spec import LBET_CRITICAL, LBET_ERROR, LBET_INFO, LBET_WARNING, VS_SERVICE
from rmpf_link.safety.states import State

LOGBOOK_TYPES = {"info": LBET_INFO, "warning": LBET_WARNING, "critical": LBET_CRITICAL}
NOTE_SEVERITIES: dict[int, Severity] = {LBET_INFO: "info", LBET_WARNING: "warning", LBET_ERROR: "critical"}


class DuneEngine(EngineBase):
    """The daemon's logic between its links for a DUNE vehicle: no socket, no thread, no clock (see the module doc).

    ``services``: this daemon's IMC service URL (``imc+udp://IP:PORT/``), which its Announce carries.
    """

    def __init__(self, cfg: Config, hmac_key: bytes | None = None, auto_engage: bool | None = None,
                 team_key: bytes | None = None, services: str = "") -> None:  # fmt: skip
        super().__init__(cfg, hmac_key, auto_engage, team_key)
        al = cfg.autopilot_link
        self.client = DuneClient(al.imc, services, al.heartbeat_timeout_s)
        self._auto_pending = self.auto_engage  # --auto-engage acts once, at start-up
        self._operator_pending = False
        self._replies: list[ImcMessage] = []  # answers to what arrived, sent with the next tick
        self.steering_decision = steering_id.identify_imc(None, None, cfg.vehicle.steering)
        self.guidance.set_steering(self.steering_decision.steering)

    # ------------------------------------------------------------------ inputs
    def on_autopilot(self, msg: ImcMessage, now_s: float) -> None:
        """One IMC message from the link, received at ``now_s`` (replies go out with the next tick)."""
        self._replies.extend(self.client.on_message(msg, now_s))
        origin = self.client.view.origin
        if origin is not None and self.guidance.intake.origin is None:
            self.guidance.intake.origin = origin  # geodetic targets are placed in the vehicle's frame

    # ------------------------------------------------------------------ the tick
    def vehicle_status(self, now_s: float) -> VehicleStatus:
        c = self.client
        pose = c.pose(now_s)
        fresh = c.heartbeat_age_s(now_s) <= self.cfg.autopilot_link.heartbeat_timeout_s
        return VehicleStatus(c.heartbeat_age_s(now_s), fresh, c.external, pose, c.pose_age_s(now_s),
                             c.view.heading_rad if pose is not None else None, engaging=c.engaging)  # fmt: skip

    def tick(self, now_s: float, wall_minus_mono_s: float = 0.0) -> TickOutput:
        """One tick at ``now_s``; ``wall_minus_mono_s`` (UNIX minus monotonic time) stamps the team message and the log book."""
        c = self.client
        now_unix_s = now_s + wall_minus_mono_s
        lines = self._take_lines()
        self._engagement_rules(now_s, lines)  # an operator's STOP releases now
        messages: list[ImcMessage] = self._replies
        self._replies = []
        self._identify(now_unix_s, messages, lines)
        messages.extend(c.poll(now_s))
        vehicle = self.vehicle_status(now_s)
        result = self.guidance.tick(now_s, vehicle)
        for kind, text in c.notes:
            lines.append(f"imc: {text}")
            messages.append(c.logbook(kind, f"RMPF {text}", now_unix_s))
        c.notes.clear()
        self._report_progress(now_unix_s, vehicle.armed, messages, lines)
        self._report_rejections(now_s, now_unix_s, messages, lines)
        self._report_transition(result, now_unix_s, messages, lines)
        if result.state == State.STANDBY and result.estimate.status != "uninitialised" and self.refusal is None:
            self._maybe_engage(now_s, vehicle, lines)
        if result.setpoint is not None and vehicle.pose is not None and c.streaming:
            messages.extend(c.references(float(result.setpoint[0]), float(result.setpoint[1])))
            messages.extend(self._path_state(now_s, result, vehicle))
        return self._output(now_s, wall_minus_mono_s, vehicle, result, messages, lines)

    def _engagement_rules(self, now_s: float, lines: list[str]) -> None:
        """An operator's PlanControl to the daemon: START asks to engage, STOP releases."""
        c = self.client
        for req in c.operator_requests:
            if req.start:
                self._operator_pending = True
                lines.append(f"imc: operator {req.source:#06x} asks to engage")
            else:
                self._operator_pending = self._auto_pending = False
                self._replies.extend(c.release(now_s, f"operator {req.source:#06x} asked to release"))
        c.operator_requests.clear()
        if c.ended is not None and not c.streaming:
            self._auto_pending = False  # a take-over, refusal or timeout is never undone by auto-engage

    def _maybe_engage(self, now_s: float, vehicle: VehicleStatus, lines: list[str]) -> None:
        c = self.client
        if not (self._auto_pending or self._operator_pending) or c.streaming:
            return
        pose_fresh = vehicle.pose is not None and vehicle.pose_age_s <= self.cfg.daemon.pose_timeout_s
        if not (vehicle.armed and pose_fresh and c.view.op_mode == VS_SERVICE):
            return
        lines.append("auto-engage: enabling the vehicle's loops" if self._auto_pending else "operator hand-over: enabling the vehicle's loops")
        self._auto_pending = self._operator_pending = False
        c.engage(now_s)

    def _path_state(self, now_s: float, result: TickResult, vehicle: VehicleStatus) -> list[ImcMessage]:
        step, pose = result.step, vehicle.pose
        if step is None or pose is None:
            return []
        nose = pose.pos_ned_m + pose.rot @ self.guidance.params.epsilon_m
        return self.client.path_state(now_s, nose, step.p_d_ned_m, step.e_v)

    def _identify(self, now_unix_s: float, messages: list[ImcMessage], lines: list[str]) -> None:
        """The steering class from the vehicle's Announce; a non-vehicle is refused (the daemon exits 3)."""
        v = self.client.view
        if self.steering_decision.final or v.sys_type is None:
            return
        d = steering_id.identify_imc(v.sys_type, v.name, self.cfg.vehicle.steering)
        self.steering_decision = d
        if d.refused is not None:
            self.refusal = self.guidance.unsupported = d.refused
            self._auto_pending = self._operator_pending = False
            lines.append(f"error: vehicle not supported: {d.refused}")
            messages.append(self.client.logbook(LBET_CRITICAL, f"RMPF refused: {d.refused}", now_unix_s))
            return
        self.guidance.set_steering(d.steering)
        lines.append(f"steering {d.steering}: {d.reason}")
        messages.append(self.client.logbook(LBET_INFO, f"RMPF steering {d.steering}: {d.reason}", now_unix_s))

    def operator_texts(self, text: str, severity: Severity, now_unix_s: float) -> list[ImcMessage]:
        """A LogBookEntry."""
        return [self.client.logbook(LOGBOOK_TYPES[severity], text, now_unix_s)]

    def stop(self, now_s: float) -> list[ImcMessage]:
        """Release the vehicle's loops (0x588) if this daemon holds them."""
        return self.client.release(now_s, "the daemon is stopping")

    def summary(self, duration_s: float) -> dict[str, Any]:
        return {
            **super().summary(duration_s),
            "engage_requests_sent": self.client.counters["engagements"],
            "steering": {"class": self.guidance.steering, "reason": self.steering_decision.reason, "refused": self.refusal},
        }

    def autopilot_summary(self) -> dict[str, Any]:
        return self.client.summary()
