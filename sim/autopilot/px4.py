"""PX4: a boat (or a rover, plants ``unicycle`` and ``ackermann``) and a quadrotor (plant ``multicopter``).

OFFBOARD (custom_mode 6 << 16) is accepted only after a setpoint stream of
``px4_offboard_min_stream_s``; COM_OF_LOSS_T without a setpoint in OFFBOARD -> the failsafe
to HOLD; so does the loss of its position with the GPS (:mod:`sim.autopilot.ekf`), and the
mode it intends (CURRENT_MODE.intended_custom_mode, the last mode a command selected) stays
OFFBOARD through either. The boat reads frames LOCAL_NED (a true NED velocity vector: it tracks its course and
magnitude) and BODY_NED (vx forward, yaw_rate); the quadrotor reads the setpoint fields one by
one as PX4's trajectory setpoint (an ignored field is uncontrolled) and flies it with PX4's
PositionControl (:mod:`sim.autopilot.multicopter`). A position mode before navigation is ready
is TEMPORARILY_REJECTED. ``docs/sitl.md`` has the whole behaviour.
"""

from __future__ import annotations

import math
import struct

from pymavlink.dialects.v20 import ardupilotmega as mav
from pymavlink.dialects.v20 import development as mav_development

from rmpf_link.config.sim import VehicleSimConfig
from sim.autopilot.base import Autopilot
from sim.autopilot.guidance import body_to_ned, drive_to_point, heading_rate, stopping_point
from sim.autopilot.ekf import FAILSAFE
from sim.autopilot.messages import (
    FRAME_BODY_NED,
    FRAME_LOCAL_NED,
    MASK_ACC,
    MASK_FORCE,
    MASK_YAW,
    MASK_YAW_RATE,
    MSG_CURRENT_MODE,
    Msg,
    version_word,
)
from sim.autopilot.multicopter import NAN3, Px4PositionControl, px4_yaw_rate
from sim.autopilot.params import PARAM_INT32, PARAM_REAL32, ParamTable
from sim.autopilot.state import NavState

# PX4 custom_mode = main_mode << 16 | sub_mode << 24
PX4_MANUAL = 1 << 16
PX4_POSCTL = 3 << 16
PX4_OFFBOARD = 6 << 16
PX4_HOLD = (4 << 16) | (3 << 24)  # AUTO / LOITER


def bytewise_float(value: int) -> float:
    """An integer parameter as PX4 sends it in PARAM_VALUE (PARAM_ENCODE_BYTEWISE): its int32 bytes read as a float32."""
    return struct.unpack("<f", struct.pack("<i", value))[0]


def bytewise_int(wire_value: float) -> int:
    """The inverse of :func:`bytewise_float`: the integer a PARAM_SET from a PX4 ground station carries."""
    return struct.unpack("<i", struct.pack("<f", wire_value))[0]


