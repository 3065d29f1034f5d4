"""Shared helpers: per-call timing, percentiles, free ports, child processes and /proc sampling."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np
import yaml

from rmpf_link.links import ports

PYTHON = sys.executable
VENV_BIN = Path(sys.executable).parent
CLK_TCK = os.sysconf("SC_CLK_TCK")
PAGE_KB = os.sysconf("SC_PAGE_SIZE") // 1024


@dataclass
class Figures:
    """What a figure family returns: top-level numbers and nested detail."""

    top: dict[str, float] = field(default_factory=dict)
    detail: dict[str, Any] = field(default_factory=dict)


# ----------------------------------------------------------------------------- statistics


def pct(values: Sequence[float] | np.ndarray, q: float) -> float:
    a = np.asarray(values, dtype=float)
    return float(np.percentile(a, q)) if a.size else math.nan


def summary(values: Sequence[float] | np.ndarray, scale: float = 1.0, digits: int = 3) -> dict[str, float]:
    """n, p50, p90, p99, max, mean of ``values * scale``."""
    a = np.asarray(values, dtype=float) * scale
    if a.size == 0:
        return {"n": 0}
    return {
        "n": int(a.size),
        "p50": round(float(np.percentile(a, 50)), digits),
        "p90": round(float(np.percentile(a, 90)), digits),
        "p99": round(float(np.percentile(a, 99)), digits),
        "max": round(float(a.max()), digits),
        "mean": round(float(a.mean()), digits),
    }


def time_calls_us(fn: Callable[[], Any], n: int, warmup: int = 200) -> np.ndarray:
    """Per-call wall times (us) of ``fn()`` over ``n`` calls, each timed alone with perf_counter_ns."""
    for _ in range(warmup):
        fn()
    clock = time.perf_counter_ns
    out = np.empty(n)
    for i in range(n):
        t0 = clock()
        fn()
        out[i] = clock() - t0
    return out / 1e3


def time_batch_us(fn: Callable[[], Any], n: int, repeat: int = 5) -> float:
    """Best-of-``repeat`` mean per-call time (us) of ``n`` back-to-back calls (for sub-us operations)."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter_ns()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter_ns() - t0) / n)
    return best / 1e3


# ----------------------------------------------------------------------------- ports, files


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A free port on 127.0.0.1 (TCP by default here; SOCK_DGRAM for UDP)."""
    return ports.free_port(kind)


def free_ports(n: int, kind: int = socket.SOCK_STREAM) -> list[int]:
    """``n`` distinct free ports (all held open until chosen, so they differ)."""
    socks = [socket.socket(socket.AF_INET, kind) for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [int(s.getsockname()[1]) for s in socks]
    finally:
        for s in socks:
            s.close()


def write_yaml(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """JSON lines (a torn last line is ignored)."""
    out = []
    if not path.exists():
        return out
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def tick_records(flight_log: Path) -> list[dict[str, Any]]:
    return [r for r in read_jsonl(flight_log) if r.get("kind") == "tick"]


# ----------------------------------------------------------------------------- processes


class Child:
    """A child process whose stdout is drained by a thread; ``wait_line(prefix)`` waits with a deadline."""

    def __init__(self, name: str, argv: list[str], log_dir: Path, env: dict[str, str] | None = None) -> None:
        self.name = name
        self.argv = argv
        self._err = open(log_dir / f"{name}.stderr", "w")
        full_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        self.proc = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stderr=self._err, stdin=subprocess.DEVNULL, text=True, env=full_env
        )
        self.lines: list[str] = []
        self._terminated = False
        self._cond = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._cond:
                self.lines.append(line.rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    def wait_line(self, prefix: str, timeout_s: float) -> str:
        """The first stdout line starting with ``prefix``; RuntimeError on exit or deadline."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                for line in self.lines:
                    if line.startswith(prefix):
                        return line
                if self.proc.poll() is not None and not self._reader.is_alive():
                    raise RuntimeError(f"{self.name} exited ({self.proc.returncode}) before {prefix!r}: {self.stderr_tail()}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise RuntimeError(f"{self.name}: no {prefix!r} within {timeout_s:g} s: {self.stderr_tail()}")
                self._cond.wait(min(left, 0.2))

    def stderr_tail(self, n: int = 400) -> str:
        self._err.flush()
        try:
            return Path(self._err.name).read_text()[-n:]
        except OSError:
            return ""

    def terminate(self) -> None:
        """SIGTERM this child once (a second one could land while Python finalises, which exits -15)."""
        if not self._terminated and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            self._terminated = True

    def stop(self, timeout_s: float = 10.0) -> int | None:
        """SIGTERM this child (only it), wait; SIGKILL it if it does not exit in time."""
        if self.proc.poll() is None:
            self.terminate()
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5.0)
        self._reader.join(2.0)
        self._err.close()
        return self.proc.returncode


def stop_all(children: Iterable[Child]) -> None:
    """SIGTERM every child first (they shut down in parallel), then reap each."""
    kids = list(children)
    for c in kids:
        c.terminate()
    for c in kids:
        c.stop()


def cli(tool: str, *args: str) -> list[str]:
    """argv of a console script of this venv (``rmpf-link``, ``rmpf-sim``)."""
    return [str(VENV_BIN / tool), *args]


