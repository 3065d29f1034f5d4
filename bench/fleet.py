"""Fleet scale: N daemons (20; ``--quick`` 4), each with its own SITL vehicle, following one target via a router.

Run twice: each follower alone on its own phase of the circle, then the same N as one team
(docs/team.md) on one path, coordinating through the same router: ``team_20_*`` (the members'
own spacing errors e_i from their flight logs, CPU per daemon, team-link bytes per member; in
the detail, the least distance between any two vehicles over the window and from the first
engagement of any member to the window's end, from the positions in the flight logs).

Processes on loopback, ports picked at run time: ``rmpf-link router --listen`` (Zenoh router),
``rmpf-sim target`` as a Zenoh client
publishing the paper loiter at 10 Hz, N ``rmpf-link run`` daemons at 10 Hz as Zenoh clients,
each on its own MAVLink port with its vehicle's system id and path phase 2 pi i / N, and one
``bench.fleet_host`` process hosting the N vehicles (default telemetry rates). The window
starts when every flight log shows ENGAGED. Jitter: the period error of every daemon's
ENGAGED ticks in the window (flight-log tick times), pooled; CPU: per daemon from
``/proc/PID/stat`` over the window, from outside. Floor, measured right after in the same
run: as many bare 10 Hz sleep-loop processes as followers (:func:`bench.common.sleep_loops`),
ticking together over a window as long, their |period error| pooled the same way
(``--quick``: beside the fleet's start-up).
"""

from __future__ import annotations

import json
import math
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import (
    PYTHON,
    Child,
    Figures,
    cli,
    engaged,
    free_port,
    free_ports,
    measure_window,
    sleep_loops,
    stop_all,
    summary,
    tick_records,
    wait_until,
    write_yaml,
)
from bench.daemon import period_errors

TARGET_START_NED_M = (60.0, 0.0)  # the loiter's start (due north of the centre), heading west
TARGET_HEADING_RAD = -math.pi / 2
PATH_RADIUS_M = 20.0


TEAM_SETTLE_S = 120.0  # the team's window starts this long after every member engaged: 20 boats 6.3 m apart sort themselves out (docs/team.md, "Cost")
TEAM_TOPOLOGY = "all"  # the default; ring costs less CPU but spaces 20 boats far worse (docs/team.md, "Cost")
TEAM_MIN_SEPARATION_M = 2.0  # 20 boats on a 20 m circle are 6.3 m apart: the default 5 m would make them all yield


def follower_config(i: int, n: int, mav_port: int, team_uri: str | None = None) -> dict[str, Any]:
    """Vehicle i starts on its own phase of the path about the target's start pose.

    Alone, each follower flies its own phase of the circle; as team member i (``team_uri``),
    every member flies the same path and the team's coordination spaces them (a start 0.05 rad
    off its even place, alternately ahead and behind, so there is spacing to correct).
    """
    phase = 2.0 * math.pi * i / n + (0.05 * (-1) ** i if team_uri else 0.0)
    px, py = PATH_RADIUS_M * math.cos(phase), -PATH_RADIUS_M * math.sin(phase)  # ccw circle, target frame
    c, s = math.cos(TARGET_HEADING_RAD), math.sin(TARGET_HEADING_RAD)
    north = TARGET_START_NED_M[0] + c * px - s * py
    east = TARGET_START_NED_M[1] + s * px + c * py
    cfg: dict[str, Any] = {
        "vehicle_sim": {
            "system_id": i + 1,
            "initial_pos_ned_m": [round(north, 3), round(east, 3)],
            "initial_heading_rad": TARGET_HEADING_RAD,
            "nav_ready_s": 0.5,
            "mavlink_uri": f"udpout:127.0.0.1:{mav_port}",
        },
        "autopilot_link": {"target_system": i + 1},
        "daemon": {"rate_hz": 10.0, "engage_retry_s": 0.5},
    }
    if team_uri is None:
        cfg["path"] = {"phase_rad": round(phase, 6)}
    else:
        cfg["team"] = {
            "name": "bench", "index": i, "members": n, "uri": team_uri, "min_separation_m": TEAM_MIN_SEPARATION_M,
            "topology": TEAM_TOPOLOGY,
        }  # fmt: skip
    return cfg


