"""The coast rule (rmpf_link/estimation/coasting.py): the prediction followed past the timeout, its covariance
growing, the position bound and the coast time respected, the timeout and coast time per feed, the tally."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rmpf_link.config import Config, config_from_dict
from rmpf_link.config.loader import InvalidValue
from rmpf_link.config.estimator import FEED_DEFAULTS, EstimatorConfig
from rmpf_link.estimation import UpdateResult
from rmpf_link.estimation.coasting import AGREES_CHI2, CoastTally, coast_status, fix_agrees
from rmpf_link.estimation.types import TargetEstimate, position_std_m
from rmpf_link.guidance.tick import Guidance
from tests.helpers.estimation import ESTIMATOR_TYPES, PAPER_LOITER, measurement, warmed_up

TIMEOUT_S = 10.0


def fed(kind: str, t_last_s: float = 60.0, seed: int = 0, **changes):
    """An estimator fed the paper's loiter at 1 Hz (predicted at 10 Hz) up to its last fix at ``t_last_s``."""
    return warmed_up(kind, t_last_s, PAPER_LOITER, seed, **changes)


def silent(est, t0_s: float, t1_s: float):
    """The estimates at every 0.1 s tick from just after ``t0_s`` to ``t1_s`` with no fix."""
    out = []
    for k in range(int(round(t0_s * 10)) + 1, int(round(t1_s * 10)) + 1):
        est.predict(k / 10)
        out.append(est.estimate(k / 10))
    return out


# ----------------------------------------------------------------------------- the pure rule


@given(
    age=st.floats(-1.0, 500.0),
    timeout=st.floats(0.1, 100.0),
    coast=st.floats(0.0, 200.0),
    std=st.floats(0.0, 50.0),
    bound=st.floats(0.01, 20.0),
)
def test_the_rule(age, timeout, coast, std, bound):
    s = coast_status(age, timeout, coast, std, bound)
    if age <= timeout:
        assert s == "tracking"  # the paper's prediction between fixes, whatever its uncertainty
    elif age <= timeout + coast and std <= bound:
        assert s == "coasting"
    else:
        assert s == "lost"
    assert coast_status(age, timeout, 0.0, std, bound) == ("tracking" if age <= timeout else "lost")  # coast 0: the paper


@given(a=st.floats(1e-6, 1e4), c=st.floats(1e-6, 1e4), rho=st.floats(-0.999, 0.999), extra=st.floats(0.0, 1e3))
def test_position_std_is_the_worst_direction(a, c, rho, extra):
    cov = np.diag([a, c, extra, extra])
    cov[0, 1] = cov[1, 0] = rho * math.sqrt(a * c)
    assert position_std_m(cov) == pytest.approx(math.sqrt(np.linalg.eigvalsh(cov[:2, :2])[-1]), rel=1e-9)


# ----------------------------------------------------------------------------- the estimators


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_coasting_follows_the_prediction_with_its_growing_covariance(kind):
    """Past the timeout the estimate is the filter's prediction, as without any timeout, its sigma_p growing."""
    bound = 50.0  # loose: the coast time ends the coast for both filters
    est = fed(kind, coast_max_pos_std_m=bound)
    free = fed(kind, timeout_s=1000.0)  # the same filter, never timed out
    rows = silent(est, 60.0, 130.0)
    free_rows = silent(free, 60.0, 130.0)
    for e, f in zip(rows, free_rows):
        age = e.t_s - 60.0 if e.status != "lost" else e.age_s
        expected = "tracking" if age <= TIMEOUT_S + 1e-9 else ("coasting" if age <= TIMEOUT_S + 50.0 + 1e-9 else "lost")
        assert e.status == expected, (e.age_s, e.status)
        if e.status == "lost":
            continue
        np.testing.assert_array_equal(e.pos_ned_m, f.pos_ned_m)  # the prediction, bit for bit
        np.testing.assert_array_equal(e.vel_ned_m_s, f.vel_ned_m_s)
        np.testing.assert_array_equal(e.cov, f.cov)
        assert e.coasted_s == pytest.approx(max(0.0, e.age_s - TIMEOUT_S), abs=1e-9)
    stds = [e.pos_std_m for e in rows if e.status != "lost"]
    assert all(b > a for a, b in zip(stds, stds[1:]))  # every prediction step adds process noise
    coasting = [e for e in rows if e.status == "coasting"]
    assert coasting[-1].coasted_s == pytest.approx(50.0, abs=1e-9)
    held = [e for e in rows if e.status == "lost"]
    assert held and held[0].coasted_s == pytest.approx(50.0, abs=1e-9)
    assert est.counters["timeouts"] == 1


