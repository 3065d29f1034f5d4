"""The viewer's frames: ids, the NED -> ENU rotation, attitude quaternions, fix covariances (pure).

Frame tree (docs/viewing.md, "Frames"): ``map`` is the root, ENU (x east, y north, z up), as
Foxglove's 3D and Map panels expect; ``world`` is the daemon's local NED frame at the
autopilot's EKF origin, a child of ``map`` rotated by :data:`Q_MAP_FROM_WORLD`; ``target``
(the target estimate: position, heading) and ``vehicle`` (the autopilot's position and
heading) are children of ``world``, as are ``p_d`` (the desired point, translated only) and
``vehicle_law`` (the law's body frame, roll, pitch and heading, when the record carries
``law_frame``). Body frames are x forward, y right, z down.

Quaternions are (x, y, z, w), Foxglove's order; a child frame's rotation maps child
coordinates into its parent's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from rmpf_link.model.geodesy import GeoOrigin, ecef_to_geodetic

FRAME_MAP = "map"
FRAME_WORLD = "world"
FRAME_TARGET = "target"
FRAME_VEHICLE = "vehicle"
FRAME_LAW = "vehicle_law"
FRAME_DESIRED = "p_d"  # the desired point p_d (a translation of world, no rotation)

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]

_H = math.sqrt(0.5)
# NED -> ENU: (n, e, d) -> (e, n, -d), the half turn about (1, 1, 0)/sqrt(2)
Q_MAP_FROM_WORLD: Quat = (_H, _H, 0.0, 0.0)


def vec3(v: Sequence[float | None] | None) -> Vec3 | None:
    """A 2- or 3-vector as (x, y, z), z = 0 for a planar one; None if absent, short or not finite."""
    try:
        n = len(v)  # type: ignore[arg-type]
        x, y = float(v[0]), float(v[1])  # type: ignore[index, arg-type]
        z = float(v[2]) if n > 2 else 0.0  # type: ignore[index, arg-type]
    except (TypeError, ValueError, IndexError):  # None, a missing or null component
        return None
    if x - x == 0.0 and y - y == 0.0 and z - z == 0.0:  # x - x is nan for nan and +-inf
        return (x, y, z)
    return None


def quat_zyx(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """The body -> NED rotation R = Rz(yaw) Ry(pitch) Rx(roll) as a unit quaternion (x, y, z, w)."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def quat_yaw(yaw_rad: float) -> Quat:
    """A rotation by ``yaw_rad`` about z (down in NED: clockwise seen from above, as a heading)."""
    return (0.0, 0.0, math.sin(0.5 * yaw_rad), math.cos(0.5 * yaw_rad))


def cov_enu_from_ned_diag(cov_diag: Sequence[float | None] | None) -> tuple[float, ...] | None:
    """The 3x3 ENU position covariance (row-major, m^2) LocationFix expects, from a NED state diagonal.

    ``cov_diag`` is the estimator's covariance diagonal, north and east variances first (the
    state order of every estimator here). The filters are planar: the vertical variance is 0 (not
    estimated). None when the first two entries are missing or not finite.
    """
    if cov_diag is None or len(cov_diag) < 2 or cov_diag[0] is None or cov_diag[1] is None:
        return None
    var_n, var_e = float(cov_diag[0]), float(cov_diag[1])
    if not (math.isfinite(var_n) and math.isfinite(var_e)):
        return None
    return (var_e, 0.0, 0.0, 0.0, var_n, 0.0, 0.0, 0.0, 0.0)


class WgsProjector:
    """:func:`~rmpf_link.model.geodesy.ned_to_wgs84` about one origin, in plain floats.

    The same map (NED -> ECEF by the origin's rotation, then geodetic), with the rotation and the
    origin's ECEF position taken out of numpy once: at 10 Hz each call runs on cold caches, where
    the three small numpy operations cost ~30 us.
    """

    def __init__(self, origin: GeoOrigin) -> None:
        self.origin = origin
        self._r = [[float(x) for x in row] for row in origin.ecef_to_ned]
        self._e = [float(x) for x in origin.ecef_m]

    def __call__(self, p: Vec3) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m) of a NED position ``p`` (m): ECEF = origin + R^T p."""
        n, e, d = p
        (a, b, c), (f, g, h), (i, j, k) = self._r
        x0, y0, z0 = self._e
        return ecef_to_geodetic((x0 + a * n + f * e + i * d, y0 + b * n + g * e + j * d, z0 + c * n + h * e + k * d))
