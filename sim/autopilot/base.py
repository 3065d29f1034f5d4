"""The dialect-independent autopilot: message handling, commands, arming, modes, the EKF failsafe.

:class:`Autopilot` answers what every dialect answers alike (``docs/sitl.md``, "What it
emulates"), with the parameter protocol (:mod:`sim.autopilot.params`) and the telemetry streams'
schedule (:mod:`sim.autopilot.streams`) mixed in; a dialect (:mod:`sim.autopilot.rover`, :mod:`sim.autopilot.px4`,
:mod:`sim.autopilot.sub`) defines its modes, how it reads setpoints and how it controls the plant.
"""

from __future__ import annotations

import math
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.config.sim import VehicleSimConfig
from rmpf_link.model.geodesy import GeoOrigin
from sim.autopilot.ekf import CLEARED, FAILSAFE, USING_GPS, Ekf
from sim.autopilot.guidance import StationKeeper
from sim.autopilot.messages import (
    MSG_ATTITUDE,
    MSG_AUTOPILOT_VERSION,
    MSG_EKF_STATUS_REPORT,
    MSG_GLOBAL_POSITION_INT,
    MSG_GPS_GLOBAL_ORIGIN,
    MSG_HEARTBEAT,
    MSG_HOME_POSITION,
    MSG_LOCAL_POSITION_NED,
    MSG_SYS_STATUS,
    MSG_VFR_HUD,
    Msg,
    version_word,
)
from sim.autopilot.params import ParameterProtocol, ParamTable
from sim.autopilot.state import Actuation, NavState
from sim.autopilot.streams import StreamSchedule

FORCE_ARM_MAGIC = 21196.0
USING_GPS_TEXT = "EKF3 IMU0 is using GPS"
EKF_WARNING_PERIOD_S = 30.0  # ArduPilot's EKF_CHECK_WARNING_TIME: "EKF variance" at most this often

# HEARTBEAT type by plant: the unicycle is a skid-steer rover (it pivots), the ackermann a car-like
# rover (front-wheel steering), the boat steers with a rudder
MAV_TYPE_OF_PLANT = {
    "boat": mav.MAV_TYPE_SURFACE_BOAT,
    "unicycle": mav.MAV_TYPE_GROUND_ROVER,
    "ackermann": mav.MAV_TYPE_GROUND_ROVER,
    "ned3d": mav.MAV_TYPE_SUBMARINE,
    "multicopter": mav.MAV_TYPE_QUADROTOR,
}


def is_signed_frame(raw: bytes | bytearray) -> bool:
    """True if a raw MAVLink 2 frame carries a signature (incompat flag bit 0)."""
    return len(raw) > 2 and raw[0] == 0xFD and bool(raw[2] & mav.MAVLINK_IFLAG_SIGNED)


