"""Daemon faults as real processes on loopback: SIGKILL mid-mission and restart; bad or missing
configuration at start (exit 2, the error names the file, nothing is sent)."""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import time
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.daemon.flightlog import read_flight_log
from tests.helpers.procs import Proc, free_port, wait_for
from tests.lockstep.test_faults_target import BOAT


HOLD = 4


def write_config(tmp_path: Path) -> Path:
    data = {k: dict(v) for k, v in BOAT.items()}
    data["vehicle_sim"]["nav_ready_s"] = 0.5
    path = tmp_path / "boat.yaml"
    path.write_text(json.dumps(data))  # JSON is YAML
    return path


def status(log_dir: Path) -> dict:
    try:
        return json.loads((log_dir / "status.json").read_text())
    except (OSError, ValueError):
        return {}


class Daemon:
    """``rmpf-link run --auto-engage`` on fixed ports and log directory (restartable)."""

    def __init__(self, cfg: Path, mav_port: int, target_uri: str, log_dir: Path) -> None:
        self.args = ["-m", "rmpf_link.cli", "run", "--config", str(cfg), "--mavlink", f"udpin:127.0.0.1:{mav_port}",
                     "--target", target_uri, "--log", str(log_dir), "--auto-engage"]
        self.log_dir = log_dir

    def start(self) -> Proc:
        p = Proc(self.args)
        assert p.wait_line("READY", 30.0), p.err
        return p

    def state_of(self, p: Proc) -> str | None:
        st = status(self.log_dir)
        return st.get("state") if st.get("pid") == p.p.pid else None


def take_over_as_gcs(port: int, custom_mode: int, timeout_s: float = 10.0) -> None:
    """A ground station on the daemon's port (the daemon is dead): DO_SET_MODE, until the heartbeat agrees."""
    gcs = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    gcs.robust_parsing = True
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", port))
        deadline = time.monotonic() + timeout_s
        sent_to = None
        while time.monotonic() < deadline:
            if not select.select([s], [], [], 0.2)[0]:
                continue
            data, addr = s.recvfrom(65535)
            for m in gcs.parse_buffer(data) or []:
                if m.get_type() != "HEARTBEAT" or m.get_srcComponent() != 1:
                    continue
                if m.custom_mode == custom_mode:
                    return
                if sent_to is None:
                    cmd = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, custom_mode, 0, 0, 0, 0, 0)
                    s.sendto(cmd.pack(gcs), addr)
                    sent_to = addr
    raise AssertionError(f"the vehicle did not switch to mode {custom_mode}")


def test_sigkill_mid_mission_log_intact_restart_reengages_only_armed_guided(tmp_path):
    cfg = write_config(tmp_path)
    mav_port, target_uri = free_port(), f"udp://127.0.0.1:{free_port()}"
    log = tmp_path / "log"
    d = Daemon(cfg, mav_port, target_uri, log)
    a = d.start()
    procs = [a]
    try:
        tgt = Proc(["-m", "sim.cli", "target", "--config", str(cfg), "--target", target_uri])
        veh = Proc(["-m", "sim.cli", "vehicle", "--config", str(cfg), "--mavlink", f"udpout:127.0.0.1:{mav_port}"])
        procs += [tgt, veh]
        assert tgt.wait_line("READY", 30.0) and veh.wait_line("READY", 30.0)
        assert wait_for(lambda: d.state_of(a) == "ENGAGED", 40.0), (status(log), a.lines, a.err)
        n0 = status(log)["setpoints_sent"]
        assert wait_for(lambda: status(log).get("setpoints_sent", 0) > n0 + 30, 20.0)

        # ---- SIGKILL mid-mission: the flight log is intact up to the kill
        a.p.kill()
        a.p.wait()
        t_kill = time.monotonic()
        raw = (log / "flight.jsonl").read_bytes()
        *whole, tail = raw.split(b"\n")
        records = [json.loads(line) for line in whole]  # every complete line is valid JSON
        header, ticks, _events = read_flight_log(log)
        assert header is not None and header["kind"] == "header"
        assert len(records) >= len(ticks) > 50
        times = [r["t"] for r in ticks]
        assert times == sorted(times)
        # flushed every 0.5 s: at most ~1 s of ticks lost (monotonic clocks are system-wide)
        assert t_kill - times[-1] < 1.5, (t_kill, times[-1], tail[:80])
        print(f"SIGKILL: last logged tick {t_kill - times[-1]:.2f} s before the kill, torn tail {len(tail)} bytes")
        assert ticks[-1]["state"] == "ENGAGED" and ticks[-1]["mpf"]["u_sent"] is not None

        # ---- restart: the vehicle is still armed and in GUIDED, so it resumes without arming
        t_start = time.monotonic()
        b = d.start()
        procs.append(b)
        t_ready = time.monotonic()
        assert wait_for(lambda: d.state_of(b) == "ENGAGED", 20.0, poll_s=0.05), (status(log), b.lines)
        t_engaged = time.monotonic()
        print(f"restart: READY after {t_ready - t_start:.1f} s, ENGAGED {t_engaged - t_ready:.1f} s later "
              f"({t_engaged - t_kill:.1f} s after the kill)")
        assert t_engaged - t_ready < 5.0
        assert any("-> ENGAGED: armed, guided and target tracked" in x for x in b.lines)
        assert not any(x.startswith("auto-engage: requesting") for x in b.lines), b.lines
        hdrs = [json.loads(x) for x in (log / "flight.jsonl").read_bytes().split(b"\n") if x.startswith(b'{"kind":"header"')]
        assert len(hdrs) == 2  # the restart appended a new session to the same log
        read_flight_log(log)  # and left no torn line in the middle (it raises on one)

        # ---- a pilot takes over while no daemon runs; a restart with --auto-engage keeps its hands off
        b.p.kill()
        b.p.wait()
        take_over_as_gcs(mav_port, HOLD)
        c = d.start()
        procs.append(c)
        assert wait_for(lambda: d.state_of(c) == "STANDBY", 20.0, poll_s=0.05), (status(log), c.lines)
        assert not wait_for(lambda: status(log).get("setpoints_sent", 0) > 0 or d.state_of(c) != "STANDBY", 3.0)
        assert c.wait_line("auto-engage off: the vehicle is armed in another mode (a pilot has it)", 1.0)
        assert c.stop(signal.SIGTERM) == 0, c.err
        summary = json.loads((log / "summary.json").read_text())
        assert summary["engage_requests_sent"] == 0 and summary["setpoints_sent"] == 0
        assert summary["final_state"] == "STANDBY"
        last = summary["transitions"][-1]
        assert last == {"from": "DISCONNECTED", "to": "STANDBY", "reason": "vehicle not in the guided mode"}
    finally:
        for p in procs:
            p.stop(signal.SIGINT)


