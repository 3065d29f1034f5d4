"""``rmpf-sim experiment start-bearing``: does the default daemon converge from every start?

The default daemon logic (:class:`~rmpf_link.guidance.engine.DaemonEngine` with ``Config()``
defaults, auto-engage on) flies the bundled SITL vehicle in lockstep
(:class:`~sim.worlds.lockstep.World`, message objects, no codec) against the paper's loiter as ground
truth (``target_sim.trajectory: loiter_exact``: a 60 m counter-clockwise circle about the origin
at 1 m/s, starting at (60, 0) heading west; pose at 1 Hz with the default noise and seed). The
vehicle (``boat``: the rudder boat, the SITL default, or ``unicycle``) starts at rest heading
north in the default current (0.1 m/s N + 0.1 m/s E), with the target's start at distance D and
at bearing b from the vehicle's nose (clockwise, NED): p_v(0) = p_t(0) - D (cos(psi_v + b),
sin(psi_v + b)). The default grid is both plants x b in 0, 15, ..., 345 deg x D in {30, 60} m.

Each run is sampled once per control period: ||e_v|| = ||p_bar_v - p_d|| against the *true*
target pose and the controller's gamma (:meth:`~sim.worlds.lockstep.World.true_mpf_error_m`),
undefined until the daemon first streams. Per start: the time to the first ||e_v|| < 1.5 m
(``converge_s``), the largest ||e_v|| from then on (``max_error_after_m``) and the RMS of ||e_v||
over t >= 120 s (``rms_after_120s_m``), and the smoothness figures of the commands it sent from
120 s (``smoothness``, :mod:`rmpf_link.analysis.smoothness`); a start passes if it converges
within 120 s and stays below 1.5 m afterwards. Starts run in worker processes; every run is deterministic (default
seeds), so results do not depend on the worker count.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from rmpf_link.analysis.smoothness import series_figures
from rmpf_link.config import Config
from rmpf_link.safety.states import STREAMING_STATES
from sim.worlds.lockstep import World
from sim.trajectories import trajectory_from_config

PLANTS = ("boat", "unicycle")
BEARINGS_DEG = tuple(float(b) for b in range(0, 360, 15))
DISTANCES_M = (30.0, 60.0)
DURATION_S = 600.0
CONVERGED_BELOW_M = 1.5  # ||e_v|| below this counts as converged
CONVERGE_WITHIN_S = 120.0  # pass: converged by then ...
RMS_FROM_S = 120.0  # ... and the RMS is taken from then on
INITIAL_HEADING_RAD = 0.0  # north


@dataclass(frozen=True)
class Start:
    """One start: the plant, and where the target's start lies as seen from the vehicle."""

    plant: str
    bearing_deg: float  # clockwise from the vehicle's nose
    distance_m: float


@dataclass(frozen=True)
class StartRun:
    """One run's metrics and its sampled error (``error_m`` is NaN until the daemon first streams)."""

    start: Start
    converge_s: float | None
    max_error_after_m: float | None
    rms_after_120s_m: float | None
    t_s: np.ndarray
    error_m: np.ndarray
    smoothness: dict[str, float | None] = field(default_factory=dict)  # of what was sent, after 120 s

    @property
    def passed(self) -> bool:
        """Converged within 120 s and below 1.5 m from then on."""
        return (
            self.converge_s is not None
            and self.converge_s <= CONVERGE_WITHIN_S
            and self.max_error_after_m is not None
            and self.max_error_after_m < CONVERGED_BELOW_M
        )

    def row(self) -> dict[str, Any]:
        """The JSON record of this start."""
        return {
            "plant": self.start.plant,
            "bearing_deg": self.start.bearing_deg,
            "distance_m": self.start.distance_m,
            "converge_s": self.converge_s,
            "max_error_after_m": self.max_error_after_m,
            "rms_after_120s_m": self.rms_after_120s_m,
            "smoothness": self.smoothness,
        }


def start_config(start: Start) -> Config:
    """``Config()`` with the exact loiter as the target and the vehicle placed for ``start``."""
    base = Config()
    target = replace(base.target_sim, trajectory="loiter_exact")
    n_t, e_t = trajectory_from_config(target).at(0.0).pos_ned_m[:2]
    bearing_ned_rad = INITIAL_HEADING_RAD + math.radians(start.bearing_deg)
    pos_ned_m = (n_t - start.distance_m * math.cos(bearing_ned_rad), e_t - start.distance_m * math.sin(bearing_ned_rad))
    vehicle = replace(base.vehicle_sim, plant=start.plant, initial_pos_ned_m=pos_ned_m, initial_heading_rad=INITIAL_HEADING_RAD)
    return replace(base, vehicle_sim=vehicle, target_sim=target)


