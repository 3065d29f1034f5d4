"""A team member's separation filter at the tick: (T-9)-(T-11) of :mod:`rmpf_link.control.separation` wired to its state.

:class:`TeamSeparation` holds what the filter keeps between ticks (the escape circle's parameters
for the vehicle's steering and law, its last pose and the motion low-passed from the poses) and
turns the neighbours' reports of :class:`~rmpf_link.guidance.team.TeamMember` into the braked
escape circles the barrier is held against (docs/team.md, "Separation"). No I/O; times passed in.
"""

from __future__ import annotations

import math

import numpy as np

from rmpf_link.config.team import TeamConfig
from rmpf_link.control import actuation, separation
from rmpf_link.control.actuation import ActuationParams
from rmpf_link.control.separation import Obstacle, SeparationParams
from rmpf_link.guidance.team import TeamMember
from rmpf_link.model.geometry import Array
from rmpf_link.model.poses import TargetState

MOTION_FILTER_S = 0.2  # the vehicle's velocity and yaw rate for the separation (T-9), low-passed over this


class TeamSeparation:
    """This member's escape circle (T-7), (T-8), its motion (T-9) and the barrier (T-11) on the command sent."""

    def __init__(self, team: TeamConfig, direction: str) -> None:
        self.team_cfg = team
        self.direction = direction  # the path's: the escape side of (T-7)
        self._params: tuple[tuple[ActuationParams, bool], SeparationParams] | None = None
        self._pose_prev: tuple[float, Array, float] | None = None  # (t, position, heading) of the last streamed tick
        self._moving: tuple[Array, float] = (np.zeros(2), 0.0)  # its velocity through the water and yaw rate (_motion)

    def params(self, p: ActuationParams, fully_actuated: bool) -> SeparationParams:
        """The escape circle and barrier (:mod:`rmpf_link.control.separation`) for the vehicle's steering and law."""
        key = (p, fully_actuated)
        if self._params is None or self._params[0] != key:
            team = self.team_cfg
            params = SeparationParams(
                p, separation.escape_side(self.direction), separation.escape_radius_m(p, fully_actuated),
                team.min_separation_m, team.separation_margin_m, team.separation_lag_s, fully_actuated,
            )  # fmt: skip
            self._params = (key, params)
        return self._params[1]

    def restart(self) -> None:
        """Entering a streaming state: the motion is estimated afresh from the next poses."""
        self._pose_prev, self._moving = None, (np.zeros(2), 0.0)

    def _motion(self, now_s: float, pos_ned_m: Array, heading_rad: float, d_hat_ned_m_s: Array) -> tuple[Array, float]:
        """The vehicle's velocity through the water (horizontal) and yaw rate now, from its last poses
        (low-passed over ``MOTION_FILTER_S``); zero until two poses are known."""
        prev = self._pose_prev
        self._pose_prev = (now_s, np.array(pos_ned_m[:2], dtype=float), heading_rad)
        if prev is None or now_s <= prev[0]:
            return self._moving
        dt = now_s - prev[0]
        vel = (self._pose_prev[1] - prev[1]) / dt - np.asarray(d_hat_ned_m_s[:2], dtype=float)
        turn = math.remainder(heading_rad - prev[2], 2.0 * math.pi) / dt
        f = 1.0 - math.exp(-dt / MOTION_FILTER_S)
        self._moving = (self._moving[0] + f * (vel - self._moving[0]), self._moving[1] + f * (turn - self._moving[1]))
        return self._moving

    def separate(
        self, now_s: float, member: TeamMember, p: SeparationParams, n: int, pos_ned_m: Array, psi: float,
        target: TargetState, d_hat: Array, setpoint: Array, command: Array,
    ) -> tuple[Array, Array] | None:  # fmt: skip
        """(T-11) on the command about to be sent, against every fresh neighbour's escape circle; returns the setpoint
        and the command the vehicle is made to follow when it acted, None when it did not.

        The law (8) in the plane: on (v, w), the setpoint's yaw rate rescheduled (rule 3); the fully actuated
        law (``p.fully_actuated``): on its horizontal velocity. The 3D law (8) is left to the yield (T-4) (docs/team.md).
        """
        vel, turn = self._motion(now_s, pos_ned_m, psi, d_hat)
        if n == 3 and not p.fully_actuated:
            return None
        obstacles = self._obstacles(now_s, member, target, p, pos_ned_m[:2] + separation.offset_ned_m(p.side, p.radius_m, psi))
        if p.fully_actuated:
            f = separation.filter_velocity(p, pos_ned_m, command[:n], vel, d_hat, obstacles)
            out = command.copy()
            out[:n] = f.command
            new_setpoint = new_command = out
        else:
            speed = float(vel @ np.array([math.cos(psi), math.sin(psi)]))
            f = separation.filter_planar(p, pos_ned_m, psi, (speed, turn), command, d_hat, obstacles)
            new_setpoint = new_command = f.command
            if p.actuation.needs_way_on:  # rule 3: the yaw-rate setpoint for the achieved rate
                new_setpoint = np.array([new_command[0], actuation.yaw_rate_setpoint(p.actuation, *map(float, new_command))])
        st = member.stats
        st.least_barrier_m = min(st.least_barrier_m, f.least_barrier_m)
        if not f.acted:
            return None
        st.separation_filter_ticks += 1
        return new_setpoint, new_command

    def _obstacles(self, now_s: float, member: TeamMember, target: TargetState, p: SeparationParams, own_centre_m: Array) -> list[Obstacle]:
        """Every fresh neighbour's braked escape circle (T-9) in NED, from its report in the target frame advanced to
        now: x = p_t + R_t x_t and x' = v_t + R_t (S(w_t) x_t + x_t') for a point, R_t (S(w_t) x_t + x_t') for the offset;
        the margin m_j of (T-10) for the report's age (docs/team.md, "Separation")."""
        rot = target.rot[:2, :2]
        w_t = float(np.asarray(target.omega_rad_s).reshape(-1)[-1])  # the target's yaw rate (level: about the vertical)
        due_s = member.report_due_s(now_s)
        out = []
        for nc in member.centres(now_s):
            c, q = np.array(nc.centre_m), np.array(nc.offset_m)
            centre = target.pos_ned_m[:2] + rot @ c
            vel = target.vel_ned_m_s[:2] + rot @ (w_t * np.array([-c[1], c[0]]) + np.array(nc.vel_m_s))
            offset = rot @ q
            rate = rot @ (w_t * np.array([-q[1], q[0]]) + np.array(nc.offset_rate_m_s))
            rho2 = float(offset @ offset)
            turn = float(offset[0] * rate[1] - offset[1] * rate[0]) / rho2 if rho2 > 0.0 else 0.0  # q' = w x q
            if nc.age_s > due_s:  # a report should have followed: it may have stopped since, in its escape
                centre, vel = separation.stale_centre(own_centre_m, centre - vel * (nc.age_s - due_s), centre, vel)
                turn = p.escape_rate_rad_s
            braked_centre, braked_offset = separation.braked(p.lag_s, centre, vel, offset, turn, p.escape_rate_rad_s)
            margin = 2.0 * self.team_cfg.event_threshold_m + 0.5 * separation.REPORT_ACCEL_M_S2 * nc.age_s**2
            out.append(Obstacle(braked_centre, braked_offset, margin, centre, offset))
        return out
