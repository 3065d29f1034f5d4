"""The batched Monte Carlo gives the numbers of the scalar ``sim.worlds.scenario.run`` (short scenarios, a few seeds),
and the planar kernel over numpy (``sim.experiments.batch.NUMPY_OPS``) gives, run by run, the scalar kernel's numbers."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.config import Config
from rmpf_link.control.params import LawParams
from rmpf_link.control.planar import FastState, planar_law, planar_step
from rmpf_link.control.planar_ops import SCALAR_OPS, path_evaluator
from rmpf_link.model.paths import Circle, Ellipse, FixedPoint, Lemniscate, Line
from sim.worlds import scenario
from sim.experiments.batch import NUMPY_OPS, ieee_remainder_2pi, run_batch, run_vectorised, vectorisable, wrap
from sim.worlds.scenario import Scenario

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


# ----------------------------------------------------------------------------- the one kernel over numpy

_KERNEL_PATHS = {
    "circle": Circle(20.0),
    "circle_cw": Circle(15.0, 1.1, "cw"),
    "ellipse": Ellipse(25.0, 15.0, 0.3),
    "lemniscate": Lemniscate(20.0, -0.4, "cw"),
    "line": Line((3.0, -2.0), (1.0, 2.0)),
    "point": FixedPoint((-20.0, 5.0)),
}


@given(
    law=st.sampled_from(scenario.CONTROLLERS),
    g_err=st.sampled_from(["sat", "smooth_dead_zone"]),
    path=st.sampled_from(sorted(_KERNEL_PATHS)),
    seed=st.integers(0, 2**32 - 1),
    ticks=st.integers(1, 4),
)
@settings(max_examples=60, deadline=None)
def test_kernel_over_numpy_ops_equals_the_scalar_kernel_per_run(law, g_err, path, seed, ticks):
    """planar_step over NUMPY_OPS on N runs at once gives, run by run, planar_step over the scalar ops."""
    params = LawParams.from_config(replace(Config().controller, law=law, g_err=g_err))
    pl = planar_law(params)
    n = 7
    rng = np.random.default_rng(seed)
    ev_np, ev = path_evaluator(_KERNEL_PATHS[path], NUMPY_OPS), path_evaluator(_KERNEL_PATHS[path])
    batch = FastState(rng.uniform(-200.0, 200.0, n))
    scalar = [FastState(float(g)) for g in batch.gamma]
    for k in range(ticks):
        psi, tpsi = rng.uniform(-7.0, 7.0, n), rng.uniform(-7.0, 7.0, n)
        x = (rng.uniform(-300, 300, n), rng.uniform(-300, 300, n), np.cos(psi), np.sin(psi),
             rng.uniform(-300, 300, n), rng.uniform(-300, 300, n), np.cos(tpsi), np.sin(tpsi),
             rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-0.2, 0.2, n))  # fmt: skip
        dt = 0.0 if k == 0 else 0.1
        batch, out = planar_step(pl, ev_np, batch, *x, dt, NUMPY_OPS)
        for i in range(n):
            scalar[i], o = planar_step(pl, ev, scalar[i], *(float(v[i]) for v in x), dt)
            for name, got in zip(o._fields, out):
                assert np.broadcast_to(got, (n,))[i] == pytest.approx(getattr(o, name), rel=1e-12, abs=1e-12), (k, i, name)
    for i in range(n):
        for name, got in zip(scalar[i]._fields, batch):
            assert np.broadcast_to(got, (n,))[i] == pytest.approx(getattr(scalar[i], name), rel=1e-12, abs=1e-12), name


@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([-0.6, 0.6, 2.5, -1.0, 0.0, -0.0])))
@settings(max_examples=300, deadline=None)
def test_saturate_over_numpy_equals_the_scalar_one(x):
    for lo, hi in ((-1.0, 2.5), (-0.6, 0.6), (0.6, 2.5)):
        got = NUMPY_OPS.saturate(np.array([x]), lo, hi)[0]
        assert got == SCALAR_OPS.saturate(x, lo, hi) == min(max(0.0 if math.isnan(x) else x, lo), hi)
