"""Target links: URI parsing, sinks, and every transport end to end over real loopback sockets."""

from __future__ import annotations

import threading
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.codec.wire import TargetSample, decode_sample, encode_sample
from rmpf_link.config import ConfigError, config_from_dict
from rmpf_link.model.geodesy import GeoOrigin, ned_to_wgs84, wgs84_to_ned
from rmpf_link.codec.target_uri import ALLOWED_FORMS, TargetUriError, parse_target_uri
from rmpf_link.guidance.intake import TargetDatum
from rmpf_link.links import zenoh_config
from rmpf_link.links.base import DatumQueue, LinkOpenError
from rmpf_link.links.factory import open_publisher, open_subscriber
from rmpf_link.links.loopback import LoopbackBus
from rmpf_link.links.ports import free_tcp_port
from rmpf_link.links.udp import UdpPublisher, UdpSubscriber
from rmpf_link.links.zenoh import ZenohPublisher, ZenohSubscriber
from rmpf_link.mavlink.target_messages import EST_ATT_RATES, EST_POS, EST_VEL, MavlinkTargetEncoder

DEADLINE_S = 5.0
KEY = bytes(range(32))
ORIGIN = GeoOrigin(41.1850, -8.7040, 0.0)


def sample(seq: int = 7) -> TargetSample:
    return TargetSample(seq, 1.7e9 + seq, "ned", (60.0, -1.5, 0.0), -1.5, (0.0, -1.0, 0.0), None, 3)


def publish_until_received(pub, payload: bytes, q: DatumQueue) -> TargetDatum:
    """Zenoh needs a moment to propagate a new subscription: publish until one arrives (deadline)."""
    deadline = time.monotonic() + DEADLINE_S
    while time.monotonic() < deadline:
        pub.publish(payload)
        if q.wait(0.05):
            return q.get_nowait()  # type: ignore[return-value]
    raise AssertionError("nothing received before the deadline")


def eventually(predicate, deadline_s: float = DEADLINE_S) -> bool:
    """Poll ``predicate`` until it holds or the deadline passes (for state another thread updates)."""
    pause = threading.Event()
    deadline = time.monotonic() + deadline_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        pause.wait(0.01)
    return True


# ----------------------------------------------------------------------------- URIs


@pytest.mark.parametrize(
    "text, kind, fields",
    [
        ("udp://127.0.0.1:9000", "udp", {"host": "127.0.0.1", "port": 9000}),
        ("udp://localhost:1", "udp", {"host": "localhost", "port": 1}),
        ("udp://[::1]:65535", "udp", {"host": "::1", "port": 65535}),
        ("mavlink+udp://127.0.0.1:14600", "mavlink+udp", {"host": "127.0.0.1", "port": 14600}),
        ("zenoh://tcp/127.0.0.1:7460", "zenoh", {"locator": "tcp/127.0.0.1:7460"}),
        ("zenoh://udp/10.0.0.2:7460", "zenoh", {"locator": "udp/10.0.0.2:7460"}),
        ("zenoh+client://tcp/[::1]:7460", "zenoh+client", {"locator": "tcp/[::1]:7460"}),
        ("zenoh://unixsock-stream//tmp/z.sock", "zenoh", {"locator": "unixsock-stream//tmp/z.sock"}),
        ("loopback://fleet/target-1", "loopback", {"name": "fleet/target-1"}),
    ],
)
def test_parse_valid_uris(text, kind, fields):
    u = parse_target_uri(text)
    assert u.kind == kind and u.raw == text and str(u) == text
    for name, value in fields.items():
        assert getattr(u, name) == value
    assert u.is_mavlink == (kind == "mavlink+udp")
    assert u.is_zenoh == kind.startswith("zenoh")


