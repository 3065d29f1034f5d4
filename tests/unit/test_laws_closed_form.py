"""Closed-form steady states of law (8) (nominal, FOSM (14), FOSM-DO (15)-(17)) in closed loop with (1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmpf_link.control.params import LawParams
from rmpf_link.control.step import MPFController
from rmpf_link.model.poses import TargetState, VehiclePose
from rmpf_link.model.geometry import rot2, skew2
from rmpf_link.model.paths import Circle, Line
from tests.helpers.kinematics import step_planar

KP = np.diag([0.2, 0.3])
BIG = np.array([-50.0, -50.0]), np.array([50.0, 50.0])  # limits that never bind


def params(law, rho=0.0, eps_w=0.5, k_eta=4.0, gamma_dot_d=1.0, obs_rise_s=20.0):
    w_n = 3.36 / obs_rise_s
    return LawParams(
        k_p=KP,
        epsilon_m=np.array([1.0, 0.0]),
        law=law,
        rho_m_s=rho,
        boundary_layer_m=eps_w,
        k_eta=k_eta,
        gamma_dot_d_m_s=gamma_dot_d,
        observer_translational=(2 * w_n, w_n**2),
        observer_rotational=(2 * w_n, w_n**2),
        u_min=BIG[0],
        u_max=BIG[1],
    )


def run_straight(p, d_v_ned, duration_s=200.0, dt=0.05):
    """Target moving north at 1 m/s (not rotating); path: the line along the target's x axis, 10 m to starboard."""
    ctl = MPFController(p, Line(origin_m=(0.0, 10.0), direction=(1.0, 0.0)))
    pos, psi = np.array([-5.0, 3.0]), 0.3
    t = 0.0
    out = None
    while t < duration_s:
        tgt = TargetState(np.array([t * 1.0, 0.0]), rot2(0.0), np.array([1.0, 0.0]), 0.0)
        out = ctl.step(VehiclePose(pos, rot2(psi)), tgt, dt if t > 0 else 0.0)
        pos, psi = step_planar(pos, psi, out.u_sat, d_v_ned, 0.0, dt)
        t += dt
    return out, psi


def test_nominal_settles_at_kp_inverse_d():
    d = np.array([0.1, 0.1])
    out, psi = run_straight(params("nominal"), d)
    # the vehicle ends up crabbing at a constant heading (not rotating): D = R_v^T d
    assert abs(out.u_sat[1]) < 1e-4
    expected = np.linalg.solve(KP, rot2(psi).T @ d)
    assert np.allclose(out.e_v, expected, rtol=0.01, atol=1e-3), (out.e_v, expected)


def test_fosm_inside_boundary_layer_closed_form():
    d = np.array([0.1, 0.1])
    rho, eps_w = 0.2, 0.5
    assert rho >= np.linalg.norm(d)
    out, psi = run_straight(params("fosm", rho=rho, eps_w=eps_w), d)
    assert out.e_norm_m < eps_w
    expected = np.linalg.solve(KP + (rho / eps_w) * np.eye(2), rot2(psi).T @ d)
    assert np.allclose(out.e_v, expected, rtol=0.01, atol=1e-3), (out.e_v, expected)


def test_nominal_rotating_settles_at_kp_plus_s_omega_inverse_d():
    """Vehicle orbiting a fixed target under a body-fixed disturbance: e = (K_p + S(w))^-1 D."""
    p = params("nominal", k_eta=0.0)  # gamma_dot = gamma_dot_d exactly: constant orbit rate
    path = Circle(radius_m=20.0)
    ctl = MPFController(p, path)
    d_body = np.array([0.05, -0.04])
    d_w = 0.01
    pos, psi = np.array([20.0, 5.0]), -math.pi / 2
    tgt = TargetState(np.zeros(2), rot2(0.0), np.zeros(2), 0.0)
    dt, t = 0.05, 0.0
    headings = []
    while t < 300.0:
        out = ctl.step(VehiclePose(pos, rot2(psi)), tgt, dt if t > 0 else 0.0)
        pos, psi = step_planar(pos, psi, out.u_sat, lambda h: rot2(h) @ d_body, d_w, dt)
        headings.append(psi)
        t += dt
    w_total = (headings[-1] - headings[-201]) / (200 * dt)  # body rotation rate incl. d_w
    assert w_total == pytest.approx(-1.0 / 20.0, rel=0.01)  # ccw orbit at gamma_dot_d / R
    s_eps = np.array([0.0, 1.0])  # [-e2, e1]
    D = d_body + s_eps * d_w
    expected = np.linalg.solve(KP + skew2(w_total), D)
    assert np.allclose(out.e_v, expected, rtol=0.01, atol=2e-3), (out.e_v, expected)


