"""The safety envelope around the law (rmpf_link.safety.envelope), closed forms and properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.control import actuation
from rmpf_link.control.actuation import ActuationParams
from rmpf_link.safety.envelope import envelope_violation, ramp_command, standoff_command, standoff_command_3d

U_MIN, U_MAX = np.array([0.0, -0.6]), np.array([2.5, 0.6])
RUDDER = ActuationParams("rudder", 1.0, 0.5, 0.0, 2.5, 0.6)


def test_envelope_names_the_range_that_is_exceeded():
    assert envelope_violation(np.array([0.0, 0.0]), np.array([10.0, 0.0]), 500.0, 5000.0) is None
    assert "from target 600 m" in envelope_violation(np.array([600.0, 0.0]), np.array([0.0, 0.0]), 500.0, 5000.0)
    assert "from origin 6000 m" in envelope_violation(np.array([6000.0, 0.0]), np.array([5900.0, 0.0]), 500.0, 5000.0)


def test_standoff_steers_away_from_the_target():
    # target 1 m east of a vehicle facing north: away is west, 90 deg to port
    u, why, err = standoff_command(np.array([1.0, 0.2]), np.array([0.0, 0.0]), 0.0, np.array([0.0, 1.0]), 3.0, U_MIN, U_MAX)
    assert why and "stand-off" in why and err == pytest.approx(-math.pi / 2)
    assert u[0] == pytest.approx(0.0, abs=1e-12) and u[1] == pytest.approx(-0.6)
    # outside the stand-off: unchanged
    same = np.array([1.0, 0.2])
    assert standoff_command(same, np.array([0.0, 0.0]), 0.0, np.array([0.0, 10.0]), 3.0, U_MIN, U_MAX) == (same, None, None)


U3_MIN, U3_MAX = np.array([0.0, -0.6, -0.6, -0.6]), np.array([2.5, 0.6, 0.6, 0.6])


def test_standoff_3d_flies_the_frame_away_in_3d():
    # target 1 m ahead (north) of a level frame facing north: away is astern, the frame turns
    u3, why = standoff_command_3d(np.array([1.0, 0.3, 0.3, 0.3]), np.zeros(3), np.eye(3), np.array([1.0, 0.0, 0.0]), 3.0, U3_MIN, U3_MAX)
    assert why and "stand-off" in why
    assert u3[0] == 0.0 and u3[1] == 0.0 and abs(u3[3]) == pytest.approx(0.6)
    # target 1 m straight below (z down): away is up, the nose pitches up (w_y > 0), full speed ahead 0
    u3, _ = standoff_command_3d(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), np.eye(3), np.array([0.0, 0.0, 1.0]), 3.0, U3_MIN, U3_MAX)
    assert u3[2] == pytest.approx(0.6) and u3[3] == pytest.approx(0.0) and u3[0] == pytest.approx(0.0, abs=1e-12)
    # target behind and to the side, 2 m: away is ahead-starboard, positive yaw rate and forward speed
    u3, _ = standoff_command_3d(np.zeros(4), np.zeros(3), np.eye(3), np.array([-1.0, -1.0, 0.0]), 3.0, U3_MIN, U3_MAX)
    assert u3[0] == pytest.approx(2.5 * math.sqrt(0.5)) and u3[3] == pytest.approx(0.6)  # atan2 = pi/4, clipped
    # the 3D distance counts: 2 m below and 2.5 m aside is 3.2 m, outside a 3 m stand-off
    same = np.array([1.0, 0.0, 0.1, 0.1])
    assert standoff_command_3d(same, np.zeros(3), np.eye(3), np.array([0.0, 2.5, 2.0]), 3.0, U3_MIN, U3_MAX) == (same, None)

@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 2.5), st.floats(-0.6, 0.6), st.floats(0.0, 10.0))
def test_ramp_scales_up_from_zero_and_ends_at_the_command(v, w, elapsed):
    u = np.array([v, w])
    out = ramp_command(u, elapsed, 5.0, 0.0, None)
    alpha = min(1.0, elapsed / 5.0)
    np.testing.assert_allclose(out, alpha * u, atol=1e-12)
    assert np.array_equal(ramp_command(u, elapsed, 0.0, 0.0, None), u)  # no ramp configured


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 2.5), st.floats(-0.6, 0.6), st.floats(0.0, 10.0))
def test_ramped_rudder_commands_keep_their_turn_authority(v, w, elapsed):
    v = max(v, actuation.turn_speed_m_s(RUDDER, w))  # an actuated command satisfies (A1) before the ramp
    out = ramp_command(np.array([v, w]), elapsed, 5.0, 0.0, RUDDER)
    assert out[1] == w  # the turn is not ramped
    assert abs(out[1]) <= actuation.yaw_rate_authority_rad_s(RUDDER, out[0]) + 1e-12
    assert out[0] <= v + 1e-12
