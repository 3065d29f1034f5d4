"""AIS decoding (rmpf_link.codec.ais / codec.marine): published sentences, "not available" values, time, geometry, fuzz."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pyais import encode_dict

from rmpf_link.codec.ais import AisDecoder, AisPosition, AisStatic
from rmpf_link.codec.marine import SENTENCE_REJECT_REASONS, MarineFeed, OriginShift, ais_report_time, hull_offset_ne_m

# gpsd's AIVDM/AIVDO protocol decoding (gpsd.gitlab.io/gpsd/AIVDM.html), "Types 1, 2 and 3" example
GPSD_TYPE1 = b"!AIVDM,1,1,,B,177KQJ5000G?tO`K>RA1wUbN0TKH,0*5C"
# pyais README (github.com/M0r13n/pyais): a type 1 with heading and ROT not available
PYAIS_TYPE1 = b"!AIVDM,1,1,,B,15NG6V0P01G?cFhE`R2IU?wn28R>,0*05"
# pyais README: the two-sentence type 5 of MMSI 368060190
PYAIS_TYPE5 = (b"!AIVDM,2,1,4,A,55O0W7`00001L@gCWGA2uItLth@DqtL5@F22220j1h742t0Ht0000000,0*08",
               b"!AIVDM,2,2,4,A,000000000000000,2*20")  # fmt: skip
# pyais test suite (tests/test_decode.py): a Class B type 18
PYAIS_TYPE18 = b"!AIVDM,1,1,,A,B52K>;h00Fc>jpUlNV@ikwpUoP06,0*4C"


def test_published_type_1_reports():
    d = AisDecoder()
    p = d.line(GPSD_TYPE1, 0.0)
    assert isinstance(p, AisPosition) and (p.msg_type, p.mmsi, p.utc_second) == (1, 477553000, 15)
    assert (p.lat_deg, p.lon_deg) == pytest.approx((47.582833, -122.345833), abs=1e-6)
    assert p.sog_m_s == 0.0 and math.degrees(p.cog_rad) == pytest.approx(51.0) and math.degrees(p.heading_rad) == pytest.approx(181.0)
    q = d.line(PYAIS_TYPE1, 0.0)
    assert isinstance(q, AisPosition) and q.mmsi == 367380120 and q.utc_second == 59
    assert q.heading_rad is None and q.rot_rad_s is None  # 511 and -128: not available, not zero
    assert q.sog_m_s == pytest.approx(0.1 * 1852 / 3600) and math.degrees(q.cog_rad) == pytest.approx(245.2)


def test_published_type_5_is_reassembled_and_type_18_decoded():
    d = AisDecoder()
    assert d.line(PYAIS_TYPE5[0], 0.0) is None
    s = d.line(PYAIS_TYPE5[1], 0.1)
    assert isinstance(s, AisStatic) and s.mmsi == 368060190 and s.name == "P/V_GOLDEN_GATE"
    assert (s.to_bow_m, s.to_stern_m, s.to_port_m, s.to_starboard_m) == (14.0, 7.0, 4.0, 2.0)
    b = d.line(PYAIS_TYPE18, 0.0)
    assert isinstance(b, AisPosition) and (b.msg_type, b.mmsi, b.utc_second) == (18, 338087471, 49)
    assert b.heading_rad is None and b.rot_rad_s is None


def test_bad_checksum_fragments_and_other_types_are_rejected_by_reason():
    d = AisDecoder()
    assert d.line(GPSD_TYPE1[:-2] + b"00", 0.0) == "bad_checksum"
    assert d.line(b"!AIVDM,garbage", 0.0) == "malformed"
    assert d.line(PYAIS_TYPE5[1], 0.0) == "incomplete_fragment"  # part 2 without part 1
    assert d.line(PYAIS_TYPE5[0], 0.0) is None and d.line(PYAIS_TYPE5[0], 1.0) == "incomplete_fragment"
    assert d.expire(100.0) == 1  # the set that never completed
    base_station = encode_dict({"type": 4, "mmsi": 2190047, "lon": 10.0, "lat": 55.0})[0].encode()
    assert d.line(base_station, 0.0) == "unsupported_type"


def _type1(mmsi: int, **kw: object) -> bytes:
    fields = {"type": 1, "mmsi": mmsi, "lat": 41.19, "lon": -8.70, "speed": 2.0, "course": 90.0, "heading": 100, "second": 30}
    fields.update(kw)
    return ("\r\n".join(encode_dict(fields)) + "\r\n").encode()


@pytest.mark.parametrize(
    "fields, missing",
    [({"heading": 511}, "heading"), ({"speed": 102.3}, "velocity"), ({"course": 360.0, "speed": 1.0}, "velocity"), ({"turn": -128}, "rate")],
)
def test_not_available_values_are_missing_never_zero(fields, missing):
    f = MarineFeed("ais", 1)
    (s,) = f.payload(_type1(1, **fields), 1_800_000_030.2, 0.25)
    assert (s.heading_measured is False) == (missing == "heading")
    assert (s.vel_ned_m_s is None) == (missing == "velocity")
    if missing == "rate":
        assert s.yaw_rate_rad_s is None


def test_no_position_and_no_fix_are_rejected():
    f = MarineFeed("ais", 1)
    assert f.payload(_type1(1, lat=91.0, lon=181.0) + _type1(1, second=63) + _type1(1, second=61), 1_800_000_030.0, None) == []
    assert f.rejected["no_position"] == 1 and f.rejected["no_fix"] == 2


@pytest.mark.parametrize(
    "second, arrival, expected",
    [(30, 1_800_000_030.4, 1_800_000_030.0), (39, 1_800_000_040.4, 1_800_000_039.0), (59, 1_800_000_040.4, 1_799_999_999.0), (59, 1_800_000_000.2, 1_799_999_999.0),
     (0, 1_799_999_999.7, 1_800_000_000.0), (None, 1_800_000_012.3, 1_800_000_012.3)],
)
def test_the_report_time_is_the_latest_such_second(second, arrival, expected):
    """1_800_000_000 is a whole minute: a 59 received just after it is the previous minute's."""
    assert 1_800_000_000 % 60 == 0
    assert ais_report_time(second, arrival) == expected