class Autopilot(ParameterProtocol, StreamSchedule):
    """Dialect-independent behaviour; subclasses define modes, setpoints and control.

    Public: :meth:`handle` (one incoming message -> replies), :meth:`update` (every control
    step: events, timeouts, the plant command in :attr:`actuation`), :meth:`telemetry`
    (when ``t_s >= next_telemetry_s``: the streams due), and the state ``armed``,
    ``custom_mode``, ``mode_name``, ``mav_type``, ``params``, ``counters``, ``last_setpoint``.
    """

    mav_autopilot = mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    extra_streams: frozenset[int] = frozenset({MSG_EKF_STATUS_REPORT})  # the dialect's own streams (at the SYS_STATUS rate)
    modes: dict[int, str] = {}
    position_modes: frozenset[int] = frozenset()
    autopilot_modes: frozenset[int] = frozenset()  # reported with MAV_MODE_FLAG_GUIDED_ENABLED
    initial_mode = 0
    sw_version = version_word(4, 7, 0)
    param_encoding = mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST  # integer values sent as floats

    def __init__(self, cfg: VehicleSimConfig, t0_s: float, signing_required: bool = False) -> None:
        self.cfg = cfg
        self.t_boot_s = t0_s
        self.sysid = cfg.system_id
        self.compid = cfg.component_id
        self.signing_required = signing_required
        self.origin = GeoOrigin(cfg.home_lat_deg, cfg.home_lon_deg, cfg.home_alt_m)
        self.origin_int = (int(round(cfg.home_lat_deg * 1e7)), int(round(cfg.home_lon_deg * 1e7)), int(round(cfg.home_alt_m * 1000)))
        self.mav_type = MAV_TYPE_OF_PLANT[cfg.plant]
        self.params: ParamTable = self._param_table()
        self._param_names = list(self.params)
        self._param_index = {name: i for i, name in enumerate(self._param_names)}
        self.armed = False
        self.custom_mode = self.initial_mode
        self.nav_ready = cfg.nav_ready_s <= 0.0
        self._nav_announced = False
        self.ekf = Ekf(cfg.ekf_failsafe_delay_s)  # the GPS and what the navigation filter makes of it
        self._ekf_warned_s = -math.inf
        self.actuation = Actuation()
        self.keeper = StationKeeper(cfg.loiter_radius_m)
        self.last_setpoint: dict[str, float | int | str] | None = None  # the last accepted setpoint, as read
        self.counters = {
            "rx_messages": 0,
            "rx_commands": 0,
            "rx_setpoints": 0,
            "setpoints_accepted": 0,
            "setpoints_ignored": 0,
            "setpoints_rejected": 0,
            "rejected_unsigned": 0,
            "rejected_bad_signature": 0,
            "rx_bad_data": 0,
            "guided_timeouts": 0,
            "failsafes": 0,
            "ekf_failsafes": 0,
            "param_requests": 0,
            "param_sets": 0,
            "rx_manual_control": 0,
        }
        self._interval_s: dict[int, float] = {}
        self._next_s: dict[int, float] = {}
        defaults = {
            MSG_HEARTBEAT: cfg.heartbeat_rate_hz,
            MSG_SYS_STATUS: cfg.sys_status_rate_hz,
            MSG_GLOBAL_POSITION_INT: cfg.position_rate_hz,
            MSG_LOCAL_POSITION_NED: cfg.position_rate_hz,
            MSG_ATTITUDE: cfg.attitude_rate_hz,
            MSG_VFR_HUD: cfg.vfr_hud_rate_hz,
            **{msg_id: cfg.sys_status_rate_hz for msg_id in self.extra_streams},
        }
        self._default_rate_hz = defaults
        for msg_id, rate in defaults.items():
            self._set_rate(msg_id, rate, t0_s)
        self._builders: dict[int, Callable[[float, NavState], Msg | None]] = {
            MSG_HEARTBEAT: self._heartbeat,
            MSG_SYS_STATUS: self._sys_status,
            MSG_ATTITUDE: self._attitude,
            MSG_LOCAL_POSITION_NED: self._local_position,
            MSG_GLOBAL_POSITION_INT: self._global_position,
            MSG_GPS_GLOBAL_ORIGIN: self._gps_origin,
            MSG_VFR_HUD: self._vfr_hud,
            MSG_HOME_POSITION: self._home_position,
            MSG_AUTOPILOT_VERSION: self._autopilot_version,
            MSG_EKF_STATUS_REPORT: self._ekf_status_report,
        }

    # ------------------------------------------------------------------ public

    @property
    def mode_name(self) -> str:
        return self.modes.get(self.custom_mode, str(self.custom_mode))

    def handle(self, msg: Msg, t_s: float, nav: NavState) -> list[Msg]:
        """Process one received message; returns the replies (acks, texts, requested messages)."""
        c = self.counters
        c["rx_messages"] += 1
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            reason = str(getattr(msg, "reason", ""))
            if "signature" in reason:
                c["rejected_bad_signature" if is_signed_frame(msg.data) else "rejected_unsigned"] += 1
            else:
                c["rx_bad_data"] += 1
            return []
        if self.signing_required and not msg.get_signed():
            c["rejected_unsigned"] += 1
            return []
        if mtype == "COMMAND_LONG":
            if not self._for_me(msg.target_system, msg.target_component):
                return []
            c["rx_commands"] += 1
            p = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
            return self._command(msg.command, p, msg, t_s, nav)
        if mtype == "COMMAND_INT":
            if not self._for_me(msg.target_system, msg.target_component):
                return []
            c["rx_commands"] += 1
            p = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
            return self._command(msg.command, p, msg, t_s, nav)
        if mtype == "SET_POSITION_TARGET_LOCAL_NED":
            if not self._for_me(msg.target_system, msg.target_component):
                return []
            c["rx_setpoints"] += 1
            return self._setpoint(msg, t_s, nav)
        if mtype == "SET_MODE":
            if msg.target_system not in (0, self.sysid):
                return []
            c["rx_commands"] += 1
            out = [self._ack(mav.MAVLINK_MSG_ID_SET_MODE, 0, msg)]
            result, texts = self._set_mode_custom(msg.base_mode, msg.custom_mode, t_s, nav)
            out[0].result = result
            return out + texts
        if mtype == "REQUEST_DATA_STREAM":
            if self._for_me(msg.target_system, msg.target_component):
                self._request_data_stream(msg.req_stream_id, msg.req_message_rate, msg.start_stop, t_s)
            return []
        if mtype == "PARAM_REQUEST_READ":
            if not self._for_me(msg.target_system, msg.target_component):
                return []
            c["param_requests"] += 1
            index = msg.param_index if msg.param_index >= 0 else self._param_index.get(msg.param_id, -1)
            return [self._param_value(index)] if 0 <= index < len(self._param_names) else []  # unknown: no reply
        if mtype == "PARAM_REQUEST_LIST":
            if not self._for_me(msg.target_system, msg.target_component):
                return []
            c["param_requests"] += 1
            return [self._param_value(i) for i in range(len(self._param_names))]
        if mtype == "PARAM_SET":
            if not self._for_me(msg.target_system, msg.target_component):
                return []
            return self._param_set(str(msg.param_id), float(msg.param_value), t_s)
        if mtype == "MANUAL_CONTROL":
            if msg.target in (0, self.sysid):
                c["rx_manual_control"] += 1
                self._on_pilot_input(t_s)
            return []
        return []

    def _on_pilot_input(self, t_s: float) -> None:
        """A pilot's MANUAL_CONTROL arrived (ArduSub's pilot-input failsafe listens for it)."""

    def update(self, t_s: float, nav: NavState) -> list[Msg]:
        """One control step at ``t_s``: navigation start-up events, timeouts, failsafes; sets :attr:`actuation`."""
        out: list[Msg] = []
        if not self._nav_announced:
            if not self.nav_ready and t_s - self.t_boot_s >= self.cfg.nav_ready_s:
                self.nav_ready = True
            if self.nav_ready:
                self._nav_announced = True
                out.append(self._text(mav.MAV_SEVERITY_INFO, USING_GPS_TEXT))
                out.append(self._gps_origin(t_s, nav))
                out.append(self._home_position(t_s, nav))
        if self.nav_ready:
            for event in self.ekf.step(t_s, self.armed and self._ekf_check_enabled()):
                self._on_ekf(event, t_s, nav, out)
        self._control(t_s, nav, out)
        return out

    def _ekf_check_enabled(self) -> bool:
        """ArduPilot runs its EKF check unless FS_EKF_THRESH <= 0 (which also clears the failsafe)."""
        return "FS_EKF_THRESH" not in self.params or self.params["FS_EKF_THRESH"][0] > 0.0

    def _on_ekf(self, event: str, t_s: float, nav: NavState, out: list[Msg]) -> None:
        """ArduPilot's EKF failsafe (Rover's ekf_check.cpp): its texts, and the dialect's action (``_ekf_failsafe_mode``).

        The failsafe says "EKF variance" (at most every 30 s) and "EKF failsafe!" (CRITICAL), and
        switches to the failsafe's mode if the dialect has one; the vehicle stays armed. Cleared:
        "EKF failsafe cleared" (CRITICAL), the mode stays. The GPS fused again: "EKF3 IMU0 is using GPS".
        """
        if event == FAILSAFE:
            self.counters["ekf_failsafes"] += 1
            if t_s - self._ekf_warned_s > EKF_WARNING_PERIOD_S:
                self._ekf_warned_s = t_s
                out.append(self._text(mav.MAV_SEVERITY_CRITICAL, "EKF variance"))
            out.append(self._text(mav.MAV_SEVERITY_CRITICAL, "EKF failsafe!"))
            mode = self._ekf_failsafe_mode()
            if mode is not None:
                self.counters["failsafes"] += 1
                self._change_mode(mode, t_s, nav)
        elif event == CLEARED:
            out.append(self._text(mav.MAV_SEVERITY_CRITICAL, "EKF failsafe cleared"))
        elif event == USING_GPS:
            out.append(self._text(mav.MAV_SEVERITY_INFO, USING_GPS_TEXT))

    def _ekf_failsafe_mode(self) -> int | None:
        """The mode the EKF failsafe switches to now, or None (no action: the mode stays)."""
        return None

    # ------------------------------------------------------------------ dialect hooks

    def _setpoint(self, msg: Msg, t_s: float, nav: NavState) -> list[Msg]:
        raise NotImplementedError

    def _control(self, t_s: float, nav: NavState, out: list[Msg]) -> None:
        raise NotImplementedError

    def _enter_mode(self, mode: int, t_s: float, nav: NavState) -> None:
        """Initialise the new mode's guidance (station-keeping targets and the like)."""

    def _param_table(self) -> ParamTable:
        """The parameters PARAM_REQUEST_READ/LIST answer with (read-only)."""
        raise NotImplementedError

    def _mode_available(self, mode: int, t_s: float) -> bool:
        """A position mode needs navigation ready, ``guided_ready_s`` since boot and a position (not lost with the GPS)."""
        if mode not in self.position_modes:
            return True
        return self.nav_ready and t_s - self.t_boot_s >= self.cfg.guided_ready_s and self.ekf.position_ok

    def _mode_refusal(self, mode: int) -> tuple[int, list[Msg]]:
        """ArduPilot Rover's quirk: ACK 0 even though the mode change failed, and a STATUSTEXT."""
        return mav.MAV_RESULT_ACCEPTED, [self._text(mav.MAV_SEVERITY_WARNING, "Flight mode change failed")]

    def _set_mode_custom(self, base_mode: int, custom_mode: int, t_s: float, nav: NavState) -> tuple[int, list[Msg]]:
        """ACK result and texts for a mode change request."""
        if not int(base_mode) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED or custom_mode not in self.modes:
            return mav.MAV_RESULT_FAILED, []
        if not self._mode_available(custom_mode, t_s):
            return self._mode_refusal(custom_mode)
        self._change_mode(custom_mode, t_s, nav)
        return mav.MAV_RESULT_ACCEPTED, []

    def _do_set_mode_params(self, p: tuple[float, ...]) -> tuple[int, int]:
        """(base_mode, custom_mode) from MAV_CMD_DO_SET_MODE's params."""
        return int(p[0]), int(p[1])

    def _arm_refusal(self) -> tuple[int, str]:
        return mav.MAV_RESULT_FAILED, "PreArm: AHRS: waiting for home"

    # ------------------------------------------------------------------ common machinery

    def _change_mode(self, mode: int, t_s: float, nav: NavState) -> None:
        self.custom_mode = mode
        self._enter_mode(mode, t_s, nav)

    def _for_me(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, self.sysid) and target_component in (0, self.compid)
    def _command(self, cmd: int, p: tuple[float, ...], req: Msg, t_s: float, nav: NavState) -> list[Msg]:
        extra: list[Msg] = []
        if cmd == mav.MAV_CMD_DO_SET_MODE:
            base, custom = self._do_set_mode_params(p)
            result, extra = self._set_mode_custom(base, custom, t_s, nav)
        elif cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            result, extra = self._arm_disarm(p[0], p[1], t_s, nav)
        elif cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_message_interval(int(p[0]), p[1], t_s)
        elif cmd == mav.MAV_CMD_GET_MESSAGE_INTERVAL:
            msg_id = int(p[0])
            iv = self._interval_s.get(msg_id, 0.0)
            interval_us = int(round(iv * 1e6)) if iv > 0 else -1
            result, extra = mav.MAV_RESULT_ACCEPTED, [self._stamp(mav.MAVLink_message_interval_message(msg_id, interval_us))]
        elif cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            result, extra = self._request_message(int(p[0]), t_s, nav)
        elif cmd == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            if int(p[0]) == 1:
                result, extra = mav.MAV_RESULT_ACCEPTED, [self._autopilot_version(t_s, nav)]
            else:
                result = mav.MAV_RESULT_ACCEPTED
        else:
            result, extra = self._dialect_command(cmd, p, t_s)
        return [self._ack(cmd, result, req)] + extra

    def _dialect_command(self, cmd: int, p: tuple[float, ...], t_s: float) -> tuple[int, list[Msg]]:
        """A command only this dialect knows (ACK result, replies); the others are UNSUPPORTED."""
        return mav.MAV_RESULT_UNSUPPORTED, []

    def _arm_disarm(self, p1: float, p2: float, t_s: float, nav: NavState) -> tuple[int, list[Msg]]:
        if p1 == 0.0:
            self.armed = False
            return mav.MAV_RESULT_ACCEPTED, []
        if p1 != 1.0:
            return mav.MAV_RESULT_DENIED, []
        # without arm_requires_position it arms before navigation is ready, as ArduSub in MANUAL
        # (the position modes need navigation, so they cannot be the mode then)
        if self.cfg.arm_requires_position and not self.nav_ready and p2 != FORCE_ARM_MAGIC:
            result, text = self._arm_refusal()
            return result, [self._text(mav.MAV_SEVERITY_CRITICAL, text)]
        if not self.armed:
            self.armed = True
            self._enter_mode(self.custom_mode, t_s, nav)  # targets start where the vehicle is when armed
        return mav.MAV_RESULT_ACCEPTED, []

    def _accept(self, t_s: float, **fields: float | int | str) -> None:
        self.counters["setpoints_accepted"] += 1
        fields["t_s"] = t_s
        self.last_setpoint = fields

    def _ignore(self) -> list[Msg]:
        self.counters["setpoints_ignored"] += 1
        return []

    def _reject(self, text: str | None) -> list[Msg]:
        self.counters["setpoints_rejected"] += 1
        return [self._text(mav.MAV_SEVERITY_WARNING, text)] if text else []



class RequiresPositionRefusal:
    """ArduCopter's and ArduSub's refusal of a position mode without a position (mode_change_failed).

    COMMAND_ACK FAILED and "Mode change failed: GUIDED requires position"; mixed in before
    :class:`Autopilot`.
    """

    modes: dict[int, str]

    def _mode_refusal(self, mode: int) -> tuple[int, list[Msg]]:
        text = f"Mode change failed: {self.modes[mode]} requires position"
        return mav.MAV_RESULT_FAILED, [self._text(mav.MAV_SEVERITY_WARNING, text)]  # type: ignore[attr-defined]
