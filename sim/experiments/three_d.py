"""``rmpf-sim experiment 3d``: the 3D daemon on an ArduSub-like ROV, scored against the true target.

Two cases, a helix and a tilted circle about a target loitering at 0.4 m/s, each flown by the
whole daemon (:class:`~rmpf_link.guidance.engine.DaemonEngine`, ``ned_velocity`` dialect) against
the SITL's ``ned3d`` plant with a 0.14 m/s current, 600 s in lockstep: the ROV is holonomic, so
it is flown by the fully actuated law (its NED velocity, :mod:`rmpf_link.control.holonomic`);
``law`` ``unicycle`` flies the law (8) on the upright body frame of docs/3d.md instead.
Scored every daemon tick while ENGAGED:

* ``rms_error_m`` after ``settle_s``: the controlled point (the vehicle itself for the fully
  actuated law; p_v + R_v eps with the law's frame R_v for the law (8)) at the vehicle's *true*
  position, against p_d = p_t + R_t p_d^t(gamma) from the target's *true* pose (3);
* ``heading_minus_course_deg_rms`` and ``heading_within_20deg_fraction``: the vehicle's true
  heading against its true horizontal course over ground, over the engaged time after
  ``settle_s`` in which its horizontal speed over ground exceeds 0.2 m/s;
* ``max_abs_roll_deg`` and ``max_abs_pitch_deg``: of the law's frame (the fully actuated law: the
  vehicle's own attitude), over the whole run;
* ``smoothness``: the figures of :mod:`rmpf_link.analysis.smoothness` of the commands sent, after
  120 s (as every experiment reports them).
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from rmpf_link.analysis.smoothness import EXPERIMENT_SKIP_S, SmoothnessMeter
from rmpf_link.config import Config, config_from_dict
from rmpf_link.control.step import StepOutput
from rmpf_link.model import laws
from rmpf_link.model.geometry import rot2, rot3_from_euler, rot_z, wrap_angle_rad
from rmpf_link.model.poses import VehiclePose
from sim.worlds.lockstep import World

DURATION_S = 600.0
SETTLE_S = 200.0
TARGET_SPEED_M_S = 0.4
CURRENT_M_S = 0.14
COURSE_SPEED_MIN_M_S = 0.2
HEADING_TOLERANCE_DEG = 20.0

PATHS: dict[str, dict[str, Any]] = {
    "helix": {"type": "helix", "radius_m": 20.0, "climb_per_turn_m": -5.0, "depth_m": 5.0},
    "tilted_circle": {"type": "tilted_circle", "radius_m": 20.0, "tilt_rad": 0.3, "depth_m": 5.0},
}


def case_config(path: dict[str, Any], law: str = "velocity") -> Config:
    """The ROV case: 3D FOSM-DO, ``ned_velocity``, a ned3d plant 30 m off, a 0.14 m/s current from the south-west.

    ``FS_PILOT_INPUT`` is 0, as docs/3d.md tells an operator to set it with no joystick connected;
    ``law``: ``vehicle.holonomic.law``.
    """
    c = CURRENT_M_S / math.sqrt(2.0)
    return config_from_dict(
        {
            "controller": {"epsilon_m": [1.0, 0.0, 0.0], "k_p": [0.2, 0.2, 0.2]},
            "path": path,
            "autopilot_link": {"dialect": "ned_velocity"},
            "vehicle": {"holonomic": {"law": law}},
            "vehicle_sim": {
                "plant": "ned3d",
                "dialect": "ned_velocity",
                "initial_pos_ned_m": [90.0, 0.0, 2.0],
                "initial_heading_rad": -1.57,
                "current_ned_m_s": [c, c, 0.0],
                "fs_pilot_input": 0,  # ArduSub's pilot-input failsafe off, as an operator sets it (docs/3d.md)
            },
            "target_sim": {"dimensions": 3, "speed_m_s": TARGET_SPEED_M_S},
        }
    )


def true_error_m(world: World, step: StepOutput, frame_rpy_rad: tuple[float, float, float] | None = None) -> float:
    """||controlled point - p_d|| from the vehicle's and the target's true poses and the daemon's gamma.

    The controlled point is :meth:`~rmpf_link.guidance.tick.Guidance.controlled_point` at the
    vehicle's true position and heading (3D law (8): ``frame_rpy_rad``, the law's own frame).
    """
    g = world.engine.guidance
    tr = world.vehicle.truth()
    tgt = world.target.trajectory.at(world.t_s)
    n = g.n
    rot_t = rot2(tgt.heading_rad) if n == 2 else rot_z(tgt.heading_rad)
    p_d = laws.desired_point(np.array(tgt.pos_ned_m[:n]), rot_t, g.path.position(step.gamma))
    if n == 2:
        rot = rot2(tr.heading_rad)
    else:
        rot = rot3_from_euler(*frame_rpy_rad) if frame_rpy_rad is not None else rot_z(tr.heading_rad)
    point = g.controlled_point(VehiclePose(np.array(tr.pos_ned_m[:n]), rot))
    return float(np.linalg.norm(point - p_d))


def run_case(name: str, duration_s: float = DURATION_S, settle_s: float = SETTLE_S, law: str = "velocity") -> dict[str, Any]:
    """Fly one case and score it (module docstring)."""
    cfg = case_config(PATHS[name], law)
    w = World(cfg)
    g = w.engine.guidance
    period = 1.0 / cfg.daemon.rate_hz
    errors: list[float] = []
    heading_err_deg: list[float] = []
    max_roll = max_pitch = 0.0
    engaged_s = None
    meter = SmoothnessMeter()
    for k in range(1, int(round(duration_s / period)) + 1):
        t = k * period
        w.run_until(t)
        out = w.last_output
        if out is None or out.result.step is None or out.result.state.value != "ENGAGED":
            meter.gap()
            continue
        engaged_s = t if engaged_s is None else engaged_s
        frame = out.record["law_frame"]
        roll, pitch, psi = frame["roll_rad"], frame["pitch_rad"], frame["heading_rad"]
        max_roll, max_pitch = max(max_roll, abs(roll)), max(max_pitch, abs(pitch))
        if t >= EXPERIMENT_SKIP_S and out.result.setpoint is not None:
            yaw_rate, speed = g.sent_motion(out.result.setpoint)
            meter.add(t, yaw_rate, speed, out.result.step.gamma_dot, g.params.gamma_dot_d_m_s)
        if t < settle_s:
            continue
        errors.append(true_error_m(w, out.result.step, (roll, pitch, psi)))
        tr = w.vehicle.truth()
        vn, ve = tr.vel_ned_m_s[0], tr.vel_ned_m_s[1]
        if math.hypot(vn, ve) > COURSE_SPEED_MIN_M_S:
            heading_err_deg.append(math.degrees(wrap_angle_rad(tr.heading_rad - math.atan2(ve, vn))))
    e = np.array(errors)
    h = np.abs(np.array(heading_err_deg))
    return {
        "path": PATHS[name],
        "law": "velocity" if g.fully_actuated else "unicycle",
        "duration_s": duration_s,
        "settle_s": settle_s,
        "target_speed_m_s": TARGET_SPEED_M_S,
        "current_m_s": CURRENT_M_S,
        "engaged_at_s": engaged_s,
        "rms_error_m": float(np.sqrt(np.mean(e * e))) if e.size else None,
        "max_error_m": float(np.max(e)) if e.size else None,
        "heading_minus_course_deg_rms": float(np.sqrt(np.mean(h * h))) if h.size else None,
        "heading_within_20deg_fraction": float(np.mean(h <= HEADING_TOLERANCE_DEG)) if h.size else None,
        "course_samples": int(h.size),
        "max_abs_roll_deg": math.degrees(max_roll),
        "max_abs_pitch_deg": math.degrees(max_pitch),
        "final_state": g.state.value,
        "standoff_overrides": g.standoff_overrides,
        "smoothness": meter.figures(),
    }


def passed(r: dict[str, Any]) -> bool:
    """The case meets the 3D goals: RMS <= 0.5 m, heading-course RMS <= 20 deg, >= 95 % within 20 deg, roll <= 5 deg."""
    keys = ("rms_error_m", "heading_minus_course_deg_rms", "heading_within_20deg_fraction")
    if any(r[k] is None for k in keys):
        return False
    return (
        r["rms_error_m"] <= 0.5
        and r["heading_minus_course_deg_rms"] <= 20.0
        and r["heading_within_20deg_fraction"] >= 0.95
        and r["max_abs_roll_deg"] <= 5.0
    )


def experiment_3d(duration_s: float, workers: int) -> dict[str, Any]:
    names = list(PATHS)
    t0 = time.monotonic()
    if workers > 1:
        with ProcessPoolExecutor(max_workers=min(workers, len(names))) as pool:
            rows = list(pool.map(run_case, names, [duration_s] * len(names)))
    else:
        rows = [run_case(n, duration_s) for n in names]
    results = {n: r for n, r in zip(names, rows)}
    return {
        "scenario": "3d",
        "results": results,
        "passed": all(passed(r) for r in rows),
        "wall_s": round(time.monotonic() - t0, 1),
    }


def table(data: dict[str, Any]) -> str:
    lines = [
        "experiment 3d: ROV (ned3d, ned_velocity), target at 0.4 m/s, current 0.14 m/s, scored after settle_s",
        f"{'case':14s} {'rms [m]':>8s} {'max [m]':>8s} {'hdg-crs rms':>12s} {'<=20 deg':>9s} {'max roll':>9s} {'max pitch':>10s}",
    ]
    for name, r in data["results"].items():
        def f(x: float | None, fmt: str) -> str:
            return "-" if x is None else format(x, fmt)

        lines.append(
            f"{name:14s} {f(r['rms_error_m'], '8.3f')} {f(r['max_error_m'], '8.3f')} "
            f"{f(r['heading_minus_course_deg_rms'], '10.1f')}°  {f(r['heading_within_20deg_fraction'], '9.3f')} "
            f"{r['max_abs_roll_deg']:8.2f}° {r['max_abs_pitch_deg']:9.2f}°"
        )
    lines.append(f"passed: {data['passed']} ({data['wall_s']} s)")
    return "\n".join(lines)
