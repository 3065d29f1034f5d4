"""The IMC target link over real loopback sockets: a fake IMC system (a DUNE vessel's UDP transport and
discovery ports) announcing itself and sending EstimatedState; the link's announce, heartbeat and filters."""

from __future__ import annotations

import math
import socket

import pytest

from rmpf_link.codec.target_uri import TargetUriError, parse_target_uri
from rmpf_link.config import ConfigError, config_from_dict
from rmpf_link.config.estimator import FEED_DEFAULTS
from rmpf_link.imc.codec import ImcCodec
from rmpf_link.imc.messages import Announce, EstimatedState, Heartbeat
from rmpf_link.imc.spec import SYS_CCU, SYS_USV
from rmpf_link.imc.uri import udp_service
from rmpf_link.links.base import DatumQueue
from rmpf_link.links.factory import open_publisher, open_subscriber
from rmpf_link.links.ports import free_port
from rmpf_link.model.geodesy import GeoOrigin, wgs84_to_ned
from tests.helpers.procs import wait_for

DEADLINE_S = 5.0
BOAT_ID = 0x0801
REF = GeoOrigin(41.1850, -8.7040, 0.0)


class FakeSystem:
    """An IMC system on loopback: its UDP transport socket and (optionally) its discovery socket."""

    def __init__(self, name: str = "boat", imc_id: int = BOAT_ID, discovery: bool = True) -> None:
        self.name = name
        self.codec = ImcCodec(imc_id, 0)
        self.sock = self._bind()
        self.discovery = self._bind() if discovery else None
        self.port = self.sock.getsockname()[1]

    @staticmethod
    def _bind() -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.settimeout(DEADLINE_S)
        return s

    def uri(self, discovery_port: int | str | None = None) -> str:
        d = discovery_port if discovery_port is not None else self.discovery.getsockname()[1]
        return f"imc+udp://127.0.0.1:{self.port}?system={self.name}&discovery={d}"

    def recv(self, sock: socket.socket, name: str, n: int = 1) -> list:
        """The next ``n`` messages named ``name`` arriving on ``sock`` (others skipped), each within the deadline."""
        got = []
        while len(got) < n:
            data, _ = sock.recvfrom(65535)
            got += [m for m in self.codec.parse(data) if m.get_type() == name]
        return got[:n]

    def send(self, msg, to_port: int, t: float = 1.7e9) -> None:
        self.sock.sendto(self.codec.pack(msg, t), ("127.0.0.1", to_port))

    def announce(self) -> Announce:
        return Announce(sys_name=self.name, sys_type=SYS_USV, owner=0xFFFF, services=f"imc+udp://127.0.0.1:{self.port}/")

    def close(self) -> None:
        for s in (self.sock, self.discovery):
            if s is not None:
                s.close()


def state(north_m: float, t_psi: float = 0.3) -> EstimatedState:
    return EstimatedState(lat=math.radians(REF.lat_deg), lon=math.radians(REF.lon_deg), x=north_m, psi=t_psi, vx=1.0)


@pytest.fixture
def boat():
    b = FakeSystem()
    yield b
    b.close()


def test_the_link_announces_to_the_discovery_and_udp_ports_and_heartbeats(boat):
    q = DatumQueue(8)
    link = open_subscriber(boat.uri(), q)
    try:
        (ann,) = boat.recv(boat.discovery, "Announce")  # what makes DUNE register the node
        assert ann.sys_type == SYS_CCU and ann.sys_name == f"rmpf-link-target-{link.port}"
        assert udp_service(ann.services) == ("127.0.0.1", link.port)
        assert ann.src == link.imc_id and 0x4000 <= link.imc_id <= 0x7FFF
        boat.recv(boat.sock, "Announce")  # to the UDP port as well
        first, second = boat.recv(boat.sock, "Heartbeat", 2)  # 1 Hz
        assert 0.8 <= second.timestamp - first.timestamp <= 1.5
        st = link.stats()
        assert st["discovery_port"] is None  # the boat holds the only discovery port: the link goes without
        assert st["heartbeats_sent"] >= 2 and st["announces_sent"] >= 1 and st["local_port"] == link.port
    finally:
        link.close()


