"""The Ackermann rover and the thrust-driven multicopter plants (sim/plants/), against closed forms."""

from __future__ import annotations

import math

import pytest

from sim.plants import (
    Disturbance,
    MulticopterCommand,
    MulticopterParams,
    MulticopterState,
    PlanarCommand,
    PlanarParams,
    PlanarState,
    planar_ground_velocity,
    step_multicopter,
    step_planar,
)

DT = 0.01
R_MIN = 0.9
ACKERMANN = PlanarParams(
    tau_speed_s=1.0, tau_yaw_rate_s=0.5, speed_min_m_s=-1.0, speed_max_m_s=2.5, yaw_rate_max_rad_s=0.6, min_turn_radius_m=R_MIN
)
UNICYCLE = PlanarParams(tau_speed_s=1.0, tau_yaw_rate_s=0.5, speed_min_m_s=-1.0, speed_max_m_s=2.5, yaw_rate_max_rad_s=0.6)
CALM = Disturbance()


def run_planar(p: PlanarParams, x: PlanarState, u: PlanarCommand, t_s: float, d: Disturbance = CALM) -> PlanarState:
    for _ in range(int(round(t_s / DT))):
        x = step_planar(p, x, u, d, DT)
    return x


def test_ackermann_cannot_turn_at_rest() -> None:
    x = run_planar(ACKERMANN, PlanarState(1.0, 2.0, 0.3, 0.0, 0.0), PlanarCommand(0.0, 0.6), 20.0)
    assert (x.north_m, x.east_m, x.speed_m_s) == (1.0, 2.0, 0.0) and x.heading_rad == pytest.approx(0.3, abs=1e-15)
    assert planar_ground_velocity(x, CALM, ACKERMANN)[2] == 0.0  # the steering loop is at full lock, the car does not turn
    assert x.yaw_rate_rad_s == 0.0  # its target sat_b(r_c) is 0 at rest


@pytest.mark.parametrize("speed_m_s", [0.1, 0.3, 0.5])
def test_ackermann_turn_rate_bounded_by_speed_over_the_minimum_radius(speed_m_s: float) -> None:
    """At speed v the car turns at most v / R_min (a circle of radius R_min), whatever rate was asked."""
    x = run_planar(ACKERMANN, PlanarState(0.0, 0.0, 0.0, speed_m_s, 0.0), PlanarCommand(speed_m_s, 0.6), 20.0)
    r = planar_ground_velocity(x, CALM, ACKERMANN)[2]
    assert r == pytest.approx(speed_m_s / R_MIN, rel=1e-9)  # radius of curvature v / r = R_min
    heading_before = x.heading_rad
    x = run_planar(ACKERMANN, x, PlanarCommand(speed_m_s, 0.6), 1.0)
    assert math.remainder(x.heading_rad - heading_before, math.tau) == pytest.approx(speed_m_s / R_MIN, rel=1e-6)


def test_ackermann_at_speed_is_the_unicycle() -> None:
    """Above v = R_min r_c the bound does not bind: the same motion as the unicycle."""
    x0 = PlanarState(0.0, 0.0, -1.0, 2.0, 0.0)
    u = PlanarCommand(2.0, 0.3)
    d = Disturbance(0.1, -0.05)
    a, b = run_planar(ACKERMANN, x0, u, 30.0, d), run_planar(UNICYCLE, x0, u, 30.0, d)
    assert a == pytest.approx(b, abs=1e-9)


def test_ackermann_reverses_and_turns() -> None:
    """Backing up it turns at the rate asked while that is within |v| / R_min, moving against its nose."""
    x = run_planar(ACKERMANN, PlanarState(0.0, 0.0, 0.0, -0.5, 0.0), PlanarCommand(-0.5, 0.2), 10.0)
    vn, ve, r = planar_ground_velocity(x, CALM, ACKERMANN)
    assert r == pytest.approx(0.2, abs=1e-6)  # within 0.5 / 0.9
    assert vn * math.cos(x.heading_rad) + ve * math.sin(x.heading_rad) == pytest.approx(-0.5)
    x = run_planar(ACKERMANN, x, PlanarCommand(-0.5, 0.6), 10.0)
    assert planar_ground_velocity(x, CALM, ACKERMANN)[2] == pytest.approx(0.5 / R_MIN, rel=1e-6)


def test_ackermann_slowing_down_stops_turning() -> None:
    """A car that brakes while turning stops turning with it (the turn is bounded by |v| / R_min at every instant)."""
    x = run_planar(ACKERMANN, PlanarState(0.0, 0.0, 0.0, 1.0, 0.5), PlanarCommand(1.0, 0.5), 5.0)
    for _ in range(2000):
        x = step_planar(ACKERMANN, x, PlanarCommand(0.0, 0.5), CALM, DT)
        r = planar_ground_velocity(x, CALM, ACKERMANN)[2]
        assert abs(r) <= abs(x.speed_m_s) / R_MIN + 1e-12
    assert abs(x.speed_m_s) < 1e-7


HOVER = MulticopterState(0.0, 0.0, -10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
MC = MulticopterParams(attitude_lag_s=0.15, drag_1_s=1.0, tau_yaw_rate_s=0.2, yaw_rate_max_rad_s=0.6)


def run_mc(x: MulticopterState, u: MulticopterCommand, t_s: float, d: Disturbance = CALM) -> MulticopterState:
    for _ in range(int(round(t_s / DT))):
        x = step_multicopter(MC, x, u, d, DT)
    return x


def test_multicopter_hovers_without_command_and_drifts_with_the_wind() -> None:
    assert run_mc(HOVER, MulticopterCommand(0.0, 0.0, 0.0, 0.0), 30.0) == HOVER
    x = run_mc(HOVER, MulticopterCommand(0.0, 0.0, 0.0, 0.0), 30.0, Disturbance(0.1, -0.2, 0.03))
    assert (x.north_m, x.east_m, x.down_m) == pytest.approx((3.0, -6.0, -9.1), abs=1e-9)


def test_multicopter_tilt_lag_and_terminal_velocity() -> None:
    """A step of acceleration a: the tilt follows with tau_att, the speed goes to a / k (the drag balances the tilt)."""
    u = MulticopterCommand(1.5, 0.0, 0.0, 0.0)
    x = run_mc(HOVER, u, MC.attitude_lag_s)
    assert x.acc_n_m_s2 == pytest.approx(1.5 * (1.0 - math.exp(-1.0)), rel=1e-6)
    x = run_mc(HOVER, u, 30.0)
    assert x.vel_n_m_s == pytest.approx(1.5 / MC.drag_1_s, rel=1e-6) and x.vel_e_m_s == 0.0 and x.down_m == -10.0
    # closed form of v' = a - k v with a = 1.5 (1 - exp(-t / tau)): v(t) at t = 2 s
    k, tau, t = MC.drag_1_s, MC.attitude_lag_s, 2.0
    v = 1.5 * ((1.0 - math.exp(-k * t)) / k + tau * (math.exp(-t / tau) - math.exp(-k * t)) / (1.0 - k * tau))
    assert run_mc(HOVER, u, t).vel_n_m_s == pytest.approx(v, rel=1e-6)


def test_multicopter_vertical_thrust_and_yaw_rate() -> None:
    x = run_mc(HOVER, MulticopterCommand(0.0, 0.0, -0.5, 1.0), 30.0)
    assert x.vel_d_m_s == pytest.approx(-0.5, rel=1e-6)  # climbing at a / k
    assert x.yaw_rate_rad_s == pytest.approx(0.6, rel=1e-9)  # the command clipped to the limit
    assert -math.pi <= x.heading_rad < math.pi
