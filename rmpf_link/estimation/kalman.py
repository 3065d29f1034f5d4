"""The Kalman equations both target estimators run on (Sec. IV-B), pure numpy, and the depth filter.

A pure numpy function pair, :func:`kf_predict` and :func:`kf_update_linearised` (Joseph form;
the same arithmetic as filterpy's functional ``predict``/``update``, which the tests hold them
equal to), with P symmetrised after every step so it stays exactly symmetric:

    predict:  x = F x,  P = F P F^T + Q
    update:   K = P H^T (H P H^T + R)^-1,  x = x + K (z - H x),
              P = (I - K H) P (I - K H)^T + K R K^T

Both planar filters measure the first three states ``[x, y, psi]``, so ``H = [I_3 0]``.

The filter states are ``(x, P)`` (:data:`FilterState`); :func:`translate_state` and
:func:`wrapped_heading_measurement` are the helpers both planar filters use on them.
:class:`DepthFilter` is the 2-state ``[z, v_z]`` filter of a measured depth, written out with
these equations.
"""

from __future__ import annotations

import numpy as np

from rmpf_link.config.estimator import EstimatorConfig
from rmpf_link.model.geometry import Array, wrap_angle_rad

FilterState = tuple[Array, Array]
"""``(x, P)``; never modified in place once built (snapshots share these arrays)."""


def symmetrised(A: Array) -> Array:
    """``(A + A^T) / 2``: a covariance made exactly symmetric after a step's rounding (a new array;
    the sum's element-wise halving in place, with no temporary for the product by 0.5)."""
    S = A + A.T
    S *= 0.5
    return S


def kf_predict(x: Array, P: Array, F: Array, Q: Array) -> FilterState:
    """x = F x, P = F P F^T + Q (symmetrised, so P stays exactly symmetric)."""
    return F @ x, symmetrised(F @ P @ F.T + Q)


def kf_update_leading(x: Array, P: Array, z: Array, R: Array) -> FilterState:
    """Update with the pose measurement, the leading 3 states (H = [I_3 0]): :func:`kf_update_linearised`."""
    x_new, p_new, _, _ = kf_update_leading_innovation(x, P, z, R)
    return x_new, p_new


def kf_update_leading_innovation(x: Array, P: Array, z: Array, R: Array) -> tuple[Array, Array, Array, Array]:
    """:func:`kf_update_leading` also returning the innovation ``y = z - Hx`` and ``S^-1`` (for likelihoods).

    For the pose measurement (``z`` of 3: ``[x, y, psi]``). :func:`kf_update_linearised` with
    ``H = [I_3 0]`` written with slices: ``Hx = x[:3]``, ``G = P H^T = P[:, :3]``,
    ``S = H P H^T + R = G[:3] + R``, ``S^-1`` by :func:`inv_sym3`, and the Joseph form expanded,

        (I - K H) P (I - K H)^T + K R K^T = P - K G^T - G K^T + K S K^T

    (an identity for any ``K``, so it keeps the Joseph form's guarantees; the same values to rounding,
    in fewer products than with ``I - K H``). ``np.dot``: the same product as ``@`` at less call cost.
    """
    y = z - x[:3]
    G = P[:, :3]
    S = G[:3] + R
    s_inv = inv_sym3(S)
    K = np.dot(G, s_inv)
    KG = np.dot(K, G.T)
    p_new = P - KG
    p_new -= KG.T
    p_new += np.dot(np.dot(K, S), K.T)
    return x + np.dot(K, y), symmetrised(p_new), y, s_inv


def inv_sym3(S: Array) -> Array:
    """The inverse of a symmetric 3 x 3 matrix by cofactors, ``adj(S) / det S`` (symmetric by construction).

    For the innovation covariance ``S = H P H^T + R`` (SPD: ``R`` > 0), on floats: ``np.linalg.inv``'s
    checks, error state and LAPACK set-up cost several times the arithmetic, on every sample. The
    forward error is of the order of ``cond(S) eps``, as LU's; only the upper triangle is read.
    """
    (a, b, c), (_, e, f), (_, _, i) = S.tolist()
    A, B, C = e * i - f * f, c * f - b * i, b * f - c * e
    r = 1.0 / (a * A + b * B + c * C)
    bc_af = (b * c - a * f) * r
    A, B, C = A * r, B * r, C * r
    return np.array(((A, B, C), (B, (a * i - c * c) * r, bc_af), (C, bc_af, (a * e - b * b) * r)))


