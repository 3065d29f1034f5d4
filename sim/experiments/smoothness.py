"""``rmpf-sim experiment smoothness``: the default daemon on every SITL vehicle, scored for smoothness (issue 24).

Each plant is flown by the whole daemon (:class:`~rmpf_link.guidance.engine.DaemonEngine` with
``Config()`` defaults, auto-engage, its steering identified from the autopilot) in lockstep
(:class:`~sim.worlds.lockstep.World`, message objects) for 600 s against the paper's target
(``target_sim.trajectory: loiter_exact``: the 60 m loiter at 1 m/s, its pose at 1 Hz with the
paper's noise, 0.1 m^2 and 1e-4 rad^2), in the default current (0.1 m/s N + 0.1 m/s E):

* ``boat``: the rudder boat (ArduPilot Rover, motorboat); ``skid_rover``: the skid-steer rover
  (plant ``unicycle``, SERVO1/3_FUNCTION 73/74: ``pivot``); ``ackermann_rover``: the car-like
  rover (a minimum turning radius, ``rudder``);
* ``px4_copter`` and ``ardupilot_copter``: the quadrotor under PX4 (OFFBOARD, LOCAL_NED) and
  ArduPilot Copter (GUIDED, BODY_NED), planar at the 10 m they were handed over at, flown by the
  fully actuated law;
* ``rov``: the ArduSub-like ROV on the issue-16 tilted circle about the target of
  ``rmpf-sim experiment 3d`` (0.4 m/s, 0.14 m/s current) with ArduSub's 1 m/s WPNAV_SPEED as its
  limit and a feasible gamma_dot_d (:data:`ROV_GAMMA_DOT_D_M_S`), fully actuated in 3D.

Scored every daemon tick from ``SCORE_FROM_S`` (120 s) against the *true* target: ``rms_error_m``
of the controlled point (the nose p_v + R_v eps of the law (8), the vehicle itself for the fully
actuated law) from p_d = p_t + R_t p_d^t(gamma) with the target's true pose and the daemon's
gamma, and the five figures of :mod:`rmpf_link.analysis.smoothness` of the commands as sent.

``--estimator ct_ekf`` flies every run with the improved target estimator (``estimator.type``).

``rov_infeasible``: the ROV of the issue itself, gamma_dot_d 0.25 m/s with the target bounds
saying what the target does (0.4 m/s; the default turn-rate and current bounds): the start-up
report must warn that the 1 m/s limit cannot hold it; with ``controller.lower_gamma_dot_d`` the
daemon flies the feasible gamma_dot_d and its ``progress_ratio`` is taken against that.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from typing import Any

import numpy as np

from rmpf_link.analysis.smoothness import EXPERIMENT_SKIP_S, FIGURES, SmoothnessMeter
from rmpf_link.config import Config, config_from_dict, to_dict
from sim.experiments.three_d import PATHS, case_config, true_error_m
from sim.worlds.lockstep import World

DURATION_S = 600.0
SCORE_FROM_S = EXPERIMENT_SKIP_S
PLANTS = ("boat", "skid_rover", "ackermann_rover", "px4_copter", "ardupilot_copter", "rov")
COPTER_START_NED_M = (100.0, -30.0, -10.0)  # the paper's start, 10 m up (handed over in the air)
ROV_SPEED_MAX_M_S = 1.0  # ArduSub's WPNAV_SPEED default
ROV_TARGET_SPEED_M_S = 0.4
ROV_GAMMA_DOT_D_M_S = 0.12  # feasible: the steady speed demand is 0.999 m/s of the 1 m/s limit (0.121 m/s would be its edge)
ROV_INFEASIBLE_GAMMA_DOT_D_M_S = 0.25  # the issue's
GOALS = {  # figure -> (comparison, value): every plant
    "rms_error_m": ("<=", 0.35),
    "progress_ratio": (">=", 0.95),
    "gamma_dot_negative_fraction": ("<=", 0.01),
    "yaw_rate_sign_flips_per_s": ("<=", 0.2),
    "yaw_rate_step_p99_rad_s": ("<=", 0.1),
    "speed_step_p99_m_s": ("<=", 0.15),
}

_PLANAR = {  # plant -> vehicle_sim keys
    "boat": {"plant": "boat", "dialect": "ardupilot"},
    "skid_rover": {"plant": "unicycle", "dialect": "ardupilot"},
    "ackermann_rover": {"plant": "ackermann", "dialect": "ardupilot"},
    "px4_copter": {"plant": "multicopter", "dialect": "px4", "initial_pos_ned_m": list(COPTER_START_NED_M)},
    "ardupilot_copter": {"plant": "multicopter", "dialect": "ardupilot", "initial_pos_ned_m": list(COPTER_START_NED_M)},
}


def plant_config(plant: str, gamma_dot_d_m_s: float = ROV_GAMMA_DOT_D_M_S, lower: bool = False) -> Config:
    """The default configuration with the paper's exact target and ``plant`` as the SITL vehicle (module doc)."""
    if plant == "rov":
        base = to_dict(case_config(PATHS["tilted_circle"]))
        c = base["controller"]
        c["gamma_dot_d_m_s"], c["lower_gamma_dot_d"] = gamma_dot_d_m_s, lower
        c["limits"]["speed_max_m_s"] = ROV_SPEED_MAX_M_S
        c["target_bounds"]["speed_max_m_s"] = ROV_TARGET_SPEED_M_S
        base["vehicle_sim"]["speed_max_m_s"] = ROV_SPEED_MAX_M_S
        return config_from_dict(base)
    return config_from_dict({"target_sim": {"trajectory": "loiter_exact"}, "vehicle_sim": _PLANAR[plant]})


