"""Coordinating several vehicles on one moving path through their path parameters (docs/team.md).

Member i follows the law (8) with its own gamma_i; the team agrees on gamma through a
consensus term c_i in the path dynamics (5) (Ghabcheloo, Aguiar, Pascoal et al.), bounded so
that the nominal rate stays in [gamma_dot_d - c_max, gamma_dot_d + c_max], never negative
(0 <= c_max < gamma_dot_d): coordination never runs a member backwards.

Even spacing on a closed path of length L (the default) keeps the members in the order they
are in and equalises the gaps: with a_i (b_i) the arc from gamma_i to the nearest heard
neighbour ahead (behind), each advanced to now with its own gamma_dot,

    e_i = (b_i - a_i) / 2                                   (T-1)  too far forward: e_i > 0
    c_i = -sat_cmax(k_c e_i)                                (T-2)

which is consensus on the gaps over the ring of the path order: it needs no member to pass
another. With explicit offsets s_i (an open path, or a formation of its own) each member keeps
its slot:

    e_ij = wrap_L((gamma_i - s_i) - (gamma_j - s_j)),   e_i = mean_{j in N_i} e_ij   (T-1')

and (T-2) with that e_i; members must then start in the order of their offsets along the path.
In both cases

    gamma_dot_i = y_i (gamma_dot_d + c_i) + g_err(eta_i)    (T-3)

where y_i in [0, 1] is the separation yield (T-4): a member closer than 2 d_min to one *ahead*
of it along the path (wrap_L(gamma_j - gamma_i) > 0) slows its path point,
y = clip((d - d_min) / d_min, 0, 1), stopping it at the minimum separation d_min; but never
below the rate at which its path point still moves ahead at the vehicle's steerage speed
(T-4'): a vehicle that cannot slow further would overrun the path point and turn back for it.
Where (T-4') binds (the team changes the rate), the tracking term g_err of (T-3) is bounded to
keep the path point there too, once the vehicle is near it ((P-1') of
:mod:`rmpf_link.control.progress`, with g_low = max(0, gamma_dot_s): ``least_rate_m_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rmpf_link.model.geometry import Array


def neighbours_of(index: int, members: int, topology: str, explicit: tuple[int, ...] = ()) -> tuple[int, ...]:
    """N_i for ``topology`` all (every other member), ring (i - 1 and i + 1, wrapping) or explicit."""
    if topology == "explicit":
        return tuple(sorted(set(explicit)))
    if topology == "ring":
        return tuple(sorted({(index - 1) % members, (index + 1) % members} - {index}))
    return tuple(j for j in range(members) if j != index)


def wrap(x: float, period: float | None) -> float:
    """x in [-L/2, L/2) for a closed path of length ``period``; unchanged on an open one (None)."""
    if period is None:
        return x
    return (x + 0.5 * period) % period - 0.5 * period


@dataclass(frozen=True, slots=True)
class Neighbour:
    """A neighbour's report as the law uses it: advanced to now with its own gamma_dot."""

    index: int
    gamma: float  # gamma_j + gamma_dot_j tau_j
    distance_m: float  # horizontal distance between the vehicles (reported position)


@dataclass(frozen=True, slots=True)
class Coordination:
    """What (T-1)-(T-4) give for one tick."""

    nominal_m_s: float  # y_i (gamma_dot_d + c_i): replaces gamma_dot_d in (5)
    correction_m_s: float  # c_i
    yield_factor: float  # y_i
    spacing_error_m: float  # e_i of (T-1) / (T-1') (gamma units)
    least_rate_m_s: float = -math.inf  # gamma_dot_s of (T-4') where it binds (the team changed the rate), else -inf: (P-1')


def spacing_error(
    gamma: float, offsets: tuple[float, ...] | None, index: int, neighbours: list[Neighbour], period: float | None
) -> float:
    """e_i of (T-1) (``offsets`` None: even spacing on a closed path) or (T-1') (explicit offsets)."""
    if offsets is None:
        assert period is not None, "even spacing needs a closed path"
        ahead = [(n.gamma - gamma) % period for n in neighbours]
        a = min(ahead)
        b = min(period - x if x > 0.0 else period for x in ahead)
        return 0.5 * (b - a)
    xi = gamma - offsets[index]
    return sum(wrap(xi - (n.gamma - offsets[n.index]), period) for n in neighbours) / len(neighbours)


def coordinate(
    gamma: float,
    offsets: tuple[float, ...] | None,
    index: int,
    neighbours: list[Neighbour],
    period: float | None,
    gamma_dot_d: float,
    gain_1_s: float,
    max_rate_m_s: float,
    min_separation_m: float,
    yield_floor_m_s: float = -math.inf,
) -> Coordination:
    """(T-1)-(T-4') for member ``index`` at path parameter ``gamma`` with its fresh ``neighbours`` (at least one).

    ``yield_floor_m_s``: the steerage rate of (T-4') (:func:`steerage_rate_m_s`; -inf: none, a
    vehicle that can stop). Wherever the team changes the rate (c_i != 0 or y_i < 1), the nominal
    rate is at least that: neither the consensus nor the yield leaves a path point its vehicle
    cannot follow. ``yield_factor`` is the factor applied to gamma_dot_d + c_i (above 1 where the
    floor raised it); ``least_rate_m_s`` is that floor where it applies (-inf elsewhere), which
    (P-1') keeps gamma_dot itself above once the vehicle is near its path point.
    """
    e = spacing_error(gamma, offsets, index, neighbours, period)
    c = -max(-max_rate_m_s, min(max_rate_m_s, gain_1_s * e)) if gain_1_s > 0.0 else 0.0
    y = 1.0
    d_min = min_separation_m
    for n in neighbours:
        if d_min > 0.0 and n.distance_m < 2.0 * d_min and wrap(n.gamma - gamma, period) > 0.0:
            y = min(y, max(0.0, min(1.0, (n.distance_m - d_min) / d_min)))
    free = gamma_dot_d + c  # > 0: c_max < gamma_dot_d
    nominal = y * free
    least = yield_floor_m_s if (y < 1.0 or c != 0.0) else -math.inf  # (T-4') binds where the team changes the rate
    return Coordination(max(nominal, least), c, max(nominal, least) / free, e, least)


def steerage_rate_m_s(
    tangent_ned: Array, frame_vel_ned_m_s: Array, steerage_speed_m_s: float
) -> float:
    """(T-4'): the path rate gamma_dot at which the path point moves ahead along its tangent at the steerage speed v_s.

    The path point's velocity is v_f + T gamma_dot, with T = R_t dp_d/dgamma (``tangent_ned``) and
    v_f = v_t + R_t S(w_t) p_d (``frame_vel_ned_m_s``, the target frame's velocity there); its
    speed along T is T.v_f / |T| + |T| gamma_dot, which is v_s at (v_s - T.v_f / |T|) / |T|.
    """
    norm = float(np.linalg.norm(tangent_ned))
    if norm <= 0.0:
        return -math.inf
    return (steerage_speed_m_s - float(np.dot(tangent_ned, frame_vel_ned_m_s)) / norm) / norm


def horizontal_distance_m(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    """||a - b|| over the first two axes: north and east, or forward and right in the target frame
    (level: the target's rotation is about the vertical), as team messages carry positions."""
    return math.hypot(a[0] - b[0], a[1] - b[1])