def test_the_antenna_is_moved_to_the_hull_centre():
    # a 100 m ship with its antenna 80 m from the bow, 10 m from port, 5 m from starboard, heading east
    dn, de = hull_offset_ne_m(80.0, 20.0, 10.0, 5.0, math.pi / 2)
    assert (dn, de) == pytest.approx((2.5, 30.0))  # the centre is 30 m ahead (east), 2.5 m to port (north)
    f = MarineFeed("ais", 7)
    static = "\r\n".join(encode_dict({"type": 5, "mmsi": 7, "shipname": "BIG ONE", "to_bow": 80, "to_stern": 20, "to_port": 10,
                                      "to_starboard": 5}, seq_id=1)).encode()  # fmt: skip
    (a,) = f.payload(_type1(7, heading=90), 1_800_000_030.1, None)
    assert f.payload(static, 1_800_000_031.0, None) == [OriginShift(30.0, -2.5)]  # after a sample: said where
    assert f.identity() == {"kind": "ais", "mmsi": 7, "name": "BIG ONE"}
    (b,) = f.payload(_type1(7, heading=90, second=32), 1_800_000_032.1, None)
    north_m = (b.pos[0] - a.pos[0]) * math.pi / 180 * 6378137.0
    east_m = (b.pos[1] - a.pos[1]) * math.pi / 180 * 6378137.0 * math.cos(math.radians(41.19))
    assert (north_m, east_m) == pytest.approx((2.5, 30.0), abs=0.05)


