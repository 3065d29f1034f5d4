"""The engagement state machine a pilot can trust (pure: inputs in, state and reasons out).

States:
- ``DISCONNECTED``: no autopilot heartbeat within the heartbeat timeout.
- ``STANDBY``: autopilot alive but not armed + GUIDED (PX4: OFFBOARD), or no target yet.
- ``ENGAGING``: streaming setpoints, target fresh, while the vehicle has not yet handed over
  (IMC: a DUNE vehicle switches to EXTERNAL only after loops and references have flowed for
  ~2 s; MAVLink vehicles never pass through it).
- ``ENGAGED``: streaming setpoints, target fresh.
- ``COASTING``: streaming on the estimator's prediction: no target fix for longer than the
  estimator timeout, and the coast rule (:mod:`rmpf_link.estimation.coasting`) still trusts the
  prediction (within ``estimator.coast_s`` past the timeout, its position uncertainty within
  ``estimator.coast_max_pos_std_m``). A coasting target is not lost: the law follows it exactly
  as while ENGAGED; the state tells the pilot the path rests on a prediction. Back to ENGAGED on
  the next fix.
- ``TARGET_LOST``: streaming on the paper's fallback (target held at the last received pose
  with zero velocities) once the coast rule no longer trusts the prediction (at the timeout
  itself with ``coast_s`` 0).
- ``HOLDING``: not streaming: the target stayed lost for ``hold_timeout_s`` more, or the vehicle
  left the safety envelope; the autopilot's own guided timeout holds station (ArduPilot) or its
  offboard-loss failsafe acts (PX4). Recovers to ENGAGED when the target returns / the vehicle is
  back inside the envelope.

Streaming happens only in ENGAGING, ENGAGED, COASTING and TARGET_LOST, and only while the last heartbeat says
armed and in the guided mode (or, ENGAGING, while the link is engaging it): a pilot switching away
(take-over) stops the stream on the same tick.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class State(str, enum.Enum):
    DISCONNECTED = "DISCONNECTED"
    STANDBY = "STANDBY"
    ENGAGING = "ENGAGING"
    ENGAGED = "ENGAGED"
    COASTING = "COASTING"
    TARGET_LOST = "TARGET_LOST"
    HOLDING = "HOLDING"


STREAMING_STATES = frozenset({State.ENGAGING, State.ENGAGED, State.COASTING, State.TARGET_LOST})


@dataclass(frozen=True)
class Inputs:
    """What the state machine looks at on a tick."""

    heartbeat_fresh: bool
    armed: bool
    guided: bool
    pose_fresh: bool
    target_status: str  # "uninitialised" | "tracking" | "coasting" | "lost"
    target_lost_for_s: float  # time since the estimator declared the target lost (0 if not lost)
    hold_timeout_s: float
    envelope_violation: str | None  # reason, e.g. "range from target 612 m > 500 m"
    unsupported: str | None = None  # the vehicle cannot be flown by this law (e.g. a fixed-wing)
    engaging: bool = False  # the link is handing the vehicle over (IMC: loops enabled, EXTERNAL not yet reported)
    target_age_s: float = 0.0  # time since the last fix (the reasons of COASTING)
    target_coasted_s: float = 0.0  # coasting: so far; lost: how long it coasted before the hold
    target_pos_std_m: float = 0.0  # the estimate's position uncertainty (TargetEstimate.pos_std_m)


@dataclass(frozen=True)
class Transition:
    old: State
    new: State
    reason: str


def next_state(current: State, x: Inputs) -> tuple[State, str]:
    """The state for this tick and the reason for it (the reason matters only when it changes)."""
    if not x.heartbeat_fresh:
        return State.DISCONNECTED, "autopilot heartbeat lost"
    if x.unsupported is not None:
        return State.STANDBY, f"vehicle not supported: {x.unsupported}"
    if not (x.armed and (x.guided or x.engaging)):
        what = "disarmed" if not x.armed else "not in the guided mode"
        return State.STANDBY, f"vehicle {what}"
    if x.target_status == "uninitialised":
        return State.STANDBY, "no target yet"
    if not x.pose_fresh:
        return State.STANDBY, "vehicle pose stale (no LOCAL_POSITION_NED/ATTITUDE)"
    if x.envelope_violation is not None:
        return State.HOLDING, f"safety envelope: {x.envelope_violation}"
    if x.target_status == "lost":
        if x.target_lost_for_s >= x.hold_timeout_s:
            return State.HOLDING, f"target lost for {x.target_lost_for_s:.0f} s more than the estimator timeout"
        if x.target_coasted_s > 0.0:
            return State.TARGET_LOST, (
                f"coasted {x.target_coasted_s:.0f} s (position std {x.target_pos_std_m:.1f} m): "
                "holding the target at its last received pose"
            )
        return State.TARGET_LOST, "target timed out: holding it at its last received pose"
    if x.target_status == "coasting":
        return State.COASTING, (
            f"no target fix for {x.target_age_s:.0f} s: following its prediction (position std {x.target_pos_std_m:.1f} m)"
        )
    if not x.guided:
        return State.ENGAGING, "streaming until the vehicle hands over"
    if current in (State.COASTING, State.TARGET_LOST, State.HOLDING):
        return State.ENGAGED, "target re-acquired"
    return State.ENGAGED, "armed, guided and target tracked"
