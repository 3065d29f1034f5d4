"""NMEA 0183 target links: ``nmea+udp://``, ``nmea+tcp://`` (gpsd's WATCH optional), ``nmea+serial://``.

Each subscriber reads on a thread of its own and hands whole lines to its sink as a
:class:`~rmpf_link.guidance.intake.TargetDatum` with ``nmea`` set (the engine's marine feed
decodes them, :mod:`rmpf_link.codec.marine`), stamped with the arrival time on ``clock``:

* UDP: one datagram, one datum (a datagram may hold several sentences, CR LF separated);
* TCP: the bytes received, cut after the last complete line (the rest waits for the next read;
  a "line" longer than :data:`MAX_PENDING_BYTES` without a newline is dropped and counted);
  a refused or lost connection is retried with exponential backoff from
  :data:`BACKOFF_MIN_S` to :data:`BACKOFF_MAX_S`, reset by a connection that delivers data.
  With ``gpsd=True`` the client sends ``?WATCH={"enable":true,"nmea":true}`` after connecting,
  as gpsd serves only JSON until asked for NMEA (port 2947);
* serial: lines read with pyserial; a device that disappears is reopened with the same backoff.
"""

from __future__ import annotations

import socket
import threading
import time
from typing import Any, Callable

from rmpf_link.guidance.intake import TargetDatum
from rmpf_link.links.base import Clock, LinkCounters, LinkOpenError, Sink
from rmpf_link.links.udp import UdpSubscriber

BACKOFF_MIN_S = 0.5
BACKOFF_MAX_S = 10.0
MAX_PENDING_BYTES = 4096
GPSD_WATCH = b'?WATCH={"enable":true,"nmea":true}\n'
_READ_BYTES = 65536


class NmeaCounters(LinkCounters):
    """The link counters plus connections (TCP, serial) and overlong lines dropped."""

    def __init__(self) -> None:
        super().__init__()
        self.connects = 0
        self.disconnects = 0
        self.overlong_dropped = 0


