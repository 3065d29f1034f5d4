"""Ground-truth target motions and a seeded measurement/prediction driver for the estimator tests.

No tests here: imported by ``tests/test_estimation*.py``. Truth is closed-form: a target
moving at constant speed through the water along its heading, with constant yaw rate and a
constant current (so heading != course when the current is not zero).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from rmpf_link.config.estimator import EstimatorConfig
from rmpf_link.estimation import TargetMeasurement, make_estimator
from rmpf_link.model.geometry import wrap_angle_rad

ESTIMATOR_TYPES = ("paper", "ct_ekf")
MEAS_STD_POS_M = math.sqrt(0.1)  # the paper scenario, Sec. IV-B / IV-D (docs/paper.md)
MEAS_STD_HEADING_RAD = 0.01


def config(kind: str, **changes: float) -> EstimatorConfig:
    return replace(EstimatorConfig(), type=kind, **changes)


def estimator(kind: str, **changes: float):
    return make_estimator(config(kind, **changes))


@dataclass(frozen=True)
class Motion:
    """Constant speed ``speed_m_s`` along the heading psi(t) = psi0 + r t, plus a constant current."""

    p0_ned_m: tuple[float, float]
    psi0_rad: float
    speed_m_s: float
    yaw_rate_rad_s: float
    current_ned_m_s: tuple[float, float] = (0.0, 0.0)

    def heading(self, t: float) -> float:
        return wrap_angle_rad(self.psi0_rad + self.yaw_rate_rad_s * t)

    def position(self, t: float) -> np.ndarray:
        u, r, psi0 = self.speed_m_s, self.yaw_rate_rad_s, self.psi0_rad
        c = np.array(self.current_ned_m_s)
        if r == 0.0:
            water = u * t * np.array([math.cos(psi0), math.sin(psi0)])
        else:
            psi = psi0 + r * t
            water = (u / r) * np.array([math.sin(psi) - math.sin(psi0), math.cos(psi0) - math.cos(psi)])
        return np.array(self.p0_ned_m) + water + c * t

    def velocity(self, t: float) -> np.ndarray:
        psi = self.psi0_rad + self.yaw_rate_rad_s * t
        return self.speed_m_s * np.array([math.cos(psi), math.sin(psi)]) + np.array(self.current_ned_m_s)


# The paper's target (Sec. IV-D, docs/paper.md): 60 m circle about the origin, 1 m/s, counter-clockwise
# seen from above, starting at (60, 0) heading west.
PAPER_LOITER = Motion((60.0, 0.0), -math.pi / 2, 1.0, -1.0 / 60.0)
STRAIGHT = Motion((10.0, -5.0), math.atan2(-0.8, 0.6), 1.0, 0.0)


def measurement(motion: Motion, t: float, rng: np.random.Generator, seq: int | None = None) -> TargetMeasurement:
    pos = motion.position(t) + rng.normal(0.0, MEAS_STD_POS_M, 2)
    heading = wrap_angle_rad(motion.heading(t) + rng.normal(0.0, MEAS_STD_HEADING_RAD))
    return TargetMeasurement(t_s=t, pos_ned_m=pos, heading_rad=heading, seq=seq)


def warmed_up(kind: str, t_end: float = 10.0, motion: Motion = STRAIGHT, seed: int = 0, **changes: float):
    """An estimator fed 1 Hz samples and 10 Hz predictions up to ``t_end`` (inclusive)."""
    est = estimator(kind, **changes)
    rng = np.random.default_rng(seed)
    for k in range(int(round(t_end * 10)) + 1):
        t = k / 10
        est.predict(t)
        if k % 10 == 0:
            est.update(measurement(motion, t, rng))
    return est


@dataclass(frozen=True)
class Errors:
    """Errors of the estimate at every prediction instant with t >= settle_s."""

    t_s: np.ndarray
    vel_m_s: np.ndarray  # norm of the velocity error
    pos_m: np.ndarray
    heading_rad: np.ndarray  # signed, wrapped
    yaw_rate_rad_s: np.ndarray  # signed

    @staticmethod
    def rms(a: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.square(a))))


def track(est, motion: Motion, duration_s: float, seed: int, settle_s: float, tick_hz: int = 10, meas_every: int = 10) -> Errors:
    """Predict at ``tick_hz``, feed a noisy pose every ``meas_every`` ticks (1 Hz by default), score."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(int(round(duration_s * tick_hz)) + 1):
        t = k / tick_hz
        est.predict(t)
        if k % meas_every == 0:
            est.update(measurement(motion, t, rng, seq=k // meas_every))
        if t >= settle_s:
            e = est.estimate(t)
            rows.append(
                (
                    t,
                    float(np.linalg.norm(e.vel_ned_m_s[:2] - motion.velocity(t))),
                    float(np.linalg.norm(e.pos_ned_m[:2] - motion.position(t))),
                    wrap_angle_rad(e.heading_rad - motion.heading(t)),
                    e.yaw_rate_rad_s - motion.yaw_rate_rad_s,
                )
            )
    a = np.array(rows)
    return Errors(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4])
