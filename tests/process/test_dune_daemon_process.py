"""``rmpf-link run --autopilot imc+udp://...`` against the SITL's DUNE LAUV, over real UDP sockets (issue 23).

Three processes on free loopback ports (the SITL vehicle, the target simulator, the daemon) and a
Neptus-like node in the test, which announces itself to the vehicle's discovery port and
heartbeats, as Neptus does, so the vehicle sends it its EstimatedState and VehicleState:

- the daemon engages (EXTERNAL while it streams), converges, and on SIGTERM releases the loops:
  the vehicle is back in SERVICE within its supervisor's period (1 s) and 0.5 s of the SIGTERM;
- an operator's plan start and an Abort each end the engagement within 0.5 s and the loops stay
  off; an operator's PlanControl START addressed to the daemon engages it again (the hand-over);
- a supervisor that refuses external control gets the plain-words message (log, LogBookEntry to
  the console, summary.json) and no crash.
"""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest

from rmpf_link.imc import messages as imc
from rmpf_link.imc.spec import PC_REQUEST, PC_START, PC_STOP, PC_SUCCESS, VS_EXTERNAL, VS_MANEUVER, VS_SERVICE
from sim.autopilot.dune import SUPERVISOR_PERIOD_S
from tests.helpers.imc import VEHICLE_ID, Node, Sitl, node, nodes  # noqa: F401 (nodes: a fixture)
from tests.helpers.procs import ROOT, Proc, free_port

LAUV = ROOT / "config" / "lauv.yaml"
NEPTUS = 0x4001
DAEMON_ID = 0x4252


class Stack:
    """The SITL (already started), the target simulator and the daemon, with the daemon's IMC port."""

    def __init__(self, tmp_path: Path, sitl: Sitl, config: Path | None = LAUV, engage: bool = True) -> None:
        self.sitl = sitl
        self.log = tmp_path / "run"
        target_port = free_port()
        self.target = Proc(["-m", "sim.cli", "target", "--target", f"udp://127.0.0.1:{target_port}"])
        args = ["--autopilot", sitl.uri, "--target", f"udp://127.0.0.1:{target_port}", "--log", str(self.log), "--no-mcap"]
        args += ["--config", str(config)] if config is not None else []
        self.daemon = Proc(["-m", "rmpf_link.cli", "run", *args, *(["--auto-engage"] if engage else [])])
        ready = self.daemon.wait_line("READY", 30.0)
        assert ready is not None, self.daemon.err[-20:]
        self.daemon_port = int(ready.split("imc_port=")[1].split()[0])

    def events(self) -> list[tuple[float, str]]:
        out = []
        path = self.log / "flight.jsonl"
        for line in path.read_text().splitlines() if path.exists() else []:
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if rec.get("kind") == "event":
                out.append((rec["t"], rec["text"]))
        return out

    def summary(self) -> dict:
        return json.loads((self.log / "summary.json").read_text())

    def stop(self) -> int:
        rc = self.daemon.stop()
        self.target.stop()
        return rc


def _ended_after(stack: Stack, t0: float) -> float | None:
    """When the daemon left a streaming state for STANDBY after ``t0`` (its flight log, the host's monotonic clock)."""
    for t, text in stack.events():
        if t >= t0 and text.startswith(("ENGAGED -> STANDBY", "ENGAGING -> STANDBY")):
            return t
    return None


def _loops_stay_off(neptus: Node, mode: int, seconds: float) -> None:
    """For ``seconds``: the vehicle stays in ``mode`` and no loop of the daemon's comes back on."""
    t0 = time.monotonic()
    neptus.pump(seconds)
    states = [m for _, m in neptus.got("VehicleState", t0)]
    assert states and all(m.op_mode == mode for m in states), [(m.op_mode, m.control_loops) for m in states]
    if mode == VS_SERVICE:
        assert all(m.control_loops == 0 for m in states), [m.control_loops for m in states]


def test_engages_converges_and_releases_on_stop(tmp_path, nodes):
    sitl = Sitl(tmp_path, estimated_state_rate_hz=20.0)
    neptus = node(nodes, sitl, NEPTUS, "neptus")
    neptus.join()
    stack = Stack(tmp_path, sitl)
    try:
        assert neptus.pump(40.0, until=neptus.mode_seen(VS_EXTERNAL)), stack.daemon.lines[-20:]
        assert neptus.got("EstimatedState")
        neptus.pump(90.0)  # it converges in ~30 s; rms_last_60s is over the last minute
        t_stop = time.monotonic()
        stack.daemon.p.send_signal(signal.SIGTERM)  # not Proc.stop(): it waits for the exit, and the node would read
        # the VehicleState only after the daemon's whole shutdown (summary, MCAP), stamping that instead of the release
        assert neptus.pump(3.0, until=neptus.mode_seen(VS_SERVICE, t_stop))
        t_service, _ = neptus.first(VS_SERVICE, t_stop)
        # the vehicle's supervisor turns to SERVICE at its first once-a-second check with every loop off: the
        # release's own delay (0.5 s, as the hand-overs below) and up to one supervisor period (1.0009 s measured)
        assert t_service - t_stop <= SUPERVISOR_PERIOD_S + 0.5
    finally:
        rc = stack.stop()
        sitl.proc.stop()
    assert rc == 0
    s = stack.summary()
    ap = s["autopilot"]
    assert ap["protocol"] == "imc" and "EXTERNAL" in ap["op_modes_seen"] and ap["releases"] == 1
    assert s["steering"]["class"] == "rudder"
    assert s["mpf_error_m"]["rms_last_60s"] <= 0.8
    assert (stack.log / "telemetry.lsf").stat().st_size > 0