def sample_error(start: Start, duration_s: float) -> tuple[np.ndarray, np.ndarray, dict[str, float | None]]:
    """Times k * period (k = 1..N), the true ||e_v|| after each control period (NaN before streaming) and the
    smoothness figures of what was sent from 120 s (:mod:`rmpf_link.analysis.smoothness`)."""
    cfg = start_config(start)
    world = World(cfg, auto_engage=True, codec=False)
    g = world.engine.guidance
    period_s = 1.0 / cfg.daemon.rate_hz
    n = int(round(duration_s / period_s))
    t_s = period_s * np.arange(1, n + 1)
    error_m = np.full(n, math.nan)
    yaw, speed, gamma_dot = np.zeros(n), np.zeros(n), np.full(n, math.nan)
    engaged = False
    for k in range(n):
        world.run_until(float(t_s[k]))
        engaged = engaged or g.state in STREAMING_STATES
        if engaged:  # from the first streaming tick on, gamma is the controller's
            error_m[k] = world.true_mpf_error_m()
        r = world.last_output.result if world.last_output is not None else None
        if r is not None and r.step is not None and r.setpoint is not None:
            yaw[k], speed[k] = g.sent_motion(r.setpoint)
            gamma_dot[k] = r.step.gamma_dot
    return t_s, error_m, series_figures(t_s, yaw, speed, gamma_dot, g.params.gamma_dot_d_m_s)


def run_start(start: Start, duration_s: float) -> StartRun:
    """One start: run it and compute its metrics."""
    t_s, error_m, smoothness = sample_error(start, duration_s)
    below = np.flatnonzero(error_m < CONVERGED_BELOW_M)  # NaN compares False: not converged
    converge_s = max_after_m = None
    if below.size:
        converge_s = round(float(t_s[below[0]]), 6)
        max_after_m = float(np.nanmax(error_m[below[0] :]))
    late = error_m[t_s >= RMS_FROM_S]
    rms_m = float(np.sqrt(np.mean(np.square(late)))) if late.size else math.nan
    return StartRun(start, converge_s, max_after_m, rms_m if math.isfinite(rms_m) else None, t_s, error_m, smoothness)


def _job(args: tuple[Start, float]) -> StartRun:
    return run_start(*args)


def run_starts(starts: list[Start], duration_s: float, workers: int) -> list[StartRun]:
    """Every start, in order, over ``workers`` processes."""
    jobs = [(s, duration_s) for s in starts]
    if workers <= 1 or len(jobs) == 1:
        return [_job(j) for j in jobs]
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
        return list(pool.map(_job, jobs))


def grid(plants: tuple[str, ...], bearings_deg: tuple[float, ...], distances_m: tuple[float, ...]) -> list[Start]:
    """Every (plant, bearing, distance), plant-major."""
    return [Start(p, b, d) for p in plants for b in bearings_deg for d in distances_m]


def summarise(runs: list[StartRun], duration_s: float, wall_s: float) -> dict[str, Any]:
    """The experiment's JSON: per-start results, the pass criteria, the failing starts."""
    failing = [{k: r.row()[k] for k in ("plant", "bearing_deg", "distance_m")} for r in runs if not r.passed]
    return {
        "experiment": "start-bearing",
        "duration_s": duration_s,
        "criteria": {
            "converged_below_m": CONVERGED_BELOW_M,
            "converge_within_s": CONVERGE_WITHIN_S,
            "rms_from_s": RMS_FROM_S,
            "pass": "converge_s <= converge_within_s and max_error_after_m < converged_below_m",
        },
        "all_pass": not failing,
        "failing": failing,
        "wall_s": round(wall_s, 3),
        "results": [r.row() for r in runs],
    }


def experiment_start_bearing(
    plants: tuple[str, ...] = PLANTS,
    bearings_deg: tuple[float, ...] = BEARINGS_DEG,
    distances_m: tuple[float, ...] = DISTANCES_M,
    duration_s: float = DURATION_S,
    workers: int = os.cpu_count() or 1,
) -> tuple[dict[str, Any], list[StartRun]]:
    """Run the grid; the JSON summary and the runs (with their error series, for plots)."""
    t0 = time.perf_counter()
    runs = run_starts(grid(plants, bearings_deg, distances_m), duration_s, workers)
    return summarise(runs, duration_s, time.perf_counter() - t0), runs


