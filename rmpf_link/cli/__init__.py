"""rmpf-link: the guidance service.

Subcommands live in their own modules with ``add_arguments(parser)`` and ``run(args) -> int``.
Exit codes: 0 ok, 1 failure of the job itself, 2 bad usage or bad config.
"""

from __future__ import annotations

import argparse

from rmpf_link.cli.dispatch import build_parser as build_subcommand_parser
from rmpf_link.cli.dispatch import main as main_subcommand

SUBCOMMANDS = {
    "check-config": ("rmpf_link.cli.check_config", "validate a configuration file"),
    "run": ("rmpf_link.cli.run", "run the guidance daemon"),
    "demo": ("rmpf_link.cli.demo", "one-command demo: target sim, SITL vehicle and daemon on loopback"),
    "plot": ("rmpf_link.cli.plot", "draw the paper's figures from a flight log"),
    "replay": ("rmpf_link.cli.replay", "serve a recorded run to Foxglove (WebSocket) at X times real time"),
    "router": ("rmpf_link.cli.router", "a Zenoh router (Python API) for multi-host fleets"),
    "health": ("rmpf_link.cli.health", "report a running daemon's state (for HEALTHCHECK)"),
}


def build_parser() -> argparse.ArgumentParser:
    return build_subcommand_parser("rmpf-link", __doc__.splitlines()[0], SUBCOMMANDS)


def main(argv: list[str] | None = None) -> int:
    return main_subcommand("rmpf-link", __doc__.splitlines()[0], SUBCOMMANDS, argv)
