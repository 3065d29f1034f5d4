"""The IMC link of a lockstep world: the daemon's DUNE link and the SITL's DUNE vehicle, in memory.

Packets are packed and parsed for real (:mod:`rmpf_link.imc.codec`), with the DUNE rules the
process shells follow: the daemon's Announce reaches the vehicle's discovery port and its UDP
port (:class:`~rmpf_link.links.imc_transport.ImcLoopbackEnd`), everything else the UDP port;
the vehicle sends only to its active nodes (:meth:`sim.autopilot.dune.DuneAutopilot.recipients`:
announced on the discovery port, heartbeating), so nothing reaches the daemon before it has
announced itself. :meth:`ImcWire.operator` is a Neptus-like console on the same network: it
announces and heartbeats like any node, then sends what a test asks (a plan start, an Abort).
"""

from __future__ import annotations

from collections import deque
from typing import Callable

from rmpf_link.imc import messages as imc
from rmpf_link.imc.codec import ImcCodec, encode
from rmpf_link.imc.messages import ImcMessage
from rmpf_link.imc.spec import SYS_CCU
from rmpf_link.links.imc_transport import ImcLoopbackEnd
from sim.vehicle import Vehicle

DAEMON_SERVICES = "imc+udp://127.0.0.1:6100/"  # where the daemon "listens" (the vehicle's node table needs an address)
CONSOLE_ID = 0x4001
CONSOLE_SERVICES = "imc+udp://127.0.0.1:6200/"


class ImcWire:
    """Carries IMC between a daemon engine (``deliver(msg, now)``) and a DUNE vehicle, at the world's times."""

    def __init__(self, vehicle: Vehicle, daemon_id: int, wall: Callable[[], float]) -> None:
        self.vehicle = vehicle
        self.daemon_id = daemon_id
        self._to_vehicle: deque[tuple[str, bytes]] = deque()
        self._to_daemon: deque[tuple[str, bytes]] = deque()
        self.companion = ImcLoopbackEnd(self._to_daemon, self._to_vehicle, ImcCodec(daemon_id), wall)
        self._vehicle_codec = ImcCodec(vehicle.cfg.dune.system_id, 0)
        self._console = ImcCodec(CONSOLE_ID)
        self._wall = wall
        self.dropped_not_active = 0  # vehicle messages the daemon did not get: it was not an active node

    def to_daemon(self, msgs: list[ImcMessage], now_s: float) -> list[ImcMessage]:
        """What the vehicle sent, as the daemon receives it (nothing unless the daemon is an active node)."""
        if not msgs:
            return []
        if self.daemon_id not in {i for i, _ in self.vehicle.autopilot.recipients(now_s)}:
            self.dropped_not_active += len(msgs)
            return []
        for m in msgs:
            self._to_daemon.append(("udp", encode(m)))  # the header as the vehicle stamped it
        return [m for m, _raw in self.companion.recv()]

    def from_daemon(self, msgs: list[ImcMessage]) -> None:
        """The daemon sends ``msgs`` (packed; an Announce to the discovery port as well)."""
        for m in msgs:
            self.companion.send(m)

    def vehicle_receives(self, now_s: float) -> list[ImcMessage]:
        """The vehicle handles what arrived at its ports; returns its replies."""
        replies: list[ImcMessage] = []
        while self._to_vehicle:
            port, raw = self._to_vehicle.popleft()
            for m in self._vehicle_codec.parse(raw):
                replies.extend(self.vehicle.handle(m, now_s, via=port))
        return replies

    def operator(self, msg: ImcMessage, now_s: float) -> list[ImcMessage]:
        """A console sends ``msg`` to the vehicle (announcing and heartbeating first, as Neptus does); the vehicle's replies."""
        t = self._wall()
        announce = self._console.pack(imc.Announce(sys_name="neptus-test", sys_type=SYS_CCU, owner=0xFFFF,
                                                   services=CONSOLE_SERVICES), t)  # fmt: skip
        out: list[ImcMessage] = []
        for port, raw in (("discovery", announce), ("udp", self._console.pack(imc.Heartbeat(), t)),
                          ("udp", self._console.pack(msg, t))):  # fmt: skip
            for m in self._vehicle_codec.parse(raw):
                out.extend(self.vehicle.handle(m, now_s, via=port))
        return out
