"""``python -m bench.team_slots [--window S] [--json FILE]``: what a team member pays per message heard.

Why team messages leave in slots (docs/team.md, "When a member publishes" and "Cost"): on
loopback, ``rmpf-link router``, 19 publishers (``python -m bench.peers team-publish``, one process
each, as 19 neighbours) at the rate a member of a team of 20 publishes on a clean link
(``RATE_HZ``, 12.4 messages a second heard), and ``LISTENERS`` listeners that do nothing with what
they receive (``team-listen``). For each arrival pattern and way of taking the samples, the
listeners' mean CPU from ``/proc`` over the window, less their idle CPU before any publisher
started, divided by the messages heard: microseconds of CPU per message. Patterns: random times
(``slot_hz`` 0, what each member's own event times give), the team's 5 Hz slots (the default
``team.publish_rate_hz``) and 1 s slots (for scale), each with the daemon's handler (``ring``: a
Zenoh ring channel taken at 10 Hz ticks) and a Python callback on Zenoh's receiving thread
(``callback``, the daemon's before). Not part of ``python -m bench``'s families (about 9
minutes); prints JSON. CPU ticks are 10 ms, hence several listeners and long windows.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

from bench.common import PYTHON, Child, cli, cpu_seconds, free_port, stop_all

PUBLISHERS = 19
RATE_HZ = 0.65  # messages a second per member: a team of 20 on a clean link (bench fleet's team)
LISTENERS = 4
PATTERNS = tuple((slot_hz, handler) for handler in ("ring", "callback") for slot_hz in (0.0, 5.0, 1.0))


def _cpu_pct(pids: list[int], window_s: float) -> float:
    c0, t0 = sum(cpu_seconds(p) for p in pids), time.monotonic()
    time.sleep(window_s)
    c1, t1 = sum(cpu_seconds(p) for p in pids), time.monotonic()
    return 100.0 * (c1 - c0) / (t1 - t0) / len(pids)


def measure(work: Path, slot_hz: float, handler: str, window_s: float) -> dict[str, Any]:
    locator = f"tcp/127.0.0.1:{free_port()}"
    children: list[Child] = []
    try:
        router = Child("router", cli("rmpf-link", "router", "--listen", locator), work)
        children.append(router)
        router.wait_line("READY", 30.0)
        listeners = [Child(f"listen{i}", [PYTHON, "-m", "bench.peers", "team-listen", "--connect", locator, "--handler", handler], work) for i in range(LISTENERS)]
        children += listeners
        for c in listeners:
            c.wait_line("READY", 30.0)
        time.sleep(2.0)
        idle = _cpu_pct([c.pid for c in listeners], window_s / 2)
        pubs = [
            Child(f"pub{i}", [PYTHON, "-m", "bench.peers", "team-publish", "--connect", locator, "--index", str(i),
                              "--rate", str(RATE_HZ), "--slot-hz", str(slot_hz)], work)
            for i in range(PUBLISHERS)
        ]  # fmt: skip
        children += pubs
        for c in pubs:
            c.wait_line("READY", 30.0)
        time.sleep(3.0)
        busy = _cpu_pct([c.pid for c in listeners], window_s)
    finally:
        stop_all(children)
    heard_per_s = PUBLISHERS * RATE_HZ
    return {
        "slot_hz": slot_hz,
        "handler": handler,
        "messages_heard_per_s": round(heard_per_s, 2),
        "listener_idle_cpu_percent": round(idle, 3),
        "listener_cpu_percent": round(busy, 3),
        "cpu_us_per_message": round((busy - idle) / 100.0 / heard_per_s * 1e6, 1),
    }


def main() -> int:
    p = argparse.ArgumentParser(prog="python -m bench.team_slots")
    p.add_argument("--window", type=float, default=60.0, help="seconds of CPU measured per pattern")
    p.add_argument("--json", help="also write the JSON here")
    a = p.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-team-slots-") as d:
        out = {"publishers": PUBLISHERS, "rate_hz_each": RATE_HZ, "listeners": LISTENERS, "window_s": a.window,
               "patterns": [measure(Path(d), s, h, a.window) for s, h in PATTERNS]}  # fmt: skip
    text = json.dumps(out, indent=2)
    print(text)
    if a.json:
        Path(a.json).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
