"""The configuration schema of rmpf_link: the daemon's sections and :class:`Config`, the root.

Every command reads the sections it needs; ``config/default.yaml`` is valid for all. The
simulators' sections live in :mod:`rmpf_link.config.sim`; :class:`Config` holds both.
Defaults are the paper's values (Reis et al., Sec. IV; the scenario of Sec. IV-D).
Each section validates itself in ``__post_init__`` by raising
:class:`~rmpf_link.config.loader.InvalidValue`; the loader adds the file and key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from rmpf_link.config.checks import non_negative, positive
from rmpf_link.config.imc import ImcLinkConfig
from rmpf_link.config.loader import InvalidValue
from rmpf_link.config.motion import HolonomicConfig, ShapingConfig
from rmpf_link.config.sim import DemoConfig, TargetSimConfig, VehicleSimConfig
from rmpf_link.config.team import TeamConfig

# ----------------------------------------------------------------------------- helpers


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
        positive("rise_time_s", self.rise_time_s)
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
        non_negative("speed_min_m_s", self.speed_min_m_s)
        positive("speed_max_m_s", self.speed_max_m_s)
        if self.speed_min_m_s >= self.speed_max_m_s:
            raise InvalidValue(
                "speed_min_m_s", self.speed_min_m_s, f"expected less than speed_max_m_s ({self.speed_max_m_s})"
            )
        for name in ("yaw_rate_max_rad_s", "roll_rate_max_rad_s", "pitch_rate_max_rad_s"):
            positive(name, getattr(self, name))


@dataclass(frozen=True)
class TargetBoundsConfig:
    """Bounds assumed on the target's motion, used only for feasibility checks (Remark III.3)."""

    speed_max_m_s: float = 1.0  # the fastest the target is expected to move
    yaw_rate_max_rad_s: float = 1.0 / 60.0  # the fastest it is expected to turn
    disturbance_max_m_s: float = 0.15  # bound on ||d|| (e.g. current speed)

    def __post_init__(self) -> None:
        non_negative("speed_max_m_s", self.speed_max_m_s)
        non_negative("yaw_rate_max_rad_s", self.yaw_rate_max_rad_s)
        non_negative("disturbance_max_m_s", self.disturbance_max_m_s)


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
    # the daemon's path parameter (control/progress.py): steady caps k_eta so gamma_dot never runs backwards
    progress: Literal["steady", "paper"] = "steady"
    lower_gamma_dot_d: bool = False  # lower gamma_dot_d to the largest feasible value when the limits cannot hold it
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
        non_negative("rho_m_s", self.rho_m_s)
        positive("boundary_layer_m", self.boundary_layer_m)
        non_negative("gamma_dot_d_m_s", self.gamma_dot_d_m_s)
        non_negative("k_eta", self.k_eta)
        positive("dead_zone_delta", self.dead_zone_delta)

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
            positive(name, getattr(self, name))
        if len(self.offset_m) not in (2, 3):
            raise InvalidValue("offset_m", list(self.offset_m), "expected 2 or 3 values")
        if len(self.line_direction) not in (2, 3) or math.hypot(*self.line_direction) == 0.0:
            raise InvalidValue("line_direction", list(self.line_direction), "expected a non-zero 2- or 3-vector")

    @property
    def gamma_period(self) -> float | None:
        """The gamma after which a closed path repeats (2 pi R for circles, which are arc-length); None: open."""
        if self.type in ("circle", "tilted_circle", "lemniscate"):
            return 2.0 * math.pi * self.radius_m
        if self.type == "ellipse":
            return 2.0 * math.pi * self.semi_major_m
        return None

    @property
    def n(self) -> int:
        if self.type in ("helix", "tilted_circle"):
            return 3
        if self.type in ("line", "point"):
            return len(self.offset_m if self.type == "point" else self.line_direction)
        return 2


# ----------------------------------------------------------------------------- feed defaults


@dataclass(frozen=True)
class FeedDefaults:
    """What ``estimator.timeout_s``, ``estimator.coast_s`` and ``target_link.max_age_s`` are when left unset, per target feed."""

    timeout_s: float  # estimator: no sample for this long -> the target is missing (the paper's fallback would hold it)
    max_age_s: float  # intake: a sample older than this on arrival is stale
    coast_s: float  # estimator: past the timeout, the prediction is followed this much longer at most (coasting)


