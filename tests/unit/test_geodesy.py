"""WGS84 <-> ECEF <-> NED: closed-form values and round trips; yaw <-> quaternion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.model.geodesy import (
    WGS84_A_M,
    WGS84_B_M,
    WGS84_E2,
    GeoOrigin,
    ecef_to_geodetic,
    ecef_to_ned_rotation,
    geodetic_to_ecef,
    ned_to_wgs84,
    quaternion_from_yaw,
    wgs84_to_ned,
    yaw_from_quaternion,
)
from rmpf_link.model.geometry import euler_from_rot3, rot3_from_euler


def finite(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


origins = st.builds(GeoOrigin, finite(-89.9, 89.9), finite(-180.0, 180.0), finite(-500.0, 5000.0))


def meridian_radius_m(lat_deg: float) -> float:
    s = math.sin(math.radians(lat_deg))
    return WGS84_A_M * (1 - WGS84_E2) / (1 - WGS84_E2 * s * s) ** 1.5


def prime_vertical_radius_m(lat_deg: float) -> float:
    s = math.sin(math.radians(lat_deg))
    return WGS84_A_M / math.sqrt(1 - WGS84_E2 * s * s)


def test_ecef_known_points() -> None:
    np.testing.assert_allclose(geodetic_to_ecef(0.0, 0.0, 0.0), [WGS84_A_M, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(geodetic_to_ecef(0.0, 90.0, 10.0), [0.0, WGS84_A_M + 10.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(geodetic_to_ecef(90.0, 0.0, 0.0), [0.0, 0.0, WGS84_B_M], atol=1e-8)
    np.testing.assert_allclose(geodetic_to_ecef(-90.0, 45.0, 100.0), [0.0, 0.0, -WGS84_B_M - 100.0], atol=1e-8)
    assert WGS84_B_M == pytest.approx(6356752.314245, abs=1e-6)


@pytest.mark.parametrize("point", [(90.0, 0.0, 0.0), (-90.0, 0.0, 1000.0), (0.0, 180.0, -50.0)])
def test_ecef_round_trip_at_poles_and_antimeridian(point) -> None:
    lat, lon, alt = ecef_to_geodetic(geodetic_to_ecef(*point))
    assert lat == pytest.approx(point[0], abs=1e-12)
    assert alt == pytest.approx(point[2], abs=1e-6)
    if abs(point[0]) < 90.0:
        assert abs(lon) == pytest.approx(abs(point[1]), abs=1e-12)


@pytest.mark.parametrize("lat0", [0.0, 45.0, 60.0, -38.7])
def test_small_offsets_match_radii_of_curvature(lat0: float) -> None:
    origin = GeoOrigin(lat0, -9.0, 20.0)
    north = wgs84_to_ned(lat0 + 1e-5, -9.0, 20.0, origin)
    assert north[0] == pytest.approx((meridian_radius_m(lat0) + 20.0) * math.radians(1e-5), rel=1e-6)
    assert abs(north[1]) < 1e-9 and abs(north[2]) < 1e-6
    east = wgs84_to_ned(lat0, -9.0 + 1e-5, 20.0, origin)
    expected = (prime_vertical_radius_m(lat0) + 20.0) * math.cos(math.radians(lat0)) * math.radians(1e-5)
    assert east[1] == pytest.approx(expected, rel=1e-6)
    up = wgs84_to_ned(lat0, -9.0, 30.0, origin)
    np.testing.assert_allclose(up, [0.0, 0.0, -10.0], atol=1e-9)


def test_one_hundred_thousandth_degree_latitude_is_about_1_1_m() -> None:
    origin = GeoOrigin(38.7, -9.1, 0.0)
    assert wgs84_to_ned(38.70001, -9.1, 0.0, origin)[0] == pytest.approx(1.1100, abs=0.002)
    assert float(np.linalg.norm(wgs84_to_ned(38.7, -9.1, 0.0, origin))) == 0.0


def test_earth_curvature_appears_as_down() -> None:
    origin = GeoOrigin(0.0, 0.0, 0.0)
    ned = wgs84_to_ned(0.0, math.degrees(10_000.0 / WGS84_A_M), 0.0, origin)  # 10 km east on the equator
    # Chord of a circle of radius a: east = a sin(t), down = a (1 - cos(t)), t = s / a.
    t = 10_000.0 / WGS84_A_M
    np.testing.assert_allclose(ned, [0.0, WGS84_A_M * math.sin(t), WGS84_A_M * (1 - math.cos(t))], atol=1e-7)


def test_rotation_is_orthonormal_and_down_points_at_geodetic_normal() -> None:
    r = ecef_to_ned_rotation(38.7, -9.1)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(r) == pytest.approx(1.0)
    up_ecef = geodetic_to_ecef(38.7, -9.1, 1.0) - geodetic_to_ecef(38.7, -9.1, 0.0)
    np.testing.assert_allclose(r @ up_ecef, [0.0, 0.0, -1.0], atol=1e-9)


@settings(max_examples=300, deadline=None)
@given(
    origin=origins,
    ned=st.tuples(finite(-1e4, 1e4), finite(-1e4, 1e4), finite(-1e3, 1e3)),
)
def test_ned_round_trip_within_a_millimetre_over_10_km(origin: GeoOrigin, ned) -> None:
    lat, lon, alt = ned_to_wgs84(ned, origin)
    back = wgs84_to_ned(lat, lon, alt, origin)
    assert float(np.max(np.abs(back - np.array(ned)))) < 1e-3
    assert float(np.max(np.abs(back - np.array(ned)))) < 1e-6  # in fact far better


@settings(max_examples=300, deadline=None)
@given(origin=origins, dlat=finite(-0.09, 0.09), dlon=finite(-0.09, 0.09), alt=finite(-100.0, 1000.0))
def test_wgs84_round_trip(origin: GeoOrigin, dlat: float, dlon: float, alt: float) -> None:
    lat = origin.lat_deg + dlat
    lon = ((origin.lon_deg + dlon + 180.0) % 360.0) - 180.0
    lat = max(-90.0, min(90.0, lat))
    lat2, lon2, alt2 = ned_to_wgs84(wgs84_to_ned(lat, lon, alt, origin), origin)
    assert lat2 == pytest.approx(lat, abs=1e-11)
    assert (lon2 - lon + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9)
    assert alt2 == pytest.approx(alt, abs=1e-6)


@settings(max_examples=300, deadline=None)
@given(lat=finite(-90.0, 90.0), lon=finite(-180.0, 180.0), alt=finite(-1e4, 1e5))
def test_ecef_round_trip_everywhere(lat: float, lon: float, alt: float) -> None:
    lat2, lon2, alt2 = ecef_to_geodetic(geodetic_to_ecef(lat, lon, alt))
    assert lat2 == pytest.approx(lat, abs=1e-11)
    assert alt2 == pytest.approx(alt, abs=1e-6)
    if abs(lat) < 89.999:
        assert (lon2 - lon + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9)


def test_origin_validation() -> None:
    for bad in [(91.0, 0.0, 0.0), (0.0, 181.0, 0.0), (0.0, 0.0, float("nan")), (float("nan"), 0.0, 0.0)]:
        with pytest.raises(ValueError):
            GeoOrigin(*bad)
    with pytest.raises(ValueError, match="lat_deg"):
        wgs84_to_ned(-95.0, 0.0, 0.0, GeoOrigin(0.0, 0.0))


# ----------------------------------------------------------------------------- quaternions


def rot_from_quaternion(q) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_quaternion_from_yaw_known_values() -> None:
    assert quaternion_from_yaw(0.0) == (1.0, 0.0, 0.0, 0.0)
    q = quaternion_from_yaw(math.pi / 2)  # heading east: body x maps to NED east
    np.testing.assert_allclose(q, [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)], atol=1e-15)
    np.testing.assert_allclose(rot_from_quaternion(q) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    assert yaw_from_quaternion(q) == pytest.approx(math.pi / 2)


@given(yaw=finite(-math.pi, math.pi))
def test_yaw_round_trip(yaw: float) -> None:
    q = quaternion_from_yaw(yaw)
    assert sum(v * v for v in q) == pytest.approx(1.0)
    got = yaw_from_quaternion(q)
    assert math.remainder(got - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert -math.pi <= got <= math.pi


def quaternion_multiply(a, b) -> tuple[float, float, float, float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@given(
    roll=finite(-3.1, 3.1),
    pitch=finite(-1.5, 1.5),
    yaw=finite(-3.1, 3.1),
    scale=finite(0.01, 100.0),
    sign=st.sampled_from([1.0, -1.0]),
)
def test_yaw_of_general_attitude_matches_zyx_euler(roll, pitch, yaw, scale, sign) -> None:
    # q = q_z(yaw) q_y(pitch) q_x(roll): the ZYX attitude, any norm and sign.
    q_yaw = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    q_pitch = (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)
    q_roll = (math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0)
    q = [sign * scale * v for v in quaternion_multiply(quaternion_multiply(q_yaw, q_pitch), q_roll)]
    r = rot3_from_euler(roll, pitch, yaw)
    np.testing.assert_allclose(rot_from_quaternion(q), r, atol=1e-12)
    got = yaw_from_quaternion(q)
    assert math.remainder(got - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    assert math.remainder(got - euler_from_rot3(r)[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0, 0.0), (float("nan"), 0.0, 0.0, 1.0), (float("inf"), 0, 0, 0)])
def test_bad_quaternion_refused(q) -> None:
    with pytest.raises(ValueError, match="quaternion"):
        yaw_from_quaternion(q)
