"""Turn-authority-aware actuation: planar commands a vehicle that may not turn in place can act on.

The law (8) is derived for a kinematic unicycle that turns at any speed. Many vehicles cannot:
a rudder (boat), Ackermann steering (rover) or fins (torpedo AUV) turn the hull only while it
moves. This module maps the law's planar command u_v = [v_f, w] to one the vehicle can do,
for three steering classes (``docs/actuation.md`` derives it and bounds the MPF error):

* ``pivot`` (skid-steer rovers, differential-thrust catamarans) and ``holonomic``
  (multirotors, vectored ROVs): full yaw authority at any speed; the command is the law's,
  unchanged.
* ``rudder``: the yaw rate achieved at forward speed v is a(v) r for a commanded rate r, with
  the authority a(v) = min(1, v / v_full), zero at rest (measured on an ArduPilot Rover 4.7
  SITL motorboat: achieved ~ r min(v / 1.0 m/s, 0.97)). Three rules:

  1. *speed floor* (desired direction ahead): w is the law's saturated rate and
     v = max(v_law, v_turn(w)) with v_turn(w) = v_full |w| / w_max, the slowest speed whose
     authority reaches |w| (|w| <= w_max a(v)). Where v_law >= v_turn(w), this is the paper's
     law unchanged;
  2. *turn behind* (the desired velocity b of the controlled point points more than 90 deg off
     the nose, where the paper's law asks for v = 0 and a turn): turn towards the shorter side
     at the speed asked for, v = min(||b||, v_full), and the rate that speed allows,
     w = w_max v / v_full (the tightest turn, radius v_full / w_max, whatever the speed); the side
     is kept (hysteresis) until the desired direction is within ``BEHIND_EXIT_RAD`` of the nose,
     or the other side has become shorter by more than ``SIDE_HYSTERESIS_RAD`` past +-180 deg, so
     it never dithers there;

  Whenever rule 1 or 2 changes the law's command, the speed is at least the steerage speed
  v_s (``vehicle.steerage_speed_m_s``, 0.5 v_full by default): where the desired velocity is
  small its direction is dominated by estimation noise (the 1 Hz target fixes), and a boat
  crawling at that speed has no authority left to follow it;
  3. *rate scheduling* (:func:`yaw_rate_setpoint`): the yaw-rate setpoint is w / a(v), so the
     achieved rate a(v) r is the w the law asked for; it stays within +-w_max because of rule 1.

Pure functions on floats; the daemon keeps the one piece of state (the committed turn side).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, NamedTuple

if TYPE_CHECKING:
    from rmpf_link.config import Config

SteeringClass = Literal["rudder", "pivot", "holonomic"]

BEHIND_ENTER_RAD = 0.5 * math.pi  # desired direction more than this off the nose: turn behind
BEHIND_EXIT_RAD = math.pi / 3.0  # ... until it is back within this (hysteresis on leaving)
SIDE_HYSTERESIS_RAD = math.pi / 6.0  # keep the turn side until the other is shorter by this past 180 deg

MODE_LAW = "law"  # the law's command, unchanged
MODE_SPEED_FLOOR = "speed_floor"  # forward speed raised to give the turn authority needed
MODE_TURN_BEHIND = "turn_behind"  # full-rate turn towards the shorter side, with way on


@dataclass(frozen=True)
class ActuationParams:
    """The steering class and the planar limits the command must respect (n = 2)."""

    steering: SteeringClass
    full_authority_speed_m_s: float  # rudder: v_full, where a(v) reaches 1
    steerage_speed_m_s: float  # rudder: the least speed when rules 1 and 2 act (authority in reserve)
    speed_min_m_s: float
    speed_max_m_s: float
    yaw_rate_max_rad_s: float

    @classmethod
    def from_config(cls, cfg: Config, steering: SteeringClass) -> ActuationParams:
        """The ``vehicle`` section's steering figures and ``controller.limits`` for the class ``steering``."""
        lim, v = cfg.controller.limits, cfg.vehicle
        return cls(steering, v.full_authority_speed_m_s, v.steerage_speed_m_s, lim.speed_min_m_s, lim.speed_max_m_s,
                   lim.yaw_rate_max_rad_s)  # fmt: skip

    @property
    def needs_way_on(self) -> bool:
        return self.steering == "rudder"

    @property
    def least_way_on_m_s(self) -> float:
        """The least speed a command changed by rules 1 and 2 keeps: v_s, or the speed limit's floor if higher."""
        return max(self.speed_min_m_s, self.steerage_speed_m_s)


