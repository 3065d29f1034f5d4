"""Steered target trajectories: a vehicle with a heading loop following a course field, integrated by RK4.

:class:`SteeredTrajectory` flies a :class:`Guidance`: :class:`LoiterField` (the paper's loiter
as a real vehicle flies it, converging onto the circle from anywhere; :func:`vector_field_loiter`)
or :class:`WaypointGuidance` (a scripted list).
"""

from __future__ import annotations

import collections
import functools
import math
from dataclasses import dataclass
from typing import Protocol

from rmpf_link.model.geometry import wrap_angle_rad
from sim.trajectories.base import Direction, TruthState, planar_state, sense


class Guidance(Protocol):
    """A course field with a discrete mode (e.g. the active waypoint), switched on the step grid."""

    def command(self, n: float, e: float, mode: int) -> tuple[float, float, bool]:
        """(desired course rad, feed-forward yaw rate rad/s, moving) at (n, e) in ``mode``."""
        ...

    def next_mode(self, n: float, e: float, mode: int) -> int: ...


@dataclass(frozen=True)
class LoiterField:
    """Vector field onto a circle (Nelson et al., "Vector field path following for miniature air vehicles").

    chi_d = phi + s (pi/2 + atan(k (d - R))), phi the bearing from the centre, d the distance,
    s = -1 counter-clockwise seen from above: tangent on the circle, heading in from outside, out
    from inside. Feed-forward yaw rate s v / R makes the circle itself invariant.
    """

    center_ned_m: tuple[float, float]
    radius_m: float
    speed_m_s: float
    gain_1_m: float
    direction: Direction = "ccw"

    @functools.cached_property
    def _sense(self) -> float:
        return sense(self.direction)

    def command(self, n: float, e: float, mode: int) -> tuple[float, float, bool]:
        s = self._sense
        dn, de = n - self.center_ned_m[0], e - self.center_ned_m[1]
        d = math.hypot(dn, de)
        phi = math.atan2(de, dn)
        chi = phi + s * (0.5 * math.pi + math.atan(self.gain_1_m * (d - self.radius_m)))
        return chi, s * self.speed_m_s / self.radius_m, True

    def next_mode(self, n: float, e: float, mode: int) -> int:
        return mode


@dataclass(frozen=True)
class WaypointGuidance:
    """Line-of-sight to the active waypoint; the next one is taken within ``acceptance_m``.

    Mode = index of the active waypoint; ``len(waypoints)`` = arrived (stopped) when not looping.
    """

    waypoints_ned_m: tuple[tuple[float, float], ...]
    acceptance_m: float
    loop: bool = True

    def command(self, n: float, e: float, mode: int) -> tuple[float, float, bool]:
        if mode >= len(self.waypoints_ned_m):
            return 0.0, 0.0, False
        wn, we = self.waypoints_ned_m[mode]
        return math.atan2(we - e, wn - n), 0.0, True

    def next_mode(self, n: float, e: float, mode: int) -> int:
        """Advance past the active waypoint when within acceptance (at most once per waypoint per call)."""
        count = len(self.waypoints_ned_m)
        for _ in range(count):
            if mode >= count:
                break
            wn, we = self.waypoints_ned_m[mode]
            if math.hypot(wn - n, we - e) > self.acceptance_m:
                break
            mode = (mode + 1) % count if self.loop else mode + 1
        return mode


