"""Subprocess helpers for tests: free loopback ports, processes whose output is read by a thread.

Waiting is always on an event with a deadline (never a bare sleep).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

from rmpf_link.links.ports import free_port, free_tcp_port

ROOT = Path(__file__).resolve().parents[2]
__all__ = ["Proc", "ROOT", "free_port", "free_tcp_port", "wait_for"]


class Proc:
    """A child process (``python -m`` of our CLIs) with its stdout lines collected by a thread."""

    def __init__(self, args: list[str], cwd: Path | None = None) -> None:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.p = subprocess.Popen(
            [sys.executable, *args], cwd=cwd or ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )
        self.lines: list[str] = []
        self.err: list[str] = []
        self._changed = threading.Condition()
        threading.Thread(target=self._read, args=(self.p.stdout, self.lines), daemon=True).start()
        threading.Thread(target=self._read, args=(self.p.stderr, self.err), daemon=True).start()

    def _read(self, stream, sink: list[str]) -> None:
        for line in stream:
            with self._changed:
                sink.append(line.rstrip("\n"))
                self._changed.notify_all()
        with self._changed:
            self._changed.notify_all()

    def wait_line(self, prefix: str, timeout_s: float) -> str | None:
        """The first stdout line starting with ``prefix``, waiting up to ``timeout_s``."""
        def found() -> str | None:
            return next((x for x in self.lines if x.startswith(prefix)), None)

        with self._changed:
            self._changed.wait_for(lambda: found() is not None or self.p.poll() is not None, timeout_s)
            return found()

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 15.0) -> int:
        if self.p.poll() is None:
            self.p.send_signal(sig)
        try:
            return self.p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()
            return -9


def wait_for(predicate, timeout_s: float, poll_s: float = 0.2) -> bool:
    """Poll ``predicate`` on an event with a deadline; True as soon as it holds."""
    ev = threading.Event()
    deadline = timeout_s
    waited = 0.0
    while waited <= deadline:
        if predicate():
            return True
        ev.wait(poll_s)
        waited += poll_s
    return predicate()


def processes_naming(path: Path | str) -> list[str]:
    """Command lines of the running processes that name ``path`` (what a demo started, left running)."""
    left = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if str(path) in cmd:
                left.append(cmd)
    return left
