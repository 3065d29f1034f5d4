"""What ``rmpf-link run`` loads: the top-level packages of a real daemon process, defaults and MCAP on.

The daemon is started as the console script starts it (``rmpf_link.cli.main``) with the default
configuration, only its ports chosen at run time; right after its READY line (links open, the
MCAP log started) it prints every module it has imported, and is stopped (SIGTERM). No scipy, filterpy or matplotlib (the Kalman filter is numpy,
plots load only when drawn), no marine decoders unless the target is NMEA, no Foxglove
WebSocket client, one pymavlink dialect beside the development one (CURRENT_MODE; not
mavutil's MAVLink 1 "all" nor the common one of a MAVLink target), and Zenoh only when the
target link is Zenoh.
"""

from __future__ import annotations

import json
import socket
import sys

import pytest

from tests.helpers.procs import Proc, free_port

PROBE = (
    "import builtins, json, sys\n"
    "_print = builtins.print\n"
    "def _probe(*a, **k):\n"
    "    _print(*a, **k)\n"
    "    if a and str(a[0]).startswith('READY'):\n"
    "        _print('MODULES ' + json.dumps(sorted(sys.modules)), flush=True)\n"
    "builtins.print = _probe\n"
    "from rmpf_link.cli import main\n"
    "sys.exit(main(sys.argv[1:]))\n"
)
NEVER = {"scipy", "filterpy", "matplotlib", "pyais", "pynmeagps", "websockets", "mcap", "mcap_protobuf", "google"}
THIRD_PARTY_WITH_ZENOH = {"numpy", "pymavlink", "fastcrc", "orjson", "foxglove", "zenoh"}  # YAML only to read a --config file
DIALECTS = {"pymavlink.dialects.v20.ardupilotmega", "pymavlink.dialects.v20.development"}


def loaded_by_run(tmp_path, target: str) -> list[str]:
    """Every module name the daemon process had imported when it was READY."""
    daemon = Proc(["-c", PROBE, "run", "--mavlink", f"udpin:127.0.0.1:{free_port()}", "--target", target,
                   "--log", str(tmp_path / "log")])  # fmt: skip
    try:
        line = daemon.wait_line("MODULES ", 30.0)
    finally:
        rc = daemon.stop()
    assert line is not None, (daemon.lines, daemon.err)
    assert rc == 0, daemon.err
    return json.loads(line[len("MODULES ") :])


def third_party(modules: list[str]) -> set[str]:
    tops = {m.split(".")[0] for m in modules}
    not_packages = {"rmpf_link", "cython_runtime"}  # ours; the module every Cython extension (yaml's) registers
    return {t for t in tops if t not in sys.stdlib_module_names and not t.startswith("_") and t not in not_packages}


@pytest.mark.parametrize("kind", ["zenoh", "udp"])
def test_run_with_the_defaults_loads_only_what_its_links_use(tmp_path, kind):
    if kind == "zenoh":  # the default target link's kind
        target = f"zenoh://tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    else:
        target = f"udp://127.0.0.1:{free_port()}"
    modules = loaded_by_run(tmp_path, target)
    packages = third_party(modules)
    assert not packages & NEVER, sorted(packages & NEVER)
    expected = THIRD_PARTY_WITH_ZENOH if kind == "zenoh" else THIRD_PARTY_WITH_ZENOH - {"zenoh"}
    assert packages == expected, (sorted(packages - expected), sorted(expected - packages))
    assert {m for m in modules if m.startswith("pymavlink.dialects.v") and m.count(".") == 3} == DIALECTS
