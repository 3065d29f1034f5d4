"""Properties of law (8): Lyapunov decrease (Theorems 1, 2), bounded finite commands, 3D convergence."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rmpf_link.model import laws
from rmpf_link.control.params import LawParams
from rmpf_link.control.step import MPFController, initial_state, mpf_step
from rmpf_link.model.poses import TargetState, VehiclePose
from rmpf_link.model.geometry import rot2, rot3_from_euler, skew2
from rmpf_link.model.paths import Circle, Helix, TiltedCircle
from tests.helpers.kinematics import step_3d

finite = st.floats(-1e3, 1e3, allow_nan=False)
angle = st.floats(-math.pi, math.pi)
unit = st.floats(-1.0, 1.0)


def test_delta_epsilon_pinv_is_right_inverse():
    for eps in ([1.0, 0.0], [0.5, -0.3], [1.0, 0.0, 0.0], [0.4, 0.2, -0.3]):
        d = laws.delta_epsilon(np.array(eps))
        assert np.allclose(d @ laws.delta_epsilon_pinv(np.array(eps)), np.eye(len(eps)))


def test_delta_epsilon_matches_body_kinematics():
    """Delta_eps u = v_v + S(w) eps: the nose point's body velocity (7)."""
    eps = np.array([0.4, 0.2, -0.3])
    u = np.array([1.3, 0.1, -0.2, 0.3])
    assert np.allclose(laws.delta_epsilon(eps) @ u, np.array([u[0], 0, 0]) + np.cross(u[1:], eps))
    e2 = np.array([0.7, -0.2])
    assert np.allclose(laws.delta_epsilon(e2) @ np.array([1.1, 0.3]), np.array([1.1, 0.0]) + skew2(0.3) @ e2)


@given(
    e=st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
    psi_v=angle,
    psi_t=angle,
    gamma=st.floats(-200, 200),
    v_t=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    w_t=st.floats(-0.1, 0.1),
    w_v=st.floats(-1, 1),
    dist=st.tuples(unit, unit, unit, unit, unit),
    law=st.sampled_from(["fosm", "fosm_do"]),
    dhat=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-0.05, 0.05)),
)
@settings(max_examples=400, deadline=None)
def test_lyapunov_decreases_outside_boundary_layer(e, psi_v, psi_t, gamma, v_t, w_t, w_v, dist, law, dhat):
    """V = 0.5 e^T e has dV/dt < 0 for ||e|| >= eps_w whenever the lumped D obeys (10) / (18)."""
    e_v = np.array(e)
    eps_w, rho = 0.5, 0.3
    assume(np.linalg.norm(e_v) >= eps_w)
    kp = np.diag([0.2, 0.2])
    eps = np.array([1.0, 0.0])
    path = Circle(20.0)
    rot_v, rot_t = rot2(psi_v), rot2(psi_t)
    p_t, tan = path.position(gamma), path.tangent(gamma)
    # disturbance and estimation errors whose lumped size (right-hand side of (10)) is <= rho
    raw = np.array(dist)
    d_v_tilde, v_t_tilde, w_t_tilde, d_w_tilde = raw[0:2], raw[2:4], 0.0, raw[4]
    scale = rho / (np.linalg.norm(d_v_tilde) + abs(d_w_tilde) + np.linalg.norm(v_t_tilde) + 1e-12)
    d_v_tilde, v_t_tilde, d_w_tilde = d_v_tilde * scale, v_t_tilde * scale, d_w_tilde * scale
    d_v_hat, d_w_hat = (np.array(dhat[:2]), dhat[2]) if law == "fosm_do" else (np.zeros(2), 0.0)
    d_v, d_w = d_v_hat + d_v_tilde, d_w_hat + d_w_tilde  # true disturbances
    v_t_true = np.array(v_t)
    v_t_hat = v_t_true - v_t_tilde
    gamma_dot = 1.0 + laws.g_err_sat(laws.path_gradient(e_v, rot_v, rot_t, tan), 4.0)
    ff = laws.feedforward(rot_v, rot_t, v_t_hat, w_t - w_t_tilde, p_t, tan, gamma_dot)
    w = laws.fosm_term(e_v, rho, eps_w) + laws.disturbance_compensation(rot_v, eps, d_v_hat, d_w_hat)
    u = laws.control_law(laws.delta_epsilon_pinv(eps), kp, e_v, ff, w)
    d_total = rot_v.T @ d_v + np.array([-eps[1], eps[0]]) * d_w
    e_dot = laws.error_dynamics(
        e_v, u, laws.delta_epsilon(eps), w_v + d_w, d_total, rot_v, rot_t, v_t_true, w_t, p_t, tan, gamma_dot
    )
    v_dot = float(e_v @ e_dot)
    assert v_dot <= -float(e_v @ kp @ e_v) + 1e-9 * (1 + np.linalg.norm(e_v) ** 2)


