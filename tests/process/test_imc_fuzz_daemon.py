"""100 000 random and mutated datagrams into the daemon's IMC port: no crash, no setpoint from garbage (issue 23).

The daemon runs with an IMC autopilot link to a port where no vehicle listens and a live target
(``rmpf-sim target``, so it would stream to any vehicle it believed in); the test reads its
IMC port from the READY line and sends datagrams of three kinds: random bytes, valid packets of
every message the daemon reacts to (VehicleState EXTERNAL, EstimatedState, PlanControl START to
the daemon, ...) with bits flipped, bytes cut or spliced (so their CRC fails), and valid packets
with a wrong sync or size. Then it stops the daemon: exit 0, nothing streamed, no vehicle locked,
and every datagram is in a malformed counter of ``summary.json``.
"""

from __future__ import annotations

import json
import random
import socket

from rmpf_link.config.imc import ImcLinkConfig
from rmpf_link.imc import messages as imc
from rmpf_link.imc.codec import ImcCodec
from tests.helpers.procs import Proc, free_port, wait_for

N_DATAGRAMS = 100_000
VEHICLE = 0x0016


def _seeds() -> list[bytes]:
    codec = ImcCodec(VEHICLE, 0)
    daemon = ImcLinkConfig().system_id
    msgs = [
        imc.VehicleState(op_mode=4, control_loops=0x588, maneuver_type=0xFFFF),
        imc.EstimatedState(lat=0.718, lon=-0.152, x=10.0, y=5.0, psi=1.0, vx=1.0),
        imc.Heartbeat(),
        imc.Announce(sys_name="lauv-x", sys_type=2, services="imc+udp://127.0.0.1:1/"),
        imc.PlanControl(type=0, op=0, plan_id="rmpf", dst=daemon, arg=imc.DesiredSpeed(value=1.0)),
        imc.Abort(dst=daemon),
        imc.SetEntityParameters(name="x", params=[imc.EntityParameter(name="a", value="b")]),
    ]
    return [codec.pack(m, 1.7e9) for m in msgs]


def _garbage(rng: random.Random, seeds: list[bytes]) -> bytes:
    """A datagram that holds no valid packet (a mutation that gives a seed back is drawn again)."""
    while True:
        data = _mutation(rng, seeds)
        if not any(seed in data for seed in seeds):
            return data


def _mutation(rng: random.Random, seeds: list[bytes]) -> bytes:
    kind = rng.randrange(4)
    if kind == 0:
        return rng.randbytes(rng.randrange(1, 300))
    data = bytearray(rng.choice(seeds))
    if kind == 1:  # bit flips: the CRC no longer matches
        for _ in range(rng.randrange(1, 4)):
            i = rng.randrange(len(data))
            data[i] ^= 1 << rng.randrange(8)
        return bytes(data)
    if kind == 2:  # cut short, or two packets spliced
        other = rng.choice(seeds)
        cut = rng.randrange(1, len(data))
        return bytes(data[:cut]) + (other[rng.randrange(len(other)) :] if rng.random() < 0.5 else b"")
    data[0:2] = rng.choice([b"\x00\x00", b"\xfe\xfe", b"\x54\x54"])  # no sync
    return bytes(data)


def _accepted(log_dir) -> int:
    try:
        return int(json.loads((log_dir / "status.json").read_text())["target_samples_accepted"])
    except (OSError, ValueError, KeyError):
        return 0


def test_garbage_into_the_daemons_imc_port(tmp_path):
    vehicle_port, target_port = free_port(), free_port()
    held = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # the vehicle's discovery port, as its DUNE would hold it
    held.bind(("127.0.0.1", 0))
    discovery = held.getsockname()[1]
    log_dir = tmp_path / "run"
    target = Proc(["-m", "sim.cli", "target", "--target", f"udp://127.0.0.1:{target_port}"])
    d = Proc(["-m", "rmpf_link.cli", "run", "--autopilot", f"imc+udp://127.0.0.1:{vehicle_port}?discovery={discovery}",
              "--target", f"udp://127.0.0.1:{target_port}", "--auto-engage", "--log", str(log_dir), "--no-mcap"])  # fmt: skip
    try:
        ready = d.wait_line("READY", 30.0)
        assert ready is not None, d.err[-20:]
        port = int(ready.split("imc_port=")[1].split()[0])
        assert wait_for(lambda: _accepted(log_dir) >= 2, 30.0), "the target never reached the daemon"
        rng = random.Random(23)
        seeds = _seeds()
        sent = 0
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
            for k in range(N_DATAGRAMS):
                s.sendto(_garbage(rng, seeds), ("127.0.0.1", port))
                sent += 1
                if k % 100 == 99:  # let the daemon drain (it reads once a tick, 100 ms; its socket buffer would drop the rest)
                    d.wait_line("never", 0.03)
        assert d.p.poll() is None, d.err[-20:]
    finally:
        rc = d.stop()
        target.stop()
        held.close()
    assert rc == 0, d.err[-20:]
    summary = json.loads((log_dir / "summary.json").read_text())
    assert summary["setpoints_sent"] == 0 and summary["target_samples_accepted"] > 0
    ap = summary["autopilot"]
    assert ap["protocol"] == "imc" and ap["vehicle"]["imc_id"] is None and ap["op_modes_seen"] == []
    counters = ap["datagrams"]
    assert counters["packets"] == 0, counters
    malformed = sum(counters[k] for k in ("bad_sync", "truncated", "bad_crc", "bad_payload", "trailing"))
    assert malformed > 0.5 * sent, counters  # most arrive (a busy machine drops some); all that arrive are refused
    assert summary["final_state"] == "DISCONNECTED"
