"""``python -m bench.sleeploop --rate HZ --duration S --out FILE [--start-at T]``: a bare fixed-rate sleep loop.

The floor of the loop-jitter figures: the daemon's deadline schedule (tick k is due at
``start + k / rate``; sleep until the deadline, no work in the tick) with nothing else, in
a process of its own that imports only the standard library. ``--start-at`` is a
``time.monotonic()`` instant (CLOCK_MONOTONIC is system-wide), so several loops started one
after the other tick over the same window. The tick times (``time.monotonic()`` read when a
deadline is reached, as the daemon stamps its flight-log ticks) go to FILE as a JSON list;
exit 0.
"""

from __future__ import annotations

import argparse
import gc
import json
import time

DEADLINE_SLACK_S = 1e-6  # as rmpf_link.daemon.loop: a deadline this close counts as reached


def run(rate_hz: float, duration_s: float, start_at: float | None) -> list[float]:
    period = 1.0 / rate_hz
    n = int(duration_s * rate_hz) + 1
    ticks = [0.0] * n
    clock, sleep = time.monotonic, time.sleep
    start = clock() if start_at is None else start_at
    gc.freeze()  # as the daemon's loop does
    for k in range(n):
        deadline = start + k * period
        while True:
            remaining = deadline - clock()
            if remaining <= DEADLINE_SLACK_S:
                break
            sleep(remaining)
        ticks[k] = clock()
    return ticks


def main() -> int:
    p = argparse.ArgumentParser(prog="python -m bench.sleeploop")
    p.add_argument("--rate", type=float, required=True, help="ticks per second")
    p.add_argument("--duration", type=float, required=True, help="seconds of ticking")
    p.add_argument("--start-at", type=float, default=None, help="time.monotonic() of the first deadline")
    p.add_argument("--out", required=True, help="where to write the tick times (JSON list)")
    a = p.parse_args()
    if not (a.rate > 0 and a.duration > 0):
        p.error("--rate and --duration must be > 0")
    ticks = run(a.rate, a.duration, a.start_at)
    with open(a.out, "w", encoding="utf-8") as f:
        json.dump(ticks, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
