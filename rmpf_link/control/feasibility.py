"""Actuation feasibility from the configuration (Remark III.3), per channel, and the rule that lowers gamma_dot_d.

Two figures per channel of u_v:

* ``remark_bound``: Remark III.3 evaluated per channel: |u_i| <= ||row_i(Delta_eps^dagger)|| *
  (v_t,max + w_t,max max||p_d,h^t|| + max||dp_d^t/dgamma|| gamma_dot_d + rho + d_max), with
  p_d,h^t the horizontal part of the path (the target turns about the vertical, so its rotation
  moves a point by w_t times its horizontal distance from the target). It bounds the command at
  *any* error, transients included (the robust term at its full rho); exceeding it means the
  command *may* saturate, which the paper itself accepts (its own configuration exceeds it).
* ``steady_demand``: what holding the path at steady state (e_v = 0, gamma_dot = gamma_dot_d)
  actually asks of each channel in the worst case over the path, the target's heading and
  speed up to its bounds and a disturbance up to d_max opposing the motion: the forward speed
  ||dp_d/dt|| + d_max and the turn rate of the direction of dp_d/dt. At steady state the robust
  term w_v of (14) takes only rho ||e_v|| / eps_w (e_v inside the boundary layer) and the
  observer's d_hat carries d (with FOSM alone, w_v does), so rho and d_max do not add. A limit
  below this *cannot* hold the path there: that is the warning raised when the config is loaded,
  the one the daemon reports at start-up (log, operator message, ``summary.json``), and the
  one :func:`feasible_gamma_dot_d_m_s` removes by lowering gamma_dot_d.

The speed demand is the same for the law (8) and for the fully actuated law of holonomic
vehicles (:mod:`rmpf_link.control.holonomic`, whose velocity is ||dp_d/dt|| - d_hat at steady
state).

In 3D the rates are those of the upright body frame of docs/3d.md, whose x axis follows the
direction t = v / ||v|| of v = dp_d/dt: its rate dt/dt = a_perp / ||v|| (a_perp the part of the
acceleration normal to v) splits into w_z = (dt/dt) . R_v e2 (turning, e2 horizontal) and
w_y = -(dt/dt) . R_v e3 (pitching). Both are bounded by ||a_perp|| / ||v||, finite wherever
the path moves, also where its horizontal speed is zero (e.g. a vertical stretch); the frame
never asks for a roll rate, so the roll demand is 0. Where the path point is slow the frame need
not follow its direction at all: the law holds the point with the lateral rates w = v_perp / e1
of (7)-(8) (epsilon = [e1, 0, 0]), never more than ||v|| / e1, so each rate demand is
min(|w_y or w_z|, ||v|| / e1). Where p_d nearly stops (a target moving against the path at
the path's speed) its direction turns arbitrarily fast, yet nothing needs to turn that fast.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np

from rmpf_link.config import Config
from rmpf_link.control.factory import path_from_config
from rmpf_link.control.kinematics import path_second_derivative
from rmpf_link.control.params import LawParams
from rmpf_link.control.team_packing import packing_problem
from rmpf_link.model.geometry import skew
from rmpf_link.model.paths import Path


class FeasibilityWarning(UserWarning):
    """The configured limits cannot hold the path at steady state (see :mod:`rmpf_link.control.feasibility`)."""


@dataclass(frozen=True)
class ChannelReport:
    name: str
    limit: float
    remark_bound: float
    steady_demand: float

    @property
    def cannot_hold(self) -> bool:
        return self.steady_demand > self.limit * (1.0 + 1e-9)


SAMPLED_GAMMA_SPAN_M = 2.0 * math.pi * 60.0  # one turn of a 60 m circle: covers every closed path up to that size
LOWERING_ITERATIONS = 40  # bisection of feasible_gamma_dot_d_m_s: the interval shrinks 2^40 times


def _samples(path: Path, n_samples: int = 256) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, tangents and second derivatives along ``SAMPLED_GAMMA_SPAN_M`` of the path."""
    g = np.linspace(0.0, SAMPLED_GAMMA_SPAN_M, n_samples, endpoint=False)
    pos = np.array([path.position(x) for x in g])
    tan = np.array([path.tangent(x) for x in g])
    acc = np.array([path_second_derivative(path, x) for x in g])
    return pos, tan, acc


