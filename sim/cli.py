"""``rmpf-sim``: the bundled simulators.

Subcommands are implemented in their own modules, each exposing ``add_arguments(parser)``
and ``run(args) -> int``: ``vehicle`` (sim.vehicle_main), ``target`` (sim.target_main),
``experiment`` (sim.experiments). Exit codes: 0 ok, 2 bad usage or bad config.
"""

from __future__ import annotations

import argparse
import importlib
import sys

SUBCOMMANDS = {
    "vehicle": ("sim.vehicle_main", "SITL vehicle emulating an ArduPilot Rover/boat (or PX4) over MAVLink 2"),
    "target": ("sim.target_main", "target simulator publishing its pose over a lossy link"),
    "experiment": ("sim.experiments", "lockstep experiments (paper, loss, outage, current)"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rmpf-sim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (module, help_text) in SUBCOMMANDS.items():
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name is None or not module.startswith(exc.name):
                raise
            continue  # not built yet
        p = sub.add_parser(name, help=help_text, description=help_text)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)  # exits 2 on bad usage
    return int(args._run(args))


if __name__ == "__main__":
    sys.exit(main())
