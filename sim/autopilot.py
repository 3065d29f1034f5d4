"""Sans-IO emulation of an autopilot's MAVLink 2 behaviour: message objects in, message objects out.

Three dialects (REFERENCE section 3), chosen by ``VehicleSimConfig.dialect``:

* ``ardupilot`` -- ArduPilot Rover (boat frame, or a skid-steer rover for plant ``unicycle``):
  modes MANUAL 0, ACRO 1, STEERING 3, HOLD 4, LOITER 5, GUIDED 15; SET_POSITION_TARGET_LOCAL_NED
  in GUIDED read as Rover does (speed = |(vx, vy)| with the sign of vx, turn rate = yaw_rate,
  capped at WP_SPEED); GUID_TIMEOUT 3 s -> "target not received last 3secs, stopping" and
  station-keeping.
* ``px4`` -- PX4 boat: OFFBOARD (custom_mode 6 << 16) only after a setpoint stream of
  ``px4_offboard_min_stream_s``; frames LOCAL_NED (a true NED velocity vector: the boat
  tracks its course and magnitude) and BODY_NED (vx forward, yaw_rate); COM_OF_LOSS_T
  failsafe to Hold. With plant ``multicopter``, a PX4 quadrotor: the same modes, setpoint
  fields read one by one as PX4's trajectory setpoint (an ignored field is uncontrolled).
* ``ned_velocity`` -- an ArduSub-like ROV (MAV_TYPE_SUBMARINE): modes STABILIZE 0,
  ALT_HOLD 2, GUIDED 4, POSHOLD 16, MANUAL 19; a LOCAL_NED velocity vector + yaw rate
  tracked directly in 3D, setpoint groups as ArduPilot's Copter/Sub read them.

Common: HEARTBEAT (MAV_TYPE from the plant), SYS_STATUS (GPS/AHRS/pre-arm bits healthy once
navigation is ready), GLOBAL_POSITION_INT, LOCAL_POSITION_NED (after the EKF origin), ATTITUDE,
VFR_HUD, HOME_POSITION, GPS_GLOBAL_ORIGIN, AUTOPILOT_VERSION, STATUSTEXT; stream rates from
SET_MESSAGE_INTERVAL (511) and REQUEST_DATA_STREAM; MAV_CMD_REQUEST_MESSAGE (512),
REQUEST_AUTOPILOT_CAPABILITIES (520); a COMMAND_ACK for every COMMAND_LONG/COMMAND_INT; the
parameter protocol (PARAM_REQUEST_READ by name or index, PARAM_REQUEST_LIST -> PARAM_VALUE;
unknown names unanswered, as ArduPilot) over a small read-only set per dialect and plant;
arming refused until navigation is ready (force 21196 excepted; with ``arm_requires_position``
False it arms in MANUAL and the like, as ArduSub); the position modes refused until navigation is ready and
``guided_ready_s`` after boot: Rover's quirk (ACK 0, "Flight mode change failed", mode
unchanged), ArduSub's ACK FAILED with "Mode change failed: GUIDED requires position", PX4's
TEMPORARILY_REJECTED; unsigned or badly signed messages rejected and counted when signing is
required.

The caller passes the time (seconds, any monotonic origin) and the vehicle's navigation
state with every call; the autopilot decides the plant command (:class:`Actuation`).
"""

from __future__ import annotations

import math
import struct
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.config.schema import VehicleSimConfig
from rmpf_link.model.geodesy import GeoOrigin, ned_to_wgs84
from sim.plants import clip

Msg = mav.MAVLink_message

TWO_PI = 2.0 * math.pi
FORCE_ARM_MAGIC = 21196.0
TIME_EPS_S = 1e-9  # streams due within this are sent now (times on a dt grid are inexact)

# controller gains of the emulated autopilots' own position/heading loops
HEADING_GAIN_1_S = 1.0  # turn rate per rad of heading (course) error
POSITION_GAIN_1_S = 0.5  # speed per m of position error
MIN_MANOEUVRE_SPEED_M_S = 0.5  # a boat needs way on to turn while station-keeping

# type_mask groups (MAVLink POSITION_TARGET_TYPEMASK)
MASK_POS = 0x007
MASK_VEL = 0x038
MASK_ACC = 0x1C0
MASK_YAW = 0x400
MASK_YAW_RATE = 0x800

FRAME_LOCAL_NED = mav.MAV_FRAME_LOCAL_NED  # 1
FRAME_LOCAL_OFFSET_NED = mav.MAV_FRAME_LOCAL_OFFSET_NED  # 7
FRAME_BODY_NED = mav.MAV_FRAME_BODY_NED  # 8
FRAME_BODY_OFFSET_NED = mav.MAV_FRAME_BODY_OFFSET_NED  # 9
BODY_FRAMES = (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED)

# streamable messages
MSG_HEARTBEAT = 0
MSG_SYS_STATUS = 1
MSG_ATTITUDE = 30
MSG_LOCAL_POSITION_NED = 32
MSG_GLOBAL_POSITION_INT = 33
MSG_GPS_GLOBAL_ORIGIN = 49
MSG_VFR_HUD = 74
MSG_AUTOPILOT_VERSION = 148
MSG_HOME_POSITION = 242
STREAMABLE = (
    MSG_HEARTBEAT,
    MSG_SYS_STATUS,
    MSG_ATTITUDE,
    MSG_LOCAL_POSITION_NED,
    MSG_GLOBAL_POSITION_INT,
    MSG_GPS_GLOBAL_ORIGIN,
    MSG_VFR_HUD,
    MSG_HOME_POSITION,
)
REQUESTABLE = STREAMABLE + (MSG_AUTOPILOT_VERSION,)
MAX_STREAM_RATE_HZ = 50.0

