"""The IMC side of ``rmpf-sim vehicle --autopilot imc+udp://HOST:PORT?discovery=DPORT``: a DUNE LAUV's sockets.

:func:`bind_imc` binds HOST:PORT (DUNE's UDP transport) and the first free of the URI's discovery
ports on HOST (DUNE's discovery task: 30100-30104 by default, as DUNE binds the first free one;
a test passes one free port). :class:`ImcIo` is the serve loop's link (``sim.mains.vehicle.serve``):
datagrams from either socket are parsed (:class:`~rmpf_link.imc.codec.ImcCodec`; malformed ones
counted as ``rx_bad_data``) and handed to the vehicle with the port they reached; every message
the vehicle emits is packed with the UNIX time and sent, from the UDP transport's port, to every
active node's announced address (:meth:`~sim.autopilot.dune.DuneAutopilot.recipients`). Real
DUNE also announces itself by multicast; the SITL does not listen to or send multicast.
"""

from __future__ import annotations

import selectors
import socket
import time
from typing import Any

from rmpf_link.imc.codec import ImcCodec, encode
from rmpf_link.imc.messages import ImcMessage
from rmpf_link.imc.uri import ImcUri
from sim.autopilot.dune import DuneAutopilot
from sim.truth import TruthRecorder, rx_record
from sim.vehicle import Vehicle

RECORDED_IMC = ("ControlLoops", "DesiredSpeed", "DesiredHeadingRate", "DesiredHeading", "DesiredZ", "PlanControl", "Abort")
MAX_DATAGRAM = 65535
MAX_DATAGRAMS_PER_STEP = 1000  # a flood cannot stop the plant


def bind_imc(uri: ImcUri) -> tuple[socket.socket, socket.socket, int]:
    """(UDP transport socket, discovery socket, the discovery port bound); OSError saying which port failed."""
    if uri.multicast:
        raise OSError("multicast=1: the simulated vehicle hears unicast Announces on its discovery port only")
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        udp.bind((uri.host, uri.port))
    except OSError as exc:
        udp.close()
        raise OSError(f"cannot bind the UDP transport {uri.host}:{uri.port} ({exc.strerror})") from None
    for port in uri.discovery_ports:
        discovery = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            discovery.bind((uri.host, port))
        except OSError:
            discovery.close()
            continue
        udp.setblocking(False)
        discovery.setblocking(False)
        return udp, discovery, port
    udp.close()
    ports = ", ".join(str(p) for p in uri.discovery_ports)
    raise OSError(f"none of the discovery ports {ports} is free on {uri.host}")


class ImcIo:
    """DUNE's UDP transport and discovery port for :func:`sim.mains.vehicle.serve` (see the module doc)."""

    def __init__(self, vehicle: Vehicle, udp: socket.socket, discovery: socket.socket, service: tuple[str, int]) -> None:
        ap = vehicle.autopilot
        assert isinstance(ap, DuneAutopilot)
        self.vehicle, self.ap = vehicle, ap
        ap.unix_offset_s = time.time() - time.monotonic()  # field times (last_error_time ...) in UNIX seconds
        ap.service_address = service
        self.udp, self.discovery = udp, discovery
        self.codec = ImcCodec(ap.imc_id)
        self.selector = selectors.DefaultSelector()
        self.selector.register(udp, selectors.EVENT_READ)
        self.selector.register(discovery, selectors.EVENT_READ)

    def receive(self, now_s: float, recorder: TruthRecorder | None) -> None:
        for sock, via in ((self.udp, "udp"), (self.discovery, "discovery")):
            for _ in range(MAX_DATAGRAMS_PER_STEP):
                try:
                    data, _addr = sock.recvfrom(MAX_DATAGRAM)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:  # e.g. ICMP port unreachable from a node that went away
                    continue
                self._deliver(data, via, now_s, recorder)

    def _deliver(self, data: bytes, via: str, now_s: float, recorder: TruthRecorder | None) -> None:
        ap = self.ap
        dropped = self.codec.dropped
        msgs = self.codec.parse(data)
        if self.codec.dropped != dropped:
            ap.counters["rx_bad_data"] += 1
        for msg in msgs:
            replies = self.vehicle.handle(msg, now_s, via)
            self.send(replies, now_s)
            if recorder is not None and msg.NAME in RECORDED_IMC:
                recorder.write(rx_record(now_s, msg.NAME, _fields(msg), ap.last_result), now_s)

    def send(self, msgs: list[Any], now_s: float) -> None:
        if not msgs:
            return
        to = [address for _, address in self.ap.recipients(now_s)]
        if not to:
            return
        for m in msgs:
            m.timestamp = time.time()  # the header: UNIX time when packed
            data = encode(m)
            for address in to:
                try:
                    self.udp.sendto(data, address)
                except OSError:
                    continue  # an unreachable node is DUNE's problem as much as ours: keep serving

    def wait(self, delay_s: float) -> None:
        self.selector.select(delay_s)

    def close(self) -> None:
        self.selector.close()
        self.udp.close()
        self.discovery.close()


def _fields(msg: ImcMessage) -> dict[str, Any]:
    """A received message as JSON-able fields (inline messages by name), with its source and destination."""
    out: dict[str, Any] = {"src": msg.src, "dst": msg.dst}
    for name in msg.FIELD_NAMES:
        v = getattr(msg, name)
        if isinstance(v, ImcMessage):
            v = v.NAME
        elif isinstance(v, list):
            v = [m.NAME for m in v]
        elif isinstance(v, bytes):
            v = v.hex()
        out[name] = v
    return out
