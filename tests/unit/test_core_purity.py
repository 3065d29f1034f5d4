"""The functional core imports no network or MAVLink library and reads no clock."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CORE_MODULES = [
    "rmpf_link.model.geometry",
    "rmpf_link.model.paths",
    "rmpf_link.model.laws",
    "rmpf_link.model.observers",
    "rmpf_link.control.step",
    "rmpf_link.control.feasibility",
    "rmpf_link.config",
    "rmpf_link.estimation",
    "rmpf_link.codec",
    "rmpf_link.model.geodesy",
]
NETWORK_LIBRARIES = ("zenoh", "pymavlink")  # never loaded by the core, even indirectly
IO_MODULES = ("zenoh", "pymavlink", "socket", "threading", "asyncio", "selectors", "subprocess")  # never imported by core source


def test_core_imports_no_io_library():
    code = (
        "import sys, importlib\n"
        f"for m in {CORE_MODULES!r}:\n"
        "    try:\n        importlib.import_module(m)\n"
        "    except ModuleNotFoundError as e:\n        if e.name != m: raise\n"
        f"bad = [m for m in sys.modules if m.split('.')[0] in {NETWORK_LIBRARIES!r}]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "", f"core pulled in: {out.stdout.strip()}"


def _core_files():
    for mod in CORE_MODULES:
        rel = Path(*mod.split("."))
        yield from [ROOT / f"{rel}.py"] if (ROOT / f"{rel}.py").exists() else sorted((ROOT / rel).glob("*.py"))


def test_core_source_imports_no_io_module():
    for f in _core_files():
        for node in ast.walk(ast.parse(f.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert name.split(".")[0] not in IO_MODULES, f"{f.relative_to(ROOT)}:{node.lineno} imports {name}"


def test_core_reads_no_clock():
    for f in _core_files():
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "time":
                raise AssertionError(f"{f.relative_to(ROOT)}:{node.lineno} reads the clock (time.{node.attr})")
