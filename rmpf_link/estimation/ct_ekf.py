"""Improved target estimator (``type: ct_ekf``): IMM of two coordinated-turn EKFs with a drift state.

Each model-conditioned filter is a coordinated-turn EKF on the state
``x = [x, y, psi, u, r, c_n, c_e]`` (also the order of ``TargetEstimate.cov``): NED position,
heading, speed through the water along the heading ``u``, yaw rate ``r`` and a slowly varying
NED drift velocity ``c`` (current, wind, or any steady bias between heading and course):

    p' = u [cos psi, sin psi] + c,   psi' = r,   u' = w_u,   r' = w_r,   c' = w_c

Course != heading is handled: the ground velocity is ``u e(psi) + c``. With a constant current
the ground speed and the drift angle vary around a loiter while ``c`` stays constant, which a
constant drift-angle state could not represent. Speed and yaw rate are held between samples,
so a loitering target (the paper's: 1 m/s on a 60 m circle, r = -1/60 rad/s) is followed
without the lag of a constant-velocity model. The measurement ``[x, y, psi]`` is linear
(``H = [I_3 0]``, ``R`` as the paper's); the heading innovation is wrapped to [-pi, pi).

Exact discretisation for constant ``u, r, c`` over ``dt``, with ``a = r dt / 2``,
``m = psi + a`` and ``s(a) = sin(a) / a`` (by its series near 0, so ``r -> 0`` is the straight
line without a division by zero):

    p+ = p + u dt s(a) [cos m, sin m] + c dt,   psi+ = psi + r dt,   u, r, c unchanged

and its exact Jacobian. Process noise: continuous white noise of PSD ``q_u``, ``q_r``, ``q_c`` on
``u'``, ``r'``, ``c'`` integrated over ``dt`` along the linearised motion: along the track the
``q_u [dt^3/3, dt^2/2; dt^2/2, dt]`` block, across it the ``u``-scaled triple integrator
``q_r [u^2 dt^5/20, u dt^4/8, u dt^3/6; ., dt^3/3, dt^2/2; ., ., dt]`` through psi, and
``q_c [dt^3/3, dt^2/2; ., dt]`` per drift axis; being continuous, the filter behaves the same
at any tick rate (unlike the paper's discrete-noise filter).

One PSD pair cannot be both quiet on a steady loiter and quick after a speed step or a sharp
turn, so two such EKFs run as an interacting multiple model (IMM): *cruise* (small ``q_u``,
``q_r``) and *manoeuvre* (large), with Markov switching of mean sojourn times
``ct_cruise_sojourn_s`` / ``ct_manoeuvre_sojourn_s`` (switch probability
``1 - exp(-Delta / tau)`` over the ``Delta`` between samples). Both models are predicted every
tick; at a sample the predicted model states are mixed, each is updated and reweighted by its
likelihood; the estimate is the probability-weighted combination (moment-matched covariance).
Both start from the first pose with ``u = r = c = 0``, standard deviations ``init_std_pos_m``,
``init_std_heading_rad``, ``ct_init_std_speed_m_s``, ``init_std_yaw_rate_rad_s``,
``ct_init_std_current_m_s``, model probabilities at the chain's stationary distribution.

A feed that reports more than the pose (AIS, NMEA, the wire format's velocity) is fused by
:meth:`CoordinatedTurnModel.update_reported`: the ground velocity ``u e(psi) + c`` (so a course
other than the heading is the drift, never forced onto the heading) and the rate of turn ``r``.

The defaults make the cruise model nearly constant-speed, constant-turn and the cruise mode's
sojourn long (10 000 s): the mixing at every sample then hardly disturbs a steady target, and the
likelihoods still hand a manoeuvre to the manoeuvre model (why and what it measures:
docs/paper.md, "The tuning").

Accuracy against the paper's filter on the target of the paper scenario (Sec. IV-D) and on
manoeuvring targets, and why one CT-EKF is not enough (hence the IMM): docs/paper.md, "Target
estimators on the paper loiter" (``tests/unit/test_estimation_accuracy.py`` checks shorter runs
with margins). Timings: bench/RESULTS.md.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rmpf_link.config.estimator import EstimatorConfig
from rmpf_link.estimation.base import HistoryEstimator, PlanarModel, PlanarReadout
from rmpf_link.estimation.kalman import (
    FilterState,
    kf_update_leading_innovation,
    kf_update_linearised,
    symmetrised,
    translate_state,
    wrapped_heading_measurement,
)
from rmpf_link.estimation.types import Reported
from rmpf_link.model.geometry import Array, wrap_angle_rad

_LOG_2PI = math.log(2.0 * math.pi)
_MU_FLOOR = 1e-9  # smallest model probability carried into a mixing step
_SERIES_BELOW = 1e-2  # |a| below which s(a) and s'(a) use their Taylor series
_EYE7 = np.eye(7)


def gaussian_loglik(y: Array, s_inv: Array) -> float:
    """``log N(y; 0, S) = -(y^T S^-1 y - log det S^-1 + m log 2 pi) / 2`` of an m-vector innovation ``y``.

    S is SPD, so ``det S^-1 > 0``. For m = 3 (the pose) on floats, the determinant by cofactors
    (``S = P + R`` with measurement variances of 1e-4 and more: ``S^-1`` is far from overflow);
    other sizes by ``slogdet``.
    """
    if y.shape[0] != 3:
        return -0.5 * (float(y @ s_inv @ y) - float(np.linalg.slogdet(s_inv)[1]) + y.shape[0] * _LOG_2PI)
    y0, y1, y2 = y.tolist()
    (a, b, c), (d, e, f), (g, h, i) = s_inv.tolist()
    quad = y0 * (a * y0 + b * y1 + c * y2) + y1 * (d * y0 + e * y1 + f * y2) + y2 * (g * y0 + h * y1 + i * y2)
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return -0.5 * (quad - math.log(det) + 3.0 * _LOG_2PI)


def sinc_and_derivative(a: float) -> tuple[float, float]:
    """``s(a) = sin(a)/a`` and ``s'(a) = (a cos a - sin a)/a^2``, accurate to rounding near a = 0."""
    if abs(a) < _SERIES_BELOW:
        a2 = a * a
        s = 1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0))
        ds = -a / 3.0 * (1.0 - a2 / 10.0 * (1.0 - a2 / 28.0 * (1.0 - a2 / 54.0)))
        return s, ds
    sa, ca = math.sin(a), math.cos(a)
    return sa / a, (a * ca - sa) / (a * a)


