"""WGS84 geodetic <-> ECEF <-> local NED about an origin, and yaw <-> NED quaternion.

Exact through ECEF (no flat-earth approximation); altitudes are above the WGS84
ellipsoid. Geodetic -> ECEF (Torge & Muller, *Geodesy*):
    X = (N + h) cos(lat) cos(lon),  Y = (N + h) cos(lat) sin(lon),  Z = (N (1 - e^2) + h) sin(lat),
    N = a / sqrt(1 - e^2 sin^2(lat)).
ECEF -> geodetic by the fixed-point iteration lat = atan2(Z + e^2 N(lat) sin(lat), p), p = |(X, Y)|,
which is valid at the poles and contracts by ~e^2 per step, then
    h = p cos(lat) + Z sin(lat) - a sqrt(1 - e^2 sin^2(lat)).
NED = R(lat0, lon0) (ECEF - ECEF0) with rows north, east, down of the origin's tangent frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)

_LAT_TOL_RAD = 1e-15
_MAX_ITERATIONS = 20


def _check_geodetic(lat_deg: float, lon_deg: float, alt_m: float) -> None:
    if not -90.0 <= lat_deg <= 90.0:
        raise ValueError(f"lat_deg = {lat_deg!r}: expected -90 <= lat <= 90")
    if not -180.0 <= lon_deg <= 180.0:
        raise ValueError(f"lon_deg = {lon_deg!r}: expected -180 <= lon <= 180")
    if not math.isfinite(alt_m):
        raise ValueError(f"alt_m = {alt_m!r}: expected a finite altitude")


def geodetic_to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> Array:
    """ECEF position (m) of a WGS84 point (degrees, metres above the ellipsoid)."""
    _check_geodetic(lat_deg, lon_deg, alt_m)
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    s, c = math.sin(lat), math.cos(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
    return np.array(
        [(n + alt_m) * c * math.cos(lon), (n + alt_m) * c * math.sin(lon), (n * (1.0 - WGS84_E2) + alt_m) * s]
    )


def ecef_to_geodetic(ecef_m: Sequence[float] | Array) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m above the ellipsoid) of an ECEF position; valid away from the Earth's centre."""
    x, y, z = (float(v) for v in ecef_m)
    return _geodetic(x, y, z)


def _geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    """:func:`ecef_to_geodetic` on floats (the fixed-point iteration of the module doc)."""
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1.0 - WGS84_E2))
    for _ in range(_MAX_ITERATIONS):
        s = math.sin(lat)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
        new_lat = math.atan2(z + WGS84_E2 * n * s, p)
        done = abs(new_lat - lat) <= _LAT_TOL_RAD
        lat = new_lat
        if done:
            break
    s, c = math.sin(lat), math.cos(lat)
    alt = p * c + z * s - WGS84_A_M * math.sqrt(1.0 - WGS84_E2 * s * s)
    return math.degrees(lat), math.degrees(math.atan2(y, x)), alt


def ecef_to_ned_rotation(lat_deg: float, lon_deg: float) -> Array:
    """Rotation R with NED = R ECEF for the tangent frame at (lat, lon); rows are north, east, down."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    sl, cl = math.sin(lat), math.cos(lat)
    so, co = math.sin(lon), math.cos(lon)
    return np.array([[-sl * co, -sl * so, cl], [-so, co, 0.0], [-cl * co, -cl * so, -sl]])


@dataclass(frozen=True)
class GeoOrigin:
    """Origin of a local NED frame: WGS84 latitude/longitude (deg) and altitude above the ellipsoid (m)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        _check_geodetic(self.lat_deg, self.lon_deg, self.alt_m)

    @cached_property
    def ecef_m(self) -> Array:
        return geodetic_to_ecef(self.lat_deg, self.lon_deg, self.alt_m)

    @cached_property
    def ecef_to_ned(self) -> Array:
        return ecef_to_ned_rotation(self.lat_deg, self.lon_deg)

    @cached_property
    def ned_to_ecef_floats(self) -> tuple[list[float], list[list[float]]]:
        """ECEF0 and the rows of R^T (ECEF = ECEF0 + R^T NED) as floats, for :func:`ned_to_wgs84`."""
        return self.ecef_m.tolist(), self.ecef_to_ned.T.tolist()


def wgs84_to_ned(lat_deg: float, lon_deg: float, alt_m: float, origin: GeoOrigin) -> Array:
    """Local NED position (m) of a WGS84 point relative to ``origin``."""
    return origin.ecef_to_ned @ (geodetic_to_ecef(lat_deg, lon_deg, alt_m) - origin.ecef_m)


def ned_to_wgs84(ned_m: Sequence[float] | Array, origin: GeoOrigin) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m) of a local NED position (m) relative to ``origin``: ECEF0 + R^T NED, then geodetic.

    On floats (it runs for every position a simulated autopilot reports); the same sums, in the
    same order, as the matrix product.
    """
    n, e, d = ned_m if isinstance(ned_m, tuple) else np.asarray(ned_m, dtype=float).reshape(3).tolist()
    (x0, y0, z0), ((a0, a1, a2), (b0, b1, b2), (c0, c1, c2)) = origin.ned_to_ecef_floats
    return _geodetic(x0 + (a0 * n + a1 * e + a2 * d), y0 + (b0 * n + b1 * e + b2 * d), z0 + (c0 * n + c1 * e + c2 * d))


def yaw_from_quaternion(q_wxyz: Sequence[float]) -> float:
    """Yaw (rad, in (-pi, pi]) of a body -> NED attitude quaternion [w, x, y, z] (MAVLink attitude_q).

    ZYX Euler yaw atan2(2 (w z + x y), w^2 + x^2 - y^2 - z^2); independent of the quaternion's
    norm and sign. Raises ValueError for a zero or non-finite quaternion.
    """
    w, x, y, z = (float(v) for v in q_wxyz)
    norm2 = w * w + x * x + y * y + z * z
    if not (math.isfinite(norm2) and norm2 > 0.0):
        raise ValueError(f"quaternion {[w, x, y, z]!r}: expected finite and non-zero")
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def quaternion_from_yaw(yaw_rad: float) -> tuple[float, float, float, float]:
    """Unit quaternion [w, x, y, z] of a level attitude (roll = pitch = 0) with heading ``yaw_rad``."""
    half = 0.5 * yaw_rad
    return (math.cos(half), 0.0, 0.0, math.sin(half))
