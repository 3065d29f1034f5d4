"""Target sample wire format, version 1: bytes in, :class:`TargetSample` out (no I/O).

Little-endian, fixed 56-byte part, then optional blocks in this order, each present
when its flag bit is set: velocity NED (3 x f64), covariance (10 x f64), HMAC-SHA256
tag (32 bytes over every byte before it). Layout and rules: ``docs/wire-format.md``.

Decoding checks structure (magic, version, flags, frame, exact length), then the tag
(when a key is given), then every value; it raises only :class:`DecodeError`
subclasses. Replay and ordering checks (sequence, time) belong to the receiver.
"""

from __future__ import annotations

import hmac
import math
import operator
import struct
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

MAGIC = b"RMPF"
VERSION = 1

FLAG_VELOCITY = 0x0001
FLAG_COVARIANCE = 0x0002
FLAG_TAG = 0x0004
KNOWN_FLAGS = FLAG_VELOCITY | FLAG_COVARIANCE | FLAG_TAG

FRAME_NED = "ned"
FRAME_WGS84 = "wgs84"
_FRAME_BY_CODE = (FRAME_NED, FRAME_WGS84)
_CODE_BY_FRAME = {FRAME_NED: 0, FRAME_WGS84: 1}

_FIXED = struct.Struct("<4sBBHIId3dd")  # magic, version, frame, flags, source_id, seq, t, pos, heading
_VEL = struct.Struct("<3d")
_COV = struct.Struct("<10d")
TAG_BYTES = 32
KEY_BYTES = 32
FIXED_BYTES = _FIXED.size  # 56
MAX_SAMPLE_BYTES = FIXED_BYTES + _VEL.size + _COV.size + TAG_BYTES  # 192

# Bytes covered by the tag (everything before it), indexed by flags & 3.
_SIGNED_BYTES = tuple(
    FIXED_BYTES + (_VEL.size if f & FLAG_VELOCITY else 0) + (_COV.size if f & FLAG_COVARIANCE else 0)
    for f in range(4)
)

# Limits (see docs/wire-format.md).
T_MAX_UNIX_S = 4102444800.0  # 2100-01-01T00:00:00Z
NED_LIMIT_M = 1.0e7
ALT_LIMIT_M = 1.0e5
HEADING_LIMIT_RAD = 2.0 * math.pi + 1e-9
SPEED_LIMIT_M_S = 1000.0
VARIANCE_LIMIT = 1.0e14  # m^2 or rad^2
U32_MAX = 0xFFFFFFFF

# Covariance of [N, E, D, heading]: upper triangle, row-major.
COV_INDEX = ((0, 0), (0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))
_COV_DIAG = (0, 4, 7, 9)
_COV_NAMES = ("N", "E", "D", "heading")
_COV_OFF_DIAG = tuple((k, i, j) for k, (i, j) in enumerate(COV_INDEX) if i != j)
_CS_REL_TOL = 1e-9  # slack on |c_ij| <= sqrt(c_ii c_jj) for rounding


class DecodeError(ValueError):
    """Base of every error :func:`decode_sample` raises for bad input bytes."""


class Truncated(DecodeError):
    """Fewer bytes than the header and flags require."""


class TrailingBytes(DecodeError):
    """More bytes than the header and flags require."""


class BadMagic(DecodeError):
    """The first four bytes are not ``b"RMPF"``."""


class BadVersion(DecodeError):
    """A version this decoder does not speak."""


class BadFlags(DecodeError):
    """Unknown flag bits are set."""


class BadFrame(DecodeError):
    """Unknown frame code."""


class NonFinite(DecodeError):
    """A NaN or infinity in a float field."""


class OutOfRange(DecodeError):
    """A finite value outside its allowed range."""


class BadTag(DecodeError):
    """A key was given and the HMAC tag is missing or does not match."""


