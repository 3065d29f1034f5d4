"""The companion's MAVLink side: identity, telemetry requests, frames per autopilot, mode truth."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.config import AutopilotLinkConfig
from rmpf_link.model.poses import VehiclePose
from rmpf_link.model.geometry import rot2
from rmpf_link.mavlink.autopilot_client import AutopilotClient
from rmpf_link.mavlink.gcs_messages import c_string
from rmpf_link.mavlink.setpoints import POSITION_REF_LEASH_M, TYPE_MASK_POS_VEL_YAWRATE, TYPE_MASK_VEL_YAWRATE, PositionReference


def from_vehicle(msg, sysid=1, compid=1):
    msg._header = mav.MAVLink_header(msg.id, srcSystem=sysid, srcComponent=compid)
    return msg


def heartbeat(autopilot=mav.MAV_AUTOPILOT_ARDUPILOTMEGA, mav_type=mav.MAV_TYPE_SURFACE_BOAT, armed=True, mode=15):
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return from_vehicle(mav.MAVLink_heartbeat_message(mav_type, autopilot, base, mode, 4, 3))


def test_identity_heartbeat_and_requests():
    c = AutopilotClient(AutopilotLinkConfig(telemetry_rate_hz=20.0))
    out = c.poll(0.0)
    hb = [m for m in out if m.get_type() == "HEARTBEAT"]
    assert hb and hb[0].type == mav.MAV_TYPE_ONBOARD_CONTROLLER and hb[0].autopilot == mav.MAV_AUTOPILOT_INVALID
    assert not [m for m in out if m.get_type() == "COMMAND_LONG"]  # nobody to ask yet
    c.on_message(heartbeat(), 0.1)
    out = c.poll(0.2)
    cmds = [(m.command, m.param1, m.param2) for m in out if m.get_type() == "COMMAND_LONG"]
    assert (mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 50_000) in cmds
    assert (mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, 50_000) in cmds
    assert (mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0) in cmds
    assert c.poll(0.5) == []  # heartbeat at 1 Hz, requests rate-limited
    c.on_message(from_vehicle(mav.MAVLink_gps_global_origin_message(411850000, -87040000, 12000)), 0.6)
    assert math.isclose(c.view.origin.lat_deg, 41.185) and c.view.origin.alt_m == 12.0


def test_mode_truth_from_heartbeat_only():
    c = AutopilotClient(AutopilotLinkConfig())
    c.on_message(heartbeat(armed=False, mode=0), 0.0)
    assert not c.view.armed and not c.guided
    c.on_message(from_vehicle(mav.MAVLink_command_ack_message(mav.MAV_CMD_DO_SET_MODE, 0)), 0.1)
    assert not c.guided  # an ACK is not proof
    c.on_message(heartbeat(armed=True, mode=15), 1.0)
    assert c.view.armed and c.guided
    c.on_message(heartbeat(mav_type=mav.MAV_TYPE_QUADROTOR, mode=4), 2.0)
    assert c.guided  # Copter GUIDED is 4
    c.on_message(heartbeat(autopilot=mav.MAV_AUTOPILOT_PX4, mav_type=mav.MAV_TYPE_QUADROTOR, mode=6 << 16), 3.0)
    assert c.dialect == "px4" and c.guided
    # other systems and components are ignored
    c.on_message(from_vehicle(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), sysid=255), 4.0)
    c.on_message(from_vehicle(mav.MAVLink_heartbeat_message(18, 8, 0, 0, 4, 3), compid=191), 4.0)
    assert c.view.heartbeat_at_s == 3.0


def test_setpoint_frames_per_autopilot():
    pose = VehiclePose(np.zeros(2), rot2(math.pi / 2))  # heading east
    u = np.array([1.5, -0.2])
    ap = AutopilotClient(AutopilotLinkConfig())
    ap.on_message(heartbeat(), 0.0)
    sp = ap.setpoint(u, pose, 1.0)
    assert (sp.coordinate_frame, sp.type_mask) == (mav.MAV_FRAME_BODY_NED, TYPE_MASK_VEL_YAWRATE)
    assert (sp.vx, sp.vy, sp.vz, sp.yaw_rate) == (1.5, 0.0, 0.0, -0.2)
    px4 = AutopilotClient(AutopilotLinkConfig())
    px4.on_message(heartbeat(autopilot=mav.MAV_AUTOPILOT_PX4), 0.0)
    sp = px4.setpoint(u, pose, 1.0)
    assert sp.coordinate_frame == mav.MAV_FRAME_LOCAL_NED
    assert np.allclose([sp.vx, sp.vy, sp.vz], [0.0, 1.5, 0.0], atol=1e-12) and sp.yaw_rate == np.float32(-0.2)
    # the type mask ignores position, acceleration and yaw (bits 0-2, 6-8, 10)
    assert TYPE_MASK_VEL_YAWRATE == 0b101_1100_0111


def test_3d_setpoint_is_the_frames_velocity_with_the_heading_rate_given():
    """3D (docs/3d.md): LOCAL_NED v_f R_v e1 (climbing with the frame) and the heading command's rate, not w_z."""
    from rmpf_link.model.geometry import rot3_from_euler

    pose = VehiclePose(np.zeros(3), rot3_from_euler(0.0, 0.3, math.pi / 2))  # heading east, nose 0.3 rad up
    u = np.array([1.0, 0.0, 0.05, 0.2])
    ap = AutopilotClient(AutopilotLinkConfig(dialect="ned_velocity"), n=3)
    ap.on_message(heartbeat(), 0.0)
    sp = ap.setpoint(u, pose, 1.0, yaw_rate_rad_s=-0.1)
    assert (sp.coordinate_frame, sp.type_mask) == (mav.MAV_FRAME_LOCAL_NED, TYPE_MASK_VEL_YAWRATE)
    assert np.allclose([sp.vx, sp.vy, sp.vz], [0.0, math.cos(0.3), -math.sin(0.3)], atol=1e-6)  # z down: climbing
    assert sp.yaw_rate == np.float32(-0.1)
    assert ap.setpoint(u, pose, 1.0).yaw_rate == np.float32(0.2)  # without it: u_v's last channel


