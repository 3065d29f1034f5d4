"""The batched Monte Carlo gives the numbers of the scalar ``sim.scenario.run`` (short scenarios, a few seeds)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import scenario
from sim.batch import ieee_remainder_2pi, run_batch, run_vectorised, vectorisable, wrap
from sim.scenario import Scenario

SHORT = Scenario(duration_s=100.0, settle_s=30.0)
FIELDS = ("rms_error_m", "max_error_m", "chattering_v", "chattering_r")
REL = 1e-9


def assert_results_equal(a: scenario.RunResult, b: scenario.RunResult, rel: float = REL) -> None:
    for f in FIELDS:
        assert getattr(b, f) == pytest.approx(getattr(a, f), rel=rel, abs=1e-12), f


@pytest.mark.parametrize("law", scenario.CONTROLLERS)
def test_vectorised_equals_scalar_runs(law):
    seeds = [0, 1, 5]
    batched = run_vectorised(law, seeds, SHORT)
    for seed, b in zip(seeds, batched):
        assert_results_equal(scenario.run(law, "paper", seed, SHORT), b)


def test_vectorised_variant_equals_scalar():
    """Another current, rho, start pose and inner-loop lags, with settle inside the transient."""
    sc = Scenario(
        duration_s=60.0, settle_s=5.0, current_ned_m_s=(-0.2, 0.15), rho_m_s=0.4,
        vehicle_start=(30.0, 40.0, 2.5), tau_speed_s=0.7, tau_yaw_rate_s=0.3,
    )  # fmt: skip
    for seed, b in zip((3, 4), run_vectorised("fosm_do", [3, 4], sc)):
        assert_results_equal(scenario.run("fosm_do", "paper", seed, sc), b)


def test_run_batch_orders_by_seed_over_workers_and_falls_back_to_scalar():
    seeds = [4, 0, 2]
    for a, b in zip(run_vectorised("fosm", seeds, SHORT), run_batch("fosm", "paper", seeds, SHORT, workers=2)):
        assert_results_equal(a, b)  # equal to rounding: numpy's SIMD paths depend on the batch length
    lossy = Scenario(duration_s=40.0, settle_s=10.0, loss_rate=0.3)
    assert not vectorisable("paper", lossy) and not vectorisable("ct_ekf", SHORT)
    assert vectorisable("paper", SHORT)
    got = run_batch("fosm_do", "paper", [1], lossy, workers=1)[0]
    assert_results_equal(scenario.run("fosm_do", "paper", 1, lossy), got, rel=0.0)
    with pytest.raises(ValueError):
        run_vectorised("fosm_do", [0], lossy)
    with pytest.raises(ValueError):
        run_vectorised("fosm_do", [0], Scenario(duration_s=10.0, settle_s=30.0))


@given(st.floats(-3.0 * math.pi + 1e-9, 3.0 * math.pi - 1e-9))
@settings(max_examples=300, deadline=None)
def test_ieee_remainder_matches_math_remainder(a):
    assert ieee_remainder_2pi(np.array([a]))[0] == math.remainder(a, 2.0 * math.pi)


@given(st.floats(-50.0, 50.0))
@settings(max_examples=200, deadline=None)
def test_wrap_matches_geometry(a):
    from rmpf_link.model.geometry import wrap_angle_rad

    assert wrap(np.array([a]))[0] == wrap_angle_rad(a)