# REQUEST_DATA_STREAM groups (ArduPilot's mapping)
DATA_STREAMS = {
    mav.MAV_DATA_STREAM_EXTENDED_STATUS: (MSG_SYS_STATUS,),
    mav.MAV_DATA_STREAM_POSITION: (MSG_GLOBAL_POSITION_INT, MSG_LOCAL_POSITION_NED),
    mav.MAV_DATA_STREAM_EXTRA1: (MSG_ATTITUDE,),
    mav.MAV_DATA_STREAM_EXTRA2: (MSG_VFR_HUD,),
}

SENSORS = (
    mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mav.MAV_SYS_STATUS_SENSOR_GPS
    | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mav.MAV_SYS_STATUS_AHRS
    | mav.MAV_SYS_STATUS_SENSOR_BATTERY
    | mav.MAV_SYS_STATUS_PREARM_CHECK
)
SENSORS_NEEDING_NAV = mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_AHRS | mav.MAV_SYS_STATUS_PREARM_CHECK

# PX4 custom_mode = main_mode << 16 | sub_mode << 24
PX4_MANUAL = 1 << 16
PX4_POSCTL = 3 << 16
PX4_OFFBOARD = 6 << 16
PX4_HOLD = (4 << 16) | (3 << 24)  # AUTO / LOITER

# HEARTBEAT type by plant: the unicycle is a skid-steer rover (it pivots), the boat steers with a rudder
MAV_TYPE_OF_PLANT = {
    "boat": mav.MAV_TYPE_SURFACE_BOAT,
    "unicycle": mav.MAV_TYPE_GROUND_ROVER,
    "ned3d": mav.MAV_TYPE_SUBMARINE,
    "multicopter": mav.MAV_TYPE_QUADROTOR,
}

# parameters: name -> (value, MAV_PARAM_TYPE), in the order PARAM_REQUEST_LIST sends them
ParamTable = dict[str, tuple[float, int]]
PARAM_INT8 = mav.MAV_PARAM_TYPE_INT8
PARAM_INT16 = mav.MAV_PARAM_TYPE_INT16
PARAM_INT32 = mav.MAV_PARAM_TYPE_INT32
PARAM_REAL32 = mav.MAV_PARAM_TYPE_REAL32
SERVO_OUTPUTS = 16
# ArduPilot FRAME_CLASS and SERVOn_FUNCTION values
FRAME_CLASS_ROVER = 1
FRAME_CLASS_BOAT = 2
SERVO_GROUND_STEERING = 26
SERVO_THROTTLE = 70
SERVO_THROTTLE_LEFT = 73
SERVO_THROTTLE_RIGHT = 74


def wrap_angle_rad(angle_rad: float) -> float:
    """Wrap to [-pi, pi)."""
    return (angle_rad + math.pi) % TWO_PI - math.pi


def version_word(major: int, minor: int, patch: int) -> int:
    """AUTOPILOT_VERSION.flight_sw_version: major.minor.patch, official release."""
    return (major << 24) | (minor << 16) | (patch << 8) | mav.FIRMWARE_VERSION_TYPE_OFFICIAL


def is_signed_frame(raw: bytes | bytearray) -> bool:
    """True if a raw MAVLink 2 frame carries a signature (incompat flag bit 0)."""
    return len(raw) > 2 and raw[0] == 0xFD and bool(raw[2] & mav.MAVLINK_IFLAG_SIGNED)


def servo_functions(assigned: dict[int, int]) -> ParamTable:
    """ArduPilot's SERVO1..16_FUNCTION (INT16): the ``assigned`` output -> function, 0 (disabled) elsewhere."""
    return {f"SERVO{n}_FUNCTION": (float(assigned.get(n, 0)), PARAM_INT16) for n in range(1, SERVO_OUTPUTS + 1)}


def bytewise_float(value: int) -> float:
    """An integer parameter as PX4 sends it in PARAM_VALUE (PARAM_ENCODE_BYTEWISE): its int32 bytes read as a float32."""
    return struct.unpack("<f", struct.pack("<i", value))[0]


# ----------------------------------------------------------------------------- state shared with the vehicle


class NavState:
    """The vehicle's navigation solution (truth or as reported); mutated in place, no allocation."""

    __slots__ = (
        "north_m",
        "east_m",
        "down_m",
        "heading_rad",
        "vel_n_m_s",
        "vel_e_m_s",
        "vel_d_m_s",
        "yaw_rate_rad_s",
        "speed_m_s",
    )

    def __init__(self) -> None:
        self.north_m = self.east_m = self.down_m = 0.0
        self.heading_rad = 0.0
        self.vel_n_m_s = self.vel_e_m_s = self.vel_d_m_s = 0.0
        self.yaw_rate_rad_s = 0.0
        self.speed_m_s = 0.0  # forward speed through the water (planar), horizontal speed (ned3d)


class Actuation:
    """The autopilot's inner-loop command to the plant: planar (speed, yaw rate) or NED velocity + yaw rate."""

    __slots__ = ("speed_m_s", "yaw_rate_rad_s", "vel_n_m_s", "vel_e_m_s", "vel_d_m_s")

    def __init__(self) -> None:
        self.zero()

    def zero(self) -> None:
        self.speed_m_s = self.yaw_rate_rad_s = 0.0
        self.vel_n_m_s = self.vel_e_m_s = self.vel_d_m_s = 0.0


