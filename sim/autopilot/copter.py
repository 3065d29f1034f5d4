"""ArduPilot Copter (a quadrotor, plant ``multicopter``): the ``ardupilot`` dialect on a multicopter.

Modes STABILIZE 0, GUIDED 4, LOITER 5. In GUIDED, SET_POSITION_TARGET_LOCAL_NED is read as
Copter reads it (GCS_MAVLINK_Copter::handle_message_set_position_target_local_ned): any bit of a
group ignores the group; frames LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED (BODY_NED
rotated by the heading at receipt), another frame, a yaw (rate) alone, a NaN or >= 1000 m/s
velocity stop the vehicle (GUIDED re-initialised: it brakes and holds). The setpoint is flown
by ArduCopter's position controller (:class:`~sim.autopilot.multicopter.CopterPositionControl`):
a velocity is shaped into a moving position target, so drag does not slow the vehicle down.
GUID_TIMEOUT (3 s) without a setpoint zeroes the velocity and holds the heading, silently.
``docs/sitl.md`` has the whole behaviour.
"""

from __future__ import annotations

import math

from rmpf_link.config.sim import VehicleSimConfig
from rmpf_link.model.geometry import wrap_angle_rad
from sim.autopilot.base import Autopilot, RequiresPositionRefusal
from sim.autopilot.guidance import body_to_ned, stopping_point
from sim.autopilot.messages import (
    BODY_FRAMES,
    FRAME_BODY_NED,
    FRAME_BODY_OFFSET_NED,
    FRAME_LOCAL_NED,
    FRAME_LOCAL_OFFSET_NED,
    MASK_ACC,
    MASK_FORCE,
    MASK_POS,
    MASK_VEL,
    MASK_YAW,
    MASK_YAW_RATE,
    Msg,
    version_word,
)
from sim.autopilot.multicopter import CopterPositionControl, CopterYaw, Vec3
from sim.autopilot.params import PARAM_INT8, PARAM_REAL32, ParamTable, ardupilot_ekf_params
from sim.autopilot.state import NavState

COPTER_STABILIZE, COPTER_GUIDED, COPTER_LOITER = 0, 4, 5
FRAME_CLASS_QUAD = 1
FRAME_TYPE_X = 1
INSANE_SPEED_M_S = 1000.0  # Copter's sane_vel_or_acc_vector bound
# the guided submodes (Copter's names)
SUB_VELACCEL = "velocity"
SUB_POS = "position"
SUB_POSVELACCEL = "position_velocity"
ZERO3: Vec3 = (0.0, 0.0, 0.0)


def _sane_ned(ignore: bool, raw: Vec3, body: bool, heading_rad: float) -> Vec3 | None:
    """A velocity or acceleration as Copter takes it: zero if ignored, None unless sane (sane_vel_or_acc_vector:
    finite and under 1000), body frames rotated by the heading."""
    if ignore:
        return ZERO3
    if not all(math.isfinite(v) and abs(v) < INSANE_SPEED_M_S for v in raw):
        return None
    return (*body_to_ned(heading_rad, raw[0], raw[1]), raw[2]) if body else raw


