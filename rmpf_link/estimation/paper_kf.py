"""The paper's target filter (Sec. IV-B): linear constant-velocity Kalman filter on the target pose.

State ``x = [x, y, psi, v_x, v_y, omega]`` (NED north/east position, heading, their rates);
this order is also the order of ``TargetEstimate.cov``. Model (Sec. IV-B)

    p' = v, v' = a,   psi' = omega, omega' = alpha

with ``a``, ``alpha`` white; discretised for the actual ``dt`` of every call:

* ``F(dt)`` = matrix exponential of the CV model (exact): identity plus ``dt`` from each rate
  to its position;
* ``Q(dt)`` = piecewise-constant white acceleration per axis pair (x, v_x), (y, v_y),
  (psi, omega), i.e. filterpy's ``Q_discrete_white_noise(2, dt, var)`` =
  ``var * [[dt^4/4, dt^3/2], [dt^3/2, dt^2]]`` with ``var`` = ``process_var_pos`` (0.1),
  ``process_var_pos`` (0.1), ``process_var_heading`` (1e-4);
* ``H = [I_3 0]``, ``R = diag(0.1, 0.1, 1e-4)`` (``meas_var_pos_m2``, ``meas_var_heading_rad2``);
* ``P0 = diag(2^2, 2^2, 1^2, 0.1^2, 0.1^2, 0.1^2)`` (the ``init_std_*``); the first sample
  sets x, y, psi, velocities zero.

Beyond the paper (a feed that reports more than the pose, :meth:`PaperCVModel.update_reported`):
a reported ground velocity measures ``[v_x, v_y]`` (``meas_var_vel_m2_s2`` per axis) and a
reported rate of turn ``omega`` (``meas_var_yaw_rate_rad2_s2``); a sample without a heading
fuses only what it has. A pose-only sample takes exactly the update above.

Predicted every control tick, updated when a sample arrives. Note that the discrete-noise
``Q`` is not additive in ``dt``: ten 0.1 s predictions inject ~1/10 of the velocity noise of
one 1 s prediction, so this filter's bandwidth depends on the tick rate (as in the authors'
implementation). The heading innovation is wrapped to [-pi, pi) and the heading state is kept
wrapped. Matrices for the last ``dt`` are cached (the control tick is nearly constant).

Accuracy on the target of the paper scenario (Sec. IV-D), next to the improved filter's
(:mod:`rmpf_link.estimation.ct_ekf`): docs/paper.md, "Target estimators on the paper loiter".
"""

from __future__ import annotations

import numpy as np

from rmpf_link.config.estimator import EstimatorConfig
from rmpf_link.estimation.base import HistoryEstimator, PlanarModel, PlanarReadout
from rmpf_link.estimation.kalman import (
    FilterState,
    kf_predict,
    kf_update_leading,
    kf_update_linearised,
    translate_state,
    wrapped_heading_measurement,
)
from rmpf_link.estimation.types import Reported
from rmpf_link.model.geometry import Array, wrap_angle_rad

_N = 6
_RATE_OF = ((0, 3), (1, 4), (2, 5))  # (position-like index, its rate index)