# ----------------------------------------------------------------------------- guidance helpers (pure)


def drive_to_point(
    nav: NavState, target_n_m: float, target_e_m: float, speed_cap_m_s: float, yaw_rate_max_rad_s: float
) -> tuple[float, float, float]:
    """(speed, turn rate, distance) to steer a planar vehicle to a point: P on bearing error and distance.

    speed = max(v_min, min(cap, k_p d) max(cos e, 0)), r = sat(k_psi e), e = bearing - heading.
    """
    dn, de = target_n_m - nav.north_m, target_e_m - nav.east_m
    dist = math.hypot(dn, de)
    err = wrap_angle_rad(math.atan2(de, dn) - nav.heading_rad)
    speed = max(MIN_MANOEUVRE_SPEED_M_S, min(speed_cap_m_s, POSITION_GAIN_1_S * dist) * max(math.cos(err), 0.0))
    return min(speed, speed_cap_m_s), clip(HEADING_GAIN_1_S * err, -yaw_rate_max_rad_s, yaw_rate_max_rad_s), dist


def heading_rate(heading_rad: float, target_rad: float, yaw_rate_max_rad_s: float) -> float:
    """Turn rate to reach a heading: sat(k_psi wrap(target - heading))."""
    return clip(HEADING_GAIN_1_S * wrap_angle_rad(target_rad - heading_rad), -yaw_rate_max_rad_s, yaw_rate_max_rad_s)


def velocity_to_point(
    nav: NavState, target: tuple[float, float, float], speed_max_m_s: float, vertical_max_m_s: float
) -> tuple[float, float, float]:
    """NED velocity k_p (target - p), horizontal part scaled to ``speed_max``, vertical clipped."""
    vn = POSITION_GAIN_1_S * (target[0] - nav.north_m)
    ve = POSITION_GAIN_1_S * (target[1] - nav.east_m)
    vd = POSITION_GAIN_1_S * (target[2] - nav.down_m)
    h = math.hypot(vn, ve)
    if h > speed_max_m_s:
        vn, ve = vn * speed_max_m_s / h, ve * speed_max_m_s / h
    return vn, ve, clip(vd, -vertical_max_m_s, vertical_max_m_s)


def stopping_point(nav: NavState, tau_speed_s: float) -> tuple[float, float, float]:
    """Where a vehicle with a first-order velocity lag stops: p + v tau (v over ground), NED."""
    return (
        nav.north_m + tau_speed_s * nav.vel_n_m_s,
        nav.east_m + tau_speed_s * nav.vel_e_m_s,
        nav.down_m + tau_speed_s * nav.vel_d_m_s,
    )


def track_position_velocity(
    nav: NavState,
    pos: tuple[float, float, float],
    vel: tuple[float, float, float],
    speed_max_m_s: float,
    vertical_max_m_s: float,
) -> tuple[float, float, float]:
    """NED velocity command from a PX4-style trajectory setpoint, NaN = uncontrolled, per axis.

    v_i = vel_i (0 if NaN) + k_p (pos_i - p_i) (where pos_i is finite): a position is held with
    the velocity as feed-forward, a velocity alone is tracked as such. The horizontal part is
    scaled down to ``speed_max``, the vertical clipped.
    """
    here = (nav.north_m, nav.east_m, nav.down_m)
    cmd = [
        (0.0 if math.isnan(v) else v) + (0.0 if math.isnan(p) else POSITION_GAIN_1_S * (p - x))
        for p, v, x in zip(pos, vel, here)
    ]
    h = math.hypot(cmd[0], cmd[1])
    if h > speed_max_m_s:
        cmd[0], cmd[1] = cmd[0] * speed_max_m_s / h, cmd[1] * speed_max_m_s / h
    return cmd[0], cmd[1], clip(cmd[2], -vertical_max_m_s, vertical_max_m_s)


class StationKeeper:
    """Hold a planar vehicle near a point, as Rover's loiter: drift while within the radius, drive back when out.

    Drives back once farther than ``radius_m`` and stops again inside half of it.
    """

    __slots__ = ("north_m", "east_m", "radius_m", "engaged")

    def __init__(self, radius_m: float) -> None:
        self.radius_m = radius_m
        self.north_m = self.east_m = 0.0
        self.engaged = False

    def reset(self, north_m: float, east_m: float) -> None:
        self.north_m, self.east_m, self.engaged = north_m, east_m, False

    def reset_at_stopping_point(self, nav: NavState, tau_speed_s: float) -> None:
        """Hold at the stopping point p + v tau (v over ground), as Rover's loiter does."""
        self.reset(nav.north_m + tau_speed_s * nav.vel_n_m_s, nav.east_m + tau_speed_s * nav.vel_e_m_s)

    def command(self, nav: NavState, speed_cap_m_s: float, yaw_rate_max_rad_s: float) -> tuple[float, float]:
        dist = math.hypot(self.north_m - nav.north_m, self.east_m - nav.east_m)
        if dist > self.radius_m:
            self.engaged = True
        elif dist < 0.5 * self.radius_m:
            self.engaged = False
        if not self.engaged:
            return 0.0, 0.0
        speed, rate, _ = drive_to_point(nav, self.north_m, self.east_m, speed_cap_m_s, yaw_rate_max_rad_s)
        return speed, rate


