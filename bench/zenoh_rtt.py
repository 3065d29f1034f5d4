"""Baseline: Zenoh round trip between two processes on loopback (peer mode, 64 B, ping-pong).

The far end (``python -m bench.peers echo``) republishes each ping from its callback; this
process stamps perf_counter_ns before ``put`` and when its pong callback sets an event, so
the figure includes Python's thread hand-off at both ends, as the daemon's target path does.
"""

from __future__ import annotations

import tempfile
import threading
import time
from pathlib import Path

import zenoh

from bench.common import PYTHON, Child, Figures, free_port, summary
from bench.peers import PING_KEY, PONG_KEY
from rmpf_link.links import zenoh_config

PAYLOAD_BYTES = 64


def measure(n: int, work: Path) -> dict:
    locator = f"tcp/127.0.0.1:{free_port()}"
    echo = Child("zenoh_echo", [PYTHON, "-m", "bench.peers", "echo", "--listen", locator], work)
    try:
        echo.wait_line("READY", 20.0)
        session = zenoh_config.open_session(zenoh_config.peer_connect(locator))
        got = threading.Event()
        last = {"seq": -1}

        def on_pong(sample: zenoh.Sample) -> None:
            last["seq"] = int.from_bytes(sample.payload.to_bytes()[:4], "little")
            got.set()

        sub = session.declare_subscriber(PONG_KEY, on_pong)
        pub = session.declare_publisher(PING_KEY, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        pad = bytes(PAYLOAD_BYTES - 4)
        deadline = time.monotonic() + 15.0
        while True:  # until the route exists both ways
            got.clear()
            pub.put((0).to_bytes(4, "little") + pad)
            if got.wait(0.2):
                break
            if time.monotonic() > deadline:
                raise RuntimeError("no pong from the echo peer")
        rtt = []
        lost = 0
        clock = time.perf_counter_ns
        for seq in range(1, n + 1):
            got.clear()
            t0 = clock()
            pub.put(seq.to_bytes(4, "little") + pad)
            if not got.wait(1.0) or last["seq"] != seq:
                lost += 1
                continue
            rtt.append((clock() - t0) / 1e3)
        sub.undeclare()
        session.close()
        return {"rtt_us": summary(rtt), "lost": lost, "payload_bytes": PAYLOAD_BYTES, "mode": "peer, tcp loopback"}
    finally:
        echo.stop()


def run(quick: bool) -> Figures:
    with tempfile.TemporaryDirectory(prefix="bench-zenoh-") as d:
        res = measure(300 if quick else 3000, Path(d))
    return Figures({"baseline_zenoh_rtt_us_p50": res["rtt_us"]["p50"]}, {"baseline_zenoh_rtt_detail": res})
