"""The team's coordination law (T-1)-(T-4) of docs/team.md, against closed forms and as properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rmpf_link.config import config_from_dict
from rmpf_link.control.coordination import Neighbour, coordinate, neighbours_of, spacing_error, steerage_rate_m_s, wrap
from rmpf_link.guidance.tick import Guidance
from rmpf_link.model.poses import TargetState

L = 2.0 * math.pi * 20.0
FAR = 100.0  # m: no separation yield


def far(j: int, gamma: float) -> Neighbour:
    return Neighbour(j, gamma, FAR)


def test_topologies():
    assert neighbours_of(1, 4, "all") == (0, 2, 3)
    assert neighbours_of(0, 4, "ring") == (1, 3) and neighbours_of(0, 2, "ring") == (1,)
    assert neighbours_of(2, 5, "explicit", (4, 0, 4)) == (0, 4)


def test_wrap_is_into_half_the_period_and_open_paths_do_not_wrap():
    assert wrap(0.75 * L, L) == pytest.approx(-0.25 * L)
    assert wrap(-0.5 * L, L) == pytest.approx(-0.5 * L)
    assert wrap(1e3, None) == 1e3


def test_even_spacing_error_is_half_the_gap_difference():
    # member at 0 with neighbours at L/3 and 2L/3: evenly spread
    assert spacing_error(0.0, None, 0, [far(1, L / 3), far(2, 2 * L / 3)], L) == pytest.approx(0.0, abs=1e-9)
    # neighbours at 10 m ahead and 40 m behind: gaps a = 10, b = 40, e = (b - a) / 2 = 15 (too far back... forward)
    assert spacing_error(0.0, None, 0, [far(1, 10.0), far(2, -40.0)], L) == pytest.approx(15.0)
    # one neighbour, half a lap away either way: balanced
    assert spacing_error(5.0, None, 0, [far(1, 5.0 + L / 2)], L) == pytest.approx(0.0, abs=1e-9)
    # the order is kept: gamma values many laps apart compare on the circle
    assert spacing_error(7 * L + 1.0, None, 0, [far(1, -3 * L + 1.0 + L / 2)], L) == pytest.approx(0.0, abs=1e-9)


def test_explicit_offsets_keep_each_member_in_its_slot():
    offsets = (0.0, 30.0, 60.0)
    assert spacing_error(10.0, offsets, 0, [far(1, 40.0), far(2, 70.0)], L) == pytest.approx(0.0)
    assert spacing_error(12.0, offsets, 0, [far(1, 40.0), far(2, 70.0)], L) == pytest.approx(2.0)


def test_the_consensus_term_slows_a_member_ahead_and_is_bounded():
    c = coordinate(0.0, None, 0, [far(1, 10.0), far(2, -40.0)], L, 1.0, 0.5, 0.5, 5.0)
    assert c.spacing_error_m == pytest.approx(15.0) and c.correction_m_s == -0.5 and c.nominal_m_s == pytest.approx(0.5)
    c = coordinate(0.0, None, 0, [far(1, 20.0), far(2, -22.0)], L, 1.0, 0.5, 0.5, 5.0)
    assert c.correction_m_s == pytest.approx(-0.5 * 1.0) and c.yield_factor == 1.0
    c = coordinate(0.0, None, 0, [far(1, 20.0), far(2, -21.0)], L, 1.0, 0.2, 0.5, 5.0)
    assert c.correction_m_s == pytest.approx(-0.1)


def test_gain_zero_is_the_lone_law_exactly():
    c = coordinate(3.0, None, 1, [far(0, 50.0)], L, 1.0, 0.0, 0.5, 5.0)
    assert c.nominal_m_s == 1.0 and c.correction_m_s == 0.0


def test_separation_yields_to_the_member_ahead_only():
    ahead = Neighbour(1, 2.0, 7.5)  # 1.5 d_min: half speed
    assert coordinate(0.0, None, 0, [ahead], L, 1.0, 0.0, 0.5, 5.0).yield_factor == pytest.approx(0.5)
    behind = Neighbour(1, -2.0, 7.5)
    assert coordinate(0.0, None, 0, [behind], L, 1.0, 0.0, 0.5, 5.0).yield_factor == 1.0
    at_min = Neighbour(1, 2.0, 4.0)
    c = coordinate(0.0, None, 0, [at_min], L, 1.0, 0.5, 0.5, 5.0)
    assert c.yield_factor == 0.0 and c.nominal_m_s == 0.0
    assert coordinate(0.0, None, 0, [at_min], L, 1.0, 0.0, 0.5, 0.0).yield_factor == 1.0  # separation off


def test_the_team_never_slows_a_vehicle_that_needs_way_on_below_its_steerage_rate():
    """(T-4'): stopped at d_min, the nominal rate is the floor; where even the free rate is below it, the floor too."""
    at_min = Neighbour(1, 2.0, 5.0)
    c = coordinate(0.0, None, 0, [at_min], L, 1.0, 0.0, 0.5, 5.0, yield_floor_m_s=0.6)
    assert c.nominal_m_s == pytest.approx(0.6) and c.yield_factor == pytest.approx(0.6)
    half = Neighbour(1, 2.0, 7.5)  # asks for y = 0.5, above the floor: unchanged
    assert coordinate(0.0, None, 0, [half], L, 1.0, 0.0, 0.5, 5.0, yield_floor_m_s=0.3).yield_factor == pytest.approx(0.5)
    slow_side = coordinate(0.0, None, 0, [at_min], L, 1.0, 0.0, 0.5, 5.0, yield_floor_m_s=1.5)
    assert slow_side.nominal_m_s == 1.5 and slow_side.yield_factor == 1.5  # a path point its boat can follow
    free = coordinate(0.0, None, 0, [Neighbour(1, 2.0, 50.0)], L, 1.0, 0.0, 0.5, 5.0, yield_floor_m_s=1.5)
    assert free.nominal_m_s == 1.0  # the team changed nothing (c = 0, y = 1): the law's own rate, as alone
    # the consensus slows it (c < 0) or speeds it (c > 0) into the band its boat cannot follow: the floor
    slowed = coordinate(0.0, None, 0, [Neighbour(1, 1.0, 50.0), Neighbour(2, -60.0, 50.0)], L, 1.0, 0.5, 0.5, 5.0,
                        yield_floor_m_s=1.2)  # fmt: skip
    assert slowed.correction_m_s < 0.0 and slowed.nominal_m_s == pytest.approx(1.2)
    sped = coordinate(0.0, None, 0, [Neighbour(1, 60.0, 50.0), Neighbour(2, -1.0, 50.0)], L, 1.0, 0.5, 0.5, 5.0,
                      yield_floor_m_s=1.6)  # fmt: skip
    assert sped.correction_m_s == 0.5 and sped.nominal_m_s == pytest.approx(1.6)
    # what (P-1') keeps gamma_dot above: the floor wherever the team changed the rate, nothing where it left it alone
    assert (slowed.least_rate_m_s, sped.least_rate_m_s, c.least_rate_m_s) == (1.2, 1.6, 0.6)
    assert free.least_rate_m_s == -math.inf
    assert coordinate(0.0, None, 0, [Neighbour(1, 2.0, 50.0)], L, 1.0, 0.0, 0.5, 5.0).least_rate_m_s == -math.inf


def test_steerage_rate_is_where_the_path_point_moves_ahead_at_the_steerage_speed():
    """Path point velocity v_f + T gamma_dot; its speed along T is v_s at (v_s - T.v_f/|T|)/|T| (closed form)."""
    east = np.array([0.0, 1.0])
    assert steerage_rate_m_s(east, np.array([0.0, -1.0]), 0.5) == pytest.approx(1.5)  # the frame carries it back at 1 m/s
    assert steerage_rate_m_s(east, np.array([0.0, 1.0]), 0.5) == pytest.approx(-0.5)  # ... or ahead: it may stop
    assert steerage_rate_m_s(east, np.array([3.0, 0.0]), 0.5) == pytest.approx(0.5)  # across the tangent: no help
    assert steerage_rate_m_s(2.0 * east, np.array([0.0, -1.0]), 0.5) == pytest.approx(0.75)  # |T| = 2: half the rate
    assert steerage_rate_m_s(np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.5) == -math.inf
    for g in (1.5, 0.75):  # the path point's speed along T at that rate is v_s
        t = east * (2.0 if g == 0.75 else 1.0)
        v = np.array([0.0, -1.0]) + t * g
        assert float(np.dot(v, t) / np.linalg.norm(t)) == pytest.approx(0.5)


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-1e4, 1e4),
    st.lists(st.tuples(st.floats(-1e4, 1e4), st.floats(0.0, 50.0)), min_size=1, max_size=6),
    st.floats(0.0, 5.0),
    st.floats(0.0, 0.99),
    st.one_of(st.just(-math.inf), st.floats(-3.0, 3.0)),
)
def test_the_nominal_rate_is_finite_bounded_and_never_negative(gamma, others, gain, c_max, floor):
    gd = 1.0
    nb = [Neighbour(j + 1, g, d) for j, (g, d) in enumerate(others)]
    c = coordinate(gamma, None, 0, nb, L, gd, gain, c_max, 5.0, yield_floor_m_s=floor)
    assert math.isfinite(c.nominal_m_s) and abs(c.correction_m_s) <= c_max + 1e-12
    assert 0.0 <= c.nominal_m_s <= max(gd + c_max, floor) + 1e-12
    free = gd + c.correction_m_s
    assert c.nominal_m_s == pytest.approx(free) or c.nominal_m_s >= floor - 1e-12  # (T-4')
    assert -L / 2 - 1e-9 <= c.spacing_error_m <= L / 2 + 1e-9


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(0.0, L, exclude_max=True), min_size=2, max_size=6, unique=True))
def test_gap_consensus_spreads_a_team_without_reordering_it(start):
    """Integrating (T-1)-(T-3) (g_err = 0, all-to-all): gaps converge to L / N and the order never changes."""
    s = sorted(start)
    assume(min((b - a) % L for a, b in zip(s, s[1:] + s[:1])) > 1.0)  # boats are metres apart, not on top of each other
    gammas = list(start)
    order = sorted(range(len(gammas)), key=lambda i: gammas[i])
    h = 0.1
    for _ in range(4000):
        rates = []
        for i, g in enumerate(gammas):
            nb = [far(j, x) for j, x in enumerate(gammas) if j != i]
            rates.append(coordinate(g, None, i, nb, L, 1.0, 0.5, 0.5, 0.0).nominal_m_s)
        gammas = [g + r * h for g, r in zip(gammas, rates)]
    arcs = sorted((g % L, i) for i, g in enumerate(gammas))
    n = len(gammas)
    gaps = [(arcs[(k + 1) % n][0] - arcs[k][0]) % L for k in range(n)]
    assert max(abs(x - L / n) for x in gaps) < 0.05
    # the cyclic order is the starting one
    now = [i for _, i in arcs]
    k = now.index(order[0])
    assert now[k:] + now[:k] == order


@pytest.mark.parametrize("along_m_s, expected", [(-1.0, 1.5), (1.0, -0.5), (0.0, 0.5)])
def test_a_rudder_member_takes_its_floor_from_the_target_frames_velocity_at_its_path_point(along_m_s, expected):
    """Guidance's (T-4') input: a target frame moving along the path point's tangent at ``along_m_s``, not rotating."""
    g = Guidance(config_from_dict({"vehicle": {"steering": "rudder", "steerage_speed_m_s": 0.5}}))
    t = g.path.tangent(g.controller.gamma)
    target = TargetState(np.zeros(2), np.eye(2), along_m_s * t / np.linalg.norm(t), 0.0)
    assert g._yield_floor_m_s(target) == pytest.approx(expected / np.linalg.norm(t))
    g.set_steering("holonomic")  # can stop: no floor
    assert g._yield_floor_m_s(target) == -math.inf
