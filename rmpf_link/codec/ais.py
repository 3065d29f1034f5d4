"""AIS (ITU-R M.1371) sentences in, vessel reports out (pure; decoding by ``pyais``).

:class:`AisDecoder` takes one NMEA 0183 line at a time (``!AIVDM`` / ``!AIVDO``), verifies its
checksum, reassembles multi-sentence messages (types 5, 19 and 24 can span two sentences; a
fragment set that does not complete within :data:`FRAGMENT_TIMEOUT_S`, or is interrupted by
another set on the same channel and sequence id, is dropped and counted) and decodes:

* position reports: types 1/2/3 (Class A), 18 (Class B), 19 (extended Class B, also static
  data), 27 (long range) -> :class:`AisPosition`;
* static data: type 5 (Class A), 24 A/B (Class B), 19 -> :class:`AisStatic` (name, A/B/C/D).

"Not available" values are None, never zero (M.1371 Table 48 / 50): longitude 181, latitude
91, SOG 102.3 kn (and 102.2 = "102.2 kn or more", not a speed we can use), COG 360, true
heading 511, ROT -128 (and +-127: "turning faster than 5 deg / 30 s, no turn indicator", no
number), time stamp 60 (no time: the arrival time is used). Time stamps 61 (manual input),
62 (dead reckoning) and 63 (positioning system inoperative) carry no measured position:
rejected as ``no_fix``. Type 27 has no time stamp and no heading; its SOG is whole knots
(63 = n/a) and its COG whole degrees (511 = n/a).

Units out: degrees (WGS84), m/s, radians from true north clockwise, rad/s (ROT is degrees per
minute in M.1371, decoded by pyais from ROT_AIS = 4.733 sqrt(ROT)).

Every line ends in exactly one outcome: a report, ``None`` for a fragment kept for
reassembly, or a rejection reason from :data:`AIS_REJECT_REASONS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pyais.exceptions import AISBaseException, UnknownMessageException
from pyais.messages import NMEAMessage

KNOT_M_S = 1852.0 / 3600.0
FRAGMENT_TIMEOUT_S = 10.0  # a multi-sentence message's parts arrive within a slot or two
_ROT_NA = (-128.0, 127.0, -127.0)
# what pyais (or a field of an odd message) raises on bytes it cannot make sense of: every one a "malformed"
_DECODE_ERRORS = (AISBaseException, ValueError, IndexError, TypeError, AttributeError, KeyError, OverflowError)
POSITION_TYPES = (1, 2, 3, 18, 19, 27)

AIS_REJECT_REASONS = (
    "bad_checksum",  # the NMEA checksum does not match
    "malformed",  # not an AIVDM/AIVDO sentence, bad fields, undecodable payload
    "incomplete_fragment",  # a multi-sentence message that never completed
    "unsupported_type",  # an AIS message type that carries no position or static data of a vessel
    "no_position",  # longitude 181 / latitude 91 (not available) or out of range
    "no_fix",  # time stamp 61, 62 or 63: manual, dead reckoning or no positioning system
)


@dataclass(frozen=True, slots=True)
class AisPosition:
    """One position report; every optional field is None when the vessel reports it as not available."""

    msg_type: int
    mmsi: int
    lat_deg: float
    lon_deg: float
    sog_m_s: float | None
    cog_rad: float | None  # course over ground, from true north
    heading_rad: float | None  # true heading
    rot_rad_s: float | None  # rate of turn, positive turning right (clockwise)
    utc_second: int | None  # 0..59, the UTC second the report was made; None: not available
    own: bool  # from !AIVDO (our own ship's transponder)
    static: AisStatic | None = None  # type 19 carries the static data too


@dataclass(frozen=True, slots=True)
class AisStatic:
    """Static data: the name and the antenna's distances to bow, stern, port, starboard (None: unknown)."""

    mmsi: int
    name: str | None
    to_bow_m: float | None
    to_stern_m: float | None
    to_port_m: float | None
    to_starboard_m: float | None


AisOutcome = AisPosition | AisStatic | str | None
"""A report, None (a fragment kept for reassembly), or a rejection reason."""


def _angle_deg(value: float, na: float) -> float | None:
    if value is None or value >= na or value < 0.0:
        return None
    return math.radians(float(value))


def _dim(value: int | None) -> float | None:
    return float(value) if value else None  # 0 = not available (M.1371, Fig. 42)


def _name(value: str | None) -> str | None:
    text = (value or "").replace("@", " ").strip()
    return text or None


