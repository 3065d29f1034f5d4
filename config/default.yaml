# rmpf_link default configuration: the paper's values (Reis et al., Sec. IV; the scenario of Sec. IV-D, docs/paper.md).
# Valid for every command (rmpf-link run/demo/check-config, rmpf-sim vehicle/target/experiment).
# Units are in the key names; frames are local NED (x north, y east, z down), headings from north, clockwise.
# Every key is optional in your own files: missing keys take these values. The schema with the meaning
# of every key is rmpf_link/config/schema.py and rmpf_link/config/sim.py (docs/configuration.md); `rmpf-link check-config FILE` validates a file.
controller:
  law: fosm_do
  k_p: [0.2, 0.2]
  epsilon_m: [1.0, 0.0]
  rho_m_s: 0.2
  boundary_layer_m: 0.5
  gamma_dot_d_m_s: 1.0
  k_eta: 4.0
  g_err: sat
  dead_zone_delta: 1.0
  progress: steady  # steady: k_eta capped so gamma_dot never runs backwards; paper: k_eta as set
  lower_gamma_dot_d: false  # true: fly the largest feasible gamma_dot_d when the limits cannot hold this one
  observer:
    rise_time_s: 20.0
    translational_gains: null
    rotational_gains: null
  limits:
    speed_min_m_s: 0.0
    speed_max_m_s: 2.5
    yaw_rate_max_rad_s: 0.6
    roll_rate_max_rad_s: 0.6
    pitch_rate_max_rad_s: 0.6
  target_bounds:
    speed_max_m_s: 1.0
    yaw_rate_max_rad_s: 0.016666666666666666
    disturbance_max_m_s: 0.15
path:
  type: circle
  radius_m: 20.0
  phase_rad: 0.0
  direction: ccw
  semi_major_m: 25.0
  semi_minor_m: 15.0
  offset_m: [0.0, 0.0]
  line_direction: [1.0, 0.0]
  climb_per_turn_m: 5.0
  depth_m: 0.0
  tilt_rad: 0.3
estimator:
  type: ct_ekf  # ct_ekf: the IMM of coordinated-turn EKFs (turning targets); paper: the paper's constant-velocity filter
  process_var_pos: 0.1
  process_var_heading: 0.0001
  process_var_depth: 0.001  # the depth filter's white acceleration, (m/s^2)^2
  meas_var_pos_m2: 0.1
  meas_var_heading_rad2: 0.0001
  init_std_pos_m: 2.0
  init_std_heading_rad: 1.0
  init_std_vel_m_s: 0.1
  init_std_yaw_rate_rad_s: 0.1
  timeout_s: null  # the feed's default: 10 s (wire, MAVLink, NMEA GPS, IMC), 65 s (AIS)
  coast_s: null  # past the timeout, follow the prediction this much longer at most; null: the feed's default, 50 s (AIS 60 s); 0: hold at the timeout (the paper)
  coast_max_pos_std_m: 3.0  # ... while its position std stays within this; then hold the target at its last received pose
  history_s: 5.0
  fuse_reported_velocity: true
  meas_var_vel_m2_s2: 0.01
  meas_var_yaw_rate_rad2_s2: 0.0001
  smoothing: auto  # what the law gets: blend (each fix's correction blended in over smoothing_blend_s), none, auto (blend with ct_ekf)
  smoothing_blend_s: 1.0
  ct_cruise_speed_psd_m2_s3: 2.0e-07
  ct_cruise_yaw_rate_psd_rad2_s3: 1.0e-09
  ct_manoeuvre_speed_psd_m2_s3: 0.01
  ct_manoeuvre_yaw_rate_psd_rad2_s3: 0.001
  ct_cruise_sojourn_s: 10000.0
  ct_manoeuvre_sojourn_s: 10.0
  ct_current_psd_m2_s3: 1.0e-07
  ct_init_std_speed_m_s: 2.0
  ct_init_std_current_m_s: 0.3