class SteeredTrajectory:
    """A vehicle at constant speed steered by a :class:`Guidance`, integrated by fixed-step RK4.

    n' = v cos psi, e' = v sin psi, psi' = sat(ff + wrap(chi_d - psi) / tau, r_max).
    The state is integrated on the grid t_k = k h (modes switch only at grid points) and
    completed by one partial step to t, so :meth:`at` depends on t alone. The last
    ``RECENT_STEPS`` grid states and one every ``CHECKPOINT_STEPS`` are kept, so a query
    earlier than the last one (e.g. a sample instant after a truth query) restarts close by.
    """

    CHECKPOINT_STEPS = 200
    RECENT_STEPS = 400

    def __init__(
        self,
        start_pos_ned_m: tuple[float, float],
        start_heading_rad: float,
        speed_m_s: float,
        guidance: Guidance,
        heading_time_constant_s: float,
        yaw_rate_max_rad_s: float,
        step_s: float = 0.05,
    ) -> None:
        if not (heading_time_constant_s > 0.0 and yaw_rate_max_rad_s > 0.0 and step_s > 0.0):
            raise ValueError("heading_time_constant_s, yaw_rate_max_rad_s and step_s must be > 0")
        self._start = (float(start_pos_ned_m[0]), float(start_pos_ned_m[1]), float(start_heading_rad))
        self._speed = float(speed_m_s)
        self._guidance = guidance
        self._tau = float(heading_time_constant_s)
        self._r_max = float(yaw_rate_max_rad_s)
        self._h = float(step_s)
        self._k = 0
        self._x = self._start
        self._mode = guidance.next_mode(self._start[0], self._start[1], 0)
        self._checkpoints: list[tuple[tuple[float, float, float], int]] = [(self._x, self._mode)]
        self._recent: collections.deque[tuple[tuple[float, float, float], int]] = collections.deque(
            [(self._x, self._mode)], maxlen=self.RECENT_STEPS
        )  # grid states k - len + 1 .. k

    def _deriv(self, n: float, e: float, psi: float, mode: int) -> tuple[float, float, float, float]:
        """(n', e', psi', speed) at state (n, e, psi): psi' = sat(ff + wrap(chi_d - psi) / tau, r_max)."""
        chi, ff, moving = self._guidance.command(n, e, mode)
        if not moving:
            return 0.0, 0.0, 0.0, 0.0
        r_max = self._r_max
        rate = ff + wrap_angle_rad(chi - psi) / self._tau
        rate = -r_max if rate < -r_max else r_max if rate > r_max else rate  # min(max(rate, -r_max), r_max), NaN kept
        v = self._speed
        return v * math.cos(psi), v * math.sin(psi), rate, v

    def _rk4(self, x: tuple[float, float, float], h: float, m: int) -> tuple[float, float, float]:
        n, e, p = x
        f = self._deriv
        hh = 0.5 * h
        a0, a1, a2, _ = f(n, e, p, m)
        b0, b1, b2, _ = f(n + hh * a0, e + hh * a1, p + hh * a2, m)
        c0, c1, c2, _ = f(n + hh * b0, e + hh * b1, p + hh * b2, m)
        d0, d1, d2, _ = f(n + h * c0, e + h * c1, p + h * c2, m)
        w = h / 6.0
        return (
            n + w * (a0 + 2.0 * b0 + 2.0 * c0 + d0),
            e + w * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            p + w * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
        )

    def at(self, t_s: float) -> TruthState:
        if t_s < 0.0:
            raise ValueError(f"t_s = {t_s!r}: expected >= 0")
        k_target = int(math.floor(t_s / self._h))
        back = self._k - k_target
        if back > 0:
            if back < len(self._recent):
                x, mode = self._recent[-1 - back]
                return self._complete(t_s, k_target, x, mode)
            i = k_target // self.CHECKPOINT_STEPS
            self._k = i * self.CHECKPOINT_STEPS
            self._x, self._mode = self._checkpoints[i]
            self._recent.clear()
            self._recent.append((self._x, self._mode))
        while self._k < k_target:
            self._x = self._rk4(self._x, self._h, self._mode)
            self._k += 1
            self._mode = self._guidance.next_mode(self._x[0], self._x[1], self._mode)
            self._recent.append((self._x, self._mode))
            if self._k == len(self._checkpoints) * self.CHECKPOINT_STEPS:
                self._checkpoints.append((self._x, self._mode))
        return self._complete(t_s, self._k, self._x, self._mode)

    def _complete(self, t_s: float, k: int, x: tuple[float, float, float], mode: int) -> TruthState:
        """The state at ``t_s`` from grid state ``x`` at step ``k`` (one partial step)."""
        rest = t_s - k * self._h
        if rest > 0.0:
            x = self._rk4(x, rest, mode)
        _, _, rate, speed = self._deriv(x[0], x[1], x[2], mode)
        return planar_state(t_s, x[0], x[1], x[2], speed, rate)


def vector_field_loiter(
    center_ned_m: tuple[float, float],
    radius_m: float,
    speed_m_s: float,
    direction: Direction,
    start_pos_ned_m: tuple[float, float],
    start_heading_rad: float,
    gain_1_m: float = 0.05,
    heading_time_constant_s: float = 2.0,
    yaw_rate_max_rad_s: float = 0.3,
) -> SteeredTrajectory:
    """The paper's loiter flown by a vehicle: :class:`LoiterField` through the heading loop."""
    field = LoiterField(tuple(center_ned_m), radius_m, speed_m_s, gain_1_m, direction)  # type: ignore[arg-type]
    return SteeredTrajectory(
        start_pos_ned_m, start_heading_rad, speed_m_s, field, heading_time_constant_s, yaw_rate_max_rad_s
    )
