"""The coast rule: how long the law keeps following the estimator's prediction while target fixes are missing.

The paper (Sec. IV-B) predicts the target between fixes and, once no fix has come for the
timeout, holds it at its last received pose with zero velocity. The daemon adds *coasting* in
between. With ``a = t - t_f`` the time since the source time of the last fused fix,
``T_o`` the timeout (``estimator.timeout_s``), ``T_c`` the coast time (``estimator.coast_s``), both
per feed (:data:`rmpf_link.config.estimator.FEED_DEFAULTS`), and ``sigma_max``
(``estimator.coast_max_pos_std_m``):

* ``a <= T_o``: **tracking**, the filter's prediction between fixes, as in the paper;
* ``T_o < a <= T_o + T_c`` and ``sigma_p(t) <= sigma_max``: **coasting**: the prediction is
  still followed, exactly as while tracking (the same model, the same blend), its covariance
  ``P(t)`` growing by the model's process noise with every prediction step;
* otherwise **lost**: the paper's fallback (last received pose, zero velocity). The hold is
  latched: the prediction is not propagated any more, and the next fix re-initialises the
  filter (``REACQUIRED``), as after the paper's timeout.

``sigma_p = sqrt(lambda_max(P_ne))``: the 1-sigma position uncertainty of the prediction in its
worst direction (:func:`~rmpf_link.estimation.types.position_std_m`, ``TargetEstimate.pos_std_m``).
A fix during the coast ends it. It is fused as any other (the filter is not re-initialised; its
correction is blended in by :mod:`rmpf_link.estimation.smoothing`) if it agrees with the
prediction at its source time: with ``y`` the position innovation and ``S = P_ne + R_ne``,

    d^2 = y^T S^-1 y <= chi2_2(0.999) = 13.8                          (:func:`fix_agrees`)

Otherwise the prediction was wrong (the target manoeuvred, or moved by more than the filter
allows, during the silence) and the fix re-initialises the filter, as after the paper's timeout.
With ``T_c = 0`` the rule is the paper's: lost at the timeout (``rmpf-sim experiment paper``
flies that).

:class:`CoastTally` counts the coasts for ``summary.json``. Pure: times are arguments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rmpf_link.estimation.types import EstimateStatus, TargetEstimate
from rmpf_link.model.geometry import Array

AGREES_CHI2 = 13.815510557964274  # chi-square with 2 degrees of freedom at 0.999: -2 ln(0.001)


def coast_status(age_s: float, timeout_s: float, coast_s: float, pos_std_m: float, max_pos_std_m: float) -> EstimateStatus:
    """The coast rule (module docstring) for a filter that has been started and is not held yet.

    ``pos_std_m`` is sigma_p of the prediction at the same time (only looked at past the timeout).
    """
    if age_s <= timeout_s:
        return "tracking"
    if age_s <= timeout_s + coast_s and pos_std_m <= max_pos_std_m:
        return "coasting"
    return "lost"


def fix_agrees(innovation_ne_m: Array, cov: Array, meas_var_pos_m2: float) -> bool:
    """Whether a fix ending a coast agrees with the prediction: d^2 = y^T (P_ne + r I)^-1 y <= :data:`AGREES_CHI2`.

    ``innovation_ne_m`` is the fix's position minus the predicted one (north, east), ``cov`` the
    prediction's covariance (north and east first), ``meas_var_pos_m2`` the fix's variance per axis.
    """
    S = cov[:2, :2] + meas_var_pos_m2 * np.eye(2)
    y = np.asarray(innovation_ne_m, dtype=float)
    return float(y @ np.linalg.solve(S, y)) <= AGREES_CHI2


@dataclass
class CoastTally:
    """The coasts seen tick by tick (``summary.json``'s ``coasting``).

    ``coasts``: episodes (entered from tracking); ``time_s``: the time spent coasting (each
    episode's ``TargetEstimate.coasted_s`` at its last coasting tick); ``longest_s``: the longest
    episode; ``max_pos_std_m``: the largest sigma_p followed while coasting; ``held``: episodes that
    ended in the hold (the coast time was over or sigma_p passed the bound) instead of with a fix.
    """

    coasts: int = 0
    longest_s: float = 0.0
    max_pos_std_m: float = 0.0
    held: int = 0
    _done_s: float = 0.0  # the finished episodes
    _current_s: float = 0.0  # the running episode
    _previous: EstimateStatus = "uninitialised"

    def add(self, est: TargetEstimate) -> None:
        """One tick's estimate."""
        if est.status == "coasting":
            self.coasts += self._previous != "coasting"
            self._current_s = est.coasted_s
            self.longest_s = max(self.longest_s, est.coasted_s)
            self.max_pos_std_m = max(self.max_pos_std_m, est.pos_std_m)
        elif self._previous == "coasting":
            self._done_s += self._current_s
            self._current_s = 0.0
            self.held += est.status == "lost"
        self._previous = est.status

    @property
    def time_s(self) -> float:
        return self._done_s + self._current_s

    def summary(self) -> dict[str, float | int]:
        return {
            "coasts": self.coasts,
            "time_s": round(self.time_s, 3),
            "longest_s": round(self.longest_s, 3),
            "max_pos_std_m": round(self.max_pos_std_m, 6),
            "held": self.held,
        }