class PaperCVModel(PlanarModel):
    """F, Q, H, R, P0 of Sec. IV-B as pure functions; ``(x, P)`` in, ``(x, P)`` out."""

    def __init__(self, cfg: EstimatorConfig) -> None:
        self._var = (cfg.process_var_pos, cfg.process_var_pos, cfg.process_var_heading)  # per axis pair of _RATE_OF
        self.R = np.diag([cfg.meas_var_pos_m2, cfg.meas_var_pos_m2, cfg.meas_var_heading_rad2])
        self._var_pos, self._var_heading = cfg.meas_var_pos_m2, cfg.meas_var_heading_rad2
        self._var_vel, self._var_rate = cfg.meas_var_vel_m2_s2, cfg.meas_var_yaw_rate_rad2_s2
        self.P0 = np.diag(
            [
                cfg.init_std_pos_m**2,
                cfg.init_std_pos_m**2,
                cfg.init_std_heading_rad**2,
                cfg.init_std_vel_m_s**2,
                cfg.init_std_vel_m_s**2,
                cfg.init_std_yaw_rate_rad_s**2,
            ]
        )
        self._cache_dt = -1.0
        self._cache_fq: tuple[Array, Array] = (np.eye(_N), np.zeros((_N, _N)))

    def transition(self, dt: float) -> tuple[Array, Array]:
        """``(F(dt), Q(dt))``; cached for the last ``dt``.

        Q is filterpy's ``Q_discrete_white_noise(2, dt, var)`` per axis pair, written out as
        ``var [[dt^4/4, dt^3/2], [dt^3/2, dt^2]]`` (calling it per tick goes through
        scipy's ``block_diag``, which costs more than the rest of the predict; the tests check the
        two are equal).
        """
        if dt != self._cache_dt:
            F = np.eye(_N)
            Q = np.zeros((_N, _N))
            c4, c3, c2 = 0.25 * dt**4, 0.5 * dt**3, dt * dt
            for (i, j), v in zip(_RATE_OF, self._var):  # each entry of a pair's block set on its own (no matrix sums)
                F[i, j] = dt
                Q[i, i], Q[i, j], Q[j, i], Q[j, j] = c4 * v, c3 * v, c3 * v, c2 * v
            self._cache_dt, self._cache_fq = dt, (F, Q)
        return self._cache_fq

    def initial(self, pos_ne_m: Array, heading_rad: float) -> FilterState:
        x = np.array([pos_ne_m[0], pos_ne_m[1], wrap_angle_rad(heading_rad), 0.0, 0.0, 0.0])
        return x, self.P0

    def predict(self, s: FilterState, dt: float) -> FilterState:
        F, Q = self.transition(dt)
        x, P = kf_predict(s[0], s[1], F, Q)
        x[2] = wrap_angle_rad(x[2])
        return x, P

    def update(self, s: FilterState, pos_ne_m: Array, heading_rad: float) -> FilterState:
        x = s[0]
        z = np.array([pos_ne_m[0], pos_ne_m[1], wrapped_heading_measurement(heading_rad, float(x[2]))])
        x, P = kf_update_leading(x, s[1], z, self.R)
        x[2] = wrap_angle_rad(float(x[2]))  # on a float: the same value, without numpy scalar math
        return x, P

    def update_reported(self, s: FilterState, pos_ne_m: Array, heading_rad: float, rep: Reported) -> FilterState:
        """Fuse the rows ``rep`` selects: position, heading, reported velocity ``[v_x, v_y]``, rate of turn ``omega``.

        Still linear (``H`` = the selected rows of I_6): the velocity states are the course and
        speed over ground and ``psi`` the heading, so course and heading stay separate and
        nothing assumes motion along the heading.
        """
        x, P = s
        rows: list[int] = []
        z: list[float] = []
        var: list[float] = []
        if rep.position:
            rows += [0, 1]
            z += [float(pos_ne_m[0]), float(pos_ne_m[1])]
            var += [self._var_pos, self._var_pos]
        if rep.heading:
            rows.append(2)
            z.append(wrapped_heading_measurement(heading_rad, float(x[2])))
            var.append(self._var_heading)
        if rep.vel_ne_m_s is not None:
            rows += [3, 4]
            z += [float(rep.vel_ne_m_s[0]), float(rep.vel_ne_m_s[1])]
            var += [self._var_vel, self._var_vel]
        if rep.yaw_rate_rad_s is not None:
            rows.append(5)
            z.append(float(rep.yaw_rate_rad_s))
            var.append(self._var_rate)
        if not rows:
            return s
        H = np.eye(_N)[rows]
        x, P, _ = kf_update_linearised(x, P, np.array(z) - H @ x, H, np.diag(var))
        x[2] = wrap_angle_rad(float(x[2]))
        return x, P

    def translate(self, s: FilterState, d_ne_m: Array) -> FilterState:
        return translate_state(s, d_ne_m)

    def readout(self, s: FilterState) -> PlanarReadout:
        x = s[0]
        return PlanarReadout(float(x[0]), float(x[1]), float(x[2]), float(x[3]), float(x[4]), float(x[5]), s[1])

    def initial_cov(self) -> Array:
        return self.P0.copy()


class PaperKalmanFilter(HistoryEstimator):
    """The paper's linear CV Kalman filter with the shared sample handling (``type: paper``)."""

    def __init__(self, cfg: EstimatorConfig) -> None:
        super().__init__(cfg, PaperCVModel(cfg))
