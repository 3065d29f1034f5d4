"""Target publishers: send already-encoded target payloads per transport; MAVLink target frames.

A publisher sends bytes (a wire sample, or a MAVLink frame for ``mavlink+udp``) and never
blocks or raises on a send: failures are counted. Zenoh publishes with congestion control
DROP (a pose is perishable: the next one replaces it; the simulator never stalls),
``express`` (no batching delay) and interactive priority; :attr:`ZenohPublisher.has_subscribers`
reports Zenoh's matching status for diagnostics.
"""

from __future__ import annotations

import math
import socket
import threading
from typing import Any, Protocol, Sequence

from pymavlink.dialects.v20 import common as mavlink2

from rmpf_link.model.geodesy import quaternion_from_yaw
from rmpf_link.links.target_sub import (
    DEFAULT_KEY_EXPR,
    EST_ATT_RATES,
    EST_POS,
    EST_VEL,
    HDG_UNKNOWN,
    LinkOpenError,
)
from rmpf_link.codec.target_uri import TargetUri, parse_target_uri

MAVLINK_EPOCH_UNIX_S = 1420070400.0  # 2015-01-01T00:00:00Z, MAVLink 2 signing timestamps count from here


class TargetPublisher(Protocol):
    """A sending target link."""

    def publish(self, payload: bytes) -> None: ...

    def close(self) -> None: ...

    def stats(self) -> dict[str, Any]: ...


class _PubCounters:
    def __init__(self) -> None:
        self.published = 0
        self.send_errors = 0
        self.last_error = ""

    def as_dict(self) -> dict[str, Any]:
        return dict(vars(self))


# ----------------------------------------------------------------------------- UDP


