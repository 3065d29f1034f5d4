"""Rotations, skew matrices and angle helpers (planar and 3D), NED conventions.

Planar: a heading ``psi`` (from north, positive clockwise seen from above, i.e. about
NED +z pointing down) gives ``R(psi) = [[cos, -sin], [sin, cos]]`` mapping body
(x forward, y starboard) to NED (north, east). ``S(w) = [[0, -w], [w, 0]]`` so that
``dR/dt = R S(w)`` with ``w = dpsi/dt``, as in the paper's (1).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

TWO_PI = 2.0 * math.pi


def wrap_angle_rad(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % TWO_PI - math.pi


def rot2(psi_rad: float) -> Array:
    """Rotation body -> NED for a planar heading ``psi_rad``."""
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    return np.array([[c, -s], [s, c]])


def skew2(w: float) -> Array:
    """Planar skew matrix S(w) = [[0, -w], [w, 0]] (S(w) p = w x p for p in the plane)."""
    return np.array([[0.0, -w], [w, 0.0]])


def skew3(w: Array) -> Array:
    """3D skew matrix S(w) with S(w) p = w x p."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def skew(w: Array | float, n: int) -> Array:
    """S(w) for dimension ``n`` (2: ``w`` scalar or shape (1,); 3: shape (3,))."""
    if n == 2:
        return skew2(float(np.asarray(w).reshape(-1)[0]))
    return skew3(np.asarray(w, dtype=float))


def rot3_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Array:
    """Body -> NED rotation from ZYX Euler angles (aerospace convention)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def euler_from_rot3(r: Array) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw) of a body -> NED rotation."""
    pitch = -math.asin(max(-1.0, min(1.0, float(r[2, 0]))))
    roll = math.atan2(float(r[2, 1]), float(r[2, 2]))
    yaw = math.atan2(float(r[1, 0]), float(r[0, 0]))
    return roll, pitch, yaw


def so3_exp(w: Array) -> Array:
    """Rodrigues' formula: exp(S(w)) for a rotation vector ``w``."""
    theta = float(np.linalg.norm(w))
    k = skew3(w)
    if theta < 1e-9:
        return np.eye(3) + k + 0.5 * (k @ k)
    return np.eye(3) + (math.sin(theta) / theta) * k + ((1.0 - math.cos(theta)) / theta**2) * (k @ k)


def orthonormalize(r: Array) -> Array:
    """Project a near-rotation matrix back onto SO(3) (SVD polar factor)."""
    u, _, vt = np.linalg.svd(r)
    out = u @ vt
    if np.linalg.det(out) < 0:
        u[:, -1] = -u[:, -1]
        out = u @ vt
    return out


def rot_z(heading_rad: float) -> Array:
    """Body -> NED rotation of a level body with the given heading (rotation about NED +z)."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
