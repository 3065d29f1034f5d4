# Team member 1 of the compose file's `team` profile (docs/team.md): config/boat.yaml's boat
# profile, member 1 of 3 of the team `compose` through the router, the team's target (the
# paper's loiter at 0.4 m/s) on its own key, this boat's start and current.
controller:
  limits:
    speed_min_m_s: 0.6
team:
  name: compose
  index: 1
  members: 3
  uri: zenoh+client://tcp/router:7447
target_link:
  uri: zenoh+client://tcp/router:7447
  key_expr: rmpf/team-target/pose
target_sim:
  speed_m_s: 0.4
vehicle_sim:
  initial_pos_ned_m: [39.32, 16.84]
  initial_heading_rad: 5.600
  current_ned_m_s: [0.048, 0.094]
  seed: 1
