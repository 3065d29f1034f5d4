"""The planar plants: kinematics (1) of Reis et al. (n = 2) with the autopilot's first-order inner loop.

* **unicycle** (the paper's planar vehicle), state ``(north_m, east_m, heading_rad,
  speed_m_s, yaw_rate_rad_s)``::

      n' = v cos(psi) + d_n,   e' = v sin(psi) + d_e,   psi' = r + d_w       (1), n = 2
      v' = (sat(v_c) - v) / tau_v,   r' = (sat(r_c) - r) / tau_r           (first-order inner loop)

* **boat**: as the unicycle, but a rudder only turns the hull when it moves through the
  water: the yaw-rate loop tracks ``a(v) sat(r_c)`` with the authority
  ``a(v) = min(|v| / v_full, a_max)``, so the boat cannot yaw at zero speed (``a_max`` < 1:
  a real boat falls a little short of the commanded rate even at speed).

* **lauv**: the boat's equations with the constants of DUNE's VSIM model of the LSTS Light AUV
  (:data:`LAUV`, below): no reverse, a motor cut-off, full fin authority only with way on, and
  its depth as a rate-limited first-order lag (:func:`lauv_depth_step`).

* **ackermann** (a car-like rover, front-wheel steering): the unicycle whose turn is bounded by
  its minimum turning radius R_min: it turns at r_a = sat_b(r), b = |v| / R_min, so not at all
  at rest, and its steering loop tracks sat_b(sat(r_c))::

      psi' = sat_b(r) + d_w,   r' = (sat_b(sat(r_c)) - r) / tau_r          (:func:`step_planar`)

``sat`` clips the forward speed to [speed_min, speed_max] (a command below ``motor_cutoff``
stops the motor: 0) and the yaw rate to +-yaw_rate_max.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

from rmpf_link.model.geometry import wrap_angle_rad
from sim.plants.disturbances import Disturbance
from sim.plants.integration import clip, rk4


@dataclass(frozen=True, slots=True)
class PlanarParams:
    """Inner-loop lags and limits of the planar plants; ``full_authority_speed_m_s`` 0 = unicycle (a = 1)."""

    tau_speed_s: float = 1.0
    tau_yaw_rate_s: float = 0.5
    speed_min_m_s: float = 0.0
    speed_max_m_s: float = 2.5
    yaw_rate_max_rad_s: float = 0.6
    full_authority_speed_m_s: float = 0.0  # boat: speed through water at which the rudder has full effect
    authority_max: float = 1.0  # boat: cap on the authority a(v)
    motor_cutoff_m_s: float = 0.0  # a speed command below this stops the motor (0: none)
    min_turn_radius_m: float = 0.0  # ackermann: |yaw rate| <= |v| / this (0: no bound, the other plants)


class PlanarState(NamedTuple):
    north_m: float
    east_m: float
    heading_rad: float
    speed_m_s: float  # forward speed through the water (body x)
    yaw_rate_rad_s: float  # inner-loop yaw rate (without d_w)


class PlanarCommand(NamedTuple):
    speed_m_s: float
    yaw_rate_rad_s: float



def saturate_speed(p: PlanarParams, speed_cmd_m_s: float) -> float:
    """The forward-speed command the plant acts on: clipped to [speed_min, speed_max]; 0 below the motor cut-off."""
    v = clip(speed_cmd_m_s, p.speed_min_m_s, p.speed_max_m_s)
    cut = p.motor_cutoff_m_s
    return 0.0 if cut and v < cut else v


def saturate_planar(p: PlanarParams, speed_cmd_m_s: float, yaw_rate_cmd_rad_s: float) -> tuple[float, float]:
    """Commands clipped to the plant's limits (:func:`saturate_speed`, |r| <= yaw_rate_max)."""
    r = p.yaw_rate_max_rad_s
    return saturate_speed(p, speed_cmd_m_s), clip(yaw_rate_cmd_rad_s, -r, r)