FEED_DEFAULTS: dict[str, FeedDefaults] = {
    # ~1 Hz feeds: the paper's 10 s timeout, then up to 50 s of coasting (a minute after the last fix in all;
    # the CT-EKF's prediction of the paper's loiter is 1.4 m off after 60 s, its predicted std 2.6 m)
    "rmpf": FeedDefaults(10.0, 2.0, 50.0),  # our wire format at ~1 Hz
    "mavlink": FeedDefaults(10.0, 2.0, 50.0),  # FOLLOW_TARGET / GLOBAL_POSITION_INT at ~1 Hz
    # AIS: Class A reports every 2-10 s underway, Class B every 30 s; 65 s tolerates one lost
    # Class B report (or six lost Class A ones); the report time is rebuilt from a UTC second
    # and shore / network receivers add seconds of delay, hence 5 s (docs/marine.md); coasting
    # up to 60 s more (in practice estimator.coast_max_pos_std_m ends it first)
    "ais": FeedDefaults(65.0, 5.0, 60.0),
    "nmea": FeedDefaults(10.0, 2.0, 50.0),  # a GPS's GGA/RMC at 1 Hz or faster
    "imc": FeedDefaults(10.0, 2.0, 50.0),  # an IMC system's EstimatedState / RemoteState (DUNE over UDP: 2 Hz by default)
}
"""Per-feed defaults (the feed is the target URI's, :attr:`rmpf_link.codec.target_uri.TargetUri.feed`)."""


# ----------------------------------------------------------------------------- estimator


@dataclass(frozen=True)
class EstimatorConfig:
    """Target estimator (Sec. IV-B). ``ct_ekf`` (the default): the IMM of coordinated-turn EKFs for turning
    targets; ``paper``: the paper's linear CV Kalman filter. Coasting (``coast_s``, ``coast_max_pos_std_m``):
    :mod:`rmpf_link.estimation.coasting`."""

    type: Literal["paper", "ct_ekf"] = "ct_ekf"
    process_var_pos: float = 0.1  # (m/s^2)^2, white acceleration per horizontal axis (the paper filter)
    process_var_heading: float = 1e-4  # (rad/s^2)^2
    # (m/s^2)^2, white acceleration of the depth filter [z, v_z] (both estimators): a target that holds or slowly
    # changes its depth; the horizontal 0.1 there made the depth estimate 0.25 m RMS from 0.32 m noise at 1 Hz
    process_var_depth: float = 1e-3
    meas_var_pos_m2: float = 0.1
    meas_var_heading_rad2: float = 1e-4
    init_std_pos_m: float = 2.0
    init_std_heading_rad: float = 1.0
    init_std_vel_m_s: float = 0.1
    init_std_yaw_rate_rad_s: float = 0.1
    timeout_s: float | None = None  # no fix for this long: the target is missing (coasting, then held); None: the feed's default
    # past the timeout the law keeps following the prediction (coasting) for up to coast_s more, while its position
    # std (worst direction) stays <= coast_max_pos_std_m; then the paper's fallback: held at the last received pose,
    # zero velocities. coast_s 0: the paper's fallback at the timeout. None: the feed's default
    coast_s: float | None = None
    coast_max_pos_std_m: float = 3.0  # as the default safety.min_standoff_m: beyond it the stand-off cannot trust the prediction
    history_s: float = 5.0  # how late a sample may be and still be fused at its source time
    fuse_reported_velocity: bool = True  # fuse the velocity / rate of turn a feed reports (off: the paper's pose-only filter)
    meas_var_vel_m2_s2: float = 0.01  # reported ground velocity (SOG/COG, wire velocity), per axis
    meas_var_yaw_rate_rad2_s2: float = 1e-4  # reported rate of turn (AIS ROT)
    # what the law gets (estimation/smoothing.py): "blend", each fix's correction blended in over
    # smoothing_blend_s (C1 in time, no step at a fix); "none", the filter's estimate as is;
    # "auto", blend with ct_ekf and none with the paper's filter (see blends())
    smoothing: Literal["auto", "blend", "none"] = "auto"
    smoothing_blend_s: float = 1.0
    # ct_ekf only (IMM of a cruise and a manoeuvre coordinated-turn EKF; see estimation/ct_ekf.py):
    # continuous white-noise PSDs on speed, yaw rate and drift, so it is tick-rate independent
    ct_cruise_speed_psd_m2_s3: float = 2e-7
    ct_cruise_yaw_rate_psd_rad2_s3: float = 1e-9
    ct_manoeuvre_speed_psd_m2_s3: float = 1e-2
    ct_manoeuvre_yaw_rate_psd_rad2_s3: float = 1e-3
    ct_cruise_sojourn_s: float = 10000.0  # mean time in each mode (Markov switching)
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
            "process_var_depth",
            "meas_var_pos_m2",
            "meas_var_heading_rad2",
            "init_std_pos_m",
            "init_std_heading_rad",
            "init_std_vel_m_s",
            "init_std_yaw_rate_rad_s",
            "meas_var_vel_m2_s2",
            "meas_var_yaw_rate_rad2_s2",
            "smoothing_blend_s",
        ):
            positive(name, getattr(self, name))
        if self.timeout_s is not None:
            positive("timeout_s", self.timeout_s)
        if self.coast_s is not None:
            non_negative("coast_s", self.coast_s)
        positive("coast_max_pos_std_m", self.coast_max_pos_std_m)
        non_negative("history_s", self.history_s)
        non_negative("ct_current_psd_m2_s3", self.ct_current_psd_m2_s3)
        non_negative("ct_init_std_current_m_s", self.ct_init_std_current_m_s)

    def blends(self) -> bool:
        """Whether the law gets the blended estimate: ``blend``, or ``auto`` with the CT-EKF.

        ``auto`` leaves the paper's filter unblended: its corrections are several times the
        CT-EKF's (its constant-velocity model is 0.12 m/s off on a loiter) and deferring them
        costs more than the smoothness is worth (measured in docs/library.md, "What the law sees
        of the target": +11 % error on the paper scenario, 12 of the 96 ``experiment
        start-bearing`` starts no longer stay within 1.5 m); with the CT-EKF it costs ~1.5 %.
        """
        return self.smoothing == "blend" or (self.smoothing == "auto" and self.type == "ct_ekf")

    def timeout_for(self, feed: str) -> float:
        """``timeout_s``, or the feed's default (:data:`FEED_DEFAULTS`) when it is unset."""
        return self.timeout_s if self.timeout_s is not None else FEED_DEFAULTS[feed].timeout_s

    def coast_for(self, feed: str) -> float:
        """``coast_s``, or the feed's default (:data:`FEED_DEFAULTS`) when it is unset."""
        return self.coast_s if self.coast_s is not None else FEED_DEFAULTS[feed].coast_s


