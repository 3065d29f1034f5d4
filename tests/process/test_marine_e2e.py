"""With no ``--config``: ``rmpf-link run --auto-engage --target "nmea+udp://127.0.0.1:Q?mmsi=N"`` against
``rmpf-sim vehicle``, fed by an AIS source that is not ours (pyais's encoder, here): type 1 every 6 s
on whole UTC seconds, several sentences per datagram separated by CR LF, a second vessel with another
MMSI ~300 m away (its type 1 and a two-sentence type 5 in the same datagrams). Within 170 s the
distance from the boat's controlled point (epsilon = 1 m ahead) to the vessel, minus the 20 m
radius, has an RMS <= 1.5 m over the last 60 s (the run stops as soon as that holds, from 75 s on)."""

from __future__ import annotations

import json
import math
import signal
import socket
import threading
import time

import pytest
from pyais import encode_dict

from rmpf_link.model.geodesy import GeoOrigin, ned_to_wgs84
from tests.helpers.procs import Proc, free_port, wait_for

pytestmark = pytest.mark.slow

MMSI, OTHER = 244123456, 211000042
ORIGIN = GeoOrigin(41.1850, -8.7040, 0.0)  # rmpf-sim vehicle's default home (its EKF origin)
LIMIT_S, FIRST_CHECK_S, PERIOD_S = 170.0, 75.0, 6.0
R_LOITER, SPEED, RADIUS = 60.0, 1.0, 20.0


def vessel_ned(t_unix: float, t0: float) -> tuple[float, float, float]:
    """Our vessel: counter-clockwise on a 60 m circle about the origin at 1 m/s from (60, 0) heading west."""
    phi = -SPEED / R_LOITER * (t_unix - t0)
    return R_LOITER * math.cos(phi), R_LOITER * math.sin(phi), phi - math.pi / 2


class ForeignAisSource(threading.Thread):
    """Sends a datagram on each whole UTC second that is a multiple of 6 s after the start."""

    def __init__(self, port: int, t0: float) -> None:
        super().__init__(daemon=True)
        self.addr, self.t0 = ("127.0.0.1", port), t0
        self.stop_ev = threading.Event()
        self.sent = 0

    def datagram(self, second: float) -> bytes:
        n, e, psi = vessel_ned(second, self.t0)
        lat, lon, _ = ned_to_wgs84((n, e, 0.0), ORIGIN)
        olat, olon, _ = ned_to_wgs84((-150.0, 260.0, 0.0), ORIGIN)  # the other vessel, ~300 m away, at anchor
        ours = {"type": 1, "mmsi": MMSI, "status": 0, "turn": -math.degrees(SPEED / R_LOITER) * 60.0, "speed": SPEED / 0.514444,
                "lon": lon, "lat": lat, "course": math.degrees(psi) % 360.0, "heading": round(math.degrees(psi)) % 360,
                "second": int(second) % 60}  # fmt: skip
        other = {"type": 1, "mmsi": OTHER, "status": 1, "speed": 0.0, "lon": olon, "lat": olat, "course": 0.0, "heading": 12,
                 "second": int(second) % 60}  # fmt: skip
        static = {"type": 5, "mmsi": OTHER, "shipname": "OTHER SHIP", "to_bow": 50, "to_stern": 50, "to_port": 8, "to_starboard": 8}
        lines = encode_dict(other) + encode_dict(ours) + encode_dict(static, seq_id=3)
        return ("\r\n".join(lines) + "\r\n").encode()

    def run(self) -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            k = 0
            while not self.stop_ev.is_set():
                due = math.floor(self.t0) + PERIOD_S * k
                if self.stop_ev.wait(max(0.0, due - time.time())):
                    return
                s.sendto(self.datagram(due), self.addr)
                self.sent += 1
                k += 1


def rms_last_60s(truth_path, mono_to_unix: float, t0: float) -> tuple[float, float]:
    """(RMS of |nose - vessel| - R over the last 60 s of the truth file, seconds covered)."""
    rows = []
    for line in truth_path.read_text().splitlines():
        try:
            r = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line being written
        if r.get("kind") == "state" and r["armed"]:
            rows.append(r)
    if not rows:
        return math.inf, 0.0
    t_end = rows[-1]["t"]
    d = []
    for r in rows:
        if r["t"] >= t_end - 60.0:
            n, e, _ = vessel_ned(r["t"] + mono_to_unix, t0)
            psi = r["heading_rad"]
            nose = (r["pos_ned_m"][0] + math.cos(psi), r["pos_ned_m"][1] + math.sin(psi))
            d.append(math.hypot(nose[0] - n, nose[1] - e) - RADIUS)
    return math.sqrt(sum(x * x for x in d) / len(d)), t_end - rows[0]["t"]


def test_no_config_follows_a_foreign_ais_vessel(tmp_path):
    mav_port, ais_port = free_port(), free_port()
    log, truth = tmp_path / "log", tmp_path / "truth.jsonl"
    mono_to_unix = time.time() - time.monotonic()
    t0 = time.time()
    vehicle = Proc(["-m", "sim.cli", "vehicle", "--mavlink", f"udpout:127.0.0.1:{mav_port}", "--truth", str(truth)])
    procs, source, rc = [vehicle], None, None
    result = (math.inf, 0.0)
    try:
        assert vehicle.wait_line("READY", 20.0), vehicle.err
        daemon = Proc(["-m", "rmpf_link.cli", "run", "--mavlink", f"udpin:127.0.0.1:{mav_port}",
                       "--target", f"nmea+udp://127.0.0.1:{ais_port}?mmsi={MMSI}", "--auto-engage", "--log", str(log)])  # fmt: skip
        procs.append(daemon)
        assert daemon.wait_line("READY", 20.0), daemon.err
        started = time.monotonic()
        source = ForeignAisSource(ais_port, t0)
        source.start()

        def done() -> bool:
            nonlocal result
            elapsed = time.monotonic() - started
            if daemon.p.poll() is not None:
                return True
            if elapsed < FIRST_CHECK_S:
                return False
            result = rms_last_60s(truth, mono_to_unix, t0)
            return result[0] <= 1.5 or elapsed >= LIMIT_S

        wait_for(done, LIMIT_S + 10.0, poll_s=2.0)
        assert daemon.p.poll() is None, daemon.err
        rc = daemon.stop(signal.SIGTERM)
    finally:
        if source is not None:
            source.stop_ev.set()
        for p in reversed(procs):
            p.stop(signal.SIGINT)
    assert rc == 0, daemon.err
    assert result[0] <= 1.5 and result[1] >= 60.0, result
    summary = json.loads((log / "summary.json").read_text())
    assert summary["target_feed"] == {"kind": "ais", "mmsi": MMSI, "name": None}
    assert summary["target_sentences"]["rejected"]["other_vessel"] >= 2 * (source.sent - 1)  # its type 1 and type 5 (2 sentences)
    assert summary["time_in_state_s"]["TARGET_LOST"] == 0.0 and summary["final_state"] == "ENGAGED"
    print(f"rms {result[0]:.3f} m over the last 60 s, after {time.monotonic() - started:.0f} s")