# ----------------------------------------------------------------------------- the autopilot


class Autopilot:
    """Dialect-independent behaviour; subclasses define modes, setpoints and control.

    Public: :meth:`handle` (one incoming message -> replies), :meth:`update` (every control
    step: events, timeouts, the plant command in :attr:`actuation`), :meth:`telemetry`
    (when ``t_s >= next_telemetry_s``: the streams due), and the state ``armed``,
    ``custom_mode``, ``mode_name``, ``mav_type``, ``params``, ``counters``, ``last_setpoint``.
    """

    mav_autopilot = mav.MAV_AUTOPILOT_ARDUPILOTMEGA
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
        self._origin_int = (int(round(cfg.home_lat_deg * 1e7)), int(round(cfg.home_lon_deg * 1e7)), int(round(cfg.home_alt_m * 1000)))
        self.mav_type = MAV_TYPE_OF_PLANT[cfg.plant]
        self.params: ParamTable = self._param_table()
        self._param_names = list(self.params)
        self._param_index = {name: i for i, name in enumerate(self._param_names)}
        self.armed = False
        self.custom_mode = self.initial_mode
        self.nav_ready = cfg.nav_ready_s <= 0.0
        self._nav_announced = False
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
            "param_requests": 0,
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
        return []

    def update(self, t_s: float, nav: NavState) -> list[Msg]:
        """One control step at ``t_s``: navigation start-up events, timeouts, failsafes; sets :attr:`actuation`."""
        out: list[Msg] = []
        if not self._nav_announced:
            if not self.nav_ready and t_s - self.t_boot_s >= self.cfg.nav_ready_s:
                self.nav_ready = True
            if self.nav_ready:
                self._nav_announced = True
                out.append(self._text(mav.MAV_SEVERITY_INFO, "EKF3 IMU0 is using GPS"))
                out.append(self._gps_origin(t_s, nav))
                out.append(self._home_position(t_s, nav))
        self._control(t_s, nav, out)
        return out

    @property
    def next_telemetry_s(self) -> float:
        """When the next stream is due (within ``TIME_EPS_S``)."""
        return self._next_min_s - TIME_EPS_S

    def telemetry(self, t_s: float, nav: NavState) -> list[Msg]:
        """The streamed messages due at ``t_s`` (each stream on its own schedule, no catch-up bursts)."""
        out: list[Msg] = []
        nxt = self._next_s
        t_due = t_s + TIME_EPS_S
        for msg_id, due in nxt.items():
            if due <= t_due:
                m = self._builders[msg_id](t_s, nav)
                if m is not None:
                    out.append(m)
                due += self._interval_s[msg_id]
                nxt[msg_id] = due if due > t_due else t_s + self._interval_s[msg_id]
        self._next_min_s = min(nxt.values(), default=math.inf)
        return out

    def message_interval_s(self, msg_id: int) -> float:
        """The stream interval of a message, 0 if not streamed."""
        return self._interval_s.get(msg_id, 0.0)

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
        """A position mode needs navigation ready and ``guided_ready_s`` since boot."""
        return mode not in self.position_modes or (self.nav_ready and t_s - self.t_boot_s >= self.cfg.guided_ready_s)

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

    def _stamp(self, m: Msg) -> Msg:
        h = m._header
        h.srcSystem, h.srcComponent = self.sysid, self.compid
        return m

    def _text(self, severity: int, text: str) -> Msg:
        return self._stamp(mav.MAVLink_statustext_message(severity, text.encode()[:50]))

    def _ack(self, command: int, result: int, req: Msg) -> Msg:
        return self._stamp(
            mav.MAVLink_command_ack_message(command, result, 0, 0, req.get_srcSystem(), req.get_srcComponent())
        )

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
            result = mav.MAV_RESULT_UNSUPPORTED
        return [self._ack(cmd, result, req)] + extra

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

    def _set_rate(self, msg_id: int, rate_hz: float, t_s: float) -> None:
        if rate_hz > 0.0:
            iv = 1.0 / min(rate_hz, MAX_STREAM_RATE_HZ)
            self._interval_s[msg_id] = iv
            self._next_s[msg_id] = min(self._next_s.get(msg_id, t_s), t_s + iv)
        else:
            self._interval_s.pop(msg_id, None)
            self._next_s.pop(msg_id, None)
        self._next_min_s = min(self._next_s.values(), default=math.inf)

    def _set_message_interval(self, msg_id: int, interval_us: float, t_s: float) -> int:
        if msg_id not in STREAMABLE:
            return mav.MAV_RESULT_DENIED
        if interval_us == 0.0:  # default rate
            self._set_rate(msg_id, self._default_rate_hz.get(msg_id, 0.0), t_s)
        elif interval_us < 0.0:  # disable
            self._set_rate(msg_id, 0.0, t_s)
        else:
            self._set_rate(msg_id, 1e6 / interval_us, t_s)
        return mav.MAV_RESULT_ACCEPTED

    def _request_data_stream(self, stream_id: int, rate_hz: int, start_stop: int, t_s: float) -> None:
        groups = DATA_STREAMS.values() if stream_id == mav.MAV_DATA_STREAM_ALL else [DATA_STREAMS.get(stream_id, ())]
        rate = float(rate_hz) if start_stop else 0.0
        for group in groups:
            for msg_id in group:
                self._set_rate(msg_id, rate, t_s)

    def _request_message(self, msg_id: int, t_s: float, nav: NavState) -> tuple[int, list[Msg]]:
        if msg_id not in REQUESTABLE:
            return mav.MAV_RESULT_DENIED, []
        m = self._builders[msg_id](t_s, nav)
        if m is None:  # e.g. home or origin not set yet
            return mav.MAV_RESULT_FAILED, []
        return mav.MAV_RESULT_ACCEPTED, [m]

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

    def _param_wire_value(self, value: float, param_type: int) -> float:
        """PARAM_VALUE.param_value: ArduPilot casts every value to a float."""
        return value

    def _param_value(self, index: int) -> Msg:
        name = self._param_names[index]
        value, param_type = self.params[name]
        wire = self._param_wire_value(value, param_type)
        return self._stamp(mav.MAVLink_param_value_message(name.encode(), wire, param_type, len(self._param_names), index))

    # ------------------------------------------------------------------ message builders

    def _time_boot_ms(self, t_s: float) -> int:
        return int((t_s - self.t_boot_s) * 1000.0) & 0xFFFFFFFF

    def _base_mode(self) -> int:
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if self.custom_mode in self.autopilot_modes:
            base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        return base

    def _heartbeat(self, t_s: float, nav: NavState) -> Msg:
        state = mav.MAV_STATE_ACTIVE if self.armed else mav.MAV_STATE_STANDBY
        return self._stamp(
            mav.MAVLink_heartbeat_message(self.mav_type, self.mav_autopilot, self._base_mode(), self.custom_mode, state, 3)
        )

    def _sys_status(self, t_s: float, nav: NavState) -> Msg:
        health = SENSORS if self.nav_ready else SENSORS & ~SENSORS_NEEDING_NAV
        return self._stamp(
            mav.MAVLink_sys_status_message(SENSORS, SENSORS, health, 100, 12600, -1, -1, 0, 0, 0, 0, 0, 0)
        )

    def _attitude(self, t_s: float, nav: NavState) -> Msg:
        return self._stamp(
            mav.MAVLink_attitude_message(
                self._time_boot_ms(t_s), 0.0, 0.0, wrap_angle_rad(nav.heading_rad), 0.0, 0.0, nav.yaw_rate_rad_s
            )
        )

    def _local_position(self, t_s: float, nav: NavState) -> Msg | None:
        if not self.nav_ready:  # no EKF origin yet
            return None
        return self._stamp(
            mav.MAVLink_local_position_ned_message(
                self._time_boot_ms(t_s), nav.north_m, nav.east_m, nav.down_m, nav.vel_n_m_s, nav.vel_e_m_s, nav.vel_d_m_s
            )
        )

    def _global_position(self, t_s: float, nav: NavState) -> Msg:
        if self.nav_ready:
            lat, lon, alt = ned_to_wgs84((nav.north_m, nav.east_m, nav.down_m), self.origin)
            lat_i, lon_i, alt_mm = int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000.0))
            rel_mm = int(round(-nav.down_m * 1000.0))
        else:  # ArduPilot sends what its EKF has: nothing yet
            lat_i = lon_i = alt_mm = rel_mm = 0
        hdg = int(round(math.degrees(nav.heading_rad) * 100.0)) % 36000
        return self._stamp(
            mav.MAVLink_global_position_int_message(
                self._time_boot_ms(t_s),
                lat_i,
                lon_i,
                alt_mm,
                rel_mm,
                _cm_s(nav.vel_n_m_s),
                _cm_s(nav.vel_e_m_s),
                _cm_s(nav.vel_d_m_s),
                hdg,
            )
        )

    def _vfr_hud(self, t_s: float, nav: NavState) -> Msg:
        ground = math.hypot(nav.vel_n_m_s, nav.vel_e_m_s)
        throttle = int(round(100.0 * min(1.0, abs(self.actuation.speed_m_s) / self.cfg.speed_max_m_s)))
        return self._stamp(
            mav.MAVLink_vfr_hud_message(
                abs(nav.speed_m_s),
                ground,
                int(round(math.degrees(nav.heading_rad))) % 360,
                throttle,
                self.cfg.home_alt_m - nav.down_m,
                -nav.vel_d_m_s,
            )
        )

    def _gps_origin(self, t_s: float, nav: NavState) -> Msg | None:
        if not self.nav_ready:
            return None
        lat, lon, alt = self._origin_int
        return self._stamp(mav.MAVLink_gps_global_origin_message(lat, lon, alt, int((t_s - self.t_boot_s) * 1e6)))

    def _home_position(self, t_s: float, nav: NavState) -> Msg | None:
        if not self.nav_ready:
            return None
        lat, lon, alt = self._origin_int
        return self._stamp(
            mav.MAVLink_home_position_message(
                lat, lon, alt, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int((t_s - self.t_boot_s) * 1e6)
            )
        )

    def _autopilot_version(self, t_s: float, nav: NavState) -> Msg:
        caps = (
            mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | self.param_encoding
        )
        custom = list(b"rmpfsim\0")
        return self._stamp(
            mav.MAVLink_autopilot_version_message(
                caps, self.sw_version, 0, 0, 0, custom, [0] * 8, [0] * 8, 0, 0, 0x524D5046_00000000 | self.sysid
            )
        )