def _fmt(x: float | None, digits: int) -> str:
    """``x`` in 8 columns, ``-`` for None."""
    return f"{x:8.{digits}f}" if x is not None else f"{'-':>8s}"


def table(runs: list[StartRun]) -> str:
    """One line per (plant, bearing), the distances side by side; ``*`` marks a failing start."""
    distances = sorted({r.start.distance_m for r in runs})
    cells = {(r.start.plant, r.start.bearing_deg, r.start.distance_m): r for r in runs}
    head = "".join(f" | D={d:g} m: {'conv [s]':>8s} {'max [m]':>8s} {'rms [m]':>8s}  " for d in distances)
    lines = [f"{'plant':8s} {'b [deg]':>7s}{head}".rstrip()]
    for plant, bearing in dict.fromkeys((r.start.plant, r.start.bearing_deg) for r in runs):
        line = f"{plant:8s} {bearing:7g}"
        for d in distances:
            r = cells[(plant, bearing, d)]
            mark = " " if r.passed else "*"
            pad = " " * len(f"D={d:g} m:")
            line += f" | {pad} {_fmt(r.converge_s, 1)} {_fmt(r.max_error_after_m, 2)} {_fmt(r.rms_after_120s_m, 3)} {mark}"
        lines.append(line.rstrip())
    return "\n".join(lines)


def plot(runs: list[StartRun], out: Path) -> list[Path]:
    """||e_v|| against time, one curve per start, one PNG per (plant, distance), log scale."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    paths = []
    for plant, distance in dict.fromkeys((r.start.plant, r.start.distance_m) for r in runs):
        fig = Figure(figsize=(9, 5))
        ax = fig.add_subplot()
        for r in runs:
            if (r.start.plant, r.start.distance_m) == (plant, distance):
                color = colormaps["twilight"](r.start.bearing_deg / 360.0)
                ax.plot(r.t_s, r.error_m, color=color, lw=0.8, label=f"{r.start.bearing_deg:g} deg")
        ax.axhline(CONVERGED_BELOW_M, color="tab:red", ls="--", lw=0.8)
        ax.axvline(CONVERGE_WITHIN_S, color="0.5", ls=":", lw=0.8)
        ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("true MPF error ||e_v|| [m]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", ncol=4, title="bearing of the target")
        ax.set_title(f"{plant}: target {distance:g} m away at each bearing from the nose")
        path = out / f"start_bearing_{plant}_{distance:g}m.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return tuple(dict.fromkeys(values))  # each once, in order


def _distances(text: str) -> tuple[float, ...]:
    values = _floats(text)
    if not all(v > 0.0 for v in values):
        raise argparse.ArgumentTypeError(f"expected distances > 0 m, got {text!r}")
    return values


def _plants(text: str) -> tuple[str, ...]:
    values = tuple(dict.fromkeys(text.split(",")))
    bad = [v for v in values if v not in PLANTS]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown plant(s) {bad}: expected a comma-separated subset of {','.join(PLANTS)}")
    return values


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The grid flags (on ``rmpf-sim experiment``; the other experiments ignore them)."""
    p.add_argument("--plants", type=_plants, default=PLANTS, help="start-bearing: plants (default boat,unicycle)")
    p.add_argument(
        "--bearings", type=_floats, default=BEARINGS_DEG, help="start-bearing: bearings in degrees (default 0,15,...,345)"
    )
    p.add_argument("--distances", type=_distances, default=DISTANCES_M, help="start-bearing: distances in m (default 30,60)")


def run(args: argparse.Namespace) -> int:
    """``rmpf-sim experiment start-bearing``: run the grid, print the table, write JSON / PNG."""
    duration_s = args.duration if args.duration is not None else DURATION_S
    if not duration_s > 0.0:
        print(f"error: --duration {duration_s:g} s must be > 0", file=sys.stderr)
        return 2
    data, runs = experiment_start_bearing(args.plants, args.bearings, args.distances, duration_s, max(1, args.jobs))
    print(f"experiment start-bearing: {duration_s:g} s per start, true ||e_v||; * = not below "
          f"{CONVERGED_BELOW_M:g} m by {CONVERGE_WITHIN_S:g} s and after")
    print(table(runs))
    print(f"{len(runs) - len(data['failing'])}/{len(runs)} starts pass; wall time {data['wall_s']:.1f} s")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(data, indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.out:
        for path in plot(runs, Path(args.out)):
            print(f"wrote {path}")
    return 0
