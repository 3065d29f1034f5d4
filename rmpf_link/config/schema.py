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

    rise_time_s: float = 20.0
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
    speed_max_m_s: float = 2.5
    yaw_rate_max_rad_s: float = 0.6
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

    speed_max_m_s: float = 1.0
    yaw_rate_max_rad_s: float = 1.0 / 60.0
    disturbance_max_m_s: float = 0.15  # bound on ||d|| (e.g. current speed)

    def __post_init__(self) -> None:
        _non_negative("speed_max_m_s", self.speed_max_m_s)
        _non_negative("yaw_rate_max_rad_s", self.yaw_rate_max_rad_s)
        _non_negative("disturbance_max_m_s", self.disturbance_max_m_s)


@dataclass(frozen=True)
class ControllerConfig:
    """Law (8) with FOSM (9)/(14) and the disturbance observer (17); path dynamics (5), (20)."""

    law: Literal["nominal", "fosm", "fosm_do"] = "fosm_do"
    k_p: tuple[float, ...] | tuple[tuple[float, ...], ...] = (0.2, 0.2)  # diagonal or full n x n
    epsilon_m: tuple[float, ...] = (1.0, 0.0)
    rho_m_s: float = 0.2
    boundary_layer_m: float = 0.5  # epsilon_w of (14)
    gamma_dot_d_m_s: float = 1.0
    k_eta: float = 4.0
    g_err: Literal["sat", "smooth_dead_zone"] = "sat"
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
        from rmpf_link.laws import delta_epsilon  # local: laws import nothing from config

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

    def __post_init__(self) -> None:
        for name in (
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


# ----------------------------------------------------------------------------- links


@dataclass(frozen=True)
class TargetLinkConfig:
    """Where target samples come from and how they are trusted."""

    uri: str = "zenoh://tcp/127.0.0.1:7461"
    key_expr: str = "rmpf/target/pose"
    hmac_key_file: str | None = None
    max_age_s: float = 2.0  # older samples (after clock-offset correction) are stale
    max_target_speed_m_s: float = 5.0  # plausibility gate: the target cannot move faster
    gate_margin_m: float = 10.0  # plus this (noise, GPS glitches)

    def __post_init__(self) -> None:
        if "://" not in self.uri:
            raise InvalidValue("uri", self.uri, "expected udp://HOST:PORT, zenoh://LOCATOR, zenoh+client://LOCATOR or mavlink+udp://HOST:PORT")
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

    def __post_init__(self) -> None:
        if not 0.5 <= self.rate_hz <= 200.0:
            raise InvalidValue("rate_hz", self.rate_hz, "expected a rate in 0.5..200 Hz")


# ----------------------------------------------------------------------------- simulators


@dataclass(frozen=True)
class VehicleSimConfig:
    """The bundled SITL vehicle (plant, inner loop, disturbances)."""

    plant: Literal["unicycle", "boat", "ned3d"] = "boat"
    tau_speed_s: float = 1.0
    tau_yaw_rate_s: float = 0.5
    speed_max_m_s: float = 2.5
    yaw_rate_max_rad_s: float = 0.6
    current_ned_m_s: tuple[float, ...] = (0.1, 0.1)
    d_omega_rad_s: float = 0.0
    initial_pos_ned_m: tuple[float, ...] = (100.0, -30.0)
    initial_heading_rad: float = 0.0
    integration_hz: float = 100.0
    nav_ready_s: float = 3.0
    system_id: int = 1
    component_id: int = 1
    signing_key_file: str | None = None
    home_lat_deg: float = 41.1850
    home_lon_deg: float = -8.7040
    home_alt_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("tau_speed_s", "tau_yaw_rate_s", "speed_max_m_s", "yaw_rate_max_rad_s"):
            _positive(name, getattr(self, name))
        if self.integration_hz < 100.0:
            raise InvalidValue("integration_hz", self.integration_hz, "expected >= 100 Hz")
        _non_negative("nav_ready_s", self.nav_ready_s)
        if not -90.0 <= self.home_lat_deg <= 90.0:
            raise InvalidValue("home_lat_deg", self.home_lat_deg, "expected a latitude in -90..90")
        if not -180.0 <= self.home_lon_deg <= 180.0:
            raise InvalidValue("home_lon_deg", self.home_lon_deg, "expected a longitude in -180..180")


@dataclass(frozen=True)
class TargetSimConfig:
    """The bundled target simulator."""

    trajectory: Literal["loiter", "straight", "figure_eight", "sharp_turns", "stop_and_go", "waypoints"] = "loiter"
    speed_m_s: float = 1.0
    loiter_radius_m: float = 60.0
    loiter_center_ned_m: tuple[float, ...] = (0.0, 0.0)
    publish_rate_hz: float = 1.0
    meas_var_pos_m2: float = 0.1
    meas_var_heading_rad2: float = 1e-4
    seed: int = 0

    def __post_init__(self) -> None:
        _non_negative("speed_m_s", self.speed_m_s)
        _positive("loiter_radius_m", self.loiter_radius_m)
        _positive("publish_rate_hz", self.publish_rate_hz)
        _non_negative("meas_var_pos_m2", self.meas_var_pos_m2)
        _non_negative("meas_var_heading_rad2", self.meas_var_heading_rad2)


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