def kf_update_linearised(x: Array, P: Array, y: Array, H: Array, R: Array) -> tuple[Array, Array, Array]:
    """Update with innovation ``y = z - h(x)`` and Jacobian ``H`` (linear: ``h(x) = H x``), Joseph form.

    K = P H^T S^-1 with S = H P H^T + R; x + K y; (I - K H) P (I - K H)^T + K R K^T, symmetrised.
    Returns ``(x, P, S^-1)``. Used for the pose (:func:`kf_update_leading`) and for the partial
    measurements of reported velocity, rate of turn and a missing heading (the rows actually reported).
    """
    s_inv = np.linalg.inv(H @ P @ H.T + R)
    K = P @ H.T @ s_inv
    i_kh = np.eye(x.shape[0]) - K @ H
    p_new = i_kh @ P @ i_kh.T + K @ R @ K.T
    return x + K @ y, symmetrised(p_new), s_inv


def translate_state(s: FilterState, d_ne_m: Array) -> FilterState:
    """``(x, P)`` with the position states (the first two) moved by ``d_ne_m``; P unchanged."""
    x = s[0].copy()
    x[:2] += d_ne_m
    return x, s[1]


def wrapped_heading_measurement(z_heading_rad: float, heading_hat_rad: float) -> float:
    """The heading measurement re-expressed next to the estimate so ``z - Hx`` is wrapped to [-pi, pi)."""
    return heading_hat_rad + wrap_angle_rad(z_heading_rad - heading_hat_rad)


class DepthFilter:
    """2-state constant-velocity filter ``[z, v_z]`` for the optional measured depth (z down)."""

    def __init__(self, cfg: EstimatorConfig) -> None:
        self._q = cfg.process_var_depth
        self._r_m2 = cfg.meas_var_pos_m2
        self._p0 = np.diag([cfg.init_std_pos_m**2, cfg.init_std_vel_m_s**2])

    def initial(self, z_m: float) -> FilterState:
        return np.array([z_m, 0.0]), self._p0

    def predict(self, s: FilterState, dt: float) -> FilterState:
        """x = F x, P = F P F^T + Q with F = [[1, dt], [0, 1]], Q = q [[dt^4/4, dt^3/2], [dt^3/2, dt^2]].

        Written out for the 2 x 2 case (it runs every tick; the tests hold it equal to
        :func:`kf_predict`): P stays exactly symmetric by construction.
        """
        (z, vz), P = s[0].tolist(), s[1]
        p00, p01, p11 = float(P[0, 0]), float(P[0, 1]), float(P[1, 1])
        q, dt2 = self._q, dt * dt
        a = p00 + 2.0 * dt * p01 + dt2 * p11 + 0.25 * q * dt2 * dt2
        b = p01 + dt * p11 + 0.5 * q * dt2 * dt
        c = p11 + q * dt2
        return np.array([z + dt * vz, vz]), np.array([[a, b], [b, c]])

    def update(self, s: FilterState, z_m: float) -> FilterState:
        """:func:`kf_update_leading` (Joseph form) with H = [1 0], written out for the 2 x 2 case.

        With S = p00 + r and K = [p00, p01] / S, the Joseph form (I - KH) P (I - KH)^T + K r K^T
        reduces to p00' = p00 r / S, p01' = p01 r / S, p11' = p11 - p01^2 / S (the tests hold
        it equal to filterpy's ``update``).
        """
        (z, vz), P = s[0].tolist(), s[1]
        p00, p01, p11 = float(P[0, 0]), float(P[0, 1]), float(P[1, 1])
        r = self._r_m2
        s_inv = 1.0 / (p00 + r)
        y = z_m - z
        a, b = p00 * r * s_inv, p01 * r * s_inv
        c = p11 - p01 * p01 * s_inv
        return np.array([z + p00 * s_inv * y, vz + p01 * s_inv * y]), np.array([[a, b], [b, c]])
