"""Plants against closed-form motion: straight line with current, circle, lag step response, the boat's rudder."""

from __future__ import annotations

import math
import statistics

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.model.geometry import wrap_angle_rad
from sim.plants import (
    Disturbance,
    DisturbanceParams,
    DisturbanceProcess,
    Ned3dCommand,
    Ned3dParams,
    Ned3dState,
    PlanarCommand,
    PlanarParams,
    PlanarState,
    gauss_markov_step,
    gust_speed_m_s,
    ned3d_ground_velocity,
    planar_ground_velocity,
    saturate_ned3d,
    step_ned3d,
    step_planar,
)

DT = 0.01
UNICYCLE = PlanarParams(tau_speed_s=1.0, tau_yaw_rate_s=0.5, speed_min_m_s=0.0, speed_max_m_s=2.5, yaw_rate_max_rad_s=0.6)
BOAT = PlanarParams(
    tau_speed_s=1.0, tau_yaw_rate_s=0.5, speed_min_m_s=-1.0, speed_max_m_s=2.5, yaw_rate_max_rad_s=0.6, full_authority_speed_m_s=1.0
)


def run_planar(p: PlanarParams, x: PlanarState, u: PlanarCommand, d: Disturbance, t_s: float) -> PlanarState:
    for _ in range(int(round(t_s / DT))):
        x = step_planar(p, x, u, d, DT)
    return x


def test_straight_line_with_current() -> None:
    psi, v = 0.7, 1.5
    d = Disturbance(0.1, -0.2)
    x = run_planar(UNICYCLE, PlanarState(10.0, -5.0, psi, v, 0.0), PlanarCommand(v, 0.0), d, 30.0)
    assert x.north_m == pytest.approx(10.0 + (v * math.cos(psi) + 0.1) * 30.0, abs=1e-9)
    assert x.east_m == pytest.approx(-5.0 + (v * math.sin(psi) - 0.2) * 30.0, abs=1e-9)
    assert x.heading_rad == pytest.approx(psi, abs=1e-12)
    assert planar_ground_velocity(x, d) == pytest.approx((v * math.cos(psi) + 0.1, v * math.sin(psi) - 0.2, 0.0))


@pytest.mark.parametrize("params", [UNICYCLE, BOAT], ids=["unicycle", "boat"])
def test_circle_at_constant_turn_rate(params: PlanarParams) -> None:
    """v, r constant: n = n0 + v/r (sin(psi0 + r t) - sin psi0) + d_n t, e = e0 - v/r (cos(...) - cos psi0) + d_e t."""
    v, r, psi0, t = 2.0, 0.3, -1.0, 25.0
    d = Disturbance(0.05, 0.1)
    x = run_planar(params, PlanarState(0.0, 0.0, psi0, v, r), PlanarCommand(v, r), d, t)
    assert x.north_m == pytest.approx(v / r * (math.sin(psi0 + r * t) - math.sin(psi0)) + 0.05 * t, abs=1e-7)
    assert x.east_m == pytest.approx(-v / r * (math.cos(psi0 + r * t) - math.cos(psi0)) + 0.1 * t, abs=1e-7)
    assert wrap_angle_rad(x.heading_rad - (psi0 + r * t)) == pytest.approx(0.0, abs=1e-9)


def test_boat_cannot_yaw_at_zero_speed_and_drifts_with_the_current() -> None:
    d = Disturbance(0.1, 0.1)
    x = run_planar(BOAT, PlanarState(3.0, 4.0, 1.0, 0.0, 0.0), PlanarCommand(0.0, 0.5), d, 20.0)
    assert x.heading_rad == 1.0
    assert x.yaw_rate_rad_s == 0.0
    assert (x.north_m, x.east_m) == pytest.approx((3.0 + 2.0, 4.0 + 2.0), abs=1e-9)


def test_unicycle_turns_on_the_spot() -> None:
    x = run_planar(UNICYCLE, PlanarState(0.0, 0.0, 0.0, 0.0, 0.0), PlanarCommand(0.0, 0.5), Disturbance(), 10.0)
    expected = 0.5 * (10.0 - 0.5 * (1.0 - math.exp(-10.0 / 0.5)))  # integral of the lagged rate
    assert x.heading_rad == pytest.approx(wrap_angle_rad(expected), abs=1e-6)
    assert (x.north_m, x.east_m) == (0.0, 0.0)