@pytest.mark.parametrize(
    "text, reason",
    [
        ("127.0.0.1:9000", "missing SCHEME://"),
        ("tcp://127.0.0.1:9000", "unknown scheme 'tcp'"),
        ("udp://", "nothing after"),
        ("udp://127.0.0.1", "missing HOST:PORT"),
        ("udp://127.0.0.1:0", "port '0'"),
        ("udp://127.0.0.1:70000", "port '70000'"),
        ("udp://127.0.0.1:x", "port 'x'"),
        ("udp://::1:9000", "IPv6"),
        ("udp://[zz]:9000", "not an IPv6 address"),
        ("udp://bad_host!:9000", "not a host name"),
        ("zenoh://127.0.0.1:7460", "PROTOCOL/ADDRESS"),
        ("zenoh://serial/dev/tty", "unknown Zenoh protocol"),
        ("zenoh+client://tcp/127.0.0.1", "missing HOST:PORT"),
        ("loopback://a b", "loopback name"),
        ("udp://a\n:9000", "not a host name"),
        ("udp://h:\u0661\u0662", "is not a number"),
    ],
)
def test_parse_errors_name_the_problem_and_the_allowed_forms(text, reason):
    with pytest.raises(TargetUriError) as err:
        parse_target_uri(text)
    assert reason in str(err.value)
    assert ALLOWED_FORMS in str(err.value)


@given(
    ip=st.ip_addresses(v=4).map(str),
    port=st.integers(1, 65535),
    scheme=st.sampled_from(["udp", "mavlink+udp", "zenoh", "zenoh+client"]),
)
@settings(max_examples=100, deadline=None)
def test_parse_round_trips_every_host_and_port(ip, port, scheme):
    text = f"{scheme}://tcp/{ip}:{port}" if scheme.startswith("zenoh") else f"{scheme}://{ip}:{port}"
    u = parse_target_uri(text)
    if u.is_zenoh:
        assert u.locator == f"tcp/{ip}:{port}"
    else:
        assert (u.host, u.port) == (ip, port)


@given(text=st.text(max_size=40))
@settings(max_examples=200, deadline=None)
def test_parse_never_fails_other_than_with_a_uri_error(text):
    try:
        parse_target_uri(text)
    except TargetUriError as exc:
        assert ALLOWED_FORMS in str(exc)


def test_config_rejects_a_bad_target_uri_with_its_key():
    with pytest.raises(ConfigError) as err:
        config_from_dict({"target_link": {"uri": "zenoh://127.0.0.1:7460"}}, "site.yaml")
    assert err.value.key == "target_link.uri"
    assert "udp://HOST:PORT" in str(err.value) and "site.yaml" in str(err.value)


# ----------------------------------------------------------------------------- sinks


def test_datum_queue_latest_wins_and_counts_drops():
    q = DatumQueue(maxlen=1)
    for i in range(5):
        q(TargetDatum(float(i), "udp", wire=bytes([i])))
    assert q.dropped == 4 and q.put_count == 5 and len(q) == 1
    assert q.get_nowait().wire == b"\x04"  # type: ignore[union-attr]
    assert q.get_nowait() is None
    assert q.wait(0.0) is False


def test_datum_queue_bounded_fifo_across_threads():
    q = DatumQueue(maxlen=1000)
    writers = [threading.Thread(target=lambda k=k: [q(TargetDatum(0.0, "udp", wire=bytes([k]))) for _ in range(200)]) for k in range(4)]
    for w in writers:
        w.start()
    for w in writers:
        w.join()
    assert q.put_count == 800 and q.dropped == 0
    items = q.drain()
    assert len(items) == 800 and len(q) == 0


# ----------------------------------------------------------------------------- loopback


def test_loopback_delivers_with_the_subscriber_clock():
    bus = LoopbackBus()
    t = [12.5]
    q = DatumQueue(8)
    sub = bus.subscribe("t", q, clock=lambda: t[0])
    other = DatumQueue(8)
    bus.subscribe("elsewhere", other)
    pub = bus.publisher("t")
    assert pub.has_subscribers
    payload = encode_sample(sample(), KEY)
    pub.publish(payload)
    d = q.get_nowait()
    assert d is not None and d.arrival_s == 12.5 and d.transport == "loopback"
    assert decode_sample(d.wire, KEY) == sample()  # type: ignore[arg-type]
    assert len(other) == 0
    sub.close()
    pub.publish(payload)
    assert len(q) == 0 and not pub.has_subscribers


def test_loopback_via_uri_factories():
    bus = LoopbackBus()
    q = DatumQueue(4)
    sub = open_subscriber("loopback://x", q, bus=bus)
    pub = open_publisher("loopback://x", bus=bus)
    pub.publish(b"abc")
    assert q.get_nowait().wire == b"abc"  # type: ignore[union-attr]
    assert sub.stats()["delivered"] == 1 and pub.stats()["published"] == 1
    pub.close()
    sub.close()


