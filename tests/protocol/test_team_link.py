"""The team link over real Zenoh sessions on loopback (rmpf_link/links/team.py): peers meshed by gossip, or a router."""

from __future__ import annotations

import socket
import threading

import pytest

from rmpf_link.codec import team_wire
from rmpf_link.config import config_from_dict
from rmpf_link.links.team import open_team_link
from rmpf_link.links.zenoh_config import open_router
from tests.helpers.procs import free_port, wait_for


def team_cfg(i: int, n: int, uri: str):
    return config_from_dict({"team": {"name": "t", "index": i, "members": n, "uri": uri}}).team


class Inbox:
    def __init__(self) -> None:
        self.got: list[bytes] = []
        self.lock = threading.Lock()

    def __call__(self, payload: bytes, arrival_s: float) -> None:
        with self.lock:
            self.got.append(payload)

    def senders(self) -> set[int]:
        with self.lock:
            return {team_wire.decode(p).index for p in self.got}


def exchange(links, inboxes, n: int) -> None:
    def everyone_heard_everyone() -> bool:
        for i, link in enumerate(links):
            link.publish(team_wire.encode(team_wire.TeamMessage(i, n, 0, 1.8e9, 0.0, 1.0, (0.0, 0.0, 0.0), 0.0, 0.0, True)))
        return all(box.senders() == set(range(n)) - {i} for i, box in enumerate(inboxes))

    assert wait_for(everyone_heard_everyone, 15.0, poll_s=0.2), [box.senders() for box in inboxes]


def test_peers_on_one_host_mesh_through_the_rendezvous_and_keep_talking_without_it():
    n = 3
    uri = f"zenoh://tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    inboxes = [Inbox() for _ in range(n)]
    links = [open_team_link(team_cfg(i, n, uri), inboxes[i]) for i in range(n)]
    try:
        exchange(links, inboxes, n)
        assert all(team_wire.decode(p).index != i for i, box in enumerate(inboxes) for p in box.got)  # no own echo
        links[0].close()  # the rendezvous goes away: 1 and 2 are connected to each other
        for box in inboxes:
            box.got.clear()
        exchange_two = [links[1], links[2]]

        def both() -> bool:
            for k, link in zip((1, 2), exchange_two):
                link.publish(team_wire.encode(team_wire.TeamMessage(k, n, 1, 1.8e9, 0.0, 1.0, (0.0, 0.0, 0.0), 0.0, 0.0, True)))
            return inboxes[1].senders() == {2} and inboxes[2].senders() == {1}

        assert wait_for(both, 10.0, poll_s=0.2)
        assert links[1].stats()["published"] > 0 and links[1].stats()["bytes_published"] >= 80
    finally:
        for link in links:
            link.close()


def test_members_as_clients_of_a_router():
    n = 3
    locator = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    router = open_router(locator)
    inboxes = [Inbox() for _ in range(n)]
    links = [open_team_link(team_cfg(i, n, f"zenoh+client://{locator}"), inboxes[i]) for i in range(n)]
    try:
        exchange(links, inboxes, n)
    finally:
        for link in links:
            link.close()
        router.close()


def test_a_client_member_waits_for_its_router():
    locator = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    box = Inbox()
    link = open_team_link(team_cfg(1, 2, f"zenoh+client://{locator}"), box)
    try:
        link.publish(b"x" * 80)  # no router yet: dropped and counted, never raised
        assert link.stats()["connected"] is False and link.stats()["dropped_not_open"] == 1
        router = open_router(locator)
        try:
            assert wait_for(lambda: link.stats()["connected"], 10.0)
        finally:
            router.close()
    finally:
        link.close()


def test_a_bad_team_uri_is_refused():
    with pytest.raises(ValueError):
        config_from_dict({"team": {"name": "t", "uri": "udp://127.0.0.1:9"}})


def test_a_ring_member_subscribes_to_its_neighbours_only():
    n = 4
    locator = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    router = open_router(locator)
    cfgs = [config_from_dict({"team": {"name": "t", "index": i, "members": n, "topology": "ring",
                                       "uri": f"zenoh+client://{locator}"}}).team for i in range(n)]  # fmt: skip
    inboxes = [Inbox() for _ in range(n)]
    links = [open_team_link(c, box) for c, box in zip(cfgs, inboxes)]
    try:
        def ring_heard() -> bool:
            for i, link in enumerate(links):
                link.publish(team_wire.encode(team_wire.TeamMessage(i, n, 0, 1.8e9, 0.0, 1.0, (0.0, 0.0, 0.0), 0.0, 0.0, True)))
            return all(box.senders() == {(i - 1) % n, (i + 1) % n} for i, box in enumerate(inboxes))

        assert wait_for(ring_heard, 15.0, poll_s=0.2), [box.senders() for box in inboxes]
        assert all(2 not in box.senders() for box in inboxes[0:1])  # member 0 never receives member 2's messages
    finally:
        for link in links:
            link.close()
        router.close()