# ----------------------------------------------------------------------------- /proc


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (all its threads, live and exited), from /proc/PID/stat."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # fields 14, 15 of stat(5)


def rss_mb(pid: int) -> float:
    """Resident set size (VmRSS) in MB (MiB), from /proc/PID/status."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return math.nan


def machine_busy_s() -> tuple[float, float]:
    """(busy, total) CPU seconds of the whole machine since boot, summed over cores (/proc/stat)."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    idle = v[3] + (v[4] if len(v) > 4 else 0)  # idle + iowait
    total = sum(v[:8])
    return (total - idle) / CLK_TCK, total / CLK_TCK


def measure_window(pids: dict[str, int], window_s: float, sample_s: float = 1.0) -> dict[str, dict[str, float]]:
    """CPU % of one core (mean over the window) and RSS (max of 1 Hz samples, MB) of each process, from outside.

    ``_machine``: the whole machine over the same window (busy cores, and those not used by ``pids``),
    so a figure taken while other work loads the machine says so.
    """
    t0 = time.monotonic()
    m0 = machine_busy_s()
    c0 = {k: cpu_seconds(p) for k, p in pids.items()}
    rss: dict[str, list[float]] = {k: [rss_mb(p)] for k, p in pids.items()}
    while True:
        left = t0 + window_s - time.monotonic()
        if left <= 0:
            break
        time.sleep(min(sample_s, left))
        for k, p in pids.items():
            rss[k].append(rss_mb(p))
    t1 = time.monotonic()
    c1 = {k: cpu_seconds(p) for k, p in pids.items()}
    m1 = machine_busy_s()
    ours = sum(c1[k] - c0[k] for k in pids)
    busy = m1[0] - m0[0]
    machine = {
        "busy_cores": round(busy / (t1 - t0), 3),
        "busy_cores_not_measured_processes": round(max(0.0, busy - ours) / (t1 - t0), 3),
        "cores": os.cpu_count() or 0,
    }
    return {"_machine": machine} | {
        k: {
            "cpu_percent": round(100.0 * (c1[k] - c0[k]) / (t1 - t0), 3),
            "cpu_s": round(c1[k] - c0[k], 3),
            "rss_mb": round(max(rss[k]), 2),
            "window_s": round(t1 - t0, 3),
        }
        for k in pids
    }


def wait_until(pred: Callable[[], bool], timeout_s: float, what: str, poll_s: float = 0.1) -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(poll_s)


def engaged(flight_log: Path) -> bool:
    """The daemon's flight log shows a tick in ENGAGED (the log is flushed every 0.5 s)."""
    if not flight_log.exists():
        return False
    return '"state":"ENGAGED"' in flight_log.read_text()


def loadavg() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


# ----------------------------------------------------------------------------- floors


def abs_period_errors_s(t: Sequence[float] | np.ndarray, period_s: float) -> np.ndarray:
    """|t[k+1] - t[k] - period| of consecutive tick times (the statistic of every loop-jitter figure)."""
    a = np.asarray(t, dtype=float)
    return np.abs(np.diff(a) - period_s) if a.size > 1 else np.empty(0)


def sleep_loops(work: Path, n: int, rate_hz: float, window_s: float, warm_s: float = 0.5) -> dict[str, Any]:
    """The floor of loop jitter: ``n`` bare sleep-loop processes (:mod:`bench.sleeploop`) ticking together.

    All loops share one start instant (far enough ahead for ``n`` interpreters to start) and
    tick for ``warm_s + window_s``; the first ``warm_s`` is dropped. Returns the pooled and
    per-loop |period error| (ms) and how late each process's first deadline was.
    """
    start_at = time.monotonic() + 0.5 + 0.1 * n
    outs = [work / f"sleeploop{i}.json" for i in range(n)]
    procs: list[subprocess.Popen[bytes]] = []
    try:
        for out in outs:
            argv = [PYTHON, "-m", "bench.sleeploop", "--rate", str(rate_hz), "--duration", str(warm_s + window_s),
                    "--start-at", repr(start_at), "--out", str(out)]  # fmt: skip
            procs.append(subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE))
        deadline_s = start_at + warm_s + window_s + 30.0
        for p in procs:
            _, err = p.communicate(timeout=max(1.0, deadline_s - time.monotonic()))
            if p.returncode != 0:
                raise RuntimeError(f"bench.sleeploop exited {p.returncode}: {err.decode(errors='replace')[-400:]}")
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait(5.0)
    period = 1.0 / rate_hz
    skip = int(round(warm_s * rate_hz))
    pooled: list[float] = []
    per_loop_p99: list[float | None] = []
    first_late_ms: list[float] = []
    for out in outs:
        ticks = json.loads(out.read_text())
        first_late_ms.append(round((ticks[0] - start_at) * 1e3, 3))
        err = abs_period_errors_s(ticks[skip:], period)
        pooled.extend(err.tolist())
        per_loop_p99.append(summary(err, 1e3).get("p99"))
    return {
        "loops": n,
        "rate_hz": rate_hz,
        "window_s": window_s,
        "warm_s": warm_s,
        "abs_period_error_ms": summary(pooled, 1e3),
        "per_loop_p99_abs_period_error_ms": per_loop_p99,
        "first_deadline_late_ms": first_late_ms,
        "what": "bench.sleeploop processes: absolute deadlines start + k / rate, time.sleep to each, no work",
    }
