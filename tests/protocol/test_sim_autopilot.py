"""The emulated autopilots through the sans-IO vehicle: message objects in, message objects out."""

from __future__ import annotations

import dataclasses
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.config.sim import VehicleSimConfig
from rmpf_link.model.geodesy import GeoOrigin, ned_to_wgs84
from sim.autopilot.px4 import PX4_HOLD, PX4_MANUAL, PX4_OFFBOARD
from sim.vehicle import Vehicle

GCS = (255, 190)
MASK_VEL_YAW_RATE = 1479  # 0x05C7
MASK_VEL_ONLY = 0x0DC7  # position, acceleration, yaw and yaw rate ignored
MASK_POS_ONLY = 0x0DF8
GUIDED, HOLD, LOITER, MANUAL = 15, 4, 5, 0


def config(**kw: object) -> VehicleSimConfig:
    base = {"nav_ready_s": 2.0, "current_ned_m_s": (0.1, 0.1)}
    base.update(kw)
    return VehicleSimConfig(**base)  # type: ignore[arg-type]


def from_gcs(m: mav.MAVLink_message) -> mav.MAVLink_message:
    m._header.srcSystem, m._header.srcComponent = GCS
    return m


def command(v: Vehicle, cmd: int, *params: float) -> list[mav.MAVLink_message]:
    p = list(params) + [0.0] * (7 - len(params))
    return v.handle(from_gcs(mav.MAVLink_command_long_message(1, 1, cmd, 0, *p)))


def ack_of(replies: list[mav.MAVLink_message], cmd: int) -> int:
    acks = [m for m in replies if m.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1 and acks[0].command == cmd
    assert (acks[0].target_system, acks[0].target_component) == GCS
    return acks[0].result


def texts(msgs: list[mav.MAVLink_message]) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


def of_type(msgs: list[mav.MAVLink_message], name: str) -> list[mav.MAVLink_message]:
    return [m for m in msgs if m.get_type() == name]


def setpoint(frame: int, mask: int, vx: float = 0.0, vy: float = 0.0, vz: float = 0.0, yaw_rate: float = 0.0, **kw: float):
    f = {"x": 0.0, "y": 0.0, "z": 0.0, "yaw": 0.0, "afx": 0.0}
    f.update(kw)
    return from_gcs(
        mav.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, frame, mask, f["x"], f["y"], f["z"], vx, vy, vz, f["afx"], 0.0, 0.0, f["yaw"], yaw_rate
        )
    )


def ready_guided(cfg: VehicleSimConfig | None = None) -> Vehicle:
    """A vehicle past navigation start-up, armed, in GUIDED (as verified by its heartbeat)."""
    v = Vehicle(cfg or config(), 0.0)
    v.advance(2.5)
    assert ack_of(command(v, 400, 1), 400) == 0
    assert ack_of(command(v, 176, 1, GUIDED), 176) == 0
    hb = heartbeat(v)
    assert hb.custom_mode == GUIDED and hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    return v


def heartbeat(v: Vehicle) -> mav.MAVLink_message:
    return v.handle(from_gcs(mav.MAVLink_command_long_message(1, 1, 512, 0, 0, 0, 0, 0, 0, 0, 0)))[1]


# ----------------------------------------------------------------------------- telemetry


def test_heartbeat_identity_and_rate() -> None:
    v = Vehicle(config(), 0.0)
    out = v.advance(10.0)
    hbs = of_type(out, "HEARTBEAT")
    assert 10 <= len(hbs) <= 11
    hb = hbs[0]
    assert (hb.type, hb.autopilot, hb.custom_mode) == (mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, MANUAL)
    assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    times = [m._timestamp for m in hbs[1:]]  # the first one goes out after the first step
    assert all(b - a == pytest.approx(1.0) for a, b in zip(times, times[1:]))


