"""Helper processes the benchmarks start (``python -m bench.peers KIND ...``); each prints ``READY`` when serving.

* ``echo --listen LOCATOR``: Zenoh peer that republishes every ``bench/ping`` sample on
  ``bench/pong`` from its callback (the far end of the round-trip baseline);
* ``publish --listen LOCATOR --rate HZ --stamps FILE``: Zenoh peer publishing wire-format
  target samples (the paper loiter) on the target key; just before each ``put`` it reads
  ``time.monotonic()`` and, at SIGTERM, writes ``{seq: t_monotonic_s}`` as JSON to FILE;
* ``team-publish --connect LOCATOR --index I --rate HZ --slot-hz S``: Zenoh client publishing
  80-byte payloads on ``bench/team/I`` at a mean of HZ a second, at random times (``--slot-hz 0``)
  or, as team members do, at the instants of the grid of UNIX time of S slots a second (each slot
  taken with probability HZ / S) (:func:`~rmpf_link.guidance.team_schedule.slot_wait_s`);
* ``team-listen --connect LOCATOR [--handler ring|callback]``: Zenoh client subscribed to
  ``bench/team/*`` that does nothing with what it gets, the process whose CPU ``bench.team_slots``
  reads: ``ring`` (the daemon's) takes the samples from a ``RingChannel`` of
  :data:`~rmpf_link.links.team.RECEIVE_CAPACITY` ten times a second, as the daemon's loop does at
  its ticks; ``callback`` gets each in a Python callback on Zenoh's receiving thread;

All run until SIGTERM/SIGINT and exit 0.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import signal
import threading
import time

import zenoh

from rmpf_link.codec.wire import TargetSample, encode_sample
from rmpf_link.guidance.team_schedule import slot_wait_s
from rmpf_link.links import zenoh_config
from rmpf_link.links.base import DEFAULT_KEY_EXPR
from rmpf_link.links.team import RECEIVE_CAPACITY
from sim.trajectories.closed_form import ExactLoiter

PING_KEY, PONG_KEY = "bench/ping", "bench/pong"
TEAM_KEY = "bench/team"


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


def team_publish(locator: str, index: int, rate_hz: float, slot_hz: float) -> int:
    stop = _stop_event()
    session = zenoh_config.open_session(zenoh_config.client_connect(locator))
    pub = session.declare_publisher(f"{TEAM_KEY}/{index}", congestion_control=zenoh.CongestionControl.DROP, express=True)
    rnd = random.Random(index)
    payload = bytes(80)
    print(f"READY team-publish={index}", flush=True)
    while True:
        if slot_hz > 0.0:  # the next slot's instant; taken with probability rate / slot rate
            wait_s, go = 1e-3 + slot_wait_s(time.time() + 1e-3, slot_hz), rnd.random() < rate_hz / slot_hz
        else:
            wait_s, go = rnd.expovariate(rate_hz), True
        if stop.wait(max(0.0, wait_s)):
            break
        if go:
            pub.put(payload)
    session.close()
    return 0


def team_listen(locator: str, handler: str) -> int:
    stop = _stop_event()
    session = zenoh_config.open_session(zenoh_config.client_connect(locator))
    key = f"{TEAM_KEY}/*"
    if handler == "callback":
        sub = session.declare_subscriber(key, zenoh_config.direct_callback(lambda sample: sample.payload.to_bytes()))
    else:
        sub = session.declare_subscriber(key, zenoh.handlers.RingChannel(RECEIVE_CAPACITY))
    print("READY team-listen", flush=True)
    while not stop.wait(0.1):  # the daemon's 10 Hz ticks
        if handler == "ring":
            while (sample := sub.try_recv()) is not None:
                sample.payload.to_bytes()
    sub.undeclare()
    session.close()
    return 0


def main() -> int:
    p = argparse.ArgumentParser(prog="python -m bench.peers")
    p.add_argument("kind", choices=["echo", "publish", "team-publish", "team-listen"])
    p.add_argument("--listen", help="echo, publish: Zenoh locator, e.g. tcp/127.0.0.1:PORT")
    p.add_argument("--connect", help="team-*: the router's Zenoh locator")
    p.add_argument("--rate", type=float, default=20.0, help="publish, team-publish: messages per second")
    p.add_argument("--stamps", default="stamps.json", help="publish: where to write {seq: t_monotonic_s}")
    p.add_argument("--index", type=int, default=0, help="team-publish: the key's member index")
    p.add_argument("--slot-hz", type=float, default=0.0, help="team-publish: slots a second (0: random times)")
    p.add_argument("--handler", choices=["ring", "callback"], default="ring", help="team-listen: how samples are taken")
    a = p.parse_args()
    if a.kind.startswith("team-"):
        if not a.connect:
            p.error(f"{a.kind} needs --connect")
        if a.kind == "team-listen":
            return team_listen(a.connect, a.handler)
        if not (a.rate > 0 and math.isfinite(a.rate)) or not (a.slot_hz == 0 or a.slot_hz >= a.rate):
            p.error("--rate must be > 0 and --slot-hz 0 or at least --rate")
        return team_publish(a.connect, a.index, a.rate, a.slot_hz)
    if not a.listen:
        p.error(f"{a.kind} needs --listen")
    if a.kind == "echo":
        return echo(a.listen)
    if not (a.rate > 0 and math.isfinite(a.rate)):
        p.error("--rate must be > 0")
    return publish(a.listen, a.rate, a.stamps)


if __name__ == "__main__":
    raise SystemExit(main())