# ----------------------------------------------------------------------------- links


@dataclass(frozen=True)
class TargetLinkConfig:
    """Where target samples come from and how they are trusted."""

    uri: str = "zenoh://tcp/127.0.0.1:7461"
    key_expr: str = "rmpf/target/pose"
    hmac_key_file: str | None = None
    zenoh_config_file: str | None = None  # JSON/YAML merged into the Zenoh session config (access_control, TLS)
    max_age_s: float | None = None  # older samples (after clock-offset correction) are stale; None: the feed's default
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
        if self.max_age_s is not None:
            positive("max_age_s", self.max_age_s)
        positive("max_target_speed_m_s", self.max_target_speed_m_s)
        if self.hmac_key_file is not None and self.uri.startswith("nmea+"):
            raise InvalidValue(
                "hmac_key_file", self.hmac_key_file, "expected null with an nmea+ URI: AIS and NMEA 0183 carry no signature"
            )
        if self.hmac_key_file is not None and self.uri.startswith("imc+"):
            raise InvalidValue("hmac_key_file", self.hmac_key_file, "expected null with an imc+udp URI: IMC carries no signature")
        non_negative("gate_margin_m", self.gate_margin_m)

    @property
    def feed(self) -> str:
        """The kind of feed ``uri`` names: ``rmpf``, ``mavlink``, ``ais`` or ``nmea`` (:data:`FEED_DEFAULTS`)."""
        from rmpf_link.codec.target_uri import parse_target_uri

        return parse_target_uri(self.uri).feed

    def max_age_for(self, feed: str) -> float:
        """``max_age_s``, or the feed's default when it is unset."""
        return self.max_age_s if self.max_age_s is not None else FEED_DEFAULTS[feed].max_age_s


