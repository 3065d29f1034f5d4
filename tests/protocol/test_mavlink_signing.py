"""The one MAVLink 2 signature check (``rmpf_link.mavlink.signing``) and the two links that use it."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.links.mavlink_transport import loopback_pair
from rmpf_link.mavlink.signing import (
    NEW_STREAM_MAX_BEHIND,
    SIGNING_EPOCH_UNIX_S,
    SignatureCheck,
    frame_stream,
    frame_timestamp,
    signing_timestamp,
)
from rmpf_link.mavlink.target_messages import MavlinkTargetEncoder

KEY = bytes(range(32))
WRONG = bytes(range(1, 33))
T0 = 1.8e9  # UNIX time of "now" in these tests


def frame(t_unix_s: float, key: bytes = KEY, system: int = 2, link_id: int = 0) -> bytes:
    """A signed FOLLOW_TARGET frame whose signing timestamp is ``t_unix_s``."""
    return MavlinkTargetEncoder(system, 1, key=key, link_id=link_id).follow_target(0, 41.0, -8.0, 0.0, 0.0, t_unix_s=t_unix_s)


def test_one_epoch_and_one_timestamp_helper():
    assert SIGNING_EPOCH_UNIX_S == 1420070400  # 2015-01-01T00:00:00Z
    assert signing_timestamp(SIGNING_EPOCH_UNIX_S) == 0 and signing_timestamp(0.0) == 0
    assert signing_timestamp(SIGNING_EPOCH_UNIX_S + 1.5) == 150_000  # 10 us units
    f = frame(T0, system=7, link_id=3)
    assert frame_timestamp(f) == signing_timestamp(T0) and frame_stream(f) == (3, 7, 1)


def test_valid_frames_pass_once_and_in_order():
    check = SignatureCheck(KEY)
    now = signing_timestamp(T0)
    first, second = frame(T0), frame(T0 + 0.1)
    assert check.accept(first, now)
    assert not check.accept(first, now)  # replayed
    assert check.accept(second, now)
    assert not check.accept(frame(T0 + 0.05), now)  # older than the stream's last
    assert check.stream_timestamps == {(0, 2, 1): frame_timestamp(second)}


def test_unsigned_mavlink1_and_wrong_key_frames_are_rejected_and_change_nothing():
    check = SignatureCheck(KEY)
    now = signing_timestamp(T0)
    unsigned = MavlinkTargetEncoder(2, 1).follow_target(0, 41.0, -8.0, 0.0, 0.0)
    mavlink1 = bytes([0xFE]) + bytes(40)
    for f in (unsigned, mavlink1, frame(T0, key=WRONG), frame(T0)[:-1] + b"\x00", b""):
        assert not check.accept(f, now)
    assert check.stream_timestamps == {} and check.newest == 0


def test_the_signature_is_verified_before_the_timestamp_is_trusted():
    """A forged frame with the genuine stream's ids and a timestamp hours ahead cannot make the genuine
    frames after it 'old' (pymavlink 2.4.50 stores the timestamp first: a denial of service)."""
    check = SignatureCheck(KEY)
    now = signing_timestamp(T0)
    assert not check.accept(frame(T0 + 3 * 3600, key=WRONG), now)
    assert check.accept(frame(T0), now) and check.accept(frame(T0 + 0.1), now)


def test_a_new_stream_is_accepted_at_most_one_minute_behind_our_clock():
    now = signing_timestamp(T0)
    assert SignatureCheck(KEY).accept(frame(T0 - 60.0), now)
    assert not SignatureCheck(KEY).accept(frame(T0 - 60.0 - 1e-4), now)
    assert NEW_STREAM_MAX_BEHIND == 60 * 100_000
    assert SignatureCheck(KEY).accept(frame(T0 + 3600.0), now)  # ahead of us: a sender with a fast clock


def test_our_clock_is_the_later_of_the_callers_and_the_newest_accepted():
    """Once a stream at T0 was accepted, a new one from two minutes before is a recording, whatever the
    caller's clock says; an old stream that keeps growing is still followed."""
    check = SignatureCheck(KEY)
    assert check.accept(frame(T0, system=2), signing_timestamp(T0))
    assert not check.accept(frame(T0 - 120.0, system=3), 0)
    assert check.accept(frame(T0 + 1.0, system=2), 0)


def test_streams_are_told_apart_by_link_system_and_component():
    check = SignatureCheck(KEY)
    now = signing_timestamp(T0)
    assert check.accept(frame(T0, link_id=0), now)
    assert check.accept(frame(T0, link_id=1), now)  # the same timestamp on another link: another stream
    assert check.accept(frame(T0, system=9), now)
    assert len(check.stream_timestamps) == 3


@pytest.mark.parametrize("behind_s, accepted", [(30.0, True), (120.0, False)])
def test_the_autopilot_link_applies_the_same_check(behind_s, accepted):
    """The pymavlink transport (``harden_signing``): a new stream more than a minute behind the
    receiving end's signing clock is refused and counted, like on the target link."""
    companion, autopilot = loopback_pair()
    companion.setup_signing(KEY, T0)
    autopilot.setup_signing(KEY, T0 - behind_s)  # a recording of an autopilot, replayed now
    autopilot.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0, 3))
    got = companion.recv()
    assert (len(got), companion.rejected) == ((1, 0) if accepted else (0, 1))
