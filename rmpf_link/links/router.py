"""``rmpf-link router [--listen LOCATOR]``: a Zenoh router through the Python API (REFERENCE section 4).

No ``zenohd`` binary is available here; a Python session opened in ``router`` mode routes for
client sessions (``zenoh+client://LOCATOR`` on both the target source and the daemon), so a
fleet spread over several hosts meets at one address. Scouting is off: clients name the
router's locator explicitly. Prints ``READY router=<LOCATOR>`` (flushed) once it serves.
Exit codes: 0 after SIGINT/SIGTERM (session closed); 2 on a bad locator, i.e. one that does
not parse or that cannot be listened on (address in use, not local, unresolvable).
"""

from __future__ import annotations

import argparse
import select
import signal
import socket
import sys
from types import FrameType

from rmpf_link.links.target_uri import TargetUriError, parse_target_uri

DEFAULT_LISTEN = "tcp/0.0.0.0:7447"
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--listen",
        metavar="LOCATOR",
        default=DEFAULT_LISTEN,
        help=f"Zenoh locator to listen on, PROTOCOL/HOST:PORT (default {DEFAULT_LISTEN}); "
        "clients use zenoh+client://LOCATOR with the router's reachable address",
    )


def check_locator(locator: str) -> str:
    """``locator`` if it is a Zenoh locator (same rules as a ``zenoh+client://`` URI); ValueError saying why."""
    try:
        return parse_target_uri(f"zenoh+client://{locator}").locator
    except TargetUriError as exc:
        raise ValueError(exc.reason) from None


class _StopSignals:
    """SIGINT/SIGTERM record the signal and wake :meth:`wait` through ``signal.set_wakeup_fd``.

    Installed before the session opens, so a signal at any moment after start-up is seen.
    """

    def __init__(self) -> None:
        self._r, self._w = socket.socketpair()
        self._w.setblocking(False)
        self.received: int | None = None
        self._old_fd = signal.set_wakeup_fd(self._w.fileno(), warn_on_full_buffer=False)
        self._old = {s: signal.signal(s, self._on_signal) for s in STOP_SIGNALS}

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self.received = signum

    def wait(self) -> int:
        """Block until SIGINT or SIGTERM has arrived; returns its number."""
        while self.received is None:
            select.select([self._r], [], [])
            self._r.recv(64)
        return self.received

    def restore(self) -> None:
        for s, handler in self._old.items():
            signal.signal(s, handler)
        signal.set_wakeup_fd(self._old_fd)
        self._r.close()
        self._w.close()


def run(args: argparse.Namespace) -> int:
    try:
        locator = check_locator(args.listen)
    except ValueError as exc:
        print(f"rmpf-link router: --listen {args.listen!r}: {exc}", file=sys.stderr, flush=True)
        return 2
    from rmpf_link.links.target_sub import LinkOpenError
    from rmpf_link.links.zenoh_config import open_router

    stop = _StopSignals()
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
