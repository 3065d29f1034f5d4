"""The viewer's I/O tier in-process: flight.mcap written and read back, durability, the live server, the tlog origin."""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest

from bench.foxglove import FoxgloveClient
from rmpf_link.model.geodesy import GeoOrigin, wgs84_to_ned
from rmpf_link.model.paths import Circle
from rmpf_link.viewing import messages as vm
from rmpf_link.viewing.recording import Recording, next_mcap_path, read_records, recordings, ticks_from_mcap
from rmpf_link.viewing.frames import WgsProjector
from rmpf_link.viewing.sink import FoxgloveSink, TickViewer, open_tick_viewer, parse_host_port
from rmpf_link.viewing.tlog import origin_from_tlog
from tests.helpers.procs import wait_for

ORIGIN = GeoOrigin(41.185, -8.704, 3.0)
WGS = WgsProjector(ORIGIN)
ANCHOR = vm.TimeAnchor(500.0, 1_797_000_000.0)
TOPICS = {
    "/vehicle/fix": "foxglove.LocationFix", "/target/fix": "foxglove.LocationFix", "/desired/fix": "foxglove.LocationFix",
    "/scene": "foxglove.SceneUpdate", "/tf": "foxglove.FrameTransforms", "/mpf": "rmpf_link.MpfTick", "/state": "foxglove.Log",
}  # fmt: skip


class Text:
    def __init__(self, severity: int, text: str) -> None:
        self.severity, self.text = severity, text

    def get_type(self) -> str:
        return "STATUSTEXT"


class Out:
    """What the loop hands the viewer (a TickOutput's fields)."""

    def __init__(self, record, lines=(), messages=()) -> None:
        self.record, self.log_lines, self.messages = record, list(lines), list(messages)


def outputs(n: int, rate_hz: float = 10.0) -> list[Out]:
    outs = []
    for k in range(n):
        t = 501.0 + k / rate_hz
        rec = {"t": round(t, 6), "state": "STANDBY" if k < 5 else "ENGAGED",
               "vehicle": {"pos_ned_m": [10.0 + 0.5 * k, -3.0 + 0.1 * k], "heading_rad": 0.01 * k},
               "target": {"status": "tracking", "pos_ned_m": [40.0, 0.2 * k], "heading_rad": 1.0, "cov_diag": [1.0, 2.0]}}  # fmt: skip
        lines, msgs = [], []
        if k == 5:
            rec["transition"] = {"from": "STANDBY", "to": "ENGAGED", "reason": "armed, guided and target tracked"}
            lines = ["STANDBY -> ENGAGED: armed, guided and target tracked"]
            msgs = [Text(6, "RMPF ENGAGED: armed, guided and target tracked")]
        if k >= 5:
            rec["mpf"] = {"gamma": 0.3 * k, "gamma_dot": 1.0, "e_v": [0.1 * k, -0.2], "e_norm_m": 0.1 * k,
                          "u_raw": [2.0, 0.1], "u_sat": [2.0, 0.1], "u_sent": [1.5, 0.1], "w_v": [0.0, 0.0],
                          "p_d_ned_m": [12.0, -2.0 + 0.1 * k]}  # fmt: skip
        outs.append(Out(rec, lines, msgs))
    return outs


def viewer(tmp: Path, server=None) -> TickViewer:
    header = {"config": {"controller": {"limits": {"speed_max_m_s": 2.5}}}, "rmpf_link_version": "test"}
    v = open_tick_viewer(tmp, True, server, ANCHOR, lambda: ORIGIN, Circle(20.0), 0.5, header)
    assert v is not None
    return v