def test_plan_start_and_abort_end_the_engagement_and_the_loops_stay_off(tmp_path, nodes):
    sitl = Sitl(tmp_path, boot_s=0.5)
    neptus = node(nodes, sitl, NEPTUS, "neptus")
    neptus.join()
    stack = Stack(tmp_path, sitl)
    try:
        assert neptus.pump(30.0, until=neptus.mode_seen(VS_EXTERNAL)), stack.daemon.lines[-20:]
        # an operator starts a plan on the vehicle: MANEUVER; the daemon lets go at once
        t_plan = time.monotonic()
        neptus.send(imc.PlanControl(type=PC_REQUEST, op=PC_START, request_id=1, plan_id="survey"))
        assert neptus.pump(5.0, until=lambda: _ended_after(stack, t_plan) is not None)
        assert _ended_after(stack, t_plan) - t_plan <= 0.5  # type: ignore[operator]
        _loops_stay_off(neptus, VS_MANEUVER, 3.0)
        neptus.send(imc.PlanControl(type=PC_REQUEST, op=PC_STOP, request_id=2, plan_id="survey"))
        _loops_stay_off(neptus, VS_SERVICE, 4.0)  # the daemon does not take the loops back by itself
        # the hand-over: a PlanControl START addressed to the daemon engages it again, and is answered
        t_handover = time.monotonic()
        neptus.send(imc.PlanControl(type=PC_REQUEST, op=PC_START, request_id=3, plan_id="follow"), port=stack.daemon_port, dst=DAEMON_ID)
        assert neptus.pump(15.0, until=neptus.mode_seen(VS_EXTERNAL, t_handover)), stack.daemon.lines[-20:]
        replies = [m for _, m in neptus.got("PlanControl", t_handover) if m.src == DAEMON_ID]
        assert replies and replies[0].type == PC_SUCCESS and replies[0].request_id == 3
        # an Abort: every loop off, SERVICE; the daemon lets go at once
        neptus.pump(2.0)
        t_abort = time.monotonic()
        neptus.send(imc.Abort())
        assert neptus.pump(5.0, until=lambda: _ended_after(stack, t_abort) is not None)
        assert _ended_after(stack, t_abort) - t_abort <= 0.5  # type: ignore[operator]
        _loops_stay_off(neptus, VS_SERVICE, 4.0)
    finally:
        rc = stack.stop()
        sitl.proc.stop()
    assert rc == 0
    ap = stack.summary()["autopilot"]
    assert ap["take_overs"] == 2 and ap["engagements"] == 2 and ap["operator_requests"] == 1
    assert "Abort" in ap["last_engagement_ended"] or "another node" in ap["last_engagement_ended"]


@pytest.mark.parametrize("with_config", [True, False], ids=["lauv_yaml", "defaults"])
def test_a_refusal_is_said_in_plain_words(tmp_path, nodes, with_config):
    sitl = Sitl(tmp_path, boot_s=0.5, allows_external_control=False)
    neptus = node(nodes, sitl, NEPTUS, "neptus")
    neptus.join()
    stack = Stack(tmp_path, sitl, LAUV if with_config else None)
    try:
        neptus.send(imc.Heartbeat(), port=stack.daemon_port)  # the daemon now knows where this console is
        assert neptus.pump(40.0, until=lambda: any("Allows External Control" in x for x in stack.daemon.lines)), stack.daemon.lines[-20:]
        neptus.send(imc.Heartbeat(), port=stack.daemon_port)
        assert neptus.pump(3.0, until=lambda: any("Allows External Control" in m.text for _, m in neptus.got("LogBookEntry")))
        _loops_stay_off(neptus, VS_SERVICE, 3.0)
        assert stack.daemon.p.poll() is None
    finally:
        rc = stack.stop()
        sitl.proc.stop()
    assert rc == 0
    s = stack.summary()
    assert "Allows External Control = true" in s["autopilot"]["external_control_refused"]
    assert s["final_state"] == "STANDBY"
