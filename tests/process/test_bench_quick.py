"""``python -m bench --quick --json F`` runs to completion and writes every figure of issue 6 and every
floor of issue 12 with its ratio (no timing asserted)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench.__main__ import FLOOR_KEYS, FLOORS, GOALS, REQUIRED_KEYS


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
    for key in REQUIRED_KEYS + FLOOR_KEYS:
        assert key in data, key
        _assert_number(key, data[key])
    assert set(data["goals"]) == set(GOALS)
    assert data["meta"]["quick"] is True and data["meta"]["python"]
    for key in REQUIRED_KEYS + FLOOR_KEYS:
        assert key in proc.stdout  # the table
    # issue 23: the IMC codec's two figures, goals and ratios to the pymavlink baselines of the same run
    for key in ("imc_decode_us_p50", "imc_encode_us_p50"):
        assert key in REQUIRED_KEYS and GOALS[key] == ("<=", 20.0), key
    for ratio in ("imc_decode_p50_over_pymavlink_parse", "imc_encode_p50_over_pymavlink_construct_and_pack"):
        _assert_number(ratio, data["ratios"][ratio])
    assert data["imc_codec_detail"]["estimated_state_datagram_bytes"] == 110
    # every timing goal with a floor: the floor is measured in the run and the ratio reported twice
    assert set(FLOORS) <= set(GOALS)
    expected_floors = {
        "floor_sleep_loop_50hz_period_error_ms_p99", "floor_zenoh_one_way_ms_p99",
        "floor_fleet_20_sleep_loops_10hz_period_error_ms_p99",
        "floor_numpy_process_rss_mb", "floor_numpy_process_start_s_p50",  # issue 26: RSS and start-up
        "floor_pymavlink_telemetry_cpu_percent",  # issue 26: CPU
    }  # fmt: skip
    assert expected_floors <= set(FLOOR_KEYS)
    for goal, (floor, ratio) in FLOORS.items():
        _assert_number(ratio, data["ratios"][ratio])
        assert data["ratios"][ratio] > 0, ratio
        entry = data["goals"][goal]
        assert entry["floor"] == floor and entry["floor_value"] == data[floor], goal
        _assert_number(goal, entry["over_floor"])
        assert ratio in proc.stdout
    for detail in ("sleep_loop_50hz_floor_detail", "zenoh_one_way_floor_detail", "fleet_sleep_loops_floor_detail"):
        assert data[detail]  # how each floor was taken
    assert data["ratios"]["jitter_50hz_p99_over_floor"] == round(
        data["loop_jitter_ms_p99_50hz"] / data["floor_sleep_loop_50hz_period_error_ms_p99"], 2
    )


def _assert_number(key: str, v: object) -> None:
    assert isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v), (key, v)


def test_the_team_windows_least_distance_is_read_from_the_tracks_at_common_times():
    from bench.fleet import min_distance_m

    t = np.linspace(0.0, 10.0, 101)
    a = (t, np.column_stack([t, np.zeros_like(t)]))  # north at 1 m/s
    b = (t + 0.05, np.column_stack([10.0 - t, np.full_like(t, 3.0)]))  # ticks 50 ms later, south, 3 m east
    assert min_distance_m([a, b], 0.0, 10.0) == pytest.approx(3.0, abs=1e-3)  # they pass abeam at t = 5.025 s
    assert math.isnan(min_distance_m([a], 0.0, 10.0))
