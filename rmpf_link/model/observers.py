"""Disturbance observers (15) and (16), discretised by pole matching.

Both are second-order observers of the form  x_hat' = u + d_hat + k1 (y - x_hat),
d_hat' = k2 (y - x_hat). For a sample period h they are run as a discrete
predictor-corrector

    x_pred = x_hat + (u + d_hat) h,   r = y - x_pred   (r wrapped for headings)
    x_hat  = x_pred + L1 r,           d_hat = d_hat + L2 r

with L1, L2 chosen so that the discrete error poles are exp(lambda_i h), lambda_i the
continuous poles of s^2 + k1 s + k2. The observer is therefore stable for every h > 0
(no Euler blow-up at long periods), its estimate of a constant disturbance is exact
at steady state, and L1 -> k1 h, L2 -> k2 h as h -> 0 (the continuous observer).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rmpf_link.model.geometry import Array, wrap_angle_rad


def discrete_gains(k1: float, k2: float, h: float) -> tuple[float, float]:
    """[L1, L2] placing the discrete error poles at exp(lambda h) for s^2 + k1 s + k2."""
    if h <= 0.0:
        return 0.0, 0.0
    disc = 0.25 * k1 * k1 - k2
    decay = math.exp(-0.5 * k1 * h)
    if disc > 0.0:
        pole_sum = 2.0 * decay * math.cosh(math.sqrt(disc) * h)
    else:
        pole_sum = 2.0 * decay * math.cos(math.sqrt(-disc) * h)
    pole_prod = math.exp(-k1 * h)
    l1 = 1.0 - pole_prod
    l2 = (1.0 + pole_prod - pole_sum) / h
    return l1, l2


@dataclass(frozen=True)
class ObserverState:
    """State of (15) and (16): p_hat, d_v_hat (n,), psi_hat, d_w_hat (planar only, else 0)."""

    pos_hat_ned_m: Array
    d_v_hat_ned_m_s: Array
    heading_hat_rad: float
    d_w_hat_rad_s: float


def observer_init(pos_ned_m: Array, heading_rad: float) -> ObserverState:
    """Start at the measured pose with zero disturbance estimates."""
    n = pos_ned_m.shape[0]
    return ObserverState(np.array(pos_ned_m, dtype=float), np.zeros(n), float(heading_rad), 0.0)


def translational_step(
    pos_hat: Array, d_hat: Array, vel_cmd_ned_m_s: Array, pos_meas: Array, gains: tuple[float, float], h: float
) -> tuple[Array, Array]:
    """One step of (15): ``vel_cmd_ned_m_s`` = R_v v_v from the command sent over the last period."""
    l1, l2 = discrete_gains(gains[0], gains[1], h)
    pred = pos_hat + (vel_cmd_ned_m_s + d_hat) * h
    r = pos_meas - pred
    return pred + l1 * r, d_hat + l2 * r


def rotational_step(
    heading_hat: float, d_hat: float, yaw_rate_cmd: float, heading_meas: float, gains: tuple[float, float], h: float
) -> tuple[float, float]:
    """One step of (16) with the heading innovation wrapped to [-pi, pi)."""
    l1, l2 = discrete_gains(gains[0], gains[1], h)
    pred = heading_hat + (yaw_rate_cmd + d_hat) * h
    r = wrap_angle_rad(heading_meas - pred)
    return wrap_angle_rad(pred + l1 * r), d_hat + l2 * r
