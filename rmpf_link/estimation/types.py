"""Types shared by the target estimators: measurement in, estimate out, update outcome, protocol.

Frames and units: local NED (x north, y east, z down), metres, seconds, heading from
north positive clockwise seen from above, radians. Times are the estimator's time base
(the caller converts the source clock before building a :class:`TargetMeasurement`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Literal, NamedTuple, Protocol

import numpy as np

from rmpf_link.model.poses import TargetState
from rmpf_link.model.geometry import Array, rot2, rot_z

EstimateStatus = Literal["uninitialised", "tracking", "coasting", "lost"]
"""``coasting``: fixes missing past the timeout, the prediction still followed (:mod:`rmpf_link.estimation.coasting`)."""

COUNTER_NAMES = ("fused", "fused_late", "duplicates", "out_of_order", "too_old", "timeouts", "reacquired", "invalid")
"""Keys of ``TargetEstimator.counters``. Every accepted sample counts in exactly one of
``fused`` (on time, including the first one), ``fused_late`` or ``reacquired``; every dropped
one in exactly one of ``duplicates``, ``out_of_order``, ``too_old`` or ``invalid``.
``timeouts`` counts outages past the timeout (once each, whether coasted through or held)."""


@dataclass(frozen=True, eq=False)
class TargetMeasurement:
    """One target sample: ``pos_ned_m`` (2,) or (3,) (z down optional), heading, source time.

    What a feed reports besides the pose, each fused only when present (and, for the two
    rates, when ``estimator.fuse_reported_velocity`` is on):

    * ``vel_ne_m_s``: the reported ground velocity (north, east), i.e. speed and course over
      ground; the course is *not* the heading (a drifting vessel moves sideways);
    * ``yaw_rate_rad_s``: the reported rate of turn;
    * ``heading_measured``: False when the feed reports no heading (AIS 511, a GPS without
      HDT/THS): ``heading_rad`` is then a stand-in (the estimate) kept only for the timeout
      fallback, and is not fused.

    With none of them (the default) the sample is the paper's pose measurement and every
    filter handles it exactly as before.
    """

    t_s: float
    pos_ned_m: Array
    heading_rad: float
    seq: int | None = None
    vel_ne_m_s: Array | None = None
    yaw_rate_rad_s: float | None = None
    heading_measured: bool = True

    def __post_init__(self) -> None:
        pos = np.asarray(self.pos_ned_m, dtype=float)
        if pos.shape not in ((2,), (3,)):
            raise ValueError(f"pos_ned_m: expected shape (2,) or (3,), found {pos.shape}")
        object.__setattr__(self, "pos_ned_m", pos)
        if self.vel_ne_m_s is not None:
            vel = np.asarray(self.vel_ne_m_s, dtype=float)
            if vel.shape != (2,):
                raise ValueError(f"vel_ne_m_s: expected shape (2,), found {vel.shape}")
            object.__setattr__(self, "vel_ne_m_s", vel)

    def is_finite(self) -> bool:
        """All numbers finite (a non-finite sample is dropped and counted as ``invalid``)."""
        return (
            math.isfinite(self.t_s)
            and math.isfinite(self.heading_rad)
            and all(map(math.isfinite, self.pos_ned_m.tolist()))
            and (self.vel_ne_m_s is None or all(map(math.isfinite, self.vel_ne_m_s.tolist())))
            and (self.yaw_rate_rad_s is None or math.isfinite(self.yaw_rate_rad_s))
        )


class Reported(NamedTuple):
    """Which parts of a sample a filter fuses (built by the estimator from a :class:`TargetMeasurement`).

    ``position``/``heading``: fuse the position / the heading; ``vel_ne_m_s`` / ``yaw_rate_rad_s``:
    the reported ground velocity and rate of turn, or None.
    """

    position: bool
    heading: bool
    vel_ne_m_s: Array | None
    yaw_rate_rad_s: float | None


class Kinematics(NamedTuple):
    """Position (3,) NED, heading, velocity (3,) NED and yaw rate of the target: one time's state."""

    pos_ned_m: Array
    heading_rad: float
    vel_ned_m_s: Array
    yaw_rate_rad_s: float


def position_std_m(cov: Array) -> float:
    """sigma_p = sqrt(lambda_max(P_ne)): the 1-sigma position uncertainty in its worst direction, ``P_ne`` the
    north-east block of a filter's covariance (its first two states in both filters); closed form for 2 x 2."""
    a, b, c = float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 1])
    return math.sqrt(max(0.5 * (a + c) + math.hypot(0.5 * (a - c), b), 0.0))


