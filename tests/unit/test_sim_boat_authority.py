"""The boat's turn authority against a real ArduPilot Rover 4.7 SITL motorboat.

Measured in GUIDED (no current; velocity + yaw-rate setpoints; mean yaw rate over 5 s after
3 s of settling) for commanded turn rates r at forward speeds v. The model is
r * min(|v| / boat_full_authority_speed_m_s, boat_authority_max) = r * min(v / 1.0, 0.97).
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.model.geometry import wrap_angle_rad
from sim.plants import Disturbance, PlanarCommand, PlanarParams, PlanarState, step_planar
from tests.protocol.test_sim_autopilot import MASK_VEL_YAW_RATE, config, ready_guided, setpoint

# (commanded yaw rate rad/s, forward speed m/s, achieved yaw rate rad/s on the real boat)
ROVER_4_7_MOTORBOAT = [
    (0.5, 0.2, 0.107),
    (0.5, 0.4, 0.203),
    (0.5, 0.6, 0.288),
    (0.5, 0.8, 0.373),
    (0.5, 1.0, 0.466),
    (0.5, 1.5, 0.482),
    (0.5, 2.0, 0.486),
    (1.0, 0.5, 0.466),
    (1.0, 1.0, 0.919),
    (1.0, 1.5, 0.964),
    (1.0, 2.0, 0.970),
]
# 5 % of the commanded rate: 0.025 rad/s at r = 0.5, 0.05 rad/s at r = 1.0. The worst point is
# r = 1.0 at v = 1.0 (model 0.962, real 0.919): the real authority bends smoothly into its cap
# where the model's min() has a corner at the full-authority speed.
TOLERANCE_OF_COMMAND = 0.05
SETTLE_S, MEASURE_S, SETPOINT_PERIOD_S = 3.0, 5.0, 0.1


def achieved_yaw_rate(speed_m_s: float, yaw_rate_rad_s: float) -> float:
    """Mean true yaw rate of the default boat in GUIDED over MEASURE_S after SETTLE_S (setpoints at 10 Hz)."""
    v = ready_guided(config(current_ned_m_s=(0.0, 0.0), yaw_rate_max_rad_s=1.2))  # ATC_STR_RAT_MAX above 1 rad/s
    t0 = t = v.t_s
    turned, previous = 0.0, None
    while t < t0 + SETTLE_S + MEASURE_S - 1e-9:
        t += SETPOINT_PERIOD_S
        v.handle(setpoint(8, MASK_VEL_YAW_RATE, vx=speed_m_s, yaw_rate=yaw_rate_rad_s), t)
        v.advance(t)
        heading = v.truth().heading_rad
        if previous is not None:
            turned += wrap_angle_rad(heading - previous)
        if t >= t0 + SETTLE_S - 1e-9:
            previous = heading
    return turned / MEASURE_S


@pytest.mark.parametrize("yaw_rate_rad_s, speed_m_s, real_rad_s", ROVER_4_7_MOTORBOAT)
def test_achieved_yaw_rate_matches_the_real_boat(yaw_rate_rad_s: float, speed_m_s: float, real_rad_s: float) -> None:
    model = achieved_yaw_rate(speed_m_s, yaw_rate_rad_s)
    assert model == pytest.approx(real_rad_s, abs=TOLERANCE_OF_COMMAND * yaw_rate_rad_s)


def test_no_turn_at_zero_speed() -> None:
    """The real boat showed 0.035 rad/s at v = 0 (r = 0.5): drift of its hull, not rudder authority. The model gives 0."""
    assert achieved_yaw_rate(0.0, 0.5) == 0.0


def test_authority_cap_is_configurable() -> None:
    v = ready_guided(config(current_ned_m_s=(0.0, 0.0), boat_authority_max=1.0))
    for k in range(1, 81):
        v.handle(setpoint(8, MASK_VEL_YAW_RATE, vx=2.0, yaw_rate=0.5), 2.5 + 0.1 * k)
        v.advance(2.5 + 0.1 * k)
    assert v.truth().yaw_rate_rad_s == pytest.approx(0.5, abs=1e-4)


@settings(max_examples=50, deadline=None)
@given(
    speed=st.floats(-1.0, 2.5),
    rate=st.floats(-0.6, 0.6),
    v_full=st.floats(0.2, 2.0),
    cap=st.floats(0.05, 1.0),
)
def test_plant_settles_at_rate_times_capped_authority(speed: float, rate: float, v_full: float, cap: float) -> None:
    p = PlanarParams(speed_min_m_s=-1.0, full_authority_speed_m_s=v_full, authority_max=cap)
    x = PlanarState(0.0, 0.0, 0.0, speed, 0.0)
    for _ in range(1500):  # 15 s: 30 time constants of the yaw-rate lag, speed already at its command
        x = step_planar(p, x, PlanarCommand(speed, rate), Disturbance(), 0.01)
    assert x.yaw_rate_rad_s == pytest.approx(rate * min(abs(speed) / v_full, cap), abs=1e-9)