class CopterAutopilot(RequiresPositionRefusal, Autopilot):
    """ArduPilot Copter 4.6 in GUIDED (module doc), ArduCopter's own loops on the ``multicopter`` plant.

    A position mode without a position is refused as Copter does (ACK FAILED, "Mode change
    failed: GUIDED requires position"). STABILIZE without sticks, or disarmed: no thrust beyond
    hover. LOITER holds the stopping point. Acceleration-only setpoints are not emulated: they
    stop the vehicle as an invalid one does.
    """

    modes = {COPTER_STABILIZE: "STABILIZE", COPTER_GUIDED: "GUIDED", COPTER_LOITER: "LOITER"}
    position_modes = frozenset({COPTER_GUIDED, COPTER_LOITER})
    autopilot_modes = frozenset({COPTER_GUIDED, COPTER_LOITER})
    initial_mode = COPTER_STABILIZE
    sw_version = version_word(4, 6, 0)

    def __init__(self, cfg: VehicleSimConfig, t0_s: float, signing_required: bool = False) -> None:
        super().__init__(cfg, t0_s, signing_required)
        self.position_control = CopterPositionControl(cfg.speed_max_m_s, cfg.vertical_speed_max_m_s)
        self.yaw = CopterYaw(cfg.yaw_rate_max_rad_s)
        self.guided_submode = SUB_VELACCEL
        self._sp_pos, self._sp_vel, self._sp_acc = ZERO3, ZERO3, ZERO3
        self._sp_t_s = -math.inf
        self._timed_out = True
        self.hold_ned_m = ZERO3  # LOITER's target
        self._last_control_s: float | None = None

    def _param_table(self) -> ParamTable:
        return {
            "FRAME_CLASS": (float(FRAME_CLASS_QUAD), PARAM_INT8),
            "FRAME_TYPE": (float(FRAME_TYPE_X), PARAM_INT8),
            "WPNAV_SPEED": (100.0 * self.cfg.speed_max_m_s, PARAM_REAL32),  # cm/s
            "GUID_TIMEOUT": (self.cfg.guided_timeout_s, PARAM_REAL32),
            **ardupilot_ekf_params(),
        }

    def _stop(self, nav: NavState) -> None:
        """ModeGuided::init: the velocity controller from where the vehicle is, zero velocity, heading held."""
        self.position_control.init((nav.north_m, nav.east_m, nav.down_m), (nav.vel_n_m_s, nav.vel_e_m_s, nav.vel_d_m_s))
        self.guided_submode = SUB_VELACCEL
        self._sp_vel = self._sp_acc = ZERO3
        self._timed_out = True
        self.yaw.hold(nav.heading_rad)

    def _enter_mode(self, mode: int, t_s: float, nav: NavState) -> None:
        self._stop(nav)
        if mode == COPTER_LOITER:
            self.hold_ned_m = stopping_point(nav, self.cfg.tau_speed_s)

    def _invalid(self, nav: NavState) -> list[Msg]:
        """Copter's "input is not valid so stop"."""
        self._stop(nav)
        return self._reject(None)

    def _setpoint(self, msg: Msg, t_s: float, nav: NavState) -> list[Msg]:
        if self.custom_mode != COPTER_GUIDED:
            return self._ignore()
        frame = msg.coordinate_frame
        if frame not in (FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED):
            return self._invalid(nav)
        mask = msg.type_mask
        pos_ignore, vel_ignore, acc_ignore = bool(mask & MASK_POS), bool(mask & MASK_VEL), bool(mask & MASK_ACC)
        yaw_ignore, rate_ignore = bool(mask & MASK_YAW), bool(mask & MASK_YAW_RATE)
        if mask & MASK_FORCE and not acc_ignore:
            return self._invalid(nav)
        body = frame in BODY_FRAMES
        psi = nav.heading_rad
        pos = ZERO3
        if not pos_ignore:
            pos = (msg.x, msg.y, msg.z)
            if not all(math.isfinite(p) for p in pos):
                return self._invalid(nav)
            if body:
                pos = (*body_to_ned(psi, pos[0], pos[1]), pos[2])
            if frame != FRAME_LOCAL_NED:  # an offset from the vehicle
                pos = (nav.north_m + pos[0], nav.east_m + pos[1], nav.down_m + pos[2])
        vel = _sane_ned(vel_ignore, (msg.vx, msg.vy, msg.vz), body, psi)
        acc = _sane_ned(acc_ignore, (msg.afx, msg.afy, msg.afz), body, psi)
        if vel is None or acc is None:
            return self._invalid(nav)
        if not pos_ignore and not vel_ignore:
            sub = SUB_POSVELACCEL
        elif not vel_ignore:
            sub = SUB_VELACCEL
        elif not pos_ignore and acc_ignore:
            sub = SUB_POS
        else:  # a yaw or yaw rate alone, or an acceleration alone (not emulated)
            return self._invalid(nav)
        if self.guided_submode != sub:
            self.position_control.init((nav.north_m, nav.east_m, nav.down_m), (nav.vel_n_m_s, nav.vel_e_m_s, nav.vel_d_m_s))
        yaw = None if yaw_ignore else wrap_angle_rad(msg.yaw + (psi if body else 0.0))
        rate = 0.0 if rate_ignore or (body and not yaw_ignore) else float(msg.yaw_rate)  # a relative yaw: no rate
        if yaw is None and rate_ignore:
            self.yaw.hold()  # the default yaw behaviour is not emulated: the heading is held
        else:
            self.yaw.command(yaw, rate)
        self.guided_submode = sub
        self._sp_pos, self._sp_vel, self._sp_acc, self._sp_t_s, self._timed_out = pos, vel, acc, t_s, False
        self._accept(
            t_s, kind=sub, frame=frame, type_mask=mask, north_m=pos[0], east_m=pos[1], down_m=pos[2],
            vel_n_m_s=vel[0], vel_e_m_s=vel[1], vel_d_m_s=vel[2], yaw_rate_rad_s=math.nan if rate_ignore else rate,
        )  # fmt: skip
        return []

    def _control(self, t_s: float, nav: NavState, out: list[Msg]) -> None:
        a = self.actuation
        dt = 0.0 if self._last_control_s is None else t_s - self._last_control_s
        self._last_control_s = t_s
        mode = self.custom_mode
        if not self.armed or mode not in self.position_modes:
            a.zero()  # STABILIZE without sticks, or disarmed
            return
        pc = self.position_control
        if mode == COPTER_LOITER:
            pc.input_position(self.hold_ned_m, ZERO3, ZERO3, dt)
        else:
            sub = self.guided_submode
            if sub != SUB_POS and not self._timed_out and t_s - self._sp_t_s > self.cfg.guided_timeout_s:
                self.counters["guided_timeouts"] += 1  # silent, as Copter
                self._timed_out = True
                self._sp_vel = self._sp_acc = ZERO3
                if self.yaw.rate_rad_s:  # RATE or ANGLE_RATE: the heading stops turning
                    self.yaw.hold()
            if sub == SUB_VELACCEL:
                pc.input_velocity(self._sp_vel, self._sp_acc, dt)
            else:
                vel, acc = (ZERO3, ZERO3) if sub == SUB_POS else (self._sp_vel, self._sp_acc)
                pc.input_position(self._sp_pos, vel, acc, dt)
        here, vel_now = (nav.north_m, nav.east_m, nav.down_m), (nav.vel_n_m_s, nav.vel_e_m_s, nav.vel_d_m_s)
        a.acc_n_m_s2, a.acc_e_m_s2, a.acc_d_m_s2 = pc.update(here, vel_now, dt)
        a.yaw_rate_rad_s = self.yaw.update(nav.heading_rad, dt)
