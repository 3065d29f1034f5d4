"""The separation filter (T-7)-(T-11) of docs/team.md, "Separation": closed forms, the QP, and the guarantee as a property
(two vehicles with lagging speed and turn-rate loops, each filtering what it wants against the other)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.control import separation as S
from rmpf_link.control.actuation import ActuationParams

BOAT = ActuationParams("rudder", 1.0, 0.3, 0.6, 2.5, 0.6)  # the demo's boat: v_full 1 m/s, 0.6 m/s least speed, 0.6 rad/s
PIVOT = ActuationParams("pivot", 1.0, 0.3, 0.0, 2.0, 0.8)
D_MIN = 2.0


def obstacle(c: np.ndarray, q: np.ndarray, margin_m: float = 0.0) -> S.Obstacle:
    """A neighbour standing still: its braked circle is its circle."""
    return S.Obstacle(c, q, margin_m, c, q)


def params(p: ActuationParams = BOAT, side: int = 1, fully_actuated: bool = False, margin_m: float = 0.5) -> S.SeparationParams:
    return S.SeparationParams(p, side, S.escape_radius_m(p, fully_actuated), D_MIN, margin_m, 1.0, fully_actuated)


def test_escape_circle_closed_forms():
    assert S.escape_side("ccw") == 1 and S.escape_side("cw") == -1
    assert S.least_speed_m_s(BOAT) == 0.6 and S.least_speed_m_s(PIVOT) == 0.0
    assert S.escape_radius_m(BOAT) == pytest.approx(1.0 / 0.6)  # v_full / w_max: the tightest turn at any v <= v_full
    assert S.escape_radius_m(PIVOT) == 0.0  # it may stop: its own centre
    assert S.escape_radius_m(BOAT, fully_actuated=True) == 0.0
    np.testing.assert_allclose(S.offset_ned_m(1, 2.0, 0.0), [0.0, 2.0], atol=1e-12)  # heading north: starboard is east
    np.testing.assert_allclose(S.offset_ned_m(-1, 2.0, 0.5 * math.pi), [2.0, 0.0], atol=1e-12)  # east, port: north
    p = params()
    v, w = S.escape_command(p, 0.1)
    assert (v, w) == pytest.approx((0.6, 0.6 * 0.6))  # the tightest turn to starboard at the least speed
    assert v - p.side * p.radius_m * w == pytest.approx(0.0)  # (T-8): the centre stands still in the water
    assert p.escape_rate_rad_s == pytest.approx(w)
    assert list(S.escape_command(params(PIVOT), 0.3)) == [0.0, 0.3]  # rho = 0: stop


def test_braked_centre_and_offset():
    c, q = np.array([1.0, 2.0]), np.array([0.0, 1.5])
    c0, q0 = S.braked(0.0, c, np.array([3.0, 4.0]), q, 0.7, 0.2)
    np.testing.assert_allclose(c0, c) and np.testing.assert_allclose(q0, q)
    c1, q1 = S.braked(2.0, c, np.array([0.5, 0.0]), q, 0.2 + 0.25 * math.pi, 0.2)  # turned a quarter turn over the escape
    np.testing.assert_allclose(c1, [2.0, 2.0])
    np.testing.assert_allclose(q1, [-1.5, 0.0], atol=1e-12)
    assert np.linalg.norm(q1) == pytest.approx(1.5)


def test_a_stale_report_is_taken_where_it_is_nearest():
    own = np.array([0.0, 0.0])
    c, v = S.stale_centre(own, np.array([5.0, 0.0]), np.array([10.0, 0.0]), np.array([1.0, 0.0]))  # moving away
    np.testing.assert_allclose(c, [5.0, 0.0]) and np.testing.assert_allclose(v, [0.0, 0.0])
    c, v = S.stale_centre(own, np.array([10.0, 0.0]), np.array([5.0, 0.0]), np.array([-1.0, 0.0]))  # closing: as reported
    np.testing.assert_allclose(c, [5.0, 0.0]) and np.testing.assert_allclose(v, [-1.0, 0.0])


def test_barrier_of_two_members_in_step_and_of_different_vehicles():
    p = params()
    q = S.offset_ned_m(1, p.radius_m, 0.0)
    same = obstacle(np.array([6.0, 0.0]), q.copy())
    a, b, h = S.barriers(p, np.zeros(2), q, [same], 0.0)
    np.testing.assert_allclose(a, [[1.0, 0.0]])
    assert h[0] == pytest.approx(6.0 - D_MIN - 0.5)  # in step with the same phase: phi = 0
    other = obstacle(np.array([6.0, 0.0]), np.array([0.0, 0.5]), 0.3)
    _, b2, h2 = S.barriers(p, np.zeros(2), q, [other], 0.0)
    assert h2[0] == pytest.approx(6.0 - (p.radius_m + 0.5) - D_MIN - 0.5 - 0.3) and not b2.any()  # phi = rho_i + rho_j


def test_no_neighbour_or_a_far_one_leaves_the_command_alone():
    p = params()
    cmd = np.array([1.2, -0.3])
    assert S.filter_planar(p, np.zeros(2), 0.0, (1.2, -0.3), cmd, np.zeros(2), []).acted is False
    far = obstacle(np.array([60.0, 0.0]), S.offset_ned_m(1, p.radius_m, 0.0))
    f = S.filter_planar(p, np.zeros(2), 0.0, (1.2, -0.3), cmd, np.zeros(2), [far])
    assert not f.acted and list(f.command) == list(cmd)


def test_head_on_the_filter_turns_to_the_escape_side_within_the_limits():
    p = params()
    ahead = obstacle(np.array([4.0, 0.0]) + S.offset_ned_m(1, p.radius_m, math.pi), S.offset_ned_m(1, p.radius_m, math.pi))
    f = S.filter_planar(p, np.zeros(2), 0.0, (1.5, 0.0), np.array([1.5, 0.0]), np.zeros(2), [ahead])
    v, w = f.command
    assert f.acted and w > 0.0 and S.least_speed_m_s(BOAT) - 1e-9 <= v < 1.5
    assert abs(w) <= BOAT.yaw_rate_max_rad_s * min(1.0, v / BOAT.full_authority_speed_m_s) + 1e-9


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-5, 5)), min_size=1, max_size=6),
    st.tuples(st.floats(-4, 4), st.floats(-4, 4)),
    st.tuples(st.floats(0.2, 3.0), st.floats(0.2, 3.0)),
)
def test_project_is_the_nearest_point_of_the_polygon(rows, wanted, weights):
    """A bounded box plus random half-planes: the result meets them all and no sampled feasible point is nearer."""
    g = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]] + [[r[0], r[1]] for r in rows])
    rhs = np.array([5.0, 5.0, 5.0, 5.0] + [r[2] for r in rows])
    x0, w = np.array(wanted), np.array(weights)
    out = S.project(x0, w, g, rhs)
    grid = np.stack(np.meshgrid(np.linspace(-5, 5, 81), np.linspace(-5, 5, 81)), -1).reshape(-1, 2)
    ok = np.all(grid @ g.T <= rhs + 1e-9 * np.linalg.norm(g, axis=1), axis=1)  # the slack in metres, for any row's scale
    if out is None:
        assert not ok.any()
        return
    assert np.all(g @ out <= rhs + 1e-6 * (1.0 + np.abs(rhs)))
    cost = lambda x: np.sum((w * (x - x0)) ** 2, axis=-1)  # noqa: E731
    if ok.any():
        assert cost(out) <= np.min(cost(grid[ok])) + 1e-6


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-math.pi, math.pi), st.tuples(st.floats(0.6, 2.5), st.floats(-0.6, 0.6)),
    st.lists(st.tuples(st.floats(-8, 8), st.floats(-8, 8), st.floats(-math.pi, math.pi)), min_size=1, max_size=5),
    st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)),
)
def test_the_filtered_command_is_one_the_vehicle_can_act_on(psi, wanted, others, current):
    """Given a command the vehicle can act on (the achieved rate w = a(v) r), the filter's is one too."""
    wanted = (wanted[0], wanted[1] * min(1.0, wanted[0]))
    p = params()
    obstacles = [obstacle(np.array([x, y]) + S.offset_ned_m(1, p.radius_m, h), S.offset_ned_m(1, p.radius_m, h))
                 for x, y, h in others]  # fmt: skip
    f = S.filter_planar(p, np.zeros(2), psi, wanted, np.array(wanted), np.array(current), obstacles)
    v, w = f.command
    assert 0.6 - 1e-9 <= v <= 2.5 + 1e-9
    assert abs(w) <= 0.6 * min(1.0, v) + 1e-9


