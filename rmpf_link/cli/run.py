"""``rmpf-link run``: the guidance daemon (the process shell: links, signals, log directory).

Exit codes: 0 after SIGINT/SIGTERM (streaming stopped, links closed, ``summary.json`` written);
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
from rmpf_link.guidance.engine import DaemonEngine
from rmpf_link.daemon.status import StatusWriter
from rmpf_link.daemon.loop import GuidanceLoop
from rmpf_link.control.feasibility import check_config
from rmpf_link.daemon.stop_signals import StopSignals


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="YAML configuration (default: the built-in defaults = config/default.yaml)")
    p.add_argument("--mavlink", help="pymavlink connection string, e.g. udpin:127.0.0.1:14551 or tcp:127.0.0.1:5760")
    p.add_argument("--target", help="target URI: udp://HOST:PORT, zenoh://LOCATOR, zenoh+client://LOCATOR, mavlink+udp://HOST:PORT")
    p.add_argument("--log", help="log directory (default ./rmpf-logs/<UTC timestamp>/)")
    p.add_argument("--auto-engage", action="store_true", help="arm and switch to GUIDED/OFFBOARD at start-up")


def _fail(msg: str) -> int:
    print(f"error: {msg}", file=sys.stderr)
    return 2


def _settings(args: argparse.Namespace) -> tuple[Config, bytes | None, bytes | None]:
    cfg = load_config(args.config)
    with_overrides: dict[str, Any] = to_dict(cfg)
    if args.mavlink:
        with_overrides["autopilot_link"]["uri"] = args.mavlink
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
    except (ConfigError, KeyFileError) as exc:
        return _fail(str(exc))
    if cfg.target_link.zenoh_config_file:
        from rmpf_link.links.zenoh_config import load_overrides

        try:
            load_overrides(cfg.target_link.zenoh_config_file)  # a bad file stops us before anything is sent
        except ValueError as exc:
            return _fail(f"{args.config or '<defaults>'}: target_link.{exc}")
    check_config(cfg, source=args.config or "<defaults>")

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
    from rmpf_link.links.mavlink_transport import PymavlinkTransport
    from rmpf_link.links.factory import open_target_source

    clock = SystemClock()
    started_mono = clock.monotonic()
    log = FlightLog(log_dir, fsync=False)  # kill -9 safe without fsync; fsync would add ms of jitter to the loop
    log.write_header({"config": to_dict(cfg), "started_unix_s": clock.wall(), "rmpf_link_version": __version__})
    engine = DaemonEngine(cfg, hmac_key=target_key)
    try:
        mav_link = PymavlinkTransport(
            cfg.autopilot_link.uri,
            cfg.autopilot_link.source_system,
            cfg.autopilot_link.source_component,
            signing_key=signing_key,
            signing_unix_s=clock.wall(),
        )
    except (OSError, ValueError) as exc:  # pymavlink raises ValueError for a malformed connection string
        log.close()
        return _fail(f"--mavlink {cfg.autopilot_link.uri}: {exc}")
    loop = GuidanceLoop(engine, mav_link, clock, log, on_event=lambda line: print(line, flush=True), wait=stop.wait)
    try:
        target = open_target_source(cfg.target_link, clock, loop.on_target_datum, key=target_key)
    except (OSError, ValueError) as exc:
        mav_link.close()
        log.close()
        return _fail(f"--target {cfg.target_link.uri}: {exc}")

    status = StatusWriter(log_dir / "status.json")
    print(f"READY mavlink={cfg.autopilot_link.uri} target={cfg.target_link.uri} log={log_dir}", flush=True)

    def should_stop() -> bool:
        now = clock.monotonic()
        status.maybe_write(now, clock.wall(), engine)
        return stop.is_set() or engine.refusal is not None

    try:
        loop.run_until(should_stop)
    finally:
        target.close()
        mav_link.close()
        duration = clock.monotonic() - started_mono
        summary = engine.summary(duration)
        summary["loop"] = loop.stats.summary()
        summary["autopilot"]["frames_rejected_signature"] = mav_link.rejected  # unsigned / wrong key / replayed
        summary["target_link"] = target.stats()  # receive counters (received, delivered, sink_errors, ...)
        (log_dir / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
        status.write(clock.monotonic(), clock.wall(), engine, stopped=True)
        log.close()
    if engine.refusal is not None:
        print(f"error: vehicle not supported: {engine.refusal}", file=sys.stderr, flush=True)
        return 3
    print(f"stopped: {engine.guidance.state.value}, {summary['setpoints_sent']} setpoints, summary {log_dir / 'summary.json'}", flush=True)
    return 0