def test_flight_mcap_has_every_topic_and_reads_back_as_ticks(tmp_path):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    outs = outputs(40)
    v = viewer(tmp_path)
    for o in outs:
        v.on_tick(o, o.record["t"])
    v.close()
    assert v.errors == 0 and v.summary()["ticks"] == 40
    with (tmp_path / "flight.mcap").open("rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        s = r.get_summary()
        assert {c.topic: s.schemas[c.schema_id].name for c in s.channels.values()} == TOPICS
        counts = {c.topic: s.statistics.channel_message_counts[c.id] for c in s.channels.values()}
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        fixes = [(m.log_time, d) for _, _, m, d in r.iter_decoded_messages(topics=["/vehicle/fix", "/target/fix"])]
        logs = [d for _, _, _, d in r.iter_decoded_messages(topics=["/state"])]
    assert counts["/mpf"] == 35 and counts["/vehicle/fix"] == 40 and counts["/tf"] == 40
    assert counts["/scene"] == 4  # once a second, its entities locked to /tf frames
    assert meta["rmpf_link"]["started_unix_s"] == repr(ANCHOR.unix_s) and "ekf_origin" in meta
    json.loads(meta["rmpf_link"]["config_json"])
    first_ns = ANCHOR.ns(501.0)
    assert min(t for t, _ in fixes) == first_ns  # UNIX time: the run's start plus the tick's offset
    target = [d for _, d in fixes if d.frame_id == "target"][0]
    assert list(target.position_covariance) == [2.0, 0, 0, 0, 1.0, 0, 0, 0, 0] and target.position_covariance_type == 2
    assert [(lg.name, lg.level) for lg in logs] == [(vm.LOG_STATE, 2), (vm.LOG_STATUSTEXT, 2)]

    header, ticks = ticks_from_mcap(recordings(tmp_path))
    assert header["config"]["controller"]["limits"]["speed_max_m_s"] == 2.5
    assert len(ticks) == 40
    for o, t in zip(outs, ticks):
        assert math.isclose(t["t"], o.record["t"], abs_tol=1e-6)
        assert t["state"] == o.record["state"]
        assert np.allclose(t["vehicle"]["pos_ned_m"][:2], o.record["vehicle"]["pos_ned_m"], atol=1e-9)
        assert math.isclose(t["vehicle"]["heading_rad"], o.record["vehicle"]["heading_rad"], abs_tol=1e-9)
        if "mpf" in o.record:
            assert t["mpf"] == o.record["mpf"]


def test_flushed_data_survives_a_process_that_never_closes_the_file(tmp_path):
    """What kill -9 leaves: the file as flushed, no footer; the stream reader gets every flushed tick."""
    outs = outputs(30)
    v = viewer(tmp_path)
    for o in outs:
        v.on_tick(o, o.record["t"])
    # no close: read the file as a crash would leave it
    rec = Recording()
    mpf = [m.log_time_ns for m in read_records(tmp_path / "flight.mcap", rec) if m.topic == "/mpf"]
    assert rec.truncated
    last_t = outs[-1].record["t"]
    expected = [ANCHOR.ns(o.record["t"]) for o in outs if "mpf" in o.record and o.record["t"] <= last_t - 1.0]
    assert set(expected) <= set(mpf)
    v.close()


def test_a_restart_in_the_same_directory_writes_the_next_file(tmp_path):
    assert next_mcap_path(tmp_path).name == "flight.mcap"
    for expected in ("flight.mcap", "flight-1.mcap", "flight-2.mcap"):
        v = viewer(tmp_path)
        assert v.sink.mcap_path.name == expected
        v.on_tick(outputs(1)[0], 501.0)
        v.close()
    (tmp_path / "flight-x.mcap").write_bytes(b"")  # not ours: ignored
    assert [p.name for p in recordings(tmp_path)] == ["flight.mcap", "flight-1.mcap", "flight-2.mcap"]
    _, ticks = ticks_from_mcap(recordings(tmp_path))
    assert len(ticks) == 3


def test_plot_reads_the_mcap(tmp_path):
    from rmpf_link.analysis.plotting import plot_log
    from rmpf_link.analysis.series import LogError

    v = viewer(tmp_path)
    for o in outputs(30):
        v.on_tick(o, o.record["t"])
    v.close()
    written = plot_log(tmp_path, tmp_path / "plots")  # auto: no flight.jsonl, so the MCAP
    assert len(written) == 7 and all(p.stat().st_size > 0 for p in written)
    with pytest.raises(LogError, match="flight.jsonl"):
        plot_log(tmp_path, tmp_path / "plots", source="jsonl")


def test_live_server_is_read_only_advertises_every_topic_and_sends_in_order(tmp_path):
    v = viewer(tmp_path, server=("127.0.0.1", 0))
    client = None
    try:
        assert v.sink.port and v.sink.port > 0
        client = FoxgloveClient(f"ws://127.0.0.1:{v.sink.port}")
        chans = client.wait_channels(set(TOPICS), 10.0)
        assert client.server_info["capabilities"] == []  # no publishing, services, parameters
        assert {t: c["schemaName"] for t, c in chans.items()} == TOPICS
        assert chans["/mpf"]["encoding"] == "json" and json.loads(chans["/mpf"]["schema"])["title"] == "rmpf_link.MpfTick"
        assert chans["/vehicle/fix"]["encoding"] == "protobuf"
        client.subscribe()
        client.start_reading()
        probe = Out({**outputs(1)[0].record, "t": 400.0})
        clock = iter(range(10**6))

        def probed() -> bool:  # the server takes the subscription asynchronously: until a message gets through
            v.on_tick(probe, 1e4 + next(clock))  # a second apart: handed over at once
            return bool(client.received)

        assert wait_for(probed, 5.0, poll_s=0.05)
        client.received.clear()
        outs = outputs(20)
        for k, o in enumerate(outs):
            v.on_tick(o, 2e4 + k)
        probe_ns = ANCHOR.ns(400.0)

        def stamps() -> list[int]:  # a probe sent before the clear may still arrive after it: not counted
            return [ns for topic, ns, _ in list(client.received) if topic == "/vehicle/fix" and ns != probe_ns]

        assert wait_for(lambda: len(stamps()) >= 20, 5.0, poll_s=0.05)
        assert stamps() == [ANCHOR.ns(o.record["t"]) for o in outs]
    finally:
        if client is not None:
            client.close()
        v.close()


def test_parse_host_port():
    assert parse_host_port("127.0.0.1:0") == ("127.0.0.1", 0)
    assert parse_host_port("8765") == ("127.0.0.1", 8765)
    assert parse_host_port("0.0.0.0:9000") == ("0.0.0.0", 9000)
    assert parse_host_port("[::1]:9000") == ("::1", 9000)
    for bad in ("host:port", "127.0.0.1:70000"):
        with pytest.raises(ValueError, match="--foxglove"):
            parse_host_port(bad)


def test_the_ekf_origin_is_read_from_a_tlog(tmp_path):
    from pymavlink.dialects.v20 import ardupilotmega as mav

    link = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [
        link.heartbeat_encode(10, 3, 0, 0, 0).pack(link),
        link.gps_global_origin_encode(411850000, -87040000, 12345, 0).pack(link),
        link.gps_global_origin_encode(100000000, 100000000, 0, 0).pack(link),  # a later one: the first counts
    ]
    bad = bytearray(frames[1])
    bad[-1] ^= 0xFF  # a broken checksum: skipped
    path = tmp_path / "telemetry.tlog"
    path.write_bytes(b"".join(struct.pack(">Q", 1_700_000_000_000_000 + i) + bytes(f) for i, f in enumerate([frames[0], bad, *frames[1:]])))
    o = origin_from_tlog(path)
    assert o is not None and math.isclose(o.lat_deg, 41.185) and math.isclose(o.lon_deg, -8.704) and math.isclose(o.alt_m, 12.345)
    path.write_bytes(struct.pack(">Q", 1) + bytes(frames[0]))
    assert origin_from_tlog(path) is None
    path.write_bytes(struct.pack(">Q", 1) + bytes(frames[1])[:10])  # torn
    assert origin_from_tlog(path) is None


def test_a_fix_round_trips_through_the_sdk_encoding(tmp_path):
    """The protobuf the SDK writes decodes to the WGS84 position of the NED input (no loss in encoding)."""
    from mcap_protobuf.decoder import DecoderFactory

    sink = FoxgloveSink(tmp_path / "f.mcap")
    rec = outputs(6)[5].record
    sink.publish(vm.tick_messages(rec, ANCHOR, WGS))
    sink.close()
    dec = {}
    for m in read_records(tmp_path / "f.mcap"):
        if m.topic == "/desired/fix":
            d = DecoderFactory().decoder_for(m.message_encoding, m.schema)(m.data)
            dec = wgs84_to_ned(d.latitude, d.longitude, d.altitude, ORIGIN)
    assert np.allclose(dec, [12.0, -1.5, 0.0], atol=1e-6)
