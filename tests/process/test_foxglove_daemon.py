"""Issue 15, "Done when": ``flight.mcap`` and the live Foxglove view of a real daemon, kill -9, replay.

Two rigs (``rmpf-link run`` against ``rmpf-sim vehicle`` and ``rmpf-sim target`` on loopback
ports picked at run time) start together, so their minute of wall time is spent once:

* rig A runs 60 s with ``--foxglove 127.0.0.1:0`` and two WebSocket clients (the ``websockets``
  library, :class:`bench.foxglove.FoxgloveClient`): one reads everything, one subscribes and then
  never reads; its ``flight.mcap`` is then checked against ``flight.jsonl`` and replayed;
* rig B is killed with SIGKILL ~30 s in; its ``flight.mcap`` is read with ``mcap``'s
  ``NonSeekingReader`` up to the end-of-file error, then a restart in the same directory
  writes ``flight-1.mcap`` beside it.
"""

from __future__ import annotations

import json
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from bench.foxglove import FoxgloveClient
from rmpf_link.daemon.flightlog import read_flight_log
from rmpf_link.model.geodesy import GeoOrigin, wgs84_to_ned
from rmpf_link.viewing.messages import TimeAnchor
from rmpf_link.viewing.recording import anchor_from_metadata, read_records
from tests.helpers.procs import Proc, free_port, wait_for

pytestmark = pytest.mark.slow

NEAR = (
    "vehicle_sim:\n  initial_pos_ned_m: [90.0, 0.0]\n  initial_heading_rad: -1.57\n"
    "controller:\n  limits:\n    speed_min_m_s: 0.6\n"
)
TOPICS = {
    "/vehicle/fix": "foxglove.LocationFix",
    "/target/fix": "foxglove.LocationFix",
    "/desired/fix": "foxglove.LocationFix",
    "/scene": "foxglove.SceneUpdate",
    "/tf": "foxglove.FrameTransforms",
    "/mpf": "rmpf_link.MpfTick",
    "/state": "foxglove.Log",
}
RUN_S = 60.0
KILL_AT_S = 30.0


class Rig:
    def __init__(self, tmp: Path, name: str, extra: list[str]) -> None:
        self.dir = tmp / name
        self.dir.mkdir()
        self.cfg = self.dir / "near.yaml"
        self.cfg.write_text(NEAR)
        self.log = self.dir / "log"
        self.mav_port, self.target = free_port(), f"udp://127.0.0.1:{free_port()}"
        self.daemon = Proc(self.daemon_argv(extra))
        self.procs = [self.daemon]
        self.ready_at = 0.0
        self.url: str | None = None

    def daemon_argv(self, extra: list[str]) -> list[str]:
        return ["-m", "rmpf_link.cli", "run", "--config", str(self.cfg), "--mavlink", f"udpin:127.0.0.1:{self.mav_port}",
                "--target", self.target, "--log", str(self.log), "--auto-engage", *extra]  # fmt: skip

    def start_sims(self) -> None:
        line = self.daemon.wait_line("READY", 30.0)
        assert line, self.daemon.err
        self.ready_at = time.monotonic()
        if "foxglove=" in line:
            self.url = line.split("foxglove=", 1)[1].split()[0]
        c = str(self.cfg)
        self.procs.append(Proc(["-m", "sim.cli", "target", "--config", c, "--target", self.target]))
        self.procs.append(Proc(["-m", "sim.cli", "vehicle", "--config", c, "--mavlink", f"udpout:127.0.0.1:{self.mav_port}"]))
        assert all(p.wait_line("READY", 30.0) for p in self.procs[1:])

    def wait_until(self, seconds_after_ready: float) -> None:
        left = self.ready_at + seconds_after_ready - time.monotonic()
        if left > 0:
            wait_for(lambda: time.monotonic() >= self.ready_at + seconds_after_ready, left + 1.0, poll_s=0.1)

    def stop_sims(self) -> None:
        for p in self.procs[1:]:
            p.stop(signal.SIGINT)


@pytest.fixture(scope="module")
def rigs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("foxglove")
    a = Rig(tmp, "a", ["--foxglove", "127.0.0.1:0"])
    b = Rig(tmp, "b", [])
    clients: list[FoxgloveClient] = []
    try:
        a.start_sims()
        assert a.url and a.url.startswith("ws://127.0.0.1:")
        reader, stuck = FoxgloveClient(a.url), FoxgloveClient(a.url)
        clients += [reader, stuck]
        for c in (reader, stuck):
            c.wait_channels(set(TOPICS) - {"/state"}, 10.0)
            c.subscribe()
        reader.start_reading()  # the stuck client is never read again
        b.start_sims()
        yield {"a": a, "b": b, "reader": reader, "stuck": stuck, "tmp": tmp}
    finally:
        for c in clients:
            c.close()
        for rig in (a, b):
            for p in rig.procs:
                p.stop(signal.SIGTERM)


