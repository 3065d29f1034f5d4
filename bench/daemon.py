"""The daemon as a process: CPU and RSS at 10 Hz, loop jitter at 50 Hz, end-to-end target latency.

Rig: ``rmpf-link run --auto-engage`` against ``rmpf-sim vehicle`` (50 Hz position and attitude,
``autopilot_link.telemetry_rate_hz`` 50) and ``rmpf-sim target`` (the paper loiter, 1 Hz, Zenoh
peer), on loopback ports picked at run time, configs written to a temporary directory. The
window starts once the flight log shows ENGAGED (setpoints streaming).

* CPU % of one core and RSS: from outside, ``/proc/PID/stat`` (utime + stime, every thread)
  at both ends of the window and ``/proc/PID/status`` VmRSS sampled at 1 Hz (max reported); the
  daemon's CPU by thread beside it (``/proc/PID/task/*/stat``: the loop thread, Zenoh's runtime).
* Loop jitter: from the daemon's flight log, whose tick ``t`` is ``time.monotonic()`` read at
  the start of each tick, i.e. just before the setpoint is computed and sent: the period error
  is ``t[k+1] - t[k] - 1/rate`` over the ENGAGED ticks of the window (headline: p99 of its
  magnitude); the lateness against the best-fitting deadline grid is given beside it.
* End-to-end latency: a harness runs the daemon's own :class:`~rmpf_link.daemon.loop.GuidanceLoop`
  (real Zenoh subscriber, real MAVLink link to the vehicle process, flight log on) in this
  process, with ``DaemonEngine.on_target_bytes`` wrapped to read ``time.monotonic()`` when it
  returns (the sample is in the estimator: it fuses on arrival); the publisher process
  (``bench.peers publish``, 20 Hz) reads ``time.monotonic()`` just before each ``put``. Both
  clocks are the system-wide CLOCK_MONOTONIC. The Zenoh callback's arrival stamp splits the
  figure into transport and in-daemon parts.
* Start-up (issue 26): ``rmpf-link run`` with the built-in defaults (Zenoh target, MCAP on;
  only the ports picked at run time) launched :data:`READY_RUNS` times, launch to its READY
  line, and its RSS then; each launch beside the floor, a bare ``python -c "import numpy"``
  process (its launch to a printed line, and its RSS). Bytecode is cached for every daemon
  launched here (the rigs' too) and the floor, as for an installed package (pip compiles it at
  install; :func:`bytecode_env`, warmed by one launch of each first); one daemon launch without
  the cache is given beside them.
* The CPU figure's floor (issue 26): the same vehicle telemetry (a vehicle process with the 10 Hz
  rig's configuration) received and parsed by a bare pymavlink reader woken at 10 Hz
  (:mod:`bench.mavfloor`), its CPU % measured as the daemon's, right after the 10 Hz rig.
* Floors, measured in the same run right after their figures (``--quick``: beside them), so a
  busy machine shows in the floor as well as in the figure: a bare 50 Hz sleep loop process (:func:`bench.common.sleep_loops`, the
  same |period error| statistic) for the 50 Hz jitter, and the Zenoh one-way latency between
  the e2e publisher and a bare subscriber (:func:`bench.zenoh_rtt.one_way`) for the e2e figure.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import (
    CLK_TCK,
    PYTHON,
    Child,
    Figures,
    cli,
    engaged,
    free_port,
    loadavg,
    machine_busy_s,
    measure_window,
    rss_mb,
    sleep_loops,
    stop_all,
    summary,
    tick_records,
    wait_until,
    write_yaml,
)
from bench.zenoh_rtt import one_way

BASE_CONFIG: dict[str, Any] = {
    "vehicle_sim": {
        "initial_pos_ned_m": [90.0, 0.0],
        "initial_heading_rad": -1.57,
        "position_rate_hz": 50.0,
        "attitude_rate_hz": 50.0,
        "nav_ready_s": 0.5,
    },
    "autopilot_link": {"telemetry_rate_hz": 50.0},
    "daemon": {"rate_hz": 10.0, "engage_retry_s": 0.5},
    "controller": {"limits": {"speed_min_m_s": 0.6}},  # the boat needs way on (config/boat.yaml)
}


def config(rate_hz: float) -> dict[str, Any]:
    cfg = json.loads(json.dumps(BASE_CONFIG))
    cfg["daemon"]["rate_hz"] = rate_hz
    return cfg


class Rig:
    """Target, vehicle and daemon processes on fresh loopback ports."""

    def __init__(self, work: Path, rate_hz: float, env: dict[str, str] | None = None) -> None:
        self.work = work
        self.rate_hz = rate_hz
        self.env = env  # the daemon's (:func:`bytecode_env`)
        self.cfg_path = write_yaml(work / "rig.yaml", config(rate_hz))
        self.log_dir = work / "daemon-log"
        p_mav, p_tgt = free_port(), free_port()
        target_uri = f"zenoh://tcp/127.0.0.1:{p_tgt}"
        c = str(self.cfg_path)
        self.children: list[Child] = []
        try:
            self.target = self._start("target", cli("rmpf-sim", "target", "--config", c, "--target", target_uri))
            self.daemon = self._start(
                "daemon",
                cli("rmpf-link", "run", "--config", c, "--mavlink", f"udpin:127.0.0.1:{p_mav}", "--target", target_uri,
                    "--log", str(self.log_dir), "--auto-engage"),
                self.env,
            )  # fmt: skip
            self.target.wait_line("READY", 30.0)
            self.daemon.wait_line("READY", 30.0)
            self.vehicle = self._start(
                "vehicle", cli("rmpf-sim", "vehicle", "--config", c, "--mavlink", f"udpout:127.0.0.1:{p_mav}")
            )
            self.vehicle.wait_line("READY", 30.0)
            wait_until(lambda: engaged(self.log_dir / "flight.jsonl"), 40.0, "the daemon to engage")
        except BaseException:
            stop_all(self.children)
            raise

    def _start(self, name: str, argv: list[str], env: dict[str, str] | None = None) -> Child:
        child = Child(name, argv, self.work, env)
        self.children.append(child)
        return child

    def pids(self) -> dict[str, int]:
        return {"daemon": self.daemon.pid, "vehicle": self.vehicle.pid, "target": self.target.pid}

    def stop(self) -> dict[str, Any]:
        """Stop everything (daemon first, so it writes summary.json); returns the daemon's summary."""
        rc = self.daemon.stop()
        stop_all(self.children)
        summary_path = self.log_dir / "summary.json"
        out = json.loads(summary_path.read_text()) if summary_path.exists() else {}
        out["exit_code"] = rc
        return out


