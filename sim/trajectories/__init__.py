"""Ground-truth target trajectories (pure): pose, velocity and yaw rate at any time.

Conventions: NED (x north, y east, z down), heading from north positive clockwise seen from
above (radians), heading = course (the target moves along its heading). Every trajectory is
planar; :class:`~sim.trajectories.closed_form.WithDepth` adds a depth profile for 3D runs.

Modules:
- :mod:`sim.trajectories.base`: :class:`~sim.trajectories.base.TruthState` and the
  :class:`~sim.trajectories.base.Trajectory` protocol;
- :mod:`sim.trajectories.closed_form`: the paper's exact loiter (the experiment's ground truth,
  Sec. IV-D), chains of lines, arcs and speed ramps (straight, figure-eight, sharp turns,
  stop-and-go), the depth profile;
- :mod:`sim.trajectories.steered`: a vehicle with a first-order heading loop and a turn-rate
  limit steered by a course field (the paper's loiter as a real vehicle flies it, waypoints).

:func:`trajectory_from_config` builds the one ``target_sim.trajectory`` names.
"""

from __future__ import annotations

import math

from rmpf_link.config.sim import TargetSimConfig
from sim.trajectories.base import Trajectory, sense
from sim.trajectories.closed_form import ExactLoiter, WithDepth, figure_eight, sharp_turns, stop_and_go, straight
from sim.trajectories.steered import SteeredTrajectory, WaypointGuidance, vector_field_loiter


def trajectory_from_config(cfg: TargetSimConfig) -> Trajectory:
    """The trajectory ``cfg.trajectory`` with its parameters (see :class:`TargetSimConfig`)."""
    c = (float(cfg.loiter_center_ned_m[0]), float(cfg.loiter_center_ned_m[1]))
    s = sense(cfg.direction)
    on_circle = (c[0] + cfg.loiter_radius_m, c[1])
    start = on_circle if cfg.trajectory.startswith("loiter") else (0.0, 0.0)
    if cfg.start_pos_ned_m is not None:
        start = (float(cfg.start_pos_ned_m[0]), float(cfg.start_pos_ned_m[1]))
    heading = 0.0
    if cfg.trajectory.startswith("loiter"):  # along the circle at the start's bearing
        heading = math.atan2(start[1] - c[1], start[0] - c[0]) + s * 0.5 * math.pi
    if cfg.start_heading_rad is not None:
        heading = cfg.start_heading_rad
    traj: Trajectory
    if cfg.trajectory == "loiter_exact":  # the schema allows no start pose here: it starts on its circle
        traj = ExactLoiter(c, cfg.loiter_radius_m, cfg.speed_m_s, cfg.direction)
    elif cfg.trajectory == "loiter":
        traj = vector_field_loiter(
            c,
            cfg.loiter_radius_m,
            cfg.speed_m_s,
            cfg.direction,
            start,
            heading,
            cfg.vector_field_gain_1_m,
            cfg.heading_time_constant_s,
            cfg.yaw_rate_max_rad_s,
        )
    elif cfg.trajectory == "straight":
        traj = straight(start, heading, cfg.speed_m_s)
    elif cfg.trajectory == "figure_eight":
        traj = figure_eight(start, heading, cfg.speed_m_s, cfg.figure_eight_radius_m, cfg.direction)
    elif cfg.trajectory == "sharp_turns":
        traj = sharp_turns(
            start, heading, cfg.speed_m_s, cfg.leg_duration_s, cfg.turn_angle_rad, cfg.turn_rate_rad_s, cfg.direction
        )
    elif cfg.trajectory == "stop_and_go":
        traj = stop_and_go(start, heading, cfg.speed_m_s, cfg.go_duration_s, cfg.stop_duration_s, cfg.accel_m_s2)
    else:
        guidance = WaypointGuidance(
            tuple((float(w[0]), float(w[1])) for w in cfg.waypoints_ned_m), cfg.waypoint_acceptance_m, cfg.waypoints_loop
        )
        traj = SteeredTrajectory(
            start, heading, cfg.speed_m_s, guidance, cfg.heading_time_constant_s, cfg.yaw_rate_max_rad_s
        )
    if cfg.dimensions == 3:
        traj = WithDepth(traj, cfg.depth_m, cfg.depth_amplitude_m, cfg.depth_period_s)
    return traj
