"""UDP target links (``udp://`` and ``mavlink+udp://``): one payload per datagram, both directions.

:class:`UdpSubscriber` binds HOST:PORT and receives on a thread of its own, handing each datum
to its sink at once (:mod:`rmpf_link.links.base`); :class:`UdpPublisher` sends each payload as
one datagram and never blocks or raises on a send (failures are counted).
"""

from __future__ import annotations

import selectors
import socket
import threading
import time
from typing import Any

from rmpf_link.links.base import Clock, LinkOpenError, PublishCounters, Receiver, Sink

UDP_MAX_DATAGRAM = 65535
DRAIN_BATCH = 256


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

    ``mavlink=False``: each datagram is one wire sample, delivered as bytes; ``nmea=True``: NMEA 0183
    lines (several sentences may share a datagram), one datum for the engine's marine feed.
    ``mavlink=True``: each datagram is parsed as MAVLink; FOLLOW_TARGET / GLOBAL_POSITION_INT are
    delivered; with ``key`` only frames passing the signature check, our clock being ``wall_clock``.
    """

    def __init__(
        self,
        host: str,
        port: int,
        sink: Sink,
        *,
        mavlink: bool = False,
        nmea: bool = False,
        key: bytes | None = None,
        clock: Clock = time.monotonic,
        wall_clock: Clock = time.time,
        transport: str | None = None,
    ) -> None:
        self._sink = sink
        self._clock = clock
        self.transport = transport or ("mavlink+udp" if mavlink else "nmea+udp" if nmea else "udp")
        self._rx = Receiver(self.transport, mavlink=mavlink, key=key, wall_clock=wall_clock, nmea=nmea)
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
                self._rx.counters.last_error = f"recv: {exc}"
                return
            self._rx.deliver(self._sink, data, self._clock(), f"{addr[0]}:{addr[1]}")

    def stats(self) -> dict[str, Any]:
        return self._rx.counters.as_dict()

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


class UdpPublisher:
    """Sends each payload as one datagram to HOST:PORT (``udp://`` and ``mavlink+udp://``)."""

    def __init__(self, host: str, port: int) -> None:
        try:
            infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
        except socket.gaierror as exc:
            raise LinkOpenError(f"cannot resolve {host!r}: {exc}") from None
        family, _, _, _, self._addr = infos[0]
        self._sock = socket.socket(family, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        self._counters = PublishCounters()

    def publish(self, payload: bytes) -> None:
        try:
            self._sock.sendto(payload, self._addr)
        except OSError as exc:  # full buffer, no route, ICMP refusal: the sample is lost, counted
            self._counters.send_errors += 1
            self._counters.last_error = str(exc)
        else:
            self._counters.published += 1

    def stats(self) -> dict[str, Any]:
        return self._counters.as_dict()

    def close(self) -> None:
        self._sock.close()