def measure(work: Path, n: int, window_s: float, team: bool = False, settle_s: float = 0.0) -> dict[str, Any]:
    """n daemons (as a coordinated team with ``team``) through one router; figures over ``window_s``, ``settle_s`` after all engaged."""
    locator = f"tcp/127.0.0.1:{free_port()}"
    uri = f"zenoh+client://{locator}"
    mav_ports = free_ports(n)
    children: list[Child] = []
    try:
        router = Child("router", cli("rmpf-link", "router", "--listen", locator), work)
        children.append(router)
        router.wait_line("READY", 30.0)
        tcfg = write_yaml(work / "target.yaml", {"target_sim": {"publish_rate_hz": 10.0}})
        target = Child("target", cli("rmpf-sim", "target", "--config", str(tcfg), "--target", uri), work)
        children.append(target)
        daemons, logs, cfgs = [], [], []
        for i in range(n):
            cfg = write_yaml(work / f"follower{i}.yaml", follower_config(i, n, mav_ports[i], uri if team else None))
            log = work / f"log{i}"
            d = Child(
                f"daemon{i}",
                cli("rmpf-link", "run", "--config", str(cfg), "--mavlink", f"udpin:127.0.0.1:{mav_ports[i]}",
                    "--target", uri, "--log", str(log), "--auto-engage"),
                work,
            )  # fmt: skip
            children.append(d)
            daemons.append(d)
            logs.append(log / "flight.jsonl")
            cfgs.append(str(cfg))
        target.wait_line("READY", 60.0)
        for d in daemons:
            d.wait_line("READY", 120.0)
        host_argv = [PYTHON, "-m", "bench.fleet_host"]
        for c in cfgs:
            host_argv += ["--config", c]
        host = Child("fleet_host", host_argv, work)
        children.append(host)
        host.wait_line("READY", 60.0)
        wait_until(lambda: all(engaged(p) for p in logs), 120.0, f"all {n} daemons to engage")
        time.sleep(1.0 + settle_s)
        pids = {f"daemon{i}": d.pid for i, d in enumerate(daemons)}
        pids.update({"fleet_host": host.pid, "router": router.pid, "target": target.pid})
        t_from = time.monotonic()
        usage = measure_window(pids, window_s)
        t_to = time.monotonic()
        for d in daemons:  # daemons first: each writes its summary
            d.terminate()  # all at once: they shut down in parallel
        exit_codes = [d.stop() for d in daemons]
    finally:
        stop_all(children)
    per_daemon = []
    pooled: list[float] = []
    overruns = 0
    spacing: list[float] = []
    link_rates: list[float] = []
    received_rates: list[float] = []
    tracks: list[tuple[np.ndarray, np.ndarray]] = []  # per daemon: tick times, vehicle positions (window)
    whole: list[tuple[np.ndarray, np.ndarray]] = []  # ... and from the first engagement of any member to the window's end
    ticks_of = [tick_records(log) for log in logs]
    t_engaged = min((r["t"] for ticks in ticks_of for r in ticks if r.get("state") == "ENGAGED"), default=t_from)
    for log, ticks in zip(logs, ticks_of):
        summ = log.parent / "summary.json"
        if summ.exists():
            s = json.loads(summ.read_text())
            overruns += int(s.get("loop", {}).get("overruns", 0))
            streaming_s = sum(float(s.get("time_in_state_s", {}).get(k, 0.0)) for k in ("ENGAGED", "TARGET_LOST"))
            if team and s.get("team_link") and streaming_s > 0:  # members publish while they stream
                link_rates.append(float(s["team_link"].get("bytes_published", 0)) / streaming_s)
                received_rates.append(float(s["team"]["messages"]["received"]) / streaming_s)
        spacing += [r["team"]["spacing_error_m"] for r in ticks
                    if t_from <= r["t"] <= t_to and isinstance(r.get("team"), dict) and not r["team"].get("alone", True)]  # fmt: skip
        for out, t0 in ((tracks, t_from), (whole, t_engaged)):
            track = [(r["t"], r["vehicle"]["pos_ned_m"][:2]) for r in ticks
                     if t0 <= r["t"] <= t_to and isinstance(r.get("vehicle"), dict)]  # fmt: skip
            if track:
                out.append((np.array([t for t, _ in track]), np.array([p for _, p in track], dtype=float)))
        per_daemon.append(period_errors(ticks, 10.0, t_from, t_to))
        t = np.array([r["t"] for r in ticks if r.get("state") == "ENGAGED" and t_from <= r["t"] <= t_to])
        if t.size > 1:
            pooled.extend(np.abs(np.diff(t) - 0.1).tolist())
    cpu = [usage[f"daemon{i}"]["cpu_percent"] for i in range(n)]
    rss = [usage[f"daemon{i}"]["rss_mb"] for i in range(n)]
    return {
        "followers": n,
        "window_s": window_s,
        "settle_s": settle_s,
        "router": "rmpf-link router",
        "target_publish_rate_hz": 10.0,
        "daemon_rate_hz": 10.0,
        "pooled_abs_period_error_ms": summary(pooled, 1e3),
        "per_daemon_p99_abs_period_error_ms": [d.get("abs_period_error_ms", {}).get("p99") for d in per_daemon],
        "skipped_deadlines_in_window": int(sum(d.get("skipped_deadlines", 0) for d in per_daemon)),
        "loop_overruns_whole_run": overruns,
        "machine_during_window": usage["_machine"],
        "daemon_cpu_percent": {"mean": round(float(np.mean(cpu)), 3), "max": round(float(np.max(cpu)), 3), "all": cpu},
        "daemon_rss_mb": {"mean": round(float(np.mean(rss)), 2), "max": round(float(np.max(rss)), 2)},
        "fleet_host": usage["fleet_host"],
        "router_usage": usage["router"],
        "target_usage": usage["target"],
        "daemon_exit_codes": exit_codes,
        **(
            {
                "team_spacing_error_m_rms": float(np.sqrt(np.mean(np.square(spacing)))) if spacing else float("nan"),
                "team_spacing_samples": len(spacing),
                "team_link_bytes_per_s_per_member": round(float(np.mean(link_rates)), 1) if link_rates else float("nan"),
                "team_messages_received_per_s_per_member": round(float(np.mean(received_rates)), 1) if received_rates else float("nan"),
                "team_min_distance_m": min_distance_m(tracks, t_from, t_to),
                "team_min_distance_from_engagement_m": min_distance_m(whole, t_engaged, t_to),
                "team_min_separation_m": TEAM_MIN_SEPARATION_M,
                "team_topology": TEAM_TOPOLOGY,
            }
            if team
            else {}
        ),
    }


