"""``rmpf-sim vehicle``: the SITL vehicle as a process, serving MAVLink 2 (or DUNE's IMC) in real time.

``--autopilot`` (alias ``--mavlink``) is the vehicle's side of its link. A pymavlink connection
string: ``udpout:HOST:PORT`` sends to a ground station/companion listening with
``udpin:HOST:PORT`` (and hears its replies), ``udpin:HOST:PORT`` waits for a peer,
``tcpin:HOST:PORT`` serves one TCP client, ``tcp:HOST:PORT`` connects to one. Or
``imc+udp://HOST:PORT?discovery=DPORT``: a DUNE LAUV (:mod:`sim.mains.dune`), which forces
``vehicle_sim.dialect: dune`` and plant ``lauv``. The simulated clock is ``time.monotonic()``:
the plant steps on the grid t0 + k dt, so the loop does not drift. Prints ``READY mavlink=URI
sysid=N`` (IMC: ``READY autopilot=URI imc_id=N system=NAME``) once it serves; exits 0 on
SIGINT/SIGTERM after closing its link and truth file, 2 on bad usage or configuration.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys
import time
from types import FrameType
from typing import Any, Protocol, TextIO

from rmpf_link.config import ConfigError, VehicleSimConfig, load_config
from rmpf_link.imc.uri import ImcUri, is_imc_uri, parse_imc_uri
from sim.truth import TruthRecorder, rx_record, state_record
from sim.vehicle import Vehicle

URI_SCHEMES = ("udpout:", "udpin:", "tcpin:", "tcp:")
OPTION = "--autopilot/--mavlink"  # in error messages: the option, by either name
RECORDED = ("COMMAND_LONG", "COMMAND_INT", "SET_MODE", "SET_POSITION_TARGET_LOCAL_NED")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", help="YAML configuration (section vehicle_sim); default: built-in defaults")
    parser.add_argument(
        "--autopilot",
        "--mavlink",
        dest="autopilot",
        metavar="URI",
        help="the vehicle's side: a pymavlink connection string (default: vehicle_sim.mavlink_uri, "
        "udpout:127.0.0.1:14551) or imc+udp://HOST:PORT?discovery=DPORT, a DUNE LAUV (default: vehicle_sim.dune.uri)",
    )
    parser.add_argument("--truth", metavar="FILE", help="record ground truth as JSON lines (time.monotonic() seconds)")


def parse_uri(uri: str) -> tuple[str, str, int]:
    """(scheme, host, port) of a supported connection string; ValueError with the reason otherwise."""
    scheme = next((s for s in URI_SCHEMES if uri.startswith(s)), None)
    if scheme is None:
        raise ValueError(f"expected one of {', '.join(s + 'HOST:PORT' for s in URI_SCHEMES)}, or imc+udp://HOST:PORT")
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
    uri = args.autopilot or (cfg.dune.uri if cfg.dialect == "dune" else cfg.mavlink_uri)
    if is_imc_uri(uri):
        try:
            imc_uri = parse_imc_uri(uri)
        except ValueError as exc:
            return _fail(f"{OPTION} {uri!r}: {exc}")
        cfg = dataclasses.replace(cfg, dialect="dune", plant="lauv")  # an IMC link is a DUNE LAUV (docs/sitl.md)
        return _run_imc(cfg, imc_uri, args.truth)
    if cfg.dialect == "dune":
        return _fail(f"{OPTION} {uri!r}: vehicle_sim.dialect 'dune' speaks IMC: expected imc+udp://HOST:PORT[?discovery=PORT]")
    try:
        parse_uri(uri)
    except ValueError as exc:
        return _fail(f"{OPTION} {uri!r}: {exc}")
    key = None
    if cfg.signing_key_file is not None:
        from rmpf_link.codec.keys import KeyFileError, load_key_file

        try:
            key = load_key_file(cfg.signing_key_file)
        except KeyFileError as exc:
            return _fail(f"vehicle_sim.signing_key_file: {exc}")
    truth_file = _open_truth(args.truth)
    if isinstance(truth_file, int):
        return truth_file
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
        return _fail(f"{OPTION} {uri!r}: {exc}")
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True)
        harden_signing(conn.mav)
    try:
        stop = install_stop_signals()
        vehicle = Vehicle(cfg, time.monotonic())
        return serve(vehicle, MavlinkIo(conn, vehicle), f"READY mavlink={uri} sysid={cfg.system_id}", truth_file, stop)
    finally:
        conn.close()
        if truth_file is not None:
            truth_file.close()


def _run_imc(cfg: VehicleSimConfig, uri: ImcUri, truth_path: str | None) -> int:
    """Serve a DUNE LAUV on ``uri``'s UDP transport and discovery port (:mod:`sim.mains.dune`)."""
    from sim.mains.dune import ImcIo, bind_imc

    try:
        udp, discovery, discovery_port = bind_imc(uri)
    except OSError as exc:
        return _fail(f"{OPTION} {str(uri)!r}: {exc}")
    truth_file = _open_truth(truth_path)
    if isinstance(truth_file, int):
        udp.close()
        discovery.close()
        return truth_file
    stop = install_stop_signals()
    vehicle = Vehicle(cfg, time.monotonic())
    io = ImcIo(vehicle, udp, discovery, (uri.host, uri.port))
    served = dataclasses.replace(uri, discovery_ports=(discovery_port,))
    ready = f"READY autopilot={served} imc_id={cfg.dune.system_id} system={cfg.dune.system_name}"
    try:
        return serve(vehicle, io, ready, truth_file, stop)
    finally:
        io.close()
        if truth_file is not None:
            truth_file.close()


