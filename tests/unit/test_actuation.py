"""Turn-authority-aware actuation (rmpf_link.control.actuation) and steering identification (rmpf_link.control.steering)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.control import actuation
from rmpf_link.control import steering
from rmpf_link.control.actuation import ActuationParams

RUDDER = ActuationParams("rudder", 1.0, 0.5, 0.0, 2.5, 0.6)
PIVOT = ActuationParams("pivot", 1.0, 0.5, 0.0, 2.5, 0.6)

anything = st.floats(allow_nan=True, allow_infinity=True)
finite = st.floats(-50.0, 50.0)


def _law(p: ActuationParams, v_raw: float, w_raw: float) -> tuple[float, float, float, float]:
    """(||b||, bearing, v_sat, w_sat) as the guidance tick gives them (eps = [1, 0])."""
    speed, bearing = actuation.desired_velocity(v_raw, w_raw, 1.0, 0.0)
    v = 0.0 if v_raw != v_raw else min(max(v_raw, p.speed_min_m_s), p.speed_max_m_s)
    w = 0.0 if w_raw != w_raw else min(max(w_raw, -p.yaw_rate_max_rad_s), p.yaw_rate_max_rad_s)
    return speed, bearing, v, w


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(anything, anything), min_size=1, max_size=30), st.sampled_from([-1, 0, 1]))
def test_rudder_commands_never_ask_for_more_turn_than_the_speed_gives(seq, side0):
    """Any input sequence: every command is finite, within the limits, and |w| <= w_max a(v)."""
    side = side0
    for v_raw, w_raw in seq:
        speed, bearing, v, w = _law(RUDDER, v_raw, w_raw)
        a = actuation.actuate(RUDDER, side, speed, bearing, v, w)
        side = a.turn_side
        assert math.isfinite(a.speed_m_s) and math.isfinite(a.yaw_rate_rad_s)
        assert RUDDER.speed_min_m_s <= a.speed_m_s <= RUDDER.speed_max_m_s
        assert abs(a.yaw_rate_rad_s) <= actuation.yaw_rate_authority_rad_s(RUDDER, a.speed_m_s) + 1e-12
        r = actuation.yaw_rate_setpoint(RUDDER, a.speed_m_s, a.yaw_rate_rad_s)
        assert abs(r) <= RUDDER.yaw_rate_max_rad_s + 1e-12
        # the achieved rate a(v) r is the rate the law asked for (rule 3)
        assert actuation.authority(RUDDER, a.speed_m_s) * r == pytest.approx(a.yaw_rate_rad_s, abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(finite, finite)
def test_a_rudder_vehicle_never_stalls(v_raw, w_raw):
    """A turn is never asked for at zero speed: w != 0 implies v > 0 (with way on)."""
    speed, bearing, v, w = _law(RUDDER, v_raw, w_raw)
    a = actuation.actuate(RUDDER, 0, speed, bearing, v, w)
    if a.yaw_rate_rad_s != 0.0:
        assert a.speed_m_s > 0.0


@settings(max_examples=200, deadline=None)
@given(finite, finite, st.sampled_from([-1, 0, 1]))
def test_pivot_and_holonomic_get_the_law_unchanged(v_raw, w_raw, side):
    for p in (PIVOT, ActuationParams("holonomic", 1.0, 0.5, 0.0, 2.5, 0.6)):
        speed, bearing, v, w = _law(p, v_raw, w_raw)
        a = actuation.actuate(p, side, speed, bearing, v, w)
        assert (a.speed_m_s, a.yaw_rate_rad_s, a.mode) == (v, w, actuation.MODE_LAW)
        assert actuation.yaw_rate_setpoint(p, v, w) == w


def test_small_error_is_the_papers_law():
    """Ahead, with the law's speed above what its turn needs: unchanged."""
    a = actuation.actuate(RUDDER, 0, 1.2, 0.1, 1.2, 0.1)
    assert a == actuation.Actuated(1.2, 0.1, actuation.MODE_LAW, 0)


