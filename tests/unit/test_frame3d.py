"""The 3D law's upright body frame (3D-1) and the heading command (3D-2) of docs/3d.md."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.control import frame3d
from rmpf_link.control.frame3d import HeadingParams, UprightFrame
from rmpf_link.model import laws
from rmpf_link.model.geometry import wrap_angle_rad

angles = st.floats(-math.pi, math.pi)
pitches = st.floats(-1.2, 1.2)
rates = st.floats(-0.6, 0.6)


@settings(max_examples=200, deadline=None)
@given(angles, pitches)
def test_the_frame_is_a_rotation_with_zero_roll(psi, theta):
    r = UprightFrame(psi, theta).rot()
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-12) and np.linalg.det(r) == pytest.approx(1.0)
    roll, pitch, heading = frame3d.frame_angles(r)
    assert roll == pytest.approx(0.0, abs=1e-9)
    assert pitch == pytest.approx(theta, abs=1e-9)
    assert wrap_angle_rad(heading - psi) == pytest.approx(0.0, abs=1e-9)
    # body x: the flight-path angle is up for theta > 0 (NED: z down)
    assert r[2, 0] == pytest.approx(-math.sin(theta))


@settings(max_examples=200, deadline=None)
@given(angles, st.floats(-1.0, 1.0), rates, rates, st.floats(0.0, 2.0), st.floats(0.2, 3.0))
def test_the_controlled_point_moves_as_the_law_commands(psi, theta, w_y, w_z, v_f, e1):
    """d/dt (p + R_v eps) = R_v [v_f, e1 w_z, -e1 w_y] = R_v Delta_eps u_v, for any w_x the law gives: (7)."""
    eps = np.array([e1, 0.0, 0.0])
    f0 = UprightFrame(psi, theta)
    h = 1e-6
    f1 = frame3d.advance(f0, w_y, w_z, h)
    p0 = np.zeros(3)
    p1 = p0 + v_f * f0.rot()[:, 0] * h  # the vehicle moves with the velocity it was sent
    point_velocity = (laws.nose_point(p1, f1.rot(), eps) - laws.nose_point(p0, f0.rot(), eps)) / h
    for w_x in (0.0, 0.37):
        u = np.array([v_f, w_x, w_y, w_z])
        expected = f0.rot() @ (laws.delta_epsilon(eps) @ u)
        assert np.allclose(point_velocity, expected, atol=1e-4)
    assert frame3d.frame_angles(f1.rot())[0] == pytest.approx(0.0, abs=1e-9)


def test_the_pitch_stays_within_its_limit_and_the_heading_wraps():
    f = UprightFrame(3.1, 0.0)
    for _ in range(1000):
        f = frame3d.advance(f, 0.6, 0.6, 0.1)
    assert f.pitch_rad == pytest.approx(frame3d.PITCH_LIMIT_RAD)
    assert -math.pi <= f.heading_rad < math.pi
    assert math.isfinite(f.heading_rate_rad_s(0.6))


P = HeadingParams(gain_1_s=1.0, hold_speed_m_s=0.1, yaw_rate_max_rad_s=0.6)


def test_the_heading_command_steers_to_the_commanded_velocity():
    # velocity due east, the vehicle facing north: turn to starboard (positive rate) at the limit
    c = frame3d.heading_command(P, np.array([0.0, 1.0, 0.2]), 0.0, 0.0, 0.0)
    assert c.reference_rad == pytest.approx(math.pi / 2) and c.rate_rad_s == pytest.approx(0.6) and not c.holding
    # aligned: the feed-forward alone
    c = frame3d.heading_command(P, np.array([1.0, 0.0, 0.0]), 0.05, 0.0, 0.0)
    assert c.rate_rad_s == pytest.approx(0.05)
    # reversing (v_f < 0 would fly astern): the nose still goes where the vehicle goes
    c = frame3d.heading_command(P, np.array([-1.0, 0.0, 0.0]), 0.0, 0.1, 0.0)
    assert abs(c.reference_rad) == pytest.approx(math.pi)


def test_the_heading_is_held_when_the_horizontal_speed_is_small():
    # nearly vertical velocity: the reference is the previous one, no feed-forward, no spin
    c = frame3d.heading_command(P, np.array([0.01, 0.05, 0.8]), 0.5, 0.3, 0.3)
    assert c.holding and c.reference_rad == 0.3 and c.rate_rad_s == pytest.approx(0.0)
    # the vehicle drifted off the held heading: it is brought back, gently
    c = frame3d.heading_command(P, np.zeros(3), 0.5, 0.5, 0.3)
    assert c.holding and c.rate_rad_s == pytest.approx(-0.2)


@settings(max_examples=300, deadline=None)
@given(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), angles, angles, st.one_of(st.none(), angles))
def test_the_heading_rate_is_finite_and_within_the_limit(vn, ve, ff, ref, previous, heading):
    c = frame3d.heading_command(P, np.array([vn, ve, 0.0]), ff, heading, previous)
    assert math.isfinite(c.rate_rad_s) and abs(c.rate_rad_s) <= P.yaw_rate_max_rad_s
