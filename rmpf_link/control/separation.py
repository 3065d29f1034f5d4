"""Separation as a hard constraint on the command a team member's vehicle executes (docs/team.md, "Separation").

The yield (T-4) slows a member's path point; this module filters the command itself, after the
law's saturation, the actuation rules, the engage ramp and the shaping: what the vehicle is made
to do. It works on each member's **escape circle**; docs/team.md derives it and states what it
guarantees, under which assumptions.

*The escape circle.* A vehicle at p with heading psi (e = [cos psi, sin psi], n = [-sin psi,
cos psi] its starboard normal, NED) has the centre and offset

    c = p + q,   q = sigma rho n(psi)                                    (T-7)

with sigma = +1 (starboard) or -1 (port), the team's escape side (:func:`escape_side`), and rho
its tightest turn radius (:func:`escape_radius_m`). With forward speed v through the water, yaw
rate w and the current d, p' = v e + d and n' = -w e, so

    c' = (v - sigma rho w) e + d,   q' = -sigma rho w e                  (T-8)

A rudder vehicle turns at most at w_max a(v), a(v) = min(1, v / v_full)
(:mod:`rmpf_link.control.actuation`): its tightest radius is rho = max(v_full, v_lo) / w_max at
any speed v_lo <= v <= max(v_full, v_lo) (v_lo its least speed), and there the centre's speed
through the water s = v - sigma rho w takes every value in [0, 2 v]. **The escape**
(:func:`escape_command`: the tightest turn to sigma at v_lo) holds the centre still in the
water, so a rudder boat that cannot stop can still stop its centre. A pivot vehicle turns at
w_max at any speed (rho = v_lo / w_max, 0 when it may stop); a vehicle flown by its velocity
(the fully actuated law) is its own centre (rho = 0, q = 0) and its escape is to stop.

*The barrier.* If members i and j both escape, their centres stand still in the water and, when
their radii and escape rates are the same (the same vehicle: they escape in step), their offsets
turn together, so the vehicles are then at least |c_i - c_j| - phi_ij apart for ever, phi_ij =
|q_i - q_j| (rho_i + rho_j for different vehicles, whatever the phases). A vehicle does not
escape at once: its speed and turn rate follow a command with a lag tau (``team.separation_lag_s``),
so the barrier is taken where the escape would leave the circle: the **braked** centre and offset

    c~ = c + tau s e,   q~ = sigma rho n(psi + tau (w - w_e))            (T-9)

(s, w the vehicle's present centre speed through the water and yaw rate, w_e = sigma v_lo / rho
the escape's). With a first-order lag (s' = (s* - s) / tau, w' = (w* - w) / tau at the command
(v*, w*), s* = v* - sigma rho w*) they move at

    c~' = s* e + d + tau s w n(psi),   q~' = w* J q~                    (T-9')

(J the quarter turn, d the current). With

    h_ij = |c~_j - c~_i| - phi(q~_i, q~_j) - d_min - m_ij                 (T-10)

(m_ij the margins: ``team.separation_margin_m`` and what the neighbour's report's age adds),
h_ij' is member i's share plus member j's, and each member takes half of the decay allowed
(reciprocal, so neither needs to know what the other will command):

    a_ij . c~_i' + b_ij . (w*_i - w_e) J q~_i <= (alpha / 2) h_ij         (T-11)

(a_ij the unit vector from c~_i to c~_j, b_ij the gradient of phi in q~_i, alpha =
``SEPARATION_RATE_1_S``; b_ij . w_e J (q~_i - q~_j) = 0 moves the escape's common turn out of
both shares). Member j keeps the same row with a_ji = -a_ij, b_ji = -b_ij, so while both meet
theirs h_ij' >= -alpha h_ij and h_ij never turns negative. The rows are kept for both ends of
the lag's transition: the braked circles (c~, q~) and the present ones (c, q, drift d, the command
taken at once), so a fast centre cannot buy a distant braked circle while the vehicles themselves
close (:func:`_planar_rows`). The escape meets (T-11) whenever the
current and the swing of (T-9') leave it room, a_ij . (d + tau s w n) <= (alpha / 2) h_ij; where
no command meets every row the bounds are relaxed, last to what the escape gives, which meets
them all (:func:`solve_with_relaxation`): the filter always has a command. Of the commands that
meet them it takes the one nearest the wanted command (:func:`filter_planar`,
:func:`filter_velocity`): a quadratic programme in two variables, solved exactly (:func:`project`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from rmpf_link.control.actuation import ActuationParams
from rmpf_link.model.geometry import Array

SEPARATION_RATE_1_S = 1.0  # alpha of (T-11): the fastest a barrier may decay, per second
REPORT_ACCEL_M_S2 = 1.0  # a neighbour's braked centre departs from its reported motion at most this fast between reports
RADIUS_MATCH_M = 0.01  # escape radii this close: the same vehicle, escaping in step (phi of (T-10))
PHASE_SMOOTHING_M = 0.1  # |q_i - q_j| smoothed within this, where its direction is undefined
FEASIBILITY_TOLERANCE = 1e-9
DISK_SIDES = 16  # a velocity command's speed disk, as an inscribed polygon (every vertex reachable)


def escape_side(path_direction: str) -> int:
    """sigma of (T-7): +1 (starboard) for a path flown counter-clockwise, -1 (port) for a clockwise one.

    Away from the path's own turn: the members' escape circles lie outside the circle they fly,
    where they are farther apart than inside it (20 boats on a 20 m circle: 6.8 m apart at r + rho
    against 5.8 m at r - rho, rho = 1.7 m). Every member flies the same path, so every member has the
    same side, and a member never switches it (its centre would jump by 2 rho).
    """
    return -1 if path_direction == "cw" else 1


def least_speed_m_s(p: ActuationParams) -> float:
    """v_lo: the least forward speed the filter may command (a rudder vehicle keeps its steerage speed)."""
    return p.least_way_on_m_s if p.needs_way_on else max(0.0, p.speed_min_m_s)


def escape_radius_m(p: ActuationParams, fully_actuated: bool = False) -> float:
    """rho of (T-7): the tightest turn the vehicle holds at some speed in its range (0: it stops).

    Rudder: max(v_full, v_lo) / w_max (the authority a(v) = v / v_full makes the radius
    v_full / w_max at every speed up to v_full); pivot: v_lo / w_max; flown by its velocity: 0.
    """
    if fully_actuated:
        return 0.0
    v = max(least_speed_m_s(p), p.full_authority_speed_m_s if p.needs_way_on else 0.0)
    return v / p.yaw_rate_max_rad_s if p.yaw_rate_max_rad_s > 0.0 else 0.0


def offset_ned_m(side: int, radius_m: float, heading_rad: float) -> Array:
    """q of (T-7): sigma rho n(psi), in NED (north, east)."""
    return side * radius_m * np.array([-math.sin(heading_rad), math.cos(heading_rad)])


@dataclass(frozen=True)
class SeparationParams:
    """Member i's side of (T-7)-(T-11): its vehicle's limits and escape circle, the team's separation."""

    actuation: ActuationParams
    side: int  # sigma
    radius_m: float  # rho_i
    min_separation_m: float  # d_min
    margin_m: float  # m_0: the margin every barrier keeps (docs/team.md: what it covers)
    lag_s: float  # tau of (T-9)
    fully_actuated: bool = False
    rate_1_s: float = SEPARATION_RATE_1_S

    @property
    def escape_rate_rad_s(self) -> float:
        """w_e of (T-9): the escape's yaw rate, sigma v_lo / rho (0 for a vehicle that stops)."""
        return self.side * least_speed_m_s(self.actuation) / self.radius_m if self.radius_m > 0.0 else 0.0