def test_loopback_mavlink_and_sink_errors_are_counted():
    bus = LoopbackBus()
    calls = []

    def bad_sink(d: TargetDatum) -> None:
        calls.append(d)
        raise RuntimeError("estimator exploded")

    sub = bus.subscribe("m", bad_sink, mavlink=True)
    enc = MavlinkTargetEncoder(2, 1)
    bus.publisher("m").publish(enc.follow_target(1000, 41.0, -8.0, 3.0, 0.5))
    assert len(calls) == 1 and calls[0].mavlink is not None
    assert sub.stats()["sink_errors"] == 1 and "estimator exploded" in sub.stats()["last_error"]


# ----------------------------------------------------------------------------- UDP


def test_udp_end_to_end_with_hmac_and_callback():
    got = threading.Event()
    received: list[TargetDatum] = []

    def on_datum(d: TargetDatum) -> None:
        received.append(d)
        got.set()

    sub = UdpSubscriber("127.0.0.1", 0, on_datum)
    try:
        pub = open_publisher(f"udp://127.0.0.1:{sub.port}")
        before = time.monotonic()
        pub.publish(encode_sample(sample(), KEY))
        assert got.wait(DEADLINE_S)
        d = received[0]
        assert d.transport == "udp" and d.sender.startswith("127.0.0.1:")
        assert before <= d.arrival_s <= time.monotonic()
        assert decode_sample(d.wire, KEY) == sample()  # type: ignore[arg-type]
        assert pub.stats()["published"] == 1 and sub.stats()["delivered"] == 1
        pub.close()
    finally:
        sub.close()


def test_udp_subscriber_keeps_going_after_a_sink_error_and_closes_fast():
    q = DatumQueue(16)
    fail_once = [True]

    def sink(d: TargetDatum) -> None:
        if fail_once[0]:
            fail_once[0] = False
            raise ValueError("boom")
        q(d)

    sub = UdpSubscriber("127.0.0.1", 0, sink)
    pub = UdpPublisher("127.0.0.1", sub.port)
    pub.publish(b"first")
    pub.publish(b"second")
    assert q.wait(DEADLINE_S)
    assert q.get_nowait().wire == b"second"  # type: ignore[union-attr]
    assert sub.stats()["sink_errors"] == 1
    t = time.monotonic()
    sub.close()
    assert time.monotonic() - t < 1.0
    pub.close()


def test_udp_bind_conflict_is_a_link_open_error():
    sub = UdpSubscriber("127.0.0.1", 0, lambda d: None)
    try:
        with pytest.raises(LinkOpenError):
            open_subscriber(f"udp://127.0.0.1:{sub.port}", lambda d: None)
    finally:
        sub.close()


# ----------------------------------------------------------------------------- MAVLink over UDP


@pytest.mark.parametrize("with_velocity", [True, False])
def test_mavlink_follow_target_end_to_end(with_velocity):
    q = DatumQueue(8)
    sub = UdpSubscriber("127.0.0.1", 0, q, mavlink=True)
    pub = open_publisher(f"mavlink+udp://127.0.0.1:{sub.port}")
    try:
        ned = (60.0, -1.5, -2.0)
        lat, lon, alt = ned_to_wgs84(ned, ORIGIN)
        vel = (0.1, -1.0, 0.0) if with_velocity else None
        pub.publish(MavlinkTargetEncoder(2, 1).follow_target(12345, lat, lon, alt, -1.5, vel, (0.1, 0.1, 0.0)))
        assert q.wait(DEADLINE_S)
        d = q.get_nowait()
        m = d.mavlink  # type: ignore[union-attr]
        assert d.wire is None and d.transport == "mavlink+udp" and m is not None
        assert (m.message, m.system_id, m.component_id, m.time_ms) == ("FOLLOW_TARGET", 2, 1, 12345)
        assert m.est_capabilities & EST_POS and m.est_capabilities & EST_ATT_RATES
        assert bool(m.est_capabilities & EST_VEL) == with_velocity
        assert m.heading_rad == pytest.approx(-1.5, abs=1e-6)
        assert (m.vel_ned_m_s is None) != with_velocity
        if with_velocity:
            assert m.vel_ned_m_s == pytest.approx(vel)
        assert m.position_var_m2 == pytest.approx((0.1, 0.1, 0.0))
        back = wgs84_to_ned(m.lat_deg, m.lon_deg, m.alt_m, ORIGIN)
        assert back == pytest.approx(ned, abs=0.02)  # degE7 is ~1 cm
    finally:
        pub.close()
        sub.close()


