"""The one configuration schema of rmpf_link, in sections.

Every command reads the sections it needs; ``config/default.yaml`` is valid for all.
Defaults are the paper's values (Reis et al., Sec. IV) and REFERENCE section 5.
Each section validates itself in ``__post_init__`` by raising
:class:`~rmpf_link.config.loader.InvalidValue`; the loader adds the file and key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from rmpf_link.config.loader import InvalidValue

# ----------------------------------------------------------------------------- helpers


def _positive(name: str, value: float) -> None:
    if not value > 0.0:
        raise InvalidValue(name, value, "expected a number > 0")


def _non_negative(name: str, value: float) -> None:
    if not value >= 0.0:
        raise InvalidValue(name, value, "expected a number >= 0")


def observer_gains_from_rise_time(rise_time_s: float) -> tuple[float, float]:
    """Critically damped 2nd-order observer gains [k1, k2] = [2 w_n, w_n^2], w_n = 3.36 / t_rise.

    3.36 is the 10-90 % rise time of a critically damped second-order system in units of 1/w_n.
    """
    w_n = 3.36 / rise_time_s
    return 2.0 * w_n, w_n * w_n


# ----------------------------------------------------------------------------- controller


@dataclass(frozen=True)
class ObserverConfig:
    """Disturbance observers (15), (16). Gains from ``rise_time_s`` unless given explicitly."""

    rise_time_s: float = 20.0  # critically damped, ~20 s rise (the paper): w_n = 3.36 / rise_time_s
    translational_gains: tuple[float, float] | None = None  # [K1, K2] per axis (1/s, 1/s^2)
    rotational_gains: tuple[float, float] | None = None  # [k_w1, k_w2]

    def __post_init__(self) -> None:
        _positive("rise_time_s", self.rise_time_s)
        for name in ("translational_gains", "rotational_gains"):
            g = getattr(self, name)
            if g is not None and not (g[0] > 0 and g[1] > 0):
                raise InvalidValue(name, list(g), "expected two gains > 0 (observer stable)")

    def translational(self) -> tuple[float, float]:
        return self.translational_gains or observer_gains_from_rise_time(self.rise_time_s)

    def rotational(self) -> tuple[float, float]:
        return self.rotational_gains or observer_gains_from_rise_time(self.rise_time_s)


@dataclass(frozen=True)
class LimitsConfig:
    """Actuation limits; per-channel saturation of u_v (Remark III.3)."""

    speed_min_m_s: float = 0.0  # lower forward-speed limit while engaged (boats need way on)
    speed_max_m_s: float = 2.5  # forward speed v_f upper limit
    yaw_rate_max_rad_s: float = 0.6  # |w| (planar) / |w_z| (3D) limit
    roll_rate_max_rad_s: float = 0.6  # 3D only
    pitch_rate_max_rad_s: float = 0.6  # 3D only

    def __post_init__(self) -> None:
        _non_negative("speed_min_m_s", self.speed_min_m_s)
        _positive("speed_max_m_s", self.speed_max_m_s)
        if self.speed_min_m_s >= self.speed_max_m_s:
            raise InvalidValue(
                "speed_min_m_s", self.speed_min_m_s, f"expected less than speed_max_m_s ({self.speed_max_m_s})"
            )
        for name in ("yaw_rate_max_rad_s", "roll_rate_max_rad_s", "pitch_rate_max_rad_s"):
            _positive(name, getattr(self, name))


@dataclass(frozen=True)
class TargetBoundsConfig:
    """Bounds assumed on the target's motion, used only for feasibility checks (Remark III.3)."""

    speed_max_m_s: float = 1.0  # the fastest the target is expected to move
    yaw_rate_max_rad_s: float = 1.0 / 60.0  # the fastest it is expected to turn
    disturbance_max_m_s: float = 0.15  # bound on ||d|| (e.g. current speed)

    def __post_init__(self) -> None:
        _non_negative("speed_max_m_s", self.speed_max_m_s)
        _non_negative("yaw_rate_max_rad_s", self.yaw_rate_max_rad_s)
        _non_negative("disturbance_max_m_s", self.disturbance_max_m_s)


