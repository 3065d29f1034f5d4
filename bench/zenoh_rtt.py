"""Zenoh between two processes on loopback: the round-trip baseline and the one-way floor of the e2e figure.

* Round trip (peer mode, 64 B, ping-pong): the far end (``python -m bench.peers echo``)
  republishes each ping from its callback; this process stamps perf_counter_ns before ``put``
  and when its pong callback sets an event, so the figure includes Python's thread hand-off at
  both ends, as the daemon's target path does.
* One way (:func:`one_way`, the floor of ``e2e_latency_ms_p99``): the e2e figure's own
  publisher (``python -m bench.peers publish``: wire-format target samples, ``time.monotonic()``
  read just before each ``put``) and, in this process, a bare subscriber on the same key with
  the daemon's session config and handler (peer connect, :func:`~rmpf_link.links.zenoh_config.direct_callback`)
  that reads ``time.monotonic()`` on entry: publish to callback, no decoding or fusing.
"""

from __future__ import annotations

import json
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from bench.common import PYTHON, Child, Figures, free_port, summary
from bench.peers import PING_KEY, PONG_KEY
from rmpf_link.codec.wire import decode_sample
from rmpf_link.links import zenoh_config
from rmpf_link.links.base import DEFAULT_KEY_EXPR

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


def one_way(work: Path, window_s: float, rate_hz: float = 20.0, warm_s: float = 1.0) -> dict[str, Any]:
    """Publish (publisher process) to subscriber callback (this process), ms; samples published in the first ``warm_s`` dropped."""
    locator = f"tcp/127.0.0.1:{free_port()}"
    stamps_path = work / "one_way_stamps.json"
    publisher = Child("zenoh_one_way_publisher", [PYTHON, "-m", "bench.peers", "publish", "--listen", locator,
                                                  "--rate", str(rate_hz), "--stamps", str(stamps_path)], work)  # fmt: skip
    arrivals: list[tuple[float, bytes]] = []
    first = threading.Event()
    clock = time.monotonic

    def on_sample(sample: zenoh.Sample) -> None:
        t = clock()
        arrivals.append((t, sample.payload.to_bytes()))
        first.set()

    session = sub = None
    try:
        publisher.wait_line("READY", 20.0)
        session = zenoh_config.open_session(zenoh_config.peer_connect(locator))
        sub = session.declare_subscriber(DEFAULT_KEY_EXPR, zenoh_config.direct_callback(on_sample))
        if not first.wait(15.0):
            raise RuntimeError("no sample from the one-way publisher")
        t_start = clock()
        time.sleep(warm_s + window_s)
        t_end = clock()
    finally:
        if sub is not None:
            sub.undeclare()
        if session is not None:
            session.close()
        publisher.stop()
    stamps = {int(k): v for k, v in json.loads(stamps_path.read_text()).items()}
    lat = []
    for t, payload in arrivals:
        seq = decode_sample(payload).seq
        if seq in stamps and t_start + warm_s <= stamps[seq] <= t_end:
            lat.append(t - stamps[seq])
    return {
        "publish_rate_hz": rate_hz,
        "window_s": window_s,
        "samples": len(lat),
        "publish_to_callback_ms": summary(np.array(lat), 1e3),
        "what": "bench.peers publish (process) -> bare Zenoh subscriber callback (bench process), time.monotonic at both ends",
    }


def run(quick: bool) -> Figures:
    with tempfile.TemporaryDirectory(prefix="bench-zenoh-") as d:
        res = measure(300 if quick else 3000, Path(d))
    return Figures({"baseline_zenoh_rtt_us_p50": res["rtt_us"]["p50"]}, {"baseline_zenoh_rtt_detail": res})
