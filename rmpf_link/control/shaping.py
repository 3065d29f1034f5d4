"""Command shaping: what is sent changes by at most an acceleration times the tick (docs/actuation.md).

Applied to the setpoint after the law's saturation, the actuation rules and the engage ramp,
tick by tick: with u_(k-1) the last command sent and u* the one wanted now, ``dt`` apart,

    forward speed (planar, 3D law (8)):  v_k = v_(k-1) + sat_(a dt)(v* - v_(k-1))              (S-1)
    velocity (holonomic):               v_k = v_(k-1) + sat_(a dt)(||v* - v_(k-1)||) (v* - v_(k-1)) / ||.||
    yaw rate and body rates:            r_k = r_(k-1) + sat_(alpha dt)(r* - r_(k-1))          (S-2)

a = ``vehicle.shaping.accel_max_m_s2``, alpha = ``vehicle.shaping.yaw_accel_max_rad_s2`` (0: not
limited), each defaulting to the steering class's value of :data:`CLASS_DEFAULTS`. The
holonomic velocity is limited as a vector (its direction of change kept), so no component
is shaped more than the change needs. The first command after engaging, or after a tick that
sent nothing, goes out as it is (the engage ramp starts it from rest), and so does a stand-off.
The limits are for tracking: until the vehicle has converged they widen to a / (1 - s), with s
the unconverged fraction of (P-2) (:mod:`rmpf_link.control.progress`: 0 once the low-passed
||e_v|| is within 2 eps_w, 1 from 4 eps_w), so the law's own manoeuvres back to the path (a turn
behind, a pass) go out as they are asked.

Per-class defaults (well inside what the vehicles' own autopilots allow; chosen so that the
steps a 10 Hz daemon sends stay below the smoothness goals of issue 24, 0.15 m/s and
0.1 rad/s a tick, while the law's own command, which changes at ~0.1 m/s^2 and ~0.05 rad/s^2
on the paper's scenario once the target estimate is smooth, passes untouched):

* ``rudder`` 0.5 m/s^2, 0.5 rad/s^2: a hull's inertia (0 to 2.5 m/s in 5 s; the full turn rate
  of the rudder rules in 1.2 s);
* ``pivot`` 0.5 m/s^2, 1.0 rad/s^2: turning in place has yaw authority to spare;
* ``holonomic`` 1.0 m/s^2, 0.5 rad/s^2: a multirotor accelerates readily, but its nose carries the
  camera, which must turn smoothly.

Pure: times are arguments; the guidance keeps the last command sent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rmpf_link.config.motion import ShapingConfig
from rmpf_link.control.actuation import SteeringClass
from rmpf_link.model.geometry import Array

CLASS_DEFAULTS: dict[str, tuple[float, float]] = {  # steering class -> (m/s^2, rad/s^2)
    "rudder": (1.0, 0.8),
    "pivot": (1.0, 0.8),
    "holonomic": (1.0, 0.5),
}


@dataclass(frozen=True)
class ShapingParams:
    """The limits of (S-1), (S-2); 0: that channel is not limited."""

    accel_max_m_s2: float
    yaw_accel_max_rad_s2: float


def shaping_params(cfg: ShapingConfig, steering: SteeringClass) -> ShapingParams:
    """The configured limits, each unset one the class default of :data:`CLASS_DEFAULTS`."""
    accel, yaw_accel = CLASS_DEFAULTS[steering]
    return ShapingParams(
        accel if cfg.accel_max_m_s2 is None else cfg.accel_max_m_s2,
        yaw_accel if cfg.yaw_accel_max_rad_s2 is None else cfg.yaw_accel_max_rad_s2,
    )


def _step(wanted: float, last: float, limit: float) -> float:
    if limit <= 0.0:
        return wanted
    return last + min(max(wanted - last, -limit), limit)


def shape(
    p: ShapingParams, wanted: Array, last: Array | None, dt_s: float, velocity_channels: int = 1, release: float = 0.0
) -> Array:
    """The command to send: ``wanted`` moved from ``last`` by at most (S-1), (S-2) over ``dt_s``.

    ``velocity_channels``: how many leading channels are a velocity (1: a forward speed; n for a
    holonomic vehicle's NED velocity, limited as a vector); the rest are rates. ``release`` s in
    [0, 1] widens both limits to a / (1 - s) (s = 1: not limited), s of (P-2) in
    :mod:`rmpf_link.control.progress`: far from the path the law's manoeuvres go out as asked.
    ``last`` None or ``dt_s`` <= 0: ``wanted`` unchanged.
    """
    if last is None or dt_s <= 0.0 or release >= 1.0:
        return wanted
    k = velocity_channels
    widen = dt_s / (1.0 - release)
    a = p.accel_max_m_s2 * widen
    alpha = p.yaw_accel_max_rad_s2 * widen
    if k == 1:  # a forward speed: (S-1) on floats (||v* - v|| of one channel is sqrt of its square, as below)
        w, prev = np.asarray(wanted, dtype=float).tolist(), np.asarray(last, dtype=float).tolist()
        if a > 0.0:
            change = w[0] - prev[0]
            size = math.sqrt(change * change)
            if size > a:
                w[0] = prev[0] + change * (a / size)
        return np.array([w[0]] + [_step(x, y, alpha) for x, y in zip(w[1:], prev[1:])])
    out = np.array(wanted, dtype=float)
    if a > 0.0:
        change = out[:k] - last[:k]
        size = math.sqrt(float(change @ change))
        if size > a:
            out[:k] = last[:k] + change * (a / size)
    for i in range(k, out.shape[0]):
        out[i] = _step(float(out[i]), float(last[i]), alpha)
    return out