@dataclass(frozen=True)
class ControllerConfig:
    """Law (8) with FOSM (9)/(14) and the disturbance observer (17); path dynamics (5), (20)."""

    law: Literal["nominal", "fosm", "fosm_do"] = "fosm_do"  # nominal MPF (rho = 0), FOSM (9)/(14), FOSM + observer (17)
    k_p: tuple[float, ...] | tuple[tuple[float, ...], ...] = (0.2, 0.2)  # diagonal or full n x n
    epsilon_m: tuple[float, ...] = (1.0, 0.0)  # the controlled point in the body frame; 2 values planar, 3 for 3D
    rho_m_s: float = 0.2  # sliding-mode gain rho of (9), (10)
    boundary_layer_m: float = 0.5  # epsilon_w of (14)
    gamma_dot_d_m_s: float = 1.0  # nominal path speed (5)
    k_eta: float = 4.0  # g_err = -k_eta sat(eta_v) (Sec. III-C); k_eta >= gamma_dot_d lets it stop gamma
    g_err: Literal["sat", "smooth_dead_zone"] = "sat"  # the paper's sat, or the authors' tanh dead zone
    dead_zone_delta: float = 1.0  # only for g_err = smooth_dead_zone
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    target_bounds: TargetBoundsConfig = field(default_factory=TargetBoundsConfig)

    def __post_init__(self) -> None:
        n = len(self.epsilon_m)
        if n not in (2, 3):
            raise InvalidValue("epsilon_m", list(self.epsilon_m), "expected 2 (planar) or 3 (3D) values")
        kp = self.k_p_matrix()
        if kp.shape != (n, n):
            raise InvalidValue(
                "k_p", _plain(self.k_p), f"expected {n} diagonal values or an {n}x{n} matrix (n from epsilon_m)"
            )
        if not np.all(np.isfinite(kp)) or np.min(np.linalg.eigvalsh(0.5 * (kp + kp.T))) <= 0.0:
            raise InvalidValue("k_p", _plain(self.k_p), "expected a positive-definite gain matrix")
        from rmpf_link.model.laws import delta_epsilon  # local: laws import nothing from config

        if np.linalg.matrix_rank(delta_epsilon(np.asarray(self.epsilon_m))) < n:
            allowed = "epsilon_1 != 0" if n == 2 else "epsilon not zero (Delta_eps must have full rank 3)"
            raise InvalidValue("epsilon_m", list(self.epsilon_m), f"Delta_eps is rank deficient; expected {allowed}")
        _non_negative("rho_m_s", self.rho_m_s)
        _positive("boundary_layer_m", self.boundary_layer_m)
        _non_negative("gamma_dot_d_m_s", self.gamma_dot_d_m_s)
        _non_negative("k_eta", self.k_eta)
        _positive("dead_zone_delta", self.dead_zone_delta)

    @property
    def n(self) -> int:
        return len(self.epsilon_m)

    def k_p_matrix(self) -> np.ndarray:
        kp = np.asarray(self.k_p, dtype=float)
        return np.diag(kp) if kp.ndim == 1 else kp


def _plain(v: object) -> object:
    return [_plain(x) for x in v] if isinstance(v, tuple) else v


# ----------------------------------------------------------------------------- path

PathType = Literal["circle", "ellipse", "lemniscate", "line", "point", "helix", "tilted_circle"]


@dataclass(frozen=True)
class PathConfig:
    """Desired path p_d^t(gamma) in the target frame (x forward, y starboard, z down)."""

    type: PathType = "circle"
    radius_m: float = 20.0  # circle, helix, tilted_circle; lemniscate half-width
    phase_rad: float = 0.0  # start angle of gamma = 0 (0 = ahead of the target)
    direction: Literal["ccw", "cw"] = "ccw"  # sense of increasing gamma seen from above
    semi_major_m: float = 25.0  # ellipse, along target x
    semi_minor_m: float = 15.0  # ellipse, along target y
    offset_m: tuple[float, ...] = (0.0, 0.0)  # point: the offset; line: a point on it
    line_direction: tuple[float, ...] = (1.0, 0.0)  # line: direction in the target frame
    climb_per_turn_m: float = 5.0  # helix: rise per turn (up, i.e. -z)
    depth_m: float = 0.0  # 3D paths: z of the path's centre (positive down)
    tilt_rad: float = 0.3  # tilted_circle: tilt about target x

    def __post_init__(self) -> None:
        for name in ("radius_m", "semi_major_m", "semi_minor_m"):
            _positive(name, getattr(self, name))
        if len(self.offset_m) not in (2, 3):
            raise InvalidValue("offset_m", list(self.offset_m), "expected 2 or 3 values")
        if len(self.line_direction) not in (2, 3) or math.hypot(*self.line_direction) == 0.0:
            raise InvalidValue("line_direction", list(self.line_direction), "expected a non-zero 2- or 3-vector")

    @property
    def n(self) -> int:
        if self.type in ("helix", "tilted_circle"):
            return 3
        if self.type in ("line", "point"):
            return len(self.offset_m if self.type == "point" else self.line_direction)
        return 2


# ----------------------------------------------------------------------------- estimator


