"""The SITL as a DUNE LAUV, sans-IO, under a simulated clock: every rule of ``sim.autopilot.dune`` (and of its
``dune_control`` and ``dune_messages``), through the IMC codec.

Each companion below packs what it sends (``rmpf_link.imc.codec.encode``), the vehicle's side
parses it, and what the vehicle emits is packed and parsed again for the nodes it is sent to
(its ``recipients``), as the process shell does over UDP.
"""

from __future__ import annotations

import math
from typing import Any

import pytest

from rmpf_link.config import VehicleSimConfig
from rmpf_link.config.sim import DuneSimConfig
from rmpf_link.imc import messages as imc
from rmpf_link.imc.codec import ImcCodec, encode
from rmpf_link.imc.messages import ImcMessage
from rmpf_link.imc.spec import (
    BROADCAST_SYSTEM,
    CL_DEPTH,
    CL_NO_OVERRIDE,
    CL_SPEED,
    CL_TORQUE,
    CL_YAW,
    CL_YAW_RATE,
    ESTA_ERROR,
    ESTA_NORMAL,
    LBET_ERROR,
    LPO_FAILURE,
    PC_FAILURE,
    PC_REQUEST,
    PC_START,
    PC_STOP,
    PC_SUCCESS,
    PCS_EXECUTING,
    PCS_READY,
    SUNITS_PERCENTAGE,
    SUNITS_RPM,
    SYS_CCU,
    SYS_UUV,
    VS_BOOT,
    VS_ERROR,
    VS_EXTERNAL,
    VS_MANEUVER,
    VS_SERVICE,
    Z_ALTITUDE,
    Z_DEPTH,
)
from rmpf_link.imc.uri import services_url
from sim.autopilot.dune import MANEUVER_LOOPS, STATION_KEEPING_RADIUS_M, DuneAutopilot
from sim.autopilot.dune_control import VERTICAL_TIMEOUT_TEXT, YAW_TIMEOUT_TEXT
from sim.autopilot.dune_messages import ENT_ATTITUDE, STATION_KEEPING_ID
from sim.autopilot.guidance import heading_rate
from sim.plants import LAUV_FULL_AUTHORITY_SPEED_M_S, LAUV_SPEED_MAX_M_S, LAUV_YAW_RATE_MAX_RAD_S
from sim.vehicle import Vehicle

TICK_S = 0.1  # the companions' control rate
ME, OTHER = 0x4252, 0x4301
SCOPE = 0x7FFF0001
ENGAGE, RELEASE = CL_SPEED | CL_YAW_RATE | CL_DEPTH, CL_SPEED | CL_YAW_RATE | CL_DEPTH | CL_TORQUE
NORMAL_STREAMS = {"Heartbeat", "VehicleState", "EstimatedState", "SimulatedState", "PlanControlState", "Announce"}


class World:
    """The sans-IO vehicle, the companions around it, and the routing the process shell does."""

    def __init__(self, **dune: Any) -> None:
        cfg = VehicleSimConfig(plant="lauv", dialect="dune", dune=DuneSimConfig(**{"boot_s": 0.0, **dune}))
        self.vehicle = Vehicle(cfg, 0.0)
        ap = self.vehicle.autopilot
        assert isinstance(ap, DuneAutopilot)
        self.ap = ap
        self.id = cfg.dune.system_id
        self.codec = ImcCodec(self.id)
        self.nodes: dict[tuple[str, int], Companion] = {}
        self.t = 0.0

    def companion(self, imc_id: int = ME, port: int = 40001, services: str | None = None) -> Companion:
        c = Companion(self, imc_id, port, services)
        self.nodes[("127.0.0.1", port)] = c
        return c

    def deliver(self, data: bytes, via: str) -> None:
        for msg in self.codec.parse(data):
            self.route(self.vehicle.handle(msg, self.t, via))

    def route(self, msgs: list[ImcMessage]) -> None:
        for _, address in self.ap.recipients(self.t):
            node = self.nodes.get(address)
            if node is not None:
                for m in msgs:
                    node.receive(encode(m))

    def run(self, until_s: float) -> None:
        """Advance in ticks of TICK_S; each companion acts at every tick (heartbeat, loops, references)."""
        while self.t < until_s - 1e-9:
            self.t = round(self.t + TICK_S, 9)
            self.route(self.vehicle.advance(self.t))
            for node in list(self.nodes.values()):
                node.tick(self.t)

    def run_until(self, predicate: Any, limit_s: float) -> float:
        """Run until ``predicate()`` holds; the time it first held (fails past ``limit_s``)."""
        while not predicate():
            assert self.t < limit_s, f"not by t = {limit_s} s"
            self.run(self.t + TICK_S)
        return self.t


