"""Ground-truth target trajectories (pure): pose, velocity and yaw rate at any time.

Conventions: NED (x north, y east, z down), heading from north positive clockwise seen from
above (radians), heading = course (the target moves along its heading). Every trajectory is
planar; :class:`WithDepth` adds a depth profile for 3D runs.

Kinds:
- :class:`ExactLoiter`: the paper experiment's ground truth (REFERENCE section 5): exactly on a
  circle at constant speed;
- :class:`SteeredTrajectory`: a vehicle with a first-order heading loop and a turn-rate limit,
  steered by a course field: :class:`LoiterField` (the paper's loiter as a real vehicle flies
  it, converging onto the circle from anywhere) or :class:`WaypointGuidance` (a scripted list);
- :class:`SegmentTrajectory`: closed-form chains of lines, arcs and speed ramps, for
  :func:`straight`, :func:`figure_eight`, :func:`sharp_turns` and :func:`stop_and_go`.
"""

from __future__ import annotations

import bisect
import collections
import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable, Iterator, Literal, Protocol

from rmpf_link.model.geometry import wrap_angle_rad

if TYPE_CHECKING:
    from rmpf_link.config.schema import TargetSimConfig

Direction = Literal["ccw", "cw"]


def _sense(direction: Direction) -> float:
    """-1 for counter-clockwise seen from above (bearing decreasing in NED), +1 for clockwise."""
    if direction not in ("ccw", "cw"):
        raise ValueError(f"direction = {direction!r}: expected 'ccw' or 'cw'")
    return -1.0 if direction == "ccw" else 1.0


@dataclass(frozen=True, slots=True)
class TruthState:
    """The target's true state at ``t_s`` (seconds on the trajectory's own clock, 0 at start)."""

    t_s: float
    pos_ned_m: tuple[float, float, float]
    heading_rad: float  # wrapped to [-pi, pi)
    vel_ned_m_s: tuple[float, float, float]
    yaw_rate_rad_s: float


class Trajectory(Protocol):
    """Anything that gives the true state at a time t >= 0."""

    def at(self, t_s: float) -> TruthState: ...


def _planar_state(t_s: float, n: float, e: float, psi: float, speed: float, rate: float) -> TruthState:
    return TruthState(
        t_s,
        (n, e, 0.0),
        wrap_angle_rad(psi),
        (speed * math.cos(psi), speed * math.sin(psi), 0.0),
        rate,
    )


# ----------------------------------------------------------------------------- exact circle


