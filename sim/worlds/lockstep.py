"""The whole system in one process under a simulated clock: SITL vehicle + target + daemon logic.

No sockets and no sleeps: the daemon's :class:`~rmpf_link.guidance.engine.DaemonEngine` talks to
the :class:`~sim.vehicle.Vehicle` through an in-memory MAVLink 2 loopback (messages are packed
and parsed for real, signing included), and receives the target simulator's payloads at their
channel delivery times through the receiving half of a target link
(:class:`~rmpf_link.links.base.Receiver`), handing each datum to
:meth:`~rmpf_link.guidance.engine.DaemonEngine.on_target_datum` as the daemon loop does. The
payloads are wire samples (HMAC-tagged with ``target_key``), or, when ``target_link.uri`` is a
``mavlink+udp://`` URI, MAVLink 2 frames of ``target_sim.mavlink_message`` (FOLLOW_TARGET or
GLOBAL_POSITION_INT, signed with ``target_key`` and checked by the link, as ``rmpf-sim target``
sends them). Faults are switches on the world: ``target_link_up``,
``autopilot_link_up``, ``deliver_to_daemon`` (a filter on the autopilot's messages: telemetry
gaps, heartbeat loss), ``target_clock_skew_s`` (the target's UNIX clock minus the daemon's);
a pilot is :meth:`World.pilot_set_mode` / :meth:`World.pilot_arm`; a third party on either
MAVLink port is :meth:`World.inject_to_vehicle` / :meth:`World.inject_to_daemon`, on the target
link :meth:`World.inject_to_target_link`. With
``signing_key`` both MAVLink ends sign (MAVLink 2) and the vehicle requires signatures;
``wiretap`` (a list) records every raw frame on the link, as an eavesdropper would.

``codec=False`` hands the message objects across instead of packing and parsing them (each
stamped with its sender's system and component ids, as the parser would): the same daemon
logic and vehicle, without the ~10 us of pymavlink per message, for long experiments. Signing,
the wiretap and third-party injection need the bytes, so they need ``codec=True``.

With an ``imc+udp://`` ``autopilot_link.uri`` the vehicle is the SITL's DUNE LAUV
(``vehicle_sim.dialect: dune``) and the engine a :class:`~rmpf_link.guidance.dune_engine.DuneEngine`;
IMC is always packed and parsed (:class:`~sim.worlds.imc_wire.ImcWire`, with DUNE's node rules), and
:meth:`World.operator_imc` is a Neptus-like console (a plan start, an Abort). The MAVLink-only
faults (signing, wiretap, injection, ``deliver_to_daemon``, the ground-station commands) do not apply.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.codec.target_uri import parse_target_uri
from rmpf_link.config import Config
from rmpf_link.daemon.clock import SimClock
from rmpf_link.guidance.engine_base import EngineBase, TickOutput
from rmpf_link.guidance.factory import make_engine
from rmpf_link.links.base import Receiver
from rmpf_link.links.mavlink_transport import LoopbackEnd
from rmpf_link.model import laws
from rmpf_link.model.geometry import rot2
from sim.autopilot.dune import DuneAutopilot
from sim.worlds.imc_wire import DAEMON_SERVICES, ImcWire
from sim.target import TargetSimulator, encoder_from_config
from sim.vehicle import Vehicle

GCS_SYSTEM = 255


@dataclass
class WorldLog:
    """What a lockstep run keeps (opt-in: ``record=True``)."""

    ticks: list[dict[str, Any]] = field(default_factory=list)
    events: list[tuple[float, str]] = field(default_factory=list)
    truth: list[tuple[float, tuple[float, float, float], float]] = field(default_factory=list)
    target_truth: list[tuple[float, tuple[float, float, float], float]] = field(default_factory=list)
    statustexts: list[tuple[float, str]] = field(default_factory=list)  # received by the daemon
    sent_statustexts: list[tuple[float, int, str]] = field(default_factory=list)  # sent by it: (t, severity, text)


class World:
    """Vehicle, target and daemon engine stepped together at the vehicle's integration rate."""

    def __init__(
        self,
        cfg: Config,
        auto_engage: bool = True,
        target_key: bytes | None = None,
        record: bool = False,
        engine_factory: Callable[[Config], EngineBase] | None = None,
        signing_key: bytes | None = None,
        codec: bool = True,
    ) -> None:
        if signing_key is not None and not codec:
            raise ValueError("signing needs the MAVLink codec (codec=True)")
        self.cfg = cfg
        self.codec = codec
        self.clock = SimClock()
        self.signing_key = signing_key
        self.vehicle = Vehicle(cfg.vehicle_sim, t0_s=0.0, signing_required=True if signing_key is not None else None)
        target_uri = parse_target_uri(cfg.target_link.uri)
        mavlink_target = target_uri.is_mavlink
        if target_uri.is_nmea:  # a vessel: AIS or NMEA GPS sentences
            from sim.ais_publisher import marine_encoder, marine_sim_config

            sim_cfg = marine_sim_config(cfg.target_sim)
            self.target = TargetSimulator(sim_cfg, marine_encoder(sim_cfg, target_uri.mmsi))
        else:
            self.target = TargetSimulator(cfg.target_sim, encoder_from_config(cfg.target_sim, mavlink_target, target_key))
        self.target_link = Receiver(
            "loopback", mavlink=mavlink_target, key=target_key if mavlink_target else None, wall_clock=self.clock.wall,
            nmea=target_uri.is_nmea,
        )
        self.imc: ImcWire | None = None
        if cfg.autopilot_link.protocol == "imc":
            self.imc = ImcWire(self.vehicle, cfg.autopilot_link.imc.system_id, self.clock.wall)
            self.vehicle.autopilot.unix_offset_s = self.clock.wall_offset_s
        services = DAEMON_SERVICES if self.imc is not None else ""
        self.engine = (
            engine_factory(cfg) if engine_factory
            else make_engine(cfg, hmac_key=target_key, auto_engage=auto_engage, imc_services=services)
        )  # fmt: skip
        ids = (cfg.autopilot_link.source_system, cfg.autopilot_link.source_component)
        to_vehicle: deque[bytes] = deque()
        to_daemon: deque[bytes] = deque()
        self._wire = {"to_vehicle": to_vehicle, "to_daemon": to_daemon}
        self.companion = LoopbackEnd(to_daemon, to_vehicle, *ids)
        self.autopilot_end = LoopbackEnd(to_vehicle, to_daemon, cfg.vehicle_sim.system_id, cfg.vehicle_sim.component_id)
        self._chunks: dict[int, list[str]] = {}  # STATUSTEXT id -> chunks so far (MAVLink 2 long texts)
        if signing_key is not None:
            self.companion.setup_signing(signing_key, self.clock.wall())
            self.autopilot_end.setup_signing(signing_key, self.clock.wall())
        self.period_s = 1.0 / cfg.daemon.rate_hz
        self.dt_s = 1.0 / cfg.vehicle_sim.integration_hz
        self._k = 0  # the world's own step count (a test may swap in a rebooted vehicle)
        self._next_tick_s = 0.0
        self.target_link_up = True
        self.autopilot_link_up = True
        self.deliver_to_daemon: Callable[[mav.MAVLink_message], bool] | None = None
        self.target_clock_skew_s = 0.0
        self.wiretap: list[tuple[str, bytes]] | None = None
        self.record = record
        self.log = WorldLog()
        self.last_output: TickOutput | None = None
        self.setpoints_received = 0
        self.received_by_vehicle: Counter[str] = Counter()  # message types the vehicle got from the daemon

    @property
    def t_s(self) -> float:
        return self.clock.now_s

    def _to_daemon(self, msgs: list[Any]) -> None:
        if not self.autopilot_link_up:
            return
        if self.imc is not None:
            self._daemon_gets(self.imc.to_daemon(msgs, self.clock.now_s))
            return
        keep = self.deliver_to_daemon
        kept = [m for m in msgs if keep is None or keep(m)]
        if self.codec:
            self._send(self.autopilot_end, kept, "to_daemon")
            self._daemon_receives()
        elif kept:
            self._daemon_gets(_stamped(kept, self.autopilot_end))

    def _daemon_receives(self) -> None:
        self._daemon_gets([msg for msg, _raw in self.companion.recv()])

    def _daemon_gets(self, msgs: list[Any]) -> None:
        now = self.clock.now_s
        for msg in msgs:
            self.engine.on_autopilot(msg, now)
            if self.record and self.imc is None and msg.get_type() == "STATUSTEXT":
                self.log.statustexts.append((now, _text(msg.text)))

    def _to_vehicle(self, msgs: list[Any]) -> None:
        if not self.autopilot_link_up:
            return
        if self.imc is not None:
            self.imc.from_daemon(msgs)
            self.received_by_vehicle.update(m.NAME for m in msgs)
            self.setpoints_received += sum(m.NAME == "DesiredSpeed" for m in msgs)
            self._to_daemon(self.imc.vehicle_receives(self.clock.now_s))
            return
        if self.codec:
            self._send(self.companion, msgs, "to_vehicle")
            self._vehicle_receives()
        else:
            self._vehicle_gets(_stamped(msgs, self.companion))

    def _vehicle_receives(self) -> None:
        self._vehicle_gets([msg for msg, _raw in self.autopilot_end.recv()])

    def _vehicle_gets(self, msgs: list[mav.MAVLink_message]) -> None:
        replies: list[mav.MAVLink_message] = []
        now = self.clock.now_s
        for msg in msgs:
            kind = msg.get_type()
            self.received_by_vehicle[kind] += 1
            if kind == "SET_POSITION_TARGET_LOCAL_NED":
                self.setpoints_received += 1
            elif kind == "STATUSTEXT" and self.record:
                self._log_statustext(now, msg)
            replies.extend(self.vehicle.handle(msg, now))
        self._to_daemon(replies)

    def _send(self, end: LoopbackEnd, msgs: list[mav.MAVLink_message], direction: str) -> None:
        for m in msgs:
            raw = end.send(m)
            if self.wiretap is not None:
                self.wiretap.append((direction, raw))

    def _log_statustext(self, now: float, msg: mav.MAVLink_message) -> None:
        """Reassemble MAVLink 2 chunked STATUSTEXT (same non-zero ``id``; a chunk < 50 bytes ends it)."""
        raw = msg.text if isinstance(msg.text, bytes) else str(msg.text).encode()
        chunk, last = _text(raw), b"\0" in raw or len(raw) < 50
        if msg.id == 0:
            self.log.sent_statustexts.append((now, msg.severity, chunk))
            return
        parts = self._chunks.setdefault(msg.id, [])
        parts.append(chunk)
        if last:
            self.log.sent_statustexts.append((now, msg.severity, "".join(self._chunks.pop(msg.id))))

    def inject_to_vehicle(self, raw: bytes) -> None:
        """Bytes from a third party (an attacker, a replay) arrive at the vehicle's MAVLink port now."""
        self._need_codec("injection")
        self._wire["to_vehicle"].append(bytes(raw))
        self._vehicle_receives()

    def inject_to_daemon(self, raw: bytes) -> None:
        """Bytes from a third party arrive at the daemon's MAVLink port now."""
        self._need_codec("injection")
        self._wire["to_daemon"].append(bytes(raw))
        self._daemon_receives()

    def inject_to_target_link(self, payload: bytes) -> None:
        """A payload from a third party (a spoofer, a replay) arrives at the daemon's target link now."""
        self._target_arrives(bytes(payload))

    def _target_arrives(self, payload: bytes) -> None:
        """Hand each datum of ``payload`` to the engine now; unlike a real link's, an exception ends the run."""
        now = self.clock.now_s
        for datum in self.target_link.datums(payload, now, "target"):
            self.engine.on_target_datum(datum, now, self.clock.wall_offset_s)
            self.target_link.counters.delivered += 1

    def _need_codec(self, what: str) -> None:
        if not self.codec:
            raise ValueError(f"{what} needs the MAVLink codec (World(codec=True))")

    def _pilot(self, command: int, *params: float) -> None:
        """A ground station (sysid 255, holding the signing key if there is one) sends a command."""
        p = list(params) + [0.0] * (7 - len(params))
        msg = mav.MAVLink_command_long_message(self.cfg.vehicle_sim.system_id, 1, command, 0, *p)
        msg._header = mav.MAVLink_header(msg.id, srcSystem=GCS_SYSTEM, srcComponent=190)
        msg._signed = self.signing_key is not None
        self._to_daemon(self.vehicle.handle(msg, self.clock.now_s))

    def operator_imc(self, msg: Any) -> None:
        """A Neptus-like console sends the IMC ``msg`` (e.g. PlanControl START, Abort) to the vehicle now."""
        if self.imc is None:
            raise ValueError("operator_imc needs an IMC autopilot link")
        self._to_daemon(self.imc.operator(msg, self.clock.now_s))

    def pilot_set_mode(self, custom_mode: int) -> None:
        """A ground station switches the vehicle's mode (take-over / hand-over)."""
        self._pilot(mav.MAV_CMD_DO_SET_MODE, 1, custom_mode)

    def pilot_arm(self, arm: bool) -> None:
        """A ground station arms or disarms the vehicle."""
        self._pilot(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0)

    def set_gps(self, enabled: bool) -> None:
        """The vehicle's GPS off or on now (as ArduPilot SITL's SIM_GPS1_ENABLE; docs/sitl.md, "GPS loss")."""
        ap = self.vehicle.autopilot
        if isinstance(ap, DuneAutopilot):
            raise ValueError("set_gps needs a MAVLink vehicle (the DUNE LAUV has no GPS switch)")
        ap.set_gps(enabled, self.clock.now_s)

    def step(self) -> None:
        """Advance one integration step; tick the daemon when its deadline is reached."""
        self._k += 1
        t = self._k * self.dt_s
        self._arrive(t, self.vehicle.advance(t))

    def _arrive(self, t: float, from_vehicle: list[mav.MAVLink_message]) -> None:
        """At step time ``t``: the vehicle's messages, the target's deliveries, then the daemon's tick if due."""
        self.clock.now_s = t
        self._to_daemon(from_vehicle)
        records, due = self.target.advance(t, self.clock.wall() + self.target_clock_skew_s)
        if self.record:
            for r in records:
                tr = r.truth
                self.log.target_truth.append((tr.t_s, tr.pos_ned_m, tr.heading_rad))
        if self.target_link_up:
            for d in due:
                self._target_arrives(d.payload)
        if t + 1e-9 >= self._next_tick_s:
            out = self.engine.tick(t, self.clock.wall() - t)
            self.last_output = out
            self._to_vehicle(out.messages)
            self._next_tick_s += self.period_s
            if self.record:
                self.log.ticks.append(out.record)
                self.log.events.extend((t, line) for line in out.log_lines)
                tr = self.vehicle.truth()
                self.log.truth.append((t, tr.pos_ned_m, tr.heading_rad))

    def _leap(self, t_end_s: float) -> None:
        """Advance to the next step at which anything happens: the same run as :meth:`step` repeated.

        Nothing reaches the daemon between the daemon's deadlines, the target's next sample or
        delivery and the vehicle's next message, so the vehicle integrates straight to the first
        of them (stopping early at a step that emits anything) and that step is handled as
        :meth:`step` would.
        """
        dt = self.dt_s
        k_next = min(
            _first_step(t_end_s - 1e-9, dt),  # run_until's own end condition
            _first_step(self._next_tick_s - 1e-9, dt),  # step ticks when t + 1e-9 >= deadline
            _first_step(self.target.next_event_s(), dt),  # the target acts at the first step t >= its time
        )
        k_next = max(k_next, self._k + 1)
        msgs = self.vehicle.advance(k_next * dt, stop_on_output=True)
        self._k = round(self.vehicle.t_s / dt)  # where it stopped (the vehicle may be a rebooted one with t0 > 0)
        self._arrive(self._k * dt, msgs)

    def run_until(self, t_end_s: float, until: Callable[["World"], bool] | None = None) -> bool:
        """Step to ``t_end_s``; with ``until``, stop early when it returns True (and return True).

        Without ``until`` the world leaps from event to event (:meth:`_leap`); with it, it steps
        one integration step at a time so ``until`` sees every step.
        """
        while self.clock.now_s < t_end_s - 1e-9:
            if until is None:
                self._leap(t_end_s)
                continue
            self.step()
            if until(self):
                return True
        return False

    @property
    def state(self) -> str:
        return self.engine.guidance.state.value

    def true_mpf_error_m(self) -> float:
        """||p_bar_v - p_d|| (planar) against the target's *true* pose and the controller's gamma.

        p_bar_v is the point the law controls (:meth:`~rmpf_link.guidance.tick.Guidance.controlled_point`:
        the nose p_v + R_v eps of (6), or the vehicle itself for the fully actuated law).
        """
        tr = self.vehicle.truth()
        tgt = self.target.trajectory.at(self.clock.now_s)
        g = self.engine.guidance
        p_d = laws.desired_point(np.array(tgt.pos_ned_m[:2]), rot2(tgt.heading_rad), g.path.position(g.controller.state.gamma))
        pos = np.array(tr.pos_ned_m[:2])
        point = pos if g.fully_actuated else laws.nose_point(pos, rot2(tr.heading_rad), g.params.epsilon_m[:2])
        return float(np.linalg.norm(point - p_d)) if math.isfinite(p_d[0]) else math.nan


def _stamped(msgs: list[mav.MAVLink_message], sender: LoopbackEnd) -> list[mav.MAVLink_message]:
    """Without the codec: give each message its sender's ids, as parsing its frame would (in its own header)."""
    ids = sender.mav
    system, component = ids.srcSystem, ids.srcComponent
    for m in msgs:
        h = m._header
        h.srcSystem, h.srcComponent = system, component
    return msgs


def _first_step(t_s: float, dt_s: float) -> int:
    """The first step k (time k * dt_s) with k * dt_s >= t_s."""
    if not math.isfinite(t_s):
        return 2**62
    k = math.ceil(t_s / dt_s)
    while k > 0 and (k - 1) * dt_s >= t_s:
        k -= 1
    while k * dt_s < t_s:
        k += 1
    return k


def _text(raw: object) -> str:
    if isinstance(raw, bytes):
        return raw.split(b"\0", 1)[0].decode("utf-8", "replace")
    return str(raw).split("\0", 1)[0]
