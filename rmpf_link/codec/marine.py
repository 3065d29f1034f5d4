"""A marine target feed: datagrams or stream chunks of NMEA 0183 lines in, target samples out (pure).

:class:`MarineFeed` splits a payload into lines (CR LF or LF; several sentences per datagram)
and hands each to the AIS decoder (:mod:`rmpf_link.codec.ais`, feed ``ais``: ``!AIVDM`` /
``!AIVDO`` of the vessel ``mmsi``) or the GPS decoder (:mod:`rmpf_link.codec.nmea`, feed
``nmea``). Every line that gives no sample is counted in :attr:`MarineFeed.rejected` by reason
(:data:`SENTENCE_REJECT_REASONS`); nothing raises.

What becomes a :class:`ReportedSample` (a wire :class:`~rmpf_link.codec.wire.TargetSample`,
WGS84, with what the feed reports beyond the pose):

* **Time.** AIS carries only the UTC second of the report (0..59). The report time is the
  latest whole UTC second with that value at or before the arrival time plus
  :data:`AIS_CLOCK_TOLERANCE_S` (our clock may lag the vessel's GPS a little): a report
  stamped 59 that arrives at 12:00:00.4 was made at 11:59:59, so a wrap of the minute resolves
  to the previous minute and the age lies in [-0.5, 59.5) s; the intake then rejects what is
  older than ``target_link.max_age_s``. Time stamp 60 (not available): the arrival time.
  NMEA: RMC's date and time; GGA's time on the arrival's date (:func:`rmpf_link.codec.nmea.time_near`).
* **Geometry.** An AIS position is the antenna's. Once the vessel's static data (type 5, 19
  or 24 B) give A (to bow), B (to stern), C (to port), D (to starboard), positions are moved to
  the centre of the hull's A+B by C+D rectangle: ``(A - B) / 2`` forward and ``(D - C) / 2`` to
  starboard in the heading frame (the true heading, or the COG above 0.5 m/s when the vessel
  sends no heading; no shift without either). That centre is the target frame's origin, so a
  100 m ship's circle is centred on the ship, not on its bridge. When the dimensions arrive after
  the first samples, :meth:`MarineFeed.payload` says so with an :class:`OriginShift` in its
  output, where it happened, so the estimator and the gate move with the reference point (no
  jump). A GPS's position is used as it is (mount the antenna where the frame's origin should be).
* **Velocity.** SOG/COG (AIS; RMC or VTG) as a NED ground velocity, only when both are
  available (SOG 0 needs no course); otherwise None: never a zero standing in for "unknown".
* **Heading.** The true heading (AIS; HDT/THS) when reported: ``heading_measured``. Otherwise
  the caller's fallback (the estimated heading) stands in, or the COG for a first sample, and
  ``heading_measured`` is False, so the estimator does not fuse it.
* **Rate of turn** (AIS types 1-3) when available.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rmpf_link.codec.ais import AIS_REJECT_REASONS, AisDecoder, AisPosition, AisStatic
from rmpf_link.codec.nmea import NMEA_REJECT_REASONS, GpsFix, NmeaGpsDecoder
from rmpf_link.codec.target_uri import TargetUri
from rmpf_link.codec.wire import FRAME_WGS84, TargetSample

AIS_CLOCK_TOLERANCE_S = 0.5
EARTH_RADIUS_M = 6378137.0
MIN_SPEED_FOR_COURSE_M_S = 0.5  # below: a course over ground is too noisy to orient the hull by
MAX_LINE_BYTES = 200  # NMEA 0183 sentences are at most 82 characters; AIS with tag blocks a little more
U32 = 0xFFFFFFFF

SENTENCE_REJECT_REASONS = tuple(
    dict.fromkeys(AIS_REJECT_REASONS + NMEA_REJECT_REASONS + ("other_vessel", "coarse_position", "wrong_feed", "too_long"))
)
"""Why a line gave no sample: the decoders' reasons, ``other_vessel`` (AIS of another MMSI),
``coarse_position`` (our vessel's type 27 long-range report: its 1/10 minute, ~185 m, resolution
is no position to follow at tens of metres), ``wrong_feed`` (a GPS sentence on an AIS feed or
the reverse, gpsd's JSON) and ``too_long``."""


@dataclass(frozen=True, slots=True)
class ReportedSample(TargetSample):
    """A target sample with what a marine feed reports beyond the pose (see the module docstring)."""

    yaw_rate_rad_s: float | None = None
    heading_measured: bool = True


@dataclass(frozen=True, slots=True)
class OriginShift:
    """The vessel's dimensions became known: from now on positions are the hull centre's, ``forward_m``
    / ``starboard_m`` from the antenna (in the heading frame). Whatever holds the old point (the
    estimator, the plausibility gate) moves by the same offset."""

    forward_m: float
    starboard_m: float


def ais_report_time(utc_second: int | None, arrival_unix_s: float) -> float:
    """The UNIX time of an AIS report from its UTC second and the arrival time (see the module docstring)."""
    if utc_second is None:
        return arrival_unix_s
    base = math.floor(arrival_unix_s + AIS_CLOCK_TOLERANCE_S)
    return float(base - (base - utc_second) % 60)


def hull_offset_ne_m(a_m: float, b_m: float, c_m: float, d_m: float, heading_rad: float) -> tuple[float, float]:
    """North/east from the antenna to the centre of the hull's rectangle (A bow, B stern, C port, D starboard)."""
    fwd, stbd = 0.5 * (a_m - b_m), 0.5 * (d_m - c_m)
    ch, sh = math.cos(heading_rad), math.sin(heading_rad)
    return fwd * ch - stbd * sh, fwd * sh + stbd * ch


def shift_wgs84(lat_deg: float, lon_deg: float, dn_m: float, de_m: float) -> tuple[float, float]:
    """``(lat, lon)`` moved by ``dn_m`` north and ``de_m`` east (local sphere; metres-scale shifts)."""
    lat = lat_deg + math.degrees(dn_m / EARTH_RADIUS_M)
    lon = lon_deg + math.degrees(de_m / (EARTH_RADIUS_M * max(math.cos(math.radians(lat_deg)), 1e-6)))
    return lat, lon


def _velocity(sog: float | None, cog: float | None) -> tuple[float, float, float] | None:
    if sog is None:
        return None
    if cog is None:
        return (0.0, 0.0, 0.0) if sog == 0.0 else None
    return (sog * math.cos(cog), sog * math.sin(cog), 0.0)


class MarineFeed:
    """One marine target feed: the decoders, the vessel's identity and static data, the counters."""

    def __init__(self, kind: str, mmsi: int | None = None, talker: str | None = None) -> None:
        if kind not in ("ais", "nmea") or (kind == "ais") != (mmsi is not None):
            raise ValueError("a marine feed is 'ais' with an MMSI or 'nmea' without one")
        self.kind = kind
        self.mmsi = mmsi
        self.name: str | None = None
        self.dimensions_m: tuple[float, float, float, float] | None = None  # A, B, C, D
        self.rejected: dict[str, int] = {r: 0 for r in SENTENCE_REJECT_REASONS}
        self.lines = 0  # lines seen (non-empty)
        self.samples = 0  # samples produced
        self.static_reports = 0  # static data of our vessel
        self._ais = AisDecoder()
        self._gps = NmeaGpsDecoder(talker)
        self._last_heading: float | None = None

    @classmethod
    def for_uri(cls, uri: TargetUri) -> MarineFeed:
        return cls(uri.feed, uri.mmsi, uri.talker)

    def identity(self) -> dict[str, object]:
        """``{"kind", "mmsi", "name"}`` (the ``target_feed`` of ``summary.json``)."""
        return {"kind": self.kind, "mmsi": self.mmsi, "name": self.name}

    def payload(
        self, data: bytes, arrival_unix_s: float, heading_fallback_rad: float | None
    ) -> list[ReportedSample | OriginShift]:
        """The samples in ``data`` (one datagram or stream chunk of whole lines) that arrived at ``arrival_unix_s``,
        in order, with an :class:`OriginShift` where the vessel's dimensions first became known."""
        out: list[ReportedSample | OriginShift] = []
        n_expired = self._ais.expire(arrival_unix_s)
        self.rejected["incomplete_fragment"] += n_expired
        for raw in data.split(b"\n"):
            line = raw.strip()
            if not line:
                continue
            self.lines += 1
            sample = self._line(line, arrival_unix_s, heading_fallback_rad)
            for item in sample if isinstance(sample, list) else [sample]:
                if isinstance(item, str):
                    self.rejected[item] += 1
                elif isinstance(item, OriginShift):
                    out.append(item)
                elif item is not None:
                    self.samples += 1
                    out.append(item)
        return out

    def _line(
        self, line: bytes, now: float, fallback: float | None
    ) -> ReportedSample | OriginShift | str | list[OriginShift | ReportedSample] | None:
        if len(line) > MAX_LINE_BYTES:
            return "too_long"
        first = line[:1]
        if self.kind == "ais":
            if first != b"!":
                return "wrong_feed" if first in (b"$", b"{") else "malformed"
            out = self._ais.line(line, now)
            if isinstance(out, AisPosition):
                if out.mmsi != self.mmsi:
                    return "other_vessel"
                if out.msg_type == 27:  # 1/10 minute (~185 m) resolution: nothing to follow at 20 m
                    return "coarse_position"
                shift = self._static(out.static) if out.static is not None else None  # type 19: static data too
                sample = self._ais_sample(out, now, fallback)
                return [shift, sample] if shift is not None else sample
            if isinstance(out, AisStatic):
                return self._static(out)
            return out
        if first != b"$":
            return "wrong_feed" if first in (b"!", b"{") else "malformed"
        fix = self._gps.line(line, now)
        return self._gps_sample(fix, fallback) if isinstance(fix, GpsFix) else fix

    def _static(self, s: AisStatic) -> str | OriginShift | None:
        if s.mmsi != self.mmsi:
            return "other_vessel"
        self.static_reports += 1
        if s.name:
            self.name = s.name
        dims = (s.to_bow_m, s.to_stern_m, s.to_port_m, s.to_starboard_m)
        if any(d is None for d in dims) or dims == self.dimensions_m:
            return None
        a, b, c, d = dims
        old = (0.0, 0.0) if self.dimensions_m is None else (0.5 * (self.dimensions_m[0] - self.dimensions_m[1]),
                                                              0.5 * (self.dimensions_m[3] - self.dimensions_m[2]))  # fmt: skip
        self.dimensions_m = dims  # type: ignore[assignment]
        shift = OriginShift(0.5 * (a - b) - old[0], 0.5 * (d - c) - old[1])  # type: ignore[operator]
        return shift if self.samples > 0 else None  # before any sample nothing holds the antenna's position

    def _heading(self, heading: float | None, cog: float | None, sog: float | None, fallback: float | None) -> tuple[float, bool]:
        if heading is not None:
            self._last_heading = heading
            return heading, True
        if fallback is not None and self.samples > 0:
            return fallback, False
        return (cog if cog is not None else 0.0), False

    def _ais_sample(self, p: AisPosition, now: float, fallback: float | None) -> ReportedSample:
        t = ais_report_time(p.utc_second, now)
        heading, measured = self._heading(p.heading_rad, p.cog_rad, p.sog_m_s, fallback)
        lat, lon = p.lat_deg, p.lon_deg
        orient = p.heading_rad
        if orient is None and p.cog_rad is not None and (p.sog_m_s or 0.0) >= MIN_SPEED_FOR_COURSE_M_S:
            orient = p.cog_rad
        if self.dimensions_m is not None and orient is not None:
            dn, de = hull_offset_ne_m(*self.dimensions_m, orient)
            lat, lon = shift_wgs84(lat, lon, dn, de)
        return ReportedSample(
            int(t) & U32, t, FRAME_WGS84, (lat, lon, 0.0), heading, _velocity(p.sog_m_s, p.cog_rad), None,
            p.mmsi & U32, p.rot_rad_s, measured,
        )  # fmt: skip

    def _gps_sample(self, f: GpsFix, fallback: float | None) -> ReportedSample:
        heading, measured = self._heading(f.heading_rad, f.cog_rad, f.sog_m_s, fallback)
        return ReportedSample(
            int(round(f.t_unix_s * 1000.0)) & U32, f.t_unix_s, FRAME_WGS84, (f.lat_deg, f.lon_deg, f.alt_m or 0.0),
            heading, _velocity(f.sog_m_s, f.cog_rad), None, 0, None, measured,
        )  # fmt: skip