@given(
    pos_v=st.tuples(finite, finite),
    psi_v=st.floats(-1e4, 1e4),
    pos_t=st.tuples(finite, finite),
    psi_t=st.floats(-1e4, 1e4),
    v_t=st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)),
    w_t=st.floats(-1e3, 1e3),
    gamma0=st.floats(-1e6, 1e6),
    dt=st.floats(0.0, 5.0),
    law=st.sampled_from(["nominal", "fosm", "fosm_do"]),
    steps=st.integers(1, 4),
)
@settings(max_examples=300, deadline=None)
def test_commands_finite_and_within_limits(pos_v, psi_v, pos_t, psi_t, v_t, w_t, gamma0, dt, law, steps):
    p = LawParams(k_p=np.diag([0.2, 0.2]), epsilon_m=np.array([1.0, 0.0]), law=law,
                  u_min=np.array([0.3, -0.6]), u_max=np.array([2.5, 0.6]))
    state = initial_state(gamma0)
    for k in range(steps):
        pose = VehiclePose(np.array(pos_v) + k, rot2(psi_v + k))
        tgt = TargetState(np.array(pos_t), rot2(psi_t), np.array(v_t), w_t)
        state, out = mpf_step(p, Circle(20.0), state, pose, tgt, dt if k else 0.0)
        assert np.all(np.isfinite(out.u_sat))
        assert 0.3 <= out.u_sat[0] <= 2.5 and -0.6 <= out.u_sat[1] <= 0.6
        assert math.isfinite(state.gamma)


def test_extreme_inputs_saturate_not_crash():
    u = laws.saturate(np.array([np.nan, np.inf]), np.array([0.0, -0.6]), np.array([2.5, 0.6]))
    assert np.array_equal(u, [0.0, 0.6])
    u = laws.saturate(np.array([-np.inf, -1e300]), np.array([0.5, -0.6]), np.array([2.5, 0.6]))
    assert np.array_equal(u, [0.5, -0.6])


@given(
    x0=st.tuples(st.floats(-15, 15), st.floats(-15, 15), st.floats(-10, 10)),
    euler=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), angle),
    which=st.sampled_from(["helix", "tilted"]),
    law=st.sampled_from(["nominal", "fosm", "fosm_do"]),
)
@settings(max_examples=12, deadline=None)
def test_3d_law_converges_from_random_initial_conditions(x0, euler, which, law):
    """The 3D law (n = 3, Delta_eps 3x4) drives e -> 0 around a moving target in the kinematic model (1)."""
    path = Helix(15.0, 4.0) if which == "helix" else TiltedCircle(15.0, 0.3)
    p = LawParams(
        k_p=np.diag([0.3, 0.3, 0.3]),
        epsilon_m=np.array([1.0, 0.0, 0.0]),
        law=law,
        rho_m_s=0.1,
        u_min=np.array([-3.0, -1.0, -1.0, -1.0]),
        u_max=np.array([3.0, 1.0, 1.0, 1.0]),
        k_eta=1.0,
    )
    ctl = MPFController(p, path)
    pos, rot = np.array(x0, dtype=float), rot3_from_euler(*euler)
    dt, t = 0.1, 0.0
    norms = []
    while t < 120.0:
        tgt = TargetState(np.array([0.5 * t, 0.0, 0.0]), np.eye(3), np.array([0.5, 0.0, 0.0]), np.zeros(3))
        out = ctl.step(VehiclePose(pos, rot), tgt, dt if t > 0 else 0.0)
        pos, rot = step_3d(pos, rot, out.u_sat, np.zeros(3), dt)
        norms.append(out.e_norm_m)
        t += dt
    assert norms[0] > 1.0 or max(norms[-100:]) < max(norms[0], 0.05)  # a start on the path (e = 0) stays near it
    assert max(norms[-100:]) < 0.05


@given(eta=st.floats(-50, 50), k_eta=st.floats(0.1, 10), gd=st.floats(0.1, 3), delta=st.floats(0.1, 5))
@settings(max_examples=200, deadline=None)
def test_g_err_variants_oppose_the_gradient_and_are_bounded(eta, k_eta, gd, delta):
    """Both g_err of Sec. III-C slow gamma when increasing it increases the error (eta > 0), and are bounded."""
    for g in (laws.g_err_sat(eta, k_eta), laws.g_err_smooth_dead_zone(eta, k_eta, gd, delta)):
        assert g * eta <= 0.0
    assert abs(laws.g_err_sat(eta, k_eta)) <= k_eta
    assert abs(laws.g_err_smooth_dead_zone(eta, k_eta, gd, delta)) <= 2 * k_eta * gd
    # the dead zone: small gradients barely move gamma
    assert abs(laws.g_err_smooth_dead_zone(0.01, k_eta, gd, 3.0)) < 0.01 * 2 * k_eta * gd * 0.02
