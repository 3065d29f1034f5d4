"""A MAVLink target in closed loop: FOLLOW_TARGET / GLOBAL_POSITION_INT frames, as ``rmpf-sim target``
sends them over ``mavlink+udp://``, through the daemon's MAVLink target link and
``DaemonEngine.on_target_datum`` (sender-clock anchor, WGS84 about the autopilot's EKF origin)."""

from __future__ import annotations

import pytest

from sim.worlds.lockstep import World
from tests.lockstep.test_faults_target import TRACK_ERR_M, config, rms, run_ticks

MAVLINK_TARGET = {"uri": "mavlink+udp://127.0.0.1:14600"}  # lockstep: the URI's kind matters, nothing is bound


@pytest.mark.parametrize("message", ["follow_target", "global_position_int"])
def test_a_mavlink_target_is_followed_and_no_sample_counts_as_lost(message):
    """Lossless 1 Hz frames for 300 s: the sender's ms clock advances 1000 per sample, and none is lost
    (before the fix, ``target_samples_lost`` counted ~999 per sample: 301 698 for 303 samples)."""
    w = World(config(target_sim={"mavlink_message": message}, target_link=MAVLINK_TARGET), record=True)
    assert w.run_until(30.0, lambda w: w.state == "ENGAGED")
    rows = run_ticks(w, 300.0)
    g, ch, link = w.engine.guidance, w.target.counters, w.target_link.counters
    assert rms([r.err_m for r in rows if r.t_s >= 200.0]) < TRACK_ERR_M / 3
    assert w.state == "ENGAGED"
    assert ch.lost == 0 and link.received == link.delivered == ch.delivered == ch.offered == 301
    # the only rejections: frames before the autopilot's EKF origin was known (WGS84 needs it)
    assert {k: v for k, v in g.intake.rejected.items() if v} == {"no_origin": g.intake.rejected_total}
    assert g.intake.accepted + g.intake.rejected_total == ch.offered and g.intake.rejected_total <= 5
    assert g.intake.lost_seq == 0 and w.log.ticks[-1]["link"]["lost_seq"] == 0
