"""``python -m bench [--quick] [--json FILE] [--only FAMILY ...]``: run the benchmarks, print a table, write JSON.

The JSON has every figure of issue 6 at the top level (numbers), the goals and whether each
is met under ``goals``, ratios to the baselines taken in the same run under ``ratios``, the
machine under ``meta``, and each family's detail under its own keys.

Floors (issue 12): each latency / jitter goal is also reported as a ratio to a floor measured
in the same run, the same statistic of a bare stand-in with none of our code in it
(:data:`FLOORS`): a bare numpy call for the control step, a bare 50 Hz sleep-loop process for
the loop jitter, Zenoh one-way latency between two processes for e2e, as many bare 10 Hz
sleep-loop processes as followers for the fleet. The floors are top-level numbers
(``floor_...``; how each was taken: ``..._floor_detail``), the ratios are under ``ratios`` (``..._over_floor``) and in each goal's entry
(``floor``, ``floor_value``, ``over_floor``). A busy machine raises figure and floor together,
so a figure that moves while its ratio does not is noise, not a regression. The throughput
goals (lockstep, Monte Carlo) compare with their same-run baselines under ``ratios``. ``--quick`` runs every
figure in reduced form (shorter windows, fewer runs and followers; under a minute) for CI's
smoke test. Exit code 1 if a family failed (its error is in ``errors``), else 0.

Issue 15 (``foxglove``, :mod:`bench.foxglove`): ``foxglove_tick_lateness_ms_p99_delta`` and
``foxglove_cpu_percent_overhead``, each against a baseline rig without viewer nor MCAP run side
by side in the same window (~45 s of the full run, ~15 s of ``--quick``).

Issue 14 (``marine``, :mod:`bench.ais`): ``ais_decode_us_p50``, one AIS type 1 sentence to a
target sample (goal <= 100 us), beside pyais's own decode and a GPS epoch.

Issue 23 (in ``micro``): ``imc_decode_us_p50`` (one EstimatedState datagram parsed, header and CRC
included) and ``imc_encode_us_p50`` (one DesiredHeadingRate built and packed), goal <= 20 us each,
with their ratios to the pymavlink parse and construct-and-pack baselines of the same run.

Issue 26 (in ``daemon``): ``daemon_ready_s_p50`` (``rmpf-link run`` with the defaults, MCAP on,
launch to READY, 5 runs; goal <= 0.5 s), ``daemon_rss_mb`` <= 80 and ``daemon_cpu_percent_10hz``
<= 1.5; RSS and start-up beside their floors, a bare ``python -c "import numpy"`` process
(``floor_numpy_process_rss_mb``, ``floor_numpy_process_start_s_p50``), launched beside each daemon;
CPU beside the cost of reading the same vehicle telemetry with bare pymavlink at 10 Hz
(``floor_pymavlink_telemetry_cpu_percent``, :mod:`bench.mavfloor`).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import platform
import sys
import time
import traceback
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

from bench import common

REQUIRED_KEYS = (
    "control_step_us_p50",
    "control_step_us_p99",
    "estimator_predict_us_p50",
    "estimator_update_us_p50",
    "daemon_cpu_percent_10hz",
    "daemon_rss_mb",
    "daemon_ready_s_p50",
    "loop_jitter_ms_p99_50hz",
    "e2e_latency_ms_p99",
    "lockstep_realtime_factor",
    "monte_carlo_100_paper_s",
    "fleet_20_loop_jitter_ms_p99",
    "fleet_20_cpu_percent_per_daemon",
    "baseline_zenoh_rtt_us_p50",
    "baseline_pymavlink_pack_us",
    "baseline_pymavlink_parse_us",
    "baseline_numpy_call_us",
    "foxglove_tick_lateness_ms_p99_delta",
    "foxglove_cpu_percent_overhead",
    "ais_decode_us_p50",
    "team_20_spacing_error_m_rms",
    "team_20_cpu_percent_per_daemon",
    "team_20_cpu_overhead_percent_per_daemon",
    "team_20_link_bytes_per_s_per_member",
    "imc_decode_us_p50",
    "imc_encode_us_p50",
)

GOALS: dict[str, tuple[str, float]] = {
    "control_step_us_p50": ("<=", 20.0),
    "daemon_cpu_percent_10hz": ("<=", 1.5),  # issue 26
    "daemon_rss_mb": ("<=", 80.0),  # issue 26: defaults, MCAP on
    "daemon_ready_s_p50": ("<=", 0.5),  # issue 26: launch to READY, defaults, 5 runs
    "loop_jitter_ms_p99_50hz": ("<=", 2.0),
    "e2e_latency_ms_p99": ("<=", 1.0),
    "lockstep_realtime_factor": (">=", 1000.0),
    "monte_carlo_100_paper_s": ("<=", 30.0),
    "fleet_20_loop_jitter_ms_p99": ("<=", 5.0),
    "foxglove_tick_lateness_ms_p99_delta": ("<=", 1.0),  # issue 15: a stuck viewer costs no tick
    "foxglove_cpu_percent_overhead": ("<=", 0.5),  # issue 15: MCAP + one live client at 10 Hz
    "ais_decode_us_p50": ("<=", 100.0),  # issue 14: one AIS type 1 sentence to a target sample
    "team_20_spacing_error_m_rms": ("<=", 1.0),  # docs/team.md: 20 members through the router, default publish rate
    "team_20_cpu_overhead_percent_per_daemon": ("<=", 0.5),  # coordination over the fleet figure of the same run
    "imc_decode_us_p50": ("<=", 20.0),  # issue 23: one EstimatedState datagram, header and CRC included
    "imc_encode_us_p50": ("<=", 20.0),  # issue 23: one DesiredHeadingRate packet
}

UNITS = {
    "control_step_us_p50": "us", "control_step_us_p99": "us", "estimator_predict_us_p50": "us",
    "estimator_update_us_p50": "us", "daemon_cpu_percent_10hz": "% core", "daemon_rss_mb": "MB", "daemon_ready_s_p50": "s",
    "loop_jitter_ms_p99_50hz": "ms", "e2e_latency_ms_p99": "ms", "lockstep_realtime_factor": "x",
    "monte_carlo_100_paper_s": "s", "fleet_20_loop_jitter_ms_p99": "ms", "fleet_20_cpu_percent_per_daemon": "% core",
    "baseline_zenoh_rtt_us_p50": "us", "baseline_pymavlink_pack_us": "us", "baseline_pymavlink_parse_us": "us",
    "baseline_numpy_call_us": "us", "foxglove_tick_lateness_ms_p99_delta": "ms", "foxglove_cpu_percent_overhead": "% core",
    "ais_decode_us_p50": "us", "team_20_spacing_error_m_rms": "m", "team_20_cpu_percent_per_daemon": "% core",
    "team_20_cpu_overhead_percent_per_daemon": "% core", "team_20_link_bytes_per_s_per_member": "B/s",
    "imc_decode_us_p50": "us", "imc_encode_us_p50": "us",
}  # fmt: skip

# goal -> (its floor's key, the ratio's key); the floor is the same statistic of a bare
# stand-in measured in the same run (see the module docstring)
FLOORS: dict[str, tuple[str, str]] = {
    "control_step_us_p50": ("baseline_numpy_call_us", "control_step_p50_over_floor"),
    "loop_jitter_ms_p99_50hz": ("floor_sleep_loop_50hz_period_error_ms_p99", "jitter_50hz_p99_over_floor"),
    "e2e_latency_ms_p99": ("floor_zenoh_one_way_ms_p99", "e2e_p99_over_floor"),
    "fleet_20_loop_jitter_ms_p99": ("floor_fleet_20_sleep_loops_10hz_period_error_ms_p99", "fleet_20_jitter_p99_over_floor"),
    "daemon_rss_mb": ("floor_numpy_process_rss_mb", "daemon_rss_over_floor"),
    "daemon_cpu_percent_10hz": ("floor_pymavlink_telemetry_cpu_percent", "daemon_cpu_10hz_over_floor"),
    "daemon_ready_s_p50": ("floor_numpy_process_start_s_p50", "daemon_ready_p50_over_floor"),
}
FLOOR_KEYS = tuple(f for f, _ in FLOORS.values() if f not in REQUIRED_KEYS)
FLOOR_RATIO_KEYS = tuple(r for _, r in FLOORS.values())
UNITS.update({
    "floor_sleep_loop_50hz_period_error_ms_p99": "ms", "floor_zenoh_one_way_ms_p99": "ms",
    "floor_fleet_20_sleep_loops_10hz_period_error_ms_p99": "ms", "floor_numpy_process_rss_mb": "MB",
    "floor_numpy_process_start_s_p50": "s", "floor_pymavlink_telemetry_cpu_percent": "% core",
})  # fmt: skip

PACKAGES = ("rmpf-link", "numpy", "scipy", "filterpy", "pymavlink", "eclipse-zenoh", "PyYAML", "orjson", "foxglove-sdk", "mcap")
FAMILIES = ("micro", "zenoh", "simspeed", "daemon", "fleet", "foxglove", "marine")


def _meta(quick: bool) -> dict[str, Any]:
    versions = {}
    for p in PACKAGES:
        try:
            versions[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            versions[p] = None
    return {
        "date_utc": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "quick": quick,
        "python": sys.version.split()[0],
        "implementation": platform.python_implementation(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "cpu_model": _cpu_model(),
        "loadavg_start": common.loadavg(),
        "packages": versions,
    }


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _ratio(a: float | None, b: float | None, digits: int = 2) -> float | None:
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)) or b == 0:
        return None
    return round(a / b, digits)


def ratios(out: dict[str, Any]) -> dict[str, Any]:
    g = out.get
    r: dict[str, Any] = {}
    np_us = g("baseline_numpy_call_us")
    r["control_step_p50_over_numpy_call"] = _ratio(g("control_step_us_p50"), np_us)
    ctl = out.get("control_step_us_detail", {})
    r["numpy_mpf_step_p50_over_fast_core_p50"] = _ratio(
        ctl.get("planar/fosm_do/numpy_mpf_step", {}).get("p50"), ctl.get("planar/fosm_do/fast_core", {}).get("p50")
    )
    r["fast_dropin_p50_over_numpy_call"] = _ratio(ctl.get("planar/fosm_do/fast_dropin", {}).get("p50"), np_us)
    r["imc_decode_p50_over_pymavlink_parse"] = _ratio(g("imc_decode_us_p50"), g("baseline_pymavlink_parse_us"))
    r["imc_encode_p50_over_pymavlink_construct_and_pack"] = _ratio(
        g("imc_encode_us_p50"), out.get("baseline_pymavlink_detail", {}).get("construct_and_pack_us")
    )
    r["estimator_predict_p50_over_numpy_call"] = _ratio(g("estimator_predict_us_p50"), np_us)
    r["estimator_update_p50_over_numpy_call"] = _ratio(g("estimator_update_us_p50"), np_us)
    e2e = g("e2e_latency_ms_p99")
    r["e2e_p99_over_zenoh_rtt_p50"] = _ratio(None if e2e is None else e2e * 1e3, g("baseline_zenoh_rtt_us_p50"))
    cpu = g("daemon_cpu_percent_10hz")
    if cpu is not None:
        per_tick_us = cpu / 100.0 * 1e6 / 10.0
        r["daemon_cpu_us_per_loop_period_10hz"] = round(per_tick_us, 1)
        r["daemon_cpu_us_per_loop_period_over_pymavlink_parse"] = _ratio(per_tick_us, g("baseline_pymavlink_parse_us"))
    ls = out.get("lockstep_detail", {})
    r["lockstep_over_scalar_paper_scenario_rtf"] = _ratio(g("lockstep_realtime_factor"), ls.get("baseline_scalar_paper_scenario_realtime_factor"))
    r["lockstep_over_vehicle_and_target_only"] = _ratio(g("lockstep_realtime_factor"), ls.get("vehicle_and_target_only", {}).get("realtime_factor"), 3)
    r["lockstep_over_lockstep_with_codec"] = _ratio(g("lockstep_realtime_factor"), ls.get("with_mavlink_codec", {}).get("realtime_factor"))
    mc = out.get("monte_carlo_detail", {})
    r["monte_carlo_scalar_baseline_over_batched"] = _ratio(mc.get("baseline_scalar_100_runs_on_2_processes_s"), g("monte_carlo_100_paper_s"))
    r["fleet_cpu_per_daemon_over_single_daemon"] = _ratio(g("fleet_20_cpu_percent_per_daemon"), cpu)
    single_j = out.get("daemon_10hz_detail", {}).get("jitter", {}).get("abs_period_error_ms", {}).get("p99")
    r["fleet_jitter_p99_over_single_daemon_10hz_p99"] = _ratio(g("fleet_20_loop_jitter_ms_p99"), single_j)
    for key, (floor, name) in FLOORS.items():
        r[name] = _ratio(g(key), g(floor))
    return r


def goals(out: dict[str, Any]) -> dict[str, Any]:
    res = {}
    for key, (op, bound) in GOALS.items():
        v = out.get(key)
        ok = None if v is None or not math.isfinite(v) else (v <= bound if op == "<=" else v >= bound)
        res[key] = {"goal": f"{op} {bound:g}", "value": v, "met": ok}
        if key in FLOORS:
            floor, _ = FLOORS[key]
            res[key].update(floor=floor, floor_value=out.get(floor), over_floor=_ratio(v, out.get(floor)))
    return res


def table(out: dict[str, Any]) -> str:
    lines = [f"{'figure':34s} {'value':>11s} {'unit':7s} {'goal':>9s}  met"]
    for key in REQUIRED_KEYS + FLOOR_KEYS:
        v = out.get(key)
        goal = GOALS.get(key)
        met = out["goals"].get(key, {}).get("met") if goal else None
        lines.append(
            f"{key:34s} {('%.3f' % v) if isinstance(v, (int, float)) else 'n/a':>11s} {UNITS.get(key, ''):7s} "
            f"{(goal[0] + ' ' + format(goal[1], 'g')) if goal else '':>9s}  {'' if met is None else ('yes' if met else 'NO')}"
        )
    lines.append("ratios to baselines (same run):")
    for k, v in out["ratios"].items():
        if k not in FLOOR_RATIO_KEYS:
            lines.append(f"  {k:56s} {v}")
    lines.append("goals over their floors (same run; a busy machine raises both):")
    for key, (floor, name) in FLOORS.items():
        lines.append(f"  {name:34s} {out['ratios'].get(name)!s:>8s}   ({key} / {floor})")
    return "\n".join(lines)


def _families(quick: bool) -> dict[str, Callable[[dict[str, Any]], common.Figures]]:
    def micro(_: dict[str, Any]) -> common.Figures:
        from bench import micro as m

        return m.run(quick)

    def zenoh(_: dict[str, Any]) -> common.Figures:
        from bench import zenoh_rtt

        return zenoh_rtt.run(quick)

    def simspeed(out: dict[str, Any]) -> common.Figures:
        from bench import simspeed as s

        pack, parse = out.get("baseline_pymavlink_pack_us"), out.get("baseline_pymavlink_parse_us")
        return s.run(quick, None if pack is None or parse is None else pack + parse)

    def daemon(_: dict[str, Any]) -> common.Figures:
        from bench import daemon as d

        return d.run(quick)

    def fleet(_: dict[str, Any]) -> common.Figures:
        from bench import fleet as f

        return f.run(quick)

    def foxglove(_: dict[str, Any]) -> common.Figures:
        from bench import foxglove as fx

        return fx.run(quick)

    def marine(_: dict[str, Any]) -> common.Figures:
        from bench import ais

        return ais.run(quick)

    return {"micro": micro, "zenoh": zenoh, "simspeed": simspeed, "daemon": daemon, "fleet": fleet, "foxglove": foxglove,
            "marine": marine}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench", description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="reduced variants of every figure (under a minute)")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON here")
    p.add_argument("--only", nargs="+", choices=FAMILIES, help="run only these families (the JSON is then partial)")
    args = p.parse_args(argv)
    out: dict[str, Any] = {"meta": _meta(args.quick)}
    errors: dict[str, str] = {}
    seconds: dict[str, float] = {}
    for name, fn in _families(args.quick).items():
        if args.only and name not in args.only:
            continue
        t0 = time.monotonic()
        print(f"[bench] {name} ...", file=sys.stderr, flush=True)
        try:
            fig = fn(out)
        except Exception as exc:  # a family that cannot run is reported, the others still run
            errors[name] = f"{type(exc).__name__}: {exc}"
            traceback.print_exc()
        else:
            out.update(fig.top)
            out.update(fig.detail)
        seconds[name] = round(time.monotonic() - t0, 2)
    out["meta"]["loadavg_end"] = common.loadavg()
    out["meta"]["family_wall_s"] = seconds
    out["goals"] = goals(out)
    out["ratios"] = ratios(out)
    out["errors"] = errors
    top = {k: out[k] for k in REQUIRED_KEYS + FLOOR_KEYS if k in out}
    ordered = {"meta": out["meta"], **top, "goals": out["goals"], "ratios": out["ratios"], "errors": errors}
    ordered.update({k: v for k, v in out.items() if k not in ordered})
    print(table(out))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(_finite(ordered), indent=2, allow_nan=False, default=_json_default) + "\n")
        print(f"wrote {args.json}", file=sys.stderr)
    return 1 if errors else 0


def _finite(o: Any) -> Any:
    """NaN and infinities become null (strict JSON)."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    return o


def _json_default(o: Any) -> Any:
    if hasattr(o, "item"):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


if __name__ == "__main__":
    raise SystemExit(main())