class CoordinatedTurnModel(PlanarModel):
    """One coordinated-turn EKF with drift (motion model, Jacobian, process noise) as pure functions."""

    def __init__(self, cfg: EstimatorConfig, speed_psd_m2_s3: float, yaw_rate_psd_rad2_s3: float) -> None:
        self.q_u = speed_psd_m2_s3
        self.q_r = yaw_rate_psd_rad2_s3
        self.q_c = cfg.ct_current_psd_m2_s3
        self.R = np.diag([cfg.meas_var_pos_m2, cfg.meas_var_pos_m2, cfg.meas_var_heading_rad2])
        self._var_pos, self._var_heading = cfg.meas_var_pos_m2, cfg.meas_var_heading_rad2
        self._var_vel, self._var_rate = cfg.meas_var_vel_m2_s2, cfg.meas_var_yaw_rate_rad2_s2
        self.P0 = np.diag(
            [
                cfg.init_std_pos_m**2,
                cfg.init_std_pos_m**2,
                cfg.init_std_heading_rad**2,
                cfg.ct_init_std_speed_m_s**2,
                cfg.init_std_yaw_rate_rad_s**2,
                cfg.ct_init_std_current_m_s**2,
                cfg.ct_init_std_current_m_s**2,
            ]
        )

    def transition(self, x: Array, dt: float) -> tuple[Array, Array, Array]:
        """``(f(x, dt), F = df/dx at x, Q(x, dt))`` for a step of ``dt`` seconds."""
        px, py, psi, u, r, cn, ce = x.tolist()
        a = 0.5 * r * dt
        m = psi + a
        s, ds = sinc_and_derivative(a)
        cm, sm = math.cos(m), math.sin(m)
        k = u * dt * s  # chord length
        x_new = np.array([px + k * cm + cn * dt, py + k * sm + ce * dt, wrap_angle_rad(psi + r * dt), u, r, cn, ce])

        dk_dr = 0.5 * u * dt * dt * ds
        hk = 0.5 * dt * k
        # F = I but for rows 0-2 (filled into a copy of I: building 7 x 7 from lists costs more than the rest)
        F = _EYE7.copy()
        F[0, 2], F[0, 3], F[0, 4], F[0, 5] = -k * sm, dt * s * cm, dk_dr * cm - hk * sm, dt
        F[1, 2], F[1, 3], F[1, 4], F[1, 6] = k * cm, dt * s * sm, dk_dr * sm + hk * cm, dt
        F[2, 4] = dt

        dt2 = dt * dt
        dt3 = dt2 * dt
        qu, qr, qc = self.q_u, self.q_r, self.q_c
        along = qu * dt3 / 3.0  # along-track position variance from w_u
        lat = qr * u * u * dt3 * dt2 / 20.0  # across-track position variance from w_r
        cur = qc * dt3 / 3.0
        pos_psi = qr * u * dt2 * dt2 / 8.0
        pos_r = qr * u * dt3 / 6.0
        pos_u = qu * dt2 / 2.0
        pos_c = qc * dt2 / 2.0
        psi_psi, psi_r = qr * dt3 / 3.0, qr * dt2 / 2.0
        qxx = along * cm * cm + lat * sm * sm + cur
        qxy = (along - lat) * cm * sm
        qyy = along * sm * sm + lat * cm * cm + cur
        q02, q03, q04, q12, q13, q14, qcc = -pos_psi * sm, pos_u * cm, -pos_r * sm, pos_psi * cm, pos_u * sm, pos_r * cm, qc * dt
        Q = np.fromiter(  # flat, then shaped: cheaper than from nested lists (or np.array of a tuple)
            (qxx, qxy, q02, q03, q04, pos_c, 0.0,
             qxy, qyy, q12, q13, q14, 0.0, pos_c,
             q02, q12, psi_psi, 0.0, psi_r, 0.0, 0.0,
             q03, q13, 0.0, qu * dt, 0.0, 0.0, 0.0,
             q04, q14, psi_r, 0.0, qr * dt, 0.0, 0.0,
             pos_c, 0.0, 0.0, 0.0, 0.0, qcc, 0.0,
             0.0, pos_c, 0.0, 0.0, 0.0, 0.0, qcc), float, 49,
        ).reshape(7, 7)  # fmt: skip
        return x_new, F, Q

    def initial(self, pos_ne_m: Array, heading_rad: float) -> FilterState:
        x = np.array([pos_ne_m[0], pos_ne_m[1], wrap_angle_rad(heading_rad), 0.0, 0.0, 0.0, 0.0])
        return x, self.P0

    def predict(self, s: FilterState, dt: float) -> FilterState:
        """``x+ = f(x)``, ``P+ = sym(F P F^T + Q)`` (:func:`~rmpf_link.estimation.kalman.symmetrised`).

        ``np.dot`` rather than ``@`` (the same BLAS product at half the call cost on 7 x 7), the sum in place.
        """
        x, F, Q = self.transition(s[0], dt)
        P = np.dot(np.dot(F, s[1]), F.T)
        P += Q
        return x, symmetrised(P)

    def update(self, s: FilterState, pos_ne_m: Array, heading_rad: float) -> FilterState:
        return self.update_likelihood(s, pos_ne_m, heading_rad)[0]

    def update_likelihood(self, s: FilterState, pos_ne_m: Array, heading_rad: float) -> tuple[FilterState, float]:
        """Update, and the log-likelihood of the sample under the predicted state (:func:`gaussian_loglik`)."""
        x = s[0]
        z = np.array([pos_ne_m[0], pos_ne_m[1], wrapped_heading_measurement(heading_rad, float(x[2]))])
        x, P, y, s_inv = kf_update_leading_innovation(x, s[1], z, self.R)
        x[2] = wrap_angle_rad(float(x[2]))  # on a float: the same value, without numpy scalar math
        return (x, P), gaussian_loglik(y, s_inv)

    def update_reported(self, s: FilterState, pos_ne_m: Array, heading_rad: float, rep: Reported) -> FilterState:
        return self.update_reported_likelihood(s, pos_ne_m, heading_rad, rep)[0]

    def update_reported_likelihood(
        self, s: FilterState, pos_ne_m: Array, heading_rad: float, rep: Reported
    ) -> tuple[FilterState, float]:
        """EKF update with the rows ``rep`` selects, and the log-likelihood of those rows.

        Reported ground velocity: ``h(x) = u [cos psi, sin psi] + c`` (the course is not the
        heading: the drift ``c`` carries the difference), Jacobian rows
        ``[0, 0, -u sin psi, cos psi, 0, 1, 0]`` and ``[0, 0, u cos psi, sin psi, 0, 0, 1]``;
        rate of turn: ``h = r``; position and heading as in :meth:`update`.
        """
        x, P = s
        psi, u = float(x[2]), float(x[3])
        c, sn = math.cos(psi), math.sin(psi)
        rows: list[list[float]] = []
        y: list[float] = []
        var: list[float] = []
        if rep.position:
            rows += [[1.0, 0, 0, 0, 0, 0, 0], [0, 1.0, 0, 0, 0, 0, 0]]
            y += [float(pos_ne_m[0]) - float(x[0]), float(pos_ne_m[1]) - float(x[1])]
            var += [self._var_pos, self._var_pos]
        if rep.heading:
            rows.append([0, 0, 1.0, 0, 0, 0, 0])
            y.append(wrap_angle_rad(heading_rad - psi))
            var.append(self._var_heading)
        if rep.vel_ne_m_s is not None:
            rows += [[0, 0, -u * sn, c, 0, 1.0, 0], [0, 0, u * c, sn, 0, 0, 1.0]]
            y += [float(rep.vel_ne_m_s[0]) - (u * c + float(x[5])), float(rep.vel_ne_m_s[1]) - (u * sn + float(x[6]))]
            var += [self._var_vel, self._var_vel]
        if rep.yaw_rate_rad_s is not None:
            rows.append([0, 0, 0, 0, 1.0, 0, 0])
            y.append(float(rep.yaw_rate_rad_s) - float(x[4]))
            var.append(self._var_rate)
        if not rows:
            return s, 0.0
        yv = np.array(y)
        x_new, p_new, s_inv = kf_update_linearised(x, P, yv, np.array(rows), np.diag(var))
        x_new[2] = wrap_angle_rad(float(x_new[2]))
        return (x_new, p_new), gaussian_loglik(yv, s_inv)

    def translate(self, s: FilterState, d_ne_m: Array) -> FilterState:
        return translate_state(s, d_ne_m)

    def readout(self, s: FilterState) -> PlanarReadout:
        return PlanarReadout(*motion(s[0]), s[1])

    def initial_cov(self) -> Array:
        return self.P0.copy()


