"""``rmpf-sim target [--config FILE] [--target URI] [--truth FILE]``: stream the target in real time.

Opens the sending side of the target URI (default ``target_link.uri`` of the config), prints
``READY target=<URI>`` once it serves, then runs :class:`sim.target.TargetSimulator` on the
monotonic clock (simulator time 0 at READY) and publishes each payload when the channel
delivers it. ``--truth FILE`` writes JSON lines (flushed at least once a second):
``truth`` rows at ``target_sim.truth_rate_hz``, one ``sample`` row per sample instant (truth,
measurement, the channel's verdict), one ``sent`` row per payload sent, a ``summary`` at exit;
times ``t_monotonic_s`` are on the system-wide ``time.monotonic()`` clock.
Exit codes: 0 after SIGINT/SIGTERM (links closed), 1 a link failed, 2 bad usage or config.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import IO, Any

from rmpf_link.codec.keys import KeyFileError, load_key_file
from rmpf_link.config import ConfigError, load_config
from rmpf_link.config.sim import TargetSimConfig
from rmpf_link.links.base import LinkOpenError, TargetPublisher
from rmpf_link.links.factory import open_publisher
from rmpf_link.codec.target_uri import TargetUri, TargetUriError, parse_target_uri
from rmpf_link.daemon.stop_signals import StopSignals
from sim.target import Outgoing, PublishRecord, TargetSimulator, encoder_from_config
from sim.trajectories.base import TruthState

PROG = "rmpf-sim target"
FLUSH_PERIOD_S = 0.5
ROUTER_RETRY_S = 0.5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", help="YAML configuration (sections target_sim, target_link)")
    parser.add_argument(
        "--target",
        metavar="URI",
        help="udp://HOST:PORT, zenoh://LOCATOR, zenoh+client://LOCATOR, mavlink+udp://HOST:PORT, "
        "nmea+udp://HOST:PORT or nmea+tcp://HOST:PORT (a server; ?mmsi=N: AIS, else NMEA GPS), "
        "imc+udp://HOST:PORT?system=NAME[&discovery=PORT] (an IMC vessel named NAME on HOST:PORT) "
        "(default: target_link.uri)",
    )
    parser.add_argument("--truth", metavar="FILE", help="write ground truth as JSON lines to FILE")


def _state(s: TruthState) -> dict[str, Any]:
    return {
        "pos_ned_m": list(s.pos_ned_m),
        "heading_rad": s.heading_rad,
        "vel_ned_m_s": list(s.vel_ned_m_s),
        "yaw_rate_rad_s": s.yaw_rate_rad_s,
    }


class TruthLog:
    """JSON-lines ground truth (see the module docstring); flushed every ``FLUSH_PERIOD_S``."""

    def __init__(self, f: IO[str], t0_monotonic_s: float) -> None:
        self._f = f
        self._t0 = t0_monotonic_s
        self._last_flush = time.monotonic()

    def _write(self, row: dict[str, Any]) -> None:
        self._f.write(json.dumps(row) + "\n")

    def truth(self, s: TruthState) -> None:
        self._write({"type": "truth", "t_monotonic_s": self._t0 + s.t_s, "t_sim_s": s.t_s, **_state(s)})

    def sample(self, r: PublishRecord) -> None:
        m = r.measured
        self._write(
            {
                "type": "sample",
                "seq": m.seq,
                "t_monotonic_s": self._t0 + m.t_sim_s,
                "t_sim_s": m.t_sim_s,
                "t_unix_s": m.t_unix_s,
                "truth": _state(r.truth),
                "measured": {
                    "pos_ned_m": list(m.pos_ned_m),
                    "heading_rad": m.heading_rad,
                    "vel_ned_m_s": None if m.vel_ned_m_s is None else list(m.vel_ned_m_s),
                },
                "dropped": r.drop_reason,
                "deliver_at_monotonic_s": [self._t0 + t for t in r.deliver_at_s],
            }
        )

    def sent(self, out: Outgoing, t_monotonic_s: float) -> None:
        self._write(
            {"type": "sent", "seq": out.seq, "t_monotonic_s": t_monotonic_s, "scheduled_monotonic_s": self._t0 + out.deliver_t_s}
        )

    def summary(self, row: dict[str, Any]) -> None:
        self._write({"type": "summary", **row})
        self._f.flush()

    def maybe_flush(self, now_monotonic_s: float) -> None:
        if now_monotonic_s - self._last_flush >= FLUSH_PERIOD_S:
            self._f.flush()
            self._last_flush = now_monotonic_s


def _fail(message: str, code: int) -> int:
    print(f"{PROG}: {message}", file=sys.stderr, flush=True)
    return code


def _open(
    uri: TargetUri, key_expr: str, stop: StopSignals, overrides: dict | None, sim_cfg: TargetSimConfig
) -> TargetPublisher | None:
    """The publisher; a Zenoh client waits for its router (None if stopped meanwhile); for imc+udp the IMC vessel."""
    if uri.kind == "imc+udp":
        from sim.imc_publisher import ImcVessel

        return ImcVessel(uri, sim_cfg)
    announced = False
    while not stop.is_set():
        try:
            return open_publisher(uri, key_expr=key_expr, zenoh_overrides=overrides)
        except LinkOpenError as exc:
            if uri.kind != "zenoh+client":
                raise
            if not announced:
                print(f"{PROG}: waiting for the Zenoh router at {uri.locator} ({exc})", file=sys.stderr, flush=True)
                announced = True
            stop.wait(ROUTER_RETRY_S)
    return None


def run(args: argparse.Namespace) -> int:
    try:
        cfg = load_config(args.config)
    except ConfigError as exc:
        return _fail(str(exc), 2)
    source = args.config or "<defaults>"
    try:
        uri = parse_target_uri(args.target if args.target is not None else cfg.target_link.uri)
    except TargetUriError as exc:
        where = "--target" if args.target is not None else f"{source}: target_link.uri"
        return _fail(f"{where}: {exc}", 2)
    if uri.kind == "loopback":
        return _fail(f"--target {uri.raw}: loopback:// is in-process only; a process needs a network URI", 2)
    key = None
    if cfg.target_link.hmac_key_file is not None:
        try:
            key = load_key_file(cfg.target_link.hmac_key_file)
        except KeyFileError as exc:
            return _fail(f"{source}: target_link.hmac_key_file: {exc}", 2)
    truth_file: IO[str] | None = None
    if args.truth is not None:
        try:
            truth_file = open(args.truth, "w", encoding="utf-8")
        except OSError as exc:
            return _fail(f"--truth {args.truth}: cannot write ({exc.strerror})", 2)
    overrides = None
    if cfg.target_link.zenoh_config_file and uri.is_zenoh:
        from rmpf_link.links.zenoh_config import load_overrides

        try:
            overrides = load_overrides(cfg.target_link.zenoh_config_file)
        except ValueError as exc:
            if truth_file is not None:
                truth_file.close()
            return _fail(f"{source}: target_link.{exc}", 2)
    if uri.is_nmea:  # a vessel: AIS (?mmsi=N) or NMEA GPS sentences (sim/ais_publisher.py)
        from sim.ais_publisher import marine_encoder, marine_sim_config

        sim_cfg = marine_sim_config(cfg.target_sim)
        sim = TargetSimulator(sim_cfg, marine_encoder(sim_cfg, uri.mmsi))
    elif uri.kind == "imc+udp":  # an IMC system: a DUNE vessel's EstimatedState / RemoteState (sim/imc_publisher.py)
        from sim.imc_publisher import imc_encoder, imc_sim_config

        sim_cfg = imc_sim_config(cfg.target_sim)
        sim = TargetSimulator(sim_cfg, imc_encoder(sim_cfg))
    else:
        sim = TargetSimulator(cfg.target_sim, encoder_from_config(cfg.target_sim, uri.is_mavlink, key))
    stop = StopSignals()
    publisher: TargetPublisher | None = None
    try:
        try:
            publisher = _open(uri, cfg.target_link.key_expr, stop, overrides, cfg.target_sim)
        except LinkOpenError as exc:
            return _fail(f"{uri.raw}: {exc}", 1)
        if publisher is None:
            return 0
        t0 = time.monotonic()
        truth = TruthLog(truth_file, t0) if truth_file is not None else None
        print(f"READY target={uri.raw}", flush=True)
        _serve(sim, publisher, truth, t0, stop, cfg.target_sim.truth_rate_hz)
        if truth is not None:
            truth.summary({"t_monotonic_s": time.monotonic(), "channel": sim.counters.as_dict(), "publisher": publisher.stats()})
        return 0
    finally:
        if publisher is not None:
            publisher.close()
        if truth_file is not None:
            truth_file.close()
        stop.restore()


def _serve(
    sim: TargetSimulator, publisher: TargetPublisher, truth: TruthLog | None, t0: float, stop: StopSignals, truth_rate_hz: float
) -> None:
    """The real-time loop: sample, channel, send on time; truth rows on their grid."""
    truth_k = 0
    while not stop.is_set():
        now = time.monotonic()
        t_sim = now - t0
        records, due = sim.advance(t_sim, time.time())
        for out in due:
            publisher.publish(out.payload)
        next_truth_s = math.inf
        if truth is not None:
            for r in records:
                truth.sample(r)
            sent_s = time.monotonic()
            for out in due:
                truth.sent(out, sent_s)
            while truth_k / truth_rate_hz <= t_sim:
                truth.truth(sim.trajectory.at(truth_k / truth_rate_hz))
                truth_k += 1
            next_truth_s = truth_k / truth_rate_hz
            truth.maybe_flush(now)
        wake_s = min(sim.next_event_s(), next_truth_s)
        stop.wait(min(wake_s - (time.monotonic() - t0), FLUSH_PERIOD_S))