def test_boat_turn_authority_grows_with_speed() -> None:
    """At a steady 0.5 m/s (half of full authority) the boat turns at half the commanded rate."""
    x = run_planar(BOAT, PlanarState(0.0, 0.0, 0.0, 0.5, 0.0), PlanarCommand(0.5, 0.4), Disturbance(), 10.0)
    assert x.yaw_rate_rad_s == pytest.approx(0.2, rel=1e-6)
    fast = run_planar(BOAT, PlanarState(0.0, 0.0, 0.0, 2.0, 0.0), PlanarCommand(2.0, 0.4), Disturbance(), 10.0)
    assert fast.yaw_rate_rad_s == pytest.approx(0.4, rel=1e-6)


def test_lag_step_response() -> None:
    """v(t) = v_c (1 - exp(-t/tau_v)), distance v_c (t - tau_v (1 - exp(-t/tau_v))); r likewise with tau_r."""
    vc, rc = 2.0, 0.4
    for t in (0.5, 1.0, 3.0):
        x = run_planar(UNICYCLE, PlanarState(0.0, 0.0, 0.0, 0.0, 0.0), PlanarCommand(vc, rc), Disturbance(), t)
        assert x.speed_m_s == pytest.approx(vc * (1 - math.exp(-t / 1.0)), abs=1e-9)
        assert x.yaw_rate_rad_s == pytest.approx(rc * (1 - math.exp(-t / 0.5)), abs=1e-9)
    straight = run_planar(UNICYCLE, PlanarState(0.0, 0.0, 0.0, 0.0, 0.0), PlanarCommand(vc, 0.0), Disturbance(), 3.0)
    assert straight.north_m == pytest.approx(vc * (3.0 - (1 - math.exp(-3.0))), abs=1e-8)


def test_commands_are_saturated() -> None:
    x = run_planar(UNICYCLE, PlanarState(0.0, 0.0, 0.0, 0.0, 0.0), PlanarCommand(10.0, -5.0), Disturbance(), 20.0)
    assert x.speed_m_s == pytest.approx(2.5, abs=1e-6)
    assert x.yaw_rate_rad_s == pytest.approx(-0.6, abs=1e-6)
    back = run_planar(UNICYCLE, PlanarState(0.0, 0.0, 0.0, 1.0, 0.0), PlanarCommand(-3.0, 0.0), Disturbance(), 20.0)
    assert back.speed_m_s == pytest.approx(0.0, abs=1e-6)  # the unicycle has speed_min 0
    rev = run_planar(BOAT, PlanarState(0.0, 0.0, 0.0, 0.0, 0.0), PlanarCommand(-3.0, 0.0), Disturbance(), 20.0)
    assert rev.speed_m_s == pytest.approx(-1.0, abs=1e-6)


def test_rotational_disturbance_turns_the_vehicle() -> None:
    x = run_planar(UNICYCLE, PlanarState(0.0, 0.0, 0.0, 0.0, 0.0), PlanarCommand(0.0, 0.0), Disturbance(0, 0, 0, 0.02), 10.0)
    assert x.heading_rad == pytest.approx(0.2, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-5, 5),
    st.floats(-2, 2),
    st.floats(-math.pi, math.pi - 1e-9),
    st.floats(0.0, 2.5),
    st.floats(-0.6, 0.6),
    st.floats(-0.5, 0.5),
)
def test_planar_state_stays_within_limits(vc: float, rc: float, psi: float, v: float, r: float, dw: float) -> None:
    x = PlanarState(0.0, 0.0, psi, v, r)
    for _ in range(300):
        x = step_planar(UNICYCLE, x, PlanarCommand(vc, rc), Disturbance(0.1, 0.1, 0.0, dw), DT)
        assert -math.pi <= x.heading_rad < math.pi
        assert -1e-12 <= x.speed_m_s <= 2.5 + 1e-12
        assert abs(x.yaw_rate_rad_s) <= 0.6 + 1e-12


