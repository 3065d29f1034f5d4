"""The daemon's logic in closed loop with the SITL vehicle and target, in-process, simulated clock."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmpf_link.config import config_from_dict
from rmpf_link.guidance.engine import DaemonEngine
from sim.worlds.lockstep import World

NEAR_PATH = {  # the SITL boat near the path, with the boat's minimum speed (config/boat.yaml)
    "vehicle_sim": {"initial_pos_ned_m": [90.0, 0.0], "initial_heading_rad": -1.57},
    "controller": {"limits": {"speed_min_m_s": 0.6}},
}
HOLD, GUIDED = 4, 15


def cfg(**sections):
    data = {k: dict(v) for k, v in NEAR_PATH.items()}
    for k, v in sections.items():
        data.setdefault(k, {}).update(v)
    return config_from_dict(data)


def engaged(w: World) -> bool:
    return w.state == "ENGAGED"


def sent_setpoints(w: World, t_until: float) -> int:
    before = w.setpoints_received
    w.run_until(t_until)
    return w.setpoints_received - before


@pytest.fixture(scope="module")
def converged() -> World:
    w = World(cfg(), record=True)
    w.run_until(240.0)
    return w


def test_auto_engage_converges_onto_the_moving_circle(converged):
    w = converged
    g = w.engine.guidance
    assert w.state == "ENGAGED"
    assert w.engine.engage_requests_sent >= 1
    assert g.mpf_error_summary()["rms_last_60s"] < 1.0
    errs = []
    for _ in range(100):  # 10 s of true error against the true target
        for _ in range(10):
            w.step()
        errs.append(w.true_mpf_error_m())
    assert float(np.sqrt(np.mean(np.square(errs)))) < 1.5
    # every setpoint is velocity + yaw-rate in BODY_NED for ArduPilot, within limits
    assert w.setpoints_received > 2000
    assert ("STANDBY -> ENGAGED: armed, guided and target tracked" in [line for _, line in w.log.events])


def test_no_auto_engage_means_no_arm_or_mode_commands():
    w = World(cfg(), auto_engage=False)
    w.run_until(20.0)
    assert w.state == "STANDBY"
    assert w.engine.engage_requests_sent == 0
    assert not w.vehicle.autopilot.armed
    assert w.setpoints_received == 0


def test_take_over_stops_within_one_tick_and_is_never_undone_hand_over_resumes():
    w = World(cfg())
    assert w.run_until(30.0, engaged)
    w.run_until(w.t_s + 5.0)
    w.pilot_set_mode(HOLD)  # pilot takes over (the ACK goes to the pilot's GCS, not to us)
    hb = w.engine.client.counters["heartbeats_rx"]
    # the daemon learns the mode from the next HEARTBEAT (1 Hz) and stops on that very tick
    assert w.run_until(w.t_s + 1.05, lambda w: w.engine.client.counters["heartbeats_rx"] > hb)
    t_hb = w.t_s
    assert w.run_until(t_hb + 0.1 + 1e-6, lambda w: w.state == "STANDBY")
    requests = w.engine.engage_requests_sent
    assert sent_setpoints(w, w.t_s + 20.0) == 0
    assert w.engine.engage_requests_sent == requests  # auto-engage never fights the pilot
    assert w.vehicle.autopilot.custom_mode == HOLD
    w.pilot_set_mode(GUIDED)  # hand-over
    assert w.run_until(w.t_s + 1.0, engaged)
    assert sent_setpoints(w, w.t_s + 5.0) > 40


def test_target_loss_coast_then_fallback_then_holding_then_recovery():
    w = World(cfg(safety={"hold_timeout_s": 20.0}), record=True)
    assert w.run_until(30.0, engaged)
    w.run_until(60.0)
    w.target_link_up = False
    t_cut = w.t_s
    assert w.run_until(t_cut + 12.0, lambda w: w.state == "COASTING")
    assert 9.0 < w.t_s - t_cut <= 11.5  # the estimator's 10 s timeout (last sample up to 1 s before the cut)
    est = w.engine.guidance.estimator.estimate(w.t_s)
    assert est.status == "coasting" and np.linalg.norm(est.vel_ned_m_s) > 0.5  # the prediction goes on
    assert sent_setpoints(w, w.t_s + 5.0) > 40  # streaming on the prediction
    assert w.run_until(t_cut + 61.5, lambda w: w.state == "TARGET_LOST")  # the coast: 50 s at most
    lost_at = w.t_s
    est = w.engine.guidance.estimator.estimate(w.t_s)
    assert est.status == "lost" and np.allclose(est.vel_ned_m_s, 0.0) and est.yaw_rate_rad_s == 0.0
    assert sent_setpoints(w, w.t_s + 5.0) > 40  # still streaming on the fallback
    assert w.run_until(lost_at + 21.0, lambda w: w.state == "HOLDING")
    assert sent_setpoints(w, w.t_s + 5.0) == 0  # stopped: the autopilot's guided timeout holds station
    texts = [t for _, t in w.log.statustexts]
    assert "target not received last 3secs, stopping" in texts
    w.target_link_up = True
    assert w.run_until(w.t_s + 3.0, engaged)
    reasons = [line for _, line in w.log.events]
    assert any("ENGAGED -> COASTING" in r for r in reasons) and any("COASTING -> TARGET_LOST" in r for r in reasons)
    assert any("TARGET_LOST -> HOLDING" in r for r in reasons)
    assert any(r.startswith("HOLDING -> ENGAGED") for r in reasons)


def test_autopilot_loss_and_return():
    w = World(cfg())
    assert w.run_until(30.0, engaged)
    w.autopilot_link_up = False
    t_cut = w.t_s
    assert w.run_until(t_cut + 4.0, lambda w: w.state == "DISCONNECTED")
    assert w.t_s - t_cut == pytest.approx(3.0, abs=1.1)  # heartbeat timeout 3 s (heartbeats at 1 Hz)
    w.autopilot_link_up = True
    assert w.run_until(w.t_s + 3.0, engaged)  # still armed and guided: resumes


def test_envelope_range_from_target_holds():
    w = World(cfg(safety={"max_range_from_target_m": 35.0}, vehicle_sim={"initial_pos_ned_m": [100.0, -30.0]}))
    assert w.run_until(20.0, lambda w: w.state == "HOLDING")
    assert "range from target" in w.engine.guidance.transitions[-1].reason
    assert w.setpoints_received == 0


def test_standoff_steers_away():
    # a stand-off larger than the path radius: the law is overridden near the target
    w = World(cfg(safety={"min_standoff_m": 30.0}))
    w.run_until(60.0)
    assert w.engine.guidance.standoff_overrides > 0
    tgt = w.target.trajectory.at(w.t_s).pos_ned_m
    assert math.dist(w.vehicle.truth().pos_ned_m[:2], tgt[:2]) > 20.0


def test_restarted_daemon_resumes_only_an_armed_guided_vehicle():
    w = World(cfg())
    assert w.run_until(30.0, engaged)
    # the daemon restarts (new engine, same vehicle): vehicle still armed + guided -> streams again
    w.engine = DaemonEngine(w.cfg, auto_engage=True)
    assert w.run_until(w.t_s + 3.0, engaged)
    assert w.engine.engage_requests_sent == 0
    # the pilot takes over; another restart with --auto-engage finds it armed in HOLD: hands off
    w.pilot_set_mode(HOLD)
    w.engine = DaemonEngine(w.cfg, auto_engage=True)
    w.run_until(w.t_s + 10.0)
    assert w.state == "STANDBY" and w.engine.engage_requests_sent == 0


def test_setpoints_within_limits_every_tick(converged):
    lim = converged.cfg.controller.limits
    for rec in converged.log.ticks:
        mpf = rec.get("mpf")
        if mpf and mpf["u_sent"] is not None:
            v, r = mpf["u_sent"]
            assert lim.speed_min_m_s <= v <= lim.speed_max_m_s
            assert abs(r) <= lim.yaw_rate_max_rad_s


def test_3d_helix_around_a_moving_target_end_to_end():
    """n = 3: the daemon flies a helix about the moving target with the SITL's NED-velocity plant."""
    c = config_from_dict(
        {
            "controller": {"epsilon_m": [1.0, 0.0, 0.0], "k_p": [0.2, 0.2, 0.2]},
            "path": {"type": "helix", "radius_m": 20.0, "climb_per_turn_m": -5.0, "depth_m": 5.0},
            "autopilot_link": {"dialect": "ned_velocity"},
            "vehicle_sim": {"plant": "ned3d", "dialect": "ned_velocity", "initial_pos_ned_m": [90.0, 0.0, 5.0],
                            "initial_heading_rad": -1.57, "fs_pilot_input": 0},
            "target_sim": {"dimensions": 3},
        }
    )
    w = World(c, record=True)
    w.run_until(200.0)
    assert w.state == "ENGAGED"
    assert w.engine.guidance.mpf_error_summary()["rms_last_60s"] < 1.0
    ticks = [r for r in w.log.ticks if r.get("mpf")]
    assert len(ticks[-1]["mpf"]["u_sent"]) == 4  # [v_f, w_x, w_y, w_z]
    depth_start, depth_end = ticks[0]["vehicle"]["pos_ned_m"][2], ticks[-1]["vehicle"]["pos_ned_m"][2]
    assert depth_end > depth_start + 5.0  # descending the helix (z is down)