class Px4Common(Autopilot):
    """PX4's modes, the OFFBOARD stream rule and the COM_OF_LOSS_T failsafe; subclasses read setpoints and control.

    OFFBOARD is accepted only while a setpoint stream is live and has lasted
    ``px4_offboard_min_stream_s``; a stream lost for ``px4_offboard_loss_timeout_s`` in OFFBOARD
    switches to HOLD, and so does a position lost with the GPS (in OFFBOARD or POSCTL). A failsafe
    leaves :attr:`intended_mode` (what a command selected last) as it was: CURRENT_MODE reports
    both, and the failsafe's mode stays until a command selects another (the GPS back does not
    end it). Integer parameters go out byte-wise, as PX4 sends them. MAV_CMD_INJECT_FAILURE (GPS
    off or ok) switches the GPS when SYS_FAILURE_EN is 1, as PX4's failure injection.
    """

    mav_autopilot = mav.MAV_AUTOPILOT_PX4
    extra_streams = frozenset({MSG_CURRENT_MODE})
    modes = {PX4_MANUAL: "MANUAL", PX4_POSCTL: "POSCTL", PX4_OFFBOARD: "OFFBOARD", PX4_HOLD: "HOLD"}
    position_modes = frozenset({PX4_POSCTL, PX4_OFFBOARD, PX4_HOLD})
    autopilot_modes = frozenset({PX4_OFFBOARD, PX4_HOLD})
    initial_mode = PX4_MANUAL
    sw_version = version_word(1, 15, 0)
    param_encoding = mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE

    def __init__(self, cfg: VehicleSimConfig, t0_s: float, signing_required: bool = False) -> None:
        super().__init__(cfg, t0_s, signing_required)
        self._stream_start_s = -math.inf
        self._stream_last_s = -math.inf
        self.intended_mode = self.custom_mode
        self._builders[MSG_CURRENT_MODE] = self._current_mode

    def _param_table(self) -> ParamTable:
        return {
            "COM_OF_LOSS_T": (self.cfg.px4_offboard_loss_timeout_s, PARAM_REAL32),
            "MAV_TYPE": (float(self.mav_type), PARAM_INT32),
            "SYS_FAILURE_EN": (0.0, PARAM_INT32),
        }

    def _current_mode(self, t_s: float, nav: NavState) -> Msg:
        """CURRENT_MODE (PX4 v1.15): the mode, and the one the user intends (no standard mode)."""
        return self._stamp(mav_development.MAVLink_current_mode_message(0, self.custom_mode, self.intended_mode))

    def _set_mode_custom(self, base_mode: int, custom_mode: int, t_s: float, nav: NavState) -> tuple[int, list[Msg]]:
        result, texts = super()._set_mode_custom(base_mode, custom_mode, t_s, nav)
        if result == mav.MAV_RESULT_ACCEPTED:
            self.intended_mode = custom_mode
        return result, texts

    def _on_ekf(self, event: str, t_s: float, nav: NavState, out: list[Msg]) -> None:
        """PX4 without a local position: OFFBOARD and POSCTL fail over to HOLD (the intended mode kept); no EKF texts."""
        if event == FAILSAFE and self.custom_mode in (PX4_OFFBOARD, PX4_POSCTL):
            self.counters["ekf_failsafes"] += 1
            self.counters["failsafes"] += 1
            out.append(self._text(mav.MAV_SEVERITY_CRITICAL, "Failsafe: no local position, switching to Hold"))
            self._change_mode(PX4_HOLD, t_s, nav)

    def _dialect_command(self, cmd: int, p: tuple[float, ...], t_s: float) -> tuple[int, list[Msg]]:
        """MAV_CMD_INJECT_FAILURE: the GPS off (FAILURE_TYPE_OFF) or back (FAILURE_TYPE_OK), if SYS_FAILURE_EN is 1."""
        if cmd != mav.MAV_CMD_INJECT_FAILURE:
            return mav.MAV_RESULT_UNSUPPORTED, []
        if int(self.params["SYS_FAILURE_EN"][0]) != 1:
            return mav.MAV_RESULT_DENIED, [self._text(mav.MAV_SEVERITY_WARNING, "Failure injection disabled")]
        kind = int(p[1])
        if int(p[0]) != mav.FAILURE_UNIT_SENSOR_GPS or kind not in (mav.FAILURE_TYPE_OK, mav.FAILURE_TYPE_OFF):
            return mav.MAV_RESULT_UNSUPPORTED, []
        self.set_gps(kind == mav.FAILURE_TYPE_OK, t_s)
        return mav.MAV_RESULT_ACCEPTED, []

    def _param_wire_value(self, value: float, param_type: int) -> float:
        return value if param_type == PARAM_REAL32 else bytewise_float(int(value))

    def _param_from_wire(self, wire_value: float, param_type: int) -> float:
        return wire_value if param_type == PARAM_REAL32 else float(bytewise_int(wire_value))

    def _do_set_mode_params(self, p: tuple[float, ...]) -> tuple[int, int]:
        return int(p[0]), (int(p[1]) << 16) | (int(p[2]) << 24)

    def _arm_refusal(self) -> tuple[int, str]:
        return mav.MAV_RESULT_TEMPORARILY_REJECTED, "Arming denied: no valid position estimate"

    def stream_ok(self, t_s: float) -> bool:
        """A setpoint stream is live and has lasted ``px4_offboard_min_stream_s``."""
        return (
            t_s - self._stream_last_s <= self.cfg.px4_offboard_loss_timeout_s
            and self._stream_last_s - self._stream_start_s >= self.cfg.px4_offboard_min_stream_s
        )

    def _mode_available(self, mode: int, t_s: float) -> bool:
        return super()._mode_available(mode, t_s) and (mode != PX4_OFFBOARD or self.stream_ok(t_s))

    def _mode_refusal(self, mode: int) -> tuple[int, list[Msg]]:
        name = self.modes[mode].capitalize()
        return mav.MAV_RESULT_TEMPORARILY_REJECTED, [
            self._text(mav.MAV_SEVERITY_CRITICAL, f"Switching to {name} is currently not available")
        ]

    def _stream_received(self, t_s: float) -> None:
        """A valid setpoint arrived: it starts a new stream after a gap longer than COM_OF_LOSS_T."""
        if t_s - self._stream_last_s > self.cfg.px4_offboard_loss_timeout_s:
            self._stream_start_s = t_s
        self._stream_last_s = t_s

    def _offboard_loss(self, t_s: float, nav: NavState, out: list[Msg]) -> int:
        """The COM_OF_LOSS_T failsafe (OFFBOARD -> HOLD, with PX4's STATUSTEXT); returns the mode now."""
        if self.custom_mode == PX4_OFFBOARD and t_s - self._stream_last_s > self.cfg.px4_offboard_loss_timeout_s:
            self.counters["failsafes"] += 1
            out.append(self._text(mav.MAV_SEVERITY_CRITICAL, "Failsafe: no offboard signal, switching to Hold"))
            self._change_mode(PX4_HOLD, t_s, nav)
        return self.custom_mode


