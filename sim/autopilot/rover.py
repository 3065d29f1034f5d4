"""ArduPilot Rover, boat frame (or a skid-steer rover, plant ``unicycle``, or a car-like one, ``ackermann``).

Modes MANUAL 0, ACRO 1, STEERING 3, HOLD 4, LOITER 5, GUIDED 15. In GUIDED,
SET_POSITION_TARGET_LOCAL_NED is read as Rover reads it: speed = |(vx, vy)| with the sign of
vx, turn rate = yaw_rate, capped at WP_SPEED; a course or heading is steered to, a position
driven to. GUID_TIMEOUT (3 s) without a setpoint -> "target not received last 3secs,
stopping" and station-keeping. A position mode before navigation is ready (or with the GPS's
position lost) is refused with Rover's quirk (ACK 0, "Flight mode change failed", mode
unchanged). The EKF failsafe (GPS lost: :mod:`sim.autopilot.ekf`) switches LOITER and GUIDED to
HOLD (FS_EKF_ACTION 1, the default; 0: no action), armed; cleared, the mode stays HOLD.
``docs/sitl.md`` has the whole behaviour.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.config.sim import VehicleSimConfig
from rmpf_link.model.geometry import wrap_angle_rad
from sim.autopilot.base import Autopilot
from sim.autopilot.guidance import drive_to_point, heading_rate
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
from sim.autopilot.params import PARAM_INT8, PARAM_INT16, PARAM_REAL32, ParamTable, ardupilot_ekf_params
from sim.autopilot.state import NavState
from sim.plants import clip

SERVO_OUTPUTS = 16
# ArduPilot FRAME_CLASS and SERVOn_FUNCTION values
FRAME_CLASS_ROVER = 1
FRAME_CLASS_BOAT = 2
SERVO_GROUND_STEERING = 26
SERVO_THROTTLE = 70
SERVO_THROTTLE_LEFT = 73
SERVO_THROTTLE_RIGHT = 74


def servo_functions(assigned: dict[int, int]) -> ParamTable:
    """ArduPilot's SERVO1..16_FUNCTION (INT16): the ``assigned`` output -> function, 0 (disabled) elsewhere."""
    return {f"SERVO{n}_FUNCTION": (float(assigned.get(n, 0)), PARAM_INT16) for n in range(1, SERVO_OUTPUTS + 1)}


ROVER_MANUAL, ROVER_ACRO, ROVER_STEERING, ROVER_HOLD, ROVER_LOITER, ROVER_GUIDED = 0, 1, 3, 4, 5, 15

SUB_STOP = "stop"
SUB_LOITER = "loiter"
SUB_TURN_RATE_SPEED = "turn_rate_and_speed"
SUB_HEADING_SPEED = "heading_and_speed"
SUB_POSITION = "position"


class RoverAutopilot(Autopilot):
    """ArduPilot Rover: boat frame, or a skid-steer rover (plant ``unicycle``) or an Ackermann one (``ackermann``).

    The plant shows in HEARTBEAT.type (SURFACE_BOAT / GROUND_ROVER) and in the parameters
    FRAME_CLASS and SERVOn_FUNCTION: rudder (GroundSteering) and Throttle for the boat,
    ThrottleLeft and ThrottleRight for the skid-steer rover, GroundSteering and Throttle on
    FRAME_CLASS 1 for the Ackermann rover.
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
        elif cfg.plant == "ackermann":  # front-wheel steering: it needs way on to turn
            frame, outputs = FRAME_CLASS_ROVER, {1: SERVO_GROUND_STEERING, 3: SERVO_THROTTLE}
        else:
            frame, outputs = FRAME_CLASS_BOAT, {1: SERVO_GROUND_STEERING, 3: SERVO_THROTTLE}
        return {
            "FRAME_CLASS": (float(frame), PARAM_INT8),
            **servo_functions(outputs),
            "WP_SPEED": (cfg.wp_speed_m_s, PARAM_REAL32),
            "GUID_TIMEOUT": (cfg.guided_timeout_s, PARAM_REAL32),
            "FS_EKF_ACTION": (1.0, PARAM_INT8),  # 0 disabled, 1 Hold
            **ardupilot_ekf_params(),
        }

    def _ekf_failsafe_mode(self) -> int | None:
        """Rover's failsafe_ekf_event: HOLD from a mode that needs a position, unless FS_EKF_ACTION is 0."""
        if self.custom_mode not in self.position_modes or int(self.params["FS_EKF_ACTION"][0]) == 0:
            return None
        return ROVER_HOLD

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