@dataclass(frozen=True)
class Obstacle:
    """A neighbour as (T-10) sees it (NED): its braked centre c~_j and offset q~_j (T-9), advanced from its report to
    now, and the margin its report's age adds to m_ij."""

    centre_ned_m: Array  # (2,) braked
    offset_ned_m: Array  # (2,) braked; |q_j| = rho_j
    margin_m: float
    centre_now_ned_m: Array  # (2,) c_j and q_j before braking: the transition's other end
    offset_now_ned_m: Array


@dataclass(frozen=True)
class Filtered:
    """The filter's output: the command, whether it differs from the wanted one, the least h_ij of the tick."""

    command: Array
    acted: bool
    least_barrier_m: float  # min_j h_ij (inf: no neighbour)


def braked(lag_s: float, centre_m: Array, centre_vel_m_s: Array, offset_m: Array, turn_rad_s: float,
           escape_rate_rad_s: float) -> tuple[Array, Array]:  # fmt: skip
    """(c~, q~) of (T-9): the centre moved on by its velocity over the lag, the offset turned by the yaw rate it has
    over the escape's (a vehicle that stops: the centre alone)."""
    angle = lag_s * (turn_rad_s - escape_rate_rad_s)
    c, s = math.cos(angle), math.sin(angle)
    return centre_m + lag_s * centre_vel_m_s, np.array([c * offset_m[0] - s * offset_m[1], s * offset_m[0] + c * offset_m[1]])


