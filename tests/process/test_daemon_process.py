"""``rmpf-link run`` as a real process against ``rmpf-sim vehicle`` and ``rmpf-sim target`` on loopback."""

from __future__ import annotations

import json
import signal

import pytest

from tests.helpers.procs import Proc, free_port, wait_for


NEAR = (
    "vehicle_sim:\n  initial_pos_ned_m: [90.0, 0.0]\n  initial_heading_rad: -1.57\n"
    "controller:\n  limits:\n    speed_min_m_s: 0.6\n"  # a boat needs way on to turn (config/boat.yaml)
)


def status(log_dir):
    try:
        return json.loads((log_dir / "status.json").read_text())
    except (OSError, ValueError):
        return {}


@pytest.mark.parametrize("kind", ["zenoh", "udp", "mavlink"])
def test_daemon_engages_streams_converges_and_exits_cleanly(tmp_path, kind):
    cfg = tmp_path / "near.yaml"
    cfg.write_text(NEAR)
    mav_port = free_port()
    if kind == "zenoh":
        import socket

        target = f"zenoh://tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    elif kind == "udp":
        target = f"udp://127.0.0.1:{free_port()}"
    else:  # FOLLOW_TARGET in WGS84, converted about the autopilot's EKF origin (GPS_GLOBAL_ORIGIN)
        target = f"mavlink+udp://127.0.0.1:{free_port()}"
    log = tmp_path / "log"
    daemon = Proc(["-m", "rmpf_link.cli", "run", "--config", str(cfg), "--mavlink", f"udpin:127.0.0.1:{mav_port}",
                   "--target", target, "--log", str(log), "--auto-engage"])
    procs = [daemon]
    try:
        assert daemon.wait_line("READY", 20.0), daemon.err
        tgt = Proc(["-m", "sim.cli", "target", "--config", str(cfg), "--target", target])
        veh = Proc(["-m", "sim.cli", "vehicle", "--config", str(cfg), "--mavlink", f"udpout:127.0.0.1:{mav_port}"])
        procs += [tgt, veh]
        assert tgt.wait_line("READY", 20.0) and veh.wait_line("READY", 20.0)
        assert wait_for(lambda: status(log).get("state") == "ENGAGED", 40.0), (status(log), daemon.lines, daemon.err)
        # stays engaged and the error it sees drops below 2 m (it starts ~10 m off the path)
        assert wait_for(lambda: (status(log).get("mpf_error_m") or 99.0) < 2.0, 40.0), status(log)
        engaged_line = daemon.wait_line("STANDBY -> ENGAGED", 1.0)
        assert engaged_line is not None
    finally:
        rc = daemon.stop(signal.SIGTERM)
        for p in procs[1:]:
            p.stop(signal.SIGINT)
    assert rc == 0, daemon.err
    summary = json.loads((log / "summary.json").read_text())
    for key in ("duration_s", "setpoints_sent", "target_samples_accepted", "target_samples_rejected",
                "time_in_state_s", "final_state", "mpf_error_m"):
        assert key in summary
    assert summary["setpoints_sent"] > 100 and summary["target_samples_accepted"] > 10
    assert summary["time_in_state_s"]["ENGAGED"] > 10.0
    assert set(summary["mpf_error_m"]) >= {"last", "rms_last_60s"}
    late = summary["loop"]["lateness_ms"]  # the loop measures its own timing
    assert 0.0 <= late["p50"] <= late["p99"] <= late["max"]
    assert (log / "flight.jsonl").stat().st_size > 0 and (log / "telemetry.tlog").stat().st_size > 0


def test_bad_config_exits_2_before_anything_is_sent(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller:\n  k_eta: -1\n")
    p = Proc(["-m", "rmpf_link.cli", "run", "--config", str(bad), "--mavlink", f"udpout:127.0.0.1:{free_port()}"])
    assert p.p.wait(timeout=30) == 2
    assert any("bad.yaml: controller.k_eta" in line for line in p.err)
    assert not any(line.startswith("READY") for line in p.lines)
    missing = Proc(["-m", "rmpf_link.cli", "run", "--config", str(tmp_path / "nope.yaml")])
    assert missing.p.wait(timeout=30) == 2
    assert any("nope.yaml" in line for line in missing.err)
    usage = Proc(["-m", "rmpf_link.cli", "run", "--no-such-flag"])
    assert usage.p.wait(timeout=30) == 2