class Companion:
    """An IMC node (a daemon or Neptus): heartbeats at 1 Hz; while ``streaming``, loops at 1 Hz and references every tick."""

    def __init__(self, world: World, imc_id: int, port: int, services: str | None) -> None:
        self.world, self.id, self.port = world, imc_id, port
        self.services = services_url("127.0.0.1", port) if services is None else services
        self.codec = ImcCodec(imc_id)
        self.inbox: list[tuple[float, ImcMessage]] = []
        self.heartbeating = False
        self.streaming = False
        self.mask = ENGAGE
        self.refs: dict[str, float] = {"speed": 1.0, "rate": 0.1, "depth": 0.0}
        self._next_hb = self._next_loops = 0.0

    # what it sends
    def send(self, msg: ImcMessage, via: str = "udp", dst: int | None = None) -> None:
        msg.src, msg.timestamp = self.id, self.world.t
        msg.dst = self.world.id if dst is None else dst
        self.world.deliver(encode(msg), via)

    def announce(self, via: str = "discovery") -> None:
        self.send(imc.Announce(sys_name=f"node-{self.id:x}", sys_type=SYS_CCU, owner=0xFFFF, services=self.services), via, BROADCAST_SYSTEM)

    def join(self) -> None:
        """Announce to the discovery port and heartbeat from now on."""
        self.announce()
        self.heartbeating = True
        self.heartbeat()

    def heartbeat(self) -> None:
        self.send(imc.Heartbeat(), dst=BROADCAST_SYSTEM)
        self._next_hb = self.world.t + 1.0

    def loops(self, enable: bool, mask: int, scope: int = SCOPE, dst: int | None = None) -> None:
        self.send(imc.ControlLoops(enable=int(enable), mask=mask, scope_ref=scope), dst=dst)

    def references(self) -> None:
        r = self.refs
        if "speed" in r:
            self.send(imc.DesiredSpeed(value=r["speed"]))
        if "rate" in r:
            self.send(imc.DesiredHeadingRate(value=r["rate"]))
        if "heading" in r:
            self.send(imc.DesiredHeading(value=r["heading"]))
        if "depth" in r:
            self.send(imc.DesiredZ(value=r["depth"], z_units=Z_DEPTH))

    def engage(self, mask: int = ENGAGE) -> None:
        self.mask, self.streaming = mask, True
        self.loops(True, mask)
        self._next_loops = self.world.t + 1.0
        self.references()

    def release(self, mask: int = RELEASE) -> None:
        self.streaming = False
        self.loops(False, mask)

    def plan(self, op: int, dst: int | None = None, request_id: int = 7) -> None:
        self.send(imc.PlanControl(type=PC_REQUEST, op=op, request_id=request_id, plan_id="survey"), dst=dst)

    def tick(self, t: float) -> None:
        if self.heartbeating and t >= self._next_hb - 1e-9:
            self.heartbeat()
        if self.streaming:
            if t >= self._next_loops - 1e-9:
                self.loops(True, self.mask)
                self._next_loops = t + 1.0
            self.references()

    # what it got
    def receive(self, data: bytes) -> None:
        for m in self.codec.parse(data):
            self.inbox.append((self.world.t, m))

    def got(self, name: str, since_s: float = -math.inf) -> list[ImcMessage]:
        return [m for t, m in self.inbox if m.NAME == name and t >= since_s]

    def modes(self, since_s: float = -math.inf) -> list[tuple[float, int]]:
        return [(t, m.op_mode) for t, m in self.inbox if m.NAME == "VehicleState" and t >= since_s]

    def last_state(self) -> ImcMessage:
        return self.got("VehicleState")[-1]


def reports(node: Companion, op_mode: int, since_s: float = -math.inf) -> Any:
    return lambda: any(m == op_mode for _, m in node.modes(since_s))


