"""Scoring a run across processes: the true MPF error from the simulators' ground truth (pure).

At each daemon tick the error is ||p_bar_v - p_d|| with p_bar_v = p_v + R(psi_v) eps from the
vehicle's truth and p_d = p_t + R(psi_t) p_d^t(gamma) from the target's truth and the daemon's
own gamma (logged every tick); truth is linearly interpolated (headings unwrapped) to the tick
times, all on the system-wide monotonic clock.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from rmpf_link.model import laws
from rmpf_link.model.geometry import rot2
from rmpf_link.model.paths import Path


def _series(rows: Iterable[Mapping[str, Any]], t_key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t, pos, psi = [], [], []
    for r in rows:
        if r.get(t_key) is None or r.get("pos_ned_m") is None or r.get("heading_rad") is None:
            continue
        t.append(float(r[t_key]))
        pos.append([float(r["pos_ned_m"][0]), float(r["pos_ned_m"][1])])
        psi.append(float(r["heading_rad"]))
    order = np.argsort(t)
    return np.asarray(t)[order], np.asarray(pos).reshape(-1, 2)[order], np.unwrap(np.asarray(psi)[order])


def _interp(t: np.ndarray, ts: np.ndarray, pos: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.column_stack([np.interp(t, ts, pos[:, 0]), np.interp(t, ts, pos[:, 1])]), np.interp(t, ts, psi)


def true_mpf_errors(
    ticks: Iterable[Mapping[str, Any]],
    vehicle_truth: Iterable[Mapping[str, Any]],
    target_truth: Iterable[Mapping[str, Any]],
    path: Path,
    epsilon_m: np.ndarray,
    vehicle_t_key: str = "t",
    target_t_key: str = "t",
) -> tuple[np.ndarray, np.ndarray]:
    """(tick times, true errors) for the ticks that streamed (had an ``mpf`` record) inside the truth span."""
    tv, pv, hv = _series(vehicle_truth, vehicle_t_key)
    tt, pt, ht = _series(target_truth, target_t_key)
    times, gammas = [], []
    for r in ticks:
        m = r.get("mpf")
        if m and m.get("gamma") is not None:
            times.append(float(r["t"]))
            gammas.append(float(m["gamma"]))
    t = np.asarray(times)
    if t.size == 0 or tv.size < 2 or tt.size < 2:
        return np.zeros(0), np.zeros(0)
    inside = (t >= max(tv[0], tt[0])) & (t <= min(tv[-1], tt[-1]))
    t, g = t[inside], np.asarray(gammas)[inside]
    p_v, psi_v = _interp(t, tv, pv, hv)
    p_t, psi_t = _interp(t, tt, pt, ht)
    eps = np.asarray(epsilon_m, dtype=float)[:2]
    err = np.empty(t.size)
    for i in range(t.size):
        nose = laws.nose_point(p_v[i], rot2(psi_v[i]), eps)
        p_d = laws.desired_point(p_t[i], rot2(psi_t[i]), path.position(g[i])[:2])
        err[i] = float(np.linalg.norm(nose - p_d))
    return t, err


def summarise(t: np.ndarray, err: np.ndarray, from_s: float) -> dict[str, float | None]:
    """RMS and max of the error from ``from_s`` on (None when nothing is there)."""
    w = err[t >= from_s] if t.size else err
    if w.size == 0:
        return {"rms_after_settle": None, "max_after_settle": None}
    return {"rms_after_settle": float(math.sqrt(float(np.mean(w * w)))), "max_after_settle": float(np.max(w))}
