"""Vehicle plants for the SITL: kinematics (1) of Reis et al. with the autopilot's inner loop.

The plants, all pure functions of explicit state, command and disturbance:

* :mod:`sim.plants.planar` -- **unicycle** (the paper's planar vehicle), **boat** (the rudder's
  authority grows with the speed through the water), **lauv** (the boat with the LSTS Light
  AUV's constants, :data:`LAUV`, and its depth lag) and **ackermann** (a car-like rover whose
  turn is bounded by its minimum turning radius): :func:`step_planar`;
* :mod:`sim.plants.ned3d` -- **ned3d** (an ROV, NED velocity through the fluid): :func:`step_ned3d`;
* :mod:`sim.plants.multicopter` -- **multicopter**, a rigid body driven by thrust:
  :func:`step_multicopter`.

Each step saturates the command first (``sat``, per plant in its module) and integrates with
classical fixed-step RK4 (:mod:`sim.plants.integration`). The disturbance (current d,
rotational d_w) is held constant over one step; :class:`DisturbanceProcess`
(:mod:`sim.plants.disturbances`) generates it (constant + Gauss-Markov current + 1-cos gusts,
seeded). Every name is importable from ``sim.plants``.
"""

from __future__ import annotations

from sim.plants.disturbances import (
    Disturbance,
    DisturbanceParams,
    DisturbanceProcess,
    gauss_markov_step,
    gust_speed_m_s,
)
from sim.plants.integration import clip, rk4
from sim.plants.multicopter import (
    MULTICOPTER_THRUST_LAG_S,
    MulticopterCommand,
    MulticopterParams,
    MulticopterState,
    step_multicopter,
)
from sim.plants.ned3d import (
    Ned3dCommand,
    Ned3dParams,
    Ned3dState,
    ned3d_ground_velocity,
    saturate_ned3d,
    step_ned3d,
)
from sim.plants.planar import (
    LAUV,
    LAUV_FULL_AUTHORITY_SPEED_M_S,
    LAUV_MOTOR_CUTOFF_M_S,
    LAUV_SPEED_MAX_M_S,
    LAUV_TAU_DEPTH_S,
    LAUV_TAU_SPEED_S,
    LAUV_TAU_YAW_RATE_S,
    LAUV_VERTICAL_SPEED_MAX_M_S,
    LAUV_YAW_RATE_MAX_RAD_S,
    PlanarCommand,
    PlanarParams,
    PlanarState,
    ackermann_rk4,
    ackermann_turn_rate,
    lauv_depth_step,
    planar_ground_velocity,
    planar_rk4,
    saturate_planar,
    saturate_speed,
    step_planar,
)

__all__ = [
    "LAUV",
    "LAUV_FULL_AUTHORITY_SPEED_M_S",
    "LAUV_MOTOR_CUTOFF_M_S",
    "LAUV_SPEED_MAX_M_S",
    "LAUV_TAU_DEPTH_S",
    "LAUV_TAU_SPEED_S",
    "LAUV_TAU_YAW_RATE_S",
    "LAUV_VERTICAL_SPEED_MAX_M_S",
    "LAUV_YAW_RATE_MAX_RAD_S",
    "MULTICOPTER_THRUST_LAG_S",
    "Disturbance",
    "DisturbanceParams",
    "DisturbanceProcess",
    "MulticopterCommand",
    "MulticopterParams",
    "MulticopterState",
    "Ned3dCommand",
    "Ned3dParams",
    "Ned3dState",
    "PlanarCommand",
    "PlanarParams",
    "PlanarState",
    "ackermann_rk4",
    "ackermann_turn_rate",
    "clip",
    "gauss_markov_step",
    "gust_speed_m_s",
    "lauv_depth_step",
    "ned3d_ground_velocity",
    "planar_ground_velocity",
    "planar_rk4",
    "rk4",
    "saturate_ned3d",
    "saturate_planar",
    "saturate_speed",
    "step_multicopter",
    "step_ned3d",
    "step_planar",
]