def external(world: World, node: Companion) -> float:
    """Engage now and stream until the vehicle reports EXTERNAL; the time it did."""
    node.engage()
    return world.run_until(reports(node, VS_EXTERNAL), world.t + 5.0)


# ----------------------------------------------------------------------------- boot and streams


def test_boot_then_service_and_no_navigation_before():
    w = World(boot_s=5.5)
    n = w.companion()
    n.join()
    n.loops(True, ENGAGE)  # too early: the loops are not up yet
    assert w.ap.control_loops == 0 and w.ap.counters["loops_ignored"] == 1
    w.run(8.0)
    modes = n.modes()
    assert modes[0][1] == VS_BOOT
    t_service = next(t for t, m in modes if m == VS_SERVICE)
    assert 5.5 <= t_service <= 5.5 + TICK_S + 1e-9
    assert min(m.timestamp for m in n.got("EstimatedState")) >= 5.5
    assert n.got("VehicleState", t_service)[0].timestamp == pytest.approx(5.5, abs=0.011)  # at once on the change


def test_stream_rates_and_the_estimated_state_frame():
    w = World()
    n = w.companion()
    n.join()
    w.run(20.05)
    counts = {name: len(n.got(name)) for name in NORMAL_STREAMS}
    assert counts["Heartbeat"] == pytest.approx(20, abs=1)
    assert counts["VehicleState"] == pytest.approx(20, abs=1)
    assert counts["PlanControlState"] == pytest.approx(20, abs=1)
    assert counts["EstimatedState"] == pytest.approx(40, abs=1)  # stock DUNE's 2 Hz over UDP
    assert counts["SimulatedState"] == pytest.approx(10, abs=1)
    assert counts["Announce"] == 4  # on activation, and every 10 s since boot (0, 10, 20)
    ann = n.got("Announce")[0]
    assert (ann.sys_name, ann.sys_type, ann.services) == ("lauv-rmpf-sim", SYS_UUV, "")  # sans-IO: no address set
    es = n.got("EstimatedState")[-1]
    cfg = w.vehicle.cfg
    assert (es.lat, es.lon) == pytest.approx((math.radians(cfg.home_lat_deg), math.radians(cfg.home_lon_deg)))
    truth = w.vehicle.truth()
    assert (es.x, es.y, es.z, es.depth, es.alt) == pytest.approx((*truth.pos_ned_m, 0.0, -1.0), abs=0.05)
    assert (es.vx, es.vy, es.vz) == pytest.approx((0.1, 0.1, 0.0), abs=1e-6)  # at rest in the 0.1 + 0.1 m/s current
    assert (es.u, es.v, es.psi) == pytest.approx((0.1, 0.1, 0.0), abs=1e-6)  # heading north: body axes = NED
    ss = n.got("SimulatedState")[-1]
    assert (ss.u, ss.svx, ss.svy) == pytest.approx((0.0, 0.1, 0.1), abs=1e-6)
    assert all(m.dst == BROADCAST_SYSTEM and m.src == w.id for _, m in n.inbox)


def test_the_rate_limiter_can_be_raised():
    w = World(estimated_state_rate_hz=20.0)
    n = w.companion()
    n.join()
    w.run(5.0)
    assert len(n.got("EstimatedState")) == 101  # t = 0, 0.05, ..., 5.0


# ----------------------------------------------------------------------------- nodes


def test_an_announce_to_the_udp_port_only_is_never_answered():
    w = World()
    n = w.companion()
    n.announce(via="udp")
    n.heartbeating = True
    n.heartbeat()
    n.loops(True, ENGAGE)
    w.run(5.0)
    assert n.inbox == [] and w.ap.recipients(w.t) == []
    assert w.ap.control_loops == 0
    assert w.ap.counters["rx_unannounced"] >= 7  # the Announce, the loops, the heartbeats


def test_known_from_discovery_active_from_its_heartbeat():
    w = World()
    n = w.companion()
    n.announce()
    w.run(3.0)
    assert n.inbox == [] and w.ap.recipients(w.t) == []  # known, not heard
    n.heartbeat()
    assert [m.NAME for _, m in n.inbox] == ["Announce"]  # "activating transmission": who the vehicle is, at once
    assert w.ap.recipients(w.t) == [(ME, ("127.0.0.1", n.port))]
    w.run(4.0)
    assert n.got("EstimatedState")


