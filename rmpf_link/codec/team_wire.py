"""Team message wire format, version 2: one member's state, bytes in and out (no I/O).

Little-endian, fixed 80-byte part, then an optional HMAC-SHA256 tag (32 bytes over every byte
before it) when flag bit 1 is set. Layout and rules: ``docs/team.md``, "Wire format".

    offset size field
    0      4    magic b"RMPT"
    4      1    version (2)
    5      1    member index
    6      1    members (the team's size as the sender knows it)
    7      1    flags: bit 0 engaged (streaming to its vehicle), bit 1 tag present
    8      4    seq (u32, +1 per message of this sender)
    12     8    t_unix_s (f64, the sender's clock when gamma was taken)
    20     8    gamma (f64, path parameter)
    28     8    gamma_dot (f64, the rate to extrapolate gamma with: the sender's gamma_dot low-passed over 1 s)
    36     24   position in the target frame (3 x f64: the vehicle relative to the target, forward,
                right, down, metres; every member estimates the same target, so no two vehicles'
                EKF origins need to agree)
    60     8    ||e_v|| (f64)
    68     8    |e_i|, its spacing error (T-1) (f64, gamma units)
    76     4    its escape circle's centre less its position, in the target frame (2 x f16,
                metres: forward, right; 0 for a vehicle that stops; docs/team.md, "Separation")

Decoding checks structure (magic, version, flags, length), then the tag (when a key is given),
then every value, and raises only :class:`~rmpf_link.codec.wire.DecodeError` subclasses (the
target format's). Ordering, age and replay checks belong to the receiver
(:mod:`rmpf_link.guidance.team`).
"""

from __future__ import annotations

import hmac
import math
import struct
from dataclasses import dataclass

from rmpf_link.codec.wire import (
    KEY_BYTES,
    T_MAX_UNIX_S,
    BadFlags,
    BadMagic,
    BadTag,
    BadVersion,
    NonFinite,
    OutOfRange,
    TrailingBytes,
    Truncated,
)

MAGIC = b"RMPT"
VERSION = 2  # 2: the position is in the target frame (1: NED about the sender's EKF origin)
FLAG_ENGAGED = 0x01
FLAG_TAG = 0x02
KNOWN_FLAGS = FLAG_ENGAGED | FLAG_TAG
_FIXED = struct.Struct("<4sBBBBIddd3ddd2e")
FIXED_BYTES = _FIXED.size  # 80
TAG_BYTES = 32
GAMMA_LIMIT = 1.0e9
POS_LIMIT_M = 1.0e7
RATE_LIMIT = 1.0e3


@dataclass(frozen=True, slots=True)
class TeamMessage:
    """One member's state as it publishes it (module docstring for the fields)."""

    index: int
    members: int
    seq: int
    t_unix_s: float
    gamma: float
    gamma_dot: float
    pos_target_m: tuple[float, float, float]  # the vehicle in the target frame (forward, right, down), metres
    e_norm_m: float
    spacing_error_m: float
    engaged: bool
    escape_offset_m: tuple[float, float] = (0.0, 0.0)  # its escape circle's centre less its position (target frame), metres


def encode(m: TeamMessage, key: bytes | None = None) -> bytes:
    """The message's bytes, tagged when ``key`` (32 bytes) is given."""
    flags = (FLAG_ENGAGED if m.engaged else 0) | (FLAG_TAG if key is not None else 0)
    body = _FIXED.pack(
        MAGIC, VERSION, m.index, m.members, flags, m.seq & 0xFFFFFFFF, m.t_unix_s, m.gamma, m.gamma_dot,
        *m.pos_target_m, m.e_norm_m, m.spacing_error_m, *m.escape_offset_m,
    )  # fmt: skip
    if key is None:
        return body
    _check_key(key)
    return body + hmac.new(key, body, "sha256").digest()


def decode(data: bytes, key: bytes | None = None) -> TeamMessage:
    """A :class:`TeamMessage` from ``data``; with ``key``, the tag must be there and match."""
    if len(data) < FIXED_BYTES:
        raise Truncated(f"{len(data)} bytes, a team message has at least {FIXED_BYTES}")
    magic, version, index, members, flags, seq, t, gamma, gamma_dot, pn, pe, pd, e_norm, spacing, of, orr = _FIXED.unpack_from(data)
    if magic != MAGIC:
        raise BadMagic(f"magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise BadVersion(f"version {version}, this decoder speaks {VERSION}")
    if flags & ~KNOWN_FLAGS:
        raise BadFlags(f"unknown flag bits 0x{flags & ~KNOWN_FLAGS:02x}")
    expected = FIXED_BYTES + (TAG_BYTES if flags & FLAG_TAG else 0)
    if len(data) < expected:
        raise Truncated(f"{len(data)} bytes, flags 0x{flags:02x} need {expected}")
    if len(data) > expected:
        raise TrailingBytes(f"{len(data)} bytes, flags 0x{flags:02x} need {expected}")
    if key is not None:
        _check_key(key)
        if not flags & FLAG_TAG:
            raise BadTag("no tag, and a key is configured")
        if not hmac.compare_digest(hmac.new(key, data[:FIXED_BYTES], "sha256").digest(), data[FIXED_BYTES:]):
            raise BadTag("the tag does not match")
    values = (t, gamma, gamma_dot, pn, pe, pd, e_norm, spacing, of, orr)
    if not all(math.isfinite(x) for x in values):
        raise NonFinite("a field is NaN or infinite")
    if not 0 <= index < members:
        raise OutOfRange(f"member {index} of a team of {members}")
    if not 0.0 < t <= T_MAX_UNIX_S:
        raise OutOfRange(f"t_unix_s {t}")
    if abs(gamma) > GAMMA_LIMIT or abs(gamma_dot) > RATE_LIMIT or e_norm < 0.0 or spacing < 0.0:
        raise OutOfRange("gamma, gamma_dot, ||e_v|| or the spacing error out of range")
    if max(abs(pn), abs(pe), abs(pd)) > POS_LIMIT_M:
        raise OutOfRange("position out of range")
    return TeamMessage(index, members, seq, t, gamma, gamma_dot, (pn, pe, pd), e_norm, spacing, bool(flags & FLAG_ENGAGED), (of, orr))


def _check_key(key: bytes) -> None:
    if len(key) != KEY_BYTES:
        raise ValueError(f"an HMAC key has {KEY_BYTES} bytes, got {len(key)}")
