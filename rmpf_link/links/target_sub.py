"""Target subscribers: receive target data per transport and hand each datum to a sink at once.

Every subscriber calls ``sink(datum)`` from its own receive thread (UDP) or Zenoh's thread,
as soon as a payload arrives, with the local arrival time read from ``clock`` (default
``time.monotonic``). A sink must not block; two ways to use it:
- a callback that updates the estimator under the daemon's lock (samples reach it on arrival);
- a :class:`DatumQueue` (thread-safe, bounded, oldest dropped when full and counted; size 1 =
  latest wins, like Zenoh's ``RingChannel(1)``) that the control loop drains without blocking.
A sink that raises is counted (``sink_errors``) and never stops the link.

What a subscriber delivers is a :class:`TargetDatum`: the raw wire bytes (UDP, Zenoh; the
daemon decodes and validates them with ``rmpf_link.codec.wire``) or, for ``mavlink+udp``, a
parsed :class:`MavlinkTargetPosition` from FOLLOW_TARGET or GLOBAL_POSITION_INT (WGS84; the
daemon converts it about the autopilot's EKF origin). With a key, MAVLink frames must carry a
valid MAVLink 2 signature (the same key file as the wire HMAC), or they are rejected and counted.
"""

from __future__ import annotations

import collections
import hashlib
import hmac
import math
import selectors
import socket
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Literal, Protocol

from pymavlink.dialects.v20 import common as mavlink2

from rmpf_link.model.geodesy import yaw_from_quaternion
from rmpf_link.codec.target_uri import TargetUri, parse_target_uri

Clock = Callable[[], float]
DEFAULT_KEY_EXPR = "rmpf/target/pose"
UDP_MAX_DATAGRAM = 65535
DRAIN_BATCH = 256

# FOLLOW_TARGET est_capabilities bits (MAVLink common)
EST_POS = 1 << 0
EST_VEL = 1 << 1
EST_ACCEL = 1 << 2
EST_ATT_RATES = 1 << 3
HDG_UNKNOWN = 0xFFFF


class LinkOpenError(OSError):
    """A link could not be opened (address in use, no router, bad locator); the message says which."""


@dataclass(frozen=True, slots=True)
class MavlinkTargetPosition:
    """Values of one FOLLOW_TARGET or GLOBAL_POSITION_INT message (units converted, nothing else).

    ``alt_m`` as sent (FOLLOW_TARGET ``alt``; GLOBAL_POSITION_INT ``alt`` mm -> m).
    ``vel_ned_m_s`` and ``heading_rad`` are None when the message says they are unknown
    (FOLLOW_TARGET capability bits 1 and 3; GLOBAL_POSITION_INT ``hdg`` = 65535).
    ``est_capabilities``: FOLLOW_TARGET's bits (POS = 1, VEL = 2, ACCEL = 4, ATT_RATES = 8);
    GLOBAL_POSITION_INT reports position and velocity, so POS | VEL (| ATT_RATES with a heading).
    """

    message: Literal["FOLLOW_TARGET", "GLOBAL_POSITION_INT"]
    system_id: int
    component_id: int
    time_ms: int  # FOLLOW_TARGET timestamp / GLOBAL_POSITION_INT time_boot_ms (the sender's clock)
    lat_deg: float
    lon_deg: float
    alt_m: float
    vel_ned_m_s: tuple[float, float, float] | None
    heading_rad: float | None
    est_capabilities: int
    position_var_m2: tuple[float, float, float] | None = None  # FOLLOW_TARGET position_cov when non-zero
    signed: bool = False  # carried a MAVLink 2 signature that was checked against the key


@dataclass(frozen=True, slots=True)
class TargetDatum:
    """One received target datum: exactly one of ``wire`` (bytes) and ``mavlink`` is set."""

    arrival_s: float  # local arrival time on the subscriber's clock (time.monotonic by default)
    transport: str  # the URI kind it came over
    wire: bytes | None = None
    mavlink: MavlinkTargetPosition | None = None
    sender: str = ""  # "HOST:PORT" for UDP kinds, the Zenoh key expression for Zenoh


Sink = Callable[[TargetDatum], None]


class TargetSubscriber(Protocol):
    """A receiving target link."""

    def close(self) -> None: ...

    def stats(self) -> dict[str, Any]: ...


