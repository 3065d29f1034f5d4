"""``LOGDIR/status.json``: the running daemon's state, rewritten once a second for ``rmpf-link health``.

The file holds the engagement state, whether the daemon stopped, the wall time it was written,
the autopilot heartbeat age, the target link's counters and which feed (and vessel) the target is. It is written atomically (write a
temporary file, then rename), so a reader never sees a torn file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

STATUS_PERIOD_S = 1.0


class StatusWriter:
    """Writes ``status.json`` at most once a second (shell: file I/O; times are passed in)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._next_s = -1.0

    def maybe_write(self, now_s: float, wall_s: float, engine: Any) -> None:
        """Write if ``STATUS_PERIOD_S`` has passed since the last write (``now_s`` on the daemon's clock)."""
        if now_s >= self._next_s:
            self.write(now_s, wall_s, engine)
            self._next_s = now_s + STATUS_PERIOD_S

    def write(self, now_s: float, wall_s: float, engine: Any, stopped: bool = False) -> None:
        """Write the engine's state now; ``wall_s`` (Unix time) is what ``health`` ages the file by."""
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
            "target_feed": engine.target_feed(),  # which feed and vessel (docs/marine.md)
            "mpf_error_m": g.last_error_m,
            "pid": os.getpid(),
        }
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data) + "\n")
        os.replace(tmp, self.path)
