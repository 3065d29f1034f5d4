"""The dispatcher both CLIs (``rmpf-link``, ``rmpf-sim``) share: one module per subcommand.

Each subcommand module exposes ``add_arguments(parser)`` and ``run(args) -> int``. argparse
exits 2 on bad usage. A command line that names its subcommand first imports that subcommand's
module alone (:func:`main`): ``rmpf-link run`` loads nothing of the demo, plot or replay code.
"""

from __future__ import annotations

import argparse
import importlib
import sys


def build_parser(
    prog: str, description: str, subcommands: dict[str, tuple[str, str]], only: str | None = None
) -> argparse.ArgumentParser:
    """A parser with one subparser per ``name: (module, help)``; with ``only``, that subcommand's arguments alone."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (module, help_text) in subcommands.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if only is None or name == only:
            mod = importlib.import_module(module)
            mod.add_arguments(p)
            p.set_defaults(_run=mod.run)
    return parser


def main(prog: str, description: str, subcommands: dict[str, tuple[str, str]], argv: list[str] | None) -> int:
    """Parse and run ``argv`` (default ``sys.argv[1:]``), importing only the module of the subcommand it names first."""
    args = sys.argv[1:] if argv is None else argv
    only = args[0] if args and args[0] in subcommands else None  # else (--help, a typo) every subcommand
    return dispatch(build_parser(prog, description, subcommands, only), args)


def dispatch(parser: argparse.ArgumentParser, argv: list[str] | None) -> int:
    """Parse ``argv`` and run the chosen subcommand; its return value is the exit code."""
    args = parser.parse_args(argv)
    return int(args._run(args))