# ---------------------------------------------------------------- the guarantee, closed loop
DT_S = 0.1  # the daemon's tick
SUB = 10


def _fly_two(p: S.SeparationParams, starts: list[tuple[float, float, float]], goals: list[np.ndarray], duration_s: float) -> float:
    """Two rudder boats (speed and turn rate follow the command with the lag tau, the turn rate within w_max a(v)), each
    steering for its goal point and filtering that against the other's braked escape circle (perfect reports, still
    water); the least distance between them."""
    a = p.actuation
    x = [np.array([n, e, h, a.least_way_on_m_s, 0.0]) for n, e, h in starts]
    least = math.inf
    for _ in range(int(duration_s / DT_S)):
        circles = []
        for s in x:
            e = np.array([math.cos(s[2]), math.sin(s[2])])
            q = S.offset_ned_m(p.side, p.radius_m, s[2])
            c_b, q_b = S.braked(p.lag_s, s[:2] + q, (s[3] - p.side * p.radius_m * s[4]) * e, q, s[4], p.escape_rate_rad_s)
            circles.append(S.Obstacle(c_b, q_b, 0.0, s[:2] + q, q))
        cmds = []
        for i, s in enumerate(x):
            bearing = math.atan2(*(goals[i] - s[:2])[::-1])
            w_want = float(np.clip(1.5 * math.remainder(bearing - s[2], 2 * math.pi), -0.6, 0.6))
            f = S.filter_planar(p, s[:2], float(s[2]), (float(s[3]), float(s[4])), np.array([1.5, w_want]), np.zeros(2),
                                [circles[1 - i]])  # fmt: skip
            cmds.append(f.command)
        for _ in range(SUB):
            h = DT_S / SUB
            for s, (vc, wc) in zip(x, cmds):
                s[3] += (vc - s[3]) * h / p.lag_s
                s[4] += (wc - s[4]) * h / p.lag_s
                s[4] = float(np.clip(s[4], -0.6 * min(1.0, s[3]), 0.6 * min(1.0, s[3])))
                s[2] += s[4] * h
                s[0] += s[3] * math.cos(s[2]) * h
                s[1] += s[3] * math.sin(s[2]) * h
            least = min(least, float(np.hypot(*(x[0][:2] - x[1][:2]))))
    return least


