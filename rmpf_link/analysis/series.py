"""A flight log as arrays over time: tick records -> :class:`LogSeries`, the truth file, state runs.

:func:`series_from_ticks` turns the tick records of
:func:`~rmpf_link.daemon.flightlog.read_flight_log` into arrays (NaN where a value is missing),
:class:`Limits` reads the actuation limits from the log header, :func:`read_truth` the
ground-truth JSONL file (``"t"`` on the daemon's monotonic clock, the true target's
``"pos_ned_m"``), :func:`estimate_error` compares the target estimate with it. No drawing:
:mod:`rmpf_link.analysis.plotting` draws these.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

TRUTH_NAME = "truth.jsonl"


class LogError(ValueError):
    """A log directory that cannot be plotted (missing, empty, invalid)."""


@dataclass(frozen=True)
class Limits:
    """Actuation limits from the header's ``controller.limits`` (None when absent)."""

    speed_min_m_s: float | None = None
    speed_max_m_s: float | None = None
    yaw_rate_max_rad_s: float | None = None
    roll_rate_max_rad_s: float | None = None
    pitch_rate_max_rad_s: float | None = None

    @classmethod
    def from_config(cls, config: Mapping[str, Any] | None) -> Limits:
        raw = ((config or {}).get("controller") or {}).get("limits") or {}
        return cls(**{k: _float_or_none(raw.get(k)) for k in cls.__dataclass_fields__})


@dataclass(frozen=True)
class LogSeries:
    """The tick records as arrays over time (NaN where a value is missing, e.g. before engaging)."""

    t_s: np.ndarray  # seconds since the first tick
    t0_s: float  # the first tick's monotonic time
    state: tuple[str, ...]
    vehicle_ned_m: np.ndarray  # (N, 3)
    target_ned_m: np.ndarray  # (N, 3), the daemon's estimate
    p_d_ned_m: np.ndarray  # (N, 3)
    e_norm_m: np.ndarray
    u_raw: np.ndarray  # (N, m): [v_f, ω] planar, [v_f, ω_x, ω_y, ω_z] in 3D
    u_sent: np.ndarray  # (N, m), NaN while not streaming
    w_v: np.ndarray  # (N, n)
    d_v_hat_ned_m_s: np.ndarray  # (N, n)
    d_w_hat_rad_s: np.ndarray
    gamma_dot_m_s: np.ndarray
    g_err_m_s: np.ndarray
    accepted: np.ndarray
    rejected: np.ndarray
    lost_seq: np.ndarray


def series_from_ticks(ticks: Sequence[Mapping[str, Any]]) -> LogSeries:
    """Arrays from the tick records of :func:`~rmpf_link.daemon.flightlog.read_flight_log`."""
    if not ticks:
        raise LogError("the log has no tick records")
    t = np.array([_float_or_nan(r.get("t")) for r in ticks])
    t0 = float(np.nanmin(t)) if np.any(np.isfinite(t)) else 0.0

    def sub(key: str, field: str) -> list[Any]:
        return [(r.get(key) or {}).get(field) for r in ticks]

    def mpf(field: str) -> list[Any]:
        return sub("mpf", field)

    return LogSeries(
        t_s=t - t0,
        t0_s=t0,
        state=tuple(str(r.get("state", "?")) for r in ticks),
        vehicle_ned_m=_matrix(sub("vehicle", "pos_ned_m"), width=3),
        target_ned_m=_matrix(sub("target", "pos_ned_m"), width=3),
        p_d_ned_m=_matrix(mpf("p_d_ned_m"), width=3),
        e_norm_m=_column(mpf("e_norm_m")),
        u_raw=_matrix(mpf("u_raw")),
        u_sent=_matrix(mpf("u_sent")),
        w_v=_matrix(mpf("w_v")),
        d_v_hat_ned_m_s=_matrix(mpf("d_v_hat_ned_m_s")),
        d_w_hat_rad_s=_column(mpf("d_w_hat_rad_s")),
        gamma_dot_m_s=_column(mpf("gamma_dot")),
        g_err_m_s=_column(mpf("g_err")),
        accepted=_column(sub("link", "accepted")),
        rejected=_column(sub("link", "rejected")),
        lost_seq=_column(sub("link", "lost_seq")),
    )


def read_truth(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(t_s, pos_ned_m (N, 3))`` of a truth JSONL file; a torn last line is ignored."""
    t: list[float] = []
    pos: list[Any] = []
    lines = path.read_text().splitlines()
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except ValueError:
            if i == len(lines) - 1:
                break
            raise ValueError(f"{path}:{i + 1}: not a JSON line") from None
        if isinstance(rec, dict) and "t" in rec and "pos_ned_m" in rec:
            t.append(_float_or_nan(rec["t"]))
            pos.append(rec["pos_ned_m"])
    if not t:
        raise ValueError(f"{path}: no records with 't' and 'pos_ned_m'")
    return np.array(t), _matrix(pos, width=3)


def state_spans(t_s: np.ndarray, states: Sequence[str]) -> list[tuple[float, float, str]]:
    """Runs of equal state as ``(start_s, end_s, state)``; a run ends where the next one starts."""
    spans: list[tuple[float, float, str]] = []
    if len(t_s) == 0:
        return spans
    start = 0
    for i in range(1, len(states) + 1):
        if i == len(states) or states[i] != states[start]:
            end = float(t_s[i]) if i < len(states) else float(t_s[-1])
            spans.append((float(t_s[start]), end, states[start]))
            start = i
    return spans



def estimate_error(s: LogSeries, truth: tuple[np.ndarray, np.ndarray]) -> np.ndarray | None:
    """‖p̂_t − p_t‖ (N, E) at the tick times, truth linearly interpolated; None without overlap."""
    t_truth, pos = truth
    t_abs = s.t_s + s.t0_s
    ok = np.isfinite(t_truth) & np.isfinite(pos[:, 0]) & np.isfinite(pos[:, 1])
    if ok.sum() < 2:
        return None
    order = np.argsort(t_truth[ok])
    tt, pp = t_truth[ok][order], pos[ok][order]
    inside = (t_abs >= tt[0]) & (t_abs <= tt[-1])
    if not inside.any():
        return None
    n = np.interp(t_abs, tt, pp[:, 0])
    e = np.interp(t_abs, tt, pp[:, 1])
    err = np.hypot(s.target_ned_m[:, 0] - n, s.target_ned_m[:, 1] - e)
    return np.where(inside, err, np.nan)


def _float_or_nan(x: Any) -> float:
    try:
        return float(x) if x is not None else np.nan
    except (TypeError, ValueError):
        return np.nan


def _float_or_none(x: Any) -> float | None:
    v = _float_or_nan(x)
    return None if np.isnan(v) else v


def _column(values: Sequence[Any]) -> np.ndarray:
    return np.array([_float_or_nan(v) for v in values], dtype=float)


def _matrix(rows: Sequence[Any], width: int | None = None) -> np.ndarray:
    """Rows of possibly missing / short vectors as an (N, width) float array, NaN-padded."""
    if width is None:
        width = max((len(r) for r in rows if isinstance(r, (list, tuple))), default=1)
    out = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        if isinstance(r, (list, tuple)):
            vals = [_float_or_nan(v) for v in r[:width]]
            out[i, : len(vals)] = vals
    return out
