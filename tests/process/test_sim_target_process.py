"""The target simulator in lockstep (in-process, simulated clock) and ``rmpf-sim target`` as a subprocess.

Lockstep: measurement noise, sequence numbers and timestamps, encoders, the channel's delay over the
loopback link. Process: every URI kind: READY, samples received and decoded, exit 0 on SIGINT/SIGTERM,
exit 2 on bad usage or config, the truth file.
"""

from __future__ import annotations

import json
import math
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from rmpf_link.codec.keys import write_key_file
from rmpf_link.codec.wire import cov_to_matrix, decode_sample
from rmpf_link.config import TargetSimConfig
from rmpf_link.config.sim import ChannelConfig
from rmpf_link.model.geodesy import GeoOrigin, wgs84_to_ned
from rmpf_link.model.geometry import wrap_angle_rad
from rmpf_link.links import zenoh_config
from rmpf_link.links.loopback import LoopbackBus
from rmpf_link.links.ports import free_tcp_port
from rmpf_link.guidance.intake import TargetDatum
from rmpf_link.links.base import DatumQueue
from rmpf_link.links.factory import open_subscriber
from rmpf_link.links.udp import UdpSubscriber
from sim.target import TargetSimulator, encoder_from_config, wire_encoder

ROOT = Path(__file__).resolve().parents[2]
DEADLINE_S = 10.0
ORIGIN = GeoOrigin(41.1850, -8.7040, 0.0)