@dataclass(frozen=True, eq=False)
class TargetEstimate:
    """The target as estimated at ``t_s``.

    ``pos_ned_m`` and ``vel_ned_m_s`` are (3,) (z = 0 and v_z = 0 if z was never measured);
    ``cov`` is the planar filter's covariance in the estimator's own state order (see its
    module); ``age_s`` is the time since the source time of the last fused sample (``inf``
    before the first). ``status == "lost"`` is the paper's fallback: the last received pose,
    zero velocities. ``status == "coasting"``: no fix for longer than the timeout, the
    prediction still followed (:mod:`rmpf_link.estimation.coasting`); ``coasted_s`` is how long
    it has coasted (lost: how long it coasted before the hold; 0 otherwise) and
    :attr:`pos_std_m` the prediction's position uncertainty. These are the filter's (gating,
    envelope, stand-off, log).

    ``smoothed``: what the law gets when the estimator smooths (``estimator.smoothing``,
    :mod:`rmpf_link.estimation.smoothing`: each fix's correction blended in, C1 in time) and the
    target is tracked; None otherwise (the law gets the filter's state).
    """

    t_s: float
    pos_ned_m: Array
    heading_rad: float
    vel_ned_m_s: Array
    yaw_rate_rad_s: float
    cov: Array
    status: EstimateStatus
    age_s: float
    smoothed: Kinematics | None = None
    coasted_s: float = 0.0

    @property
    def pos_std_m(self) -> float:
        """sigma_p: the 1-sigma position uncertainty in its worst direction (:func:`position_std_m` of ``cov``)."""
        return position_std_m(self.cov)

    def target_state(self, n: int) -> TargetState:
        """What the law consumes: planar (n = 2) or level 3D (n = 3) target frame; ``smoothed`` if there is one."""
        k = self.smoothed
        pos, heading, vel, rate = (
            (self.pos_ned_m, self.heading_rad, self.vel_ned_m_s, self.yaw_rate_rad_s) if k is None else k
        )
        if n == 2:
            return TargetState(
                pos_ned_m=pos[:2].copy(),
                rot=rot2(heading),
                vel_ned_m_s=vel[:2].copy(),
                omega_rad_s=float(rate),
            )
        if n == 3:
            return TargetState(
                pos_ned_m=pos.copy(),
                rot=rot_z(heading),
                vel_ned_m_s=vel.copy(),
                omega_rad_s=np.array([0.0, 0.0, float(rate)]),
            )
        raise ValueError(f"n: expected 2 or 3, found {n}")


class UpdateResult(enum.Enum):
    """What :meth:`TargetEstimator.update` did with a sample."""

    FUSED = "fused"  # at or after the filter time (or the first sample)
    FUSED_LATE = "fused_late"  # older than the filter time: fused at its source time by a history re-run
    REACQUIRED = "reacquired"  # first sample after an outage longer than the timeout: filter re-initialised
    DUPLICATE = "duplicate"  # same source time as a recently fused sample, or the last fused seq
    OUT_OF_ORDER = "out_of_order"  # older than the last fused sample
    TOO_OLD = "too_old"  # older than the kept history (``history_s``)
    INVALID = "invalid"  # non-finite time, position or heading

    @property
    def accepted(self) -> bool:
        return self in (UpdateResult.FUSED, UpdateResult.FUSED_LATE, UpdateResult.REACQUIRED)


class TargetEstimator(Protocol):
    """Common interface of the target estimators (paper KF and CT-EKF)."""

    counters: dict[str, int]

    def predict(self, t_s: float) -> None:
        """Advance to ``t_s`` (every control tick); earlier or equal times are a no-op."""
        ...

    def update(self, meas: TargetMeasurement) -> UpdateResult:
        """Fuse a sample at its source time (on arrival; may be older or newer than the filter)."""
        ...

    def estimate(self, t_s: float) -> TargetEstimate:
        """The estimate, with the timeout fallback applied at ``t_s``."""
        ...

    def reset(self) -> None:
        """Back to uninitialised, history and counters cleared."""
        ...

    def translate(self, d_ne_m: Array) -> None:
        """Move the target's reference point by ``d_ne_m`` (north, east): state, history and held pose."""
        ...
