"""Target trajectories against closed form: exact loiter, line, vector-field convergence, segments."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rmpf_link.config import ConfigError, TargetSimConfig, config_from_dict
from rmpf_link.model.geometry import wrap_angle_rad
from sim.trajectories import trajectory_from_config
from sim.trajectories.closed_form import (
    ExactLoiter,
    Segment,
    SegmentTrajectory,
    WithDepth,
    figure_eight,
    sharp_turns,
    stop_and_go,
    straight,
)
from sim.trajectories.steered import vector_field_loiter

R = 60.0


def _pos(s):
    return np.array(s.pos_ned_m)


def _assert_derivatives(traj, t, h=1e-4, atol=1e-5):
    """Velocity = d pos / dt, yaw rate = d heading / dt, heading = course while moving."""
    a, b, s = traj.at(t - h), traj.at(t + h), traj.at(t)
    assert np.allclose((_pos(b) - _pos(a)) / (2 * h), s.vel_ned_m_s, atol=atol)
    assert wrap_angle_rad(b.heading_rad - a.heading_rad) / (2 * h) == pytest.approx(s.yaw_rate_rad_s, abs=atol)
    if math.hypot(*s.vel_ned_m_s[:2]) > 1e-6:
        course = math.atan2(s.vel_ned_m_s[1], s.vel_ned_m_s[0])
        assert abs(wrap_angle_rad(course - s.heading_rad)) < 1e-9


# ----------------------------------------------------------------------------- the paper's loiter


def test_exact_loiter_is_the_paper_circle():
    loiter = ExactLoiter()
    s0 = loiter.at(0.0)
    assert s0.pos_ned_m == pytest.approx((60.0, 0.0, 0.0))
    assert s0.heading_rad == pytest.approx(-math.pi / 2)  # heading west
    assert s0.vel_ned_m_s == pytest.approx((0.0, -1.0, 0.0), abs=1e-15)
    assert s0.yaw_rate_rad_s == pytest.approx(-1.0 / 60.0)
    quarter = loiter.at(0.5 * math.pi * R)  # counter-clockwise seen from above: north -> west
    assert quarter.pos_ned_m == pytest.approx((0.0, -60.0, 0.0), abs=1e-9)
    assert quarter.heading_rad == pytest.approx(-math.pi)
    full = loiter.at(2 * math.pi * R)
    assert full.pos_ned_m == pytest.approx(s0.pos_ned_m, abs=1e-9)


@given(t=st.floats(0.0, 5000.0))
@settings(max_examples=60, deadline=None)
def test_exact_loiter_closed_form(t):
    loiter = ExactLoiter()
    s = loiter.at(t)
    phi = -t / R
    assert s.pos_ned_m == pytest.approx((R * math.cos(phi), R * math.sin(phi), 0.0), abs=1e-9)
    assert math.hypot(*s.vel_ned_m_s) == pytest.approx(1.0)
    _assert_derivatives(loiter, t + 1e-3)


def test_exact_loiter_clockwise_and_offset():
    loiter = ExactLoiter((10.0, -5.0), 20.0, 2.0, "cw")
    s = loiter.at(0.5 * math.pi * 20.0 / 2.0)
    assert s.pos_ned_m == pytest.approx((10.0, 15.0, 0.0), abs=1e-9)  # clockwise: north -> east
    assert s.yaw_rate_rad_s == pytest.approx(0.1)


def test_vector_field_loiter_started_on_the_circle_stays_on_it():
    steered = vector_field_loiter((0.0, 0.0), R, 1.0, "ccw", (R, 0.0), -math.pi / 2)
    exact = ExactLoiter()
    for t in (0.0, 1.0, 33.3, 300.0, 900.0):
        assert np.allclose(_pos(steered.at(t)), _pos(exact.at(t)), atol=1e-6)
        assert steered.at(t).heading_rad == pytest.approx(exact.at(t).heading_rad, abs=1e-7)


@pytest.mark.parametrize(
    "start, heading",
    [((150.0, 0.0), 0.0), ((5.0, 3.0), 1.0), ((-40.0, 90.0), math.pi), ((0.0, -200.0), -math.pi / 2)],
)
def test_vector_field_loiter_converges_onto_and_holds_the_circle(start, heading):
    traj = vector_field_loiter((0.0, 0.0), R, 1.0, "ccw", start, heading)
    for t in np.arange(500.0, 900.0, 25.0):
        s = traj.at(float(t))
        n, e, _ = s.pos_ned_m
        assert math.hypot(n, e) == pytest.approx(R, abs=0.01)
        tangent = math.atan2(e, n) - math.pi / 2  # counter-clockwise seen from above
        assert abs(wrap_angle_rad(s.heading_rad - tangent)) < 1e-3
        assert s.yaw_rate_rad_s == pytest.approx(-1.0 / R, abs=1e-4)
    assert abs(traj.at(0.0).yaw_rate_rad_s) <= 0.3 + 1e-12  # the turn-rate limit holds
    _assert_derivatives(traj, 123.456, atol=1e-4)


def test_steered_queries_in_any_order_agree():
    times = [200.0, 50.0, 199.97, 200.02, 10.0, 333.3, 333.0]  # backwards: from the checkpoint before
    a = vector_field_loiter((0.0, 0.0), R, 1.0, "ccw", (150.0, 0.0), 0.0)
    b = vector_field_loiter((0.0, 0.0), R, 1.0, "ccw", (150.0, 0.0), 0.0)
    out_of_order = {t: a.at(t) for t in times}
    assert all(b.at(t) == out_of_order[t] for t in sorted(times))


# ----------------------------------------------------------------------------- segments


@given(t=st.floats(0.0, 1e4), psi=st.floats(-math.pi, math.pi), v=st.floats(0.0, 5.0))
@settings(max_examples=60, deadline=None)
def test_straight_line_closed_form(t, psi, v):
    s = straight((3.0, -4.0), psi, v).at(t)
    assert s.pos_ned_m == pytest.approx((3.0 + v * t * math.cos(psi), -4.0 + v * t * math.sin(psi), 0.0), abs=1e-6)
    assert s.yaw_rate_rad_s == 0.0


def test_figure_eight_closes_through_its_start():
    traj = figure_eight((0.0, 0.0), 0.0, 1.0, 30.0, "ccw")
    lobe = 2 * math.pi * 30.0
    for t in (lobe, 2 * lobe, 7 * lobe):
        assert traj.at(t).pos_ned_m == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)
        assert traj.at(t).heading_rad == pytest.approx(0.0, abs=1e-9)
    assert traj.at(0.5 * lobe).pos_ned_m == pytest.approx((0.0, -60.0, 0.0), abs=1e-9)  # ccw lobe west
    assert traj.at(1.5 * lobe).pos_ned_m == pytest.approx((0.0, 60.0, 0.0), abs=1e-9)  # cw lobe east
    assert traj.at(0.1).yaw_rate_rad_s == pytest.approx(-1 / 30.0)
    assert traj.at(lobe + 0.1).yaw_rate_rad_s == pytest.approx(1 / 30.0)


def test_sharp_turns_fly_a_closed_square():
    traj = sharp_turns((0.0, 0.0), 0.0, 1.0, 60.0, math.pi / 2, 0.3, "cw")
    cycle = 4 * (60.0 + (math.pi / 2) / 0.3)
    assert traj.at(cycle).pos_ned_m == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    assert traj.at(cycle).heading_rad == pytest.approx(0.0, abs=1e-9)
    assert traj.at(60.0 + 0.1).yaw_rate_rad_s == pytest.approx(0.3)  # turning right
    assert traj.at(60.0 + math.pi / 2 / 0.3).heading_rad == pytest.approx(math.pi / 2)


def test_stop_and_go_speed_profile_and_distance():
    v, a, go, stop = 1.0, 0.1, 60.0, 30.0
    traj = stop_and_go((0.0, 0.0), math.pi / 2, v, go, stop, a)
    ramp = v / a
    speed = lambda t: math.hypot(*traj.at(t).vel_ned_m_s)  # noqa: E731
    assert speed(0.0) == 0.0
    assert speed(ramp / 2) == pytest.approx(v / 2)
    assert speed(ramp + go / 2) == pytest.approx(v)
    assert speed(2 * ramp + go + stop / 2) == pytest.approx(0.0, abs=1e-12)
    cycle = 2 * ramp + go + stop
    per_cycle_m = v * go + v * v / a
    assert traj.at(3 * cycle).pos_ned_m == pytest.approx((0.0, 3 * per_cycle_m, 0.0), abs=1e-6)


@pytest.mark.parametrize(
    "traj",
    [
        figure_eight((1.0, 2.0), 0.3, 1.5, 25.0, "cw"),
        sharp_turns((0.0, 0.0), -1.0, 2.0, 10.0, 2 * math.pi / 3, 0.5, "ccw"),
        stop_and_go((0.0, 0.0), 0.0, 1.0, 5.0, 3.0, 0.5),
    ],
    ids=["figure_eight", "sharp_turns", "stop_and_go"],
)
@given(t=st.floats(0.01, 2000.0))
@settings(max_examples=40, deadline=None)
def test_segment_trajectories_are_continuous_and_consistent(traj, t):
    h = 1e-6
    assert np.allclose(_pos(traj.at(t - h)), _pos(traj.at(t + h)), atol=1e-4)  # no jumps at boundaries
    # a central difference across a boundary where the yaw rate steps measures the mean of the two rates
    assume(traj.at(t - 1e-7).yaw_rate_rad_s == traj.at(t + 1e-7).yaw_rate_rad_s)
    _assert_derivatives(traj, t, h=1e-7, atol=1e-3)


def test_segment_validation():
    with pytest.raises(ValueError):
        Segment(1.0, yaw_rate_rad_s=0.1, accel_m_s2=0.1)
    with pytest.raises(ValueError):
        SegmentTrajectory((0.0, 0.0), 0.0, 1.0, [])
    with pytest.raises(ValueError):
        straight((0.0, 0.0), 0.0, 1.0).at(-1.0)


# ----------------------------------------------------------------------------- waypoints, depth, config


def test_waypoints_visited_in_order_then_stop():
    wps = [[100.0, 0.0], [100.0, 100.0], [0.0, 100.0]]
    cfg = TargetSimConfig(trajectory="waypoints", waypoints_ned_m=wps, waypoints_loop=False, speed_m_s=2.0, yaw_rate_max_rad_s=0.5)
    traj = trajectory_from_config(cfg)
    ts = np.arange(0.0, 400.0, 0.5)
    pos = np.array([traj.at(float(t)).pos_ned_m[:2] for t in ts])
    first_visit = [int(np.argmax(np.hypot(*(pos - w).T) <= cfg.waypoint_acceptance_m)) for w in np.array(wps)]
    assert all(np.hypot(*(pos[i] - w)) <= cfg.waypoint_acceptance_m for i, w in zip(first_visit, np.array(wps)))
    assert first_visit == sorted(first_visit) and first_visit[0] > 0
    end = traj.at(400.0)
    assert math.hypot(end.pos_ned_m[0] - 0.0, end.pos_ned_m[1] - 100.0) <= cfg.waypoint_acceptance_m
    assert end.vel_ned_m_s == (0.0, 0.0, 0.0) and end.yaw_rate_rad_s == 0.0


def test_depth_profile_closed_form():
    traj = WithDepth(straight((0.0, 0.0), 0.0, 1.0), depth_m=10.0, amplitude_m=2.0, period_s=40.0)
    s = traj.at(10.0)
    assert s.pos_ned_m == pytest.approx((10.0, 0.0, 12.0))
    assert s.vel_ned_m_s[2] == pytest.approx(0.0, abs=1e-12)
    assert traj.at(0.0).vel_ned_m_s[2] == pytest.approx(2.0 * 2 * math.pi / 40.0)
    _assert_derivatives(traj, 7.0)


def test_config_defaults_give_the_paper_loiter():
    s = trajectory_from_config(TargetSimConfig()).at(0.0)
    assert s.pos_ned_m == pytest.approx((60.0, 0.0, 0.0))
    assert s.heading_rad == pytest.approx(-math.pi / 2)
    exact = trajectory_from_config(TargetSimConfig(trajectory="loiter_exact"))
    assert isinstance(exact, ExactLoiter)


@pytest.mark.parametrize(
    "kind", ["loiter", "loiter_exact", "straight", "figure_eight", "sharp_turns", "stop_and_go", "waypoints"]
)
def test_every_kind_from_config_in_3d(kind):
    cfg = TargetSimConfig(trajectory=kind, dimensions=3, depth_m=5.0, waypoints_ned_m=[[50.0, 50.0], [-50.0, 0.0]])
    s = trajectory_from_config(cfg).at(30.0)
    assert s.pos_ned_m[2] == pytest.approx(5.0)
    assert all(math.isfinite(v) for v in (*s.pos_ned_m, s.heading_rad, *s.vel_ned_m_s, s.yaw_rate_rad_s))


@pytest.mark.parametrize(
    "section, key",
    [
        ({"trajectory": "waypoints"}, "target_sim.waypoints_ned_m"),
        ({"depth_m": 3.0}, "target_sim.depth_m"),
        ({"loiter_radius_m": 2.0}, "target_sim.loiter_radius_m"),
        ({"trajectory": "loiter_exact", "start_pos_ned_m": [0.0, 0.0]}, "target_sim.start_pos_ned_m"),
        ({"waypoints_ned_m": [[1.0, 2.0, 3.0]]}, "target_sim.waypoints_ned_m[0]"),
        ({"dimensions": 4}, "target_sim.dimensions"),
    ],
)
def test_bad_target_sim_config_names_the_key(section, key):
    with pytest.raises(ConfigError) as err:
        config_from_dict({"target_sim": section}, source="t.yaml")
    assert err.value.key == key and "t.yaml" in str(err.value)