@dataclass(frozen=True)
class EstimatorConfig:
    """Target estimator (Sec. IV-B). ``paper``: linear CV Kalman filter; ``ct_ekf``: turning targets."""

    type: Literal["paper", "ct_ekf"] = "paper"
    process_var_pos: float = 0.1  # (m/s^2)^2, white acceleration per linear axis
    process_var_heading: float = 1e-4  # (rad/s^2)^2
    meas_var_pos_m2: float = 0.1
    meas_var_heading_rad2: float = 1e-4
    init_std_pos_m: float = 2.0
    init_std_heading_rad: float = 1.0
    init_std_vel_m_s: float = 0.1
    init_std_yaw_rate_rad_s: float = 0.1
    timeout_s: float = 10.0  # then: held at the last received pose, zero velocities
    history_s: float = 5.0  # how late a sample may be and still be fused at its source time
    # ct_ekf only (IMM of a cruise and a manoeuvre coordinated-turn EKF; see estimation/ct_ekf.py):
    # continuous white-noise PSDs on speed, yaw rate and drift, so it is tick-rate independent
    ct_cruise_speed_psd_m2_s3: float = 2e-5
    ct_cruise_yaw_rate_psd_rad2_s3: float = 1e-7
    ct_manoeuvre_speed_psd_m2_s3: float = 1e-2
    ct_manoeuvre_yaw_rate_psd_rad2_s3: float = 1e-3
    ct_cruise_sojourn_s: float = 120.0  # mean time in each mode (Markov switching)
    ct_manoeuvre_sojourn_s: float = 10.0
    ct_current_psd_m2_s3: float = 1e-7  # drift (current) random walk; 0 and ct_init_std_current_m_s 0: no drift
    ct_init_std_speed_m_s: float = 2.0
    ct_init_std_current_m_s: float = 0.3

    def __post_init__(self) -> None:
        for name in (
            "ct_cruise_speed_psd_m2_s3",
            "ct_cruise_yaw_rate_psd_rad2_s3",
            "ct_manoeuvre_speed_psd_m2_s3",
            "ct_manoeuvre_yaw_rate_psd_rad2_s3",
            "ct_cruise_sojourn_s",
            "ct_manoeuvre_sojourn_s",
            "ct_init_std_speed_m_s",
            "process_var_pos",
            "process_var_heading",
            "meas_var_pos_m2",
            "meas_var_heading_rad2",
            "init_std_pos_m",
            "init_std_heading_rad",
            "init_std_vel_m_s",
            "init_std_yaw_rate_rad_s",
            "timeout_s",
        ):
            _positive(name, getattr(self, name))
        _non_negative("history_s", self.history_s)
        _non_negative("ct_current_psd_m2_s3", self.ct_current_psd_m2_s3)
        _non_negative("ct_init_std_current_m_s", self.ct_init_std_current_m_s)


# ----------------------------------------------------------------------------- links


@dataclass(frozen=True)
class TargetLinkConfig:
    """Where target samples come from and how they are trusted."""

    uri: str = "zenoh://tcp/127.0.0.1:7461"
    key_expr: str = "rmpf/target/pose"
    hmac_key_file: str | None = None
    zenoh_config_file: str | None = None  # JSON/YAML merged into the Zenoh session config (access_control, TLS)
    max_age_s: float = 2.0  # older samples (after clock-offset correction) are stale
    max_target_speed_m_s: float = 5.0  # plausibility gate: the target cannot move faster
    gate_margin_m: float = 10.0  # plus this (noise, GPS glitches)

    def __post_init__(self) -> None:
        from rmpf_link.codec.target_uri import ALLOWED_FORMS, TargetUriError, parse_target_uri  # pure, no sockets

        try:
            parse_target_uri(self.uri)
        except TargetUriError as exc:
            raise InvalidValue("uri", self.uri, f"{exc.reason}; expected one of: {ALLOWED_FORMS}") from None
        if not self.key_expr:
            raise InvalidValue("key_expr", self.key_expr, "expected a non-empty Zenoh key expression")
        for name in ("max_age_s", "max_target_speed_m_s"):
            _positive(name, getattr(self, name))
        _non_negative("gate_margin_m", self.gate_margin_m)


@dataclass(frozen=True)
class AutopilotLinkConfig:
    """The MAVLink link to the autopilot."""

    uri: str = "udpin:127.0.0.1:14551"
    dialect: Literal["ardupilot", "px4", "ned_velocity"] = "ardupilot"
    source_system: int = 1
    source_component: int = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
    target_system: int = 1
    target_component: int = 1
    signing_key_file: str | None = None
    heartbeat_timeout_s: float = 3.0
    telemetry_rate_hz: float = 10.0

    def __post_init__(self) -> None:
        for name in ("source_system", "target_system"):
            if not 1 <= getattr(self, name) <= 255:
                raise InvalidValue(name, getattr(self, name), "expected an integer in 1..255")
        for name in ("source_component", "target_component"):
            if not 0 <= getattr(self, name) <= 255:
                raise InvalidValue(name, getattr(self, name), "expected an integer in 0..255")
        _positive("heartbeat_timeout_s", self.heartbeat_timeout_s)
        _positive("telemetry_rate_hz", self.telemetry_rate_hz)


