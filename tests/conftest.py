"""Markers by folder: ``unit/`` (pure functions), ``protocol/`` (codecs and links, real loopback
sockets), ``lockstep/`` (the whole system in-process under a simulated clock), ``process/`` (real
processes on loopback ports; also marked ``subprocess``). ``helpers/`` holds shared test code.

Select with ``-m``, e.g. ``pytest -m "not process"`` for a quick run.
"""

from __future__ import annotations

from pathlib import Path

import pytest

FOLDERS = ("unit", "protocol", "lockstep", "process")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    root = Path(__file__).resolve().parent
    for item in items:
        rel = Path(str(item.fspath)).resolve().relative_to(root)
        folder = rel.parts[0] if len(rel.parts) > 1 else ""
        if folder in FOLDERS:
            item.add_marker(getattr(pytest.mark, folder))
        if folder == "process":
            item.add_marker(pytest.mark.subprocess)
