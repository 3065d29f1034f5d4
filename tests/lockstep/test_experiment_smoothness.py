"""``rmpf-sim experiment smoothness`` (sim/experiments/smoothness.py): every plant, the JSON, the infeasible ROV.

The whole experiment (600 s a plant, scored from 120 s; ~80 s on two shared cores). Every goal of issue 24 is
asserted on every plant with the defaults: what the shaping and the steady-progress rule guarantee by construction
(gamma_dot never backwards, the command steps, progress near gamma_dot_d) and what depends on the target estimate
(the RMS error and the yaw rate's sign flips: the default CT-EKF's estimate, blended across fixes, barely steps; the
ROV's depth comes from the depth filter, estimator.process_var_depth). The paper filter's figures are in docs/paper.md.
"""

from __future__ import annotations

import json

import pytest

from sim.cli import main as sim_main
from sim.experiments.smoothness import GOALS, PLANTS


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("smooth") / "smoothness.json"
    assert sim_main(["experiment", "smoothness", "--jobs", "2", "--json", str(out)]) == 0
    return json.loads(out.read_text())


EXPECTED_STEERING = {"boat": "rudder", "skid_rover": "pivot", "ackermann_rover": "rudder",
                     "px4_copter": "holonomic", "ardupilot_copter": "holonomic", "rov": "holonomic"}  # fmt: skip


def test_every_plant_runs_with_its_steering_and_law(data):
    assert set(data["results"]) == set(PLANTS) and data["score_from_s"] == 120.0 and data["estimator"] == "ct_ekf"
    for plant, r in data["results"].items():
        assert set(GOALS) <= set(r)
        assert r["steering"] == EXPECTED_STEERING[plant] and r["fully_actuated"] is (EXPECTED_STEERING[plant] == "holonomic")
        assert r["final_state"] == "ENGAGED" and r["rms_error_m"] < 0.6
    assert data["wall_s"] < 300.0  # under 5 minutes


@pytest.mark.parametrize("plant", PLANTS)
def test_every_goal_holds_on_every_plant(data, plant):
    """Issue 24's Done-when, with the defaults: every figure of every plant within its goal."""
    r = data["results"][plant]
    assert r["rms_error_m"] <= GOALS["rms_error_m"][1]
    assert r["gamma_dot_negative_fraction"] <= GOALS["gamma_dot_negative_fraction"][1]
    assert r["progress_ratio"] >= GOALS["progress_ratio"][1]
    assert r["yaw_rate_sign_flips_per_s"] <= GOALS["yaw_rate_sign_flips_per_s"][1]
    assert r["yaw_rate_step_p99_rad_s"] <= GOALS["yaw_rate_step_p99_rad_s"][1]
    assert r["speed_step_p99_m_s"] <= GOALS["speed_step_p99_m_s"][1]
    assert data["passed"][plant] is True


def test_the_infeasible_rov_warns_and_the_lowered_one_progresses(data):
    inf = data["rov_infeasible"]
    assert inf["warned_at_start_up"] is True and inf["as_configured"]["gamma_dot_d_m_s"] == 0.25
    low = inf["lowered"]
    assert low["gamma_dot_d_m_s"] < 0.25 and low["progress"]["lowered"] is True
    assert inf["lowered_progress_ok"] is True and low["progress_ratio"] >= 0.95


def test_the_default_ct_ekf_barely_steps(data):
    for plant in ("boat", "px4_copter"):  # the CT-EKF's estimate barely steps: no flips, steps far inside the goals
        r = data["results"][plant]
        assert r["yaw_rate_sign_flips_per_s"] <= 0.2 and r["yaw_rate_step_p99_rad_s"] <= 0.05 and r["rms_error_m"] < 0.35


def test_the_estimator_can_be_chosen_for_every_run(tmp_path):
    """``--estimator paper``: the paper's filter on every plant (shortened)."""
    out = tmp_path / "paper.json"
    assert sim_main(["experiment", "smoothness", "--estimator", "paper", "--duration", "200", "--jobs", "2", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["estimator"] == "paper" and d["duration_s"] == 200.0
    for r in d["results"].values():
        assert r["final_state"] == "ENGAGED" and r["rms_error_m"] < 0.6
