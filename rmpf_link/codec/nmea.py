"""NMEA 0183 GPS sentences in, GPS fixes out (pure; parsing by ``pynmeagps``).

:class:`NmeaGpsDecoder` takes one line at a time, verifies the checksum (the XOR of the
characters between ``$`` and ``*``, NMEA 0183 Sec. 5.2.1; computed here so that a bad checksum
is told apart from a bad sentence), parses with ``pynmeagps`` and assembles fixes:

* ``RMC`` (time, date, status, position, SOG, COG) and ``GGA`` (time, fix quality, position)
  give the position. Once the feed has shown an RMC, RMC is the position sentence and GGA is
  not used (one fix per epoch, not two); a feed without RMC uses GGA, whose date is the
  arrival's UTC date (the one that puts the fix nearest the arrival, so a fix at 23:59:59
  received at 00:00:01 is yesterday's);
* ``VTG`` (SOG, COG), ``HDT`` (true heading) and ``THS`` (true heading with a mode) recently
  seen (within :data:`AUX_MAX_AGE_S` of arrival) are attached to the next fix; an RMC's own
  SOG/COG take precedence.

"Not available" is None, never zero: empty fields; RMC status ``V``; a mode indicator ``N``
(no fix) or ``E`` (estimated: rejected as ``no_fix`` for a position, ignored for velocity);
GGA quality 0 (``no_fix``); THS mode ``V``. A COG without SOG or the reverse gives no velocity
(except a SOG of exactly 0, which needs no course).

With ``talker`` set, only sentences of that talker (e.g. ``GP``, ``GN``) are used; others are
counted as ``wrong_talker``. Every line ends in exactly one outcome: a :class:`GpsFix`,
``None`` (used, no fix yet: VTG, HDT, THS, a GGA beside RMC) or a reason of
:data:`NMEA_REJECT_REASONS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import date, datetime, time, timezone

from pynmeagps import NMEAReader
from pynmeagps.exceptions import NMEAMessageError, NMEAParseError, NMEATypeError

KNOT_M_S = 1852.0 / 3600.0
AUX_MAX_AGE_S = 1.5  # VTG / HDT / THS attached to a fix arriving at most this much later
DAY_S = 86400.0
GPS_SENTENCES = ("GGA", "RMC", "VTG", "HDT", "THS")

NMEA_REJECT_REASONS = (
    "bad_checksum",
    "malformed",  # no $...*hh frame, bad fields, a parser error
    "no_fix",  # RMC status V, GGA quality 0, mode N/E, THS mode V
    "wrong_talker",
    "unused_sentence",  # a sentence that carries nothing for the target (GSV, GSA, a proprietary one, ...)
)


@dataclass(frozen=True, slots=True)
class GpsFix:
    """One fix: UTC time (UNIX s), WGS84 position, optional ground velocity and true heading."""

    t_unix_s: float
    lat_deg: float
    lon_deg: float
    alt_m: float | None
    sog_m_s: float | None
    cog_rad: float | None
    heading_rad: float | None
    sentence: str  # "RMC" or "GGA"


def checksum_ok(line: bytes) -> bool | None:
    """True/False for a ``$...*hh`` or ``!...*hh`` line; None if it has no checksum frame."""
    star = line.rfind(b"*")
    if len(line) < 4 or line[:1] not in (b"$", b"!") or star < 1 or len(line) < star + 3:
        return None
    try:
        want = int(line[star + 1 : star + 3], 16)
    except ValueError:
        return None
    got = 0
    for b in line[1:star]:
        got ^= b
    return got == want


def nmea_checksum(body: str) -> str:
    """The two hex digits of the checksum of ``body`` (the text between ``$`` and ``*``)."""
    got = 0
    for ch in body.encode("ascii"):
        got ^= ch
    return f"{got:02X}"


def _num(value: object) -> float | None:
    if value == "" or value is None:
        return None
    try:
        f = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _t_unix(tod: time, day: date) -> float:
    return datetime.combine(day, tod.replace(tzinfo=None), tzinfo=timezone.utc).timestamp()


def time_near(tod: time, now_unix_s: float) -> float:
    """The UNIX time with UTC time of day ``tod`` nearest to ``now_unix_s`` (a date from the arrival)."""
    today = datetime.fromtimestamp(now_unix_s, tz=timezone.utc).date()
    t = _t_unix(tod, today)
    if t - now_unix_s > DAY_S / 2:
        t -= DAY_S
    elif now_unix_s - t > DAY_S / 2:
        t += DAY_S
    return t


class NmeaGpsDecoder:
    """GPS sentences line by line into fixes (see the module docstring)."""

    def __init__(self, talker: str | None = None) -> None:
        self.talker = talker
        self._rmc_seen = False
        self._vel: tuple[float, float | None, float | None] | None = None  # (arrival, sog, cog)
        self._heading: tuple[float, float] | None = None  # (arrival, heading)
        self._last_fix_t = math.nan

    def line(self, raw: bytes, now_unix_s: float) -> GpsFix | str | None:
        """The outcome of one line received at ``now_unix_s`` (UNIX time, for GGA's date and freshness)."""
        line = raw.strip()
        ok = checksum_ok(line)
        if ok is None or not line.startswith(b"$"):
            return "malformed"
        if not ok:
            return "bad_checksum"
        head = line[1:line.find(b",")] if b"," in line else b""
        if len(head) != 5 or head[2:].decode("ascii", "replace") not in GPS_SENTENCES:
            return "unused_sentence" if head else "malformed"
        if self.talker is not None and head[:2].decode("ascii", "replace") != self.talker:
            return "wrong_talker"
        try:
            msg = NMEAReader.parse(line.decode("ascii"), validate=0)
        except (NMEAParseError, NMEAMessageError, NMEATypeError, UnicodeDecodeError, ValueError, IndexError, TypeError):
            return "malformed"
        try:
            return self._use(msg.msgID, msg, now_unix_s)
        except (AttributeError, ValueError, TypeError, OverflowError):
            return "malformed"

    def _use(self, kind: str, msg: object, now: float) -> GpsFix | str | None:
        if kind == "VTG":
            if getattr(msg, "posMode", "") in ("N", "E"):
                return "no_fix"
            self._vel = (now, _num(getattr(msg, "sogn", "")), _num(getattr(msg, "cogt", "")))
            return None
        if kind in ("HDT", "THS"):
            heading = _num(getattr(msg, "headingT" if kind == "HDT" else "headt", ""))
            if heading is None or (kind == "THS" and getattr(msg, "mi", "A") == "V"):
                return "no_fix"
            self._heading = (now, math.radians(heading))
            return None
        if kind == "RMC":
            self._rmc_seen = True
            if msg.status != "A" or getattr(msg, "posMode", "A") in ("N", "E"):  # type: ignore[attr-defined]
                return "no_fix"
            if not isinstance(msg.time, time) or not isinstance(msg.date, date):  # type: ignore[attr-defined]
                return "malformed"
            t = _t_unix(msg.time, msg.date)  # type: ignore[attr-defined]
            own_vel = (now, _num(msg.spd), _num(msg.cog))  # type: ignore[attr-defined]
            return self._fix(t, msg, None, own_vel, now, "RMC")
        # GGA
        if self._rmc_seen:
            return None
        if _num(msg.quality) in (None, 0.0):  # type: ignore[attr-defined]
            return "no_fix"
        if not isinstance(msg.time, time):  # type: ignore[attr-defined]
            return "malformed"
        return self._fix(time_near(msg.time, now), msg, _num(msg.alt), None, now, "GGA")  # type: ignore[attr-defined]

    def _fix(self, t: float, msg: object, alt: float | None, own_vel: tuple | None, now: float, kind: str) -> GpsFix | str:
        if t == self._last_fix_t:
            return None  # the same epoch's other position sentence (GGA beside RMC at start-up)
        lat, lon = _num(msg.lat), _num(msg.lon)  # type: ignore[attr-defined]
        if lat is None or lon is None or not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return "no_fix"
        vel = own_vel if own_vel is not None and own_vel[1] is not None else self._vel
        sog = cog = None
        if vel is not None and now - vel[0] <= AUX_MAX_AGE_S and vel[1] is not None:
            sog = vel[1] * KNOT_M_S
            cog = math.radians(vel[2]) if vel[2] is not None else None
            if cog is None and sog != 0.0:
                sog = None
        heading = self._heading[1] if self._heading is not None and now - self._heading[0] <= AUX_MAX_AGE_S else None
        self._last_fix_t = t
        return GpsFix(t, lat, lon, alt, sog, cog, heading, kind)