class IMMState(NamedTuple):
    """Cruise and manoeuvre filter states, model probabilities, time since the last sample."""

    filters: tuple[FilterState, FilterState]
    mu: Array
    since_update_s: float


def motion(x: Array) -> tuple[float, float, float, float, float, float]:
    """(north, east, heading, v_north, v_east, yaw rate) of a state: the ground velocity ``u e(psi) + c``."""
    px, py, psi, u, r, cn, ce = x.tolist()
    return px, py, psi, u * math.cos(psi) + cn, u * math.sin(psi) + ce, r


def _aligned(f0: FilterState, f1: FilterState, ref_heading_rad: float) -> tuple[Array, Array]:
    """Copies of both means with their headings as ``ref_heading_rad`` plus the wrapped offset from it."""
    x0, x1 = f0[0].copy(), f1[0].copy()
    x0[2] = ref_heading_rad + wrap_angle_rad(x0[2] - ref_heading_rad)
    x1[2] = ref_heading_rad + wrap_angle_rad(x1[2] - ref_heading_rad)
    return x0, x1


def _spread(P0: Array, P1: Array, w0: float, d: Array) -> Array:
    """The mixture's covariance ``w0 P0 + w1 P1 + w0 w1 d d^T`` (``d`` the difference of the aligned means)."""
    w1 = 1.0 - w0
    return w0 * P0 + w1 * P1 + (w0 * w1) * (d[:, None] * d)