def test_position_streams_wait_for_the_ekf_origin() -> None:
    v = Vehicle(config(), 0.0)
    early = v.advance(1.9)
    assert not of_type(early, "LOCAL_POSITION_NED")
    assert all(m.lat == 0 and m.lon == 0 for m in of_type(early, "GLOBAL_POSITION_INT"))
    assert not of_type(early, "HOME_POSITION")
    status = of_type(early, "SYS_STATUS")[0]
    assert status.onboard_control_sensors_present & mav.MAV_SYS_STATUS_SENSOR_GPS
    assert not status.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS
    late = v.advance(4.0)
    assert "EKF3 IMU0 is using GPS" in texts(late)
    assert of_type(late, "GPS_GLOBAL_ORIGIN") and of_type(late, "HOME_POSITION")
    assert 19 <= len(of_type(late, "LOCAL_POSITION_NED")) <= 21  # 10 Hz from t = 2
    status = of_type(late, "SYS_STATUS")[-1]
    assert status.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS
    lp = of_type(late, "LOCAL_POSITION_NED")[-1]
    assert (lp.x, lp.y, lp.z) == pytest.approx((100.0, -30.0, 0.0))  # disarmed: the current does not act
    gp = of_type(late, "GLOBAL_POSITION_INT")[-1]
    lat, lon, _ = ned_to_wgs84((100.0, -30.0, 0.0), GeoOrigin(41.185, -8.704, 0.0))
    assert (gp.lat, gp.lon) == (round(lat * 1e7), round(lon * 1e7))
    assert of_type(late, "ATTITUDE")[-1].yaw == pytest.approx(0.0)


def test_message_interval_and_data_stream_requests() -> None:
    v = Vehicle(config(nav_ready_s=0.0), 0.0)
    v.advance(1.0)
    assert ack_of(command(v, 511, 30, 20_000), 511) == 0  # ATTITUDE at 50 Hz
    assert ack_of(command(v, 511, 74, -1), 511) == 0  # VFR_HUD off
    assert ack_of(command(v, 511, 9999, 1000), 511) == mav.MAV_RESULT_DENIED
    v.handle(from_gcs(mav.MAVLink_request_data_stream_message(1, 1, mav.MAV_DATA_STREAM_POSITION, 20, 1)))
    out = v.advance(3.0)
    assert 99 <= len(of_type(out, "ATTITUDE")) <= 101
    assert not of_type(out, "VFR_HUD")
    assert 39 <= len(of_type(out, "GLOBAL_POSITION_INT")) <= 41
    reply = command(v, 510, 30)
    assert ack_of(reply, 510) == 0 and of_type(reply, "MESSAGE_INTERVAL")[0].interval_us == 20_000
    assert ack_of(command(v, 511, 30, 0), 511) == 0  # back to the default 10 Hz
    assert 9 <= len(of_type(v.advance(4.0), "ATTITUDE")) <= 11


def test_requested_messages() -> None:
    v = Vehicle(config(), 0.0)
    reply = command(v, 512, 242)
    assert ack_of(reply, 512) == mav.MAV_RESULT_FAILED and len(reply) == 1  # no home before the EKF
    v.advance(2.5)
    for msg_id, name in ((242, "HOME_POSITION"), (49, "GPS_GLOBAL_ORIGIN"), (148, "AUTOPILOT_VERSION"), (0, "HEARTBEAT")):
        reply = command(v, 512, msg_id)
        assert ack_of(reply, 512) == 0 and [m.get_type() for m in reply] == ["COMMAND_ACK", name]
    home = command(v, 512, 242)[1]
    assert (home.latitude, home.longitude) == (411850000, -87040000)
    reply = command(v, 520, 1)
    assert ack_of(reply, 520) == 0
    version = of_type(reply, "AUTOPILOT_VERSION")[0]
    assert version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert version.flight_sw_version >> 24 == 4