def test_px4_offboard_auto_engage_streams_first_and_flies_local_ned():
    w = World(cfg(vehicle_sim={"dialect": "px4"}))
    assert w.run_until(40.0, engaged)
    assert w.engine.client.dialect == "px4"
    assert w.vehicle.autopilot.mode_name.upper() == "OFFBOARD"
    w.run_until(w.t_s + 60.0)
    assert w.state == "ENGAGED"
    sp = w.vehicle.autopilot.last_setpoint
    assert sp is not None


def test_ground_station_sees_state_changes_and_named_values(converged):
    w = converged
    got = w.received_by_vehicle
    assert got["HEARTBEAT"] >= 200  # the companion's own 1 Hz heartbeat
    assert got["STATUSTEXT"] >= 2  # at least DISCONNECTED -> STANDBY and STANDBY -> ENGAGED
    engaged_s = next(t for t, line in w.log.events if "-> ENGAGED" in line)
    streaming_s = w.t_s - engaged_s
    assert got["NAMED_VALUE_FLOAT"] == pytest.approx(2 * streaming_s, abs=6)  # rmpf_err + rmpf_gdot at 1 Hz


def test_commands_ramp_up_when_engaging():
    """A pivot vehicle: the whole command scales up from 0 over the ramp."""
    w = World(cfg(vehicle={"steering": "pivot"}), record=True, codec=False)
    w.run_until(30.0)
    ramp_s = w.cfg.safety.engage_ramp_s
    ticks = [r for r in w.log.ticks if r.get("mpf")]
    t0 = ticks[0]["t"]
    for r in ticks:
        if r["t"] - t0 >= ramp_s:
            break
        alpha = (r["t"] - t0) / ramp_s
        v_sat, w_sat = r["mpf"]["u_sat"]
        v, w_ = r["mpf"]["u_sent"]
        assert abs(w_) <= alpha * abs(w_sat) + 1e-5  # the log rounds to 1e-6
        assert v <= max(alpha * v_sat, w.cfg.controller.limits.speed_min_m_s) + 1e-5


