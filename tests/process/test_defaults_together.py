"""The three programs with no ``--config`` work together: the new user's first try, on loopback.

``rmpf-sim vehicle`` (a rudder boat), then ``rmpf-link run --auto-engage``, then ``rmpf-sim
target``, each on its defaults (ports chosen at run time). The boat starts with the target
south of it while it faces north: the law must not ask it to turn without way on.
"""

from __future__ import annotations

import json
import signal
import time

import pytest

from tests.helpers.procs import Proc, free_port, wait_for

pytestmark = pytest.mark.slow

RUN_S = 120.0


def test_defaults_converge_and_stay_on_the_path(tmp_path):
    mav_port, target_port = free_port(), free_port()
    log = tmp_path / "log"
    vehicle = Proc(["-m", "sim.cli", "vehicle", "--mavlink", f"udpout:127.0.0.1:{mav_port}"])
    procs = [vehicle]
    rc = None
    try:
        assert vehicle.wait_line("READY", 20.0), vehicle.err
        started = time.monotonic()
        daemon = Proc(["-m", "rmpf_link.cli", "run", "--mavlink", f"udpin:127.0.0.1:{mav_port}",
                       "--target", f"udp://127.0.0.1:{target_port}", "--auto-engage", "--log", str(log)])
        procs.append(daemon)
        assert daemon.wait_line("READY", 20.0), daemon.err
        target = Proc(["-m", "sim.cli", "target", "--target", f"udp://127.0.0.1:{target_port}"])
        procs.append(target)
        assert target.wait_line("READY", 20.0), target.err
        assert daemon.wait_line("steering rudder", 20.0), daemon.lines
        wait_for(lambda: time.monotonic() - started >= RUN_S or daemon.p.poll() is not None, RUN_S + 10.0, poll_s=1.0)
        assert daemon.p.poll() is None, daemon.err
        rc = daemon.stop(signal.SIGTERM)
    finally:
        for p in reversed(procs):
            p.stop(signal.SIGINT)
    assert rc == 0, daemon.err
    summary = json.loads((log / "summary.json").read_text())
    assert summary["final_state"] == "ENGAGED"
    assert summary["steering"]["class"] == "rudder" and "SERVO1_FUNCTION 26" in summary["steering"]["reason"]
    assert summary["mpf_error_m"]["rms_last_60s"] <= 1.0, summary["mpf_error_m"]