def test_head_on_boats_pass_at_the_separation():
    p = params()
    least = _fly_two(p, [(0.0, 0.0, 0.0), (30.0, 0.0, math.pi)], [np.array([40.0, 0.0]), np.array([-10.0, 0.0])], 40.0)
    assert least >= D_MIN


@settings(max_examples=25, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi), st.floats(0.0, 2 * math.pi))
def test_two_boats_that_start_apart_never_come_closer_than_the_separation(h0, h1, bearing, goal_bearing):
    """From any headings, 12 m apart (every barrier positive), each making for a goal through the other: never below d_min."""
    p = params()
    b = np.array([math.cos(bearing), math.sin(bearing)])
    g = 20.0 * np.array([math.cos(goal_bearing), math.sin(goal_bearing)])
    least = _fly_two(p, [(0.0, 0.0, h0), (12.0 * b[0], 12.0 * b[1], h1)], [12.0 * b + g, -g], 40.0)
    assert least >= D_MIN


def test_a_vehicle_flown_by_its_velocity_stops_short_of_a_neighbour_and_keeps_its_vertical():
    """filter_velocity (rho = 0, the escape is to stop): heading at a still neighbour 4 m ahead (h = 1.5 m), the
    velocity toward it is cut to (alpha / 2) h; across it, nothing changes."""
    p = params(fully_actuated=True)
    ahead = obstacle(np.array([4.0, 0.0]), np.zeros(2))
    f = S.filter_velocity(p, np.zeros(3), np.array([2.0, 0.0, 0.3]), np.zeros(2), np.zeros(2), [ahead])
    assert f.acted and f.command[0] == pytest.approx(0.5 * 1.5) and f.command[1] == pytest.approx(0.0, abs=1e-9)
    assert f.command[2] == 0.3 and f.least_barrier_m == pytest.approx(1.5)
    across = S.filter_velocity(p, np.zeros(3), np.array([0.0, 2.0, 0.0]), np.zeros(2), np.zeros(2), [ahead])
    assert not across.acted and list(across.command) == [0.0, 2.0, 0.0]
