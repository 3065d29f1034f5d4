"""NMEA 0183 target links over real loopback sockets (nmea+udp, nmea+tcp with gpsd's WATCH, reconnect),
and the daemon following a simulated AIS vessel over ``nmea+udp://`` and a simulated GPS over
``nmea+tcp://`` (a small TCP server here), ignoring a second vessel on the same feed."""

from __future__ import annotations

import socket
import threading

from pyais import encode_dict

from rmpf_link.links.base import DatumQueue
from rmpf_link.links.factory import open_subscriber
from rmpf_link.links.nmea import GPSD_WATCH, NmeaTcpServer, NmeaUdpSubscriber
from rmpf_link.links.udp import UdpPublisher
from rmpf_link.model.geodesy import GeoOrigin, ned_to_wgs84
from sim.worlds.lockstep import World
from tests.lockstep.test_faults_target import TRACK_ERR_M, config, rms, run_ticks

DEADLINE_S = 5.0
MMSI, OTHER = 244123456, 244999999
ORIGIN = GeoOrigin(41.1850, -8.7040, 0.0)  # the simulators' default origin


def test_nmea_udp_delivers_each_datagram_with_its_sentences():
    q = DatumQueue(maxlen=8)
    sub = NmeaUdpSubscriber("127.0.0.1", 0, q)  # port 0: any free port
    try:
        pub = UdpPublisher("127.0.0.1", sub.port)
        lines = b"!AIVDM,1,1,,B,177KQJ5000G?tO`K>RA1wUbN0TKH,0*5C\r\n!AIVDM,1,1,,B,15NG6V0P01G?cFhE`R2IU?wn28R>,0*05\r\n"
        pub.publish(lines)
        assert q.wait(DEADLINE_S)
        d = q.get_nowait()
        assert d.nmea == lines and d.transport == "nmea+udp" and d.wire is None and d.mavlink is None
        pub.close()
    finally:
        sub.close()


class _Server:
    """A one-client-at-a-time TCP server: records what clients send, sends what it is told, can drop a client."""

    def __init__(self) -> None:
        self.srv = socket.create_server(("127.0.0.1", 0))
        self.port = self.srv.getsockname()[1]
        self.conn: socket.socket | None = None
        self.accepted = threading.Semaphore(0)
        self.received = b""
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            try:
                c, _ = self.srv.accept()
            except OSError:
                return
            self.conn = c
            c.settimeout(0.5)
            try:
                self.received += c.recv(100)
            except OSError:
                pass
            self.accepted.release()

    def drop(self) -> None:
        assert self.conn is not None
        self.conn.close()

    def close(self) -> None:
        self.srv.close()
        if self.conn is not None:
            self.conn.close()


