"""``rmpf-link plot``: every figure from a synthesized flight log; bad log directories exit 2."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest

from rmpf_link.analysis.plotting import plot_error_comparison, plot_log
from rmpf_link.analysis.series import TRUTH_NAME, Limits, series_from_ticks, state_spans
from rmpf_link.cli.plot import add_arguments, run
from rmpf_link.daemon.flightlog import FLIGHT_LOG_NAME, FlightLog

FIGURES = {
    "trajectories.png",
    "error.png",
    "commands.png",
    "fosm.png",
    "disturbances.png",
    "path_progress.png",
    "state.png",
}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
CONFIG = {
    "controller": {
        "law": "fosm_do",
        "limits": {"speed_min_m_s": 0.0, "speed_max_m_s": 2.5, "yaw_rate_max_rad_s": 0.6},
    }
}


def _state_at(t: float) -> str:
    if t < 5.0:
        return "STANDBY"
    if 120.0 <= t < 135.0:
        return "TARGET_LOST"
    if 135.0 <= t < 145.0:
        return "HOLDING"
    return "ENGAGED"


def _synthesize(log_dir: Path, duration_s: float = 200.0, rate_hz: float = 10.0, n: int = 2) -> list[dict]:
    """A plausible run: target on a 60 m loiter, vehicle converging onto a 20 m circle about it."""
    ticks = []
    radius_m, loiter_m = 20.0, 60.0
    t0 = 1000.0
    truth = []
    for k in range(int(duration_s * rate_hz)):
        t = k / rate_hz
        state = _state_at(t)
        phi = t / loiter_m
        target = np.array([loiter_m * math.cos(phi), loiter_m * math.sin(phi), 0.0])
        psi_t = phi + math.pi / 2
        gamma = t
        body = np.array([radius_m * math.cos(gamma / radius_m), -radius_m * math.sin(gamma / radius_m)])
        p_d = target[:2] + np.array(
            [body[0] * math.cos(psi_t) - body[1] * math.sin(psi_t), body[0] * math.sin(psi_t) + body[1] * math.cos(psi_t)]
        )
        e = np.array([40.0, -30.0]) * math.exp(-t / 25.0) + 0.3 * np.array([math.sin(t), math.cos(0.7 * t)])
        vehicle = p_d + e
        streaming = state in ("ENGAGED", "TARGET_LOST")
        u_raw = [1.2 + 2.0 * math.exp(-t / 20.0) + 0.2 * math.sin(3 * t), 0.9 * math.exp(-t / 30.0) * math.sin(t / 3)]
        u_sat = [min(max(u_raw[0], 0.0), 2.5), min(max(u_raw[1], -0.6), 0.6)]
        rec = {
            "t": t0 + t,
            "state": state,
            "armed": True,
            "guided": state != "STANDBY",
            "hb_age_s": 0.2,
            "pose_age_s": 0.05,
            "target": {
                "status": "lost" if state in ("TARGET_LOST", "HOLDING") else "tracking",
                "age_s": 0.5,
                "pos_ned_m": [float(target[0] + 0.3 * math.sin(5 * t)), float(target[1]), 0.0],
                "heading_rad": psi_t,
                "vel_ned_m_s": [0.0, 1.0, 0.0],
                "yaw_rate_rad_s": 1 / 60,
                "cov_diag": [0.1] * 6,
            },
            "link": {"accepted": int(t), "rejected": int(t) // 50, "lost_seq": 0},
            "vehicle": {"pos_ned_m": [float(vehicle[0]), float(vehicle[1]), 0.0], "heading_rad": 0.0},
        }
        if state != "STANDBY":
            e_v = e if n == 2 else np.append(e, 0.5 * math.exp(-t / 25.0))
            rec["mpf"] = {
                "gamma": gamma,
                "gamma_dot": 1.0 - 0.8 * math.tanh(float(np.linalg.norm(e)) / 10),
                "g_err": -0.8 * math.tanh(float(np.linalg.norm(e)) / 10),
                "eta": 0.1,
                "e_v": e_v.tolist(),
                "e_norm_m": float(np.linalg.norm(e_v)),
                "u_raw": u_raw if n == 2 else [u_raw[0], 0.1, -0.1, u_raw[1]],
                "u_sat": u_sat if n == 2 else [u_sat[0], 0.1, -0.1, u_sat[1]],
                "u_sent": (u_sat if n == 2 else [u_sat[0], 0.1, -0.1, u_sat[1]]) if streaming else None,
                "w_v": [0.2 * math.tanh(x / 0.5) for x in e_v],
                "d_hat_body": [0.1, 0.1],
                "d_v_hat_ned_m_s": [0.1 * (1 - math.exp(-t / 20)), 0.1 * (1 - math.exp(-t / 20))][:n] + [0.0] * (n - 2),
                "d_w_hat_rad_s": 0.01 * math.exp(-t / 20),
                "p_d_ned_m": [float(p_d[0]), float(p_d[1]), 0.0],
            }
        if k > 0 and _state_at((k - 1) / rate_hz) != state:
            rec["transition"] = {"from": _state_at((k - 1) / rate_hz), "to": state, "reason": "synthetic"}
        ticks.append(rec)
        truth.append({"t": t0 + t, "pos_ned_m": target.tolist(), "heading_rad": psi_t})
    config = CONFIG if n == 2 else {"controller": {"limits": {**CONFIG["controller"]["limits"], "roll_rate_max_rad_s": 0.6, "pitch_rate_max_rad_s": 0.6}}}
    with FlightLog(log_dir, fsync=False) as log:
        log.write_header({"config": config, "started_unix_s": 1.7e9})
        for rec in ticks:
            log.write_tick(rec, rec["t"])
            if "transition" in rec:
                log.write_event(f"{rec['transition']['from']} -> {rec['transition']['to']}: synthetic", rec["t"])
    (log_dir / TRUTH_NAME).write_text("".join(json.dumps(r) + "\n" for r in truth))
    return ticks


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="rmpf-link plot")
    add_arguments(parser)
    return parser.parse_args(argv)


def _assert_pngs(paths: list[Path], out: Path) -> None:
    assert {p.name for p in paths} == FIGURES
    for p in paths:
        assert p.parent == out
        data = p.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000, p


@pytest.fixture(scope="module")
def planar_log(tmp_path_factory) -> Path:
    log_dir = tmp_path_factory.mktemp("run")
    _synthesize(log_dir)
    return log_dir


def test_plot_command_writes_every_figure(planar_log, tmp_path, capsys):
    out = tmp_path / "figs"
    assert run(_args(str(planar_log), "--out", str(out))) == 0
    printed = [Path(x) for x in capsys.readouterr().out.split()]
    _assert_pngs(printed, out)
    assert all(p.exists() for p in printed)


def test_plot_log_3d_and_without_truth(tmp_path):
    log_dir = tmp_path / "run3d"
    _synthesize(log_dir, duration_s=60.0, n=3)
    (log_dir / TRUTH_NAME).unlink()
    paths = plot_log(log_dir, tmp_path / "out")
    _assert_pngs(paths, tmp_path / "out")


@pytest.mark.parametrize("case", ["missing", "not_a_dir", "no_log", "empty", "header_only", "garbage"])
def test_bad_log_dir_exits_2(tmp_path, capsys, case):
    target = tmp_path / "logs"
    if case != "missing":
        target.mkdir()
    if case == "not_a_dir":
        target.rmdir()
        target.write_text("x")
    elif case == "empty":
        (target / FLIGHT_LOG_NAME).write_text("")
    elif case == "header_only":
        with FlightLog(target, fsync=False) as log:
            log.write_header({"config": {}, "started_unix_s": 0.0})
    elif case == "garbage":
        (target / FLIGHT_LOG_NAME).write_text("not json\n{}\n")
    assert run(_args(str(target), "--out", str(tmp_path / "out"))) == 2
    err = capsys.readouterr().err
    assert err.startswith("rmpf-link plot: error:") and str(target) in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_missing_truth_file_is_skipped_with_a_note(planar_log, tmp_path, capsys):
    code = run(_args(str(planar_log), "--out", str(tmp_path), "--truth", str(tmp_path / "nope.jsonl")))
    assert code == 0
    assert "not found, skipped" in capsys.readouterr().err


def test_series_tolerate_missing_values():
    ticks = [
        {"t": 10.0, "state": "STANDBY", "link": {"accepted": 0}},
        {"t": 10.1, "state": "ENGAGED", "mpf": {"e_norm_m": 2.0, "u_raw": [1.0, 0.1], "u_sent": [1.0, 0.1]}},
        {"t": 10.2, "state": "ENGAGED", "mpf": {"e_norm_m": None, "u_raw": [1.0, None], "u_sent": None}},
    ]
    s = series_from_ticks(ticks)
    assert s.t_s == pytest.approx([0.0, 0.1, 0.2]) and s.t0_s == 10.0
    assert np.isnan(s.e_norm_m[0]) and s.e_norm_m[1] == 2.0 and np.isnan(s.e_norm_m[2])
    assert s.u_raw.shape == (3, 2) and np.isnan(s.u_raw[2, 1]) and np.all(np.isnan(s.u_sent[2]))
    assert np.all(np.isnan(s.vehicle_ned_m))


def test_state_spans_cover_the_run():
    t = np.arange(6) * 1.0
    states = ["STANDBY", "STANDBY", "ENGAGED", "ENGAGED", "HOLDING", "ENGAGED"]
    assert state_spans(t, states) == [(0.0, 2.0, "STANDBY"), (2.0, 4.0, "ENGAGED"), (4.0, 5.0, "HOLDING"), (5.0, 5.0, "ENGAGED")]
    assert state_spans(np.array([]), []) == []


def test_limits_from_config():
    assert Limits.from_config(CONFIG) == Limits(0.0, 2.5, 0.6, None, None)
    assert Limits.from_config(None) == Limits()


def test_error_comparison_figure(tmp_path):
    t = np.linspace(0.0, 900.0, 901)
    series = {name: (t, a * np.exp(-t / 100.0) + b) for name, a, b in (("nominal", 40, 2.0), ("fosm", 40, 0.8), ("fosm_do", 40, 0.3))}
    path = plot_error_comparison(series, tmp_path / "fig9.png")
    assert path == tmp_path / "fig9.png" and path.read_bytes().startswith(PNG_MAGIC)
