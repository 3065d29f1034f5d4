"""The guidance tick: intake -> estimator -> state machine -> law (8) -> envelope -> ramp (no I/O).

The state machine is :mod:`rmpf_link.safety.states`; the envelope, the stand-off and the
engage ramp are the pure functions of :mod:`rmpf_link.safety.envelope`; the actuation rules
for vehicles that turn only with way on are :mod:`rmpf_link.control.actuation`.

:class:`Guidance` is driven by the loop (or a test) with explicit times on the daemon's
monotonic clock: ``on_target_*`` as samples arrive (the estimator is updated at once, at the
sample's source time), ``tick(now, vehicle)`` at the loop rate. It returns what to send
(or ``None``: do not stream) and a log record; it never touches a socket or a clock.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from rmpf_link.analysis.smoothness import SUMMARY_SKIP_S, SmoothnessMeter
from rmpf_link.codec.wire import TargetSample
from rmpf_link.config import Config
from rmpf_link.control import actuation, approach, frame3d, holonomic, progress
from rmpf_link.control.actuation import ActuationParams, SteeringClass
from rmpf_link.control import separation
from rmpf_link.control.coordination import steerage_rate_m_s
from rmpf_link.control.separation import SeparationParams
from rmpf_link.control.factory import make_controller, path_from_config
from rmpf_link.control.protocol import Controller
from rmpf_link.control.shaping import shape, shaping_params
from rmpf_link.control.step import StepOutput
from rmpf_link.estimation import make_estimator
from rmpf_link.estimation.coasting import CoastTally
from rmpf_link.estimation.types import TargetEstimate
from rmpf_link.guidance.intake import IntakeParams, TargetIntake, Verdict
from rmpf_link.guidance.separation import TeamSeparation
from rmpf_link.guidance.team import TeamMember, target_frame_position_m
from rmpf_link.guidance.tick_io import TickResult, VehicleStatus
from rmpf_link.model.geometry import Array
from rmpf_link.model.laws import feedforward
from rmpf_link.model.paths import nearest_gamma
from rmpf_link.model.poses import TargetState, VehiclePose
from rmpf_link.safety.envelope import (
    envelope_violation,
    ramp_command,
    ramp_fraction,
    standoff_command,
    standoff_command_3d,
    standoff_velocity,
)
from rmpf_link.safety.states import STREAMING_STATES, Inputs, State, Transition, next_state

RMS_WINDOW_S = 60.0


class Guidance:
    """The daemon's guidance logic and its state between ticks; no sockets, no clock, times passed in.

    It holds the target intake and estimator, the engagement state (:mod:`rmpf_link.safety.states`),
    the law with its path (:func:`~rmpf_link.control.factory.make_controller`, or for a holonomic
    vehicle the fully actuated law of :mod:`rmpf_link.control.holonomic`), the rates of (5)
    (:mod:`rmpf_link.control.progress`), the vehicle's steering class for actuation and shaping,
    and the counters the status and the flight log report (``setpoints``, ``standoff_overrides``,
    ``actuation_ticks``, ``shaped_ticks``, ``transitions``, time in each state, ``smoothness``).
    """

    def __init__(self, cfg: Config, hmac_key: bytes | None = None, team_key: bytes | None = None) -> None:
        cfg = cfg.with_feed_defaults()  # the target feed's timeouts where the config leaves them unset
        self.cfg = cfg
        self.n = cfg.controller.n
        self.progress = progress.plan(cfg, cfg.team.max_rate_m_s if cfg.team.enabled else 0.0)
        self.params = progress.law_params(cfg, self.progress)
        self.path = path_from_config(cfg.path)
        self._eye = np.eye(self.n)  # NED as the "body" frame of feedforward (the yield floor, (T-4'))
        self._underactuated = make_controller(self.params, self.path)
        self.controller: Controller = self._underactuated
        self.estimator = make_estimator(cfg.estimator)
        tl = cfg.target_link
        self.intake = TargetIntake(
            IntakeParams(tl.max_age_s, tl.max_target_speed_m_s, tl.gate_margin_m, hmac_key=hmac_key)
        )
        self.state = State.DISCONNECTED
        self.time_in_state_s: dict[str, float] = {s.value: 0.0 for s in State}
        self.transitions: list[Transition] = []
        self.setpoints = 0
        self.standoff_overrides = 0
        self.shaped_ticks = 0
        self.actuation_ticks = {actuation.MODE_SPEED_FLOOR: 0, actuation.MODE_TURN_BEHIND: 0}
        self.unsupported: str | None = None  # the vehicle cannot be flown by this law: never stream
        self.team = (  # this member's side of the team (docs/team.md), None: no team
            TeamMember(cfg.team, cfg.path, self.params.gamma_dot_d_m_s, team_key) if cfg.team.enabled else None
        )
        v = cfg.vehicle
        self.heading_params = frame3d.HeadingParams(v.heading_gain_1_s, v.heading_hold_speed_m_s, cfg.controller.limits.yaw_rate_max_rad_s)
        self._heading_ref_rad: float | None = None
        self._turn_side = 0
        self.actuation_params = ActuationParams.from_config(cfg, "rudder" if cfg.vehicle.steering == "auto" else cfg.vehicle.steering)
        self.shaping = shaping_params(v.shaping, self.actuation_params.steering)
        self._set_law()
        self._separation = TeamSeparation(cfg.team, cfg.path.direction)
        self._last_sent: Array | None = None  # the last setpoint sent (shaping), None after a tick that sent nothing
        self._e_bar_m = math.inf  # e_bar of (P-2): ||e_v|| low-passed, inf until the first streamed tick
        self._last_tick: float | None = None
        self._engaged_at: float | None = None
        self._lost_since: float | None = None
        self._errors: deque[tuple[float, float]] = deque()
        self.last_error_m: float | None = None
        self.smoothness = SmoothnessMeter()  # summary.json: over the engaged time after its first SUMMARY_SKIP_S
        self.coasting = CoastTally()  # summary.json: the target's coasts (estimation/coasting.py)
        self.engaged_time_s = 0.0

    # ------------------------------------------------------------------ the vehicle
    @property
    def steering(self) -> SteeringClass:
        return self.actuation_params.steering

    @property
    def fully_actuated(self) -> bool:
        """The vehicle is flown by its velocity (:mod:`rmpf_link.control.holonomic`), not by the law (8)."""
        return self.controller is not self._underactuated

    def set_steering(self, steering: SteeringClass) -> None:
        """The vehicle's steering class (identified by the engine, or configured): its actuation, shaping and law."""
        if steering != self.actuation_params.steering:
            self.actuation_params = ActuationParams.from_config(self.cfg, steering)
            self.shaping = shaping_params(self.cfg.vehicle.shaping, steering)
            self._turn_side = 0
            self._set_law()

    def _set_law(self) -> None:
        """A holonomic vehicle gets the fully actuated law (``vehicle.holonomic.law: velocity``) over a link that
        takes a velocity vector (MAVLink; a DUNE vehicle takes a speed and a heading rate); any other, the law (8)."""
        fully = (
            self.steering == "holonomic"
            and self.cfg.vehicle.holonomic.law == "velocity"
            and self.cfg.autopilot_link.protocol == "mavlink"
        )
        if fully == self.fully_actuated:
            return
        self.controller = (
            holonomic.HolonomicController(self.params, self.path, self.cfg.vehicle.vertical_speed_max_m_s)
            if fully else self._underactuated
        )  # fmt: skip

    # ------------------------------------------------------------------ target input
    def last_target_heading_rad(self) -> float:
        """The estimated heading (for MAVLink targets that do not report theirs)."""
        return float(self.estimator.estimate(self._last_tick or 0.0).heading_rad) if self.intake.accepted else 0.0

    def on_target_bytes(self, payload: bytes, arrival_mono_s: float, wall_minus_mono_s: float) -> Verdict:
        """A wire-format sample arrived: validate, then fuse at once."""
        return self._fuse(self.intake.accept_bytes(payload, arrival_mono_s, wall_minus_mono_s))

    def on_target_sample(
        self, sample: TargetSample, arrival_mono_s: float, wall_minus_mono_s: float, authenticated: bool = False
    ) -> Verdict:
        """A sample already decoded by its link (e.g. MAVLink FOLLOW_TARGET): validate, then fuse."""
        return self._fuse(self.intake.accept_sample(sample, arrival_mono_s, wall_minus_mono_s, authenticated))

    def _fuse(self, verdict: Verdict) -> Verdict:
        if verdict.measurement is not None:
            self.estimator.update(verdict.measurement)
        return verdict

    # ------------------------------------------------------------------ the tick
    def tick(self, now_s: float, vehicle: VehicleStatus) -> TickResult:
        """One tick at ``now_s`` (the daemon's monotonic clock) with what the autopilot link knows."""
        dt = 0.0 if self._last_tick is None else max(0.0, now_s - self._last_tick)
        if self._last_tick is not None:
            self.time_in_state_s[self.state.value] += dt
        self._last_tick = now_s
        self.estimator.predict(now_s)
        est = self.estimator.estimate(now_s)
        self.coasting.add(est)
        if est.status == "lost":
            self._lost_since = now_s if self._lost_since is None else self._lost_since
        else:
            self._lost_since = None
        envelope = None
        if vehicle.pose is not None and est.status != "uninitialised":
            s = self.cfg.safety
            envelope = envelope_violation(
                vehicle.pose.pos_ned_m, est.pos_ned_m, s.max_range_from_target_m, s.max_range_from_origin_m
            )
        inputs = Inputs(
            heartbeat_fresh=vehicle.heartbeat_age_s <= self.cfg.autopilot_link.heartbeat_timeout_s,
            armed=vehicle.armed,
            guided=vehicle.guided,
            pose_fresh=vehicle.pose is not None and vehicle.pose_age_s <= self.cfg.daemon.pose_timeout_s,
            target_status=est.status,
            target_lost_for_s=0.0 if self._lost_since is None else now_s - self._lost_since,
            hold_timeout_s=self.cfg.safety.hold_timeout_s,
            envelope_violation=envelope,
            unsupported=self.unsupported,
            engaging=vehicle.engaging,
            target_age_s=est.age_s,
            target_coasted_s=est.coasted_s,
            target_pos_std_m=est.pos_std_m,
        )
        new_state, reason = next_state(self.state, inputs)
        transition = None
        if new_state != self.state:
            transition = Transition(self.state, new_state, reason)
            self.transitions.append(transition)
            if new_state in STREAMING_STATES and self.state not in STREAMING_STATES:
                self._engage(now_s, vehicle.pose, est)
            self.state = new_state
        if self.state not in STREAMING_STATES or vehicle.pose is None:
            self._last_sent = None
            self.smoothness.gap()
            return TickResult(self.state, transition, None, None, est, None)

        target = est.target_state(self.n)
        nominal = team_pos = None
        least = -math.inf  # g_low of (P-1'), progress.py: the (T-4') floor where the team's coordination binds it
        if self.team is not None:  # the team's coordination of gamma_dot (docs/team.md); None: alone
            team_pos = target_frame_position_m(vehicle.pose.pos_ned_m, target)
            sep = self.separation
            offset = target.rot[:2, :2].T @ separation.offset_ned_m(sep.side, sep.radius_m, self._heading_rad(vehicle))  # (T-7)
            coord = self.team.coordinate(
                now_s, self.controller.gamma, team_pos, self._yield_floor_m_s(target), (float(offset[0]), float(offset[1]))
            )  # fmt: skip
            nominal = coord.nominal_m_s if coord is not None else None
            least = coord.least_rate_m_s if coord is not None else -math.inf
        law_dt = dt if self._engaged_at != now_s else 0.0
        unconverged = progress.unconverged_fraction(self._e_bar_m, self.params.boundary_layer_m)  # (P-2)
        k_eta = self.progress.k_eta_at(unconverged, nominal, least)
        if self.fully_actuated:
            step = self.controller.step(vehicle.pose, target, law_dt, nominal, k_eta)
        else:  # (J-1) of control/approach.py: the path rate that keeps (8) feasible (steady progress)
            step = self._underactuated.step(vehicle.pose, target, law_dt, nominal, k_eta, self._rate_rule(now_s))
        self._e_bar_m = progress.filtered_error_m(self._e_bar_m, step.e_norm_m, law_dt)
        assert self._engaged_at is not None  # set when the streaming state was entered
        elapsed = now_s - self._engaged_at
        heading = None
        if self.fully_actuated:
            command, override, heading = self._velocity_command(step, vehicle, est, target, elapsed, nominal)
            mode = None
            setpoint = command
        else:
            command, override, mode = self._actuate(step, vehicle.pose, est)
            planar_rudder = self.n == 2 and self.actuation_params.needs_way_on
            command = ramp_command(
                command, elapsed, self.cfg.safety.engage_ramp_s, float(self.params.u_min[0]),
                self.actuation_params if planar_rudder else None,
            )  # fmt: skip
            setpoint = command
            if planar_rudder:  # rule 3: the yaw-rate setpoint scheduled by the speed (pivot/holonomic: r = w)
                setpoint = command.copy()
                setpoint[1] = actuation.yaw_rate_setpoint(self.actuation_params, float(command[0]), float(command[1]))
        at_once = override is not None or mode == actuation.MODE_TURN_BEHIND  # a manoeuvre, not tracking
        setpoint, command = self._shape(setpoint, command, at_once, law_dt, unconverged)
        if heading is not None:  # the heading rate as sent (ramped, shaped)
            heading = frame3d.HeadingCommand(heading.reference_rad, float(setpoint[self.n]), heading.holding)
        self.controller.set_last_command(command)  # the observers see the command sent (the rate it achieves)
        self.setpoints += 1
        self.last_error_m = step.e_norm_m
        self._errors.append((now_s, step.e_norm_m))
        if self.team is not None and self.separation.min_separation_m > 0.0:  # (T-9): after everything else, on what is sent
            separated = self._separation.separate(
                now_s, self.team, self.separation, self.n, vehicle.pose.pos_ned_m, self._heading_rad(vehicle), target,
                step.d_v_hat_ned_m_s, setpoint, command,
            )  # fmt: skip
            if separated is not None:
                setpoint, command = separated
                self._last_sent = setpoint  # the shaping goes on from what was sent
                override = override or "separation"
        while self._errors and self._errors[0][0] < now_s - RMS_WINDOW_S:
            self._errors.popleft()
        self._measure(now_s, law_dt, setpoint, step, nominal)
        return TickResult(self.state, transition, command, step, est, override, setpoint, mode, team_pos, heading)

    # ------------------------------------------------------------------ pieces
    def _shape(self, setpoint: Array, command: Array, at_once: bool, dt: float, unconverged: float) -> tuple[Array, Array]:
        """(S-1), (S-2) of :mod:`rmpf_link.control.shaping` on what is sent, released while unconverged (s of (P-2));
        a stand-off and a turn behind (rule 2 of :mod:`rmpf_link.control.actuation`) go out at once (``at_once``).

        Returns the setpoint and the command the vehicle is made to follow: for a rudder vehicle
        the rate it achieves with the shaped setpoint, w = a(v) r (rule 3 inverted), so the
        observers are driven by what was sent.
        """
        k = self.n if self.fully_actuated else 1
        shaped = setpoint if at_once else shape(self.shaping, setpoint, self._last_sent, dt, k, unconverged)
        self._last_sent = shaped
        if shaped is setpoint:
            return setpoint, command
        self.shaped_ticks += any(a != b for a, b in zip(shaped.tolist(), setpoint.tolist()))
        if self.n == 2 and self.actuation_params.needs_way_on and not self.fully_actuated:
            v = float(shaped[0])
            return shaped, np.array([v, float(shaped[1]) * actuation.authority(self.actuation_params, v)])
        return shaped, shaped

    def _measure(self, now_s: float, dt: float, setpoint: Array, step: StepOutput, nominal: float | None) -> None:
        """The smoothness of what was sent (``summary.json``), once the engaged time passes ``SUMMARY_SKIP_S``."""
        self.engaged_time_s += dt
        if self.engaged_time_s < SUMMARY_SKIP_S:
            return
        yaw_rate, speed = self.sent_motion(setpoint)
        nominal_m_s = self.params.gamma_dot_d_m_s if nominal is None else nominal
        self.smoothness.add(now_s, yaw_rate, speed, step.gamma_dot, nominal_m_s)

    def sent_motion(self, setpoint: Array) -> tuple[float, float | Array]:
        """(yaw-rate command, forward speed or velocity vector) of a setpoint, as the smoothness figures take them.

        Holonomic (fully actuated): the heading rate and the NED velocity; the law (8): its forward
        speed and its last rate (planar: the yaw-rate setpoint; 3D: w_z).
        """
        if self.fully_actuated:
            return float(setpoint[self.n]), setpoint[: self.n]
        return float(setpoint[-1]), float(setpoint[0])

    def _velocity_command(
        self, step: StepOutput, vehicle: VehicleStatus, est: TargetEstimate, target: TargetState, elapsed_s: float,
        nominal: float | None,
    ) -> tuple[Array, str | None, frame3d.HeadingCommand]:  # fmt: skip
        """A holonomic vehicle's [velocity, heading rate]: (H-2) or its stand-off, ramped, with the heading command.

        The travel direction is p_d's at the nominal rate of (5) (gamma_dot_d, or the team's):
        g_err's share of gamma_dot follows the error, noise included, and the nose need not.
        """
        pose = vehicle.pose
        assert pose is not None
        vel, override = standoff_velocity(
            step.u_sat, pose.pos_ned_m, est.pos_ned_m, self.cfg.safety.min_standoff_m, float(self.params.u_max[0])
        )
        self.standoff_overrides += override is not None
        if self.cfg.vehicle.holonomic.heading == "target":
            ref = holonomic.target_heading(pose.pos_ned_m, vel, target.pos_ned_m, target.vel_ned_m_s)
        else:
            ref = holonomic.travel_heading(
                target.rot, target.vel_ned_m_s, target.omega_rad_s, self.path, step.gamma,
                self.params.gamma_dot_d_m_s if nominal is None else nominal,
                self.cfg.vehicle.heading_hold_speed_m_s,
            )  # fmt: skip
        psi = vehicle.heading_rad if vehicle.heading_rad is not None else pose.heading_rad
        previous = self._heading_ref_rad if self._heading_ref_rad is not None else psi
        heading = frame3d.pointing_command(self.heading_params, ref.reference_rad, ref.rate_rad_s, ref.holding, psi, previous)
        self._heading_ref_rad = heading.reference_rad
        alpha = ramp_fraction(elapsed_s, self.cfg.safety.engage_ramp_s)
        return np.append(alpha * vel, alpha * heading.rate_rad_s), override, heading

    @property
    def separation(self) -> SeparationParams:
        """This member's escape circle and barrier (:mod:`rmpf_link.control.separation`) for its vehicle's steering and law."""
        return self._separation.params(self.actuation_params, self.fully_actuated)

    def _heading_rad(self, vehicle: VehicleStatus) -> float:
        assert vehicle.pose is not None
        return vehicle.heading_rad if vehicle.heading_rad is not None else vehicle.pose.heading_rad

    def _yield_floor_m_s(self, target: TargetState) -> float:
        """(T-4'), docs/team.md: the least rate the team may leave a vehicle that needs way on; -inf for one that can stop."""
        p = self.actuation_params
        if not p.needs_way_on:
            return -math.inf
        gamma = self.controller.gamma
        tangent = self.path.tangent(gamma)
        # the target frame's velocity at the path point: (8)'s feed-forward, in NED, without gamma_dot
        frame_vel = feedforward(self._eye, target.rot, target.vel_ned_m_s, target.omega_rad_s, self.path.position(gamma), tangent, 0.0)
        return steerage_rate_m_s(target.rot @ tangent, frame_vel, p.least_way_on_m_s)

    def controlled_point(self, pose: VehiclePose) -> Array:
        """The point the law steers to p_d: the nose p_v + R_v eps of (6), or for the fully actuated law the vehicle itself."""
        return pose.pos_ned_m if self.fully_actuated else pose.pos_ned_m + pose.rot @ self.params.epsilon_m

    def _engage(self, now_s: float, pose: VehiclePose | None, est: TargetEstimate) -> None:
        """Entering a streaming state: gamma, the observers, the turn side and the shaping restart (the authors' code)."""
        self._turn_side = 0
        self._last_sent = None
        self._e_bar_m = math.inf
        self._heading_ref_rad = None
        gamma0 = 0.0
        start = self.cfg.daemon.start_gamma
        if start != "zero" and pose is not None:
            t = est.target_state(self.n)
            nose = self.controlled_point(pose)
            if start == "join" and not self.fully_actuated:  # (J-2) of control/approach.py
                yaw_max = self.cfg.controller.limits.yaw_rate_max_rad_s
                gamma0 = approach.join_gamma(self.path, nose, pose.rot[:, 0], t, self.params.gamma_dot_d_m_s, yaw_max)
            else:
                gamma0 = nearest_gamma(self.path, t.rot.T @ (nose - t.pos_ned_m))
        self.controller.reset(gamma0)
        self._engaged_at = now_s
        self._separation.restart()

    def _rate_rule(self, now_s: float) -> approach.RateRule | None:
        """(J-1) for the underactuated law under steady progress (None: ``progress: paper``, the law as written).

        A rudder vehicle's turning circle; the engage ramp's alpha on the limits of any other (the ramp keeps a rudder's turn).
        """
        if self.progress.rule != "steady":
            return None
        p = self.actuation_params
        if self.n == 2 and p.needs_way_on:
            return approach.RateRule(p.full_authority_speed_m_s / p.yaw_rate_max_rad_s)
        assert self._engaged_at is not None  # set when the streaming state was entered
        return approach.RateRule(0.0, ramp_fraction(now_s - self._engaged_at, self.cfg.safety.engage_ramp_s))

    def _actuate(self, step: StepOutput, pose: VehiclePose, est: TargetEstimate) -> tuple[Array, str | None, str | None]:
        """The law's saturated command, or the stand-off's, made one the vehicle can act on (planar)."""
        lim = self.cfg.safety.min_standoff_m
        if self.n == 3:
            u3, override3 = standoff_command_3d(
                step.u_sat, pose.pos_ned_m, pose.rot, est.pos_ned_m, lim, self.params.u_min, self.params.u_max
            )
            self.standoff_overrides += override3 is not None
            return u3, override3, None
        u, override, bearing = standoff_command(
            step.u_sat, pose.pos_ned_m, pose.heading_rad, est.pos_ned_m, lim, self.params.u_min, self.params.u_max
        )
        if override is not None:
            self.standoff_overrides += 1
        if bearing is None:
            eps = self.params.epsilon_m
            speed, bearing = actuation.desired_velocity(float(step.u_raw[0]), float(step.u_raw[1]), float(eps[0]), float(eps[1]))
        else:
            speed = float(self.params.u_max[0])  # the stand-off: away at full speed
        a = actuation.actuate(self.actuation_params, self._turn_side, speed, bearing, float(u[0]), float(u[1]))
        self._turn_side = a.turn_side
        if a.mode != actuation.MODE_LAW:
            self.actuation_ticks[a.mode] += 1
        return np.array([a.speed_m_s, a.yaw_rate_rad_s]), override, a.mode

    # ------------------------------------------------------------------ summary
    def mpf_error_summary(self) -> dict[str, float | None]:
        if not self._errors:
            return {"last": self.last_error_m, "rms_last_60s": None}
        e = np.array([x for _, x in self._errors])
        return {"last": self.last_error_m, "rms_last_60s": float(np.sqrt(np.mean(e * e)))}

    def law_summary(self) -> dict[str, object]:
        """``summary.json``'s ``law``: which law flew the vehicle, its shaping limits and how often they acted."""
        return {
            "fully_actuated": self.fully_actuated,
            "heading": self.cfg.vehicle.holonomic.heading if self.fully_actuated else None,
            "shaping": {
                "accel_max_m_s2": self.shaping.accel_max_m_s2,
                "yaw_accel_max_rad_s2": self.shaping.yaw_accel_max_rad_s2,
                "shaped_ticks": self.shaped_ticks,
            },
        }
