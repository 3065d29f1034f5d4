"""The companion side of the MAVLink 2 link to an autopilot, sans-IO.

Message objects in (:meth:`AutopilotClient.on_message`), message objects out (``poll``,
``setpoint``, ``statustexts``, ``named_values``; the pure builders in :mod:`rmpf_link.mavlink.gcs_messages`); the shell packs and sends them. It never
opens a socket or reads a clock: every call takes ``now_s`` (the daemon's monotonic clock).

Conventions (docs/sitl.md, docs/deployment.md):
- identity: MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 1 Hz HEARTBEAT;
- guided = custom_mode 15 (ArduPilot Rover/boat) or 4 (Copter/Sub); PX4: OFFBOARD (main mode 6);
- the setpoint per dialect (frame, type_mask, position, velocity): :mod:`rmpf_link.mavlink.setpoints`.
The dialect follows the autopilot's HEARTBEAT (MAV_AUTOPILOT_PX4 -> px4) unless the config
says ``ned_velocity``.

What tells an autopilot's failsafe from a pilot's mode change (rmpf_link/safety/failsafe.py) is
recorded with its arrival time: the autopilot's STATUSTEXTs (with severity), the last
EKF_STATUS_REPORT (ArduPilot), SYS_STATUS and CURRENT_MODE (PX4 v1.15); their streams are
requested at 1 Hz while they are not heard. CURRENT_MODE is in MAVLink's development dialect, not
in pymavlink's ardupilotmega: importing this module adds it there, so every parser of the process
decodes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav
from pymavlink.dialects.v20 import development as mav_development

from rmpf_link.config import AutopilotLinkConfig
from rmpf_link.mavlink.gcs_messages import c_string, statustext_messages
from rmpf_link.mavlink.setpoints import PositionReference, setpoint_fields, velocity_frame, velocity_mask
from rmpf_link.model.geodesy import GeoOrigin
from rmpf_link.model.geometry import Array, rot2, rot3_from_euler
from rmpf_link.model.poses import VehiclePose

PX4_OFFBOARD_MAIN_MODE = 6
ROVER_GUIDED = 15
COPTER_GUIDED = 4
ROVER_TYPES = (mav.MAV_TYPE_GROUND_ROVER, mav.MAV_TYPE_SURFACE_BOAT)
ROVER_MODE_NAMES = {0: "MANUAL", 1: "ACRO", 3: "STEERING", 4: "HOLD", 5: "LOITER", 6: "FOLLOW", 10: "AUTO", 11: "RTL", 15: "GUIDED"}
PX4_MAIN_MODE_NAMES = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED"}
PX4_AUTO_SUB_MODE_NAMES = {2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND"}
HEARTBEAT_PERIOD_S = 1.0
STREAM_REQUEST_PERIOD_S = 5.0
ORIGIN_REQUEST_PERIOD_S = 2.0
ARM_MAGIC_FORCE = 21196
PARAM_RETRY_S = 2.0  # unanswered PARAM_REQUEST_READs are resent this often ...
PARAM_TIMEOUT_S = 10.0  # ... until this long after the first (names the autopilot does not have get no answer)
TEXTS_KEPT = 20  # the autopilot's last STATUSTEXTs
EVIDENCE_RATE_US = 1_000_000.0  # EKF_STATUS_REPORT, SYS_STATUS, CURRENT_MODE at 1 Hz ...
EVIDENCE_STALE_S = 3.0  # ... requested when not heard for this long (every STREAM_REQUEST_PERIOD_S) ...
EVIDENCE_ASKS_MAX = 3  # ... this many times in a row at most (an autopilot without it would be asked for ever)
MSG_ID_CURRENT_MODE = mav_development.MAVLINK_MSG_ID_CURRENT_MODE  # 436
mav.mavlink_map.setdefault(MSG_ID_CURRENT_MODE, mav_development.MAVLink_current_mode_message)

Message = mav.MAVLink_message  # what the client takes in and builds (a pymavlink message object)
SEVERITY_CRITICAL = mav.MAV_SEVERITY_CRITICAL  # STATUSTEXT severities the daemon uses
SEVERITY_WARNING = mav.MAV_SEVERITY_WARNING
SEVERITY_INFO = mav.MAV_SEVERITY_INFO


@dataclass
class AutopilotView:
    """What the client has heard from the autopilot."""

    heartbeat_at_s: float = -math.inf
    autopilot: int | None = None
    mav_type: int | None = None
    armed: bool = False
    custom_mode: int = 0
    boot_ms: int = -1
    reboots: int = 0
    pos_ned_m: Array | None = None
    pos_at_s: float = -math.inf
    attitude_rpy_rad: tuple[float, float, float] | None = None
    yaw_rate_rad_s: float = 0.0
    att_at_s: float = -math.inf
    origin: GeoOrigin | None = None
    texts: list[tuple[float, int, str]] = field(default_factory=list)  # the autopilot's STATUSTEXTs: (arrival, severity, text)
    ekf_report: tuple[float, int] | None = None  # the last EKF_STATUS_REPORT: (arrival, flags)
    sys_status: tuple[float, int, int, int] | None = None  # the last SYS_STATUS: (arrival, present, enabled, health)
    current_mode: tuple[float, int, int] | None = None  # the last CURRENT_MODE: (arrival, custom_mode, intended_custom_mode)
    acks: dict[int, int] = field(default_factory=dict)  # command -> last result
    params: dict[str, float] = field(default_factory=dict)  # PARAM_VALUE answers: name -> value


class AutopilotClient:
    """Tracks the autopilot's state and builds the messages the daemon sends."""

    def __init__(self, cfg: AutopilotLinkConfig, n: int = 2) -> None:
        self.cfg = cfg
        self.n = n
        self.view = AutopilotView()
        self._next_heartbeat_s = -math.inf
        self._next_stream_request_s = -math.inf
        self._next_evidence_request_s = -math.inf
        self._evidence_asks: dict[int, int] = {}  # stream -> requests since it was last heard
        self._next_origin_request_s = -math.inf
        self._boot_at_s: float | None = None
        self._statustext_id = 0
        self._wanted_params: tuple[str, ...] = ()
        self._params_first_s: float | None = None
        self._next_param_request_s = -math.inf
        self.reference = PositionReference()
        self.counters = {"heartbeats_rx": 0, "telemetry_rx": 0, "ignored_rx": 0, "invalid_rx": 0, "reboots": 0}

    # ------------------------------------------------------------------ identity and dialect
    @property
    def dialect(self) -> str:
        if self.cfg.dialect == "ned_velocity":
            return "ned_velocity"
        if self.view.autopilot == mav.MAV_AUTOPILOT_PX4:
            return "px4"
        return self.cfg.dialect

    @property
    def guided(self) -> bool:
        return self.is_guided_mode(self.view.custom_mode)

    @property
    def guided_custom_mode(self) -> int:
        if self.dialect == "px4":
            return PX4_OFFBOARD_MAIN_MODE << 16
        return ROVER_GUIDED if self.view.mav_type in ROVER_TYPES or self.view.mav_type is None else COPTER_GUIDED

    def mode_name(self, custom_mode: int) -> str:
        """A mode in words for the operator: ArduPilot Rover's and PX4's names, else ``mode N``."""
        if self.dialect == "px4":
            main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
            name = PX4_MAIN_MODE_NAMES.get(main, f"mode {main}")
            return f"{name}_{PX4_AUTO_SUB_MODE_NAMES[sub]}" if main == 4 and sub in PX4_AUTO_SUB_MODE_NAMES else name
        if self.view.mav_type in ROVER_TYPES and custom_mode in ROVER_MODE_NAMES:
            return ROVER_MODE_NAMES[custom_mode]
        return f"mode {custom_mode}"

    def is_guided_mode(self, custom_mode: int) -> bool:
        """``custom_mode`` is this autopilot's guided mode (PX4: any OFFBOARD sub-mode)."""
        if self.dialect == "px4":
            return (custom_mode >> 16) & 0xFF == PX4_OFFBOARD_MAIN_MODE
        return custom_mode == self.guided_custom_mode

    # ------------------------------------------------------------------ input
    def on_message(self, msg: mav.MAVLink_message, now_s: float) -> None:
        """Absorb one message from the link (others' messages are ignored).

        Telemetry with a non-finite value or an EKF origin off the globe is dropped and counted
        (``invalid_rx``): a well-framed but corrupt message must not reach the law's state. The
        autopilot's messages of a type outside :data:`MESSAGES_READ` change nothing (the
        transport need not decode them).
        """
        if msg.get_srcSystem() != self.cfg.target_system:
            self.counters["ignored_rx"] += 1
            return
        read = _READERS.get(msg.get_type())
        if read is not None:
            read(self, msg, now_s)

    def _heartbeat(self, msg: Message, now_s: float) -> None:
        if msg.get_srcComponent() != self.cfg.target_component or msg.autopilot == mav.MAV_AUTOPILOT_INVALID:
            return  # another component (camera, GCS relay, another companion)
        v = self.view
        v.heartbeat_at_s = now_s
        v.autopilot, v.mav_type = msg.autopilot, msg.type
        v.armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        v.custom_mode = int(msg.custom_mode)
        self.counters["heartbeats_rx"] += 1

    def _local_position(self, msg: Message, now_s: float) -> None:
        finite = math.isfinite
        if not (finite(msg.x) and finite(msg.y) and finite(msg.z)):
            self.counters["invalid_rx"] += 1
            return
        self._boot(int(msg.time_boot_ms), now_s)
        v = self.view
        v.pos_ned_m = np.array([msg.x, msg.y, msg.z], dtype=float)
        v.pos_at_s = now_s
        self.counters["telemetry_rx"] += 1

    def _attitude(self, msg: Message, now_s: float) -> None:
        finite = math.isfinite
        if not (finite(msg.roll) and finite(msg.pitch) and finite(msg.yaw) and finite(msg.yawspeed)):
            self.counters["invalid_rx"] += 1
            return
        self._boot(int(msg.time_boot_ms), now_s)
        v = self.view
        v.attitude_rpy_rad = (float(msg.roll), float(msg.pitch), float(msg.yaw))
        v.yaw_rate_rad_s = float(msg.yawspeed)
        v.att_at_s = now_s
        self.counters["telemetry_rx"] += 1

    def _origin(self, msg: Message, now_s: float) -> None:
        if not (abs(msg.latitude) <= 900_000_000 and abs(msg.longitude) <= 1_800_000_000):
            self.counters["invalid_rx"] += 1
            return
        self.view.origin = GeoOrigin(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)

    def _ack(self, msg: Message, now_s: float) -> None:
        self.view.acks[int(msg.command)] = int(msg.result)

    def _param(self, msg: Message, now_s: float) -> None:
        self.view.params[c_string(msg.param_id)] = float(msg.param_value)

    def _statustext(self, msg: Message, now_s: float) -> None:
        if msg.get_srcComponent() == self.cfg.target_component:  # the autopilot's own, not a companion's
            texts = self.view.texts
            texts.append((now_s, int(msg.severity), c_string(msg.text)))
            del texts[:-TEXTS_KEPT]

    def _ekf_report(self, msg: Message, now_s: float) -> None:
        self.view.ekf_report = (now_s, int(msg.flags))
        self._evidence_asks.pop(msg.id, None)

    def _sys_status(self, msg: Message, now_s: float) -> None:
        present, enabled = int(msg.onboard_control_sensors_present), int(msg.onboard_control_sensors_enabled)
        self.view.sys_status = (now_s, present, enabled, int(msg.onboard_control_sensors_health))
        self._evidence_asks.pop(msg.id, None)

    def _current_mode(self, msg: Message, now_s: float) -> None:
        self.view.current_mode = (now_s, int(msg.custom_mode), int(msg.intended_custom_mode))
        self._evidence_asks.pop(msg.id, None)

    def _boot(self, boot_ms: int, now_s: float) -> None:
        """A boot time that goes backwards by more than 2 s is an autopilot reboot."""
        v = self.view
        if v.boot_ms >= 0 and boot_ms + 2000 < v.boot_ms:
            v.reboots += 1
            self.counters["reboots"] += 1
            v.origin = None
            v.pos_ned_m, v.attitude_rpy_rad = None, None
            self._next_stream_request_s = now_s
            self._next_origin_request_s = now_s
        v.boot_ms = boot_ms

    # ------------------------------------------------------------------ derived state
    def heartbeat_age_s(self, now_s: float) -> float:
        return now_s - self.view.heartbeat_at_s

    def pose(self) -> VehiclePose | None:
        """The vehicle pose for the law: planar (n = 2) or full attitude (n = 3)."""
        v = self.view
        if v.pos_ned_m is None or v.attitude_rpy_rad is None:
            return None
        if self.n == 2:
            return VehiclePose(v.pos_ned_m[:2].copy(), rot2(v.attitude_rpy_rad[2]))
        return VehiclePose(v.pos_ned_m.copy(), rot3_from_euler(*v.attitude_rpy_rad))

    def pose_age_s(self, now_s: float) -> float:
        return now_s - min(self.view.pos_at_s, self.view.att_at_s)

    # ------------------------------------------------------------------ output
    def poll(self, now_s: float) -> list[mav.MAVLink_message]:
        """Periodic messages due now: HEARTBEAT, telemetry-rate requests, EKF-origin requests."""
        out: list[mav.MAVLink_message] = []
        if now_s >= self._next_heartbeat_s:
            out.append(
                mav.MAVLink_heartbeat_message(
                    mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE, 3
                )
            )
            self._next_heartbeat_s = now_s + HEARTBEAT_PERIOD_S
        alive = self.heartbeat_age_s(now_s) <= self.cfg.heartbeat_timeout_s
        if alive and now_s >= self._next_stream_request_s and self.pose_age_s(now_s) > 2.0 / self.cfg.telemetry_rate_hz:
            interval_us = 1e6 / self.cfg.telemetry_rate_hz
            for msg_id in (mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mav.MAVLINK_MSG_ID_ATTITUDE):
                out.append(self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us))
            self._next_stream_request_s = now_s + STREAM_REQUEST_PERIOD_S
        if alive and now_s >= self._next_evidence_request_s:
            asks = self._evidence_asks
            stale = [i for i in self._stale_evidence(now_s) if asks.get(i, 0) < EVIDENCE_ASKS_MAX]
            for msg_id in stale:
                asks[msg_id] = asks.get(msg_id, 0) + 1
                out.append(self.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, EVIDENCE_RATE_US))
            if stale:
                self._next_evidence_request_s = now_s + STREAM_REQUEST_PERIOD_S
        if alive and self.view.origin is None and now_s >= self._next_origin_request_s:
            out.append(self.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN))
            self._next_origin_request_s = now_s + ORIGIN_REQUEST_PERIOD_S
        if alive:
            out.extend(self._param_requests(now_s))
        return out

    def _stale_evidence(self, now_s: float) -> list[int]:
        """The failsafe evidence streams not heard for ``EVIDENCE_STALE_S``: SYS_STATUS, and EKF_STATUS_REPORT
        (ArduPilot) or CURRENT_MODE (PX4)."""
        v = self.view
        wanted = [(mav.MAVLINK_MSG_ID_SYS_STATUS, v.sys_status)]
        if v.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA:
            wanted.append((mav.MAVLINK_MSG_ID_EKF_STATUS_REPORT, v.ekf_report))
        elif v.autopilot == mav.MAV_AUTOPILOT_PX4:
            wanted.append((MSG_ID_CURRENT_MODE, v.current_mode))
        return [msg_id for msg_id, last in wanted if last is None or now_s - last[0] > EVIDENCE_STALE_S]

    def request_params(self, names: tuple[str, ...]) -> None:
        """Read these parameters too (PARAM_REQUEST_READ from the next ``poll``, resent until answered or timed out)."""
        self._wanted_params = tuple(dict.fromkeys(self._wanted_params + names))

    @property
    def is_ardusub(self) -> bool:
        """The autopilot is ArduSub (ArduPilot on a MAV_TYPE_SUBMARINE)."""
        v = self.view
        return v.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA and v.mav_type == mav.MAV_TYPE_SUBMARINE

    def params_done(self, now_s: float) -> bool:
        """Every wanted parameter has been answered, or ``PARAM_TIMEOUT_S`` has passed since the first request.

        False while nothing has been requested.
        """
        if self._params_first_s is None:
            return False
        if self.view.params.keys() >= frozenset(self._wanted_params):
            return True
        return now_s - self._params_first_s >= PARAM_TIMEOUT_S

    def _param_requests(self, now_s: float) -> list[mav.MAVLink_message]:
        if not self._wanted_params or now_s < self._next_param_request_s or self.params_done(now_s):
            return []
        if self._params_first_s is None:
            self._params_first_s = now_s
        self._next_param_request_s = now_s + PARAM_RETRY_S
        t, c = self.cfg.target_system, self.cfg.target_component
        return [
            mav.MAVLink_param_request_read_message(t, c, name.encode(), -1)
            for name in self._wanted_params
            if name not in self.view.params
        ]

    def command(self, command: int, *params: float) -> mav.MAVLink_command_long_message:
        p = list(params) + [0.0] * (7 - len(params))
        return mav.MAVLink_command_long_message(self.cfg.target_system, self.cfg.target_component, command, 0, *p)

    def guided_request(self) -> mav.MAVLink_command_long_message:
        """MAV_CMD_DO_SET_MODE to the guided mode (PX4: main mode OFFBOARD); never an arm."""
        if self.dialect == "px4":
            return self.command(mav.MAV_CMD_DO_SET_MODE, 1, PX4_OFFBOARD_MAIN_MODE, 0)
        return self.command(mav.MAV_CMD_DO_SET_MODE, 1, self.guided_custom_mode)

    def engage_requests(self) -> list[mav.MAVLink_message]:
        """Switch to the guided mode, and only once the HEARTBEAT shows it, arm (auto-engage only).

        The order matters: an ArduSub refuses GUIDED without a position estimate but arms in
        MANUAL, where a live joystick drives the thrusters. Success is read from the HEARTBEAT
        (an ACK is not proof), so the caller resends until it agrees.
        """
        if not self.guided:
            return [self.guided_request()]
        if not self.view.armed:
            return [self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)]
        return []

    def disarm(self) -> mav.MAVLink_command_long_message:
        """MAV_CMD_COMPONENT_ARM_DISARM with param1 = 0."""
        return self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)

    def setpoint(
        self,
        u: Array,
        pose: VehiclePose,
        now_s: float,
        vz_m_s: float = 0.0,
        z_m: float | None = None,
        yaw_rate_rad_s: float | None = None,
        vel_ned_m_s: Array | None = None,
    ) -> mav.MAVLink_set_position_target_local_ned_message:
        """SET_POSITION_TARGET_LOCAL_NED for command u_v in this autopilot's dialect (:func:`~rmpf_link.mavlink.setpoints.setpoint_fields`).

        The yaw rate (an earth-frame heading rate for every autopilot here) is u_v's last channel
        unless ``yaw_rate_rad_s`` is given (3D: the heading command of docs/3d.md); a PX4
        multicopter's position is :attr:`reference`'s.
        """
        yaw_rate = float(u[-1]) if yaw_rate_rad_s is None else float(yaw_rate_rad_s)
        frame, mask, pos, vel = setpoint_fields(self.dialect, float(u[0]), pose, now_s, self.reference, vz_m_s, z_m, vel_ned_m_s)
        return mav.MAVLink_set_position_target_local_ned_message(
            self._time_boot_ms(now_s),
            self.cfg.target_system,
            self.cfg.target_component,
            frame,
            mask,
            pos[0], pos[1], pos[2],
            vel[0], vel[1], vel[2],
            0.0, 0.0, 0.0,
            0.0, yaw_rate,
        )

    def zero_setpoint(self, now_s: float, z_m: float | None = None) -> mav.MAVLink_set_position_target_local_ned_message:
        """A stop setpoint (PX4 needs a stream before OFFBOARD can be entered); ``z_m`` holds that height."""
        return mav.MAVLink_set_position_target_local_ned_message(
            self._time_boot_ms(now_s), self.cfg.target_system, self.cfg.target_component, velocity_frame(self.dialect),
            velocity_mask(z_m), 0, 0, 0.0 if z_m is None else z_m, 0, 0, 0, 0, 0, 0, 0, 0,
        )

    def statustexts(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> list[mav.MAVLink_statustext_message]:
        """STATUSTEXT for ``text`` (:func:`~rmpf_link.mavlink.gcs_messages.statustext_messages`): a chunked text takes
        the next chunk id."""
        chunk_id = self._statustext_id % 0xFFFF + 1
        msgs = statustext_messages(text, severity, chunk_id)
        if len(msgs) > 1:
            self._statustext_id = chunk_id
        return msgs

    def named_values(self, now_s: float, values: dict[str, float]) -> list[mav.MAVLink_named_value_float_message]:
        """NAMED_VALUE_FLOAT (names up to 10 characters) for the ground station's graphs."""
        t = self._time_boot_ms(now_s)
        return [mav.MAVLink_named_value_float_message(t, k.encode()[:10], float(x)) for k, x in values.items()]

    def _time_boot_ms(self, now_s: float) -> int:
        if self._boot_at_s is None:
            self._boot_at_s = now_s
        return int((now_s - self._boot_at_s) * 1000.0) & 0xFFFFFFFF


# what :meth:`AutopilotClient.on_message` reads, by message type (one table: the transport need decode no other)
_READERS: dict[str, Callable[[AutopilotClient, Message, float], None]] = {
    "HEARTBEAT": AutopilotClient._heartbeat,
    "LOCAL_POSITION_NED": AutopilotClient._local_position,
    "ATTITUDE": AutopilotClient._attitude,
    "GPS_GLOBAL_ORIGIN": AutopilotClient._origin,
    "COMMAND_ACK": AutopilotClient._ack,
    "PARAM_VALUE": AutopilotClient._param,
    "STATUSTEXT": AutopilotClient._statustext,
    "EKF_STATUS_REPORT": AutopilotClient._ekf_report,
    "SYS_STATUS": AutopilotClient._sys_status,
    "CURRENT_MODE": AutopilotClient._current_mode,
}
# their message ids (pymavlink's own table, CURRENT_MODE added above): the autopilot's other messages change nothing here
MESSAGES_READ = frozenset(i for i, cls in mav.mavlink_map.items() if cls.msgname in _READERS)

