"""Figures of ``rmpf-sim experiment`` (PNG, matplotlib Agg): Fig. 9 and trajectories, loss, outage, current."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from rmpf_link.analysis.plotting import plot_error, plot_error_comparison, plot_trajectories
from sim.worlds import scenario
from sim.worlds.scenario import CONTROLLERS, ESTIMATORS, Scenario

LABELS = {"nominal": "nominal MPF (rho = 0)", "fosm": "RMPF-FOSM", "fosm_do": "RMPF-FOSM-DO"}


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _paper(out: Path, duration_s: float) -> list[Path]:
    paths = []
    for est_name, est in ESTIMATORS.items():
        runs = {law: scenario.run(law, est, 0, Scenario(duration_s=duration_s, record=True)) for law in CONTROLLERS}
        series = {LABELS[law]: (r.series["t"], r.series["error_m"]) for law, r in runs.items()}
        paths.append(plot_error_comparison(series, out / f"paper_fig9_{est_name}.png"))
        r = runs["fosm_do"]
        fig = Figure(figsize=(7, 7))
        ax = fig.add_subplot()
        plot_trajectories(ax, r.series["vehicle"], r.series["target_est"], r.series["p_d"], r.series["target"])
        ax.set_title(f"RMPF-FOSM-DO, {est_name} estimator, seed 0")
        paths.append(_save(fig, out / f"paper_trajectories_{est_name}.png"))
    return paths


def _loss(data: dict[str, Any], out: Path) -> list[Path]:
    fig = Figure(figsize=(8, 5))
    ax = fig.add_subplot()
    curves: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for key, m in data["results"].items():
        _, est, loss, burst = key.split("/")
        curves.setdefault((est, burst), []).append((float(loss.split("=")[1]), m["rms_error_m"]))
    for (est, burst), pts in sorted(curves.items()):
        pts.sort()
        ax.plot([100 * p[0] for p in pts], [p[1] for p in pts], "o-", label=f"{est} estimator, {burst.replace('burst=', 'burst ')}")
    ax.set_xlabel("link loss [%]")
    ax.set_ylabel("steady-state RMS MPF error [m]")
    ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title("RMPF-FOSM-DO against random link loss (Gilbert-Elliott bursts)")
    return [_save(fig, out / "loss.png")]


def _outage(data: dict[str, Any], out: Path, duration_s: float) -> list[Path]:
    start, length = data["outage_s"]
    fig = Figure(figsize=(9, 4.5))
    ax = fig.add_subplot()
    for law in CONTROLLERS:
        r = scenario.run(law, "paper", 0, Scenario(duration_s=duration_s, outage=(start, length), record=True))
        plot_error(ax, r.series["t"], r.series["error_m"], label=LABELS[law], lw=0.9)
    ax.axvspan(start, start + length, color="0.85", label="link down")
    ax.set_yscale("log")
    ax.set_ylim(0.01, None)
    ax.legend(fontsize="small")
    ax.set_title(f"{length:.0f} s outage from t = {start:.0f} s: target held after 10 s")
    return [_save(fig, out / "outage.png")]


def _current(data: dict[str, Any], out: Path) -> list[Path]:
    fig = Figure(figsize=(8, 5))
    ax = fig.add_subplot()
    for law in CONTROLLERS:
        pts = sorted(
            (float(k.split("=")[1]), m["rms_error_m"]) for k, m in data["results"].items() if k.startswith(law + "/")
        )
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=LABELS[law])
    ax.axvline(data["rho_m_s"], color="tab:red", ls="--", lw=0.8, label="current = rho (bound (10))")
    ax.set_xlabel("current speed [m/s]")
    ax.set_ylabel("steady-state RMS MPF error [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title("Error against current speed (rho = 0.2)")
    return [_save(fig, out / "current.png")]


def plot_experiment(name: str, data: dict[str, Any], out: Path, duration_s: float) -> list[Path]:
    """The PNG figures of one experiment (re-running seed 0 with time series where a figure needs them)."""
    if name == "paper":
        return _paper(out, duration_s)
    if name == "loss":
        return _loss(data, out)
    if name == "outage":
        return _outage(data, out, duration_s)
    return _current(data, out)


