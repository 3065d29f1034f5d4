"""``rmpf-link demo`` end to end (short runs), directly and through ``rmpf-link router``."""

from __future__ import annotations

import json

import pytest

from tests.helpers.procs import Proc, processes_naming



@pytest.mark.parametrize("via_router", [False, True], ids=["peer", "via-router"])
def test_demo_engages_scores_and_leaves_nothing_running(tmp_path, via_router):
    out = tmp_path / "demo"
    args = ["-m", "rmpf_link.cli", "demo", "--duration", "35", "--out", str(out)]
    if via_router:
        args.append("--via-router")
    else:
        args.append("--no-plots")
    p = Proc(args)
    rc = p.p.wait(timeout=180)
    assert rc == 0, (p.lines, p.err)
    demo = json.loads((out / "demo.json").read_text())
    assert demo["engaged"] is True and demo["settle_s"] == 60.0
    assert set(demo["true_mpf_error_m"]) == {"rms_after_settle", "max_after_settle"}
    assert (out / "daemon" / "summary.json").exists() and (out / "daemon" / "flight.jsonl").exists()
    assert (out / "vehicle_truth.jsonl").stat().st_size > 0 and (out / "target_truth.jsonl").stat().st_size > 0
    assert any(line.startswith("t=") and "ENGAGED" in line for line in p.lines)  # live progress
    if via_router:
        assert (out / "router.log").exists()
        assert sorted(x.name for x in (out / "plots").glob("*.png"))
    for name in ("daemon", "target", "vehicle") + (("router",) if via_router else ()):
        log = (out / f"{name}.log").read_text()
        assert "READY" in log, name
    # nothing it started is left running (its children all name the output folder on their command lines)
    assert processes_naming(out) == []