# ----------------------------------------------------------------------------- daemon, safety


@dataclass(frozen=True)
class SafetyConfig:
    """Safety envelope and engagement behaviour."""

    min_standoff_m: float = 3.0  # never command the vehicle closer than this to the target
    max_range_from_target_m: float = 500.0  # beyond: hold
    max_range_from_origin_m: float = 5000.0  # beyond: hold
    engage_ramp_s: float = 5.0  # commands ramp from 0 to full over this time when engaging
    hold_timeout_s: float = 60.0  # after the target timeout, this much longer -> HOLDING

    def __post_init__(self) -> None:
        _non_negative("min_standoff_m", self.min_standoff_m)
        for name in ("max_range_from_target_m", "max_range_from_origin_m"):
            _positive(name, getattr(self, name))
        _non_negative("engage_ramp_s", self.engage_ramp_s)
        _non_negative("hold_timeout_s", self.hold_timeout_s)


@dataclass(frozen=True)
class DaemonConfig:
    """The guidance daemon's loop."""

    rate_hz: float = 10.0
    auto_engage: bool = False
    log_dir: str | None = None
    start_gamma: Literal["nearest", "zero"] = "nearest"  # gamma when engaging: nearest path point, or 0 (the paper)
    pose_timeout_s: float = 1.0  # vehicle pose older than this: stop streaming (telemetry gap)
    engage_retry_s: float = 2.0  # --auto-engage: resend arm / mode requests this often until the heartbeat agrees
    body_frame_3d: Literal["integrated", "attitude"] = "integrated"  # n = 3: R_v integrated from w, or from ATTITUDE

    def __post_init__(self) -> None:
        if not 0.5 <= self.rate_hz <= 200.0:
            raise InvalidValue("rate_hz", self.rate_hz, "expected a rate in 0.5..200 Hz")
        _positive("pose_timeout_s", self.pose_timeout_s)
        _positive("engage_retry_s", self.engage_retry_s)


@dataclass(frozen=True)
class VehicleConfig:
    """What the vehicle can do: its steering class (``rmpf_link/control/actuation.py``, ``docs/actuation.md``).

    ``auto`` identifies the class from the autopilot (HEARTBEAT type, and on ArduPilot rovers and
    boats the SERVOn_FUNCTION outputs) and treats the vehicle as ``rudder`` until it knows.
    """

    steering: Literal["auto", "rudder", "pivot", "holonomic"] = "auto"
    full_authority_speed_m_s: float = 1.0  # rudder: forward speed at which the yaw authority is full
    steerage_speed_m_s: float = 0.5  # rudder: the least speed whenever turning needs way on (authority in reserve)
    height_gain_1_s: float = 0.5  # holonomic, planar, ArduPilot: vz = gain (z_engaged - z), the height hold
    vertical_speed_max_m_s: float = 1.0  # ... clipped to this

    def __post_init__(self) -> None:
        _positive("full_authority_speed_m_s", self.full_authority_speed_m_s)
        _non_negative("steerage_speed_m_s", self.steerage_speed_m_s)
        if self.steerage_speed_m_s > self.full_authority_speed_m_s:
            raise InvalidValue(
                "steerage_speed_m_s",
                self.steerage_speed_m_s,
                f"expected <= full_authority_speed_m_s ({self.full_authority_speed_m_s:g})",
            )
        _positive("height_gain_1_s", self.height_gain_1_s)
        _positive("vertical_speed_max_m_s", self.vertical_speed_max_m_s)


# ----------------------------------------------------------------------------- simulators


