"""NMEA 0183 GPS decoding (rmpf_link.codec.nmea, codec.marine feed ``nmea``): published sentences, epochs, fuzz."""

from __future__ import annotations

import math
from datetime import datetime, timezone

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.codec.marine import MarineFeed, SENTENCE_REJECT_REASONS
from rmpf_link.codec.nmea import GpsFix, NmeaGpsDecoder, checksum_ok, nmea_checksum

# the classic examples of gpsd's "NMEA 0183 sentences" (gpsd.gitlab.io/gpsd/NMEA.html), with their checksums
GGA = b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"
RMC = b"$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A"
VTG = b"$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48"
T_RMC = datetime(1994, 3, 23, 12, 35, 19, tzinfo=timezone.utc).timestamp()


def _s(body: str) -> bytes:
    return f"${body}*{nmea_checksum(body)}".encode()


def test_published_sentences_have_valid_checksums_and_decode():
    assert checksum_ok(GGA) and checksum_ok(RMC) and checksum_ok(VTG)
    fix = NmeaGpsDecoder().line(RMC, T_RMC + 0.3)
    assert isinstance(fix, GpsFix) and fix.t_unix_s == T_RMC and fix.sentence == "RMC"
    assert (fix.lat_deg, fix.lon_deg) == pytest.approx((48.1173, 11.516666667))
    assert fix.sog_m_s == pytest.approx(22.4 * 1852 / 3600) and math.degrees(fix.cog_rad) == pytest.approx(84.4)
    gga = NmeaGpsDecoder().line(GGA, T_RMC + 0.3)
    assert isinstance(gga, GpsFix) and gga.t_unix_s == T_RMC and gga.alt_m == 545.4 and gga.sog_m_s is None


def test_gga_date_is_the_one_nearest_the_arrival():
    just_after_midnight = datetime(1994, 3, 24, 0, 0, 1, tzinfo=timezone.utc).timestamp()
    fix = NmeaGpsDecoder().line(_s("GPGGA,235959.50,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"), just_after_midnight)
    assert fix.t_unix_s == pytest.approx(just_after_midnight - 1.5)


def test_vtg_and_hdt_attach_to_the_next_fix_and_rmc_is_preferred():
    d = NmeaGpsDecoder()
    now = T_RMC
    assert d.line(_s("HEHDT,274.07,T"), now) is None
    assert d.line(VTG, now) is None
    fix = d.line(GGA, now + 0.1)
    assert math.degrees(fix.heading_rad) == pytest.approx(274.07) and fix.sog_m_s == pytest.approx(5.5 * 1852 / 3600)
    assert isinstance(d.line(RMC.replace(b"123519", b"123520").replace(b"*6A", b"*" + nmea_checksum(
        RMC[1:-3].decode().replace("123519", "123520")).encode()), now + 1.0), GpsFix)  # fmt: skip
    assert d.line(_s("GPGGA,123521,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"), now + 2.0) is None  # RMC seen


@pytest.mark.parametrize(
    "line, reason",
    [(GGA[:-2] + b"00", "bad_checksum"), (b"GPGGA,no,dollar", "malformed"), (_s("GPGSV,3,1,11,03,03,111,00"), "unused_sentence"),
     (_s("GPRMC,123519,V,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W"), "no_fix"),
     (_s("GPGGA,123519,4807.038,N,01131.000,E,0,00,,,M,,M,,"), "no_fix"), (_s("HETHS,274.07,V"), "no_fix")],
)
def test_rejections_by_reason(line, reason):
    assert NmeaGpsDecoder().line(line, T_RMC) == reason


def test_empty_velocity_fields_are_missing_not_zero_and_the_talker_filter():
    f = MarineFeed("nmea", talker="GN")
    out = f.payload(_s("GNRMC,123519,A,4807.038,N,01131.000,E,,,230394,,,A") + b"\r\n" + GGA + b"\r\n", T_RMC + 0.2, None)
    assert len(out) == 1 and out[0].vel_ned_m_s is None and out[0].heading_measured is False
    assert f.rejected["wrong_talker"] == 1


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.binary(max_size=100), st.text(max_size=90).map(lambda t: ("$GPRMC," + t).encode("utf-8", "replace"))), max_size=20))
def test_fuzz_random_lines_never_raise(lines):
    f = MarineFeed("nmea")
    f.payload(b"\n".join(lines), T_RMC, None)
    assert set(f.rejected) == set(SENTENCE_REJECT_REASONS)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 80), st.integers(33, 126))
def test_fuzz_a_corrupted_published_sentence_gives_one_outcome(pos, byte):
    line = bytearray(RMC)
    line[pos % len(line)] = byte
    f = MarineFeed("nmea")
    out = f.payload(bytes(line), T_RMC, None)
    assert len(out) + sum(f.rejected.values()) == 1


@settings(max_examples=500, deadline=None)
@given(st.sampled_from(["GPGGA", "GPRMC", "GPVTG", "HEHDT", "HETHS", "GNRMC"]),
       st.lists(st.text(alphabet="0123456789.,-+ENSWAVTMKN", max_size=12), max_size=14))  # fmt: skip
def test_fuzz_well_framed_random_fields_never_raise(kind, fields):
    """Valid checksums around random fields: pynmeagps's errors are counted, never raised."""
    f = MarineFeed("nmea")
    f.payload(_s(",".join([kind, *fields])), T_RMC, None)
    assert f.lines == 1


def test_a_target_key_with_an_nmea_feed_is_a_configuration_error():
    from rmpf_link.config import ConfigError, config_from_dict

    with pytest.raises(ConfigError, match="carry no signature"):
        config_from_dict({"target_link": {"uri": "nmea+udp://127.0.0.1:10110?mmsi=1", "hmac_key_file": "k.key"}})