def stale_centre(own_centre_m: Array, fresh_end_m: Array, now_m: Array, vel_m_s: Array) -> tuple[Array, Array]:
    """A neighbour's centre and velocity from a report that should have been followed by another (messages lost).

    It may have gone on as reported or stopped any time since ``fresh_end_m`` (where it was when the
    next report was due): of the stretch from there to ``now_m`` (where its reported motion puts it
    now) the point nearest this member's centre, and no credit for moving away unless it is that end.
    """
    seg = now_m - fresh_end_m
    n2 = float(seg @ seg)
    t = 0.0 if n2 <= 0.0 else min(1.0, max(0.0, float((own_centre_m - fresh_end_m) @ seg) / n2))
    return fresh_end_m + t * seg, (vel_m_s if t >= 1.0 else np.zeros(2))


def barriers(
    p: SeparationParams, centre_m: Array, offset_m: Array, obstacles: list[Obstacle], heading_rad: float, now: bool = False
) -> tuple[Array, Array, Array]:
    """Per obstacle: a_ij (rows, unit, from c~_i to c~_j), b_ij (the gradient of phi in q~_i) and h_ij of (T-10);
    ``now``: of the circles before braking (c, q), the transition's other end.

    phi = |q~_i - q~_j| (smoothed within ``PHASE_SMOOTHING_M``) for members with the same escape
    radius, which escape in step; rho_i + rho_j otherwise (b = 0). A centre on top of this one
    (no direction) is taken dead ahead.
    """
    if not obstacles:
        z = np.zeros((0, 2))
        return z, z, np.zeros(0)
    cj = np.array([o.centre_now_ned_m if now else o.centre_ned_m for o in obstacles])
    qj = np.array([o.offset_now_ned_m if now else o.offset_ned_m for o in obstacles])
    rel = cj - centre_m
    dist = np.hypot(rel[:, 0], rel[:, 1])
    ahead = np.array([math.cos(heading_rad), math.sin(heading_rad)])
    a = np.where(dist[:, None] > 1e-9, rel / np.maximum(dist, 1e-9)[:, None], ahead)
    dq = offset_m - qj
    rho_j = np.hypot(qj[:, 0], qj[:, 1])
    in_step = np.abs(rho_j - p.radius_m) <= RADIUS_MATCH_M
    smooth = np.sqrt(np.sum(dq * dq, axis=1) + PHASE_SMOOTHING_M**2)
    phi = np.where(in_step, smooth - PHASE_SMOOTHING_M, p.radius_m + rho_j)
    b = np.where(in_step[:, None], dq / smooth[:, None], 0.0)
    h = dist - phi - p.min_separation_m - p.margin_m - np.array([o.margin_m for o in obstacles])
    return a, b, h


