"""``rmpf-sim experiment faults``: the default boat through an autopilot failsafe, a pilot's HOLD and a target blackout (issue 25).

Each case flies the whole default daemon (:class:`~rmpf_link.guidance.engine.DaemonEngine` with the
default configuration, auto-engage, as ``rmpf-link run`` with no config) against the default SITL
boat (ArduPilot Rover, the rudder boat, in the default current of 0.1 m/s N + 0.1 m/s E, 0.14 m/s)
in lockstep (:class:`~sim.worlds.lockstep.World`, message objects) for ``DURATION_S`` (450 s), following
the paper's target (``target_sim.trajectory: loiter_exact``: the 60 m loiter at 1 m/s, its pose at
1 Hz), with one fault at ``FAULT_AT_S`` (150 s):

* ``gps_failsafe_resume``: the boat's GPS lost for 20 s (:meth:`~sim.worlds.lockstep.World.set_gps`, as
  SIM_GPS1_ENABLE 0 then 1): ArduPilot's EKF failsafe switches it to HOLD, armed; with
  ``safety.resume_after_failsafe: true`` the daemon asks for GUIDED again once it has cleared;
* ``gps_failsafe_default``: the same with the default configuration (resume off);
* ``pilot_hold``: a ground station selects HOLD (MAV_CMD_DO_SET_MODE), resume on;
* ``target_blackout_30s``: no target fix reaches the daemon from 150 to 180 s.

Sampled every daemon tick from its first streaming tick against the *true* target
(:meth:`~sim.worlds.lockstep.World.true_mpf_error_m`: the nose p_v + R_v eps against p_d of the target's
true pose and the daemon's gamma): ``rms_last_120s_m`` over the last 120 s (330-450 s) and
``max_error_m`` over 150-300 s. ``resumed``: the vehicle left the guided mode after the fault began
and the daemon streamed to it in the guided mode again; ``resumed_after_s`` counts from the
fault's end (the GPS back; the HOLD's instant). ``states_seen``: the engagement states in the
order first met. Goals (:data:`GOALS`): ``gps_failsafe_resume`` resumes with
``rms_last_120s_m`` <= 0.5; ``gps_failsafe_default`` and ``pilot_hold`` never resume;
``target_blackout_30s`` keeps ``max_error_m`` <= 5 without TARGET_LOST: the default estimator (the
CT-EKF) coasts through it (COASTING from the 10 s timeout, :mod:`rmpf_link.estimation.coasting`);
``coasting`` is its ``summary.json`` entry. ``smoothness``: the figures of
:mod:`rmpf_link.analysis.smoothness` of the commands sent from 120 s (no step across a tick that
sent nothing: the HOLD of a failsafe).
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from rmpf_link.analysis.smoothness import EXPERIMENT_SKIP_S, SmoothnessMeter
from rmpf_link.config import Config, config_from_dict
from rmpf_link.safety.states import STREAMING_STATES, State
from sim.autopilot.rover import ROVER_HOLD
from sim.worlds.lockstep import World

DURATION_S = 450.0
FAULT_AT_S = 150.0
GPS_LOST_S = 20.0
BLACKOUT_S = 30.0
MAX_ERROR_WINDOW_S = (150.0, 300.0)
RMS_LAST_S = 120.0
SETTLE_S = MAX_ERROR_WINDOW_S[1]  # a run must be longer than the max-error window
RESUME_RMS_GOAL_M = 0.5
BLACKOUT_MAX_GOAL_M = 5.0

Fault = Literal["gps", "pilot_hold", "target_blackout"]


@dataclass(frozen=True)
class Case:
    """A case: its fault, how long it lasts, and whether the daemon may resume after a failsafe."""

    name: str
    fault: Fault
    fault_s: float
    resume: bool


CASES = (
    Case("gps_failsafe_resume", "gps", GPS_LOST_S, True),
    Case("gps_failsafe_default", "gps", GPS_LOST_S, False),
    Case("pilot_hold", "pilot_hold", 0.0, True),
    Case("target_blackout_30s", "target_blackout", BLACKOUT_S, False),
)
GOALS = {
    "gps_failsafe_resume": f"resumed and rms_last_120s_m <= {RESUME_RMS_GOAL_M:g}",
    "gps_failsafe_default": "never resumed",
    "pilot_hold": "never resumed",
    "target_blackout_30s": f"max_error_m <= {BLACKOUT_MAX_GOAL_M:g} and no TARGET_LOST",
}


def case_config(case: Case) -> Config:
    """The default configuration with the paper's exact target (and resume on for the cases that want it)."""
    return config_from_dict({"target_sim": {"trajectory": "loiter_exact"}, "safety": {"resume_after_failsafe": case.resume}})


def _fault(w: World, case: Case, on: bool) -> None:
    """The case's fault begins (``on``) or ends."""
    if case.fault == "gps":
        w.set_gps(not on)
    elif case.fault == "pilot_hold":
        if on:
            w.pilot_set_mode(ROVER_HOLD)
    else:
        w.target_link_up = not on