def min_distance_m(tracks: list[tuple[np.ndarray, np.ndarray]], t_from: float, t_to: float) -> float:
    """The least horizontal distance between any two vehicles over the window, from the positions
    their autopilots reported (the flight logs), each track interpolated onto a common 10 Hz grid."""
    if len(tracks) < 2:
        return float("nan")
    grid = np.arange(t_from, t_to, 0.1)
    pos = np.stack([np.column_stack([np.interp(grid, t, p[:, 0]), np.interp(grid, t, p[:, 1])]) for t, p in tracks], axis=1)
    d = np.linalg.norm(pos[:, :, None, :] - pos[:, None, :, :], axis=-1)  # grid x n x n
    d[:, np.arange(len(tracks)), np.arange(len(tracks))] = np.inf
    return round(float(d.min()), 3)


def run(quick: bool) -> Figures:
    """The fleet (each follower alone), its sleep-loop floor, then the same fleet as one coordinated team."""
    n, window = (4, 3.0) if quick else (20, 60.0)
    with (
        tempfile.TemporaryDirectory(prefix="bench-fleet-") as d,
        tempfile.TemporaryDirectory(prefix="bench-fleet-floor-") as df,
        tempfile.TemporaryDirectory(prefix="bench-team-") as dt,
    ):
        if quick:  # the floor beside the fleet's start-up (quick checks completeness, not timing)
            with ThreadPoolExecutor(max_workers=1) as pool:
                f_floor = pool.submit(sleep_loops, Path(df), n, 10.0, window)
                res = measure(Path(d), n, window)
                floor = f_floor.result()
        else:  # right after the fleet's window
            res = measure(Path(d), n, window)
            floor = sleep_loops(Path(df), n, 10.0, window)
        team = measure(Path(dt), n, window, team=True, settle_s=0.0 if quick else TEAM_SETTLE_S)
    cpu_alone, cpu_team = res["daemon_cpu_percent"]["mean"], team["daemon_cpu_percent"]["mean"]
    return Figures(
        {
            "fleet_20_loop_jitter_ms_p99": res["pooled_abs_period_error_ms"].get("p99", float("nan")),
            "fleet_20_cpu_percent_per_daemon": cpu_alone,
            "floor_fleet_20_sleep_loops_10hz_period_error_ms_p99": floor["abs_period_error_ms"].get("p99", float("nan")),
            "team_20_spacing_error_m_rms": team["team_spacing_error_m_rms"],
            "team_20_cpu_percent_per_daemon": cpu_team,
            "team_20_cpu_overhead_percent_per_daemon": round(cpu_team - cpu_alone, 3),
            "team_20_link_bytes_per_s_per_member": team["team_link_bytes_per_s_per_member"],
        },
        {"fleet_detail": res, "fleet_sleep_loops_floor_detail": floor, "team_detail": team},
    )
