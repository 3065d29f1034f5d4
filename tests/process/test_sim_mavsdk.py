"""A real ground-station library sees the SITL vehicle: MAVSDK (the native 4.x package) connects,
reads position, attitude and flight mode, arms, holds and disarms."""

from __future__ import annotations

import math
import signal
import threading
from pathlib import Path
from typing import Any

import pytest

from rmpf_link.model.geodesy import GeoOrigin, ned_to_wgs84
from tests.process.test_sim_vehicle_process import VehicleProcess, free_port, write_config

import mavsdk  # a declared test dependency (the native 4.x package): never skipped
from mavsdk.plugins.action import Action
from mavsdk.plugins.telemetry import FlightMode, Telemetry



class Latest:
    """The latest value of a MAVSDK subscription, with an event per condition waited on."""

    def __init__(self) -> None:
        self.value: Any = None
        self._cond = threading.Condition()

    def __call__(self, value: Any, _user_data: Any = None) -> None:
        with self._cond:
            self.value = value
            self._cond.notify_all()

    def wait(self, pred, timeout_s: float) -> Any:
        with self._cond:
            assert self._cond.wait_for(lambda: self.value is not None and pred(self.value), timeout_s), self.value
            return self.value


def test_mavsdk_connects_reads_telemetry_and_arms(tmp_path: Path) -> None:
    port = free_port()
    drone = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    vehicle = None
    try:
        assert drone.add_any_connection(f"udpin://127.0.0.1:{port}") == mavsdk.ConnectionResult.SUCCESS
        vehicle = VehicleProcess("--config", str(write_config(tmp_path)), "--mavlink", f"udpout:127.0.0.1:{port}")
        system = drone.first_autopilot(10.0)
        assert system is not None and system.is_connected()
        telemetry, action = Telemetry(system), Action(system)
        health, position, attitude, mode, armed = Latest(), Latest(), Latest(), Latest(), Latest()
        telemetry.subscribe_health(health)
        telemetry.subscribe_position(position)
        telemetry.subscribe_attitude_euler(attitude)
        telemetry.subscribe_flight_mode(mode)
        telemetry.subscribe_armed(armed)

        health.wait(lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable, 10.0)
        lat, lon, _ = ned_to_wgs84((100.0, -30.0, 0.0), GeoOrigin(41.185, -8.704, 0.0))
        p = position.wait(lambda p: not math.isnan(p.latitude_deg), 5.0)
        assert (p.latitude_deg, p.longitude_deg) == pytest.approx((lat, lon), abs=2e-7)
        assert attitude.wait(lambda a: not math.isnan(a.yaw_deg), 5.0).yaw_deg == pytest.approx(0.0, abs=0.1)
        assert mode.wait(lambda m: True, 5.0) == FlightMode.MANUAL

        action.arm()
        armed.wait(lambda a: a, 5.0)
        action.hold()
        mode.wait(lambda m: m == FlightMode.HOLD, 5.0)
        action.disarm()
        armed.wait(lambda a: not a, 5.0)
    finally:
        drone.destroy()
        if vehicle is not None:
            code, err = vehicle.stop(signal.SIGINT)
            vehicle.kill()
            assert code == 0, err
