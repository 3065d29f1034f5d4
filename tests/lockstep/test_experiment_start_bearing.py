"""``rmpf-sim experiment start-bearing``: the default daemon converges from every bearing and distance."""

from __future__ import annotations

import json
import math

import pytest

from rmpf_link.analysis.smoothness import FIGURES
from rmpf_link.config import Config
from rmpf_link.config.sim import TargetSimConfig
from sim.cli import main as sim_main
from sim.experiments.start_bearing import CONVERGE_WITHIN_S, CONVERGED_BELOW_M, Start, experiment_start_bearing, start_config
from sim.trajectories import trajectory_from_config

BEARINGS_DEG = tuple(float(b) for b in range(0, 360, 45))
RESULT_KEYS = {"plant", "bearing_deg", "distance_m", "converge_s", "max_error_after_m", "rms_after_120s_m", "smoothness"}


@pytest.mark.parametrize("bearing_deg, distance_m", [(0.0, 30.0), (90.0, 60.0), (225.0, 30.0)])
def test_the_target_starts_at_the_bearing_and_distance_from_the_nose(bearing_deg, distance_m):
    cfg = start_config(Start("unicycle", bearing_deg, distance_m))
    default = Config()
    assert cfg.target_sim == TargetSimConfig(trajectory="loiter_exact")
    assert cfg.vehicle_sim.plant == "unicycle" and cfg.vehicle_sim.current_ned_m_s == default.vehicle_sim.current_ned_m_s
    target = trajectory_from_config(cfg.target_sim).at(0.0)
    assert target.pos_ned_m[:2] == pytest.approx((60.0, 0.0)) and target.heading_rad == pytest.approx(-math.pi / 2.0)
    dn, de = (t - v for t, v in zip(target.pos_ned_m[:2], cfg.vehicle_sim.initial_pos_ned_m))
    assert math.hypot(dn, de) == pytest.approx(distance_m)
    relative_deg = math.degrees(math.atan2(de, dn) - cfg.vehicle_sim.initial_heading_rad) % 360.0
    assert min(abs(relative_deg - bearing_deg), 360.0 - abs(relative_deg - bearing_deg)) < 1e-9


@pytest.mark.parametrize("plant", ["boat", "unicycle"])
def test_every_start_converges_within_120_s_and_stays_below_1_5_m(plant):
    data, _runs = experiment_start_bearing((plant,), BEARINGS_DEG, (30.0, 60.0), 150.0, workers=2)
    assert len(data["results"]) == 16
    late = [
        r
        for r in data["results"]
        if r["converge_s"] is None or r["converge_s"] > CONVERGE_WITHIN_S or r["max_error_after_m"] >= CONVERGED_BELOW_M
    ]
    assert late == [], f"{len(late)} of 16 starts do not converge within 120 s or leave 1.5 m after: {late}"
    assert data["all_pass"] and data["failing"] == []


@pytest.mark.parametrize("plant, bearing_deg, distance_m", [("boat", 45.0, 30.0), ("unicycle", 60.0, 30.0), ("unicycle", 75.0, 60.0)])
def test_the_fly_bys_converge_and_stay(plant, bearing_deg, distance_m):
    """Starts where p_d used to sweep past a vehicle still turning to follow it (1.55-2.46 m after converging):
    the approach rules (J-1), (J-2) of docs/actuation.md keep them below 1.5 m."""
    data, _runs = experiment_start_bearing((plant,), (bearing_deg,), (distance_m,), 150.0, workers=1)
    assert data["all_pass"], data["results"]


def test_cli_writes_the_json_schema_and_prints_the_table(tmp_path, capsys):
    out = tmp_path / "start.json"
    argv = ["experiment", "start-bearing", "--plants", "boat", "--bearings", "0", "--duration", "40", "--json", str(out)]
    assert sim_main(argv) == 0
    data = json.loads(out.read_text())
    assert data["duration_s"] == 40.0 and {"criteria", "all_pass", "failing", "wall_s"} <= set(data)
    assert [(r["plant"], r["bearing_deg"], r["distance_m"]) for r in data["results"]] == [("boat", 0.0, 30.0), ("boat", 0.0, 60.0)]
    for r in data["results"]:
        assert set(r) == RESULT_KEYS
        assert r["converge_s"] is not None and 0.0 < r["converge_s"] < 40.0  # dead ahead: converges
        assert r["max_error_after_m"] < CONVERGED_BELOW_M
        assert r["rms_after_120s_m"] is None  # the run ends before 120 s
        assert set(r["smoothness"]) == set(FIGURES) and all(v is None for v in r["smoothness"].values())  # ... as do its figures
    assert "boat" in capsys.readouterr().out


@pytest.mark.parametrize(
    "flags", [["--plants", "ship"], ["--bearings", "north"], ["--distances", "0"], ["--distances", "30,-1"]]
)
def test_bad_grid_flags_exit_2(flags):
    with pytest.raises(SystemExit) as e:
        sim_main(["experiment", "start-bearing", *flags])
    assert e.value.code == 2


def test_a_non_positive_duration_exits_2(capsys):
    assert sim_main(["experiment", "start-bearing", "--duration", "0"]) == 2
    assert "--duration" in capsys.readouterr().err