@dataclass(frozen=True)
class ExactLoiter:
    """Motion exactly on a circle at constant speed (REFERENCE section 5's ground truth).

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
        _sense(self.direction)

    def at(self, t_s: float) -> TruthState:
        s = _sense(self.direction)
        rate = s * self.speed_m_s / self.radius_m
        phi = self.start_bearing_rad + rate * t_s
        n = self.center_ned_m[0] + self.radius_m * math.cos(phi)
        e = self.center_ned_m[1] + self.radius_m * math.sin(phi)
        return _planar_state(t_s, n, e, phi + s * 0.5 * math.pi, self.speed_m_s, rate)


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
        return _planar_state(t_s, n, e, psi, speed, seg.yaw_rate_rad_s)


def straight(start_pos_ned_m: tuple[float, float], heading_rad: float, speed_m_s: float) -> SegmentTrajectory:
    """Straight transit at constant speed."""
    return SegmentTrajectory(start_pos_ned_m, heading_rad, speed_m_s, [Segment(math.inf)])


def figure_eight(
    start_pos_ned_m: tuple[float, float], heading_rad: float, speed_m_s: float, radius_m: float, direction: Direction
) -> SegmentTrajectory:
    """Two tangent circles of ``radius_m`` flown in turn, crossing at the start point; first lobe ``direction``."""
    if not (radius_m > 0.0 and speed_m_s > 0.0):
        raise ValueError("figure_eight needs radius_m > 0 and speed_m_s > 0")
    rate = _sense(direction) * speed_m_s / radius_m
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
    rate = _sense(direction) * abs(turn_rate_rad_s)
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


# ----------------------------------------------------------------------------- steered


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

    def command(self, n: float, e: float, mode: int) -> tuple[float, float, bool]:
        s = _sense(self.direction)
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

    def _deriv(self, x: tuple[float, float, float], mode: int) -> tuple[float, float, float, float]:
        """(n', e', psi', speed) at state x."""
        n, e, psi = x
        chi, ff, moving = self._guidance.command(n, e, mode)
        if not moving:
            return 0.0, 0.0, 0.0, 0.0
        rate = min(max(ff + wrap_angle_rad(chi - psi) / self._tau, -self._r_max), self._r_max)
        return self._speed * math.cos(psi), self._speed * math.sin(psi), rate, self._speed

    def _rk4(self, x: tuple[float, float, float], h: float, m: int) -> tuple[float, float, float]:
        n, e, p = x
        a = self._deriv(x, m)
        b = self._deriv((n + 0.5 * h * a[0], e + 0.5 * h * a[1], p + 0.5 * h * a[2]), m)
        c = self._deriv((n + 0.5 * h * b[0], e + 0.5 * h * b[1], p + 0.5 * h * b[2]), m)
        d = self._deriv((n + h * c[0], e + h * c[1], p + h * c[2]), m)
        w = h / 6.0
        return (
            n + w * (a[0] + 2.0 * b[0] + 2.0 * c[0] + d[0]),
            e + w * (a[1] + 2.0 * b[1] + 2.0 * c[1] + d[1]),
            p + w * (a[2] + 2.0 * b[2] + 2.0 * c[2] + d[2]),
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
        _, _, rate, speed = self._deriv(x, mode)
        return _planar_state(t_s, x[0], x[1], x[2], speed, rate)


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


# ----------------------------------------------------------------------------- from config


def trajectory_from_config(cfg: TargetSimConfig) -> Trajectory:
    """The trajectory ``cfg.trajectory`` with its parameters (see :class:`TargetSimConfig`)."""
    c = (float(cfg.loiter_center_ned_m[0]), float(cfg.loiter_center_ned_m[1]))
    s = _sense(cfg.direction)
    on_circle = (c[0] + cfg.loiter_radius_m, c[1])
    start = on_circle if cfg.trajectory.startswith("loiter") else (0.0, 0.0)
    if cfg.start_pos_ned_m is not None:
        start = (float(cfg.start_pos_ned_m[0]), float(cfg.start_pos_ned_m[1]))
    heading = 0.0
    if cfg.trajectory.startswith("loiter"):  # along the circle at the start's bearing
        heading = math.atan2(start[1] - c[1], start[0] - c[0]) + s * 0.5 * math.pi
    if cfg.start_heading_rad is not None:
        heading = cfg.start_heading_rad
    traj: Trajectory
    if cfg.trajectory == "loiter_exact":  # the schema allows no start pose here: it starts on its circle
        traj = ExactLoiter(c, cfg.loiter_radius_m, cfg.speed_m_s, cfg.direction)
    elif cfg.trajectory == "loiter":
        traj = vector_field_loiter(
            c,
            cfg.loiter_radius_m,
            cfg.speed_m_s,
            cfg.direction,
            start,
            heading,
            cfg.vector_field_gain_1_m,
            cfg.heading_time_constant_s,
            cfg.yaw_rate_max_rad_s,
        )
    elif cfg.trajectory == "straight":
        traj = straight(start, heading, cfg.speed_m_s)
    elif cfg.trajectory == "figure_eight":
        traj = figure_eight(start, heading, cfg.speed_m_s, cfg.figure_eight_radius_m, cfg.direction)
    elif cfg.trajectory == "sharp_turns":
        traj = sharp_turns(
            start, heading, cfg.speed_m_s, cfg.leg_duration_s, cfg.turn_angle_rad, cfg.turn_rate_rad_s, cfg.direction
        )
    elif cfg.trajectory == "stop_and_go":
        traj = stop_and_go(start, heading, cfg.speed_m_s, cfg.go_duration_s, cfg.stop_duration_s, cfg.accel_m_s2)
    else:
        guidance = WaypointGuidance(
            tuple((float(w[0]), float(w[1])) for w in cfg.waypoints_ned_m), cfg.waypoint_acceptance_m, cfg.waypoints_loop
        )
        traj = SteeredTrajectory(
            start, heading, cfg.speed_m_s, guidance, cfg.heading_time_constant_s, cfg.yaw_rate_max_rad_s
        )
    if cfg.dimensions == 3:
        traj = WithDepth(traj, cfg.depth_m, cfg.depth_amplitude_m, cfg.depth_period_s)
    return traj
