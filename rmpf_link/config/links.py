"""The link sections: ``target_link`` (where target samples come from and how they are trusted) and
``autopilot_link`` (MAVLink, or IMC to a DUNE vehicle). Each section validates itself in ``__post_init__`` by raising
:class:`~rmpf_link.config.loader.InvalidValue`; the loader adds the file and key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from rmpf_link.config.checks import non_negative, positive
from rmpf_link.config.estimator import FEED_DEFAULTS
from rmpf_link.config.imc import ImcLinkConfig
from rmpf_link.config.loader import InvalidValue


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
