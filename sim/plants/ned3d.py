"""The NED-velocity plant (an ROV).

**ned3d**, state ``(north_m, east_m, down_m, heading_rad, vel_n_m_s, vel_e_m_s, vel_d_m_s,
yaw_rate_rad_s)`` where ``vel_*`` is the velocity through the fluid::

    p' = v + d,   psi' = r + d_w,   v' = (sat(v_c) - v) / tau_v,   r' = (sat(r_c) - r) / tau_r

``sat`` clips the horizontal speed to speed_max, the vertical one to vertical_speed_max and the
yaw rate to +-yaw_rate_max.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from rmpf_link.model.geometry import wrap_angle_rad
from sim.plants.disturbances import Disturbance
from sim.plants.integration import clip


@dataclass(frozen=True, slots=True)
class Ned3dParams:
    """Inner-loop lags and limits of the NED-velocity plant."""

    tau_speed_s: float = 1.0
    tau_yaw_rate_s: float = 0.5
    speed_max_m_s: float = 2.5  # horizontal
    vertical_speed_max_m_s: float = 1.0
    yaw_rate_max_rad_s: float = 0.6


class Ned3dState(NamedTuple):
    north_m: float
    east_m: float
    down_m: float
    heading_rad: float
    vel_n_m_s: float  # velocity through the fluid, NED
    vel_e_m_s: float
    vel_d_m_s: float
    yaw_rate_rad_s: float


class Ned3dCommand(NamedTuple):
    vel_n_m_s: float
    vel_e_m_s: float
    vel_d_m_s: float
    yaw_rate_rad_s: float


def saturate_ned3d(p: Ned3dParams, u: Ned3dCommand) -> Ned3dCommand:
    """Horizontal speed scaled down to ``speed_max``, vertical and yaw rate clipped."""
    vn, ve = u.vel_n_m_s, u.vel_e_m_s
    h = math.hypot(vn, ve)
    if h > p.speed_max_m_s:
        k = p.speed_max_m_s / h
        vn, ve = vn * k, ve * k
    w, r = p.vertical_speed_max_m_s, p.yaw_rate_max_rad_s
    return Ned3dCommand(vn, ve, clip(u.vel_d_m_s, -w, w), clip(u.yaw_rate_rad_s, -r, r))


def step_ned3d(p: Ned3dParams, x: Ned3dState, u: Ned3dCommand, d: Disturbance, dt_s: float) -> Ned3dState:
    """One RK4 step of the NED-velocity plant (linear, so RK4 is exact up to O(dt^5))."""
    c = saturate_ned3d(p, u)
    cmd = (c.vel_n_m_s, c.vel_e_m_s, c.vel_d_m_s, c.yaw_rate_rad_s)
    lag = (x.vel_n_m_s, x.vel_e_m_s, x.vel_d_m_s, x.yaw_rate_rad_s)
    taus = (p.tau_speed_s, p.tau_speed_s, p.tau_speed_s, p.tau_yaw_rate_s)
    # each lag y' = (c - y)/tau advanced by RK4, and its RK4 integral for the position/heading
    new_lag = []
    integral = []
    for y, cy, tau in zip(lag, cmd, taus):
        k1 = (cy - y) / tau
        k2 = (cy - (y + 0.5 * dt_s * k1)) / tau
        k3 = (cy - (y + 0.5 * dt_s * k2)) / tau
        k4 = (cy - (y + dt_s * k3)) / tau
        new_lag.append(y + dt_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4))
        # positions: p' = y(t) + d with y at the RK4 stages y, y+h/2 k1, y+h/2 k2, y+h k3
        integral.append(dt_s / 6.0 * (y + 2.0 * (y + 0.5 * dt_s * k1) + 2.0 * (y + 0.5 * dt_s * k2) + y + dt_s * k3))
    return Ned3dState(
        x.north_m + integral[0] + dt_s * d.current_n_m_s,
        x.east_m + integral[1] + dt_s * d.current_e_m_s,
        x.down_m + integral[2] + dt_s * d.current_d_m_s,
        wrap_angle_rad(x.heading_rad + integral[3] + dt_s * d.d_omega_rad_s),
        new_lag[0],
        new_lag[1],
        new_lag[2],
        new_lag[3],
    )


def ned3d_ground_velocity(x: Ned3dState, d: Disturbance) -> tuple[float, float, float, float]:
    """True velocity over ground (north, east, down) in m/s and true yaw rate (rad/s)."""
    return (
        x.vel_n_m_s + d.current_n_m_s,
        x.vel_e_m_s + d.current_e_m_s,
        x.vel_d_m_s + d.current_d_m_s,
        x.yaw_rate_rad_s + d.d_omega_rad_s,
    )