def test_a_node_that_stops_heartbeating_is_no_longer_sent_to():
    w = World(node_timeout_s=3.0)
    n = w.companion()
    n.join()
    w.run(2.0)
    n.heartbeating = False
    w.run(5.0)
    heard = len(n.inbox)
    w.run(10.0)
    assert len(n.inbox) == heard and w.ap.counters["nodes_deactivated"] == 1
    n.heartbeating = True
    n.heartbeat()  # heard again: no new Announce needed
    w.run(12.0)
    assert len(n.got("EstimatedState", 10.0)) >= 3 and w.ap.counters["nodes_activated"] == 2


def test_a_node_without_a_udp_service_is_never_sent_to():
    w = World()
    n = w.companion(services="imc+tcp://127.0.0.1:7000/")
    n.join()
    w.run(3.0)
    assert n.inbox == [] and w.ap.counters["heartbeats"] >= 3


def test_only_an_announce_counts_on_the_discovery_port():
    w = World()
    n = w.companion()
    n.join()
    n.send(imc.ControlLoops(enable=1, mask=ENGAGE, scope_ref=SCOPE), via="discovery")
    assert w.ap.control_loops == 0 and w.ap.counters["rx_discovery_other"] == 1


def test_messages_for_another_system_are_dropped():
    w = World()
    n = w.companion()
    n.join()
    n.loops(True, ENGAGE, dst=0x1234)
    assert w.ap.control_loops == 0 and w.ap.counters["rx_not_for_us"] == 1
    n.loops(True, ENGAGE, dst=BROADCAST_SYSTEM)  # broadcast is for everyone
    assert w.ap.control_loops == RELEASE


# ----------------------------------------------------------------------------- loops and references


def test_scope_references_per_task():
    w = World()
    n = w.companion()
    n.join()
    n.loops(True, CL_SPEED, scope=10)
    n.loops(True, CL_YAW_RATE, scope=5)  # the attitude task has seen no scope yet
    assert w.ap.control_loops == CL_SPEED | CL_YAW_RATE | CL_TORQUE
    n.loops(False, CL_SPEED, scope=5)  # lower than the speed task's 10: ignored
    assert w.ap.control_loops & CL_SPEED and w.ap.counters["scope_ignored"] == 1
    n.loops(False, CL_SPEED, scope=10)  # equal: accepted
    assert not w.ap.control_loops & CL_SPEED


def test_the_attitude_loop_enables_the_torque_loop_and_keeps_it():
    w = World()
    n = w.companion()
    n.join()
    t_ext = external(w, n)
    assert n.last_state().control_loops == RELEASE  # 0x588
    n.release(ENGAGE)  # 0x188 only
    w.run(t_ext + 4.0)
    assert w.ap.control_loops == CL_TORQUE
    assert all(m == VS_EXTERNAL for _, m in n.modes(t_ext))  # still EXTERNAL
    assert w.ap.actuation.speed_m_s == 0.0 and w.ap.counters["attitude_timeouts"] == 0
    t_rel = w.t
    n.release(RELEASE)
    t_service = w.run_until(reports(n, VS_SERVICE, t_rel), t_rel + 2.0)
    assert t_service - t_rel <= 1.0 + TICK_S
    assert n.last_state().control_loops == 0


def test_external_two_to_three_seconds_after_loops_and_references_flow():
    w = World()
    n = w.companion()
    n.join()
    w.run(1.0)
    t_ext = external(w, n)
    assert 2.0 <= t_ext - 1.0 <= 3.0 + TICK_S
    assert w.vehicle.truth().mode == "EXTERNAL" and w.vehicle.truth().custom_mode == VS_EXTERNAL


def test_loops_without_references_are_not_external_control():
    w = World()
    n = w.companion()
    n.join()
    n.loops(True, CL_SPEED)  # no attitude loop, so no reference timeout either
    w.run(10.0)
    assert {m for _, m in n.modes()} == {VS_SERVICE}