@dataclass(frozen=True, slots=True)
class TargetSample:
    """One target pose sample.

    ``pos``: frame ``"ned"``: (north_m, east_m, down_m) in the receiver's local NED frame;
    frame ``"wgs84"``: (lat_deg, lon_deg, alt_m) with ``alt_m`` above the WGS84 ellipsoid.
    ``heading_rad``: from north, positive clockwise seen from above, in [-2 pi, 2 pi].
    ``vel_ned_m_s``: (v_north, v_east, v_down) or None. ``cov``: covariance of
    [N m, E m, D m, heading rad] as the 10-entry upper triangle in :data:`COV_INDEX` order, or None.
    """

    seq: int
    t_unix_s: float
    frame: Literal["ned", "wgs84"]
    pos: tuple[float, float, float]
    heading_rad: float
    vel_ned_m_s: tuple[float, float, float] | None = None
    cov: tuple[float, ...] | None = None
    source_id: int = 0


def cov_to_matrix(cov: tuple[float, ...]) -> NDArray[np.float64]:
    """The symmetric 4x4 covariance of [N, E, D, heading] from its wire upper triangle."""
    m = np.empty((4, 4))
    for value, (i, j) in zip(cov, COV_INDEX, strict=True):
        m[i, j] = m[j, i] = value
    return m


def cov_from_matrix(matrix: NDArray[np.float64]) -> tuple[float, ...]:
    """The wire upper triangle of a 4x4 covariance of [N, E, D, heading] (symmetrised)."""
    m = np.asarray(matrix, dtype=float)
    if m.shape != (4, 4):
        raise ValueError(f"covariance must be 4x4, got shape {m.shape}")
    return tuple(float(0.5 * (m[i, j] + m[j, i])) for i, j in COV_INDEX)


# ----------------------------------------------------------------------------- validation


def _bad(name: str, value: float, allowed: str) -> tuple[bool, str]:
    """(is_non_finite, message) for a rejected value."""
    return (not math.isfinite(value), f"{name} = {value!r}: {allowed}")


def _problem(
    frame: str,
    t_unix_s: float,
    pos: tuple[float, float, float],
    heading_rad: float,
    vel: tuple[float, float, float] | None,
    cov: tuple[float, ...] | None,
) -> tuple[bool, str] | None:
    """None if all values are valid, else (is_non_finite, message). Comparisons reject NaN too."""
    if not 0.0 < t_unix_s <= T_MAX_UNIX_S:
        return _bad("t_unix_s", t_unix_s, f"expected 0 < t <= {T_MAX_UNIX_S}")
    a, b, c = pos
    if frame == FRAME_NED:
        for name, v in (("pos.north_m", a), ("pos.east_m", b), ("pos.down_m", c)):
            if not -NED_LIMIT_M <= v <= NED_LIMIT_M:
                return _bad(name, v, f"expected |value| <= {NED_LIMIT_M} m")
    else:
        if not -90.0 <= a <= 90.0:
            return _bad("pos.lat_deg", a, "expected -90 <= lat <= 90")
        if not -180.0 <= b <= 180.0:
            return _bad("pos.lon_deg", b, "expected -180 <= lon <= 180")
        if not -ALT_LIMIT_M <= c <= ALT_LIMIT_M:
            return _bad("pos.alt_m", c, f"expected |alt| <= {ALT_LIMIT_M} m")
    if not -HEADING_LIMIT_RAD <= heading_rad <= HEADING_LIMIT_RAD:
        return _bad("heading_rad", heading_rad, "expected |heading| <= 2 pi")
    if vel is not None:
        vn, ve, vd = vel
        if not vn * vn + ve * ve + vd * vd <= SPEED_LIMIT_M_S * SPEED_LIMIT_M_S:
            for name, v in (("vel_ned_m_s.north", vn), ("vel_ned_m_s.east", ve), ("vel_ned_m_s.down", vd)):
                if not math.isfinite(v):
                    return _bad(name, v, "expected a finite speed")
            speed = math.hypot(vn, ve, vd)
            return (False, f"|vel_ned_m_s| = {speed!r}: expected speed <= {SPEED_LIMIT_M_S} m/s")
    if cov is not None:
        return _cov_problem(cov)
    return None


