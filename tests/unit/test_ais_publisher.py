"""The simulated vessel (sim/ais_publisher.py): the Class A/B reporting schedules, static data, GPS sentences,
read back by the daemon's decoder; and a flood of random lines."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from rmpf_link.codec.marine import MarineFeed, ReportedSample
from rmpf_link.config.sim import TargetSimConfig
from rmpf_link.model.geodesy import GeoOrigin, wgs84_to_ned
from sim.ais_publisher import class_a_interval_s, class_b_interval_s, marine_encoder, marine_sim_config
from sim.target import TargetSimulator

KN = 1852.0 / 3600.0
T0 = 1_800_000_000.0


@pytest.mark.parametrize(
    "speed_kn, turning, interval",
    [(5.0, False, 10.0), (5.0, True, 10.0 / 3.0), (18.0, False, 6.0), (18.0, True, 2.0), (25.0, False, 2.0)],
)
def test_class_a_schedule_of_m1371_table_1(speed_kn, turning, interval):
    assert class_a_interval_s(speed_kn * KN, 0.01 if turning else 0.0) == interval
    assert class_a_interval_s(1.0 * KN, 0.0, anchored=True) == 180.0
    assert class_b_interval_s(5.0 * KN) == 30.0 and class_b_interval_s(1.0 * KN) == 180.0


def _run(cfg: TargetSimConfig, mmsi: int | None, t_end: float) -> tuple[list[tuple[float, object]], MarineFeed]:
    cfg = marine_sim_config(cfg)
    sim = TargetSimulator(cfg, marine_encoder(cfg, mmsi))
    feed = MarineFeed("ais", mmsi) if mmsi is not None else MarineFeed("nmea")
    got = []
    t = 0.0
    while t <= t_end:
        _, due = sim.advance(t, T0 + t)
        for d in due:
            got += [(t, s) for s in feed.payload(d.payload, T0 + t + 0.05, 0.0)]
        t = round(t + 0.1, 6)
    return got, feed


def test_ais_class_a_on_the_loiter_reports_every_3_1_3_s_with_true_velocity():
    cfg = TargetSimConfig(trajectory="loiter_exact", publish_rate_hz=10.0, meas_var_pos_m2=0.0, meas_var_heading_rad2=0.0,
                          meas_var_vel_m2_s2=0.0, vessel_name="TEST", vessel_dimensions_m=(20.0, 10.0, 2.0, 4.0))  # fmt: skip
    got, feed = _run(cfg, 7, 60.0)
    samples = [(t, s) for t, s in got if isinstance(s, ReportedSample)]
    gaps = np.diff([t for t, _ in samples])
    assert np.all(np.abs(gaps - 3.4) < 0.11)  # 3 1/3 s on the 0.1 s grid
    assert feed.identity() == {"kind": "ais", "mmsi": 7, "name": "TEST"} and feed.dimensions_m == (20.0, 10.0, 2.0, 4.0)
    origin = GeoOrigin(cfg.origin_lat_deg, cfg.origin_lon_deg, 0.0)
    for t, s in samples:  # the hull centre on the 60 m circle (antenna offset undone), true SOG 1 m/s
        n, e, _ = wgs84_to_ned(*s.pos, origin)
        assert math.hypot(n, e) == pytest.approx(60.0, abs=0.3)
        assert math.hypot(*s.vel_ned_m_s[:2]) == pytest.approx(1.0, abs=0.03)
        assert s.yaw_rate_rad_s == pytest.approx(-1.0 / 60.0, rel=0.05) and s.heading_measured
        assert s.t_unix_s == math.floor(s.t_unix_s)  # on a whole UTC second


def test_ais_class_b_and_fixed_interval():
    cfg = TargetSimConfig(publish_rate_hz=1.0, ais_class="b", speed_m_s=2.0, loiter_radius_m=100.0)  # 3.9 kn: every 30 s
    got, feed = _run(cfg, 9, 95.0)
    samples = [t for t, s in got if isinstance(s, ReportedSample)]
    assert samples == [0.0, 30.0, 60.0, 90.0] and feed.static_reports == 2  # type 24 A and B
    got, _ = _run(replace(cfg, ais_class="a", ais_interval_s=6.0), 9, 30.0)
    assert [t for t, s in got if isinstance(s, ReportedSample)] == [0.0, 6.0, 12.0, 18.0, 24.0, 30.0]


def test_nmea_gps_sentences_every_sample_with_heading_and_velocity():
    got, feed = _run(TargetSimConfig(publish_rate_hz=2.0, nmea_talker="GN"), None, 10.0)
    assert len(got) == 21 and all(s.heading_measured for _, s in got)
    # the first epoch's GGA comes before any RMC: a fix without velocity; then RMC's, with it
    assert got[0][1].vel_ned_m_s is None and all(s.vel_ned_m_s is not None for _, s in got[1:])
    assert sum(feed.rejected.values()) == 0


def test_ten_thousand_random_lines_are_counted_never_followed():
    rng = np.random.default_rng(0)
    alphabet = np.frombuffer(b"!$,*0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZabcdef.`@:;<=>?", dtype=np.uint8)
    lines = [b"!AIVDM," + bytes(rng.choice(alphabet, size=rng.integers(0, 80))) for _ in range(5000)]
    lines += [bytes(rng.integers(0, 256, size=rng.integers(0, 90), dtype=np.uint8)).replace(b"\n", b" ") for _ in range(5000)]
    feed = MarineFeed("ais", 244123456)
    out = feed.payload(b"\r\n".join(lines), T0, None)
    assert out == [] and sum(feed.rejected.values()) == feed.lines