target_link:
  uri: zenoh://tcp/127.0.0.1:7461
  key_expr: rmpf/target/pose
  hmac_key_file: null
  zenoh_config_file: null
  max_age_s: null  # the feed's default: 2 s, AIS 5 s
  max_target_speed_m_s: 5.0
  gate_margin_m: 10.0
autopilot_link:
  uri: udpin:127.0.0.1:14551
  dialect: ardupilot
  source_system: 1
  source_component: 191
  target_system: 1
  target_component: 1
  signing_key_file: null
  heartbeat_timeout_s: 3.0
  telemetry_rate_hz: 10.0
  imc:  # an imc+udp:// uri: the daemon as an IMC node beside a DUNE vehicle (docs/imc.md)
    system_id: 16978  # 0x4252, the daemon's IMC address
    system_name: rmpf-link
    vehicle: null  # the vehicle's IMC system name; null: the first system that reports a VehicleState
    scope_ref: 2147418113  # 0x7FFF0001, above DUNE's own maneuvers
    loops_period_s: 1.0
    announce_period_s: 10.0
    engage_timeout_s: 15.0
    depth_m: 0.0
safety:
  min_standoff_m: 3.0
  max_range_from_target_m: 500.0
  max_range_from_origin_m: 5000.0
  engage_ramp_s: 5.0
  hold_timeout_s: 60.0
  resume_after_failsafe: false  # true: back to GUIDED/OFFBOARD once the autopilot's own failsafe has cleared (docs/safety.md)
  resume_healthy_s: 10.0
  resume_max_attempts: 3
daemon:
  rate_hz: 10.0
  auto_engage: false
  log_dir: null
  start_gamma: join
  pose_timeout_s: 1.0
  engage_retry_s: 2.0
  body_frame_3d: upright
vehicle:
  steering: auto
  full_authority_speed_m_s: 1.0
  steerage_speed_m_s: 0.5
  height_gain_1_s: 0.5
  vertical_speed_max_m_s: 1.0
  heading_gain_1_s: 1.0
  heading_hold_speed_m_s: 0.1
  shaping:  # acceleration limits on what is sent; null: the steering class's default (control/shaping.py)
    accel_max_m_s2: null
    yaw_accel_max_rad_s2: null
  holonomic:  # multirotors, vectored ROVs
    law: velocity  # velocity: the fully actuated law (the NED velocity commanded); unicycle: the law (8)
    heading: travel  # travel: the nose along p_d's travel; target: towards the target
team:
  name: null
  index: 0
  members: 1
  spacing_m: null
  gain_1_s: 0.5
  max_rate_m_s: 0.5
  publish_rate_hz: 5.0
  event_threshold_m: 0.25
  heartbeat_s: 2.0
  neighbour_timeout_s: 5.0
  max_clock_skew_s: 0.5
  topology: all
  neighbours: []
  min_separation_m: 5.0
  separation_margin_m: 2.0
  separation_lag_s: 1.0
  uri: zenoh://tcp/127.0.0.1:7463
  key_expr: rmpf/team
  hmac_key_file: null