def test_pose_and_reboot_detection():
    c = AutopilotClient(AutopilotLinkConfig())
    c.on_message(from_vehicle(mav.MAVLink_local_position_ned_message(50_000, 1.0, 2.0, 0.0, 0, 0, 0)), 1.0)
    assert c.pose() is None  # attitude still missing
    c.on_message(from_vehicle(mav.MAVLink_attitude_message(50_010, 0, 0, 0.3, 0, 0, 0)), 1.0)
    p = c.pose()
    assert np.allclose(p.pos_ned_m, [1.0, 2.0]) and math.isclose(p.heading_rad, 0.3, rel_tol=1e-6)
    assert c.pose_age_s(1.5) == 0.5
    c.on_message(from_vehicle(mav.MAVLink_local_position_ned_message(1_000, 0.0, 0.0, 0.0, 0, 0, 0)), 2.0)
    assert c.counters["reboots"] == 1 and c.pose() is None


def test_engage_requests():
    c = AutopilotClient(AutopilotLinkConfig())
    c.on_message(heartbeat(armed=False, mode=0), 0.0)
    reqs = [(m.command, m.param1, m.param2) for m in c.engage_requests()]
    assert reqs == [(mav.MAV_CMD_DO_SET_MODE, 1, 15)]  # the guided mode first, never the arm with it
    c.on_message(heartbeat(armed=True, mode=0), 0.5)  # armed by someone else in MANUAL: still the mode only
    assert [m.command for m in c.engage_requests()] == [mav.MAV_CMD_DO_SET_MODE]
    c.on_message(heartbeat(armed=False, mode=15), 0.8)  # the HEARTBEAT shows GUIDED: now the arm
    assert [(m.command, m.param1) for m in c.engage_requests()] == [(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)]
    c.on_message(heartbeat(armed=True, mode=15), 1.0)
    assert c.engage_requests() == []


def test_param_reads_until_answered_or_timed_out():
    c = AutopilotClient(AutopilotLinkConfig())
    c.on_message(heartbeat(armed=False, mode=0), 0.0)
    c.request_params(("SERVO1_FUNCTION", "SERVO3_FUNCTION"))
    assert not c.params_done(0.0)
    names = [m.param_id for m in c.poll(0.0) if m.get_type() == "PARAM_REQUEST_READ"]
    assert sorted(n if isinstance(n, str) else n.decode() for n in names) == ["SERVO1_FUNCTION", "SERVO3_FUNCTION"]
    assert not [m for m in c.poll(0.5) if m.get_type() == "PARAM_REQUEST_READ"]  # not before the retry period
    c.on_message(from_vehicle(mav.MAVLink_param_value_message(b"SERVO1_FUNCTION", 26.0, mav.MAV_PARAM_TYPE_INT16, 40, 3)), 1.0)
    assert c.view.params == {"SERVO1_FUNCTION": 26.0}
    c.on_message(heartbeat(armed=False, mode=0), 2.0)
    again = [m.param_id for m in c.poll(2.0) if m.get_type() == "PARAM_REQUEST_READ"]
    assert [n if isinstance(n, str) else n.decode() for n in again] == ["SERVO3_FUNCTION"]
    assert not c.params_done(9.9) and c.params_done(10.0)  # SERVO3 never answered: timed out