@dataclass(frozen=True)
class VehicleSimConfig:
    """The bundled SITL vehicle: plant, inner loop, disturbances, autopilot emulation (``rmpf-sim vehicle``).

    The sim's NED frame has its origin at (home_lat_deg, home_lon_deg, home_alt_m), which
    the emulated autopilot also reports as its EKF origin and home.
    """

    plant: Literal["unicycle", "boat", "ned3d", "multicopter"] = "boat"  # multicopter: ned3d dynamics, PX4
    dialect: Literal["ardupilot", "px4", "ned_velocity"] = "ardupilot"  # ned_velocity <-> ned3d; multicopter: px4
    mavlink_uri: str = "udpout:127.0.0.1:14551"  # the vehicle's side; --mavlink overrides
    tau_speed_s: float = 1.0
    tau_yaw_rate_s: float = 0.5
    speed_min_m_s: float = -1.0  # planar: most negative forward speed (reverse); 0 forbids reversing
    speed_max_m_s: float = 2.5  # planar: forward speed; ned3d, multicopter: horizontal speed
    vertical_speed_max_m_s: float = 1.0  # ned3d, multicopter
    yaw_rate_max_rad_s: float = 0.6
    boat_full_authority_speed_m_s: float = 1.0  # boat: turn-rate authority min(|v| / this, boat_authority_max)
    boat_authority_max: float = 0.97  # boat: its cap, in (0, 1] (ArduPilot Rover 4.7 SITL motorboat: 0.97)
    current_ned_m_s: tuple[float, ...] = (0.1, 0.1)  # constant current (north, east[, down])
    current_varying_sigma_m_s: float = 0.0  # slowly varying current (Gauss-Markov), std per axis
    current_varying_tau_s: float = 300.0  # its correlation time
    gust_amplitude_m_s: float = 0.0  # 1-cos gusts in random horizontal directions; 0 = none
    gust_duration_s: float = 5.0
    gust_mean_interval_s: float = 60.0
    d_omega_rad_s: float = 0.0  # rotational disturbance d_w
    current_when_disarmed: bool = False  # ArduPilot SITL's SIM_TIDE acts only while armed
    nav_noise_pos_std_m: float = 0.0  # noise on the *reported* pose only
    nav_noise_heading_std_rad: float = 0.0
    nav_noise_vel_std_m_s: float = 0.0
    seed: int = 0
    initial_pos_ned_m: tuple[float, ...] = (100.0, -30.0)
    initial_heading_rad: float = 0.0
    integration_hz: float = 100.0
    nav_ready_s: float = 3.0  # arming and position modes refused until then (EKF/GPS start-up)
    guided_ready_s: float = 0.0  # position modes (GUIDED, OFFBOARD, ...) also refused until then after boot
    arm_requires_position: bool = True  # False: arming needs no position (ArduSub arms in MANUAL without one)
    wp_speed_m_s: float = 2.5  # ArduPilot WP_SPEED: cap on setpoint speed
    guided_timeout_s: float = 3.0  # ArduPilot GUID_TIMEOUT
    timeout_action: Literal["hold_position", "stop"] = "hold_position"  # after the guided timeout
    loiter_radius_m: float = 2.0  # ArduPilot LOIT_RADIUS: station-keeping tolerance
    px4_offboard_loss_timeout_s: float = 1.0  # PX4 COM_OF_LOSS_T
    px4_offboard_min_stream_s: float = 1.0  # setpoint stream needed before OFFBOARD is accepted
    heartbeat_rate_hz: float = 1.0  # default stream rates; 0 = off until requested
    position_rate_hz: float = 10.0  # GLOBAL_POSITION_INT, LOCAL_POSITION_NED (POSITION stream)
    attitude_rate_hz: float = 10.0  # ATTITUDE (EXTRA1)
    sys_status_rate_hz: float = 1.0  # SYS_STATUS (EXTENDED_STATUS)
    vfr_hud_rate_hz: float = 2.0  # VFR_HUD (EXTRA2)
    truth_rate_hz: float = 10.0  # --truth records per second
    system_id: int = 1
    component_id: int = 1
    signing_key_file: str | None = None  # MAVLink 2 signing: commands must be signed with this key
    home_lat_deg: float = 41.1850
    home_lon_deg: float = -8.7040
    home_alt_m: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "tau_speed_s",
            "tau_yaw_rate_s",
            "speed_max_m_s",
            "vertical_speed_max_m_s",
            "yaw_rate_max_rad_s",
            "boat_full_authority_speed_m_s",
            "current_varying_tau_s",
            "gust_duration_s",
            "gust_mean_interval_s",
            "wp_speed_m_s",
            "guided_timeout_s",
            "loiter_radius_m",
            "px4_offboard_loss_timeout_s",
            "truth_rate_hz",
        ):
            _positive(name, getattr(self, name))
        for name in (
            "current_varying_sigma_m_s",
            "gust_amplitude_m_s",
            "nav_noise_pos_std_m",
            "nav_noise_heading_std_rad",
            "nav_noise_vel_std_m_s",
            "nav_ready_s",
            "guided_ready_s",
            "px4_offboard_min_stream_s",
        ):
            _non_negative(name, getattr(self, name))
        if not 0.0 < self.boat_authority_max <= 1.0:
            raise InvalidValue("boat_authority_max", self.boat_authority_max, "expected a fraction in (0, 1]")
        rates = ("heartbeat_rate_hz", "position_rate_hz", "attitude_rate_hz", "sys_status_rate_hz", "vfr_hud_rate_hz")
        for name in rates:
            rate = getattr(self, name)
            if not 0.0 <= rate <= 50.0:
                raise InvalidValue(name, rate, "expected a rate in 0..50 Hz (0 = off until requested)")
        if self.speed_min_m_s > 0.0 or self.speed_min_m_s >= self.speed_max_m_s:
            raise InvalidValue(
                "speed_min_m_s", self.speed_min_m_s, f"expected <= 0 and < speed_max_m_s ({self.speed_max_m_s})"
            )
        dialects = {"ned3d": ("ned_velocity",), "multicopter": ("px4",)}.get(self.plant, ("ardupilot", "px4"))
        if self.dialect not in dialects:
            needed = " or ".join(repr(d) for d in dialects)
            raise InvalidValue("dialect", self.dialect, f"plant {self.plant!r} needs dialect {needed}")
        dims = (3,) if self.plant in ("ned3d", "multicopter") else (2, 3)
        if len(self.current_ned_m_s) not in (2, 3):
            raise InvalidValue(
                "current_ned_m_s", list(self.current_ned_m_s), "expected 2 (north, east) or 3 (north, east, down) values"
            )
        if len(self.initial_pos_ned_m) not in dims:
            allowed = "expected 3 values (north, east, down)" if dims == (3,) else "expected 2 or 3 values"
            raise InvalidValue("initial_pos_ned_m", list(self.initial_pos_ned_m), allowed)
        if not any(self.mavlink_uri.startswith(s) for s in ("udpout:", "udpin:", "tcpin:", "tcp:")):
            raise InvalidValue(
                "mavlink_uri",
                self.mavlink_uri,
                "expected a pymavlink connection string udpout:HOST:PORT, udpin:HOST:PORT, tcpin:HOST:PORT or tcp:HOST:PORT",
            )
        if self.integration_hz < 100.0:
            raise InvalidValue("integration_hz", self.integration_hz, "expected >= 100 Hz")
        for name in ("system_id", "component_id"):
            if not 1 <= getattr(self, name) <= 255:
                raise InvalidValue(name, getattr(self, name), "expected an integer in 1..255")
        if not -90.0 <= self.home_lat_deg <= 90.0:
            raise InvalidValue("home_lat_deg", self.home_lat_deg, "expected a latitude in -90..90")
        if not -180.0 <= self.home_lon_deg <= 180.0:
            raise InvalidValue("home_lon_deg", self.home_lon_deg, "expected a longitude in -180..180")


