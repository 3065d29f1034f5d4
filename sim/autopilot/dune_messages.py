"""What DUNE on an LSTS Light AUV sends, sans-IO: its entities and the messages its tasks build.

:class:`DuneMessageBuilder` builds every message the vehicle sends from its state (Heartbeat,
Announce, VehicleState, PlanControlState, PlanControl replies, EntityInfo, EntityState,
EstimatedState, SimulatedState), from one of :data:`ENTITIES` and stamped with the system's id
and the time; :class:`~sim.autopilot.dune.DuneAutopilot` holds that state and decides when to
send. The fields are as ``docs/sitl.md`` ("What it sends") describes them: DUNE's navigation
reports the reference point (home) and NED offsets from it, the simulator the truth and the
current, the supervisor the op_mode and the errors, the plan engine the plan.
"""

from __future__ import annotations

import math

from rmpf_link.config.sim import DuneSimConfig, VehicleSimConfig
from rmpf_link.imc import messages as imc
from rmpf_link.imc.messages import ImcMessage
from rmpf_link.imc.spec import (
    BROADCAST_SYSTEM,
    ESTA_ERROR,
    ESTA_NORMAL,
    LPO_NONE,
    PCS_BLOCKED,
    PCS_EXECUTING,
    PCS_READY,
    SYS_UUV,
    VS_BOOT,
    VS_ERROR,
    VS_MANEUVER,
)
from rmpf_link.imc.uri import services_url
from rmpf_link.model.geodesy import GeoOrigin, ned_to_wgs84
from sim.autopilot.dune_control import ControlTasks
from sim.autopilot.state import NavState

NO_MANEUVER = 0xFFFF  # VehicleState.maneuver_type / maneuver_eta when none
STATION_KEEPING_ID = 461  # IMC StationKeeping: the maneuver a plan start runs here

# entities: id -> (label, DUNE task)
ENT_DAEMON, ENT_NAVIGATION, ENT_SUPERVISOR, ENT_PLAN_ENGINE, ENT_SPEED, ENT_ATTITUDE, ENT_SIMULATOR = range(7)
ENTITIES = {
    ENT_DAEMON: ("Daemon", "Daemon"),
    ENT_NAVIGATION: ("Navigation", "Navigation.AUV.Navigation"),
    ENT_SUPERVISOR: ("Vehicle Supervisor", "Supervisors.Vehicle"),
    ENT_PLAN_ENGINE: ("Plan Engine", "Plan.Engine"),
    ENT_SPEED: ("Speed Control", "Control.AUV.Speed"),
    ENT_ATTITUDE: ("Attitude Control", "Control.AUV.Attitude"),
    ENT_SIMULATOR: ("Simulation Engine", "Simulators.VSIM"),
}


