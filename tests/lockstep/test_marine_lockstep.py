"""Marine feeds in closed loop (lockstep): the AIS vessel's static data arriving late move the target
frame's origin from the antenna to the hull centre without a jump; the feed's timeouts."""

from __future__ import annotations

import numpy as np
from pyais import encode_dict

from sim.worlds.lockstep import World
from tests.lockstep.test_faults_target import config, rms, run_ticks

MMSI = 244123456
DIMS = [60.0, 40.0, 5.0, 15.0]  # the antenna 10 m aft of the hull centre and 5 m to starboard


def test_late_static_data_move_the_reference_point_without_a_jump():
    cfg = config(target_link={"uri": f"nmea+udp://127.0.0.1:10110?mmsi={MMSI}"},
                 target_sim={"publish_rate_hz": 10.0, "vessel_dimensions_m": DIMS, "ais_static_period_s": 0.0})  # fmt: skip
    w = World(cfg, record=True)
    assert w.run_until(60.0, lambda w: w.state == "ENGAGED")
    before = run_ticks(w, 200.0)
    static = encode_dict({"type": 5, "mmsi": MMSI, "shipname": "LATE DATA", "to_bow": 60, "to_stern": 40, "to_port": 5,
                          "to_starboard": 15}, seq_id=2)  # fmt: skip
    w.inject_to_target_link(("\r\n".join(static) + "\r\n").encode())
    after = run_ticks(w, 500.0)
    g = w.engine.guidance
    # following the antenna, the frame is ~11 m off the hull centre; afterwards on it
    assert rms([r.err_m for r in before if r.t_s >= 150.0]) > 5.0
    assert rms([r.err_m for r in after if r.t_s >= 400.0]) < 1.0
    assert g.intake.rejected["implausible_jump"] == 0 and all(r.state == "ENGAGED" for r in after)
    assert any("reference moved to the hull centre (+10.0 m forward, +5.0 m starboard" in e for _, e in w.log.events)
    assert w.engine.summary(500.0)["target_feed"]["name"] == "LATE DATA"


def test_an_ais_vessel_reporting_every_30_s_is_never_declared_lost():
    """Class B's interval: the AIS feed's 65 s timeout (the wire format's 10 s would trip between reports)."""
    cfg = config(target_link={"uri": f"nmea+udp://127.0.0.1:10110?mmsi={MMSI}"}, target_sim={"ais_interval_s": 30.0})
    w = World(cfg, record=True)
    assert w.run_until(60.0, lambda w: w.state == "ENGAGED")
    rows = run_ticks(w, 400.0)
    assert w.engine.guidance.estimator.timeout_s == 65.0 and w.engine.guidance.intake.params.max_age_s == 5.0
    assert all(r.state == "ENGAGED" for r in rows) and w.engine.guidance.estimator.counters["timeouts"] == 0
    assert np.isfinite(rms([r.err_m for r in rows]))