def _motions(n: int, target_speed_max_m_s: float, target_yaw_rate_max_rad_s: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The target frame's motions of the worst case, in its own axes: (velocity, S(w_t)).

    At rest or at its top speed in 16 directions, turning at -w_max, 0 or +w_max about the vertical.
    """
    out = []
    headings = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
    for w_t in (-target_yaw_rate_max_rad_s, 0.0, target_yaw_rate_max_rad_s):
        s = skew(w_t if n == 2 else np.array([0.0, 0.0, w_t]), n)
        for v_t, ang in [(0.0, 0.0)] + [(target_speed_max_m_s, float(a)) for a in headings]:
            v_body = np.zeros(n)
            v_body[0], v_body[1] = v_t * math.cos(ang), v_t * math.sin(ang)
            out.append((v_body, s))
    return out


def _speed_demand(pos: np.ndarray, tan: np.ndarray, motions: list[tuple[np.ndarray, np.ndarray]], gd: float, d_max: float) -> float:
    """The steady speed demand max ||dp_d/dt|| + d_max at gamma_dot = ``gd`` over the path samples and motions."""
    return max(float(np.max(np.linalg.norm(v + tan * gd + pos @ s.T, axis=1))) for v, s in motions) + d_max


def channel_reports(
    params: LawParams, path: Path, target_speed_max_m_s: float, target_yaw_rate_max_rad_s: float, d_max_m_s: float
) -> list[ChannelReport]:
    """Per-channel Remark III.3 bound and steady-state demand (planar: v_f, yaw rate; 3D: v_f and 3 rates)."""
    n = params.n
    pos, tan, acc = _samples(path)
    gd = params.gamma_dot_d_m_s
    bound_sum = (
        target_speed_max_m_s
        + target_yaw_rate_max_rad_s * float(np.max(np.linalg.norm(pos[:, :2], axis=1)))
        + float(np.max(np.linalg.norm(tan, axis=1))) * gd
        + params.rho_m_s
        + d_max_m_s
    )
    row_norms = np.linalg.norm(params.delta_pinv, axis=1)
    remark = row_norms * bound_sum

    # Steady state: the target frame moves at v_t (in its own body frame, any heading; at rest or at
    # its top speed) and turns at w_t.
    motions = _motions(n, target_speed_max_m_s, target_yaw_rate_max_rad_s)
    speed_demand = _speed_demand(pos, tan, motions, gd, d_max_m_s)
    turn_demand, pitch_demand = 0.0, 0.0
    for v_body, s in motions:
        # velocity and acceleration of p_d in the target frame's axes (inertial rates)
        vel = v_body + tan * gd + pos @ s.T
        accel = s @ v_body + acc * gd * gd + 2.0 * (tan * gd) @ s.T + pos @ (s @ s).T
        speed = np.linalg.norm(vel, axis=1)
        moving = speed > max(params.u_min[0], 1e-3)
        if not np.any(moving):
            continue
        if n == 2:  # turn rate of the velocity direction
            cross = vel[:, 0] * accel[:, 1] - vel[:, 1] * accel[:, 0]
            turn_demand = max(turn_demand, float(np.max(np.abs(cross[moving] / speed[moving] ** 2))))
        else:
            w_y, w_z = _upright_rates(vel[moving], accel[moving])
            lateral = speed[moving] / float(params.epsilon_m[0])
            pitch_demand = max(pitch_demand, float(np.max(np.minimum(np.abs(w_y), lateral))))
            turn_demand = max(turn_demand, float(np.max(np.minimum(np.abs(w_z), lateral))))
    names = ["speed_m_s", "yaw_rate_rad_s"] if n == 2 else ["speed_m_s", "roll_rate_rad_s", "pitch_rate_rad_s", "yaw_rate_rad_s"]
    limits = [max(abs(params.u_min[i]), abs(params.u_max[i])) for i in range(len(names))]
    demands = [speed_demand] + ([turn_demand] if n == 2 else [0.0, pitch_demand, turn_demand])
    return [ChannelReport(nm, lim, float(rb), dm) for nm, lim, rb, dm in zip(names, limits, remark, demands)]


def feasible_gamma_dot_d_m_s(
    params: LawParams, path: Path, target_speed_max_m_s: float, target_yaw_rate_max_rad_s: float, d_max_m_s: float
) -> float:
    """The largest gamma_dot_d in [0, params.gamma_dot_d_m_s] whose steady speed demand fits the speed limit.

    The one rule that lowers gamma_dot_d (docs/library.md, "Steady progress"): the demand
    max ||v_t + R_t (S(w_t) p + p' gamma_dot_d)|| + d_max is convex in gamma_dot_d (a maximum of
    norms of affine functions), so the feasible values form an interval and bisection finds its
    end. Returns ``params.gamma_dot_d_m_s`` when that fits, 0 when even gamma_dot_d = 0 does not
    (the target alone is too fast for the vehicle: no gamma_dot_d helps). The turn-rate demand
    is not used: a saturated turn is what the actuation rules handle, and a holonomic vehicle's
    heading does not move its point.
    """
    pos, tan, _ = _samples(path)
    motions = _motions(params.n, target_speed_max_m_s, target_yaw_rate_max_rad_s)
    limit = max(abs(float(params.u_min[0])), abs(float(params.u_max[0])))
    lo, hi = 0.0, params.gamma_dot_d_m_s
    if _speed_demand(pos, tan, motions, hi, d_max_m_s) <= limit * (1.0 + 1e-9):
        return hi
    if _speed_demand(pos, tan, motions, lo, d_max_m_s) > limit:
        return 0.0
    for _ in range(LOWERING_ITERATIONS):
        mid = 0.5 * (lo + hi)
        if _speed_demand(pos, tan, motions, mid, d_max_m_s) <= limit:
            lo = mid
        else:
            hi = mid
    return lo


def _upright_rates(vel: np.ndarray, accel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(w_y, w_z) of the upright frame whose x axis follows ``vel`` (rows), given ``accel`` (module docstring)."""
    speed = np.linalg.norm(vel, axis=1)
    t = vel / speed[:, None]
    t_dot = (accel - np.sum(accel * t, axis=1)[:, None] * t) / speed[:, None]
    horizontal = np.hypot(vel[:, 0], vel[:, 1])
    psi = np.arctan2(vel[:, 1], vel[:, 0])
    theta = np.arctan2(-vel[:, 2], horizontal)
    e2 = np.stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)], axis=1)
    e3 = np.stack([np.sin(theta) * np.cos(psi), np.sin(theta) * np.sin(psi), np.cos(theta)], axis=1)
    w_z = np.sum(t_dot * e2, axis=1)
    w_y = -np.sum(t_dot * e3, axis=1)
    vertical = horizontal < 1e-6 * speed  # heading undefined: either rate may take all of it
    bound = np.linalg.norm(t_dot, axis=1)
    return np.where(vertical, bound, w_y), np.where(vertical, bound, w_z)


