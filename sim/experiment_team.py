"""``rmpf-sim experiment team``: N boats on one 20 m circle about a loitering target, coordinated or not.

Per case (N = 3 and 5 members; team-link loss 0, 30 % and 60 %, bursty (Gilbert, mean burst
5 messages); coordination on (``team.gain_1_s`` default) and off (gain 0)) the members start
spread at random around the target (seeded, at least twice the minimum separation apart), each
with its own current (0.05-0.2 m/s, random direction), and fly the demo's boat profile for
``duration_s`` in lockstep (:class:`~sim.team_world.TeamWorld`) about the paper's loiter
(60 m circle) flown at 0.4 m/s. Scored from the simulators' truth:

* ``spacing_error_rms_m`` after ``settle_s``: every member's true position projected onto the
  path in the *true* target frame; the neighbour pairs are the members next to each other in
  path order, and a pair's error is its gap minus L / N (:mod:`rmpf_link.analysis.team_scoring`);
  RMS over all pairs and ticks;
* ``min_distance_m``: the least distance between any two members over the whole run;
* ``mpf_error_rms_m``: each member's true MPF error RMS after ``settle_s``.
"""

from __future__ import annotations

import math
import random
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from rmpf_link.analysis import team_scoring
from rmpf_link.cli.demo import DEMO_OVERRIDES
from rmpf_link.config import Config, config_from_dict
from rmpf_link.config.sim import ChannelConfig
from sim.team_world import TeamWorld

DURATION_S = 600.0
SETTLE_S = 300.0
MEMBERS = (3, 5)
LOSSES = (0.0, 0.3, 0.6)
BURST = 5.0
TEAM_NAME = "escort"
TARGET_SPEED_M_S = 0.4  # an escorted vessel at under 1 knot (docs/team.md: why not the paper's 1 m/s)


def member_config(i: int, n: int, coordination: bool, start_ned_m: tuple[float, float], heading_rad: float,
                  current_ned_m_s: tuple[float, float], seed: int) -> Config:  # fmt: skip
    """Member i of n: the demo's boat profile, a team section, its own start, current and seeds."""
    d: dict[str, Any] = {
        **DEMO_OVERRIDES,
        "team": {"name": TEAM_NAME, "index": i, "members": n, **({} if coordination else {"gain_1_s": 0.0})},
        "vehicle_sim": {
            "initial_pos_ned_m": list(start_ned_m),
            "initial_heading_rad": heading_rad,
            "current_ned_m_s": list(current_ned_m_s),
            "seed": seed * 100 + i,
        },
        "target_sim": {"speed_m_s": TARGET_SPEED_M_S},
    }
    return config_from_dict(d, source="<experiment team>")


def starts(n: int, seed: int, min_gap_m: float) -> list[tuple[tuple[float, float], float, tuple[float, float]]]:
    """n random starts 20-40 m from the target's start, pairwise at least ``min_gap_m`` apart, with currents."""
    rng = random.Random(seed)
    target = (60.0, 0.0)  # the paper's loiter starts due north of its centre
    out: list[tuple[tuple[float, float], float, tuple[float, float]]] = []
    while len(out) < n:
        a, r = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(20.0, 40.0)
        p = (target[0] + r * math.cos(a), target[1] + r * math.sin(a))
        if all(math.dist(p, q[0]) >= min_gap_m for q in out):
            c, ca = rng.uniform(0.05, 0.2), rng.uniform(0.0, 2.0 * math.pi)
            out.append((p, rng.uniform(-math.pi, math.pi), (c * math.cos(ca), c * math.sin(ca))))
    return out


def run_case(n: int, loss: float, coordination: bool, seed: int = 0, duration_s: float = DURATION_S,
             settle_s: float = SETTLE_S) -> dict[str, Any]:  # fmt: skip
    """Fly and score one case (module docstring)."""
    base = member_config(0, n, coordination, (0.0, 0.0), 0.0, (0.0, 0.0), seed)
    min_sep = base.team.min_separation_m
    cfgs = [member_config(i, n, coordination, p, h, c, seed) for i, (p, h, c) in enumerate(starts(n, seed, 2.0 * min_sep))]
    channel = ChannelConfig(loss_rate=loss, loss_model="gilbert_elliott", mean_burst_length=BURST) if loss > 0 else ChannelConfig()
    tw = TeamWorld(cfgs, channel, seed=seed)
    tw.run_until(duration_s)
    return {"members": n, "loss": loss, "coordination": coordination, **score(tw, base, settle_s)}