class _Reader:
    """A reader thread with a stop flag; subclasses implement :meth:`_run`."""

    transport = "nmea"

    def __init__(self, sink: Sink, clock: Clock) -> None:
        self._sink = sink
        self._clock = clock
        self.counters = NmeaCounters()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"rmpf-target-{self.transport}-rx", daemon=True)

    def _deliver(self, lines: bytes, sender: str) -> None:
        self.counters.received += 1
        self.counters.hand_over(self._sink, TargetDatum(self._clock(), self.transport, nmea=lines, sender=sender))

    def _run(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _backoff(self, delay_s: float) -> float:
        """Wait ``delay_s`` (or until closed); the next delay."""
        self._stop.wait(delay_s)
        return min(2.0 * delay_s, BACKOFF_MAX_S)

    def stats(self) -> dict[str, Any]:
        return self.counters.as_dict()


class NmeaUdpSubscriber(UdpSubscriber):
    """``nmea+udp://``: the UDP subscriber, each datagram delivered as NMEA lines (one datum)."""

    def __init__(self, host: str, port: int, sink: Sink, clock: Clock = time.monotonic) -> None:
        super().__init__(host, port, sink, nmea=True, clock=clock)


class LineSplitter:
    """Bytes of a stream in, chunks of whole lines out (the remainder kept for the next read)."""

    def __init__(self, counters: NmeaCounters) -> None:
        self._pending = b""
        self._counters = counters

    def feed(self, data: bytes) -> bytes:
        buf = self._pending + data
        cut = buf.rfind(b"\n") + 1
        whole, self._pending = buf[:cut], buf[cut:]
        if len(self._pending) > MAX_PENDING_BYTES:
            self._pending = b""
            self._counters.overlong_dropped += 1
        return whole

    def reset(self) -> None:
        self._pending = b""


class NmeaTcpSubscriber(_Reader):
    """Connects to an NMEA server at HOST:PORT and reconnects with backoff; ``gpsd``: send gpsd's WATCH."""

    transport = "nmea+tcp"

    def __init__(self, host: str, port: int, sink: Sink, clock: Clock = time.monotonic, gpsd: bool = False) -> None:
        super().__init__(sink, clock)
        self.host, self.port, self.gpsd = host, port, gpsd
        self._sock: socket.socket | None = None
        self._lock = threading.Lock()
        self._thread.start()

    def _run(self) -> None:
        delay = BACKOFF_MIN_S
        split = LineSplitter(self.counters)
        while not self._stop.is_set():
            try:
                sock = socket.create_connection((self.host, self.port), timeout=5.0)
            except OSError as exc:
                self.counters.last_error = f"connect: {exc}"
                delay = self._backoff(delay)
                continue
            with self._lock:
                if self._stop.is_set():
                    sock.close()
                    return
                self._sock = sock
            self.counters.connects += 1
            split.reset()
            got_data = self._session(sock, split)
            with self._lock:
                self._sock = None
            sock.close()
            if self._stop.is_set():
                return
            self.counters.disconnects += 1
            delay = BACKOFF_MIN_S if got_data else delay
            delay = self._backoff(delay)

    def _session(self, sock: socket.socket, split: LineSplitter) -> bool:
        """Read until the peer closes or fails; True if any data came."""
        got = False
        try:
            sock.settimeout(None)
            if self.gpsd:
                sock.sendall(GPSD_WATCH)
            while not self._stop.is_set():
                data = sock.recv(_READ_BYTES)
                if not data:
                    return got
                got = True
                lines = split.feed(data)
                if lines:
                    self._deliver(lines, f"{self.host}:{self.port}")
        except OSError as exc:
            if not self._stop.is_set():
                self.counters.last_error = f"recv: {exc}"
        return got

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        with self._lock:
            if self._sock is not None:
                try:
                    self._sock.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass
        self._thread.join(timeout=2.0)


class NmeaSerialSubscriber(_Reader):
    """Reads lines from a serial device (pyserial) at ``baud``; reopens it with backoff when it fails."""

    transport = "nmea+serial"

    def __init__(
        self, device: str, baud: int, sink: Sink, clock: Clock = time.monotonic, opener: Callable[..., Any] | None = None
    ) -> None:
        super().__init__(sink, clock)
        if opener is None:
            import serial  # pyserial: only for serial links

            opener = serial.Serial
        self.device, self.baud, self._open = device, baud, opener
        self._thread.start()

    def _run(self) -> None:
        delay = BACKOFF_MIN_S
        split = LineSplitter(self.counters)
        while not self._stop.is_set():
            try:
                port = self._open(self.device, self.baud, timeout=0.2)
            except Exception as exc:  # serial.SerialException is an OSError; a missing device too
                self.counters.last_error = f"open {self.device}: {exc}"
                delay = self._backoff(delay)
                continue
            self.counters.connects += 1
            split.reset()
            try:
                while not self._stop.is_set():
                    data = port.read(max(1, getattr(port, "in_waiting", 0) or 1))
                    lines = split.feed(data) if data else b""
                    if lines:
                        self._deliver(lines, self.device)
                        delay = BACKOFF_MIN_S
            except Exception as exc:  # the device went away
                self.counters.last_error = f"read {self.device}: {exc}"
                self.counters.disconnects += 1
            finally:
                try:
                    port.close()
                except Exception:
                    pass
            if not self._stop.is_set():
                delay = self._backoff(delay)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


def open_nmea_subscriber(
    kind: str, host: str, port: int, device: str, baud: int, gpsd: bool, sink: Sink, clock: Clock
) -> _Reader | UdpSubscriber:
    """The subscriber of an ``nmea+*`` URI's parts (see :func:`rmpf_link.links.factory.open_subscriber`)."""
    if kind == "nmea+udp":
        return NmeaUdpSubscriber(host, port, sink, clock)
    if kind == "nmea+tcp":
        return NmeaTcpSubscriber(host, port, sink, clock, gpsd=gpsd)
    if kind == "nmea+serial":
        return NmeaSerialSubscriber(device, baud, sink, clock)
    raise LinkOpenError(f"not an NMEA link: {kind}")


class NmeaTcpServer:
    """The sending side of ``nmea+tcp://HOST:PORT``: listens there and sends every payload to every client.

    What an NMEA server (OpenCPN, Signal K, a multiplexer) does; ``rmpf-sim target`` uses it. A
    client that cannot keep up or has gone is dropped (counted).
    """

    def __init__(self, host: str, port: int) -> None:
        try:
            self._srv = socket.create_server((host, port), reuse_port=False)
        except OSError as exc:
            raise LinkOpenError(f"cannot listen on TCP {host}:{port}: {exc.strerror or exc}") from None
        self._srv.setblocking(False)
        self.host, self.port = self._srv.getsockname()[:2]
        self._clients: list[socket.socket] = []
        self.published = 0
        self.send_errors = 0
        self.clients_dropped = 0

    def _accept(self) -> None:
        while True:
            try:
                c, _ = self._srv.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            c.setblocking(False)
            self._clients.append(c)

    def publish(self, payload: bytes) -> None:
        self._accept()
        self.published += 1
        for c in list(self._clients):
            try:
                c.sendall(payload)
            except OSError:
                self.send_errors += 1
                self.clients_dropped += 1
                self._clients.remove(c)
                c.close()

    @property
    def clients(self) -> int:
        self._accept()
        return len(self._clients)

    def stats(self) -> dict[str, Any]:
        return {"published": self.published, "send_errors": self.send_errors, "clients": len(self._clients),
                "clients_dropped": self.clients_dropped}  # fmt: skip

    def close(self) -> None:
        for c in self._clients:
            c.close()
        self._srv.close()
