"""The daemon, with its defaults, flies each of the bundled SITL's newer vehicles (lockstep, the paper's noisy 1 Hz target).

The Ackermann rover (a car-like ArduPilot Rover), ArduPilot Copter and the PX4 quadrotor on the
thrust-and-drag multicopter plant; and why PX4 is sent a position with its velocity.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rmpf_link.config import config_from_dict
from rmpf_link.guidance.engine import DaemonEngine
from rmpf_link.mavlink.setpoints import TYPE_MASK_POS_VEL_YAWRATE, TYPE_MASK_VEL_Z_YAWRATE
from sim.experiments.three_d import PATHS, case_config
from sim.worlds.lockstep import World

MULTICOPTER = {"plant": "multicopter", "initial_pos_ned_m": [100.0, -30.0, -10.0], "current_ned_m_s": [0.0, 0.0, 0.0]}
SCORE_AFTER_S = 120.0


class VelocityOnlyPx4(DaemonEngine):
    """The daemon as it was: PX4 sent the velocity and the z position only (type_mask 1475), x and y ignored."""

    def _setpoint(self, u, vehicle, now_s):
        m = super()._setpoint(u, vehicle, now_s)
        m.type_mask |= 0x003
        return m


def fly(vehicle_sim: dict, duration_s: float, engine=None) -> tuple[World, dict]:
    """Run the world; after ``SCORE_AFTER_S``: the RMS of the true MPF error, the heights, the worst turn beyond
    |v| / R_min, and the mean ratio of the ground velocity along the velocity asked to the speed asked."""
    w = World(config_from_dict({"vehicle_sim": vehicle_sim}), codec=False, record=True, engine_factory=engine)
    errors, heights, along, turn_excess = [], [], [], 0.0
    r_min = w.cfg.vehicle_sim.ackermann_min_turn_radius_m
    t = 0.0
    while t < duration_s:
        t += 0.1
        w.run_until(t)
        tr = w.vehicle.truth()
        turn_excess = max(turn_excess, abs(tr.yaw_rate_rad_s) - abs(tr.speed_m_s) / r_min)
        if t >= SCORE_AFTER_S and w.state == "ENGAGED":
            errors.append(w.true_mpf_error_m())
            heights.append(-tr.pos_ned_m[2])
            sp = w.vehicle.autopilot.last_setpoint or {}
            asked = np.array([sp.get("vel_n_m_s", 0.0), sp.get("vel_e_m_s", 0.0)])
            if asked @ asked > 0.8**2:  # the velocity the autopilot read, NED
                along.append(float(np.array(tr.vel_ned_m_s[:2]) @ asked / (asked @ asked)))
    e = np.array(errors)
    return w, {
        "rms_m": float(np.sqrt(np.mean(e * e))), "n": e.size, "heights": heights, "turn_excess": turn_excess,
        "speed_ratio": float(np.mean(along)) if along else math.nan,
    }  # fmt: skip


def test_ackermann_rover_is_a_rudder_vehicle_it_never_turns_at_rest_and_it_converges():
    w, r = fly({"plant": "ackermann", "initial_pos_ned_m": [90.0, 0.0]}, 300.0)  # the target starts behind it
    summary = w.engine.summary(w.t_s)["steering"]
    assert summary["class"] == "rudder" and "ground rover" in summary["reason"] and "SERVO1_FUNCTION 26" in summary["reason"]
    assert r["turn_excess"] <= 1e-9  # |r| <= |v| / R_min all along: no turn without way on
    assert r["n"] > 1500 and r["rms_m"] < 0.6 and w.engine.guidance.mpf_error_summary()["rms_last_60s"] < 0.6


def test_ardupilot_copter_is_holonomic_holds_its_height_and_converges():
    w, r = fly({**MULTICOPTER, "dialect": "ardupilot"}, 300.0)
    assert w.engine.guidance.steering == "holonomic" and w.vehicle.autopilot.mode_name == "GUIDED"
    sp = w.vehicle.autopilot.last_setpoint
    assert sp is not None and sp["kind"] == "velocity" and sp["frame"] == 8 and sp["type_mask"] == 1479
    assert max(abs(h - 10.0) for h in r["heights"]) < 0.1
    assert r["n"] > 1500 and w.engine.guidance.mpf_error_summary()["rms_last_60s"] < 0.6


def test_px4_velocity_only_lags_the_position_reference_matches_ardupilot():
    """Item 5: PX4 offboard corrects no horizontal position on a velocity setpoint (mask 1475), so drag
    makes the copter fly slower than asked; with the integrated reference (1472) it tracks as ArduPilot does."""
    old_w, old = fly({**MULTICOPTER, "dialect": "px4"}, 300.0, engine=lambda c: VelocityOnlyPx4(c, auto_engage=True))
    new_w, new = fly({**MULTICOPTER, "dialect": "px4"}, 300.0)
    _, ardu = fly({**MULTICOPTER, "dialect": "ardupilot"}, 300.0)
    assert old_w.vehicle.autopilot.last_setpoint["type_mask"] == TYPE_MASK_VEL_Z_YAWRATE
    assert new_w.vehicle.autopilot.last_setpoint["type_mask"] == TYPE_MASK_POS_VEL_YAWRATE
    assert old["speed_ratio"] < 0.965  # it flies slower than asked (0.94 with law (8), 0.95 with the velocity law) ...
    assert new["speed_ratio"] == pytest.approx(1.0, abs=0.01)  # ... not with the position
    assert ardu["speed_ratio"] > 0.965  # ArduCopter: its input shaping's lag only (0.98 with law (8), 1.00)
    assert old["rms_m"] > 1.1 * new["rms_m"]  # 0.66 against 0.42 m with law (8), 0.57 against 0.44 with the velocity law
    assert new["rms_m"] == pytest.approx(ardu["rms_m"], abs=0.05)
    assert max(abs(h - 10.0) for h in new["heights"]) < 0.1


def test_px4_multicopter_in_3d_is_sent_the_integral_of_its_velocity_on_every_axis():
    """The issue-16 helix flown by a PX4 quadrotor (instead of the ROV): x, y and z all come from the reference."""
    cfg = case_config(PATHS["helix"])
    cfg = dataclasses.replace(
        cfg,
        vehicle_sim=dataclasses.replace(cfg.vehicle_sim, plant="multicopter", dialect="px4", tau_yaw_rate_s=0.2),
        autopilot_link=dataclasses.replace(cfg.autopilot_link, dialect="px4"),
    )
    w = World(cfg, codec=False)
    w.run_until(400.0)
    sp = w.vehicle.autopilot.last_setpoint
    assert w.state == "ENGAGED" and sp is not None and sp["type_mask"] == TYPE_MASK_POS_VEL_YAWRATE
    assert math.dist((sp["north_m"], sp["east_m"], sp["down_m"]), w.vehicle.truth().pos_ned_m) < 1.0
    assert w.engine.guidance.mpf_error_summary()["rms_last_60s"] < 0.6
