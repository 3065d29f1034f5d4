"""One control tick of robust MPF: path dynamics (5), law (8), FOSM (14), observers (15)-(17).

Functional core: :func:`mpf_step` maps (params, path, state, vehicle pose, target
estimate, dt) to (new state, output) and touches nothing else. :class:`MPFController`
is the thin stateful convenience wrapper used by the daemon and the lockstep sim.

Order inside a tick (the authors' implementation, REFERENCE section 2):
1. observers advanced with the previous tick's *saturated* command and the new pose;
2. p_d, e_v (6), eta (20), g_err, gamma_dot (5) at the current gamma;
3. u_v from (8) with w_v (14) (+ d_hat (17) for FOSM-DO), then per-channel saturation;
4. gamma integrated by forward Euler (never wrapped).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from rmpf_link import laws
from rmpf_link.geometry import Array, so3_exp
from rmpf_link.observers import ObserverState, observer_init, rotational_step, translational_step
from rmpf_link.paths import Path

LawName = Literal["nominal", "fosm", "fosm_do"]


@dataclass(frozen=True)
class LawParams:
    """Explicit parameters of the law; build with :meth:`from_config` or directly."""

    k_p: Array
    epsilon_m: Array
    law: LawName = "fosm_do"
    rho_m_s: float = 0.2
    boundary_layer_m: float = 0.5
    gamma_dot_d_m_s: float = 1.0
    k_eta: float = 4.0
    g_err: Literal["sat", "smooth_dead_zone"] = "sat"
    dead_zone_delta: float = 1.0
    observer_translational: tuple[float, float] = (2 * 0.168, 0.168**2)
    observer_rotational: tuple[float, float] = (2 * 0.168, 0.168**2)
    u_min: Array | None = None  # per channel; defaults from the paper's limits
    u_max: Array | None = None
    delta: Array = field(init=False, repr=False)  # derived: Delta_eps of (7)
    delta_pinv: Array = field(init=False, repr=False)  # derived: its pseudo-inverse, used in (8)

    def __post_init__(self) -> None:
        n = self.epsilon_m.shape[0]
        object.__setattr__(self, "delta", laws.delta_epsilon(self.epsilon_m))
        object.__setattr__(self, "delta_pinv", laws.delta_epsilon_pinv(self.epsilon_m))
        if self.u_min is None:
            object.__setattr__(self, "u_min", np.array([0.0] + [-0.6] * (n - 1 if n == 2 else 3)))
        if self.u_max is None:
            object.__setattr__(self, "u_max", np.array([2.5] + [0.6] * (n - 1 if n == 2 else 3)))

    @property
    def n(self) -> int:
        return int(self.epsilon_m.shape[0])

    @property
    def rho_effective(self) -> float:
        """rho used in (9)/(14): 0 for the nominal law."""
        return 0.0 if self.law == "nominal" else self.rho_m_s

    @classmethod
    def from_config(cls, cfg: "ControllerConfig") -> "LawParams":  # noqa: F821
        """From a :class:`~rmpf_link.config.ControllerConfig`."""
        lim = cfg.limits
        if cfg.n == 2:
            u_min = np.array([lim.speed_min_m_s, -lim.yaw_rate_max_rad_s])
            u_max = np.array([lim.speed_max_m_s, lim.yaw_rate_max_rad_s])
        else:
            rates = np.array([lim.roll_rate_max_rad_s, lim.pitch_rate_max_rad_s, lim.yaw_rate_max_rad_s])
            u_min = np.concatenate(([lim.speed_min_m_s], -rates))
            u_max = np.concatenate(([lim.speed_max_m_s], rates))
        return cls(
            k_p=cfg.k_p_matrix(),
            epsilon_m=np.asarray(cfg.epsilon_m, dtype=float),
            law=cfg.law,
            rho_m_s=cfg.rho_m_s,
            boundary_layer_m=cfg.boundary_layer_m,
            gamma_dot_d_m_s=cfg.gamma_dot_d_m_s,
            k_eta=cfg.k_eta,
            g_err=cfg.g_err,
            dead_zone_delta=cfg.dead_zone_delta,
            observer_translational=cfg.observer.translational(),
            observer_rotational=cfg.observer.rotational(),
            u_min=u_min,
            u_max=u_max,
        )

    def with_law(self, law: LawName) -> "LawParams":
        return replace(self, law=law)


@dataclass(frozen=True)
class VehiclePose:
    """Measured vehicle pose: position (n,) NED and body->NED rotation (n, n)."""

    pos_ned_m: Array
    rot: Array

    @property
    def heading_rad(self) -> float:
        return math.atan2(float(self.rot[1, 0]), float(self.rot[0, 0]))


@dataclass(frozen=True)
class TargetState:
    """The target frame as the law sees it: pose, velocity (NED) and body angular velocity."""

    pos_ned_m: Array
    rot: Array
    vel_ned_m_s: Array
    omega_rad_s: Array | float  # scalar yaw rate (n = 2) or body rates (3,) (n = 3)


@dataclass(frozen=True)
class ControllerState:
    """gamma, the observers and the last saturated command (drives the observers)."""

    gamma: float
    observer: ObserverState | None
    last_u_cmd: Array | None
    last_rot: Array | None


@dataclass(frozen=True)
class StepOutput:
    """Everything a tick computes (logged by the daemon)."""

    u_cmd: Array  # after saturation: what is sent
    u_raw: Array  # before saturation
    e_v: Array
    e_norm_m: float
    gamma: float  # at this tick (before integration)
    gamma_dot: float
    g_err: float
    eta: float
    w_v: Array
    d_hat_body: Array  # total disturbance compensation of (17) (0 unless fosm_do)
    d_v_hat_ned_m_s: Array
    d_w_hat_rad_s: float
    p_d_ned_m: Array


def initial_state(gamma0: float = 0.0) -> ControllerState:
    """A fresh controller: gamma = gamma0; observers start at the first pose they see."""
    return ControllerState(gamma=float(gamma0), observer=None, last_u_cmd=None, last_rot=None)


def _observer_update(params: LawParams, state: ControllerState, pose: VehiclePose, dt: float) -> ObserverState:
    if state.observer is None or state.last_u_cmd is None or state.last_rot is None or dt <= 0.0:
        if state.observer is None:
            return observer_init(pose.pos_ned_m, pose.heading_rad)
        return state.observer
    obs = state.observer
    u = state.last_u_cmd
    n = params.n
    if n == 2:
        # body velocity [v_f, 0] mapped with the mid-interval heading (both ends measured)
        psi0 = math.atan2(float(state.last_rot[1, 0]), float(state.last_rot[0, 0]))
        dpsi = math.remainder(pose.heading_rad - psi0, 2.0 * math.pi)
        psi_mid = psi0 + 0.5 * dpsi
        vel = float(u[0]) * np.array([math.cos(psi_mid), math.sin(psi_mid)])
        p_hat, d_v = translational_step(
            obs.pos_hat_ned_m, obs.d_v_hat_ned_m_s, vel, pose.pos_ned_m, params.observer_translational, dt
        )
        psi_hat, d_w = rotational_step(
            obs.heading_hat_rad, obs.d_w_hat_rad_s, float(u[1]), pose.heading_rad, params.observer_rotational, dt
        )
        return ObserverState(p_hat, d_v, psi_hat, d_w)
    # 3D: translational observer only (d_w is not observed; see README)
    rot_mid = state.last_rot @ so3_exp(0.5 * dt * u[1:4])
    vel = rot_mid[:, 0] * float(u[0])
    p_hat, d_v = translational_step(
        obs.pos_hat_ned_m, obs.d_v_hat_ned_m_s, vel, pose.pos_ned_m, params.observer_translational, dt
    )
    return ObserverState(p_hat, d_v, obs.heading_hat_rad, 0.0)


def mpf_step(
    params: LawParams,
    path: Path,
    state: ControllerState,
    pose: VehiclePose,
    target: TargetState,
    dt: float,
) -> tuple[ControllerState, StepOutput]:
    """One tick; ``dt`` is the time since the previous tick (0 on the first)."""
    n = params.n
    use_do = params.law == "fosm_do"
    obs = _observer_update(params, state, pose, dt) if use_do else state.observer

    gamma = state.gamma
    p_t = path.position(gamma)
    tangent = path.tangent(gamma)
    p_d = laws.desired_point(target.pos_ned_m, target.rot, p_t)
    e_v = laws.mpf_error(pose.pos_ned_m, pose.rot, params.epsilon_m, p_d)
    eta = laws.path_gradient(e_v, pose.rot, target.rot, tangent)
    if params.g_err == "sat":
        g_err = laws.g_err_sat(eta, params.k_eta)
    else:
        g_err = laws.g_err_smooth_dead_zone(eta, params.k_eta, params.gamma_dot_d_m_s, params.dead_zone_delta)
    gamma_dot = params.gamma_dot_d_m_s + g_err

    w_v = laws.fosm_term(e_v, params.rho_effective, params.boundary_layer_m)
    if use_do and obs is not None:
        d_w = obs.d_w_hat_rad_s if n == 2 else np.zeros(3)  # 3D: d_w not observed
        d_hat = laws.disturbance_compensation(pose.rot, params.epsilon_m, obs.d_v_hat_ned_m_s, d_w)
    else:
        d_hat = np.zeros(n)
    ff = laws.feedforward(pose.rot, target.rot, target.vel_ned_m_s, target.omega_rad_s, p_t, tangent, gamma_dot)
    u_raw = laws.control_law(params.delta_pinv, params.k_p, e_v, ff, w_v + d_hat)
    u_cmd = laws.saturate(u_raw, params.u_min, params.u_max)

    new_state = ControllerState(
        gamma=gamma + gamma_dot * dt if dt > 0.0 else gamma,
        observer=obs,
        last_u_cmd=u_cmd,
        last_rot=pose.rot,
    )
    out = StepOutput(
        u_cmd=u_cmd,
        u_raw=u_raw,
        e_v=e_v,
        e_norm_m=float(np.linalg.norm(e_v)),
        gamma=gamma,
        gamma_dot=gamma_dot,
        g_err=g_err,
        eta=eta,
        w_v=w_v,
        d_hat_body=d_hat,
        d_v_hat_ned_m_s=obs.d_v_hat_ned_m_s if obs is not None else np.zeros(n),
        d_w_hat_rad_s=obs.d_w_hat_rad_s if obs is not None else 0.0,
        p_d_ned_m=p_d,
    )
    return new_state, out


class MPFController:
    """Stateful wrapper over :func:`mpf_step` (holds gamma and the observers)."""

    def __init__(self, params: LawParams, path: Path, gamma0: float = 0.0) -> None:
        self.params = params
        self.path = path
        self.state = initial_state(gamma0)

    def reset(self, gamma0: float = 0.0) -> None:
        """Restart the manoeuvre: gamma and the observers reset (as the authors' code does)."""
        self.state = initial_state(gamma0)

    def step(self, pose: VehiclePose, target: TargetState, dt: float) -> StepOutput:
        self.state, out = mpf_step(self.params, self.path, self.state, pose, target, dt)
        return out

    def set_last_command(self, u_sent: Array) -> None:
        """The command actually sent (after envelope and ramp): it drives the observers next tick."""
        self.state = replace(self.state, last_u_cmd=u_sent)


def make_controller(params: LawParams, path: Path, gamma0: float = 0.0) -> "MPFController":
    """The scalar fast path (:mod:`rmpf_link.fast_planar`, equal to :func:`mpf_step` to 1e-12) for
    planar laws, the general array implementation for 3D."""
    if params.n == 2:
        from rmpf_link.fast_planar import FastPlanarController

        return FastPlanarController(params, path, gamma0)  # type: ignore[return-value]
    return MPFController(params, path, gamma0)
