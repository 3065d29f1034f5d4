"""DUNE's control tasks on an LSTS Light AUV, sans-IO: the loops they own and the references they follow.

The rules of ControlLoops and of the Desired* references, as DUNE's speed task
(``Control.AUV.Speed``), attitude task (``Control.AUV.Attitude``) and allocator (CL_TORQUE) keep
them (``docs/sitl.md``, "Loops" and "References"); :class:`~sim.autopilot.dune.DuneAutopilot`
decides when they apply (the op_mode) and counts what they answer.

- **Loops**: per task (speed, attitude, torque), a ``scope_ref`` lower than the last one the
  task saw is ignored. The attitude task (any of :data:`ATTITUDE_LOOPS`) enables CL_TORQUE
  itself when it activates and never releases it: only disabling CL_TORQUE too (0x588 after
  0x188) turns every loop off.
- **References** (DesiredSpeed, DesiredHeadingRate, DesiredHeading, DesiredZ): dropped unless
  their loop is enabled, cleared when it is enabled; the attitude task needs a yaw (heading or
  heading rate) and a depth reference every ``reference_timeout_s`` or it starves (its entity
  goes to ERROR); a speed reference older than that stops the thruster.
"""

from __future__ import annotations

import math
from typing import Any

from rmpf_link.imc.messages import ImcMessage
from rmpf_link.imc.spec import (
    CL_ALTITUDE,
    CL_DEPTH,
    CL_NO_OVERRIDE,
    CL_PITCH,
    CL_SPEED,
    CL_TORQUE,
    CL_YAW,
    CL_YAW_RATE,
    SUNITS_METERS_PS,
    SUNITS_PERCENTAGE,
    SUNITS_RPM,
    Z_DEPTH,
)
from sim.autopilot.guidance import heading_rate
from sim.autopilot.state import Actuation, NavState
from sim.plants import LAUV_SPEED_MAX_M_S, LAUV_YAW_RATE_MAX_RAD_S

FLOW_GAP_S = 1.0  # references further apart than this are not "flowing"
LAUV_MAX_RPM = 2500.0  # DesiredSpeed in RPM: v = v_max rpm / 2500 (thrust ~ rpm^2 against drag ~ v^2)
ATTITUDE_LOOPS = CL_YAW | CL_YAW_RATE | CL_DEPTH | CL_ALTITUDE | CL_PITCH
TASK_LOOPS = (("speed", CL_SPEED), ("attitude", ATTITUDE_LOOPS), ("torque", CL_TORQUE))
LOOP_OF_DESIRED = {"DesiredSpeed": CL_SPEED, "DesiredHeadingRate": CL_YAW_RATE, "DesiredHeading": CL_YAW, "DesiredZ": CL_DEPTH}
YAW_TIMEOUT_TEXT = "timed out while waiting for yaw control mode"
VERTICAL_TIMEOUT_TEXT = "timed out while waiting for vertical control mode"


