"""What every target link shares: sinks, counters, the receiving half, the link protocols.

Every subscriber calls ``sink(datum)`` from its own receive thread (UDP) or Zenoh's thread,
as soon as a payload arrives, with the local arrival time read from ``clock`` (default
``time.monotonic``). A sink must not block; two ways to use it:
- a callback that updates the estimator under the daemon's lock (samples reach it on arrival);
- a :class:`DatumQueue` (thread-safe, bounded, oldest dropped when full and counted; size 1 =
  latest wins, like Zenoh's ``RingChannel(1)``) that the control loop drains without blocking.
A sink that raises is counted (``sink_errors``) and never stops the link.

What a subscriber delivers is a :class:`~rmpf_link.guidance.intake.TargetDatum` (the daemon's
intake defines what it takes in): the raw wire bytes (UDP, Zenoh; the daemon decodes and
validates them with ``rmpf_link.codec.wire``) or, for ``mavlink+udp``, a parsed :class:`~rmpf_link.mavlink.target_messages.MavlinkTargetPosition` from FOLLOW_TARGET or
GLOBAL_POSITION_INT (WGS84; the daemon converts it about the autopilot's EKF origin). With a
key, MAVLink frames must pass the MAVLink 2 signature check (:mod:`rmpf_link.mavlink.signing`,
the same key file as the wire HMAC), or they are rejected and counted.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import TYPE_CHECKING, Any, Callable, Protocol

from rmpf_link.guidance.intake import TargetDatum
from rmpf_link.mavlink.target_messages import MavlinkDatagramParser

if TYPE_CHECKING:  # built by the IMC target link only (rmpf_link.links.imc_target)
    from rmpf_link.imc.target_messages import ImcTargetFeed

Clock = Callable[[], float]
DEFAULT_KEY_EXPR = "rmpf/target/pose"


class LinkOpenError(OSError):
    """A link could not be opened (address in use, no router, bad locator); the message says which."""


Sink = Callable[[TargetDatum], None]


class Clocks(Protocol):
    """The clocks a link reads: monotonic for arrival times, UNIX time for MAVLink signatures."""

    def monotonic(self) -> float: ...

    def wall(self) -> float: ...


class TargetSubscriber(Protocol):
    """A receiving target link."""

    def close(self) -> None: ...

    def stats(self) -> dict[str, Any]: ...


class TargetPublisher(Protocol):
    """A sending target link."""

    def publish(self, payload: bytes) -> None: ...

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
        self.rejected_signature = 0  # MAVLink frames unsigned, wrongly signed, replayed or stale while a key is set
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


class Receiver:
    """The receiving half of a subscriber: counts each payload and makes its datums.

    ``mavlink=False``: a payload is one wire sample, one datum. ``mavlink=True``: a payload is a
    datagram of MAVLink frames (:class:`~rmpf_link.mavlink.target_messages.MavlinkDatagramParser`,
    signatures checked with ``key`` against ``wall_clock``, the UNIX time); one datum per
    FOLLOW_TARGET / GLOBAL_POSITION_INT, the other frames counted by kind.
    """

    def __init__(
        self, transport: str, *, mavlink: bool = False, key: bytes | None = None, wall_clock: Clock = time.time,
        nmea: bool = False, imc: ImcTargetFeed | None = None,
    ) -> None:
        self.transport = transport
        self.imc = imc  # a payload is a datagram of IMC packets: one datum per sample of the followed system
        self._nmea = nmea  # a payload is NMEA 0183 lines: one datum, decoded by the engine
        self.counters = LinkCounters()
        self._mavlink = MavlinkDatagramParser(key) if mavlink else None
        self._wall_clock = wall_clock

    def datums(self, payload: bytes, arrival_s: float, sender: str) -> list[TargetDatum]:
        """The datums in ``payload``, which arrived at ``arrival_s`` from ``sender``."""
        c = self.counters
        c.received += 1
        if self._nmea:
            return [TargetDatum(arrival_s, self.transport, nmea=payload, sender=sender)]
        if self.imc is not None:
            return [TargetDatum(arrival_s, self.transport, sample=s, sender=sender) for s in self.imc.datagram(payload)]
        if self._mavlink is None:
            return [TargetDatum(arrival_s, self.transport, wire=payload, sender=sender)]
        parsed = self._mavlink.parse(payload, self._wall_clock())
        c.decode_errors += parsed.decode_errors
        c.rejected_signature += parsed.rejected_signature
        c.ignored += parsed.ignored
        return [TargetDatum(arrival_s, self.transport, mavlink=pos, sender=sender) for pos in parsed.positions]

    def deliver(self, sink: Sink, payload: bytes, arrival_s: float, sender: str) -> None:
        """Hand each datum of ``payload`` to ``sink`` (a sink that raises is counted, see :class:`LinkCounters`)."""
        for datum in self.datums(payload, arrival_s, sender):
            self.counters.hand_over(sink, datum)


class PublishCounters:
    """Counters of a publisher."""

    def __init__(self) -> None:
        self.published = 0
        self.send_errors = 0
        self.last_error = ""

    def as_dict(self) -> dict[str, Any]:
        return dict(vars(self))
