"""The planar kernel's operations and path evaluators: what :func:`rmpf_link.control.planar.planar_step` runs over.

:class:`Ops` is the namespace of the operations the kernel uses besides ``+ - * /``;
:data:`SCALAR_OPS` binds it to :mod:`math` and the builtins (the daemon's tick),
``sim.experiments.batch.NUMPY_OPS`` to numpy (the Monte Carlo). :func:`path_evaluator` gives
p_d^t (3) and its tangent in the target frame as closed forms of :mod:`rmpf_link.model.paths`,
over either namespace.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from rmpf_link.model.geometry import wrap_angle_rad
from rmpf_link.model.paths import Circle, Ellipse, FixedPoint, Lemniscate, Line, Path

PathEval = Callable[[float], tuple[float, float, float, float]]
"""gamma -> (p_x, p_y, dp_x/dgamma, dp_y/dgamma) of p_d^t in the target frame."""

class Ops:
    """The operations a tick uses besides ``+ - * /`` and comparisons of scalars, as one namespace.

    :data:`SCALAR_OPS` binds them to :mod:`math` and the builtins (the daemon's tick);
    ``sim.experiments.batch.NUMPY_OPS`` to their elementwise numpy forms (the Monte Carlo, one array
    entry per run). ``remainder(a, p)`` is IEEE ``math.remainder``; ``wrap`` is
    :func:`~rmpf_link.model.geometry.wrap_angle_rad` ([-pi, pi)); ``saturate(x, lo, hi)`` is
    ``minimum(maximum(x, lo), hi)`` with NaN counted as 0 (infinities clip); ``minimum`` /
    ``maximum`` are those of two values (NaN propagates).
    """

    __slots__ = ("cos", "sin", "atan2", "tanh", "sqrt", "minimum", "maximum", "remainder", "wrap", "saturate")

    def __init__(
        self,
        *,
        cos: Callable,
        sin: Callable,
        atan2: Callable,
        tanh: Callable,
        sqrt: Callable,
        minimum: Callable,
        maximum: Callable,
        remainder: Callable,
        wrap: Callable,
        saturate: Callable,
    ) -> None:
        self.cos, self.sin, self.atan2, self.tanh, self.sqrt = cos, sin, atan2, tanh, sqrt
        self.minimum, self.maximum, self.remainder = minimum, maximum, remainder
        self.wrap, self.saturate = wrap, saturate


def _saturate(x: float, lo: float, hi: float) -> float:
    """``min(max(x, lo), hi)`` with NaN as 0 (the same comparisons as the builtins, in one call)."""
    if x != x:
        x = 0.0
    if lo > x:
        x = lo
    if hi < x:
        x = hi
    return x


SCALAR_OPS = Ops(
    cos=math.cos, sin=math.sin, atan2=math.atan2, tanh=math.tanh, sqrt=math.sqrt, minimum=min, maximum=max,
    remainder=math.remainder, wrap=wrap_angle_rad, saturate=_saturate,
)  # fmt: skip


def _sense(direction: str) -> float:
    return -1.0 if direction == "ccw" else 1.0


def path_evaluator(path: Path, ops: Ops = SCALAR_OPS) -> PathEval:
    """An evaluator of a planar path (closed forms of :mod:`rmpf_link.model.paths`; any other: its methods).

    Over ``ops``: with an array namespace the closed forms take and return arrays of gamma (the
    generic fallback is scalar only).
    """
    if path.n != 2:
        raise ValueError(f"the fast path is planar: path n = {path.n}")
    cos, sin = ops.cos, ops.sin
    if isinstance(path, Circle):
        r, phase, s_r, s = path.radius_m, path.phase_rad, _sense(path.direction) * path.radius_m, _sense(path.direction)

        def circle(gamma: float) -> tuple[float, float, float, float]:
            a = phase + gamma / r
            ca, sa = cos(a), sin(a)
            return r * ca, s_r * sa, -sa, s * ca

        return circle
    if isinstance(path, Ellipse):
        a_m, phase, s = path.semi_major_m, path.phase_rad, _sense(path.direction)
        s_b, s_k = s * path.semi_minor_m, s * (path.semi_minor_m / path.semi_major_m)

        def ellipse(gamma: float) -> tuple[float, float, float, float]:
            t = phase + gamma / a_m
            ct, st = cos(t), sin(t)
            return a_m * ct, s_b * st, -st, s_k * ct

        return ellipse
    if isinstance(path, Lemniscate):
        r, phase, s = path.radius_m, path.phase_rad, _sense(path.direction)
        s_r = s * r

        def lemniscate(gamma: float) -> tuple[float, float, float, float]:
            t = phase + gamma / r
            st, ct = sin(t), cos(t)
            return r * st, s_r * st * ct, ct, s * cos(2.0 * t)

        return lemniscate
    if isinstance(path, Line):
        ox, oy = (float(v) for v in np.asarray(path.origin_m, dtype=float))
        ux, uy = (float(v) for v in path.tangent(0.0))

        def line(gamma: float) -> tuple[float, float, float, float]:
            return ox + gamma * ux, oy + gamma * uy, ux, uy

        return line
    if isinstance(path, FixedPoint):
        px, py = (float(v) for v in path.offset_m)
        return lambda gamma: (px, py, 0.0, 0.0)

    def generic(gamma: float) -> tuple[float, float, float, float]:
        p, t = path.position(gamma), path.tangent(gamma)
        return float(p[0]), float(p[1]), float(t[0]), float(t[1])

    return generic
