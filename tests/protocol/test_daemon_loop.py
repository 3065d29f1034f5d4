"""The daemon's real-time loop under a simulated clock: deadlines, MAVLink drains, fusing on arrival."""

from __future__ import annotations

import threading

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.codec import team_wire
from rmpf_link.codec.wire import TargetSample, encode_sample
from rmpf_link.config import config_from_dict
from rmpf_link.daemon.clock import SimClock
from rmpf_link.guidance.engine import DaemonEngine
from rmpf_link.daemon.loop import MAX_WAIT_S, GuidanceLoop
from rmpf_link.guidance.intake import TargetDatum
from rmpf_link.links.mavlink_transport import loopback_pair
from rmpf_link.mavlink.target_messages import MavlinkTargetPosition
from rmpf_link.model.geodesy import GeoOrigin, ned_to_wgs84, wgs84_to_ned

ORIGIN = GeoOrigin(41.1850, -8.7040, 0.0)
MAVLINK_TARGET = "mavlink+udp://127.0.0.1:14600"  # the kind matters here; nothing is bound


def make_loop(rate_hz: float, target_uri: str | None = None):
    sections = {"daemon": {"rate_hz": rate_hz}} | ({"target_link": {"uri": target_uri}} if target_uri else {})
    cfg = config_from_dict(sections)
    clock = SimClock()
    companion, autopilot = loopback_pair()
    waits: list[float] = []

    def wait(dt_s: float) -> None:
        waits.append(dt_s)
        clock.advance(dt_s)

    loop = GuidanceLoop(DaemonEngine(cfg), companion, clock, wait=wait)
    return loop, clock, autopilot, waits


@pytest.mark.parametrize("rate_hz, drains_per_period", [(5.0, 2), (10.0, 1), (50.0, 1)])
def test_ticks_on_absolute_deadlines_and_drains_mavlink_at_least_every_max_wait(rate_hz, drains_per_period):
    loop, clock, autopilot, waits = make_loop(rate_hz)
    drains: list[float] = []
    inner = loop.pump

    def pump() -> None:
        drains.append(clock.monotonic())
        inner()

    loop.pump = pump  # type: ignore[method-assign]
    period = 1.0 / rate_hz
    loop.run_until(lambda: loop.stats.ticks >= 1 + round(1.0 / period))
    assert loop.stats.ticks == 1 + round(1.0 / period) and loop.stats.overruns == 0
    assert max(abs(e) for e in loop.stats.lateness_s) < 1e-9  # the simulated clock sleeps to the deadline
    assert max(waits) <= MAX_WAIT_S + 1e-12
    assert len(drains) == 1 + drains_per_period * round(1.0 / period)  # the tick's own drain + those between deadlines
    assert max(b - a for a, b in zip(drains, drains[1:])) <= MAX_WAIT_S + 1e-9


def test_mavlink_is_absorbed_at_the_drain_and_logged_raw():
    loop, clock, autopilot, _ = make_loop(10.0)
    logged: list[bytes] = []

    class Log:
        def write_tick(self, record, now_s): ...

        def write_event(self, text, now_s): ...

        def log_packets(self, raws, t_unix_s):
            logged.extend(raws)

    loop.log = Log()
    raw = autopilot.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 15, 4, 3))
    clock.advance(0.25)
    loop.pump()
    assert loop.engine.client.view.heartbeat_at_s == 0.25 and logged == [raw]


def test_team_messages_are_taken_from_the_link_at_the_drain_on_the_loops_thread():
    loop = GuidanceLoop(DaemonEngine(config_from_dict({"team": {"name": "t", "index": 0, "members": 3}})), loopback_pair()[0], SimClock())
    loop.clock.advance(5.0)
    sent = [team_wire.TeamMessage(j, 3, 0, loop.clock.wall() - 0.05, 1.0, 0.5, (0.0, 0.0, 0.0), 0.0, 0.0, True) for j in (1, 2)]

    class Link:
        inbox = [team_wire.encode(m) for m in sent] + [b"garbage"]
        published: list[bytes] = []

        def publish(self, payload: bytes) -> None:
            self.published.append(payload)

        def receive(self) -> list[bytes]:
            out, self.inbox = self.inbox, []
            return out

    loop.team_link = Link()
    loop.pump()
    team = loop.engine.team
    assert team is not None and team.stats.accepted == 2 and team.stats.rejected["malformed"] == 1
    assert sorted(team.fresh(loop.clock.monotonic())) == [1, 2]
    loop.pump()  # nothing new: nothing counted twice
    assert team.stats.received == 3


def test_a_target_datum_is_fused_on_the_thread_that_received_it_before_any_tick():
    loop, clock, _, _ = make_loop(10.0)
    clock.advance(5.0)
    payload = encode_sample(TargetSample(1, clock.wall() - 0.01, "ned", (10.0, 20.0, 0.0), 0.5))
    receiver = threading.Thread(target=loop.on_target_datum, args=(TargetDatum(clock.monotonic(), "zenoh", wire=payload),))
    receiver.start()
    receiver.join()
    g = loop.engine.guidance
    assert g.intake.accepted == 1 and g.estimator.counters["fused"] == 1 and loop.stats.ticks == 0
    est = g.estimator.estimate(clock.monotonic())
    assert est.status == "tracking" and est.pos_ned_m[:2].tolist() == [10.0, 20.0]


def test_mavlink_target_datums_are_anchored_to_the_daemon_clock_and_count_no_losses():
    """FOLLOW_TARGET at 1 Hz: the sender's ms clock (its 'seq') moves by 1000 per sample, none lost."""
    loop, clock, autopilot, _ = make_loop(10.0, MAVLINK_TARGET)
    autopilot.send(mav.MAVLink_gps_global_origin_message(int(ORIGIN.lat_deg * 1e7), int(ORIGIN.lon_deg * 1e7), 0))
    clock.advance(1.0)
    loop.pump()
    lat, lon, alt = ned_to_wgs84((10.0, 20.0, 0.0), ORIGIN)
    for k in range(5):
        pos = MavlinkTargetPosition("FOLLOW_TARGET", 2, 1, 600_000 + 1000 * k, lat, lon, alt, None, 0.5, 9)
        loop.on_target_datum(TargetDatum(clock.monotonic(), "mavlink+udp", mavlink=pos))
        clock.advance(1.0)
    g = loop.engine.guidance
    assert g.intake.accepted == 5 and g.intake.rejected_total == 0 and g.intake.lost_seq == 0
    est = g.estimator.estimate(clock.monotonic() - 1.0)
    assert est.pos_ned_m[:2] == pytest.approx(wgs84_to_ned(lat, lon, alt, ORIGIN)[:2], abs=0.05)
    assert est.age_s == pytest.approx(0.0, abs=1e-6)  # anchored at the first arrival, 1 s apart since


def test_the_wire_format_still_counts_its_sequence_gaps():
    loop, clock, _, _ = make_loop(10.0)
    for seq in (1, 2, 5):
        payload = encode_sample(TargetSample(seq, clock.wall(), "ned", (10.0, 20.0 + seq, 0.0), 0.5))
        loop.on_target_datum(TargetDatum(clock.monotonic(), "udp", wire=payload))
        clock.advance(1.0)
    assert loop.engine.guidance.intake.accepted == 3 and loop.engine.guidance.intake.lost_seq == 2