def decode_message(msg: object, own: bool) -> AisPosition | AisStatic | str:
    """The report of one decoded pyais message, or a rejection reason."""
    t = int(msg.msg_type)  # type: ignore[attr-defined]
    mmsi = int(msg.mmsi)  # type: ignore[attr-defined]
    if t == 5 or t == 24:
        if t == 24 and int(msg.partno) == 0:  # type: ignore[attr-defined]
            return AisStatic(mmsi, _name(msg.shipname), None, None, None, None)  # type: ignore[attr-defined]
        name = _name(getattr(msg, "shipname", None))
        dims = (_dim(msg.to_bow), _dim(msg.to_stern), _dim(msg.to_port), _dim(msg.to_starboard))  # type: ignore[attr-defined]
        return AisStatic(mmsi, name, *dims)
    if t not in POSITION_TYPES:
        return "unsupported_type"
    lat, lon = float(msg.lat), float(msg.lon)  # type: ignore[attr-defined]
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        return "no_position"
    if t == 27:
        speed = None if msg.speed >= 63 else float(msg.speed) * KNOT_M_S  # type: ignore[attr-defined]
        course = _angle_deg(msg.course, 360.0)  # type: ignore[attr-defined]
        return AisPosition(t, mmsi, lat, lon, speed, course, None, None, None, own)
    second = int(msg.second)  # type: ignore[attr-defined]
    if second > 60:
        return "no_fix"
    speed = None if float(msg.speed) >= 102.2 else float(msg.speed) * KNOT_M_S  # type: ignore[attr-defined]
    rot = None
    if t in (1, 2, 3):
        turn = float(msg.turn)  # type: ignore[attr-defined]
        rot = None if turn in _ROT_NA else math.radians(turn) / 60.0
    heading = _angle_deg(msg.heading, 360.0)  # type: ignore[attr-defined]
    cog = _angle_deg(msg.course, 360.0)  # type: ignore[attr-defined]
    static = None
    if t == 19:
        name = _name(msg.shipname)  # type: ignore[attr-defined]
        static = AisStatic(mmsi, name, _dim(msg.to_bow), _dim(msg.to_stern), _dim(msg.to_port), _dim(msg.to_starboard))  # type: ignore[attr-defined]
    return AisPosition(t, mmsi, lat, lon, speed, cog, heading, rot, None if second == 60 else second, own, static)


class AisDecoder:
    """Line by line: checksum, reassembly, decoding (see the module docstring). Times are arguments."""

    def __init__(self) -> None:
        self._parts: dict[tuple[str, str], tuple[float, list[NMEAMessage]]] = {}

    def line(self, raw: bytes, now_s: float) -> AisOutcome:
        """The outcome of one sentence (``raw`` without or with its CR LF) received at ``now_s``."""
        try:
            msg = NMEAMessage.from_bytes(raw.strip())
        except _DECODE_ERRORS:
            return "malformed"
        if not msg.is_valid:
            return "bad_checksum"
        own = msg.type == "VDO"
        if msg.frag_cnt == 1:
            return self._decode(msg, own)
        return self._fragment(msg, own, now_s)

    def expire(self, now_s: float) -> int:
        """Drop fragment sets older than :data:`FRAGMENT_TIMEOUT_S`; how many were dropped."""
        old = [k for k, (t0, _) in self._parts.items() if now_s - t0 > FRAGMENT_TIMEOUT_S]
        for k in old:
            del self._parts[k]
        return len(old)

    def _fragment(self, msg: NMEAMessage, own: bool, now_s: float) -> AisOutcome:
        key = (str(msg.channel), str(msg.seq_id))
        t0, parts = self._parts.get(key, (now_s, []))
        if msg.frag_num == 1:
            if parts:  # a new set on the same channel and id: the old one never completed
                self._parts[key] = (now_s, [msg])
                return "incomplete_fragment"
            self._parts[key] = (now_s, [msg])
            return None
        if not parts or parts[-1].frag_num != msg.frag_num - 1 or parts[0].frag_cnt != msg.frag_cnt:
            self._parts.pop(key, None)
            return "incomplete_fragment"
        parts.append(msg)
        if msg.frag_num < msg.frag_cnt:
            self._parts[key] = (t0, parts)
            return None
        del self._parts[key]
        try:
            whole = NMEAMessage.assemble_from_iterable(parts)
        except _DECODE_ERRORS:
            return "malformed"
        return self._decode(whole, own)

    @staticmethod
    def _decode(msg: NMEAMessage, own: bool) -> AisPosition | AisStatic | str:
        try:
            decoded = msg.decode()
        except UnknownMessageException:
            return "unsupported_type"
        except _DECODE_ERRORS:
            return "malformed"
        try:
            return decode_message(decoded, own)
        except _DECODE_ERRORS:
            return "malformed"