def test_ned3d_tracks_velocity_with_lag_and_current() -> None:
    p = Ned3dParams(tau_speed_s=1.0, tau_yaw_rate_s=0.5, speed_max_m_s=2.5, vertical_speed_max_m_s=1.0, yaw_rate_max_rad_s=0.6)
    u = Ned3dCommand(1.0, -0.5, 0.2, 0.1)
    d = Disturbance(0.1, 0.05, 0.0, 0.0)
    x = Ned3dState(0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    t = 4.0
    for _ in range(int(t / DT)):
        x = step_ned3d(p, x, u, d, DT)
    lag = 1 - math.exp(-t)
    dist = t - (1 - math.exp(-t))
    assert (x.vel_n_m_s, x.vel_e_m_s, x.vel_d_m_s) == pytest.approx((1.0 * lag, -0.5 * lag, 0.2 * lag), abs=1e-9)
    assert x.north_m == pytest.approx(1.0 * dist + 0.1 * t, abs=1e-8)
    assert x.east_m == pytest.approx(-0.5 * dist + 0.05 * t, abs=1e-8)
    assert x.down_m == pytest.approx(5.0 + 0.2 * dist, abs=1e-8)
    assert x.heading_rad == pytest.approx(0.1 * (t - 0.5 * (1 - math.exp(-t / 0.5))), abs=1e-8)
    vn, ve, vd, r = ned3d_ground_velocity(x, d)
    assert (vn, ve, vd, r) == pytest.approx((lag + 0.1, -0.5 * lag + 0.05, 0.2 * lag, 0.1 * (1 - math.exp(-t / 0.5))))


def test_ned3d_saturation_keeps_direction() -> None:
    p = Ned3dParams(speed_max_m_s=2.0, vertical_speed_max_m_s=0.5, yaw_rate_max_rad_s=0.6)
    c = saturate_ned3d(p, Ned3dCommand(3.0, 4.0, -2.0, 1.0))
    assert (c.vel_n_m_s, c.vel_e_m_s, c.vel_d_m_s, c.yaw_rate_rad_s) == pytest.approx((1.2, 1.6, -0.5, 0.6))


def test_gust_profile_and_gauss_markov_step() -> None:
    assert gust_speed_m_s(-0.1, 4.0, 1.0) == 0.0
    assert gust_speed_m_s(2.0, 4.0, 1.0) == pytest.approx(1.0)
    assert gust_speed_m_s(4.1, 4.0, 1.0) == 0.0
    assert gauss_markov_step(1.0, 0.5, 0.0, 3.0) == 0.5
    assert gauss_markov_step(0.0, 0.0, 2.0, 1.5) == 3.0


def test_varying_current_statistics_and_reproducibility() -> None:
    params = DisturbanceParams(current_ned_m_s=(0.1, 0.0, 0.0), varying_sigma_m_s=0.05, varying_tau_s=2.0, seed=3)
    a, b = DisturbanceProcess(params), DisturbanceProcess(params)
    samples = []
    for k in range(40000):
        da = a.sample(k * 0.05, 0.05)
        assert da == b.sample(k * 0.05, 0.05)
        samples.append(da.current_n_m_s)
    assert statistics.fmean(samples) == pytest.approx(0.1, abs=0.01)
    assert statistics.pstdev(samples) == pytest.approx(0.05, rel=0.15)
    assert a.sample(2000.0, 0.05, enabled=False) == Disturbance()


def test_gusts_arrive_and_pass() -> None:
    params = DisturbanceParams(gust_amplitude_m_s=0.5, gust_duration_s=2.0, gust_mean_interval_s=10.0, seed=1)
    proc = DisturbanceProcess(params)
    speeds = [math.hypot(*proc.sample(k * 0.01, 0.01)[:2]) for k in range(20000)]
    assert max(speeds) == pytest.approx(0.5, abs=0.01)
    calm = sum(1 for s in speeds if s == 0.0) / len(speeds)
    assert 0.5 < calm < 0.97  # gusts ~2 s out of every ~12 s
