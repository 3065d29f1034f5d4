"""``python -m bench.mavfloor --listen udpin:HOST:PORT [--rate HZ]``: a bare MAVLink 2 telemetry reader.

The floor of ``daemon_cpu_percent_10hz`` (issue 26): what receiving and parsing the rig
vehicle's telemetry costs with nothing else. pymavlink only, none of our code: a ``udpin``
connection (the daemon's kind), woken at ``--rate`` like the daemon's loop (sleeping until each
deadline), every datagram that has arrived read with the connection's ``recv`` and parsed with
the codec's ``parse_buffer`` (what the daemon's transport does), a HEARTBEAT sent once a
second (as the daemon does). Prints READY, runs until SIGTERM or SIGINT, exit 0.
"""

from __future__ import annotations

import argparse
import os
import signal
import time

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink.mavutil, as rmpf_link.links.mavlink_transport
os.environ.setdefault("MAVLINK_DIALECT", "ardupilotmega")

from pymavlink import mavutil  # noqa: E402

GCS_SYSTEM = 255
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8


def run(listen: str, rate_hz: float) -> None:
    """Read and parse until a stop signal."""
    stop = {"now": False}

    def on_signal(*_: object) -> None:
        stop["now"] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    conn = mavutil.mavlink_connection(listen, source_system=GCS_SYSTEM, dialect="ardupilotmega")
    period = 1.0 / rate_hz
    next_tick = time.monotonic()
    next_heartbeat = next_tick
    print("READY", flush=True)
    while not stop["now"]:
        now = time.monotonic()
        if next_tick > now:
            time.sleep(next_tick - now)
        next_tick += period
        while True:
            data = conn.recv()
            if not data:
                break
            conn.mav.parse_buffer(data)
        if now >= next_heartbeat:  # udpin answers the address it last heard (nothing before)
            conn.mav.heartbeat_send(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0, 0)
            next_heartbeat = now + 1.0
    conn.close()


def main() -> int:
    p = argparse.ArgumentParser(prog="python -m bench.mavfloor")
    p.add_argument("--listen", required=True, help="a pymavlink udpin: connection string")
    p.add_argument("--rate", type=float, default=10.0, help="wake-ups per second (default 10, the daemon's)")
    a = p.parse_args()
    if not a.rate > 0:
        p.error("--rate must be > 0")
    run(a.listen, a.rate)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
