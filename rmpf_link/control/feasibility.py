"""Actuation feasibility from the configuration (Remark III.3), per channel.

Two figures per channel of u_v:

* ``remark_bound``: Remark III.3 evaluated per channel: |u_i| <= ||row_i(Delta_eps^dagger)|| *
  (v_t,max + w_t,max max||p_d^t|| + max||dp_d^t/dgamma|| gamma_dot_d + rho + d_max). It is
  conservative (the worst alignment of every term at once); exceeding it means the command
  *may* saturate at steady state, which the paper itself accepts.
* ``steady_demand``: what holding the path at steady state (e_v = 0, gamma_dot = gamma_dot_d)
  actually asks of each channel in the worst case over the path, the target's heading and
  speed up to its bounds and a disturbance up to d_max opposing the motion: the forward speed
  ||dp_d/dt|| + d_max and the turn rate of the direction of dp_d/dt. A limit below it
  *cannot* hold the path there: that is the warning raised when the config is loaded.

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

import math
import warnings
from dataclasses import dataclass

import numpy as np

from rmpf_link.config import Config
from rmpf_link.control.params import LawParams
from rmpf_link.model.geometry import skew
from rmpf_link.control.factory import path_from_config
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


def _samples(path: Path, n_samples: int = 256) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, tangents and second derivatives along ``SAMPLED_GAMMA_SPAN_M`` of the path."""
    g = np.linspace(0.0, SAMPLED_GAMMA_SPAN_M, n_samples, endpoint=False)
    h = 1e-3
    pos = np.array([path.position(x) for x in g])
    tan = np.array([path.tangent(x) for x in g])
    acc = np.array([(path.tangent(x + h) - path.tangent(x - h)) / (2 * h) for x in g])
    return pos, tan, acc


def channel_reports(
    params: LawParams, path: Path, target_speed_max_m_s: float, target_yaw_rate_max_rad_s: float, d_max_m_s: float
) -> list[ChannelReport]:
    """Per-channel Remark III.3 bound and steady-state demand (planar: v_f, yaw rate; 3D: v_f and 3 rates)."""
    n = params.n
    pos, tan, acc = _samples(path)
    gd = params.gamma_dot_d_m_s
    bound_sum = (
        target_speed_max_m_s
        + target_yaw_rate_max_rad_s * float(np.max(np.linalg.norm(pos, axis=1)))
        + float(np.max(np.linalg.norm(tan, axis=1))) * gd
        + params.rho_m_s
        + d_max_m_s
    )
    row_norms = np.linalg.norm(params.delta_pinv, axis=1)
    remark = row_norms * bound_sum

    # Steady state: the target frame moves at v_t (in its own body frame, any heading; at rest or at
    # its top speed) and turns at w_t.
    speed_demand, turn_demand, pitch_demand = 0.0, 0.0, 0.0
    omegas = (-target_yaw_rate_max_rad_s, 0.0, target_yaw_rate_max_rad_s)
    headings = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
    motions = [(0.0, 0.0)] + [(target_speed_max_m_s, float(a)) for a in headings]
    for w_t in omegas:
        w_vec = w_t if n == 2 else np.array([0.0, 0.0, w_t])
        s = skew(w_vec, n)
        for v_t, ang in motions:
            v_body = np.zeros(n)
            v_body[0], v_body[1] = v_t * math.cos(ang), v_t * math.sin(ang)
            # velocity and acceleration of p_d in the target frame's axes (inertial rates)
            vel = v_body + tan * gd + pos @ s.T
            accel = s @ v_body + acc * gd * gd + 2.0 * (tan * gd) @ s.T + pos @ (s @ s).T
            speed = np.linalg.norm(vel, axis=1)
            speed_demand = max(speed_demand, float(np.max(speed)) + d_max_m_s)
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


def check_config(cfg: Config, source: str = "<config>") -> list[ChannelReport]:
    """Evaluate the reports for a whole :class:`~rmpf_link.config.Config`; warn on channels that cannot hold."""
    params = LawParams.from_config(cfg.controller)
    b = cfg.controller.target_bounds
    reports = channel_reports(params, path_from_config(cfg.path), b.speed_max_m_s, b.yaw_rate_max_rad_s, b.disturbance_max_m_s)
    for r in reports:
        if r.cannot_hold:
            warnings.warn(
                f"{source}: controller.limits: the {r.name} limit {r.limit:.3g} cannot hold the path at steady state "
                f"(worst-case demand {r.steady_demand:.3g} with a target up to "
                f"{b.speed_max_m_s:g} m/s and {b.yaw_rate_max_rad_s:.3g} rad/s and disturbance {b.disturbance_max_m_s:g} m/s; "
                f"Remark III.3 bound {r.remark_bound:.3g}); the vehicle will lag the path there",
                FeasibilityWarning,
                stacklevel=2,
            )
    return reports
