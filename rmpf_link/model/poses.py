"""Poses as the law sees them: the vehicle's measured pose and the target frame (Sec. II, (1)-(3))."""

from __future__ import annotations

import math
from dataclasses import dataclass

from rmpf_link.model.geometry import Array


@dataclass(frozen=True)
class VehiclePose:
    """Measured vehicle pose: position (n,) NED and body->NED rotation (n, n)."""

    pos_ned_m: Array
    rot: Array

    @property
    def heading_rad(self) -> float:
        return math.atan2(float(self.rot[1, 0]), float(self.rot[0, 0]))


@dataclass(frozen=True)
class TargetState:
    """The target frame as the law sees it: pose, velocity (NED) and body angular velocity."""

    pos_ned_m: Array
    rot: Array
    vel_ned_m_s: Array
    omega_rad_s: Array | float  # scalar yaw rate (n = 2) or body rates (3,) (n = 3)
