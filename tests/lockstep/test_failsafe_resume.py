"""Resume after an autopilot failsafe in closed loop (in-process, simulated clock, the MAVLink codec on).

The default daemon flies the default SITL boat (ArduPilot Rover) or a PX4 boat; the SITL's GPS goes
off and on (:meth:`~sim.worlds.lockstep.World.set_gps`), ground stations act through
:meth:`~sim.worlds.lockstep.World.pilot_set_mode` / ``pilot_arm``. What the operator sees (log lines,
STATUSTEXTs) and what goes to ``summary.json`` are checked with the behaviour.
"""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.config import Config, config_from_dict
from sim.worlds.lockstep import World

HOLD, GUIDED, MANUAL = 4, 15, 0
LOST_AT_S, BACK_AT_S = 60.0, 80.0


def config(resume: bool = True, **vehicle_sim: Any) -> Config:
    return config_from_dict({
        "target_sim": {"trajectory": "loiter_exact"},
        "safety": {"resume_after_failsafe": resume},
        "vehicle_sim": vehicle_sim,
    })  # fmt: skip


def gps_glitch(w: World, back_at_s: float = BACK_AT_S) -> None:
    w.run_until(LOST_AT_S)
    assert w.state == "ENGAGED"
    w.set_gps(False)
    w.run_until(back_at_s)
    w.set_gps(True)


def notes(w: World) -> list[str]:
    return [line for _, line in w.log.events if line.startswith(("failsafe:", "warning: failsafe:"))]


def told(w: World) -> list[tuple[int, str]]:
    return [(sev, text) for _, sev, text in w.log.sent_statustexts if text.startswith("RMPF") and "ENGAGED" not in text
            and "STANDBY" not in text and "steering" not in text]  # fmt: skip


def tap(w: World) -> None:
    """Keep every frame on the wire from now on."""
    w.wiretap = []


def mode_and_arm_commands(w: World) -> list[tuple[int, float]]:
    """(command, param1) of every DO_SET_MODE and ARM_DISARM the daemon sent since :func:`tap`."""
    parser = mav.MAVLink(None)
    msgs = [m for d, raw in w.wiretap or [] if d == "to_vehicle" for m in parser.parse_buffer(raw) or []]
    return [(m.command, m.param1) for m in msgs if m.get_type() == "COMMAND_LONG"
            and m.command in (mav.MAV_CMD_DO_SET_MODE, mav.MAV_CMD_COMPONENT_ARM_DISARM)]  # fmt: skip


def test_ardupilot_gps_failsafe_resumed_once_cleared_and_healthy_told_and_counted():
    w = World(config(), auto_engage=True, record=True)
    w.run_until(LOST_AT_S)
    tap(w)
    gps_glitch(w)
    w.run_until(120.0)
    assert w.state == "ENGAGED" and w.vehicle.truth().mode == "GUIDED" and w.vehicle.truth().armed
    assert mode_and_arm_commands(w) == [(mav.MAV_CMD_DO_SET_MODE, 1.0)]  # one mode request, no arm
    # failsafe at 68.3 (HEARTBEAT 69.0); cleared at 82.0; every report healthy from 82.0 (AHRS) -> 10 s -> 92.x
    decisions = w.engine.resume.decisions
    assert [d["decision"] for d in decisions] == ["failsafe", "request", "resumed"]
    assert decisions[0]["t_s"] == pytest.approx(69.0, abs=0.11) and 92.0 <= decisions[1]["t_s"] <= 93.1
    assert decisions[2]["t_s"] - decisions[1]["t_s"] <= 1.05  # the next HEARTBEAT shows GUIDED
    seen = "autopilot failsafe to HOLD (EKF failsafe STATUSTEXT and navigation unhealthy): resuming when it has cleared"
    assert notes(w)[0] == f"warning: failsafe: {seen}"
    texts = told(w)
    assert (4, f"RMPF {seen}") in texts  # WARNING
    assert any(sev == 6 and text.startswith("RMPF failsafe cleared, navigation healthy for 10 s: requesting the guided mode (1/3)")
               for sev, text in texts)  # fmt: skip
    assert any(text.startswith("RMPF resumed: back in the guided mode") for _, text in texts)
    s = w.engine.summary(120.0)["failsafe_resume"]
    assert (s["enabled"], s["failsafes"], s["mode_requests"], s["resumes"], s["pilot_mode_changes"]) == (True, 1, 1, 1, 0)
    assert w.vehicle.autopilot.counters["ekf_failsafes"] == 1