def fly(cfg: Config, duration_s: float = DURATION_S, score_from_s: float = SCORE_FROM_S) -> dict[str, Any]:
    """Fly ``cfg`` in lockstep and score it (module doc): the figures, the steering, the start-up report."""
    w = World(cfg, auto_engage=True, codec=False)
    g = w.engine.guidance
    meter = SmoothnessMeter()
    errors: list[float] = []
    period = 1.0 / cfg.daemon.rate_hz
    for k in range(1, int(round(duration_s / period)) + 1):
        t = k * period
        w.run_until(t)
        out = w.last_output
        r = out.result if out is not None else None
        if r is None or r.step is None or r.setpoint is None:
            meter.gap()
            continue
        if t < score_from_s:
            continue
        frame = None
        if g.n == 3 and not g.fully_actuated:
            f = out.record["law_frame"]  # type: ignore[union-attr]
            frame = (f["roll_rad"], f["pitch_rad"], f["heading_rad"])
        errors.append(true_error_m(w, r.step, frame))
        yaw_rate, speed = g.sent_motion(r.setpoint)
        nominal = g.params.gamma_dot_d_m_s  # alone: no team coordination
        meter.add(t, yaw_rate, speed, r.step.gamma_dot, nominal)
    e = np.array(errors)
    summary = w.engine.summary(duration_s)
    return {
        "rms_error_m": float(math.sqrt(float(np.mean(e * e)))) if e.size else None,
        **meter.figures(),
        "max_error_m": float(np.max(e)) if e.size else None,
        "steering": summary["steering"]["class"],
        "fully_actuated": g.fully_actuated,
        "gamma_dot_d_m_s": g.params.gamma_dot_d_m_s,
        "k_eta_near": g.progress.k_eta_near,
        "final_state": g.state.value,
        "progress": summary["progress"],
    }


def passed(r: dict[str, Any]) -> bool:
    """Every goal of :data:`GOALS` met."""
    for key, (op, goal) in GOALS.items():
        x = r.get(key)
        if x is None or not (x <= goal if op == "<=" else x >= goal):
            return False
    return True


