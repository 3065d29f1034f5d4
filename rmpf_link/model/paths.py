"""Desired paths p_d^t(gamma) in the target frame, with analytic dp_d^t/dgamma.

The target frame is the target's body frame: x forward, y starboard (planar) and
z down (3D). gamma is the path variable of (3)-(5); for circles it is arc length
(||dp/dgamma|| = 1), so gamma_dot is a speed in m/s. ``direction="ccw"`` makes
increasing gamma run counter-clockwise seen from above: with y to starboard that is
p = R [cos(gamma/R), -sin(gamma/R)], the circle of Sec. IV-A (R = 20 m) in the paper scenario of
Sec. IV-D (docs/paper.md).

Every path is a small frozen dataclass with ``n`` (2 or 3), ``position(gamma)`` and
``tangent(gamma)`` (= dp/dgamma), both returning new float arrays of shape (n,).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from rmpf_link.model.geometry import Array



class Path(Protocol):
    """A path in the target frame."""

    n: int

    def position(self, gamma: float) -> Array: ...

    def tangent(self, gamma: float) -> Array: ...


def _sense(direction: str) -> float:
    if direction not in ("ccw", "cw"):
        raise ValueError(f"direction must be 'ccw' or 'cw', not {direction!r}")
    return -1.0 if direction == "ccw" else 1.0


@dataclass(frozen=True)
class Circle:
    """Arc-length circle of radius ``radius_m`` about the target, starting at angle ``phase_rad``.

    p(g) = R [cos(phi + g/R), s sin(phi + g/R)], s = -1 for ccw, +1 for cw.
    """

    radius_m: float = 20.0
    phase_rad: float = 0.0
    direction: str = "ccw"
    n: int = 2

    def position(self, gamma: float) -> Array:
        s = _sense(self.direction)
        a = self.phase_rad + gamma / self.radius_m
        return np.array([self.radius_m * math.cos(a), s * self.radius_m * math.sin(a)])

    def tangent(self, gamma: float) -> Array:
        s = _sense(self.direction)
        a = self.phase_rad + gamma / self.radius_m
        return np.array([-math.sin(a), s * math.cos(a)])


@dataclass(frozen=True)
class Ellipse:
    """Ellipse with semi-axes a (target x) and b (target y), angle parameter theta = phase + gamma / a.

    Not arc-length: ||dp/dgamma|| = sqrt(sin^2 + (b/a)^2 cos^2) <= 1, so gamma_dot is a speed
    only at the ends of the major axis.
    """

    semi_major_m: float = 25.0
    semi_minor_m: float = 15.0
    phase_rad: float = 0.0
    direction: str = "ccw"
    n: int = 2

    def position(self, gamma: float) -> Array:
        s = _sense(self.direction)
        t = self.phase_rad + gamma / self.semi_major_m
        return np.array([self.semi_major_m * math.cos(t), s * self.semi_minor_m * math.sin(t)])

    def tangent(self, gamma: float) -> Array:
        s = _sense(self.direction)
        t = self.phase_rad + gamma / self.semi_major_m
        k = self.semi_minor_m / self.semi_major_m
        return np.array([-math.sin(t), s * k * math.cos(t)])


@dataclass(frozen=True)
class Lemniscate:
    """Lemniscate of Gerono scaled by ``radius_m``: p = R [sin(t), s sin(t) cos(t)], t = phase + gamma / R."""

    radius_m: float = 20.0
    phase_rad: float = 0.0
    direction: str = "ccw"
    n: int = 2

    def position(self, gamma: float) -> Array:
        s = _sense(self.direction)
        t = self.phase_rad + gamma / self.radius_m
        return np.array([self.radius_m * math.sin(t), s * self.radius_m * math.sin(t) * math.cos(t)])

    def tangent(self, gamma: float) -> Array:
        s = _sense(self.direction)
        t = self.phase_rad + gamma / self.radius_m
        return np.array([math.cos(t), s * math.cos(2.0 * t)])


@dataclass(frozen=True)
class Line:
    """Straight line through ``origin_m`` along the unit ``direction`` (arc length): p = o + g u."""

    origin_m: tuple[float, ...] = (0.0, 0.0)
    direction: tuple[float, ...] = (1.0, 0.0)

    @property
    def n(self) -> int:  # type: ignore[override]
        return len(self.origin_m)

    def _unit(self) -> Array:
        u = np.asarray(self.direction, dtype=float)
        return u / np.linalg.norm(u)

    def position(self, gamma: float) -> Array:
        return np.asarray(self.origin_m, dtype=float) + gamma * self._unit()

    def tangent(self, gamma: float) -> Array:
        return self._unit()


@dataclass(frozen=True)
class FixedPoint:
    """A fixed offset from the target (station keeping relative to it): p = offset, dp/dgamma = 0."""

    offset_m: tuple[float, ...] = (-20.0, 0.0)

    @property
    def n(self) -> int:  # type: ignore[override]
        return len(self.offset_m)

    def position(self, gamma: float) -> Array:
        return np.asarray(self.offset_m, dtype=float)

    def tangent(self, gamma: float) -> Array:
        return np.zeros(len(self.offset_m))


@dataclass(frozen=True)
class Helix:
    """Helix about the target's z axis, arc-length parameterised, climbing (towards -z) ``climb_per_turn_m`` a turn.

    With c = climb_per_turn / (2 pi) and L = sqrt(R^2 + c^2): t = phase + g / L,
    p = [R cos t, s R sin t, z0 - c t'], t' = g / L.
    """

    radius_m: float = 20.0
    climb_per_turn_m: float = 5.0
    depth_m: float = 0.0
    phase_rad: float = 0.0
    direction: str = "ccw"
    n: int = 3

    def _c_l(self) -> tuple[float, float]:
        c = self.climb_per_turn_m / (2.0 * math.pi)
        return c, math.hypot(self.radius_m, c)

    def position(self, gamma: float) -> Array:
        s = _sense(self.direction)
        c, length = self._c_l()
        t = self.phase_rad + gamma / length
        return np.array(
            [self.radius_m * math.cos(t), s * self.radius_m * math.sin(t), self.depth_m - c * gamma / length]
        )

    def tangent(self, gamma: float) -> Array:
        s = _sense(self.direction)
        c, length = self._c_l()
        t = self.phase_rad + gamma / length
        return np.array([-self.radius_m * math.sin(t), s * self.radius_m * math.cos(t), -c]) / length


@dataclass(frozen=True)
class TiltedCircle:
    """Arc-length circle of radius R tilted by ``tilt_rad`` about the target's x axis, centred at depth z0."""

    radius_m: float = 20.0
    tilt_rad: float = 0.3
    depth_m: float = 0.0
    phase_rad: float = 0.0
    direction: str = "ccw"
    n: int = 3

    def position(self, gamma: float) -> Array:
        s = _sense(self.direction)
        a = self.phase_rad + gamma / self.radius_m
        y = s * self.radius_m * math.sin(a)
        return np.array(
            [self.radius_m * math.cos(a), y * math.cos(self.tilt_rad), self.depth_m + y * math.sin(self.tilt_rad)]
        )

    def tangent(self, gamma: float) -> Array:
        s = _sense(self.direction)
        a = self.phase_rad + gamma / self.radius_m
        dy = s * math.cos(a)
        return np.array([-math.sin(a), dy * math.cos(self.tilt_rad), dy * math.sin(self.tilt_rad)])


def nearest_gamma(path: Path, point_t: Array, span_m: float = 1000.0, samples: int = 4001) -> float:
    """The gamma in [-span, span] whose p_d^t(gamma) is nearest to ``point_t`` (target frame).

    A coarse grid then a golden-section refinement around the best grid point.
    """
    grid = np.linspace(-span_m, span_m, samples)
    d2 = [float(np.sum((path.position(g) - point_t) ** 2)) for g in grid]
    k = int(np.argmin(d2))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, samples - 1)]
    inv_phi = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(40):
        a = hi - inv_phi * (hi - lo)
        b = lo + inv_phi * (hi - lo)
        if np.sum((path.position(a) - point_t) ** 2) < np.sum((path.position(b) - point_t) ** 2):
            hi = b
        else:
            lo = a
    return 0.5 * (lo + hi)