class Px4Autopilot(Px4Common):
    """PX4 boat (or differential rover, plant ``unicycle``) in OFFBOARD."""

    def __init__(self, cfg: VehicleSimConfig, t0_s: float, signing_required: bool = False) -> None:
        super().__init__(cfg, t0_s, signing_required)
        self._sp_kind = ""  # "course" (LOCAL_NED velocity), "body" (BODY_NED), "position"
        self._sp = (0.0, 0.0)  # course: (vn, ve); body: (speed, yaw rate); position: (north, east)

    def _enter_mode(self, mode: int, t_s: float, nav: NavState) -> None:
        if mode in (PX4_HOLD, PX4_POSCTL):
            self.keeper.reset_at_stopping_point(nav, self.cfg.tau_speed_s)

    def _setpoint(self, msg: Msg, t_s: float, nav: NavState) -> list[Msg]:
        frame = msg.coordinate_frame
        if frame not in (FRAME_LOCAL_NED, FRAME_BODY_NED):
            return self._ignore()
        mask = msg.type_mask
        has_vel = not mask & 0x018 and math.isfinite(msg.vx) and math.isfinite(msg.vy)
        has_pos = not mask & 0x003 and math.isfinite(msg.x) and math.isfinite(msg.y)
        has_rate = not mask & MASK_YAW_RATE and math.isfinite(msg.yaw_rate)
        if has_vel and frame == FRAME_LOCAL_NED:
            kind, sp = "course", (msg.vx, msg.vy)
        elif has_vel:
            kind, sp = "body", (msg.vx, msg.yaw_rate if has_rate else 0.0)
        elif has_pos and frame == FRAME_LOCAL_NED:
            kind, sp = "position", (msg.x, msg.y)
        elif has_pos:
            c, s = math.cos(nav.heading_rad), math.sin(nav.heading_rad)
            kind, sp = "position", (nav.north_m + c * msg.x - s * msg.y, nav.east_m + s * msg.x + c * msg.y)
        else:
            return self._reject(None)
        self._stream_received(t_s)
        self._sp_kind, self._sp = kind, sp
        self._accept(t_s, kind=kind, frame=frame, type_mask=mask, a=sp[0], b=sp[1])
        return []

    def _control(self, t_s: float, nav: NavState, out: list[Msg]) -> None:
        a = self.actuation
        cfg = self.cfg
        mode = self._offboard_loss(t_s, nav, out)
        if not self.armed:
            a.speed_m_s = a.yaw_rate_rad_s = 0.0
        elif mode == PX4_OFFBOARD:
            kind, (u, w) = self._sp_kind, self._sp
            if kind == "course":
                speed = min(math.hypot(u, w), cfg.speed_max_m_s)
                a.speed_m_s = speed
                a.yaw_rate_rad_s = heading_rate(nav.heading_rad, math.atan2(w, u), cfg.yaw_rate_max_rad_s) if speed > 1e-3 else 0.0
            elif kind == "body":
                a.speed_m_s, a.yaw_rate_rad_s = u, w
            else:
                speed, rate, dist = drive_to_point(nav, u, w, cfg.speed_max_m_s, cfg.yaw_rate_max_rad_s)
                a.speed_m_s, a.yaw_rate_rad_s = (0.0, 0.0) if dist <= cfg.loiter_radius_m else (speed, rate)
        elif mode in (PX4_HOLD, PX4_POSCTL):
            a.speed_m_s, a.yaw_rate_rad_s = self.keeper.command(nav, cfg.speed_max_m_s, cfg.yaw_rate_max_rad_s)
        else:
            a.speed_m_s = a.yaw_rate_rad_s = 0.0


