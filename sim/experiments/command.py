"""``rmpf-sim experiment {paper,loss,outage,current,start-bearing,3d,team,ais,smoothness,faults}``: Sec. IV-D in lockstep, and beyond it.

``paper`` runs nominal MPF, RMPF-FOSM and RMPF-FOSM-DO, each with the paper's estimator and
the improved one (the coordinated-turn EKF), over seeds 0..N-1, in the scenario of
:mod:`sim.worlds.scenario`, and writes per configuration the mean RMS and maximum MPF error and the
chattering of both commands (JSON) plus Fig. 9-like plots; ``--plant lauv`` flies it with DUNE's
LSTS Light AUV instead of the paper's unicycle (:mod:`sim.worlds.scenario`). ``loss``, ``outage`` and
``current`` sweep link loss, a minutes-long outage and the current speed; ``start-bearing``
(:mod:`sim.experiments.start_bearing`) starts the default daemon from every bearing at two distances;
``3d`` (:mod:`sim.experiments.three_d`) flies an ROV on a helix and a tilted circle; ``team``
(:mod:`sim.experiments.team`) a coordinated team of boats on one path; ``ais``
(:mod:`sim.experiments.ais`) reports the paper's target as AIS, position-only vs velocity-fused;
``smoothness`` (:mod:`sim.experiments.smoothness`) flies the default daemon on every SITL vehicle
and scores what it sent (issue 24); ``faults`` (:mod:`sim.experiments.faults`) takes the default
boat through a GPS failsafe, a ground station's HOLD and a target blackout (issue 25).
Runs are spread over the machine's cores (processes; each run is independent and seeded, so
results do not depend on the worker count).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from rmpf_link.analysis.smoothness import mean_figures
from sim.experiments import three_d as experiment_3d
from sim.experiments import ais as experiment_ais
from sim.experiments import faults as experiment_faults
from sim.experiments import smoothness as experiment_smoothness
from sim.experiments import team as experiment_team
from sim.worlds import scenario
from sim.experiments import start_bearing
from sim.worlds.scenario import CONTROLLERS, ESTIMATORS, LAUV_GAMMA_DOT_D_M_S, PLANTS, Plant, RunResult, Scenario

IMPROVED = ESTIMATORS["improved"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "name", choices=["paper", "loss", "outage", "current", "start-bearing", "3d", "ais", "team", "smoothness", "faults"],
        help="which experiment",
    )
    p.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 per configuration (default 3)")
    p.add_argument(
        "--duration", type=float, default=None, help="simulated seconds per run (default 900; outage 1500; start-bearing, 3d and smoothness 600; faults 450)"
    )
    p.add_argument("--json", help="write the results here (JSON)")
    p.add_argument("--out", help="write plots (PNG) into this folder")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: all cores)")
    p.add_argument("--plant", choices=PLANTS, default="unicycle",
                   help="paper only: the paper's unicycle (default) or DUNE's LAUV (its limits, gamma_dot_d 0.5 m/s)")  # fmt: skip
    p.add_argument("--estimator", choices=("paper", "ct_ekf"), default=None,
                   help="smoothness only: estimator.type for every run (default: the configuration's)")  # fmt: skip
    start_bearing.add_arguments(p)


def run_and_report(args: argparse.Namespace, default_duration_s: float, settle_s: float,
                   experiment: Callable[[float, int], dict[str, Any]], table: Callable[[dict[str, Any]], str]) -> int:  # fmt: skip
    """An experiment's command: check ``--duration`` against its settle time, run, print ``table``, write ``--json``."""
    duration = args.duration if args.duration is not None else default_duration_s
    if duration <= settle_s:
        print(f"error: --duration {duration:g} s must be longer than the {settle_s:g} s settle time", file=sys.stderr)
        return 2
    data = experiment(duration, max(1, args.jobs))
    print(table(data))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(data, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def _job(args: tuple[str, str, int, Scenario]) -> RunResult:
    law, est, seed, sc = args
    return scenario.run(law, est, seed, sc)


def _map(jobs: list[tuple[str, str, int, Scenario]], workers: int) -> list[RunResult]:
    if workers <= 1 or len(jobs) == 1:
        return [_job(j) for j in jobs]
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
        return list(pool.map(_job, jobs))


def _mean(results: list[RunResult]) -> dict[str, Any]:
    """The figures' means over the seeds; ``smoothness`` the smoothness figures' (after 120 s), None where a run has none."""
    keys = ("rms_error_m", "max_error_m", "chattering_v", "chattering_r")
    out: dict[str, Any] = {k: float(np.mean([getattr(r, k) for r in results])) for k in keys}
    out["smoothness"] = _smoothness_mean(results)
    return out


def _smoothness_mean(results: list[RunResult]) -> dict[str, float | None]:
    """Each smoothness figure's mean over the runs (None where a run has none)."""
    return mean_figures([r.smoothness for r in results])


def _table(rows: list[tuple[str, dict[str, float]]], title: str) -> str:
    lines = [title, f"{'configuration':28s} {'rms [m]':>8s} {'max [m]':>8s} {'chat_v':>8s} {'chat_r':>8s}"]
    for name, m in rows:
        lines.append(
            f"{name:28s} {m['rms_error_m']:8.3f} {m['max_error_m']:8.3f} {m['chattering_v']:8.3f} {m['chattering_r']:8.3f}"
        )
    return "\n".join(lines)


def _per_combo(sc: Scenario, seeds: int, workers: int) -> dict[str, dict[str, float]]:
    """Every law with either estimator, the mean over the seeds: ``"<controller>/<estimator>"`` -> metrics."""
    combos = [(law, est_name) for law in CONTROLLERS for est_name in ESTIMATORS]
    jobs = [(law, ESTIMATORS[e], s, sc) for law, e in combos for s in range(seeds)]
    res = _map(jobs, workers)
    return {f"{law}/{e}": _mean(res[i * seeds : (i + 1) * seeds]) for i, (law, e) in enumerate(combos)}


def experiment_paper(seeds: int, duration_s: float, workers: int, plant: Plant = "unicycle") -> dict[str, Any]:
    """Sec. IV-D: every law and estimator; with ``plant`` lauv also the laws as written (no actuation rules)."""
    sc = Scenario(duration_s=duration_s, plant=plant)
    results = _per_combo(sc, seeds, workers)
    # Remark III.2: with the observer, a smaller rho suffices
    small = [(("fosm_do", IMPROVED, s, replace(sc, rho_m_s=0.05))) for s in range(seeds)]
    out = {
        "scenario": "paper",
        "plant": plant,
        "seeds": seeds,
        "duration_s": duration_s,
        "settle_s": sc.settle_s,
        "improved_estimator": IMPROVED,
        "results": results,
        "remark_iii_2": {"fosm_do/improved rho=0.05": _mean(_map(small, workers))},
    }
    if plant == "lauv":
        out["gamma_dot_d_m_s"] = LAUV_GAMMA_DOT_D_M_S
        out["law_as_written"] = _per_combo(replace(sc, rudder_rules=False), seeds, workers)
    return out


def experiment_loss(seeds: int, duration_s: float, workers: int) -> dict[str, Any]:
    grid = [(rate, burst) for rate in (0.0, 0.1, 0.3, 0.5, 0.7, 0.9) for burst in (1.0, 5.0, 20.0)]
    out: dict[str, Any] = {"scenario": "loss", "seeds": seeds, "duration_s": duration_s, "settle_s": 300.0, "results": {}}
    for est_name, est in ESTIMATORS.items():
        jobs = [("fosm_do", est, s, Scenario(duration_s=duration_s, loss_rate=r, burst_length=b)) for r, b in grid for s in range(seeds)]
        res = _map(jobs, workers)
        for i, (r, b) in enumerate(grid):
            out["results"][f"fosm_do/{est_name}/loss={r:.1f}/burst={b:g}"] = _mean(res[i * seeds : (i + 1) * seeds])
    return out


def experiment_outage(seeds: int, duration_s: float, workers: int) -> dict[str, Any]:
    """A 5-minute outage from t = 400 s: the target is held after 10 s; re-convergence after."""
    outage = (400.0, 300.0)
    out: dict[str, Any] = {"scenario": "outage", "seeds": seeds, "duration_s": duration_s, "outage_s": list(outage), "results": {}}
    end = outage[0] + outage[1]
    for law in CONTROLLERS:
        jobs = [(law, "paper", s, Scenario(duration_s=duration_s, settle_s=300.0, outage=outage, record=True)) for s in range(seeds)]
        res = _map(jobs, workers)
        times = []
        for r in res:
            t, e = r.series["t"], r.series["error_m"]
            after = (t >= end)
            ok = np.where(after & (e < 1.0))[0]
            # re-convergence: first time after the link returns from which the error stays < 1 m for 30 s
            rt = math.nan
            for idx in ok:
                win = (t >= t[idx]) & (t < t[idx] + 30.0)
                if np.all(e[win] < 1.0):
                    rt = float(t[idx] - end)
                    break
            times.append(rt)
        out["results"][law] = {
            "max_error_during_outage_m": float(np.mean([np.nanmax(r.series["error_m"][(r.series["t"] >= outage[0]) & (r.series["t"] < end)]) for r in res])),
            "reconvergence_s": float(np.nanmean(times)) if not all(math.isnan(x) for x in times) else None,
            "smoothness": _smoothness_mean(res),
        }
    return out


def experiment_current(seeds: int, duration_s: float, workers: int) -> dict[str, Any]:
    speeds = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
    out: dict[str, Any] = {"scenario": "current", "seeds": seeds, "duration_s": duration_s, "rho_m_s": 0.2, "results": {}}
    for law in CONTROLLERS:
        jobs = []
        for c in speeds:
            comp = c / math.sqrt(2.0)
            jobs += [(law, "paper", s, Scenario(duration_s=duration_s, current_ned_m_s=(comp, comp))) for s in range(seeds)]
        res = _map(jobs, workers)
        for i, c in enumerate(speeds):
            m = _mean(res[i * seeds : (i + 1) * seeds])
            m["rho_satisfies_10"] = 0.2 >= c  # ||d_v|| <= rho (the estimation-error terms of (10) aside)
            out["results"][f"{law}/current={c:.1f}"] = m
    return out


EXPERIMENTS = {"paper": experiment_paper, "loss": experiment_loss, "outage": experiment_outage, "current": experiment_current,
               "ais": experiment_ais.experiment_ais}  # fmt: skip


def run(args: argparse.Namespace) -> int:
    if args.plant != "unicycle" and args.name != "paper":
        print(f"error: --plant {args.plant} applies to experiment paper only", file=sys.stderr)
        return 2
    if args.name == "start-bearing":
        return start_bearing.run(args)
    if args.name == "3d":
        return run_and_report(args, experiment_3d.DURATION_S, experiment_3d.SETTLE_S, experiment_3d.experiment_3d, experiment_3d.table)
    if args.name == "smoothness":
        return run_and_report(
            args, experiment_smoothness.DURATION_S, experiment_smoothness.SCORE_FROM_S,
            functools.partial(experiment_smoothness.experiment_smoothness, estimator=args.estimator), experiment_smoothness.table,
        )  # fmt: skip
    if args.name == "faults":
        return run_and_report(
            args, experiment_faults.DURATION_S, experiment_faults.SETTLE_S, experiment_faults.experiment_faults, experiment_faults.table
        )
    if args.name == "team":
        return run_and_report(
            args, experiment_team.DURATION_S, experiment_team.SETTLE_S, experiment_team.experiment_team, experiment_team.table
        )
    if args.seeds < 1:
        print("error: --seeds must be >= 1", file=sys.stderr)
        return 2
    duration = args.duration if args.duration is not None else (1500.0 if args.name == "outage" else 900.0)
    if duration <= 300.0:
        print(f"error: --duration {duration:g} s must be longer than the 300 s settle time", file=sys.stderr)
        return 2
    if args.name == "paper":
        data = experiment_paper(args.seeds, duration, max(1, args.jobs), args.plant)
    else:
        data = EXPERIMENTS[args.name](args.seeds, duration, max(1, args.jobs))
    if args.name in ("paper", "loss", "current"):
        plant = f" ({args.plant})" if args.name == "paper" else ""
        print(_table(list(data["results"].items()), f"experiment {args.name}{plant}: mean over {args.seeds} seed(s), t >= 300 s"))
        if "remark_iii_2" in data:
            print(_table(list(data["remark_iii_2"].items()), "Remark III.2: observer with a smaller rho"))
        if "law_as_written" in data:
            print(_table(list(data["law_as_written"].items()), "the laws as written, without the actuation rules (the LAUV stalls)"))
    elif args.name == "ais":
        print(experiment_ais.table(data))
    else:
        for law, m in data["results"].items():
            print(f"{law:10s} max error during outage {m['max_error_during_outage_m']:7.2f} m, re-convergence {m['reconvergence_s']} s")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(data, indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.out and args.name != "ais":  # ais: a table, no plots
        from sim.experiments.plots import plot_experiment

        for p in plot_experiment(args.name, data, Path(args.out), duration):
            print(f"wrote {p}")
    return 0
