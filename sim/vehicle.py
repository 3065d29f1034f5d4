"""The SITL vehicle: a plant (``sim.plants``) driven by an emulated autopilot (``sim.autopilot``).

Steppable in lockstep under a simulated clock, with no sockets: :meth:`Vehicle.handle` takes a
received MAVLink message object and returns the replies; :meth:`Vehicle.advance` integrates
the plant at ``integration_hz`` up to a time and returns the telemetry the streams emitted on
the way. Every returned message carries ``_timestamp`` = its emission time (the attribute
pymavlink gives received messages) and the vehicle's system/component ids in its header.
With ``dialect: dune`` (plant ``lauv``) the messages are IMC message objects instead
(:mod:`sim.autopilot.dune`): ``handle(msg, t_s, via)`` says which port a message reached
(``"udp"`` or ``"discovery"``), each message's header carries its emission time in
``timestamp`` (plus the autopilot's ``unix_offset_s``; a shell re-stamps it when packing) and
``Vehicle.autopilot.recipients(t_s)`` names the nodes to send them to.

Per integration step t -> t + dt: the autopilot updates (events, timeouts, the plant command),
the disturbance is sampled (the current acts only while armed unless
``current_when_disarmed``, as ArduPilot's SIM_TIDE; a DUNE vehicle is always "armed"), the
plant takes one RK4 step (the ``lauv`` also one step of its depth), then the
streams due at t + dt are built from the *reported* navigation solution (truth plus the
optional navigation noise).

What the autopilot knows (``Vehicle.nav``) is the truth, but for a ``multicopter`` the vertical
part of the current stands for an error of its vertical-velocity estimate: it moves the vehicle
(the height drifts unless a height is held) while ``nav.vel_d_m_s``, and so LOCAL_POSITION_NED's
vz, leave it out, as a real PX4 SIH quadrotor's drift went unseen by its velocity loop.
"""

from __future__ import annotations

import math
import random
from typing import Any, NamedTuple

from rmpf_link.config.sim import VehicleSimConfig
from rmpf_link.model.geometry import wrap_angle_rad
from rmpf_link.imc.messages import ImcMessage
from sim.autopilot import make_autopilot
from sim.autopilot.base import Autopilot
from sim.autopilot.dune import DuneAutopilot
from sim.autopilot.messages import Msg
from sim.autopilot.state import NavState
from sim.plants import (
    LAUV,
    DisturbanceParams,
    DisturbanceProcess,
    MulticopterCommand,
    MulticopterParams,
    MulticopterState,
    Ned3dCommand,
    Ned3dParams,
    Ned3dState,
    PlanarParams,
    ackermann_rk4,
    ackermann_turn_rate,
    clip,
    lauv_depth_step,
    planar_rk4,
    saturate_speed,
    step_multicopter,
    step_ned3d,
)


class TruthSample(NamedTuple):
    """Ground truth at ``t_s`` (SI, NED): pose, velocity over ground, current, autopilot state."""

    t_s: float
    pos_ned_m: tuple[float, float, float]
    heading_rad: float
    vel_ned_m_s: tuple[float, float, float]  # over ground, current included
    speed_m_s: float  # forward speed through the water (planar) / horizontal speed through the fluid (3D)
    yaw_rate_rad_s: float  # true heading rate, d_w included
    current_ned_m_s: tuple[float, float, float]
    d_omega_rad_s: float
    mode: str
    custom_mode: int
    armed: bool


def disturbance_params(cfg: VehicleSimConfig) -> DisturbanceParams:
    """The disturbance model of a vehicle config."""
    c = tuple(cfg.current_ned_m_s) + (0.0,) * (3 - len(cfg.current_ned_m_s))
    return DisturbanceParams(
        current_ned_m_s=(float(c[0]), float(c[1]), float(c[2])),
        varying_sigma_m_s=cfg.current_varying_sigma_m_s,
        varying_tau_s=cfg.current_varying_tau_s,
        gust_amplitude_m_s=cfg.gust_amplitude_m_s,
        gust_duration_s=cfg.gust_duration_s,
        gust_mean_interval_s=cfg.gust_mean_interval_s,
        d_omega_rad_s=cfg.d_omega_rad_s,
        seed=cfg.seed,
    )


