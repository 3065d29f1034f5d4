"""Team messages: the wire format (docs/team.md, "Wire format") and what a member accepts, rejects and counts."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.codec import team_wire
from rmpf_link.codec.team_wire import TeamMessage
from rmpf_link.codec.wire import BadFlags, BadMagic, BadTag, BadVersion, DecodeError, NonFinite, OutOfRange, TrailingBytes, Truncated
from rmpf_link.config import config_from_dict
from rmpf_link.guidance.team import RATE_FILTER_S, TeamMember, target_frame_position_m
from rmpf_link.guidance.team_schedule import MISS_PROBABILITY, heartbeat_interval_s, publish_slot, publish_slot_s, slot_wait_s
from rmpf_link.model.poses import TargetState

KEY = bytes(range(32))
WALL = 1.8e9  # wall minus monotonic


def msg(index: int = 1, seq: int = 0, t_mono: float = 100.0, gamma: float = 10.0, members: int = 3, **kw) -> TeamMessage:
    base = dict(gamma_dot=1.0, pos_target_m=(1.0, 2.0, 0.0), e_norm_m=0.3, spacing_error_m=0.5, engaged=True)
    base.update(kw)
    return TeamMessage(index, members, seq, WALL + t_mono, gamma, **base)


def test_layout_is_the_documented_one():
    b = team_wire.encode(msg())
    assert len(b) == 80 and b[:4] == b"RMPT" and b[4] == 2 and (b[5], b[6], b[7]) == (1, 3, 1)
    assert struct.unpack_from("<I", b, 8)[0] == 0 and struct.unpack_from("<d", b, 20)[0] == 10.0
    tagged = team_wire.encode(msg(), KEY)
    assert len(tagged) == 112 and tagged[7] == 3 and tagged[:80] != b  # the flag differs, so the body does


@settings(max_examples=200, deadline=None)
@given(
    st.integers(0, 63), st.integers(0, 0xFFFFFFFF), st.floats(1.0, 4e9), st.floats(-1e6, 1e6), st.floats(-100, 100),
    st.tuples(*[st.floats(-1e6, 1e6)] * 3), st.floats(0, 1e3), st.booleans(), st.booleans(),
)  # fmt: skip
def test_round_trip(index, seq, t, gamma, rate, pos, e, engaged, tagged):
    m = TeamMessage(index, 64, seq, t, gamma, rate, pos, e, e / 2, engaged)
    key = KEY if tagged else None
    assert team_wire.decode(team_wire.encode(m, key), key) == m


@pytest.mark.parametrize(
    "mutate, error",
    [
        (lambda b: b[:40], Truncated),
        (lambda b: b + b"x", TrailingBytes),
        (lambda b: b"XXXX" + b[4:], BadMagic),
        (lambda b: b[:4] + b"\x01" + b[5:], BadVersion),  # version 1 had NED positions about each EKF origin
        (lambda b: b[:7] + b"\x81" + b[8:], BadFlags),
        (lambda b: b[:20] + struct.pack("<d", math.nan) + b[28:], NonFinite),
        (lambda b: b[:5] + b"\x07" + b[6:], OutOfRange),  # member 7 of 3
        (lambda b: b[:12] + struct.pack("<d", -5.0) + b[20:], OutOfRange),
        (lambda b: b[:7] + b"\x03" + b[8:], Truncated),  # says tagged, carries no tag
    ],
)
def test_bad_bytes_raise_a_decode_error(mutate, error):
    with pytest.raises(error):
        team_wire.decode(mutate(team_wire.encode(msg())))


def test_tags():
    tagged = team_wire.encode(msg(), KEY)
    with pytest.raises(BadTag):
        team_wire.decode(team_wire.encode(msg()), KEY)  # no tag
    with pytest.raises(BadTag):
        team_wire.decode(team_wire.encode(msg(), bytes(32)), KEY)  # another key: forged
    forged = bytearray(tagged)
    forged[25] ^= 1  # gamma changed after signing
    with pytest.raises(BadTag):
        team_wire.decode(bytes(forged), KEY)


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=140))
def test_random_bytes_only_ever_raise_decode_errors(data):
    for key in (None, KEY):
        try:
            team_wire.decode(data, key)
        except DecodeError:
            pass


def member(hmac: bool = False, **team: object) -> TeamMember:
    cfg = config_from_dict({"team": {"name": "t", "index": 0, "members": 3, **team}})
    return TeamMember(cfg.team, cfg.path, cfg.controller.gamma_dot_d_m_s, KEY if hmac else None)


def test_a_member_holds_fresh_reports_and_advances_them():
    m = member()
    assert m.on_bytes(team_wire.encode(msg(1, 0, 100.0, gamma=10.0)), 100.1, WALL) is None
    assert m.on_bytes(team_wire.encode(msg(2, 0, 100.0, gamma=10.0 + 2 * 41.9)), 100.1, WALL) is None
    fresh = m.fresh(101.0)
    assert set(fresh) == {1, 2} and fresh[1][1] == pytest.approx(1.0)
    c = m.coordinate(101.0, -30.0, (50.0, 0.0))
    assert c is not None and math.isfinite(c.nominal_m_s)
    assert m.fresh(105.5) == {} and m.coordinate(105.5, 0.0, (0.0, 0.0)) is None  # timed out (5 s): alone


def test_rejections_are_counted_by_reason_and_losses_from_seq_gaps():
    m = member()
    cases = [
        (b"garbage", "malformed"),
        (team_wire.encode(msg(1, members=4)), "other_team_size"),
        (team_wire.encode(msg(0)), "self"),
        (team_wire.encode(msg(1, 0, 100.0 + 5.0)), "future"),
        (team_wire.encode(msg(1, 0, 100.0 - 6.0)), "stale"),
    ]
    for payload, reason in cases:
        assert m.on_bytes(payload, 100.0, WALL) == reason
    assert m.on_bytes(team_wire.encode(msg(1, 10, 100.0)), 100.0, WALL) is None
    assert m.on_bytes(team_wire.encode(msg(1, 10, 100.0)), 100.0, WALL) == "duplicate"
    assert m.on_bytes(team_wire.encode(msg(1, 9, 99.9)), 100.0, WALL) == "out_of_order"
    assert m.on_bytes(team_wire.encode(msg(1, 14, 100.4)), 100.4, WALL) is None  # 11, 12, 13 lost
    assert m.stats.lost == 3
    assert m.on_bytes(team_wire.encode(msg(1, 0, 100.5)), 100.5, WALL) is None  # restarted sender: no loss counted
    assert m.stats.lost == 3
    s = m.summary()
    assert s["messages"]["rejected"] == {
        "malformed": 1, "other_team_size": 1, "self": 1, "duplicate": 1, "out_of_order": 1, "stale": 1, "future": 1,
    }  # fmt: skip
    assert s["messages"]["accepted"] == 3 and s["neighbours_seen"] == [1]


def test_ring_members_ignore_others_and_hmac_rejects_forged_and_untagged():
    m = member(topology="ring", members=5)
    assert m.on_bytes(team_wire.encode(msg(2, members=5)), 100.0, WALL) == "not_a_neighbour"
    assert m.on_bytes(team_wire.encode(msg(4, members=5)), 100.0, WALL) is None
    m = member(hmac=True)
    assert m.on_bytes(team_wire.encode(msg(1)), 100.0, WALL) == "bad_tag"
    assert m.on_bytes(team_wire.encode(msg(1), bytes(32)), 100.0, WALL) == "bad_tag"
    good = team_wire.encode(msg(1, 3, 100.0), KEY)
    assert m.on_bytes(good, 100.0, WALL) is None
    assert m.on_bytes(good, 100.5, WALL) == "duplicate"  # a replay of a held message
    assert m.on_bytes(good, 106.0, WALL) == "stale"  # and later


def test_without_an_event_threshold_messages_go_at_the_publish_rate_and_carry_the_members_state():
    m = member(publish_rate_hz=2.0, event_threshold_m=0.0)
    sent = [m.outgoing(t / 10, WALL, 5.0, 1.0, (1.0, 2.0), 0.2, True) for t in range(0, 21)]
    payloads = [p for p in sent if p is not None]
    assert len(payloads) == 5  # t = 0, 0.5, 1.0, 1.5, 2.0
    d = team_wire.decode(payloads[-1])
    assert (d.index, d.members, d.seq, d.gamma, d.pos_target_m) == (0, 3, 4, 5.0, (1.0, 2.0, 0.0))
    assert d.t_unix_s == pytest.approx(WALL + 2.0)


def test_a_member_whose_gamma_goes_as_predicted_sends_only_heartbeats_and_a_departure_at_once():
    m = member()  # 5 Hz at most, heartbeat 2 s, threshold 0.25 m
    sent = {k: m.outgoing(k / 10, WALL, 3.0 + 0.8 * k / 10, 0.8, (0.0, 0.0), 0.1, True) for k in range(0, 61)}
    assert [k for k, p in sent.items() if p is not None] == [0, 20, 40, 60]  # the neighbours' prediction holds
    assert team_wire.decode(sent[60]).gamma_dot == pytest.approx(0.8)
    assert m.outgoing(6.1, WALL, 3.0 + 0.8 * 6.1 + 0.2, 0.8, (0.0, 0.0), 0.1, True) is None  # 0.2 m off: under the threshold
    assert m.outgoing(6.2, WALL, 3.0 + 0.8 * 6.2 + 0.3, 0.8, (0.0, 0.0), 0.1, True) is not None  # 0.3 m off: now
    assert m.outgoing(6.25, WALL, 3.0 + 0.8 * 6.25 + 1.0, 0.8, (0.0, 0.0), 0.1, True) is not None  # the next slot (6.4)
    assert m.outgoing(6.35, WALL, 3.0 + 0.8 * 6.35 + 1.5, 0.8, (0.0, 0.0), 0.1, True) is None  # 0.5 m off, but slot 6.4 is taken: 5 Hz at most
    assert m.outgoing(6.45, WALL, 3.0 + 0.8 * 6.45 + 1.5, 0.8, (0.0, 0.0), 0.1, True) is not None  # in slot 6.6
    assert m.summary()["messages"] == {
        "published": 7, "published_events": 3, "received": 0, "accepted": 0, "lost": 0, "rejected": {}
    }  # fmt: skip


def test_messages_leave_on_the_teams_grid_of_unix_time_one_a_slot():
    assert publish_slot_s(1.8e9 + 0.2, 5.0) == pytest.approx(1.8e9 + 0.2)  # on a slot's instant: that slot
    assert publish_slot_s(1.8e9 + 0.21, 5.0) == pytest.approx(1.8e9 + 0.4)
    assert publish_slot_s(1.8e9 + 0.39999, 5.0) == pytest.approx(1.8e9 + 0.4)
    assert publish_slot(1.8e9 + 0.2 + 1e-6, 5.0) == publish_slot(1.8e9 + 0.2, 5.0)  # within the tolerance (20 us)
    assert slot_wait_s(1.8e9 + 0.25, 5.0) == pytest.approx(0.15, abs=1e-6) and slot_wait_s(1.8e9 + 0.2, 5.0) == 0.0
    m = member(event_threshold_m=0.0)  # 5 Hz: every slot of 0.2 s, whatever the tick's phase on the grid
    ticks = [0.03 + k / 10 for k in range(30)]  # a daemon whose ticks fall 30 ms past the grid's instants
    slots = [publish_slot(t + WALL, 5.0) for t in ticks if m.outgoing(t, WALL, 0.0, 1.0, (0.0, 0.0), 0.0, True)]
    assert slots == list(range(slots[0], slots[0] + 15))


def test_the_rate_sent_is_gamma_dot_low_passed():
    m = member(event_threshold_m=0.0, publish_rate_hz=10.0)
    m.outgoing(0.0, WALL, 0.0, 1.0, (0.0, 0.0), 0.0, True)
    rates = [team_wire.decode(m.outgoing(k / 10, WALL, 0.0, 2.0, (0.0, 0.0), 0.0, True)).gamma_dot for k in range(1, 31)]
    expected = [2.0 - math.exp(-k / 10 / RATE_FILTER_S) for k in range(1, 31)]  # a step from 1 to 2 m/s
    assert rates == pytest.approx(expected, rel=1e-12)


def test_the_heartbeat_shortens_with_the_loss_bursts_measured():
    cfg = member().cfg  # timeout 5 s, heartbeat 2 s, 5 Hz
    assert heartbeat_interval_s(cfg, 0.0, 0.0) == 2.0  # a clean link
    assert heartbeat_interval_s(cfg, MISS_PROBABILITY / 2, 0.5) == 2.0
    s_, q = 0.21, 0.3  # independent losses, p = 0.3: bursts start at p (1 - p), continue with p
    assert heartbeat_interval_s(cfg, s_, q) == pytest.approx(5.0 / (1 + math.log(s_ / MISS_PROBABILITY) / math.log(1 / q)))
    assert heartbeat_interval_s(cfg, 0.06, 0.8) == 0.2  # 30 % in bursts of 5: the 5 Hz bound
    m = member()
    for k in range(60):  # member 1 sends every 0.2 s; each 10 messages, the 3 after the 6th are lost
        if k % 10 not in (6, 7, 8):
            m.on_bytes(team_wire.encode(msg(1, k, 100.0 + 0.2 * k)), 100.0 + 0.2 * k, WALL)
    assert m.measured_loss(112.0) == pytest.approx(0.3, abs=0.03)
    sent = [m.outgoing(112.0 + k / 10, WALL, 3.0 + 0.8 * k / 10, 0.8, (0.0, 0.0), 0.1, True) for k in range(0, 11)]
    h = m.heartbeat_s(112.0)  # s = 0.1, q = 2/3: 0.28 s
    assert h == pytest.approx(5.0 / (1 + math.log(0.1 / MISS_PROBABILITY) / math.log(1.5)), rel=0.05)
    assert sum(p is not None for p in sent) == 4  # every 0.3 s (the first tick past h) though gamma goes as predicted
    for k in range(60, 600):  # then a clean link: the bursts fade from the measure and the heartbeat comes back
        m.on_bytes(team_wire.encode(msg(1, k, 100.0 + 0.2 * k)), 100.0 + 0.2 * k, WALL)
    assert m.heartbeat_s(220.0) == 2.0


def test_a_ring_member_coordinates_only_while_it_hears_both_neighbours():
    m = member(topology="ring", members=5)
    assert m.on_bytes(team_wire.encode(msg(1, 0, 100.0, gamma=6.0, members=5)), 100.0, WALL) is None
    assert m.coordinate(100.1, 0.0, (0.0, 0.0)) is None  # member 4 unheard: alone, not half a lap from member 1
    assert m.on_bytes(team_wire.encode(msg(4, 0, 100.0, gamma=-6.0, members=5)), 100.0, WALL) is None
    c = m.coordinate(100.1, 0.0, (50.0, 0.0))
    assert c is not None and c.spacing_error_m == pytest.approx(0.0, abs=0.5)


def test_positions_go_in_the_target_frame_so_members_need_no_common_ekf_origin():
    """Two vehicles 6 m apart, each in NED about its own EKF origin (1 km apart), each with the target in that frame."""
    psi = 0.7
    rot = np.array([[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]])
    target_a = TargetState(np.array([100.0, 50.0]), rot, np.zeros(2), 0.0)  # member a's frame
    shift = np.array([-1000.0, 250.0])  # member b's origin is elsewhere: every NED position differs by it
    target_b = TargetState(target_a.pos_ned_m + shift, rot, np.zeros(2), 0.0)
    a_ned, b_ned = np.array([110.0, 50.0]), np.array([110.0, 56.0]) + shift
    pa, pb = target_frame_position_m(a_ned, target_a), target_frame_position_m(b_ned, target_b)
    assert pa == pytest.approx((10 * math.cos(psi), -10 * math.sin(psi)))  # R^T (p - p_t)
    m = member()
    payload = m.outgoing(100.0, WALL, 0.0, 1.0, pb, 0.1, True)  # b's message, as member 1's, heard by a
    d = team_wire.decode(payload)
    heard = TeamMessage(1, 3, 0, WALL + 100.0, 10.0, 1.0, d.pos_target_m, 0.1, 0.0, True)
    assert m.on_bytes(team_wire.encode(heard), 100.0, WALL) is None
    m.coordinate(100.0, 0.0, pa)
    assert m.stats.min_distance_m == pytest.approx(6.0)


def test_a_neighbours_position_moves_along_the_path_with_its_gamma_since_its_report():
    """Reported 10 m of arc behind 2 s ago at 3 m/s: now 4 m behind (a 20 m circle), closer than reported."""
    m = member()
    p = m.path
    here = tuple(float(x) for x in p.position(0.0))
    there = tuple(float(x) for x in p.position(-10.0)) + (0.0,)
    report = TeamMessage(1, 3, 0, WALL + 98.0, -10.0, 3.0, there, 0.1, 0.0, True)
    assert m.on_bytes(team_wire.encode(report), 98.0, WALL) is None
    m.coordinate(100.0, 0.0, here)
    assert m.stats.min_distance_m == pytest.approx(2 * 20.0 * math.sin(4.0 / 40.0))  # the chord of 4 m of arc
    far = TeamMessage(2, 3, 0, WALL + 98.0, 60.0, 1.0, tuple(float(x) for x in p.position(60.0)) + (0.0,), 0.1, 0.0, True)
    m.on_bytes(team_wire.encode(far), 98.0, WALL)
    assert m._neighbour(2, far, 2.0, here).distance_m == pytest.approx(math.dist(here, p.position(60.0)))  # out of reach: as reported


@settings(max_examples=100, deadline=None)
@given(st.tuples(st.floats(-100, 100), st.floats(-100, 100)))
def test_the_escape_offset_goes_as_float16_in_the_old_reserved_word(offset):
    """Offset 76: the escape offset q = c - p (T-7), 2 x f16; a sender without it sends zeros there."""
    q = (float(np.float16(offset[0])), float(np.float16(offset[1])))
    b = team_wire.encode(msg(escape_offset_m=q))
    assert struct.unpack_from("<2e", b, 76) == q and team_wire.decode(b).escape_offset_m == q
    assert team_wire.decode(team_wire.encode(msg())).escape_offset_m == (0.0, 0.0)


def test_a_neighbours_escape_circle_is_advanced_with_the_rate_of_its_last_two_reports():
    """report_rate / centres of rmpf_link/guidance/team.py: centre c_j = p_j + q_j moved on over the report's age,
    the offset turned with its rate and kept at its length."""
    m = member()
    m.on_bytes(team_wire.encode(msg(1, 0, 100.0, pos_target_m=(0.0, 0.0, 0.0), escape_offset_m=(0.0, 1.5))), 100.0, WALL)
    m.on_bytes(team_wire.encode(msg(1, 1, 101.0, pos_target_m=(1.0, 0.0, 0.0), escape_offset_m=(0.0, 1.5))), 101.0, WALL)
    (nc,) = m.centres(102.0)
    assert nc.index == 1 and nc.age_s == pytest.approx(1.0)
    assert nc.vel_m_s == pytest.approx((1.0, 0.0)) and nc.centre_m == pytest.approx((2.0, 1.5))
    assert nc.offset_m == pytest.approx((0.0, 1.5)) and nc.offset_rate_m_s == pytest.approx((0.0, 0.0))