def px4_client(n: int = 2) -> AutopilotClient:
    c = AutopilotClient(AutopilotLinkConfig(), n=n)
    c.on_message(heartbeat(autopilot=mav.MAV_AUTOPILOT_PX4, mav_type=mav.MAV_TYPE_QUADROTOR, mode=6 << 16), 0.0)
    return c


def test_px4_multicopter_gets_the_integral_of_its_velocity_as_its_position():
    """x, y follow the commanded velocity's integral, half a tick ahead, whatever the vehicle lags (type_mask 1472)."""
    c = px4_client()
    u = np.array([1.5, 0.1])
    sp = c.setpoint(u, VehiclePose(np.array([10.0, 5.0]), rot2(math.pi / 2)), 1.0, z_m=-10.0)  # heading east
    assert (sp.coordinate_frame, sp.type_mask) == (mav.MAV_FRAME_LOCAL_NED, TYPE_MASK_POS_VEL_YAWRATE)
    assert (sp.x, sp.y, sp.z) == (10.0, 5.0, -10.0)  # the reference starts where the vehicle is
    assert np.allclose([sp.vx, sp.vy, sp.vz, sp.yaw_rate], [0.0, 1.5, 0.0, 0.1], atol=1e-6)
    lagging = VehiclePose(np.array([10.0, 5.05]), rot2(math.pi / 2))  # it moved 0.05 m where it was asked 0.15 m
    sp = c.setpoint(u, lagging, 1.1, z_m=-10.0)
    assert (sp.x, sp.y) == (np.float32(10.0), np.float32(5.0 + 0.15 + 0.05 * 1.5))  # p + h v, then + h/2 v
    assert TYPE_MASK_POS_VEL_YAWRATE == 0b101_1100_0000  # acceleration and yaw ignored


def test_the_reference_is_leashed_and_restarts_after_a_gap():
    ref = PositionReference()
    v = np.array([2.0, 0.0])
    here = np.array([0.0, 0.0])
    for k in range(100):  # a vehicle that does not move at all
        sent = ref.advance(v, here, 0.1 * k)
    assert np.linalg.norm(ref.pos_ned_m - here) == POSITION_REF_LEASH_M
    assert np.allclose(sent, [POSITION_REF_LEASH_M + 0.1, 0.0])  # the leashed point, half a tick ahead
    assert np.array_equal(ref.advance(v, np.array([7.0, 3.0]), 20.0), [7.0, 3.0])  # after a gap: where it is


def test_px4_in_3d_integrates_every_axis_and_the_boat_gets_velocity_only():
    from rmpf_link.model.geometry import rot3_from_euler

    c = px4_client(n=3)
    pose = VehiclePose(np.array([1.0, 2.0, -3.0]), rot3_from_euler(0.0, 0.3, 0.0))
    u = np.array([1.0, 0.0, 0.0, 0.0])
    c.setpoint(u, pose, 1.0, yaw_rate_rad_s=0.0)
    sp = c.setpoint(u, pose, 1.1, yaw_rate_rad_s=0.0)
    assert sp.type_mask == TYPE_MASK_POS_VEL_YAWRATE
    step = 0.15 * np.array([math.cos(0.3), 0.0, -math.sin(0.3)])  # h + h/2 of the climbing velocity
    assert np.allclose([sp.x, sp.y, sp.z], np.array([1.0, 2.0, -3.0]) + step, atol=1e-6)
    boat = AutopilotClient(AutopilotLinkConfig())
    boat.on_message(heartbeat(autopilot=mav.MAV_AUTOPILOT_PX4), 0.0)
    sp = boat.setpoint(np.array([1.0, 0.0]), VehiclePose(np.array([4.0, 4.0]), rot2(0.0)), 1.0)
    assert (sp.type_mask, sp.x, sp.y) == (TYPE_MASK_VEL_YAWRATE, 0.0, 0.0)  # a boat is not sent a position


def test_a_long_statustext_goes_in_chunks_that_share_a_new_id_and_a_short_one_whole():
    """STATUSTEXT: up to 50 bytes one message (id 0); longer, 50-byte chunks with the client's next id, chunk_seq from 0,
    an empty chunk after a multiple of 50 bytes."""
    c = AutopilotClient(AutopilotLinkConfig())
    (short,) = c.statustexts("engaged", mav.MAV_SEVERITY_INFO)
    assert c_string(short.text) == "engaged" and short.id == 0
    first = c.statustexts("x" * 120, mav.MAV_SEVERITY_WARNING)
    assert [len(m.text) for m in first] == [50, 50, 20] and [m.chunk_seq for m in first] == [0, 1, 2]
    assert {m.id for m in first} == {1} and all(m.severity == mav.MAV_SEVERITY_WARNING for m in first)
    c.statustexts("short again")  # a whole message takes no id
    second = c.statustexts("y" * 100)
    assert [len(m.text) for m in second] == [50, 50, 0] and {m.id for m in second} == {2}
