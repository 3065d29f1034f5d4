"""``rmpf-link router [--listen LOCATOR]``: run a Zenoh router (:mod:`rmpf_link.links.router`) until signalled.

Prints ``READY router=<LOCATOR>`` (flushed) once it serves. Exit codes: 0 after SIGINT/SIGTERM
(session closed); 2 on a bad locator, i.e. one that does not parse or that cannot be listened
on (address in use, not local, unresolvable).
"""

from __future__ import annotations

import argparse
import signal
import sys

from rmpf_link.daemon.stop_signals import StopSignals
from rmpf_link.links.router import DEFAULT_LISTEN, check_locator


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--listen",
        metavar="LOCATOR",
        default=DEFAULT_LISTEN,
        help=f"Zenoh locator to listen on, PROTOCOL/HOST:PORT (default {DEFAULT_LISTEN}); "
        "clients use zenoh+client://LOCATOR with the router's reachable address",
    )


def run(args: argparse.Namespace) -> int:
    try:
        locator = check_locator(args.listen)
    except ValueError as exc:
        print(f"rmpf-link router: --listen {args.listen!r}: {exc}", file=sys.stderr, flush=True)
        return 2
    from rmpf_link.links.base import LinkOpenError
    from rmpf_link.links.zenoh_config import open_router

    stop = StopSignals()
    try:
        try:
            session = open_router(locator)
        except LinkOpenError as exc:
            print(f"rmpf-link router: --listen {locator}: cannot listen ({exc})", file=sys.stderr, flush=True)
            return 2
        try:
            print(f"READY router={locator}", flush=True)
            signum = stop.wait()
        finally:
            session.close()
        print(f"rmpf-link router: stopped on {signal.Signals(signum).name}", file=sys.stderr, flush=True)
        return 0
    finally:
        stop.restore()
