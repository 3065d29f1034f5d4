"""``rmpf-link demo --team N``: a team of N boats on one moving path, every part a process (docs/team.md).

Starts ``rmpf-link router`` (Zenoh, a port picked at run time), the target simulator (the
paper's loiter at 0.4 m/s, an escorted vessel at under a knot), N SITL boats (each with its
own current, starting spread around the target) and N daemons, members 0..N-1 of the team
``demo`` on the router, each auto-engaging its boat. It prints one progress line per member,
stops every process after ``--duration`` and writes per member ``member-I/`` (the daemon's
logs and the vehicle's truth), ``target_truth.jsonl``, ``plots/`` (the team's figures and
each member's) and ``demo.json`` with the team figures scored against the truth
(:mod:`rmpf_link.analysis.team_scoring`). Exit 0 when every member engaged, 1 otherwise.
"""

from __future__ import annotations

import json
import math
import signal
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rmpf_link.analysis import team_scoring
from rmpf_link.analysis.scoring import summarise, true_mpf_errors
from rmpf_link.cli.children import PROGRESS_PERIOD_S, Child, error_text, not_started, read_jsonl, status, stop_children, stopped
from rmpf_link.config import Config, config_from_dict, to_dict
from rmpf_link.control.factory import path_from_config
from rmpf_link.daemon.flightlog import read_flight_log
from rmpf_link.links.ports import free_port

TEAM_NAME = "demo"
TARGET_SPEED_M_S = 0.4

TARGET_START_NED_M = (60.0, 0.0)  # the paper's loiter starts due north of its centre, heading west


def member_config(cfg: Config, i: int, n: int, team_uri: str, target_uri: str) -> dict[str, Any]:
    """Member i's configuration: the demo's, a team section, its own start (spread around the target) and current."""
    d = to_dict(cfg)
    d["team"].update({"name": TEAM_NAME, "index": i, "members": n, "uri": team_uri})
    d["target_link"]["uri"] = target_uri
    d["target_sim"]["speed_m_s"] = TARGET_SPEED_M_S
    a = 2.0 * math.pi * i / n + 0.4 * math.sin(1.7 * i + 0.3)  # roughly spread, not exactly in place
    r = 30.0 + 5.0 * math.cos(2.3 * i)
    c = 0.05 + 0.15 * ((i * 0.37) % 1.0)
    d["vehicle_sim"].update(
        {
            "initial_pos_ned_m": [TARGET_START_NED_M[0] + r * math.cos(a), TARGET_START_NED_M[1] + r * math.sin(a)],
            "initial_heading_rad": a + math.pi,
            "current_ned_m_s": [c * math.cos(1.1 * i), c * math.sin(1.1 * i)],
            "seed": i,
        }
    )
    return d


def run_team(args: Any, cfg: Config, n: int, duration: float, out: Path) -> int:
    """The team demo (module docstring); ``cfg`` is the demo's configuration, every member's base."""
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    locator = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    uri = f"zenoh+client://{locator}"
    members = []
    for i in range(n):
        d = out / f"member-{i}"
        d.mkdir(parents=True, exist_ok=True)
        path = d / "config.yaml"
        path.write_text(yaml.safe_dump(member_config(cfg, i, n, uri, uri), sort_keys=False))
        members.append((d, path, free_port(socket.SOCK_DGRAM)))
    children: list[Child] = []
    try:
        children.append(Child("router", ["-m", "rmpf_link.cli", "router", "--listen", locator], out))
        children[-1].ready.wait(20.0)
        for i, (d, path, port) in enumerate(members):
            children.append(Child(f"daemon-{i}", ["-m", "rmpf_link.cli", "run", "--config", str(path), "--mavlink",
                                                  f"udpin:127.0.0.1:{port}", "--log", str(d / "daemon"), "--auto-engage"], out))  # fmt: skip
        for ch in children[1:]:
            ch.ready.wait(30.0)
        children.append(Child("target", ["-m", "sim.cli", "target", "--config", str(members[0][1]),
                                         "--truth", str(out / "target_truth.jsonl")], out))  # fmt: skip
        for i, (d, path, port) in enumerate(members):
            children.append(Child(f"vehicle-{i}", ["-m", "sim.cli", "vehicle", "--config", str(path), "--mavlink",
                                                   f"udpout:127.0.0.1:{port}", "--truth", str(d / "vehicle_truth.jsonl")], out))  # fmt: skip
        late = not_started(children)
        if late is not None:
            print(f"error: {late.name} did not start; see {late.log_path}", file=sys.stderr)
            return 1
        print(f"all processes READY; {n} daemons auto-engage their SITL boats, team '{TEAM_NAME}' via the router", flush=True)
        t0 = time.monotonic()
        next_progress = t0
        while not stop.is_set() and time.monotonic() - t0 < duration:
            dead = stopped(children)
            if dead:
                print(f"error: {', '.join(dead)} stopped early; see the logs in {out}", file=sys.stderr)
                break
            if time.monotonic() >= next_progress:
                for i, (d, _, _) in enumerate(members):
                    st = status(d / "daemon" / "status.json")
                    print(f"t={time.monotonic() - t0:6.1f} s  member {i}  {st.get('state', 'starting'):12s} |e_v| {error_text(st)}", flush=True)
                next_progress += PROGRESS_PERIOD_S
            stop.wait(0.2)
    finally:
        stop_children(children)
        for s, h in old.items():
            signal.signal(s, h)
    # scored from demo.team_settle_s (90 s) after the last member engaged: from the demo's starts,
    # the approach and then the spacing consensus (after a boat that had to turn behind) take ~90 s
    result = score_team(out, [m[0] for m in members], config_from_dict(member_config(cfg, 0, n, uri, uri)), cfg.demo.team_settle_s)
    (out / "demo.json").write_text(json.dumps(result, indent=2) + "\n")
    if not args.no_plots:
        from rmpf_link.analysis.plotting import plot_log
        from rmpf_link.analysis.team_plots import plot_team

        for p in plot_team([d / "daemon" for d, _, _ in members], out / "plots"):
            print(f"plot: {p}")
        for i, (d, _, _) in enumerate(members):
            plot_log(d / "daemon", out / "plots" / f"member-{i}")
    t = result["team"]
    sp, md = t["spacing_error_m"]["rms_after_settle"], t["min_distance_m"]
    print(
        f"team of {n}: engaged {t['engaged']}; spacing error RMS after settling "
        f"{'-' if sp is None else f'{sp:.2f} m'}; closest two boats {'-' if md is None else f'{md:.1f} m'} "
        f"(minimum separation {t['min_separation_m']:g} m); results in {out} (demo.json)"
    )
    return 0 if all(t["engaged"]) else 1


