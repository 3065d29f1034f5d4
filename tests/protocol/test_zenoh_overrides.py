"""``target_link.zenoh_config_file``: merged into the Zenoh session config; bad files exit 2."""

from __future__ import annotations

import pytest

from rmpf_link.links import zenoh_config as zc
from tests.helpers.procs import Proc, free_port


def test_overrides_merge_section_by_section():
    base = zc.peer_connect("tcp/127.0.0.1:7461")
    merged = zc.with_overrides(base, {"connect": {"timeout_ms": 5}, "access_control": {"enabled": True}})
    assert merged["connect"]["endpoints"] == ["tcp/127.0.0.1:7461"] and merged["connect"]["timeout_ms"] == 5
    assert merged["access_control"] == {"enabled": True}
    assert merged["scouting"] == base["scouting"] and "access_control" not in base  # base untouched
    assert zc.with_overrides(base, None) is base


def test_load_overrides_errors_name_the_file(tmp_path):
    good = tmp_path / "z.yaml"
    good.write_text('{"transport": {"link": {"tx": {"lease": 5000}}}}')  # JSON is YAML
    assert zc.load_overrides(str(good)) == {"transport": {"link": {"tx": {"lease": 5000}}}}
    bad = tmp_path / "list.yaml"
    bad.write_text("- a\n")
    for path, words in ((bad, "expected a mapping"), (tmp_path / "nope.yaml", "cannot read")):
        with pytest.raises(ValueError, match=words) as info:
            zc.load_overrides(str(path))
        assert str(path) in str(info.value)


def test_daemon_exits_2_on_a_bad_zenoh_config_file(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"target_link:\n  zenoh_config_file: {tmp_path / 'missing.json5'}\n")
    p = Proc(["-m", "rmpf_link.cli", "run", "--config", str(cfg), "--mavlink", f"udpout:127.0.0.1:{free_port()}",
              "--log", str(tmp_path / "log")])
    assert p.p.wait(timeout=30) == 2
    assert any("target_link.zenoh_config_file" in line and "missing.json5" in line for line in p.err), p.err
    assert not (tmp_path / "log").exists()