def test_fosm_do_observers_converge_and_error_vanishes():
    """Constant current and constant d_w: d_v_hat -> d_v, d_w_hat -> d_w, e -> 0 (Theorem 2)."""
    p = params("fosm_do", rho=0.2, eps_w=0.5)
    ctl = MPFController(p, Circle(radius_m=20.0))
    d_v = np.array([0.1, 0.1])
    d_w = 0.02
    pos, psi = np.array([30.0, -10.0]), 0.0
    dt, t = 0.1, 0.0
    while t < 400.0:
        # target on a 100 m circle at 0.5 m/s (heading = course, turning at -0.005 rad/s)
        tpsi = -0.005 * t
        tgt = TargetState(
            np.array([100.0 * math.sin(0.005 * t), 100.0 * math.cos(0.005 * t)]),
            rot2(tpsi),
            0.5 * np.array([math.cos(tpsi), math.sin(tpsi)]),
            -0.005,
        )
        out = ctl.step(VehiclePose(pos, rot2(psi)), tgt, dt if t > 0 else 0.0)
        pos, psi = step_planar(pos, psi, out.u_sat, d_v, d_w, dt)
        t += dt
    assert np.allclose(out.d_v_hat_ned_m_s, d_v, atol=0.01), out.d_v_hat_ned_m_s
    assert out.d_w_hat_rad_s == pytest.approx(d_w, abs=0.002)
    assert out.e_norm_m < 0.05


def test_fosm_do_beats_fosm_beats_nominal_under_current():
    results = {}
    for law in ("nominal", "fosm", "fosm_do"):
        out, _ = run_straight(params(law, rho=0.2), np.array([0.1, 0.1]), duration_s=300.0)
        results[law] = out.e_norm_m
    assert results["nominal"] > results["fosm"] > results["fosm_do"]
    assert results["fosm_do"] < 0.02


def test_3d_fosm_do_observes_a_constant_current_and_the_error_vanishes():
    """n = 3: the translational observer (15) converges to a 3D current and e_v -> 0."""
    from rmpf_link.model.paths import Helix
    from rmpf_link.model.geometry import rot3_from_euler
    from tests.helpers.kinematics import step_3d

    w_n = 3.36 / 20.0
    p = LawParams(
        k_p=np.diag([0.3, 0.3, 0.3]), epsilon_m=np.array([1.0, 0.0, 0.0]), law="fosm_do", rho_m_s=0.1,
        observer_translational=(2 * w_n, w_n**2),
        u_min=np.array([-3.0, -1.0, -1.0, -1.0]), u_max=np.array([3.0, 1.0, 1.0, 1.0]),
    )
    ctl = MPFController(p, Helix(15.0, 4.0))
    d_v = np.array([0.1, -0.05, 0.03])
    pos, rot = np.array([12.0, 3.0, 1.0]), rot3_from_euler(0.0, 0.0, 1.0)
    dt, t = 0.1, 0.0
    from rmpf_link.model.poses import TargetState as TS

    while t < 300.0:
        tgt = TS(np.array([0.3 * t, 0.0, 0.0]), np.eye(3), np.array([0.3, 0.0, 0.0]), np.zeros(3))
        out = ctl.step(VehiclePose(pos, rot), tgt, dt if t > 0 else 0.0)
        pos, rot = step_3d(pos, rot, out.u_sat, d_v, dt)
        t += dt
    assert np.allclose(out.d_v_hat_ned_m_s, d_v, atol=0.01), out.d_v_hat_ned_m_s
    assert out.e_norm_m < 0.05