class DuneMessageBuilder:
    """The messages a DUNE vehicle sends, built from the state its subclass holds (annotated below)."""

    cfg: VehicleSimConfig
    dune: DuneSimConfig
    imc_id: int
    unix_offset_s: float
    service_address: tuple[str, int] | None
    origin: GeoOrigin
    _lat0_rad: float
    _lon0_rad: float
    op_mode: int
    tasks: ControlTasks
    _attitude_error: str
    _maneuver_stime: float
    last_error: str
    last_error_time: float
    plan_id: str
    plan_executing: bool
    last_outcome: int
    _truth: NavState

    def _msg(self, msg: ImcMessage, t_s: float, entity: int, dst: int = BROADCAST_SYSTEM) -> ImcMessage:
        """``msg`` from this system's ``entity`` to ``dst``, stamped ``t_s + unix_offset_s``."""
        msg.src, msg.src_ent, msg.dst, msg.timestamp = self.imc_id, entity, dst, t_s + self.unix_offset_s
        return msg

    def _plan_reply(self, req: ImcMessage, t_s: float, result: int, info: str) -> ImcMessage:
        reply = imc.PlanControl(type=result, op=req.op, request_id=req.request_id, plan_id=req.plan_id, info=info)
        return self._msg(reply, t_s, ENT_PLAN_ENGINE, req.src)

    def _entity_info(self, entity: int, t_s: float, dst: int) -> list[ImcMessage]:
        """EntityInfo for an entity id; nothing for an id the vehicle does not have."""
        names = ENTITIES.get(entity)
        if names is None:
            return []
        return [self._msg(imc.EntityInfo(id=entity, label=names[0], component=names[1]), t_s, ENT_DAEMON, dst)]

    def _entity_state(self, t_s: float, entity: int, dst: int = BROADCAST_SYSTEM) -> ImcMessage:
        error = self._attitude_error if entity == ENT_ATTITUDE else ""
        state = imc.EntityState(state=ESTA_ERROR if error else ESTA_NORMAL, description=error or "active")
        return self._msg(state, t_s, entity, dst)

    def _heartbeat(self, t_s: float, nav: NavState) -> ImcMessage:
        return self._msg(imc.Heartbeat(), t_s, ENT_DAEMON)

    def _vehicle_state(self, t_s: float, nav: NavState) -> ImcMessage:
        errors = [ENTITIES[ENT_ATTITUDE][0]] if self._attitude_error else []
        maneuver = self.op_mode == VS_MANEUVER
        vs = imc.VehicleState(
            op_mode=self.op_mode, error_count=len(errors), error_ents=",".join(errors),
            maneuver_type=STATION_KEEPING_ID if maneuver else NO_MANEUVER, maneuver_stime=self._maneuver_stime,
            maneuver_eta=NO_MANEUVER, control_loops=self.tasks.loops, flags=0,
            last_error=self.last_error, last_error_time=self.last_error_time,
        )  # fmt: skip
        return self._msg(vs, t_s, ENT_SUPERVISOR)

    def _plan_control_state(self, t_s: float, nav: NavState) -> ImcMessage:
        if self.plan_executing:
            pcs = imc.PlanControlState(state=PCS_EXECUTING, plan_id=self.plan_id, plan_eta=-1, plan_progress=-1.0,
                                       man_id="1", man_type=STATION_KEEPING_ID, man_eta=-1, last_outcome=LPO_NONE)  # fmt: skip
        else:
            state = PCS_BLOCKED if self.op_mode in (VS_BOOT, VS_ERROR) else PCS_READY
            pcs = imc.PlanControlState(state=state, plan_id=self.plan_id, plan_eta=-1, plan_progress=-1.0,
                                       man_id="", man_type=NO_MANEUVER, man_eta=-1, last_outcome=self.last_outcome)  # fmt: skip
        return self._msg(pcs, t_s, ENT_PLAN_ENGINE)

    def _estimated_state(self, t_s: float, nav: NavState) -> ImcMessage | None:
        """DUNE's navigation: the reference point (home, radians) + NED offsets; u v w the ground velocity in body axes."""
        if self.op_mode == VS_BOOT:
            return None
        c, s = math.cos(nav.heading_rad), math.sin(nav.heading_rad)
        vn, ve, vd = nav.vel_n_m_s, nav.vel_e_m_s, nav.vel_d_m_s
        es = imc.EstimatedState(
            lat=self._lat0_rad, lon=self._lon0_rad, height=self.cfg.home_alt_m, x=nav.north_m, y=nav.east_m, z=nav.down_m,
            phi=0.0, theta=0.0, psi=nav.heading_rad, u=c * vn + s * ve, v=c * ve - s * vn, w=vd, vx=vn, vy=ve, vz=vd,
            p=0.0, q=0.0, r=nav.yaw_rate_rad_s, depth=nav.down_m, alt=-1.0,
        )  # fmt: skip
        return self._msg(es, t_s, ENT_NAVIGATION)

    def _simulated_state(self, t_s: float, nav: NavState) -> ImcMessage | None:
        """The simulator's truth: u the speed through the water, (svx, svy, svz) the current (NED)."""
        if self.op_mode == VS_BOOT:
            return None
        x = self._truth
        c, s = math.cos(x.heading_rad), math.sin(x.heading_rad)
        u = x.speed_m_s
        ss = imc.SimulatedState(
            lat=self._lat0_rad, lon=self._lon0_rad, height=self.cfg.home_alt_m, x=x.north_m, y=x.east_m, z=x.down_m,
            phi=0.0, theta=0.0, psi=x.heading_rad, u=u, v=0.0, w=x.vel_d_m_s, p=0.0, q=0.0, r=x.yaw_rate_rad_s,
            svx=x.vel_n_m_s - u * c, svy=x.vel_e_m_s - u * s, svz=0.0,
        )  # fmt: skip
        return self._msg(ss, t_s, ENT_SIMULATOR)

    def _announce(self, t_s: float, nav: NavState) -> ImcMessage:
        """Who we are (UUV), where, and our UDP service (DUNE announces by multicast/broadcast; here to the active nodes)."""
        lat, lon, alt = ned_to_wgs84((nav.north_m, nav.east_m, nav.down_m), self.origin)
        services = services_url(*self.service_address) if self.service_address is not None else ""
        ann = imc.Announce(sys_name=self.dune.system_name, sys_type=SYS_UUV, owner=0xFFFF, lat=math.radians(lat),
                           lon=math.radians(lon), height=alt, services=services)  # fmt: skip
        return self._msg(ann, t_s, ENT_DAEMON)