def telemetry_floor(work: Path, window_s: float, env: dict[str, str] | None = None) -> dict[str, Any]:
    """The floor of ``daemon_cpu_percent_10hz``: the 10 Hz rig's vehicle telemetry read by :mod:`bench.mavfloor`."""
    cfg = write_yaml(work / "floor.yaml", config(10.0))
    port = free_port()
    reader = Child("mavfloor", [PYTHON, "-m", "bench.mavfloor", "--listen", f"udpin:127.0.0.1:{port}", "--rate", "10"], work, env)
    children = [reader]
    try:
        reader.wait_line("READY", 30.0)
        vehicle = Child("floor_vehicle", cli("rmpf-sim", "vehicle", "--config", str(cfg), "--mavlink", f"udpout:127.0.0.1:{port}"), work)
        children.append(vehicle)
        vehicle.wait_line("READY", 30.0)
        time.sleep(1.0)  # past the vehicle's start
        usage = measure_window({"reader": reader.pid, "vehicle": vehicle.pid}, window_s)
    finally:
        stop_all(children)
    return {"what": "python -m bench.mavfloor: pymavlink udpin recv + parse_buffer, woken at 10 Hz, 1 Hz heartbeat", "usage": usage}


def period_errors(ticks: list[dict[str, Any]], rate_hz: float, t_from: float, t_to: float) -> dict[str, Any]:
    """Interval error and grid lateness of the ENGAGED ticks with ``t_from <= t <= t_to``."""
    t = np.array([r["t"] for r in ticks if r.get("state") == "ENGAGED" and t_from <= r["t"] <= t_to])
    period = 1.0 / rate_hz
    if t.size < 3:
        return {"n": int(t.size)}
    dt = np.diff(t)
    err = dt - period
    k = np.rint((t - t[0]) / period)
    late = t - k * period
    late = late - late.min()
    skipped = int(np.sum(np.maximum(k[1:] - k[:-1] - 1, 0)))
    return {
        "ticks": int(t.size),
        "period_s": period,
        "abs_period_error_ms": summary(np.abs(err), 1e3),
        "period_error_ms": summary(err, 1e3),
        "lateness_vs_grid_ms": summary(late, 1e3),
        "skipped_deadlines": skipped,
        "observed_rate_hz": round(float((t.size - 1) / (t[-1] - t[0])), 3),
    }


