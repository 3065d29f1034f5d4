"""Command shaping in the closed loop (rmpf_link/control/shaping.py, docs/actuation.md "Command shaping").

The default boat against the paper's target: converged, every step sent is within the rudder
class's limits; a turn behind (rule 2) goes out at once; the observers see the rate the shaped
setpoint achieves.
"""

from __future__ import annotations

import numpy as np
import pytest

from rmpf_link.config import config_from_dict
from rmpf_link.control import actuation
from rmpf_link.control.shaping import CLASS_DEFAULTS
from sim.worlds.lockstep import World


def test_converged_every_step_sent_is_within_the_class_limits_and_the_observers_see_what_was_sent():
    w = World(config_from_dict({"target_sim": {"trajectory": "loiter_exact"}}), codec=False)
    g = w.engine.guidance
    accel, yaw_accel = CLASS_DEFAULTS["rudder"]
    last, steps = None, []
    for k in range(1, 3001):
        w.run_until(k * 0.1)
        r = w.last_output.result
        if r.setpoint is None:
            last = None
            continue
        if k * 0.1 >= 120.0 and last is not None and r.actuation != actuation.MODE_TURN_BEHIND:
            steps.append(np.abs(r.setpoint - last))
        last = r.setpoint.copy()
        # the observers are driven by the rate the (shaped) setpoint achieves: w = a(v) r
        v = float(r.setpoint[0])
        assert r.command[1] == pytest.approx(actuation.authority(g.actuation_params, v) * r.setpoint[1], abs=1e-12)
    s = np.array(steps)
    assert g.steering == "rudder" and len(s) > 1700  # 180 s of 10 Hz ticks
    assert s[:, 0].max() <= accel * 0.1 + 1e-9 and s[:, 1].max() <= yaw_accel * 0.1 + 1e-9
    assert g.shaped_ticks > 0  # it did act (the paper filter's estimate steps at every fix)


def test_a_turn_behind_goes_out_at_once():
    """The target behind the boat: rule 2's full-rate turn is sent as the rule asks, not ramped in by the shaping."""
    cfg = config_from_dict({"vehicle_sim": {"initial_pos_ned_m": [90.0, 0.0], "initial_heading_rad": 0.0}})
    w = World(cfg, codec=False)
    g = w.engine.guidance
    behind = 0
    for k in range(1, 901):
        w.run_until(k * 0.1)
        r = w.last_output.result
        if r.setpoint is None or r.actuation != actuation.MODE_TURN_BEHIND:
            continue
        behind += 1
        v = float(r.setpoint[0])
        assert abs(r.setpoint[1]) == pytest.approx(actuation.yaw_rate_setpoint(g.actuation_params, v, abs(r.command[1])))
        assert abs(r.command[1]) == pytest.approx(actuation.yaw_rate_authority_rad_s(g.actuation_params, v), abs=1e-9)
    assert behind > 10
