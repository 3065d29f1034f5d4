"""Steering identification, arming order and the height hold, in lockstep with the bundled SITL.

Everything with no configuration beyond what each test names (the defaults must work together).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.config import Config, config_from_dict
from rmpf_link.guidance.engine import DaemonEngine
from sim.worlds.lockstep import World

ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM


def engaged(w: World) -> bool:
    return w.state == "ENGAGED"


def statustexts(w: World, prefix: str) -> list[str]:
    return [text for _, _, text in w.log.sent_statustexts if text.startswith(prefix)]


@pytest.mark.parametrize(
    "vehicle_sim, expected, why",
    [
        ({}, "rudder", "SERVO1_FUNCTION 26"),
        ({"plant": "unicycle"}, "pivot", "SERVO1_FUNCTION 73"),
        ({"dialect": "px4"}, "rudder", "steering not readable"),
        ({"plant": "multicopter", "dialect": "px4", "initial_pos_ned_m": [100.0, -30.0, -10.0]}, "holonomic", "multirotor"),
        ({"plant": "multicopter", "dialect": "ardupilot", "initial_pos_ned_m": [100.0, -30.0, -10.0]}, "holonomic", "multirotor"),
        ({"plant": "ackermann"}, "rudder", "ground rover: SERVO1_FUNCTION 26"),
    ],
)
def test_auto_picks_the_class_from_the_autopilot(vehicle_sim, expected, why):
    w = World(config_from_dict({"vehicle_sim": vehicle_sim}), codec=False, record=True)
    w.run_until(8.0)
    g = w.engine.guidance
    assert g.steering == expected
    summary = w.engine.summary(8.0)["steering"]
    assert summary["class"] == expected and why in summary["reason"] and summary["refused"] is None
    assert any(why in text for text in statustexts(w, f"RMPF steering {expected}"))


def test_rudder_until_identified_then_pivot():
    """Before the parameters are read the daemon assumes a rudder; the skid outputs make it a pivot."""
    w = World(config_from_dict({"vehicle_sim": {"plant": "unicycle"}}), codec=False, record=True)
    assert w.engine.guidance.steering == "rudder"
    w.run_until(3.0)
    assert w.engine.guidance.steering == "pivot"


def test_rudder_boat_never_receives_a_turn_without_way_on():
    """The default boat with the target behind it: every setpoint with a turn has forward speed."""
    cfg = config_from_dict({"vehicle_sim": {"initial_pos_ned_m": [90.0, 0.0], "initial_heading_rad": 0.0}})
    w = World(cfg, codec=False, record=True)
    w.run_until(90.0)
    sent = [r["mpf"]["u_sent"] for r in w.log.ticks if r.get("mpf") and r["mpf"]["u_sent"]]
    assert len(sent) > 500
    for v, r in sent:
        assert not (v <= 1e-6 and abs(r) > 1e-6)
    assert w.engine.guidance.actuation_ticks["turn_behind"] > 0
    assert w.true_mpf_error_m() < 1.5


def test_arms_only_once_the_heartbeat_shows_the_guided_mode():
    """An ArduSub-like vehicle: arms freely in MANUAL, refuses GUIDED for its first 20 s."""
    cfg = config_from_dict(
        {"vehicle_sim": {"guided_ready_s": 20.0, "arm_requires_position": False, "nav_ready_s": 1.0}}
    )
    w = World(cfg, codec=False, record=True)
    arms_before_guided = 0
    armed_outside_guided = 0
    vehicle_handle = w.vehicle.handle
    hb_guided = {"seen": False}

    def watch(msg, t_s=None):
        nonlocal arms_before_guided
        if msg.get_type() == "COMMAND_LONG" and msg.command == ARM and msg.param1 == 1.0 and not hb_guided["seen"]:
            arms_before_guided += 1
        return vehicle_handle(msg, t_s)

    w.vehicle.handle = watch  # type: ignore[method-assign]
    while w.t_s < 40.0:
        w.run_until(w.t_s + 0.1)
        hb_guided["seen"] |= w.engine.client.guided
        tr = w.vehicle.truth()
        if tr.armed and tr.mode != "GUIDED":
            armed_outside_guided += 1
    assert arms_before_guided == 0 and armed_outside_guided == 0
    assert w.engine.engage_requests_sent >= 5  # the mode was asked for again and again, refused until 20 s
    assert w.state == "ENGAGED" and w.vehicle.autopilot.mode_name == "GUIDED"
    first_arm = next(t for t, line in w.log.events if "requesting arm" in line)
    assert first_arm >= 20.0


def test_a_vehicle_it_armed_in_another_mode_is_disarmed_before_engaging():
    """Armed by the daemon, switched out of GUIDED before the first ENGAGED tick: disarmed, and said why."""
    cfg = config_from_dict({"vehicle_sim": {"heartbeat_rate_hz": 1.0}})
    w = World(cfg, codec=False, record=True)
    assert w.run_until(30.0, lambda w: w.vehicle.truth().armed)
    w.pilot_set_mode(0)  # MANUAL, before the daemon has seen the armed heartbeat
    w.run_until(w.t_s + 3.0)
    assert not w.vehicle.truth().armed
    assert w.engine.disarms_sent == 1 and w.state == "STANDBY"
    assert statustexts(w, "RMPF armed by rmpf_link but in mode 0")


def test_a_pilot_take_over_after_engagement_is_never_answered_by_a_disarm():
    w = World(Config(), codec=False, record=True)
    assert w.run_until(30.0, engaged)
    w.run_until(w.t_s + 5.0)
    w.pilot_set_mode(0)
    w.run_until(w.t_s + 5.0)
    assert w.vehicle.truth().armed and w.engine.disarms_sent == 0 and w.state == "STANDBY"


@pytest.mark.parametrize("steering", ["auto", "pivot"])
def test_fixed_wing_is_refused_and_nothing_is_sent(steering):
    e = DaemonEngine(config_from_dict({"vehicle": {"steering": steering}}), auto_engage=True)
    hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_FIXED_WING, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 3, 3)
    hb._header = mav.MAVLink_header(hb.id, srcSystem=1, srcComponent=1)
    sent = []
    for k in range(50):
        e.on_autopilot(hb, 0.1 * k)
        out = e.tick(0.1 * k)
        sent.extend(out.messages)
    assert e.refusal and "fixed-wing" in e.refusal
    kinds = {m.get_type() for m in sent}
    assert "SET_POSITION_TARGET_LOCAL_NED" not in kinds
    assert not [m for m in sent if m.get_type() == "COMMAND_LONG" and m.command in (ARM, mav.MAV_CMD_DO_SET_MODE)]
    texts = [m.text for m in sent if m.get_type() == "STATUSTEXT"]
    assert any("RMPF refused" in (t if isinstance(t, str) else t.decode()) for t in texts)
    assert e.summary(5.0)["steering"]["refused"] == e.refusal


def test_multicopter_in_planar_mode_holds_the_height_it_was_engaged_at():
    """PX4 quadrotor at 10 m, a 0.03 m/s vertical disturbance, 300 s of planar following: within +-1 m."""
    cfg = config_from_dict(
        {
            "vehicle_sim": {
                "plant": "multicopter",
                "dialect": "px4",
                "initial_pos_ned_m": [100.0, -30.0, -10.0],
                "current_ned_m_s": [0.1, 0.1, 0.03],
            }
        }
    )
    w = World(cfg, codec=False, record=True)
    assert w.run_until(30.0, engaged)
    t_engaged = w.t_s
    heights = []
    while w.t_s < t_engaged + 300.0:
        w.run_until(w.t_s + 1.0)
        heights.append(-w.vehicle.truth().pos_ned_m[2])
    assert w.state == "ENGAGED"
    assert max(abs(h - 10.0) for h in heights) <= 1.0
    assert w.engine.guidance.mpf_error_summary()["rms_last_60s"] < 1.0
    sp = w.vehicle.autopilot.last_setpoint
    assert sp is not None and sp["type_mask"] == 1472  # the z position held, x/y the integral of the velocity sent


def test_multicopter_without_the_height_hold_would_drift():
    """The same vehicle given velocity alone (vz = 0, z ignored) drifts with the disturbance: why the hold exists."""
    cfg = config_from_dict(
        {
            "vehicle": {"steering": "pivot"},  # a planar class that does not hold the height
            "vehicle_sim": {
                "plant": "multicopter",
                "dialect": "px4",
                "initial_pos_ned_m": [100.0, -30.0, -10.0],
                "current_ned_m_s": [0.1, 0.1, 0.03],
            },
        }
    )
    w = World(cfg, codec=False)
    assert w.run_until(30.0, engaged)
    w.run_until(w.t_s + 120.0)
    assert abs(-w.vehicle.truth().pos_ned_m[2] - 10.0) > 2.0
    assert math.isfinite(w.true_mpf_error_m()) and np.isfinite(w.engine.guidance.last_error_m)


def test_a_stray_heartbeat_of_another_type_does_not_change_the_class():
    """Once identified, a forged or stray HEARTBEAT (another MAV_TYPE, same ids) changes nothing."""
    w = World(Config(), codec=False, record=True)
    assert w.run_until(30.0, engaged)
    fake = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_FIXED_WING, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 3, 3)
    fake._header = mav.MAVLink_header(fake.id, srcSystem=1, srcComponent=1)
    w.engine.on_autopilot(fake, w.t_s)
    w.run_until(w.t_s + 5.0)
    assert w.engine.guidance.steering == "rudder" and w.engine.refusal is None and w.state == "ENGAGED"