class UdpPublisher:
    """Sends each payload as one datagram to HOST:PORT (``udp://`` and ``mavlink+udp://``)."""

    def __init__(self, host: str, port: int) -> None:
        try:
            infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
        except socket.gaierror as exc:
            raise LinkOpenError(f"cannot resolve {host!r}: {exc}") from None
        family, _, _, _, self._addr = infos[0]
        self._sock = socket.socket(family, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        self._counters = _PubCounters()

    def publish(self, payload: bytes) -> None:
        try:
            self._sock.sendto(payload, self._addr)
        except OSError as exc:  # full buffer, no route, ICMP refusal: the sample is lost, counted
            self._counters.send_errors += 1
            self._counters.last_error = str(exc)
        else:
            self._counters.published += 1

    def stats(self) -> dict[str, Any]:
        return self._counters.as_dict()

    def close(self) -> None:
        self._sock.close()


# ----------------------------------------------------------------------------- Zenoh


class ZenohPublisher:
    """Publishes on ``key_expr``: peer mode listening on the URI's locator, or client of its router.

    Raises :class:`LinkOpenError` if the locator cannot be listened on (peer) or no router
    answers (client; the caller may retry).
    """

    def __init__(self, uri: TargetUri, key_expr: str = DEFAULT_KEY_EXPR, overrides: dict[str, Any] | None = None) -> None:
        import zenoh

        from rmpf_link.links import zenoh_config

        if not uri.is_zenoh:
            raise ValueError(f"not a Zenoh URI: {uri.raw}")
        cfg = zenoh_config.peer_listen(uri.locator) if uri.kind == "zenoh" else zenoh_config.client_connect(uri.locator)
        self._session = zenoh_config.open_session(zenoh_config.with_overrides(cfg, overrides))
        self._pub = self._session.declare_publisher(
            key_expr,
            congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.INTERACTIVE_HIGH,
            express=True,
        )
        self._counters = _PubCounters()
        self._lock = threading.Lock()

    @property
    def has_subscribers(self) -> bool:
        """Whether any subscriber matches the key expression now (Zenoh matching status)."""
        return bool(self._pub.matching_status.matching)

    def publish(self, payload: bytes) -> None:
        with self._lock:
            try:
                self._pub.put(payload)
            except Exception as exc:  # zenoh.ZError (e.g. session closing): lost, counted
                self._counters.send_errors += 1
                self._counters.last_error = str(exc)
            else:
                self._counters.published += 1

    def stats(self) -> dict[str, Any]:
        out = self._counters.as_dict()
        out["has_subscribers"] = self.has_subscribers
        return out

    def close(self) -> None:
        with self._lock:
            self._session.close()


# ----------------------------------------------------------------------------- MAVLink frames


def mavlink_signing_timestamp(t_unix_s: float) -> int:
    """MAVLink 2 signing timestamp: 10 us units since 2015-01-01 UTC."""
    return max(0, int((t_unix_s - MAVLINK_EPOCH_UNIX_S) * 1e5))


class MavlinkTargetEncoder:
    """Builds MAVLink 2 FOLLOW_TARGET / GLOBAL_POSITION_INT frames as a follow-me source sends them (pure).

    With ``key`` every frame is signed (MAVLink 2 signing, ``link_id``); the signing
    timestamp follows the source time passed in, and always increases.
    """

    def __init__(self, system_id: int, component_id: int, key: bytes | None = None, link_id: int = 0) -> None:
        self._mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        if key is not None:
            self._mav.signing.secret_key = key
            self._mav.signing.link_id = link_id
            self._mav.signing.sign_outgoing = True

    def _pack(self, msg: Any, t_unix_s: float | None) -> bytes:
        if self._mav.signing.sign_outgoing and t_unix_s is not None:
            self._mav.signing.timestamp = max(self._mav.signing.timestamp, mavlink_signing_timestamp(t_unix_s))
        return bytes(msg.pack(self._mav))

    def follow_target(
        self,
        time_ms: int,
        lat_deg: float,
        lon_deg: float,
        alt_m: float,
        heading_rad: float,
        vel_ned_m_s: Sequence[float] | None = None,
        position_var_m2: Sequence[float] | None = None,
        t_unix_s: float | None = None,
    ) -> bytes:
        """FOLLOW_TARGET: position (degE7), alt, heading in ``attitude_q``, velocity when given."""
        caps = EST_POS | EST_ATT_RATES | (EST_VEL if vel_ned_m_s is not None else 0)
        vel = [float(v) for v in vel_ned_m_s] if vel_ned_m_s is not None else [0.0, 0.0, 0.0]
        cov = [float(v) for v in position_var_m2] if position_var_m2 is not None else [0.0, 0.0, 0.0]
        msg = self._mav.follow_target_encode(
            int(time_ms),
            caps,
            int(round(lat_deg * 1e7)),
            int(round(lon_deg * 1e7)),
            float(alt_m),
            vel,
            [0.0, 0.0, 0.0],
            list(quaternion_from_yaw(heading_rad)),
            [0.0, 0.0, 0.0],
            cov,
            0,
        )
        return self._pack(msg, t_unix_s)

    def global_position_int(
        self,
        time_ms: int,
        lat_deg: float,
        lon_deg: float,
        alt_m: float,
        relative_alt_m: float,
        heading_rad: float | None,
        vel_ned_m_s: Sequence[float] | None = None,
        t_unix_s: float | None = None,
    ) -> bytes:
        """GLOBAL_POSITION_INT: degE7, mm, cm/s (zero velocity when not given), heading in cdeg."""
        vel = [float(v) for v in vel_ned_m_s] if vel_ned_m_s is not None else [0.0, 0.0, 0.0]
        hdg = HDG_UNKNOWN if heading_rad is None else int(round(math.degrees(heading_rad) % 360.0 * 100.0)) % 36000
        msg = self._mav.global_position_int_encode(
            int(time_ms) & 0xFFFFFFFF,
            int(round(lat_deg * 1e7)),
            int(round(lon_deg * 1e7)),
            int(round(alt_m * 1000.0)),
            int(round(relative_alt_m * 1000.0)),
            *(max(-32768, min(32767, int(round(v * 100.0)))) for v in vel),
            hdg,
        )
        return self._pack(msg, t_unix_s)


# ----------------------------------------------------------------------------- factory


def open_publisher(
    uri: str | TargetUri, *, key_expr: str = DEFAULT_KEY_EXPR, bus: Any = None, zenoh_overrides: dict[str, Any] | None = None
) -> TargetPublisher:
    """Open the sending side of ``uri`` (the target source's side). ``bus`` as in ``open_subscriber``."""
    u = parse_target_uri(uri) if isinstance(uri, str) else uri
    if u.kind in ("udp", "mavlink+udp"):
        return UdpPublisher(u.host, u.port)
    if u.is_zenoh:
        return ZenohPublisher(u, key_expr, zenoh_overrides)
    from rmpf_link.links.loopback import DEFAULT_BUS

    return (bus or DEFAULT_BUS).publisher(u.name)
