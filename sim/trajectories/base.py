"""What every target trajectory gives: the true state at a time (NED, heading = course)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol

from rmpf_link.model.geometry import wrap_angle_rad

Direction = Literal["ccw", "cw"]


def sense(direction: Direction) -> float:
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


def planar_state(t_s: float, n: float, e: float, psi: float, speed: float, rate: float) -> TruthState:
    """A planar state moving along its heading ``psi`` (wrapped) at ``speed``, turning at ``rate``."""
    return TruthState(
        t_s,
        (n, e, 0.0),
        wrap_angle_rad(psi),
        (speed * math.cos(psi), speed * math.sin(psi), 0.0),
        rate,
    )
