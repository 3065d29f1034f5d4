"""An ArduSub-like ROV (MAV_TYPE_SUBMARINE, plant ``ned3d``): the ``ned_velocity`` dialect.

Modes STABILIZE 0, ALT_HOLD 2, GUIDED 4, POSHOLD 16, MANUAL 19. In GUIDED a LOCAL_NED velocity
vector and yaw rate are tracked directly in 3D, setpoint groups read as ArduPilot's Copter/Sub
read them (any bit set ignores the whole group). A position mode before navigation is ready is
refused with ACK FAILED and "Mode change failed: GUIDED requires position". With
``arm_requires_position`` False it arms in MANUAL without a position, as ArduSub does. The
pilot-input failsafe (``FS_PILOT_INPUT``, ``vehicle_sim.fs_pilot_input``, 2 = disarm by default
as ArduSub) disarms it 3 s after the last MANUAL_CONTROL or the arming.
``docs/sitl.md`` has the whole behaviour.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.config.sim import VehicleSimConfig
from sim.autopilot.base import Autopilot, RequiresPositionRefusal
from sim.autopilot.guidance import heading_rate, stopping_point, velocity_to_point
from sim.autopilot.messages import (
    BODY_FRAMES,
    FRAME_BODY_NED,
    FRAME_BODY_OFFSET_NED,
    FRAME_LOCAL_NED,
    FRAME_LOCAL_OFFSET_NED,
    MASK_ACC,
    MASK_POS,
    MASK_VEL,
    MASK_YAW,
    MASK_YAW_RATE,
    Msg,
)
from sim.autopilot.params import PARAM_INT8, PARAM_REAL32, ParamTable, ardupilot_ekf_params
from sim.autopilot.state import NavState

SUB_STABILIZE, SUB_ALT_HOLD, SUB_GUIDED, SUB_POSHOLD, SUB_MANUAL = 0, 2, 4, 16, 19
# the guided submodes (ArduSub's names)
SUB_VELOCITY = "velocity"
SUB_POSITION = "position"
SUB_POSVEL = "position_velocity"
SUB_HOLD = "hold"
FS_PILOT_TIMEOUT_S = 3.0  # ArduSub's FS_PILOT_TIMEOUT default


class NedVelocityAutopilot(RequiresPositionRefusal, Autopilot):
    """An ArduSub-like ROV tracking a NED velocity vector and yaw rate (plant ned3d).

    A position mode without a position is refused as ArduSub does: ACK FAILED and
    "Mode change failed: GUIDED requires position".
    """

    modes = {SUB_STABILIZE: "STABILIZE", SUB_ALT_HOLD: "ALT_HOLD", SUB_GUIDED: "GUIDED", SUB_POSHOLD: "POSHOLD", SUB_MANUAL: "MANUAL"}
    position_modes = frozenset({SUB_GUIDED, SUB_POSHOLD})
    autopilot_modes = frozenset({SUB_GUIDED, SUB_POSHOLD})
    initial_mode = SUB_MANUAL

    def __init__(self, cfg: VehicleSimConfig, t0_s: float, signing_required: bool = False) -> None:
        super().__init__(cfg, t0_s, signing_required)
        self.guided_submode = SUB_HOLD
        self._hold = (0.0, 0.0, 0.0)
        self._sp_vel = (0.0, 0.0, 0.0)
        self._sp_pos = (0.0, 0.0, 0.0)
        self._sp_yaw_rate: float | None = 0.0
        self._sp_yaw: float | None = None
        self._sp_t_s = -math.inf
        self._last_pilot_input_s = -math.inf
        self._armed_at_s = -math.inf
        self._was_armed = False
        self._pilot_failsafe = False  # acted on since the last pilot input (ArduSub acts once)

    def _param_table(self) -> ParamTable:
        return {
            "FRAME_CONFIG": (1.0, PARAM_INT8),  # vectored
            "WPNAV_SPEED": (100.0, PARAM_REAL32),  # cm/s
            "FS_PILOT_INPUT": (float(self.cfg.fs_pilot_input), PARAM_INT8),  # 0 off, 1 warn, 2 disarm (default)
            "FS_PILOT_TIMEOUT": (FS_PILOT_TIMEOUT_S, PARAM_REAL32),
            **ardupilot_ekf_params(),
        }

    def _on_pilot_input(self, t_s: float) -> None:
        self._last_pilot_input_s = t_s
        self._pilot_failsafe = False

    def _pilot_input_check(self, t_s: float, out: list[Msg]) -> None:
        """ArduSub's pilot-input failsafe: armed, no MANUAL_CONTROL for FS_PILOT_TIMEOUT (3 s).

        It counts from the last pilot input or the arming, whichever is later; it says "Lost
        manual control" (CRITICAL) once, and with FS_PILOT_INPUT 2 disarms, in every mode,
        GUIDED included: an ROV under a companion computer needs a ground station sending
        MANUAL_CONTROL (a joystick), or the parameter changed.
        """
        if self.armed and not self._was_armed:
            self._armed_at_s = t_s
            self._pilot_failsafe = False
        self._was_armed = self.armed
        action = int(self.params["FS_PILOT_INPUT"][0])
        if action == 0 or not self.armed or self._pilot_failsafe:
            return
        if t_s - max(self._last_pilot_input_s, self._armed_at_s) < self.params["FS_PILOT_TIMEOUT"][0]:
            return
        self._pilot_failsafe = True
        self.counters["failsafes"] += 1
        out.append(self._text(mav.MAV_SEVERITY_CRITICAL, "Lost manual control"))
        if action == 2:
            self.armed = False
            self._was_armed = False

    def _hold_here(self, nav: NavState) -> None:
        self.guided_submode = SUB_HOLD
        self._hold = stopping_point(nav, self.cfg.tau_speed_s)
        self._sp_yaw_rate, self._sp_yaw = 0.0, None

    def _enter_mode(self, mode: int, t_s: float, nav: NavState) -> None:
        self._hold_here(nav)

    def _setpoint(self, msg: Msg, t_s: float, nav: NavState) -> list[Msg]:
        frame = msg.coordinate_frame
        if frame not in (FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED):
            return self._ignore()
        if self.custom_mode != SUB_GUIDED or not self.nav_ready:
            return self._ignore()
        mask = msg.type_mask
        pos_ignore, vel_ignore, acc_ignore = bool(mask & MASK_POS), bool(mask & MASK_VEL), bool(mask & MASK_ACC)
        if not acc_ignore:
            return self._reject("acceleration setpoints not supported")
        if pos_ignore and vel_ignore:  # yaw or yaw rate alone: refused, as Copter does
            return self._reject(None)
        c, s = math.cos(nav.heading_rad), math.sin(nav.heading_rad)
        body = frame in BODY_FRAMES
        yaw_rate = None if mask & MASK_YAW_RATE else msg.yaw_rate
        yaw = None if mask & MASK_YAW else msg.yaw + (nav.heading_rad if body else 0.0)
        if not vel_ignore:
            v = (msg.vx, msg.vy, msg.vz)
            if not all(math.isfinite(x) and abs(x) < 1000.0 for x in v):  # Copter: stop
                self._hold_here(nav)
                self._accept(t_s, kind=SUB_HOLD, frame=frame, type_mask=mask)
                return []
            if body:
                v = (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])
            self._sp_vel = v
        if not pos_ignore:
            p = (msg.x, msg.y, msg.z)
            if not all(math.isfinite(x) for x in p):
                return self._reject("setpoint not finite")
            if frame == FRAME_LOCAL_OFFSET_NED:
                p = (nav.north_m + p[0], nav.east_m + p[1], nav.down_m + p[2])
            elif body:
                p = (nav.north_m + c * p[0] - s * p[1], nav.east_m + s * p[0] + c * p[1], nav.down_m + p[2])
            self._sp_pos = p
        if (yaw_rate is not None and not math.isfinite(yaw_rate)) or (yaw is not None and not math.isfinite(yaw)):
            return self._reject("setpoint not finite")
        self.guided_submode = SUB_VELOCITY if pos_ignore else SUB_POSITION if vel_ignore else SUB_POSVEL
        self._sp_yaw_rate, self._sp_yaw, self._sp_t_s = yaw_rate, yaw, t_s
        vn, ve, vd = self._sp_vel
        self._accept(
            t_s, kind=self.guided_submode, frame=frame, type_mask=mask, vel_n_m_s=vn, vel_e_m_s=ve, vel_d_m_s=vd,
            yaw_rate_rad_s=yaw_rate if yaw_rate is not None else math.nan,
        )  # fmt: skip
        return []

    def _control(self, t_s: float, nav: NavState, out: list[Msg]) -> None:
        self._pilot_input_check(t_s, out)
        a = self.actuation
        cfg = self.cfg
        mode = self.custom_mode
        if not self.armed or mode not in self.position_modes:
            a.zero()  # MANUAL/STABILIZE/ALT_HOLD without pilot input, or disarmed
            return
        sub = self.guided_submode if mode == SUB_GUIDED else SUB_HOLD
        if sub in (SUB_VELOCITY, SUB_POSVEL) and t_s - self._sp_t_s > cfg.guided_timeout_s:
            self.counters["guided_timeouts"] += 1  # silent, as Copter/Sub
            self._hold_here(nav)
            sub = SUB_HOLD
        vmax, wmax = cfg.speed_max_m_s, cfg.vertical_speed_max_m_s
        if sub == SUB_VELOCITY:
            a.vel_n_m_s, a.vel_e_m_s, a.vel_d_m_s = self._sp_vel
        elif sub == SUB_POSVEL:
            vn, ve, vd = velocity_to_point(nav, self._sp_pos, vmax, wmax)
            a.vel_n_m_s, a.vel_e_m_s, a.vel_d_m_s = self._sp_vel[0] + vn, self._sp_vel[1] + ve, self._sp_vel[2] + vd
        else:
            a.vel_n_m_s, a.vel_e_m_s, a.vel_d_m_s = velocity_to_point(
                nav, self._sp_pos if sub == SUB_POSITION else self._hold, vmax, wmax
            )
        if self._sp_yaw_rate is not None and sub != SUB_HOLD:
            a.yaw_rate_rad_s = self._sp_yaw_rate
        elif self._sp_yaw is not None and sub != SUB_HOLD:
            a.yaw_rate_rad_s = heading_rate(nav.heading_rad, self._sp_yaw, cfg.yaw_rate_max_rad_s)
        else:
            a.yaw_rate_rad_s = 0.0