@dataclass(frozen=True)
class Feasibility:
    """A configuration's channel reports and the largest gamma_dot_d its speed limit holds."""

    reports: list[ChannelReport]
    gamma_dot_d_m_s: float  # as configured
    feasible_gamma_dot_d_m_s: float  # :func:`feasible_gamma_dot_d_m_s` (= gamma_dot_d_m_s when the speed holds)

    @property
    def cannot_hold(self) -> list[ChannelReport]:
        return [r for r in self.reports if r.cannot_hold]


@functools.lru_cache(maxsize=4)
def assess(cfg: Config) -> Feasibility:
    """The reports and the feasible gamma_dot_d of a whole :class:`~rmpf_link.config.Config` (``controller.target_bounds``).

    Kept for the last few configurations (a frozen ``Config`` is its own key): the daemon's
    start-up check and the progress plan ask about the same one (~15 ms each).
    """
    params = LawParams.from_config(cfg.controller)
    b = cfg.controller.target_bounds
    path = path_from_config(cfg.path)
    bounds = (b.speed_max_m_s, b.yaw_rate_max_rad_s, b.disturbance_max_m_s)
    reports = channel_reports(params, path, *bounds)
    feasible = feasible_gamma_dot_d_m_s(params, path, *bounds) if reports[0].cannot_hold else params.gamma_dot_d_m_s
    return Feasibility(reports, params.gamma_dot_d_m_s, feasible)


def problem_texts(cfg: Config, f: Feasibility) -> list[str]:
    """One plain-words line per channel that cannot hold the path (the speed's says which gamma_dot_d would)."""
    b = cfg.controller.target_bounds
    out = []
    for r in f.cannot_hold:
        text = (
            f"controller.limits: the {r.name} limit {r.limit:.3g} cannot hold the path at steady state "
            f"(worst-case demand {r.steady_demand:.3g} with a target up to "
            f"{b.speed_max_m_s:g} m/s and {b.yaw_rate_max_rad_s:.3g} rad/s and disturbance {b.disturbance_max_m_s:g} m/s; "
            f"Remark III.3 bound {r.remark_bound:.3g}); the vehicle will lag the path there"
        )
        if r.name == "speed_m_s":
            text += f"; gamma_dot_d {f.feasible_gamma_dot_d_m_s:.3g} m/s (not {f.gamma_dot_d_m_s:g}) would hold it"
        out.append(text)
    return out


def check_config(cfg: Config, source: str = "<config>") -> list[ChannelReport]:
    """Evaluate the reports for a whole :class:`~rmpf_link.config.Config`; warn on channels that cannot hold and on a
    team too tight to form where its members must turn round (:mod:`rmpf_link.control.team_packing`)."""
    f = assess(cfg)
    packing = packing_problem(cfg)
    for text in [*problem_texts(cfg, f), *([packing] if packing is not None else [])]:
        warnings.warn(f"{source}: {text}", FeasibilityWarning, stacklevel=2)
    return list(f.reports)  # a copy: the cached assessment stays as it was