def _open_truth(path: str | None) -> TextIO | None | int:
    """The ``--truth`` file opened for writing (None without one), or exit code 2 if it cannot be."""
    if not path:
        return None
    try:
        return open(path, "w", encoding="utf-8")
    except OSError as exc:
        return _fail(f"--truth {path!r}: cannot open ({exc.strerror})")


class VehicleIo(Protocol):
    """A link's side of the serve loop: deliver what arrived, send what the vehicle emitted, wait."""

    def receive(self, now_s: float, recorder: TruthRecorder | None) -> None: ...

    def send(self, msgs: list[Any], now_s: float) -> None: ...

    def wait(self, delay_s: float) -> None: ...


def install_stop_signals() -> dict[str, bool]:
    """SIGINT and SIGTERM set ``flag`` (the loop ends and the process exits 0)."""
    stop = {"flag": False}

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop["flag"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


def serve(vehicle: Vehicle, io: VehicleIo, ready_line: str, truth_file: TextIO | None, stop: dict[str, bool]) -> int:
    """The real-time loop: receive, advance the plant to ``time.monotonic()``, send, record truth, wait for the next step."""
    cfg: VehicleSimConfig = vehicle.cfg
    ap = vehicle.autopilot
    recorder = TruthRecorder(truth_file) if truth_file is not None else None
    truth_dt = 1.0 / cfg.truth_rate_hz
    next_truth = vehicle.t_s
    print(ready_line, flush=True)
    while not stop["flag"]:
        now = time.monotonic()
        io.receive(now, recorder)
        io.send(vehicle.advance(now), now)
        if recorder is not None:
            if vehicle.t_s >= next_truth:
                recorder.write(state_record(vehicle.truth(), vehicle.t_s, ap.last_setpoint), vehicle.t_s)
                next_truth += truth_dt
                if next_truth <= vehicle.t_s:
                    next_truth = vehicle.t_s + truth_dt
            recorder.maybe_flush(now)
        delay = vehicle.t_s + vehicle.dt_s - time.monotonic()
        if delay > 0.0:
            io.wait(delay)
    if recorder is not None:
        recorder.flush(time.monotonic())
    print(f"rmpf-sim vehicle: stopped; counters {json.dumps(ap.counters)}", file=sys.stderr)
    return 0


class MavlinkIo:
    """MAVLink 2 through a pymavlink connection: replies at once, telemetry as it is emitted."""

    def __init__(self, conn: Any, vehicle: Vehicle) -> None:
        self.conn, self.vehicle = conn, vehicle

    def receive(self, now_s: float, recorder: TruthRecorder | None) -> None:
        ap = self.vehicle.autopilot
        while True:
            msg = self.conn.recv_msg()
            if msg is None:
                return
            before = ap.last_setpoint
            ignored, rejected = ap.counters["setpoints_ignored"], ap.counters["setpoints_rejected"]
            replies = self.vehicle.handle(msg, now_s)
            self.send(replies, now_s)
            if recorder is not None and msg.get_type() in RECORDED:
                result = _result(ap, replies, before, ignored, rejected)
                recorder.write(rx_record(now_s, msg.get_type(), msg.to_dict(), result), now_s)

    def send(self, msgs: list[Any], now_s: float) -> None:
        for m in msgs:
            self.conn.mav.send(m)

    def wait(self, delay_s: float) -> None:
        time.sleep(delay_s)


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
