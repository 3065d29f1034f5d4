"""``rmpf-sim experiment``: the paper's JSON schema, the qualitative result, and the other experiments run."""

from __future__ import annotations

import json

import pytest

from rmpf_link.analysis.smoothness import FIGURES
from sim.cli import main as sim_main
from sim.worlds.scenario import Scenario, run


def test_paper_json_schema_and_qualitative_result(tmp_path, capsys):
    out = tmp_path / "paper.json"
    assert sim_main(["experiment", "paper", "--seeds", "1", "--duration", "600", "--json", str(out), "--jobs", "2"]) == 0
    data = json.loads(out.read_text())
    assert (data["scenario"], data["seeds"], data["duration_s"], data["settle_s"]) == ("paper", 1, 600.0, 300.0)
    assert data["plant"] == "unicycle"
    assert data["improved_estimator"] == "ct_ekf"
    keys = {f"{c}/{e}" for c in ("nominal", "fosm", "fosm_do") for e in ("paper", "improved")}
    assert set(data["results"]) == keys
    for m in data["results"].values():
        assert set(m) == {"rms_error_m", "max_error_m", "chattering_v", "chattering_r", "smoothness"}
        assert set(m["smoothness"]) == set(FIGURES) and all(v is not None for v in m["smoothness"].values())
    r = {k: v["rms_error_m"] for k, v in data["results"].items()}
    for est in ("paper", "improved"):
        assert r[f"nominal/{est}"] > r[f"fosm/{est}"] > r[f"fosm_do/{est}"]  # the paper's result
    assert r["fosm_do/improved"] < r["fosm_do/paper"]
    assert "nominal/paper" in capsys.readouterr().out  # the table


def test_paper_on_the_lauv(tmp_path, capsys):
    """DUNE's LAUV (1.8 m/s, no turn without way on), its limits and gamma_dot_d 0.5 m/s: tracked with the actuation rules."""
    out = tmp_path / "lauv.json"
    argv = ["experiment", "paper", "--plant", "lauv", "--seeds", "1", "--duration", "400", "--json", str(out), "--jobs", "2"]
    assert sim_main(argv) == 0
    data = json.loads(out.read_text())
    assert (data["scenario"], data["plant"], data["gamma_dot_d_m_s"]) == ("paper", "lauv", 0.5)
    keys = {f"{c}/{e}" for c in ("nominal", "fosm", "fosm_do") for e in ("paper", "improved")}
    assert set(data["results"]) == set(data["law_as_written"]) == keys
    r = {k: v["rms_error_m"] for k, v in data["results"].items()}
    assert max(r.values()) < 1.5 and r["fosm_do/improved"] < r["nominal/improved"]
    assert min(v["rms_error_m"] for v in data["law_as_written"].values()) > 50.0  # the law as written stalls it
    assert "(lauv)" in capsys.readouterr().out


def test_the_plant_is_the_paper_experiment_s_option(capsys):
    assert sim_main(["experiment", "loss", "--plant", "lauv"]) == 2
    assert "paper only" in capsys.readouterr().err


def test_bad_usage_exits_2(capsys):
    assert sim_main(["experiment", "paper", "--duration", "300"]) == 2  # not longer than the settle time
    assert sim_main(["experiment", "paper", "--seeds", "0"]) == 2
    with pytest.raises(SystemExit) as e:
        sim_main(["experiment", "nope"])
    assert e.value.code == 2


def test_scenario_rejects_a_duration_within_the_settle_time():
    with pytest.raises(ValueError):
        run("fosm_do", "paper", 0, Scenario(duration_s=300.0))


@pytest.mark.parametrize("name, duration", [("current", "320"), ("outage", "800"), ("loss", "320")])
def test_other_experiments_write_json_and_png(tmp_path, name, duration):
    js, figs = tmp_path / f"{name}.json", tmp_path / "figs"
    assert sim_main(["experiment", name, "--seeds", "1", "--duration", duration, "--json", str(js), "--out", str(figs)]) == 0
    data = json.loads(js.read_text())
    assert data["scenario"] == name and data["results"]
    assert list(figs.glob("*.png"))
    if name == "outage":
        for law in ("nominal", "fosm", "fosm_do"):
            assert data["results"][law]["reconvergence_s"] is not None