def planar_rk4(
    north_m: float,
    east_m: float,
    heading_rad: float,
    speed_m_s: float,
    yaw_rate_rad_s: float,
    speed_cmd_m_s: float,
    yaw_rate_cmd_rad_s: float,
    current_n_m_s: float,
    current_e_m_s: float,
    d_omega_rad_s: float,
    dt_s: float,
    inv_tau_speed: float,
    inv_tau_yaw_rate: float,
    inv_full_authority_speed: float,
    authority_max: float = 1.0,
) -> tuple[float, float, float, float, float]:
    """Scalar RK4 step of the planar plant (the hot path); commands already saturated.

    Derivative (1) with the lags: n' = v cos psi + d_n, e' = v sin psi + d_e, psi' = r + d_w,
    v' = (v_c - v)/tau_v, r' = (a(v) r_c - r)/tau_r with
    a(v) = min(|v| inv_full_authority_speed, authority_max) (``inv_full_authority_speed`` = 0
    means a = 1: the unicycle). Returns the new (north, east, heading unwrapped, speed, yaw rate).
    """
    h2 = 0.5 * dt_s
    cos, sin = math.cos, math.sin
    a_max = authority_max if inv_full_authority_speed else 1.0
    # stage 1
    a = abs(speed_m_s) * inv_full_authority_speed if inv_full_authority_speed else 1.0
    k1n = speed_m_s * cos(heading_rad)
    k1e = speed_m_s * sin(heading_rad)
    k1p = yaw_rate_rad_s
    k1v = (speed_cmd_m_s - speed_m_s) * inv_tau_speed
    k1r = ((a if a < a_max else a_max) * yaw_rate_cmd_rad_s - yaw_rate_rad_s) * inv_tau_yaw_rate
    # stage 2
    psi = heading_rad + h2 * (k1p + d_omega_rad_s)
    v = speed_m_s + h2 * k1v
    r = yaw_rate_rad_s + h2 * k1r
    a = abs(v) * inv_full_authority_speed if inv_full_authority_speed else 1.0
    k2n = v * cos(psi)
    k2e = v * sin(psi)
    k2p = r
    k2v = (speed_cmd_m_s - v) * inv_tau_speed
    k2r = ((a if a < a_max else a_max) * yaw_rate_cmd_rad_s - r) * inv_tau_yaw_rate
    # stage 3
    psi = heading_rad + h2 * (k2p + d_omega_rad_s)
    v = speed_m_s + h2 * k2v
    r = yaw_rate_rad_s + h2 * k2r
    a = abs(v) * inv_full_authority_speed if inv_full_authority_speed else 1.0
    k3n = v * cos(psi)
    k3e = v * sin(psi)
    k3p = r
    k3v = (speed_cmd_m_s - v) * inv_tau_speed
    k3r = ((a if a < a_max else a_max) * yaw_rate_cmd_rad_s - r) * inv_tau_yaw_rate
    # stage 4
    psi = heading_rad + dt_s * (k3p + d_omega_rad_s)
    v = speed_m_s + dt_s * k3v
    r = yaw_rate_rad_s + dt_s * k3r
    a = abs(v) * inv_full_authority_speed if inv_full_authority_speed else 1.0
    k4n = v * cos(psi)
    k4e = v * sin(psi)
    k4p = r
    k4v = (speed_cmd_m_s - v) * inv_tau_speed
    k4r = ((a if a < a_max else a_max) * yaw_rate_cmd_rad_s - r) * inv_tau_yaw_rate
    s = dt_s / 6.0
    return (
        north_m + s * (k1n + 2.0 * (k2n + k3n) + k4n) + dt_s * current_n_m_s,
        east_m + s * (k1e + 2.0 * (k2e + k3e) + k4e) + dt_s * current_e_m_s,
        heading_rad + s * (k1p + 2.0 * (k2p + k3p) + k4p) + dt_s * d_omega_rad_s,
        speed_m_s + s * (k1v + 2.0 * (k2v + k3v) + k4v),
        yaw_rate_rad_s + s * (k1r + 2.0 * (k2r + k3r) + k4r),
    )



def ackermann_turn_rate(speed_m_s: float, yaw_rate_rad_s: float, inv_min_turn_radius: float) -> float:
    """The rate a car-like vehicle turns at: sat_b(r), b = |v| / R_min (no turn at rest)."""
    b = abs(speed_m_s) * inv_min_turn_radius
    return clip(yaw_rate_rad_s, -b, b)


