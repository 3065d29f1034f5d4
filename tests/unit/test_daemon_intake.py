"""Target intake: every bad sample is rejected and counted; none reaches the estimator."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.codec.wire import TargetSample, encode_sample
from rmpf_link.guidance.intake import IntakeParams, TargetIntake
from rmpf_link.model.geodesy import GeoOrigin, ned_to_wgs84

OFFSET = 1.8e9  # wall - mono
KEY = bytes(range(32))


def sample(seq, t_mono, pos=(10.0, 20.0, 0.0), heading=0.5, source=1, frame="ned"):
    return TargetSample(seq=seq, t_unix_s=t_mono + OFFSET, frame=frame, pos=pos, heading_rad=heading, source_id=source)


def feed(intake, s, arrival, key=None):
    return intake.accept_bytes(encode_sample(s, key=key), arrival, OFFSET)


def test_accepts_and_converts_time_base():
    it = TargetIntake(IntakeParams())
    v = feed(it, sample(1, 100.0), 100.2)
    assert v.reason == "accepted" and v.measurement.t_s == 100.0 and abs(v.age_s - 0.2) < 1e-9
    assert np.allclose(v.measurement.pos_ned_m, [10.0, 20.0, 0.0])


def test_duplicate_out_of_order_stale_future_rejected_and_counted():
    it = TargetIntake(IntakeParams(max_age_s=2.0))
    assert feed(it, sample(5, 100.0), 100.1).reason == "accepted"
    assert feed(it, sample(5, 100.0), 100.2).reason == "duplicate"  # replayed
    assert feed(it, sample(4, 99.0), 100.3).reason == "out_of_order"
    assert feed(it, sample(6, 97.0), 100.3).reason == "stale"
    assert feed(it, sample(7, 102.0), 100.4).reason == "future"
    assert feed(it, sample(8, 101.0), 101.1).reason == "accepted"
    assert it.accepted == 2
    assert it.rejected == {**{k: 0 for k in it.rejected}, "duplicate": 1, "out_of_order": 1, "stale": 1, "future": 1}
    assert it.lost_seq == 2  # seq 6 and 7 never accepted


def test_a_feed_without_sequence_numbers_counts_no_losses_but_still_rejects_duplicates():
    """MAVLink target messages: ``seq`` is the sender's time in ms, 1000 apart at 1 Hz."""
    it = TargetIntake(IntakeParams(), sequenced=False)
    for k in range(5):
        assert it.accept_sample(sample(600_000 + 1000 * k, 100.0 + k), 100.1 + k, OFFSET).reason == "accepted"
    assert it.accept_sample(sample(604_000, 104.0), 104.2, OFFSET).reason == "duplicate"
    assert it.accepted == 5 and it.lost_seq == 0


def test_jump_gate_widens_with_time_so_the_target_is_reacquired():
    it = TargetIntake(IntakeParams(max_target_speed_m_s=5.0, gate_margin_m=10.0))
    assert feed(it, sample(1, 0.0, pos=(0.0, 0.0, 0.0)), 0.0).reason == "accepted"
    v = feed(it, sample(2, 1.0, pos=(100.0, 0.0, 0.0)), 1.0)  # 100 m in 1 s: teleport
    assert v.reason == "implausible_jump" and "gate 15.0 m" in v.detail
    # after a long outage the same place is plausible again
    assert feed(it, sample(3, 30.0, pos=(100.0, 0.0, 0.0)), 30.0).reason == "accepted"


def test_hmac_required_when_a_key_is_configured():
    it = TargetIntake(IntakeParams(hmac_key=KEY))
    assert feed(it, sample(1, 10.0), 10.0).reason == "bad_tag"  # unsigned
    assert feed(it, sample(2, 11.0), 11.0, key=bytes(32)).reason == "bad_tag"  # wrong key
    good = bytearray(encode_sample(sample(3, 12.0), key=KEY))
    assert it.accept_bytes(bytes(good), 12.0, OFFSET).reason == "accepted"
    tampered = bytearray(encode_sample(sample(4, 13.0), key=KEY))
    tampered[40] ^= 1
    assert it.accept_bytes(bytes(tampered), 13.0, OFFSET).reason == "bad_tag"
    assert it.accept_bytes(bytes(good), 13.5, OFFSET).reason == "duplicate"  # a replay of a genuine one
    assert it.accept_sample(sample(5, 14.0), 14.0, OFFSET).reason == "unauthenticated"


def test_follows_one_source_and_wgs84_needs_the_origin():
    it = TargetIntake(IntakeParams())
    assert feed(it, sample(1, 10.0, source=7), 10.0).reason == "accepted"
    assert feed(it, sample(2, 11.0, source=8), 11.0).reason == "wrong_source"
    o = GeoOrigin(41.185, -8.704, 0.0)
    lat, lon, alt = ned_to_wgs84(np.array([12.0, 18.0, 0.0]), o)
    it2 = TargetIntake(IntakeParams())
    s = sample(1, 10.0, pos=(lat, lon, alt), frame="wgs84")
    assert feed(it2, s, 10.0).reason == "no_origin"
    it2.origin = o
    v = feed(it2, sample(2, 11.0, pos=(lat, lon, alt), frame="wgs84"), 11.0)
    assert v.reason == "accepted" and np.allclose(v.measurement.pos_ned_m, [12.0, 18.0, 0.0], atol=1e-6)


@given(st.lists(st.binary(max_size=200), max_size=30))
@settings(max_examples=200, deadline=None)
def test_garbage_never_raises_and_never_reaches_the_estimator(blobs):
    it = TargetIntake(IntakeParams())
    for i, b in enumerate(blobs):
        v = it.accept_bytes(b, float(i), OFFSET)
        assert v.measurement is None
    assert it.rejected_total == len(blobs)


@given(
    st.lists(
        st.tuples(st.integers(0, 50), st.floats(-5.0, 30.0), st.floats(-1e3, 1e3), st.floats(-math.pi, math.pi)),
        max_size=40,
    )
)
@settings(max_examples=200, deadline=None)
def test_accepted_samples_are_strictly_ordered_and_plausible(items):
    p = IntakeParams(max_target_speed_m_s=5.0, gate_margin_m=10.0)
    it = TargetIntake(p)
    last = None
    for i, (seq, t, x, h) in enumerate(items):
        v = feed(it, sample(seq, t, pos=(x, 0.0, 0.0), heading=h), 10.0)
        if v.measurement is not None:
            m = v.measurement
            if last is not None:
                assert m.t_s > last.t_s
                assert abs(m.pos_ned_m[0] - last.pos_ned_m[0]) <= 5.0 * (m.t_s - last.t_s) + 10.0 + 1e-9
            last = m
    assert it.accepted + it.rejected_total == len(items)