def mix_two(f0: FilterState, f1: FilterState, w0: float, ref_heading_rad: float) -> FilterState:
    """Moment match of ``w0 N(f0) + (1 - w0) N(f1)``; headings averaged as offsets from ``ref_heading_rad``."""
    x0, x1 = _aligned(f0, f1, ref_heading_rad)
    x = w0 * x0 + (1.0 - w0) * x1
    x[2] = wrap_angle_rad(x[2])
    return x, _spread(f0[1], f1[1], w0, x0 - x1)


class InteractingCTModel(PlanarModel):
    """IMM of a cruise and a manoeuvre :class:`CoordinatedTurnModel` (see the module docstring)."""

    def __init__(self, cfg: EstimatorConfig) -> None:
        self.models = (
            CoordinatedTurnModel(cfg, cfg.ct_cruise_speed_psd_m2_s3, cfg.ct_cruise_yaw_rate_psd_rad2_s3),
            CoordinatedTurnModel(cfg, cfg.ct_manoeuvre_speed_psd_m2_s3, cfg.ct_manoeuvre_yaw_rate_psd_rad2_s3),
        )
        self._tau = (cfg.ct_cruise_sojourn_s, cfg.ct_manoeuvre_sojourn_s)
        self.mu0 = np.array(self._tau) / sum(self._tau)  # stationary distribution of the chain
        self._last: tuple[IMMState | None, PlanarReadout | None] = (None, None)

    def switch_probabilities(self, delta_s: float) -> tuple[float, float]:
        """``(p_c, p_m)``: P(manoeuvre now | cruise at the last sample) and P(cruise now | manoeuvre then).

        The Markov switching matrix is ``pi = [[1 - p_c, p_c], [p_m, 1 - p_m]]``.
        """
        return 1.0 - math.exp(-delta_s / self._tau[0]), 1.0 - math.exp(-delta_s / self._tau[1])

    def initial(self, pos_ne_m: Array, heading_rad: float) -> IMMState:
        f = self.models[0].initial(pos_ne_m, heading_rad)
        return IMMState((f, self.models[1].initial(pos_ne_m, heading_rad)), self.mu0, 0.0)

    def predict(self, s: IMMState, dt: float) -> IMMState:
        m0, m1 = self.models
        f0, f1 = s.filters
        return IMMState((m0.predict(f0, dt), m1.predict(f1, dt)), s.mu, s.since_update_s + dt)

    def update(self, s: IMMState, pos_ne_m: Array, heading_rad: float) -> IMMState:
        return self._imm_update(s, pos_ne_m, heading_rad, None)

    def update_reported(self, s: IMMState, pos_ne_m: Array, heading_rad: float, rep: Reported) -> IMMState:
        return self._imm_update(s, pos_ne_m, heading_rad, rep)

    def _imm_update(self, s: IMMState, pos_ne_m: Array, heading_rad: float, rep: Reported | None) -> IMMState:
        """Mix, update each model, reweight by the likelihoods (on floats: two models)."""
        p_c, p_m = self.switch_probabilities(s.since_update_s)
        mu0, mu1 = max(float(s.mu[0]), _MU_FLOOR), max(float(s.mu[1]), _MU_FLOOR)  # no model is ever ruled out
        total = mu0 + mu1
        mu0, mu1 = mu0 / total, mu1 / total
        c0, c1 = mu0 * (1.0 - p_c) + mu1 * p_m, mu0 * p_c + mu1 * (1.0 - p_m)  # predicted probabilities (> 0)
        f0, f1 = s.filters
        m0, m1 = self.models
        g0 = mix_two(f0, f1, (1.0 - p_c) * mu0 / c0, float(f0[0][2]))
        g1 = mix_two(f0, f1, p_c * mu0 / c1, float(f1[0][2]))
        if rep is None:  # the pose sample
            (g0, l0), (g1, l1) = (
                m0.update_likelihood(g0, pos_ne_m, heading_rad), m1.update_likelihood(g1, pos_ne_m, heading_rad)
            )
        else:
            (g0, l0), (g1, l1) = (
                m0.update_reported_likelihood(g0, pos_ne_m, heading_rad, rep),
                m1.update_reported_likelihood(g1, pos_ne_m, heading_rad, rep),
            )
        top = max(l0, l1)
        w0, w1 = c0 * math.exp(l0 - top), c1 * math.exp(l1 - top)  # the likelier model's factor is 1: w0 + w1 > 0
        total = w0 + w1
        return IMMState((g0, g1), np.array([w0 / total, w1 / total]), 0.0)

    def translate(self, s: IMMState, d_ne_m: Array) -> IMMState:
        m0, m1 = self.models
        return IMMState((m0.translate(s.filters[0], d_ne_m), m1.translate(s.filters[1], d_ne_m)), s.mu, s.since_update_s)

    def readout(self, s: IMMState) -> PlanarReadout:
        if self._last[0] is s and self._last[1] is not None:
            return self._last[1]
        w0 = float(s.mu[0])
        f0, f1 = s.filters
        x0, x1 = _aligned(f0, f1, self._reference_heading(s, w0))
        out = self._combined(s, symmetrised(_spread(f0[1], f1[1], w0, x0 - x1)))  # mix_two's covariance only
        self._last = (s, out)
        return out

    def motion_readout(self, s: IMMState) -> PlanarReadout:
        """The probability-weighted motion of :meth:`readout` without the moment-matched covariance (``cov`` None)."""
        return self._combined(s, None)

    def _combined(self, s: IMMState, cov: Array | None) -> PlanarReadout:
        """The models' readouts weighted by their probabilities, with ``cov``."""
        n0, e0, h0, vn0, ve0, r0 = motion(s.filters[0][0])
        n1, e1, h1, vn1, ve1, r1 = motion(s.filters[1][0])
        w0 = float(s.mu[0])
        w1 = 1.0 - w0
        ref = self._reference_heading(s, w0)
        heading = wrap_angle_rad(ref + w0 * wrap_angle_rad(h0 - ref) + w1 * wrap_angle_rad(h1 - ref))
        return PlanarReadout(
            w0 * n0 + w1 * n1, w0 * e0 + w1 * e1, heading, w0 * vn0 + w1 * vn1, w0 * ve0 + w1 * ve1, w0 * r0 + w1 * r1,
            cov,  # type: ignore[arg-type]
        )

    @staticmethod
    def _reference_heading(s: IMMState, w0: float) -> float:
        """The likelier model's heading: the headings are averaged as offsets from it."""
        return float(s.filters[0][0][2]) if w0 >= 1.0 - w0 else float(s.filters[1][0][2])

    def initial_cov(self) -> Array:
        return self.models[0].initial_cov()


class CoordinatedTurnEKF(HistoryEstimator):
    """IMM of coordinated-turn EKFs with drift, with the shared sample handling (``type: ct_ekf``)."""

    def __init__(self, cfg: EstimatorConfig) -> None:
        super().__init__(cfg, InteractingCTModel(cfg))

    @property
    def drift_ned_m_s(self) -> Array:
        """Estimated drift (current) velocity (north, east), probability-weighted; zeros before the first sample."""
        s = self._planar
        if s is None:
            return np.zeros(2)
        return float(s.mu[0]) * s.filters[0][0][5:7] + float(s.mu[1]) * s.filters[1][0][5:7]

    @property
    def model_probabilities(self) -> tuple[float, float]:
        """(cruise, manoeuvre) probabilities of the current state (the stationary ones before the first sample)."""
        s = self._planar
        mu = self.model.mu0 if s is None else s.mu
        return float(mu[0]), float(mu[1])
