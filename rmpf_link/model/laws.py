"""The robust moving-path-following laws of Reis et al., as pure functions on arrays.

Equation numbers are the paper's (Reis, Jain, Aguiar, Sousa; docs/paper.md). Shapes: ``n`` = 2
(planar) or 3 (3D); positions and velocities (n,), rotations (n, n), body angular velocity scalar
(n = 2) or (3,) (n = 3); the command u_v = [v_f, w] (n = 2) or [v_f, w_x, w_y, w_z] (n = 3).
"""

from __future__ import annotations

import math

import numpy as np

from rmpf_link.model.geometry import Array, skew, skew3


def delta_epsilon(epsilon_m: Array) -> Array:
    """Delta_eps of (7): [[1, -e2], [0, e1]] (n = 2) or the 3x4 matrix of the 3D case."""
    e = np.asarray(epsilon_m, dtype=float)
    if e.shape == (2,):
        return np.array([[1.0, -e[1]], [0.0, e[0]]])
    if e.shape == (3,):
        return np.array(
            [
                [1.0, 0.0, e[2], -e[1]],
                [0.0, -e[2], 0.0, e[0]],
                [0.0, e[1], -e[0], 0.0],
            ]
        )
    raise ValueError(f"epsilon must have 2 or 3 components, got shape {e.shape}")


def delta_epsilon_pinv(epsilon_m: Array) -> Array:
    """Moore-Penrose pseudo-inverse Delta_eps^dagger used in (8)."""
    return np.linalg.pinv(delta_epsilon(epsilon_m))


def disturbance_map(epsilon_m: Array) -> Array:
    """The map from d_w to the total disturbance d: s_eps = [-e2, e1] (n = 2) or -S(eps) (n = 3).

    d = R_v^T d_v + S(d_w) eps, and S(d_w) eps = d_w x eps = -S(eps) d_w.
    """
    e = np.asarray(epsilon_m, dtype=float)
    if e.shape == (2,):
        return np.array([[-e[1]], [e[0]]])
    return -skew3(e)


def nose_point(pos_ned_m: Array, rot_v: Array, epsilon_m: Array) -> Array:
    """p_bar_v = p_v + R_v eps, the controlled point."""
    return pos_ned_m + rot_v @ epsilon_m


def desired_point(target_pos_ned_m: Array, rot_t: Array, p_d_t: Array) -> Array:
    """p_d = p_t + R_t p_d^t(gamma), eq. (3)."""
    return target_pos_ned_m + rot_t @ p_d_t


def mpf_error(pos_ned_m: Array, rot_v: Array, epsilon_m: Array, p_d_ned_m: Array) -> Array:
    """e_v = R_v^T (p_bar_v - p_d), eq. (6), in the vehicle body frame."""
    return rot_v.T @ (nose_point(pos_ned_m, rot_v, epsilon_m) - p_d_ned_m)


def path_gradient(e_v: Array, rot_v: Array, rot_t: Array, tangent_t: Array) -> float:
    """eta_v = d(0.5 e^T e)/dgamma = -e_v^T R_v^T R_t dp_d^t/dgamma, eq. (20)."""
    return -float(e_v @ (rot_v.T @ (rot_t @ tangent_t)))


def g_err_sat(eta: float, k_eta: float) -> float:
    """g_err = -k_eta sat(eta), sat(x) = min(max(x, -1), 1) (Sec. III-C)."""
    return -k_eta * min(max(eta, -1.0), 1.0)


def g_err_smooth_dead_zone(eta: float, k_eta: float, gamma_dot_d: float, delta: float) -> float:
    """The authors' code: g_err = -k_eta gamma_dot_d [tanh(eta + delta) + tanh(eta - delta)]."""
    return -k_eta * gamma_dot_d * (math.tanh(eta + delta) + math.tanh(eta - delta))


def fosm_term(e_v: Array, rho_m_s: float, boundary_layer_m: float) -> Array:
    """w_v = rho e/||e|| outside the boundary layer, rho e/eps_w inside: eqs. (9), (14)."""
    norm = float(np.linalg.norm(e_v))
    return (rho_m_s / max(norm, boundary_layer_m)) * e_v


def disturbance_compensation(rot_v: Array, epsilon_m: Array, d_v_hat: Array, d_w_hat: Array | float) -> Array:
    """d_hat = [R_v^T  s_eps] [d_v_hat; d_w_hat], eq. (17) (n = 3: R_v^T d_v_hat - S(eps) d_w_hat)."""
    dw = np.atleast_1d(np.asarray(d_w_hat, dtype=float))
    return rot_v.T @ d_v_hat + disturbance_map(epsilon_m) @ dw


def feedforward(
    rot_v: Array,
    rot_t: Array,
    target_vel_ned_m_s: Array,
    target_omega_rad_s: Array | float,
    p_d_t: Array,
    tangent_t: Array,
    gamma_dot: float,
) -> Array:
    """R_v^T (v_t + R_t S(w_t) p_d^t) + R_v^T R_t dp_d^t/dgamma gamma_dot, the feed-forward of (8)."""
    n = p_d_t.shape[0]
    rot_term = skew(target_omega_rad_s, n) @ p_d_t
    return rot_v.T @ (target_vel_ned_m_s + rot_t @ (rot_term + tangent_t * gamma_dot))


def control_law(
    delta_pinv: Array,
    k_p: Array,
    e_v: Array,
    feedforward_body: Array,
    w_v: Array,
) -> Array:
    """u_v = Delta_eps^dagger (-K_p e_v + feed-forward - w_v), eq. (8) (w_v from (9)/(14) or (17))."""
    return delta_pinv @ (-k_p @ e_v + feedforward_body - w_v)


def saturate(u: Array, u_min: Array, u_max: Array) -> Array:
    """Per-channel saturation of the command; NaN counts as 0 and infinities clip, so the result is always in the box."""
    return np.clip(np.nan_to_num(u, nan=0.0, posinf=np.inf, neginf=-np.inf), u_min, u_max)


def error_dynamics(
    e_v: Array,
    u_v: Array,
    delta: Array,
    omega_v: Array | float,
    d_total: Array,
    rot_v: Array,
    rot_t: Array,
    target_vel_ned_m_s: Array,
    target_omega_rad_s: Array | float,
    p_d_t: Array,
    tangent_t: Array,
    gamma_dot: float,
) -> Array:
    """de_v/dt of (7) with true target velocities and total disturbance d (d_w folded into ``omega_v``)."""
    n = e_v.shape[0]
    return (
        -skew(omega_v, n) @ e_v
        + delta @ u_v
        + d_total
        - rot_v.T @ target_vel_ned_m_s
        - rot_v.T @ (rot_t @ (tangent_t * gamma_dot + skew(target_omega_rad_s, n) @ p_d_t))
    )
