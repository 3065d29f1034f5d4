"""The approach rules of control/approach.py: (J-1) the feasible path rate, (J-2) the join point."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.control.approach import RateRule, feasible_rate, join_cost_m, join_gamma, least_violation_rate
from rmpf_link.control.planar import FastState, planar_law, planar_step, to_step_output
from rmpf_link.control.planar_ops import path_evaluator
from rmpf_link.control.step import initial_state, mpf_step
from rmpf_link.model.geometry import rot2
from rmpf_link.model.paths import Circle, Line, nearest_gamma
from rmpf_link.model.poses import TargetState, VehiclePose
from tests.unit.test_fast_planar import PATHS, assert_same, params_for, step_input


def violation(alpha: np.ndarray, beta: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.sum(np.maximum(0.0, alpha[:, None] + beta[:, None] * np.atleast_1d(x)[None, :]) ** 2, axis=0)


rows = st.lists(st.tuples(st.floats(-3.0, 3.0), st.sampled_from([0.0, 1.0]) | st.floats(-2.0, 2.0)), min_size=1, max_size=6)


@settings(max_examples=300, deadline=None)
@given(rows=rows, x0=st.floats(-5.0, 5.0))
def test_least_violation_is_the_minimum_on_the_interval(rows: list[tuple[float, float]], x0: float) -> None:
    alpha, beta = (np.array(c) for c in zip(*rows))
    lo, hi = -3.0, 5.0
    x = least_violation_rate(alpha.tolist(), beta.tolist(), x0, lo, hi)
    assert lo <= x <= hi
    grid = np.linspace(lo, hi, 8001)
    assert violation(alpha, beta, x)[0] <= violation(alpha, beta, grid).min() + 1e-9


def test_least_violation_closed_forms() -> None:
    # every row holds on [1, 2]: x0 is projected onto it
    assert least_violation_rate([1.0, -2.0], [-1.0, 1.0], 3.0, -10.0, 10.0) == 2.0
    assert least_violation_rate([1.0, -2.0], [-1.0, 1.0], 0.5, -10.0, 10.0) == 1.0
    assert least_violation_rate([1.0, -2.0], [-1.0, 1.0], 1.5, -10.0, 10.0) == 1.5
    # x >= 1 and x <= -1 cannot both hold: V = (1 - x)^2 + (x + 1)^2 is least at 0
    assert least_violation_rate([1.0, 1.0], [-1.0, 1.0], 3.0, -10.0, 10.0) == pytest.approx(0.0, abs=1e-15)
    # x >= 1 and 2x <= -2: V = (1 - x)^2 + (2x + 2)^2 is least at x = -3/5; the bounds clip it
    assert least_violation_rate([1.0, 2.0], [-1.0, 2.0], 0.0, -10.0, 10.0) == pytest.approx(-0.6, abs=1e-15)
    assert least_violation_rate([1.0, 2.0], [-1.0, 2.0], 0.0, 0.0, 10.0) == 0.0


LIMITS = dict(u_min=(0.0, -0.6), u_max=(2.5, 0.6), lever_m=1.0, nominal_m_s=1.0, g_bound_m_s=4.0)


def test_feasible_rate_closed_forms() -> None:
    pivot, rudder = RateRule(0.0), RateRule(1.0 / 0.6)
    # feasible at gamma_dot_0: the law's own rate
    assert feasible_rate(pivot, (1.0, 0.3), (0.5, 0.5), gamma_dot_0=1.2, **LIMITS) == 1.2
    # the yaw rate 0.9 > 0.6, du/dgamma_dot = (0, 0.5): the nearest feasible rate is 0.6 lower
    assert feasible_rate(pivot, (1.0, 0.9), (0.0, 0.5), gamma_dot_0=1.2, **LIMITS) == pytest.approx(0.6, abs=1e-12)
    # half way up the engage ramp the limits are halved: w <= 0.3 is 1.2 lower
    assert feasible_rate(RateRule(0.0, 0.5), (1.0, 0.9), (0.0, 0.5), gamma_dot_0=1.2, **LIMITS) == pytest.approx(0.0, abs=1e-12)
    # the bound |gamma_dot - nominal| <= G holds
    limits = dict(LIMITS, g_bound_m_s=0.1)
    assert feasible_rate(pivot, (1.0, 0.9), (0.0, 0.5), gamma_dot_0=1.0, **limits) == pytest.approx(0.9, abs=1e-12)
    # the turning circle: |w| <= v / r_min = 0.12 at v = 0.2 (slope (0, 1)): 0.18 lower
    assert feasible_rate(pivot, (0.2, 0.3), (0.0, 1.0), gamma_dot_0=1.0, **LIMITS) == 1.0
    assert feasible_rate(rudder, (0.2, 0.3), (0.0, 1.0), gamma_dot_0=1.0, **LIMITS) == pytest.approx(0.82, abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(
    u=st.tuples(st.floats(-3.0, 5.0), st.floats(-2.0, 2.0)),
    slope=st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0)),
    g0=st.floats(-4.0, 6.0),
    scale=st.floats(0.0, 1.0),
    r_min=st.sampled_from([0.0, 1.0 / 0.6]),
)
def test_feasible_rate_bounded_and_feasible_where_possible(u: tuple, slope: tuple, g0: float, scale: float, r_min: float) -> None:
    """The effective g_err stays within G (the proof's premise); a feasible rate, where one exists, gives a command
    within the (ramped) limits and the turning circle; the law's own rate is kept where it is feasible."""
    nominal, g_bound = 1.0, 4.0
    g0 = min(max(g0, nominal - g_bound), nominal + g_bound)  # the law's own rate is within the bound
    rate = feasible_rate(RateRule(r_min, scale), u, slope, (0.0, -0.6), (2.5, 0.6), 1.0, g0, nominal, g_bound)
    assert abs(rate - nominal) <= g_bound + 1e-12

    def feasible(x: np.ndarray, tol: float = 0.0) -> np.ndarray:
        v, w = u[0] + slope[0] * (x - g0), u[1] + slope[1] * (x - g0)
        return (v >= -tol) & (v <= scale * 2.5 + tol) & (np.abs(w) <= scale * 0.6 + tol) & (np.abs(w) * r_min <= v + tol)

    if feasible(np.array([g0]))[0]:
        assert rate == g0
    if feasible(np.linspace(nominal - g_bound, nominal + g_bound, 4001)).any():
        assert feasible(np.array([rate]), 1e-9)[0]


@settings(max_examples=150, deadline=None)
@given(
    law=st.sampled_from(["nominal", "fosm", "fosm_do"]),
    path=st.sampled_from(sorted(PATHS)),
    g_err=st.sampled_from(["sat", "smooth_dead_zone"]),
    x=step_input,
    scale=st.floats(0.0, 1.0),
    r_min=st.sampled_from([0.0, 1.0 / 0.6]),
)
def test_kernel_and_mpf_step_apply_the_same_rule(law: str, path: str, g_err: str, x: tuple, scale: float, r_min: float) -> None:
    """(J-1) in the planar kernel and in ``mpf_step`` give the same numbers (1e-12), and u_raw is affine in gamma_dot."""
    vn, ve, psi, tn, te, tpsi, tvn, tve, tw, dt, _ = x
    params, p = params_for(law, g_err), PATHS[path]
    pose = VehiclePose(np.array([vn, ve]), rot2(psi))
    target = TargetState(np.array([tn, te]), rot2(tpsi), np.array([tvn, tve]), tw)
    rule = RateRule(r_min, scale)
    _, ref = mpf_step(params, p, initial_state(3.0), pose, target, dt, None, 4.0, rule)
    c, sn, tc, ts = math.cos(psi), math.sin(psi), math.cos(tpsi), math.sin(tpsi)
    _, o = planar_step(planar_law(params), path_evaluator(p), FastState(3.0), vn, ve, c, sn, tn, te, tc, ts, tvn, tve, tw, dt,
                       k_eta=4.0, rate_rule=rule)  # fmt: skip
    assert_same(ref, to_step_output(o))
    # the command is (8)'s at the rule's gamma_dot (the nominal rate shifted by what the rule added)
    _, base = mpf_step(params, p, initial_state(3.0), pose, target, dt, None, 4.0)
    _, plain = mpf_step(params, p, initial_state(3.0), pose, target, dt, ref.gamma_dot - base.g_err, 4.0)
    assert plain.gamma_dot == pytest.approx(ref.gamma_dot, abs=1e-9)
    np.testing.assert_allclose(plain.u_raw, ref.u_raw, rtol=1e-9, atol=1e-9)


def _target_at_rest() -> TargetState:
    return TargetState(np.zeros(2), rot2(0.0), np.zeros(2), 0.0)


def test_join_cost_closed_form() -> None:
    """J = distance + ||p_d'|| angle / w_max: on a line along x at gamma_dot_d 1 m/s, a nose heading -x pays pi / w_max."""
    line, t = Line((0.0, 0.0), (1.0, 0.0)), _target_at_rest()
    nose = np.array([0.0, 3.0])
    assert join_cost_m(line, 4.0, nose, np.array([1.0, 0.0]), t, 1.0, 0.6) == pytest.approx(5.0, abs=1e-12)
    assert join_cost_m(line, 4.0, nose, np.array([-1.0, 0.0]), t, 1.0, 0.6) == pytest.approx(5.0 + math.pi / 0.6, abs=1e-12)
    assert join_cost_m(line, 4.0, nose, np.array([0.0, 1.0]), t, 2.0, 0.5) == pytest.approx(5.0 + 2.0 * math.pi, abs=1e-12)


def test_join_gamma_is_the_least_cost() -> None:
    """The join point costs no more than the nearest one and is the least J on the grid; heading along: the nearest."""
    circle, t = Circle(5.0), _target_at_rest()
    nose = np.array([8.0, 0.0])  # 3 m outside the circle, on its gamma = 0 radius
    near = nearest_gamma(circle, nose)
    along = circle.tangent(near)
    assert join_gamma(circle, nose, along, t, 1.0, 0.6) == pytest.approx(near, abs=1e-9)
    against = -along
    g = join_gamma(circle, nose, against, t, 1.0, 0.6)
    cost = lambda x: join_cost_m(circle, x, nose, against, t, 1.0, 0.6)  # noqa: E731
    assert cost(g) < cost(near)
    assert cost(g) <= min(cost(x) for x in np.linspace(near - 30.0, near + 30.0, 601)) + 0.05