def test_kill_9_loses_at_most_the_last_second(rigs):
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader

    b: Rig = rigs["b"]
    b.wait_until(KILL_AT_S)
    assert b.daemon.p.poll() is None, b.daemon.err
    kill_ns = time.time_ns()
    b.daemon.p.send_signal(signal.SIGKILL)
    b.daemon.p.wait(10.0)
    b.stop_sims()
    logged_ns = []
    with (b.log / "flight.mcap").open("rb") as f:
        with pytest.raises((McapError, EOFError)):  # the file has no end: kill -9 left no footer
            for _schema, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                if channel.topic == "/mpf":
                    logged_ns.append(message.log_time)
    anchor = _anchor(b.log / "flight.mcap")
    _header, ticks, _ = read_flight_log(b.log)
    cutoff = kill_ns - 1_000_000_000
    expected = [anchor.ns(r["t"]) for r in ticks if r.get("mpf") and anchor.ns(r["t"]) <= cutoff]
    assert len(expected) > 150, "the rig should stream for most of its 30 s"
    found = set(logged_ns) & set(expected)
    assert len(found) >= 0.95 * len(expected), (len(found), len(expected))


def test_restart_keeps_the_earlier_recording(rigs):
    b: Rig = rigs["b"]
    before = (b.log / "flight.mcap").read_bytes()
    again = Proc(b.daemon_argv([]))
    try:
        assert again.wait_line("READY", 30.0), again.err
        assert (b.log / "flight-1.mcap").exists()

        def ticked_again() -> bool:  # a tick of the new session in flight.jsonl (written twice a second)
            text = (b.log / "flight.jsonl").read_text()
            return '"kind":"tick"' in text[text.rfind('"kind":"header"'):]

        assert wait_for(ticked_again, 10.0)
    finally:
        assert again.stop(signal.SIGTERM) == 0, again.err
    assert (b.log / "flight.mcap").read_bytes() == before  # the killed run's recording is untouched
    from mcap.reader import make_reader

    with (b.log / "flight-1.mcap").open("rb") as f:
        summary = make_reader(f).get_summary()  # a clean stop finishes the file
    assert summary is not None and {c.topic for c in summary.channels.values()} >= {"/tf", "/scene"}


