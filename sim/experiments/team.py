"""``rmpf-sim experiment team``: N vehicles on one 20 m circle about a loitering target, coordinated or not.

Per case (N = 3 and 5 members; team-link loss 0, 30 % and 60 %, bursty (Gilbert, mean burst
5 messages); coordination on (``team.gain_1_s`` default) and off (gain 0)) the members start
spread at random around the target (seeded, at least twice the minimum separation apart), each
with its own current (0.05-0.2 m/s, random direction), and fly the demo's boat profile for
``duration_s`` in lockstep (:class:`~sim.worlds.team.TeamWorld`) about the paper's loiter
(60 m circle) flown at 0.4 m/s.

The case ``mixed_imc_mavlink`` is one team with two kinds of autopilot link, coordinated at
30 % loss from the same starts as ``n3_loss0.3_coordinated``. Member 0 is a DUNE LAUV over IMC
(``config/lauv.yaml``: its SITL and the LAUV's limits), with one change, its ``k_eta``
(:func:`lauv_k_eta`). Members 1 and 2 are ArduPilot boats over MAVLink, as in the other cases.
The team link does not care which autopilot link a member has. Every member has the same
path, gamma_dot_d and team section (but its index); :class:`TeamWorld` checks this.

Each case row has a ``name``. A team of MAVLink boats is ``n{N}_loss{loss}_{coordinated|independent}``
(``n3_loss0.3_coordinated``, ``n5_loss0_independent``), and the mixed team is ``mixed_imc_mavlink``.
``member_links`` gives each member's autopilot link (``"mavlink"`` or ``"imc"``). The figures
are scored from the simulators' truth:

* ``spacing_error_rms_m`` after ``settle_s``: every member's true position projected onto the
  path in the *true* target frame; the neighbour pairs are the members next to each other in
  path order, and a pair's error is its gap minus L / N (:mod:`rmpf_link.analysis.team_scoring`);
  RMS over all pairs and ticks;
* ``min_distance_m``: the least distance between any two members from the first engagement (the
  first tick any member streams) to the end, with ``min_separation_m``, the case's
  ``team.min_separation_m``, beside it;
* ``mpf_error_rms_m``: each member's true MPF error RMS after ``settle_s``;
* ``smoothness``: the figures of :mod:`rmpf_link.analysis.smoothness` of the commands each member
  sent from 120 s on (its nominal rate: the team's coordinated one), the mean over the members
  (:func:`~rmpf_link.analysis.smoothness.mean_figures`).

Two more cases fly the paper's target (1 m/s): ``packed_20``, 20 boats with a 2 m minimum
separation starting on their places of the path about the target's start, facing its heading, as
the bench's fleet starts (:func:`packed_starts`), and ``paper_speed_3``, the 3-boat team of
``n3_loss0.3_coordinated`` (same random starts) at the paper's speed. Each row also has
``target_speed_m_s`` and ``start`` (``random`` or ``packed``).
"""

from __future__ import annotations

import dataclasses
import math
import random
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from rmpf_link.analysis import team_scoring
from rmpf_link.analysis.smoothness import mean_figures
from rmpf_link.cli.demo import DEMO_OVERRIDES
from rmpf_link.config import Config, config_from_dict
from rmpf_link.config.loader import load_yaml
from rmpf_link.config.schema import PathConfig
from rmpf_link.control.factory import path_from_config
from rmpf_link.config.sim import ChannelConfig
from sim.worlds.team import TeamWorld

DURATION_S = 600.0
SETTLE_S = 300.0
MEMBERS = (3, 5)
LOSSES = (0.0, 0.3, 0.6)
BURST = 5.0
TEAM_NAME = "escort"
TARGET_SPEED_M_S = 0.4  # an escorted vessel at under 1 knot (docs/team.md: why not the paper's 1 m/s)
PAPER_TARGET_SPEED_M_S = 1.0  # the paper's loiter (Sec. IV-D)
PACKED_PHASE_JITTER_RAD = 0.05  # packed start: each member this far off its even place, alternately ahead and behind (the bench's)
LAUV_PROFILE = Path(__file__).resolve().parents[2] / "config" / "lauv.yaml"  # the LAUV's limits and its SITL: the one copy

