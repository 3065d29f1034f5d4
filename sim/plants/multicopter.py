"""The multicopter, a rigid body driven by thrust (:func:`step_multicopter`).

The autopilot commands an acceleration a_c (the thrust beyond hover over the mass, NED), which
the vehicle realises through its attitude (horizontal: a tilt, lag tau_att) and its collective
thrust (vertical, lag tau_thr), against a linear drag k on the velocity through the air::

    p' = v + d,   v' = a - k v,   a' = (a_c - a) / tau,   psi' = r + d_w,   r' = (sat(r_c) - r) / tau_r

``sat`` clips the yaw rate to +-yaw_rate_max.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Sequence

from rmpf_link.model.geometry import wrap_angle_rad
from sim.plants.disturbances import Disturbance
from sim.plants.integration import clip, rk4


MULTICOPTER_THRUST_LAG_S = 0.05  # collective thrust (motor spin-up) response: the vertical acceleration's lag


@dataclass(frozen=True, slots=True)
class MulticopterParams:
    """The thrust-driven multicopter (module doc): attitude and thrust lags, linear drag, yaw-rate loop."""

    attitude_lag_s: float = 0.15  # tilt response: the horizontal acceleration's lag
    thrust_lag_s: float = MULTICOPTER_THRUST_LAG_S
    drag_1_s: float = 1.0  # linear drag / mass (PX4's SIH quadrotor: 1 N/(m/s) on 1 kg)
    tau_yaw_rate_s: float = 0.5
    yaw_rate_max_rad_s: float = 0.6


class MulticopterState(NamedTuple):
    north_m: float
    east_m: float
    down_m: float
    heading_rad: float
    vel_n_m_s: float  # velocity through the air, NED
    vel_e_m_s: float
    vel_d_m_s: float
    acc_n_m_s2: float  # the thrust's acceleration beyond hover, NED (horizontal: the tilt)
    acc_e_m_s2: float
    acc_d_m_s2: float
    yaw_rate_rad_s: float


class MulticopterCommand(NamedTuple):
    acc_n_m_s2: float
    acc_e_m_s2: float
    acc_d_m_s2: float
    yaw_rate_rad_s: float


def step_multicopter(
    p: MulticopterParams, x: MulticopterState, u: MulticopterCommand, d: Disturbance, dt_s: float
) -> MulticopterState:
    """One RK4 step of the multicopter (module doc): p' = v + d, v' = a - k v, a' = (a_c - a)/tau, yaw-rate lag.

    The yaw-rate command is clipped to +-yaw_rate_max; the heading is wrapped to [-pi, pi).
    """
    k = p.drag_1_s
    inv_att, inv_thr, inv_r = 1.0 / p.attitude_lag_s, 1.0 / p.thrust_lag_s, 1.0 / p.tau_yaw_rate_s
    rmax = p.yaw_rate_max_rad_s
    an, ae, ad, rc = u.acc_n_m_s2, u.acc_e_m_s2, u.acc_d_m_s2, clip(u.yaw_rate_rad_s, -rmax, rmax)
    dn, de, dd, dw = d

    def f(s: Sequence[float]) -> tuple[float, ...]:
        _, _, _, _, vn, ve, vd, a_n, a_e, a_d, r = s
        return (
            vn + dn, ve + de, vd + dd, r + dw,
            a_n - k * vn, a_e - k * ve, a_d - k * vd,
            (an - a_n) * inv_att, (ae - a_e) * inv_att, (ad - a_d) * inv_thr,
            (rc - r) * inv_r,
        )  # fmt: skip

    y = rk4(f, x, dt_s)
    y[3] = wrap_angle_rad(y[3])
    return MulticopterState(*y)
