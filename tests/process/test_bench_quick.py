"""``python -m bench --quick --json F`` runs to completion and writes every figure of issue 6 (no timing asserted)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path


from bench.__main__ import GOALS, REQUIRED_KEYS


ROOT = Path(__file__).resolve().parents[2]


def test_quick_bench_writes_every_required_number(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, "-m", "bench", "--quick", "--json", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads(out.read_text())
    assert data["errors"] == {}
    for key in REQUIRED_KEYS:
        assert key in data, key
        v = data[key]
        assert isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v), (key, v)
    assert set(data["goals"]) == set(GOALS)
    assert data["meta"]["quick"] is True and data["meta"]["python"]
    for key in REQUIRED_KEYS:
        assert key in proc.stdout  # the table
