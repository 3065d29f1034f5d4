"""``rmpf-link``: the guidance service.

Subcommands live in their own modules with ``add_arguments(parser)`` and ``run(args) -> int``.
Exit codes: 0 ok, 1 failure of the job itself, 2 bad usage or bad config.
"""

from __future__ import annotations

import argparse
import importlib
import sys

SUBCOMMANDS = {
    "check-config": ("rmpf_link.cli_check_config", "validate a configuration file"),
    "run": ("rmpf_link.daemon.main", "run the guidance daemon"),
    "demo": ("rmpf_link.demo", "one-command demo: target sim, SITL vehicle and daemon on loopback"),
    "plot": ("rmpf_link.plotting", "draw the paper's figures from a flight log"),
    "router": ("rmpf_link.links.router", "a Zenoh router (Python API) for multi-host fleets"),
    "health": ("rmpf_link.daemon.health", "report a running daemon's state (for HEALTHCHECK)"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rmpf-link", description=__doc__.splitlines()[0])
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
