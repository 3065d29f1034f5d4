"""Helper processes the benchmarks start (``python -m bench.peers KIND ...``); each prints ``READY`` when serving.

* ``echo --listen LOCATOR``: Zenoh peer that republishes every ``bench/ping`` sample on
  ``bench/pong`` from its callback (the far end of the round-trip baseline);
* ``publish --listen LOCATOR --rate HZ --stamps FILE``: Zenoh peer publishing wire-format
  target samples (the paper loiter) on the target key; just before each ``put`` it reads
  ``time.monotonic()`` and, at SIGTERM, writes ``{seq: t_monotonic_s}`` as JSON to FILE;

All run until SIGTERM/SIGINT and exit 0.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import threading
import time

import zenoh

from rmpf_link.codec.wire import TargetSample, encode_sample
from rmpf_link.links import zenoh_config
from rmpf_link.links.base import DEFAULT_KEY_EXPR
from sim.trajectories.closed_form import ExactLoiter

PING_KEY, PONG_KEY = "bench/ping", "bench/pong"


def _stop_event() -> threading.Event:
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def echo(locator: str) -> int:
    stop = _stop_event()
    session = zenoh_config.open_session(zenoh_config.peer_listen(locator))
    pong = session.declare_publisher(PONG_KEY, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
    sub = session.declare_subscriber(PING_KEY, lambda sample: pong.put(sample.payload.to_bytes()))
    print(f"READY echo={locator}", flush=True)
    while not stop.wait(0.5):
        pass
    sub.undeclare()
    session.close()
    return 0


def publish(locator: str, rate_hz: float, stamps_path: str) -> int:
    stop = _stop_event()
    session = zenoh_config.open_session(zenoh_config.peer_listen(locator))
    pub = session.declare_publisher(
        DEFAULT_KEY_EXPR, congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.INTERACTIVE_HIGH, express=True
    )
    loiter = ExactLoiter()
    stamps: dict[int, float] = {}
    print(f"READY publish={locator}", flush=True)
    t0 = time.monotonic()
    k = 0
    while not stop.is_set():
        due = t0 + k / rate_hz
        if stop.wait(max(0.0, due - time.monotonic())):
            break
        truth = loiter.at(k / rate_hz)
        payload = encode_sample(
            TargetSample(k, time.time(), "ned", truth.pos_ned_m, truth.heading_rad, None, None, 1)  # type: ignore[arg-type]
        )
        stamps[k] = time.monotonic()
        pub.put(payload)
        k += 1
    session.close()
    with open(stamps_path, "w", encoding="utf-8") as f:
        json.dump(stamps, f)
    return 0


def main() -> int:
    p = argparse.ArgumentParser(prog="python -m bench.peers")
    p.add_argument("kind", choices=["echo", "publish"])
    p.add_argument("--listen", required=True, help="Zenoh locator, e.g. tcp/127.0.0.1:PORT")
    p.add_argument("--rate", type=float, default=20.0, help="publish: samples per second")
    p.add_argument("--stamps", default="stamps.json", help="publish: where to write {seq: t_monotonic_s}")
    a = p.parse_args()
    if a.kind == "echo":
        return echo(a.listen)
    if not (a.rate > 0 and math.isfinite(a.rate)):
        p.error("--rate must be > 0")
    return publish(a.listen, a.rate, a.stamps)


if __name__ == "__main__":
    raise SystemExit(main())
