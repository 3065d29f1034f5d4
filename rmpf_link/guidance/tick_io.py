"""What the guidance tick takes and returns: :class:`VehicleStatus` (the autopilot link's view) and :class:`TickResult`.

:meth:`rmpf_link.guidance.tick.Guidance.tick` maps (time, :class:`VehicleStatus`) to a :class:`TickResult`.
"""

from __future__ import annotations

from dataclasses import dataclass

from rmpf_link.control import frame3d
from rmpf_link.control.step import StepOutput
from rmpf_link.estimation.types import TargetEstimate
from rmpf_link.model.geometry import Array
from rmpf_link.model.poses import VehiclePose
from rmpf_link.safety.states import State, Transition


@dataclass(frozen=True)
class VehicleStatus:
    """What the autopilot link knows at a tick."""

    heartbeat_age_s: float
    armed: bool
    guided: bool
    pose: VehiclePose | None  # what the law uses: position, and the body frame (3D: the upright frame)
    pose_age_s: float
    heading_rad: float | None = None  # the vehicle's own heading (ATTITUDE yaw), None before any ATTITUDE
    engaging: bool = False  # the link is handing the vehicle over (IMC: loops enabled, EXTERNAL not yet reported)


@dataclass(frozen=True)
class TickResult:
    """What one tick decided: the state, what to stream (if anything) and why, for the loop and the log.

    ``command`` is None whenever nothing may be streamed (a state outside ``STREAMING_STATES``,
    or no vehicle pose); ``step`` (the law's output: gamma, e_v, u_raw, u_sat)
    is None then too. ``estimate`` is the target estimate the tick used, whatever the state.
    A holonomic vehicle flown by its velocity (``fully_actuated``) has u = [v_N, v_E(, v_D), r]:
    the NED velocity and the heading rate of ``heading``.
    """

    state: State
    transition: Transition | None
    command: Array | None  # the command the vehicle is made to follow (after saturation, envelope, ramp, shaping): drives the observers
    step: StepOutput | None
    estimate: TargetEstimate
    override: str | None  # why the law's command was replaced (stand-off), else None
    setpoint: Array | None = None  # what goes into the setpoint: ``command`` with the yaw rate scheduled (rudder)
    actuation: str | None = None  # planar: the actuation rule used (actuation.MODE_*)
    team_pos_m: tuple[float, ...] | None = None  # in a team: the vehicle in the target frame, as team messages carry it
    heading: frame3d.HeadingCommand | None = None  # fully actuated: the heading command sent with the velocity