def thread_cpu_s(pid: int) -> dict[str, tuple[str, float]]:
    """utime + stime (s) of each live thread of ``pid`` by thread id, with the thread's name (/proc/PID/task/TID/stat)."""
    out: dict[str, tuple[str, float]] = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/stat") as f:
                stat = f.read()
        except FileNotFoundError:  # the thread ended meanwhile
            continue
        name, fields = stat[stat.index("(") + 1 : stat.rindex(")")], stat[stat.rindex(")") + 2 :].split()
        out[tid] = (name, (int(fields[11]) + int(fields[12])) / CLK_TCK)
    return out


def threads_percent(before: dict[str, tuple[str, float]], after: dict[str, tuple[str, float]], window_s: float) -> dict[str, float]:
    """CPU % of one core of each thread over the window, summed by thread name (the loop's is the process's name)."""
    out: dict[str, float] = {}
    for tid, (name, cpu_s) in after.items():
        used = cpu_s - before.get(tid, (name, 0.0))[1]
        out[name] = round(out.get(name, 0.0) + 100.0 * used / window_s, 3)
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def cpu_rss(work: Path, window_s: float, rate_hz: float, env: dict[str, str] | None = None) -> dict[str, Any]:
    rig = Rig(work, rate_hz, env)
    try:
        time.sleep(1.0)  # past the engage ramp's first ticks
        t_from = time.monotonic()
        threads_from = thread_cpu_s(rig.daemon.pid)
        usage = measure_window(rig.pids(), window_s)
        threads = threads_percent(threads_from, thread_cpu_s(rig.daemon.pid), time.monotonic() - t_from)
        t_to = time.monotonic()
    finally:
        summ = rig.stop()
    ticks = tick_records(rig.log_dir / "flight.jsonl")
    return {
        "rate_hz": rate_hz,
        "window_s": window_s,
        "usage": usage,
        "daemon_threads_cpu_percent": threads,  # by thread name: the loop, Zenoh's runtime (rx-*, tx-*, net-*, app-*)
        "jitter": period_errors(ticks, rate_hz, t_from, t_to),
        "daemon_summary": {k: summ.get(k) for k in ("loop", "setpoints_sent", "final_state", "autopilot", "exit_code")},
    }


READY_RUNS = 5
FLOOR_ARGV = [PYTHON, "-c", "import numpy, signal; print('READY', flush=True); signal.pause()"]


def bytecode_env(cache: Path) -> dict[str, str]:
    """A child's environment for cached bytecode under ``cache`` (as installed), warmed by one launch of each kind.

    A machine that sets PYTHONDONTWRITEBYTECODE (this one does) would otherwise have every start
    compile the project's sources again: ~0.3 s and a few MB of compiler garbage that an
    installed daemon does not have. The first launch with a new cache compiles every module it
    imports, the libraries' too (pymavlink's dialects: ~80 MB of RSS), hence the warm-up.
    """
    env = {"PYTHONDONTWRITEBYTECODE": "", "PYTHONPYCACHEPREFIX": str(cache)}
    cfg = write_yaml(cache / "warm.yaml", config(10.0))  # with --config, as the rigs (YAML is loaded then)
    _to_ready("daemon-warm", _default_daemon(cache, "warm", "--config", str(cfg)), cache, env)
    _to_ready("floor-warm", FLOOR_ARGV, cache, env)
    return env


