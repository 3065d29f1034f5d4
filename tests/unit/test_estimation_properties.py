"""Invariants of both estimators under arbitrary finite sample sequences (hypothesis).

Any interleaving of predicts, samples (late, early, duplicated, out of order, jumping,
with or without z) and estimates keeps every estimate finite and the covariance symmetric
positive semi-definite, and every sample is counted exactly once.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmpf_link.estimation import TargetMeasurement, UpdateResult
from tests.helpers.estimation import ESTIMATOR_TYPES, estimator

SAMPLE_COUNTERS = ("fused", "fused_late", "reacquired", "duplicates", "out_of_order", "too_old", "invalid")
RESULT_COUNTER = {
    UpdateResult.FUSED: "fused",
    UpdateResult.FUSED_LATE: "fused_late",
    UpdateResult.REACQUIRED: "reacquired",
    UpdateResult.DUPLICATE: "duplicates",
    UpdateResult.OUT_OF_ORDER: "out_of_order",
    UpdateResult.TOO_OLD: "too_old",
    UpdateResult.INVALID: "invalid",
}

# a few shared instants make duplicates, exact-tick samples and equal times likely
times = st.one_of(
    st.sampled_from([0.0, 0.1, 0.5, 1.0, 1.05, 2.0, 7.3, 12.0, 25.0]),
    st.floats(0.0, 400.0, allow_nan=False, allow_infinity=False),
)
coord = st.floats(-1e4, 1e4, allow_nan=False, allow_infinity=False)
samples = st.builds(
    lambda t, x, y, z, h, seq: ("update", TargetMeasurement(t, np.array([x, y] if z is None else [x, y, z]), h, seq)),
    times,
    coord,
    coord,
    st.none() | st.floats(-500.0, 500.0, allow_nan=False),
    st.floats(-50.0, 50.0, allow_nan=False),
    st.none() | st.integers(0, 5),
)
ops = st.lists(
    st.one_of(samples, st.tuples(st.just("predict"), times), st.tuples(st.just("estimate"), times)),
    max_size=40,
)


def check_estimate(e) -> None:
    assert np.all(np.isfinite(e.pos_ned_m)) and np.all(np.isfinite(e.vel_ned_m_s))
    assert np.isfinite(e.heading_rad) and np.isfinite(e.yaw_rate_rad_s)
    assert -np.pi <= e.heading_rad < np.pi
    P = e.cov
    assert np.all(np.isfinite(P))
    scale = max(1.0, float(np.max(np.abs(P))))
    np.testing.assert_array_equal(P, P.T)  # every step symmetrises
    assert float(np.linalg.eigvalsh(0.5 * (P + P.T)).min()) >= -1e-9 * scale


@pytest.mark.parametrize("kind", ESTIMATOR_TYPES)
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(sequence=ops)
def test_any_finite_sequence_keeps_estimates_finite_and_covariance_psd(kind, sequence):
    est = estimator(kind)
    n_updates = 0
    for op in sequence:
        if op[0] == "update":
            before = {k: est.counters[k] for k in SAMPLE_COUNTERS}
            result = est.update(op[1])
            n_updates += 1
            changed = [k for k in SAMPLE_COUNTERS if est.counters[k] != before[k]]
            assert changed == [RESULT_COUNTER[result]]  # exactly one counter, the right one
            t = op[1].t_s
        elif op[0] == "predict":
            est.predict(op[1])
            t = op[1]
        else:
            t = op[1]
        check_estimate(est.estimate(t))
    assert sum(est.counters[k] for k in SAMPLE_COUNTERS) == n_updates
