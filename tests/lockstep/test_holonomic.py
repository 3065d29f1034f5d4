"""Holonomic vehicles flown by their velocity, in lockstep with the bundled SITL (issue 24, item 4), and the start-up report.

The multicopters (PX4, ArduPilot Copter) and the ArduSub-like ROV of ``rmpf-sim experiment
smoothness`` (:func:`sim.experiments.smoothness.plant_config`), each with the default daemon.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sim.experiments.three_d import true_error_m
from sim.experiments.smoothness import ROV_INFEASIBLE_GAMMA_DOT_D_M_S, plant_config
from sim.worlds.lockstep import World

DURATION_S = 240.0


def setpoints(w: World) -> list[mav.MAVLink_set_position_target_local_ned_message]:
    out = w.last_output
    assert out is not None
    return [m for m in out.messages if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]


def fly(plant: str) -> tuple[World, list[float], list[float], list]:
    """Fly ``plant`` for DURATION_S: the true errors and gamma_dot after 120 s (converged), the setpoints."""
    w = World(plant_config(plant), codec=False)
    errors, rates, sent = [], [], []
    for k in range(1, int(DURATION_S * 10) + 1):
        w.run_until(k * 0.1)
        r = w.last_output.result if w.last_output is not None else None
        if r is None or r.step is None:
            continue
        sent.extend((r.setpoint.copy(), m) for m in setpoints(w))
        if k * 0.1 >= 120.0:
            errors.append(true_error_m(w, r.step))
            rates.append(r.step.gamma_dot)
    return w, errors, rates, sent


@pytest.mark.parametrize("plant, frame", [("px4_copter", mav.MAV_FRAME_LOCAL_NED), ("ardupilot_copter", mav.MAV_FRAME_BODY_NED)])
def test_a_multicopter_gets_its_velocity_and_converges(plant, frame):
    w, errors, rates, sent = fly(plant)
    g = w.engine.guidance
    assert g.steering == "holonomic" and g.fully_actuated and w.state == "ENGAGED"
    assert math.sqrt(np.mean(np.square(errors))) < 0.6 and max(errors) < 1.5
    assert min(rates) >= 0.0  # converged: never backwards (P-2)
    lateral = 0.0
    for u, m in sent:
        assert m.coordinate_frame == frame
        vel = np.array([m.vx, m.vy])
        if frame == mav.MAV_FRAME_LOCAL_NED:
            assert vel == pytest.approx(u[:2], abs=1e-6)  # the NED velocity of the fully actuated law itself
        else:
            assert np.linalg.norm(vel) == pytest.approx(np.linalg.norm(u[:2]), abs=1e-6)  # the same, in the body frame
            lateral = max(lateral, abs(m.vy))
        assert m.yaw_rate == pytest.approx(u[2], abs=1e-6)  # the heading command
    if frame == mav.MAV_FRAME_BODY_NED:
        assert lateral > 0.05  # the velocity is not only along the nose: it moves sideways when it should
    # the height it was handed over at is held
    assert abs(w.vehicle.truth().pos_ned_m[2] + 10.0) < 0.5


def test_the_rov_is_flown_by_its_3d_velocity_and_converges():
    w, errors, rates, sent = fly("rov")
    g = w.engine.guidance
    assert g.n == 3 and g.fully_actuated and w.state == "ENGAGED"
    assert math.sqrt(np.mean(np.square(errors))) < 0.7
    vz = [m.vz for _, m in sent]
    assert all(m.coordinate_frame == mav.MAV_FRAME_LOCAL_NED for _, m in sent) and max(map(abs, vz)) > 0.05
    assert all(np.linalg.norm([m.vx, m.vy, m.vz]) <= g.params.u_max[0] + 1e-9 for _, m in sent)
    assert min(rates) >= 0.0
    summary = w.engine.summary(DURATION_S)
    assert summary["law"]["fully_actuated"] is True and summary["law"]["heading"] == "travel"
    figures = summary["smoothness"]
    assert set(figures) == {"yaw_rate_sign_flips_per_s", "yaw_rate_step_p99_rad_s", "speed_step_p99_m_s",
                            "gamma_dot_negative_fraction", "progress_ratio"}  # fmt: skip
    # summary.json's window opens 60 s into the engagement, the arrival's last seconds included
    assert figures["gamma_dot_negative_fraction"] <= 0.01 and figures["progress_ratio"] >= 0.9
    assert figures["speed_step_p99_m_s"] <= 0.15 and figures["yaw_rate_step_p99_rad_s"] <= 0.1


@pytest.mark.parametrize("lower", [False, True])
def test_the_infeasible_rov_says_so_at_start_up(lower):
    """The issue's ROV (gamma_dot_d 0.25 m/s, 1 m/s limit): a warning in the log, to the operator, in summary.json."""
    w = World(plant_config("rov", ROV_INFEASIBLE_GAMMA_DOT_D_M_S, lower=lower), codec=False, record=True)
    w.run_until(30.0)
    first_lines = [text for t, text in w.log.events if t <= 0.1 + 1e-9]
    assert any(text.startswith("warning: controller.limits: the speed_m_s limit 1 cannot hold") for text in first_lines)
    told = [(sev, text) for _, sev, text in w.log.sent_statustexts if text.startswith("RMPF controller.limits")]
    assert len(told) == 1 and told[0][0] == mav.MAV_SEVERITY_WARNING
    p = w.engine.summary(30.0)["progress"]
    assert "speed_m_s" in p["cannot_hold"] and p["lowered"] is lower
    g = w.engine.guidance
    if lower:
        assert g.params.gamma_dot_d_m_s == pytest.approx(p["feasible_gamma_dot_d_m_s"]) and g.params.gamma_dot_d_m_s < 0.25
        assert any(text.startswith("RMPF gamma_dot_d lowered from 0.25") for _, _, text in w.log.sent_statustexts)
    else:
        assert g.params.gamma_dot_d_m_s == 0.25


def test_a_feasible_configuration_says_nothing_to_the_operator():
    w = World(plant_config("boat"), codec=False, record=True)
    w.run_until(20.0)
    assert not [text for _, _, text in w.log.sent_statustexts if "controller.limits" in text or "gamma_dot_d" in text]
    assert any("never runs backwards once converged" in text for _, text in w.log.events)  # logged, not told
