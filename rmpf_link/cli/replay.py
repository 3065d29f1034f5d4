"""``rmpf-link replay LOGDIR --foxglove HOST:PORT [--speed X]``: serve a recorded run to Foxglove.

From ``LOGDIR/flight.mcap`` (and later ``flight-N.mcap``), or for older logs from
``flight.jsonl`` with the EKF origin in ``telemetry.tlog`` (:mod:`rmpf_link.viewing.replay`).
Prints ``READY replay=LOGDIR source=mcap|jsonl messages=N foxglove=ws://HOST:PORT`` (the bound
port), starts when the first client subscribes (``--no-wait``: at once), sends at ``--speed``
times real time, then keeps serving ``--linger`` seconds and exits. Exit codes: 0 done or
stopped by SIGINT/SIGTERM, 2 bad usage or a directory that cannot be replayed.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log_dir", metavar="LOGDIR", type=Path, help="a log directory of `rmpf-link run --log`")
    p.add_argument("--foxglove", metavar="HOST:PORT", default="127.0.0.1:8765", help="where to serve (port 0 picks one; default 127.0.0.1:8765)")
    p.add_argument("--speed", type=float, default=1.0, help="times real time (default 1)")
    p.add_argument("--no-wait", action="store_true", help="start at once instead of at the first subscription")
    p.add_argument("--linger", type=float, default=2.0, help="seconds to keep serving after the last message (default 2)")


def _fail(msg: str) -> int:
    print(f"rmpf-link replay: error: {msg}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    from rmpf_link.daemon.stop_signals import StopSignals
    from rmpf_link.viewing.replay import Replay, ReplayError
    from rmpf_link.viewing.sink import parse_host_port

    if not (args.speed > 0.0):
        return _fail(f"--speed {args.speed}: must be > 0")
    try:
        host, port = parse_host_port(args.foxglove)
    except ValueError as exc:
        return _fail(str(exc))
    if not args.log_dir.is_dir():
        return _fail(f"{args.log_dir}: not a directory")
    try:
        replay = Replay(args.log_dir, host, port)
    except (ReplayError, OSError) as exc:
        return _fail(str(exc))
    except RuntimeError as exc:  # the server could not bind
        return _fail(f"--foxglove {args.foxglove}: {exc}")
    stop = StopSignals()
    try:
        print(f"READY replay={args.log_dir} source={replay.source} messages={len(replay)} foxglove=ws://{host}:{replay.port}", flush=True)
        sent = replay.run(args.speed, stop.is_set, stop.wait, wait_for_client=not args.no_wait)
        print(f"replayed {sent} of {len(replay)} messages", flush=True)
        end = time.monotonic() + max(0.0, args.linger)
        while not stop.is_set() and time.monotonic() < end:
            stop.wait(min(0.1, end - time.monotonic()))
    finally:
        replay.close()
        stop.restore()
    return 0