def _cov_problem(cov: tuple[float, ...]) -> tuple[bool, str] | None:
    """Variances in [0, VARIANCE_LIMIT] and |c_ij| <= sqrt(c_ii c_jj) (necessary for PSD)."""
    nn, ne, nd, nh, ee, ed, eh, dd, dh, hh = cov
    lim = VARIANCE_LIMIT
    if 0.0 <= nn <= lim and 0.0 <= ee <= lim and 0.0 <= dd <= lim and 0.0 <= hh <= lim:
        sn, se, sd, sh = math.sqrt(nn), math.sqrt(ee), math.sqrt(dd), math.sqrt(hh)
        tol = 1.0 + _CS_REL_TOL
        if (
            abs(ne) <= sn * se * tol + 1e-300
            and abs(nd) <= sn * sd * tol + 1e-300
            and abs(nh) <= sn * sh * tol + 1e-300
            and abs(ed) <= se * sd * tol + 1e-300
            and abs(eh) <= se * sh * tol + 1e-300
            and abs(dh) <= sd * sh * tol + 1e-300
        ):
            return None
    return _cov_diagnose(cov)


def _cov_diagnose(cov: tuple[float, ...]) -> tuple[bool, str] | None:
    """The first problem in a covariance, checked entry by entry (slow path of :func:`_cov_problem`)."""
    for k, v in enumerate(cov):
        if not math.isfinite(v):
            i, j = COV_INDEX[k]
            return _bad(f"cov[{_COV_NAMES[i]},{_COV_NAMES[j]}]", v, "expected a finite number")
    for k, name in zip(_COV_DIAG, _COV_NAMES):
        if not 0.0 <= cov[k] <= VARIANCE_LIMIT:
            return _bad(f"cov[{name},{name}]", cov[k], f"expected a variance in [0, {VARIANCE_LIMIT}]")
    sd = [math.sqrt(cov[k]) for k in _COV_DIAG]
    for k, i, j in _COV_OFF_DIAG:
        bound = sd[i] * sd[j]
        if not abs(cov[k]) <= bound * (1.0 + _CS_REL_TOL) + 1e-300:
            return _bad(
                f"cov[{_COV_NAMES[i]},{_COV_NAMES[j]}]",
                cov[k],
                f"expected |c_ij| <= sqrt(c_ii c_jj) = {bound!r} (not a covariance)",
            )
    return None


# ----------------------------------------------------------------------------- encode


def _u32(name: str, value: int) -> int:
    try:
        n = operator.index(value)
    except TypeError:
        n = -1
    if isinstance(value, bool) or not 0 <= n <= U32_MAX:
        raise ValueError(f"{name} = {value!r}: expected an integer in [0, {U32_MAX}]")
    return n


def _floats(name: str, values: object, n: int) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)  # type: ignore[attr-defined]
    if len(out) != n:
        raise ValueError(f"{name}: expected {n} values, got {len(out)}")
    return out


def _check_key(key: bytes) -> None:
    if not isinstance(key, (bytes, bytearray)) or len(key) != KEY_BYTES:
        raise ValueError(f"key must be {KEY_BYTES} bytes (see rmpf_link.codec.keys)")


def encode_sample(sample: TargetSample, key: bytes | None = None) -> bytes:
    """Encode ``sample``; with ``key`` (32 bytes) append an HMAC-SHA256 tag over all bytes before it.

    Raises ValueError for any value :func:`decode_sample` would reject.
    """
    frame_code = _CODE_BY_FRAME.get(sample.frame)
    if frame_code is None:
        raise ValueError(f"frame = {sample.frame!r}: expected 'ned' or 'wgs84'")
    seq = _u32("seq", sample.seq)
    source_id = _u32("source_id", sample.source_id)
    t = float(sample.t_unix_s)
    pos = _floats("pos", sample.pos, 3)
    heading = float(sample.heading_rad)
    vel = None if sample.vel_ned_m_s is None else _floats("vel_ned_m_s", sample.vel_ned_m_s, 3)
    cov = None if sample.cov is None else _floats("cov", sample.cov, len(COV_INDEX))
    problem = _problem(sample.frame, t, pos, heading, vel, cov)  # type: ignore[arg-type]
    if problem is not None:
        raise ValueError(problem[1])
    flags = (FLAG_VELOCITY if vel is not None else 0) | (FLAG_COVARIANCE if cov is not None else 0)
    if key is not None:
        _check_key(key)
        flags |= FLAG_TAG
    out = _FIXED.pack(MAGIC, VERSION, frame_code, flags, source_id, seq, t, *pos, heading)
    if vel is not None:
        out += _VEL.pack(*vel)
    if cov is not None:
        out += _COV.pack(*cov)
    if key is not None:
        out += hmac.digest(key, out, "sha256")
    return out