class Actuated(NamedTuple):
    """An actuated command: forward speed, the yaw rate to achieve, the rule used, the committed side."""

    speed_m_s: float
    yaw_rate_rad_s: float
    mode: str
    turn_side: int  # +1 starboard (heading increasing), -1 port, 0 not in a behind turn


def authority(p: ActuationParams, speed_m_s: float) -> float:
    """a(v) in [0, 1]: the fraction of a commanded yaw rate the vehicle achieves at forward speed v."""
    if not p.needs_way_on:
        return 1.0
    return min(1.0, max(speed_m_s, 0.0) / p.full_authority_speed_m_s)


def yaw_rate_authority_rad_s(p: ActuationParams, speed_m_s: float) -> float:
    """The largest yaw rate the vehicle can achieve at forward speed v: w_max a(v)."""
    return p.yaw_rate_max_rad_s * authority(p, speed_m_s)


def turn_speed_m_s(p: ActuationParams, yaw_rate_rad_s: float) -> float:
    """v_turn(w): the slowest forward speed whose authority reaches |w| (0 for pivot/holonomic)."""
    if not p.needs_way_on:
        return 0.0
    return p.full_authority_speed_m_s * min(abs(yaw_rate_rad_s), p.yaw_rate_max_rad_s) / p.yaw_rate_max_rad_s


def desired_velocity(speed_raw_m_s: float, yaw_rate_raw_rad_s: float, eps1_m: float, eps2_m: float) -> tuple[float, float]:
    """(||b||, direction off the nose) of the controlled point's desired body velocity b = Delta_eps u (7).

    b = [v - eps2 w, eps1 w] is the bracket of (8) the law asked for, before saturation; the
    direction is positive to starboard. Non-finite inputs count as 0 (as the saturation does);
    an infinite speed stays infinite.
    """
    v = speed_raw_m_s if speed_raw_m_s == speed_raw_m_s else 0.0
    w = yaw_rate_raw_rad_s if math.isfinite(yaw_rate_raw_rad_s) else 0.0
    bx, by = v - eps2_m * w, eps1_m * w
    return math.hypot(bx, by), math.atan2(by, bx)


def actuate(
    p: ActuationParams,
    turn_side: int,
    desired_speed_m_s: float,
    bearing_rad: float,
    speed_m_s: float,
    yaw_rate_rad_s: float,
) -> Actuated:
    """The command to send for the law's saturated ``(speed, yaw_rate)``, whose desired velocity is
    ``desired_speed_m_s`` towards ``bearing_rad`` off the nose (:func:`desired_velocity`).

    ``turn_side`` is the previous tick's (0 at engagement). See the module docstring for the rules.
    """
    if not p.needs_way_on:
        return Actuated(speed_m_s, yaw_rate_rad_s, MODE_LAW, 0)
    off = abs(bearing_rad)
    if turn_side != 0:
        if off < BEHIND_EXIT_RAD:
            turn_side = 0
        elif turn_side * bearing_rad < 0.0 and off < math.pi - SIDE_HYSTERESIS_RAD:
            turn_side = 1 if bearing_rad > 0.0 else -1
    elif off > BEHIND_ENTER_RAD:
        turn_side = 1 if bearing_rad >= 0.0 else -1
    lo, hi = p.least_way_on_m_s, p.speed_max_m_s
    if turn_side != 0:
        v = min(max(min(desired_speed_m_s, p.full_authority_speed_m_s), lo), hi)
        w = turn_side * yaw_rate_authority_rad_s(p, v)
        return Actuated(v, w, MODE_TURN_BEHIND, turn_side)
    v_turn = turn_speed_m_s(p, yaw_rate_rad_s)
    if speed_m_s >= v_turn:
        return Actuated(speed_m_s, yaw_rate_rad_s, MODE_LAW, 0)
    return Actuated(min(max(v_turn, lo), hi), yaw_rate_rad_s, MODE_SPEED_FLOOR, 0)


def yaw_rate_setpoint(p: ActuationParams, speed_m_s: float, yaw_rate_rad_s: float) -> float:
    """The yaw-rate setpoint r = w / a(v) whose achieved rate a(v) r is w (rule 3), within +-w_max.

    For pivot/holonomic vehicles r = w. A rudder command at rest with w != 0 cannot be achieved
    (``actuate`` never makes one); r is then the saturated w.
    """
    a = authority(p, speed_m_s)
    w_max = p.yaw_rate_max_rad_s
    r = yaw_rate_rad_s / a if a > 0.0 else yaw_rate_rad_s
    return min(max(r, -w_max), w_max)
