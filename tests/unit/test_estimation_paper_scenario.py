"""The paper scenario (Sec. IV-D) with each estimator as ``rmpf-sim experiment paper`` runs it (issue 24).

The paper's filter is run as the paper has it (the law gets its estimate as is, no smoothing), so
that reproduction stays bit for bit; the improved one as the daemon would run it (the CT-EKF, its
estimate smoothed). Full figures: docs/paper.md.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

import numpy as np

from sim.worlds import scenario


def test_the_paper_filter_is_not_smoothed_and_the_improved_one_is():
    assert scenario.estimator_config("paper").smoothing == "none"
    assert scenario.estimator_config("paper").type == "paper"
    improved = scenario.estimator_config(scenario.ESTIMATORS["improved"])
    assert improved.type == "ct_ekf" and improved.blends()
    assert not scenario.estimator_config("paper").blends()


def _rms(seed: int) -> float:
    return scenario.run("fosm_do", "ct_ekf", seed).rms_error_m


def test_fosm_do_with_the_improved_estimator_is_within_0_15_m():
    """Issue 24's goal: RMS <= 0.15 m, the mean of seeds 0..2 (measured 0.133 m; it was 0.185 m)."""
    with ProcessPoolExecutor(max_workers=2) as pool:
        rms = list(pool.map(_rms, range(3)))
    assert float(np.mean(rms)) <= 0.15
