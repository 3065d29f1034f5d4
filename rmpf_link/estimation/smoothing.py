"""What the law sees of the target: the filter's estimate with each fix's correction blended in over ``T``.

Each fix moves the filter's estimate at once (Sec. IV-B's update), so ``p_d = p_t + R_t p(gamma)``
and ``e_v`` would jump and every command would step at the fix rate. With
``estimator.smoothing: blend`` the law gets instead a state that is continuous, with a
continuous first derivative, between and across fixes; the filter itself (what gating, the
envelope, the stand-off and the log use) is unchanged. (``auto``, the default, blends with the
CT-EKF only: :meth:`rmpf_link.config.estimator.EstimatorConfig.blends` says why.)

Channels ``q = [north, east, down, heading]`` with rates ``w = [v_n, v_e, v_d, r]``; between
fixes the filter's estimate moves with its own rates, ``q_f' = w_f`` (``p' = v`` of the paper's
CV model, ``p' = u e(psi) + c`` of the CT-EKF, ``psi' = r``, ``z' = v_z``). A fix at ``t_k``
moves it by ``(d_q, d_w)`` = after minus before at ``t_k`` (a late sample, fused at its source
time and re-run: the jump at the estimator's time after the re-run; heading wrapped). The law
gets

    q_s(t) = q_f(t) - o(t),   w_s(t) = w_f(t) - o_w(t)

with ``s = (t - t_k) / T``, the cubic Hermite basis ``h00 = 1 - 3 s^2 + 2 s^3``,
``h10 = s - 2 s^2 + s^3`` and, for 0 <= s < 1 (all zero for s >= 1):

    o(t)   = o_k h00(s) + T o'_k h10(s)      (the pose offset; its slope o'(t) = o_k h00'(s) / T + o'_k h10'(s))
    o_w(t) = m_k h00(s)                      (the rate offset)

restarted at each fix from what is left plus the new jump: ``o_k = o(t_k-) + d_q``,
``o'_k = o'(t_k-) + d_w``, ``m_k = o_w(t_k-) + d_w``.

* Pose, C1: ``o`` jumps by ``d_q`` and its slope by ``d_w``, exactly as the filter's ``q_f`` and
  ``q_f' = w_f`` do, so ``q_s`` and ``q_s'`` are continuous across the fix; at ``s = 1``
  ``h00 = h00' = h10 = h10' = 0``: the blend ends without a step.
* Rates, C1 apart from the filter's own acceleration: ``o_w`` jumps by ``d_w`` as ``w_f``
  does and leaves with zero slope (``h00'(0) = h00'(1) = 0``).
* The rates the law gets are the filter's, corrected smoothly; they are not ``q_s'``: the
  slope at which a correction is taken in (``d_q h00' / T``) is not motion of the target and is
  not fed forward (measured: fed forward, it makes the vehicle follow the filter's noise and
  raises the paper scenario's error, docs/library.md). The law's position feedback takes it in.

Bounds for one correction with the next fix at least ``T`` later (max h00 = 1, max h10 = 4/27
at s = 1/3, max |h00'| = 3/2 at s = 1/2, max |h10'| = 1 at s = 0, |h00''| <= 6, |h10''| <= 4):

* pose: ``|q_s - q_f| <= |d_q| + (4/27) T |d_w|``; rates: ``|w_s - w_f| <= |d_w|``;
* steps over a control tick ``dt`` (what the commands see): the pose the law gets moves by at
  most ``(|w_f| + (3/2) |d_q| / T + |d_w|) dt`` and its rates by at most
  ``(|w_f'| + (3/2) |d_w| / T) dt``: O(dt), where the filter's pose steps by ``d_q`` and its
  rates by ``d_w`` (O(correction));
* lag: none on the motion the filter predicts (a straight line, a steady turn): from
  ``t_k + T`` to the next fix the law gets the filter's state exactly. Only corrections are
  deferred: a correction is half in effect on average ``T int_0^1 h00 ds = T / 2`` after its
  fix, and fully at ``T``; so ``T`` is about the feed's fix interval (1 s, the paper's): longer
  smooths more and defers more (what that costs with each filter: docs/library.md).

Fixes closer than ``T`` (a feed faster than ``1 / T``): each restart carries the offsets; over
an interval ``D`` the pose pair ``(o, T o')`` maps by ``M(s) = [[h00, h10], [h00', h10']]`` at
``s = D / T``, whose spectral radius is below 1 for 0 < s <= 1 (0.81 at s = 0.1, 0.25 at
s = 0.5, 0 at s = 1), and the rate offset by ``h00(s) < 1``: the offsets are bounded,
low-passed sums of the recent corrections, and vanish ``T`` after the last fix. A
re-initialised filter (the first sample, a reacquisition after a timeout) starts with no
offset: there is no estimate to blend from.

Pure: times are arguments; the state is an immutable :class:`Blend`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rmpf_link.estimation.types import Kinematics
from rmpf_link.model.geometry import Array, wrap_angle_rad

Channels = tuple[float, float, float, float]
"""One value per channel: north, east, down, heading (or their rates)."""


class Blend(NamedTuple):
    """The offsets (filter minus smoothed) at ``t0_s``: the pose ``o``, its slope ``o'``, the rates ``o_w``."""

    t0_s: float
    value: Channels
    slope: Channels
    rate: Channels


