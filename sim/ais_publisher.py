"""The simulated target as a vessel: AIS sentences or NMEA 0183 GPS sentences (pure encoders).

Both are :data:`sim.target.PoseEncoder` callables (a measured pose in, bytes out; ``b""`` when
nothing is due), so the target simulator's lossy channel and both its drivers (the process and
the lockstep world) carry them unchanged.

AIS (:class:`AisEncoder`, ``pyais``'s encoder): type 1 position reports on the Class A
reporting schedule of ITU-R M.1371 Table 1 (:func:`class_a_interval_s`: 10 s up to 14 kn,
3 1/3 s while changing course, 6 s / 2 s up to 23 kn, 2 s above, 3 min below 3 kn at anchor;
"changing course" = a rate of turn above 5 deg per 30 s), or type 18 (Class B) every 30 s (3 min
below 2 kn), or a fixed interval; type 5 (Class A) or 24 A/B (Class B) static data (name,
A/B/C/D) at start and every ``ais_static_period_s``. A report is made on a whole UTC second,
as a transponder stamps it: the position is the measured one moved back to that second along
the true velocity, and the time stamp is that second. Positions are the antenna's: the truth
is the hull centre, so the antenna sits ``(B - A) / 2`` forward and ``(C - D) / 2`` to
starboard of it (see :mod:`rmpf_link.codec.marine`). SOG/COG come from the noisy measured
velocity (``meas_var_vel_m2_s2`` per axis), the true heading from the measured one, ROT from
the true yaw rate.

NMEA GPS (:class:`NmeaGpsEncoder`): HDT (talker HE, a gyro compass), then GGA, RMC and VTG of
talker ``nmea_talker`` per sample (the simulator's ``publish_rate_hz``), CR LF terminated,
with checksums.

:func:`marine_encoder` picks one for a target URI (``?mmsi=N``: AIS; else GPS).
"""

from __future__ import annotations

import math
from datetime import datetime, timezone

from pyais import encode_dict

from rmpf_link.codec.marine import hull_offset_ne_m
from rmpf_link.codec.nmea import nmea_checksum
from rmpf_link.config.sim import TargetSimConfig
from rmpf_link.model.geodesy import GeoOrigin, ned_to_wgs84
from sim.target import MeasuredPose

KNOT_M_S = 1852.0 / 3600.0
CHANGING_COURSE_RAD_S = math.radians(5.0) / 30.0


def class_a_interval_s(speed_m_s: float, yaw_rate_rad_s: float, anchored: bool = False) -> float:
    """Class A reporting interval (ITU-R M.1371, Table 1) at this speed and rate of turn."""
    kn = speed_m_s / KNOT_M_S
    turning = abs(yaw_rate_rad_s) > CHANGING_COURSE_RAD_S
    if anchored and kn <= 3.0:
        return 180.0
    if kn > 23.0:
        return 2.0
    if kn > 14.0:
        return 2.0 if turning else 6.0
    return 10.0 / 3.0 if turning else 10.0


def class_b_interval_s(speed_m_s: float) -> float:
    """Class B "CS" reporting interval: 30 s above 2 kn, 3 min below."""
    return 30.0 if speed_m_s / KNOT_M_S > 2.0 else 180.0


def _sog_cog(vel: tuple[float, float, float] | None) -> tuple[float, float]:
    if vel is None:
        return 102.3, 360.0  # not available
    vn, ve = vel[0], vel[1]
    return math.hypot(vn, ve) / KNOT_M_S, math.degrees(math.atan2(ve, vn)) % 360.0


