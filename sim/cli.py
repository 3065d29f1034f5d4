"""rmpf-sim: the bundled simulators.

Subcommands are implemented in their own modules, each exposing ``add_arguments(parser)``
and ``run(args) -> int``: ``vehicle`` (sim.mains.vehicle), ``target`` (sim.mains.target),
``experiment`` (sim.experiments.command). Exit codes: 0 ok, 2 bad usage or bad config.
"""

from __future__ import annotations

import argparse
import sys

from rmpf_link.cli.dispatch import build_parser as build_subcommand_parser
from rmpf_link.cli.dispatch import main as main_subcommand

SUBCOMMANDS = {
    "vehicle": ("sim.mains.vehicle", "SITL vehicle emulating an ArduPilot Rover/boat (or PX4) over MAVLink 2, or a DUNE LAUV over IMC"),
    "target": ("sim.mains.target", "target simulator publishing its pose over a lossy link"),
    "experiment": ("sim.experiments.command", "lockstep experiments (paper, loss, outage, current, start-bearing, 3d, ais, team, smoothness, faults)"),
}


def build_parser() -> argparse.ArgumentParser:
    return build_subcommand_parser("rmpf-sim", __doc__.splitlines()[0], SUBCOMMANDS)


def main(argv: list[str] | None = None) -> int:
    return main_subcommand("rmpf-sim", __doc__.splitlines()[0], SUBCOMMANDS, argv)


if __name__ == "__main__":
    sys.exit(main())