def _field(mask: int, bit: int, value: float) -> float:
    """A setpoint field as PX4 reads it: NaN (uncontrolled) when its ignore bit is set or it is not finite."""
    return value if not mask & bit and math.isfinite(value) else math.nan


class Px4MulticopterAutopilot(Px4Common):
    """PX4 quadrotor (plant ``multicopter``: thrust, tilt and drag) flown by PX4's PositionControl.

    In OFFBOARD, SET_POSITION_TARGET_LOCAL_NED is read field by field as PX4's trajectory
    setpoint: a field whose ignore bit is set (or that is not finite) is NaN, uncontrolled; the
    acceleration is a feed-forward (not with the force bit). :class:`Px4PositionControl` flies
    it: a position adds MPC_XY_P / MPC_Z_P times its error to the velocity on its axis only, the
    velocity PID does the rest. So type_mask 1475 (z position, velocity, yaw rate) holds the
    height but corrects no horizontal position (drag makes it fly slower than asked), 1472
    (x, y, z, velocity, yaw rate) does; with z ignored (1479) and vz = 0 a vertical drift the
    velocity estimate misses (``current_ned_m_s``'s third value) moves the height, as on a real
    PX4 v1.15 SIH quadrotor. An axis with no position, velocity or acceleration is refused.
    BODY_NED rotates the velocity, and the horizontal position as an offset from the vehicle, by
    the heading; z is the local NED z in both frames. The heading: a NaN yaw is the current one
    (the yaw rate, or 0, is then a pure feed-forward), else it is steered to with the rate as
    feed-forward. HOLD and POSCTL (no sticks) hold the 3D stopping point; MANUAL without sticks
    and disarmed: no thrust beyond hover, the loops reset.
    """

    def __init__(self, cfg: VehicleSimConfig, t0_s: float, signing_required: bool = False) -> None:
        super().__init__(cfg, t0_s, signing_required)
        self._sp_pos = self._sp_vel = self._sp_acc = NAN3
        self._sp_yaw = self._sp_yaw_rate = math.nan
        self.hold_ned_m = (0.0, 0.0, 0.0)  # the HOLD / POSCTL target
        self.position_control = Px4PositionControl(cfg.speed_max_m_s, cfg.vertical_speed_max_m_s)
        self._last_control_s: float | None = None

    def _enter_mode(self, mode: int, t_s: float, nav: NavState) -> None:
        if mode in (PX4_HOLD, PX4_POSCTL):
            self.hold_ned_m = stopping_point(nav, self.cfg.tau_speed_s)

    def _setpoint(self, msg: Msg, t_s: float, nav: NavState) -> list[Msg]:
        frame = msg.coordinate_frame
        if frame not in (FRAME_LOCAL_NED, FRAME_BODY_NED):
            return self._ignore()
        mask = msg.type_mask
        x, y, z = _field(mask, 0x001, msg.x), _field(mask, 0x002, msg.y), _field(mask, 0x004, msg.z)
        vn, ve, vd = _field(mask, 0x008, msg.vx), _field(mask, 0x010, msg.vy), _field(mask, 0x020, msg.vz)
        acc_mask = mask | (MASK_ACC if mask & MASK_FORCE else 0)
        an, ae, ad = _field(acc_mask, 0x040, msg.afx), _field(acc_mask, 0x080, msg.afy), _field(acc_mask, 0x100, msg.afz)
        if frame == FRAME_BODY_NED:
            psi = nav.heading_rad
            dn, de = body_to_ned(psi, x, y)
            x, y = nav.north_m + dn, nav.east_m + de
            vn, ve = body_to_ned(psi, vn, ve)
            an, ae = body_to_ned(psi, an, ae)
        pos, vel, acc = (x, y, z), (vn, ve, vd), (an, ae, ad)
        if any(math.isnan(p) and math.isnan(v) and math.isnan(a) for p, v, a in zip(pos, vel, acc)):
            return self._reject(None)  # an uncontrolled axis: PX4 refuses such a setpoint
        self._stream_received(t_s)
        self._sp_pos, self._sp_vel, self._sp_acc = pos, vel, acc
        self._sp_yaw, self._sp_yaw_rate = _field(mask, MASK_YAW, msg.yaw), _field(mask, MASK_YAW_RATE, msg.yaw_rate)
        self._accept(
            t_s, kind="trajectory", frame=frame, type_mask=mask, north_m=x, east_m=y, down_m=z,
            vel_n_m_s=vn, vel_e_m_s=ve, vel_d_m_s=vd, yaw_rad=self._sp_yaw, yaw_rate_rad_s=self._sp_yaw_rate,
        )  # fmt: skip
        return []

    def _control(self, t_s: float, nav: NavState, out: list[Msg]) -> None:
        a = self.actuation
        mode = self._offboard_loss(t_s, nav, out)
        dt = 0.0 if self._last_control_s is None else t_s - self._last_control_s
        self._last_control_s = t_s
        pc = self.position_control
        if not self.armed or mode == PX4_MANUAL:
            a.zero()
            pc.reset()
            return
        if mode == PX4_OFFBOARD:
            pos, vel, acc, yaw, rate = self._sp_pos, self._sp_vel, self._sp_acc, self._sp_yaw, self._sp_yaw_rate
        else:  # HOLD, POSCTL
            pos, vel, acc, yaw, rate = self.hold_ned_m, NAN3, NAN3, math.nan, math.nan
        here, vel_now = (nav.north_m, nav.east_m, nav.down_m), (nav.vel_n_m_s, nav.vel_e_m_s, nav.vel_d_m_s)
        a.acc_n_m_s2, a.acc_e_m_s2, a.acc_d_m_s2 = pc.update(pos, vel, acc, here, vel_now, dt)
        a.yaw_rate_rad_s = px4_yaw_rate(yaw, rate, nav.heading_rad)