Link = Literal["mavlink", "imc"]


Start = Literal["random", "packed"]


@dataclass(frozen=True)
class Case:
    """One team case: its name, each member's autopilot link, the team link's loss, coordination on or off,
    the target's speed, the team's minimum separation (None: ``team.min_separation_m``'s default) and the start."""

    name: str
    member_links: tuple[Link, ...]
    loss: float
    coordination: bool
    target_speed_m_s: float = TARGET_SPEED_M_S
    min_separation_m: float | None = None
    start: Start = "random"

    @property
    def members(self) -> int:
        return len(self.member_links)


def grid_case(n: int, loss: float, coordination: bool) -> Case:
    """A team of n MAVLink boats, named ``n{N}_loss{loss}_{coordinated|independent}`` (module docstring)."""
    name = f"n{n}_loss{loss:g}_{'coordinated' if coordination else 'independent'}"
    return Case(name, ("mavlink",) * n, loss, coordination)


MIXED = Case("mixed_imc_mavlink", ("imc", "mavlink", "mavlink"), 0.3, True)  # one LAUV, two ArduPilot boats
PACKED = Case("packed_20", ("mavlink",) * 20, 0.3, True, PAPER_TARGET_SPEED_M_S, 2.0, "packed")  # the bench's fleet, in lockstep
PAPER_SPEED = Case("paper_speed_3", ("mavlink",) * 3, 0.3, True, PAPER_TARGET_SPEED_M_S)
CASES = (*(grid_case(n, loss, c) for n in MEMBERS for loss in LOSSES for c in (True, False)), MIXED, PACKED, PAPER_SPEED)


def lauv_k_eta(cfg: Config) -> float:
    """The LAUV member's g_err gain: k_eta = gamma_dot_d + team.max_rate_m_s (docs/team.md, "A mixed team").

    Sec. III-C asks k_eta >= gamma_dot_d so that g_err can stop the path point. This value is the
    least gain that stops it at the team's fastest nominal rate (T-3). With the default gain of 4,
    gamma runs backwards (down to -3.5 m/s) whenever eta_v exceeds a quarter of the nominal rate.
    Then a fin-steered LAUV that overruns its path point, or engages facing against the path,
    follows the point backwards round the circle. Measured: for up to ~3 min on its own, and in a
    team through its neighbours' places. A rudder boat turns out of this sooner.
    """
    return cfg.controller.gamma_dot_d_m_s + cfg.team.max_rate_m_s


def member_config(i: int, n: int, coordination: bool, start_ned_m: tuple[float, float], heading_rad: float,
                  current_ned_m_s: tuple[float, float], seed: int, link: Link = "mavlink", *,
                  target_speed_m_s: float = TARGET_SPEED_M_S, min_separation_m: float | None = None) -> Config:  # fmt: skip
    """Member i of n: its vehicle's profile, the team section, its own start, current and seeds.

    The profile for ``mavlink`` is the demo's boat. For ``imc`` it is ``config/lauv.yaml`` with
    :func:`lauv_k_eta`. ``min_separation_m`` None keeps ``team.min_separation_m``'s default.
    """
    imc = link == "imc"
    profile, source = (load_yaml(LAUV_PROFILE), str(LAUV_PROFILE)) if imc else (DEMO_OVERRIDES, "<experiment team>")
    team: dict[str, Any] = {"name": TEAM_NAME, "index": i, "members": n, **({} if coordination else {"gain_1_s": 0.0})}
    if min_separation_m is not None:
        team["min_separation_m"] = min_separation_m
    d: dict[str, Any] = {
        **profile,
        "team": team,
        "vehicle_sim": {
            **profile.get("vehicle_sim", {}),
            "initial_pos_ned_m": list(start_ned_m),
            "initial_heading_rad": heading_rad,
            "current_ned_m_s": list(current_ned_m_s),
            "seed": seed * 100 + i,
        },
        "target_sim": {"speed_m_s": target_speed_m_s},
    }
    cfg = config_from_dict(d, source=source)
    if imc:
        cfg = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, k_eta=lauv_k_eta(cfg)))
    return cfg


