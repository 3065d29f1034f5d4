"""The daemon's numpy Kalman equations (Sec. IV-B) against filterpy's, the oracle, on the paper scenario.

The paper scenario (Sec. IV-D, :mod:`sim.worlds.scenario`) is run with a recording estimator: every
``predict(t)`` and ``update(measurement)`` it makes, in order. The recorded sequence is replayed
through both estimators twice, once as the daemon runs them (numpy) and once with filterpy's
functional ``predict``/``update`` in place of the numpy functions; the estimates (pose, velocity,
yaw rate, covariance) agree to 1e-12 after every call.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from filterpy.kalman import predict as fp_predict
from filterpy.kalman import update as fp_update

import sim.worlds.scenario as scenario
from rmpf_link.estimation import TargetMeasurement, ct_ekf, make_estimator, paper_kf
from rmpf_link.estimation.kalman import kf_predict, kf_update_leading, kf_update_leading_innovation
from rmpf_link.model.geometry import wrap_angle_rad

TOL = 1e-12
Call = tuple[str, Any]


def _sym(p: np.ndarray) -> np.ndarray:
    return 0.5 * (p + p.T)


def fp_kf_predict(x, P, F, Q):
    x_new, p_new = fp_predict(x, P, F, Q)
    return x_new, _sym(p_new)


def fp_kf_update_leading(x, P, z, R):
    x_new, p_new = fp_update(x, P, z, R, np.eye(z.shape[0], x.shape[0]))  # H = [I 0]
    return x_new, _sym(p_new)


def fp_kf_update_leading_innovation(x, P, z, R):
    m = z.shape[0]
    x_new, p_new = fp_kf_update_leading(x, P, z, R)
    return x_new, p_new, z - x[:m], np.linalg.inv(P[:m, :m] + R)


class _Recording:
    """Passes every call on to the scenario's estimator and keeps it."""

    def __init__(self, est: Any, calls: list[Call]) -> None:
        self._est, self._calls = est, calls

    def predict(self, t_s: float) -> None:
        self._calls.append(("predict", t_s))
        self._est.predict(t_s)

    def update(self, meas: TargetMeasurement) -> Any:
        self._calls.append(("update", meas))
        return self._est.update(meas)

    def estimate(self, t_s: float) -> Any:
        return self._est.estimate(t_s)


@pytest.fixture(scope="module")
def paper_calls() -> list[Call]:
    """The estimator calls of 200 s of the paper scenario (fosm_do, the paper filter, seed 0)."""
    calls: list[Call] = []
    mp = pytest.MonkeyPatch()
    real = scenario.make_estimator
    mp.setattr(scenario, "make_estimator", lambda cfg: _Recording(real(cfg), calls))
    try:
        scenario.run("fosm_do", "paper", 0, scenario.Scenario(duration_s=200.0, settle_s=100.0))
    finally:
        mp.undo()
    return calls


def _replay(kind: str, calls: list[Call]) -> list[Any]:
    est = make_estimator(scenario.estimator_config(kind))
    out = []
    for what, arg in calls:
        if what == "predict":
            est.predict(arg)
            out.append(est.estimate(arg))
        else:
            est.update(arg)
            out.append(est.estimate(arg.t_s))
    return out


def test_the_recording_is_the_paper_scenario_at_1_hz_and_10_hz(paper_calls):
    updates = [m for what, m in paper_calls if what == "update"]
    predicts = [t for what, t in paper_calls if what == "predict"]
    assert len(updates) == 200 and len(predicts) == 2000
    assert [m.t_s for m in updates] == pytest.approx(np.arange(200.0))


@pytest.mark.parametrize("kind", ["paper", "ct_ekf"])
def test_numpy_filter_equals_filterpy_on_the_paper_sequence(kind, paper_calls, monkeypatch):
    ours = _replay(kind, paper_calls)
    monkeypatch.setattr(paper_kf, "kf_predict", fp_kf_predict)
    monkeypatch.setattr(paper_kf, "kf_update_leading", fp_kf_update_leading)
    monkeypatch.setattr(ct_ekf, "kf_update_leading_innovation", fp_kf_update_leading_innovation)
    oracle = _replay(kind, paper_calls)
    assert len(ours) == len(oracle) == len(paper_calls)
    tracking = 0
    for a, b in zip(ours, oracle):
        assert a.status == b.status
        if a.status == "uninitialised":
            continue
        tracking += 1
        np.testing.assert_allclose(a.pos_ned_m, b.pos_ned_m, rtol=0, atol=TOL)
        np.testing.assert_allclose(a.vel_ned_m_s, b.vel_ned_m_s, rtol=0, atol=TOL)
        assert abs(wrap_angle_rad(a.heading_rad - b.heading_rad)) <= TOL
        assert abs(a.yaw_rate_rad_s - b.yaw_rate_rad_s) <= TOL
        np.testing.assert_allclose(a.cov, b.cov, rtol=0, atol=TOL)
    assert tracking == len(paper_calls)  # the scenario's first call is the first sample's update


def test_each_numpy_step_equals_filterpys_step_on_the_paper_sequence(paper_calls):
    """Step by step on the paper filter's own states: kf_predict / kf_update_leading against filterpy's."""
    model = paper_kf.PaperCVModel(scenario.estimator_config("paper"))
    updates = [m for what, m in paper_calls if what == "update"]
    s = model.initial(updates[0].pos_ned_m[:2], updates[0].heading_rad)
    t = updates[0].t_s
    for what, arg in paper_calls[1:]:
        t_next = arg if what == "predict" else arg.t_s
        if t_next > t:
            F, Q = model.transition(t_next - t)
            got, want = kf_predict(s[0], s[1], F, Q), fp_kf_predict(s[0], s[1], F, Q)
            _same(got, want)
            s, t = model.predict(s, t_next - t), t_next
        if what == "update":
            z = np.array([arg.pos_ned_m[0], arg.pos_ned_m[1], arg.heading_rad])
            got, want = kf_update_leading(s[0], s[1], z, model.R), fp_kf_update_leading(s[0], s[1], z, model.R)
            _same(got, want)
            got_i = kf_update_leading_innovation(s[0], s[1], z, model.R)
            want_i = fp_kf_update_leading_innovation(s[0], s[1], z, model.R)
            for g, w in zip(got_i, want_i):  # S^-1 reaches ~4.5e3 here, where 1e-12 absolute is an ulp: relative as well
                np.testing.assert_allclose(g, w, rtol=TOL, atol=TOL)
            s = model.update(s, arg.pos_ned_m[:2], arg.heading_rad)


def _same(got: tuple[np.ndarray, np.ndarray], want: tuple[np.ndarray, np.ndarray]) -> None:
    np.testing.assert_allclose(got[0], want[0], rtol=0, atol=TOL)
    np.testing.assert_allclose(got[1], want[1], rtol=0, atol=TOL)
    np.testing.assert_array_equal(got[1], got[1].T)

