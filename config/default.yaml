# rmpf_link default configuration: the paper's values (Reis et al., Sec. IV; REFERENCE section 5).
# Valid for every command (rmpf-link run/demo/check-config, rmpf-sim vehicle/target/experiment).
# Units are in the key names; frames are local NED (x north, y east, z down), headings from north, clockwise.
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
  type: paper
  process_var_pos: 0.1
  process_var_heading: 0.0001
  meas_var_pos_m2: 0.1
  meas_var_heading_rad2: 0.0001
  init_std_pos_m: 2.0
  init_std_heading_rad: 1.0
  init_std_vel_m_s: 0.1
  init_std_yaw_rate_rad_s: 0.1
  timeout_s: 10.0
  history_s: 5.0
target_link:
  uri: zenoh://tcp/127.0.0.1:7461
  key_expr: rmpf/target/pose
  hmac_key_file: null
  max_age_s: 2.0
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
safety:
  min_standoff_m: 3.0
  max_range_from_target_m: 500.0
  max_range_from_origin_m: 5000.0
  engage_ramp_s: 5.0
  hold_timeout_s: 60.0
daemon:
  rate_hz: 10.0
  auto_engage: false
  log_dir: null
vehicle_sim:
  plant: boat
  tau_speed_s: 1.0
  tau_yaw_rate_s: 0.5
  speed_max_m_s: 2.5
  yaw_rate_max_rad_s: 0.6
  current_ned_m_s: [0.1, 0.1]
  d_omega_rad_s: 0.0
  initial_pos_ned_m: [100.0, -30.0]
  initial_heading_rad: 0.0
  integration_hz: 100.0
  nav_ready_s: 3.0
  system_id: 1
  component_id: 1
  signing_key_file: null
  home_lat_deg: 41.185
  home_lon_deg: -8.704
  home_alt_m: 0.0
target_sim:
  trajectory: loiter
  speed_m_s: 1.0
  loiter_radius_m: 60.0
  loiter_center_ned_m: [0.0, 0.0]
  publish_rate_hz: 1.0
  meas_var_pos_m2: 0.1
  meas_var_heading_rad2: 0.0001
  seed: 0
demo:
  duration_s: 180.0
  settle_s: 60.0
