"""Sans-IO emulation of an autopilot (MAVLink 2, or DUNE's IMC): message objects in, message objects out.

Four dialects, chosen by ``VehicleSimConfig.dialect`` (``docs/sitl.md``, "What it emulates"):

* ``ardupilot`` -- ArduPilot Rover (:mod:`sim.autopilot.rover`): boat frame, or a skid-steer
  rover for plant ``unicycle``, an Ackermann rover for ``ackermann``; with plant ``multicopter``
  ArduPilot Copter (:mod:`sim.autopilot.copter`);
* ``px4`` -- PX4 (:mod:`sim.autopilot.px4`): a boat or rover, or with plant ``multicopter`` a quadrotor;
* ``ned_velocity`` -- an ArduSub-like ROV (:mod:`sim.autopilot.sub`);
* ``dune`` -- LSTS DUNE on a Light AUV (:mod:`sim.autopilot.dune`, with its control tasks in
  :mod:`sim.autopilot.dune_control` and what it sends in :mod:`sim.autopilot.dune_messages`; plant
  ``lauv``), over IMC, not MAVLink: everything below but the last paragraph is about the MAVLink dialects.

What every dialect does alike lives in :mod:`sim.autopilot.base` (message handling, commands,
arming, modes, signing), :mod:`sim.autopilot.params` (the parameter protocol),
:mod:`sim.autopilot.streams` (stream rates) and :mod:`sim.autopilot.messages` (what it sends); :mod:`sim.autopilot.guidance` holds the autopilots' own position and heading
loops (:mod:`sim.autopilot.multicopter` the multicopters' position controllers),
:mod:`sim.autopilot.state` the navigation state in and the plant command out.

Common: HEARTBEAT (MAV_TYPE from the plant), SYS_STATUS (GPS/AHRS/pre-arm bits healthy once
navigation is ready), GLOBAL_POSITION_INT, LOCAL_POSITION_NED (after the EKF origin), ATTITUDE,
VFR_HUD, HOME_POSITION, GPS_GLOBAL_ORIGIN, AUTOPILOT_VERSION, STATUSTEXT; stream rates from
SET_MESSAGE_INTERVAL (511) and REQUEST_DATA_STREAM; MAV_CMD_REQUEST_MESSAGE (512),
REQUEST_AUTOPILOT_CAPABILITIES (520); a COMMAND_ACK for every COMMAND_LONG/COMMAND_INT; the
parameter protocol (PARAM_REQUEST_READ by name or index, PARAM_REQUEST_LIST -> PARAM_VALUE;
unknown names unanswered, as ArduPilot) over a small read-only set per dialect and plant;
arming refused until navigation is ready (force 21196 excepted; with ``arm_requires_position``
False it arms in MANUAL and the like, as ArduSub); the position modes refused until navigation
is ready and ``guided_ready_s`` after boot, each dialect in its own way; unsigned or badly
signed messages rejected and counted when signing is required.

The caller passes the time (seconds, any monotonic origin) and the vehicle's navigation
state with every call; the autopilot decides the plant command
(:class:`~sim.autopilot.state.Actuation`). :func:`make_autopilot` builds the one a
configuration asks for.
"""

from __future__ import annotations

from rmpf_link.config.sim import VehicleSimConfig
from sim.autopilot.base import Autopilot
from sim.autopilot.copter import CopterAutopilot
from sim.autopilot.dune import DuneAutopilot
from sim.autopilot.px4 import Px4Autopilot, Px4MulticopterAutopilot
from sim.autopilot.rover import RoverAutopilot
from sim.autopilot.sub import NedVelocityAutopilot


def make_autopilot(cfg: VehicleSimConfig, t0_s: float, signing_required: bool = False) -> Autopilot | DuneAutopilot:
    """The autopilot of ``cfg.dialect`` (and, for a multicopter, of the plant)."""
    if cfg.dialect == "dune":
        return DuneAutopilot(cfg, t0_s)
    if cfg.plant == "multicopter":
        copter = CopterAutopilot if cfg.dialect == "ardupilot" else Px4MulticopterAutopilot
        return copter(cfg, t0_s, signing_required)
    cls = {"ardupilot": RoverAutopilot, "px4": Px4Autopilot, "ned_velocity": NedVelocityAutopilot}[cfg.dialect]
    return cls(cfg, t0_s, signing_required)