vehicle_sim:
  plant: boat
  dialect: ardupilot
  mavlink_uri: udpout:127.0.0.1:14551
  tau_speed_s: 1.0
  tau_yaw_rate_s: 0.5
  speed_min_m_s: -1.0
  speed_max_m_s: 2.5
  vertical_speed_max_m_s: 1.0
  yaw_rate_max_rad_s: 0.6
  boat_full_authority_speed_m_s: 1.0
  boat_authority_max: 0.97
  ackermann_min_turn_radius_m: 0.9
  multicopter_attitude_lag_s: 0.15
  multicopter_drag_1_s: 1.0
  current_ned_m_s: [0.1, 0.1]
  current_varying_sigma_m_s: 0.0
  current_varying_tau_s: 300.0
  gust_amplitude_m_s: 0.0
  gust_duration_s: 5.0
  gust_mean_interval_s: 60.0
  d_omega_rad_s: 0.0
  current_when_disarmed: false
  nav_noise_pos_std_m: 0.0
  nav_noise_heading_std_rad: 0.0
  nav_noise_vel_std_m_s: 0.0
  seed: 0
  initial_pos_ned_m: [100.0, -30.0]
  initial_heading_rad: 0.0
  integration_hz: 100.0
  nav_ready_s: 3.0
  guided_ready_s: 0.0
  arm_requires_position: true
  fs_pilot_input: 2
  wp_speed_m_s: 2.5
  guided_timeout_s: 3.0
  timeout_action: hold_position
  loiter_radius_m: 2.0
  px4_offboard_loss_timeout_s: 1.0
  px4_offboard_min_stream_s: 1.0
  ekf_failsafe_delay_s: 8.3  # GPS lost (SIM_GPS1_ENABLE 0) -> EKF failsafe
  heartbeat_rate_hz: 1.0
  position_rate_hz: 10.0
  attitude_rate_hz: 10.0
  sys_status_rate_hz: 1.0
  vfr_hud_rate_hz: 2.0
  truth_rate_hz: 10.0
  system_id: 1
  component_id: 1
  signing_key_file: null
  home_lat_deg: 41.185
  home_lon_deg: -8.704
  home_alt_m: 0.0
  dune:
    uri: imc+udp://127.0.0.1:6002
    system_id: 33
    system_name: lauv-rmpf-sim
    allows_external_control: true
    estimated_state_rate_hz: 2.0
    simulated_state_rate_hz: 0.5
    boot_s: 5.5
    external_after_s: 2.0
    reference_timeout_s: 5.0
    node_timeout_s: 10.0
target_sim:
  trajectory: loiter
  speed_m_s: 1.0
  loiter_radius_m: 60.0
  loiter_center_ned_m: [0.0, 0.0]
  direction: ccw
  start_pos_ned_m: null
  start_heading_rad: null
  vector_field_gain_1_m: 0.05
  heading_time_constant_s: 2.0
  yaw_rate_max_rad_s: 0.3
  figure_eight_radius_m: 30.0
  leg_duration_s: 60.0
  turn_angle_rad: 1.5707963267948966
  turn_rate_rad_s: 0.3
  go_duration_s: 60.0
  stop_duration_s: 30.0
  accel_m_s2: 0.1
  waypoints_ned_m: []
  waypoint_acceptance_m: 5.0
  waypoints_loop: true
  dimensions: 2
  depth_m: 0.0
  depth_amplitude_m: 0.0
  depth_period_s: 120.0
  publish_rate_hz: 1.0
  meas_var_pos_m2: 0.1
  meas_var_heading_rad2: 0.0001
  include_velocity: false
  meas_var_vel_m2_s2: 0.01
  include_covariance: false
  wire_frame: ned
  source_id: 1
  origin_lat_deg: 41.185
  origin_lon_deg: -8.704
  origin_alt_m: 0.0
  ais_class: a
  ais_interval_s: null
  ais_static_period_s: 360.0
  vessel_name: RMPF TARGET
  vessel_dimensions_m: [0.0, 0.0, 0.0, 0.0]
  nmea_talker: GP
  mavlink_message: follow_target
  mavlink_system_id: 2
  mavlink_component_id: 1
  imc_message: estimated_state
  imc_system_id: 2049
  imc_system_type: usv
  imc_node_timeout_s: 30.0
  truth_rate_hz: 10.0
  seed: 0
  channel:
    loss_model: bernoulli
    loss_rate: 0.0
    mean_burst_length: 1.0
    outages_s: []
    delay_s: 0.0
    jitter_s: 0.0
    duplicate_prob: 0.0
    reorder_prob: 0.0
    reorder_delay_s: 2.0
    router_pos_ned_m: null
    range_loss_start_m: 100.0
    range_loss_full_m: 400.0
demo:
  duration_s: 180.0
  settle_s: 60.0
  team_settle_s: 90.0