@dataclass(frozen=True)
class AutopilotLinkConfig:
    """The link to the autopilot: MAVLink (a pymavlink connection string) or IMC (``imc+udp://``, a DUNE vehicle).

    The MAVLink keys (``dialect``, the system and component ids, signing, telemetry rate) apply to
    MAVLink; ``imc`` (:class:`~rmpf_link.config.imc.ImcLinkConfig`) to IMC.
    """

    uri: str = "udpin:127.0.0.1:14551"
    dialect: Literal["ardupilot", "px4", "ned_velocity"] = "ardupilot"
    source_system: int = 1
    source_component: int = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
    target_system: int = 1
    target_component: int = 1
    signing_key_file: str | None = None
    heartbeat_timeout_s: float = 3.0
    telemetry_rate_hz: float = 10.0
    imc: ImcLinkConfig = field(default_factory=ImcLinkConfig)

    @property
    def protocol(self) -> Literal["mavlink", "imc"]:
        """``imc`` for an ``imc+udp://`` URI, else ``mavlink``."""
        from rmpf_link.imc.uri import is_imc_uri  # pure

        return "imc" if is_imc_uri(self.uri) else "mavlink"

    def __post_init__(self) -> None:
        if self.protocol == "imc":
            from rmpf_link.imc.uri import parse_imc_uri

            try:
                parse_imc_uri(self.uri)
            except ValueError as exc:
                raise InvalidValue("uri", self.uri, f"{exc} (imc+udp://HOST:PORT[?discovery=PORT[-PORT]][&multicast=1])") from None
            if self.signing_key_file is not None:
                raise InvalidValue("signing_key_file", self.signing_key_file, "MAVLink signing does not apply to an IMC link: expected null")
        for name in ("source_system", "target_system"):
            if not 1 <= getattr(self, name) <= 255:
                raise InvalidValue(name, getattr(self, name), "expected an integer in 1..255")
        for name in ("source_component", "target_component"):
            if not 0 <= getattr(self, name) <= 255:
                raise InvalidValue(name, getattr(self, name), "expected an integer in 0..255")
        positive("heartbeat_timeout_s", self.heartbeat_timeout_s)
        positive("telemetry_rate_hz", self.telemetry_rate_hz)


# ----------------------------------------------------------------------------- daemon, safety


@dataclass(frozen=True)
class SafetyConfig:
    """Safety envelope and engagement behaviour."""

    min_standoff_m: float = 3.0  # never command the vehicle closer than this to the target
    max_range_from_target_m: float = 500.0  # beyond: hold
    max_range_from_origin_m: float = 5000.0  # beyond: hold
    engage_ramp_s: float = 5.0  # commands ramp from 0 to full over this time when engaging
    hold_timeout_s: float = 60.0  # after the target timeout, this much longer -> HOLDING
    # MAVLink: back to the guided mode after the autopilot's own failsafe took the vehicle out of it, once
    # cleared (rmpf_link/safety/failsafe.py, docs/safety.md); off: the autopilot's failsafe action stands
    resume_after_failsafe: bool = False
    resume_healthy_s: float = 10.0  # ... once the navigation has reported healthy this long
    resume_max_attempts: int = 3  # ... mode requests per failsafe (daemon.engage_retry_s apart), then it gives up

    def __post_init__(self) -> None:
        non_negative("min_standoff_m", self.min_standoff_m)
        for name in ("max_range_from_target_m", "max_range_from_origin_m"):
            positive(name, getattr(self, name))
        non_negative("engage_ramp_s", self.engage_ramp_s)
        non_negative("hold_timeout_s", self.hold_timeout_s)
        non_negative("resume_healthy_s", self.resume_healthy_s)
        if self.resume_max_attempts < 1:
            raise InvalidValue("resume_max_attempts", self.resume_max_attempts, "expected an integer >= 1")