def test_references_are_dropped_before_their_loop_and_cleared_when_it_turns_on():
    w = World()
    n = w.companion()
    n.join()
    n.references()
    assert w.ap.counters["references_dropped"] == 3 and w.ap.last_setpoint is None
    n.loops(True, CL_SPEED)
    w.run(0.5)
    assert w.ap.actuation.speed_m_s == 0.0  # no reference since the loop turned on: thruster off
    n.send(imc.DesiredSpeed(value=1.2))
    w.run(1.0)
    assert w.ap.actuation.speed_m_s == 1.2
    n.loops(True, CL_SPEED)  # already on: the reference stays
    w.run(1.5)
    assert w.ap.actuation.speed_m_s == 1.2
    n.loops(False, CL_SPEED)
    n.loops(True, CL_SPEED)  # on again: cleared
    w.run(2.0)
    assert w.ap.actuation.speed_m_s == 0.0


def test_the_references_drive_the_plant():
    w = World()
    n = w.companion()
    n.join()
    n.refs = {"speed": 1.2, "rate": 0.1, "depth": 2.0}
    external(w, n)
    a = w.ap.actuation
    assert (a.speed_m_s, a.yaw_rate_rad_s, a.depth_m) == (1.2, 0.1, 2.0)
    w.run(w.t + 20.0)
    truth = w.vehicle.truth()
    authority = 1.2 / LAUV_FULL_AUTHORITY_SPEED_M_S  # the fins' a(v) below full authority
    assert truth.speed_m_s == pytest.approx(1.2, abs=0.01) and truth.yaw_rate_rad_s == pytest.approx(0.1 * authority, abs=0.002)
    assert truth.pos_ned_m[2] == pytest.approx(2.0, abs=0.05)
    assert w.ap.last_setpoint is not None and w.ap.last_setpoint["depth_m"] == 2.0
    n.refs["speed"] = 5.0
    w.run(w.t + 30.0)
    assert w.vehicle.truth().speed_m_s == pytest.approx(LAUV_SPEED_MAX_M_S, abs=0.01)  # the thruster's limit


def test_a_heading_reference_goes_through_the_heading_loop():
    w = World()
    n = w.companion()
    n.join()
    n.refs = {"speed": 1.5, "heading": 1.0, "depth": 0.0}
    n.engage(CL_SPEED | CL_YAW | CL_DEPTH)
    w.run(3.0)
    nav = w.vehicle.nav
    assert w.ap.actuation.yaw_rate_rad_s == pytest.approx(heading_rate(nav.heading_rad, 1.0, LAUV_YAW_RATE_MAX_RAD_S), abs=0.01)
    w.run(60.0)
    assert w.vehicle.truth().heading_rad == pytest.approx(1.0, abs=0.01)
    n.send(imc.DesiredHeadingRate(value=0.2))  # its loop is not on
    assert w.ap.counters["references_dropped"] >= 1


@pytest.mark.parametrize(
    "msg, speed",
    [
        (imc.DesiredSpeed(value=1250.0, speed_units=SUNITS_RPM), 0.5 * LAUV_SPEED_MAX_M_S),
        (imc.DesiredSpeed(value=50.0, speed_units=SUNITS_PERCENTAGE), 0.5 * LAUV_SPEED_MAX_M_S),
        (imc.DesiredSpeed(value=1.0, speed_units=7), None),
        (imc.DesiredSpeed(value=math.nan), None),
    ],
)
def test_speed_units(msg, speed):
    w = World()
    n = w.companion()
    n.join()
    n.loops(True, CL_SPEED)
    n.send(msg)
    w.run(0.2)
    if speed is None:
        assert w.ap.counters["references_refused"] == 1 and w.ap.actuation.speed_m_s == 0.0
    else:
        assert w.ap.actuation.speed_m_s == pytest.approx(speed)


def test_only_depth_units_are_taken():
    w = World()
    n = w.companion()
    n.join()
    n.loops(True, ENGAGE)
    n.send(imc.DesiredZ(value=5.0, z_units=Z_ALTITUDE))
    assert w.ap.counters["references_refused"] == 1


