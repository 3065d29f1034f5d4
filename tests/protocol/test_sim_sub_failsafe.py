"""The SITL's ArduSub pilot-input failsafe (FS_PILOT_INPUT, FS_PILOT_TIMEOUT 3 s), as strict as ArduSub's."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.config.sim import VehicleSimConfig
from sim.vehicle import Vehicle
from tests.protocol.test_sim_autopilot import command, from_gcs


def sub(fs: int) -> Vehicle:
    cfg = VehicleSimConfig(dialect="ned_velocity", plant="ned3d", initial_pos_ned_m=(0.0, 0.0, 5.0), nav_ready_s=0.0, fs_pilot_input=fs)
    v = Vehicle(cfg, 0.0)
    command(v, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    assert v.autopilot.armed
    return v


def texts(msgs: list[mav.MAVLink_message]) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


def pilot(v: Vehicle) -> None:
    v.handle(from_gcs(mav.MAVLink_manual_control_message(1, 0, 0, 500, 0, 0)))


def test_it_disarms_3_s_after_arming_without_a_pilot():
    v = sub(2)
    assert "Lost manual control" not in texts(v.advance(2.9)) and v.autopilot.armed
    assert "Lost manual control" in texts(v.advance(3.2))
    assert not v.autopilot.armed and v.autopilot.counters["failsafes"] == 1


def test_a_pilot_sending_manual_control_keeps_it_armed_until_the_input_stops():
    v = sub(2)
    for k in range(1, 11):
        v.advance(float(k))
        pilot(v)
    assert v.autopilot.armed and v.autopilot.counters["rx_manual_control"] == 10
    v.advance(12.9)
    assert v.autopilot.armed  # 2.9 s after the last input
    assert "Lost manual control" in texts(v.advance(13.2)) and not v.autopilot.armed


@pytest.mark.parametrize("fs, armed_after", [(1, True), (0, True)])
def test_warn_only_or_off(fs, armed_after):
    v = sub(fs)
    msgs = v.advance(20.0)
    assert v.autopilot.armed is armed_after
    assert texts(msgs).count("Lost manual control") == (1 if fs == 1 else 0)  # warned once, not every step


def test_param_set_turns_it_off_as_on_a_real_rov():
    v = sub(2)
    v.handle(from_gcs(mav.MAVLink_param_set_message(1, 1, b"FS_PILOT_INPUT", 0.0, mav.MAV_PARAM_TYPE_INT8)))
    v.advance(20.0)
    assert v.autopilot.armed
