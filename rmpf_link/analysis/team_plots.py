"""A team's figures from its members' flight logs (docs/team.md): trajectories and spacing errors.

:func:`plot_team` reads each member's ``flight.jsonl`` (the ``team`` part of its tick records,
``rmpf_link/guidance/record.py``) and draws ``team_trajectories.png`` (every member's
vehicle, and the target estimate of the first) and ``team_spacing.png`` (each member's spacing
error e_i of (T-1), its consensus correction c_i and separation yield y_i over time).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rmpf_link.analysis.plotting import _figure, _save
from rmpf_link.daemon.flightlog import read_flight_log


def _member(log_dir: Path) -> dict[str, Any]:
    header, ticks, _ = read_flight_log(log_dir)
    team = ((header or {}).get("config") or {}).get("team") or {}
    rows = [r for r in ticks if r.get("vehicle")]
    streamed = [r for r in rows if isinstance(r.get("team"), dict) and not r["team"].get("alone", True)]
    return {
        "label": f"member {team.get('index', '?')}" if team.get("name") else log_dir.name,
        "pos": np.array([r["vehicle"]["pos_ned_m"][:2] for r in rows]) if rows else np.zeros((0, 2)),
        "target": np.array([r["target"]["pos_ned_m"][:2] for r in rows if r.get("target", {}).get("pos_ned_m")]),
        "t": np.array([r["t"] for r in streamed], dtype=float),
        "spacing": np.array([r["team"]["spacing_error_m"] for r in streamed], dtype=float),
        "correction": np.array([r["team"]["correction_m_s"] for r in streamed], dtype=float),
        "yield": np.array([r["team"]["yield"] for r in streamed], dtype=float),
    }


def plot_team(log_dirs: list[Path], out: Path) -> list[Path]:
    """``team_trajectories.png`` and ``team_spacing.png`` of these members' logs into ``out``."""
    members = [_member(d) for d in log_dirs]
    fig, ax = _figure(1, (7.5, 7.0))
    for m in members:
        if len(m["pos"]):
            ax.plot(m["pos"][:, 1], m["pos"][:, 0], lw=1.0, label=m["label"])
    if members and len(members[0]["target"]):
        ax.plot(members[0]["target"][:, 1], members[0]["target"][:, 0], "k--", lw=0.8, label="target (estimate)")
    ax.set(xlabel="east [m]", ylabel="north [m]", title="team trajectories", aspect="equal")
    ax.legend(loc="best", fontsize=8)
    paths = [_save(fig, out / "team_trajectories.png")]
    fig, axes = _figure(3)
    t0 = min((float(m["t"][0]) for m in members if m["t"].size), default=0.0)
    for m in members:
        if m["t"].size:
            axes[0].plot(m["t"] - t0, m["spacing"], lw=0.8, label=m["label"])
            axes[1].plot(m["t"] - t0, m["correction"], lw=0.8)
            axes[2].plot(m["t"] - t0, m["yield"], lw=0.8)
    axes[0].set(ylabel="spacing error e_i [m]", title="team coordination (T-1)-(T-4)")
    axes[1].set(ylabel="correction c_i [m/s]")
    axes[2].set(ylabel="separation yield y_i", xlabel="time [s]", ylim=(-0.05, 1.05))
    axes[0].legend(loc="best", fontsize=8)
    paths.append(_save(fig, out / "team_spacing.png"))
    return paths
