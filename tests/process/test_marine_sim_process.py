"""``rmpf-sim target`` as a vessel: AIS over ``nmea+udp://`` and NMEA GPS as an ``nmea+tcp://`` server."""

from __future__ import annotations

import signal

from rmpf_link.codec.marine import MarineFeed, ReportedSample
from rmpf_link.links.base import DatumQueue
from rmpf_link.links.nmea import NmeaTcpSubscriber, NmeaUdpSubscriber
from tests.helpers.procs import Proc, free_tcp_port

DEADLINE_S = 20.0


def _first_sample(q: DatumQueue, feed: MarineFeed) -> ReportedSample:
    while q.wait(DEADLINE_S):
        for d in q.drain():
            for s in feed.payload(d.nmea, 1_800_000_000.0, None):
                if isinstance(s, ReportedSample):
                    return s
    raise AssertionError("no sample")


def test_rmpf_sim_target_publishes_ais_over_udp():
    q = DatumQueue(maxlen=64)
    sub = NmeaUdpSubscriber("127.0.0.1", 0, q)
    target = Proc(["-m", "sim.cli", "target", "--target", f"nmea+udp://127.0.0.1:{sub.port}?mmsi=244123456"])
    try:
        assert target.wait_line("READY", DEADLINE_S), target.err
        feed = MarineFeed("ais", 244123456)
        s = _first_sample(q, feed)
        assert s.source_id == 244123456 and s.vel_ned_m_s is not None and feed.name == "RMPF TARGET"
    finally:
        assert target.stop(signal.SIGINT) == 0, target.err
        sub.close()


def test_rmpf_sim_target_serves_nmea_gps_over_tcp():
    port = free_tcp_port()
    target = Proc(["-m", "sim.cli", "target", "--target", f"nmea+tcp://127.0.0.1:{port}"])
    q = DatumQueue(maxlen=64)
    sub = None
    try:
        assert target.wait_line("READY", DEADLINE_S), target.err
        sub = NmeaTcpSubscriber("127.0.0.1", port, q)
        s = _first_sample(q, MarineFeed("nmea"))
        assert s.heading_measured and s.frame == "wgs84"
    finally:
        if sub is not None:
            sub.close()
        assert target.stop(signal.SIGINT) == 0, target.err