def _cm_s(v_m_s: float) -> int:
    return int(clip(round(v_m_s * 100.0), -32768, 32767))


# ----------------------------------------------------------------------------- ArduPilot Rover (boat)

ROVER_MANUAL, ROVER_ACRO, ROVER_STEERING, ROVER_HOLD, ROVER_LOITER, ROVER_GUIDED = 0, 1, 3, 4, 5, 15

SUB_STOP = "stop"
SUB_LOITER = "loiter"
SUB_TURN_RATE_SPEED = "turn_rate_and_speed"
SUB_HEADING_SPEED = "heading_and_speed"
SUB_POSITION = "position"


class RoverAutopilot(Autopilot):
    """ArduPilot Rover (REFERENCE section 3): boat frame, or a skid-steer rover for plant ``unicycle``.

    The plant shows in HEARTBEAT.type (SURFACE_BOAT / GROUND_ROVER) and in the parameters
    FRAME_CLASS and SERVOn_FUNCTION: rudder (GroundSteering) and Throttle for the boat,
    ThrottleLeft and ThrottleRight for the skid-steer rover.
    """

    modes = {
        ROVER_MANUAL: "MANUAL",
        ROVER_ACRO: "ACRO",
        ROVER_STEERING: "STEERING",
        ROVER_HOLD: "HOLD",
        ROVER_LOITER: "LOITER",
        ROVER_GUIDED: "GUIDED",
    }
    position_modes = frozenset({ROVER_LOITER, ROVER_GUIDED})
    autopilot_modes = frozenset({ROVER_LOITER, ROVER_GUIDED})
    initial_mode = ROVER_MANUAL

    def __init__(self, cfg: VehicleSimConfig, t0_s: float, signing_required: bool = False) -> None:
        super().__init__(cfg, t0_s, signing_required)
        self.guided_submode = SUB_STOP
        self._sp_speed_m_s = 0.0
        self._sp_turn_rate_rad_s = 0.0
        self._sp_heading_rad = 0.0
        self._sp_n_m = self._sp_e_m = 0.0
        self._sp_t_s = -math.inf

    def _param_table(self) -> ParamTable:
        cfg = self.cfg
        if cfg.plant == "unicycle":  # skid steering: it pivots on the spot
            frame, outputs = FRAME_CLASS_ROVER, {1: SERVO_THROTTLE_LEFT, 3: SERVO_THROTTLE_RIGHT}
        else:
            frame, outputs = FRAME_CLASS_BOAT, {1: SERVO_GROUND_STEERING, 3: SERVO_THROTTLE}
        return {
            "FRAME_CLASS": (float(frame), PARAM_INT8),
            **servo_functions(outputs),
            "WP_SPEED": (cfg.wp_speed_m_s, PARAM_REAL32),
            "GUID_TIMEOUT": (cfg.guided_timeout_s, PARAM_REAL32),
        }

    def _stop_or_loiter(self, nav: NavState) -> None:
        """What a boat does without a target: station-keep where it is (or stop, by config)."""
        if self.cfg.timeout_action == "hold_position":
            self.guided_submode = SUB_LOITER
            self.keeper.reset_at_stopping_point(nav, self.cfg.tau_speed_s)
        else:
            self.guided_submode = SUB_STOP

    def _enter_mode(self, mode: int, t_s: float, nav: NavState) -> None:
        if mode == ROVER_GUIDED:
            self._stop_or_loiter(nav)
        elif mode == ROVER_LOITER:
            self.keeper.reset_at_stopping_point(nav, self.cfg.tau_speed_s)

    def _setpoint(self, msg: Msg, t_s: float, nav: NavState) -> list[Msg]:
        frame = msg.coordinate_frame
        if frame not in (FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED):
            return self._ignore()
        if self.custom_mode != ROVER_GUIDED or not self.nav_ready:
            return self._ignore()
        mask = msg.type_mask
        if mask & MASK_ACC != MASK_ACC:
            return self._reject("set ACC_IGNORE in mask")
        pos_ignore = mask & MASK_POS == MASK_POS
        vel_ignore = mask & MASK_VEL == MASK_VEL
        yaw_ignore = bool(mask & MASK_YAW)
        rate_ignore = bool(mask & MASK_YAW_RATE)
        used = ([] if pos_ignore else [msg.x, msg.y]) + ([] if vel_ignore else [msg.vx, msg.vy])
        used += ([] if yaw_ignore else [msg.yaw]) + ([] if rate_ignore else [msg.yaw_rate])
        if not all(math.isfinite(v) for v in used):
            return self._reject("setpoint not finite")
        body = frame in BODY_FRAMES
        speed_max = self.cfg.wp_speed_m_s
        speed = clip(math.hypot(msg.vx, msg.vy), -speed_max, speed_max)
        heading = math.atan2(msg.vy, msg.vx) + (nav.heading_rad if body else 0.0)
        if not yaw_ignore:
            heading = msg.yaw + (nav.heading_rad if body else 0.0)
        speed_dir = -1.0 if (not vel_ignore and (not yaw_ignore or not rate_ignore) and msg.vx < 0.0) else 1.0
        if not pos_ignore and vel_ignore and yaw_ignore and rate_ignore:
            if frame == FRAME_LOCAL_NED:
                n, e = msg.x, msg.y
            elif frame == FRAME_LOCAL_OFFSET_NED:
                n, e = nav.north_m + msg.x, nav.east_m + msg.y
            else:
                c, s = math.cos(nav.heading_rad), math.sin(nav.heading_rad)
                n, e = nav.north_m + c * msg.x - s * msg.y, nav.east_m + s * msg.x + c * msg.y
            self.guided_submode, self._sp_n_m, self._sp_e_m = SUB_POSITION, n, e
            self._accept(t_s, kind=SUB_POSITION, frame=frame, type_mask=mask, north_m=n, east_m=e)
            return []
        if pos_ignore and not vel_ignore and not rate_ignore and yaw_ignore:
            self._turn_rate_and_speed(t_s, speed_dir * speed, msg.yaw_rate, frame, mask)
        elif pos_ignore and vel_ignore and not rate_ignore and yaw_ignore:
            self._turn_rate_and_speed(t_s, 0.0, msg.yaw_rate, frame, mask)
        elif pos_ignore and not vel_ignore and rate_ignore:  # velocity alone or with a heading
            self._heading_and_speed(t_s, heading, speed_dir * speed, frame, mask)
        elif pos_ignore and vel_ignore and not yaw_ignore and rate_ignore:
            self._heading_and_speed(t_s, heading, 0.0, frame, mask)
        else:
            return self._reject(f"type_mask {mask} not supported")
        return []

    def _turn_rate_and_speed(self, t_s: float, speed: float, rate: float, frame: int, mask: int) -> None:
        self.guided_submode = SUB_TURN_RATE_SPEED
        self._sp_speed_m_s, self._sp_turn_rate_rad_s, self._sp_t_s = speed, rate, t_s
        self._accept(t_s, kind=SUB_TURN_RATE_SPEED, frame=frame, type_mask=mask, speed_m_s=speed, yaw_rate_rad_s=rate)

    def _heading_and_speed(self, t_s: float, heading: float, speed: float, frame: int, mask: int) -> None:
        self.guided_submode = SUB_HEADING_SPEED
        self._sp_speed_m_s, self._sp_heading_rad, self._sp_t_s = speed, wrap_angle_rad(heading), t_s
        self._accept(t_s, kind=SUB_HEADING_SPEED, frame=frame, type_mask=mask, speed_m_s=speed, heading_rad=self._sp_heading_rad)

    def _control(self, t_s: float, nav: NavState, out: list[Msg]) -> None:
        a = self.actuation
        mode = self.custom_mode
        cfg = self.cfg
        if mode == ROVER_GUIDED:
            sub = self.guided_submode
            if sub is SUB_TURN_RATE_SPEED or sub is SUB_HEADING_SPEED:
                if t_s - self._sp_t_s > cfg.guided_timeout_s:
                    self.counters["guided_timeouts"] += 1
                    out.append(self._text(mav.MAV_SEVERITY_WARNING, f"target not received last {cfg.guided_timeout_s:g}secs, stopping"))
                    self._stop_or_loiter(nav)
                    sub = self.guided_submode
            if not self.armed:
                a.speed_m_s = a.yaw_rate_rad_s = 0.0
            elif sub is SUB_TURN_RATE_SPEED:
                a.speed_m_s, a.yaw_rate_rad_s = self._sp_speed_m_s, self._sp_turn_rate_rad_s
            elif sub is SUB_HEADING_SPEED:
                a.speed_m_s = self._sp_speed_m_s
                a.yaw_rate_rad_s = heading_rate(nav.heading_rad, self._sp_heading_rad, cfg.yaw_rate_max_rad_s)
            elif sub is SUB_POSITION:
                speed, rate, dist = drive_to_point(nav, self._sp_n_m, self._sp_e_m, cfg.wp_speed_m_s, cfg.yaw_rate_max_rad_s)
                if dist <= cfg.loiter_radius_m:  # arrived: a boat loiters at the destination
                    self.guided_submode = SUB_LOITER
                    self.keeper.reset(self._sp_n_m, self._sp_e_m)
                    speed = rate = 0.0
                a.speed_m_s, a.yaw_rate_rad_s = speed, rate
            elif sub is SUB_LOITER:
                a.speed_m_s, a.yaw_rate_rad_s = self.keeper.command(nav, cfg.wp_speed_m_s, cfg.yaw_rate_max_rad_s)
            else:
                a.speed_m_s = a.yaw_rate_rad_s = 0.0
        elif mode == ROVER_LOITER and self.armed:
            a.speed_m_s, a.yaw_rate_rad_s = self.keeper.command(nav, cfg.wp_speed_m_s, cfg.yaw_rate_max_rad_s)
        else:  # MANUAL, ACRO, STEERING without RC input, HOLD, or disarmed: motors idle
            a.speed_m_s = a.yaw_rate_rad_s = 0.0