class DatumQueue:
    """A thread-safe bounded queue usable as a sink: when full, the oldest datum is dropped (counted)."""

    def __init__(self, maxlen: int = 1) -> None:
        if maxlen < 1:
            raise ValueError("maxlen must be >= 1")
        self._items: collections.deque[TargetDatum] = collections.deque()
        self._maxlen = maxlen
        self._cond = threading.Condition()
        self.put_count = 0
        self.dropped = 0

    def __call__(self, datum: TargetDatum) -> None:
        with self._cond:
            if len(self._items) >= self._maxlen:
                self._items.popleft()
                self.dropped += 1
            self._items.append(datum)
            self.put_count += 1
            self._cond.notify_all()

    def get_nowait(self) -> TargetDatum | None:
        """The oldest datum, or None if empty."""
        with self._cond:
            return self._items.popleft() if self._items else None

    def drain(self) -> list[TargetDatum]:
        """Every queued datum, oldest first (never blocks)."""
        with self._cond:
            out = list(self._items)
            self._items.clear()
            return out

    def wait(self, timeout_s: float) -> bool:
        """Block up to ``timeout_s`` until non-empty (for tests and threads other than the control loop)."""
        with self._cond:
            return self._cond.wait_for(lambda: bool(self._items), timeout_s)

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)


class LinkCounters:
    """Counters shared by subscribers; ints updated by one thread, read by any."""

    def __init__(self) -> None:
        self.received = 0  # payloads (datagrams, Zenoh samples) received
        self.delivered = 0  # data handed to the sink
        self.decode_errors = 0  # MAVLink frames with bad CRC / garbage
        self.rejected_signature = 0  # MAVLink frames unsigned or wrongly signed while a key is set
        self.ignored = 0  # MAVLink messages other than FOLLOW_TARGET / GLOBAL_POSITION_INT
        self.sink_errors = 0
        self.last_error = ""

    def as_dict(self) -> dict[str, Any]:
        return dict(vars(self))

    def hand_over(self, sink: Sink, datum: TargetDatum) -> None:
        try:
            sink(datum)
        except Exception as exc:  # a broken sink must not kill the link
            self.sink_errors += 1
            self.last_error = f"sink: {type(exc).__name__}: {exc}"
        else:
            self.delivered += 1


# ----------------------------------------------------------------------------- MAVLink parsing


def mavlink_position_from_message(msg: Any, signed: bool = False) -> MavlinkTargetPosition | None:
    """The values of a pymavlink FOLLOW_TARGET / GLOBAL_POSITION_INT message; None for other types."""
    kind = msg.get_type()
    if kind == "FOLLOW_TARGET":
        caps = int(msg.est_capabilities)
        vel = tuple(float(v) for v in msg.vel) if caps & EST_VEL else None
        heading = None
        if caps & EST_ATT_RATES:
            try:
                heading = yaw_from_quaternion(msg.attitude_q)
            except ValueError:  # zero or non-finite quaternion: heading unknown
                heading = None
        cov = tuple(float(v) for v in msg.position_cov)
        pos_var = cov if any(v != 0.0 for v in cov) and all(math.isfinite(v) for v in cov) else None
        return MavlinkTargetPosition(
            "FOLLOW_TARGET",
            msg.get_srcSystem(),
            msg.get_srcComponent(),
            int(msg.timestamp),
            msg.lat * 1e-7,
            msg.lon * 1e-7,
            float(msg.alt),
            vel,  # type: ignore[arg-type]
            heading,
            caps,
            pos_var,  # type: ignore[arg-type]
            signed,
        )
    if kind == "GLOBAL_POSITION_INT":
        heading = None if msg.hdg == HDG_UNKNOWN else math.radians(msg.hdg / 100.0)
        if heading is not None and heading > math.pi:
            heading -= 2.0 * math.pi
        caps = EST_POS | EST_VEL | (EST_ATT_RATES if heading is not None else 0)
        return MavlinkTargetPosition(
            "GLOBAL_POSITION_INT",
            msg.get_srcSystem(),
            msg.get_srcComponent(),
            int(msg.time_boot_ms),
            msg.lat * 1e-7,
            msg.lon * 1e-7,
            msg.alt * 1e-3,
            (msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01),
            heading,
            caps,
            None,
            signed,
        )
    return None


MAVLINK2_MAGIC = 0xFD
MAVLINK_IFLAG_SIGNED = 0x01
SIGNATURE_BLOCK_BYTES = 13  # link id (1), timestamp (6), signature (6)