# ----------------------------------------------------------------------------- bad configuration


def test_bad_or_missing_config_exits_2_naming_the_file_and_sends_nothing(tmp_path):
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # where the daemon would send MAVLink
    listener.bind(("127.0.0.1", 0))
    out = f"udpout:127.0.0.1:{listener.getsockname()[1]}"
    lax = tmp_path / "lax.key"
    lax.write_text("a passphrase\n")
    os.chmod(lax, 0o644)
    files = {
        "syntax.yaml": "controller: [unclosed\n",
        "unknown.yaml": "controller:\n  no_such_key: 1\n",
        "value.yaml": "safety:\n  hold_timeout_s: -5\n",
        "lax_key.yaml": f"target_link:\n  hmac_key_file: {lax}\n",
        "no_key.yaml": f"autopilot_link:\n  signing_key_file: {tmp_path / 'absent.key'}\n",
    }
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    cases = {  # args -> words the error must contain
        ("--config", str(tmp_path / "missing.yaml")): [str(tmp_path / "missing.yaml")],
        ("--config", str(tmp_path / "syntax.yaml")): [str(tmp_path / "syntax.yaml"), "invalid YAML"],
        ("--config", str(tmp_path / "unknown.yaml")): [str(tmp_path / "unknown.yaml"), "controller.no_such_key"],
        ("--config", str(tmp_path / "value.yaml")): [str(tmp_path / "value.yaml"), "safety.hold_timeout_s"],
        ("--config", str(tmp_path / "lax_key.yaml")): [str(tmp_path / "lax_key.yaml"), "target_link.hmac_key_file",
                                                        str(lax), "chmod 600"],
        ("--config", str(tmp_path / "no_key.yaml")): [str(tmp_path / "no_key.yaml"), "autopilot_link.signing_key_file",
                                                       "not found"],
        ("--target", "tcp://127.0.0.1:9"): ["target_link.uri", "tcp://127.0.0.1:9", "unknown scheme"],
        ("--mavlink", "bogus:1:2"): ["--mavlink bogus:1:2"],
    }
    procs = []
    for i, (args, words) in enumerate(cases.items()):
        mavlink = [] if "--mavlink" in args else ["--mavlink", out]
        log_dir = tmp_path / f"log{i}"
        procs.append((Proc(["-m", "rmpf_link.cli", "run", *args, *mavlink, "--log", str(log_dir), "--auto-engage"]),
                      words, log_dir))
    try:
        for p, words, log_dir in procs:
            assert p.p.wait(timeout=60) == 2, (p.lines, p.err)
            assert p.wait_line("READY", 0.0) is None
            err = "\n".join(p.err)
            assert all(w in err for w in words), (words, err)
            assert "Traceback" not in err
            assert "a passphrase" not in err  # the key file's content never shows
        for p, _, log_dir in procs:
            if "--mavlink" not in p.p.args:
                assert not log_dir.exists()  # refused before the log (and any link) is opened
        assert not select.select([listener], [], [], 0.3)[0], "the daemon sent something"
    finally:
        listener.close()
        for p, _, _ in procs:
            p.stop()
