"""Configuration: defaults are the paper's; every error class names file, key, found and allowed."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml

from rmpf_link.cli import main as cli_main
from rmpf_link.config import Config, ConfigError, config_from_dict, load_config, to_dict
from rmpf_link.control.feasibility import FeasibilityWarning, check_config

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "config" / "default.yaml"


def write(tmp_path: Path, data: object, name: str = "c.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return p


def test_default_yaml_is_the_schema_defaults():
    assert to_dict(load_config(DEFAULT)) == to_dict(Config())


def test_defaults_are_the_papers():
    c = Config().controller
    assert np.array_equal(c.k_p_matrix(), np.diag([0.2, 0.2]))
    assert (c.k_eta, c.gamma_dot_d_m_s, c.rho_m_s, c.boundary_layer_m) == (4.0, 1.0, 0.2, 0.5)
    assert c.epsilon_m == (1.0, 0.0)
    assert Config().path.radius_m == 20.0 and Config().path.type == "circle"
    e = Config().estimator
    assert (e.meas_var_pos_m2, e.meas_var_heading_rad2, e.timeout_for("rmpf")) == (0.1, 1e-4, 10.0)  # unset: per feed
    assert (c.limits.speed_min_m_s, c.limits.speed_max_m_s, c.limits.yaw_rate_max_rad_s) == (0.0, 2.5, 0.6)
    k1, k2 = c.observer.translational()
    w_n = 3.36 / 20.0
    assert (k1, k2) == pytest.approx((2 * w_n, w_n**2))


@pytest.mark.parametrize(
    "data, key, words",
    [
        ({"controler": {}}, "controler", "unknown key"),
        ({"controller": {"kp": [1, 1]}}, "controller.kp", "unknown key"),
        ({"controller": {"observer": {"rise": 3}}}, "controller.observer.rise", "unknown key"),
        ({"controller": {"k_eta": "four"}}, "controller.k_eta", "expected a number"),
        ({"controller": {"law": "pid"}}, "controller.law", "one of 'nominal', 'fosm', 'fosm_do'"),
        ({"controller": {"k_eta": -1.0}}, "controller.k_eta", ">= 0"),
        ({"controller": {"rho_m_s": float("nan")}}, "controller.rho_m_s", "finite"),
        ({"controller": {"boundary_layer_m": 0}}, "controller.boundary_layer_m", "> 0"),
        ({"controller": {"k_p": [0.2, -0.1]}}, "controller.k_p", "positive-definite"),
        ({"controller": {"k_p": [[0.2, 1.0], [-1.0, -0.1]]}}, "controller.k_p", "positive-definite"),
        ({"controller": {"k_p": [0.2, 0.2, 0.2]}}, "controller.k_p", "2 diagonal values"),
        ({"controller": {"epsilon_m": [0.0, 1.0]}}, "controller.epsilon_m", "rank deficient"),
        ({"controller": {"epsilon_m": [0.0, 0.0, 0.0], "k_p": [1, 1, 1]}}, "controller.epsilon_m", "rank deficient"),
        ({"controller": {"limits": {"speed_min_m_s": 3.0}}}, "controller.limits.speed_min_m_s", "less than speed_max_m_s"),
        ({"controller": {"limits": {"yaw_rate_max_rad_s": 0.0}}}, "controller.limits.yaw_rate_max_rad_s", "> 0"),
        ({"controller": {"observer": {"translational_gains": [1.0, -1.0]}}}, "controller.observer.translational_gains", "> 0"),
        ({"path": {"type": "helix"}}, "path.type", "3D path needs a 3D controller"),
        ({"path": {"radius_m": -20}}, "path.radius_m", "> 0"),
        ({"daemon": {"auto_engage": "yes"}}, "daemon.auto_engage", "true or false"),
        ({"autopilot_link": {"source_system": 0}}, "autopilot_link.source_system", "1..255"),
        ({"estimator": {"timeout_s": 0}}, "estimator.timeout_s", "> 0"),
        ({"controller": 3}, "controller", "expected a mapping"),
    ],
)
def test_each_error_names_file_key_found_and_allowed(tmp_path, data, key, words):
    p = write(tmp_path, data)
    with pytest.raises(ConfigError) as info:
        load_config(p)
    err = info.value
    assert err.source == str(p)
    assert err.key == key
    msg = str(err)
    assert msg.startswith(f"{p}: {key}: found ")
    assert words in msg


def test_yaml_syntax_error_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_config(write(tmp_path, "controller: [unclosed\n"))
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="mapping of sections"):
        load_config(write(tmp_path, "- a\n- b\n"))


def test_3d_config_is_valid():
    cfg = config_from_dict(
        {
            "controller": {"epsilon_m": [1.0, 0.0, 0.0], "k_p": [0.2, 0.2, 0.2]},
            "path": {"type": "helix"},
            "autopilot_link": {"dialect": "ned_velocity"},  # 3D needs a NED-velocity setpoint (test_config_3d.py)
        }
    )
    assert cfg.controller.n == 3 and cfg.path.n == 3


def test_config_is_frozen():
    cfg = Config()
    with pytest.raises(Exception):
        cfg.controller.k_eta = 1.0  # type: ignore[misc]


def test_feasibility_warns_when_limits_cannot_hold_the_path():
    tight = config_from_dict({"controller": {"limits": {"speed_max_m_s": 1.2, "yaw_rate_max_rad_s": 0.05}}})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        reports = check_config(tight, "tight.yaml")
    assert {r.name for r in reports if r.cannot_hold} == {"speed_m_s", "yaw_rate_rad_s"}
    assert len([w for w in caught if issubclass(w.category, FeasibilityWarning)]) == 2
    assert "tight.yaml: controller.limits: the speed_m_s limit 1.2 cannot hold" in str(caught[0].message)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the paper's own config holds the path
        reports = check_config(Config())
    speed = reports[0]
    # steady demand: target 1 m/s + path 1 m/s + rotation (1/60) * 20 m + current 0.15 m/s
    assert speed.steady_demand == pytest.approx(1.0 + 1.0 + 20.0 / 60.0 + 0.15, rel=1e-3)
    assert speed.remark_bound > speed.steady_demand  # the Remark's bound is the conservative one


def test_check_config_cli(tmp_path, capsys):
    assert cli_main(["check-config", str(DEFAULT)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("ok: ") and out.count("\n") == 1
    bad = write(tmp_path, {"controller": {"k_p": [0.2, -0.1]}})
    assert cli_main(["check-config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "controller.k_p" in err
    with pytest.raises(SystemExit) as exc:
        cli_main(["check-config"])
    assert exc.value.code == 2


def test_boat_yaml_is_the_demo_configuration():
    from rmpf_link.cli.demo import DEMO_OVERRIDES

    assert to_dict(load_config(ROOT / "config" / "boat.yaml")) == to_dict(config_from_dict(DEMO_OVERRIDES))
