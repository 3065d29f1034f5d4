"""Autopilot-link faults in closed loop (in-process, simulated clock): heartbeat loss, link loss,
reboot, pilot take-over / hand-over, guided-timeout interplay, telemetry gaps.

For each: the behaviour, the log line and STATUSTEXT with the reason, the counters, and the
recovery time (reported in docs/robustness.md).
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from sim.worlds.lockstep import World
from sim.vehicle import Vehicle
from tests.lockstep.test_faults_target import TRACK_ERR_M, config, run_ticks, sent_texts, transitions, world

HOLD, GUIDED = 4, 15
ENGAGED_TEXT = "RMPF ENGAGED: armed, guided and target tracked"
STOP_TEXT = "target not received last 3secs, stopping"  # the autopilot's own (ArduPilot GUID_TIMEOUT)


@pytest.fixture
def flying() -> World:
    """Engaged and converged: 40 s into the boat scenario."""
    w = world(config())
    w.run_until(40.0)
    assert w.state == "ENGAGED"
    return w


def until(w: World, pred, within_s: float) -> float:
    """Run until ``pred`` holds (at most ``within_s``); the time it took."""
    t0 = w.t_s
    assert w.run_until(t0 + within_s, pred), f"not within {within_s} s; state {w.state}"
    return w.t_s - t0


def state_is(s: str):
    return lambda w: w.state == s


def setpoints_during(w: World, duration_s: float) -> int:
    n = w.setpoints_received
    w.run_until(w.t_s + duration_s)
    return w.setpoints_received - n


# ----------------------------------------------------------------------------- heartbeat and link loss


def test_heartbeat_loss_alone_stops_streaming_and_resumes_on_its_return(flying):
    w = flying
    w.deliver_to_daemon = lambda m: m.get_type() != "HEARTBEAT"  # telemetry still flows
    t_cut = w.t_s
    dt = until(w, state_is("DISCONNECTED"), 5.0)
    hb_timeout = w.cfg.autopilot_link.heartbeat_timeout_s
    assert hb_timeout < dt <= hb_timeout + 1.0 + 0.11  # the last heartbeat was up to 1 s before the cut
    assert transitions(w, t_cut) == [(w.t_s, "ENGAGED -> DISCONNECTED: autopilot heartbeat lost")]
    assert (w.t_s, 4, "RMPF DISCONNECTED: autopilot heartbeat lost") in sent_texts(w)  # WARNING
    assert setpoints_during(w, 5.0) == 0
    assert STOP_TEXT in [x for t, x in w.log.statustexts if t > t_cut]  # the autopilot holds by itself
    w.deliver_to_daemon = None
    back = until(w, state_is("ENGAGED"), 2.0)
    assert back <= 1.0 + 1e-9  # the next 1 Hz heartbeat
    assert transitions(w)[-1][1] == "DISCONNECTED -> ENGAGED: armed, guided and target tracked"
    assert (w.t_s, 6, ENGAGED_TEXT) in sent_texts(w)  # INFO
    assert setpoints_during(w, 2.0) == 20


@pytest.mark.parametrize("outage_s", [5.0, 30.0, 120.0])
def test_autopilot_link_loss_and_return(flying, outage_s):
    w = flying
    w.autopilot_link_up = False
    t_cut = w.t_s
    w.run_until(t_cut + outage_s)
    lines = [x for _, x in transitions(w, t_cut)]
    # telemetry stops first (pose timeout 1 s), then the heartbeat timeout (3 s): fail safe, quiet
    assert lines == ["ENGAGED -> STANDBY: vehicle pose stale (no LOCAL_POSITION_NED/ATTITUDE)",
                     "STANDBY -> DISCONNECTED: autopilot heartbeat lost"]
    t_stale, t_disc = (t for t, _ in transitions(w, t_cut))
    assert t_stale - t_cut == pytest.approx(1.1, abs=0.11) and t_disc - t_cut == pytest.approx(3.1, abs=1.0)
    assert w.vehicle.autopilot.counters["guided_timeouts"] == 1  # the boat held station meanwhile
    w.autopilot_link_up = True
    t_back = w.t_s
    t_eng = until(w, state_is("ENGAGED"), 2.0)
    assert t_eng <= 1.0 + 1e-9  # the next 1 Hz heartbeat: still armed + guided, so it resumes
    assert transitions(w)[-1][1] == "DISCONNECTED -> ENGAGED: armed, guided and target tracked"
    assert (w.t_s, 6, ENGAGED_TEXT) in sent_texts(w)
    rows = run_ticks(w, t_back + 120.0)
    t_ok = next(r.t_s for r in rows if r.err_m < TRACK_ERR_M)
    print(f"autopilot link lost {outage_s:g} s: ENGAGED {t_eng:.1f} s after its return, "
          f"error < {TRACK_ERR_M} m after {t_ok - t_back:.1f} s")
    assert t_ok - t_back < 90.0
    assert w.engine.client.counters["reboots"] == 0


# ----------------------------------------------------------------------------- reboot


def reboot(w: World, down_s: float) -> None:
    """The autopilot reboots: silent for ``down_s``, then a fresh Vehicle (disarmed, MANUAL, boot time
    and MAVLink sequence from 0) where the boat drifted to."""
    w.autopilot_link_up = False
    w.run_until(w.t_s + down_s)
    tr = w.vehicle.truth()
    vc = replace(w.cfg.vehicle_sim, initial_pos_ned_m=tuple(tr.pos_ned_m[:2]), initial_heading_rad=tr.heading_rad)
    w.vehicle = Vehicle(vc, t0_s=w.t_s)
    w.autopilot_end.mav.seq = 0
    w.autopilot_link_up = True


@pytest.mark.parametrize("down_s", [1.0, 10.0])
def test_reboot_is_detected_and_never_rearmed_by_the_daemon(flying, down_s):
    w = flying
    requests = w.engine.engage_requests_sent
    t0 = w.t_s
    reboot(w, down_s)
    w.run_until(w.t_s + 30.0)
    c = w.engine.client
    assert c.counters["reboots"] == 1  # time_boot_ms went back
    assert c.view.origin is not None  # re-requested after the reboot (MAV_CMD_REQUEST_MESSAGE 49)
    lines = [x for _, x in transitions(w, t0)]
    assert lines[-1].endswith("-> STANDBY: vehicle disarmed")
    if down_s > w.cfg.autopilot_link.heartbeat_timeout_s:
        assert "STANDBY -> DISCONNECTED: autopilot heartbeat lost" in lines
    assert "RMPF STANDBY: vehicle disarmed" in [x for _, _, x in sent_texts(w, t0)]
    # auto-engage is for start-up only: a rebooted vehicle is the pilot's to arm again
    assert w.engine.engage_requests_sent == requests and not w.vehicle.truth().armed
    assert w.vehicle.autopilot.mode_name == "MANUAL" and w.state == "STANDBY"
    assert setpoints_during(w, 5.0) == 0
    # the pilot arms and hands over: it engages on the next heartbeat
    w.pilot_arm(True)
    w.pilot_set_mode(GUIDED)
    assert until(w, state_is("ENGAGED"), 2.0) <= 1.0 + 1e-9
    assert setpoints_during(w, 5.0) == 50


# ----------------------------------------------------------------------------- pilot


@pytest.mark.parametrize("coast_s, silent_state", [(None, "COASTING"), (0.0, "TARGET_LOST")])
def test_take_over_while_target_silent_then_hand_over_then_disarm(coast_s, silent_state):
    """A take-over while the target is silent: coasting on its prediction (the default), or on the paper's fallback."""
    w = world(config(estimator={"coast_s": coast_s}))
    w.run_until(40.0)
    requests = w.engine.engage_requests_sent  # the start-up ones
    w.target_link_up = False
    assert until(w, state_is(silent_state), 12.0)
    w.pilot_set_mode(HOLD)  # take-over while the target is silent
    t_take = w.t_s
    dt = until(w, state_is("STANDBY"), 2.0)
    assert dt <= 1.0 + 1e-9  # the next heartbeat; setpoints meanwhile are ignored outside GUIDED
    assert transitions(w)[-1][1] == f"{silent_state} -> STANDBY: vehicle not in the guided mode"
    assert "RMPF STANDBY: vehicle not in the guided mode" in [x for _, _, x in sent_texts(w, t_take)]
    ignored = w.vehicle.autopilot.counters["setpoints_ignored"]
    assert ignored <= 10
    assert setpoints_during(w, 10.0) == 0
    w.target_link_up = True
    w.run_until(w.t_s + 3.0)
    assert w.state == "STANDBY" and w.engine.engage_requests_sent == requests  # never undoes a take-over
    w.pilot_set_mode(GUIDED)  # hand-over
    assert until(w, state_is("ENGAGED"), 2.0) <= 1.0 + 1e-9
    assert transitions(w)[-1][1] == "STANDBY -> ENGAGED: armed, guided and target tracked"
    w.run_until(w.t_s + 5.0)
    w.pilot_arm(False)
    assert until(w, state_is("STANDBY"), 2.0) <= 1.0 + 1e-9
    assert transitions(w)[-1][1] == "ENGAGED -> STANDBY: vehicle disarmed"
    assert setpoints_during(w, 5.0) == 0


