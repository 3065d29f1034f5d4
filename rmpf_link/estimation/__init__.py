"""estimation: the target's pose and velocities from noisy, late or missing samples (Sec. IV-B).

The paper's constant-velocity Kalman filter (``paper_kf``) and an IMM of coordinated-turn EKFs
for turning targets (``ct_ekf``, the daemon's default), on shared Kalman equations (``kalman``),
history and timeout handling (``base``), the coast rule (``coasting``), what the law sees (``smoothing``) and
types (``types``). Both share one interface
(:class:`~rmpf_link.estimation.types.TargetEstimator`): ``predict(t)`` every control tick,
``update(meas)`` when a pose sample arrives (fused at its source time, late or not),
``estimate(t)`` with the coast rule and the timeout fallback (the paper's 10 s, then coasting on
the prediction; per feed, see :data:`rmpf_link.config.estimator.FEED_DEFAULTS`), ``counters``,
``reset()``, ``translate(d)``. A
sample's reported velocity and rate of turn are fused when present (course and heading are
separate states in both filters). Pure: time is
an argument, nothing here reads a clock or touches I/O. It may import :mod:`rmpf_link.model`
(poses, geometry), :mod:`rmpf_link.config` (its section's type) and numpy (filterpy and scipy are
the tests' oracle, not dependencies of the daemon); nothing downstream (control, safety,
guidance) and nothing of the shell.
"""

from __future__ import annotations

from rmpf_link.config.estimator import EstimatorConfig
from rmpf_link.estimation.ct_ekf import CoordinatedTurnEKF
from rmpf_link.estimation.paper_kf import PaperKalmanFilter
from rmpf_link.estimation.types import (
    COUNTER_NAMES,
    TargetEstimate,
    TargetEstimator,
    TargetMeasurement,
    UpdateResult,
)

__all__ = [
    "COUNTER_NAMES",
    "CoordinatedTurnEKF",
    "PaperKalmanFilter",
    "TargetEstimate",
    "TargetEstimator",
    "TargetMeasurement",
    "UpdateResult",
    "make_estimator",
]


def make_estimator(cfg: EstimatorConfig) -> TargetEstimator:
    """The estimator named by ``cfg.type``: ``paper`` (Sec. IV-B) or ``ct_ekf`` (turning targets)."""
    if cfg.type == "paper":
        return PaperKalmanFilter(cfg)
    if cfg.type == "ct_ekf":
        return CoordinatedTurnEKF(cfg)
    raise ValueError(f"estimator type: expected 'paper' or 'ct_ekf', found {cfg.type!r}")