@pytest.mark.parametrize(
    "refs, text", [({"speed": 1.0, "rate": 0.1}, VERTICAL_TIMEOUT_TEXT), ({"speed": 1.0, "depth": 0.0}, YAW_TIMEOUT_TEXT)]
)
def test_the_attitude_loop_without_a_reference_puts_the_vehicle_in_error(refs, text):
    w = World()
    n = w.companion()
    n.join()
    w.run(1.0)
    n.refs = refs
    n.engage()
    t_err = w.run_until(reports(n, VS_ERROR), 8.0)
    assert 6.0 <= t_err <= 6.0 + 2 * TICK_S  # 5 s after the attitude loop turned on
    vs = next(m for m in n.got("VehicleState") if m.op_mode == VS_ERROR)
    assert (vs.error_count, vs.error_ents, vs.last_error, vs.control_loops) == (1, "Attitude Control", text, 0)
    assert vs.last_error_time == pytest.approx(6.0, abs=0.02)
    entry = n.got("LogBookEntry")[0]
    assert (entry.type, entry.context, entry.text) == (LBET_ERROR, "Attitude Control", text)
    es = n.got("EntityState")[0]
    assert (es.state, es.description, es.src_ent) == (ESTA_ERROR, text, ENT_ATTITUDE)
    n.streaming = False
    t_service = w.run_until(reports(n, VS_SERVICE, t_err), t_err + 2.5)
    assert t_service - t_err <= 2.0 + TICK_S  # one supervisor period
    assert n.got("EntityState")[-1].state == ESTA_NORMAL and n.last_state().error_count == 0


def test_no_override_keeps_control_through_an_entity_error():
    w = World()
    n = w.companion()
    n.join()
    n.refs = {"speed": 1.0, "rate": 0.1}  # no depth
    n.engage(ENGAGE | CL_NO_OVERRIDE)
    w.run(8.0)
    assert w.ap.counters["attitude_timeouts"] == 1
    assert VS_ERROR not in {m for _, m in n.modes()} and n.last_state().op_mode == VS_EXTERNAL
    assert n.last_state().error_count == 1 and w.ap.control_loops == RELEASE | CL_NO_OVERRIDE
    n.refs["depth"] = 0.0
    w.run(9.0)
    assert n.got("EntityState")[-1].state == ESTA_NORMAL and n.last_state().error_count == 0


def test_without_a_fresh_speed_reference_the_thruster_stops():
    w = World()
    n = w.companion()
    n.join()
    external(w, n)
    del n.refs["speed"]
    t0 = w.t
    w.run(t0 + 4.0)
    assert w.ap.actuation.speed_m_s == 1.0  # the last one, still fresh
    w.run(t0 + 6.0)
    assert w.ap.actuation.speed_m_s == 0.0 and n.last_state().op_mode == VS_EXTERNAL


# ----------------------------------------------------------------------------- the supervisor


def test_a_supervisor_that_refuses_external_control_cuts_every_loop():
    w = World(allows_external_control=False)
    n = w.companion()
    n.join()
    n.engage()
    w.run(12.0)
    states = n.got("VehicleState")
    assert {m.op_mode for m in states} == {VS_SERVICE} and {m.control_loops for m in states} == {0}
    c = w.ap.counters
    assert c["external_refused"] == 13 and c["references_dropped"] >= 300  # the loops asked at 0, 1, ..., 12 s
    assert {m.NAME for _, m in n.inbox} <= NORMAL_STREAMS  # no message real DUNE would not send
    assert w.vehicle.truth().speed_m_s == 0.0


