"""``rmpf-link demo``: the whole system on loopback, one command.

Starts the target simulator, the SITL vehicle (boat plant, 0.1 m/s north + 0.1 m/s east current,
starting about 30 m from the path) and the guidance daemon as separate processes on ports picked
at run time, linked by an embedded Zenoh peer configuration (``--via-router``: through
``rmpf-link router`` with client-mode sessions); the daemon auto-engages the SITL. It shows live
progress, stops every process cleanly after ``--duration``, and writes into the output folder:
the daemon's flight log and ``summary.json`` (``daemon/``), the simulators' ground truth, the
plots (``plots/``) and ``demo.json``, scored against the truth. ``--foxglove HOST:PORT`` serves
the daemon's live Foxglove view (docs/viewing.md) and prints its URL. Exit 0 when the daemon
engaged, 1 when it never did, 2 on bad usage.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import signal
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from rmpf_link.config import Config, ConfigError, config_from_dict, load_config, to_dict
from rmpf_link.daemon.flightlog import read_flight_log
from rmpf_link.links.ports import free_port
from rmpf_link.control.factory import path_from_config
from rmpf_link.analysis.scoring import summarise, true_mpf_errors
from rmpf_link.cli.children import PROGRESS_PERIOD_S, Child, error_text, not_started, read_jsonl, status, stop_children, stopped

# The demo's configuration: config/boat.yaml's tuned boat profile (the defaults plus a steady
# minimum forward speed); the defaults alone do not stall either (docs/actuation.md).
DEMO_OVERRIDES = {"controller": {"limits": {"speed_min_m_s": 0.6}}}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--duration", type=float, default=None, help="seconds to run (default: demo.duration_s, 180)")
    p.add_argument("--out", help="output folder (default ./rmpf-demo/<UTC timestamp>/)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--via-router", action="store_true", help="run through `rmpf-link router` (Zenoh client mode)")
    p.add_argument("--config", help="configuration (default: the defaults for a boat, as config/boat.yaml)")
    p.add_argument("--team", type=int, metavar="N", help="a team of N boats on one path, coordinated via a router (docs/team.md)")
    p.add_argument("--foxglove", metavar="HOST:PORT", help="serve the daemon's live Foxglove view here (port 0 picks one; docs/viewing.md)")


def score(out: Path, settle_s: float) -> dict[str, Any]:
    """``demo.json`` from the daemon's log and the simulators' truth (see :mod:`rmpf_link.analysis.scoring`)."""
    header, ticks, _events = read_flight_log(out / "daemon")
    cfg = header.get("config", {}) if header else {}
    c = config_from_dict(cfg) if cfg else Config()
    vehicle = [r for r in read_jsonl(out / "vehicle_truth.jsonl") if r.get("kind") == "state"]
    target = [r for r in read_jsonl(out / "target_truth.jsonl") if r.get("type") == "truth"]
    t, err = true_mpf_errors(ticks, vehicle, target, path_from_config(c.path), np.asarray(c.controller.epsilon_m), "t", "t_monotonic_s")
    engaged_t = next((float(r["t"]) for r in ticks if r.get("state") == "ENGAGED"), None)
    stats = summarise(t, err, (engaged_t if engaged_t is not None else 0.0) + settle_s)
    return {
        "true_mpf_error_m": stats,
        "settle_s": settle_s,
        "engaged": engaged_t is not None,
        "engaged_after_s": None if engaged_t is None or not ticks else round(engaged_t - float(ticks[0]["t"]), 2),
        "ticks_scored": int(np.sum(t >= (engaged_t or 0.0) + settle_s)) if t.size else 0,
    }


def run(args: argparse.Namespace) -> int:
    try:
        cfg = load_config(args.config) if args.config else config_from_dict(DEMO_OVERRIDES, source="<demo defaults>")
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    duration = cfg.demo.duration_s if args.duration is None else args.duration
    if not duration > 0:
        print("error: --duration must be > 0", file=sys.stderr)
        return 2
    if args.team is not None and not 1 <= args.team <= 8:
        print("error: --team N takes 1..8 members", file=sys.stderr)
        return 2
    out = Path(args.out or Path("rmpf-demo") / dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ"))
    out.mkdir(parents=True, exist_ok=True)
    if args.team is not None:
        from rmpf_link.cli.demo_team import run_team

        print(f"rmpf-link demo --team {args.team}: {duration:g} s, output in {out}", flush=True)
        return run_team(args, cfg, args.team, duration, out)
    print(f"rmpf-link demo: {duration:g} s, output in {out}", flush=True)
    import yaml  # here, not at the top: every rmpf-link command imports this module for its arguments

    cfg_path = out / "config.yaml"  # the effective configuration, given to every process
    cfg_path.write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))

    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    mav_port = free_port(socket.SOCK_DGRAM)
    zport = free_port(socket.SOCK_STREAM)
    locator = f"tcp/127.0.0.1:{zport}"
    target_uri = f"zenoh+client://{locator}" if args.via_router else f"zenoh://{locator}"
    c = str(cfg_path)
    children: list[Child] = []
    engaged_seen = False
    try:
        if args.via_router:
            children.append(Child("router", ["-m", "rmpf_link.cli", "router", "--listen", locator], out))
            children[-1].ready.wait(20.0)
        # the daemon first: its MAVLink side listens (udpin) and the vehicle sends to it
        daemon = Child(
            "daemon",
            ["-m", "rmpf_link.cli", "run", "--config", c, "--mavlink", f"udpin:127.0.0.1:{mav_port}",
             "--target", target_uri, "--log", str(out / "daemon"), "--auto-engage",
             *(["--foxglove", args.foxglove] if args.foxglove else [])],
            out,
        )  # fmt: skip
        children.append(daemon)
        daemon.ready.wait(30.0)
        children.append(Child("target", ["-m", "sim.cli", "target", "--config", c, "--target", target_uri,
                                         "--truth", str(out / "target_truth.jsonl")], out))  # fmt: skip
        children.append(Child("vehicle", ["-m", "sim.cli", "vehicle", "--config", c, "--mavlink",
                                          f"udpout:127.0.0.1:{mav_port}", "--truth", str(out / "vehicle_truth.jsonl")], out))  # fmt: skip
        late = not_started(children)
        if late is not None:
            print(f"error: {late.name} did not start; see {late.log_path}", file=sys.stderr)
            return 1
        print("all processes READY; the daemon auto-engages the SITL vehicle", flush=True)
        if "foxglove=" in daemon.ready_line:
            print(f"live view: {daemon.ready_line.split('foxglove=', 1)[1].split()[0]} (Foxglove: Open connection)", flush=True)
        t0 = time.monotonic()
        next_progress = t0
        while not stop.is_set():
            now = time.monotonic()
            if now - t0 >= duration:
                break
            dead = stopped(children)
            if dead:
                print(f"error: {', '.join(dead)} stopped early; see the logs in {out}", file=sys.stderr)
                break
            if now >= next_progress:
                st = status(out / "daemon" / "status.json")
                engaged_seen |= st.get("state") == "ENGAGED"
                acc = st.get("target_samples_accepted", 0) or 0
                lost = (st.get("target_samples_lost", 0) or 0) + (st.get("target_samples_rejected", 0) or 0)
                loss = 100.0 * lost / (acc + lost) if acc + lost else 0.0
                print(f"t={now - t0:6.1f} s  {st.get('state', 'starting'):12s} |e_v| {error_text(st)}  link loss {loss:4.1f} %", flush=True)
                next_progress += PROGRESS_PERIOD_S
            stop.wait(0.2)
    finally:
        stop_children(children)
        for s, h in old.items():
            signal.signal(s, h)

    if not (out / "daemon" / "flight.jsonl").exists():
        print("error: the daemon wrote no flight log", file=sys.stderr)
        return 1
    result = score(out, cfg.demo.settle_s)
    (out / "demo.json").write_text(json.dumps(result, indent=2) + "\n")
    truth_for_plots = out / "daemon" / "truth.jsonl"
    with truth_for_plots.open("w", encoding="utf-8") as f:
        for r in read_jsonl(out / "target_truth.jsonl"):
            if r.get("type") == "truth":
                f.write(json.dumps({"t": r["t_monotonic_s"], "pos_ned_m": r["pos_ned_m"], "heading_rad": r["heading_rad"]}) + "\n")
    if not args.no_plots:
        from rmpf_link.analysis.plotting import plot_log

        for p in plot_log(out / "daemon", out / "plots", truth_for_plots):
            print(f"plot: {p}")
    e = result["true_mpf_error_m"]
    if e["rms_after_settle"] is not None:
        print(
            f"true MPF error {cfg.demo.settle_s:g} s after engaging: RMS {e['rms_after_settle']:.2f} m, "
            f"max {e['max_after_settle']:.2f} m"
        )
    print(f"engaged: {result['engaged']}; results in {out} (demo.json)")
    return 0 if result["engaged"] else 1