# ----------------------------------------------------------------------------- guided timeout


def test_guided_timeout_interplay_holding_lets_the_autopilot_hold_then_resumes():
    """COASTING and TARGET_LOST stream (no autopilot timeout); HOLDING stops, so GUID_TIMEOUT stops the boat;
    the first setpoint after it is taken without a mode change."""
    w = world(config(safety={"hold_timeout_s": 10.0}))
    w.run_until(40.0)
    w.target_link_up = False
    assert until(w, state_is("COASTING"), 12.0)
    assert until(w, state_is("TARGET_LOST"), w.cfg.estimator.coast_for("rmpf") + 0.2)
    ap = w.vehicle.autopilot
    assert until(w, state_is("HOLDING"), 11.0) == pytest.approx(10.0, abs=0.11)
    assert ap.counters["guided_timeouts"] == 0  # the coast and the fallback kept the stream alive
    t_hold = w.t_s
    w.run_until(t_hold + 10.0)
    assert ap.counters["guided_timeouts"] == 1 and ap.guided_submode == "loiter"
    assert [t for t, x in w.log.statustexts if x == STOP_TEXT][0] - t_hold == pytest.approx(2.92, abs=0.11)
    w.target_link_up = True
    assert until(w, state_is("ENGAGED"), 2.0) <= 1.0 + 1e-9
    w.run_until(w.t_s + 1.0)
    assert ap.guided_submode == "turn_rate_and_speed" and ap.mode_name == "GUIDED"
    assert ap.counters["guided_timeouts"] == 1