# ----------------------------------------------------------------------------- PX4


class Px4Common(Autopilot):
    """PX4's modes, the OFFBOARD stream rule and the COM_OF_LOSS_T failsafe; subclasses read setpoints and control.

    OFFBOARD is accepted only while a setpoint stream is live and has lasted
    ``px4_offboard_min_stream_s``; a stream lost for ``px4_offboard_loss_timeout_s`` in OFFBOARD
    switches to HOLD. Integer parameters go out byte-wise, as PX4 sends them.
    """

    mav_autopilot = mav.MAV_AUTOPILOT_PX4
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

    def _param_table(self) -> ParamTable:
        return {
            "COM_OF_LOSS_T": (self.cfg.px4_offboard_loss_timeout_s, PARAM_REAL32),
            "MAV_TYPE": (float(self.mav_type), PARAM_INT32),
        }

    def _param_wire_value(self, value: float, param_type: int) -> float:
        return value if param_type == PARAM_REAL32 else bytewise_float(int(value))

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
    """PX4 boat (or differential rover, plant ``unicycle``) in OFFBOARD (REFERENCE section 3, PX4)."""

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
    """PX4 quadrotor (plant ``multicopter``: NED velocity + yaw rate through first-order lags, no gravity).

    In OFFBOARD, SET_POSITION_TARGET_LOCAL_NED is read field by field as PX4's trajectory
    setpoint: a field whose ignore bit is set (or that is not finite) is NaN, uncontrolled.
    Per NED axis a position is held by the P loop of :func:`track_position_velocity` with
    the velocity as feed-forward, and a velocity alone is tracked as a velocity: with z
    ignored (type_mask 1479) and vz = 0 a vertical disturbance makes the height drift, with
    z used (1475) the height is held. An axis with neither is refused. BODY_NED rotates
    the velocity, and the horizontal position as an offset from the vehicle, by the heading;
    z is the local NED z in both frames. A yaw rate is applied as the heading rate, else a
    yaw is steered to, else the heading is kept. HOLD and POSCTL (no sticks) hold the 3D
    stopping point; MANUAL without sticks and disarmed: no actuation, it stays where it is.
    """

    def __init__(self, cfg: VehicleSimConfig, t0_s: float, signing_required: bool = False) -> None:
        super().__init__(cfg, t0_s, signing_required)
        nan = math.nan
        self._sp_pos = (nan, nan, nan)
        self._sp_vel = (nan, nan, nan)
        self._sp_yaw = self._sp_yaw_rate = nan
        self.hold_ned_m = (0.0, 0.0, 0.0)  # the HOLD / POSCTL target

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
        if frame == FRAME_BODY_NED:
            c, s = math.cos(nav.heading_rad), math.sin(nav.heading_rad)
            x, y = nav.north_m + c * x - s * y, nav.east_m + s * x + c * y
            vn, ve = c * vn - s * ve, s * vn + c * ve
        pos, vel = (x, y, z), (vn, ve, vd)
        if any(math.isnan(p) and math.isnan(v) for p, v in zip(pos, vel)):
            return self._reject(None)  # an uncontrolled axis: PX4 refuses such a setpoint
        self._stream_received(t_s)
        self._sp_pos, self._sp_vel = pos, vel
        self._sp_yaw, self._sp_yaw_rate = _field(mask, MASK_YAW, msg.yaw), _field(mask, MASK_YAW_RATE, msg.yaw_rate)
        self._accept(
            t_s, kind="trajectory", frame=frame, type_mask=mask, north_m=x, east_m=y, down_m=z,
            vel_n_m_s=vn, vel_e_m_s=ve, vel_d_m_s=vd, yaw_rad=self._sp_yaw, yaw_rate_rad_s=self._sp_yaw_rate,
        )  # fmt: skip
        return []

    def _control(self, t_s: float, nav: NavState, out: list[Msg]) -> None:
        a = self.actuation
        cfg = self.cfg
        mode = self._offboard_loss(t_s, nav, out)
        vmax, wmax = cfg.speed_max_m_s, cfg.vertical_speed_max_m_s
        if not self.armed or mode == PX4_MANUAL:
            a.zero()
        elif mode == PX4_OFFBOARD:
            a.vel_n_m_s, a.vel_e_m_s, a.vel_d_m_s = track_position_velocity(nav, self._sp_pos, self._sp_vel, vmax, wmax)
            if not math.isnan(self._sp_yaw_rate):
                a.yaw_rate_rad_s = self._sp_yaw_rate
            elif not math.isnan(self._sp_yaw):
                a.yaw_rate_rad_s = heading_rate(nav.heading_rad, self._sp_yaw, cfg.yaw_rate_max_rad_s)
            else:
                a.yaw_rate_rad_s = 0.0
        else:  # HOLD, POSCTL
            a.vel_n_m_s, a.vel_e_m_s, a.vel_d_m_s = velocity_to_point(nav, self.hold_ned_m, vmax, wmax)
            a.yaw_rate_rad_s = 0.0


