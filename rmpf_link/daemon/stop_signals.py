"""SIGINT/SIGTERM for long-running processes: a flag plus a wake-up through ``signal.set_wakeup_fd``.

Installed before a process opens its links, so a signal at any moment after start-up is seen,
and a :meth:`StopSignals.wait` in ``select`` returns as soon as one arrives.
"""

from __future__ import annotations

import select
import signal
import socket
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """Records the first stop signal's number in :attr:`signum`; :meth:`restore` undoes the handlers."""

    def __init__(self) -> None:
        self._r, self._w = socket.socketpair()
        self._r.setblocking(False)
        self._w.setblocking(False)
        self.signum: int | None = None
        self._old_fd = signal.set_wakeup_fd(self._w.fileno(), warn_on_full_buffer=False)
        self._old = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.signum = signum

    def is_set(self) -> bool:
        return self.signum is not None

    def wait(self, timeout_s: float | None = None) -> int | None:
        """Wait up to ``timeout_s`` (None: until a signal); the signal's number, or None if none came."""
        while not self.is_set():
            ready, _, _ = select.select([self._r], [], [], None if timeout_s is None else max(0.0, timeout_s))
            if ready:  # a timeout (the loop's every wake-up) reads nothing: no recv, no exception
                try:
                    while self._r.recv(64):
                        pass
                except BlockingIOError:
                    pass
            if timeout_s is not None:
                break
        return self.signum

    def restore(self) -> None:
        for s, handler in self._old.items():
            signal.signal(s, handler)
        signal.set_wakeup_fd(self._old_fd)
        self._r.close()
        self._w.close()
