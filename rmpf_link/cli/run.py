"""``rmpf-link run``: the guidance daemon (the process shell: links, signals, log directory).

``--autopilot`` (alias ``--mavlink``) chooses the autopilot link by URI: a pymavlink connection
string (ArduPilot, PX4) or ``imc+udp://HOST:PORT?discovery=D`` (a DUNE vehicle, docs/imc.md).

Exit codes: 0 after SIGINT/SIGTERM (streaming stopped, a DUNE vehicle's loops released, links
closed, ``summary.json`` written);
2 on bad usage or bad configuration, before anything is sent; 3 when the autopilot reports a
vehicle this law cannot fly (a fixed-wing: nothing was streamed; ``summary.json`` written).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
from pathlib import Path
from typing import Any

from rmpf_link import __version__
from rmpf_link.codec.keys import KeyFileError, load_key_file
from rmpf_link.config import Config, ConfigError, config_from_dict, load_config, to_dict
from rmpf_link.daemon.clock import SystemClock
from rmpf_link.daemon.status import StatusWriter
from rmpf_link.daemon.loop import GuidanceLoop
from rmpf_link.control.feasibility import check_config
from rmpf_link.daemon.stop_signals import StopSignals


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="YAML configuration (default: the built-in defaults = config/default.yaml)")
    p.add_argument("--autopilot", "--mavlink", dest="autopilot", metavar="URI", action=_SaysWhichFlag,
                   help="the autopilot link: a pymavlink connection string (udpin:127.0.0.1:14551, tcp:127.0.0.1:5760, "
                   "/dev/ttyAMA0,921600) or imc+udp://HOST:PORT?discovery=PORT for a DUNE vehicle (docs/imc.md); "
                   "--mavlink is an alias")  # fmt: skip
    p.add_argument("--target", help="target URI: udp://HOST:PORT, zenoh://LOCATOR, zenoh+client://LOCATOR, mavlink+udp://HOST:PORT, "
                   "nmea+udp://HOST:PORT, nmea+tcp://HOST:PORT, nmea+serial:///dev/ttyX (?mmsi=N: an AIS vessel; docs/marine.md), "
                   "imc+udp://HOST:PORT?system=NAME (an IMC system's EstimatedState; docs/target-links.md)")
    p.add_argument("--log", help="log directory (default ./rmpf-logs/<UTC timestamp>/)")
    p.add_argument("--auto-engage", action="store_true", help="arm and switch to GUIDED/OFFBOARD at start-up")
    p.add_argument("--foxglove", metavar="HOST:PORT", help="serve a live Foxglove view (WebSocket) here; port 0 picks one (docs/viewing.md)")
    p.add_argument("--no-mcap", action="store_true", help="do not write LOGDIR/flight.mcap (benchmarks, tight disks)")


class _SaysWhichFlag(argparse.Action):
    """Store the value, and which of the option's names gave it (``autopilot_flag``), for error messages."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any, option_string: str | None = None) -> None:
        setattr(namespace, self.dest, values)
        namespace.autopilot_flag = option_string


def _fail(msg: str) -> int:
    print(f"error: {msg}", file=sys.stderr)
    return 2


def _settings(args: argparse.Namespace) -> tuple[Config, bytes | None, bytes | None]:
    cfg = load_config(args.config)
    with_overrides: dict[str, Any] = to_dict(cfg)
    if args.autopilot:
        with_overrides["autopilot_link"]["uri"] = args.autopilot
    if args.target:
        with_overrides["target_link"]["uri"] = args.target
    if args.auto_engage:
        with_overrides["daemon"]["auto_engage"] = True
    source = args.config or "<defaults + command line>"
    cfg = config_from_dict(with_overrides, source=source)
    return cfg, _key(source, "target_link.hmac_key_file", cfg.target_link.hmac_key_file), _key(
        source, "autopilot_link.signing_key_file", cfg.autopilot_link.signing_key_file
    )


