"""One control tick of robust MPF: path dynamics (5), law (8), FOSM (14), observers (15)-(17).

Functional core: :func:`mpf_step` maps (params, path, state, vehicle pose, target
estimate, dt) to (new state, output) and touches nothing else. :class:`MPFController`
is the thin stateful convenience wrapper used by the daemon and the lockstep sim.

Order inside a tick (as the authors' code linked from the paper's acknowledgments orders it;
docs/library.md, "Choices where the paper is silent"):
1. observers advanced with the previous tick's *saturated* command and the new pose;
2. p_d, e_v (6), eta (20), g_err, gamma_dot (5) at the current gamma;
3. u_v from (8) with w_v (14) (+ d_hat (17) for FOSM-DO), then per-channel saturation;
4. gamma integrated by forward Euler (never wrapped).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from rmpf_link.control.approach import RateRule, feasible_rate
from rmpf_link.control.params import LawParams
from rmpf_link.model import laws
from rmpf_link.model.geometry import Array
from rmpf_link.model.observers import ObserverState, observer_init, rotational_step, translational_step
from rmpf_link.model.paths import Path
from rmpf_link.model.poses import TargetState, VehiclePose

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

    u_sat: Array  # the law's output after the per-channel saturation (Remark III.3)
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
    # 3D: translational observer only (d_w is not observed; see docs/library.md), driven by the
    # velocity the setpoint asked for over the interval, v_f R_v e1 with the frame it was sent with
    vel = state.last_rot[:, 0] * float(u[0])
    p_hat, d_v = translational_step(
        obs.pos_hat_ned_m, obs.d_v_hat_ned_m_s, vel, pose.pos_ned_m, params.observer_translational, dt
    )
    return ObserverState(p_hat, d_v, obs.heading_hat_rad, 0.0)


def path_speed_error(params: LawParams, eta: float, k: float) -> float:
    """g_err of (5) with gain ``k``: -k sat(eta) (Sec. III-C) or the authors' smooth dead zone."""
    if params.g_err == "sat":
        return laws.g_err_sat(eta, k)
    return laws.g_err_smooth_dead_zone(eta, k, params.gamma_dot_d_m_s, params.dead_zone_delta)


def mpf_step(
    params: LawParams,
    path: Path,
    state: ControllerState,
    pose: VehiclePose,
    target: TargetState,
    dt: float,
    nominal_m_s: float | None = None,
    k_eta: float | None = None,
    rate_rule: RateRule | None = None,
) -> tuple[ControllerState, StepOutput]:
    """One tick; ``dt`` is the time since the previous tick (0 on the first).

    ``nominal_m_s`` replaces gamma_dot_d in (5): a team's coordination ((T-3) of docs/team.md);
    None: gamma_dot_d. ``k_eta`` replaces the law's k_eta in g_err for this tick (the daemon's
    steady progress, (P-2) of :mod:`rmpf_link.control.progress`); None: the law's. ``rate_rule``
    applies (J-1) of :mod:`rmpf_link.control.approach` to gamma_dot; None: (5) as it stands.
    """
    n = params.n
    use_do = params.law == "fosm_do"
    obs = _observer_update(params, state, pose, dt) if use_do else state.observer

    gamma = state.gamma
    p_t = path.position(gamma)
    tangent = path.tangent(gamma)
    p_d = laws.desired_point(target.pos_ned_m, target.rot, p_t)
    e_v = laws.mpf_error(pose.pos_ned_m, pose.rot, params.epsilon_m, p_d)
    eta = laws.path_gradient(e_v, pose.rot, target.rot, tangent)
    k = params.k_eta if k_eta is None else k_eta
    g_err = path_speed_error(params, eta, k)
    nominal = params.gamma_dot_d_m_s if nominal_m_s is None else nominal_m_s
    gamma_dot = nominal + g_err

    w_v = laws.fosm_term(e_v, params.rho_effective, params.boundary_layer_m)
    if use_do and obs is not None:
        d_w = obs.d_w_hat_rad_s if n == 2 else np.zeros(3)  # 3D: d_w not observed
        d_hat = laws.disturbance_compensation(pose.rot, params.epsilon_m, obs.d_v_hat_ned_m_s, d_w)
    else:
        d_hat = np.zeros(n)
    ff = laws.feedforward(pose.rot, target.rot, target.vel_ned_m_s, target.omega_rad_s, p_t, tangent, gamma_dot)
    u_raw = laws.control_law(params.delta_pinv, params.k_p, e_v, ff, w_v + d_hat)
    if rate_rule is not None:  # (J-1): u is affine in gamma_dot through the feed-forward
        slope = params.delta_pinv @ (pose.rot.T @ (target.rot @ tangent))
        g_bound = k * (2.0 * params.gamma_dot_d_m_s if params.g_err != "sat" else 1.0)
        assert params.u_min is not None and params.u_max is not None
        rate = feasible_rate(
            rate_rule, u_raw.tolist(), slope.tolist(), params.u_min.tolist(), params.u_max.tolist(),
            float(np.linalg.norm(params.epsilon_m)), gamma_dot, nominal, g_bound,
        )  # fmt: skip
        g_err += rate - gamma_dot
        u_raw = u_raw + slope * (rate - gamma_dot)
        gamma_dot = rate
    u_sat = laws.saturate(u_raw, params.u_min, params.u_max)

    new_state = ControllerState(
        gamma=gamma + gamma_dot * dt if dt > 0.0 else gamma,
        observer=obs,
        last_u_cmd=u_sat,
        last_rot=pose.rot,
    )
    out = StepOutput(
        u_sat=u_sat,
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

    @property
    def gamma(self) -> float:
        """The path parameter now."""
        return self.state.gamma

    def step(
        self, pose: VehiclePose, target: TargetState, dt: float, nominal_m_s: float | None = None, k_eta: float | None = None,
        rate_rule: RateRule | None = None,
    ) -> StepOutput:  # fmt: skip
        self.state, out = mpf_step(self.params, self.path, self.state, pose, target, dt, nominal_m_s, k_eta, rate_rule)
        return out

    def set_last_command(self, u_sent: Array) -> None:
        """The command actually sent (after envelope and ramp): it drives the observers next tick."""
        self.state = replace(self.state, last_u_cmd=u_sent)