def test_rudder_ramp_keeps_the_speed_its_turn_needs(converged):
    """A rudder vehicle: only the speed above v_turn(w) ramps; every command keeps its turn authority."""
    v_full, w_max = converged.cfg.vehicle.full_authority_speed_m_s, converged.cfg.controller.limits.yaw_rate_max_rad_s
    ticks = [r for r in converged.log.ticks if r.get("mpf")]
    t0 = ticks[0]["t"]
    for r in ticks:
        if r["t"] - t0 >= converged.cfg.safety.engage_ramp_s:
            break
        v, w_ = r["mpf"]["u_act"]
        assert abs(w_) <= w_max * min(1.0, v / v_full) + 1e-5
        assert v <= v_full * abs(w_) / w_max + (r["t"] - t0) / converged.cfg.safety.engage_ramp_s * 2.5 + 1e-5


def test_px4_pilot_hand_over_without_auto_engage():
    """PX4 refuses OFFBOARD without a setpoint stream: standing by, the daemon streams stop setpoints."""
    w = World(cfg(vehicle_sim={"dialect": "px4"}), auto_engage=False)
    w.run_until(5.0)
    assert w.state == "STANDBY" and w.engine.engage_requests_sent == 0
    w.pilot_arm(True)
    w.pilot_set_mode(6)  # the pilot selects OFFBOARD (PX4: param2 = main mode 6)
    assert w.run_until(w.t_s + 3.0, engaged)
    assert w.vehicle.autopilot.mode_name.upper() == "OFFBOARD"


