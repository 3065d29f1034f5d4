"""The ``estimator`` section (Sec. IV-B) and the per-feed defaults of what it leaves unset.

:data:`FEED_DEFAULTS`: per target feed, ``estimator.timeout_s``, ``estimator.coast_s`` and
``target_link.max_age_s`` when the file leaves them unset. Each section validates itself in ``__post_init__`` by raising
:class:`~rmpf_link.config.loader.InvalidValue`; the loader adds the file and key.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from rmpf_link.config.checks import non_negative, positive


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
