"""The flight-log record of a guidance tick: one JSON object per tick (docs/flight-log.md).

What the tick saw and did: state, the vehicle's status, the target estimate (with its position
uncertainty and, when coasting, how long it has coasted), the law's terms
(gamma and its rate, the errors, u before and after saturation, actuation, the sent setpoint,
the disturbance estimates, p_d) and the intake's counters. Finite numbers are rounded to 1e-6,
non-finite ones written as None (JSON has no NaN); nothing here reads a clock or does I/O.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rmpf_link.control.coordination import Coordination
from rmpf_link.control.frame3d import HeadingCommand, frame_angles
from rmpf_link.guidance.tick_io import TickResult, VehicleStatus


def tick_record(
    now_s: float,
    vehicle: VehicleStatus,
    r: TickResult,
    link: dict[str, int],
    heading_cmd: HeadingCommand | None = None,
    team: tuple[Coordination | None] | None = None,
) -> dict[str, Any]:
    """The flight-log record of a tick at ``now_s``: ``link`` is the target intake's counters at that tick.

    ``vehicle.heading_rad`` is the vehicle's own heading (ATTITUDE); ``law_frame`` the roll, pitch
    and heading of the body frame the law used (in 3D the daemon's upright frame, docs/3d.md);
    ``heading_cmd`` the 3D heading-rate command sent with the setpoint; ``team`` (a team member
    that streamed: a 1-tuple) the team coordination of the tick, None inside it when the member
    heard nobody and followed alone (docs/team.md).
    """
    est = r.estimate
    rec: dict[str, Any] = {
        "t": round(now_s, 6),
        "state": r.state.value,
        "armed": vehicle.armed,
        "guided": vehicle.guided,
        "hb_age_s": _num(vehicle.heartbeat_age_s),
        "pose_age_s": _num(vehicle.pose_age_s),
        "target": {"status": est.status, "age_s": _num(est.age_s)}
        if est.status == "uninitialised"
        else {
            "status": est.status,
            "age_s": _num(est.age_s),
            "pos_ned_m": _vec(est.pos_ned_m),
            "heading_rad": _num(est.heading_rad),
            "vel_ned_m_s": _vec(est.vel_ned_m_s),
            "yaw_rate_rad_s": _num(est.yaw_rate_rad_s),
            "cov_diag": _vec(np.diag(est.cov)) if est.cov.size else [],
            "pos_std_m": _num(est.pos_std_m) if est.cov.size else None,  # the prediction's position uncertainty
            "coasted_s": _num(est.coasted_s),  # coasting: so far; lost: before the hold (estimation/coasting.py)
        },
        "link": link,
    }
    if vehicle.pose is not None:
        pose = vehicle.pose
        heading = vehicle.heading_rad if vehicle.heading_rad is not None else pose.heading_rad
        rec["vehicle"] = {"pos_ned_m": _vec(pose.pos_ned_m), "heading_rad": _num(heading)}
        roll, pitch, psi = frame_angles(pose.rot) if pose.rot.shape == (3, 3) else (0.0, 0.0, pose.heading_rad)
        rec["law_frame"] = {"roll_rad": _num(roll), "pitch_rad": _num(pitch), "heading_rad": _num(psi)}
    if r.step is not None:
        s = r.step
        rec["mpf"] = {
            "gamma": _num(s.gamma),
            "gamma_dot": _num(s.gamma_dot),
            "g_err": _num(s.g_err),
            "eta": _num(s.eta),
            "e_v": _vec(s.e_v),
            "e_norm_m": _num(s.e_norm_m),
            "u_raw": _vec(s.u_raw),
            "u_sat": _vec(s.u_sat),
            "u_act": _vec(r.command) if r.command is not None else None,
            "u_sent": _vec(r.setpoint) if r.setpoint is not None else None,
            "actuation": r.actuation,
            "w_v": _vec(s.w_v),
            "d_hat_body": _vec(s.d_hat_body),
            "d_v_hat_ned_m_s": _vec(s.d_v_hat_ned_m_s),
            "d_w_hat_rad_s": _num(s.d_w_hat_rad_s),
            "p_d_ned_m": _vec(s.p_d_ned_m),
        }
    if heading_cmd is not None:
        rec["heading_cmd"] = {
            "reference_rad": _num(heading_cmd.reference_rad),
            "rate_rad_s": _num(heading_cmd.rate_rad_s),
            "holding": heading_cmd.holding,
        }
    if team is not None:
        c = team[0]
        rec["team"] = (
            {"alone": True}
            if c is None
            else {
                "alone": False,
                "nominal_m_s": _num(c.nominal_m_s),
                "correction_m_s": _num(c.correction_m_s),
                "yield": _num(c.yield_factor),
                "spacing_error_m": _num(c.spacing_error_m),
            }
        )
    if r.override:
        rec["override"] = r.override
    if r.transition is not None:
        rec["transition"] = {"from": r.transition.old.value, "to": r.transition.new.value, "reason": r.transition.reason}
    return rec


def _num(x: float) -> float | None:
    x = float(x)
    return round(x, 6) if x - x == 0.0 else None  # x - x is nan for nan and +-inf


def _vec(a: np.ndarray) -> list[float | None]:
    return [round(x, 6) if x - x == 0.0 else None for x in np.asarray(a, dtype=float).ravel().tolist()]
