"""The setpoint the companion streams to a MAVLink autopilot, per dialect, sans-IO.

SET_POSITION_TARGET_LOCAL_NED's frame, type_mask, position and velocity for the command u_v of
the law (docs/sitl.md, docs/actuation.md); :class:`~rmpf_link.mavlink.autopilot_client.AutopilotClient`
packs them with the yaw rate and its boot time:
- ArduPilot Rover/boat: velocity + yaw-rate setpoint in BODY_NED (8), vx = v_f, vy = 0
  (Rover reads |(vx, vy)| with the sign of vx as speed in every frame), type_mask 1479;
- PX4: LOCAL_NED (1) with the true NED velocity vector; a multicopter also gets the integral
  of that velocity as its position (type_mask 1472, :class:`PositionReference`);
- ``ned_velocity`` (the SITL's 3D plant, or a copter in GUIDED): LOCAL_NED velocity vector
  v_f R_v e1.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.model.geometry import Array
from rmpf_link.model.poses import VehiclePose

TYPE_MASK_VEL_YAWRATE = 1479  # 0x05C7: ignore position, acceleration and yaw
TYPE_MASK_VEL_Z_YAWRATE = TYPE_MASK_VEL_YAWRATE & ~0x004  # 1475: the same with the z position used (PX4 height hold)
TYPE_MASK_POS_VEL_YAWRATE = TYPE_MASK_VEL_YAWRATE & ~0x007  # 1472: x, y, z, velocity and yaw rate (PX4 multicopter)
POSITION_REF_LEASH_M = 2.0  # PX4's position reference stays this close to the measured position ...
POSITION_REF_GAP_S = 0.5  # ... and restarts there after a gap in the setpoints longer than this
FRAME_LOCAL_NED = mav.MAV_FRAME_LOCAL_NED  # 1
FRAME_BODY_NED = mav.MAV_FRAME_BODY_NED  # 8

Vec3 = tuple[float, float, float]


class PositionReference:
    """The position a PX4 multicopter is sent with its velocity: the integral of the velocity commanded, on a leash.

    Each call advances the reference by the previous command over the time since, p_k =
    p_{k-1} + (t_k - t_{k-1}) v_{k-1}, keeps it within ``leash_m`` of the measured position
    (a vehicle that cannot follow does not wind it up), and returns the point half an interval
    ahead, p_k + h/2 v_k (h the last interval): PX4 holds a setpoint until the next, so its mean
    position error over the interval is the vehicle's lag, not the setpoint's age. After no call
    for ``gap_s`` (or at the first) the reference starts at the measured position.
    """

    def __init__(self, leash_m: float = POSITION_REF_LEASH_M, gap_s: float = POSITION_REF_GAP_S) -> None:
        self.leash_m, self.gap_s = leash_m, gap_s
        self.pos_ned_m: Array | None = None
        self._vel: Array | None = None
        self._at_s = -math.inf
        self._h_s = 0.0

    def advance(self, vel_ned_m_s: Array, measured_ned_m: Array, now_s: float) -> Array:
        """The position to send now with the velocity ``vel_ned_m_s`` (2 or 3 axes, as ``measured_ned_m``)."""
        h = now_s - self._at_s
        fresh = self.pos_ned_m is not None and self._vel is not None and self.pos_ned_m.shape == measured_ned_m.shape
        if not (fresh and 0.0 <= h <= self.gap_s):
            p, self._h_s = np.array(measured_ned_m, dtype=float), 0.0
        else:
            p, self._h_s = self.pos_ned_m + h * self._vel, h
        off = p - measured_ned_m
        dist = float(np.linalg.norm(off))
        if dist > self.leash_m:
            p = measured_ned_m + off * (self.leash_m / dist)
        self.pos_ned_m, self._vel, self._at_s = p, np.array(vel_ned_m_s, dtype=float), now_s
        return p + 0.5 * self._h_s * self._vel


def velocity_mask(z_m: float | None) -> int:
    """The type_mask of a velocity + yaw-rate setpoint: with the z position too when ``z_m`` is given."""
    return TYPE_MASK_VEL_YAWRATE if z_m is None else TYPE_MASK_VEL_Z_YAWRATE


def velocity_frame(dialect: str) -> int:
    """The frame a dialect's velocity goes in: BODY_NED for ArduPilot, LOCAL_NED otherwise."""
    return FRAME_BODY_NED if dialect == "ardupilot" else FRAME_LOCAL_NED


def setpoint_fields(
    dialect: str,
    v_f_m_s: float,
    pose: VehiclePose,
    now_s: float,
    reference: PositionReference,
    vz_m_s: float = 0.0,
    z_m: float | None = None,
    vel_ned_m_s: Array | None = None,
) -> tuple[int, int, Vec3, Vec3]:
    """(frame, type_mask, position, velocity) of the setpoint for the forward speed ``v_f_m_s`` in ``dialect``.

    Planar commands carry ``vz_m_s`` as the vertical velocity; ``z_m`` (NED down) also sends
    the z position, which PX4 holds with its own position loop. To PX4 with ``z_m`` (a
    multicopter holding its height) or in 3D, the setpoint also carries the horizontal (3D:
    every) position of ``reference``, the integral of the velocity sent (type_mask 1472), so
    that PX4's position P closes what its velocity loop leaves (a velocity alone gets no
    position correction there: a draggy airframe flies slower than commanded).
    ``vel_ned_m_s``: a holonomic vehicle's velocity vector (planar: with ``vz_m_s``) instead of
    v_f along the nose; the ardupilot dialect sends it in BODY_NED, rotated by the pose's heading
    (ArduPilot Copter rotates it back by its own yaw when it arrives).
    """
    frame = velocity_frame(dialect)
    if vel_ned_m_s is not None:
        v3 = np.array([0.0, 0.0, vz_m_s])
        v3[: len(vel_ned_m_s)] = vel_ned_m_s
        if frame == FRAME_BODY_NED:
            c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
            v3[:2] = (c * v3[0] + s * v3[1], -s * v3[0] + c * v3[1])
        vel = (float(v3[0]), float(v3[1]), float(v3[2]))
    elif frame == FRAME_BODY_NED:
        vel = (v_f_m_s, 0.0, vz_m_s)
    else:
        body_x = pose.rot[:, 0]
        vel3 = np.array([0.0, 0.0, vz_m_s])
        vel3[: body_x.shape[0]] = v_f_m_s * body_x
        vel = (float(vel3[0]), float(vel3[1]), float(vel3[2]))
    pos = (0.0, 0.0, 0.0 if z_m is None else z_m)
    mask = velocity_mask(z_m)
    dims = pose.pos_ned_m.shape[0]
    if dialect == "px4" and (z_m is not None or dims == 3):  # a multicopter: fly a moving position
        ref = reference.advance(np.array(vel[:dims]), pose.pos_ned_m, now_s)
        pos = (float(ref[0]), float(ref[1]), z_m if z_m is not None else float(ref[2]))
        mask = TYPE_MASK_POS_VEL_YAWRATE
    return frame, mask, pos, vel
