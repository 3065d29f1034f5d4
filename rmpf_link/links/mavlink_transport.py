"""MAVLink 2 transports chosen by URI: pymavlink connection strings, and an in-memory loopback.

Both expose the same small protocol: ``send(msg)`` (packs with this end's system/component
ids, sequence and signing; returns the raw bytes), ``recv() -> list[(msg, raw)]`` (never
blocks) and ``close()``. Frames that fail
the signature check are counted in ``rejected`` and never returned. A pymavlink connection told
which messages its reader reads (``decode``) returns the others from that system as
``(None, raw)``: checked (whole frame, CRC) but not decoded, which is most of an autopilot's
stream (GLOBAL_POSITION_INT, VFR_HUD, ...): ~1 us each instead of pymavlink's ~12 us (~30 us in
the daemon, whose caches are cold after each sleep).
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink.mavutil: speak MAVLink 2 from the first frame
os.environ.setdefault("MAVLINK_DIALECT", "ardupilotmega")

from collections import deque  # noqa: E402
from typing import Iterable, Protocol  # noqa: E402

# mavutil also imports the MAVLink 1 "all" dialect, for PyInstaller, and carries on if it cannot:
# blocked for that import (None in sys.modules), it costs no ~7 MB of RSS and ~0.1 s of start-up
_V10_ALL = "pymavlink.dialects.v10.all"
_BLOCK_V10_ALL = _V10_ALL not in sys.modules
if _BLOCK_V10_ALL:
    sys.modules[_V10_ALL] = None  # type: ignore[assignment]
from pymavlink import mavutil  # noqa: E402

if _BLOCK_V10_ALL:
    del sys.modules[_V10_ALL]
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from rmpf_link.mavlink.signing import SignatureCheck, signing_timestamp  # noqa: E402


class MavlinkTransport(Protocol):
    rejected: int

    def send(self, msg: mav.MAVLink_message) -> bytes: ...

    def recv(self) -> list[tuple[mav.MAVLink_message | None, bytes]]: ...

    def close(self) -> None: ...


def harden_signing(codec: mav.MAVLink) -> None:
    """Make a pymavlink codec, its key set, check signatures with :class:`~rmpf_link.mavlink.signing.SignatureCheck`.

    pymavlink 2.4.50's ``check_signature`` stores a stream's timestamp before checking the
    signature, so one forged frame with a future timestamp and the autopilot's ids makes every
    genuine frame after it "old" (a denial of service); the MAVLink C library verifies first, as
    the one check does. Our clock is the codec's signing timestamp (set from the UNIX time when
    signing is set up, advanced by every frame sent and every frame accepted).
    """
    check = SignatureCheck(bytes(codec.signing.secret_key))

    def check_signature(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        """pymavlink's hook; the stream's ids are read from the frame (the same header fields)."""
        signing = codec.signing
        if not check.accept(msgbuf, signing.timestamp):
            return False
        signing.timestamp = max(signing.timestamp, check.newest)
        return True

    codec.check_signature = check_signature  # type: ignore[method-assign]


def _whole_frame_id(data: bytes) -> int | None:
    """The message id if ``data`` is exactly one unsigned MAVLink 2 frame (10-byte header, the payload
    length in byte 1, 2 CRC bytes; incompat_flags 0), else None."""
    n = len(data)
    if n < 12 or data[0] != mav.PROTOCOL_MARKER_V2 or data[2] != 0 or n != data[1] + 12:
        return None
    return data[7] | data[8] << 8 | data[9] << 16


def _crc_ok(frame: bytes, msg_id: int) -> bool:
    """The frame's CRC-16/MCRF4XX over all but the magic byte, then the message's CRC_EXTRA (the MAVLink 2
    spec; what pymavlink's ``decode`` checks). An id pymavlink does not know has no CRC_EXTRA and passes
    unchecked, as ``decode`` keeps it (MAVLink_unknown)."""
    cls = mav.mavlink_map.get(msg_id)
    return cls is None or mav.x25crc(frame[1:-2] + bytes((cls.crc_extra,))).crc == frame[-2] | frame[-1] << 8


def _keep_frames(msgs: Iterable[mav.MAVLink_message], out: list[tuple[mav.MAVLink_message | None, bytes]]) -> int:
    """Append each parsed message with its raw frame to ``out``, dropping BAD_DATA; returns how many
    of those failed the signature check (counted in ``rejected``)."""
    rejected = 0
    for msg in msgs:
        if msg.get_type() == "BAD_DATA":
            rejected += "signature" in str(getattr(msg, "reason", "")).lower()
            continue
        out.append((msg, bytes(msg.get_msgbuf())))
    return rejected


class PymavlinkTransport:
    """A pymavlink connection (``udpin:``, ``udpout:``, ``tcp:``, ``tcpin:``, serial ...).

    ``decode`` is ``(system id, message ids read)``: a frame from that system of another id, read
    as a whole (a datagram, or a stream chunk starting where the parser stands), comes back as
    ``(None, raw)`` once its CRC is checked; every other frame is decoded. Not with signing (each
    frame's signature is checked by the codec).
    """

    def __init__(
        self,
        uri: str,
        source_system: int,
        source_component: int,
        signing_key: bytes | None = None,
        signing_unix_s: float | None = None,
        accept_unsigned: bool = False,
        decode: tuple[int, frozenset[int]] | None = None,
    ) -> None:
        self.uri = uri
        self._decode = decode if signing_key is None else None
        self.conn = mavutil.mavlink_connection(
            uri, source_system=source_system, source_component=source_component, dialect="ardupilotmega"
        )
        self.rejected = 0
        if signing_key is not None:
            self.conn.setup_signing(
                signing_key,
                sign_outgoing=True,
                allow_unsigned_callback=(lambda _m, _id: True) if accept_unsigned else None,
                initial_timestamp=None if signing_unix_s is None else signing_timestamp(signing_unix_s),
            )
            harden_signing(self.conn.mav)

    def send(self, msg: mav.MAVLink_message) -> bytes:
        self.conn.mav.send(msg)
        return bytes(msg.get_msgbuf())

    def recv(self) -> list[tuple[mav.MAVLink_message | None, bytes]]:
        """Every frame that has arrived: what the connection's own ``recv`` reads (a UDP datagram, the
        bytes a TCP or serial stream holds) through the codec's ``parse_buffer``, until nothing is left;
        a read that is one whole unsigned frame through the codec's ``decode`` (the same checks and
        message, ~30 % less work), or only checked if its reader does not read it (``decode``).

        ``recv`` still reads the port, so ``udpin:`` learns its peers and ``tcp:`` reconnects as
        before; skipped is only mavutil's per-message bookkeeping (``recv_match``: its ``messages``
        cache, which nothing here reads), ~40 % of the cost of a frame, and, on the whole-frame
        path, the codec's receive counters (``total_packets_received``, ...: not read either).
        """
        out: list[tuple[mav.MAVLink_message | None, bytes]] = []
        conn = self.conn
        codec = conn.mav
        reader = self._decode
        while True:
            data = conn.recv()
            if not data:
                return out
            msg_id = _whole_frame_id(data) if codec.buf_len() == 0 else None
            if msg_id is None:  # several frames, a part of one, MAVLink 1, signed: the parser's stream
                self.rejected += _keep_frames(codec.parse_buffer(data) or (), out)
            elif reader is not None and data[5] == reader[0] and msg_id not in reader[1]:
                if _crc_ok(data, msg_id):
                    out.append((None, bytes(data)))
            else:  # one whole frame: the codec's own decode, without its byte-stream machinery
                try:
                    out.append((codec.decode(bytearray(data)), bytes(data)))
                except mav.MAVError as exc:  # what parse_buffer would return as BAD_DATA
                    self.rejected += "signature" in str(exc).lower()

    def close(self) -> None:
        self.conn.close()


class _Codec:
    """One end of a loopback: a pymavlink MAVLink codec whose output goes to a byte queue."""

    def __init__(self, outbox: deque[bytes], system: int, component: int) -> None:
        self._outbox = outbox
        self.mav = mav.MAVLink(self, srcSystem=system, srcComponent=component)
        self.mav.robust_parsing = True

    def write(self, data: bytes) -> None:
        self._outbox.append(bytes(data))


class LoopbackEnd:
    """An in-memory MAVLink 2 endpoint: messages are packed and parsed for real, no sockets."""

    def __init__(self, inbox: deque[bytes], outbox: deque[bytes], system: int, component: int) -> None:
        self._inbox = inbox
        self._codec = _Codec(outbox, system, component)
        self.rejected = 0

    @property
    def mav(self) -> mav.MAVLink:
        return self._codec.mav

    def setup_signing(self, key: bytes, unix_s: float, accept_unsigned: bool = False) -> None:
        s = self.mav.signing
        s.secret_key, s.sign_outgoing, s.link_id = key, True, 0
        s.timestamp = signing_timestamp(unix_s)
        s.allow_unsigned_callback = (lambda _m, _id: True) if accept_unsigned else None
        harden_signing(self.mav)

    def send(self, msg: mav.MAVLink_message) -> bytes:
        self.mav.send(msg)
        return bytes(msg.get_msgbuf())

    def recv(self) -> list[tuple[mav.MAVLink_message, bytes]]:
        out = []
        while self._inbox:
            self.rejected += _keep_frames(self.mav.parse_buffer(self._inbox.popleft()) or (), out)
        return out

    def close(self) -> None:
        self._inbox.clear()


def loopback_pair(
    a_ids: tuple[int, int] = (1, 191), b_ids: tuple[int, int] = (1, 1)
) -> tuple[LoopbackEnd, LoopbackEnd]:
    """Two connected in-memory ends (e.g. companion and autopilot)."""
    ab: deque[bytes] = deque()
    ba: deque[bytes] = deque()
    return LoopbackEnd(ba, ab, *a_ids), LoopbackEnd(ab, ba, *b_ids)