@dataclass(frozen=True)
class ChannelConfig:
    """The lossy channel the target simulator applies before sending (``sim/channel.py``).

    Mechanisms combine: a sample is lost in a scheduled outage, by the random loss model, or by
    the range loss; a surviving sample is delayed, possibly held back (reordered) and duplicated.
    """

    loss_model: Literal["bernoulli", "gilbert_elliott"] = "bernoulli"
    loss_rate: float = 0.0  # long-run fraction of samples lost by the loss model (0: none)
    mean_burst_length: float = 1.0  # gilbert_elliott: mean number of consecutive losses (>= 1)
    outages_s: tuple[tuple[float, float], ...] = ()  # [start_s, duration_s] on the simulator's clock
    delay_s: float = 0.0  # fixed one-way delay
    jitter_s: float = 0.0  # mean of the exponentially distributed extra delay
    duplicate_prob: float = 0.0  # probability a delivered sample is delivered twice
    reorder_prob: float = 0.0  # probability a sample is held back by reorder_delay_s
    reorder_delay_s: float = 2.0
    router_pos_ned_m: tuple[float, ...] | None = None  # range loss: distance measured from here
    range_loss_start_m: float = 100.0  # range loss probability 0 at or below this distance ...
    range_loss_full_m: float = 400.0  # ... growing linearly to 1 at this distance

    def __post_init__(self) -> None:
        if not 0.0 <= self.loss_rate < 1.0:
            raise InvalidValue("loss_rate", self.loss_rate, "expected a probability in [0, 1)")
        if not self.mean_burst_length >= 1.0:
            raise InvalidValue("mean_burst_length", self.mean_burst_length, "expected a number >= 1 (samples)")
        if self.loss_model == "gilbert_elliott":
            b = self.mean_burst_length
            if self.loss_rate > b / (1.0 + b):
                raise InvalidValue(
                    "loss_rate",
                    self.loss_rate,
                    f"expected <= mean_burst_length / (1 + mean_burst_length) = {b / (1.0 + b):.4g} "
                    "(a Gilbert-Elliott channel cannot lose more with bursts this short)",
                )
        for i, (start_s, duration_s) in enumerate(self.outages_s):
            if not (start_s >= 0.0 and duration_s > 0.0):
                raise InvalidValue(
                    f"outages_s[{i}]", [start_s, duration_s], "expected [start_s >= 0, duration_s > 0]"
                )
        _non_negative("delay_s", self.delay_s)
        _non_negative("jitter_s", self.jitter_s)
        for name in ("duplicate_prob", "reorder_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise InvalidValue(name, getattr(self, name), "expected a probability in [0, 1]")
        _positive("reorder_delay_s", self.reorder_delay_s)
        if self.router_pos_ned_m is not None and len(self.router_pos_ned_m) not in (2, 3):
            raise InvalidValue("router_pos_ned_m", list(self.router_pos_ned_m), "expected 2 or 3 values (NED m)")
        _non_negative("range_loss_start_m", self.range_loss_start_m)
        if not self.range_loss_full_m > self.range_loss_start_m:
            raise InvalidValue(
                "range_loss_full_m",
                self.range_loss_full_m,
                f"expected more than range_loss_start_m ({self.range_loss_start_m})",
            )


TargetTrajectory = Literal[
    "loiter", "loiter_exact", "straight", "figure_eight", "sharp_turns", "stop_and_go", "waypoints"
]


@dataclass(frozen=True)
class TargetSimConfig:
    """The bundled target simulator: trajectory (``sim/trajectories.py``), measurement, channel, wire.

    ``loiter`` is the paper's loiter steered by a vector field as a real vehicle would be;
    ``loiter_exact`` moves exactly on the circle (the paper experiment's ground truth).
    """

    trajectory: TargetTrajectory = "loiter"
    speed_m_s: float = 1.0
    loiter_radius_m: float = 60.0
    loiter_center_ned_m: tuple[float, ...] = (0.0, 0.0)
    direction: Literal["ccw", "cw"] = "ccw"  # loiter sense, first lobe of the figure-eight, side of sharp turns
    start_pos_ned_m: tuple[float, ...] | None = None  # None: due north of the loiter centre on the circle / origin
    start_heading_rad: float | None = None  # None: along the loiter circle / north
    vector_field_gain_1_m: float = 0.05  # loiter: approach angle atan(k (d - R))
    heading_time_constant_s: float = 2.0  # steered trajectories: heading loop
    yaw_rate_max_rad_s: float = 0.3  # steered trajectories: turn-rate limit
    figure_eight_radius_m: float = 30.0
    leg_duration_s: float = 60.0  # sharp_turns: straight leg between turns
    turn_angle_rad: float = math.pi / 2.0  # sharp_turns
    turn_rate_rad_s: float = 0.3  # sharp_turns
    go_duration_s: float = 60.0  # stop_and_go: time at speed
    stop_duration_s: float = 30.0  # stop_and_go: time stopped
    accel_m_s2: float = 0.1  # stop_and_go: speed ramps
    waypoints_ned_m: tuple[tuple[float, ...], ...] = ()  # waypoints: [north_m, east_m] each
    waypoint_acceptance_m: float = 5.0
    waypoints_loop: bool = True  # after the last waypoint: start over (true) or stop there (false)
    dimensions: int = 2  # 3: depth below, with noise on the down axis
    depth_m: float = 0.0  # 3D: mean depth (positive down)
    depth_amplitude_m: float = 0.0  # 3D: depth oscillation amplitude
    depth_period_s: float = 120.0
    publish_rate_hz: float = 1.0
    meas_var_pos_m2: float = 0.1
    meas_var_heading_rad2: float = 1e-4
    include_velocity: bool = False
    meas_var_vel_m2_s2: float = 0.01
    include_covariance: bool = False  # the measurement noise covariance in each sample
    wire_frame: Literal["ned", "wgs84"] = "ned"  # udp/zenoh samples: local NED or WGS84 about the origin
    source_id: int = 1
    origin_lat_deg: float = 41.1850  # the NED origin (WGS84) for wgs84 samples and MAVLink
    origin_lon_deg: float = -8.7040
    origin_alt_m: float = 0.0
    mavlink_message: Literal["follow_target", "global_position_int"] = "follow_target"
    mavlink_system_id: int = 2
    mavlink_component_id: int = 1
    truth_rate_hz: float = 10.0  # --truth rows per second
    seed: int = 0
    channel: ChannelConfig = field(default_factory=ChannelConfig)

    def __post_init__(self) -> None:
        _non_negative("speed_m_s", self.speed_m_s)
        for name in (
            "loiter_radius_m",
            "vector_field_gain_1_m",
            "heading_time_constant_s",
            "yaw_rate_max_rad_s",
            "figure_eight_radius_m",
            "leg_duration_s",
            "turn_angle_rad",
            "turn_rate_rad_s",
            "go_duration_s",
            "accel_m_s2",
            "waypoint_acceptance_m",
            "depth_period_s",
            "publish_rate_hz",
            "truth_rate_hz",
        ):
            _positive(name, getattr(self, name))
        for name in ("stop_duration_s", "meas_var_pos_m2", "meas_var_heading_rad2", "meas_var_vel_m2_s2"):
            _non_negative(name, getattr(self, name))
        if len(self.loiter_center_ned_m) != 2:
            raise InvalidValue("loiter_center_ned_m", list(self.loiter_center_ned_m), "expected 2 values (north, east)")
        if self.start_pos_ned_m is not None and len(self.start_pos_ned_m) != 2:
            raise InvalidValue("start_pos_ned_m", list(self.start_pos_ned_m), "expected 2 values (north, east)")
        if self.trajectory == "loiter_exact":
            for name in ("start_pos_ned_m", "start_heading_rad"):
                if getattr(self, name) is not None:
                    raise InvalidValue(name, getattr(self, name), "expected null: loiter_exact starts on its circle")
        min_radius_m = self.speed_m_s / self.yaw_rate_max_rad_s
        if self.trajectory == "loiter" and self.loiter_radius_m < min_radius_m:
            raise InvalidValue(
                "loiter_radius_m",
                self.loiter_radius_m,
                f"expected >= speed_m_s / yaw_rate_max_rad_s = {min_radius_m:.4g} m (the turn the target can fly)",
            )
        for i, wp in enumerate(self.waypoints_ned_m):
            if len(wp) != 2:
                raise InvalidValue(f"waypoints_ned_m[{i}]", list(wp), "expected 2 values (north, east)")
        if self.trajectory == "waypoints":
            if not self.waypoints_ned_m:
                raise InvalidValue("waypoints_ned_m", [], "expected at least one waypoint for trajectory 'waypoints'")
            if self.waypoint_acceptance_m <= min_radius_m:
                raise InvalidValue(
                    "waypoint_acceptance_m",
                    self.waypoint_acceptance_m,
                    f"expected > speed_m_s / yaw_rate_max_rad_s = {min_radius_m:.4g} m (else it may circle a waypoint)",
                )
        if self.dimensions not in (2, 3):
            raise InvalidValue("dimensions", self.dimensions, "expected 2 or 3")
        if self.dimensions == 2:
            for name in ("depth_m", "depth_amplitude_m"):
                if getattr(self, name) != 0.0:
                    raise InvalidValue(name, getattr(self, name), "expected 0 unless dimensions is 3")
        if not -90.0 <= self.origin_lat_deg <= 90.0:
            raise InvalidValue("origin_lat_deg", self.origin_lat_deg, "expected a latitude in -90..90")
        if not -180.0 <= self.origin_lon_deg <= 180.0:
            raise InvalidValue("origin_lon_deg", self.origin_lon_deg, "expected a longitude in -180..180")
        if not 0 <= self.source_id <= 0xFFFFFFFF:
            raise InvalidValue("source_id", self.source_id, "expected an integer in 0..4294967295")
        if not 1 <= self.mavlink_system_id <= 255:
            raise InvalidValue("mavlink_system_id", self.mavlink_system_id, "expected an integer in 1..255")
        if not 0 <= self.mavlink_component_id <= 255:
            raise InvalidValue("mavlink_component_id", self.mavlink_component_id, "expected an integer in 0..255")


@dataclass(frozen=True)
class DemoConfig:
    """``rmpf-link demo``."""

    duration_s: float = 180.0
    settle_s: float = 60.0

    def __post_init__(self) -> None:
        _positive("duration_s", self.duration_s)
        _non_negative("settle_s", self.settle_s)


# ----------------------------------------------------------------------------- root


@dataclass(frozen=True)
class Config:
    """The whole configuration."""

    controller: ControllerConfig = field(default_factory=ControllerConfig)
    path: PathConfig = field(default_factory=PathConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    target_link: TargetLinkConfig = field(default_factory=TargetLinkConfig)
    autopilot_link: AutopilotLinkConfig = field(default_factory=AutopilotLinkConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    daemon: DaemonConfig = field(default_factory=DaemonConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    vehicle_sim: VehicleSimConfig = field(default_factory=VehicleSimConfig)
    target_sim: TargetSimConfig = field(default_factory=TargetSimConfig)
    demo: DemoConfig = field(default_factory=DemoConfig)

    def __post_init__(self) -> None:
        if self.path.n != self.controller.n:
            raise InvalidValue(
                "path.type",
                self.path.type,
                f"a {self.path.n}D path needs a {self.path.n}D controller (controller.epsilon_m has {self.controller.n} values)",
            )
        v_max = self.controller.limits.speed_max_m_s
        if self.vehicle.full_authority_speed_m_s > v_max:
            raise InvalidValue(
                "vehicle.full_authority_speed_m_s",
                self.vehicle.full_authority_speed_m_s,
                f"expected <= controller.limits.speed_max_m_s ({v_max:g}): a rudder vehicle turns at full rate at this speed",
            )
        if self.controller.n == 3 and self.vehicle.steering == "rudder":
            raise InvalidValue(
                "vehicle.steering",
                self.vehicle.steering,
                "3D (epsilon_m with 3 values) needs a vehicle that can turn at any speed: expected auto, pivot or holonomic",
            )
