"""The CLI around the viewer: ``demo --foxglove`` serves the demo's daemon; bad addresses and logs exit 2."""

from __future__ import annotations

import argparse

import pytest

from rmpf_link.cli import replay as replay_cli
from tests.helpers.procs import Proc


@pytest.mark.slow
def test_demo_serves_its_daemon_live(tmp_path):
    from bench.foxglove import FoxgloveClient

    out = tmp_path / "demo"
    p = Proc(["-m", "rmpf_link.cli", "demo", "--duration", "4", "--no-plots", "--out", str(out), "--foxglove", "127.0.0.1:0"])
    try:
        line = p.wait_line("live view: ws://127.0.0.1:", 60.0)
        assert line, (p.lines, p.err)
        client = FoxgloveClient(line.split()[2])
        try:
            assert {"/tf", "/mpf", "/vehicle/fix"} <= set(client.wait_channels({"/tf"}, 10.0))
        finally:
            client.close()
        assert p.p.wait(timeout=60.0) in (0, 1)  # 1: 4 s is too short to engage; not what this checks
    finally:
        p.stop()
    assert (out / "daemon" / "flight.mcap").stat().st_size > 0


def test_run_refuses_a_bad_address_before_anything_is_sent(tmp_path):
    p = Proc(["-m", "rmpf_link.cli", "run", "--log", str(tmp_path / "log"), "--foxglove", "127.0.0.1:notaport"])
    assert p.p.wait(timeout=30) == 2
    assert any("--foxglove" in line for line in p.err) and not any(x.startswith("READY") for x in p.lines)


def test_replay_refuses_what_it_cannot_serve(tmp_path, capsys):
    def run(*argv: str) -> int:
        parser = argparse.ArgumentParser()
        replay_cli.add_arguments(parser)
        return replay_cli.run(parser.parse_args(list(argv)))

    assert run(str(tmp_path / "missing"), "--foxglove", "127.0.0.1:0") == 2
    assert run(str(tmp_path), "--foxglove", "127.0.0.1:0") == 2  # neither flight.mcap nor flight.jsonl
    assert "no flight.mcap nor flight.jsonl" in capsys.readouterr().err
    (tmp_path / "flight.jsonl").write_text('{"kind": "header", "version": 1}\n{"kind": "tick", "t": 1.0}\n')
    assert run(str(tmp_path), "--foxglove", "127.0.0.1:0") == 2  # no tlog: no EKF origin for the fixes
    assert "GPS_GLOBAL_ORIGIN" in capsys.readouterr().err
    assert run(str(tmp_path), "--speed", "0") == 2
    assert run(str(tmp_path), "--foxglove", "nohost:x") == 2