def planar_params(cfg: VehicleSimConfig) -> PlanarParams:
    """The planar plant of a vehicle config: the ``lauv``'s own constants, else the config's lags and limits."""
    if cfg.plant == "lauv":
        return LAUV
    boat = cfg.plant == "boat"
    return PlanarParams(
        cfg.tau_speed_s, cfg.tau_yaw_rate_s, cfg.speed_min_m_s, cfg.speed_max_m_s, cfg.yaw_rate_max_rad_s,
        cfg.boat_full_authority_speed_m_s if boat else 0.0, cfg.boat_authority_max if boat else 1.0,
        min_turn_radius_m=cfg.ackermann_min_turn_radius_m if cfg.plant == "ackermann" else 0.0,
    )  # fmt: skip


def multicopter_params(cfg: VehicleSimConfig) -> MulticopterParams:
    """The ``multicopter`` plant of a vehicle config."""
    return MulticopterParams(
        attitude_lag_s=cfg.multicopter_attitude_lag_s,
        drag_1_s=cfg.multicopter_drag_1_s,
        tau_yaw_rate_s=cfg.tau_yaw_rate_s,
        yaw_rate_max_rad_s=cfg.yaw_rate_max_rad_s,
    )


class Vehicle:
    """Plant + autopilot under a simulated clock starting at ``t0_s`` (see module doc).

    ``signing_required`` (default: a signing key file is configured) makes the autopilot
    reject and count messages that are not validly signed; verifying signatures is the
    framing layer's job (pymavlink's parser with the key), which marks messages ``_signed``.
    """

    def __init__(self, cfg: VehicleSimConfig, t0_s: float = 0.0, signing_required: bool | None = None) -> None:
        self.cfg = cfg
        self.dt_s = 1.0 / cfg.integration_hz
        self.t_s = t0_s
        self._k = 0  # steps taken: t = t0 + k dt without accumulating rounding
        self._t0_s = t0_s
        required = cfg.signing_key_file is not None if signing_required is None else signing_required
        self.autopilot: Autopilot | DuneAutopilot = make_autopilot(cfg, t0_s, required)
        self.imc = isinstance(self.autopilot, DuneAutopilot)  # IMC message objects, not MAVLink
        self.planar = cfg.plant in ("unicycle", "boat", "ackermann", "lauv")  # ned3d and multicopter: 3D
        self._lauv = cfg.plant == "lauv"  # and its depth
        self._ackermann = cfg.plant == "ackermann"
        self._multicopter = cfg.plant == "multicopter"
        self.disturbance = DisturbanceProcess(disturbance_params(cfg))
        self._noise = random.Random(cfg.seed + 1)
        self._noisy = (cfg.nav_noise_pos_std_m, cfg.nav_noise_heading_std_rad, cfg.nav_noise_vel_std_m_s) != (0.0, 0.0, 0.0)
        p = list(cfg.initial_pos_ned_m) + [0.0] * (3 - len(cfg.initial_pos_ned_m))
        # plant state (floats, updated in place)
        self._n, self._e, self._d = float(p[0]), float(p[1]), float(p[2])
        self._psi = float(cfg.initial_heading_rad)
        self._v = self._r = 0.0  # planar: forward speed and yaw rate
        self._w = 0.0  # lauv: vertical speed (down)
        self._vel = (0.0, 0.0, 0.0)  # ned3d, multicopter: velocity through the fluid
        self._acc = (0.0, 0.0, 0.0)  # multicopter: the thrust's acceleration beyond hover
        pp = self._planar_params = planar_params(cfg)
        self._inv_tau_v = 1.0 / pp.tau_speed_s
        self._inv_tau_r = 1.0 / pp.tau_yaw_rate_s
        self._inv_v_full = 1.0 / pp.full_authority_speed_m_s if pp.full_authority_speed_m_s > 0.0 else 0.0
        self._authority_max = pp.authority_max
        self._inv_r_min = 1.0 / pp.min_turn_radius_m if pp.min_turn_radius_m > 0.0 else 0.0
        self._multicopter_params = multicopter_params(cfg)
        self._ned3d = Ned3dParams(
            cfg.tau_speed_s, cfg.tau_yaw_rate_s, cfg.speed_max_m_s, cfg.vertical_speed_max_m_s, cfg.yaw_rate_max_rad_s
        )
        self.nav = NavState()  # truth, what the autopilot's EKF knows
        self.reported = NavState()  # what the telemetry says
        self._sync_nav()

    # ------------------------------------------------------------------ lockstep API

    def handle(self, msg: Msg | ImcMessage, t_s: float | None = None, via: str = "udp") -> list[Any]:
        """Deliver one received message at ``t_s`` (default: the vehicle's time); returns the replies.

        ``via`` (IMC only): the port it reached, ``"udp"`` (the UDP transport) or ``"discovery"``.
        """
        t = self.t_s if t_s is None else t_s
        ap = self.autopilot
        if isinstance(ap, DuneAutopilot):
            return ap.handle(msg, t, self.nav, via)
        out = ap.handle(msg, t, self.nav)
        for m in out:
            m._timestamp = t
        return out

    def advance(self, t_s: float, stop_on_output: bool = False) -> list[Any]:
        """Integrate up to ``t_s`` (whole steps of ``dt_s``); returns the messages emitted meanwhile.

        ``stop_on_output``: stop after the first step that emits anything (so a caller can deliver
        it at that step's time, as stepping one ``dt_s`` at a time would).
        """
        out: list[Any] = []
        ap = self.autopilot
        act = ap.actuation
        dt = self.dt_s
        n_steps = int(math.floor((t_s - self.t_s) / dt + 1e-9))
        if n_steps <= 0:
            return out
        # loop invariants bound once (the 100 Hz path): methods, the plant's constants
        update, sample, nav, sync_nav = ap.update, self.disturbance.sample, self.nav, self._sync_nav
        when_disarmed = self.cfg.current_when_disarmed
        pp = self._planar_params
        rmax = pp.yaw_rate_max_rad_s
        inv_tau_v, inv_tau_r, inv_v_full, a_max = self._inv_tau_v, self._inv_tau_r, self._inv_v_full, self._authority_max
        unicycle_like = self.planar and not self._ackermann
        stamp = not self.imc  # IMC messages carry their time in the header already
        for _ in range(n_steps):
            t = self.t_s
            events = update(t, nav)
            if events:
                if stamp:
                    for m in events:
                        m._timestamp = t
                out.extend(events)
            d = sample(t, dt, ap.armed or when_disarmed)
            if unicycle_like:
                self._n, self._e, psi, self._v, self._r = planar_rk4(
                    self._n, self._e, self._psi, self._v, self._r,
                    saturate_speed(pp, act.speed_m_s), clip(act.yaw_rate_rad_s, -rmax, rmax),
                    d[0], d[1], d[3], dt, inv_tau_v, inv_tau_r, inv_v_full, a_max,
                )  # fmt: skip
                self._psi = wrap_angle_rad(psi)
                if self._lauv:
                    self._d, self._w = lauv_depth_step(self._d, act.depth_m, dt)
            elif self._ackermann:
                self._n, self._e, psi, self._v, self._r = ackermann_rk4(
                    self._n, self._e, self._psi, self._v, self._r,
                    saturate_speed(pp, act.speed_m_s), clip(act.yaw_rate_rad_s, -rmax, rmax),
                    d[0], d[1], d[3], dt, inv_tau_v, inv_tau_r, self._inv_r_min,
                )  # fmt: skip
                self._psi = wrap_angle_rad(psi)
            elif self._multicopter:
                m = step_multicopter(
                    self._multicopter_params,
                    MulticopterState(self._n, self._e, self._d, self._psi, *self._vel, *self._acc, self._r),
                    MulticopterCommand(act.acc_n_m_s2, act.acc_e_m_s2, act.acc_d_m_s2, act.yaw_rate_rad_s),
                    d,
                    dt,
                )
                self._n, self._e, self._d, self._psi = m.north_m, m.east_m, m.down_m, m.heading_rad
                self._vel, self._acc = (m.vel_n_m_s, m.vel_e_m_s, m.vel_d_m_s), (m.acc_n_m_s2, m.acc_e_m_s2, m.acc_d_m_s2)
                self._r = m.yaw_rate_rad_s
            else:
                x = step_ned3d(
                    self._ned3d,
                    Ned3dState(self._n, self._e, self._d, self._psi, self._vel[0], self._vel[1], self._vel[2], self._r),
                    Ned3dCommand(act.vel_n_m_s, act.vel_e_m_s, act.vel_d_m_s, act.yaw_rate_rad_s),
                    d,
                    dt,
                )
                self._n, self._e, self._d, self._psi = x.north_m, x.east_m, x.down_m, x.heading_rad
                self._vel, self._r = (x.vel_n_m_s, x.vel_e_m_s, x.vel_d_m_s), x.yaw_rate_rad_s
            self._k += 1
            self.t_s = t = self._t0_s + self._k * dt
            sync_nav()
            if t >= ap.next_telemetry_s:
                self._sync_reported()
                msgs = ap.telemetry(t, self.reported)
                if stamp:
                    for m in msgs:
                        m._timestamp = t
                out.extend(msgs)
            if stop_on_output and out:
                break
        return out

    def truth(self) -> TruthSample:
        """Ground truth now."""
        nav, d, ap = self.nav, self.disturbance.current, self.autopilot
        vel_d = nav.vel_d_m_s + d[2] if self._multicopter else nav.vel_d_m_s  # the drift its estimate misses
        return TruthSample(
            self.t_s,
            (self._n, self._e, self._d),
            self._psi,
            (nav.vel_n_m_s, nav.vel_e_m_s, vel_d),
            nav.speed_m_s,
            nav.yaw_rate_rad_s,
            (d[0], d[1], d[2]),
            d[3],
            ap.mode_name,
            ap.custom_mode,
            ap.armed,
        )

    # ------------------------------------------------------------------ internals

    def _sync_nav(self) -> None:
        nav, d = self.nav, self.disturbance.current
        nav.north_m, nav.east_m, nav.down_m, nav.heading_rad = self._n, self._e, self._d, self._psi
        if self.planar:
            v = self._v
            nav.vel_n_m_s = v * math.cos(self._psi) + d[0]
            nav.vel_e_m_s = v * math.sin(self._psi) + d[1]
            nav.vel_d_m_s = self._w  # the lauv's depth rate; a surface vehicle: 0 (the current's vertical part does not move it)
            nav.speed_m_s = v
        else:
            vn, ve, vd = self._vel
            nav.vel_n_m_s, nav.vel_e_m_s = vn + d[0], ve + d[1]
            nav.vel_d_m_s = vd if self._multicopter else vd + d[2]  # multicopter: its estimate misses the drift
            nav.speed_m_s = math.hypot(vn, ve)
        r = ackermann_turn_rate(self._v, self._r, self._inv_r_min) if self._ackermann else self._r
        nav.yaw_rate_rad_s = r + d[3]

    def _sync_reported(self) -> None:
        src, dst = self.nav, self.reported
        dst.north_m, dst.east_m, dst.down_m = src.north_m, src.east_m, src.down_m
        dst.heading_rad, dst.yaw_rate_rad_s, dst.speed_m_s = src.heading_rad, src.yaw_rate_rad_s, src.speed_m_s
        dst.vel_n_m_s, dst.vel_e_m_s, dst.vel_d_m_s = src.vel_n_m_s, src.vel_e_m_s, src.vel_d_m_s
        if self._noisy:
            g = self._noise.gauss
            sp, sh, sv = self.cfg.nav_noise_pos_std_m, self.cfg.nav_noise_heading_std_rad, self.cfg.nav_noise_vel_std_m_s
            dst.north_m += g(0.0, sp) if sp else 0.0
            dst.east_m += g(0.0, sp) if sp else 0.0
            dst.down_m += g(0.0, sp) if sp and not self.planar else 0.0
            dst.heading_rad = wrap_angle_rad(dst.heading_rad + (g(0.0, sh) if sh else 0.0))
            dst.vel_n_m_s += g(0.0, sv) if sv else 0.0
            dst.vel_e_m_s += g(0.0, sv) if sv else 0.0