def _key(source: str, name: str, path: str | None) -> bytes | None:
    """The key in ``path`` (None if unset); a bad key file names the config file and key (never the key)."""
    if not path:
        return None
    try:
        return load_key_file(path)
    except KeyFileError as exc:
        raise KeyFileError(f"{source}: {name}: {exc}") from None


def run(args: argparse.Namespace) -> int:
    try:
        cfg, target_key, signing_key = _settings(args)  # URIs are validated with the rest of the config
        args.team_key = _key(args.config or "<defaults + command line>", "team.hmac_key_file", cfg.team.hmac_key_file)
    except (ConfigError, KeyFileError) as exc:
        return _fail(str(exc))
    if cfg.target_link.zenoh_config_file:
        from rmpf_link.links.zenoh_config import load_overrides

        try:
            load_overrides(cfg.target_link.zenoh_config_file)  # a bad file stops us before anything is sent
        except ValueError as exc:
            return _fail(f"{args.config or '<defaults>'}: target_link.{exc}")
    check_config(cfg, source=args.config or "<defaults>")
    if args.foxglove:
        from rmpf_link.viewing.sink import parse_host_port

        try:
            args.foxglove_addr = parse_host_port(args.foxglove)
        except ValueError as exc:
            return _fail(str(exc))

    log_dir = Path(args.log or cfg.daemon.log_dir or Path("rmpf-logs") / dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ"))
    log_dir.mkdir(parents=True, exist_ok=True)

    stop = StopSignals()  # the handler only records the signal; the loop's sleep wakes on it at once
    try:
        return _serve(args, cfg, target_key, signing_key, log_dir, stop)
    finally:
        stop.restore()


def _serve(
    args: argparse.Namespace, cfg: Config, target_key: bytes | None, signing_key: bytes | None, log_dir: Path, stop: StopSignals
) -> int:
    from rmpf_link.daemon.flightlog import FlightLog  # the I/O modules load only when running
    from rmpf_link.guidance.factory import make_engine
    from rmpf_link.links.factory import open_target_source

    clock = SystemClock()
    started_mono = clock.monotonic()
    started_unix = clock.wall()
    imc = cfg.autopilot_link.protocol == "imc"
    try:
        ap_link = _autopilot_link(cfg, signing_key, clock)
    except (OSError, ValueError) as exc:  # pymavlink raises ValueError for a malformed connection string
        return _fail(f"{getattr(args, 'autopilot_flag', None) or 'autopilot_link.uri'} {cfg.autopilot_link.uri}: {exc}")
    log = FlightLog(log_dir, fsync=False, telemetry="lsf" if imc else "tlog")  # kill -9 safe without fsync; fsync would add ms of jitter
    header = {"config": to_dict(cfg), "started_unix_s": started_unix, "rmpf_link_version": __version__}
    log.write_header(header)
    engine = make_engine(cfg, hmac_key=target_key, team_key=args.team_key, imc_services=getattr(ap_link, "services", ""))
    try:
        viewer = _viewer(args, log_dir, engine, started_mono, started_unix, log.flush_interval_s, header)
    except (OSError, RuntimeError, ValueError) as exc:  # the server could not bind
        ap_link.close()
        log.close()
        return _fail(f"--foxglove {args.foxglove}: {exc}")
    loop = GuidanceLoop(
        engine, ap_link, clock, log, on_event=lambda line: print(line, flush=True), wait=stop.wait, viewer=viewer
    )
    try:
        target = open_target_source(cfg.target_link, clock, loop.on_target_datum, key=target_key)
    except (OSError, ValueError) as exc:
        ap_link.close()
        _close_viewer(viewer)
        log.close()
        return _fail(f"--target {cfg.target_link.uri}: {exc}")
    team = None
    if cfg.team.enabled:
        from rmpf_link.links.team import open_team_link

        try:
            team = loop.team_link = open_team_link(cfg.team, clock.monotonic, clock.wall)
        except (OSError, ValueError) as exc:
            target.close()
            ap_link.close()
            _close_viewer(viewer)
            log.close()
            return _fail(f"team.uri {cfg.team.uri}: {exc}")

    status = StatusWriter(log_dir / "status.json")
    live = f" foxglove=ws://{args.foxglove_addr[0]}:{viewer.sink.port}" if viewer is not None and viewer.sink.port is not None else ""
    member = f" team={cfg.team.name}/{cfg.team.index}" if cfg.team.enabled else ""
    link = f"autopilot={cfg.autopilot_link.uri} imc_port={ap_link.port}" if imc else f"mavlink={cfg.autopilot_link.uri}"
    print(f"READY {link} target={cfg.target_link.uri} log={log_dir}{member}{live}", flush=True)

    def should_stop() -> bool:
        now = clock.monotonic()
        status.maybe_write(now, clock.wall(), engine)
        return stop.is_set() or engine.refusal is not None

    try:
        loop.run_until(should_stop)
    finally:
        loop.stop()
        target.close()
        ap_link.close()
        if team is not None:
            team.close()
        duration = clock.monotonic() - started_mono
        summary = engine.summary(duration)
        summary["loop"] = loop.stats.summary()
        if imc:
            summary["autopilot"]["datagrams"] = dict(ap_link.codec.counters)  # packets, unknown, malformed by kind
        else:
            summary["autopilot"]["frames_rejected_signature"] = ap_link.rejected  # unsigned / wrong key / replayed
        summary["target_link"] = target.stats()  # receive counters (received, delivered, sink_errors, ...)
        if team is not None:
            summary["team_link"] = team.stats()
        if viewer is not None:
            summary["foxglove"] = viewer.summary()
        _close_viewer(viewer)
        (log_dir / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
        status.write(clock.monotonic(), clock.wall(), engine, stopped=True)
        log.close()
    if engine.refusal is not None:
        print(f"error: vehicle not supported: {engine.refusal}", file=sys.stderr, flush=True)
        return 3
    print(f"stopped: {engine.guidance.state.value}, {summary['setpoints_sent']} setpoints, summary {log_dir / 'summary.json'}", flush=True)
    return 0


def _autopilot_link(cfg: Config, signing_key: bytes | None, clock: SystemClock) -> Any:
    """The autopilot link's transport: IMC on UDP for ``imc+udp://``, else a pymavlink connection."""
    al = cfg.autopilot_link
    if al.protocol == "imc":
        from rmpf_link.imc.codec import ImcCodec
        from rmpf_link.links.imc_transport import ImcUdpTransport

        return ImcUdpTransport(al.uri, ImcCodec(al.imc.system_id), clock.wall)
    from rmpf_link.links.mavlink_transport import PymavlinkTransport
    from rmpf_link.mavlink.autopilot_client import MESSAGES_READ

    return PymavlinkTransport(al.uri, al.source_system, al.source_component, signing_key=signing_key,
                              signing_unix_s=clock.wall(), decode=(al.target_system, MESSAGES_READ))  # fmt: skip


def _viewer(
    args: argparse.Namespace, log_dir: Path, engine: DaemonEngine, started_mono: float, started_unix: float,
    flush_interval_s: float, header: dict[str, Any],
) -> Any:  # fmt: skip
    """``flight.mcap`` (unless ``--no-mcap``) and the ``--foxglove`` server; None if neither."""
    server = getattr(args, "foxglove_addr", None)
    if args.no_mcap and server is None:
        return None
    from rmpf_link.viewing.messages import TimeAnchor
    from rmpf_link.viewing.sink import open_tick_viewer

    return open_tick_viewer(
        log_dir, not args.no_mcap, server, TimeAnchor(started_mono, started_unix),
        lambda: engine.client.view.origin, engine.guidance.path, flush_interval_s, header, engine.target_feed,
        engine.cfg.team.index if engine.cfg.team.enabled else None,
    )  # fmt: skip


def _close_viewer(viewer: Any) -> None:
    if viewer is not None:
        viewer.close()
