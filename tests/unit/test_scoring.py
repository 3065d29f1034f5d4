"""Cross-process scoring against ground truth: closed-form cases."""

from __future__ import annotations

import math

import numpy as np

from rmpf_link.model.geometry import rot2
from rmpf_link.model.paths import Circle
from rmpf_link.analysis.scoring import summarise, true_mpf_errors


def test_vehicle_exactly_on_the_path_scores_zero_and_an_offset_scores_the_offset():
    path, eps = Circle(20.0), np.array([1.0, 0.0])
    ticks, veh, tgt = [], [], []
    for k in range(200):
        t = 100.0 + 0.1 * k
        g = 1.0 * (t - 100.0)
        tp, th = np.array([0.0, 0.5 * t]), math.pi / 2 + 0.01 * t  # a moving, turning target
        p_d = tp + rot2(th) @ path.position(g)
        psi = 0.3 + 0.02 * k  # any heading: the nose point is what is scored
        nose_offset = np.array([0.0, 2.0]) if k >= 100 else np.zeros(2)
        pv = p_d + nose_offset - rot2(psi) @ eps
        ticks.append({"t": t, "mpf": {"gamma": g}})
        veh.append({"t": t, "pos_ned_m": list(pv), "heading_rad": math.remainder(psi, 2 * math.pi)})
        tgt.append({"t_monotonic_s": t, "pos_ned_m": list(tp), "heading_rad": math.remainder(th, 2 * math.pi)})
    ticks.append({"t": 5.0, "state": "STANDBY"})  # no mpf record: not scored
    t, e = true_mpf_errors(ticks, veh, tgt, path, eps, "t", "t_monotonic_s")
    assert t.size == 200
    assert np.allclose(e[:100], 0.0, atol=1e-9) and np.allclose(e[100:], 2.0, atol=1e-9)
    s = summarise(t, e, 110.0)
    assert math.isclose(s["max_after_settle"], 2.0) and math.isclose(s["rms_after_settle"], 2.0)
    assert summarise(t, e, 1e9) == {"rms_after_settle": None, "max_after_settle": None}