class Sim:
    """The simulator process with its stdout read on a thread (lines into a queue)."""

    def __init__(self, *args: str) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sim.cli", "target", *args],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.errors: queue.Queue[str] = queue.Queue()
        self.stderr: list[str] = []
        self._readers = [
            threading.Thread(target=self._read, args=(self.proc.stdout, self.lines, []), daemon=True),
            threading.Thread(target=self._read, args=(self.proc.stderr, self.errors, self.stderr), daemon=True),
        ]
        for r in self._readers:
            r.start()

    @staticmethod
    def _read(stream, lines: queue.Queue[str], keep: list[str]) -> None:
        for line in stream:
            lines.put(line.rstrip("\n"))
            keep.append(line)

    def _line(self, q: queue.Queue[str], what: str) -> str:
        try:
            return q.get(timeout=DEADLINE_S)
        except queue.Empty:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"no {what} line; stderr: {''.join(self.stderr)}") from None

    def ready_line(self) -> str:
        return self._line(self.lines, "READY")

    def error_line(self) -> str:
        return self._line(self.errors, "stderr")

    def stop(self, sig: int) -> tuple[int, str]:
        self.proc.send_signal(sig)
        try:
            self.proc.wait(timeout=DEADLINE_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise
        for r in self._readers:
            r.join(timeout=DEADLINE_S)
        return self.proc.returncode, "".join(self.stderr)


def _config(tmp_path: Path, **target_sim: object) -> str:
    cfg = {"target_sim": {"publish_rate_hz": 20.0, "include_velocity": True, **target_sim}}
    path = tmp_path / "sim.yaml"
    path.write_text(json.dumps(cfg))  # JSON is YAML
    return str(path)


def _wait_samples(q: DatumQueue, n: int) -> list[TargetDatum]:
    out: list[TargetDatum] = []
    deadline = time.monotonic() + DEADLINE_S
    while len(out) < n:
        assert q.wait(max(0.0, deadline - time.monotonic())), f"only {len(out)} samples before the deadline"
        out.extend(q.drain())
    return out


def _check_loiter_sample(pos_ned_m, heading_rad: float) -> None:
    """Near the paper's loiter start: 60 m north of the centre, heading about west."""
    assert math.hypot(pos_ned_m[0], pos_ned_m[1]) == pytest.approx(60.0, abs=2.0)
    assert abs(heading_rad + math.pi / 2) < 0.3


# ----------------------------------------------------------------------------- lockstep (in-process)

UNIX0 = 1.7e9


def _lockstep(cfg: TargetSimConfig, encode=None, t_end_s: float = 100.0, dt_s: float = 0.1):
    sim = TargetSimulator(cfg, encode or wire_encoder(None, cfg.source_id))
    records, outgoing = [], []
    for k in range(int(round(t_end_s / dt_s)) + 1):
        t = k * dt_s
        r, o = sim.advance(t, UNIX0 + t)
        records += r
        outgoing += o
    return sim, records, outgoing


def test_measurement_noise_matches_the_configured_variances():
    cfg = TargetSimConfig(trajectory="loiter_exact", publish_rate_hz=10.0, include_velocity=True)
    _, records, _ = _lockstep(cfg, t_end_s=2000.0, dt_s=1.0)
    err = np.array([np.subtract(r.measured.pos_ned_m, r.truth.pos_ned_m) for r in records])
    herr = np.array([wrap_angle_rad(r.measured.heading_rad - r.truth.heading_rad) for r in records])
    verr = np.array([np.subtract(r.measured.vel_ned_m_s, r.truth.vel_ned_m_s) for r in records])
    n = len(records)
    assert n == 20001
    tol = 5 * math.sqrt(2.0 / n)  # relative standard error of a sample variance, 5 sigma
    assert err[:, :2].var(axis=0) == pytest.approx([0.1, 0.1], rel=tol)
    assert np.all(err[:, 2] == 0.0)  # planar: no depth noise
    assert herr.var() == pytest.approx(1e-4, rel=tol)
    assert verr[:, :2].var(axis=0) == pytest.approx([0.01, 0.01], rel=tol) and np.all(verr[:, 2] == 0.0)
    assert abs(err.mean()) < 0.01


def test_3d_depth_noise_and_covariance():
    cfg = TargetSimConfig(trajectory="straight", dimensions=3, depth_m=20.0, include_covariance=True)
    _, records, _ = _lockstep(cfg, t_end_s=3000.0, dt_s=10.0)
    dz = np.array([r.measured.pos_ned_m[2] - r.truth.pos_ned_m[2] for r in records])
    assert records[0].truth.pos_ned_m[2] == 20.0
    assert dz.var() == pytest.approx(0.1, rel=5 * math.sqrt(2.0 / len(dz)))
    assert cov_to_matrix(records[0].measured.cov).diagonal() == pytest.approx([0.1, 0.1, 0.1, 1e-4])  # type: ignore[arg-type]


def test_sequence_numbers_timestamps_and_rate_on_an_irregular_clock():
    cfg = TargetSimConfig(publish_rate_hz=2.0)
    sim = TargetSimulator(cfg, wire_encoder(None, 1))
    records = []
    for t in (0.0, 0.2, 1.7, 1.71, 5.0):  # irregular calls: samples stay on the grid k / rate
        records += sim.advance(t, UNIX0 + t)[0]
    assert [r.measured.seq for r in records] == list(range(11))
    assert [r.measured.t_sim_s for r in records] == [k / 2.0 for k in range(11)]
    assert [r.measured.t_unix_s for r in records] == pytest.approx([UNIX0 + k / 2.0 for k in range(11)])
    assert sim.next_sample_s() == 5.5 and sim.samples_taken == 11


def test_lockstep_over_loopback_with_delay_and_hmac():
    key = bytes(range(32))
    cfg = TargetSimConfig(channel=ChannelConfig(delay_s=0.35))
    now = [0.0]
    bus = LoopbackBus()
    q = DatumQueue(maxlen=1000)
    bus.subscribe("target", q, clock=lambda: now[0])
    pub = bus.publisher("target")
    sim = TargetSimulator(cfg, encoder_from_config(cfg, mavlink=False, key=key))
    for k in range(101):
        now[0] = k * 0.1
        for out in sim.advance(now[0], UNIX0 + now[0])[1]:
            pub.publish(out.payload)
    data = q.drain()
    assert len(data) == 10  # samples at 0..9 s arrive at +0.35 s; the one at 10 s is still in flight
    for i, d in enumerate(data):
        s = decode_sample(d.wire, key)  # type: ignore[arg-type]
        assert s.seq == i and s.t_unix_s == pytest.approx(UNIX0 + i)
        assert d.arrival_s == pytest.approx(i + 0.4)  # the first 0.1 s tick after t + 0.35
    assert sim.next_event_s() == pytest.approx(10.35)


def test_same_seed_same_bytes_other_seed_other_noise():
    cfg = TargetSimConfig(channel=ChannelConfig(loss_rate=0.2))
    a = [o.payload for o in _lockstep(cfg, t_end_s=50.0)[2]]
    b = [o.payload for o in _lockstep(cfg, t_end_s=50.0)[2]]
    c = [o.payload for o in _lockstep(TargetSimConfig(seed=1, channel=ChannelConfig(loss_rate=0.2)), t_end_s=50.0)[2]]
    assert a == b and a != c


@pytest.mark.parametrize("message", ["follow_target", "global_position_int"])
def test_mavlink_encoding_in_lockstep(message):
    cfg = TargetSimConfig(mavlink_message=message, include_velocity=True)
    bus = LoopbackBus()
    q = DatumQueue(maxlen=100)
    bus.subscribe("m", q, mavlink=True)
    sim, records, outgoing = _lockstep(cfg, encoder_from_config(cfg, mavlink=True, key=None), t_end_s=5.0)
    for out in outgoing:
        bus.publisher("m").publish(out.payload)
    got = q.drain()
    assert len(got) == len(records) == 6
    for r, d in zip(records, got):
        m = d.mavlink
        assert m is not None and m.message == message.upper() and m.time_ms == round(r.measured.t_sim_s * 1000)
        ned = wgs84_to_ned(m.lat_deg, m.lon_deg, m.alt_m, ORIGIN)
        assert ned == pytest.approx(r.measured.pos_ned_m, abs=0.02)
        assert m.heading_rad == pytest.approx(r.measured.heading_rad, abs=1e-3)
        assert m.vel_ned_m_s == pytest.approx(r.measured.vel_ned_m_s, abs=0.01)


def test_wgs84_wire_frame():
    cfg = TargetSimConfig(wire_frame="wgs84")
    _, records, outgoing = _lockstep(cfg, encoder_from_config(cfg, mavlink=False, key=None), t_end_s=3.0)
    for r, o in zip(records, outgoing):
        s = decode_sample(o.payload)
        assert s.frame == "wgs84"
        assert wgs84_to_ned(*s.pos, ORIGIN) == pytest.approx(r.measured.pos_ned_m, abs=1e-6)


def test_lost_samples_are_recorded_with_their_reason():
    cfg = TargetSimConfig(channel=ChannelConfig(outages_s=((10.0, 20.0),)))
    sim, records, outgoing = _lockstep(cfg, t_end_s=60.0)
    lost = [r.measured.seq for r in records if r.drop_reason == "outage"]
    assert lost == list(range(10, 30)) and all(not r.deliver_at_s for r in records if r.drop_reason)
    assert [o.seq for o in outgoing] == [k for k in range(61) if not 10 <= k < 30]
    assert sim.counters.lost_outage == 20


@pytest.mark.parametrize("kind", ["udp", "mavlink+udp", "zenoh", "zenoh+client"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_target_process_streams_over_each_uri_kind(tmp_path, kind, sig):
    q = DatumQueue(maxlen=100)
    router = sub = None
    try:
        if kind in ("udp", "mavlink+udp"):
            sub = UdpSubscriber("127.0.0.1", 0, q, mavlink=kind == "mavlink+udp")  # the daemon binds first
            uri = f"{kind}://127.0.0.1:{sub.port}"
        else:
            locator = f"tcp/127.0.0.1:{free_tcp_port()}"
            uri = f"{kind}://{locator}"
            if kind == "zenoh+client":
                router = zenoh_config.open_router(locator)
        sim = Sim("--config", _config(tmp_path), "--target", uri)
        assert sim.ready_line() == f"READY target={uri}"
        if sub is None:
            sub = open_subscriber(uri, q)  # the daemon connects to the simulator / the router
        data = _wait_samples(q, 3)
        for d in data:
            if kind == "mavlink+udp":
                m = d.mavlink
                assert m is not None and m.message == "FOLLOW_TARGET" and m.system_id == 2
                _check_loiter_sample(wgs84_to_ned(m.lat_deg, m.lon_deg, m.alt_m, ORIGIN), m.heading_rad)  # type: ignore[arg-type]
            else:
                s = decode_sample(d.wire)  # type: ignore[arg-type]
                assert s.frame == "ned" and s.vel_ned_m_s is not None and s.source_id == 1
                assert abs(s.t_unix_s - time.time()) < 5.0
                _check_loiter_sample(s.pos, s.heading_rad)
        if kind != "mavlink+udp":
            seqs = [decode_sample(d.wire).seq for d in data]  # type: ignore[arg-type]
            assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        code, err = sim.stop(sig)
        assert code == 0, err
    finally:
        if sub is not None:
            sub.close()
        if router is not None:
            router.close()


def test_zenoh_client_waits_for_its_router(tmp_path):
    locator = f"tcp/127.0.0.1:{free_tcp_port()}"
    uri = f"zenoh+client://{locator}"
    sim = Sim("--config", _config(tmp_path), "--target", uri)
    router = sub = None
    try:
        assert "waiting for the Zenoh router" in sim.error_line()
        assert sim.lines.empty()  # not READY without its router
        router = zenoh_config.open_router(locator)
        assert sim.ready_line() == f"READY target={uri}"
        q = DatumQueue(maxlen=100)
        sub = open_subscriber(uri, q)
        assert decode_sample(_wait_samples(q, 1)[0].wire).frame == "ned"  # type: ignore[arg-type]
        code, err = sim.stop(signal.SIGINT)
        assert code == 0, err
    finally:
        if sub is not None:
            sub.close()
        if router is not None:
            router.close()


def test_stopped_while_waiting_for_the_router_exits_0(tmp_path):
    sim = Sim("--config", _config(tmp_path), "--target", f"zenoh+client://tcp/127.0.0.1:{free_tcp_port()}")
    assert "waiting for the Zenoh router" in sim.error_line()
    code, err = sim.stop(signal.SIGTERM)
    assert code == 0, err


def test_truth_file_flushed_while_running_and_hmac(tmp_path):
    key_file = tmp_path / "target.key"
    key = write_key_file(key_file, "correct horse battery staple")
    cfg_path = tmp_path / "sim.yaml"
    cfg_path.write_text(
        json.dumps(
            {
                "target_link": {"hmac_key_file": str(key_file)},
                "target_sim": {"publish_rate_hz": 20.0, "channel": {"loss_rate": 0.3}},
            }
        )
    )
    truth = tmp_path / "truth.jsonl"
    q = DatumQueue(maxlen=100)
    sub = UdpSubscriber("127.0.0.1", 0, q)
    try:
        sim = Sim("--config", str(cfg_path), "--target", f"udp://127.0.0.1:{sub.port}", "--truth", str(truth))
        assert sim.ready_line().startswith("READY target=udp://")
        data = _wait_samples(q, 24)  # > 1.2 s of samples at 20 Hz with 30 % loss
        assert all(decode_sample(d.wire, key).source_id == 1 for d in data)  # type: ignore[arg-type]
        rows = [json.loads(line) for line in truth.read_text().splitlines() if line.endswith("}")]
        kinds = {r["type"] for r in rows}
        assert {"truth", "sample", "sent"} <= kinds  # flushed while it runs
        code, err = sim.stop(signal.SIGTERM)
        assert code == 0, err
    finally:
        sub.close()
    rows = [json.loads(line) for line in truth.read_text().splitlines()]
    samples = [r for r in rows if r["type"] == "sample"]
    sent = [r for r in rows if r["type"] == "sent"]
    dropped = [r for r in samples if r["dropped"]]
    assert dropped and all(r["dropped"] == "loss" and not r["deliver_at_monotonic_s"] for r in dropped)
    assert [r["seq"] for r in sent] == [r["seq"] for r in samples if not r["dropped"]]  # no delay: sent at once
    truths = [r for r in rows if r["type"] == "truth"]
    assert truths[0]["pos_ned_m"] == pytest.approx([60.0, 0.0, 0.0])
    assert all(abs(r["t_monotonic_s"] - time.monotonic()) < 60.0 for r in truths)  # system-wide monotonic clock
    summary = rows[-1]
    assert summary["type"] == "summary" and summary["channel"]["offered"] == len(samples)


@pytest.mark.parametrize(
    "args, expect",
    [
        (["--target", "tcp://127.0.0.1:1"], "unknown scheme 'tcp'"),
        (["--target", "loopback://x"], "in-process only"),
        (["--config", "/nonexistent/sim.yaml"], "/nonexistent/sim.yaml"),
        (["--bogus"], "unrecognized arguments"),
    ],
)
def test_bad_usage_exits_2(args, expect):
    out = subprocess.run(
        [sys.executable, "-m", "sim.cli", "target", *args], cwd=ROOT, capture_output=True, text=True, timeout=DEADLINE_S
    )
    assert out.returncode == 2 and expect in out.stderr and "READY" not in out.stdout


def test_bad_config_value_names_file_and_key(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("target_sim:\n  channel:\n    loss_rate: 1.5\n")
    out = subprocess.run(
        [sys.executable, "-m", "sim.cli", "target", "--config", str(cfg)], cwd=ROOT, capture_output=True, text=True, timeout=DEADLINE_S
    )
    assert out.returncode == 2
    assert str(cfg) in out.stderr and "target_sim.channel.loss_rate" in out.stderr


def test_missing_key_file_exits_2(tmp_path):
    cfg = tmp_path / "k.yaml"
    cfg.write_text(f"target_link:\n  hmac_key_file: {tmp_path / 'missing.key'}\n")
    out = subprocess.run(
        [sys.executable, "-m", "sim.cli", "target", "--config", str(cfg), "--target", "udp://127.0.0.1:9"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=DEADLINE_S,
    )
    assert out.returncode == 2 and "target_link.hmac_key_file" in out.stderr and "not found" in out.stderr
