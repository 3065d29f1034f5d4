"""3D configuration (docs/3d.md): what the upright frame needs, and the 3D feasibility report."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import pytest
import yaml

from rmpf_link.cli import main as cli_main
from rmpf_link.config import ConfigError, config_from_dict
from rmpf_link.control.feasibility import FeasibilityWarning, check_config

HELIX = {"type": "helix", "radius_m": 20.0, "climb_per_turn_m": -5.0, "depth_m": 5.0}
TILTED = {"type": "tilted_circle", "radius_m": 20.0, "tilt_rad": 0.3, "depth_m": 5.0}


def rov(path: dict, **controller: object) -> dict:
    return {
        "controller": {"epsilon_m": [1.0, 0.0, 0.0], "k_p": [0.2, 0.2, 0.2], **controller},
        "path": path,
        "autopilot_link": {"dialect": "ned_velocity"},
    }


def test_an_rov_configuration_loads_with_the_upright_frame_by_default():
    c = config_from_dict(rov(HELIX))
    assert c.controller.n == 3 and c.daemon.body_frame_3d == "upright"


@pytest.mark.parametrize("eps", [[1.0, 0.5, 0.0], [1.0, 0.0, -0.3], [-1.0, 0.0, 0.0], [2.0, 0.0, 0.1]])
def test_3d_refuses_a_controlled_point_off_the_body_x_axis(eps):
    with pytest.raises(ConfigError) as exc:
        config_from_dict(rov(HELIX, epsilon_m=eps))
    msg = str(exc.value)
    assert "controller.epsilon_m" in msg and "[e1, 0, 0]" in msg


def test_3d_refuses_the_body_frame_ardupilot_dialect_and_says_what_to_set():
    d = rov(TILTED)
    d["autopilot_link"] = {"dialect": "ardupilot"}
    with pytest.raises(ConfigError) as exc:
        config_from_dict(d)
    msg = str(exc.value)
    assert "autopilot_link.dialect" in msg and "ned_velocity" in msg and "px4" in msg


def test_the_rolling_integrated_frame_is_gone():
    d = rov(HELIX)
    d["daemon"] = {"body_frame_3d": "integrated"}
    with pytest.raises(ConfigError) as exc:
        config_from_dict(d)
    assert "daemon.body_frame_3d" in str(exc.value) and "upright" in str(exc.value)


def test_check_config_exits_2_naming_the_key(tmp_path: Path, capsys):
    d = rov(HELIX)
    d["autopilot_link"] = {"dialect": "ardupilot"}
    bad = tmp_path / "rov.yaml"
    bad.write_text(yaml.safe_dump(d))
    assert cli_main(["check-config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "autopilot_link.dialect" in err


@pytest.mark.parametrize("path", [HELIX, TILTED], ids=["helix", "tilted_circle"])
def test_3d_feasibility_gives_finite_meaningful_demands_and_no_false_warning(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", FeasibilityWarning)  # these paths fly (tests/lockstep/test_rov_3d.py)
        reports = {r.name: r for r in check_config(config_from_dict(rov(path)))}
    assert list(reports) == ["speed_m_s", "roll_rate_rad_s", "pitch_rate_rad_s", "yaw_rate_rad_s"]
    assert reports["roll_rate_rad_s"].steady_demand == 0.0  # the upright frame never asks for a roll rate
    for r in reports.values():
        assert math.isfinite(r.steady_demand) and r.steady_demand <= r.limit
    # a 20 m circle at 1 m/s turns at 0.05 rad/s; with the target moving and turning, a few times that
    assert 0.05 <= reports["yaw_rate_rad_s"].steady_demand < 0.6
    assert reports["pitch_rate_rad_s"].steady_demand > 0.0


def test_3d_feasibility_warns_when_a_demand_truly_exceeds_its_limit():
    # a 1 m helix at 1 m/s needs about 1 rad/s of turn: more than the 0.6 rad/s limit
    tight = rov({"type": "helix", "radius_m": 1.0, "climb_per_turn_m": -1.0, "depth_m": 5.0})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        reports = {r.name: r for r in check_config(config_from_dict(tight), "tight.yaml")}
    assert reports["yaw_rate_rad_s"].cannot_hold and math.isfinite(reports["yaw_rate_rad_s"].steady_demand)
    assert any("yaw_rate_rad_s limit" in str(w.message) for w in caught if issubclass(w.category, FeasibilityWarning))