StartPose = tuple[tuple[float, float], float, tuple[float, float]]  # (position NED m, heading rad, current NED m/s)
TARGET_START_NED_M = (60.0, 0.0)  # the paper's loiter starts due north of its centre ...
TARGET_START_HEADING_RAD = -0.5 * math.pi  # ... heading west (ccw)


def _current(rng: random.Random) -> tuple[float, float]:
    """A member's own current: 0.05-0.2 m/s in a random direction."""
    c, ca = rng.uniform(0.05, 0.2), rng.uniform(0.0, 2.0 * math.pi)
    return (c * math.cos(ca), c * math.sin(ca))


def starts(n: int, seed: int, min_gap_m: float) -> list[StartPose]:
    """n random starts 20-40 m from the target's start, pairwise at least ``min_gap_m`` apart, with currents."""
    rng = random.Random(seed)
    target = TARGET_START_NED_M
    out: list[StartPose] = []
    while len(out) < n:
        a, r = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(20.0, 40.0)
        p = (target[0] + r * math.cos(a), target[1] + r * math.sin(a))
        if all(math.dist(p, q[0]) >= min_gap_m for q in out):
            out.append((p, rng.uniform(-math.pi, math.pi), _current(rng)))
    return out


def packed_place_ned_m(i: int, n: int, path: PathConfig) -> tuple[float, float]:
    """Member i of n on its place of the path about the target's start pose, as the bench's fleet starts:
    at phase 2 pi i / n, ``PACKED_PHASE_JITTER_RAD`` off it alternately ahead and behind (20 members on
    the 20 m circle: 6.3 m apart), so there is spacing to correct."""
    phase = 2.0 * math.pi * i / n + PACKED_PHASE_JITTER_RAD * (-1) ** i
    rel = path_from_config(path).position(phase * path.radius_m)
    c, s = math.cos(TARGET_START_HEADING_RAD), math.sin(TARGET_START_HEADING_RAD)
    return (TARGET_START_NED_M[0] + c * rel[0] - s * rel[1], TARGET_START_NED_M[1] + s * rel[0] + c * rel[1])


def packed_starts(n: int, seed: int, path: PathConfig) -> list[StartPose]:
    """n members on their places (:func:`packed_place_ned_m`), facing the target's heading, each in its own current."""
    rng = random.Random(seed)
    return [(packed_place_ned_m(i, n, path), TARGET_START_HEADING_RAD, _current(rng)) for i in range(n)]


def fly(case: Case, seed: int = 0, duration_s: float = DURATION_S) -> TeamWorld:
    """The case's team, flown for ``duration_s`` in lockstep (module docstring)."""
    n = case.members
    extra: dict[str, Any] = {"target_speed_m_s": case.target_speed_m_s, "min_separation_m": case.min_separation_m}
    cfg0 = member_config(0, n, case.coordination, (0.0, 0.0), 0.0, (0.0, 0.0), seed, **extra)
    poses = packed_starts(n, seed, cfg0.path) if case.start == "packed" else starts(n, seed, 2.0 * cfg0.team.min_separation_m)
    cfgs = [member_config(i, n, case.coordination, p, h, c, seed, case.member_links[i], **extra)
            for i, (p, h, c) in enumerate(poses)]  # fmt: skip
    loss = case.loss
    channel = ChannelConfig(loss_rate=loss, loss_model="gilbert_elliott", mean_burst_length=BURST) if loss > 0 else ChannelConfig()
    tw = TeamWorld(cfgs, channel, seed=seed)
    tw.run_until(duration_s)
    return tw


