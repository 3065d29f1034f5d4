"""The dispatcher both CLIs (``rmpf-link``, ``rmpf-sim``) share: one module per subcommand.

Each subcommand module exposes ``add_arguments(parser)`` and ``run(args) -> int``. argparse
exits 2 on bad usage.
"""

from __future__ import annotations

import argparse
import importlib


def build_parser(prog: str, description: str, subcommands: dict[str, tuple[str, str]]) -> argparse.ArgumentParser:
    """A parser with one subparser per ``name: (module, help)``."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (module, help_text) in subcommands.items():
        mod = importlib.import_module(module)
        p = sub.add_parser(name, help=help_text, description=help_text)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def dispatch(parser: argparse.ArgumentParser, argv: list[str] | None) -> int:
    """Parse ``argv`` and run the chosen subcommand; its return value is the exit code."""
    args = parser.parse_args(argv)
    return int(args._run(args))
