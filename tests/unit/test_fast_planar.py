"""The scalar fast path gives the numbers of ``controller.mpf_step`` (to 1e-12) for every law and path."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.config import Config
from rmpf_link.control.params import LawParams
from rmpf_link.control.step import MPFController, StepOutput, mpf_step
from rmpf_link.model.poses import TargetState, VehiclePose
from rmpf_link.control.planar import FastPlanarController, FastState, planar_law, planar_step
from rmpf_link.control.planar_ops import path_evaluator
from rmpf_link.model.geometry import rot2
from rmpf_link.model.paths import Circle, Ellipse, FixedPoint, Lemniscate, Line

LAWS = ("nominal", "fosm", "fosm_do")
PATHS = {
    "circle_ccw": Circle(20.0),
    "circle_cw_phase": Circle(15.0, 1.1, "cw"),
    "ellipse": Ellipse(25.0, 15.0, 0.3),
    "lemniscate": Lemniscate(20.0, -0.4, "cw"),
    "line": Line((3.0, -2.0), (1.0, 2.0)),
    "point": FixedPoint((-20.0, 5.0)),
}
ARRAY_FIELDS = ("u_sat", "u_raw", "e_v", "w_v", "d_hat_body", "d_v_hat_ned_m_s", "p_d_ned_m")
SCALAR_FIELDS = ("e_norm_m", "gamma", "gamma_dot", "g_err", "eta", "d_w_hat_rad_s")
TOL = 1e-12


def assert_same(a: StepOutput, b: StepOutput) -> None:
    for f in ARRAY_FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape == (2,), f
        np.testing.assert_allclose(y, x, rtol=TOL, atol=TOL, err_msg=f)
    for f in SCALAR_FIELDS:
        assert getattr(b, f) == pytest.approx(getattr(a, f), rel=TOL, abs=TOL), f


def params_for(law: str, g_err: str = "sat", eps: tuple[float, float] = (1.0, 0.0), kp01: float = 0.0) -> LawParams:
    base = Config().controller
    kp = ((0.2, kp01), (kp01, 0.3))
    return LawParams.from_config(replace(base, law=law, g_err=g_err, epsilon_m=eps, k_p=kp))


coord = st.floats(-300.0, 300.0)
angle = st.floats(-7.0, 7.0)
speed = st.floats(-3.0, 3.0)
step_input = st.tuples(
    coord, coord, angle,  # vehicle
    coord, coord, angle, speed, speed, st.floats(-0.2, 0.2),  # target
    st.floats(0.01, 0.5),  # dt
    st.tuples(st.floats(-1.0, 4.0), st.floats(-1.5, 1.5)),  # command actually sent (ramped, overridden)
)  # fmt: skip


def _inputs(x: tuple) -> tuple[VehiclePose, TargetState, float, np.ndarray]:
    vn, ve, psi, tn, te, tpsi, tvn, tve, tw, dt, sent = x
    return (
        VehiclePose(np.array([vn, ve]), rot2(psi)),
        TargetState(np.array([tn, te]), rot2(tpsi), np.array([tvn, tve]), tw),
        dt,
        np.array(sent),
    )


@given(
    law=st.sampled_from(LAWS),
    path=st.sampled_from(sorted(PATHS)),
    g_err=st.sampled_from(["sat", "smooth_dead_zone"]),
    eps=st.sampled_from([(1.0, 0.0), (0.6, -0.4), (2.0, 0.5)]),
    kp01=st.sampled_from([0.0, 0.05]),
    gamma0=st.floats(-500.0, 500.0),
    steps=st.lists(step_input, min_size=1, max_size=4),
    override=st.booleans(),
)
@settings(max_examples=300, deadline=None)
def test_drop_in_matches_mpf_step(law, path, g_err, eps, kp01, gamma0, steps, override):
    """Random consecutive ticks (first with dt = 0), optionally with the sent command overridden as the daemon does."""
    params = params_for(law, g_err, eps, kp01)
    ref = MPFController(params, PATHS[path], gamma0)
    fast = FastPlanarController(params, PATHS[path], gamma0)
    for k, x in enumerate(steps):
        pose, target, dt, sent = _inputs(x)
        dt = 0.0 if k == 0 else dt
        assert_same(ref.step(pose, target, dt), fast.step(pose, target, dt))
        if override:
            ref.state = replace(ref.state, last_u_cmd=sent)
            fast.state = replace(fast.state, last_u_cmd=sent)
    assert fast.state.gamma == pytest.approx(ref.state.gamma, rel=TOL, abs=TOL)


@given(law=st.sampled_from(LAWS), x=step_input, y=step_input, gamma0=st.floats(-100.0, 100.0))
@settings(max_examples=200, deadline=None)
def test_pure_step_matches_mpf_step_from_a_given_state(law, x, y, gamma0):
    """From a state with observers running (set through ``state``), one pure tick equals mpf_step."""
    params = params_for(law)
    path = Circle(20.0)
    ref = MPFController(params, path, gamma0)
    pose0, target0, _, sent = _inputs(x)
    ref.step(pose0, target0, 0.0)
    ref.state = replace(ref.state, last_u_cmd=sent)
    fast = FastPlanarController(params, path)
    fast.state = ref.state
    pose, target, dt, _ = _inputs(y)
    new_ref, out_ref = mpf_step(params, path, ref.state, pose, target, dt)
    c, s = float(pose.rot[0, 0]), float(pose.rot[1, 0])
    tp, tr, tv = target.pos_ned_m, target.rot, target.vel_ned_m_s
    new, out = planar_step(
        planar_law(params), path_evaluator(path), fast.fast_state, float(pose.pos_ned_m[0]), float(pose.pos_ned_m[1]),
        c, s, float(tp[0]), float(tp[1]), float(tr[0, 0]), float(tr[1, 0]), float(tv[0]), float(tv[1]),
        float(target.omega_rad_s), dt,
    )  # fmt: skip
    assert out.speed_cmd_m_s == pytest.approx(float(out_ref.u_sat[0]), rel=TOL, abs=TOL)
    assert out.yaw_rate_cmd_rad_s == pytest.approx(float(out_ref.u_sat[1]), rel=TOL, abs=TOL)
    assert new.gamma == pytest.approx(new_ref.gamma, rel=TOL, abs=TOL)
    if law == "fosm_do":
        assert new_ref.observer is not None
        np.testing.assert_allclose([new.d_v_hat_n_m_s, new.d_v_hat_e_m_s], new_ref.observer.d_v_hat_ned_m_s, rtol=TOL, atol=TOL)
        dpsi = math.remainder(new.heading_hat_rad - new_ref.observer.heading_hat_rad, 2 * math.pi)
        assert abs(dpsi) <= TOL
    else:
        assert new_ref.observer is None and not new.observer_started


def test_saturation_handles_nan_and_infinity_like_mpf_step():
    params = params_for("fosm_do")
    path = Circle(20.0)
    for bad in (math.nan, math.inf, -math.inf):
        target = TargetState(np.array([0.0, 0.0]), rot2(0.0), np.array([bad, 0.0]), 0.0)
        pose = VehiclePose(np.array([10.0, 0.0]), rot2(1.0))
        with np.errstate(invalid="ignore"):
            ref = MPFController(params, path).step(pose, target, 0.0)
        fast = FastPlanarController(params, path).step(pose, target, 0.0)
        np.testing.assert_array_equal(fast.u_sat, ref.u_sat)
        assert np.all(fast.u_sat >= params.u_min) and np.all(fast.u_sat <= params.u_max)


def test_long_closed_run_stays_equal_and_state_round_trips():
    """200 ticks on a unicycle about a moving target: still 1e-12 apart; ``state`` read/write is lossless."""
    params = params_for("fosm_do")
    path = Circle(20.0)
    ref, fast = MPFController(params, path), FastPlanarController(params, path)
    x, y, psi = 40.0, -10.0, 0.5
    for k in range(200):
        t = 0.1 * k
        target = TargetState(np.array([t, 0.5 * t]), rot2(0.46), np.array([1.0, 0.5]), 0.0)
        pose = VehiclePose(np.array([x, y]), rot2(psi))
        a, b = ref.step(pose, target, 0.1 if k else 0.0), fast.step(pose, target, 0.1 if k else 0.0)
        assert_same(a, b)
        fast.state = fast.state  # round trip
        x, y, psi = x + 0.1 * a.u_sat[0] * math.cos(psi) + 0.01, y + 0.1 * a.u_sat[0] * math.sin(psi), psi + 0.1 * a.u_sat[1]
    assert FastState(0.0).gamma == 0.0


def test_set_last_command_equals_state_replace():
    params = params_for("fosm_do")
    path = Circle(20.0)
    a, b = FastPlanarController(params, path), FastPlanarController(params, path)
    pose = VehiclePose(np.array([30.0, 5.0]), rot2(0.2))
    target = TargetState(np.array([0.0, 0.0]), rot2(-1.0), np.array([0.3, 0.1]), 0.01)
    for fc in (a, b):
        fc.step(pose, target, 0.0)
    a.state = replace(a.state, last_u_cmd=np.array([1.25, -0.1]))
    b.set_last_command(np.array([1.25, -0.1]))
    assert a.fast_state == b.fast_state


def test_rejects_3d():
    params = LawParams.from_config(replace(Config().controller, epsilon_m=(1.0, 0.0, 0.0), k_p=(0.2, 0.2, 0.2)))
    with pytest.raises(ValueError):
        planar_law(params)