def test_states_of_the_named_system_only_after_its_announce(boat):
    q = DatumQueue(16)
    link = open_subscriber(boat.uri(), q)
    try:
        boat.recv(boat.sock, "Heartbeat")  # the link is up
        boat.send(state(5.0), link.port)  # before the boat announced: not taken
        boat.send(boat.announce(), link.port)
        other = FakeSystem("other", 0x0802, discovery=False)
        try:
            other.send(Announce(sys_name="other"), link.port)
            other.send(state(7.0), link.port)  # another system's state
        finally:
            other.close()
        boat.sock.sendto(b"\xfe\x54 not a packet", ("127.0.0.1", link.port))  # garbage
        boat.send(state(100.0, 0.3), link.port, t=1.7e9 + 1.0)
        assert q.wait(DEADLINE_S)
        (d,) = q.drain()
        assert d.transport == "imc+udp" and d.sender == f"127.0.0.1:{boat.port}" and d.wire is None
        s = d.sample
        assert s.source_id == BOAT_ID and s.t_unix_s == 1.7e9 + 1.0 and s.heading_rad == pytest.approx(0.3, abs=1e-6)
        n, e, _ = wgs84_to_ned(*s.pos, REF)
        assert n == pytest.approx(100.0, abs=1e-3) and e == pytest.approx(0.0, abs=1e-3)
        st = link.stats()
        assert (st["received"], st["delivered"], st["before_announce"], st["other_systems"], st["malformed"]) == (6, 1, 1, 1, 1)
        assert st["system_id"] == BOAT_ID and st["announces"] == 2 and st["estimated_state"] == 1
    finally:
        link.close()


def _two_free_ports() -> tuple[int, int]:
    """Two consecutive free UDP ports on loopback (a discovery range)."""
    for _ in range(50):
        p = free_port()
        try:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.bind(("127.0.0.1", p + 1))
            return p, p + 1
        except OSError:
            continue
    raise RuntimeError("no two consecutive free ports")


def test_an_announce_on_the_links_discovery_port_names_the_system():
    """DUNE announces only to the discovery ports (loopback, broadcast, multicast): the link listens on the first free one."""
    boat = FakeSystem(discovery=False)
    first, d_port = _two_free_ports()  # the system's range: it binds the first, the link never takes that one
    q = DatumQueue(4)
    link = open_subscriber(boat.uri(f"{first}-{d_port}"), q)
    try:
        assert link.stats()["discovery_port"] == d_port
        boat.recv(boat.sock, "Heartbeat")
        boat.send(boat.announce(), d_port)  # as DUNE's Transports.Announce sends it to 127.0.0.1:30100-30104
        boat.send(state(20.0), link.port, t=1.7e9 + 2.0)
        assert q.wait(DEADLINE_S)
        assert q.get_nowait().sample.source_id == BOAT_ID
        st = link.stats()
        assert st["announces"] == 1  # its own Announce, looped back to its discovery port, is not counted
    finally:
        link.close()
        boat.close()


def test_heartbeat_is_a_heartbeat_and_close_is_prompt(boat):
    link = open_subscriber(boat.uri(), DatumQueue())
    try:
        (hb,) = boat.recv(boat.sock, "Heartbeat")
        assert isinstance(hb, Heartbeat)
    finally:
        link.close()
    link.close()  # twice: no error


# ----------------------------------------------------------------------------- URIs and configuration


def test_uri_and_configuration():
    u = parse_target_uri("imc+udp://127.0.0.1:6002?system=caravela")
    assert (u.kind, u.feed, u.host, u.port, u.imc.system, u.imc.discovery_ports) == (
        "imc+udp", "imc", "127.0.0.1", 6002, "caravela", tuple(range(30100, 30105)))  # fmt: skip
    with pytest.raises(TargetUriError, match=r"\?system=NAME"):
        parse_target_uri("imc+udp://127.0.0.1:6002")
    with pytest.raises(TargetUriError, match="unknown query key"):
        parse_target_uri("imc+udp://127.0.0.1:6002?system=a&mmsi=1")
    assert FEED_DEFAULTS["imc"].timeout_s == 10.0 and FEED_DEFAULTS["imc"].max_age_s == 2.0
    cfg = config_from_dict({"target_link": {"uri": "imc+udp://127.0.0.1:6002?system=a"}})
    assert cfg.with_feed_defaults().target_link.max_age_s == 2.0
    with pytest.raises(ConfigError, match="hmac_key_file.*IMC carries no signature"):
        config_from_dict({"target_link": {"uri": "imc+udp://127.0.0.1:6002?system=a", "hmac_key_file": "k.key"}})
    with pytest.raises(ValueError, match="opened by the IMC system"):
        open_publisher("imc+udp://127.0.0.1:6002?system=a")


