"""``rmpf-link health``: a running daemon's state from its ``status.json`` (for Docker HEALTHCHECK).

The daemon rewrites ``LOGDIR/status.json`` once a second (:mod:`rmpf_link.daemon.status`) with
its state, the autopilot heartbeat age and the time. ``health`` exits 0 when the file is fresh
(``--max-age``) and the autopilot heartbeat is recent, 1 otherwise, 2 on bad usage.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--log", required=True, help="the daemon's log directory (holds status.json)")
    p.add_argument("--max-age", type=float, default=5.0, help="status older than this (s) is unhealthy")
    p.add_argument("--max-heartbeat-age", type=float, default=5.0, help="autopilot heartbeat older than this (s) is unhealthy")


def run(args: argparse.Namespace) -> int:
    path = Path(args.log) / "status.json"
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        print(f"unhealthy: cannot read {path}: {exc}", file=sys.stderr)
        return 1
    age = time.time() - float(data.get("written_unix_s", 0.0))
    hb = data.get("heartbeat_age_s")
    print(f"state={data.get('state')} status_age_s={age:.1f} heartbeat_age_s={hb}")
    if data.get("stopped") or age > args.max_age or hb is None or hb > args.max_heartbeat_age:
        return 1
    return 0
