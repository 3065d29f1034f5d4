"""``rmpf-link plot LOGDIR [--out DIR] [--truth FILE]``: the paper's figures from a flight log, as PNG.

Draws every figure of :func:`~rmpf_link.analysis.plotting.plot_log` into ``--out`` (default
``LOGDIR/plots``) and prints the paths written. Exit codes: 0 ok, 2 for a log directory that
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


def run(args: argparse.Namespace) -> int:
    out = args.out if args.out is not None else args.log_dir / "plots"
    try:
        paths = plot_log(args.log_dir, out, args.truth)
    except LogError as exc:
        print(f"rmpf-link plot: error: {exc}", file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    return 0
