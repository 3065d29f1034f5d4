"""Ground-truth records as JSON lines, so runs in separate processes can be scored together.

Two kinds of line, each with ``t`` in seconds on the system-wide monotonic clock
(``time.monotonic()`` of the recording process, CLOCK_MONOTONIC on Linux):

* ``{"kind": "state", "t", "pos_ned_m", "heading_rad", "vel_ned_m_s", "speed_m_s",
  "yaw_rate_rad_s", "current_ned_m_s", "d_omega_rad_s", "mode", "custom_mode", "armed",
  "setpoint"}`` -- the vehicle's true state; ``setpoint`` is the last accepted setpoint as
  the autopilot read it (or null);
* ``{"kind": "rx", "t", "msg": TYPE, "fields": {...}, "result"}`` -- a command, mode change
  or setpoint received: its fields, and the ACK result (commands), or ``accepted`` /
  ``ignored`` / ``rejected`` (setpoints).

:class:`TruthRecorder` writes lines and flushes at least every ``flush_interval_s`` of the
time it is given.
"""

from __future__ import annotations

import json
import math
from typing import Any, TextIO

from sim.vehicle import TruthSample


def _finite(x: Any) -> Any:
    """JSON has no NaN: non-finite floats become null."""
    return x if not isinstance(x, float) or math.isfinite(x) else None


def state_record(sample: TruthSample, t_s: float, setpoint: dict[str, Any] | None) -> dict[str, Any]:
    """The ``state`` line of a truth sample taken at ``t_s``."""
    return {
        "kind": "state",
        "t": t_s,
        "pos_ned_m": list(sample.pos_ned_m),
        "heading_rad": sample.heading_rad,
        "vel_ned_m_s": list(sample.vel_ned_m_s),
        "speed_m_s": sample.speed_m_s,
        "yaw_rate_rad_s": sample.yaw_rate_rad_s,
        "current_ned_m_s": list(sample.current_ned_m_s),
        "d_omega_rad_s": sample.d_omega_rad_s,
        "mode": sample.mode,
        "custom_mode": sample.custom_mode,
        "armed": sample.armed,
        "setpoint": None if setpoint is None else {k: _finite(v) for k, v in setpoint.items()},
    }


def rx_record(t_s: float, msg_type: str, fields: dict[str, Any], result: int | str) -> dict[str, Any]:
    """The ``rx`` line of a received command or setpoint."""
    clean = {k: _finite(v) for k, v in fields.items() if k != "mavpackettype"}
    return {"kind": "rx", "t": t_s, "msg": msg_type, "fields": clean, "result": result}


class TruthRecorder:
    """Writes records as JSON lines to ``stream``; flushes when ``flush_interval_s`` has passed."""

    def __init__(self, stream: TextIO, flush_interval_s: float = 1.0) -> None:
        self.stream = stream
        self.flush_interval_s = flush_interval_s
        self._last_flush_s = -math.inf
        self._pending = False
        self.lines = 0

    def write(self, record: dict[str, Any], t_s: float) -> None:
        self.stream.write(json.dumps(record, separators=(",", ":"), allow_nan=False) + "\n")
        self.lines += 1
        self._pending = True
        self.maybe_flush(t_s)

    def maybe_flush(self, t_s: float) -> None:
        """Flush if anything is pending and ``flush_interval_s`` has passed since the last flush."""
        if self._pending and t_s - self._last_flush_s >= self.flush_interval_s:
            self.flush(t_s)

    def flush(self, t_s: float) -> None:
        self.stream.flush()
        self._last_flush_s = t_s
        self._pending = False