def _job(job: tuple[str, str, float, str | None]) -> tuple[str, dict[str, Any]]:
    name, plant, duration_s, estimator = job
    if name == "rov_infeasible":
        cfg = plant_config("rov", ROV_INFEASIBLE_GAMMA_DOT_D_M_S)
    elif name == "rov_infeasible_lowered":
        cfg = plant_config("rov", ROV_INFEASIBLE_GAMMA_DOT_D_M_S, lower=True)
    else:
        cfg = plant_config(plant)
    if estimator is not None:
        cfg = replace(cfg, estimator=replace(cfg.estimator, type=estimator))
    return name, fly(cfg, duration_s)


def experiment_smoothness(duration_s: float, workers: int, estimator: str | None = None) -> dict[str, Any]:
    """Every plant, then the infeasible ROV with and without the lowering option.

    ``estimator``: ``estimator.type`` for every run (None: the default configuration's).
    """
    t0 = time.monotonic()
    names = [(p, p) for p in PLANTS] + [("rov_infeasible", "rov"), ("rov_infeasible_lowered", "rov")]
    jobs = [(name, plant, duration_s, estimator) for name, plant in names]
    if workers > 1:
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
            rows = dict(pool.map(_job, jobs))
    else:
        rows = dict(_job(j) for j in jobs)
    results = {p: rows[p] for p in PLANTS}
    warned = rows["rov_infeasible"]["progress"]["cannot_hold"]
    lowered = rows["rov_infeasible_lowered"]
    return {
        "scenario": "smoothness",
        "estimator": estimator or Config().estimator.type,
        "duration_s": duration_s,
        "score_from_s": SCORE_FROM_S,
        "goals": {k: f"{op} {v:g}" for k, (op, v) in GOALS.items()},
        "results": results,
        "passed": {p: passed(r) for p, r in results.items()},
        "rov_infeasible": {
            "gamma_dot_d_m_s": ROV_INFEASIBLE_GAMMA_DOT_D_M_S,
            "warned_at_start_up": bool(warned),
            "as_configured": rows["rov_infeasible"],
            "lowered": lowered,
            "lowered_progress_ok": lowered["progress_ratio"] is not None and lowered["progress_ratio"] >= 0.95,
        },
        "wall_s": round(time.monotonic() - t0, 1),
    }


def _f(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def table(data: dict[str, Any]) -> str:
    """One line per plant with every figure (``/v``: flown by its velocity); ``*`` marks a figure that misses its goal."""
    keys = ("rms_error_m",) + FIGURES
    heads = ("rms [m]", "flips/s", "r step99", "v step99", "gdot<0", "progress")
    lines = [
        f"experiment smoothness: the default daemon (estimator {data['estimator']}), {data['duration_s']:g} s per plant, "
        f"scored from {data['score_from_s']:g} s",
        f"{'plant':17s} {'steering':11s}" + "".join(f" {h:>9s}" for h in heads),
    ]
    for plant, r in data["results"].items():
        cells = ""
        for k in keys:
            op, goal = GOALS[k]
            x = r[k]
            bad = x is None or not (x <= goal if op == "<=" else x >= goal)
            cells += f" {_f(x, '8.3f')}{'*' if bad else ' '}"
        lines.append(f"{plant:17s} {r['steering'] + ('/v' if r['fully_actuated'] else ''):11s}{cells}")
    inf = data["rov_infeasible"]
    low = inf["lowered"]
    lines.append(
        f"ROV at gamma_dot_d {inf['gamma_dot_d_m_s']:g} m/s: warned at start-up {inf['warned_at_start_up']}; lowered to "
        f"{low['gamma_dot_d_m_s']:.3g} m/s: progress {_f(low['progress_ratio'], '.3f')}, rms {_f(low['rms_error_m'], '.3f')} m"
    )
    lines.append(f"passed: {sum(data['passed'].values())}/{len(data['passed'])} plants ({data['wall_s']} s)")
    return "\n".join(lines)