def hermite(s: float) -> tuple[float, float, float, float]:
    """``(h00, h10, h00', h10')`` of the cubic Hermite basis at ``s`` in [0, 1]."""
    s2 = s * s
    return 1.0 - 3.0 * s2 + 2.0 * s2 * s, s - 2.0 * s2 + s2 * s, 6.0 * (s2 - s), 1.0 - 4.0 * s + 3.0 * s2


def channels(k: Kinematics) -> tuple[Array, Array]:
    """``(q, w)`` of a state: ``[north, east, down, heading]`` and ``[v_n, v_e, v_d, r]``."""
    p, v = k.pos_ned_m, k.vel_ned_m_s
    return (
        np.array([p[0], p[1], p[2], k.heading_rad]),
        np.array([v[0], v[1], v[2], k.yaw_rate_rad_s]),
    )


def _sum(a: Channels, b: Channels) -> Channels:
    return a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]


class CorrectionBlender:
    """The rule of the module docstring for a blend time ``T = blend_s``.

    Written on floats: :meth:`apply` runs every control tick (bench/micro.py times it).
    """

    def __init__(self, blend_s: float) -> None:
        if not blend_s > 0.0:
            raise ValueError(f"blend_s: expected > 0, found {blend_s!r}")
        self.blend_s = float(blend_s)

    def _basis(self, b: Blend | None, t_s: float) -> tuple[float, float, float, float] | None:
        """The Hermite basis at ``s = (t_s - t0_s) / T``, or None once the blend has ended (or there is none)."""
        if b is None:
            return None
        s = (t_s - b.t0_s) / self.blend_s
        return None if s >= 1.0 else hermite(max(s, 0.0))

    def offset(self, b: Blend | None, t_s: float) -> Blend | None:
        """The offsets at ``t_s`` (as a blend restarted there), or None once the blend has ended (or there is none)."""
        h = self._basis(b, t_s)
        if h is None or b is None:
            return None
        h00, h10, d00, d10 = h
        T = self.blend_s
        value = tuple(h00 * v + T * h10 * m for v, m in zip(b.value, b.slope))
        slope = tuple(d00 / T * v + d10 * m for v, m in zip(b.value, b.slope))
        return Blend(t_s, value, slope, tuple(h00 * r for r in b.rate))  # type: ignore[arg-type]

    def corrected(self, b: Blend | None, t_s: float, before: Kinematics, after: Kinematics) -> Blend:
        """The blend restarted at ``t_s``, where the filter's estimate jumped from ``before`` to ``after``."""
        q0, w0 = channels(before)
        q1, w1 = channels(after)
        dq, dw = (q1 - q0).tolist(), (w1 - w0).tolist()
        d_q: Channels = (dq[0], dq[1], dq[2], wrap_angle_rad(dq[3]))
        d_w: Channels = (dw[0], dw[1], dw[2], dw[3])
        left = self.offset(b, t_s)
        if left is None:
            return Blend(float(t_s), d_q, d_w, d_w)
        return Blend(float(t_s), _sum(left.value, d_q), _sum(left.slope, d_w), _sum(left.rate, d_w))

    def apply(self, b: Blend | None, t_s: float, filt: Kinematics) -> Kinematics:
        """What the law gets at ``t_s`` from the filter's state ``filt`` at ``t_s``: ``q_f - o``, ``w_f - o_w``."""
        h = self._basis(b, t_s)
        if h is None or b is None:
            return filt
        h00, k10 = h[0], self.blend_s * h[1]
        (vn, ve, vd, vh), (sn, se, sd, sh), (rn, re, rd, rh) = b.value, b.slope, b.rate
        pn, pe, pd = filt.pos_ned_m.tolist()
        un, ue, ud = filt.vel_ned_m_s.tolist()
        return Kinematics(
            np.array([pn - h00 * vn - k10 * sn, pe - h00 * ve - k10 * se, pd - h00 * vd - k10 * sd]),
            wrap_angle_rad(filt.heading_rad - h00 * vh - k10 * sh),
            np.array([un - h00 * rn, ue - h00 * re, ud - h00 * rd]),
            filt.yaw_rate_rad_s - h00 * rh,
        )
