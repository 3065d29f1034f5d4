"""What both target estimators share: sample handling, history, timeout, the planar model's interface.

The Kalman equations and the depth filter they run on are :mod:`rmpf_link.estimation.kalman`.

Sample handling (:class:`HistoryEstimator`), the same for both filters:

* every advance of the estimator's time (a ``predict`` tick or a sample newer than it) appends
  ``(t, state)`` to a history kept for ``history_s``;
* a duplicate (source time of a recently fused sample, or the last fused ``seq``) and an
  out-of-order sample (older than the last fused one) are dropped and counted;
* a sample newer than the last fused one but older than the estimator's time is fused at its
  source time: the snapshot at or before ``t_meas`` is restored, predicted to ``t_meas``,
  updated, and then predicted through the same tick times as before, so the result equals
  the on-time arrival exactly; older than the history: ``TOO_OLD``;
* a sample ahead of the estimator's time: predict to ``t_meas``, update; the estimator's time
  is then ``t_meas`` and earlier ``predict`` calls are no-ops (never predicts backwards);
* timeout and coasting (:mod:`rmpf_link.estimation.coasting`): once ``t - t_last > timeout_s``
  (``t_last`` = source time of the last fused sample) the prediction is still followed for up
  to ``coast_s`` more (status ``"coasting"``) while its position uncertainty stays within
  ``coast_max_pos_std_m``; then :meth:`estimate` returns status ``"lost"``: the last received
  pose *as measured*, zero velocity and yaw rate (the paper's fallback, Sec. IV-B), latched
  (the filter is not propagated any more). One outage past the timeout counts one timeout. A
  sample whose source time falls within the coast is fused as any other if it agrees with the
  prediction (:func:`~rmpf_link.estimation.coasting.fix_agrees`); one that does not, and the
  first sample after the hold, re-initialise the filter (``REACQUIRED``): the prediction is
  then wrong, or extrapolated blind beyond what its own covariance or the coast time allows
  (the velocity of a turning target is wrong by then, and for the CT-EKF a linearisation far
  from the truth risks divergence), while the controller has been seeing the held pose;
  restarting from the measurement gives the same well-understood transient as at start-up.
  With ``coast_s = 0`` this is the paper's timeout exactly.

Reported parts (beyond the paper's Sec. IV-B, which measures the pose only): a sample may carry a
ground velocity, a rate of turn, or no heading (:class:`~rmpf_link.estimation.types.TargetMeasurement`).
With ``fuse_reported_velocity`` the rates are fused with ``meas_var_vel_m2_s2`` /
``meas_var_yaw_rate_rad2_s2`` by the model's :meth:`PlanarModel.update_reported` (also at the
first sample, after the pose has started the filter); a missing heading is not fused. A sample
with none of these takes the model's pose update, so a pose-only stream is fused exactly as
before. :meth:`HistoryEstimator.translate` moves the reference point (an AIS antenna's offset
learned late) through the state, the history and the held pose.

What the law gets (``smoothing``): when ``estimator.smoothing`` blends (``blend``, or ``auto``
with the CT-EKF: :meth:`EstimatorConfig.blends`) each accepted sample's
correction (the estimate at the estimator's time after the fusion minus before it) is blended in
over ``smoothing_blend_s`` by :mod:`rmpf_link.estimation.smoothing`, and :meth:`estimate` adds
the result as ``TargetEstimate.smoothed`` while tracking (C1 in time across fixes); the filter,
its history and everything else above are unchanged. A (re-)initialisation starts without an
offset.

Depth: a measured z (down) drives a separate 2-state constant-velocity filter ``[z, v_z]``
(:class:`~rmpf_link.estimation.kalman.DepthFilter`: piecewise-constant white acceleration of
variance ``process_var_depth``, measurement variance ``meas_var_pos_m2``, initial standard
deviations ``init_std_pos_m`` / ``init_std_vel_m_s``), started by the first sample that has a z; samples without z only predict it. z = v_z = 0
until then.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections import deque
from dataclasses import replace
from typing import Any, NamedTuple

import numpy as np

from rmpf_link.config.estimator import EstimatorConfig
from rmpf_link.estimation.coasting import coast_status, fix_agrees
from rmpf_link.estimation.kalman import DepthFilter, FilterState
from rmpf_link.estimation.smoothing import Blend, CorrectionBlender
from rmpf_link.estimation.types import (
    COUNTER_NAMES,
    Kinematics,
    Reported,
    TargetEstimate,
    TargetMeasurement,
    UpdateResult,
    position_std_m,
)
from rmpf_link.model.geometry import Array, wrap_angle_rad

_RECENT_TIMES = 32  # fused source times remembered for duplicate detection
_MAX_DEFERRED_CORRECTIONS = 8  # fixes whose smoothing correction waits for a reader of the estimate, at most


class PlanarReadout(NamedTuple):
    """What the estimate reports from a planar filter state."""

    north_m: float
    east_m: float
    heading_rad: float
    v_north_m_s: float
    v_east_m_s: float
    yaw_rate_rad_s: float
    cov: Array


class PlanarModel(ABC):
    """A planar target filter as pure functions on an immutable state (e.g. ``(x, P)``).

    Implementations must not modify a state they were given: the history shares them.
    """

    @abstractmethod
    def initial(self, pos_ne_m: Array, heading_rad: float) -> Any:
        """State started from a first sample."""

    @abstractmethod
    def predict(self, s: Any, dt: float) -> Any:
        """Propagate by ``dt > 0`` seconds."""

    @abstractmethod
    def update(self, s: Any, pos_ne_m: Array, heading_rad: float) -> Any:
        """Fuse a position (north, east) and heading sample."""

    def update_reported(self, s: Any, pos_ne_m: Array, heading_rad: float, rep: Reported) -> Any:
        """Fuse the parts of a sample that ``rep`` selects (reported velocity, rate of turn, ...)."""
        raise NotImplementedError(f"{type(self).__name__} does not fuse reported velocity")

    def translate(self, s: Any, d_ne_m: Array) -> Any:
        """The state moved by ``d_ne_m`` (north, east): a new origin of the target frame, nothing else changed."""
        raise NotImplementedError(f"{type(self).__name__} cannot be translated")

    @abstractmethod
    def readout(self, s: Any) -> PlanarReadout:
        """Position, heading, velocity, yaw rate and covariance of a state."""

    def motion_readout(self, s: Any) -> PlanarReadout:
        """:meth:`readout` for a reader of the motion only (its ``cov`` may be skipped: None)."""
        return self.readout(s)

    @abstractmethod
    def initial_cov(self) -> Array:
        """P0 (reported before the first sample)."""


class _Correction(NamedTuple):
    """A fix's jump at the estimator's time ``t_s`` for the smoothing: from ``prior`` ``(planar, depth, t_state_s)``
    brought to ``t_s``, to the state after the fusion (``planar``, ``depth`` at ``t_s``)."""

    t_s: float
    prior: tuple[Any, FilterState | None, float]
    planar: Any
    depth: FilterState | None


class _Entry(NamedTuple):
    t_s: float  # estimator time when recorded
    t_state_s: float  # time the state refers to (differs only while lost: not propagated)
    planar: Any  # None before the first sample
    depth: FilterState | None


class HistoryEstimator:
    """The stateful shell around a :class:`PlanarModel`: time, history, gating, timeout, counters."""

    def __init__(self, cfg: EstimatorConfig, model: PlanarModel) -> None:
        self.cfg = cfg
        self.model = model
        self.timeout_s = cfg.timeout_for("rmpf")  # unset: the wire format's default (the daemon sets the feed's)
        self.coast_s = cfg.coast_for("rmpf")  # likewise
        self.coast_max_pos_std_m = cfg.coast_max_pos_std_m
        self._depth = DepthFilter(cfg)
        self._blender = CorrectionBlender(cfg.smoothing_blend_s) if cfg.blends() else None
        self.counters: dict[str, int] = {}
        self.reset()

    # ------------------------------------------------------------------ public API

    def reset(self) -> None:
        """Back to uninitialised; history and counters cleared."""
        self.counters = {name: 0 for name in COUNTER_NAMES}
        self._t: float | None = None  # estimator time: latest predict time or fused source time
        self._t_state = 0.0
        self._planar: Any = None
        self._depth_state: FilterState | None = None
        self._history: deque[_Entry] = deque()
        self._t_fused: float | None = None  # source time of the last fused sample
        self._seq_fused: int | None = None
        self._recent_t: deque[float] = deque(maxlen=_RECENT_TIMES)
        self._last_meas: TargetMeasurement | None = None
        self._outage_counted = False
        self._blend: Blend | None = None  # the correction being blended in (smoothing), None: none
        self._corrections: list[_Correction] = []  # fixes not yet taken into the blend (_blend_now)
        self._held_from: float | None = None  # estimator time the coast ended (the hold began), None: not held
        self._coasted_s = 0.0  # how long the prediction has been followed past the timeout

    def predict(self, t_s: float) -> None:
        """Advance to ``t_s``; a time at or before the estimator's time is a no-op."""
        if self._t is not None and not t_s > self._t:
            return
        self._advance(float(t_s))

    def update(self, meas: TargetMeasurement) -> UpdateResult:
        """Gate, then fuse at the source time (see the module docstring)."""
        if not meas.is_finite():
            return self._count(UpdateResult.INVALID, "invalid")
        t = float(meas.t_s)
        if self._t_fused is not None:
            if t in self._recent_t or (meas.seq is not None and meas.seq == self._seq_fused):
                return self._count(UpdateResult.DUPLICATE, "duplicates")
            if t < self._t_fused:
                return self._count(UpdateResult.OUT_OF_ORDER, "out_of_order")
        if self._t is not None and t < self._t - self.cfg.history_s:
            return self._count(UpdateResult.TOO_OLD, "too_old")
        if self._t_fused is None:
            self._fuse(meas, initialise=True)
            return self._count(UpdateResult.FUSED, "fused")
        if t - self._t_fused > self.timeout_s:
            if not self._outage_counted:
                self.counters["timeouts"] += 1
            self._outage_counted = False
            if not (self._coasting_at(t) and self._agrees(meas)):
                self._fuse(meas, initialise=True)
                return self._count(UpdateResult.REACQUIRED, "reacquired")
        late = self._t is not None and t < self._t
        self._fuse(meas, initialise=False)
        return self._count(UpdateResult.FUSED_LATE, "fused_late") if late else self._count(UpdateResult.FUSED, "fused")

    def translate(self, d_ne_m: Array) -> None:
        """Move the target's reference point by ``d_ne_m`` (north, east) in the state, the history and the held pose.

        For a feed that learns where its position is measured on the target (an AIS antenna's
        offset from the hull centre): the samples after it are of the new point, the filter
        continues without a jump.
        """
        d = np.asarray(d_ne_m, dtype=float)[:2]
        if self._planar is None:
            return
        self._planar = self.model.translate(self._planar, d)
        self._history = deque(
            e if e.planar is None else e._replace(planar=self.model.translate(e.planar, d)) for e in self._history
        )
        if self._last_meas is not None:
            pos = self._last_meas.pos_ned_m.copy()
            pos[:2] += d
            self._last_meas = replace(self._last_meas, pos_ned_m=pos)

    def estimate(self, t_s: float) -> TargetEstimate:
        """The state at the estimator's time (call :meth:`predict` first), or the timeout fallback at ``t_s``.

        ``age_s = t_s - t_last`` (negative if ``t_s`` precedes the last sample's source time);
        tracking and coasting: ``TargetEstimate.t_s`` is the time the state refers to (the
        estimator's time); lost and uninitialised: the ``t_s`` asked for.
        """
        if self._planar is None or self._last_meas is None or self._t_fused is None:
            return TargetEstimate(
                t_s=float(t_s),
                pos_ned_m=np.zeros(3),
                heading_rad=0.0,
                vel_ned_m_s=np.zeros(3),
                yaw_rate_rad_s=0.0,
                cov=self.model.initial_cov(),
                status="uninitialised",
                age_s=math.inf,
            )
        age = t_s - self._t_fused
        z, vz = (float(self._depth_state[0][0]), float(self._depth_state[0][1])) if self._depth_state else (0.0, 0.0)
        o = self.model.readout(self._planar)
        past = age > self.timeout_s
        status = "lost" if self._held_from is not None else coast_status(
            age, self.timeout_s, self.coast_s, position_std_m(o.cov) if past else 0.0, self.coast_max_pos_std_m
        )
        if past and not self._outage_counted:
            self.counters["timeouts"] += 1
            self._outage_counted = True
        if status == "lost":
            m = self._last_meas
            pos = np.array([m.pos_ned_m[0], m.pos_ned_m[1], m.pos_ned_m[2] if m.pos_ned_m.shape[0] == 3 else z])
            return TargetEstimate(
                t_s=float(t_s),
                pos_ned_m=pos,
                heading_rad=wrap_angle_rad(float(m.heading_rad)),
                vel_ned_m_s=np.zeros(3),
                yaw_rate_rad_s=0.0,
                cov=o.cov.copy(),
                status="lost",
                age_s=float(age),
                coasted_s=self._coasted_s,
            )
        if not past:
            self._outage_counted = False
        k = self._kinematics(o, self._depth_state)
        return TargetEstimate(
            t_s=self._t_state,
            pos_ned_m=k.pos_ned_m,
            heading_rad=k.heading_rad,
            vel_ned_m_s=k.vel_ned_m_s,
            yaw_rate_rad_s=k.yaw_rate_rad_s,
            cov=o.cov.copy(),
            status=status,
            age_s=float(age),
            smoothed=None if self._blender is None else self._blender.apply(self._blend_now(), self._t_state, k),
            coasted_s=age - self.timeout_s if past else 0.0,
        )

    # ------------------------------------------------------------------ internals

    def _reported(self, meas: TargetMeasurement) -> Reported | None:
        """What of ``meas`` goes beyond the pose (None: a plain pose sample, the paper's update).

        Reported velocity and rate of turn only with ``fuse_reported_velocity``; a sample
        without a measured heading fuses its position (and rates) only.
        """
        fuse = self.cfg.fuse_reported_velocity
        vel = meas.vel_ne_m_s if fuse else None
        rate = meas.yaw_rate_rad_s if fuse else None
        if vel is None and rate is None and meas.heading_measured:
            return None
        return Reported(True, meas.heading_measured, vel, rate)

    @staticmethod
    def _kinematics(o: PlanarReadout, depth: FilterState | None) -> Kinematics:
        """Position, heading, velocity and yaw rate of a planar readout and a depth state (z = v_z = 0 without one)."""
        z, vz = (float(depth[0][0]), float(depth[0][1])) if depth is not None else (0.0, 0.0)
        return Kinematics(
            np.array([o.north_m, o.east_m, z]), o.heading_rad, np.array([o.v_north_m_s, o.v_east_m_s, vz]), o.yaw_rate_rad_s
        )

    def _count(self, result: UpdateResult, counter: str) -> UpdateResult:
        self.counters[counter] += 1
        return result

    def _propagate(self, planar: Any, depth: FilterState | None, dt: float) -> tuple[Any, FilterState | None]:
        if dt > 0.0:
            if planar is not None:
                planar = self.model.predict(planar, dt)
            if depth is not None:
                depth = self._depth.predict(depth, dt)
        return planar, depth

    def _advance(self, t: float) -> None:
        """Move the estimator's time to ``t`` (> current) and record it; the prediction goes on while the
        coast rule allows (tracking, coasting), and the hold is latched once it does not."""
        if self._planar is not None and self._t_fused is not None and self._held_from is None:
            age = t - self._t_fused
            if age <= self.timeout_s + self.coast_s:
                self._planar, self._depth_state = self._propagate(self._planar, self._depth_state, t - self._t_state)
                self._t_state = t
            if age > self.timeout_s:
                std = position_std_m(self.model.readout(self._planar).cov)
                if coast_status(age, self.timeout_s, self.coast_s, std, self.coast_max_pos_std_m) == "lost":
                    self._held_from = t
                else:
                    self._coasted_s = age - self.timeout_s
        self._t = t
        self._record()

    def _coasting_at(self, t: float) -> bool:
        """Whether a sample with source time ``t`` (past the timeout) falls within the coast."""
        assert self._t_fused is not None
        within = t - self._t_fused <= self.timeout_s + self.coast_s
        return within and (self._held_from is None or t < self._held_from)

    def _agrees(self, meas: TargetMeasurement) -> bool:
        """Whether a fix ending a coast agrees with the prediction at its source time (:func:`fix_agrees`)."""
        t = float(meas.t_s)
        base = next((e for e in reversed(self._history) if e.t_s <= t), None)  # as in _fuse
        if base is None or base.planar is None:
            return False
        planar, _ = self._propagate(base.planar, None, t - base.t_state_s)
        o = self.model.readout(planar)
        y = np.asarray(meas.pos_ned_m[:2], dtype=float) - np.array([o.north_m, o.east_m])
        return fix_agrees(y, o.cov, self.cfg.meas_var_pos_m2)

    def _record(self) -> None:
        h = self._history
        assert self._t is not None
        h.append(_Entry(self._t, self._t_state, self._planar, self._depth_state))
        horizon = self._t - self.cfg.history_s
        while len(h) >= 2 and h[1].t_s <= horizon:
            h.popleft()

    def _fuse(self, meas: TargetMeasurement, initialise: bool) -> None:
        """Fuse ``meas`` at its source time, re-running the ticks recorded after it."""
        t = float(meas.t_s)
        prior = None if initialise or self._blender is None else (self._planar, self._depth_state, self._t_state)
        h = self._history
        replay: list[float] = []
        while h and h[-1].t_s > t:
            replay.append(h.pop().t_s)
        replay.reverse()
        has_z = meas.pos_ned_m.shape[0] == 3
        rep = self._reported(meas)
        predicted = None  # the prior brought to t, when the fusion starts from the prior itself (reused for the blend)
        if initialise:
            planar = self.model.initial(meas.pos_ned_m[:2], float(meas.heading_rad))
            if rep is not None and (rep.vel_ne_m_s is not None or rep.yaw_rate_rad_s is not None):
                # the reported rates start the filter too (the pose is already in its initial state)
                rates = rep._replace(position=False, heading=False)
                planar = self.model.update_reported(planar, meas.pos_ned_m[:2], float(meas.heading_rad), rates)
            depth = self._depth.initial(float(meas.pos_ned_m[2])) if has_z else None
        else:
            base = h[-1]  # exists: the entry of the last fused sample (or a later one) is at or before t
            planar, depth = self._propagate(base.planar, base.depth, t - base.t_state_s)
            assert planar is not None
            if prior is not None and base.planar is prior[0] and base.depth is prior[1] and base.t_state_s == prior[2]:
                predicted = (planar, depth)
            if rep is None:  # the paper's pose measurement: unchanged
                planar = self.model.update(planar, meas.pos_ned_m[:2], float(meas.heading_rad))
            else:
                planar = self.model.update_reported(planar, meas.pos_ned_m[:2], float(meas.heading_rad), rep)
            if has_z:
                depth = self._depth.initial(float(meas.pos_ned_m[2])) if depth is None else self._depth.update(depth, float(meas.pos_ned_m[2]))
        self._planar, self._depth_state, self._t_state = planar, depth, t
        self._t_fused, self._seq_fused, self._last_meas = t, meas.seq, meas
        self._held_from, self._coasted_s = None, 0.0  # a fix: the coast is over (the replay below runs the rule again)
        self._recent_t.append(t)
        self._t = t  # the replay below brings it back to the latest tick
        self._record()
        for tau in replay:
            self._advance(tau)
        if self._blender is None or prior is None:
            self._blend, self._corrections = None, []
            return
        # the jump at the estimator's time, taken into the blend by its next reader (_blend_now)
        if predicted is not None and not replay:  # the same propagation of the same state to the same time
            prior = (*predicted, self._t_state)
        if len(self._corrections) >= _MAX_DEFERRED_CORRECTIONS:  # nobody reads the estimate: do not hoard states
            self._blend_now()
        self._corrections.append(_Correction(self._t_state, prior, self._planar, self._depth_state))

    def _blend_now(self) -> Blend | None:
        """The blend with the corrections of the fixes since the last call taken in, in order.

        Deferred from :meth:`_fuse` to the next reader of the estimate: the sample is in the filter
        on arrival; what the law gets from it is needed at the next tick. Each correction is the
        jump at the estimator's time then: the prior state brought there (a sample ahead) vs the
        state after the fusion; the states are immutable, so the result is the same as at the fusion.
        """
        assert self._blender is not None
        for c in self._corrections:
            planar0, depth0 = self._propagate(c.prior[0], c.prior[1], c.t_s - c.prior[2])
            before = self._kinematics(self.model.motion_readout(planar0), depth0)
            after = self._kinematics(self.model.motion_readout(c.planar), c.depth)
            self._blend = self._blender.corrected(self._blend, c.t_s, before, after)
        self._corrections = []
        return self._blend
