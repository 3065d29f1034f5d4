"""What the law gets with ``estimator.smoothing: blend``: no step at a fix, C1, converges to the filter, the lag bound.

Fixes are synthesised from closed-form trajectories with the paper's noise (``tests/helpers/estimation.py``);
the bounds checked are the ones derived in ``rmpf_link/estimation/smoothing.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest

from rmpf_link.config.loader import InvalidValue
from rmpf_link.config.estimator import EstimatorConfig
from rmpf_link.estimation import TargetMeasurement, make_estimator
from rmpf_link.estimation.smoothing import Blend, CorrectionBlender, channels, hermite
from rmpf_link.estimation.types import Kinematics, TargetEstimate
from rmpf_link.model.geometry import wrap_angle_rad
from tests.helpers.estimation import ESTIMATOR_TYPES, PAPER_LOITER, Motion, measurement

T_S = 1.0  # the default blend time


def smoothed_estimator(kind: str, **changes: object):
    return make_estimator(replace(EstimatorConfig(), type=kind, smoothing="blend", smoothing_blend_s=T_S, **changes))


def law_q_w(e: TargetEstimate) -> tuple[np.ndarray, np.ndarray]:
    """``(q, w)`` of what the law gets."""
    assert e.smoothed is not None
    return channels(e.smoothed)


def filter_q_w(e: TargetEstimate) -> tuple[np.ndarray, np.ndarray]:
    return channels(Kinematics(e.pos_ned_m, e.heading_rad, e.vel_ned_m_s, e.yaw_rate_rad_s))


def diff_q(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = a - b
    d[3] = wrap_angle_rad(float(d[3]))
    return d


@dataclass
class Tick:
    t_s: float
    law_q: np.ndarray
    law_w: np.ndarray
    filt_q: np.ndarray
    filt_w: np.ndarray
    fix: bool  # a fix was fused at this tick
    d_q: np.ndarray | None = None  # the filter's jump at the fix (after minus before)
    d_w: np.ndarray | None = None


def run(kind: str, motion: Motion, duration_s: float, tick_hz: int, seed: int = 0, fix_every_s: float = 1.0,
        fixes_until_s: float = math.inf) -> list[Tick]:  # fmt: skip
    """Predict at ``tick_hz``; a noisy pose every ``fix_every_s`` (fused after the tick's predict, as the daemon does)."""
    est = smoothed_estimator(kind)
    rng = np.random.default_rng(seed)
    fix_ticks = int(round(fix_every_s * tick_hz))
    out = []
    for k in range(int(round(duration_s * tick_hz)) + 1):
        t = k / tick_hz
        est.predict(t)
        fix = k % fix_ticks == 0 and t <= fixes_until_s
        d_q = d_w = None
        if fix:
            before = est.estimate(t)
            est.update(measurement(motion, t, rng, seq=k))
            if before.status == "tracking":
                after = est.estimate(t)
                q0, w0 = filter_q_w(before)
                q1, w1 = filter_q_w(after)
                d_q, d_w = diff_q(q1, q0), w1 - w0
        e = est.estimate(t)
        if e.status != "tracking":
            continue
        lq, lw = law_q_w(e)
        fq, fw = filter_q_w(e)
        out.append(Tick(t, lq, lw, fq, fw, fix, d_q, d_w))
    return out


def steps(ticks: list[Tick], attr: str) -> np.ndarray:
    """|x(t_i) - x(t_{i-1})| (position part: north, east, down) of consecutive ticks."""
    a = np.array([getattr(x, attr)[:3] for x in ticks])
    return np.linalg.norm(np.diff(a, axis=0), axis=1)


# ----------------------------------------------------------------------------- the basis and the blend alone


def test_hermite_basis_ends_and_extremes():
    assert hermite(0.0) == (1.0, 0.0, 0.0, 1.0)
    assert hermite(1.0) == pytest.approx((0.0, 0.0, 0.0, 0.0), abs=1e-15)
    s = np.linspace(0.0, 1.0, 30001)
    h00, h10, d00, d10 = np.array([hermite(float(x)) for x in s]).T
    assert h00.max() == 1.0 and h00.min() >= 0.0
    assert h10.max() == pytest.approx(4.0 / 27.0, abs=1e-8)  # at s = 1/3
    assert np.abs(d00).max() == pytest.approx(1.5, abs=1e-8)  # at s = 1/2
    assert np.abs(d10).max() == 1.0
    # h00' and h10' are the derivatives of h00 and h10
    np.testing.assert_allclose(np.gradient(h00, s), d00, atol=1e-4)
    np.testing.assert_allclose(np.gradient(h10, s), d10, atol=1e-4)
    assert float(np.mean(h00)) == pytest.approx(0.5, abs=1e-4)  # a correction is half in effect T/2 late on average


def test_restart_map_contracts_for_fixes_closer_than_the_blend():
    """The documented claim: spectral radius of M(s) = [[h00, h10], [h00', h10']] is below 1 for 0 < s <= 1."""
    for s in np.linspace(1e-3, 1.0, 400):
        h00, h10, d00, d10 = hermite(float(s))
        assert max(abs(np.linalg.eigvals(np.array([[h00, h10], [d00, d10]])))) < 1.0


def _k(q: list[float], w: list[float]) -> Kinematics:
    return Kinematics(np.array(q[:3]), q[3], np.array(w[:3]), w[3])


def test_a_jump_is_continuous_in_value_and_slope_and_ends_at_T():
    """A filter moving at constant rates jumps at t = 2 s; the law's pose is C1 there and equals the filter from 2 + T."""
    b = CorrectionBlender(T_S)
    w_before, w_after = np.array([1.0, -0.5, 0.1, 0.02]), np.array([1.2, -0.4, 0.05, 0.01])
    jump_q = np.array([0.3, -0.2, 0.05, 0.03])

    def filt(t: float) -> Kinematics:  # q_f' = w_f between fixes; jumps at t = 2
        if t < 2.0:
            return _k(list(w_before * t), list(w_before))
        return _k(list(w_before * 2.0 + jump_q + w_after * (t - 2.0)), list(w_after))

    blend = b.corrected(None, 2.0, _k(list(w_before * 2.0), list(w_before)), filt(2.0))
    law = lambda t: channels(b.apply(None if t < 2.0 else blend, t, filt(t)))  # noqa: E731
    h = 1e-6
    q_minus, w_minus = law(2.0 - h)
    q_plus, w_plus = law(2.0 + h)
    assert np.abs(q_plus - q_minus).max() < 3 * h  # the value: continuous (a step of O(h), not 0.3)
    assert np.abs(w_plus - w_minus).max() < 1e-5  # the rates: continuous
    slope_minus = (law(2.0 - h)[0] - law(2.0 - 2 * h)[0]) / h
    slope_plus = (law(2.0 + 2 * h)[0] - law(2.0 + h)[0]) / h
    np.testing.assert_allclose(slope_plus, slope_minus, atol=1e-4)  # C1
    # the blend ends at T without a step in value or slope, and the law has the filter's state after
    q_end, _ = law(2.0 + T_S - h)
    np.testing.assert_allclose(q_end, channels(filt(2.0 + T_S - h))[0], atol=1e-9)
    assert b.offset(blend, 2.0 + T_S) is None
    end = filt(2.0 + T_S)
    assert b.apply(blend, 2.0 + T_S, end) is end


def test_heading_jump_across_pi_is_blended_the_short_way():
    b = CorrectionBlender(T_S)
    before = _k([0.0, 0.0, 0.0, math.pi - 0.01], [0.0] * 4)
    after = _k([0.0, 0.0, 0.0, -math.pi + 0.01], [0.0] * 4)
    blend = b.corrected(None, 0.0, before, after)
    assert blend.value[3] == pytest.approx(0.02)
    assert b.apply(blend, 0.0, after).heading_rad == pytest.approx(math.pi - 0.01)
    assert abs(wrap_angle_rad(b.apply(blend, 0.5, after).heading_rad - math.pi)) < 0.01


def test_blend_time_must_be_positive():
    with pytest.raises(ValueError):
        CorrectionBlender(0.0)
    with pytest.raises(InvalidValue):
        EstimatorConfig(smoothing_blend_s=0.0)

def test_auto_blends_the_ct_ekf_and_not_the_paper_filter():
    """The default, ``auto``: on with the CT-EKF, off with the paper's filter (EstimatorConfig.blends says why)."""
    assert EstimatorConfig().smoothing == "auto"
    assert EstimatorConfig(type="ct_ekf").blends() and not EstimatorConfig(type="paper").blends()
    assert EstimatorConfig(type="paper", smoothing="blend").blends()
    assert not EstimatorConfig(type="ct_ekf", smoothing="none").blends()
    e = make_estimator(EstimatorConfig(type="ct_ekf"))
    e.update(TargetMeasurement(0.0, np.zeros(2), 0.0))
    p = make_estimator(EstimatorConfig(type="paper"))
    p.update(TargetMeasurement(0.0, np.zeros(2), 0.0))
    assert e.estimate(0.0).smoothed is not None and p.estimate(0.0).smoothed is None


# ----------------------------------------------------------------------------- in the estimators


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_no_step_at_a_fix_the_law_moves_by_o_dt(kind):
    """Across every fix the law's pose and rates step by the documented O(dt) bound; the filter's by its correction.

    The residual of a tick is the step less the motion at the previous tick's rates. The filter's at a fix is its
    correction ``d_q`` (plus the O(dt^2) of a turn); the law's is at most ``(3/2 |d_q| / T + 2 |d_w|) dt`` (its pose
    moves at ``w_f - o'``, its rates are ``w_f - o_w``), and its rates step by at most ``(|w_f'| + 3/2 |d_w| / T) dt``.
    """
    dt = 0.1
    ticks = run(kind, PAPER_LOITER, 200.0, tick_hz=10)
    fix_i = [i for i, x in enumerate(ticks) if x.fix and x.d_q is not None and i > 0]
    big_q = max(float(np.linalg.norm(ticks[i].d_q[:3])) for i in fix_i)  # type: ignore[index]
    big_w = max(float(np.linalg.norm(ticks[i].d_w[:3])) for i in fix_i)  # type: ignore[index]
    accel = max(
        float(np.linalg.norm(x.filt_w[:3] - p.filt_w[:3])) / dt for p, x in zip(ticks, ticks[1:]) if not x.fix
    )  # the filter's own acceleration between fixes (0 for the CV model, |v| |r| in a coordinated turn)
    filt_res, law_res = [], []
    for i in fix_i:
        x, p = ticks[i], ticks[i - 1]
        assert x.t_s == pytest.approx(p.t_s + dt)
        filt_res.append(float(np.linalg.norm(x.filt_q[:3] - p.filt_q[:3] - p.filt_w[:3] * dt)))
        law_res.append(float(np.linalg.norm(x.law_q[:3] - p.law_q[:3] - p.law_w[:3] * dt)))
        assert filt_res[-1] == pytest.approx(float(np.linalg.norm(x.d_q[:3])), abs=2e-3)  # type: ignore[index]
        assert law_res[-1] <= (1.5 * big_q / T_S + 2.0 * big_w) * dt + 2e-3
        assert float(np.linalg.norm(x.law_w[:3] - p.law_w[:3])) <= (accel + 1.5 * big_w / T_S) * dt + 1e-9
    assert float(np.median(law_res)) < 0.2 * float(np.median(filt_res))


def test_the_step_across_a_fix_scales_with_the_tick():
    """O(dt): ten times the tick rate, a tenth of the law's largest step across the fixes; the filter's stays."""
    def fix_steps(tick_hz: int) -> tuple[float, float]:
        ticks = run("ct_ekf", PAPER_LOITER, 120.0, tick_hz=tick_hz)
        law, filt = steps(ticks, "law_w"), steps(ticks, "filt_w")
        i = [j - 1 for j, x in enumerate(ticks) if x.fix and j > 0]
        return float(np.max(law[i])), float(np.max(filt[i]))

    law10, filt10 = fix_steps(10)
    law100, filt100 = fix_steps(100)
    assert law100 < 0.15 * law10
    assert filt100 > 0.5 * filt10


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_lag_bound_of_one_correction(kind):
    """Fixes 1 s = T apart: |q_s - q_f| <= |d_q| + 4/27 T |d_w| and |w_s - w_f| <= |d_w| of the last correction."""
    ticks = run(kind, PAPER_LOITER, 300.0, tick_hz=10, seed=4)
    last: Tick | None = None
    checked = 0
    for x in ticks:
        if x.fix and x.d_q is not None:
            last = x
        if last is None:
            continue
        assert last.d_q is not None and last.d_w is not None
        off_q, off_w = np.abs(diff_q(x.filt_q, x.law_q)), np.abs(x.filt_w - x.law_w)
        assert np.all(off_q <= np.abs(last.d_q) + 4.0 / 27.0 * T_S * np.abs(last.d_w) + 1e-9)
        assert np.all(off_w <= np.abs(last.d_w) + 1e-12)
        checked += 1
    assert checked > 2500


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_converges_to_the_filter_after_the_last_fix(kind):
    """No lag on the motion the filter predicts: from T after the last fix the law gets the filter's state exactly."""
    ticks = run(kind, PAPER_LOITER, 106.0, tick_hz=10, fixes_until_s=100.0)
    after = [x for x in ticks if x.t_s >= 100.0 + T_S]
    during = [x for x in ticks if 100.0 < x.t_s < 100.0 + T_S]
    assert len(after) >= 50
    for x in after:
        assert np.array_equal(x.law_q, x.filt_q) and np.array_equal(x.law_w, x.filt_w)
    assert any(not np.array_equal(x.law_q, x.filt_q) for x in during)


def test_fixes_faster_than_the_blend_stay_bounded_and_converge():
    """10 Hz fixes, T = 1 s: each restart carries the offset; it stays within the contraction's sum and vanishes at T."""
    ticks = run("ct_ekf", PAPER_LOITER, 80.0, tick_hz=50, fix_every_s=0.1, fixes_until_s=70.0)
    s = 0.1 / T_S
    h00, h10, d00, d10 = hermite(s)
    M = np.array([[h00, h10], [d00, d10]])
    gain = sum(np.linalg.norm(np.linalg.matrix_power(M, n), 2) for n in range(400))
    # the largest pose correction of a fix, with its slope (in units of T)
    jumps = [np.hypot(np.abs(x.d_q), T_S * np.abs(x.d_w)) for x in ticks if x.d_q is not None and x.d_w is not None]
    bound = gain * np.max(np.array(jumps), axis=0) * math.sqrt(1.0 + (4.0 / 27.0) ** 2)
    for x in ticks:
        assert np.all(np.abs(diff_q(x.filt_q, x.law_q)) <= bound + 1e-12)
    for x in ticks:
        if x.t_s >= 70.0 + T_S:
            assert np.array_equal(x.law_q, x.filt_q)


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_the_filter_is_unchanged_by_smoothing(kind):
    """Gating, the log and the envelope see the filter: bit for bit the same with and without smoothing (late and
    ahead samples, a reacquisition included)."""
    base = replace(EstimatorConfig(), type=kind)
    a, b = make_estimator(replace(base, smoothing="none")), make_estimator(replace(base, smoothing="blend"))
    rng = np.random.default_rng(7)
    for k in range(1800):
        t = k / 10
        samples = []
        if not 60.0 <= t < 135.0:  # an outage longer than the timeout and the coast: reacquired after it
            if k % 20 == 5:
                samples.append(measurement(PAPER_LOITER, t - 0.25, rng, seq=k))  # late: older than the filter's time
            if k % 20 == 15:
                samples.append(measurement(PAPER_LOITER, t + 0.05, rng, seq=k))  # ahead of the filter's time
        for est in (a, b):
            est.predict(t)
            for m in samples:
                est.update(m)
        ea, eb = a.estimate(t), b.estimate(t)
        assert ea.status == eb.status and ea.t_s == eb.t_s
        assert np.array_equal(ea.pos_ned_m, eb.pos_ned_m) and np.array_equal(ea.vel_ned_m_s, eb.vel_ned_m_s)
        assert ea.heading_rad == eb.heading_rad and ea.yaw_rate_rad_s == eb.yaw_rate_rad_s
        assert np.array_equal(ea.cov, eb.cov)
        assert ea.smoothed is None
        assert (eb.smoothed is None) == (eb.status not in ("tracking", "coasting"))
    assert a.counters == b.counters and a.counters["fused_late"] > 0 and a.counters["reacquired"] == 1


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_late_and_ahead_samples_do_not_step_the_law(kind):
    """A sample fused at its source time (late: history re-run; ahead: predicted to it) moves the law's state by O(dt)."""
    est = smoothed_estimator(kind)
    rng = np.random.default_rng(2)
    prev: Kinematics | None = None
    worst = worst_filter = 0.0
    for k in range(600):
        t = k / 10
        est.predict(t)
        if k % 10 == 0:
            est.update(measurement(PAPER_LOITER, t - 0.3 if k % 20 == 0 else t + 0.05, rng, seq=k))
        e = est.estimate(t)
        if e.smoothed is None:
            continue
        if prev is not None and k > 300:  # after the filter's start-up transient (metre corrections)
            dt = e.t_s - prev_t
            assert dt > 0
            worst = max(worst, float(np.linalg.norm(e.smoothed.pos_ned_m - prev.pos_ned_m)) / dt)
            worst_filter = max(worst_filter, float(np.linalg.norm(e.pos_ned_m - prev_filter)) / dt)
        prev, prev_t, prev_filter = e.smoothed, e.t_s, e.pos_ned_m
    # the target's 1 m/s plus the blend's slope (3/2 |d_q| / T + |d_w|); the filter's steps add d_q / dt
    assert worst < 2.0 and worst_filter > 1.5 * worst


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_initialisation_has_no_offset(kind):
    """The first sample and a reacquisition after a timeout start the filter, and the law gets it as is."""
    est = smoothed_estimator(kind, timeout_s=5.0)
    est.update(TargetMeasurement(0.0, np.array([1.0, 2.0]), 0.3, seq=0))
    e = est.estimate(0.0)
    assert e.smoothed is not None and np.array_equal(e.smoothed.pos_ned_m, e.pos_ned_m)
    est.update(TargetMeasurement(1.0, np.array([1.5, 2.0]), 0.3, seq=1))
    est.predict(1.2)
    assert not np.array_equal(est.estimate(1.2).smoothed.pos_ned_m, est.estimate(1.2).pos_ned_m)
    est.predict(10.0)
    assert est.estimate(10.0).status == "lost" and est.estimate(10.0).smoothed is None
    est.update(TargetMeasurement(10.0, np.array([30.0, 2.0]), 0.3, seq=2))
    e = est.estimate(10.0)
    assert e.status == "tracking" and np.array_equal(e.smoothed.pos_ned_m, e.pos_ned_m)


def test_depth_is_smoothed_too():
    est = smoothed_estimator("paper")
    for k in range(41):
        t = k / 10
        est.predict(t)
        if k % 10 == 0:
            est.update(TargetMeasurement(t, np.array([0.0, 0.0, 5.0 + (0.4 if k == 40 else 0.0)]), 0.0, seq=k))
    e = est.estimate(4.0)
    assert e.pos_ned_m[2] - e.smoothed.pos_ned_m[2] > 0.05  # the filter jumped down; the law's depth follows over T
    est.predict(5.0)
    e = est.estimate(5.0)
    assert e.smoothed.pos_ned_m[2] == e.pos_ned_m[2]


def test_target_state_is_what_the_law_gets():
    pos, vel = np.array([1.0, 2.0, 3.0]), np.array([0.5, -0.5, 0.1])
    k = Kinematics(pos + 0.1, 0.75, vel - 0.05, -0.03)
    e = TargetEstimate(1.0, pos, 0.7, vel, -0.02, np.eye(6), "tracking", 0.1, smoothed=k)
    s2, s3 = e.target_state(2), e.target_state(3)
    np.testing.assert_array_equal(s2.pos_ned_m, k.pos_ned_m[:2])
    np.testing.assert_array_equal(s2.vel_ned_m_s, k.vel_ned_m_s[:2])
    assert s2.omega_rad_s == -0.03 and s2.rot[1, 0] == pytest.approx(math.sin(0.75))
    np.testing.assert_array_equal(s3.pos_ned_m, k.pos_ned_m)
    assert s3.omega_rad_s[2] == -0.03
    plain = replace(e, smoothed=None).target_state(2)
    np.testing.assert_array_equal(plain.pos_ned_m, pos[:2])
    assert plain.omega_rad_s == -0.02


def test_blend_state_is_immutable_and_restarts_from_what_is_left():
    b = CorrectionBlender(T_S)
    z = _k([0.0] * 4, [0.0] * 4)
    first = b.corrected(None, 0.0, z, _k([1.0, 0, 0, 0], [0.0] * 4))
    left = b.offset(first, 0.5)
    assert isinstance(left, Blend) and left.value[0] == pytest.approx(0.5)  # h00(1/2)
    second = b.corrected(first, 0.5, z, _k([1.0, 0, 0, 0], [0.0] * 4))
    assert second.value[0] == pytest.approx(1.5) and second.slope[0] == pytest.approx(-1.5)  # h00'(1/2) / T
    assert first.value[0] == 1.0  # the earlier state is untouched