def test_other_vessels_and_gps_sentences_are_counted_not_followed():
    f = MarineFeed("ais", 5)
    out = f.payload(_type1(6) + _type1(5) + b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n", 1_800_000_030.3, None)
    assert len(out) == 1 and out[0].source_id == 5
    assert f.rejected["other_vessel"] == 1 and f.rejected["wrong_feed"] == 1


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.binary(max_size=120), st.text(max_size=100).map(lambda t: ("!AIVDM," + t).encode("utf-8", "replace"))), max_size=20))
def test_fuzz_random_lines_never_raise_and_never_give_a_wrong_vessel(lines):
    f = MarineFeed("ais", 244123456)
    out = f.payload(b"\r\n".join(lines), 1_800_000_000.0, None)
    assert all(s.source_id == 244123456 for s in out)
    assert set(f.rejected) == set(SENTENCE_REJECT_REASONS)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 100), st.integers(0, 60), st.binary(min_size=1, max_size=3))
def test_fuzz_corrupted_real_sentences(pos, cut, junk):
    line = bytearray(GPSD_TYPE1)
    line[pos % len(line)] = junk[0] if junk[0] not in b"\r\n" else 0x21
    f = MarineFeed("ais", 477553000)
    out = f.payload(bytes(line[: len(line) - cut % 5]) + b"\n", 1_800_000_000.0, None)
    assert len(out) + sum(f.rejected.values()) == 1
    assert all(s.source_id == 477553000 for s in out)


def test_type_19_gives_position_and_static_data():
    """Extended Class B: the position and, in the same message, the name and dimensions."""
    lines = encode_dict({"type": 19, "mmsi": 11, "lat": 41.19, "lon": -8.70, "speed": 3.0, "course": 10.0, "heading": 12,
                         "second": 30, "shipname": "CLASS B", "to_bow": 6, "to_stern": 4, "to_port": 1, "to_starboard": 3})  # fmt: skip
    f = MarineFeed("ais", 11)
    (s,) = f.payload(("\r\n".join(lines) + "\r\n").encode(), 1_800_000_030.2, None)
    assert s.heading_measured and s.vel_ned_m_s is not None
    assert f.identity()["name"] == "CLASS B" and f.dimensions_m == (6.0, 4.0, 1.0, 3.0)


def _framed(body: str) -> bytes:
    """``!body*hh`` with its correct checksum, so the payload reaches the decoder."""
    cs = 0
    for b in body.encode("latin-1"):
        cs ^= b
    return f"!{body}*{cs:02X}".encode("latin-1")


_PAYLOAD = st.text(alphabet="0123456789:;<=>?@ABCDEFGHIJKLMNOPQRSTUVW`abcdefghijklmnopqrstuvw,!$*", max_size=80)


@settings(max_examples=500, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 3), st.integers(1, 3), st.sampled_from(["", "1", "7"]), _PAYLOAD, st.integers(0, 6)),
                max_size=10))  # fmt: skip
def test_fuzz_well_framed_random_payloads_reach_the_decoder_and_never_raise(parts):
    """Valid checksums around random payloads and fragment headers: pyais's own errors are counted, never raised."""
    f = MarineFeed("ais", 244123456)
    data = b"\r\n".join(_framed(f"AIVDM,{n},{k},{sid},A,{p},{fill}") for n, k, sid, p, fill in parts)
    out = f.payload(data, 1_800_000_000.0, None)
    assert all(s.source_id == 244123456 for s in out if not isinstance(s, OriginShift))


def test_type_27_is_decoded_but_too_coarse_to_follow():
    line = encode_dict({"type": 27, "mmsi": 12, "lat": 41.19, "lon": -8.70, "speed": 4, "course": 90})[0].encode()
    p = AisDecoder().line(line, 0.0)
    assert isinstance(p, AisPosition) and p.msg_type == 27 and p.heading_rad is None and p.utc_second is None
    assert p.sog_m_s == pytest.approx(4 * 1852 / 3600) and p.lat_deg == pytest.approx(41.19, abs=0.002)
    f = MarineFeed("ais", 12)
    assert f.payload(line, 1_800_000_000.0, None) == [] and f.rejected["coarse_position"] == 1
