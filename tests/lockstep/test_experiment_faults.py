"""``rmpf-sim experiment faults`` (sim/experiments/faults.py): the four cases on the default boat, the JSON, the goals."""

from __future__ import annotations

import argparse
import json

import pytest

from rmpf_link.analysis.smoothness import FIGURES
from sim.experiments import faults as ef
from sim.experiments import command as experiments

ROW_KEYS = {"resumed", "resumed_after_s", "final_state", "states_seen", "rms_last_120s_m", "max_error_m"}


@pytest.fixture(scope="module")
def data() -> dict:
    return ef.experiment_faults(ef.DURATION_S, workers=1)


def test_every_case_has_the_issues_keys(data):
    assert list(data["results"]) == [c.name for c in ef.CASES]
    for name, row in data["results"].items():
        assert ROW_KEYS <= set(row), name
        assert row["states_seen"][0] in ("DISCONNECTED", "STANDBY") and "ENGAGED" in row["states_seen"]
    json.dumps(data)  # serialisable as it is


def test_gps_failsafe_resume_resumes_and_converges(data):
    r = data["results"]["gps_failsafe_resume"]
    assert r["resumed"] and data["passed"]["gps_failsafe_resume"]
    # GPS back at 170 s: fused at 171, cleared at 172, healthy 10 s, GUIDED at the next HEARTBEAT
    assert 12.0 <= r["resumed_after_s"] <= 15.0
    assert r["rms_last_120s_m"] <= ef.RESUME_RMS_GOAL_M and r["final_state"] == "ENGAGED"
    assert r["failsafe_resume"]["resumes"] == 1
    assert r["failsafe_resume"]["mode_requests"] == 1 and r["failsafe_resume"]["failsafes"] == 1


@pytest.mark.parametrize("name", ["gps_failsafe_default", "pilot_hold"])
def test_the_default_and_a_pilots_hold_never_resume(data, name):
    r = data["results"][name]
    assert not r["resumed"] and r["resumed_after_s"] is None and data["passed"][name]
    assert r["final_state"] == "STANDBY" and r["failsafe_resume"]["mode_requests"] == 0
    assert r["failsafe_resume"]["failsafes" if name == "gps_failsafe_default" else "pilot_mode_changes"] == 1
    assert r["rms_last_120s_m"] > 20.0  # left in HOLD, drifting with the current while the target goes on


def test_target_blackout_is_coasted_through(data):
    """Issue 25 item 2: 30 s without a target fix, the default estimator's prediction followed (COASTING from the
    10 s timeout, never TARGET_LOST), within 5 m of the true path throughout (measured 0.27 m)."""
    r = data["results"]["target_blackout_30s"]
    assert r["fault"] == {"kind": "target_blackout", "from_s": 150.0, "to_s": 180.0}
    assert data["passed"]["target_blackout_30s"]
    assert r["max_error_m"] <= 1.0 and "TARGET_LOST" not in r["states_seen"] and "COASTING" in r["states_seen"]
    assert not r["resumed"] and r["final_state"] == "ENGAGED" and r["rms_last_120s_m"] <= 0.5
    c = r["coasting"]
    assert c["coasts"] == 1 and c["held"] == 0
    assert 19.0 <= c["time_s"] <= 22.0  # the 30 s silence (between the fixes on either side) less the 10 s timeout
    assert 0.0 < c["max_pos_std_m"] <= 1.0


def test_every_case_reports_the_smoothness_of_what_it_sent(data):
    """Issue 24 item 6: the figures of rmpf_link.analysis.smoothness after 120 s, per case."""
    for name, r in data["results"].items():
        assert set(r["smoothness"]) == set(FIGURES), name
    s = data["results"]["target_blackout_30s"]["smoothness"]  # streamed throughout: the coast does not jerk the commands
    assert s["gamma_dot_negative_fraction"] <= 0.01 and s["speed_step_p99_m_s"] <= 0.15 and s["yaw_rate_step_p99_rad_s"] <= 0.1
    assert data["results"]["gps_failsafe_default"]["smoothness"]["progress_ratio"] is not None  # streamed 120-150 s


def test_cli_refuses_a_run_too_short_for_its_windows(capsys):
    p = argparse.ArgumentParser()
    experiments.add_arguments(p)
    assert experiments.run(p.parse_args(["faults", "--duration", "250"])) == 2
    assert "300 s settle time" in capsys.readouterr().err