def test_stop_and_turn_becomes_a_turn_with_way_on():
    """The stall of the issue: the law asks v = 0, w = -0.6 (target behind): turn port at speed."""
    speed, bearing, v, w = _law(RUDDER, -5.0, -3.0)
    a = actuation.actuate(RUDDER, 0, speed, bearing, v, w)
    assert a.mode == actuation.MODE_TURN_BEHIND and a.turn_side == -1
    assert a.speed_m_s == pytest.approx(1.0) and a.yaw_rate_rad_s == pytest.approx(-0.6)


def test_speed_floor_gives_the_turn_its_authority():
    a = actuation.actuate(RUDDER, 0, 0.3, 0.9, 0.1, 0.45)  # ahead, slow, turning hard
    assert a.mode == actuation.MODE_SPEED_FLOOR
    assert a.speed_m_s == pytest.approx(0.75)  # v_full |w| / w_max
    assert actuation.yaw_rate_setpoint(RUDDER, a.speed_m_s, a.yaw_rate_rad_s) == pytest.approx(0.6)


def test_turn_side_has_hysteresis_near_180_degrees():
    """A desired direction dithering across +-180 deg keeps the side chosen first."""
    side = 0
    sides = []
    for k in range(40):
        bearing = math.pi - 0.2 if k % 2 == 0 else -(math.pi - 0.2)
        side = actuation.actuate(RUDDER, side, 2.0, bearing, 0.0, 0.0).turn_side
        sides.append(side)
    assert set(sides) == {1}
    # the other side clearly shorter (more than the hysteresis past 180 deg): switch
    assert actuation.actuate(RUDDER, 1, 2.0, -(math.pi - actuation.SIDE_HYSTERESIS_RAD - 0.1), 0.0, 0.0).turn_side == -1
    # back within the exit band ahead: the law again
    assert actuation.actuate(RUDDER, 1, 2.0, 0.5 * actuation.BEHIND_EXIT_RAD, 1.0, 0.2).turn_side == 0


# ----------------------------------------------------------------------------- identification

BOAT_PARAMS = {f"SERVO{i}_FUNCTION": 0.0 for i in range(1, 17)} | {"SERVO1_FUNCTION": 26.0, "SERVO3_FUNCTION": 70.0}
SKID_PARAMS = {f"SERVO{i}_FUNCTION": 0.0 for i in range(1, 17)} | {"SERVO1_FUNCTION": 73.0, "SERVO3_FUNCTION": 74.0}


@pytest.mark.parametrize(
    "autopilot, mav_type, params, done, expected",
    [
        (3, 11, BOAT_PARAMS, True, "rudder"),
        (3, 10, SKID_PARAMS, True, "pivot"),
        (3, 11, SKID_PARAMS, True, "pivot"),  # a differential-thrust catamaran
        (3, 10, {}, True, "rudder"),  # parameters never answered: the safe assumption
        (12, 2, {}, False, "holonomic"),  # PX4 quadrotor
        (3, 13, {}, False, "holonomic"),  # ArduPilot hexarotor
        (3, 12, {}, False, "holonomic"),  # ArduSub
        (12, 10, {}, False, "rudder"),  # PX4 rover: steering not read
    ],
)
def test_identify(autopilot, mav_type, params, done, expected):
    d = steering.identify(autopilot, mav_type, params, done)
    assert d.steering == expected and d.final and d.refused is None and d.reason


def test_identify_waits_for_the_outputs_and_assumes_rudder_meanwhile():
    d = steering.identify(3, 11, {"SERVO1_FUNCTION": 26.0}, False)
    assert d.steering == "rudder" and not d.final and d.needs_params
    assert steering.UNIDENTIFIED.steering == "rudder"


def test_fixed_wing_is_refused_even_when_configured():
    for configured in ("auto", "pivot"):
        d = steering.identify(3, 1, {}, True, configured)
        assert d.refused and "fixed-wing" in d.refused


def test_configured_class_is_used_as_is():
    d = steering.identify(3, 11, BOAT_PARAMS, True, "pivot")
    assert d.steering == "pivot" and "configured" in d.reason
