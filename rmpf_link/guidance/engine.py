"""The daemon's logic for a MAVLink autopilot, without I/O: messages in, messages and log records out.

:class:`DaemonEngine` owns :class:`~rmpf_link.guidance.tick.Guidance` (through
:class:`~rmpf_link.guidance.engine_base.EngineBase`, with the target side) and
:class:`~rmpf_link.mavlink.autopilot_client.AutopilotClient`. The shell feeds it MAVLink
messages and target datums with their arrival times and calls :meth:`DaemonEngine.tick`
at the loop rate; it sends what the tick returns and appends the record
(:mod:`rmpf_link.guidance.record`) to the flight log.

Engagement rules (docs/safety.md, "Transitions, engaging, hand-over"):
- it streams only in ENGAGED / TARGET_LOST, i.e. while the HEARTBEAT says armed + guided;
- with ``auto_engage`` it switches to guided and arms itself only at start-up, only a vehicle
  it first saw *disarmed*, retrying every ``engage_retry_s`` until the HEARTBEAT agrees (an ACK
  is not proof); it sends the arm command only once the HEARTBEAT shows the guided mode, and
  if a vehicle it armed shows another mode before the first ENGAGED tick, it disarms it and
  says why; once the vehicle has been engaged, or a pilot holds it armed in another mode,
  auto-engage is off for good (a pilot's take-over is never undone, never answered by a disarm);
- a restarted daemon finding the vehicle armed + guided simply resumes streaming;
- after the autopilot's own failsafe took a vehicle it was flying out of the guided mode, it asks
  for that mode again once the failsafe has cleared, only with ``safety.resume_after_failsafe``
  (:mod:`rmpf_link.safety.failsafe` decides; never after a pilot's change, never an arm).

Steering (``vehicle.steering``, :mod:`rmpf_link.control.steering`): ``auto`` identifies the class from
the HEARTBEAT and, on an ArduPilot rover or boat, its SERVOn_FUNCTION parameters (read here with
PARAM_REQUEST_READ), using ``rudder`` until then; each decision is logged and sent as a
STATUSTEXT. A fixed-wing is refused: nothing is streamed and auto-engage never acts
(:attr:`DaemonEngine.refusal`; the daemon exits with code 3). A ``holonomic`` vehicle in planar
mode holds the height it had when it engaged: PX4 gets the z position in the setpoint (its own
position loop holds it); ArduPilot and ``ned_velocity`` ignore a position group with any bit
set, so they get vz = k (z_engaged - z), clipped, from LOCAL_POSITION_NED.

3D (n = 3), docs/3d.md: a vehicle that tracks a NED velocity and a heading rate (ROV, copter)
holds its own pitch and roll near zero, so its ATTITUDE cannot be the law's body frame. With
``daemon.body_frame_3d: upright`` (the default) the daemon carries R_v = Rz(psi) Ry(theta)
itself (:mod:`rmpf_link.control.frame3d`): level at the vehicle's heading when it engages, then
advanced by the law's w_y, w_z, so it never rolls. It sends the NED velocity v_f R_v e1 and an
earth-frame heading rate that turns the vehicle's nose to that velocity's horizontal direction
(held while that speed is small); the position always comes from LOCAL_POSITION_NED, the
vehicle's heading (logged, and fed back) from ATTITUDE. ``attitude`` takes R_v from ATTITUDE
instead (a vehicle that really pitches and rolls as the law asks), and sends w_z as the rate.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rmpf_link.config import Config
from rmpf_link.control import frame3d
from rmpf_link.control import steering as steering_id
from rmpf_link.guidance.engine_base import EngineBase, Severity, TickOutput
from rmpf_link.guidance.tick_io import TickResult, VehicleStatus
from rmpf_link.mavlink.autopilot_client import (
    SEVERITY_CRITICAL,
    SEVERITY_INFO,
    SEVERITY_WARNING,
    AutopilotClient,
    Message,
)
from rmpf_link.mavlink.gcs_messages import describe_request
from rmpf_link.model.poses import VehiclePose
from rmpf_link.safety import failsafe
from rmpf_link.safety.states import STREAMING_STATES, State

NAMED_VALUE_PERIOD_S = 1.0
PILOT_INPUT_PARAM = "FS_PILOT_INPUT"
SEVERITIES = {"info": SEVERITY_INFO, "warning": SEVERITY_WARNING, "critical": SEVERITY_CRITICAL}


class DaemonEngine(EngineBase):
    """The daemon's logic between its links, without I/O: no socket, no thread, no clock.

    Inputs are calls with the time on the daemon's monotonic clock: :meth:`on_autopilot` for every
    message from the autopilot, :meth:`on_target_datum` for every datum of the target link (wire
    bytes, or a MAVLink FOLLOW_TARGET / GLOBAL_POSITION_INT that the link has parsed), and
    :meth:`tick` at the loop rate, which returns the messages to send and the flight-log record.
    The daemon loop (:mod:`rmpf_link.daemon.loop`) and the lockstep world (:mod:`sim.worlds.lockstep`)
    drive the same engine; neither adds logic of its own.
    """

    def __init__(
        self, cfg: Config, hmac_key: bytes | None = None, auto_engage: bool | None = None, team_key: bytes | None = None
    ) -> None:
        super().__init__(cfg, hmac_key, auto_engage, team_key)
        self.client = AutopilotClient(cfg.autopilot_link, n=cfg.controller.n)
        self._engage_allowed = self.auto_engage
        self._next_engage_s = -math.inf
        self._next_named_s = -math.inf
        self._seen_vehicle = False
        self.engage_requests_sent = 0
        self._upright_configured = cfg.controller.n == 3 and cfg.daemon.body_frame_3d == "upright"
        self._frame: frame3d.UprightFrame | None = None  # the law's 3D body frame while streaming
        self._heading_ref_rad: float | None = None  # 3D: the heading the vehicle is steered to
        self.last_heading_command: frame3d.HeadingCommand | None = None
        self.steering_decision = steering_id.UNIDENTIFIED  # configured or not, decided at the first HEARTBEAT
        self._ever_engaged = False
        self._armed_by_us = False  # an arm command was sent and the vehicle has not been engaged since
        self.disarms_sent = 0
        self._hold_down_m: float | None = None  # holonomic, planar: the z (NED) to hold while streaming
        self.pilot_input_failsafe: str | None = None  # ArduSub's FS_PILOT_INPUT: off, warn, disarm, unknown
        s = cfg.safety
        self.resume = failsafe.FailsafeResume(
            failsafe.ResumeRules(s.resume_after_failsafe, s.resume_healthy_s, s.resume_max_attempts, cfg.daemon.engage_retry_s)
        )
        self._evidence_of: tuple[tuple[Any, ...], failsafe.Evidence] | None = None  # (what it was built from, evidence)

    @property
    def _upright_3d(self) -> bool:
        """The law (8) in 3D on the daemon's upright frame (not a holonomic vehicle flown by its velocity)."""
        return self._upright_configured and not self.guidance.fully_actuated

    # ------------------------------------------------------------------ inputs
    def on_autopilot(self, msg: Message, now_s: float) -> None:
        """One MAVLink message from the autopilot, received at ``now_s``."""
        self.client.on_message(msg, now_s)
        if msg.get_type() == "GPS_GLOBAL_ORIGIN":
            self.guidance.intake.origin = self.client.view.origin

    # ------------------------------------------------------------------ the tick
    def vehicle_status(self, now_s: float) -> VehicleStatus:
        c = self.client
        pose = c.pose()
        heading = c.view.attitude_rpy_rad[2] if c.view.attitude_rpy_rad is not None else None
        if self._upright_3d and pose is not None:
            if self._frame is None or self.guidance.state not in STREAMING_STATES:
                self._frame = frame3d.UprightFrame(pose.heading_rad)  # level, at the vehicle's heading
            pose = VehiclePose(pose.pos_ned_m, self._frame.rot())
        return VehicleStatus(c.heartbeat_age_s(now_s), c.view.armed, c.guided, pose, c.pose_age_s(now_s), heading)

    def tick(self, now_s: float, wall_minus_mono_s: float = 0.0) -> TickOutput:
        """One tick at ``now_s``; ``wall_minus_mono_s`` (UNIX minus monotonic time) stamps the team message."""
        c = self.client
        messages = c.poll(now_s)
        lines = self._take_lines()
        vehicle = self.vehicle_status(now_s)
        self._identify(now_s, messages, lines)
        self._check_pilot_input_failsafe(now_s, messages, lines)
        self._auto_engage_rules(now_s, vehicle, lines)
        self._disarm_if_armed_outside_guided(vehicle, messages, lines)
        result = self.guidance.tick(now_s, vehicle)
        now_unix_s = now_s + wall_minus_mono_s
        self._report_progress(now_unix_s, self._fresh(vehicle), messages, lines)
        self._report_rejections(now_s, now_unix_s, messages, lines)
        self._report_transition(result, now_unix_s, messages, lines)
        self._resume_after_failsafe(now_s, vehicle, result, messages, lines)
        streaming = result.state in STREAMING_STATES
        if streaming:
            self._engage_allowed = False
            self._ever_engaged = True
            self._armed_by_us = False
        holds_height = self.guidance.n == 2 and self.guidance.steering == "holonomic" and c.view.pos_ned_m is not None
        if not (streaming and holds_height):
            self._hold_down_m = None
        elif self._hold_down_m is None:
            self._hold_down_m = float(c.view.pos_ned_m[2])  # the height it was engaged at
            lines.append(f"holding the height it was engaged at: {-self._hold_down_m:.2f} m up (z {self._hold_down_m:.2f} m)")
        standing_by = result.state == State.STANDBY and result.estimate.status != "uninitialised" and self.refusal is None
        if standing_by and c.dialect == "px4" and self._fresh(vehicle):
            # PX4 enters OFFBOARD only while a setpoint stream exists: stop setpoints (ignored outside
            # OFFBOARD) let a pilot hand over, and auto-engage switch, at any time
            messages.append(c.zero_setpoint(now_s, float(c.view.pos_ned_m[2]) if holds_height else None))
        if self._engage_allowed and standing_by:
            if now_s >= self._next_engage_s and self._fresh(vehicle):
                reqs = c.engage_requests()
                if reqs:
                    messages.extend(reqs)
                    self.engage_requests_sent += 1
                    self._armed_by_us |= any(describe_request(m) == "arm" for m in reqs)
                    lines.append("auto-engage: requesting " + ", ".join(describe_request(m) for m in reqs))
                self._next_engage_s = now_s + self.cfg.daemon.engage_retry_s
        self.last_heading_command = None
        if result.setpoint is None:
            self._heading_ref_rad = None
        elif vehicle.pose is not None:
            messages.append(self._setpoint(result.setpoint, vehicle, now_s))
            if self._upright_3d and self._frame is not None and result.command is not None:
                h = 1.0 / self.cfg.daemon.rate_hz
                self._frame = frame3d.advance(self._frame, float(result.command[2]), float(result.command[3]), h)
        if result.step is not None and now_s >= self._next_named_s:
            messages.extend(c.named_values(now_s, {"rmpf_err": result.step.e_norm_m, "rmpf_gdot": result.step.gamma_dot}))
            self._next_named_s = now_s + NAMED_VALUE_PERIOD_S
        heading_cmd = self.last_heading_command if result.heading is None else result.heading
        return self._output(now_s, wall_minus_mono_s, vehicle, result, messages, lines, heading_cmd)

    def operator_texts(self, text: str, severity: Severity, now_unix_s: float) -> list[Message]:
        """STATUSTEXT (MAVLink 2 chunks for a long text)."""
        return self.client.statustexts(text, SEVERITIES[severity])

    def _fresh(self, vehicle: VehicleStatus) -> bool:
        """The autopilot's HEARTBEAT is recent enough to act on (``autopilot_link.heartbeat_timeout_s``)."""
        return vehicle.heartbeat_age_s <= self.cfg.autopilot_link.heartbeat_timeout_s

    def _setpoint(self, u: np.ndarray, vehicle: VehicleStatus, now_s: float) -> Message:
        """The setpoint message: 3D with the heading command, planar with a holonomic vehicle's height hold."""
        c, hold, pose = self.client, self._hold_down_m, vehicle.pose
        assert pose is not None
        if self._upright_3d and self._frame is not None:
            vel = float(u[0]) * pose.rot[:, 0]
            ref = self._heading_ref_rad
            cmd = frame3d.heading_command(
                self.guidance.heading_params, vel, self._frame.heading_rate_rad_s(float(u[3])), vehicle.heading_rad,
                ref if ref is not None else (vehicle.heading_rad if vehicle.heading_rad is not None else pose.heading_rad),
            )  # fmt: skip
            self._heading_ref_rad = cmd.reference_rad
            self.last_heading_command = cmd
            return c.setpoint(u, pose, now_s, yaw_rate_rad_s=cmd.rate_rad_s)
        vel = u[: self.guidance.n] if self.guidance.fully_actuated else None  # [velocity, heading rate] (holonomic.py)
        if hold is None:
            return c.setpoint(u, pose, now_s, vel_ned_m_s=vel)
        if c.dialect == "px4":
            return c.setpoint(u, pose, now_s, z_m=hold, vel_ned_m_s=vel)
        v = self.cfg.vehicle
        z = float(c.view.pos_ned_m[2]) if c.view.pos_ned_m is not None else hold
        vz = max(-v.vertical_speed_max_m_s, min(v.vertical_speed_max_m_s, v.height_gain_1_s * (hold - z)))
        return c.setpoint(u, pose, now_s, vz_m_s=vz, vel_ned_m_s=vel)

    def _identify(self, now_s: float, messages: list[Message], lines: list[str]) -> None:
        """Update the steering decision from the HEARTBEAT and the parameters read; say when it changes.

        A final decision is kept: a vehicle does not change its type, and a stray or forged
        HEARTBEAT with another MAV_TYPE must not change the law's actuation (or refuse the vehicle).
        """
        view = self.client.view
        if view.mav_type is None or self.steering_decision.final:
            return
        d = steering_id.identify(
            view.autopilot, view.mav_type, view.params, self.client.params_done(now_s), self.cfg.vehicle.steering
        )
        if d.needs_params:
            self.client.request_params(steering_id.SERVO_FUNCTION_PARAMS)
        if d == self.steering_decision:
            return
        self.steering_decision = d
        if d.refused is not None:
            self.refusal = d.refused
            self.guidance.unsupported = d.refused
            self._engage_allowed = False
            lines.append(f"error: vehicle not supported: {d.refused}")
            messages.extend(self.client.statustexts(f"RMPF refused: {d.refused}", SEVERITY_CRITICAL))
            return
        self.guidance.set_steering(d.steering)
        lines.append(f"steering {d.steering}: {d.reason}")
        messages.extend(self.client.statustexts(f"RMPF steering {d.steering}: {d.reason}", SEVERITY_INFO))

    def _check_pilot_input_failsafe(self, now_s: float, messages: list[Message], lines: list[str]) -> None:
        """ArduSub: read FS_PILOT_INPUT once and say what it means under this daemon (docs/3d.md).

        ArduSub disarms (2, its default) or warns (1) 3 s after the last pilot input, in GUIDED
        too: the daemon sends no MANUAL_CONTROL, so a ground station with a joystick must, or the
        parameter must be changed. The daemon does not change it: that is the operator's call.
        """
        c = self.client
        if self.pilot_input_failsafe is not None or not c.is_ardusub:
            return
        value = c.view.params.get(PILOT_INPUT_PARAM)
        if value is None:
            c.request_params((PILOT_INPUT_PARAM,))
            if c.params_done(now_s):
                self.pilot_input_failsafe = "unknown"
                lines.append(f"warning: {PILOT_INPUT_PARAM} could not be read; ArduSub disarms 3 s after the last pilot input by default")
            return
        action = int(value)
        self.pilot_input_failsafe = {0: "off", 1: "warn"}.get(action, "disarm")
        if action == 0:
            lines.append(f"{PILOT_INPUT_PARAM} 0: the pilot-input failsafe is off")
            return
        what = "disarms" if self.pilot_input_failsafe == "disarm" else "warns"
        text = (
            f"{PILOT_INPUT_PARAM} {action}: ArduSub {what} 3 s after the last pilot input, also in GUIDED; "
            "keep a joystick ground station connected (MANUAL_CONTROL) or set it to 0"
        )
        lines.append(f"warning: {text}")
        messages.extend(c.statustexts(f"RMPF {text}", SEVERITY_WARNING))

    def _resume_after_failsafe(
        self, now_s: float, vehicle: VehicleStatus, result: TickResult, messages: list[Message], lines: list[str]
    ) -> None:
        """The failsafe-resume rule's decision this tick (docs/safety.md): logged, told, and its mode request sent."""
        c, v = self.client, self.client.view
        evidence = self._evidence()
        pose_fresh = vehicle.pose is not None and vehicle.pose_age_s <= self.cfg.daemon.pose_timeout_s
        can_fly = result.estimate.status == "tracking" and pose_fresh and self.refusal is None
        obs = failsafe.Observation(
            now_s, self._fresh(vehicle), v.heartbeat_at_s, vehicle.armed, v.custom_mode, c.mode_name(v.custom_mode),
            vehicle.guided, result.state in STREAMING_STATES, can_fly,
        )  # fmt: skip
        decision = self.resume.step(obs, evidence)
        if decision.note is not None:
            lines.append(f"{'warning: ' if decision.severity == 'warning' else ''}failsafe: {decision.note}")
            messages.extend(c.statustexts(f"RMPF {decision.note}", SEVERITIES[decision.severity]))
        if decision.request_guided:
            messages.append(c.guided_request())

    def _evidence(self) -> failsafe.Evidence:
        """The failsafe evidence in the client's view; rebuilt only when a report in it changed (it is read every tick)."""
        c, v = self.client, self.client.view
        mode = v.current_mode
        key = (len(v.texts), v.texts[-1] if v.texts else None, v.ekf_report, v.sys_status, mode,
               mode is not None and c.is_guided_mode(mode[2]))  # fmt: skip
        if self._evidence_of is not None and self._evidence_of[0] == key:
            return self._evidence_of[1]
        evidence = failsafe.Evidence(
            texts=tuple(failsafe.StatusText(t, sev, text) for t, sev, text in v.texts),
            ekf=failsafe.EkfReport(*v.ekf_report) if v.ekf_report is not None else None,
            sys=failsafe.SysReport(*v.sys_status) if v.sys_status is not None else None,
            mode=failsafe.ModeReport(mode[0], mode[1], key[-1]) if mode is not None else None,
        )
        self._evidence_of = (key, evidence)
        return evidence

    def _disarm_if_armed_outside_guided(
        self, vehicle: VehicleStatus, messages: list[Message], lines: list[str]
    ) -> None:
        """A vehicle this daemon armed, showing another mode before its first ENGAGED tick, is disarmed."""
        if not (self._armed_by_us and not self._ever_engaged and vehicle.armed and not vehicle.guided):
            return
        if not self._fresh(vehicle):
            return
        self._armed_by_us = False
        self._engage_allowed = False
        self.disarms_sent += 1
        why = f"armed by rmpf_link but in mode {self.client.view.custom_mode}, not the guided mode: disarming"
        lines.append(f"auto-engage: {why}")
        messages.append(self.client.disarm())
        messages.extend(self.client.statustexts(f"RMPF {why}", SEVERITY_WARNING))

    def _auto_engage_rules(self, now_s: float, vehicle: VehicleStatus, lines: list[str]) -> None:
        fresh = self._fresh(vehicle)
        if not fresh:
            return
        if not self._seen_vehicle:
            self._seen_vehicle = True
            if self._engage_allowed and vehicle.armed and not vehicle.guided:
                self._engage_allowed = False
                lines.append("auto-engage off: the vehicle is armed in another mode (a pilot has it)")

    def summary(self, duration_s: float) -> dict[str, Any]:
        """The ``summary.json`` of a run: the common part and the MAVLink engagement's counters."""
        return {
            **super().summary(duration_s),
            "engage_requests_sent": self.engage_requests_sent,
            "steering": {"class": self.guidance.steering, "reason": self.steering_decision.reason, "refused": self.refusal},
            "disarms_sent": self.disarms_sent,
            "pilot_input_failsafe": self.pilot_input_failsafe,
            "failsafe_resume": self.resume.summary(),
        }

    def autopilot_summary(self) -> dict[str, Any]:
        return {"protocol": "mavlink", "dialect": self.client.dialect, **self.client.counters}