def test_mavlink_global_position_int_garbage_and_other_messages():
    from pymavlink.dialects.v20 import common as mavlink2

    q = DatumQueue(8)
    sub = UdpSubscriber("127.0.0.1", 0, q, mavlink=True)
    pub = UdpPublisher("127.0.0.1", sub.port)
    try:
        pub.publish(b"\xfd garbage that is not MAVLink")
        mav = mavlink2.MAVLink(None, srcSystem=9, srcComponent=1)
        pub.publish(bytes(mav.heartbeat_encode(2, 0, 0, 0, 0).pack(mav)))
        pub.publish(MavlinkTargetEncoder(9, 1).global_position_int(500, 41.1851, -8.7041, 12.0, 2.0, -0.25, (1.0, -0.5, 0.1)))
        assert q.wait(DEADLINE_S)
        m = q.get_nowait().mavlink  # type: ignore[union-attr]
        assert m.message == "GLOBAL_POSITION_INT" and m.time_ms == 500  # type: ignore[union-attr]
        assert m.lat_deg == pytest.approx(41.1851) and m.alt_m == pytest.approx(12.0)  # type: ignore[union-attr]
        assert m.heading_rad == pytest.approx(-0.25, abs=1e-3)  # type: ignore[union-attr]
        assert m.vel_ned_m_s == pytest.approx((1.0, -0.5, 0.1))  # type: ignore[union-attr]
        stats = sub.stats()
        assert stats["received"] == 3 and stats["ignored"] == 1 and stats["decode_errors"] >= 1
    finally:
        pub.close()
        sub.close()


def test_mavlink_signing_required_with_a_key():
    q = DatumQueue(8)
    sub = UdpSubscriber("127.0.0.1", 0, q, mavlink=True, key=KEY, wall_clock=lambda: 1.7e9)
    pub = UdpPublisher("127.0.0.1", sub.port)
    try:
        pub.publish(MavlinkTargetEncoder(2, 1).follow_target(1, 41.0, -8.0, 0.0, 0.0))  # unsigned
        # forged, with a timestamp far ahead: must not block the genuine source's stream
        pub.publish(MavlinkTargetEncoder(2, 1, key=bytes(32)).follow_target(2, 41.0, -8.0, 0.0, 0.0, t_unix_s=2.0e9))
        good = MavlinkTargetEncoder(2, 1, key=KEY)
        frame = good.follow_target(3, 41.0, -8.0, 0.0, 0.0, t_unix_s=1.7e9)
        pub.publish(frame)
        assert q.wait(DEADLINE_S)
        m = q.get_nowait().mavlink  # type: ignore[union-attr]
        assert m.time_ms == 3 and m.signed  # type: ignore[union-attr]
        pub.publish(frame)  # a replay: same signing timestamp
        pub.publish(good.follow_target(4, 41.0, -8.0, 0.0, 0.0, t_unix_s=1.7e9))
        assert q.wait(DEADLINE_S)
        assert q.get_nowait().mavlink.time_ms == 4  # type: ignore[union-attr]
        assert sub.stats()["rejected_signature"] == 3
    finally:
        pub.close()
        sub.close()


