"""Scoring a team against the truth (pure): spacing along the path, and how close members came (docs/team.md).

A member's place on a circle path is its true position projected onto the path in the *true*
target frame: its arc s = R atan2(y / sense, x) (mod L) with (x, y) = R_t^T (p - p_t), sense as
:mod:`rmpf_link.model.paths` (ccw: y = -R sin). Even spacing keeps the members' order, so the
neighbour pairs are the members next to each other along the path, and a pair's spacing error
is its gap minus L / N.
"""

from __future__ import annotations

import math

import numpy as np

from rmpf_link.config.law import PathConfig


def path_arc_m(pos_ned_m: np.ndarray, target_pos_ned_m: np.ndarray, target_heading_rad: np.ndarray, path: PathConfig) -> np.ndarray:
    """Arc positions (k, n) on a circle ``path`` of members at ``pos_ned_m`` (k, n, 2) about targets (k, 2), (k,)."""
    if path.type != "circle":
        raise ValueError(f"team spacing is scored on circle paths, not {path.type}")
    sense = -1.0 if path.direction == "ccw" else 1.0
    d = pos_ned_m[..., :2] - target_pos_ned_m[:, None, :2]
    c, s = np.cos(target_heading_rad)[:, None], np.sin(target_heading_rad)[:, None]
    x, y = c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]
    period = 2.0 * math.pi * path.radius_m
    return (path.radius_m * (np.arctan2(sense * y, x) - path.phase_rad)) % period


def gap_errors_m(arc_m: np.ndarray, period: float) -> np.ndarray:
    """Each tick's gaps between members next to each other along the path, minus L / N: (k, N)."""
    a = np.sort(arc_m, axis=1)
    gaps = np.diff(np.concatenate([a, a[:, :1] + period], axis=1), axis=1)
    return gaps - period / arc_m.shape[1]


def min_distance_m(pos_ned_m: np.ndarray) -> float:
    """The least horizontal distance between any two members over all ticks (``pos_ned_m`` (k, n, 2))."""
    n = pos_ned_m.shape[1]
    best = math.inf
    for i in range(n):
        for j in range(i + 1, n):
            best = min(best, float(np.min(np.hypot(*(pos_ned_m[:, i, :2] - pos_ned_m[:, j, :2]).T))))
    return best


def first_engaged_tick(gamma: list[list[float | None]]) -> int | None:
    """The first tick at which any member streams (has a path parameter), None if none ever does: where the
    closest approach is counted from."""
    return next((k for k, row in enumerate(gamma) if any(g is not None for g in row)), None)


def rms(x: np.ndarray) -> float | None:
    """Root mean square of every entry (None when empty)."""
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else None
