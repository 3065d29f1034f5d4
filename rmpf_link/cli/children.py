"""The demos' child processes and what they read back (``rmpf-link demo``, ``rmpf-link demo --team``)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import IO, Any

PROGRESS_PERIOD_S = 5.0


class Child:
    """One process of the demo, its output teed to a log file; READY detected from stdout."""

    def __init__(self, name: str, argv: list[str], out_dir: Path) -> None:
        self.name = name
        self.log_path = out_dir / f"{name}.log"
        self._log: IO[str] = self.log_path.open("w", encoding="utf-8")
        self.ready = threading.Event()
        self.ready_line = ""
        self.lines: list[str] = []
        self.proc = subprocess.Popen(
            [sys.executable, *argv],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
            start_new_session=True,  # Ctrl-C reaches the demo only; it stops the children itself
        )
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._log.write(line)
            self._log.flush()
            line = line.rstrip("\n")
            self.lines.append(line)
            if line.startswith("READY") and not self.ready.is_set():
                self.ready_line = line
                self.ready.set()
        self.ready.set()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout_s: float = 15.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            rc = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait()
        self._log.close()
        return rc


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    rows = []
    if not path.exists():
        return rows
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            rows.append(json.loads(line))
        except ValueError:
            continue  # a torn last line
    return rows


def status(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def stop_children(children: list[Child]) -> None:
    """Stop the demo's children, the last started first; warn about any that did not exit cleanly."""
    for ch in reversed(children):
        rc = ch.stop()
        if rc not in (0, -signal.SIGTERM):
            print(f"warning: {ch.name} exited with {rc}; see {ch.log_path}", file=sys.stderr)


def not_started(children: list[Child], timeout_s: float = 30.0) -> Child | None:
    """The first child that printed no READY within ``timeout_s`` or has exited; None when all are up."""
    return next((ch for ch in children if not ch.ready.wait(timeout_s) or not ch.alive()), None)


def stopped(children: list[Child]) -> list[str]:
    """The names of the children that have exited."""
    return [ch.name for ch in children if not ch.alive()]


def error_text(st: dict[str, Any]) -> str:
    """A status file's MPF error for a progress line (``-`` while there is none)."""
    err = st.get("mpf_error_m")
    return f"{err:6.2f} m" if isinstance(err, (int, float)) else "   -   "