class ControlTasks:
    """The enabled loops (:attr:`loops`, VehicleState.control_loops, CL_NO_OVERRIDE included) and their references.

    Times are arguments; ``reference_timeout_s`` is how old a reference may be (the attitude
    task's yaw and depth, the speed task's speed).
    """

    def __init__(self, reference_timeout_s: float) -> None:
        self.reference_timeout_s = reference_timeout_s
        self.loops = 0
        self._scope = dict.fromkeys((name for name, _ in TASK_LOOPS), 0)
        self._speed_ref: float | None = None
        self._speed_ref_s = -math.inf
        self._yaw_mode = ""  # "rate" or "heading": the last yaw reference's kind
        self._yaw_rate_ref = self._heading_ref = 0.0
        self._depth_ref: float | None = None
        self._horizontal_s = self._vertical_s = -math.inf  # last yaw / depth reference, or the attitude activation
        self._flow_since_s: float | None = None
        self._last_ref_s = -math.inf

    def request(self, mask: int, scope: int) -> tuple[int, bool]:
        """The bits of a ControlLoops ``mask`` its tasks take at ``scope`` (CL_NO_OVERRIDE always), and whether
        a task ignored it for a lower scope than the last it saw (the others remember ``scope``)."""
        applied = mask & CL_NO_OVERRIDE
        low_scope = False
        for task, task_mask in TASK_LOOPS:
            bits = mask & task_mask
            if not bits:
                continue
            if scope < self._scope[task]:
                low_scope = True
                continue
            self._scope[task] = scope
            applied |= bits
        return applied, low_scope

    def set(self, loops: int, t_s: float) -> None:
        """The loops enabled now: a loop that turns on starts without a reference; the attitude task takes CL_TORQUE."""
        before = self.loops
        turned_on = loops & ~before
        if turned_on & CL_SPEED or not loops & CL_SPEED:
            self._speed_ref = None
        mode = self._yaw_mode
        if turned_on & (CL_YAW | CL_YAW_RATE) or (mode == "rate" and not loops & CL_YAW_RATE) or (mode == "heading" and not loops & CL_YAW):
            self._yaw_mode = ""
        if turned_on & CL_DEPTH or not loops & CL_DEPTH:
            self._depth_ref = None
        if loops & ATTITUDE_LOOPS and not before & ATTITUDE_LOOPS:  # the attitude task activates
            loops |= CL_TORQUE
            self._horizontal_s = self._vertical_s = t_s
        if not loops & ~CL_NO_OVERRIDE:
            self._flow_since_s = None
        self.loops = loops

    def reset(self) -> None:
        """The supervisor's reset: every loop disabled, every reference gone."""
        self.loops = 0
        self._speed_ref = self._depth_ref = None
        self._yaw_mode = ""
        self._flow_since_s = None

    def reference(self, msg: ImcMessage, t_s: float) -> str:
        """A Desired* reference: ``"dropped"`` (its loop is off), ``"refused"`` (not finite, or units the
        simulation lacks) or ``"accepted"`` (it is followed from now on)."""
        name = msg.NAME
        if not self.loops & LOOP_OF_DESIRED[name]:
            return "dropped"
        value = float(msg.value)
        if not math.isfinite(value):
            return "refused"
        if name == "DesiredSpeed":
            speed = _speed_m_s(value, int(msg.speed_units))
            if speed is None:
                return "refused"
            self._speed_ref, self._speed_ref_s = speed, t_s
        elif name == "DesiredZ":
            if int(msg.z_units) != Z_DEPTH:
                return "refused"  # altitude or height: the simulation has no bottom or height reference
            self._depth_ref, self._vertical_s = max(value, 0.0), t_s
        elif name == "DesiredHeadingRate":
            self._yaw_mode, self._yaw_rate_ref, self._horizontal_s = "rate", value, t_s
        else:
            self._yaw_mode, self._heading_ref, self._horizontal_s = "heading", value, t_s
        if self._flow_since_s is None or t_s - self._last_ref_s > FLOW_GAP_S:
            self._flow_since_s = t_s
        self._last_ref_s = t_s
        return "accepted"

    def setpoint(self, t_s: float) -> dict[str, Any]:
        """The references as read (the SITL's ``setpoint`` record)."""
        return {
            "kind": "references",
            "speed_m_s": self._speed_ref,
            "yaw_rate_rad_s": self._yaw_rate_ref if self._yaw_mode == "rate" else None,
            "heading_rad": self._heading_ref if self._yaw_mode == "heading" else None,
            "depth_m": self._depth_ref,
            "t_s": t_s,
        }

    def flowing_for_s(self, t_s: float) -> float | None:
        """How long references have flowed (no gap over :data:`FLOW_GAP_S`) at ``t_s``; None if they do not."""
        since = self._flow_since_s
        if since is None or t_s - self._last_ref_s > FLOW_GAP_S:
            return None
        return t_s - since

    def starved(self, t_s: float) -> str:
        """The attitude task's error text if its yaw or its depth reference is older than the timeout, else ``""``."""
        if t_s - self._horizontal_s > self.reference_timeout_s:
            return YAW_TIMEOUT_TEXT
        if t_s - self._vertical_s > self.reference_timeout_s:
            return VERTICAL_TIMEOUT_TEXT
        return ""

    def command(self, t_s: float, nav: NavState, a: Actuation) -> None:
        """The plant command the references make: a stale speed stops the thruster; a heading goes through the
        heading loop; without a depth loop the vehicle floats up."""
        fresh = self._speed_ref is not None and t_s - self._speed_ref_s <= self.reference_timeout_s
        a.speed_m_s = self._speed_ref if fresh and self._speed_ref is not None else 0.0
        if self._yaw_mode == "rate":
            a.yaw_rate_rad_s = self._yaw_rate_ref
        elif self._yaw_mode == "heading":
            a.yaw_rate_rad_s = heading_rate(nav.heading_rad, self._heading_ref, LAUV_YAW_RATE_MAX_RAD_S)
        else:
            a.yaw_rate_rad_s = 0.0
        a.depth_m = self._depth_ref if self._depth_ref is not None else 0.0


def _speed_m_s(value: float, units: int) -> float | None:
    """A DesiredSpeed in m/s: m/s as is; RPM and % of the thruster mapped linearly to the top speed; None otherwise."""
    if units == SUNITS_METERS_PS:
        return value
    if units == SUNITS_RPM:
        return value / LAUV_MAX_RPM * LAUV_SPEED_MAX_M_S
    if units == SUNITS_PERCENTAGE:
        return value / 100.0 * LAUV_SPEED_MAX_M_S
    return None
