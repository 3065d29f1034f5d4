"""Target sample wire format: layout, round trips, validation, HMAC, and fuzzing (only DecodeError)."""

from __future__ import annotations

import hashlib
import hmac
import math
import random
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.codec import wire
from rmpf_link.codec.wire import (
    COV_INDEX,
    FIXED_BYTES,
    FLAG_COVARIANCE,
    FLAG_TAG,
    FLAG_VELOCITY,
    MAX_SAMPLE_BYTES,
    T_MAX_UNIX_S,
    BadFlags,
    BadFrame,
    BadMagic,
    BadTag,
    BadVersion,
    DecodeError,
    NonFinite,
    OutOfRange,
    TargetSample,
    TrailingBytes,
    Truncated,
    cov_from_matrix,
    cov_to_matrix,
    decode_sample,
    encode_sample,
)

KEY = hashlib.sha256(b"correct horse battery staple").digest()
OTHER_KEY = hashlib.sha256(b"another passphrase").digest()
TWO_PI = 2.0 * math.pi


def finite(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def covariances(draw: st.DrawFn) -> tuple[float, ...]:
    """Valid wire covariances: variances >= 0 and correlations in [-1, 1]."""
    sd = [math.sqrt(draw(finite(0.0, 1e6))) for _ in range(4)]
    return tuple(
        sd[i] * sd[i] if i == j else draw(finite(-1.0, 1.0)) * sd[i] * sd[j] for i, j in COV_INDEX
    )


@st.composite
def samples(draw: st.DrawFn) -> TargetSample:
    frame = draw(st.sampled_from(["ned", "wgs84"]))
    if frame == "ned":
        pos = draw(st.tuples(finite(-1e7, 1e7), finite(-1e7, 1e7), finite(-1e7, 1e7)))
    else:
        pos = draw(st.tuples(finite(-90.0, 90.0), finite(-180.0, 180.0), finite(-1e5, 1e5)))
    vel = draw(st.none() | st.tuples(*[finite(-577.0, 577.0)] * 3))
    return TargetSample(
        seq=draw(st.integers(0, 2**32 - 1)),
        t_unix_s=draw(st.floats(0.0, T_MAX_UNIX_S, exclude_min=True)),
        frame=frame,
        pos=pos,
        heading_rad=draw(finite(-TWO_PI, TWO_PI)),
        vel_ned_m_s=vel,
        cov=draw(st.none() | covariances()),
        source_id=draw(st.integers(0, 2**32 - 1)),
    )


def random_sample(rng: random.Random) -> TargetSample:
    """A valid sample for seeding the mutation fuzzers (no hypothesis: fast and deterministic)."""
    cov = None
    if rng.random() < 0.5:
        sd = [rng.uniform(0.0, 10.0) for _ in range(4)]
        cov = tuple(sd[i] ** 2 if i == j else rng.uniform(-1, 1) * sd[i] * sd[j] for i, j in COV_INDEX)
    vel = tuple(rng.uniform(-20, 20) for _ in range(3)) if rng.random() < 0.5 else None
    if rng.random() < 0.5:
        frame, pos = "ned", tuple(rng.uniform(-5e3, 5e3) for _ in range(3))
    else:
        frame, pos = "wgs84", (rng.uniform(-90, 90), rng.uniform(-180, 180), rng.uniform(-100, 100))
    return TargetSample(
        seq=rng.randrange(2**32),
        t_unix_s=rng.uniform(1.6e9, 1.8e9),
        frame=frame,
        pos=pos,
        heading_rad=rng.uniform(-math.pi, math.pi),
        vel_ned_m_s=vel,
        cov=cov,
        source_id=rng.randrange(4),
    )


BASE = TargetSample(
    seq=42,
    t_unix_s=1.7e9,
    frame="ned",
    pos=(10.0, -20.0, 0.5),
    heading_rad=1.25,
    vel_ned_m_s=(1.0, 2.0, 0.0),
    cov=(4.0, 0.5, 0.0, 0.01, 9.0, 0.0, 0.0, 1.0, 0.0, 0.04),
    source_id=7,
)


def with_(sample: TargetSample, **changes: object) -> TargetSample:
    fields = {f: getattr(sample, f) for f in TargetSample.__dataclass_fields__}
    fields.update(changes)
    return TargetSample(**fields)  # type: ignore[arg-type]


def put(data: bytes, offset: int, fmt: str, *values: object) -> bytes:
    b = bytearray(data)
    struct.pack_into(fmt, b, offset, *values)
    return bytes(b)


# ----------------------------------------------------------------------------- layout and round trips


def test_layout_matches_documented_offsets() -> None:
    data = encode_sample(BASE, KEY)
    assert data[0:4] == b"RMPF"
    assert struct.unpack_from("<BBH", data, 4) == (1, 0, FLAG_VELOCITY | FLAG_COVARIANCE | FLAG_TAG)
    assert struct.unpack_from("<II", data, 8) == (7, 42)
    assert struct.unpack_from("<d3dd", data, 16) == (1.7e9, 10.0, -20.0, 0.5, 1.25)
    assert struct.unpack_from("<3d", data, 56) == (1.0, 2.0, 0.0)
    assert struct.unpack_from("<10d", data, 80) == BASE.cov
    assert data[160:] == hmac.new(KEY, data[:160], "sha256").digest()
    assert len(data) == MAX_SAMPLE_BYTES == 192
    wgs = encode_sample(with_(BASE, frame="wgs84", pos=(38.7, -9.1, 50.0)))
    assert wgs[5] == 1


@pytest.mark.parametrize(
    ("vel", "cov", "key", "size"),
    [
        (None, None, None, 56),
        ((1.0, 0.0, 0.0), None, None, 80),
        (None, BASE.cov, None, 136),
        ((1.0, 0.0, 0.0), BASE.cov, None, 160),
        (None, None, KEY, 88),
        (None, BASE.cov, KEY, 168),
    ],
)
def test_sizes_and_cov_offset(vel, cov, key, size) -> None:
    sample = with_(BASE, vel_ned_m_s=vel, cov=cov)
    data = encode_sample(sample, key)
    assert len(data) == size
    assert decode_sample(data, key) == sample
    if cov is not None:
        assert struct.unpack_from("<10d", data, FIXED_BYTES + (24 if vel else 0)) == cov


@settings(max_examples=300, deadline=None)
@given(sample=samples(), signed=st.booleans())
def test_round_trip_every_field(sample: TargetSample, signed: bool) -> None:
    key = KEY if signed else None
    data = encode_sample(sample, key)
    assert len(data) <= MAX_SAMPLE_BYTES
    assert decode_sample(data, key) == sample
    assert decode_sample(data) == sample  # a receiver without a key does not check the tag
    if not signed:
        assert encode_sample(decode_sample(data)) == data  # canonical


def test_accepts_bytes_like_inputs() -> None:
    data = encode_sample(BASE, KEY)
    assert decode_sample(bytearray(data), KEY) == BASE
    assert decode_sample(memoryview(data), KEY) == BASE


def test_limits_are_inclusive() -> None:
    for sample in [
        with_(BASE, frame="wgs84", pos=(90.0, -180.0, 1e5)),
        with_(BASE, frame="wgs84", pos=(-90.0, 180.0, -1e5)),
        with_(BASE, pos=(1e7, -1e7, 1e7), heading_rad=TWO_PI, vel_ned_m_s=(1000.0, 0.0, 0.0)),
        with_(BASE, heading_rad=-TWO_PI, t_unix_s=T_MAX_UNIX_S, seq=2**32 - 1, source_id=2**32 - 1),
        with_(BASE, cov=(1.0, 1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0, 0.0, 0.0)),  # rank-deficient: allowed
    ]:
        assert decode_sample(encode_sample(sample)) == sample


def test_cov_matrix_helpers() -> None:
    m = cov_to_matrix(BASE.cov)
    assert m.shape == (4, 4)
    np.testing.assert_array_equal(m, m.T)
    assert m[0, 1] == 0.5 and m[3, 3] == 0.04 and m[0, 3] == 0.01
    assert cov_from_matrix(m) == BASE.cov
    with pytest.raises(ValueError, match="4x4"):
        cov_from_matrix(np.eye(3))


# ----------------------------------------------------------------------------- crafted errors

GOOD = encode_sample(BASE)  # vel + cov, no tag: 160 bytes
NED_MIN = encode_sample(with_(BASE, vel_ned_m_s=None, cov=None))  # 56 bytes
WGS_MIN = encode_sample(with_(BASE, frame="wgs84", pos=(38.7, -9.1, 50.0), vel_ned_m_s=None, cov=None))
NAN, INF = float("nan"), float("inf")
COV_AT = 80


@pytest.mark.parametrize(
    ("data", "error", "words"),
    [
        (b"", Truncated, ["0 bytes"]),
        (b"RMP", Truncated, ["3 bytes"]),
        (b"XYZ", BadMagic, ["magic"]),
        (GOOD[:8], Truncated, ["8 bytes", "160"]),
        (GOOD[:55], Truncated, ["55 bytes"]),
        (GOOD[:159], Truncated, ["159 bytes", "160"]),
        (GOOD + b"\0", TrailingBytes, ["161 bytes", "160"]),
        (b"MPFR" + GOOD[4:], BadMagic, ["magic", "MPFR"]),
        (b"MPFR" + GOOD[4:20], BadMagic, ["magic"]),
        (put(GOOD, 4, "<B", 2), BadVersion, ["version = 2"]),
        (put(GOOD[:10], 4, "<B", 0), BadVersion, ["version = 0"]),
        (put(GOOD, 6, "<H", 0x0013), BadFlags, ["0x0013", "0x0010"]),
        (put(GOOD, 6, "<H", 0x8003), BadFlags, ["0x8000"]),
        (put(GOOD, 5, "<B", 2), BadFrame, ["frame = 2"]),
        (put(GOOD, 6, "<H", FLAG_VELOCITY), TrailingBytes, ["160 bytes", "80"]),
        (put(NED_MIN, 6, "<H", FLAG_TAG), Truncated, ["56 bytes", "88"]),
        (put(GOOD, 16, "<d", 0.0), OutOfRange, ["t_unix_s = 0.0"]),
        (put(GOOD, 16, "<d", -5.0), OutOfRange, ["t_unix_s = -5.0"]),
        (put(GOOD, 16, "<d", 1e12), OutOfRange, ["t_unix_s = 1000000000000.0"]),
        (put(GOOD, 16, "<d", NAN), NonFinite, ["t_unix_s = nan"]),
        (put(GOOD, 24, "<d", INF), NonFinite, ["pos.north_m = inf"]),
        (put(GOOD, 32, "<d", -2e7), OutOfRange, ["pos.east_m = -20000000.0"]),
        (put(GOOD, 40, "<d", NAN), NonFinite, ["pos.down_m = nan"]),
        (put(WGS_MIN, 24, "<d", 90.5), OutOfRange, ["pos.lat_deg = 90.5"]),
        (put(WGS_MIN, 32, "<d", -181.0), OutOfRange, ["pos.lon_deg = -181.0"]),
        (put(WGS_MIN, 40, "<d", 2e5), OutOfRange, ["pos.alt_m = 200000.0"]),
        (put(WGS_MIN, 24, "<d", -INF), NonFinite, ["pos.lat_deg = -inf"]),
        (put(GOOD, 48, "<d", 7.0), OutOfRange, ["heading_rad = 7.0"]),
        (put(GOOD, 48, "<d", NAN), NonFinite, ["heading_rad = nan"]),
        (put(GOOD, 56, "<3d", 800.0, 800.0, 0.0), OutOfRange, ["|vel_ned_m_s|", "1131"]),
        (put(GOOD, 56, "<3d", 1e300, 1e300, 1e300), OutOfRange, ["|vel_ned_m_s|"]),
        (put(GOOD, 64, "<d", NAN), NonFinite, ["vel_ned_m_s.east = nan"]),
        (put(GOOD, COV_AT + 8 * 4, "<d", -1.0), OutOfRange, ["cov[E,E] = -1.0"]),
        (put(GOOD, COV_AT + 8 * 9, "<d", 1e15), OutOfRange, ["cov[heading,heading]"]),
        (put(GOOD, COV_AT + 8 * 1, "<d", 6.5), OutOfRange, ["cov[N,E] = 6.5", "not a covariance"]),
        (put(GOOD, COV_AT + 8 * 3, "<d", INF), NonFinite, ["cov[N,heading] = inf"]),
    ],
)
def test_each_error_class_from_crafted_input(data: bytes, error: type, words: list[str]) -> None:
    with pytest.raises(error) as info:
        decode_sample(data)
    assert type(info.value) is error
    assert isinstance(info.value, DecodeError) and isinstance(info.value, ValueError)
    for word in words:
        assert word in str(info.value)


def test_error_hierarchy() -> None:
    for cls in (Truncated, TrailingBytes, BadMagic, BadVersion, BadFlags, BadFrame, NonFinite, OutOfRange, BadTag):
        assert issubclass(cls, DecodeError)
    assert issubclass(DecodeError, ValueError)


@pytest.mark.parametrize(
    ("sample", "words"),
    [
        (with_(BASE, pos=(NAN, 0.0, 0.0)), "pos.north_m = nan"),
        (with_(BASE, heading_rad=INF), "heading_rad = inf"),
        (with_(BASE, t_unix_s=0.0), "t_unix_s"),
        (with_(BASE, frame="wgs84", pos=(95.0, 0.0, 0.0)), "pos.lat_deg = 95.0"),
        (with_(BASE, frame="ecef"), "frame = 'ecef'"),
        (with_(BASE, seq=-1), "seq = -1"),
        (with_(BASE, seq=2**32), "seq"),
        (with_(BASE, source_id=1.5), "source_id"),
        (with_(BASE, seq=True), "seq"),
        (with_(BASE, pos=(1.0, 2.0)), "pos: expected 3 values"),
        (with_(BASE, vel_ned_m_s=(1.0, 2.0, 3.0, 4.0)), "vel_ned_m_s: expected 3"),
        (with_(BASE, vel_ned_m_s=(2000.0, 0.0, 0.0)), "|vel_ned_m_s| = 2000.0"),
        (with_(BASE, cov=(1.0,) * 9), "cov: expected 10"),
        (with_(BASE, cov=(-1.0, 0, 0, 0, 1, 0, 0, 1, 0, 1)), "cov[N,N] = -1.0"),
    ],
)
def test_encode_validates(sample: TargetSample, words: str) -> None:
    with pytest.raises(ValueError, match=None) as info:
        encode_sample(sample)
    assert words in str(info.value)


def test_encode_accepts_numpy_values() -> None:
    sample = with_(BASE, seq=np.uint32(5), pos=np.array([1.0, 2.0, 3.0]), heading_rad=np.float64(0.1))
    decoded = decode_sample(encode_sample(sample))
    assert decoded.seq == 5 and decoded.pos == (1.0, 2.0, 3.0) and decoded.heading_rad == 0.1


@pytest.mark.parametrize("bad_key", [b"", b"short", bytes(31), bytes(33), "x" * 32])
def test_key_must_be_32_bytes(bad_key) -> None:
    with pytest.raises(ValueError, match="32 bytes"):
        encode_sample(BASE, bad_key)
    with pytest.raises(ValueError, match="32 bytes"):
        decode_sample(encode_sample(BASE, KEY), bad_key)


# ----------------------------------------------------------------------------- HMAC


def test_hmac_wrong_key() -> None:
    with pytest.raises(BadTag, match="does not match"):
        decode_sample(encode_sample(BASE, KEY), OTHER_KEY)


def test_hmac_missing_tag_when_key_required() -> None:
    with pytest.raises(BadTag, match="missing"):
        decode_sample(encode_sample(BASE), KEY)


def test_hmac_tag_stripped_and_flag_cleared() -> None:
    signed = encode_sample(BASE, KEY)
    stripped = put(signed[:-32], 6, "<H", FLAG_VELOCITY | FLAG_COVARIANCE)
    assert decode_sample(stripped) == BASE
    with pytest.raises(BadTag):
        decode_sample(stripped, KEY)


def test_hmac_every_tampered_byte_rejected() -> None:
    signed = encode_sample(BASE, KEY)
    for i in range(len(signed)):
        for bit in (0x01, 0x80):
            b = bytearray(signed)
            b[i] ^= bit
            with pytest.raises(DecodeError) as info:
                decode_sample(bytes(b), KEY)
            if i >= 8:  # past the header, structure is intact: only the tag can catch it
                assert type(info.value) is BadTag


def test_hmac_replaced_values_with_valid_structure_rejected() -> None:
    signed = bytearray(encode_sample(BASE, KEY))
    struct.pack_into("<I", signed, 12, 43)  # a plausible next sequence number
    with pytest.raises(BadTag):
        decode_sample(bytes(signed), KEY)


# ----------------------------------------------------------------------------- fuzzing


def mutate(rng: random.Random, data: bytes) -> bytes:
    b = bytearray(data)
    op = rng.randrange(7)
    if op == 0:  # bit flips
        for _ in range(rng.randint(1, 3)):
            i = rng.randrange(len(b) * 8)
            b[i // 8] ^= 1 << (i % 8)
    elif op == 1:  # truncation
        del b[rng.randrange(len(b)) :]
    elif op == 2:  # extension
        b += rng.randbytes(rng.randint(1, 40))
    elif op == 3:  # random bytes overwritten
        for _ in range(rng.randint(1, 4)):
            b[rng.randrange(len(b))] = rng.randrange(256)
    elif op == 4:  # a float slot set to a special value
        slot = rng.randrange(2, len(b) // 8)
        value = rng.choice([NAN, INF, -INF, 1e300, -1e300, 0.0, -0.0, 1e-310, 7.0, -1.0, 1e8, 200.0])
        struct.pack_into("<d", b, slot * 8, value)
    elif op == 5:  # flags rewritten (lengths no longer match, or unknown bits)
        struct.pack_into("<H", b, 6, rng.choice([0, 1, 2, 3, 4, 5, 6, 7, 8, 0x100, 0xFFFF]))
    else:  # header bytes (magic, version, frame) rewritten
        b[rng.randrange(6)] = rng.randrange(256)
    return bytes(b)


def check_decode(data: bytes, key: bytes | None = None) -> type | None:
    """Decode; return the DecodeError class raised, or None after checking an accepted sample."""
    try:
        sample = decode_sample(data, key)
    except DecodeError as exc:
        assert str(exc)
        return type(exc)
    again = encode_sample(sample)
    assert decode_sample(again) == sample
    if not struct.unpack_from("<H", data, 6)[0] & FLAG_TAG:
        assert again == data  # an accepted untagged input is exactly the canonical encoding
    return None


def run_mutation_fuzz(n: int, seed: int) -> dict[type | None, int]:
    rng = random.Random(seed)
    seeds = [encode_sample(random_sample(rng), KEY if i % 3 == 0 else None) for i in range(64)]
    seen: dict[type | None, int] = {}
    for i in range(n):
        original = seeds[i % len(seeds)]
        data = mutate(rng, original)
        signed = len(original) in (88, 112, 168, 192)
        if signed and data != original:
            outcome = check_decode(data, KEY)
            assert outcome is not None, "a tampered signed sample was accepted"
        else:
            outcome = check_decode(data)
        seen[outcome] = seen.get(outcome, 0) + 1
    return seen


def test_mutation_fuzz_raises_only_decode_errors() -> None:
    seen = run_mutation_fuzz(5000, seed=1)
    expected = {Truncated, TrailingBytes, BadMagic, BadVersion, BadFlags, BadFrame, NonFinite, OutOfRange, BadTag}
    assert expected <= set(seen), f"error classes not reached: {expected - set(seen)}"
    assert seen.get(None, 0) > 0  # some mutations (low mantissa bits) stay valid


@pytest.mark.slow
def test_mutation_fuzz_100k() -> None:
    seen = run_mutation_fuzz(100_000, seed=2)
    assert sum(seen.values()) == 100_000


@settings(max_examples=1000, deadline=None)
@given(data=st.binary(max_size=2 * MAX_SAMPLE_BYTES))
def test_random_bytes_raise_only_decode_errors(data: bytes) -> None:
    check_decode(data)
    assert check_decode(data, KEY) is not None


@settings(max_examples=1000, deadline=None)
@given(
    header=st.sampled_from([b"RMPF\x01\x00", b"RMPF\x01\x01"]),
    flags=st.integers(0, 7),
    body=st.binary(min_size=0, max_size=MAX_SAMPLE_BYTES),
)
def test_random_bodies_behind_a_valid_header(header: bytes, flags: int, body: bytes) -> None:
    data = header + struct.pack("<H", flags) + body
    check_decode(data)
    assert check_decode(data, KEY) is not None


@settings(max_examples=500, deadline=None)
@given(sample=samples(), seed=st.integers(0, 2**32 - 1))
def test_mutated_valid_samples_raise_only_decode_errors(sample: TargetSample, seed: int) -> None:
    rng = random.Random(seed)
    data = encode_sample(sample)
    check_decode(mutate(rng, data))
    signed = encode_sample(sample, KEY)
    mutated = mutate(rng, signed)
    if mutated != signed:
        assert check_decode(mutated, KEY) is not None


def test_module_constants_consistent() -> None:
    assert wire.FIXED_BYTES == 56
    assert wire.MAX_SAMPLE_BYTES == 56 + 24 + 80 + 32
    assert wire.KNOWN_FLAGS == 0x0007
