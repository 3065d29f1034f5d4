"""Closed-form target trajectories: the exact loiter, chains of lines, arcs and speed ramps, a depth profile.

:class:`ExactLoiter` is the paper's target (Sec. IV-D): exactly on a circle at constant
speed, the experiment's ground truth. :class:`SegmentTrajectory` chains :class:`Segment` in
closed form for :func:`straight`, :func:`figure_eight`, :func:`sharp_turns` and
:func:`stop_and_go`. :class:`WithDepth` adds a depth profile to any planar trajectory.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass
from typing import Iterable, Iterator

from sim.trajectories.base import Direction, Trajectory, TruthState, planar_state, sense

# ----------------------------------------------------------------------------- exact circle


@dataclass(frozen=True)
class ExactLoiter:
    """Motion exactly on a circle at constant speed (the ground truth of the paper's scenario, Sec. IV-D).

    Bearing from the centre phi(t) = phi0 + s v t / R with s = -1 counter-clockwise seen from
    above; p = c + R [cos phi, sin phi]; heading psi = phi + s pi/2; yaw rate s v / R.
    The default starts due north of the centre heading west (psi = -pi/2) for ``ccw``.
    """

    center_ned_m: tuple[float, float] = (0.0, 0.0)
    radius_m: float = 60.0
    speed_m_s: float = 1.0
    direction: Direction = "ccw"
    start_bearing_rad: float = 0.0  # bearing of the start point from the centre

    def __post_init__(self) -> None:
        if not self.radius_m > 0.0:
            raise ValueError(f"radius_m = {self.radius_m!r}: expected > 0")
        sense(self.direction)

    def at(self, t_s: float) -> TruthState:
        s = sense(self.direction)
        rate = s * self.speed_m_s / self.radius_m
        phi = self.start_bearing_rad + rate * t_s
        n = self.center_ned_m[0] + self.radius_m * math.cos(phi)
        e = self.center_ned_m[1] + self.radius_m * math.sin(phi)
        return planar_state(t_s, n, e, phi + s * 0.5 * math.pi, self.speed_m_s, rate)


# ----------------------------------------------------------------------------- segments


@dataclass(frozen=True, slots=True)
class Segment:
    """A piece of constant yaw rate and constant acceleration (accel only on straight pieces)."""

    duration_s: float  # math.inf for the last one
    yaw_rate_rad_s: float = 0.0
    accel_m_s2: float = 0.0

    def __post_init__(self) -> None:
        if not self.duration_s > 0.0:
            raise ValueError(f"duration_s = {self.duration_s!r}: expected > 0")
        if self.yaw_rate_rad_s != 0.0 and self.accel_m_s2 != 0.0:
            raise ValueError("a segment either turns (constant speed) or accelerates (straight), not both")


def _advance_segment(
    n: float, e: float, psi: float, speed: float, seg: Segment, tau: float
) -> tuple[float, float, float, float]:
    """(n, e, psi, speed) after ``tau`` seconds in ``seg``, in closed form.

    Straight: distance v0 tau + a tau^2 / 2 along psi. Arc (r != 0):
    p = p0 + (v / r) [sin(psi0 + r tau) - sin psi0, cos psi0 - cos(psi0 + r tau)].
    """
    r = seg.yaw_rate_rad_s
    if r == 0.0:
        dist = speed * tau + 0.5 * seg.accel_m_s2 * tau * tau
        return n + dist * math.cos(psi), e + dist * math.sin(psi), psi, speed + seg.accel_m_s2 * tau
    psi1 = psi + r * tau
    k = speed / r
    return n + k * (math.sin(psi1) - math.sin(psi)), e + k * (math.cos(psi) - math.cos(psi1)), psi1, speed


class SegmentTrajectory:
    """A chain of :class:`Segment` from a start pose, each in closed form; may be endless.

    ``segments`` may be an infinite iterator (e.g. ``itertools.cycle``): segments are taken
    as queries reach them, so :meth:`at` is a pure function of t.
    """

    def __init__(
        self,
        start_pos_ned_m: tuple[float, float],
        start_heading_rad: float,
        start_speed_m_s: float,
        segments: Iterable[Segment],
    ) -> None:
        self._pending: Iterator[Segment] = iter(segments)
        self._starts_s: list[float] = [0.0]
        self._states: list[tuple[float, float, float, float]] = [
            (float(start_pos_ned_m[0]), float(start_pos_ned_m[1]), float(start_heading_rad), float(start_speed_m_s))
        ]
        self._segments: list[Segment] = []
        self._take()

    def _take(self) -> None:
        seg = next(self._pending, None)
        if seg is None:
            raise ValueError("a segment trajectory needs at least one segment (end with duration math.inf)")
        if self._segments:
            prev_seg, prev_state = self._segments[-1], self._states[-1]
            self._states.append(_advance_segment(*prev_state, prev_seg, prev_seg.duration_s))
            self._starts_s.append(self._starts_s[-1] + prev_seg.duration_s)
        self._segments.append(seg)

    def at(self, t_s: float) -> TruthState:
        if t_s < 0.0:
            raise ValueError(f"t_s = {t_s!r}: expected >= 0")
        while self._starts_s[-1] + self._segments[-1].duration_s <= t_s:
            self._take()
        i = bisect.bisect_right(self._starts_s, t_s) - 1
        seg = self._segments[i]
        n, e, psi, speed = _advance_segment(*self._states[i], seg, t_s - self._starts_s[i])
        return planar_state(t_s, n, e, psi, speed, seg.yaw_rate_rad_s)


def straight(start_pos_ned_m: tuple[float, float], heading_rad: float, speed_m_s: float) -> SegmentTrajectory:
    """Straight transit at constant speed."""
    return SegmentTrajectory(start_pos_ned_m, heading_rad, speed_m_s, [Segment(math.inf)])


def figure_eight(
    start_pos_ned_m: tuple[float, float], heading_rad: float, speed_m_s: float, radius_m: float, direction: Direction
) -> SegmentTrajectory:
    """Two tangent circles of ``radius_m`` flown in turn, crossing at the start point; first lobe ``direction``."""
    if not (radius_m > 0.0 and speed_m_s > 0.0):
        raise ValueError("figure_eight needs radius_m > 0 and speed_m_s > 0")
    rate = sense(direction) * speed_m_s / radius_m
    lobe_s = 2.0 * math.pi * radius_m / speed_m_s
    return SegmentTrajectory(
        start_pos_ned_m, heading_rad, speed_m_s, itertools.cycle([Segment(lobe_s, rate), Segment(lobe_s, -rate)])
    )


def sharp_turns(
    start_pos_ned_m: tuple[float, float],
    heading_rad: float,
    speed_m_s: float,
    leg_duration_s: float,
    turn_angle_rad: float,
    turn_rate_rad_s: float,
    direction: Direction,
) -> SegmentTrajectory:
    """Straight legs joined by turns of ``turn_angle_rad`` at ``turn_rate_rad_s``, always to one side.

    With a right angle it flies a square (bounded), with 2 pi / 3 a triangle.
    """
    rate = sense(direction) * abs(turn_rate_rad_s)
    turn = Segment(abs(turn_angle_rad) / abs(turn_rate_rad_s), rate)
    return SegmentTrajectory(start_pos_ned_m, heading_rad, speed_m_s, itertools.cycle([Segment(leg_duration_s), turn]))


def stop_and_go(
    start_pos_ned_m: tuple[float, float],
    heading_rad: float,
    speed_m_s: float,
    go_duration_s: float,
    stop_duration_s: float,
    accel_m_s2: float,
) -> SegmentTrajectory:
    """Along a line: accelerate to ``speed_m_s``, cruise, brake to a stop, wait; repeat. Starts moving off."""
    ramp_s = speed_m_s / accel_m_s2
    cycle: list[Segment] = []
    if ramp_s > 0.0:
        cycle.append(Segment(ramp_s, accel_m_s2=accel_m_s2))
    cycle.append(Segment(go_duration_s))
    if ramp_s > 0.0:
        cycle.append(Segment(ramp_s, accel_m_s2=-accel_m_s2))
    if stop_duration_s > 0.0:
        cycle.append(Segment(stop_duration_s))
    return SegmentTrajectory(start_pos_ned_m, heading_rad, 0.0, itertools.cycle(cycle))


# ----------------------------------------------------------------------------- depth


@dataclass(frozen=True)
class WithDepth:
    """A planar trajectory at depth z(t) = depth + A sin(2 pi t / T) (positive down), w = z'."""

    planar: Trajectory
    depth_m: float = 0.0
    amplitude_m: float = 0.0
    period_s: float = 120.0

    def at(self, t_s: float) -> TruthState:
        s = self.planar.at(t_s)
        w = 2.0 * math.pi / self.period_s
        z = self.depth_m + self.amplitude_m * math.sin(w * t_s)
        vz = self.amplitude_m * w * math.cos(w * t_s)
        return TruthState(
            t_s, (s.pos_ned_m[0], s.pos_ned_m[1], z), s.heading_rad, (s.vel_ned_m_s[0], s.vel_ned_m_s[1], vz), s.yaw_rate_rad_s
        )
