"""``rmpf-link health``: a running daemon's state from its ``status.json`` (for Docker HEALTHCHECK).

The daemon rewrites ``LOGDIR/status.json`` once a second (atomically: write then rename) with its
state, the autopilot heartbeat age and the time. ``health`` exits 0 when the file is fresh
(``--max-age``) and the autopilot heartbeat is recent, 1 otherwise, 2 on bad usage.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

STATUS_PERIOD_S = 1.0


class StatusWriter:
    """Writes ``status.json`` at most once a second (shell: file I/O; times are passed in)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._next_s = -1.0

    def maybe_write(self, now_s: float, wall_s: float, engine: Any) -> None:
        if now_s >= self._next_s:
            self.write(now_s, wall_s, engine)
            self._next_s = now_s + STATUS_PERIOD_S

    def write(self, now_s: float, wall_s: float, engine: Any, stopped: bool = False) -> None:
        g = engine.guidance
        hb = engine.client.heartbeat_age_s(now_s)
        data = {
            "state": g.state.value,
            "stopped": stopped,
            "written_unix_s": wall_s,
            "heartbeat_age_s": hb if hb != float("inf") else None,
            "setpoints_sent": g.setpoints,
            "target_samples_accepted": g.intake.accepted,
            "target_samples_rejected": g.intake.rejected_total,
            "target_samples_lost": g.intake.lost_seq,
            "mpf_error_m": g.last_error_m,
            "pid": os.getpid(),
        }
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data) + "\n")
        os.replace(tmp, self.path)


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