def test_a_recorded_signed_stream_is_refused_by_a_restarted_link():
    """A signed FOLLOW_TARGET stream recorded from the air, sent to a link opened (a daemon restarted)
    more than a minute after it: every frame is a new stream too old to trust. Sent to a link whose
    clock is that of the recording, the same frames are accepted: they are genuine."""
    enc = MavlinkTargetEncoder(2, 1, key=KEY)
    recorded = [enc.follow_target(1000 * k, 41.0, -8.0, 0.0, 0.0, t_unix_s=1.7e9 + k) for k in range(10)]
    for wall_s, accepted in ((1.7e9 + 9.0 + 61.0, 0), (1.7e9, 10)):
        got: list[TargetDatum] = []
        done = threading.Event()

        def sink(d: TargetDatum) -> None:
            got.append(d)
            if d.mavlink is not None and d.mavlink.system_id == 3:
                done.set()

        sub = UdpSubscriber("127.0.0.1", 0, sink, mavlink=True, key=KEY, wall_clock=lambda w=wall_s: w)
        pub = UdpPublisher("127.0.0.1", sub.port)
        try:
            for frame in recorded:
                pub.publish(frame)
            # a live frame of another source last: when it is delivered, every frame before it was seen
            pub.publish(MavlinkTargetEncoder(3, 1, key=KEY).follow_target(0, 41.0, -8.0, 0.0, 0.0, t_unix_s=wall_s))
            assert done.wait(DEADLINE_S)
            stats = sub.stats()
            assert (stats["delivered"], stats["rejected_signature"]) == (accepted + 1, len(recorded) - accepted)
            assert [d.mavlink.time_ms for d in got[:-1]] == [1000 * k for k in range(accepted)]  # type: ignore[union-attr]
        finally:
            pub.close()
            sub.close()


# ----------------------------------------------------------------------------- Zenoh


def test_zenoh_peer_end_to_end():
    uri = parse_target_uri(f"zenoh://tcp/127.0.0.1:{free_tcp_port()}")
    pub = ZenohPublisher(uri, key_expr="test/pose")
    q = DatumQueue(4)
    sub = ZenohSubscriber(uri, q, key_expr="test/pose")
    try:
        assert sub.connected.is_set()
        d = publish_until_received(pub, encode_sample(sample(), KEY), q)
        assert d.transport == "zenoh" and d.sender == "test/pose"
        assert decode_sample(d.wire, KEY) == sample()  # type: ignore[arg-type]
        # Zenoh updates the publisher's matching status on its own thread: it may lag the first delivery
        assert eventually(lambda: pub.has_subscribers) and pub.stats()["has_subscribers"]
    finally:
        sub.close()
        pub.close()


def test_zenoh_peer_listen_conflict_is_a_link_open_error():
    uri = parse_target_uri(f"zenoh://tcp/127.0.0.1:{free_tcp_port()}")
    pub = ZenohPublisher(uri)
    try:
        with pytest.raises(LinkOpenError):
            ZenohPublisher(uri)
    finally:
        pub.close()


def test_zenoh_client_through_a_router_started_late():
    locator = f"tcp/127.0.0.1:{free_tcp_port()}"
    uri = parse_target_uri(f"zenoh+client://{locator}")
    q = DatumQueue(4)
    sub = open_subscriber(uri, q)  # no router yet: retries in the background
    router = None
    try:
        assert isinstance(sub, ZenohSubscriber) and not sub.connected.is_set()
        with pytest.raises(LinkOpenError):
            open_publisher(uri)
        router = zenoh_config.open_router(locator)
        assert sub.connected.wait(DEADLINE_S)
        assert sub.stats()["open_failures"] >= 1
        pub = open_publisher(uri)
        d = publish_until_received(pub, b"through the router", q)
        assert d.wire == b"through the router" and d.transport == "zenoh+client"
        pub.close()
    finally:
        sub.close()
        if router is not None:
            router.close()


def test_zenoh_configs_have_scouting_off():
    for cfg in (
        zenoh_config.peer_listen("tcp/127.0.0.1:1"),
        zenoh_config.peer_connect("tcp/127.0.0.1:1"),
        zenoh_config.client_connect("tcp/127.0.0.1:1"),
        zenoh_config.router_listen("tcp/127.0.0.1:1"),
    ):
        assert cfg["scouting"]["multicast"]["enabled"] is False
        assert cfg["scouting"]["gossip"]["enabled"] is False
    assert zenoh_config.peer_listen("tcp/127.0.0.1:1")["listen"]["endpoints"] == ["tcp/127.0.0.1:1"]
    assert zenoh_config.peer_connect("tcp/127.0.0.1:1")["connect"]["endpoints"] == ["tcp/127.0.0.1:1"]
    assert zenoh_config.client_connect("tcp/127.0.0.1:1")["mode"] == "client"