def _vehicle_track(path: Path) -> tuple[np.ndarray, np.ndarray]:
    rows = [r for r in read_jsonl(path) if r.get("kind") == "state"]
    return np.array([r["t"] for r in rows], dtype=float), np.array([r["pos_ned_m"][:2] for r in rows], dtype=float).reshape(-1, 2)


def score_team(out: Path, member_dirs: list[Path], cfg: Config, settle_s: float) -> dict[str, Any]:
    """``demo.json``: each member's true MPF error, and the team's spacing and closest approach from the truth."""
    target = [r for r in read_jsonl(out / "target_truth.jsonl") if r.get("type") == "truth"]
    tt = np.array([r["t_monotonic_s"] for r in target], dtype=float)
    tp = np.array([r["pos_ned_m"][:2] for r in target], dtype=float).reshape(-1, 2)
    th = np.unwrap(np.array([r["heading_rad"] for r in target], dtype=float))
    path = path_from_config(cfg.path)
    per_member, engaged_at, tracks = [], [], []
    for d in member_dirs:
        _, ticks, _ = read_flight_log(d / "daemon") if (d / "daemon" / "flight.jsonl").exists() else (None, [], [])
        vehicle = [r for r in read_jsonl(d / "vehicle_truth.jsonl") if r.get("kind") == "state"]
        t_eng = next((float(r["t"]) for r in ticks if r.get("state") == "ENGAGED"), None)
        engaged_at.append(t_eng)
        t, err = true_mpf_errors(ticks, vehicle, target, path, np.asarray(cfg.controller.epsilon_m), "t", "t_monotonic_s")
        per_member.append({"engaged": t_eng is not None, "true_mpf_error_m": summarise(t, err, (t_eng or 0.0) + settle_s)})
        tracks.append(_vehicle_track(d / "vehicle_truth.jsonl"))
    spacing, min_d = None, None
    if all(len(t) > 1 for t, _ in tracks) and tt.size > 1:
        lo, hi = max(max(t[0] for t, _ in tracks), tt[0]), min(min(t[-1] for t, _ in tracks), tt[-1])
        grid = np.arange(lo, hi, 0.1)
        pos = np.stack([np.column_stack([np.interp(grid, t, p[:, 0]), np.interp(grid, t, p[:, 1])]) for t, p in tracks], axis=1)
        min_d = team_scoring.min_distance_m(pos) if grid.size else None
        if all(e is not None for e in engaged_at) and grid.size:
            after = grid >= max(engaged_at) + settle_s  # type: ignore[type-var]
            tgt = np.column_stack([np.interp(grid[after], tt, tp[:, 0]), np.interp(grid[after], tt, tp[:, 1])])
            arcs = team_scoring.path_arc_m(pos[after], tgt, np.interp(grid[after], tt, th), cfg.path)
            spacing = team_scoring.rms(team_scoring.gap_errors_m(arcs, cfg.path.gamma_period or 0.0))
    return {
        "team": {
            "members": len(member_dirs),
            "engaged": [e is not None for e in engaged_at],
            "spacing_error_m": {"rms_after_settle": spacing},
            "min_distance_m": min_d,
            "min_separation_m": cfg.team.min_separation_m,
        },
        "settle_s": settle_s,
        "members": per_member,
    }