def ackermann_rk4(
    north_m: float,
    east_m: float,
    heading_rad: float,
    speed_m_s: float,
    yaw_rate_rad_s: float,
    speed_cmd_m_s: float,
    yaw_rate_cmd_rad_s: float,
    current_n_m_s: float,
    current_e_m_s: float,
    d_omega_rad_s: float,
    dt_s: float,
    inv_tau_speed: float,
    inv_tau_yaw_rate: float,
    inv_min_turn_radius: float,
) -> tuple[float, float, float, float, float]:
    """RK4 step of the ``ackermann`` plant (module doc), commands already saturated; the heading unwrapped.

    n' = v cos psi + d_n, e' = v sin psi + d_e, psi' = sat_b(r) + d_w, v' = (v_c - v)/tau_v,
    r' = (sat_b(r_c) - r)/tau_r with b = |v| / R_min: r is the steering loop's rate, sat_b(r) the turn.
    """

    def f(x: Sequence[float]) -> tuple[float, float, float, float, float]:
        _, _, psi, v, r = x
        return (
            v * math.cos(psi) + current_n_m_s,
            v * math.sin(psi) + current_e_m_s,
            ackermann_turn_rate(v, r, inv_min_turn_radius) + d_omega_rad_s,
            (speed_cmd_m_s - v) * inv_tau_speed,
            (ackermann_turn_rate(v, yaw_rate_cmd_rad_s, inv_min_turn_radius) - r) * inv_tau_yaw_rate,
        )

    n, e, psi, v, r = rk4(f, (north_m, east_m, heading_rad, speed_m_s, yaw_rate_rad_s), dt_s)
    return n, e, psi, v, r


def step_planar(p: PlanarParams, x: PlanarState, u: PlanarCommand, d: Disturbance, dt_s: float) -> PlanarState:
    """One RK4 step of the unicycle/boat/ackermann; the command is saturated first, heading wrapped to [-pi, pi)."""
    vc, rc = saturate_planar(p, u[0], u[1])
    if p.min_turn_radius_m > 0.0:
        n, e, psi, v, r = ackermann_rk4(
            x[0], x[1], x[2], x[3], x[4], vc, rc, d[0], d[1], d[3], dt_s,
            1.0 / p.tau_speed_s, 1.0 / p.tau_yaw_rate_s, 1.0 / p.min_turn_radius_m,
        )  # fmt: skip
        return PlanarState(n, e, wrap_angle_rad(psi), v, r)
    v_full = p.full_authority_speed_m_s
    n, e, psi, v, r = planar_rk4(
        x[0], x[1], x[2], x[3], x[4], vc, rc, d[0], d[1], d[3], dt_s,
        1.0 / p.tau_speed_s, 1.0 / p.tau_yaw_rate_s, 1.0 / v_full if v_full > 0.0 else 0.0, p.authority_max,
    )  # fmt: skip
    return PlanarState(n, e, wrap_angle_rad(psi), v, r)


def planar_ground_velocity(x: PlanarState, d: Disturbance, p: PlanarParams | None = None) -> tuple[float, float, float]:
    """True velocity over ground (north, east) in m/s and true yaw rate r + d_w (rad/s; ackermann: sat_b(r) + d_w)."""
    r = x.yaw_rate_rad_s
    if p is not None and p.min_turn_radius_m > 0.0:
        r = ackermann_turn_rate(x.speed_m_s, r, 1.0 / p.min_turn_radius_m)
    return (
        x.speed_m_s * math.cos(x.heading_rad) + d.current_n_m_s,
        x.speed_m_s * math.sin(x.heading_rad) + d.current_e_m_s,
        r + d.d_omega_rad_s,
    )


# ----------------------------------------------------------------------------- the LAUV