def _default_daemon(work: Path, name: str, *extra: str) -> list[str]:
    """``rmpf-link run`` with the built-in defaults (MCAP on), ports picked now, logging under ``work``."""
    return cli("rmpf-link", "run", "--mavlink", f"udpin:127.0.0.1:{free_port()}", "--target",
               f"zenoh://tcp/127.0.0.1:{free_port()}", "--log", str(work / f"log-{name}"), *extra)  # fmt: skip


def _to_ready(name: str, argv: list[str], work: Path, env: dict[str, str] | None) -> tuple[float, float]:
    """Seconds from launching ``argv`` to its READY line, and its RSS (MB) then; the child is stopped."""
    t0 = time.monotonic()
    child = Child(name, argv, work, env)
    try:
        child.wait_line("READY", 30.0)
        took = time.monotonic() - t0
        rss = rss_mb(child.pid)
    finally:
        child.stop()
    return took, rss


def start_up(work: Path, env: dict[str, str], runs: int = READY_RUNS) -> dict[str, Any]:
    """``rmpf-link run`` with the defaults, launch to READY, each launch beside the floor's (module docstring)."""
    uncached = _to_ready("daemon-uncached", _default_daemon(work, "uncached"), work, {"PYTHONDONTWRITEBYTECODE": "1"})
    ours, floor = [], []
    for i in range(runs):
        ours.append(_to_ready(f"daemon-{i}", _default_daemon(work, str(i)), work, env))
        floor.append(_to_ready(f"floor-{i}", FLOOR_ARGV, work, env))
    return {
        "runs": runs,
        "argv": "rmpf-link run --mavlink udpin:127.0.0.1:P --target zenoh://tcp/127.0.0.1:Q --log DIR (defaults: MCAP on)",
        "bytecode": "cached (PYTHONPYCACHEPREFIX, warmed by one launch of each)",
        "launch_to_ready_s": summary([t for t, _ in ours]),
        "rss_at_ready_mb": summary([r for _, r in ours], digits=2),
        "floor": "python -c 'import numpy' (launch to a printed line; RSS then)",
        "floor_start_s": summary([t for t, _ in floor]),
        "floor_rss_mb": summary([r for _, r in floor], digits=2),
        "without_bytecode_cache": {"launch_to_ready_s": round(uncached[0], 3), "rss_at_ready_mb": round(uncached[1], 2)},
        "loadavg": loadavg(),
    }