def test_a_plan_started_by_an_operator_takes_the_loops():
    w = World()
    daemon, neptus = w.companion(ME, 40001), w.companion(OTHER, 40002)
    daemon.join()
    neptus.join()
    daemon.refs["speed"] = 1.5
    external(w, daemon)
    here = w.vehicle.truth().pos_ned_m
    t_start = w.t
    neptus.plan(PC_START, dst=BROADCAST_SYSTEM)  # a plan is started on one vehicle
    assert w.ap.op_mode == VS_EXTERNAL and w.ap.counters["rx_not_for_us"] == 1
    neptus.plan(PC_START)
    reply = neptus.got("PlanControl")[-1]
    assert (reply.type, reply.op, reply.request_id, reply.plan_id, reply.dst) == (PC_SUCCESS, PC_START, 7, "survey", OTHER)
    vs = daemon.got("VehicleState", t_start)[-1]
    assert (vs.op_mode, vs.maneuver_type, vs.control_loops) == (VS_MANEUVER, STATION_KEEPING_ID, MANEUVER_LOOPS)
    pcs = daemon.got("PlanControlState", t_start)[-1]
    assert (pcs.state, pcs.plan_id) == (PCS_EXECUTING, "survey")
    w.run(t_start + 1.0)
    assert w.ap.counters["references_ignored"] >= 25 and w.ap.counters["loops_ignored"] >= 1  # the daemon keeps asking
    assert w.ap.actuation.speed_m_s != 1.5
    w.run(t_start + 200.0)  # the station keeping holds it near where the plan started
    pos = w.vehicle.truth().pos_ned_m
    assert math.hypot(pos[0] - here[0], pos[1] - here[1]) < STATION_KEEPING_RADIUS_M + 5.0
    assert {m.state for m in daemon.got("PlanControlState", t_start)} == {PCS_EXECUTING}
    daemon.streaming = False
    t_stop = w.t
    neptus.plan(PC_STOP, request_id=8)
    assert neptus.got("PlanControl")[-1].type == PC_SUCCESS
    assert (w.ap.op_mode, w.ap.control_loops) == (VS_SERVICE, 0)
    pcs = daemon.got("PlanControlState", t_stop)[-1]
    assert (pcs.state, pcs.last_outcome) == (PCS_READY, LPO_FAILURE)


def test_a_plan_cannot_start_while_booting():
    w = World(boot_s=5.5)
    n = w.companion()
    n.join()
    n.plan(PC_START)
    reply = n.got("PlanControl")[-1]
    assert reply.type == PC_FAILURE and "BOOT" in reply.info and w.ap.op_mode == VS_BOOT


@pytest.mark.parametrize("dst", [None, BROADCAST_SYSTEM], ids=["to the vehicle", "broadcast"])
def test_an_abort_disables_every_loop(dst):
    w = World()
    daemon, neptus = w.companion(ME, 40001), w.companion(OTHER, 40002)
    daemon.join()
    neptus.join()
    external(w, daemon)
    t_abort, before = w.t, len(daemon.inbox)
    neptus.send(imc.Abort(), dst=dst)
    daemon.streaming = False  # the daemon lets go, as the take-over rule says
    assert (w.ap.op_mode, w.ap.control_loops) == (VS_SERVICE, 0)
    after = [m for _, m in daemon.inbox[before:]]
    assert [m.op_mode for m in after if m.NAME == "VehicleState"] == [VS_SERVICE]  # at once
    pcs = [m for m in after if m.NAME == "PlanControlState"][-1]
    assert (pcs.state, pcs.last_outcome) == (PCS_READY, LPO_FAILURE)
    daemon.references()  # late references: dropped
    w.run(t_abort + 3.0)
    assert {m.op_mode for _, m in daemon.inbox[before:] if m.NAME == "VehicleState"} == {VS_SERVICE}
    assert w.ap.actuation.speed_m_s == 0.0


# ----------------------------------------------------------------------------- the wire


def test_entity_queries_are_answered():
    w = World()
    n = w.companion()
    n.join()
    n.send(imc.QueryEntityInfo(id=ENT_ATTITUDE))
    info = n.got("EntityInfo")[-1]
    assert (info.id, info.label, info.component, info.dst) == (ENT_ATTITUDE, "Attitude Control", "Control.AUV.Attitude", ME)
    n.send(imc.QueryEntityState())
    assert len(n.got("EntityState")) == 7


def test_everything_sent_survives_the_codec():
    w = World()
    daemon, neptus = w.companion(ME, 40001), w.companion(OTHER, 40002)
    daemon.join()
    neptus.join()
    daemon.refs = {"speed": 1.0, "rate": 0.1}
    daemon.engage()
    w.run(10.0)  # ERROR on the way: EntityState, LogBookEntry
    neptus.plan(PC_START)
    neptus.send(imc.QueryEntityInfo(id=ENT_ATTITUDE))
    w.run(25.0)
    neptus.send(imc.Abort())
    w.run(27.0)
    names = {m.NAME for _, m in daemon.inbox}
    assert names >= NORMAL_STREAMS | {"EntityState", "LogBookEntry", "PlanControl", "EntityInfo"}
    for node in (daemon, neptus):
        assert node.codec.dropped == 0 and node.codec.counters["unknown"] == 0
    assert w.codec.dropped == 0
    assert w.ap.counters["rx_messages"] == w.codec.counters["packets"]
