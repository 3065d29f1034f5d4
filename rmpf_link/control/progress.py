"""The daemon's path-parameter rate (5): it never runs backwards once converged, and the one rule that lowers gamma_dot_d.

**Steady progress** (``controller.progress: steady``, the default). The path dynamics are
gamma_dot = gamma_dot_d + g_err(eta) with g_err = -k_eta sat(eta) (Sec. III-C), so
gamma_dot >= gamma_dot_d - k_eta: with the paper's k_eta = 4 and gamma_dot_d = 1 m/s, an along-track
error eta of only 0.25 m already stops the path point, and the 1 Hz target fixes (e_v noise of
0.2-0.5 m) run it backwards many times a minute (measured on ArduPilot SITLs: gamma_dot < 0 on
3.5-8.5 % of ticks for rovers, 31 % for an ROV at gamma_dot_d = 0.25 m/s). The convergence of e_v
(Sec. III, Theorem 1) holds for any bounded g_err; k_eta only sets how hard p_d waits for a vehicle
that is behind. Near the path the daemon uses

    k_near = min(k_eta, g_min)                      (sat)                              (P-1)
    k_near = min(k_eta, g_min / (2 gamma_dot_d))   (smooth dead zone, |g_err| < 2 k gamma_dot_d)

the largest gain for which gamma_dot >= g_min - k_near >= 0 whatever eta is: g_min is the tick's
nominal rate, gamma_dot_d alone, the coordinated y (gamma_dot_d + c) of a team member
(docs/team.md), so a member that hears nobody flies exactly as a lone daemon. A team member whose
vehicle needs way on has a least rate of its own where the team sets its rate: g_low = max(0, gamma_dot_s)
with gamma_dot_s the steerage rate of (T-4') (docs/team.md, "Separation"), and

    k_near = min(k_eta, g_min - g_low)             (sat)                              (P-1')
    k_near = min(k_eta, (g_min - g_low) / (2 gamma_dot_d))   (smooth dead zone)

so that gamma_dot >= g_low near the path: (P-1) is (P-1') with g_low = 0. Without it the tracking
term took back what (T-4') gave: with gamma_dot allowed down to 0 where the frame carries the path
point backwards, (J-1) (:mod:`rmpf_link.control.approach`) found the command of a boat *facing
backwards* at its steerage speed feasible with gamma_dot ~ 0, and the boat followed its stopped
point backwards, on it (MPF error 0.1 m), for up to 105 s (docs/team.md, "Separation"). Far from the path it keeps the paper's
gain, which lets p_d come back to a vehicle that overshot it (a rudder boat circling after a
pass, the start of a run). "Converged" is judged on e_bar, ||e_v|| low-passed with a time
constant T_c = ``CONVERGENCE_TIME_CONSTANT_S`` (10 s; reset at engagement, so a run starts
unconverged): with s = sat_[0,1]((e_bar - 2 eps_w) / (2 eps_w)),

    e_bar' = (||e_v|| - e_bar) / T_c,     k = k_near + (k_eta - k_near) s                 (P-2)

so gamma_dot never runs backwards once e_v has stayed near the boundary layer of (14) (the set
Sec. III proves e_v reaches in finite time), e_bar <= 2 eps_w (1 m for the defaults: the layer
and the target estimate's noise, which keeps a 3D ROV's ||e_v|| at ~0.5 m RMS): converged. The
paper's k_eta acts while e_bar >= 4 eps_w. Low-passed, because at arrival the estimate's noise
moves ||e_v|| in and out of the boundary layer while the vehicle still manoeuvres. Measured on the default SITL boat from every start of ``rmpf-sim experiment
start-bearing``: with the gain capped everywhere (k_eta = 1) p_d could not come back to a boat
circling after a pass, and 7 of 96 starts overshot 1.5 m after converging; switched on the
instantaneous ||e_v||, 3 still did. The same s releases the command shaping
(:mod:`rmpf_link.control.shaping`) while the vehicle is unconverged. ``paper`` keeps k_eta as
configured throughout (the law as written; ``rmpf-sim experiment paper`` always flies that, with
the paper's k_eta = 4, through :meth:`LawParams.from_config`, not through this module).

**Lowering gamma_dot_d** (``controller.lower_gamma_dot_d``, off by default). When the speed limit
cannot hold the path at gamma_dot_d (the steady demand of :mod:`rmpf_link.control.feasibility`)
the daemon says so at start-up, and with the option on it flies the largest feasible
gamma_dot_d instead (:func:`~rmpf_link.control.feasibility.feasible_gamma_dot_d_m_s`). Off by
default because gamma_dot_d is the operator's mission figure (how fast the point circles the
target; a team shares it) and the worst case is reached only where the target's motion, its
rotation, the path's and the current all line up: elsewhere the vehicle makes the configured
progress, and lowering would give that up everywhere to avoid a lag in one place. Anything else
that needs a different gamma_dot_d (a team at a fast target) calls :func:`plan` with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Literal

from rmpf_link.config import Config
from rmpf_link.control.feasibility import Feasibility, assess, problem_texts
from rmpf_link.control.params import LawParams
from rmpf_link.control.team_packing import packing_problem


CONVERGED_BOUNDARY_LAYERS = 2.0  # (P-2): k_near once e_bar <= 2 eps_w ...
UNCONVERGED_BOUNDARY_LAYERS = 4.0  # ... k_eta from 4 eps_w on
CONVERGENCE_TIME_CONSTANT_S = 10.0  # T_c of (P-2)


def filtered_error_m(previous_m: float, e_norm_m: float, dt_s: float) -> float:
    """e_bar of (P-2) after ``dt_s``: exact for ||e_v|| held over the tick; ``previous_m`` inf (engaging): ||e_v||."""
    if previous_m == math.inf:
        return e_norm_m
    return previous_m + (1.0 - math.exp(-dt_s / CONVERGENCE_TIME_CONSTANT_S)) * (e_norm_m - previous_m)


def unconverged_fraction(e_bar_m: float, boundary_layer_m: float) -> float:
    """s of (P-2): 0 with e_bar within 2 eps_w, 1 from 4 eps_w (and before any error is known, e_bar = inf)."""
    lo, hi = CONVERGED_BOUNDARY_LAYERS * boundary_layer_m, UNCONVERGED_BOUNDARY_LAYERS * boundary_layer_m
    return min(max((e_bar_m - lo) / (hi - lo), 0.0), 1.0)


def steady_k_eta(
    k_eta: float, gamma_dot_d_m_s: float, g_err: str, nominal_min_m_s: float, least_rate_m_s: float = -math.inf
) -> float:
    """k_near of (P-1'): the largest gain <= ``k_eta`` that keeps gamma_dot >= g_low = max(0, ``least_rate_m_s``) for
    every eta (0 where the nominal rate is not above g_low); ``least_rate_m_s`` -inf: (P-1), gamma_dot >= 0."""
    floor = max(0.0, nominal_min_m_s - max(0.0, least_rate_m_s))
    if g_err == "sat":
        return min(k_eta, floor)
    return min(k_eta, floor / (2.0 * gamma_dot_d_m_s)) if gamma_dot_d_m_s > 0.0 else 0.0


@dataclass(frozen=True)
class Progress:
    """What the daemon's law uses for (5), and why: the start-up report (log, operator, ``summary.json``)."""

    gamma_dot_d_m_s: float
    k_eta_near: float | None  # (P-1) once converged; None: k_eta throughout
    configured_gamma_dot_d_m_s: float
    k_eta: float  # as configured: far from the path (P-2), or throughout
    g_err: str  # controller.g_err: sat or smooth_dead_zone
    rule: Literal["steady", "paper"]
    feasibility: Feasibility
    notes: tuple[tuple[Literal["info", "warning"], str], ...]

    def k_eta_at(self, unconverged: float, nominal_m_s: float | None = None, least_rate_m_s: float = -math.inf) -> float:
        """k of (P-2) at the unconverged fraction s (k_eta throughout without the cap).

        ``nominal_m_s``: this tick's nominal rate (a team's coordination, docs/team.md; None:
        gamma_dot_d), the g_min of (P-1') for this tick, and ``least_rate_m_s`` its g_low (the
        coordination's (T-4') floor where it binds), so gamma_dot = nominal + g_err >= max(0, g_low) once converged.
        """
        if self.k_eta_near is None:
            return self.k_eta
        near = (
            self.k_eta_near if nominal_m_s is None
            else steady_k_eta(self.k_eta, self.gamma_dot_d_m_s, self.g_err, nominal_m_s, least_rate_m_s)
        )  # fmt: skip
        return near + (self.k_eta - near) * unconverged

    @property
    def lowered(self) -> bool:
        return self.gamma_dot_d_m_s < self.configured_gamma_dot_d_m_s

    def summary(self) -> dict[str, Any]:
        """``summary.json``'s ``progress``: the rates used and the feasibility found at start-up."""
        f = self.feasibility
        return {
            "rule": self.rule,
            "gamma_dot_d_m_s": self.gamma_dot_d_m_s,
            "configured_gamma_dot_d_m_s": self.configured_gamma_dot_d_m_s,
            "feasible_gamma_dot_d_m_s": f.feasible_gamma_dot_d_m_s,
            "lowered": self.lowered,
            "k_eta": self.k_eta,
            "k_eta_near": self.k_eta_near,
            "cannot_hold": {r.name: {"limit": r.limit, "steady_demand": r.steady_demand} for r in f.cannot_hold},
            "notes": [text for _, text in self.notes],
        }


def plan(cfg: Config, coordination_max_m_s: float = 0.0) -> Progress:
    """The rates of (5) for ``cfg``: the feasibility check, the lowering (if allowed) and (P-1).

    ``coordination_max_m_s``: c_max of a team's coordination (0 alone); gamma_dot_d is never
    lowered to or below it (the coordination must never stop or reverse a member). k_near is
    that of a lone vehicle; a team member's follows its nominal rate each tick (:meth:`Progress.k_eta_at`).
    """
    c = cfg.controller
    f = assess(cfg)
    notes: list[tuple[Literal["info", "warning"], str]] = [("warning", t) for t in problem_texts(cfg, f)]
    gd = c.gamma_dot_d_m_s
    if f.feasible_gamma_dot_d_m_s < gd:
        lowered = f.feasible_gamma_dot_d_m_s
        if not c.lower_gamma_dot_d:
            notes.append(("info", f"gamma_dot_d stays {gd:g} m/s (controller.lower_gamma_dot_d: false)"))
        elif lowered <= coordination_max_m_s:
            notes.append(("warning", f"gamma_dot_d stays {gd:g} m/s: the feasible {lowered:.3g} m/s is not above the team's "
                                     f"team.max_rate_m_s {coordination_max_m_s:g}"))  # fmt: skip
        else:
            gd = lowered
            notes.append(("warning", f"gamma_dot_d lowered from {c.gamma_dot_d_m_s:g} to {gd:.3g} m/s (controller.lower_gamma_dot_d)"))
    packing = packing_problem(cfg)  # (T-12): a team too tight to form where its members must turn round
    if packing is not None:
        notes.append(("warning", packing))
    near = None if c.progress == "paper" else steady_k_eta(c.k_eta, gd, c.g_err, gd)
    if near is not None and near < c.k_eta:
        notes.append(("info", f"k_eta {near:.3g} once converged within {CONVERGED_BOUNDARY_LAYERS * c.boundary_layer_m:g} m "
                              f"of p_d ({c.k_eta:g} beyond {UNCONVERGED_BOUNDARY_LAYERS * c.boundary_layer_m:g} m): gamma_dot "
                              "never runs backwards once converged (controller.progress: steady)"))  # fmt: skip
    else:
        near = None
    return Progress(gd, near, c.gamma_dot_d_m_s, c.k_eta, c.g_err, c.progress, f, tuple(notes))


def law_params(cfg: Config, progress: Progress) -> LawParams:
    """The daemon's law: :meth:`LawParams.from_config` with the gamma_dot_d of ``progress`` (k of (P-2) goes with each tick)."""
    return replace(LawParams.from_config(cfg.controller), gamma_dot_d_m_s=progress.gamma_dot_d_m_s)