# ----------------------------------------------------------------------------- telemetry gaps


@pytest.mark.parametrize("gap_s", [0.5, 2.0, 5.0])
def test_telemetry_gap(flying, gap_s):
    w = flying
    ap = w.vehicle.autopilot
    w.deliver_to_daemon = lambda m: m.get_type() != "LOCAL_POSITION_NED"
    t_cut = w.t_s
    w.run_until(t_cut + gap_s)
    w.deliver_to_daemon = None
    t_back = w.t_s
    pose_timeout = w.cfg.daemon.pose_timeout_s
    if gap_s < pose_timeout:
        assert not transitions(w, t_cut)  # rides through on the last pose
    else:
        t_stale, line = transitions(w, t_cut)[0]
        assert line == "ENGAGED -> STANDBY: vehicle pose stale (no LOCAL_POSITION_NED/ATTITUDE)"
        assert t_stale - t_cut == pytest.approx(pose_timeout + 0.1, abs=0.11)
        assert (t_stale, 6, "RMPF STANDBY: vehicle pose stale (no LOCAL_POSITION_NED/ATTITUDE)") in sent_texts(w)
        assert until(w, state_is("ENGAGED"), 1.0) <= 0.1 + 1e-9  # the first LOCAL_POSITION_NED after it
        assert transitions(w)[-1][1] == "STANDBY -> ENGAGED: armed, guided and target tracked"
    # the autopilot's GUID_TIMEOUT fires only if the stream paused longer than 3 s
    assert ap.counters["guided_timeouts"] == (1 if gap_s - pose_timeout > w.cfg.vehicle_sim.guided_timeout_s else 0)
    w.run_until(t_back + 2.0)
    assert w.state == "ENGAGED"