@dataclass(frozen=True)
class DaemonConfig:
    """The guidance daemon's loop."""

    rate_hz: float = 10.0
    auto_engage: bool = False
    log_dir: str | None = None
    start_gamma: Literal["join", "nearest", "zero"] = "join"  # gamma when engaging: the join point (J-2), the nearest path point, or 0 (the paper)
    pose_timeout_s: float = 1.0  # vehicle pose older than this: stop streaming (telemetry gap)
    engage_retry_s: float = 2.0  # --auto-engage: resend arm / mode requests this often until the heartbeat agrees
    body_frame_3d: Literal["upright", "attitude"] = "upright"  # n = 3: R_v = Rz(psi) Ry(theta) carried by the daemon, or from ATTITUDE

    def __post_init__(self) -> None:
        if not 0.5 <= self.rate_hz <= 200.0:
            raise InvalidValue("rate_hz", self.rate_hz, "expected a rate in 0.5..200 Hz")
        positive("pose_timeout_s", self.pose_timeout_s)
        positive("engage_retry_s", self.engage_retry_s)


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
    heading_gain_1_s: float = 1.0  # 3D: the heading-rate command's gain on the heading error (docs/3d.md)
    heading_hold_speed_m_s: float = 0.1  # below this horizontal speed (holonomic: of p_d over ground) the heading is held
    shaping: ShapingConfig = field(default_factory=ShapingConfig)  # acceleration limits on what is sent
    holonomic: HolonomicConfig = field(default_factory=HolonomicConfig)  # the law and heading of a holonomic vehicle

    def __post_init__(self) -> None:
        positive("full_authority_speed_m_s", self.full_authority_speed_m_s)
        non_negative("steerage_speed_m_s", self.steerage_speed_m_s)
        if self.steerage_speed_m_s > self.full_authority_speed_m_s:
            raise InvalidValue(
                "steerage_speed_m_s",
                self.steerage_speed_m_s,
                f"expected <= full_authority_speed_m_s ({self.full_authority_speed_m_s:g})",
            )
        positive("height_gain_1_s", self.height_gain_1_s)
        positive("vertical_speed_max_m_s", self.vertical_speed_max_m_s)
        non_negative("heading_gain_1_s", self.heading_gain_1_s)
        non_negative("heading_hold_speed_m_s", self.heading_hold_speed_m_s)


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
    team: TeamConfig = field(default_factory=TeamConfig)
    vehicle_sim: VehicleSimConfig = field(default_factory=VehicleSimConfig)
    target_sim: TargetSimConfig = field(default_factory=TargetSimConfig)
    demo: DemoConfig = field(default_factory=DemoConfig)

    def with_feed_defaults(self) -> Config:
        """This configuration with the unset per-feed values filled in for ``target_link.uri``'s feed.

        Done where the daemon's parts are built (the guidance), not here in ``__post_init__``, so
        ``dataclasses.replace`` of the URI never carries the previous feed's values along.
        """
        feed = self.target_link.feed
        return replace(
            self,
            estimator=replace(self.estimator, timeout_s=self.estimator.timeout_for(feed), coast_s=self.estimator.coast_for(feed)),
            target_link=replace(self.target_link, max_age_s=self.target_link.max_age_for(feed)),
        )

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
        if self.controller.n == 3 and self.autopilot_link.protocol == "imc":
            raise InvalidValue(
                "autopilot_link.uri", self.autopilot_link.uri,
                "3D paths are not flown over IMC yet (a planar path at autopilot_link.imc.depth_m is): "
                "expected a MAVLink connection string for a 3D path (docs/imc.md)",
            )  # fmt: skip
        if self.controller.n == 3:
            self._check_3d()
        if self.team.enabled:
            self._check_team()

    def _check_team(self) -> None:
        """The team's spacing fits the path and its coordination never runs a member backwards (docs/team.md)."""
        t, period = self.team, self.path.gamma_period
        gd = self.controller.gamma_dot_d_m_s
        if t.max_rate_m_s >= gd:
            raise InvalidValue(
                "team.max_rate_m_s", t.max_rate_m_s,
                f"expected less than controller.gamma_dot_d_m_s ({gd:g}): coordination must never stop or reverse a member",
            )  # fmt: skip
        if t.spacing_m is None:
            if period is None and t.members > 1:
                raise InvalidValue(
                    "team.spacing_m", None, f"an open path ({self.path.type}) has no even spacing: give one offset per member"
                )
            return
        if period is not None and not all(0.0 <= x < period for x in t.spacing_m):
            raise InvalidValue(
                "team.spacing_m", list(t.spacing_m), f"expected offsets in [0, {period:.4g}) (the {self.path.type}'s length)"
            )
        if len(set(t.spacing_m)) != len(t.spacing_m):
            raise InvalidValue("team.spacing_m", list(t.spacing_m), "expected a different offset for each member")

    def _check_3d(self) -> None:
        """3D flies the upright frame of docs/3d.md: epsilon along the body x axis, a NED-velocity setpoint."""
        e = self.controller.epsilon_m
        if not (e[0] > 0.0 and e[1] == 0.0 and e[2] == 0.0):
            raise InvalidValue(
                "controller.epsilon_m",
                list(e),
                "3D needs the controlled point straight ahead, [e1, 0, 0] with e1 > 0: the upright body frame "
                "has no roll of its own, and only then does the roll rate not move the point (docs/3d.md)",
            )
        if self.autopilot_link.dialect == "ardupilot":
            raise InvalidValue(
                "autopilot_link.dialect",
                self.autopilot_link.dialect,
                "3D needs a NED-velocity setpoint, but the ardupilot dialect sends a body-frame forward speed "
                "(BODY_NED, no vertical speed): set ned_velocity for ArduSub or ArduCopter, px4 for PX4 (docs/3d.md)",
            )
