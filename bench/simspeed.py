"""Simulation speed: the lockstep world's real-time factor and the 100-run Monte Carlo of the paper scenario.

* Lockstep: :class:`sim.worlds.lockstep.World` (SITL vehicle at 100 Hz, target simulator, the daemon's
  engine at 10 Hz; message objects across the loopback, ``codec=False``), the vehicle starting
  near the target; simulated seconds per wall second over a window after engagement. Beside it:
  the same with every MAVLink 2 frame packed and parsed (``codec=True``), the SITL vehicle and
  the target simulator alone (issue 3's figure: the
  vehicle in GUIDED taking a 10 Hz setpoint as message objects, no daemon, no codec), the scalar
  paper scenario (``sim.worlds.scenario.run``: no codec, no daemon shell) and the floor set by the
  MAVLink codec (its per-call cost times the messages per simulated second); and where a simulated
  second of the lockstep goes (``cost_split``: the daemon's engine, the vehicle, the target, the rest).
* Monte Carlo: 100 runs (seeds 0..99) of the 900 s paper scenario with FOSM-DO and the paper
  filter through :func:`sim.experiments.batch.run_batch` (vectorised across runs, both cores); baseline: one
  scalar ``sim.worlds.scenario.run`` timed here, extrapolated to 100 runs on 2 processes.
"""

from __future__ import annotations

import os
import time
from typing import Any

from bench.common import Figures
from rmpf_link.config import config_from_dict
from sim.experiments.batch import run_batch
from sim.worlds.lockstep import World
from sim.worlds.scenario import Scenario, run as scalar_run

NEAR = {
    "vehicle_sim": {"initial_pos_ned_m": [90.0, 0.0], "initial_heading_rad": -1.57},
    "controller": {"limits": {"speed_min_m_s": 0.6}},  # the boat needs way on (config/boat.yaml)
}


def _from_companion(msg: Any) -> Any:
    from pymavlink.dialects.v20 import ardupilotmega as mav

    msg._header = mav.MAVLink_header(msg.id, srcSystem=1, srcComponent=191)
    return msg


def vehicle_and_target(sim_s: float) -> dict[str, Any]:
    """One SITL vehicle with its target in lockstep (no daemon): simulated seconds per wall second."""
    from pymavlink.dialects.v20 import ardupilotmega as mav

    from sim.target import TargetSimulator, encoder_from_config
    from sim.vehicle import Vehicle

    cfg = config_from_dict(NEAR, source="bench")
    vehicle = Vehicle(cfg.vehicle_sim)
    target = TargetSimulator(cfg.target_sim, encoder_from_config(cfg.target_sim, False, None))
    vehicle.advance(cfg.vehicle_sim.nav_ready_s + 1.0)
    vehicle.handle(_from_companion(mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 21196, 0, 0, 0, 0, 0)))
    vehicle.handle(_from_companion(mav.MAVLink_command_long_message(1, 1, 176, 0, 1, 15, 0, 0, 0, 0, 0)))
    setpoint = _from_companion(
        mav.MAVLink_set_position_target_local_ned_message(0, 1, 1, 8, 1479, 0, 0, 0, 1.5, 0, 0, 0, 0, 0, 0, 0.05)
    )
    t = vehicle.t_s
    t_end = t + sim_s
    t0 = time.perf_counter()
    while t < t_end:
        t += 0.1
        vehicle.handle(setpoint, t)
        vehicle.advance(t)
        target.advance(t, 1.8e9 + t)
    wall = time.perf_counter() - t0
    return {"simulated_s": sim_s, "wall_s": round(wall, 4), "realtime_factor": round(sim_s / wall, 1),
            "mode": vehicle.autopilot.mode_name}


def lockstep(sim_s: float, codec: bool = False) -> dict[str, Any]:
    """``World.run_until`` after engagement: simulated seconds per wall second.

    ``codec=False`` (the headline): message objects cross the loopback; ``codec=True``: every
    frame is packed and parsed by pymavlink, as in the fault and security tests.
    """
    cfg = config_from_dict(NEAR, source="bench")
    world = World(cfg, codec=codec)
    world.run_until(20.0)  # engaged by then (nav ready, auto-engage)
    state0 = world.state
    sent0 = world.setpoints_received
    t0 = time.perf_counter()
    world.run_until(20.0 + sim_s)
    wall = time.perf_counter() - t0
    return {
        "codec": codec,
        "simulated_s": sim_s,
        "wall_s": round(wall, 4),
        "realtime_factor": round(sim_s / wall, 1),
        "state_at_start": state0,
        "state_at_end": world.state,
        "setpoints_per_sim_s": round((world.setpoints_received - sent0) / sim_s, 2),
        "mpf_error_m_at_end": round(world.true_mpf_error_m(), 3),
        "vehicle_integration_hz": cfg.vehicle_sim.integration_hz,
        "daemon_rate_hz": cfg.daemon.rate_hz,
    }