def test_nmea_tcp_sends_gpsd_watch_splits_lines_and_reconnects():
    server = _Server()
    q = DatumQueue(maxlen=16)
    sub = open_subscriber(f"nmea+tcp://127.0.0.1:{server.port}?gpsd=1", q)
    try:
        assert server.accepted.acquire(timeout=DEADLINE_S)
        assert server.received == GPSD_WATCH  # gpsd serves NMEA only after ?WATCH={"enable":true,"nmea":true}
        server.conn.sendall(b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,4")  # half a sentence: nothing yet
        server.conn.sendall(b"6.9,M,,*47\r\n$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48\r\n")
        assert q.wait(DEADLINE_S)
        got = b"".join(d.nmea for d in q.drain())
        assert got == b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48\r\n"
        server.drop()  # the server goes away: the client reconnects (backoff from 0.5 s)
        assert server.accepted.acquire(timeout=DEADLINE_S)
        assert sub.stats()["connects"] == 2 and sub.stats()["disconnects"] == 1
    finally:
        sub.close()
        server.close()


class SocketWorld(World):
    """The lockstep world, with the target's payloads sent over a real loopback link to the daemon's subscriber.

    Each payload is sent, then the world waits (deadline) until the subscriber has delivered all
    its bytes and hands those datums to the engine at the payload's simulated delivery time.
    ``extra`` adds lines (another vessel) to every payload.
    """

    def __init__(self, cfg, send, sub_queue: DatumQueue, extra=None, **kw) -> None:
        super().__init__(cfg, **kw)
        self._link_send, self._q, self._extra = send, sub_queue, extra

    def _target_arrives(self, payload: bytes) -> None:
        if self._extra is not None:
            payload = payload + self._extra(self.clock.wall())
        self._link_send(payload)
        got = 0
        now = self.clock.now_s
        while got < len(payload):
            assert self._q.wait(DEADLINE_S), "the link did not deliver"
            for d in self._q.drain():
                got += len(d.nmea)
                self.engine.on_target_datum(d, now, self.clock.wall_offset_s)


def _other_vessel(t_unix: float) -> bytes:
    """A second vessel ~300 m east of the loiter, reporting every time ours does."""
    lat, lon, _ = ned_to_wgs84((0.0, 300.0, 0.0), ORIGIN)
    lines = encode_dict({"type": 1, "mmsi": OTHER, "lat": lat, "lon": lon, "speed": 2.0, "course": 0.0, "heading": 0,
                         "second": int(t_unix) % 60})  # fmt: skip
    return ("\r\n".join(lines) + "\r\n").encode()


def test_the_daemon_follows_an_ais_vessel_over_nmea_udp_and_ignores_another():
    q = DatumQueue(maxlen=64)
    sub = NmeaUdpSubscriber("127.0.0.1", 0, q)
    pub = UdpPublisher("127.0.0.1", sub.port)
    try:
        cfg = config(target_link={"uri": f"nmea+udp://127.0.0.1:{sub.port}?mmsi={MMSI}"},
                     target_sim={"publish_rate_hz": 10.0, "vessel_dimensions_m": [30.0, 10.0, 2.0, 6.0]})  # fmt: skip
        w = SocketWorld(cfg, pub.publish, q, extra=_other_vessel, record=True)
        assert w.run_until(60.0, lambda w: w.state == "ENGAGED")
        rows = run_ticks(w, 300.0)
        s = w.engine.summary(300.0)
        assert rms([r.err_m for r in rows if r.t_s >= 200.0]) < TRACK_ERR_M / 3
        assert s["target_feed"] == {"kind": "ais", "mmsi": MMSI, "name": "RMPF TARGET"}
        assert s["target_sentences"]["rejected"]["other_vessel"] >= 80  # each of its reports, counted
        assert s["time_in_state_s"]["TARGET_LOST"] == 0.0 and w.state == "ENGAGED"
        assert any("target feed: ais, MMSI 244123456" in e for _, e in w.log.events)
    finally:
        pub.close()
        sub.close()


def test_the_daemon_follows_a_gps_over_nmea_tcp():
    server = NmeaTcpServer("127.0.0.1", 0)
    q = DatumQueue(maxlen=64)
    sub = open_subscriber(f"nmea+tcp://127.0.0.1:{server.port}", q)
    try:
        deadline = threading.Event()
        for _ in range(100):  # until the daemon's link has connected
            if server.clients:
                break
            deadline.wait(0.05)
        assert server.clients == 1
        w = SocketWorld(config(target_link={"uri": f"nmea+tcp://127.0.0.1:{server.port}"}), server.publish, q, record=True)
        assert w.run_until(60.0, lambda w: w.state == "ENGAGED")
        rows = run_ticks(w, 300.0)
        s = w.engine.summary(300.0)
        assert rms([r.err_m for r in rows if r.t_s >= 200.0]) < TRACK_ERR_M / 3
        assert s["target_feed"] == {"kind": "nmea", "mmsi": None, "name": None}
        assert s["target_sentences"]["rejected"] == {} and w.state == "ENGAGED"
        assert w.engine.guidance.estimator.timeout_s == 10.0
    finally:
        sub.close()
        server.close()


def test_nmea_serial_reads_lines_from_a_tty():
    """A pseudo-terminal stands in for the serial port (pyserial opens it like /dev/ttyUSB0)."""
    import os

    master, slave = os.openpty()
    q = DatumQueue(maxlen=16)
    sub = open_subscriber(f"nmea+serial://{os.ttyname(slave)}?baud=38400", q)
    try:
        opened = threading.Event()
        for _ in range(100):  # pyserial flushes the input when it opens the port: write after that
            if sub.stats()["connects"] == 1:
                break
            opened.wait(0.05)
        os.write(master, b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n$GPV")
        assert q.wait(DEADLINE_S)
        assert b"".join(d.nmea for d in q.drain()) == b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n"
        assert sub.stats()["connects"] == 1 and sub.transport == "nmea+serial"
    finally:
        sub.close()
        os.close(master)
        os.close(slave)
