"""What every plant's step shares: ``sat`` (:func:`clip`) and the classical fixed-step RK4 (:func:`rk4`).

The inputs (command, disturbance) are held constant over one step.
"""

from __future__ import annotations

from typing import Callable, Sequence


def clip(x: float, lo: float, hi: float) -> float:
    """x limited to [lo, hi]."""
    return lo if x < lo else hi if x > hi else x


def rk4(f: Callable[[Sequence[float]], Sequence[float]], x: Sequence[float], dt_s: float) -> list[float]:
    """One classical RK4 step of x' = f(x), the inputs held over the step."""
    h2 = 0.5 * dt_s
    k1 = f(x)
    k2 = f([xi + h2 * ki for xi, ki in zip(x, k1)])
    k3 = f([xi + h2 * ki for xi, ki in zip(x, k2)])
    k4 = f([xi + dt_s * ki for xi, ki in zip(x, k3)])
    s = dt_s / 6.0
    return [xi + s * (a + 2.0 * (b + c) + e) for xi, a, b, c, e in zip(x, k1, k2, k3, k4)]