def test_the_ct_ekf_coasts_through_30_s_on_the_loiter():
    """The default estimator's prediction of the paper's loiter, tracked for 2 minutes, stays within 0.6 m over 30 s
    without fixes (0.16-0.32 m over seeds 0-7; after only 1 minute of tracking 0.27-1.37 m)."""
    est = fed("ct_ekf", t_last_s=120.0)
    rows = silent(est, 120.0, 150.0)
    assert {e.status for e in rows} == {"tracking", "coasting"}
    err = max(float(np.linalg.norm(e.pos_ned_m[:2] - PAPER_LOITER.position(e.t_s))) for e in rows)
    assert err < 0.6
    assert rows[-1].pos_std_m < 1.0  # and it knows it: within the default bound (3 m) by far


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_never_coasts_beyond_the_position_bound(kind):
    """Once sigma_p passes coast_max_pos_std_m the target is held (latched), well before the coast time is over."""
    bound = {"paper": 3.0, "ct_ekf": 0.3}[kind]  # the default bound for the paper filter; a tight one for the CT-EKF
    est = fed(kind, coast_max_pos_std_m=bound)
    rows = silent(est, 60.0, 100.0)
    coasting = [e for e in rows if e.status == "coasting"]
    lost = [e for e in rows if e.status == "lost"]
    assert all(e.pos_std_m <= bound for e in coasting)
    assert lost and lost[0].age_s < TIMEOUT_S + 50.0 - 10.0
    assert all(e.status == "lost" for e in rows[rows.index(lost[0]) :])  # latched
    last = lost[0]
    assert last.pos_std_m > bound and last.coasted_s == pytest.approx(coasting[-1].coasted_s if coasting else 0.0)
    np.testing.assert_array_equal(last.vel_ned_m_s, np.zeros(3))  # the paper's fallback
    if kind == "paper":  # the constant-velocity prediction is out of bounds at once: held as the paper holds it
        assert len(coasting) <= 20


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
@pytest.mark.parametrize("t_fix_s, status, result", [(90.0, "coasting", UpdateResult.FUSED), (125.0, "lost", UpdateResult.REACQUIRED)])
def test_a_fix_during_the_coast_is_fused_one_after_the_hold_reacquires(kind, t_fix_s, status, result):
    est = fed(kind, coast_max_pos_std_m=50.0)
    silent(est, 60.0, t_fix_s)
    assert est.estimate(t_fix_s).status == status
    assert est.update(measurement(PAPER_LOITER, t_fix_s, np.random.default_rng(5))) is result
    e = est.estimate(t_fix_s)
    assert e.status == "tracking" and e.coasted_s == 0.0
    assert est.counters["timeouts"] == 1 and est.counters["reacquired"] == (result is UpdateResult.REACQUIRED)
    if result is UpdateResult.FUSED:
        assert np.linalg.norm(e.vel_ned_m_s[:2]) > 0.5  # the filter goes on, not restarted at rest


def test_a_late_fix_from_within_the_coast_is_fused_at_its_source_time():
    """A fix that was sent during the coast but arrives after the hold began: fused through the history, coasting on."""
    est = fed("ct_ekf", coast_max_pos_std_m=50.0, history_s=5.0)
    silent(est, 60.0, 120.5)  # held from 120.1 (age > 60 s)
    assert est.estimate(120.5).status == "lost"
    rng = np.random.default_rng(8)
    assert est.update(measurement(PAPER_LOITER, 119.0, rng)) is UpdateResult.FUSED_LATE
    e = est.estimate(120.5)
    assert e.status == "tracking" and e.t_s == 120.5 and e.age_s == pytest.approx(1.5)