class MavlinkSignatureCheck:
    """MAVLink 2 signature and replay check: SHA-256(key + frame without signature)[:6].

    The replay timestamp of a stream (link id, system, component) advances only on a valid
    signature, so forged frames cannot block the genuine source.
    """

    def __init__(self, key: bytes) -> None:
        self._key = key
        self._last: dict[tuple[int, int, int], int] = {}

    def accept(self, frame: bytes | bytearray) -> bool:
        if len(frame) < SIGNATURE_BLOCK_BYTES + 12 or frame[0] != MAVLINK2_MAGIC or not frame[2] & MAVLINK_IFLAG_SIGNED:
            return False  # MAVLink 1 or unsigned
        expected = hashlib.sha256(self._key + bytes(frame[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(frame[-6:])):
            return False
        stream = (frame[-13], frame[5], frame[6])  # link id, system id, component id
        timestamp = int.from_bytes(frame[-12:-6], "little")
        if timestamp <= self._last.get(stream, -1):
            return False  # replayed or reordered
        self._last[stream] = timestamp
        return True


class MavlinkDatagramParser:
    """Parses each datagram on its own (a truncated one cannot corrupt the next); checks signatures with a key."""

    def __init__(self, key: bytes | None = None) -> None:
        self._check = MavlinkSignatureCheck(key) if key is not None else None

    def parse(self, data: bytes, counters: LinkCounters) -> list[MavlinkTargetPosition]:
        parser = mavlink2.MAVLink(None)
        parser.robust_parsing = True
        out: list[MavlinkTargetPosition] = []
        try:
            msgs = parser.parse_buffer(data) or []
        except mavlink2.MAVError:
            counters.decode_errors += 1
            return out
        if parser.buf_len() > 0:  # a truncated frame or garbage left over
            counters.decode_errors += 1
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                counters.decode_errors += 1
                continue
            if self._check is not None and not self._check.accept(msg.get_msgbuf()):
                counters.rejected_signature += 1
                continue
            pos = mavlink_position_from_message(msg, signed=self._check is not None)
            if pos is None:
                counters.ignored += 1
            else:
                out.append(pos)
        return out


# ----------------------------------------------------------------------------- UDP


def _udp_bind(host: str, port: int) -> socket.socket:
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise LinkOpenError(f"cannot resolve {host!r}: {exc}") from None
    family, _, _, _, addr = infos[0]
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        sock.bind(addr)
    except OSError as exc:
        sock.close()
        raise LinkOpenError(f"cannot bind UDP {host}:{port}: {exc.strerror or exc}") from None
    sock.setblocking(False)
    return sock


class UdpSubscriber:
    """Binds HOST:PORT (port 0: any free port, see :attr:`port`) and receives datagrams on a thread.

    ``mavlink=False``: each datagram is one wire sample, delivered as bytes.
    ``mavlink=True``: each datagram is parsed as MAVLink; FOLLOW_TARGET / GLOBAL_POSITION_INT are delivered.
    """

    def __init__(
        self,
        host: str,
        port: int,
        sink: Sink,
        *,
        mavlink: bool = False,
        key: bytes | None = None,
        clock: Clock = time.monotonic,
        transport: str | None = None,
    ) -> None:
        self._sink = sink
        self._clock = clock
        self._mavlink = MavlinkDatagramParser(key) if mavlink else None
        self.transport = transport or ("mavlink+udp" if mavlink else "udp")
        self._counters = LinkCounters()
        self._sock = _udp_bind(host, port)
        self.host, self.port = self._sock.getsockname()[:2]
        self._wake_r, self._wake_w = socket.socketpair()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=f"rmpf-target-{self.transport}-rx", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._sock, selectors.EVENT_READ)
        sel.register(self._wake_r, selectors.EVENT_READ)
        try:
            while not self._closed:
                for key, _ in sel.select():
                    if key.fileobj is self._wake_r:
                        return
                    self._drain()
        finally:
            sel.close()

    def _drain(self) -> None:
        for _ in range(DRAIN_BATCH):  # bounded, so close() is seen even under a flood
            try:
                data, addr = self._sock.recvfrom(UDP_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:  # e.g. ICMP errors surfacing on the socket: keep listening
                self._counters.last_error = f"recv: {exc}"
                return
            arrival = self._clock()
            self._counters.received += 1
            sender = f"{addr[0]}:{addr[1]}"
            if self._mavlink is None:
                self._counters.hand_over(self._sink, TargetDatum(arrival, self.transport, wire=data, sender=sender))
                continue
            for pos in self._mavlink.parse(data, self._counters):
                self._counters.hand_over(self._sink, TargetDatum(arrival, self.transport, mavlink=pos, sender=sender))

    def stats(self) -> dict[str, Any]:
        return self._counters.as_dict()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._wake_w.send(b"x")
        except OSError:
            pass
        self._thread.join(timeout=2.0)
        for s in (self._sock, self._wake_r, self._wake_w):
            s.close()


# ----------------------------------------------------------------------------- Zenoh


class ZenohSubscriber:
    """Subscribes to ``key_expr``: peer mode connecting to the source's locator, or client mode via a router.

    Zenoh calls the sink on its receiving thread (:func:`~rmpf_link.links.zenoh_config.direct_callback`:
    no hand-over to a Python thread in between). In client mode with no router yet, opening is
    retried in the background every ``retry_s`` (counted in ``open_failures``); peer mode
    re-dials by itself. :attr:`connected` is set once a session is open.
    """

    def __init__(
        self,
        uri: TargetUri,
        sink: Sink,
        *,
        key_expr: str = DEFAULT_KEY_EXPR,
        clock: Clock = time.monotonic,
        retry_s: float = 0.5,
        overrides: dict[str, Any] | None = None,
    ) -> None:
        from rmpf_link.links import zenoh_config

        if not uri.is_zenoh:
            raise ValueError(f"not a Zenoh URI: {uri.raw}")
        self._zc = zenoh_config
        self._uri = uri
        self._sink = sink
        self._clock = clock
        self._key_expr = key_expr
        self._retry_s = retry_s
        self._overrides = overrides
        self._counters = LinkCounters()
        self.open_failures = 0
        self.connected = threading.Event()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._session: Any = None
        self._subscriber: Any = None
        self._retry_thread: threading.Thread | None = None
        if not self._try_open():
            self._retry_thread = threading.Thread(target=self._retry, name="rmpf-target-zenoh-open", daemon=True)
            self._retry_thread.start()

    def _config(self) -> dict[str, Any]:
        if self._uri.kind == "zenoh":
            base = self._zc.peer_connect(self._uri.locator)
        else:
            base = self._zc.client_connect(self._uri.locator)
        return self._zc.with_overrides(base, self._overrides)

    def _try_open(self) -> bool:
        try:
            session = self._zc.open_session(self._config())
        except LinkOpenError as exc:
            if self._uri.kind == "zenoh":
                raise  # peer mode opens without its peer: this is a real error (bad config)
            self.open_failures += 1
            self._counters.last_error = str(exc)
            return False
        with self._lock:
            if self._stop.is_set():
                session.close()
                return True
            self._session = session
            self._subscriber = session.declare_subscriber(self._key_expr, self._zc.direct_callback(self._on_sample))
        self.connected.set()
        return True

    def _retry(self) -> None:
        while not self._stop.wait(self._retry_s):
            if self._try_open():
                return

    def _on_sample(self, sample: Any) -> None:
        arrival = self._clock()
        self._counters.received += 1
        datum = TargetDatum(arrival, self._uri.kind, wire=sample.payload.to_bytes(), sender=str(sample.key_expr))
        self._counters.hand_over(self._sink, datum)

    def stats(self) -> dict[str, Any]:
        out = self._counters.as_dict()
        out["open_failures"] = self.open_failures
        out["connected"] = self.connected.is_set()
        return out

    def close(self) -> None:
        self._stop.set()
        if self._retry_thread is not None:
            self._retry_thread.join(timeout=2.0)
        with self._lock:
            session, self._session = self._session, None
        if session is not None:
            session.close()


# ----------------------------------------------------------------------------- factory


def open_subscriber(
    uri: str | TargetUri,
    sink: Sink,
    *,
    key_expr: str = DEFAULT_KEY_EXPR,
    key: bytes | None = None,
    clock: Clock = time.monotonic,
    bus: Any = None,
    zenoh_overrides: dict[str, Any] | None = None,
) -> TargetSubscriber:
    """Open the receiving side of ``uri`` (the daemon's side).

    ``key`` is used by ``mavlink+udp`` (MAVLink 2 signatures required); wire samples carry
    their HMAC inside and are checked by the decoder. ``bus``: the :class:`LoopbackBus` for
    ``loopback://`` (default: the process-wide one).
    """
    u = parse_target_uri(uri) if isinstance(uri, str) else uri
    if u.kind in ("udp", "mavlink+udp"):
        return UdpSubscriber(u.host, u.port, sink, mavlink=u.is_mavlink, key=key, clock=clock)
    if u.is_zenoh:
        return ZenohSubscriber(u, sink, key_expr=key_expr, clock=clock, overrides=zenoh_overrides)
    from rmpf_link.links.loopback import DEFAULT_BUS

    return (bus or DEFAULT_BUS).subscribe(u.name, sink, clock=clock)