def test_sixty_second_run_mcap_and_live_view(rigs):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory
    from pymavlink import mavutil

    a: Rig = rigs["a"]
    reader: FoxgloveClient = rigs["reader"]
    stuck: FoxgloveClient = rigs["stuck"]
    a.wait_until(RUN_S)
    assert a.daemon.stop(signal.SIGTERM) == 0, a.daemon.err
    a.stop_sims()
    summary = json.loads((a.log / "summary.json").read_text())
    header, ticks, _ = read_flight_log(a.log)

    # the file: opens with the mcap reader, the topics with their schema names
    with (a.log / "flight.mcap").open("rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        s = r.get_summary()
        names = {c.topic: s.schemas[c.schema_id].name for c in s.channels.values()}
        assert {t: names.get(t) for t in TOPICS} == TOPICS
        counts = {c.topic: s.statistics.channel_message_counts.get(c.id, 0) for c in s.channels.values()}
        fixes = {m.log_time: (d.latitude, d.longitude, d.altitude) for _, _, m, d in r.iter_decoded_messages(topics=["/vehicle/fix"])}
    mpf_ticks = [t for t in ticks if t.get("mpf")]
    assert len(mpf_ticks) > 300
    assert abs(counts["/mpf"] - len(mpf_ticks)) <= 1

    # /vehicle/fix is the same tick's vehicle.pos_ned_m, about the EKF origin the autopilot sent (read with pymavlink)
    tlog = mavutil.mavlink_connection(str(a.log / "telemetry.tlog"))
    msg = tlog.recv_match(type="GPS_GLOBAL_ORIGIN")
    origin = GeoOrigin(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
    anchor = _anchor(a.log / "flight.mcap")
    compared = 0
    for rec in ticks:
        fix = fixes.get(anchor.ns(rec["t"])) if rec.get("vehicle") else None
        if fix is None:
            continue
        ned = np.array(rec["vehicle"]["pos_ned_m"] + [0.0] * (3 - len(rec["vehicle"]["pos_ned_m"])))
        assert np.linalg.norm(wgs84_to_ned(*fix, origin) - ned) <= 0.05
        compared += 1
    assert compared >= 0.9 * sum(1 for t in ticks if t.get("vehicle")) and compared > 300

    # the live view: serverInfo, read-only, every channel advertised with its schema, /vehicle/fix at the tick rate
    assert reader.server_info.get("op") == "serverInfo"
    assert not {"clientPublish", "services", "parameters", "parametersSubscribe"} & set(reader.server_info.get("capabilities", []))
    advertised = {c["topic"]: c["schemaName"] for c in reader.channels.values()}
    assert {t: advertised.get(t) for t in set(TOPICS) - {"/state"}} == {t: n for t, n in TOPICS.items() if t != "/state"}
    got = reader.times("/vehicle/fix")
    steady = [t for t in got if t >= a.ready_at + 20.0]
    rate = (len(steady) - 1) / (steady[-1] - steady[0])
    assert 9.0 <= rate <= 11.0, rate  # daemon.rate_hz 10
    assert len(got) >= 0.9 * counts["/vehicle/fix"]

    # the client that never read cost no tick: the loop kept its rate and missed no deadline while no
    # process was starting on the machine (rig B's start-up ends ~6 s in, its kill is at 30 s); the
    # lateness against a run without a viewer is measured by `python -m bench` (bench/foxglove.py)
    assert len(stuck.received) == 0 and stuck.subscriptions
    loop = summary["loop"]
    assert loop["ticks"] >= 0.97 * 10.0 * summary["duration_s"]
    t0 = a.ready_at  # tick times are on the same system-wide monotonic clock as this process's
    quiet = np.array([r["t"] for r in ticks if t0 + 10.0 <= r["t"] <= t0 + 28.0])
    assert np.diff(quiet).max() < 0.15, np.diff(quiet).max()  # no deadline skipped (period 0.1 s)
    assert summary["foxglove"]["errors"] == 0 and summary["foxglove"]["port"] == int(a.url.rsplit(":", 1)[1])


def test_replay_serves_the_run_in_order_at_speed_50(rigs):
    a: Rig = rigs["a"]
    total = sum(1 for _ in read_records(a.log / "flight.mcap"))
    received, line = _replay(a.log, "50")
    assert "source=mcap" in line and f"messages={total}" in line
    assert len(received) == total
    stamps = [ns for _, ns, _ in received]
    assert stamps == sorted(stamps)  # in log-time order
    span_log_s = (stamps[-1] - stamps[0]) * 1e-9
    span_wall_s = received[-1][2] - received[0][2]
    assert span_log_s > 55.0 and 0.5 * span_log_s / 50 <= span_wall_s <= 2.0 * span_log_s / 50 + 0.5


def test_replay_of_an_older_log_from_jsonl_and_the_tlog_origin(rigs):
    a: Rig = rigs["a"]
    old = rigs["tmp"] / "old-log"
    old.mkdir()
    for name in ("flight.jsonl", "telemetry.tlog"):
        shutil.copy(a.log / name, old / name)
    received, line = _replay(old, "50")
    assert "source=jsonl" in line
    stamps = [ns for _, ns, _ in received]
    assert stamps == sorted(stamps)
    _header, ticks, _ = read_flight_log(old)
    by_topic: dict[str, int] = {}
    for topic, _, _ in received:
        by_topic[topic] = by_topic.get(topic, 0) + 1
    assert by_topic["/vehicle/fix"] == sum(1 for t in ticks if t.get("vehicle"))  # the origin is known from the start
    assert by_topic["/mpf"] == sum(1 for t in ticks if t.get("mpf"))


def _replay(log_dir: Path, speed: str) -> tuple[list[tuple[str, int, float]], str]:
    p = Proc(["-m", "rmpf_link.cli", "replay", str(log_dir), "--foxglove", "127.0.0.1:0", "--speed", speed, "--linger", "1"])
    client = None
    try:
        line = p.wait_line("READY", 30.0)
        assert line and "foxglove=ws://127.0.0.1:" in line, p.err
        client = FoxgloveClient(line.split("foxglove=", 1)[1].split()[0])
        client.wait_channels({"/tf", "/mpf", "/vehicle/fix"}, 10.0)
        client.subscribe()
        client.start_reading()
        assert wait_for(lambda: p.wait_line("replayed", 0.0) is not None, 60.0), (p.lines, p.err)
        assert p.p.wait(timeout=15.0) == 0, p.err
    finally:
        if client is not None:
            client.close()
        p.stop()
    return list(client.received), line


def _anchor(path: Path) -> TimeAnchor:
    from rmpf_link.viewing.recording import Recording

    rec = Recording()
    for _ in read_records(path, rec):
        pass
    anchor = anchor_from_metadata(rec.metadata)
    assert anchor is not None
    return anchor