def score(tw: TeamWorld, cfg: Config, settle_s: float) -> dict[str, Any]:
    """The case's figures from the truth the :class:`TeamWorld` logged (module docstring)."""
    log = tw.log
    period = cfg.path.gamma_period
    assert period is not None and cfg.team.spacing_m is None
    t = np.array(log.t_s)
    pos = np.array(log.pos_ned_m)  # (k, n, 2)
    after = t >= settle_s
    traj = tw.members[0].target.trajectory
    truth = [traj.at(float(x)) for x in t[after]]
    tgt_pos = np.array([tr.pos_ned_m[:2] for tr in truth]).reshape(-1, 2)
    tgt_psi = np.array([tr.heading_rad for tr in truth])
    gaps = team_scoring.gap_errors_m(team_scoring.path_arc_m(pos[after], tgt_pos, tgt_psi, cfg.path), period)
    err = np.array([[np.nan if e is None else e for e in row] for row in log.mpf_error_m])[after]
    return {
        "spacing_error_rms_m": team_scoring.rms(gaps),
        "min_distance_m": team_scoring.min_distance_m(pos),
        "mpf_error_rms_m": [team_scoring.rms(col[np.isfinite(col)]) for col in err.T],
        "engaged": [w.state == "ENGAGED" for w in tw.members],
        "team_messages_lost": sum(w.engine.team.stats.lost for w in tw.members if w.engine.team is not None),
        "team_messages_accepted": sum(w.engine.team.stats.accepted for w in tw.members if w.engine.team is not None),
        "team_messages_published_per_s_per_member": round(
            sum(w.engine.team.stats.published for w in tw.members if w.engine.team is not None) / len(tw.members) / tw.t_s, 3
        ),
    }


def _job(args: tuple[int, float, bool, int, float]) -> dict[str, Any]:
    return run_case(*args)


def experiment_team(duration_s: float, workers: int, seed: int = 0) -> dict[str, Any]:
    cases = [(n, loss, coord, seed, duration_s) for n in MEMBERS for loss in LOSSES for coord in (True, False)]
    t0 = time.monotonic()
    cases.sort(key=lambda c: -c[0])  # the 5-member cases first: the pool ends evenly
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            rows = list(pool.map(_job, cases))
    else:
        rows = [_job(c) for c in cases]
    rows.sort(key=lambda r: (r["members"], r["loss"], not r["coordination"]))
    cfg = member_config(0, 3, True, (0.0, 0.0), 0.0, (0.0, 0.0), seed)
    return {
        "scenario": "team",
        "duration_s": duration_s,
        "settle_s": SETTLE_S,
        "min_separation_m": cfg.team.min_separation_m,
        "burst_length": BURST,
        "cases": rows,
        "wall_s": round(time.monotonic() - t0, 1),
    }


def table(data: dict[str, Any]) -> str:
    lines = [
        f"experiment team: boats on a 20 m circle about a target loitering at 0.4 m/s, after {data['settle_s']:g} s "
        f"(min separation {data['min_separation_m']:g} m)",
        f"{'N':>2s} {'loss':>5s} {'coord':>6s} {'spacing rms [m]':>16s} {'min dist [m]':>13s} {'msgs/s':>7s}  mpf rms per member [m]",
    ]
    for r in data["cases"]:
        sp = "-" if r["spacing_error_rms_m"] is None else f"{r['spacing_error_rms_m']:.2f}"
        mpf = " ".join("-" if e is None else f"{e:.2f}" for e in r["mpf_error_rms_m"])
        lines.append(
            f"{r['members']:2d} {r['loss']:5.1f} {str(r['coordination']):>6s} {sp:>16s} {r['min_distance_m']:13.1f} "
            f"{r['team_messages_published_per_s_per_member']:7.2f}  {mpf}"
        )
    lines.append(f"({data['wall_s']} s)")
    return "\n".join(lines)