def project(wanted: Array, weights: Array, g_rows: Array, g_rhs: Array) -> Array | None:
    """argmin_x sum(weights^2 (x - wanted)^2) subject to g_rows x <= g_rhs, in two variables (None: empty).

    Exact: with y = W x it is the Euclidean projection of W wanted onto a convex polygon, which is
    the point itself, or its projection onto one edge's line, or a vertex (two lines meeting):
    the nearest feasible of those.
    """
    w = np.asarray(weights, dtype=float)
    rows = g_rows / w  # rows in y
    y0 = w * np.asarray(wanted, dtype=float)
    slack = FEASIBILITY_TOLERANCE * (1.0 + np.abs(g_rhs))
    if np.all(rows @ y0 <= g_rhs + slack):
        return np.asarray(wanted, dtype=float)
    norms = np.einsum("ij,ij->i", rows, rows)
    ok = norms > 0.0
    on_edge = y0 - ((rows[ok] @ y0 - g_rhs[ok]) / norms[ok])[:, None] * rows[ok]
    i, j = np.triu_indices(len(rows), 1)
    det = rows[i, 0] * rows[j, 1] - rows[i, 1] * rows[j, 0]
    crossing = np.abs(det) > 1e-12
    i, j, det = i[crossing], j[crossing], det[crossing]
    corners = np.column_stack(
        [(g_rhs[i] * rows[j, 1] - g_rhs[j] * rows[i, 1]) / det, (rows[i, 0] * g_rhs[j] - rows[j, 0] * g_rhs[i]) / det]
    )  # fmt: skip
    candidates = np.vstack([on_edge, corners])
    candidates = candidates[np.all(np.abs(candidates) < 1e9, axis=1)]  # lines all but parallel: no corner worth having
    feasible = np.all(candidates @ rows.T <= g_rhs + slack, axis=1)
    if not np.any(feasible):
        return None
    candidates = candidates[feasible]
    best = candidates[np.argmin(np.sum((candidates - y0) ** 2, axis=1))]
    return best / w


