"""MAVLink target messages: FOLLOW_TARGET and GLOBAL_POSITION_INT frames to values and back (sans-IO).

A follow-me source (a phone, a ground station, a tracker) sends the target as MAVLink 2
FOLLOW_TARGET or GLOBAL_POSITION_INT, WGS84 positions on the sender's boot-time clock:

- :class:`MavlinkDatagramParser` parses each datagram on its own and, with a key, lets through
  only frames that pass the one MAVLink 2 signature check (:mod:`rmpf_link.mavlink.signing`);
- :func:`position_from_message` gives a message's values (:class:`MavlinkTargetPosition`);
- :class:`SenderClockAnchor` maps the sender's millisecond clock onto UNIX time at its first
  message (re-anchoring when that clock jumps back: the sender rebooted), so ordering and
  duplicate checks work on the sender's own timestamps;
- :func:`sample_from_mavlink` makes the daemon's :class:`~rmpf_link.codec.wire.TargetSample`;
- :class:`MavlinkTargetEncoder` builds the frames, as the target simulator sends them.

These messages carry no sequence number: a sample's ``seq`` is the sender's time in ms, which
orders samples but says nothing about how many were lost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any, Literal, Sequence

from rmpf_link.codec.wire import FRAME_WGS84, TargetSample
from rmpf_link.mavlink.signing import SignatureCheck, signing_timestamp
from rmpf_link.model.geodesy import quaternion_from_yaw, yaw_from_quaternion

# FOLLOW_TARGET est_capabilities bits (MAVLink common)
EST_POS = 1 << 0
EST_VEL = 1 << 1
EST_ACCEL = 1 << 2
EST_ATT_RATES = 1 << 3
HDG_UNKNOWN = 0xFFFF
REBOOT_JUMP_S = 10.0  # the sender's clock going back by more than this: it rebooted


@dataclass(frozen=True, slots=True)
class MavlinkTargetPosition:
    """Values of one FOLLOW_TARGET or GLOBAL_POSITION_INT message (units converted, nothing else).

    ``alt_m`` as sent (FOLLOW_TARGET ``alt``; GLOBAL_POSITION_INT ``alt`` mm -> m).
    ``vel_ned_m_s`` and ``heading_rad`` are None when the message says they are unknown
    (FOLLOW_TARGET capability bits 1 and 3; GLOBAL_POSITION_INT ``hdg`` = 65535).
    ``est_capabilities``: FOLLOW_TARGET's bits (POS = 1, VEL = 2, ACCEL = 4, ATT_RATES = 8);
    GLOBAL_POSITION_INT reports position and velocity, so POS | VEL (| ATT_RATES with a heading).
    """

    message: Literal["FOLLOW_TARGET", "GLOBAL_POSITION_INT"]
    system_id: int
    component_id: int
    time_ms: int  # FOLLOW_TARGET timestamp / GLOBAL_POSITION_INT time_boot_ms (the sender's clock)
    lat_deg: float
    lon_deg: float
    alt_m: float
    vel_ned_m_s: tuple[float, float, float] | None
    heading_rad: float | None
    est_capabilities: int
    position_var_m2: tuple[float, float, float] | None = None  # FOLLOW_TARGET position_cov when non-zero
    signed: bool = False  # carried a MAVLink 2 signature that was checked against the key


def position_from_message(msg: Any, signed: bool = False) -> MavlinkTargetPosition | None:
    """The values of a pymavlink FOLLOW_TARGET / GLOBAL_POSITION_INT message; None for other types."""
    kind = msg.get_type()
    if kind == "FOLLOW_TARGET":
        caps = int(msg.est_capabilities)
        vel = tuple(float(v) for v in msg.vel) if caps & EST_VEL else None
        heading = None
        if caps & EST_ATT_RATES:
            try:
                heading = yaw_from_quaternion(msg.attitude_q)
            except ValueError:  # zero or non-finite quaternion: heading unknown
                heading = None
        cov = tuple(float(v) for v in msg.position_cov)
        pos_var = cov if any(v != 0.0 for v in cov) and all(math.isfinite(v) for v in cov) else None
        return MavlinkTargetPosition(
            "FOLLOW_TARGET",
            msg.get_srcSystem(),
            msg.get_srcComponent(),
            int(msg.timestamp),
            msg.lat * 1e-7,
            msg.lon * 1e-7,
            float(msg.alt),
            vel,  # type: ignore[arg-type]
            heading,
            caps,
            pos_var,  # type: ignore[arg-type]
            signed,
        )
    if kind == "GLOBAL_POSITION_INT":
        heading = None if msg.hdg == HDG_UNKNOWN else math.radians(msg.hdg / 100.0)
        if heading is not None and heading > math.pi:
            heading -= 2.0 * math.pi
        # the message has no "velocity unknown" flag and senders that do not fill it send zeros:
        # an all-zero velocity counts as not reported (a stationary target is found stationary
        # from its positions anyway), so it cannot make a moving target look stationary
        reported = (msg.vx, msg.vy, msg.vz) != (0, 0, 0)
        caps = EST_POS | (EST_VEL if reported else 0) | (EST_ATT_RATES if heading is not None else 0)
        return MavlinkTargetPosition(
            "GLOBAL_POSITION_INT",
            msg.get_srcSystem(),
            msg.get_srcComponent(),
            int(msg.time_boot_ms),
            msg.lat * 1e-7,
            msg.lon * 1e-7,
            msg.alt * 1e-3,
            (msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01) if reported else None,
            heading,
            caps,
            None,
            signed,
        )
    return None


@dataclass
class ParsedDatagram:
    """What one datagram held: the target positions, and the frames that were not (counted by kind)."""

    positions: list[MavlinkTargetPosition] = field(default_factory=list)
    decode_errors: int = 0  # bad CRC, garbage, a truncated frame
    rejected_signature: int = 0  # unsigned, wrongly signed, replayed or stale while a key is set
    ignored: int = 0  # messages other than FOLLOW_TARGET / GLOBAL_POSITION_INT


def _common_dialect() -> ModuleType:
    """pymavlink's MAVLink 2 common dialect, imported by the first parser or encoder (not when the target is not MAVLink)."""
    from pymavlink.dialects.v20 import common

    return common


