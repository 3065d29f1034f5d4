"""``rmpf-link demo --team N`` end to end (a short run): router, target, N boats, N coordinating daemons."""

from __future__ import annotations

import json

import pytest
import yaml

from rmpf_link.cli.demo import DEMO_OVERRIDES
from tests.helpers.procs import Proc, processes_naming


@pytest.mark.slow
def test_team_demo_engages_every_member_keeps_them_apart_and_leaves_nothing_running(tmp_path):
    out = tmp_path / "demo"
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump({**DEMO_OVERRIDES, "demo": {"settle_s": 15.0, "team_settle_s": 15.0}}))  # the demo's boats, scored sooner
    p = Proc(["-m", "rmpf_link.cli", "demo", "--team", "3", "--duration", "45", "--no-plots", "--config", str(cfg), "--out", str(out)])
    rc = p.p.wait(timeout=240)
    assert rc == 0, (p.lines[-20:], p.err)
    team = json.loads((out / "demo.json").read_text())["team"]
    assert team["members"] == 3 and team["engaged"] == [True, True, True]
    assert team["spacing_error_m"]["rms_after_settle"] is not None
    assert team["min_distance_m"] >= team["min_separation_m"] == 5.0
    for i in range(3):
        summary = json.loads((out / f"member-{i}" / "daemon" / "summary.json").read_text())
        t = summary["team"]
        assert t["index"] == i and sorted(t["neighbours_seen"]) == sorted(set(range(3)) - {i})  # heard over the router
        # event-triggered on a clean link: about a message every 1.4 s per member (docs/team.md)
        assert t["messages"]["accepted"] >= 20 and summary["team_link"]["published"] >= 10
    assert sum(line.startswith("t=") and "member 2" in line for line in p.lines) >= 3  # a progress line per member
    assert processes_naming(out) == []