def e2e(work: Path, window_s: float, rate_hz: float = 20.0) -> dict[str, Any]:
    """The instrumented in-process GuidanceLoop against a vehicle process and a publisher process."""
    from rmpf_link.config import load_config
    from rmpf_link.daemon.clock import SystemClock
    from rmpf_link.guidance.engine import DaemonEngine
    from rmpf_link.daemon.flightlog import FlightLog
    from rmpf_link.daemon.loop import GuidanceLoop
    from rmpf_link.links.mavlink_transport import PymavlinkTransport
    from rmpf_link.links.factory import open_target_source
    from rmpf_link.mavlink.autopilot_client import MESSAGES_READ

    p_mav, p_tgt = free_port(), free_port()
    cfg_dict = config(10.0)
    cfg_dict["target_link"] = {"uri": f"zenoh://tcp/127.0.0.1:{p_tgt}"}
    cfg_dict["autopilot_link"]["uri"] = f"udpin:127.0.0.1:{p_mav}"
    cfg_dict["daemon"]["auto_engage"] = True
    cfg_path = write_yaml(work / "e2e.yaml", cfg_dict)
    cfg = load_config(str(cfg_path))
    stamps_path = work / "publish_stamps.json"
    children = []
    publisher = Child("publisher", [PYTHON, "-m", "bench.peers", "publish", "--listen", cfg.target_link.uri[len("zenoh://"):],
                                    "--rate", str(rate_hz), "--stamps", str(stamps_path)], work)  # fmt: skip
    children.append(publisher)
    clock = SystemClock()
    engine = DaemonEngine(cfg)
    absorbed: dict[int, tuple[float, float, float]] = {}
    calls: list[tuple[bytes, float, float]] = []
    inner = engine.on_target_bytes

    def timed(payload: bytes, arrival_s: float, wall_minus_mono_s: float):
        entered = time.monotonic()
        verdict = inner(payload, arrival_s, wall_minus_mono_s)
        done = time.monotonic()
        calls.append((payload, arrival_s, wall_minus_mono_s))
        if verdict.measurement is not None and verdict.measurement.seq is not None:
            absorbed[int(verdict.measurement.seq)] = (arrival_s, entered, done)
        return verdict

    engine.on_target_bytes = timed  # type: ignore[method-assign]
    mav_link = target = log = None
    try:
        publisher.wait_line("READY", 20.0)
        al = cfg.autopilot_link
        mav_link = PymavlinkTransport(al.uri, al.source_system, al.source_component, decode=(al.target_system, MESSAGES_READ))  # as rmpf-link run
        log = FlightLog(work / "e2e-log", fsync=False)
        loop = GuidanceLoop(engine, mav_link, clock, log)
        target = open_target_source(cfg.target_link, clock, loop.on_target_datum)
        vehicle = Child("e2e_vehicle", cli("rmpf-sim", "vehicle", "--config", str(cfg_path), "--mavlink", f"udpout:127.0.0.1:{p_mav}"), work)
        children.append(vehicle)
        vehicle.wait_line("READY", 30.0)
        t_start = time.monotonic()
        m0 = machine_busy_s()
        loop.run_until(lambda: time.monotonic() - t_start > window_s)
        m1 = machine_busy_s()
        state = engine.guidance.state.value
    finally:
        for c in children:
            c.stop()
        for link in (target, mav_link, log):
            if link is not None:
                link.close()
    stamps = {int(k): v for k, v in json.loads(stamps_path.read_text()).items()}
    warm = t_start + 1.0
    rows = [(stamps[s], *v) for s, v in sorted(absorbed.items()) if s in stamps and stamps[s] >= warm]
    pub = np.array([r[0] for r in rows])
    arr = np.array([r[1] for r in rows])
    entered = np.array([r[2] for r in rows])
    done = np.array([r[3] for r in rows])
    sent_in_window = sum(1 for v in stamps.values() if warm <= v <= t_start + window_s)
    return {
        "publish_rate_hz": rate_hz,
        "window_s": window_s,
        "samples": len(rows),
        "published_in_window": sent_in_window,
        "final_state": state,
        "publish_to_absorbed_ms": summary(done - pub, 1e3),
        "publish_to_zenoh_callback_ms": summary(arr - pub, 1e3),
        "callback_to_absorbed_ms": summary(done - arr, 1e3),
        "callback_to_engine_call_ms": summary(entered - arr, 1e3),
        "engine_on_target_bytes_ms": summary(done - entered, 1e3),
        "baseline_on_target_bytes_back_to_back_ms": _back_to_back(cfg, calls),
        "loop_ticks": loop.stats.ticks,
        "machine_busy_cores_during_window": round((m1[0] - m0[0]) / (time.monotonic() - t_start), 3),
    }


def _back_to_back(cfg: Any, calls: list[tuple[bytes, float, float]]) -> dict[str, Any]:
    """The same samples through a fresh engine, one call right after the other (caches warm).

    Beside ``engine_on_target_bytes_ms`` (each call after ~50 ms of idle, as samples arrive):
    the same work, so the difference is what an idle CPU's cold caches cost on this machine.
    """
    from rmpf_link.guidance.engine import DaemonEngine

    fresh = DaemonEngine(cfg)
    took = []
    for payload, arrival_s, offset in calls:
        fresh.tick(arrival_s - 1e-3)  # the estimator is predicted to a tick before each sample, as in the loop
        t0 = time.perf_counter()
        fresh.on_target_bytes(payload, arrival_s, offset)
        took.append(time.perf_counter() - t0)
    return summary(np.array(took), 1e3)


