"""3D on an ArduSub-like ROV (SITL ``ned3d``, ``ned_velocity``), docs/3d.md: flown by its velocity, nose where it goes.

Scored against the *true* target by ``rmpf-sim experiment 3d`` (:mod:`sim.experiments.three_d`): a
helix and a tilted circle about a target moving at 0.4 m/s, a 0.14 m/s current, 600 s. The ROV
is holonomic, so the default daemon flies it by its NED velocity (the fully actuated law);
``vehicle.holonomic.law: unicycle`` flies the law (8) on the upright frame, checked here too.
"""

from __future__ import annotations

import json
import math

import pytest

from rmpf_link.model.geometry import wrap_angle_rad
from sim.cli import main as sim_main
from sim.experiments.three_d import PATHS, case_config, run_case
from sim.worlds.lockstep import World


@pytest.fixture(scope="module")
def experiment(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("exp3d") / "3d.json"
    assert sim_main(["experiment", "3d", "--json", str(out)]) == 0
    return json.loads(out.read_text())


@pytest.mark.parametrize("case", ["helix", "tilted_circle"])
def test_the_rov_follows_by_its_velocity_and_points_where_it_goes(experiment, case):
    r = experiment["results"][case]
    assert (r["duration_s"], r["target_speed_m_s"], r["current_m_s"]) == (600.0, 0.4, 0.14)
    assert r["settle_s"] < r["duration_s"] and r["final_state"] == "ENGAGED" and r["law"] == "velocity"
    assert r["rms_error_m"] <= 0.5  # 0.487 m: the depth estimate's noise, which the law (8) low-passes (0.431 m, docs/3d.md)
    assert r["max_abs_roll_deg"] <= 5.0 and r["max_abs_pitch_deg"] <= 5.0  # the vehicle's own attitude: level
    assert r["heading_minus_course_deg_rms"] <= 20.0
    assert r["heading_within_20deg_fraction"] >= 0.95
    assert r["course_samples"] > 1000  # the heading was scored over most of the run
    s = r["smoothness"]
    assert s["gamma_dot_negative_fraction"] <= 0.01 and s["yaw_rate_step_p99_rad_s"] <= 0.1 and s["speed_step_p99_m_s"] <= 0.15


def test_the_law_8_on_the_upright_frame_still_flies_it():
    r = run_case("tilted_circle", law="unicycle")
    assert r["law"] == "unicycle" and r["final_state"] == "ENGAGED"
    assert r["rms_error_m"] <= 0.5 and r["max_abs_roll_deg"] <= 5.0
    assert r["heading_minus_course_deg_rms"] <= 20.0 and r["heading_within_20deg_fraction"] >= 0.95
    assert 1.0 < r["max_abs_pitch_deg"] < 75.0  # the frame does pitch (depth is not lost), boundedly


def test_the_experiment_reports_both_cases(experiment):
    assert set(experiment["results"]) == {"helix", "tilted_circle"} and isinstance(experiment["passed"], bool)


@pytest.mark.parametrize("law", ["velocity", "unicycle"])
def test_the_log_has_the_vehicles_heading_the_law_frame_and_the_heading_command(law):
    w = World(case_config(PATHS["helix"], law), record=True)
    w.run_until(120.0)
    assert w.state == "ENGAGED"
    truth = {round(t, 6): psi for t, _, psi in w.log.truth}
    streamed = [r for r in w.log.ticks if r.get("mpf")]
    assert len(streamed) > 1000
    worst_heading_gap = 0.0
    for rec in streamed:
        psi_true = truth[rec["t"]]
        # ATTITUDE arrives at 10 Hz: the logged heading is the plant's, at most one report old
        worst_heading_gap = max(worst_heading_gap, abs(wrap_angle_rad(rec["vehicle"]["heading_rad"] - psi_true)))
        assert rec["law_frame"]["roll_rad"] == 0.0
        cmd = rec["heading_cmd"]
        assert abs(cmd["rate_rad_s"]) <= w.cfg.controller.limits.yaw_rate_max_rad_s + 1e-9
    assert worst_heading_gap < 0.1
    # the setpoint is a LOCAL_NED velocity with the heading command's rate, not the frame's w_z
    sp = w.vehicle.autopilot.last_setpoint
    assert sp is not None and sp["frame"] == 1
    last = streamed[-1]
    assert sp["yaw_rate_rad_s"] == pytest.approx(last["heading_cmd"]["rate_rad_s"], abs=1e-6)
    u = last["mpf"]["u_sent"]
    speed = math.hypot(*u[:3]) if law == "velocity" else u[0]  # [v_N, v_E, v_D, r], or the law (8)'s [v_f, w_x, w_y, w_z]
    assert math.hypot(sp["vel_n_m_s"], sp["vel_e_m_s"], sp["vel_d_m_s"]) == pytest.approx(speed, abs=1e-5)


def test_the_daemon_tells_the_operator_about_ardusubs_pilot_input_failsafe():
    """FS_PILOT_INPUT 2 (ArduSub's default): the SITL disarms 3 s after arming; the daemon said why beforehand."""
    import dataclasses

    cfg = case_config(PATHS["helix"])
    cfg = dataclasses.replace(cfg, vehicle_sim=dataclasses.replace(cfg.vehicle_sim, fs_pilot_input=2))
    w = World(cfg, record=True)
    w.run_until(40.0)
    assert w.engine.pilot_input_failsafe == "disarm"
    assert w.engine.summary(40.0)["pilot_input_failsafe"] == "disarm"
    warned = [t for t, sev, text in w.log.sent_statustexts if "FS_PILOT_INPUT 2" in text]
    assert warned and any("joystick" in line for _, line in w.log.events)
    lost = [t for t, text in w.log.statustexts if text == "Lost manual control"]
    assert lost and warned[0] < lost[0]
    assert not w.vehicle.autopilot.armed
    # with the failsafe off (the experiment's setting) it says so and stays engaged
    w = World(case_config(PATHS["helix"]))
    w.run_until(40.0)
    assert w.engine.pilot_input_failsafe == "off" and w.state == "ENGAGED"