# ----------------------------------------------------------------------------- decode


def _check_header(magic: bytes, version: int, frame_code: int, flags: int) -> None:
    if magic != MAGIC:
        raise BadMagic(f"magic = {magic!r}: expected {MAGIC!r}")
    if version != VERSION:
        raise BadVersion(f"version = {version}: this decoder speaks version {VERSION}")
    if flags & ~KNOWN_FLAGS:
        raise BadFlags(f"flags = 0x{flags:04x}: unknown bits 0x{flags & ~KNOWN_FLAGS:04x}")
    if frame_code >= len(_FRAME_BY_CODE):
        raise BadFrame(f"frame = {frame_code}: expected 0 (ned) or 1 (wgs84)")


def _raise_short(data: bytes) -> None:
    n = len(data)
    if n < 8:
        if bytes(data[:4]) != MAGIC[:n]:
            raise BadMagic(f"magic = {bytes(data[:4])!r}: expected {MAGIC!r}")
        raise Truncated(f"sample is {n} bytes: the header alone is 8")
    magic, version, frame_code, flags = struct.unpack_from("<4sBBH", data)
    _check_header(magic, version, frame_code, flags)
    raise Truncated(f"sample is {n} bytes: flags 0x{flags:04x} need {_expected_bytes(flags)}")


def _expected_bytes(flags: int) -> int:
    return _SIGNED_BYTES[flags & 3] + (TAG_BYTES if flags & FLAG_TAG else 0)


def decode_sample(data: bytes, key: bytes | None = None) -> TargetSample:
    """Decode and validate one sample (``data`` is bytes-like).

    With ``key`` a tag is required and must match (else :class:`BadTag`); without a key a tag,
    if present, is not checked. Raises only :class:`DecodeError` subclasses for bad bytes.
    """
    if key is not None:
        _check_key(key)
    n = len(data)
    if n < FIXED_BYTES:
        _raise_short(data)
    magic, version, frame_code, flags, source_id, seq, t, a, b, c, heading = _FIXED.unpack_from(data)
    if magic != MAGIC or version != VERSION or flags & ~KNOWN_FLAGS or frame_code > 1:
        _check_header(magic, version, frame_code, flags)
    signed = _SIGNED_BYTES[flags & 3]
    expected = signed + TAG_BYTES if flags & FLAG_TAG else signed
    if n != expected:
        cls = Truncated if n < expected else TrailingBytes
        raise cls(f"sample is {n} bytes: flags 0x{flags:04x} need exactly {expected}")
    if key is not None:
        if not flags & FLAG_TAG:
            raise BadTag("tag missing: a key is configured, so samples must be signed")
        if not hmac.compare_digest(hmac.digest(key, data[:signed], "sha256"), data[signed:]):
            raise BadTag("tag does not match: wrong key or altered bytes")
    vel = _VEL.unpack_from(data, FIXED_BYTES) if flags & FLAG_VELOCITY else None
    cov = _COV.unpack_from(data, signed - _COV.size) if flags & FLAG_COVARIANCE else None
    frame = _FRAME_BY_CODE[frame_code]
    pos = (a, b, c)
    problem = _problem(frame, t, pos, heading, vel, cov)
    if problem is not None:
        raise (NonFinite if problem[0] else OutOfRange)(problem[1])
    return TargetSample(seq, t, frame, pos, heading, vel, cov, source_id)  # type: ignore[arg-type]
