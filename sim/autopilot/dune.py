"""DUNE on an LSTS Light AUV, sans-IO: IMC message objects in, IMC message objects out (the ``dune`` dialect).

The LSTS toolchain's on-board software as a companion computer meets it on DUNE's LAUV
simulation, and at least as strict (``docs/sitl.md``, "DUNE LAUV"). Time is an argument of
every call; nothing here opens a socket. The shell sends every returned message to every
:meth:`DuneAutopilot.recipients` (DUNE's UDP transport forwards its bus to all active nodes);
``dst`` names the node a message answers, broadcast otherwise.

- **Nodes** (:mod:`sim.imc_nodes`, the rules the target's IMC vessel keeps too). A node becomes
  known only from an Announce that reaches the discovery port (``via="discovery"``), and active
  (sent to) once its Heartbeat is heard on the UDP port; it goes inactive after
  ``node_timeout_s`` without one. Anything on the UDP port from a source that has not announced,
  or addressed to another system, is dropped and counted.
- **Modes** (VehicleState.op_mode): BOOT until ``boot_s``, then SERVICE. The supervisor checks
  once a second (:data:`SUPERVISOR_PERIOD_S`): SERVICE -> EXTERNAL once loops are enabled and
  references have flowed for ``external_after_s``; EXTERNAL -> SERVICE when every loop is off.
  With ``allows_external_control`` false it disables every loop at once instead and stays in
  SERVICE. An entity error sends it to ERROR (every loop disabled) for one supervisor period,
  unless CL_NO_OVERRIDE is enabled. A plan start (PlanControl REQUEST START to this system)
  -> MANEUVER: a station keeping of its own takes the loops; PlanControl STOP or an Abort ->
  every loop disabled, SERVICE.
- **Loops and references** (ControlLoops from any announced node, not in BOOT, ERROR or
  MANEUVER; the Desired* references, not in MANEUVER): the rules of DUNE's control tasks,
  :class:`~sim.autopilot.dune_control.ControlTasks`. An attitude task starved of references puts
  its entity in ERROR (an EntityState and a LogBookEntry).

What the vehicle sends, and its entities: :mod:`sim.autopilot.dune_messages`.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from rmpf_link.config.sim import VehicleSimConfig
from rmpf_link.imc import messages as imc
from rmpf_link.imc.messages import ImcMessage
from rmpf_link.imc.presence import ANNOUNCE_PERIOD_S, HEARTBEAT_PERIOD_S
from rmpf_link.imc.spec import (
    BROADCAST_SYSTEM,
    CL_DEPTH,
    CL_NO_OVERRIDE,
    CL_PATH,
    CL_SPEED,
    CL_TORQUE,
    CL_YAW,
    LBET_ERROR,
    LPO_FAILURE,
    LPO_NONE,
    OP_MODE_NAMES,
    PC_FAILURE,
    PC_REQUEST,
    PC_START,
    PC_STOP,
    PC_SUCCESS,
    VS_BOOT,
    VS_ERROR,
    VS_EXTERNAL,
    VS_MANEUVER,
    VS_SERVICE,
)
from rmpf_link.model.geodesy import GeoOrigin
from sim.autopilot.dune_control import ATTITUDE_LOOPS, ControlTasks
from sim.autopilot.dune_messages import ENT_ATTITUDE, ENTITIES, DuneMessageBuilder
from sim.autopilot.guidance import StationKeeper
from sim.autopilot.state import Actuation, NavState
from sim.imc_nodes import Node, NodeTable
from sim.plants import LAUV_YAW_RATE_MAX_RAD_S

TIME_EPS_S = 1e-9  # due within this counts as due (times on a dt grid are inexact)
SUPERVISOR_PERIOD_S = 1.0  # the vehicle supervisor's checks (SERVICE <-> EXTERNAL, leaving ERROR)
VEHICLE_STATE_PERIOD_S = 1.0
PLAN_STATE_PERIOD_S = 1.0
STATION_KEEPING_RADIUS_M = 10.0
MANEUVER_SPEED_M_S = 1.0
MANEUVER_LOOPS = CL_PATH | CL_SPEED | CL_YAW | CL_DEPTH | CL_TORQUE

COUNTER_NAMES = (
    "rx_messages", "rx_bad_data", "rx_discovery_other", "rx_unannounced", "rx_not_for_us", "rx_ignored",
    "announces", "nodes_activated", "nodes_deactivated", "heartbeats", "control_loops", "scope_ignored",
    "loops_ignored", "external_refused", "references_accepted", "references_dropped", "references_refused",
    "references_ignored", "attitude_timeouts", "mode_changes", "plan_starts", "plan_stops", "plan_refused", "aborts",
    "entity_queries",
)  # fmt: skip


class DuneAutopilot(DuneMessageBuilder):
    """DUNE's LAUV behaviour (see the module doc); the API :class:`sim.vehicle.Vehicle` drives.

    Public: :meth:`handle` (one received message -> replies), :meth:`update` (every step: boot,
    timeouts, the supervisor, the plant command in :attr:`actuation`), :meth:`telemetry` (when
    ``t_s >= next_telemetry_s``), :meth:`recipients` (the active nodes), and the state
    ``custom_mode`` (the op_mode), ``mode_name``, ``armed``, ``control_loops``, ``counters``,
    ``last_setpoint`` (the references as read), ``last_result`` (of the last handled message).
    Times in message fields are ``t_s + unix_offset_s`` (the shell sets the offset to its
    UNIX - monotonic difference; 0 in lockstep).
    """

    def __init__(self, cfg: VehicleSimConfig, t0_s: float, signing_required: bool = False) -> None:
        self.cfg = cfg
        self.dune = cfg.dune
        self.imc_id = cfg.dune.system_id
        self.t_boot_s = t0_s
        self.unix_offset_s = 0.0
        self.service_address: tuple[str, int] | None = None  # our UDP transport, for the Announce
        self.origin = GeoOrigin(cfg.home_lat_deg, cfg.home_lon_deg, cfg.home_alt_m)
        self._lat0_rad, self._lon0_rad = math.radians(cfg.home_lat_deg), math.radians(cfg.home_lon_deg)
        self.actuation = Actuation()
        self.keeper = StationKeeper(STATION_KEEPING_RADIUS_M)
        self.counters = dict.fromkeys(COUNTER_NAMES, 0)
        self.last_setpoint: dict[str, Any] | None = None
        self.last_result = ""
        self.node_table = NodeTable(cfg.dune.node_timeout_s)
        self._counted_active: set[int] = set()  # the nodes counted active (activation and deactivation events)
        self.op_mode = VS_BOOT if cfg.dune.boot_s > 0.0 else VS_SERVICE
        self.tasks = ControlTasks(cfg.dune.reference_timeout_s)
        self._attitude_error = ""  # the attitude entity's error text ("": normal)
        self._error_since_s = -math.inf
        self.last_error, self.last_error_time = "", -1.0
        self.plan_id = ""
        self.plan_executing = False
        self.last_outcome = LPO_NONE
        self._maneuver_stime = -1.0
        self._truth = NavState()
        self._next_supervisor_s = t0_s + SUPERVISOR_PERIOD_S
        self._handlers: dict[str, Callable[[ImcMessage, float, NavState], list[ImcMessage]]] = {
            "ControlLoops": self._on_control_loops,
            "DesiredSpeed": self._on_reference,
            "DesiredHeadingRate": self._on_reference,
            "DesiredHeading": self._on_reference,
            "DesiredZ": self._on_reference,
            "PlanControl": self._on_plan_control,
            "Abort": self._on_abort,
            "QueryEntityInfo": self._on_query_entity_info,
            "QueryEntityState": self._on_query_entity_state,
        }
        # streams: [interval_s, next_s, builder]
        self._streams: list[list[Any]] = [
            [HEARTBEAT_PERIOD_S, t0_s, self._heartbeat],
            [VEHICLE_STATE_PERIOD_S, t0_s, self._vehicle_state],
            [1.0 / cfg.dune.estimated_state_rate_hz, t0_s, self._estimated_state],
            [1.0 / cfg.dune.simulated_state_rate_hz, t0_s, self._simulated_state],
            [PLAN_STATE_PERIOD_S, t0_s, self._plan_control_state],
            [ANNOUNCE_PERIOD_S, t0_s, self._announce],
        ]
        self._next_min_s = t0_s

    # ------------------------------------------------------------------ state

    @property
    def custom_mode(self) -> int:
        """The op_mode (VS_SERVICE ... VS_BOOT), as the MAVLink dialects' custom mode."""
        return self.op_mode

    @property
    def mode_name(self) -> str:
        return OP_MODE_NAMES[self.op_mode]

    @property
    def armed(self) -> bool:
        """A DUNE vehicle has no arming: the sea's current acts whatever the mode."""
        return True

    @property
    def control_loops(self) -> int:
        """The enabled loops (VehicleState.control_loops), CL_NO_OVERRIDE included."""
        return self.tasks.loops

    @property
    def next_telemetry_s(self) -> float:
        return self._next_min_s - TIME_EPS_S

    def recipients(self, t_s: float) -> list[tuple[int, tuple[str, int]]]:
        """The active nodes now: (IMC id, (host, port) of their Announce's ``imc+udp://`` service)."""
        return self.node_table.recipients(t_s)

    # ------------------------------------------------------------------ input

    def handle(self, msg: ImcMessage, t_s: float, nav: NavState, via: str = "udp") -> list[ImcMessage]:
        """One received message on the UDP transport (``via="udp"``) or the discovery port; returns the replies."""
        c = self.counters
        c["rx_messages"] += 1
        self.last_result = "dropped"
        if msg.src in (self.imc_id, BROADCAST_SYSTEM):
            c["rx_ignored"] += 1  # our own echo, or no source at all
            return []
        if via == "discovery":
            if msg.NAME != "Announce":
                c["rx_discovery_other"] += 1
                return []
            self._on_announce(msg)
            return []
        node = self.node_table.nodes.get(msg.src)
        if node is None:
            c["rx_unannounced"] += 1
            return []
        if msg.dst not in (self.imc_id, BROADCAST_SYSTEM):
            c["rx_not_for_us"] += 1
            return []
        if msg.NAME == "Heartbeat":
            return self._on_heartbeat(msg.src, node, t_s, nav)
        handler = self._handlers.get(msg.NAME)
        if handler is None:
            c["rx_ignored"] += 1
            self.last_result = "ignored"
            return []
        return handler(msg, t_s, nav)

    def _on_announce(self, msg: ImcMessage) -> None:
        """DUNE's discovery: a new node within range (or one that moved), not yet active."""
        self.counters["announces"] += 1
        self.node_table.announce(msg)
        self.last_result = "accepted"

    def _on_heartbeat(self, src: int, node: Node, t_s: float, nav: NavState) -> list[ImcMessage]:
        self.counters["heartbeats"] += 1
        self.last_result = "accepted"
        if not self.node_table.heartbeat(node, t_s):
            return []
        if src in self._counted_active:  # timed out since the supervisor last looked
            self.counters["nodes_deactivated"] += 1
        self._counted_active.add(src)
        self.counters["nodes_activated"] += 1
        return [self._announce(t_s, nav)]  # "activating transmission": it hears who we are at once

    def _on_control_loops(self, msg: ImcMessage, t_s: float, nav: NavState) -> list[ImcMessage]:
        c = self.counters
        c["control_loops"] += 1
        if self.op_mode in (VS_BOOT, VS_ERROR, VS_MANEUVER):
            c["loops_ignored"] += 1  # not started yet, in error, or a maneuver owns the loops
            self.last_result = "ignored"
            return []
        applied, low_scope = self.tasks.request(int(msg.mask), int(msg.scope_ref))
        if low_scope:
            c["scope_ignored"] += 1
        if not applied:
            self.last_result = "ignored"
            return []
        before = self.control_loops
        self.tasks.set(before | applied if msg.enable else before & ~applied, t_s)
        if msg.enable and not self.dune.allows_external_control and self.control_loops & ~CL_NO_OVERRIDE:
            c["external_refused"] += 1  # "Allows External Control = false": the supervisor cuts every loop
            self.tasks.reset()
            self.last_result = "refused"
            return []
        self.last_result = "accepted"
        if not self.control_loops & ATTITUDE_LOOPS and self._clear_attitude_error():  # deactivated: back to normal
            return [self._entity_state(t_s, ENT_ATTITUDE)]
        return []

    def _on_reference(self, msg: ImcMessage, t_s: float, nav: NavState) -> list[ImcMessage]:
        c = self.counters
        if self.op_mode == VS_MANEUVER:
            c["references_ignored"] += 1  # the maneuver drives the loops
            self.last_result = "ignored"
            return []
        result = self.tasks.reference(msg, t_s)
        if result == "dropped":
            c["references_dropped"] += 1
            return []
        if result == "refused":
            return self._refuse()
        c["references_accepted"] += 1
        self.last_result = "accepted"
        self.last_setpoint = self.tasks.setpoint(t_s)
        if self._attitude_error and not self.tasks.starved(t_s):  # (CL_NO_OVERRIDE) fed again: the entity recovers
            return [self._entity_state(t_s, ENT_ATTITUDE)] if self._clear_attitude_error() else []
        return []

    def _refuse(self) -> list[ImcMessage]:
        self.counters["references_refused"] += 1
        self.last_result = "refused"
        return []

    def _on_plan_control(self, msg: ImcMessage, t_s: float, nav: NavState) -> list[ImcMessage]:
        if msg.type != PC_REQUEST:
            self.counters["rx_ignored"] += 1
            self.last_result = "ignored"
            return []
        if msg.dst != self.imc_id:
            self.counters["rx_not_for_us"] += 1  # a plan is started on one vehicle, never by broadcast
            return []
        out: list[ImcMessage] = []
        if msg.op == PC_START:
            if self.op_mode in (VS_BOOT, VS_ERROR):
                self.counters["plan_refused"] += 1
                self.last_result = "refused"
                return [self._plan_reply(msg, t_s, PC_FAILURE, f"cannot start a plan in {self.mode_name} mode")]
            self.counters["plan_starts"] += 1
            self.tasks.reset()
            self.tasks.loops = MANEUVER_LOOPS
            self.plan_id, self.plan_executing, self._maneuver_stime = msg.plan_id, True, t_s + self.unix_offset_s
            self.keeper.reset(nav.north_m, nav.east_m)
            self._set_mode(VS_MANEUVER, t_s, out)
            info = f"plan {msg.plan_id!r} started"
        elif msg.op == PC_STOP:
            self.counters["plan_stops"] += 1
            if self.plan_executing:
                self._end_plan()
                self._set_mode(VS_SERVICE, t_s, out)
            info = "plan stopped"
        else:
            self.last_result = "refused"
            return [self._plan_reply(msg, t_s, PC_FAILURE, "only START and STOP are supported by this simulation")]
        self.last_result = "accepted"
        return [self._plan_reply(msg, t_s, PC_SUCCESS, info), *out, self._plan_control_state(t_s, nav)]

    def _end_plan(self) -> None:
        """The plan is over without completing (stopped or aborted): loops released, outcome FAILURE."""
        if self.plan_executing:
            self.plan_executing, self.last_outcome = False, LPO_FAILURE
        self.tasks.reset()

    def _on_abort(self, msg: ImcMessage, t_s: float, nav: NavState) -> list[ImcMessage]:
        self.counters["aborts"] += 1
        self.last_result = "accepted"
        out: list[ImcMessage] = []
        self.plan_executing, self.last_outcome = False, LPO_FAILURE
        self.tasks.reset()
        if self.op_mode in (VS_MANEUVER, VS_EXTERNAL):
            self._set_mode(VS_SERVICE, t_s, out)
        return [*out, self._plan_control_state(t_s, nav)]

    def _on_query_entity_info(self, msg: ImcMessage, t_s: float, nav: NavState) -> list[ImcMessage]:
        self.counters["entity_queries"] += 1
        self.last_result = "accepted"
        return self._entity_info(int(msg.id), t_s, msg.src)

    def _on_query_entity_state(self, msg: ImcMessage, t_s: float, nav: NavState) -> list[ImcMessage]:
        self.counters["entity_queries"] += 1
        self.last_result = "accepted"
        return [self._entity_state(t_s, ent, msg.src) for ent in ENTITIES]

    # ------------------------------------------------------------------ time

    def update(self, t_s: float, nav: NavState) -> list[ImcMessage]:
        """One step at ``t_s`` (``nav``: the plant's truth): boot, the attitude timeout, the supervisor, the plant command."""
        out: list[ImcMessage] = []
        self._truth = nav
        mode = self.op_mode
        if mode == VS_BOOT and t_s - self.t_boot_s >= self.dune.boot_s - TIME_EPS_S:
            self._set_mode(VS_SERVICE, t_s, out)
        elif mode != VS_MANEUVER and self.control_loops & ATTITUDE_LOOPS and not self._attitude_error:
            starved = self.tasks.starved(t_s)
            if starved:
                self._entity_error(starved, t_s, out)
        if t_s >= self._next_supervisor_s - TIME_EPS_S:
            self._supervise(t_s, out)
            self._next_supervisor_s += SUPERVISOR_PERIOD_S
            if self._next_supervisor_s <= t_s:
                self._next_supervisor_s = t_s + SUPERVISOR_PERIOD_S
        self._control(t_s, nav)
        return out

    def _supervise(self, t_s: float, out: list[ImcMessage]) -> None:
        """The vehicle supervisor's periodic checks, and the node table's."""
        mode = self.op_mode
        loops = self.control_loops & ~CL_NO_OVERRIDE
        if mode == VS_SERVICE:
            flowing_s = self.tasks.flowing_for_s(t_s)
            if loops and flowing_s is not None and flowing_s >= self.dune.external_after_s - TIME_EPS_S:
                self._set_mode(VS_EXTERNAL, t_s, out)
        elif mode == VS_EXTERNAL:
            if not loops:
                self._set_mode(VS_SERVICE, t_s, out)
        elif mode == VS_ERROR and t_s - self._error_since_s >= SUPERVISOR_PERIOD_S - TIME_EPS_S:
            if self._clear_attitude_error():  # the entity, deactivated by the reset, is back to normal
                out.append(self._entity_state(t_s, ENT_ATTITUDE))
            self._set_mode(VS_SERVICE, t_s, out)
        for i in [i for i in self._counted_active if not self.node_table.active(self.node_table.nodes[i], t_s)]:
            self._counted_active.discard(i)
            self.counters["nodes_deactivated"] += 1

    def _entity_error(self, text: str, t_s: float, out: list[ImcMessage]) -> None:
        """The attitude entity in ERROR (EntityState, LogBookEntry); the supervisor to ERROR unless CL_NO_OVERRIDE."""
        self.counters["attitude_timeouts"] += 1
        self._attitude_error = self.last_error = text
        self.last_error_time = t_s + self.unix_offset_s
        out.append(self._entity_state(t_s, ENT_ATTITUDE))
        out.append(self._msg(imc.LogBookEntry(type=LBET_ERROR, htime=self.last_error_time, context=ENTITIES[ENT_ATTITUDE][0],
                                              text=text), t_s, ENT_ATTITUDE))  # fmt: skip
        if not self.control_loops & CL_NO_OVERRIDE:
            self.tasks.reset()
            self._error_since_s = t_s
            self._set_mode(VS_ERROR, t_s, out)

    def _clear_attitude_error(self) -> bool:
        was = bool(self._attitude_error)
        self._attitude_error = ""
        return was

    def _set_mode(self, mode: int, t_s: float, out: list[ImcMessage]) -> None:
        """A new op_mode, and a VehicleState at once."""
        if mode == self.op_mode:
            return
        self.op_mode = mode
        self.counters["mode_changes"] += 1
        if mode != VS_MANEUVER:
            self._maneuver_stime = -1.0
        out.append(self._vehicle_state(t_s, self._truth))

    def _control(self, t_s: float, nav: NavState) -> None:
        """The plant command: the maneuver's, the external references', or the thruster off."""
        a = self.actuation
        mode = self.op_mode
        if mode == VS_MANEUVER:
            a.speed_m_s, a.yaw_rate_rad_s = self.keeper.command(nav, MANEUVER_SPEED_M_S, LAUV_YAW_RATE_MAX_RAD_S)
            a.depth_m = 0.0
            return
        if mode not in (VS_SERVICE, VS_EXTERNAL) or not self.control_loops:
            a.speed_m_s = a.yaw_rate_rad_s = a.depth_m = 0.0
            return
        self.tasks.command(t_s, nav, a)

    # ------------------------------------------------------------------ output

    def telemetry(self, t_s: float, nav: NavState) -> list[ImcMessage]:
        """The periodic messages due at ``t_s`` (each on its own schedule, no catch-up bursts)."""
        out: list[ImcMessage] = []
        t_due = t_s + TIME_EPS_S
        for stream in self._streams:
            interval, due, build = stream
            if due <= t_due:
                m = build(t_s, nav)
                if m is not None:
                    out.append(m)
                due += interval
                stream[1] = due if due > t_due else t_s + interval
        self._next_min_s = min(s[1] for s in self._streams)
        return out
