"""MAVLink 2 message signing: the one signature check of every MAVLink link (sans-IO).

A signed MAVLink 2 frame (incompat flag ``MAVLINK_IFLAG_SIGNED``) ends in a 13-byte block:
link id (1 byte), timestamp (6 bytes, little endian, 10 us units since 2015-01-01 00:00 UTC,
:data:`SIGNING_EPOCH_UNIX_S`) and signature (6 bytes) = SHA-256(key + the frame up to the
signature)[:6]. :class:`SignatureCheck` applies the MAVLink 2 rules in their strictest reading:

1. the signature is verified before the timestamp is trusted, so a forged frame changes no
   state (pymavlink 2.4.50 stores a stream's timestamp first: one forged frame with a future
   timestamp would make every genuine frame after it "old");
2. per stream (link id, system id, component id) the timestamp must grow: a replayed or
   reordered frame is rejected;
3. a stream not seen before is accepted only if its timestamp is at most one minute
   (:data:`NEW_STREAM_MAX_BEHIND`) behind our clock, the later of the caller's clock and the
   newest timestamp accepted: after a restart, which forgets every stream, a recorded stream
   cannot be replayed.

The autopilot link applies it through pymavlink's codec
(:func:`rmpf_link.links.mavlink_transport.harden_signing`), the MAVLink target link on each
datagram (:class:`rmpf_link.mavlink.target_messages.MavlinkDatagramParser`).
"""

from __future__ import annotations

import hashlib
import hmac

SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01T00:00:00Z: MAVLink 2 signing timestamps count from here
TIMESTAMP_UNITS_PER_S = 100_000  # 10 us units
NEW_STREAM_MAX_BEHIND = 60 * TIMESTAMP_UNITS_PER_S  # one minute

MAVLINK2_MAGIC = 0xFD
MAVLINK_IFLAG_SIGNED = 0x01
HEADER_BYTES = 10  # MAVLink 2: magic, len, incompat, compat, seq, sysid, compid, msgid (3)
CRC_BYTES = 2
SIGNATURE_BLOCK_BYTES = 13  # link id (1), timestamp (6), signature (6)

Stream = tuple[int, int, int]  # (link id, system id, component id)


def signing_timestamp(unix_s: float) -> int:
    """The MAVLink 2 signing timestamp (10 us units since 2015-01-01 UTC) of a UNIX time; 0 before the epoch."""
    return int(max(unix_s - SIGNING_EPOCH_UNIX_S, 0.0) * TIMESTAMP_UNITS_PER_S)


def frame_timestamp(frame: bytes | bytearray) -> int:
    """The signing timestamp of a signed MAVLink 2 frame."""
    return int.from_bytes(frame[-12:-6], "little")


def frame_stream(frame: bytes | bytearray) -> Stream:
    """The (link id, system id, component id) stream a signed MAVLink 2 frame belongs to."""
    return frame[-13], frame[5], frame[6]


class SignatureCheck:
    """Signature and replay check of received frames, with the rules of the module docstring.

    State: the last timestamp of every stream and the newest timestamp accepted; both change only
    on a frame whose signature is valid.
    """

    def __init__(self, key: bytes) -> None:
        self._key = bytes(key)
        self.stream_timestamps: dict[Stream, int] = {}
        self.newest = 0  # the newest timestamp accepted

    def accept(self, frame: bytes | bytearray, now_timestamp: int) -> bool:
        """Whether ``frame`` (a whole MAVLink frame) is signed with the key and neither replayed nor stale.

        ``now_timestamp``: our clock as a signing timestamp (e.g. :func:`signing_timestamp` of the
        UNIX time); a new stream may be at most :data:`NEW_STREAM_MAX_BEHIND` behind it.
        """
        if (
            len(frame) < HEADER_BYTES + CRC_BYTES + SIGNATURE_BLOCK_BYTES
            or frame[0] != MAVLINK2_MAGIC
            or not frame[2] & MAVLINK_IFLAG_SIGNED
        ):
            return False  # MAVLink 1 or unsigned
        expected = hashlib.sha256(self._key + bytes(frame[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(frame[-6:])):
            return False
        stream, timestamp = frame_stream(frame), frame_timestamp(frame)
        last = self.stream_timestamps.get(stream)
        if last is not None:
            if timestamp <= last:
                return False  # replayed or reordered
        elif timestamp + NEW_STREAM_MAX_BEHIND < max(now_timestamp, self.newest):
            return False  # a new stream from more than a minute ago: a recording
        self.stream_timestamps[stream] = timestamp
        self.newest = max(self.newest, timestamp)
        return True