# ----------------------------------------------------------------------------- ned_velocity (ArduSub-like ROV)

SUB_STABILIZE, SUB_ALT_HOLD, SUB_GUIDED, SUB_POSHOLD, SUB_MANUAL = 0, 2, 4, 16, 19
SUB_VELOCITY = "velocity"
SUB_POSVEL = "position_velocity"
SUB_HOLD = "hold"


class NedVelocityAutopilot(Autopilot):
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

    def _param_table(self) -> ParamTable:
        return {
            "FRAME_CONFIG": (1.0, PARAM_INT8),  # vectored
            "WPNAV_SPEED": (100.0, PARAM_REAL32),  # cm/s
            "FS_PILOT_INPUT": (2.0, PARAM_INT8),
        }

    def _mode_refusal(self, mode: int) -> tuple[int, list[Msg]]:
        text = f"Mode change failed: {self.modes[mode]} requires position"
        return mav.MAV_RESULT_FAILED, [self._text(mav.MAV_SEVERITY_WARNING, text)]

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


def make_autopilot(cfg: VehicleSimConfig, t0_s: float, signing_required: bool = False) -> Autopilot:
    """The autopilot of ``cfg.dialect`` (and, for PX4, of the plant)."""
    if cfg.plant == "multicopter":
        return Px4MulticopterAutopilot(cfg, t0_s, signing_required)
    cls = {"ardupilot": RoverAutopilot, "px4": Px4Autopilot, "ned_velocity": NedVelocityAutopilot}[cfg.dialect]
    return cls(cfg, t0_s, signing_required)