@functools.lru_cache(maxsize=16)
def _planar_polygon(p: SeparationParams) -> tuple[Array, Array, Array]:
    """The commands (v, w) the vehicle can act on, as rows G x <= g (v_lo <= v <= v_max, |w| <= w_max a(v)), and its corners."""
    a = p.actuation
    v_lo, w_max = least_speed_m_s(a), a.yaw_rate_max_rad_s
    v_hi = max(a.speed_max_m_s, v_lo)
    rows = [[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]
    rhs = [-v_lo, v_hi, w_max, w_max]
    if a.needs_way_on:  # |w| <= w_max v / v_full
        k = w_max / a.full_authority_speed_m_s
        rows += [[-k, 1.0], [-k, -1.0]]
        rhs += [0.0, 0.0]
    g, r = np.array(rows), np.array(rhs)
    i, j = np.triu_indices(len(g), 1)
    det = g[i, 0] * g[j, 1] - g[i, 1] * g[j, 0]
    keep = np.abs(det) > 1e-12
    i, j, det = i[keep], j[keep], det[keep]
    pts = np.column_stack([(r[i] * g[j, 1] - r[j] * g[i, 1]) / det, (g[i, 0] * r[j] - g[j, 0] * r[i]) / det])
    return g, r, pts[np.all(pts @ g.T <= r + 1e-9, axis=1)]


def escape_command(p: SeparationParams, yaw_rate_rad_s: float) -> Array:
    """(v, w) of the escape (T-8): the tightest turn to sigma at the least speed, the centre still in the water
    (a vehicle with rho = 0 stops, and keeps the wanted yaw rate)."""
    if p.radius_m <= 0.0:
        return np.array([0.0, yaw_rate_rad_s])
    v = least_speed_m_s(p.actuation)
    return np.array([v, p.side * v / p.radius_m])


def solve_with_relaxation(
    wanted: Array, scale: Array, limit_rows: Array, limit_rhs: Array, rows: Array, bound: Array, best: Array, escape: Array
) -> Array | None:
    """The command nearest ``wanted`` within the vehicle's limits that meets every barrier row, relaxed as far as needed.

    First (T-11) as it is; where no command meets them all (the current or the swing of (T-9') push
    harder than alpha h / 2, or several neighbours ask for opposite turns), each bound is raised to what the vehicle can do about that neighbour alone (``best``, the least
    the row reaches over the limits), and last to what the escape gives (``escape``: each row at the
    escape command, which then meets them all). None only by rounding.
    """
    for b in (bound, np.maximum(bound, best), np.maximum(bound, escape)):
        out = project(wanted, scale, np.vstack([limit_rows, rows]), np.concatenate([limit_rhs, b]))
        if out is not None:
            return out
    return None


def filter_planar(
    p: SeparationParams, pos_ned_m: Array, heading_rad: float, motion: tuple[float, float], command: Array,
    d_hat_ned_m_s: Array, obstacles: list[Obstacle],
) -> Filtered:  # fmt: skip
    """The planar command (v, w) nearest ``command`` that meets (T-11) for every obstacle (the law (8), n = 2).

    ``motion``: the vehicle's present forward speed through the water and yaw rate, for (T-9) and (T-9').
    With k = a . e and k_b = b . e(psi~) the row of (T-11) is k v* - sigma rho (k + k_b) w* <= (alpha / 2) h
    - a . (d + tau s w n) - sigma rho k_b w_e.
    Nearest in (v - v*)^2 + (l (w - w*))^2 with l = rho (1 m when rho = 0): a change of w counts as
    the change of the centre's speed it makes.
    """
    wanted = np.asarray(command[:2], dtype=float)
    if not obstacles:
        return Filtered(np.asarray(command, dtype=float), False, math.inf)
    e = np.array([math.cos(heading_rad), math.sin(heading_rad)])
    q = offset_ned_m(p.side, p.radius_m, heading_rad)
    speed, turn = motion
    c = np.asarray(pos_ned_m[:2], dtype=float) + q
    c_b, q_b = braked(p.lag_s, c, (speed - p.side * p.radius_m * turn) * e, q, turn, p.escape_rate_rad_s)
    swing = p.lag_s * (speed - p.side * p.radius_m * turn) * turn * np.array([-e[1], e[0]])  # d/dt of tau s e: its turn
    d = np.asarray(d_hat_ned_m_s[:2], dtype=float)
    rows_b, bound_b, h_b = _planar_rows(p, c_b, q_b, e, d + swing, obstacles, heading_rad, False)
    rows_n, bound_n, h_n = _planar_rows(p, c, q, e, d, obstacles, heading_rad, True)
    rows, bound = np.vstack([rows_b, rows_n]), np.concatenate([bound_b, bound_n])
    least = float(min(np.min(h_b), np.min(h_n)))
    poly_rows, poly_rhs, corners = _planar_polygon(p)
    reach = rows @ corners.T
    live = np.max(reach, axis=1) > bound  # a barrier no admissible command can break is left out
    if not np.any(live) or np.all(rows[live] @ wanted <= bound[live] + FEASIBILITY_TOLERANCE):
        return Filtered(np.asarray(command, dtype=float), False, least)
    scale = np.array([1.0, p.radius_m if p.radius_m > 0.0 else 1.0])
    escape = escape_command(p, float(wanted[1]))
    rows, bound = rows[live], bound[live]
    out = solve_with_relaxation(wanted, scale, poly_rows, poly_rhs, rows, bound, np.min(reach[live], axis=1), rows @ escape)
    return Filtered(out if out is not None else escape, True, least)


def _planar_rows(p: SeparationParams, centre_m: Array, offset_m: Array, e: Array, drift_ned_m_s: Array,
                 obstacles: list[Obstacle], heading_rad: float, now: bool) -> tuple[Array, Array, Array]:  # fmt: skip
    """(T-11)'s rows G (v*, w*) <= g against every obstacle for the circle (c, q) (``now``) or (c~, q~), and h of (T-10).

    With k = a . e and k_b = b . e(psi~) (q~ = sigma rho n(psi~)) a row is k v* - sigma rho (k + k_b) w*
    <= (alpha / 2) h - a . drift - sigma rho k_b w_e, the drift being d + tau s w n for the braked circle (T-9'), d now.
    """
    a, b, h = barriers(p, centre_m, offset_m, obstacles, heading_rad, now)
    e_b = np.array([offset_m[1], -offset_m[0]]) * (p.side / p.radius_m) if p.radius_m > 0.0 else e
    k, kb = a @ e, b @ e_b
    rows = np.column_stack([k, -p.side * p.radius_m * (k + kb)])
    return rows, 0.5 * p.rate_1_s * h - a @ drift_ned_m_s - p.side * p.radius_m * kb * p.escape_rate_rad_s, h


def filter_velocity(p: SeparationParams, pos_ned_m: Array, velocity_ned_m_s: Array, motion_ned_m_s: Array,
                    d_hat_ned_m_s: Array, obstacles: list[Obstacle]) -> Filtered:  # fmt: skip
    """The horizontal velocity nearest the wanted one, within the speed limit, that meets (T-11) (the fully actuated law).

    The vehicle is its own centre (rho = 0, q = 0), braked with ``motion_ned_m_s`` (its present
    velocity through the water), and its escape is to stop; the row of (T-11) is a . u <= (alpha / 2) h
    - a . d; a vertical component is kept as it is.
    """
    if not obstacles:
        return Filtered(np.asarray(velocity_ned_m_s, dtype=float), False, math.inf)
    c = np.asarray(pos_ned_m[:2], dtype=float)
    c_b = c + p.lag_s * np.asarray(motion_ned_m_s[:2], dtype=float)
    heading = math.atan2(float(velocity_ned_m_s[1]), float(velocity_ned_m_s[0]))
    a_b, _, h_b = barriers(p, c_b, np.zeros(2), obstacles, heading)
    a_n, _, h_n = barriers(p, c, np.zeros(2), obstacles, heading, now=True)
    a, h = np.vstack([a_b, a_n]), np.concatenate([h_b, h_n])
    least = float(np.min(h))
    wanted = np.asarray(velocity_ned_m_s[:2], dtype=float)
    bound = 0.5 * p.rate_1_s * h - a @ np.asarray(d_hat_ned_m_s[:2], dtype=float)
    v_max = p.actuation.speed_max_m_s
    live = v_max > bound  # |a . u| <= v_max: a barrier above that cannot be broken
    if not np.any(live) or np.all(a[live] @ wanted <= bound[live] + FEASIBILITY_TOLERANCE):
        return Filtered(np.asarray(velocity_ned_m_s, dtype=float), False, least)
    angles = 2.0 * math.pi * (np.arange(DISK_SIDES) + 0.5) / DISK_SIDES
    disk_rows = np.column_stack([np.cos(angles), np.sin(angles)])
    disk_rhs = np.full(DISK_SIDES, v_max * math.cos(math.pi / DISK_SIDES))
    n_live = int(np.sum(live))
    out = solve_with_relaxation(
        wanted, np.ones(2), disk_rows, disk_rhs, a[live], bound[live], np.full(n_live, -disk_rhs[0]), np.zeros(n_live)
    )  # fmt: skip
    full = np.array(velocity_ned_m_s, dtype=float)
    full[:2] = out if out is not None else 0.0
    return Filtered(full, True, least)
