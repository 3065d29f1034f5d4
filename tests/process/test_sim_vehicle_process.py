"""``rmpf-sim vehicle`` as a process over loopback sockets: READY, serves MAVLink 2, exits 0 on SIGINT/SIGTERM."""

from __future__ import annotations

import json
import os
import selectors
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Iterator

import pytest

from rmpf_link.links.ports import free_port

os.environ["MAVLINK20"] = "1"  # before mavutil: speak MAVLink 2
from pymavlink import mavutil  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
MASK_VEL_YAW_RATE = 1479
GUIDED = 15



def write_config(tmp_path: Path, **vehicle_sim: Any) -> Path:
    path = tmp_path / "vehicle.yaml"
    path.write_text(json.dumps({"vehicle_sim": {"nav_ready_s": 0.5, **vehicle_sim}}))  # JSON is YAML
    return path


class VehicleProcess:
    """``python -m sim.cli vehicle ARGS`` with its READY line awaited."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sim.cli", "vehicle", *args],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.ready_line = self._read_line(15.0)

    def _read_line(self, timeout_s: float) -> str:
        assert self.proc.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        if not sel.select(timeout_s):
            self.proc.kill()
            raise AssertionError(f"no READY line within {timeout_s} s; stderr: {self.proc.stderr.read() if self.proc.stderr else ''}")
        return self.proc.stdout.readline().strip()

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 10.0) -> tuple[int, str]:
        self.proc.send_signal(sig)
        try:
            _, err = self.proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise
        return self.proc.returncode, err

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate()


@pytest.fixture
def gcs() -> Iterator[Any]:
    """A ground station listening on a loopback port chosen by the OS."""
    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255, source_component=190, dialect="ardupilotmega")
    yield conn
    conn.close()


def gcs_port(conn: Any) -> int:
    return conn.port.getsockname()[1]


def wait_for(conn: Any, deadline_s: float, type_: str, pred=lambda m: True) -> Any:
    """The first message of ``type_`` satisfying ``pred`` before the deadline, else None."""
    end = time.monotonic() + deadline_s
    while (left := end - time.monotonic()) > 0:
        m = conn.recv_match(type=type_, blocking=True, timeout=left)
        if m is not None and pred(m):
            return m
    return None


def engage(conn: Any) -> None:
    """Arm and switch to GUIDED, re-sending until the heartbeat agrees (the autopilot may still be starting)."""
    armed = lambda m: m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # noqa: E731
    for _ in range(20):
        conn.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        if wait_for(conn, 1.2, "HEARTBEAT", armed):
            break
    else:
        raise AssertionError("never armed")
    for _ in range(20):
        conn.mav.command_long_send(1, 1, 176, 0, 1, GUIDED, 0, 0, 0, 0, 0)
        if wait_for(conn, 1.2, "HEARTBEAT", lambda m: m.custom_mode == GUIDED):
            return
    raise AssertionError("never in GUIDED")


def test_udpout_serves_moves_times_out_and_stops_on_sigint(tmp_path: Path, gcs: Any) -> None:
    truth = tmp_path / "truth.jsonl"
    uri = f"udpout:127.0.0.1:{gcs_port(gcs)}"
    v = VehicleProcess("--config", str(write_config(tmp_path)), "--mavlink", uri, "--truth", str(truth))
    try:
        assert v.ready_line == f"READY mavlink={uri} sysid=1"
        hb = wait_for(gcs, 5.0, "HEARTBEAT")
        assert hb is not None and (hb.type, hb.autopilot) == (11, 3) and hb.get_srcSystem() == 1
        engage(gcs)
        start = wait_for(gcs, 2.0, "LOCAL_POSITION_NED")
        last_sent = time.monotonic()
        for _ in range(15):  # 10 Hz for 1.5 s, each paced by the position stream (10 Hz)
            gcs.mav.set_position_target_local_ned_send(0, 1, 1, 8, MASK_VEL_YAW_RATE, 0, 0, 0, 1.5, 0, 0, 0, 0, 0, 0, 0.1)
            last_sent = time.monotonic()
            wait_for(gcs, 1.0, "LOCAL_POSITION_NED")
        moved = wait_for(gcs, 2.0, "LOCAL_POSITION_NED")
        assert moved.x - start.x > 0.5 and moved.vx > 0.7
        text = wait_for(gcs, 5.0, "STATUSTEXT", lambda m: "target not received" in m.text)
        assert text is not None and text.text == "target not received last 3secs, stopping"
        assert 2.9 < time.monotonic() - last_sent < 4.5  # 3 s, plus scheduling slack on a busy machine
        hb = wait_for(gcs, 2.0, "HEARTBEAT")
        assert hb.custom_mode == GUIDED
        code, err = v.stop(signal.SIGINT)
        assert code == 0, err
    finally:
        v.kill()
    lines = [json.loads(line) for line in truth.read_text().splitlines()]
    states = [r for r in lines if r["kind"] == "state"]
    rx = [r for r in lines if r["kind"] == "rx"]
    assert len(states) > 20
    assert all(b["t"] > a["t"] for a, b in zip(states, states[1:]))
    assert abs(states[-1]["t"] - time.monotonic()) < 10.0  # the system-wide monotonic clock
    assert any(s["armed"] and s["mode"] == "GUIDED" for s in states)
    setpoints = [r for r in rx if r["msg"] == "SET_POSITION_TARGET_LOCAL_NED"]
    assert len(setpoints) == 15 and all(r["result"] == "accepted" for r in setpoints)
    assert setpoints[0]["fields"]["type_mask"] == MASK_VEL_YAW_RATE
    assert any(r["msg"] == "COMMAND_LONG" and r["fields"]["command"] == 400 and r["result"] == 0 for r in rx)


def test_tcpin_serves_and_stops_on_sigterm(tmp_path: Path) -> None:
    port = free_port(socket.SOCK_STREAM)
    v = VehicleProcess("--config", str(write_config(tmp_path)), "--mavlink", f"tcpin:127.0.0.1:{port}")
    try:
        assert v.ready_line.startswith("READY mavlink=tcpin:127.0.0.1:")
        conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255, dialect="ardupilotmega")
        try:
            assert wait_for(conn, 5.0, "HEARTBEAT") is not None
            conn.mav.command_long_send(1, 1, 520, 0, 1, 0, 0, 0, 0, 0, 0)
            ack = wait_for(conn, 3.0, "COMMAND_ACK", lambda m: m.command == 520)
            assert ack is not None and ack.result == 0
            assert wait_for(conn, 3.0, "AUTOPILOT_VERSION") is not None
        finally:
            conn.close()
        code, err = v.stop(signal.SIGTERM)
        assert code == 0, err
    finally:
        v.kill()


def test_signing_rejects_unsigned_and_wrong_key_and_counts(tmp_path: Path, gcs: Any) -> None:
    from rmpf_link.codec.keys import key_from_passphrase, write_key_file

    key_file = tmp_path / "mavlink.key"
    write_key_file(key_file, "correct horse battery staple")
    cfg = write_config(tmp_path, signing_key_file=str(key_file))
    v = VehicleProcess("--config", str(cfg), "--mavlink", f"udpout:127.0.0.1:{gcs_port(gcs)}")
    try:
        hb = wait_for(gcs, 5.0, "HEARTBEAT")
        assert hb is not None and hb.get_signed() is False  # we hold no key yet: accepted unchecked
        gcs.mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)  # unsigned
        assert wait_for(gcs, 1.0, "COMMAND_ACK") is None
        gcs.setup_signing(key_from_passphrase("wrong"), sign_outgoing=True)
        gcs.mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
        gcs.disable_signing()
        assert wait_for(gcs, 1.0, "COMMAND_ACK") is None
        gcs.setup_signing(key_from_passphrase("correct horse battery staple"), sign_outgoing=True)
        gcs.mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
        ack = wait_for(gcs, 3.0, "COMMAND_ACK")
        assert ack is not None and ack.result == 0 and ack.get_signed()
        code, err = v.stop(signal.SIGTERM)
        assert code == 0, err
    finally:
        v.kill()
    counters = json.loads(err.split("counters ", 1)[1])
    assert counters["rejected_unsigned"] >= 1 and counters["rejected_bad_signature"] >= 1


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--mavlink", "serial:/dev/null"], "--mavlink"),
        (["--mavlink", "udpout:127.0.0.1:notaport"], "HOST:PORT"),
        (["--config", "{cfg_bad_key}"], "vehicle_sim.bogus"),
        (["--config", "{cfg_bad_value}"], "vehicle_sim.integration_hz"),
        (["--config", "{cfg_missing_key_file}"], "signing_key_file"),
        (["--config", "{missing}"], "missing.yaml"),
        (["--bogus-flag"], "unrecognized arguments"),
    ],
)
def test_bad_usage_or_config_exits_2(tmp_path: Path, args: list[str], expected: str) -> None:
    files = {
        "cfg_bad_key": tmp_path / "a.yaml",
        "cfg_bad_value": tmp_path / "b.yaml",
        "cfg_missing_key_file": tmp_path / "c.yaml",
        "missing": tmp_path / "missing.yaml",
    }
    files["cfg_bad_key"].write_text("vehicle_sim:\n  bogus: 1\n")
    files["cfg_bad_value"].write_text("vehicle_sim:\n  integration_hz: 50\n")
    files["cfg_missing_key_file"].write_text(f"vehicle_sim:\n  signing_key_file: {tmp_path / 'nope.key'}\n")
    argv = [a.format(**{k: str(p) for k, p in files.items()}) for a in args]
    out = subprocess.run(
        [sys.executable, "-m", "sim.cli", "vehicle", *argv], cwd=ROOT, capture_output=True, text=True, timeout=30
    )
    assert out.returncode == 2
    assert expected in out.stderr
    assert "READY" not in out.stdout
