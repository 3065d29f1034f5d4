"""``rmpf-sim vehicle``: the SITL vehicle as a process, serving MAVLink 2 in real time.

``--mavlink`` is a pymavlink connection string from the vehicle's side: ``udpout:HOST:PORT``
sends to a ground station/companion listening with ``udpin:HOST:PORT`` (and hears its
replies), ``udpin:HOST:PORT`` waits for a peer, ``tcpin:HOST:PORT`` serves one TCP client,
``tcp:HOST:PORT`` connects to one. The simulated clock is ``time.monotonic()``: the plant
steps on the grid t0 + k dt, so the loop does not drift. Prints ``READY mavlink=URI
sysid=N`` once it serves; exits 0 on SIGINT/SIGTERM after closing its link and truth
file, 2 on bad usage or configuration.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from types import FrameType
from typing import Any, TextIO

from rmpf_link.config import ConfigError, load_config
from sim.truth import TruthRecorder, rx_record, state_record
from sim.vehicle import Vehicle

URI_SCHEMES = ("udpout:", "udpin:", "tcpin:", "tcp:")
RECORDED = ("COMMAND_LONG", "COMMAND_INT", "SET_MODE", "SET_POSITION_TARGET_LOCAL_NED")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", help="YAML configuration (section vehicle_sim); default: built-in defaults")
    parser.add_argument(
        "--mavlink",
        metavar="URI",
        help="pymavlink connection string, vehicle side (default: vehicle_sim.mavlink_uri, udpout:127.0.0.1:14551)",
    )
    parser.add_argument("--truth", metavar="FILE", help="record ground truth as JSON lines (time.monotonic() seconds)")


def parse_uri(uri: str) -> tuple[str, str, int]:
    """(scheme, host, port) of a supported connection string; ValueError with the reason otherwise."""
    scheme = next((s for s in URI_SCHEMES if uri.startswith(s)), None)
    if scheme is None:
        raise ValueError(f"expected one of {', '.join(s + 'HOST:PORT' for s in URI_SCHEMES)}")
    host, sep, port = uri[len(scheme) :].rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError("expected HOST:PORT with a port in 1..65535")
    return scheme[:-1], host, int(port)


def _fail(message: str) -> int:
    print(f"rmpf-sim vehicle: {message}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    try:
        cfg = load_config(args.config).vehicle_sim
    except ConfigError as exc:
        return _fail(str(exc))
    uri = args.mavlink or cfg.mavlink_uri
    try:
        parse_uri(uri)
    except ValueError as exc:
        return _fail(f"--mavlink {uri!r}: {exc}")
    key = None
    if cfg.signing_key_file is not None:
        from rmpf_link.codec.keys import KeyFileError, load_key_file

        try:
            key = load_key_file(cfg.signing_key_file)
        except KeyFileError as exc:
            return _fail(f"vehicle_sim.signing_key_file: {exc}")
    truth_file: TextIO | None = None
    if args.truth:
        try:
            truth_file = open(args.truth, "w", encoding="utf-8")
        except OSError as exc:
            return _fail(f"--truth {args.truth!r}: cannot open ({exc.strerror})")
    os.environ["MAVLINK20"] = "1"  # before pymavlink.mavutil is imported: speak MAVLink 2 from the start
    os.environ.setdefault("MAVLINK_DIALECT", "ardupilotmega")
    from pymavlink import mavutil

    from rmpf_link.links.mavlink_transport import harden_signing

    try:
        conn = mavutil.mavlink_connection(
            uri, source_system=cfg.system_id, source_component=cfg.component_id, dialect="ardupilotmega"
        )
    except (OSError, ValueError) as exc:
        if truth_file is not None:
            truth_file.close()
        return _fail(f"--mavlink {uri!r}: {exc}")
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True)
        harden_signing(conn.mav)
    try:
        return _serve(cfg, conn, uri, truth_file)
    finally:
        conn.close()
        if truth_file is not None:
            truth_file.close()


def _serve(cfg: Any, conn: Any, uri: str, truth_file: TextIO | None) -> int:
    stop = {"flag": False}

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop["flag"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    vehicle = Vehicle(cfg, time.monotonic())
    ap = vehicle.autopilot
    recorder = TruthRecorder(truth_file) if truth_file is not None else None
    truth_dt = 1.0 / cfg.truth_rate_hz
    next_truth = vehicle.t_s
    send = conn.mav.send
    print(f"READY mavlink={uri} sysid={cfg.system_id}", flush=True)
    while not stop["flag"]:
        now = time.monotonic()
        while True:
            msg = conn.recv_msg()
            if msg is None:
                break
            before = ap.last_setpoint
            ignored, rejected = ap.counters["setpoints_ignored"], ap.counters["setpoints_rejected"]
            replies = vehicle.handle(msg, now)
            for reply in replies:
                send(reply)
            if recorder is not None and msg.get_type() in RECORDED:
                recorder.write(rx_record(now, msg.get_type(), msg.to_dict(), _result(ap, replies, before, ignored, rejected)), now)
        for out in vehicle.advance(now):
            send(out)
        if recorder is not None:
            if vehicle.t_s >= next_truth:
                recorder.write(state_record(vehicle.truth(), vehicle.t_s, ap.last_setpoint), vehicle.t_s)
                next_truth += truth_dt
                if next_truth <= vehicle.t_s:
                    next_truth = vehicle.t_s + truth_dt
            recorder.maybe_flush(now)
        delay = vehicle.t_s + vehicle.dt_s - time.monotonic()
        if delay > 0.0:
            time.sleep(delay)
    if recorder is not None:
        recorder.flush(time.monotonic())
    print(f"rmpf-sim vehicle: stopped; counters {json.dumps(ap.counters)}", file=sys.stderr)
    return 0


def _result(ap: Any, replies: list[Any], before: Any, ignored: int, rejected: int) -> int | str:
    """The outcome of one received command (its ACK result) or setpoint."""
    for r in replies:
        if r.get_type() == "COMMAND_ACK":
            return int(r.result)
    if ap.last_setpoint is not before:
        return "accepted"
    if ap.counters["setpoints_rejected"] != rejected:
        return "rejected"
    if ap.counters["setpoints_ignored"] != ignored:
        return "ignored"
    return "not_for_us"