class MavlinkDatagramParser:
    """Parses each datagram on its own (a truncated one cannot corrupt the next); checks signatures with a key."""

    def __init__(self, key: bytes | None = None) -> None:
        self._check = SignatureCheck(key) if key is not None else None
        self._dialect = _common_dialect()

    def parse(self, data: bytes, unix_s: float) -> ParsedDatagram:
        """The frames of ``data``, received at UNIX time ``unix_s`` (our clock for the signature check)."""
        mavlink2 = self._dialect
        parser = mavlink2.MAVLink(None)
        parser.robust_parsing = True
        out = ParsedDatagram()
        try:
            msgs = parser.parse_buffer(data) or []
        except mavlink2.MAVError:
            out.decode_errors += 1
            return out
        if parser.buf_len() > 0:  # a truncated frame or garbage left over
            out.decode_errors += 1
        now = signing_timestamp(unix_s)
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                out.decode_errors += 1
                continue
            if self._check is not None and not self._check.accept(msg.get_msgbuf(), now):
                out.rejected_signature += 1
                continue
            pos = position_from_message(msg, signed=self._check is not None)
            if pos is None:
                out.ignored += 1
            else:
                out.positions.append(pos)
        return out


@dataclass
class SenderClockAnchor:
    """Maps a sender's millisecond clock to UNIX seconds, anchored at the first message."""

    offset_s: float | None = None
    last_s: float | None = None

    def to_unix(self, sender_ms: int, arrival_unix_s: float) -> float:
        s = sender_ms / 1000.0
        if self.offset_s is None or (self.last_s is not None and s < self.last_s - REBOOT_JUMP_S):
            self.offset_s = arrival_unix_s - s
        self.last_s = s
        return s + self.offset_s


def sample_from_mavlink(pos: MavlinkTargetPosition, t_unix_s: float, heading_fallback_rad: float) -> TargetSample:
    """A WGS84 :class:`TargetSample` from a MAVLink target position (heading unknown: the fallback).

    ``seq`` is the sender's time in ms (the message has no sequence number).
    """
    heading = pos.heading_rad if pos.heading_rad is not None else heading_fallback_rad
    return TargetSample(
        seq=pos.time_ms & 0xFFFFFFFF,
        t_unix_s=t_unix_s,
        frame=FRAME_WGS84,
        pos=(pos.lat_deg, pos.lon_deg, pos.alt_m),
        heading_rad=heading,
        vel_ned_m_s=pos.vel_ned_m_s,
        source_id=pos.system_id,
    )


class MavlinkTargetEncoder:
    """Builds MAVLink 2 FOLLOW_TARGET / GLOBAL_POSITION_INT frames as a follow-me source sends them (pure).

    With ``key`` every frame is signed (MAVLink 2 signing, ``link_id``); the signing
    timestamp follows the source time passed in, and always increases.
    """

    def __init__(self, system_id: int, component_id: int, key: bytes | None = None, link_id: int = 0) -> None:
        self._mav = _common_dialect().MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        if key is not None:
            self._mav.signing.secret_key = key
            self._mav.signing.link_id = link_id
            self._mav.signing.sign_outgoing = True

    def _pack(self, msg: Any, t_unix_s: float | None) -> bytes:
        if self._mav.signing.sign_outgoing and t_unix_s is not None:
            self._mav.signing.timestamp = max(self._mav.signing.timestamp, signing_timestamp(t_unix_s))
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
