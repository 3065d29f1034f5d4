"""Whether a team of vehicles that need way on can form on its path: the packing check (docs/team.md, "The packed start").

Members evenly spaced on a closed path of length L are s = L / N apart along it. Where the path
runs against the target's motion, a path point moves over ground at about | |T| gamma_dot_d - v_t |
(T = dp_d/dgamma), which is below a rudder vehicle's steerage speed v_s for every target speed
v_t in (|T| gamma_dot_d - v_s, |T| gamma_dot_d + v_s): there the members must turn round, each in its
neighbours' company. Two neighbours in opposite turns keep their escape circles (T-7) apart only if

    s >= 4 rho + d_min + m_0 + 2 event_threshold                    (T-12)

(rho the escape radius, d_min ``team.min_separation_m``, m_0 ``team.separation_margin_m``, the
event threshold the report error of (T-10)): two circles of radius rho whatever their headings,
with the separation and margins between them. Below that, the separation filter (T-11) holds the
members apart but acts in the formed team as well, and the team does not form (measured in lockstep
with 20 boats on a 20 m circle about a 1 m/s target: 6.3 m apart against 11.2 m). Pure: the
configuration in, one plain-words line (or None) out; the daemon reports it at start-up and
``rmpf-link check-config`` prints it.
"""

from __future__ import annotations

import numpy as np

from rmpf_link.config import Config
from rmpf_link.control.actuation import ActuationParams
from rmpf_link.control.factory import path_from_config
from rmpf_link.control.separation import escape_radius_m

TANGENT_SAMPLES = 64  # the path's least |dp_d/dgamma| over this many points of one period


def packing_clearance_m(rho_m: float, min_separation_m: float, margin_m: float, event_threshold_m: float) -> float:
    """The least spacing of (T-12): two escape circles of radius ``rho_m``, the separation and the margins."""
    return 4.0 * rho_m + min_separation_m + margin_m + 2.0 * event_threshold_m


def packing_problem(cfg: Config) -> str | None:
    """Why the team of ``cfg`` may not form (T-12), or None: a member alone, a vehicle that can stop, explicit
    offsets, an open path, no separation, members far enough apart, or a target too slow to make them turn round."""
    team, path = cfg.team, cfg.path
    period = path.gamma_period
    steering = cfg.vehicle.steering
    if not team.enabled or team.min_separation_m <= 0.0 or team.spacing_m is not None or period is None:
        return None
    if steering not in ("rudder", "auto"):
        return None
    p = ActuationParams.from_config(cfg, "rudder")
    spacing, rho = period / team.members, escape_radius_m(p)
    clearance = packing_clearance_m(rho, team.min_separation_m, team.separation_margin_m, team.event_threshold_m)
    if spacing >= clearance:
        return None
    law_path = path_from_config(path)
    slowest = min(float(np.linalg.norm(law_path.tangent(period * k / TANGENT_SAMPLES)[:2])) for k in range(TANGENT_SAMPLES))
    turn_from_m_s = slowest * cfg.controller.gamma_dot_d_m_s - p.least_way_on_m_s
    v_max = cfg.controller.target_bounds.speed_max_m_s
    if v_max <= turn_from_m_s:
        return None
    who = "members" if steering == "rudder" else "members identified as rudder vehicles (vehicle.steering: auto)"
    return (
        f"team: {team.members} members {spacing:.1f} m apart on this path, closer than the {clearance:.1f} m that two "
        f"neighbours' escape circles need in opposite turns (4 rho + team.min_separation_m + margins, rho {rho:.2f} m); "
        f"{who} must turn round where the path runs against a target faster than {max(turn_from_m_s, 0.0):.2f} m/s "
        f"(controller.target_bounds.speed_max_m_s {v_max:g}): the separation filter will hold them apart, but the team "
        f"may not form there (docs/team.md, 'The packed start'); at most {int(period // clearance)} members on this path, "
        f"or a path at least {team.members * clearance:.0f} m long for {team.members}, let it"
    )