def test_every_command_is_acked_unknown_ones_unsupported() -> None:
    v = Vehicle(config(), 0.0)
    assert ack_of(command(v, mav.MAV_CMD_NAV_TAKEOFF), mav.MAV_CMD_NAV_TAKEOFF) == mav.MAV_RESULT_UNSUPPORTED
    other = from_gcs(mav.MAVLink_command_long_message(7, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert v.handle(other) == []  # addressed to another system
    reply = v.handle(from_gcs(mav.MAVLink_command_int_message(1, 1, 0, 176, 0, 0, 1, MANUAL, 0, 0, 0, 0, 0)))
    assert ack_of(reply, 176) == 0


def test_navigation_noise_only_on_the_reported_pose() -> None:
    import statistics

    v = Vehicle(config(nav_ready_s=0.0, nav_noise_pos_std_m=0.5, nav_noise_heading_std_rad=0.02), 0.0)
    out = v.advance(60.0)
    norths = [m.x for m in of_type(out, "LOCAL_POSITION_NED")]
    assert statistics.fmean(norths) == pytest.approx(100.0, abs=0.1)
    assert statistics.pstdev(norths) == pytest.approx(0.5, rel=0.15)
    assert statistics.pstdev([m.yaw for m in of_type(out, "ATTITUDE")]) == pytest.approx(0.02, rel=0.15)
    assert v.truth().pos_ned_m[:2] == (100.0, -30.0) and v.truth().heading_rad == 0.0


# ----------------------------------------------------------------------------- modes and arming


def test_mode_change_before_navigation_is_acked_but_fails() -> None:
    v = Vehicle(config(), 0.0)
    v.advance(1.0)
    reply = command(v, 176, 1, GUIDED)
    assert ack_of(reply, 176) == 0
    assert texts(reply) == ["Flight mode change failed"]
    assert heartbeat(v).custom_mode == MANUAL
    reply = v.handle(from_gcs(mav.MAVLink_set_mode_message(1, 1, LOITER)))
    assert ack_of(reply, mav.MAVLINK_MSG_ID_SET_MODE) == 0 and texts(reply) == ["Flight mode change failed"]
    assert ack_of(command(v, 176, 1, HOLD), 176) == 0  # HOLD needs no position
    assert heartbeat(v).custom_mode == HOLD
    assert ack_of(command(v, 176, 1, 99), 176) == mav.MAV_RESULT_FAILED
    v.advance(2.5)
    reply = v.handle(from_gcs(mav.MAVLink_set_mode_message(1, 1, GUIDED)))
    assert ack_of(reply, 11) == 0 and not texts(reply)
    assert heartbeat(v).custom_mode == GUIDED


def test_arming_refused_until_navigation_ready_then_accepted() -> None:
    v = Vehicle(config(), 0.0)
    v.advance(1.0)
    reply = command(v, 400, 1)
    assert ack_of(reply, 400) == mav.MAV_RESULT_FAILED
    assert texts(reply)[0].startswith("PreArm: ")
    assert not heartbeat(v).base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    v.advance(2.5)
    assert ack_of(command(v, 400, 1), 400) == 0
    hb = heartbeat(v)
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == MANUAL  # arming keeps the mode
    assert ack_of(command(v, 400, 0), 400) == 0
    assert not heartbeat(v).base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED


def test_force_arm_before_navigation() -> None:
    v = Vehicle(config(), 0.0)
    assert ack_of(command(v, 400, 1, 21196), 400) == 0
    assert v.truth().armed


def sub(**kw: object) -> Vehicle:
    base: dict[str, object] = {"dialect": "ned_velocity", "plant": "ned3d", "initial_pos_ned_m": (0.0, 0.0, 5.0), "fs_pilot_input": 0}
    base.update(kw)
    return Vehicle(config(**base), 0.0)


def test_guided_ready_s_sub_refuses_with_failed_and_says_why() -> None:
    v = sub(guided_ready_s=10.0)
    v.advance(5.0)  # navigation ready (2 s), guided not yet
    assert ack_of(command(v, 400, 1), 400) == 0
    reply = command(v, 176, 1, 4)
    assert ack_of(reply, 176) == mav.MAV_RESULT_FAILED
    assert texts(reply) == ["Mode change failed: GUIDED requires position"]
    reply = v.handle(from_gcs(mav.MAVLink_set_mode_message(1, 1, 16)))
    assert ack_of(reply, 11) == mav.MAV_RESULT_FAILED and texts(reply) == ["Mode change failed: POSHOLD requires position"]
    assert ack_of(command(v, 176, 1, 2), 176) == 0  # ALT_HOLD needs no position
    assert heartbeat(v).custom_mode == 2
    v.advance(10.0)
    reply = command(v, 176, 1, 4)
    assert ack_of(reply, 176) == 0 and not texts(reply) and heartbeat(v).custom_mode == 4


def test_sub_refuses_guided_before_navigation_too() -> None:
    v = sub()
    v.advance(1.0)
    reply = command(v, 176, 1, 4)
    assert ack_of(reply, 176) == mav.MAV_RESULT_FAILED and texts(reply) == ["Mode change failed: GUIDED requires position"]
    assert heartbeat(v).custom_mode == 19


def test_guided_ready_s_rover_keeps_its_quirk() -> None:
    v = Vehicle(config(guided_ready_s=10.0), 0.0)
    v.advance(5.0)
    reply = command(v, 176, 1, GUIDED)
    assert ack_of(reply, 176) == 0 and texts(reply) == ["Flight mode change failed"]
    assert heartbeat(v).custom_mode == MANUAL
    v.advance(10.0)
    assert ack_of(command(v, 176, 1, GUIDED), 176) == 0 and heartbeat(v).custom_mode == GUIDED


def test_guided_ready_s_px4_offboard_temporarily_rejected() -> None:
    v = Vehicle(config(dialect="px4", guided_ready_s=10.0), 0.0)
    t = 2.5
    v.advance(t)
    for _ in range(20):  # a 2 s setpoint stream
        t += 0.1
        v.handle(setpoint(1, MASK_VEL_YAW_RATE, vx=0.0, vy=1.0), t)
        v.advance(t)
    reply = v.handle(from_gcs(mav.MAVLink_set_mode_message(1, 1, PX4_OFFBOARD)))
    assert ack_of(reply, 11) == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert texts(reply) == ["Switching to Offboard is currently not available"]
    while t < 10.0:
        t += 0.1
        v.handle(setpoint(1, MASK_VEL_YAW_RATE, vx=0.0, vy=1.0), t)
        v.advance(t)
    assert ack_of(v.handle(from_gcs(mav.MAVLink_set_mode_message(1, 1, PX4_OFFBOARD))), 11) == 0
    assert heartbeat(v).custom_mode == PX4_OFFBOARD


@pytest.mark.parametrize(
    "dialect_kw",
    [{}, {"dialect": "px4"}, {"dialect": "ned_velocity", "plant": "ned3d", "initial_pos_ned_m": (0.0, 0.0, 5.0), "fs_pilot_input": 0}],
    ids=["ardupilot", "px4", "ned_velocity"],
)
def test_arm_requires_position_false_arms_in_manual_before_navigation(dialect_kw: dict[str, object]) -> None:
    v = Vehicle(config(arm_requires_position=False, **dialect_kw), 0.0)
    v.advance(0.5)
    mode = heartbeat(v).custom_mode
    assert ack_of(command(v, 400, 1), 400) == 0
    hb = heartbeat(v)
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == mode
    assert not v.autopilot.nav_ready
    default = Vehicle(config(**dialect_kw), 0.0)
    default.advance(0.5)
    assert ack_of(command(default, 400, 1), 400) != 0 and not default.truth().armed


def test_current_acts_only_while_armed() -> None:
    v = Vehicle(config(nav_ready_s=0.0), 0.0)
    v.advance(10.0)
    assert v.truth().pos_ned_m[:2] == (100.0, -30.0)
    command(v, 400, 1)
    command(v, 176, 1, HOLD)
    v.advance(20.0)
    assert v.truth().pos_ned_m[:2] == pytest.approx((101.0, -29.0), abs=1e-9)


# ----------------------------------------------------------------------------- setpoints (Rover)


@pytest.mark.parametrize("frame", [1, 7, 8, 9])
def test_velocity_and_yaw_rate_setpoint_in_each_frame(frame: int) -> None:
    v = ready_guided(config(current_ned_m_s=(0.0, 0.0)))
    assert v.handle(setpoint(frame, MASK_VEL_YAW_RATE, vx=1.2, vy=0.5, yaw_rate=0.05)) == []
    sp = v.autopilot.last_setpoint
    assert sp is not None and sp["speed_m_s"] == pytest.approx(1.3) and sp["yaw_rate_rad_s"] == pytest.approx(0.05)
    for k in range(1, 81):
        v.handle(setpoint(frame, MASK_VEL_YAW_RATE, vx=1.2, vy=0.5, yaw_rate=0.05), 2.5 + 0.1 * k)
        v.advance(2.5 + 0.1 * k)
    truth = v.truth()
    assert truth.speed_m_s == pytest.approx(1.3, abs=1e-3)
    assert truth.yaw_rate_rad_s == pytest.approx(0.97 * 0.05, abs=1e-4)  # the boat's authority cap at speed


def test_rover_reads_speed_with_the_sign_of_vx_capped_at_wp_speed() -> None:
    v = ready_guided(config(wp_speed_m_s=2.0))
    v.handle(setpoint(8, MASK_VEL_YAW_RATE, vx=-0.6, vy=0.8, yaw_rate=0.0))
    assert v.autopilot.last_setpoint["speed_m_s"] == pytest.approx(-1.0)
    v.handle(setpoint(1, MASK_VEL_YAW_RATE, vx=3.0, vy=4.0, yaw_rate=0.1))
    assert v.autopilot.last_setpoint["speed_m_s"] == pytest.approx(2.0)


def test_acceleration_not_ignored_is_rejected() -> None:
    v = ready_guided()
    reply = v.handle(setpoint(1, MASK_VEL_YAW_RATE & ~0x040, vx=1.0))
    assert texts(reply) == ["set ACC_IGNORE in mask"]
    assert v.autopilot.last_setpoint is None and v.autopilot.counters["setpoints_rejected"] == 1


def test_setpoints_ignored_outside_guided_other_frames_and_before_navigation() -> None:
    v = Vehicle(config(), 0.0)
    v.advance(1.0)
    command(v, 400, 1, 21196)
    assert v.handle(setpoint(1, MASK_VEL_YAW_RATE, vx=1.0)) == []  # no EKF, not GUIDED
    v.advance(2.5)
    command(v, 176, 1, HOLD)
    assert v.handle(setpoint(1, MASK_VEL_YAW_RATE, vx=1.0)) == []
    command(v, 176, 1, GUIDED)
    assert v.handle(setpoint(mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, MASK_VEL_YAW_RATE, vx=1.0)) == []
    assert v.autopilot.counters["setpoints_ignored"] == 3 and v.autopilot.last_setpoint is None
    v.advance(6.0)
    assert v.truth().speed_m_s == pytest.approx(0.0, abs=1e-9)


def test_unsupported_mask_rejected_with_text() -> None:
    v = ready_guided()
    reply = v.handle(setpoint(1, 0x0DC0, vx=1.0, x=5.0))  # position and velocity together
    assert texts(reply) == ["type_mask 3520 not supported"]


def test_velocity_alone_steers_to_its_course() -> None:
    v = ready_guided(config(current_ned_m_s=(0.0, 0.0)))
    for k in range(1, 301):
        v.handle(setpoint(1, MASK_VEL_ONLY, vx=0.0, vy=1.0), 2.5 + 0.1 * k)
        v.advance(2.5 + 0.1 * k)
    assert v.truth().heading_rad == pytest.approx(math.pi / 2, abs=0.01)
    assert v.truth().speed_m_s == pytest.approx(1.0, abs=1e-3)


def test_position_target_is_reached_and_held() -> None:
    v = ready_guided(config(current_ned_m_s=(0.0, 0.0)))
    v.handle(setpoint(1, MASK_POS_ONLY, x=120.0, y=-30.0))
    v.advance(60.0)
    n, e, _ = v.truth().pos_ned_m
    assert math.hypot(n - 120.0, e + 30.0) < 3.0
    assert v.autopilot.guided_submode == "loiter"


def test_boat_cannot_turn_at_zero_speed_and_drifts() -> None:
    v = ready_guided()
    start = v.truth()
    for k in range(1, 21):
        v.handle(setpoint(8, MASK_VEL_YAW_RATE, vx=0.0, yaw_rate=0.5), 2.5 + 0.1 * k)
        v.advance(2.5 + 0.1 * k)
    truth = v.truth()
    assert truth.heading_rad == start.heading_rad
    assert truth.pos_ned_m[0] - start.pos_ned_m[0] == pytest.approx(0.2, abs=1e-9)
    assert truth.pos_ned_m[1] - start.pos_ned_m[1] == pytest.approx(0.2, abs=1e-9)


def test_unicycle_plant_turns_on_the_spot() -> None:
    v = ready_guided(config(plant="unicycle", current_ned_m_s=(0.0, 0.0)))
    for k in range(1, 21):
        v.handle(setpoint(8, MASK_VEL_YAW_RATE, vx=0.0, yaw_rate=0.5), 2.5 + 0.1 * k)
        v.advance(2.5 + 0.1 * k)
    assert v.truth().heading_rad == pytest.approx(0.5 * (2.0 - 0.5 * (1 - math.exp(-4.0))), abs=0.01)
    assert v.truth().pos_ned_m[:2] == (100.0, -30.0)


def test_guided_timeout_stops_then_station_keeps_and_resumes() -> None:
    v = ready_guided()
    t = 2.5
    for _ in range(50):
        t += 0.1
        v.handle(setpoint(8, MASK_VEL_YAW_RATE, vx=1.5, yaw_rate=0.0), t)
        v.advance(t)
    last = t
    out = v.advance(last + 2.9)
    assert not texts(out) and v.truth().speed_m_s > 1.4
    out = v.advance(last + 3.1)
    stops = [m for m in out if m.get_type() == "STATUSTEXT"]
    assert [m.text for m in stops] == ["target not received last 3secs, stopping"]
    assert 3.0 < stops[0]._timestamp - last <= 3.0 + v.dt_s + 1e-9
    assert heartbeat(v).custom_mode == GUIDED
    v.advance(last + 40.0)
    hold_n, hold_e = v.autopilot.keeper.north_m, v.autopilot.keeper.east_m
    n, e, _ = v.truth().pos_ned_m
    assert math.hypot(n - hold_n, e - hold_e) < 2.5  # kept near the stopping point against the current
    t = last + 40.0
    for _ in range(30):
        t += 0.1
        v.handle(setpoint(8, MASK_VEL_YAW_RATE, vx=1.0, yaw_rate=0.0), t)
        assert not texts(v.advance(t))
    assert v.truth().speed_m_s == pytest.approx(1.0, abs=0.1)
    assert v.autopilot.counters["guided_timeouts"] == 1


def test_timeout_action_stop_drifts_with_the_current() -> None:
    v = ready_guided(config(timeout_action="stop"))
    v.handle(setpoint(8, MASK_VEL_YAW_RATE, vx=1.0), 2.5)
    v.advance(30.0)
    assert v.autopilot.guided_submode == "stop"
    vel = v.truth().vel_ned_m_s
    assert vel[:2] == pytest.approx((0.1, 0.1), abs=1e-6)


# ----------------------------------------------------------------------------- PX4


def px4(**kw: object) -> Vehicle:
    v = Vehicle(config(dialect="px4", **kw), 0.0)
    v.advance(2.5)
    return v


def px4_mode(v: Vehicle, custom_mode: int) -> list[mav.MAVLink_message]:
    return v.handle(from_gcs(mav.MAVLink_set_mode_message(1, 1, custom_mode)))


def test_px4_identity_and_offboard_needs_a_stream() -> None:
    v = px4()
    hb = heartbeat(v)
    assert (hb.autopilot, hb.custom_mode) == (mav.MAV_AUTOPILOT_PX4, PX4_MANUAL)
    reply = command(v, 176, 1, 6)  # main mode OFFBOARD, no stream
    assert ack_of(reply, 176) == mav.MAV_RESULT_TEMPORARILY_REJECTED and texts(reply)
    t = 2.5
    for _ in range(6):  # 0.5 s of stream
        t += 0.1
        v.handle(setpoint(1, MASK_VEL_YAW_RATE, vx=0.0, vy=1.0), t)
        v.advance(t)
    assert ack_of(px4_mode(v, PX4_OFFBOARD), 11) == mav.MAV_RESULT_TEMPORARILY_REJECTED
    for _ in range(6):
        t += 0.1
        v.handle(setpoint(1, MASK_VEL_YAW_RATE, vx=0.0, vy=1.0), t)
        v.advance(t)
    assert ack_of(command(v, 176, 1, 6), 176) == 0
    assert heartbeat(v).custom_mode == 6 << 16


def test_px4_local_ned_is_a_true_velocity_vector_and_loss_fails_safe() -> None:
    v = px4(current_ned_m_s=(0.0, 0.0))
    assert ack_of(command(v, 400, 1), 400) == 0
    t = 2.5
    for _ in range(12):
        t += 0.1
        v.handle(setpoint(1, MASK_VEL_YAW_RATE, vx=0.0, vy=1.0, yaw_rate=0.0), t)
        v.advance(t)
    assert ack_of(px4_mode(v, PX4_OFFBOARD), 11) == 0
    for _ in range(300):
        t += 0.1
        v.handle(setpoint(1, MASK_VEL_YAW_RATE, vx=0.0, vy=1.0, yaw_rate=0.0), t)
        v.advance(t)
    truth = v.truth()
    assert truth.heading_rad == pytest.approx(math.pi / 2, abs=0.01)  # it steers east, the vector's course
    assert truth.vel_ned_m_s[:2] == pytest.approx((0.0, 1.0), abs=0.01)
    assert v.handle(setpoint(7, MASK_VEL_YAW_RATE, vx=1.0), t) == []  # LOCAL_OFFSET_NED: not PX4's
    assert v.autopilot.counters["setpoints_ignored"] == 1
    out = v.advance(t + 0.9)
    assert not texts(out)
    out = v.advance(t + 1.2)
    assert texts(out) == ["Failsafe: no offboard signal, switching to Hold"]
    assert heartbeat(v).custom_mode == PX4_HOLD


def test_px4_body_frame_reads_vx_forward_and_yaw_rate() -> None:
    v = px4(current_ned_m_s=(0.0, 0.0))
    command(v, 400, 1)
    t = 2.5
    for k in range(100):
        t += 0.1
        v.handle(setpoint(8, MASK_VEL_YAW_RATE, vx=1.5, vy=0.7, yaw_rate=0.1), t)
        v.advance(t)
        if k == 15:
            assert ack_of(px4_mode(v, PX4_OFFBOARD), 11) == 0
    truth = v.truth()
    assert truth.speed_m_s == pytest.approx(1.5, abs=1e-3)
    assert truth.yaw_rate_rad_s == pytest.approx(0.97 * 0.1, abs=1e-4)  # the boat's authority cap at speed


# ----------------------------------------------------------------------------- ned_velocity (3D)


def rov() -> Vehicle:
    cfg = config(dialect="ned_velocity", plant="ned3d", initial_pos_ned_m=(0.0, 0.0, 10.0), current_ned_m_s=(0.1, 0.0, 0.0), fs_pilot_input=0)
    v = Vehicle(cfg, 0.0)
    v.advance(2.5)
    assert ack_of(command(v, 400, 1), 400) == 0
    assert ack_of(command(v, 176, 1, 4), 176) == 0
    assert heartbeat(v).type == mav.MAV_TYPE_SUBMARINE
    return v


def test_ned_velocity_vector_and_yaw_rate_are_tracked() -> None:
    v = rov()
    t = 2.5
    for _ in range(100):
        t += 0.1
        v.handle(setpoint(1, MASK_VEL_YAW_RATE, vx=0.5, vy=-0.3, vz=0.2, yaw_rate=0.05), t)
        v.advance(t)
    truth = v.truth()
    assert truth.vel_ned_m_s == pytest.approx((0.6, -0.3, 0.2), abs=1e-3)  # commanded + the current
    assert truth.yaw_rate_rad_s == pytest.approx(0.05, abs=1e-3)


def test_ned_velocity_rules() -> None:
    v = rov()
    assert v.handle(setpoint(1, 0x05FF, yaw_rate=0.3)) == [] and v.autopilot.counters["setpoints_rejected"] == 1
    v.handle(setpoint(1, MASK_VEL_YAW_RATE, vx=math.nan), 2.6)
    assert v.autopilot.guided_submode == "hold"
    v.handle(setpoint(8, MASK_VEL_YAW_RATE, vx=1.0), 2.7)  # body frame: rotated by the heading (0 here)
    assert v.autopilot.guided_submode == "velocity"
    out = v.advance(2.7 + 3.2)
    assert not texts(out) and v.autopilot.guided_submode == "hold"  # silent timeout, as Copter/Sub


# ----------------------------------------------------------------------------- signing (sans-IO)


def test_unsigned_and_badly_signed_messages_rejected_and_counted() -> None:
    v = Vehicle(config(), 0.0, signing_required=True)
    assert command(v, 400, 1, 21196) == []
    assert v.autopilot.counters["rejected_unsigned"] == 1 and not v.truth().armed
    signed_frame = bytearray(b"\xfd\x09\x01\x00" + bytes(30))
    assert v.handle(mav.MAVLink_bad_data(signed_frame, "Invalid signature")) == []
    unsigned_frame = bytearray(b"\xfd\x09\x00\x00" + bytes(20))
    assert v.handle(mav.MAVLink_bad_data(unsigned_frame, "Invalid signature")) == []
    assert v.autopilot.counters["rejected_bad_signature"] == 1
    assert v.autopilot.counters["rejected_unsigned"] == 2
    good = from_gcs(mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 21196, 0, 0, 0, 0, 0))
    good._signed = True
    assert ack_of(v.handle(good), 400) == 0 and v.truth().armed


class _Sink:
    def write(self, data: bytes) -> None:
        pass


def test_signing_through_pymavlink_framing() -> None:
    """Bytes signed with the right key are accepted; wrong key, replay and unsigned are rejected."""
    key, wrong = bytes(range(32)), bytes(range(1, 33))

    def sender(k: bytes | None) -> mav.MAVLink:
        m = mav.MAVLink(_Sink(), *GCS)
        if k is not None:
            m.signing.secret_key, m.signing.sign_outgoing, m.signing.timestamp = k, True, 1_000_000
        return m

    receiver = mav.MAVLink(_Sink(), 1, 1)
    receiver.robust_parsing = True
    receiver.signing.secret_key = key
    v = Vehicle(config(), 0.0, signing_required=True)

    def deliver(frame: bytes) -> list[mav.MAVLink_message]:
        msgs = receiver.parse_buffer(frame) or []
        return [r for m in msgs for r in v.handle(m)]

    good_sender = sender(key)
    good = mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 21196, 0, 0, 0, 0, 0).pack(good_sender)
    assert ack_of(deliver(good), 400) == 0
    assert deliver(good) == []  # replayed: same timestamp
    assert deliver(mav.MAVLink_command_long_message(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0).pack(sender(wrong))) == []
    assert deliver(mav.MAVLink_command_long_message(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0).pack(sender(None))) == []
    c = v.autopilot.counters
    assert (c["rejected_bad_signature"], c["rejected_unsigned"]) == (2, 1)
    assert v.truth().armed


def test_config_validation_of_dialect_and_plant() -> None:
    from rmpf_link.config import InvalidValue

    with pytest.raises(InvalidValue, match="dialect"):
        VehicleSimConfig(dialect="ned_velocity")
    with pytest.raises(InvalidValue, match="mavlink_uri"):
        VehicleSimConfig(mavlink_uri="serial:/dev/ttyS0")
    assert dataclasses.replace(VehicleSimConfig(), dialect="px4").dialect == "px4"