def run_case(case: Case, seed: int = 0, duration_s: float = DURATION_S, settle_s: float = SETTLE_S) -> dict[str, Any]:
    """Fly and score one case: its row of the experiment's ``cases`` (module docstring)."""
    head = {"name": case.name, "member_links": list(case.member_links), "members": case.members, "loss": case.loss,
            "coordination": case.coordination, "target_speed_m_s": case.target_speed_m_s, "start": case.start}  # fmt: skip
    return {**head, **score(fly(case, seed, duration_s), settle_s)}


def score(tw: TeamWorld, settle_s: float) -> dict[str, Any]:
    """The case's figures from the truth the :class:`TeamWorld` logged (module docstring)."""
    log = tw.log
    cfg = tw.members[0].cfg  # the path and the team section are every member's (TeamWorld checks)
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
    first = team_scoring.first_engaged_tick(log.gamma)
    return {
        "spacing_error_rms_m": team_scoring.rms(gaps),
        "min_separation_m": cfg.team.min_separation_m,
        "min_distance_m": None if first is None else team_scoring.min_distance_m(pos[first:]),
        "mpf_error_rms_m": [team_scoring.rms(col[np.isfinite(col)]) for col in err.T],
        "smoothness": mean_figures([m.figures() for m in log.smoothness]),
        "engaged": [w.state == "ENGAGED" for w in tw.members],
        "team_messages_lost": sum(w.engine.team.stats.lost for w in tw.members if w.engine.team is not None),
        "team_messages_accepted": sum(w.engine.team.stats.accepted for w in tw.members if w.engine.team is not None),
        "team_messages_published_per_s_per_member": round(
            sum(w.engine.team.stats.published for w in tw.members if w.engine.team is not None) / len(tw.members) / tw.t_s, 3
        ),
    }


def _job(args: tuple[Case, int, float]) -> dict[str, Any]:
    return run_case(*args)


def experiment_team(duration_s: float, workers: int, seed: int = 0) -> dict[str, Any]:
    """Every case of :data:`CASES`, their rows in that order."""
    jobs = sorted(((c, seed, duration_s) for c in CASES), key=lambda j: -j[0].members)  # the 5-member cases first: the pool ends evenly
    t0 = time.monotonic()
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            done = list(pool.map(_job, jobs))
    else:
        done = [_job(j) for j in jobs]
    by_name = {r["name"]: r for r in done}
    cfg = member_config(0, 3, True, (0.0, 0.0), 0.0, (0.0, 0.0), seed)
    return {
        "scenario": "team",
        "duration_s": duration_s,
        "settle_s": SETTLE_S,
        "min_separation_m": cfg.team.min_separation_m,
        "burst_length": BURST,
        "cases": [by_name[c.name] for c in CASES],
        "wall_s": round(time.monotonic() - t0, 1),
    }


def _links(links: list[str]) -> str:
    return f"{len(links)} {links[0]}" if len(set(links)) == 1 else ",".join(links)


def table(data: dict[str, Any]) -> str:
    lines = [
        f"experiment team: vehicles on a 20 m circle about a loitering target, after {data['settle_s']:g} s",
        f"{'case':24s} {'links':>19s} {'target [m/s]':>12s} {'spacing rms [m]':>16s} {'min dist / sep [m]':>19s} "
        f"{'msgs/s':>7s}  mpf rms per member [m]",
    ]
    for r in data["cases"]:
        sp = "-" if r["spacing_error_rms_m"] is None else f"{r['spacing_error_rms_m']:.2f}"
        mpf = " ".join("-" if e is None else f"{e:.2f}" for e in r["mpf_error_rms_m"])
        dist = "-" if r["min_distance_m"] is None else f"{r['min_distance_m']:.2f}"
        lines.append(
            f"{r['name']:24s} {_links(r['member_links']):>19s} {r['target_speed_m_s']:12.1f} {sp:>16s} "
            f"{dist + ' / ' + format(r['min_separation_m'], 'g'):>19s} {r['team_messages_published_per_s_per_member']:7.2f}  {mpf}"
        )
    lines.append(f"({data['wall_s']} s)")
    return "\n".join(lines)
