"""Reference kinematics (1) for core tests: exact-enough integration of the paper's model.

p' = R_v [v_f, 0(, 0)] + d_v,  R_v' = R_v S(w + d_w); controls held over each step, sub-stepped.
"""

from __future__ import annotations

import math

import numpy as np

from rmpf_link.model.geometry import orthonormalize, rot2, so3_exp


def step_planar(pos, psi, u, d_v_ned, d_w, dt, substeps=10):
    """Advance (pos, psi) by dt under u = [v_f, w]; ``d_v_ned`` is a 2-vector or a function of heading."""
    h = dt / substeps
    pos = np.array(pos, dtype=float)
    for _ in range(substeps):
        r = u[1] + d_w
        mid = psi + 0.5 * r * h  # midpoint heading: exact to O(h^3) for a constant turn
        d = d_v_ned(mid) if callable(d_v_ned) else d_v_ned
        pos = pos + h * (u[0] * np.array([math.cos(mid), math.sin(mid)]) + d)
        psi = psi + r * h
    return pos, psi


def step_3d(pos, rot, u, d_v_ned, dt, substeps=10):
    """Advance (pos, R) by dt under u = [v_f, w_x, w_y, w_z] (body rates), constant d_v."""
    h = dt / substeps
    pos = np.array(pos, dtype=float)
    w = np.asarray(u[1:4], dtype=float)
    for _ in range(substeps):
        half = rot @ so3_exp(0.5 * h * w)
        pos = pos + h * (half[:, 0] * u[0] + d_v_ned)
        rot = rot @ so3_exp(h * w)
    return pos, orthonormalize(rot)


__all__ = ["rot2", "step_planar", "step_3d"]
