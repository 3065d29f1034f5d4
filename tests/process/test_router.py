"""``rmpf-link router`` as a real process: READY, client-mode sessions meeting through it, clean exits."""

from __future__ import annotations

import math
import signal
import socket
import threading

import pytest

from rmpf_link.cli import main as rmpf_link_main
from rmpf_link.codec.wire import decode_sample
from rmpf_link.links.router import check_locator
from rmpf_link.links.base import DatumQueue
from rmpf_link.links.factory import open_subscriber
from rmpf_link.links.zenoh_config import client_connect, open_session
from tests.helpers.procs import Proc, free_port


START_S = 20.0


def start_router(port: int) -> Proc:
    router = Proc(["-m", "rmpf_link.cli", "router", "--listen", f"tcp/127.0.0.1:{port}"])
    line = router.wait_line("READY", START_S)
    assert line == f"READY router=tcp/127.0.0.1:{port}", (router.lines, router.err)
    return router


def can_listen(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


@pytest.fixture(scope="module")
def router():
    port = free_port(socket.SOCK_STREAM)
    proc = start_router(port)
    yield f"tcp/127.0.0.1:{port}"
    assert proc.stop(signal.SIGTERM) == 0, proc.err


class ClientPair:
    """A publishing and a subscribing client session of the router at ``locator``."""

    KEY = "rmpf/test/router"

    def __init__(self, locator: str) -> None:
        self.pub_session = open_session(client_connect(locator))
        self.sub_session = open_session(client_connect(locator))
        self.got: list[bytes] = []
        self.arrived = threading.Event()
        self.sub_session.declare_subscriber(self.KEY, self._on_sample)
        self.pub = self.pub_session.declare_publisher(self.KEY)

    def _on_sample(self, sample) -> None:
        self.got.append(sample.payload.to_bytes())
        self.arrived.set()

    def exchange(self, tag: str, timeout_s: float) -> bytes | None:
        """Publish ``tag`` every 50 ms until one arrives (routes propagate asynchronously)."""
        self.arrived.clear()
        for _ in range(int(timeout_s / 0.05)):
            self.pub.put(tag.encode())
            if self.arrived.wait(0.05):
                return self.got[-1]
        return None

    def close(self) -> None:
        self.pub_session.close()
        self.sub_session.close()


def test_two_client_sessions_exchange_samples_through_the_router(router):
    pair = ClientPair(router)
    try:
        assert pair.exchange("hello", 10.0) == b"hello"
    finally:
        pair.close()


def test_clients_reconnect_to_a_restarted_router():
    port = free_port(socket.SOCK_STREAM)
    first = start_router(port)
    pair = ClientPair(f"tcp/127.0.0.1:{port}")
    try:
        assert pair.exchange("before", 10.0) == b"before"
        assert first.stop(signal.SIGTERM) == 0
        second = start_router(port)
        try:
            assert pair.exchange("after", 15.0) == b"after"
        finally:
            assert second.stop(signal.SIGTERM) == 0
    finally:
        pair.close()


def test_target_simulator_reaches_a_client_subscriber_through_the_router(router):
    """``rmpf-sim target --target zenoh+client://...`` and the daemon's subscriber, both clients."""
    uri = f"zenoh+client://{router}"
    queue = DatumQueue(maxlen=16)
    sub = open_subscriber(uri, queue)
    target = Proc(["-m", "sim.cli", "target", "--target", uri])
    try:
        assert target.wait_line("READY", START_S) == f"READY target={uri}", target.err
        assert queue.wait(10.0), (sub.stats(), target.err)
        datum = queue.get_nowait()
        assert datum is not None and datum.transport == "zenoh+client" and datum.wire is not None
        sample = decode_sample(datum.wire)
        # the default target loiters on a 60 m circle about the origin (noise variance 0.1 m^2)
        assert sample.frame == "ned" and abs(math.hypot(sample.pos[0], sample.pos[1]) - 60.0) < 3.0
    finally:
        assert target.stop(signal.SIGINT) == 0, target.err
        sub.close()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_router_exits_0_on_signal_and_releases_its_port(sig):
    port = free_port(socket.SOCK_STREAM)
    router = start_router(port)
    assert not can_listen(port)
    assert router.stop(sig) == 0, router.err
    assert any(f"stopped on {signal.Signals(sig).name}" in line for line in router.err)
    assert can_listen(port)


def test_bad_locator_exits_2_as_a_process():
    router = Proc(["-m", "rmpf_link.cli", "router", "--listen", "tcp/127.0.0.1"])
    assert router.p.wait(timeout=30) == 2
    assert any("--listen 'tcp/127.0.0.1': missing HOST:PORT" in line for line in router.err), router.err
    assert not any(line.startswith("READY") for line in router.lines)


@pytest.mark.parametrize(
    "locator, reason",
    [
        ("tcp", "PROTOCOL/ADDRESS"),
        ("tcp/127.0.0.1:0", "port '0' is not a number in 1..65535"),
        ("tcp/127.0.0.1:70000", "port '70000'"),
        ("carrier-pigeon/127.0.0.1:7000", "unknown Zenoh protocol 'carrier-pigeon'"),
        ("tcp/::1:7000", "IPv6"),
    ],
)
def test_bad_locator_exits_2_with_the_reason(capsys, locator, reason):
    assert rmpf_link_main(["router", "--listen", locator]) == 2
    err = capsys.readouterr().err
    assert f"--listen {locator!r}" in err and reason in err


def test_a_locator_that_cannot_be_listened_on_exits_2(capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert rmpf_link_main(["router", "--listen", f"tcp/127.0.0.1:{port}"]) == 2
    err = capsys.readouterr()
    assert "cannot listen" in err.err and "READY" not in err.out


@pytest.mark.parametrize("locator", ["tcp/0.0.0.0:7460", "tcp/[::]:7460", "udp/127.0.0.1:9000", "tcp/router:7460"])  # parsed, not bound
def test_check_locator_accepts_deployment_locators(locator):
    assert check_locator(locator) == locator