def run_case(case: Case, duration_s: float = DURATION_S) -> dict[str, Any]:
    """Fly ``case`` in lockstep and measure it (module doc)."""
    cfg = case_config(case)
    w = World(cfg, auto_engage=True, codec=False)
    g, client = w.engine.guidance, w.engine.client
    period = 1.0 / cfg.daemon.rate_hz
    fault_end_s = FAULT_AT_S + case.fault_s
    began = ended = left = engaged = False
    resumed_at_s: float | None = None
    t_s, error_m, states = [], [], {}
    meter = SmoothnessMeter()
    for k in range(1, int(round(duration_s / period)) + 1):
        t = k * period
        w.run_until(t)
        if not began and t >= FAULT_AT_S - 1e-9:
            _fault(w, case, True)
            began = True
        if began and not ended and t >= fault_end_s - 1e-9:
            _fault(w, case, False)
            ended = True
        streaming_guided = g.state in STREAMING_STATES and client.guided
        if began and not client.guided:
            left = True
        if left and resumed_at_s is None and streaming_guided:
            resumed_at_s = t
        states.setdefault(g.state.value, t)
        engaged = engaged or g.state in STREAMING_STATES
        if engaged:
            t_s.append(t)
            error_m.append(w.true_mpf_error_m())
        r = w.last_output.result if w.last_output is not None else None
        if r is None or r.step is None or r.setpoint is None:
            meter.gap()
        elif t >= EXPERIMENT_SKIP_S:
            yaw_rate, speed = g.sent_motion(r.setpoint)
            meter.add(t, yaw_rate, speed, r.step.gamma_dot, g.params.gamma_dot_d_m_s)
    t_a, e_a = np.array(t_s), np.array(error_m)
    late = e_a[t_a >= duration_s - RMS_LAST_S]
    window = e_a[(t_a >= MAX_ERROR_WINDOW_S[0]) & (t_a <= MAX_ERROR_WINDOW_S[1])]
    full = w.engine.summary(duration_s)
    summary = full["failsafe_resume"]
    return {
        "resumed": resumed_at_s is not None,
        "resumed_after_s": round(resumed_at_s - fault_end_s, 3) if resumed_at_s is not None else None,
        "final_state": g.state.value,
        "states_seen": list(states),
        "rms_last_120s_m": _finite(math.sqrt(float(np.mean(late * late)))) if late.size else None,
        "max_error_m": _finite(float(np.max(window))) if window.size else None,
        "fault": {"kind": case.fault, "from_s": FAULT_AT_S, "to_s": fault_end_s},
        "resume_after_failsafe": case.resume,
        "failsafe_resume": {k: v for k, v in summary.items() if k != "decisions"},
        "decisions": [d["text"] for d in summary["decisions"]],
        "coasting": full["coasting"],
        "smoothness": meter.figures(),
    }


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def passed(name: str, r: dict[str, Any]) -> bool:
    """The case's goal (:data:`GOALS`)."""
    if name == "gps_failsafe_resume":
        return bool(r["resumed"]) and r["rms_last_120s_m"] is not None and r["rms_last_120s_m"] <= RESUME_RMS_GOAL_M
    if name == "target_blackout_30s":
        m = r["max_error_m"]
        return m is not None and m <= BLACKOUT_MAX_GOAL_M and State.TARGET_LOST.value not in r["states_seen"]
    return not r["resumed"]


def _job(job: tuple[Case, float]) -> tuple[str, dict[str, Any]]:
    case, duration_s = job
    return case.name, run_case(case, duration_s)


def experiment_faults(duration_s: float, workers: int) -> dict[str, Any]:
    """Every case of :data:`CASES` (in worker processes; each run is deterministic)."""
    t0 = time.monotonic()
    jobs = [(c, duration_s) for c in CASES]
    if workers > 1:
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
            results = dict(pool.map(_job, jobs))
    else:
        results = dict(_job(j) for j in jobs)
    return {
        "scenario": "faults",
        "duration_s": duration_s,
        "fault_at_s": FAULT_AT_S,
        "max_error_window_s": list(MAX_ERROR_WINDOW_S),
        "rms_last_s": RMS_LAST_S,
        "goals": GOALS,
        "results": results,
        "passed": {name: passed(name, r) for name, r in results.items()},
        "wall_s": round(time.monotonic() - t0, 1),
    }


def table(data: dict[str, Any]) -> str:
    """One line per case; ``*`` marks a case that misses its goal."""
    lines = [
        f"experiment faults: the default boat, {data['duration_s']:g} s, fault at {data['fault_at_s']:g} s "
        f"(rms over the last {data['rms_last_s']:g} s, max over {data['max_error_window_s'][0]:g}-{data['max_error_window_s'][1]:g} s)",
        f"{'case':22s} {'resumed':>8s} {'after [s]':>9s} {'rms [m]':>8s} {'max [m]':>8s}  final state / states seen",
    ]
    for name, r in data["results"].items():
        after = "-" if r["resumed_after_s"] is None else f"{r['resumed_after_s']:.1f}"
        rms = "-" if r["rms_last_120s_m"] is None else f"{r['rms_last_120s_m']:.3f}"
        mx = "-" if r["max_error_m"] is None else f"{r['max_error_m']:.2f}"
        mark = " " if data["passed"][name] else "*"
        lines.append(f"{name:22s}{mark}{str(r['resumed']):>8s} {after:>9s} {rms:>8s} {mx:>8s}  "
                     f"{r['final_state']} / {', '.join(r['states_seen'])}")  # fmt: skip
    lines.append(f"passed: {sum(data['passed'].values())}/{len(data['passed'])} cases ({data['wall_s']} s)")
    return "\n".join(lines)