def test_world_without_the_codec_flies_the_same_run():
    """``World(codec=False)`` hands message objects across: the same engagement, commands and
    error as packing and parsing every frame (MAVLink carries float32, hence the tolerance)."""
    runs = {}
    for codec in (True, False):
        w = World(cfg(), record=True, codec=codec)
        w.run_until(90.0)
        runs[codec] = w
    a, b = runs[True], runs[False]
    assert a.state == b.state == "ENGAGED"
    assert a.setpoints_received == b.setpoints_received and a.received_by_vehicle == b.received_by_vehicle
    assert [line for _, line in a.log.events] == [line for _, line in b.log.events]
    assert [text for _, text in a.log.statustexts] == [text for _, text in b.log.statustexts]
    ea = np.array([r["mpf"]["e_norm_m"] for r in a.log.ticks if "mpf" in r])
    eb = np.array([r["mpf"]["e_norm_m"] for r in b.log.ticks if "mpf" in r])
    assert ea.shape == eb.shape and ea.size > 500
    assert np.max(np.abs(ea - eb)) < 1e-3
    assert abs(a.true_mpf_error_m() - b.true_mpf_error_m()) < 1e-3


def test_world_without_the_codec_refuses_what_needs_bytes():
    with pytest.raises(ValueError, match="codec"):
        World(cfg(), codec=False, signing_key=b"k" * 32)
    w = World(cfg(), codec=False)
    with pytest.raises(ValueError, match="codec"):
        w.inject_to_daemon(b"\xfd\x00")
    with pytest.raises(ValueError, match="codec"):
        w.inject_to_vehicle(b"\xfd\x00")


@pytest.mark.parametrize("codec", [True, False])
def test_leaping_from_event_to_event_is_the_same_run_as_stepping(codec):
    """``run_until`` without ``until`` leaps between events; the run is identical to stepping."""
    stepped, leapt = World(cfg(), record=True, codec=codec), World(cfg(), record=True, codec=codec)
    stepped.run_until(45.0, until=lambda w: False)  # until: one integration step at a time
    leapt.run_until(45.0)
    assert leapt.clock.now_s == stepped.clock.now_s and leapt.state == stepped.state == "ENGAGED"
    assert leapt.log.ticks == stepped.log.ticks and len(leapt.log.ticks) == 451
    assert leapt.log.events == stepped.log.events and leapt.log.statustexts == stepped.log.statustexts
    assert leapt.log.truth == stepped.log.truth and leapt.log.target_truth == stepped.log.target_truth
    assert leapt.received_by_vehicle == stepped.received_by_vehicle