# The LSTS Light AUV as DUNE's VSIM models it (model ``lauv``: surge mass 24 kg + 1 kg added,
# surge drag 2.4 v + 2.4 v|v| N, one thruster of 12 N at most, four fins at x = -0.455 m with
# force coefficient 9.64 N per rad per (m/s)^2 and 25 deg travel, yaw damping 9.7 r + 9.1 r|r| N m),
# with DUNE's speed and attitude loops around it, reduced to the planar plant (1) with first-order
# inner loops:
LAUV_SPEED_MAX_M_S = 1.8  # thrust = drag: 12 = 2.4 v + 2.4 v^2 at v = 1.79 m/s (1.77-1.83 measured on DUNE's simulation)
LAUV_MOTOR_CUTOFF_M_S = 0.1  # DUNE's speed loop switches the motor off below this reference (measured)
LAUV_TAU_SPEED_S = 3.0  # full thrust from rest reaches 63 % of top speed in 3.0 s (VSIM surge model);
#                         the linearised surge time constant at 1.25 m/s, 25 / (2.4 + 4.8 * 1.25), is 3.0 s too
LAUV_TAU_YAW_RATE_S = 0.25  # the heading-rate response lag measured on DUNE's simulation (~0.2 s)
LAUV_YAW_RATE_MAX_RAD_S = math.radians(30.0)  # the LAUV configuration's heading-rate loop limit
LAUV_FULL_AUTHORITY_SPEED_M_S = 1.4  # the fins (25 deg) hold 30 deg/s from this speed through the water (see LAUV)
LAUV_TAU_DEPTH_S = 4.0  # depth loop (chosen: DUNE's depth/pitch cascade settles in several seconds)
LAUV_VERTICAL_SPEED_MAX_M_S = 0.3  # about 1.2 m/s cruise at a 15 deg pitch limit (chosen)

LAUV = PlanarParams(
    tau_speed_s=LAUV_TAU_SPEED_S,
    tau_yaw_rate_s=LAUV_TAU_YAW_RATE_S,
    speed_min_m_s=0.0,  # the thruster does not reverse
    speed_max_m_s=LAUV_SPEED_MAX_M_S,
    yaw_rate_max_rad_s=LAUV_YAW_RATE_MAX_RAD_S,
    full_authority_speed_m_s=LAUV_FULL_AUTHORITY_SPEED_M_S,
    authority_max=1.0,  # DUNE's heading-rate loop (a PID) reaches its reference once the fins allow it
    motor_cutoff_m_s=LAUV_MOTOR_CUTOFF_M_S,
)
"""The ``lauv`` plant: the boat's planar model with the LAUV's constants.

Fin authority grows with the speed through the water, a(v) = min(v / v_full, 1), zero at rest
(a fin-steered AUV has no yaw authority without way on). v_full is where full fin holds the
heading-rate loop's limit: the vertical fin pair's yaw moment at 25 deg is
2 * 9.64 * 0.455 m * 0.436 rad * v^2 = 3.83 v^2 N m against the VSIM yaw damping
9.7 r + 9.1 r^2 N m, which at r = 30 deg/s (0.524 rad/s) is 7.58 N m: v = 1.41 m/s. (The same
balance gives 0.63 rad/s at full fin and 1.6 m/s, where DUNE's simulated LAUV reached 0.60-0.64
rad/s when asked for more than its loop's limit, since DUNE does not limit an external
heading-rate reference; the plant keeps the configured 30 deg/s, the stricter.)
"""


def lauv_depth_step(depth_m: float, depth_cmd_m: float, dt_s: float) -> tuple[float, float]:
    """One step of the LAUV's depth: z' = sat((z_c - z) / tau_z), |z'| <= w_max, z >= 0 (the surface).

    Exact for the lag, z_c + (z - z_c) exp(-dt / tau_z), while its rate is within w_max; at w_max
    otherwise. Returns the new depth and the mean vertical speed over the step (m/s, down).
    """
    if depth_m == depth_cmd_m:
        return depth_m, 0.0
    err = depth_cmd_m - depth_m
    w_max = LAUV_VERTICAL_SPEED_MAX_M_S
    if abs(err) <= w_max * LAUV_TAU_DEPTH_S:
        z = depth_cmd_m - err * math.exp(-dt_s / LAUV_TAU_DEPTH_S)
    else:
        z = depth_m + math.copysign(w_max * dt_s, err)
    z = max(z, 0.0)
    return z, (z - depth_m) / dt_s
