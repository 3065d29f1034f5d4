"""In-memory target link with the publisher/subscriber protocols of the network links (:mod:`rmpf_link.links.base`).

For lockstep runs and tests: ``publish`` hands the payload to every subscriber of the same
name synchronously, in the publisher's thread, stamped with the subscriber's clock (a
simulated clock in lockstep). Delay, loss and reordering are the channel model's job
(``sim.channel``), applied before publishing, exactly as for the real transports.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from rmpf_link.links.base import Clock, Receiver, Sink


class LoopbackSubscriber:
    """Receives what loopback publishers of its name publish, through ``receiver`` (see :meth:`LoopbackBus.subscribe`)."""

    def __init__(self, bus: LoopbackBus, name: str, sink: Sink, clock: Clock, receiver: Receiver) -> None:
        self._bus = bus
        self.name = name
        self._sink = sink
        self._clock = clock
        self._rx = receiver

    def deliver(self, payload: bytes) -> None:
        self._rx.deliver(self._sink, bytes(payload), self._clock(), self.name)

    def stats(self) -> dict[str, Any]:
        return self._rx.counters.as_dict()

    def close(self) -> None:
        self._bus.unsubscribe(self)


class LoopbackPublisher:
    """Publishes to every current subscriber of ``name`` on its bus."""

    def __init__(self, bus: LoopbackBus, name: str) -> None:
        self._bus = bus
        self.name = name
        self.published = 0
        self._closed = False

    @property
    def has_subscribers(self) -> bool:
        return bool(self._bus.subscribers(self.name))

    def publish(self, payload: bytes) -> None:
        if self._closed:
            return
        self.published += 1
        for sub in self._bus.subscribers(self.name):
            sub.deliver(payload)

    def stats(self) -> dict[str, Any]:
        return {"published": self.published, "send_errors": 0, "has_subscribers": self.has_subscribers}

    def close(self) -> None:
        self._closed = True


class LoopbackBus:
    """Named in-memory topics. Thread-safe; one bus per lockstep world keeps worlds apart."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._subs: dict[str, list[LoopbackSubscriber]] = {}

    def publisher(self, name: str) -> LoopbackPublisher:
        return LoopbackPublisher(self, name)

    def subscribe(
        self,
        name: str,
        sink: Sink,
        *,
        clock: Clock = time.monotonic,
        wall_clock: Clock = time.time,
        mavlink: bool = False,
        key: bytes | None = None,
    ) -> LoopbackSubscriber:
        """Subscribe ``sink`` to ``name``; ``mavlink=True`` parses each payload as MAVLink frames, with
        ``key`` checking their signatures against ``wall_clock`` (as ``mavlink+udp`` does)."""
        rx = Receiver("loopback", mavlink=mavlink, key=key, wall_clock=wall_clock)
        sub = LoopbackSubscriber(self, name, sink, clock, rx)
        with self._lock:
            self._subs.setdefault(name, []).append(sub)
        return sub

    def subscribers(self, name: str) -> tuple[LoopbackSubscriber, ...]:
        with self._lock:
            return tuple(self._subs.get(name, ()))

    def unsubscribe(self, sub: LoopbackSubscriber) -> None:
        with self._lock:
            subs = self._subs.get(sub.name, [])
            if sub in subs:
                subs.remove(sub)


DEFAULT_BUS = LoopbackBus()  # what ``loopback://NAME`` URIs use when no bus is given
