"""The approach: how the underactuated law (8) joins its path point (docs/actuation.md, "The approach").

The paper's proof (Sec. III, Theorem 1) holds for any bounded g_err in the path dynamics (5),
and it assumes the command of (8) is not saturated (Remark III.3). During the approach it is:
a vehicle whose heading is far from p_d's direction of travel has p_d sweep past it while it
turns (its controlled point moves sideways at only w_max eps_1), so ||e_v|| dips, then grows by
1.5-2.5 m before the vehicle catches up. Two rules spend the freedom the proof leaves on
keeping the command feasible; where the law's own command is feasible they change nothing.

**(J-1) A feasible path rate.** The law's raw command is affine in gamma_dot (only the
feed-forward of (8) depends on it):

    u(gamma_dot) = u(gamma_dot_0) + beta (gamma_dot - gamma_dot_0),   beta = Delta_eps^+ R_v^T R_t dp_d^t/dgamma

The vehicle's feasible set is a polytope {u : c_j . u <= d_j}: the per-channel limits of
Remark III.3, times the engage ramp's alpha while it ramps (what reaches the vehicle is alpha u),
with the rates times ||eps|| so every row is a speed of the controlled point, and, for a
vehicle that needs way on (docs/actuation.md, rule 1), the turning circle |w| <= v / r_min
with r_min = v_full / w_max (the ramp keeps a rudder's turn: no alpha there). The rule flies

    gamma_dot = argmin over |gamma_dot - g_n| <= G of  V = sum_j max(0, c_j . u(gamma_dot) - d_j)^2     (J-1)

with g_n the tick's nominal rate and G the bound of g_err at the tick's gain k (k for sat, 2 k
gamma_dot_d for the smooth dead zone), ties broken towards gamma_dot_0 = g_n + g_err: where the
law's own rate is feasible it is kept. The effective g_err = gamma_dot - g_n stays within
[-G, G]: the proof's premise (bounded g_err) holds, and once converged k is k_near of (P-1)
(:mod:`rmpf_link.control.progress`), so gamma_dot >= g_n - k_near >= 0 still: steady progress
holds. Where a feasible rate exists the command is unsaturated, so e_v decays as the unsaturated
closed loop of (8) does instead of drifting while a limit holds it.

**(J-2) The join point at engagement** (``daemon.start_gamma: join``). Instead of the nearest
path point, gamma_0 minimises the distance to p_d plus the distance p_d travels while the vehicle
turns onto its direction of travel at the rate limit:

    J(gamma) = ||p_bar_v - p_d(gamma)|| + ||p_d'(gamma)|| angle(x_v, p_d'(gamma)) / w_max     (J-2)

with p_d' the path point's velocity over ground at gamma_dot_d (the feed-forward of (8) in NED)
and x_v the vehicle's nose, over gamma within ``JOIN_SPAN_M`` of the nearest point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from rmpf_link.model.geometry import Array
from rmpf_link.model.laws import feedforward
from rmpf_link.model.paths import Path, nearest_gamma
from rmpf_link.model.poses import TargetState

JOIN_SPAN_M = 100.0  # (J-2): path length searched either side of the nearest point ...
JOIN_STEP_M = 1.0  # ... at this spacing, then ...
JOIN_FINE_STEP_M = 0.05  # ... at this one within a step of the best


class RateRule(NamedTuple):
    """What (J-1) needs besides the law: the vehicle's turning circle and the engage ramp's alpha."""

    min_turn_radius_m: float  # r_min = v_full / w_max for a vehicle that needs way on (planar); 0: it turns at any speed
    limit_scale: float = 1.0  # alpha of the engage ramp on the per-channel limits (1 once ramped up, and for a rudder)


def least_violation_rate(alpha: Sequence[float], beta: Sequence[float], x0: float, lo: float, hi: float) -> float:
    """argmin over x in [lo, hi] of V(x) = sum_j max(0, alpha_j + beta_j x)^2, the minimiser nearest ``x0``.

    Where every row can hold (alpha_j + beta_j x <= 0 for all j on a non-empty part of [lo, hi])
    that part is the set of minimisers and ``x0`` is projected onto it; otherwise V is strictly
    convex where it is positive and its derivative, piecewise linear and non-decreasing, has its
    root found between consecutive breakpoints -alpha_j / beta_j.
    """
    a_lo, a_hi = lo, hi
    for a, b in zip(alpha, beta):
        if b > 0.0:
            a_hi = min(a_hi, -a / b)
        elif b < 0.0:
            a_lo = max(a_lo, -a / b)
        elif a > 0.0:
            a_lo, a_hi = math.inf, -math.inf  # a row no x can hold: minimise V instead
    if a_lo <= a_hi:
        return min(max(x0, a_lo), a_hi)

    def slope(x: float) -> float:  # V'(x) / 2
        return sum(b * max(0.0, a + b * x) for a, b in zip(alpha, beta))

    points = sorted({lo, hi} | {min(max(-a / b, lo), hi) for a, b in zip(alpha, beta) if b != 0.0})
    if slope(lo) >= 0.0:
        return lo
    for x_left, x_right in zip(points, points[1:]):
        if slope(x_right) >= 0.0:  # the root lies in [x_left, x_right], where the active rows are fixed
            mid = 0.5 * (x_left + x_right)
            active = [(a, b) for a, b in zip(alpha, beta) if a + b * mid > 0.0]
            curvature = sum(b * b for _, b in active)
            if curvature == 0.0:
                return x_right
            return min(max(-sum(a * b for a, b in active) / curvature, x_left), x_right)
    return hi


def feasible_rate(
    rule: RateRule,
    u_raw: Sequence[float],
    u_slope: Sequence[float],
    u_min: Sequence[float],
    u_max: Sequence[float],
    lever_m: float,
    gamma_dot_0: float,
    nominal_m_s: float,
    g_bound_m_s: float,
) -> float:
    """gamma_dot of (J-1): ``u_raw`` is the law's raw command at ``gamma_dot_0``, ``u_slope`` its derivative beta.

    Channel 0 is the forward speed, the others rates (scaled by ``lever_m`` = ||eps||, so every
    row is a speed of the controlled point); the limits are scaled by ``rule.limit_scale``; with
    ``rule.min_turn_radius_m`` > 0 (planar) the turning circle v >= r_min |w| adds two rows. The
    search is within ``g_bound_m_s`` of ``nominal_m_s``.
    """
    alpha: list[float] = []  # the rows alpha_j + beta_j (gamma_dot - gamma_dot_0) <= 0
    beta: list[float] = []
    scale = rule.limit_scale
    for i, (u, b, lo, hi) in enumerate(zip(u_raw, u_slope, u_min, u_max)):
        lever = 1.0 if i == 0 else lever_m
        alpha += (lever * (u - scale * hi), lever * (scale * lo - u))
        beta += (lever * b, -lever * b)
    r = rule.min_turn_radius_m
    if r > 0.0:  # |w| <= v / r_min
        (v, w), (bv, bw) = u_raw[:2], u_slope[:2]
        alpha += (r * w - v, -r * w - v)
        beta += (r * bw - bv, -r * bw - bv)
    low, high = nominal_m_s - g_bound_m_s - gamma_dot_0, nominal_m_s + g_bound_m_s - gamma_dot_0
    return gamma_dot_0 + least_violation_rate(alpha, beta, 0.0, low, high)


def join_cost_m(
    path: Path, gamma: float, nose_ned_m: Array, nose_dir_ned: Array, target: TargetState, gamma_dot_d_m_s: float,
    yaw_rate_max_rad_s: float,
) -> float:  # fmt: skip
    """J of (J-2) at ``gamma``: the distance to p_d plus what p_d travels while the nose turns onto its course."""
    p_t = path.position(gamma)
    eye = np.eye(len(nose_ned_m))
    vel = feedforward(eye, target.rot, target.vel_ned_m_s, target.omega_rad_s, p_t, path.tangent(gamma), gamma_dot_d_m_s)
    dist = float(np.linalg.norm(target.pos_ned_m + target.rot @ p_t - nose_ned_m))
    speed = float(np.linalg.norm(vel))
    if speed == 0.0:
        return dist
    angle = math.acos(min(1.0, max(-1.0, float(nose_dir_ned @ vel) / speed)))
    return dist + speed * angle / yaw_rate_max_rad_s


def join_gamma(
    path: Path, nose_ned_m: Array, nose_dir_ned: Array, target: TargetState, gamma_dot_d_m_s: float,
    yaw_rate_max_rad_s: float,
) -> float:  # fmt: skip
    """gamma_0 of (J-2): the least J within ``JOIN_SPAN_M`` of the nearest point, every ``JOIN_STEP_M``, then refined
    every ``JOIN_FINE_STEP_M`` within a coarse step of the best (ties: the nearest to the nearest point)."""

    def least(candidates: list[float], centre: float) -> float:
        candidates.sort(key=lambda g: abs(g - centre))
        costs = [join_cost_m(path, g, nose_ned_m, nose_dir_ned, target, gamma_dot_d_m_s, yaw_rate_max_rad_s) for g in candidates]
        return candidates[int(np.argmin(costs))]

    near = nearest_gamma(path, target.rot.T @ (nose_ned_m - target.pos_ned_m))
    k = int(round(JOIN_SPAN_M / JOIN_STEP_M))
    coarse = least([near + JOIN_STEP_M * i for i in range(-k, k + 1)], near)
    f = int(round(JOIN_STEP_M / JOIN_FINE_STEP_M))
    return least([coarse + JOIN_FINE_STEP_M * i for i in range(-f, f + 1)], near)