def lockstep_split(sim_s: float) -> dict[str, Any]:
    """Where a lockstep simulated second goes (wall us): the daemon's engine, the SITL vehicle, the target, the rest.

    The engine: its ticks, the autopilot's messages and the target's datums handed to it; the
    vehicle: its integration with its telemetry, and the messages it handles; the target
    simulator; the rest: the world's own loop and loopback. Timed by wrappers (which cost a
    little) on a run of its own, apart from the headline figure's.
    """
    cfg = config_from_dict(NEAR, source="bench")
    world = World(cfg, codec=False)
    world.run_until(20.0)
    spent = dict.fromkeys(("daemon_engine", "vehicle", "target"), 0.0)
    parts = (
        (world.engine, ("tick", "on_autopilot", "on_target_datum"), "daemon_engine"),
        (world.vehicle, ("advance", "handle"), "vehicle"),
        (world.target, ("advance",), "target"),
    )
    for obj, names, part in parts:
        for name in names:

            def timed(*args: Any, _inner: Any = getattr(obj, name), _part: str = part, **kwargs: Any) -> Any:
                t0 = time.perf_counter()
                try:
                    return _inner(*args, **kwargs)
                finally:
                    spent[_part] += time.perf_counter() - t0

            setattr(obj, name, timed)
    t0 = time.perf_counter()
    world.run_until(20.0 + sim_s)
    wall = time.perf_counter() - t0
    us = {k: round(v / sim_s * 1e6, 1) for k, v in spent.items()}
    return {"simulated_s": sim_s, "us_per_sim_s": {**us, "rest": round((wall - sum(spent.values())) / sim_s * 1e6, 1),
                                                 "total": round(wall / sim_s * 1e6, 1)}}  # fmt: skip


def _messages_per_sim_s(sim_s: float) -> float:
    """MAVLink messages crossing the loopback per simulated second (both directions), counted on a short run."""
    cfg = config_from_dict(NEAR, source="bench")
    world = World(cfg, codec=True)
    world.run_until(20.0)
    counts = {"n": 0}
    for end in (world.companion, world.autopilot_end):
        inner = end.send

        def counted(msg, _inner=inner):
            counts["n"] += 1
            return _inner(msg)

        end.send = counted  # type: ignore[method-assign]
    world.run_until(20.0 + sim_s)
    return counts["n"] / sim_s


def monte_carlo(quick: bool) -> dict[str, Any]:
    runs, duration = 100, (330.0 if quick else 900.0)  # quick: shorter runs; the cost is linear in duration
    sc = Scenario(duration_s=duration)
    workers = min(2, os.cpu_count() or 1)
    t0 = time.perf_counter()
    res = run_batch("fosm_do", "paper", range(runs), sc, workers=workers)
    wall = time.perf_counter() - t0
    t1 = time.perf_counter()
    one = scalar_run("fosm_do", "paper", 0, sc)
    scalar_s = time.perf_counter() - t1
    scale = 900.0 / duration
    rms = [r.rms_error_m for r in res]
    return {
        "runs": runs,
        "duration_s": duration,
        "workers": workers,
        "wall_s": round(wall, 3),
        "extrapolated_to_900s_runs": round(wall * scale, 3) if quick else None,
        "mean_rms_error_m": round(sum(rms) / len(rms), 4),
        "seed0_batched_vs_scalar_rms_m": [res[0].rms_error_m, one.rms_error_m],
        "baseline_scalar_one_run_s": round(scalar_s, 3),
        "baseline_scalar_100_runs_on_2_processes_s": round(scalar_s * runs * scale / workers, 2),
    }


def run(quick: bool, codec_us: float | None = None) -> Figures:
    sim_s = 20.0 if quick else 300.0
    ls = lockstep(sim_s)
    ls_codec = lockstep(sim_s, codec=True)
    vt = vehicle_and_target(sim_s)
    msgs = _messages_per_sim_s(5.0 if quick else 60.0)
    split = lockstep_split(5.0 if quick else 60.0)
    mc = monte_carlo(quick)
    scen_rtf = mc["duration_s"] / mc["baseline_scalar_one_run_s"]
    mc_value = mc["extrapolated_to_900s_runs"] if quick else mc["wall_s"]
    detail: dict[str, Any] = {
        "lockstep_detail": {
            "as_is": ls,
            "with_mavlink_codec": ls_codec,
            "vehicle_and_target_only": vt,
            "baseline_scalar_paper_scenario_realtime_factor": round(scen_rtf, 1),
            "mavlink_messages_per_sim_s": round(msgs, 2),
            "cost_split": split,
        },
        "monte_carlo_detail": mc,
    }
    if codec_us is not None:
        floor = msgs * codec_us
        detail["lockstep_detail"]["codec_floor_us_per_sim_s"] = round(floor, 1)
        detail["lockstep_detail"]["codec_only_ceiling_realtime_factor"] = round(1e6 / floor, 1)
    return Figures({"lockstep_realtime_factor": ls["realtime_factor"], "monte_carlo_100_paper_s": mc_value}, detail)