def run(quick: bool) -> Figures:
    """Full: the 10 Hz and 50 Hz rigs, the e2e harness and the floors one after the other; quick: at once where they can."""
    window = 3.0 if quick else 30.0
    e2e_window = 3.0 if quick else 30.0
    with (
        tempfile.TemporaryDirectory(prefix="bench-daemon10-") as d10,
        tempfile.TemporaryDirectory(prefix="bench-daemon50-") as d50,
        tempfile.TemporaryDirectory(prefix="bench-floors-") as df,
        tempfile.TemporaryDirectory(prefix="bench-pycache-") as dc,
    ):
        env = bytecode_env(Path(dc))
        if quick:  # everything side by side, floors included (quick checks completeness, not timing)
            with ThreadPoolExecutor(max_workers=4) as pool:
                f10 = pool.submit(cpu_rss, Path(d10), window, 10.0, env)
                f50 = pool.submit(cpu_rss, Path(d50), window, 50.0, env)
                f_loop = pool.submit(sleep_loops, Path(df), 1, 50.0, window)
                f_zenoh = pool.submit(one_way, Path(df), e2e_window - 1.0)  # e2e counts after 1 s of warm-up too
                r10, r50 = f10.result(), f50.result()
                loop_floor, zenoh_floor = f_loop.result(), f_zenoh.result()
            cpu_floor = telemetry_floor(Path(df), window, env)
            with tempfile.TemporaryDirectory(prefix="bench-e2e-") as de:
                lat = e2e(Path(de), e2e_window)
            with tempfile.TemporaryDirectory(prefix="bench-ready-") as dr:
                ready = start_up(Path(dr), env, 2)
        else:  # one after the other, each floor right after its figure
            r10 = cpu_rss(Path(d10), window, 10.0, env)
            cpu_floor = telemetry_floor(Path(df), window, env)
            r50 = cpu_rss(Path(d50), window, 50.0, env)
            loop_floor = sleep_loops(Path(df), 1, 50.0, window)
            with tempfile.TemporaryDirectory(prefix="bench-e2e-") as de:
                lat = e2e(Path(de), e2e_window)
            zenoh_floor = one_way(Path(df), e2e_window - 1.0)
            with tempfile.TemporaryDirectory(prefix="bench-ready-") as dr:
                ready = start_up(Path(dr), env)  # each launch beside its floor's
    fig = Figures()
    fig.top = {
        "daemon_cpu_percent_10hz": r10["usage"]["daemon"]["cpu_percent"],
        "daemon_rss_mb": r10["usage"]["daemon"]["rss_mb"],
        "daemon_ready_s_p50": ready["launch_to_ready_s"]["p50"],
        "floor_pymavlink_telemetry_cpu_percent": cpu_floor["usage"]["reader"]["cpu_percent"],
        "floor_numpy_process_rss_mb": ready["floor_rss_mb"]["p50"],
        "floor_numpy_process_start_s_p50": ready["floor_start_s"]["p50"],
        "loop_jitter_ms_p99_50hz": r50["jitter"].get("abs_period_error_ms", {}).get("p99", float("nan")),
        "e2e_latency_ms_p99": lat["publish_to_absorbed_ms"].get("p99", float("nan")),
        "floor_sleep_loop_50hz_period_error_ms_p99": loop_floor["abs_period_error_ms"].get("p99", float("nan")),
        "floor_zenoh_one_way_ms_p99": zenoh_floor["publish_to_callback_ms"].get("p99", float("nan")),
    }
    fig.detail = {
        "daemon_10hz_detail": r10,
        "daemon_50hz_detail": r50,
        "loop_jitter_source": "daemon flight log tick times (time.monotonic at tick start), ENGAGED ticks in the window",
        "rigs_concurrent": quick,
        "e2e_latency_detail": lat,
        "daemon_ready_detail": ready,
        "telemetry_cpu_floor_detail": cpu_floor,
        "sleep_loop_50hz_floor_detail": loop_floor,
        "zenoh_one_way_floor_detail": zenoh_floor,
    }
    return fig