def test_default_config_reports_the_failsafe_and_leaves_the_vehicle_in_hold():
    w = World(config(resume=False), auto_engage=True, record=True)
    w.run_until(LOST_AT_S)
    tap(w)
    gps_glitch(w)
    w.run_until(140.0)
    assert w.state == "STANDBY" and w.vehicle.truth().mode == "HOLD" and w.vehicle.truth().armed
    assert mode_and_arm_commands(w) == []  # no mode asked for, nothing armed
    assert notes(w) == ["warning: failsafe: autopilot failsafe to HOLD (EKF failsafe STATUSTEXT and navigation unhealthy): "
                        "not resuming (safety.resume_after_failsafe is off)"]  # fmt: skip
    s = w.engine.summary(140.0)["failsafe_resume"]
    assert (s["enabled"], s["failsafes"], s["mode_requests"], s["resumes"]) == (False, 1, 0, 0)


def test_a_ground_station_hold_is_never_undone():
    w = World(config(), auto_engage=True, record=True)
    w.run_until(LOST_AT_S)
    w.pilot_set_mode(HOLD)
    w.run_until(150.0)
    assert w.state == "STANDBY" and w.vehicle.truth().mode == "HOLD"
    assert [d["decision"] for d in w.engine.resume.decisions] == ["pilot"]
    assert notes(w) == ["failsafe: HOLD selected by a pilot or ground station (no failsafe STATUSTEXT): not resuming"]


def test_a_pilot_taking_it_during_the_failsafe_wins():
    w = World(config(), auto_engage=True, record=True)
    gps_glitch(w)
    w.run_until(85.0)  # cleared at 82; the daemon waits for 10 s of health
    w.pilot_set_mode(MANUAL)
    w.run_until(140.0)
    assert w.vehicle.truth().mode == "MANUAL" and w.state == "STANDBY"
    assert [d["decision"] for d in w.engine.resume.decisions] == ["failsafe", "abandoned"]
    assert notes(w)[-1] == "warning: failsafe: not resuming: the mode changed to MANUAL during the failsafe (a pilot or ground station)"


def test_disarmed_during_the_failsafe_is_never_rearmed():
    w = World(config(), auto_engage=True, record=True)
    gps_glitch(w)
    w.run_until(75.0)
    tap(w)
    w.pilot_arm(False)
    w.run_until(140.0)
    assert not w.vehicle.truth().armed and w.vehicle.truth().mode == "HOLD"
    assert [d["decision"] for d in w.engine.resume.decisions] == ["failsafe", "abandoned"]
    assert mode_and_arm_commands(w) == []  # the daemon neither re-arms it nor asks for a mode


def test_without_auto_engage_a_pilots_hand_over_is_resumed_too():
    w = World(config(), auto_engage=False, record=True)
    w.run_until(5.0)
    w.pilot_arm(True)
    w.pilot_set_mode(GUIDED)  # the pilot hands the vehicle over
    gps_glitch(w)
    w.run_until(120.0)
    assert w.state == "ENGAGED" and w.vehicle.truth().mode == "GUIDED"
    assert w.engine.engage_requests_sent == 0 and w.engine.resume.counters["resumes"] == 1


def test_px4_failsafe_told_apart_by_current_mode_and_resumed_to_offboard():
    w = World(config(dialect="px4"), auto_engage=True, record=True)
    gps_glitch(w)
    w.run_until(120.0)
    assert w.state == "ENGAGED" and w.vehicle.truth().mode == "OFFBOARD"
    assert notes(w)[0] == ("warning: failsafe: autopilot failsafe to AUTO_LOITER (CURRENT_MODE: the guided mode is still "
                           "the intended one): resuming when it has cleared")  # fmt: skip
    assert w.engine.resume.counters["resumes"] == 1


def test_px4_ground_station_hold_is_not_resumed():
    w = World(config(dialect="px4"), auto_engage=True, record=True)
    w.run_until(LOST_AT_S)
    w._pilot(176, 1, 4, 3)  # DO_SET_MODE AUTO / LOITER (PX4's Hold): the intended mode becomes it
    w.run_until(120.0)
    assert w.vehicle.truth().mode == "HOLD" and w.state == "STANDBY"
    assert notes(w) == [
        "failsafe: AUTO_LOITER selected by a pilot or ground station (CURRENT_MODE: another mode is intended): not resuming"
    ]