def test_coast_zero_is_the_papers_timeout():
    est = fed("ct_ekf", coast_s=0.0)
    rows = silent(est, 60.0, 75.0)
    assert [e.status for e in rows] == ["tracking"] * 100 + ["lost"] * 50


# ----------------------------------------------------------------------------- configuration


def test_timeout_and_coast_time_per_feed():
    for uri, feed in (("udp://127.0.0.1:7461", "rmpf"), ("nmea+udp://127.0.0.1:10110?mmsi=123456789", "ais")):
        g = Guidance(config_from_dict({"target_link": {"uri": uri}}))
        d = FEED_DEFAULTS[feed]
        assert (g.estimator.timeout_s, g.estimator.coast_s) == (d.timeout_s, d.coast_s)
    assert (FEED_DEFAULTS["rmpf"].coast_s, FEED_DEFAULTS["ais"].coast_s) == (50.0, 60.0)
    g = Guidance(config_from_dict({"estimator": {"coast_s": 0.0, "coast_max_pos_std_m": 1.5}}))
    assert (g.estimator.coast_s, g.estimator.coast_max_pos_std_m) == (0.0, 1.5)
    assert Config().estimator.type == "ct_ekf" and Config().estimator.coast_max_pos_std_m == 3.0


@pytest.mark.parametrize("key, value", [("coast_s", -1.0), ("coast_max_pos_std_m", 0.0)])
def test_coast_keys_are_validated(key, value):
    with pytest.raises(InvalidValue):
        replace(EstimatorConfig(), **{key: value})


# ----------------------------------------------------------------------------- the tally


def _estimate(status: str, coasted_s: float = 0.0, std_m: float = 1.0) -> TargetEstimate:
    z = np.zeros(3)
    return TargetEstimate(0.0, z, 0.0, z, 0.0, np.eye(2) * std_m**2, status, 0.0, coasted_s=coasted_s)  # type: ignore[arg-type]


def test_the_tally_counts_episodes_time_and_holds():
    tally = CoastTally()
    for e in (
        [_estimate("tracking")]
        + [_estimate("coasting", 0.1 * k, 1.0 + 0.01 * k) for k in range(1, 51)]  # 5 s, ended by a fix
        + [_estimate("tracking")] * 3
        + [_estimate("coasting", 0.1 * k, 2.0) for k in range(1, 21)]  # 2 s, then held
        + [_estimate("lost", 2.0, 3.2)] * 4
    ):
        tally.add(e)
    assert tally.summary() == {"coasts": 2, "time_s": 7.0, "longest_s": 5.0, "max_pos_std_m": 2.0, "held": 1}


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
def test_a_fix_that_disagrees_with_the_prediction_reacquires(kind):
    """The target moved 30 m off its predicted track during the silence: the fix restarts the filter there."""
    est = fed(kind, coast_max_pos_std_m=50.0)
    silent(est, 60.0, 80.0)
    rng = np.random.default_rng(5)
    m = measurement(PAPER_LOITER, 80.0, rng)
    far = replace(m, pos_ned_m=m.pos_ned_m + np.array([0.0, 30.0]))
    assert est.update(far) is UpdateResult.REACQUIRED
    np.testing.assert_allclose(est.estimate(80.0).pos_ned_m[:2], far.pos_ned_m, rtol=1e-12)


@given(y=st.lists(st.floats(-20.0, 20.0), min_size=2, max_size=2), var=st.floats(0.01, 10.0), r=st.floats(0.01, 1.0))
def test_agreement_is_the_chi_square_gate(y, var, r):
    cov = np.diag([var, 2.0 * var, 1.0])
    d2 = y[0] ** 2 / (var + r) + y[1] ** 2 / (2.0 * var + r)
    assert fix_agrees(np.array(y), cov, r) == (d2 <= AGREES_CHI2)
    assert AGREES_CHI2 == pytest.approx(-2.0 * math.log(1e-3))
