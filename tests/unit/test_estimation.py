"""Target estimators (Sec. IV-B): matrices as specified, sample handling, heading wrap, timeout.

Ground truth is closed-form (``tests/test_estimation_helpers.py``); noise from seeded generators.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
import scipy.linalg
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import predict as fp_predict
from filterpy.kalman import update as fp_update

from rmpf_link.config.loader import InvalidValue
from rmpf_link.config.estimator import EstimatorConfig
from rmpf_link.estimation import (
    COUNTER_NAMES,
    CoordinatedTurnEKF,
    PaperKalmanFilter,
    TargetMeasurement,
    UpdateResult,
    make_estimator,
)
from rmpf_link.estimation.ct_ekf import (
    CoordinatedTurnModel,
    IMMState,
    InteractingCTModel,
    mix_two,
    sinc_and_derivative,
)
from rmpf_link.estimation.paper_kf import PaperCVModel
from rmpf_link.model.geometry import rot_z
from rmpf_link.model.geometry import rot2, wrap_angle_rad
from tests.helpers.estimation import (
    ESTIMATOR_TYPES,
    PAPER_LOITER,
    STRAIGHT,
    Errors,
    Motion,
    config,
    estimator,
    measurement,
    track,
    warmed_up,
)


def meas(t, x=0.0, y=0.0, heading=0.0, seq=None, z=None):
    pos = [x, y] if z is None else [x, y, z]
    return TargetMeasurement(t_s=t, pos_ned_m=np.array(pos), heading_rad=heading, seq=seq)


def same_estimate(a, b, tol=0.0):
    assert a.status == b.status
    assert a.t_s == pytest.approx(b.t_s, abs=tol)
    np.testing.assert_allclose(a.pos_ned_m, b.pos_ned_m, rtol=0, atol=tol)
    np.testing.assert_allclose(a.vel_ned_m_s, b.vel_ned_m_s, rtol=0, atol=tol)
    assert abs(wrap_angle_rad(a.heading_rad - b.heading_rad)) <= tol
    assert a.yaw_rate_rad_s == pytest.approx(b.yaw_rate_rad_s, abs=tol)
    np.testing.assert_allclose(a.cov, b.cov, rtol=0, atol=tol)


# ----------------------------------------------------------------------------- paper filter matrices


@pytest.mark.parametrize("dt", [0.1, 0.37, 1.0, 2.5])
def test_paper_F_and_Q_are_the_cv_model_with_filterpy_white_acceleration(dt):
    F, Q = PaperCVModel(EstimatorConfig()).transition(dt)
    F_expected = np.eye(6)
    F_expected[0, 3] = F_expected[1, 4] = F_expected[2, 5] = dt
    np.testing.assert_array_equal(F, F_expected)
    # F is the matrix exponential of the continuous CV model
    A = np.zeros((6, 6))
    A[0, 3] = A[1, 4] = A[2, 5] = 1.0
    np.testing.assert_allclose(F, scipy.linalg.expm(A * dt), rtol=0, atol=1e-15)
    Q_expected = np.zeros((6, 6))
    for (i, j), var in zip(((0, 3), (1, 4), (2, 5)), (0.1, 0.1, 1e-4)):
        block = Q_discrete_white_noise(2, dt, var)
        Q_expected[np.ix_([i, j], [i, j])] = block
    np.testing.assert_array_equal(Q, Q_expected)


def test_paper_transition_cache_follows_dt():
    model = PaperCVModel(EstimatorConfig())
    for dt in (0.1, 0.2, 0.1, 0.05):
        F, Q = model.transition(dt)
        assert F[0, 3] == dt
        assert Q[3, 3] == pytest.approx(0.1 * dt**2, rel=1e-15)


def test_paper_R_P0_and_first_sample_initialisation():
    model = PaperCVModel(EstimatorConfig())
    np.testing.assert_array_equal(model.R, np.diag([0.1, 0.1, 1e-4]))
    np.testing.assert_array_equal(model.P0, np.diag([2.0**2, 2.0**2, 1.0**2, 0.1**2, 0.1**2, 0.1**2]))
    est = PaperKalmanFilter(EstimatorConfig())
    assert est.update(meas(3.0, 12.0, -4.0, 2.5)) is UpdateResult.FUSED
    e = est.estimate(3.0)
    assert e.status == "tracking" and e.t_s == 3.0 and e.age_s == 0.0
    np.testing.assert_array_equal(e.pos_ned_m, [12.0, -4.0, 0.0])
    assert e.heading_rad == 2.5
    np.testing.assert_array_equal(e.vel_ned_m_s, np.zeros(3))
    assert e.yaw_rate_rad_s == 0.0
    np.testing.assert_array_equal(e.cov, model.P0)


def test_paper_filter_equals_filterpy_predict_update_with_H_selecting_pose():
    """Same x and P as filterpy's functional predict/update with H = [I_3 0], R, F, Q as specified."""
    cfg = EstimatorConfig()
    model = PaperCVModel(cfg)
    rng = np.random.default_rng(7)
    H = np.hstack([np.eye(3), np.zeros((3, 3))])
    s = model.initial(np.array([1.0, 2.0]), 0.3)
    x_ref, P_ref = s[0].copy(), s[1].copy()
    for _ in range(40):
        dt = float(rng.uniform(0.05, 1.5))
        F, Q = model.transition(dt)
        s = model.predict(s, dt)
        x_ref, P_ref = fp_predict(x_ref, P_ref, F, Q)
        z = np.array([x_ref[0], x_ref[1], x_ref[2]]) + rng.normal(0, [0.3, 0.3, 0.01])
        s = model.update(s, z[:2], float(z[2]))
        x_ref, P_ref = fp_update(x_ref, P_ref, z, model.R, H)
        np.testing.assert_allclose(s[0], x_ref, rtol=0, atol=1e-10)
        np.testing.assert_allclose(s[1], P_ref, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- CT-EKF model


def ct_model(**changes):
    return CoordinatedTurnModel(config("ct_ekf", **changes), 1e-3, 1e-5)


def ct_ode(x):
    _, _, psi, u, r, cn, ce = x
    return np.array([u * math.cos(psi) + cn, u * math.sin(psi) + ce, r, 0.0, 0.0, 0.0, 0.0])


def rk4(x, dt, steps=2000):
    h = dt / steps
    x = np.array(x, dtype=float)
    for _ in range(steps):
        k1 = ct_ode(x)
        k2 = ct_ode(x + 0.5 * h * k1)
        k3 = ct_ode(x + 0.5 * h * k2)
        k4 = ct_ode(x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


CT_STATES = [
    [3.0, -2.0, 0.4, 1.5, 0.0, 0.1, -0.2],
    [3.0, -2.0, 0.4, 1.5, 1e-9, 0.1, -0.2],
    [3.0, -2.0, -3.0, 1.0, -1.0 / 60.0, 0.0, 0.0],
    [0.0, 0.0, 3.1, 2.0, 0.5, -0.3, 0.2],
    [0.0, 0.0, 1.0, -0.7, -0.9, 0.0, 0.0],
]


@pytest.mark.parametrize("x", CT_STATES)
@pytest.mark.parametrize("dt", [0.1, 2.0])
def test_ct_transition_is_the_exact_solution_of_the_turn(x, dt):
    x_new, _, _ = ct_model().transition(np.array(x), dt)
    ref = rk4(x, dt)
    ref[2] = wrap_angle_rad(ref[2])
    np.testing.assert_allclose(x_new, ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("x", CT_STATES)
@pytest.mark.parametrize("dt", [0.1, 2.0])
def test_ct_jacobian_matches_finite_differences(x, dt):
    model = ct_model()
    x = np.array(x)
    _, F, _ = model.transition(x, dt)
    eps = 1e-6
    for j in range(7):
        dx = np.zeros(7)
        dx[j] = eps
        fp, _, _ = model.transition(x + dx, dt)
        fm, _, _ = model.transition(x - dx, dt)
        diff = fp - fm
        diff[2] = wrap_angle_rad(diff[2])
        np.testing.assert_allclose(F[:, j], diff / (2 * eps), rtol=0, atol=1e-6)


def test_ct_straight_line_limit_is_continuous():
    model = ct_model()
    x0 = np.array([1.0, 2.0, 0.7, 1.3, 0.0, 0.05, 0.0])
    x1 = x0.copy()
    x1[4] = 1e-13
    for a, b in zip(model.transition(x0, 1.0), model.transition(x1, 1.0)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-11)
    # the straight line itself
    f, _, _ = model.transition(x0, 1.0)
    np.testing.assert_allclose(f[:2], [1.0 + 1.3 * math.cos(0.7) + 0.05, 2.0 + 1.3 * math.sin(0.7)], atol=1e-15)


@pytest.mark.parametrize("a", [0.0, 1e-8, 1e-4, 0.0099999, 0.0100001, 0.3, 2.0, -0.05])
def test_sinc_and_derivative(a):
    s, ds = sinc_and_derivative(a)
    if a == 0.0:
        assert (s, ds) == (1.0, 0.0)
        return
    # reference: the series summed far, or the closed form away from 0
    if abs(a) < 0.1:
        terms = range(12)
        s_ref = sum((-1) ** k * a ** (2 * k) / math.factorial(2 * k + 1) for k in terms)
        ds_ref = sum((-1) ** k * 2 * k * a ** (2 * k - 1) / math.factorial(2 * k + 1) for k in terms if k)
    else:
        s_ref, ds_ref = math.sin(a) / a, (a * math.cos(a) - math.sin(a)) / a**2
    assert s == pytest.approx(s_ref, rel=1e-14)
    assert ds == pytest.approx(ds_ref, rel=1e-10)


def test_ct_process_noise_equals_van_loan_on_a_straight_line():
    """With r = 0 the linearised motion is time-invariant and Q must equal its exact integral."""
    model = CoordinatedTurnModel(config("ct_ekf", ct_current_psd_m2_s3=3e-4), 2e-3, 5e-4)
    psi, u, dt = 0.6, 1.7, 1.3
    x = np.array([0.0, 0.0, psi, u, 0.0, 0.0, 0.0])
    _, _, Q = model.transition(x, dt)
    A = np.zeros((7, 7))
    A[0, 2], A[1, 2] = -u * math.sin(psi), u * math.cos(psi)
    A[0, 3], A[1, 3] = math.cos(psi), math.sin(psi)
    A[0, 5] = A[1, 6] = 1.0
    A[2, 4] = 1.0
    Qc = np.diag([0, 0, 0, 2e-3, 5e-4, 3e-4, 3e-4])
    M = np.block([[-A, Qc], [np.zeros((7, 7)), A.T]]) * dt
    E = scipy.linalg.expm(M)
    Q_ref = E[7:, 7:].T @ E[:7, 7:]
    np.testing.assert_allclose(Q, Q_ref, rtol=1e-9, atol=1e-14)


@pytest.mark.parametrize("x", CT_STATES)
def test_ct_process_noise_is_symmetric_psd(x):
    _, _, Q = ct_model().transition(np.array(x), 1.0)
    np.testing.assert_array_equal(Q, Q.T)
    assert np.linalg.eigvalsh(Q).min() >= -1e-15


def test_ct_measurement_and_initial_covariance():
    cfg = config("ct_ekf")
    model = CoordinatedTurnModel(cfg, 1e-3, 1e-5)
    np.testing.assert_array_equal(model.R, np.diag([0.1, 0.1, 1e-4]))
    np.testing.assert_array_equal(model.P0, np.diag([2.0**2, 2.0**2, 1.0**2, 2.0**2, 0.1**2, 0.3**2, 0.3**2]))
    x, P = model.initial(np.array([5.0, 6.0]), 4.0)
    np.testing.assert_array_equal(x, [5.0, 6.0, wrap_angle_rad(4.0), 0, 0, 0, 0])


def test_mix_two_averages_headings_across_the_wrap():
    a = (np.array([0, 0, math.pi - 0.1, 1, 0, 0, 0.0]), np.eye(7))
    b = (np.array([2, 0, -math.pi + 0.1, 1, 0, 0, 0.0]), 2 * np.eye(7))
    x, P = mix_two(a, b, 0.5, a[0][2])
    assert abs(wrap_angle_rad(x[2] - math.pi)) < 1e-12
    assert x[0] == pytest.approx(1.0)
    assert P[0, 0] == pytest.approx(1.5 + 0.25 * 4)  # mean cov + spread
    assert P[2, 2] == pytest.approx(1.5 + 0.25 * 0.04)
    x1, P1 = mix_two(a, b, 1.0, 0.0)
    np.testing.assert_allclose(x1, a[0], atol=1e-15)
    np.testing.assert_array_equal(P1, a[1])


@pytest.mark.parametrize("mu", [(1.0, 0.0), (0.0, 1.0)])
def test_imm_model_probabilities_never_lock_out(mu):
    model = InteractingCTModel(config("ct_ekf"))
    s = model.initial(np.array([0.0, 0.0]), 0.0)
    s = IMMState(s.filters, np.array(mu), 0.0)  # a certain model and no time to switch
    for z in ([0.0, 0.0], [1e4, -1e4], [0.1, 0.0]):
        s = model.update(s, np.array(z), 3.0)
        assert np.all(np.isfinite(s.mu)) and s.mu.sum() == pytest.approx(1.0)
        assert all(np.all(np.isfinite(f[0])) for f in s.filters)


def test_imm_switches_to_the_manoeuvre_model_in_a_sharp_turn():
    straight = Motion((0.0, 0.0), 0.3, 1.0, 0.0)
    t_turn = 150.0
    turn = Motion(tuple(straight.position(t_turn)), 0.3, 1.0, 0.15)
    est = CoordinatedTurnEKF(config("ct_ekf"))
    rng = np.random.default_rng(11)
    manoeuvre = []
    for k in range(int(170 * 10) + 1):
        t = k / 10
        est.predict(t)
        if k % 10 == 0:
            m = measurement(turn, t - t_turn, rng) if t >= t_turn else measurement(straight, t, rng)
            assert est.update(TargetMeasurement(t, m.pos_ned_m, m.heading_rad)) is UpdateResult.FUSED
        if t == 149.0:
            assert est.model_probabilities[0] > 0.8  # steady cruise
        manoeuvre.append(est.model_probabilities[1])
    assert max(manoeuvre[1500:1600]) > 0.5  # within 10 s of the turn starting
    assert est.estimate(170.0).yaw_rate_rad_s == pytest.approx(0.15, abs=0.02)


# ----------------------------------------------------------------------------- sample handling


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_make_estimator_and_uninitialised_estimate(kind):
    est = make_estimator(config(kind))
    assert isinstance(est, PaperKalmanFilter if kind == "paper" else CoordinatedTurnEKF)
    assert set(est.counters) == set(COUNTER_NAMES) and not any(est.counters.values())
    e = est.estimate(5.0)
    assert e.status == "uninitialised" and e.age_s == math.inf
    np.testing.assert_array_equal(e.pos_ned_m, np.zeros(3))
    np.testing.assert_array_equal(e.cov, est.model.initial_cov())


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_duplicates_are_dropped_and_counted(kind):
    est, twin = warmed_up(kind), warmed_up(kind)
    good = TargetMeasurement(10.5, STRAIGHT.position(10.5), STRAIGHT.heading(10.5), seq=4)
    assert est.update(meas(10.0, 99.0, 99.0, 1.0)) is UpdateResult.DUPLICATE  # same source time as the last
    assert est.update(good) is UpdateResult.FUSED
    assert est.update(meas(10.7, 99.0, 99.0, 0.0, seq=4)) is UpdateResult.DUPLICATE  # same seq as the last
    assert est.update(meas(9.0, 99.0, 99.0, 1.0)) is UpdateResult.DUPLICATE  # a recently fused one again
    assert est.counters["duplicates"] == 3 and est.counters["out_of_order"] == 0
    twin.update(good)
    same_estimate(est.estimate(10.5), twin.estimate(10.5))  # exactly as if never received


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_out_of_order_and_too_old_samples_leave_the_state_unchanged(kind):
    est = warmed_up(kind, t_end=16.5)  # last fused at 16.0, filter time 16.5
    ref = est.estimate(16.5)
    assert est.update(meas(15.5, 50.0, 50.0, 2.0)) is UpdateResult.OUT_OF_ORDER
    same_estimate(est.estimate(16.5), ref)
    est.predict(22.0)  # history reaches back to 17.0
    ref = est.estimate(22.0)
    assert est.update(meas(16.9, 50.0, 50.0, 2.0)) is UpdateResult.TOO_OLD
    same_estimate(est.estimate(22.0), ref)
    assert est.update(meas(17.1, 20.0, -20.0, 1.0)) is UpdateResult.FUSED_LATE
    assert (est.counters["out_of_order"], est.counters["too_old"], est.counters["fused_late"]) == (1, 1, 1)


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_no_history_means_every_late_sample_is_too_old(kind):
    est = warmed_up(kind, t_end=5.0, history_s=0.0)
    est.predict(5.05)
    assert est.update(meas(5.01, 5.0, 0.0)) is UpdateResult.TOO_OLD
    assert est.update(meas(5.05, 5.0, 0.0)) is UpdateResult.FUSED


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
@pytest.mark.parametrize("offset_s", [0.0, 0.25])
@pytest.mark.parametrize("latency_ticks", [1, 4, 9])
def test_late_sample_is_fused_at_its_source_time(kind, offset_s, latency_ticks):
    """Delivering every sample ``latency_ticks`` ticks late gives the on-time result (1e-9)."""
    rng = np.random.default_rng(21)
    samples = [measurement(PAPER_LOITER, k + offset_s, rng, seq=k) for k in range(40)]
    on_time, late = estimator(kind), estimator(kind)
    compared = 0
    for j in range(int(41 * 10)):
        t = j / 10
        for est in (on_time, late):
            est.predict(t)
        arrived = []
        for m in samples:
            lead_ticks = (m.t_s - t) * 10
            if -1e-6 <= lead_ticks < 1.0 - 1e-6:  # on time: the filter is at or before the source time
                assert on_time.update(m) is UpdateResult.FUSED
            if latency_ticks - 1e-6 <= -lead_ticks < latency_ticks + 1.0 - 1e-6:
                arrived.append(m)
        for m in arrived:
            expected = UpdateResult.FUSED if m.seq == 0 else UpdateResult.FUSED_LATE  # the first initialises
            assert late.update(m) is expected
            if on_time.counters["fused"] == late.counters["fused"] + late.counters["fused_late"]:
                same_estimate(late.estimate(t), on_time.estimate(t), tol=1e-9)  # both have the same samples
                compared += 1
    assert late.counters["fused_late"] == 39
    assert compared >= (40 if latency_ticks * 0.1 + offset_s < 1.0 else 0)
    same_estimate(late.estimate(41.0), on_time.estimate(41.0), tol=1e-9)


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_sample_ahead_of_the_filter_time_and_no_backward_prediction(kind):
    est = warmed_up(kind, t_end=5.0)
    assert est.update(measurement(STRAIGHT, 5.37, np.random.default_rng(1))) is UpdateResult.FUSED
    ahead = est.estimate(5.37)
    assert ahead.t_s == 5.37
    est.predict(5.3)  # earlier than the filter time: no-op
    same_estimate(est.estimate(5.37), ahead)
    est.predict(5.4)
    e = est.estimate(5.4)
    assert e.t_s == 5.4
    assert e.pos_ned_m[0] == pytest.approx(ahead.pos_ned_m[0] + 0.03 * ahead.vel_ned_m_s[0], abs=1e-3)


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_gaps_shorter_than_the_timeout_keep_tracking(kind):
    est = estimator(kind)
    rng = np.random.default_rng(4)
    gaps = [(60.0, 65.0), (90.0, 99.0), (130.0, 132.0)]  # no samples strictly inside
    delivered = 0
    for k in range(160 * 10 + 1):
        t = k / 10
        est.predict(t)
        if k % 10 == 0 and not any(a < t < b for a, b in gaps):
            assert est.update(measurement(STRAIGHT, t, rng)).accepted
            delivered += 1
        for a, b in gaps:
            if abs(t - (b - 0.1)) < 1e-9:  # just before the data returns
                e = est.estimate(t)
                assert e.status == "tracking" and e.age_s == pytest.approx(b - 0.1 - a, abs=1e-9)
                assert np.linalg.norm(e.pos_ned_m[:2] - STRAIGHT.position(t)) < 1.5
                assert np.linalg.norm(e.vel_ned_m_s[:2] - STRAIGHT.velocity(t)) < 0.35
    assert est.counters["fused"] == delivered and est.counters["timeouts"] == 0


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_timeout_falls_back_to_the_last_received_pose_and_reacquires(kind):
    """Without coasting (coast_s 0) the paper's fallback at the timeout (coasting: test_estimation_coasting.py)."""
    est = warmed_up(kind, t_end=30.0, motion=PAPER_LOITER, coast_s=0.0)
    rng = np.random.default_rng(9)
    last = measurement(PAPER_LOITER, 31.0, rng)
    assert est.update(last) is UpdateResult.FUSED
    for k in range(311, 411):
        est.predict(k / 10)
    assert est.estimate(41.0).status == "tracking"  # age exactly the timeout: still tracking
    for k in range(411, 500):
        t = k / 10
        est.predict(t)
        e = est.estimate(t)
        assert e.status == "lost"
        np.testing.assert_array_equal(e.pos_ned_m, [last.pos_ned_m[0], last.pos_ned_m[1], 0.0])  # raw, not filtered
        assert e.heading_rad == last.heading_rad
        np.testing.assert_array_equal(e.vel_ned_m_s, np.zeros(3))
        assert e.yaw_rate_rad_s == 0.0
        assert e.age_s == pytest.approx(t - 31.0)
    assert est.counters["timeouts"] == 1  # once per outage
    back = measurement(PAPER_LOITER, 50.0, rng)
    est.predict(50.0)
    assert est.update(back) is UpdateResult.REACQUIRED
    e = est.estimate(50.0)
    assert e.status == "tracking" and e.age_s == 0.0
    # re-initialised from the sample (IMM: a mixture of identical components, so up to rounding)
    np.testing.assert_allclose(e.pos_ned_m[:2], back.pos_ned_m, rtol=1e-15, atol=0)
    np.testing.assert_allclose(e.vel_ned_m_s, np.zeros(3), rtol=0, atol=0)
    np.testing.assert_allclose(e.cov, est.model.initial_cov(), rtol=1e-15, atol=0)
    assert est.counters["reacquired"] == 1
    est.predict(61.0)
    assert est.estimate(61.0).status == "lost"
    assert est.counters["timeouts"] == 2


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_outage_seen_only_by_update_counts_one_timeout(kind):
    est = warmed_up(kind, t_end=10.0, coast_s=0.0)
    for k in range(101, 260):
        est.predict(k / 10)
    assert est.update(meas(26.0, 26.0, 0.0, z=3.0)) is UpdateResult.REACQUIRED
    assert est.counters["timeouts"] == 1
    e = est.estimate(26.0)
    assert e.status == "tracking" and e.pos_ned_m[2] == 3.0
    est.predict(37.0)
    lost = est.estimate(37.0)
    assert lost.status == "lost" and lost.pos_ned_m[2] == 3.0  # raw z of the last sample
    assert est.counters["timeouts"] == 2


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_invalid_samples_are_dropped(kind):
    est = warmed_up(kind, t_end=3.0)
    ref = est.estimate(3.0)
    for bad in (meas(math.nan, 1.0, 1.0), meas(3.5, math.inf, 0.0), meas(3.5, 0.0, 0.0, math.nan)):
        assert est.update(bad) is UpdateResult.INVALID
    assert est.counters["invalid"] == 3
    same_estimate(est.estimate(3.0), ref)


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_reset_returns_to_uninitialised(kind):
    est = warmed_up(kind, t_end=3.0)
    est.reset()
    assert est.estimate(3.0).status == "uninitialised" and not any(est.counters.values())
    assert est.update(meas(1.0, 1.0, 2.0)) is UpdateResult.FUSED  # time restarts too


# ----------------------------------------------------------------------------- heading wrap


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_heading_due_south_with_samples_on_both_sides_of_the_wrap(kind):
    south = Motion((0.0, 0.0), math.pi, 1.0, 0.0)
    est = estimator(kind)
    errs = track(est, south, 120.0, seed=2, settle_s=20.0)
    assert np.max(np.abs(errs.heading_rad)) < 0.045
    assert Errors.rms(errs.yaw_rate_rad_s) < 0.004
    assert Errors.rms(errs.vel_m_s) < 0.2
    e = est.estimate(120.0)
    assert -math.pi <= e.heading_rad < math.pi


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_heading_turning_through_south_stays_continuous(kind):
    turn = Motion((0.0, 0.0), math.pi - 0.8, 1.0, 0.02)  # crosses +-pi at t = 40 s
    est = estimator(kind)
    rng = np.random.default_rng(8)
    headings, rates = [], []
    for k in range(100 * 10 + 1):
        t = k / 10
        est.predict(t)
        if k % 10 == 0:
            est.update(measurement(turn, t, rng))
        e = est.estimate(t)
        assert -math.pi <= e.heading_rad < math.pi
        if t >= 10.0:
            assert abs(wrap_angle_rad(e.heading_rad - turn.heading(t))) < 0.04
            headings.append(e.heading_rad)
        if t >= 50.0:
            rates.append(e.yaw_rate_rad_s)
    steps = np.abs([wrap_angle_rad(b - a) for a, b in zip(headings, headings[1:])])
    assert steps.max() < 0.03  # no 2 pi jumps in the estimate (true change per tick is 0.002)
    assert np.unwrap(headings)[-1] - np.unwrap(headings)[0] == pytest.approx(0.02 * 90.0, abs=0.05)
    assert np.mean(rates) == pytest.approx(0.02, abs=0.003)


# ----------------------------------------------------------------------------- depth, output


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_measured_depth_runs_its_own_cv_filter(kind):
    est = estimator(kind)
    rng = np.random.default_rng(3)
    for k in range(60 * 10 + 1):
        t = k / 10
        est.predict(t)
        if k % 10 == 0:
            m = measurement(STRAIGHT, t, rng)
            if t >= 5.0:  # z only from 5 s on: 20 m, rising at 0.1 m/s
                m = TargetMeasurement(t, np.append(m.pos_ned_m, 20.0 - 0.1 * t + rng.normal(0, 0.05)), m.heading_rad)
            est.update(m)
        if t < 5.0:
            assert est.estimate(t).pos_ned_m[2] == 0.0 and est.estimate(t).vel_ned_m_s[2] == 0.0
    e = est.estimate(60.0)
    assert e.pos_ned_m[2] == pytest.approx(14.0, abs=0.3)
    assert e.vel_ned_m_s[2] == pytest.approx(-0.1, abs=0.1)


def test_target_state_for_the_law():
    cov = np.eye(6)
    from rmpf_link.estimation.types import TargetEstimate

    e = TargetEstimate(1.0, np.array([1.0, 2.0, 3.0]), 0.7, np.array([0.5, -0.5, 0.1]), -0.02, cov, "tracking", 0.1)
    s2 = e.target_state(2)
    np.testing.assert_array_equal(s2.pos_ned_m, [1.0, 2.0])
    np.testing.assert_array_equal(s2.rot, rot2(0.7))
    np.testing.assert_array_equal(s2.vel_ned_m_s, [0.5, -0.5])
    assert s2.omega_rad_s == -0.02
    s3 = e.target_state(3)
    np.testing.assert_array_equal(s3.pos_ned_m, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(s3.rot, rot_z(0.7))
    np.testing.assert_array_equal(s3.rot[:2, :2], rot2(0.7))
    np.testing.assert_allclose(s3.rot @ s3.rot.T, np.eye(3), atol=1e-15)
    np.testing.assert_array_equal(s3.omega_rad_s, [0.0, 0.0, -0.02])
    with pytest.raises(ValueError):
        e.target_state(4)


def test_measurement_shape_is_checked():
    with pytest.raises(ValueError):
        TargetMeasurement(0.0, np.zeros(4), 0.0)
    assert TargetMeasurement(0.0, [1, 2], 0.0).pos_ned_m.dtype == float


@pytest.mark.parametrize(
    "field, value",
    [("ct_cruise_speed_psd_m2_s3", 0.0), ("ct_manoeuvre_yaw_rate_psd_rad2_s3", -1.0), ("ct_cruise_sojourn_s", 0.0),
     ("ct_current_psd_m2_s3", -1e-9), ("ct_init_std_speed_m_s", 0.0), ("ct_init_std_current_m_s", -0.1)],
)
def test_ct_config_is_validated(field, value):
    with pytest.raises(InvalidValue) as exc:
        config("ct_ekf", **{field: value})
    assert exc.value.field == field


def test_ct_drift_states_can_be_disabled():
    est = estimator("ct_ekf", ct_current_psd_m2_s3=0.0, ct_init_std_current_m_s=0.0)
    track(est, PAPER_LOITER, 60.0, seed=1, settle_s=0.0)
    np.testing.assert_array_equal(est.drift_ned_m_s, [0.0, 0.0])



@given(
    z=st.floats(-50, 50), vz=st.floats(-3, 3), dt=st.floats(1e-4, 2.0), z_meas=st.floats(-60, 60),
    p00=st.floats(1e-4, 10), p11=st.floats(1e-4, 10), rho=st.floats(-0.99, 0.99),
)
def test_depth_filter_closed_form_equals_filterpy(z, vz, dt, z_meas, p00, p11, rho):
    """The depth filter's written-out 2 x 2 predict and update are filterpy's ``predict`` with
    F(dt), Q(dt) and Joseph-form ``update`` with H = [1 0]; P stays exactly symmetric."""
    from rmpf_link.estimation.kalman import DepthFilter

    cfg = EstimatorConfig()
    f = DepthFilter(cfg)
    p01 = rho * math.sqrt(p00 * p11)
    s0 = (np.array([z, vz]), np.array([[p00, p01], [p01, p11]]))
    F = np.array([[1.0, dt], [0.0, 1.0]])
    x_ref, p_ref = fp_predict(s0[0], s0[1], F, Q_discrete_white_noise(2, dt, cfg.process_var_depth))
    x, p = f.predict(s0, dt)
    assert np.allclose(x, x_ref, rtol=1e-12, atol=1e-12)
    assert np.allclose(p, p_ref, rtol=1e-12, atol=1e-12) and p[0, 1] == p[1, 0]
    x_ref, p_ref = fp_update(s0[0], s0[1], np.array([z_meas]), np.array([[cfg.meas_var_pos_m2]]), np.array([[1.0, 0.0]]))
    x, p = f.update(s0, z_meas)
    assert np.allclose(x, x_ref, rtol=1e-9, atol=1e-9)
    assert np.allclose(p, p_ref, rtol=1e-9, atol=1e-9) and p[0, 1] == p[1, 0]
