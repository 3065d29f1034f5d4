"""``rmpf-link plot LOGDIR [--out DIR] [--truth FILE] [--team LOGDIR2 ...] [--source auto|jsonl|mcap]``: figures, as PNG.

Draws every figure of :func:`~rmpf_link.analysis.plotting.plot_log` into ``--out`` (default
``LOGDIR/plots``) from ``flight.jsonl`` or ``flight.mcap`` (``--source``; default: the JSON
lines if present) and prints the paths written; with ``--team``, the team's figures
(:func:`~rmpf_link.analysis.team_plots.plot_team`) from LOGDIR and the other members' logs. Exit codes: 0 ok, 2 for a log directory that
cannot be plotted (missing, empty, invalid) or bad usage.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rmpf_link.analysis.plotting import plot_log
from rmpf_link.analysis.series import TRUTH_NAME, LogError
from rmpf_link.daemon.flightlog import FLIGHT_LOG_NAME


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log_dir", metavar="LOGDIR", type=Path, help=f"a log directory holding {FLIGHT_LOG_NAME}")
    parser.add_argument("--out", type=Path, default=None, help="directory for the PNGs (default: LOGDIR/plots)")
    parser.add_argument(
        "--truth", type=Path, default=None,
        help=f"ground-truth JSONL of the target (default: LOGDIR/{TRUTH_NAME} if present)",
    )
    parser.add_argument(
        "--team", type=Path, nargs="+", metavar="LOGDIR2", default=None,
        help="other team members' log directories: also draw the team's trajectories and spacing errors (docs/team.md)",
    )
    parser.add_argument(
        "--source", choices=("auto", "jsonl", "mcap"), default="auto",
        help=f"which log to read: {FLIGHT_LOG_NAME}, flight.mcap, or auto (the first if present)",
    )


def run(args: argparse.Namespace) -> int:
    out = args.out if args.out is not None else args.log_dir / "plots"
    try:
        paths = plot_log(args.log_dir, out, args.truth, args.source)
        if args.team:
            from rmpf_link.analysis.team_plots import plot_team

            paths += plot_team([args.log_dir, *args.team], out)
    except LogError as exc:
        print(f"rmpf-link plot: error: {exc}", file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    return 0
