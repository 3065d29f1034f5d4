"""The team link over real Zenoh sessions on loopback (rmpf_link/links/team.py): peers meshed by gossip, or a router."""

from __future__ import annotations

import contextlib
import socket
import time
from collections.abc import Iterator

import pytest

from rmpf_link.codec import team_wire
from rmpf_link.config import config_from_dict
from rmpf_link.guidance.team_schedule import publish_slot_s
from rmpf_link.links.team import open_team_link
from rmpf_link.links.zenoh_config import open_router
from tests.helpers.procs import free_port, wait_for


def team_cfg(i: int, n: int, uri: str):
    return config_from_dict({"team": {"name": "t", "index": i, "members": n, "uri": uri}}).team


class Inbox:
    """What a member's link has received, taken from it (as the daemon's loop does) whenever asked."""

    def __init__(self) -> None:
        self.link = None
        self.got: list[bytes] = []
        self.wall_s: list[float] = []  # the UNIX time each was taken (the tests poll every few ms)

    def take(self) -> None:
        if self.link is not None:
            for payload in self.link.receive():
                self.got.append(payload)
                self.wall_s.append(time.time())

    def arrivals_made_at(self, t_unix_s: float) -> list[float]:
        self.take()
        return [w for p, w in zip(self.got, self.wall_s) if team_wire.decode(p).t_unix_s == t_unix_s]

    def senders(self) -> set[int]:
        self.take()
        return {team_wire.decode(p).index for p in self.got}


def open_links(cfgs, inboxes: list[Inbox]) -> list:
    links = [open_team_link(c) for c in cfgs]
    for link, box in zip(links, inboxes):
        box.link = link
    return links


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
    links = open_links([team_cfg(i, n, uri) for i in range(n)], inboxes)
    try:
        exchange(links, inboxes, n)
        assert all(team_wire.decode(p).index != i for i, box in enumerate(inboxes) for p in box.got)  # no own echo
        links[0].close()  # the rendezvous goes away: 1 and 2 are connected to each other
        for box in inboxes:
            box.take()  # what member 0 sent before it closed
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


@contextlib.contextmanager
def clients_of_a_router(n: int) -> Iterator[tuple[list, list[Inbox]]]:
    """n members as clients of a router on a port picked now, each subscribed (an exchange done)."""
    locator = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    router = open_router(locator)
    inboxes = [Inbox() for _ in range(n)]
    links = open_links([team_cfg(i, n, f"zenoh+client://{locator}") for i in range(n)], inboxes)
    try:
        exchange(links, inboxes, n)
        yield links, inboxes
    finally:
        for link in links:
            link.close()
        router.close()


def test_members_as_clients_of_a_router():
    with clients_of_a_router(3) as (links, _):
        assert all(link.stats()["connected"] for link in links)


def test_messages_leave_together_at_their_slot_on_the_teams_grid():
    n = 2
    with clients_of_a_router(n) as (links, inboxes):
        made = time.time()
        for seq in range(3):  # three messages queued in one slot (a daemon makes one a slot; the link sends any)
            links[1].publish(team_wire.encode(team_wire.TeamMessage(1, n, seq, made, 0.0, 1.0, (0.0, 0.0, 0.0), 0.0, 0.0, True)))
        # the publisher drops rather than blocks under congestion (on a loaded machine the three did not all arrive
        # within 10 s once, in a clean-clone CI run; the receiver counts a loss): none that arrives left before its slot
        assert wait_for(lambda: len(inboxes[0].arrivals_made_at(made)) >= 1, 10.0, poll_s=0.002)
        wait_for(lambda: len(inboxes[0].arrivals_made_at(made)) == 3, 2.0, poll_s=0.002)
        slot = publish_slot_s(made, team_cfg(1, n, "zenoh://tcp/127.0.0.1:1").publish_rate_hz)  # 5 Hz: the next 0.2 s
        assert min(inboxes[0].arrivals_made_at(made)) >= slot - 1e-3  # none before its slot's instant


def test_a_client_member_waits_for_its_router():
    locator = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    link = open_team_link(team_cfg(1, 2, f"zenoh+client://{locator}"))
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
    links = open_links(cfgs, inboxes)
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
