"""``python -m bench.fleet_host --config FILE [--config FILE ...]``: many SITL vehicles in one process.

Each ``--config`` is a YAML config whose ``vehicle_sim`` section describes one vehicle (its own
``system_id``, start pose and ``mavlink_uri``, e.g. ``udpout:127.0.0.1:PORT``). One real-time
loop on ``time.monotonic()`` serves them all, as ``rmpf-sim vehicle`` serves one: drain each
link, let the vehicle answer, integrate every vehicle up to now, send the telemetry, sleep
until the next integration step of any vehicle. Prints ``READY vehicles=N`` once serving;
exits 0 on SIGTERM/SIGINT.
"""

from __future__ import annotations

import argparse
import os
import signal
import time

os.environ["MAVLINK20"] = "1"
os.environ.setdefault("MAVLINK_DIALECT", "ardupilotmega")

from pymavlink import mavutil  # noqa: E402

from rmpf_link.config import load_config  # noqa: E402
from sim.vehicle import Vehicle  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(prog="python -m bench.fleet_host")
    p.add_argument("--config", action="append", required=True, help="one per vehicle")
    args = p.parse_args()
    stop = {"flag": False}
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.update(flag=True))
    t0 = time.monotonic()
    fleet = []
    for path in args.config:
        cfg = load_config(path).vehicle_sim
        conn = mavutil.mavlink_connection(
            cfg.mavlink_uri, source_system=cfg.system_id, source_component=cfg.component_id, dialect="ardupilotmega"
        )
        fleet.append((Vehicle(cfg, t0), conn))
    print(f"READY vehicles={len(fleet)}", flush=True)
    try:
        while not stop["flag"]:
            now = time.monotonic()
            for vehicle, conn in fleet:
                send = conn.mav.send
                while True:
                    msg = conn.recv_msg()
                    if msg is None:
                        break
                    for reply in vehicle.handle(msg, now):
                        send(reply)
                for out in vehicle.advance(now):
                    send(out)
            wake = min(v.t_s + v.dt_s for v, _ in fleet)
            delay = wake - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)
    finally:
        for _, conn in fleet:
            conn.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