# ----------------------------------------------------------------------------- the simulator's IMC vessel


def test_the_vessel_sends_only_to_a_node_announced_on_its_discovery_port_and_heartbeating():
    from rmpf_link.config.sim import TargetSimConfig
    from sim.imc_publisher import ImcVessel

    q_port, d_port = free_port(), free_port()
    uri = parse_target_uri(f"imc+udp://127.0.0.1:{q_port}?system=boat&discovery={d_port}")
    vessel = ImcVessel(uri, TargetSimConfig())
    node = FakeSystem("console", 0x4001, discovery=False)  # a console (Neptus-like) or a follower
    node.sock.settimeout(0.3)
    try:
        ann = Announce(sys_name="console", sys_type=SYS_CCU, services=f"imc+udp://127.0.0.1:{node.port}/")
        node.send(ann, q_port)  # an Announce to the UDP port registers nothing (as DUNE)
        node.send(Heartbeat(), q_port)
        vessel.publish(b"state")
        with pytest.raises(socket.timeout):
            node.sock.recvfrom(65535)
        node.sock.settimeout(DEADLINE_S)
        node.send(ann, d_port)  # to the discovery port: known
        node.send(Heartbeat(), q_port)  # heard: active, and the vessel announces itself to it at once
        (va,) = node.recv(node.sock, "Announce")
        assert va.sys_name == "boat" and va.sys_type == SYS_USV and va.src == 0x0801 and va.dst == 0x4001
        assert udp_service(va.services) == ("127.0.0.1", q_port)
        node.recv(node.sock, "Heartbeat")
        packet = ImcCodec(0x0801).pack(state(3.0), 1.7e9)
        vessel.publish(packet)
        while True:  # the state, among the vessel's heartbeats
            data, _ = node.sock.recvfrom(65535)
            if data == packet:
                break
        st = vessel.stats()
        assert st["active_nodes"] == 1 and st["published"] == 1 and st["announces_on_udp_port"] == 1
        assert st["unannounced"] == 1 and st["nodes"] == {"0x4001": {"name": "console", "addr": f"127.0.0.1:{node.port}"}}
    finally:
        vessel.close()
        node.close()


def test_the_vessel_and_the_link_together():
    """The daemon's link follows the simulator's vessel: announce, heartbeat, learned address, samples."""
    from rmpf_link.config.sim import TargetSimConfig
    from sim.imc_publisher import ImcVessel, imc_encoder
    from sim.target import MeasuredPose

    q_port, d_port = free_port(), free_port()
    text = f"imc+udp://127.0.0.1:{q_port}?system=boat&discovery={d_port}"
    cfg = TargetSimConfig(include_velocity=True)
    vessel = ImcVessel(parse_target_uri(text), cfg)
    q = DatumQueue(4)
    link = open_subscriber(text, q)
    encode = imc_encoder(cfg)
    try:
        assert wait_for(lambda: link.stats()["system_id"] == 0x0801, DEADLINE_S, 0.05)  # the vessel's Announce reached the link
        vessel.publish(encode(MeasuredPose(0, 0.0, 1.7e9, (12.0, 5.0, 0.0), 1.0, (0.5, 0.0, 0.0), None)))
        assert q.wait(DEADLINE_S)
        s = q.get_nowait().sample
        n, e, _ = wgs84_to_ned(*s.pos, GeoOrigin(cfg.origin_lat_deg, cfg.origin_lon_deg, cfg.origin_alt_m))
        assert (round(n, 3), round(e, 3)) == (12.0, 5.0) and s.source_id == 0x0801
    finally:
        link.close()
        vessel.close()