class AisEncoder:
    """Measured poses to AIS sentences on a reporting schedule (see the module docstring)."""

    def __init__(self, cfg: TargetSimConfig, mmsi: int, origin: GeoOrigin, seq_id: int = 0) -> None:
        self.cfg = cfg
        self.mmsi = mmsi
        self.origin = origin
        self._next_report_s = -math.inf
        self._next_static_s = -math.inf
        self._seq_id = seq_id
        a, b, c, d = (float(x) for x in cfg.vessel_dimensions_m)
        self._dims = (a, b, c, d)
        self.reports = 0
        self.statics = 0

    def interval_s(self, m: MeasuredPose) -> float:
        if self.cfg.ais_interval_s is not None:
            return self.cfg.ais_interval_s
        speed = math.hypot(*(m.vel_ned_m_s or (0.0, 0.0))[:2])
        if self.cfg.ais_class == "b":
            return class_b_interval_s(speed)
        return class_a_interval_s(speed, m.yaw_rate_rad_s or 0.0)

    def __call__(self, m: MeasuredPose) -> bytes:
        lines: list[str] = []
        if m.t_sim_s >= self._next_static_s and self.cfg.ais_static_period_s > 0.0:
            lines += self._static()
            self._next_static_s = m.t_sim_s + self.cfg.ais_static_period_s
        if m.t_sim_s + 1e-9 >= self._next_report_s:
            lines += self._position(m)
            self._next_report_s = m.t_sim_s + self.interval_s(m)
        return ("\r\n".join(lines) + "\r\n").encode("ascii") if lines else b""

    def _static(self) -> list[str]:
        a, b, c, d = (int(round(x)) for x in self._dims)
        self.statics += 1
        common = {"mmsi": self.mmsi, "to_bow": a, "to_stern": b, "to_port": c, "to_starboard": d}
        if self.cfg.ais_class == "b":
            return encode_dict({"type": 24, "partno": 0, "mmsi": self.mmsi, "shipname": self.cfg.vessel_name}, talker_id="AI",
                               sentence_type="VDM") + encode_dict({"type": 24, "partno": 1, **common}, talker_id="AI",
                                                                  sentence_type="VDM")  # fmt: skip
        self._seq_id = (self._seq_id + 1) % 10
        return encode_dict({"type": 5, "shipname": self.cfg.vessel_name, "ship_type": 52, **common}, talker_id="AI",
                           sentence_type="VDM", seq_id=self._seq_id)  # fmt: skip

    def _position(self, m: MeasuredPose) -> list[str]:
        self.reports += 1
        second = math.floor(m.t_unix_s)
        back = m.t_unix_s - second  # the report is made at the whole UTC second
        vel = m.vel_ned_m_s or (0.0, 0.0, 0.0)
        n, e = m.pos_ned_m[0] - vel[0] * back, m.pos_ned_m[1] - vel[1] * back
        heading = m.heading_rad - (m.yaw_rate_rad_s or 0.0) * back
        if any(self._dims):  # the antenna, from the hull centre (the truth)
            dn, de = hull_offset_ne_m(*self._dims, heading)
            n, e = n - dn, e - de
        lat, lon, _ = ned_to_wgs84((n, e, 0.0), self.origin)
        sog, cog = _sog_cog(m.vel_ned_m_s)
        fields = {"mmsi": self.mmsi, "lat": lat, "lon": lon, "speed": round(sog, 1), "course": round(cog, 1),
                  "heading": int(round(math.degrees(heading))) % 360, "second": int(second) % 60}  # fmt: skip
        if self.cfg.ais_class == "b":
            return encode_dict({"type": 18, **fields}, talker_id="AI", sentence_type="VDM")
        rot_deg_min = math.degrees(m.yaw_rate_rad_s or 0.0) * 60.0
        rot = max(-708.0, min(708.0, rot_deg_min))  # ROT_AIS +-126 is the largest number
        return encode_dict({"type": 1, "status": 0, "turn": rot, **fields}, talker_id="AI", sentence_type="VDM")


def _sentence(body: str) -> str:
    return f"${body}*{nmea_checksum(body)}"


def _dm(value: float, deg_digits: int) -> tuple[str, bool]:
    """NMEA ddmm.mmmmm / dddmm.mmmmm and whether the value is non-negative."""
    a = abs(value)
    deg = int(a)
    minutes = (a - deg) * 60.0
    return f"{deg:0{deg_digits}d}{minutes:08.5f}", value >= 0.0


class NmeaGpsEncoder:
    """Measured poses to RMC, GGA, VTG and HDT sentences (talker ``nmea_talker``), one set per sample."""

    def __init__(self, cfg: TargetSimConfig, origin: GeoOrigin) -> None:
        self.talker = cfg.nmea_talker
        self.origin = origin

    def __call__(self, m: MeasuredPose) -> bytes:
        lat, lon, alt = ned_to_wgs84(m.pos_ned_m, self.origin)
        when = datetime.fromtimestamp(m.t_unix_s, tz=timezone.utc)
        hms = when.strftime("%H%M%S") + f".{when.microsecond // 10000:02d}"
        dmy = when.strftime("%d%m%y")
        la, north = _dm(lat, 2)
        lo, east = _dm(lon, 3)
        ns, ew = "N" if north else "S", "E" if east else "W"
        sog, cog = _sog_cog(m.vel_ned_m_s)
        t = self.talker
        rmc = f"{t}RMC,{hms},A,{la},{ns},{lo},{ew},{sog:.3f},{cog:.2f},{dmy},,,A" if m.vel_ned_m_s else \
            f"{t}RMC,{hms},A,{la},{ns},{lo},{ew},,,{dmy},,,A"  # fmt: skip
        gga = f"{t}GGA,{hms},{la},{ns},{lo},{ew},1,12,0.8,{alt:.2f},M,0.0,M,,"
        out = [_sentence(f"HEHDT,{math.degrees(m.heading_rad) % 360.0:.2f},T"), _sentence(gga), _sentence(rmc)]
        if m.vel_ned_m_s:
            out.append(_sentence(f"{t}VTG,{cog:.2f},T,,M,{sog:.3f},N,{sog * 1.852:.3f},K,A"))
        return ("\r\n".join(out) + "\r\n").encode("ascii")


def marine_sim_config(cfg: TargetSimConfig) -> TargetSimConfig:
    """The simulator's config for a marine feed: velocity measured (AIS and GPS always report SOG/COG)."""
    from dataclasses import replace

    return cfg if cfg.include_velocity else replace(cfg, include_velocity=True)


def marine_encoder(cfg: TargetSimConfig, mmsi: int | None) -> AisEncoder | NmeaGpsEncoder:
    """The encoder of an ``nmea+*`` target URI: AIS for vessel ``mmsi``, else NMEA GPS sentences."""
    origin = GeoOrigin(cfg.origin_lat_deg, cfg.origin_lon_deg, cfg.origin_alt_m)
    return AisEncoder(cfg, mmsi, origin) if mmsi is not None else NmeaGpsEncoder(cfg, origin)
