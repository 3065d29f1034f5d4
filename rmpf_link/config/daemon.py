"""The daemon's own sections: ``safety`` (the safety envelope and engagement), ``daemon`` (its loop)
and ``vehicle`` (what the vehicle can do: its steering class, shaping, the holonomic law). Each section validates itself in ``__post_init__`` by raising
:class:`~rmpf_link.config.loader.InvalidValue`; the loader adds the file and key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from rmpf_link.config.checks import non_negative, positive
from rmpf_link.config.loader import InvalidValue
from rmpf_link.config.motion import HolonomicConfig, ShapingConfig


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
