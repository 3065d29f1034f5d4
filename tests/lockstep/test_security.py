"""Security: MAVLink 2 signing end to end (daemon <-> SITL), target HMAC, Zenoh TLS and access control.

In lockstep (in-process, simulated clock) and over real sockets with ``rmpf-link run``,
``rmpf-sim vehicle`` and ``rmpf-sim target`` configured from key files. Attacks: unsigned, wrong
key and replayed MAVLink commands and telemetry; spoofed, tampered and replayed target samples,
and a flood of forged ones while the vehicle follows the genuine target.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.codec.keys import key_from_passphrase
from rmpf_link.codec.wire import TargetSample, decode_sample, encode_sample
from rmpf_link.links.base import Receiver
from rmpf_link.mavlink.signing import signing_timestamp
from sim.worlds.lockstep import World
from sim.target import TargetSimulator, encoder_from_config
from tests.lockstep.test_faults_target import TRACK_ERR_M, config, run_ticks, sent_texts, world

HOLD = 4
ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM
KEY = key_from_passphrase("correct horse battery staple")
WRONG = key_from_passphrase("not the key")


def codec(system: int, component: int, key: bytes | None = None, timestamp: int = 0) -> mav.MAVLink:
    """An attacker's (or a replayer's) MAVLink 2 codec; signs with ``key`` if given."""
    m = mav.MAVLink(None, srcSystem=system, srcComponent=component)
    m.robust_parsing = True
    if key is not None:
        m.signing.secret_key, m.signing.sign_outgoing, m.signing.link_id, m.signing.timestamp = key, True, 0, timestamp
    return m


def frames_of(wiretap: list[tuple[str, bytes]], direction: str, kind: str, pred=lambda m: True) -> list[bytes]:
    """Raw frames seen on the link in one direction whose message is ``kind`` and satisfies ``pred``."""
    out = []
    for d, raw in wiretap:
        if d != direction:
            continue
        for m in codec(0, 0).parse_buffer(raw) or []:
            if m.get_type() == kind and pred(m):
                out.append(raw)
    return out


def is_signed(raw: bytes) -> bool:
    return raw[0] == 0xFD and bool(raw[2] & mav.MAVLINK_IFLAG_SIGNED)


# ============================================================================= MAVLink signing, lockstep


@pytest.fixture
def signed() -> World:
    w = world(config(), signing_key=KEY)
    w.wiretap = []
    assert w.run_until(30.0, lambda w: w.state == "ENGAGED")
    w.run_until(40.0)
    return w


def test_signed_link_flies_and_every_frame_is_signed(signed):
    w = signed
    assert w.wiretap and all(is_signed(raw) for _, raw in w.wiretap)
    assert w.companion.rejected == 0 and w.autopilot_end.rejected == 0
    assert w.vehicle.autopilot.signing_required and w.vehicle.autopilot.counters["setpoints_accepted"] > 300
    rows = run_ticks(w, 100.0)
    assert max(r.err_m for r in rows) < 6.0


def test_unsigned_wrong_key_and_replayed_commands_are_rejected_and_counted(signed):
    w = signed
    link = w.autopilot_end  # the vehicle's MAVLink port (pymavlink's parser holding the key)
    ts = link.mav.signing.timestamp
    hold = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, HOLD, 0, 0, 0, 0, 0)
    disarm = mav.MAVLink_command_long_message(1, 1, ARM, 0, 0, 21196, 0, 0, 0, 0, 0)  # forced disarm
    w.inject_to_vehicle(hold.pack(codec(255, 190)))  # unsigned
    w.inject_to_vehicle(disarm.pack(codec(255, 190)))
    w.inject_to_vehicle(hold.pack(codec(255, 190, WRONG, ts + 100)))  # wrong key
    w.inject_to_vehicle(disarm.pack(codec(255, 190, WRONG, ts + 101)))
    assert (link.rejected, link.mav.signing.badsig_count) == (4, 2)  # 2 unsigned, 2 bad signatures
    assert w.vehicle.autopilot.mode_name == "GUIDED" and w.vehicle.truth().armed
    # the pilot takes over and disarms; replaying the daemon's captured arm + GUIDED requests
    # (signed with the right key) would put the boat back under the daemon's control
    w.pilot_set_mode(HOLD)
    w.pilot_arm(False)
    w.run_until(w.t_s + 3.0)
    captured = frames_of(w.wiretap, "to_vehicle", "COMMAND_LONG", lambda m: m.command in (ARM, mav.MAV_CMD_DO_SET_MODE))
    setpoints = frames_of(w.wiretap, "to_vehicle", "SET_POSITION_TARGET_LOCAL_NED")[-5:]
    assert captured and all(is_signed(raw) for raw in captured)
    for raw in captured + setpoints:
        w.inject_to_vehicle(raw)
    assert link.rejected == 4 + len(captured) + len(setpoints)
    assert link.mav.signing.badsig_count == 2 + len(captured) + len(setpoints)  # replays: old timestamps
    w.run_until(w.t_s + 3.0)
    assert w.vehicle.autopilot.mode_name == "HOLD" and not w.vehicle.truth().armed and w.state == "STANDBY"


def test_forged_and_replayed_autopilot_messages_cannot_fool_the_daemon(signed):
    w = signed
    link = w.companion  # the daemon's MAVLink port
    ts = link.mav.signing.timestamp
    disarmed = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                             mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, mav.MAV_STATE_STANDBY, 3)
    far = mav.MAVLink_local_position_ned_message(int(w.t_s * 1000), 900.0, 900.0, 0, 0, 0, 0)
    n0 = w.setpoints_received
    wrong = codec(1, 2, WRONG, ts)  # another component of the autopilot's system: the daemon reads its telemetry
    for _ in range(20):  # for 2 s: forged "disarmed" heartbeats and a pose 1.3 km away
        w.inject_to_daemon(disarmed.pack(codec(1, 1)))
        w.inject_to_daemon(far.pack(wrong))
        w.run_until(w.t_s + 0.1)
    early = frames_of(w.wiretap, "to_daemon", "HEARTBEAT", lambda m: not m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    assert early  # captured before it was armed; replayed now
    for raw in early:
        w.inject_to_daemon(raw)
    w.run_until(w.t_s + 1.0)
    assert link.rejected == 40 + len(early) and link.mav.signing.badsig_count == 20 + len(early)
    assert w.state == "ENGAGED" and w.setpoints_received - n0 >= 29
    assert w.engine.client.view.armed and abs(w.engine.client.view.pos_ned_m[0]) < 200.0


@pytest.mark.parametrize("daemon_key, vehicle_key", [(WRONG, KEY), (None, KEY)], ids=["wrong-key", "daemon-unsigned"])
def test_key_mismatch_fails_safe(daemon_key, vehicle_key):
    w = World(config(), record=True, signing_key=vehicle_key)
    if daemon_key is None:
        w.companion.mav.signing.secret_key, w.companion.mav.signing.sign_outgoing = None, False
    else:
        w.companion.setup_signing(daemon_key, w.clock.wall())
    w.run_until(20.0)
    assert not w.vehicle.truth().armed and w.setpoints_received == 0
    assert w.autopilot_end.rejected > 0  # the vehicle drops everything the daemon sends
    if daemon_key is not None:
        assert w.state == "DISCONNECTED" and w.companion.rejected > 30  # and the daemon everything it hears
        assert w.engine.engage_requests_sent == 0
    else:  # an unsigned daemon hears the (signed) vehicle but cannot command it: it says so, retrying
        assert w.state == "STANDBY" and w.engine.engage_requests_sent >= 5
        assert sum(1 for _, x in w.log.events if x.startswith("auto-engage: requesting")) == w.engine.engage_requests_sent


def test_a_forged_frame_with_a_future_timestamp_cannot_deny_service(signed):
    """pymavlink 2.4.50 stores a stream's timestamp before verifying the signature; our links verify first
    (``mavlink_transport.harden_signing``), so a wrong-key frame with a future timestamp changes nothing."""
    w = signed
    future = signing_timestamp(w.clock.wall()) + 10**9  # ~3 hours ahead
    poison = mav.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 3).pack(codec(1, 1, WRONG, future))
    w.inject_to_daemon(poison)
    w.run_until(w.t_s + 10.0)
    assert w.state == "ENGAGED"  # without the fix: DISCONNECTED, a denial of service


# ============================================================================= target HMAC, lockstep


def genuine_like(w: World, seq: int, offset_m: tuple[float, float] = (0.0, 0.0), age_s: float = 0.0) -> TargetSample:
    """A plausible sample: where the daemon believes the target is, displaced by ``offset_m``."""
    est = w.engine.guidance.estimator.estimate(w.t_s)
    pos = (float(est.pos_ned_m[0]) + offset_m[0], float(est.pos_ned_m[1]) + offset_m[1], 0.0)
    source = w.cfg.target_sim.source_id
    return TargetSample(seq, w.clock.wall() - age_s, "ned", pos, float(est.heading_rad), None, None, source)


def test_spoofed_tampered_and_replayed_samples_are_rejected_and_counted():
    w = world(config(), hmac_key=KEY)
    w.run_until(40.0)
    g = w.engine.guidance
    assert g.intake.accepted == 41 and g.intake.rejected_total == 0
    last = next(p for p, v in reversed(w.engine.payloads) if v.measurement is not None)
    on = lambda data: w.engine.on_target_bytes(data, w.t_s, w.clock.wall_offset_s).reason  # noqa: E731
    assert on(encode_sample(genuine_like(w, 10**6, (0.0, 8.0)))) == "bad_tag"  # spoofed: no tag
    assert on(encode_sample(genuine_like(w, 10**6 + 1, (0.0, 8.0)), WRONG)) == "bad_tag"  # spoofed: wrong key
    tampered = bytearray(last)
    struct.pack_into("<d", tampered, 32, struct.unpack_from("<d", last, 32)[0] + 8.0)  # east += 8 m
    assert on(bytes(tampered)) == "bad_tag"
    assert on(last) == "duplicate"  # replayed at once
    w.run_until(w.t_s + 1.5)
    assert on(last) == "out_of_order"  # replayed after a newer genuine one
    w.run_until(w.t_s + 2.0)
    assert on(last) == "stale"  # replayed later
    assert decode_sample(last, KEY).seq == 40
    assert {k: v for k, v in g.intake.rejected.items() if v} == {"bad_tag": 3, "duplicate": 1, "out_of_order": 1, "stale": 1}
    # what the ground station saw: the first rejections at once, the later ones in the next 10 s report
    assert [x for _, _, x in sent_texts(w, 40.0)] == ["RMPF target rejected: bad_tag 3, duplicate 1"]


@pytest.mark.parametrize("keyed", [True, False], ids=["with-hmac", "without-key"])
def test_forged_flood_cannot_steer_the_vehicle_with_a_key(keyed):
    """1 kHz of forged samples dragging the 'target' 25 m east of the true one for 60 s, with and
    without the key (the attacker knows where the target is and moves the fake inside the gate)."""
    key = KEY if keyed else None
    w = world(config(), hmac_key=key)
    w.run_until(40.0)
    g = w.engine.guidance
    genuine_before = g.intake.accepted
    forged, seq, t0 = 0, 10**6, w.t_s
    rows = []
    t_end = w.t_s + 60.0
    while w.t_s < t_end - 1e-9:
        drag = min(25.0, 5.0 * (w.t_s - t0))  # 0.5 m more every 0.1 s: inside the plausibility gate
        true = w.target.trajectory.at(w.t_s).pos_ned_m
        for _ in range(10):
            sample = TargetSample(seq, w.clock.wall(), "ned", (true[0], true[1] + drag, 0.0), 0.0, None, None, 1)
            w.engine.on_target_bytes(encode_sample(sample, WRONG if keyed else None), w.t_s, w.clock.wall_offset_s)
            forged, seq = forged + 1, seq + 1
        n = len(w.log.ticks)
        w.step()
        if len(w.log.ticks) != n:
            rows.append(w.true_mpf_error_m())
    err = float(np.sqrt(np.mean(np.square(rows[-300:]))))
    if keyed:
        assert g.intake.rejected["bad_tag"] == forged == 60_000
        assert g.intake.accepted - genuine_before == 60  # every genuine sample still got through
        assert w.state == "ENGAGED" and err < TRACK_ERR_M  # following the genuine target
        reports = [x for _, _, x in sent_texts(w, 40.0) if x.startswith("RMPF target rejected: bad_tag")]
        assert len(reports) == 6
    else:  # the contrast: an unauthenticated link lets a spoofer drag the vehicle off
        assert err > 15.0
    print(f"forged flood ({'HMAC' if keyed else 'no key'}): rms true error over the last 30 s {err:.1f} m")


# ============================================================================= MAVLink target signing, lockstep

MAVLINK_TARGET = {"uri": "mavlink+udp://127.0.0.1:14600"}  # lockstep: the URI's kind matters, nothing is bound


def recorded_follow_target(w: World, duration_s: float, hours_ago: float) -> list[bytes]:
    """The signed FOLLOW_TARGET stream of ``w``'s target as an eavesdropper recorded it ``hours_ago``
    (the target simulator with the same config and key: the frames a daemon then received)."""
    sim = TargetSimulator(w.cfg.target_sim, encoder_from_config(w.cfg.target_sim, True, KEY))
    t0_unix = w.clock.wall() - 3600.0 * hours_ago
    frames: list[bytes] = []
    for k in range(round(duration_s * 10) + 1):  # 0.1 s steps
        frames += [d.payload for d in sim.advance(k / 10, t0_unix + k / 10)[1]]
    return frames


def test_a_signed_follow_target_stream_replayed_into_a_restarted_daemon_is_rejected_and_counted():
    """A recorded signed FOLLOW_TARGET stream (an hour old) sent to a freshly started daemon: the
    sender-clock anchor would make it look fresh, but every frame is a new stream more than a minute
    behind the daemon's clock, so the link rejects it and counts it; the live signed stream is
    followed. Replayed again once the live stream runs, the frames are older than it: rejected too."""
    w = World(config(target_link=MAVLINK_TARGET), target_key=KEY, record=True)  # the restarted daemon
    recorded = recorded_follow_target(w, 120.0, hours_ago=1.0)
    at_the_time = Receiver("mavlink+udp", mavlink=True, key=KEY, wall_clock=lambda: w.clock.wall() - 3600.0)
    assert all(at_the_time.datums(f, 0.0, "recording") for f in recorded)  # genuine, signed with the key
    for f in recorded:
        w.inject_to_target_link(f)
    link, g = w.target_link.counters, w.engine.guidance
    assert link.rejected_signature == len(recorded) == 121 and g.intake.accepted == 0
    assert w.run_until(30.0, lambda w: w.state == "ENGAGED")
    w.run_until(60.0)
    for f in recorded:
        w.inject_to_target_link(f)
    rows = run_ticks(w, 120.0)
    assert link.rejected_signature == 2 * len(recorded) and link.delivered == w.target.counters.delivered
    assert g.intake.accepted + g.intake.rejected["no_origin"] == w.target.counters.delivered  # live: all signed
    assert g.intake.rejected_total == g.intake.rejected["no_origin"] and g.intake.lost_seq == 0
    assert w.state == "ENGAGED" and max(r.err_m for r in rows) < TRACK_ERR_M


def test_a_follow_target_stream_without_the_key_is_rejected_and_counted():
    """Unsigned frames (a spoofer without the key) never reach the intake; the daemon stays in standby."""
    spoofer = World(config(target_link=MAVLINK_TARGET))  # its target: the same stream, unsigned
    w = World(config(target_link=MAVLINK_TARGET), target_key=KEY)
    w.target_link_up = False  # only the spoofer's frames arrive
    while w.t_s < 20.0:
        for d in spoofer.target.advance(w.t_s, w.clock.wall())[1]:
            w.inject_to_target_link(d.payload)
        w.step()
    assert w.target_link.counters.rejected_signature == spoofer.target.samples_taken == 20
    assert w.engine.guidance.intake.accepted == 0
    assert w.state == "STANDBY" and w.setpoints_received == 0


# ============================================================================= real sockets
