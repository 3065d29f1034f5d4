"""The team link: each member publishes its state on KEY/NAME/INDEX and hears KEY/NAME/* (docs/team.md).

By ``team.uri``:

- ``zenoh://LOCATOR`` (peers, one host): member 0 listens on the locator, the others listen on an
  ephemeral port of the locator's host and connect to it; gossip scouting (multicast off) then
  tells every peer of the others, so the members end up meshed and a message goes straight from
  its sender to each receiver, also after member 0 has gone.
- ``zenoh+client://LOCATOR`` (any hosts): every member is a client of the router there
  (``rmpf-link router``, or any Zenoh router); opening is retried in the background while the
  router is away.

In-process runs (tests, experiments) carry team messages without a link: the lockstep team
world (``sim/worlds/team.py``) hands them to each engine through a simulated lossy channel.

Messages are published with congestion control DROP and ``express`` (a team report is
perishable: the next one replaces it), each at the instant of its slot on the team's grid of
UNIX time (:func:`~rmpf_link.guidance.team_schedule.publish_slot_s`, every 1 / ``team.publish_rate_hz``):
a sender thread holds it until then, so the members' messages travel together and each member
can receive them in one wake-up of Zenoh's receiving side instead of one each (docs/team.md,
"Cost"). With ``topology: all`` a member
subscribes to the team's wildcard and hears every other member; with ``ring`` or ``explicit``
it subscribes to its neighbours' keys only, so Zenoh delivers (and the member pays for) nothing
else. What arrives waits in a ring of ``RECEIVE_CAPACITY`` messages on Zenoh's side (the oldest
dropped when it is full: the seq gaps count them as lost) until the daemon's loop takes it with
:meth:`ZenohTeamLink.receive`, once a tick: Zenoh's receiving thread never runs Python for a team
message (in the bench's daemons their extra CPU went from 0.17 % of a core to nothing
measurable: docs/team.md, "Cost"), and the
coordination, which only uses the reports at the tick, sees the same ones. The member's own
messages are not delivered to it.
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict, deque
from typing import Any

from rmpf_link.codec.target_uri import parse_target_uri
from rmpf_link.config.team import TeamConfig
from rmpf_link.control.coordination import neighbours_of
from rmpf_link.guidance.team_schedule import slot_wait_s
from rmpf_link.links.base import Clock, LinkOpenError

QUEUE_MESSAGES = 8  # messages waiting for their slot (one a slot in use); beyond: dropped, counted
RECEIVE_CAPACITY = 256  # messages held for receive(): 20 members' slots for over 2 s of a stalled loop


def team_peer_config(locator: str, rendezvous: bool) -> dict[str, Any]:
    """A team member's peer session: the rendezvous listens on ``locator``, the others connect to it; gossip on."""
    from rmpf_link.links import zenoh_config

    host = locator.rsplit(":", 1)[0]  # e.g. tcp/127.0.0.1
    listen = [locator] if rendezvous else [f"{host}:0"]
    cfg = zenoh_config.peer_listen(listen[0]) if rendezvous else zenoh_config.peer_connect(locator)
    cfg["listen"] = {"endpoints": listen}
    cfg["scouting"] = {**cfg["scouting"], "gossip": {"enabled": True}}
    return cfg


class ZenohTeamLink:
    """One member's Zenoh session on the team's key expressions (module docstring)."""

    def __init__(
        self,
        cfg: TeamConfig,
        clock: Clock = time.monotonic,
        retry_s: float = 0.5,
        wall_clock: Clock = time.time,
    ) -> None:
        from rmpf_link.links import zenoh_config

        self._zc = zenoh_config
        self._cfg = cfg
        self._clock = clock
        self._wall = wall_clock
        self._retry_s = retry_s
        self._own_key = cfg.member_key(cfg.index)
        uri = parse_target_uri(cfg.uri)
        if uri.kind == "zenoh":
            self._config = team_peer_config(uri.locator, rendezvous=cfg.index == 0)
        elif uri.kind == "zenoh+client":
            self._config = zenoh_config.client_connect(uri.locator)
        else:
            raise ValueError(f"team.uri {cfg.uri}: expected zenoh:// or zenoh+client://")
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._session: Any = None
        self._pub: Any = None
        self._subs: list[Any] = []
        self.counters: dict[str, Any] = defaultdict(int)
        self.counters["last_error"] = ""
        self._outbox: deque[tuple[float, bytes]] = deque()  # (its slot's instant, monotonic; payload), in order
        self._wake = threading.Condition()
        self._sender = threading.Thread(target=self._send_in_slots, name="rmpf-team-send", daemon=True)
        self._retry_thread: threading.Thread | None = None
        if not self._try_open(raise_errors=uri.kind == "zenoh"):
            self._retry_thread = threading.Thread(target=self._retry, name="rmpf-team-zenoh-open", daemon=True)
            self._retry_thread.start()
        self._sender.start()

    def _try_open(self, raise_errors: bool = False) -> bool:
        import zenoh

        try:
            session = self._zc.open_session(self._config)
        except LinkOpenError as exc:
            if raise_errors:
                raise
            self.counters["open_failures"] += 1
            self.counters["last_error"] = str(exc)
            return False
        pub = session.declare_publisher(self._own_key, congestion_control=zenoh.CongestionControl.DROP, express=True)
        subs = [  # REMOTE: this session's own messages are not delivered back to it
            session.declare_subscriber(key, zenoh.handlers.RingChannel(RECEIVE_CAPACITY), allowed_origin=zenoh.Locality.REMOTE)
            for key in self._subscriptions()
        ]
        with self._lock:
            if self._stop.is_set():
                session.close()
                return True
            self._session, self._pub, self._subs = session, pub, subs
        return True

    def _subscriptions(self) -> list[str]:
        """The team's wildcard for ``topology: all``; else only the neighbours' keys (Zenoh then delivers nothing else)."""
        c = self._cfg
        if c.topology == "all":
            return [c.subscription_key]
        return [c.member_key(j) for j in neighbours_of(c.index, c.members, c.topology, c.neighbours)]

    def _retry(self) -> None:
        while not self._stop.wait(self._retry_s):
            if self._try_open():
                return

    def receive(self) -> list[bytes]:
        """Every team message that arrived since the last call, oldest first (never blocks)."""
        out = []
        for sub in self._subs:
            while (sample := sub.try_recv()) is not None:
                out.append(sample.payload.to_bytes())
        self.counters["received"] += len(out)
        return out

    def publish(self, payload: bytes) -> None:
        """Queue ``payload`` for its slot (never blocks); dropped and counted while the session is not open."""
        if self._pub is None:
            self.counters["dropped_not_open"] += 1
            return
        due = self._clock() + slot_wait_s(self._wall(), self._cfg.publish_rate_hz)  # monotonic: a wall-clock step moves nothing
        with self._wake:
            if len(self._outbox) >= QUEUE_MESSAGES:
                self.counters["dropped_queue_full"] += 1
                return
            self._outbox.append((due, payload))
            self._wake.notify()

    def _send_in_slots(self) -> None:
        """The sender thread: each queued message at its slot's instant, with those due with it."""
        while True:
            with self._wake:
                while not self._outbox and not self._stop.is_set():
                    self._wake.wait()
                if self._stop.is_set():
                    return
                wait_s = self._outbox[0][0] - self._clock()
                if wait_s > 0.0:
                    self._wake.wait(wait_s)
                    continue  # a stop, or the time: look again
                now = self._clock()
                batch = []
                while self._outbox and self._outbox[0][0] <= now:
                    batch.append(self._outbox.popleft()[1])
            for payload in batch:
                self._put(payload)

    def _put(self, payload: bytes) -> None:
        with self._lock:
            pub = self._pub
            if pub is None:
                self.counters["dropped_not_open"] += 1
                return
            try:
                pub.put(payload)
            except Exception as exc:  # zenoh.ZError (closing): lost, counted
                self.counters["send_errors"] += 1
                self.counters["last_error"] = str(exc)
            else:
                self.counters["published"] += 1
                self.counters["bytes_published"] += len(payload)

    def stats(self) -> dict[str, Any]:
        return {**self.counters, "connected": self._pub is not None, "uri": self._cfg.uri}

    def close(self) -> None:
        self._stop.set()
        with self._wake:
            self._wake.notify_all()
        self._sender.join(timeout=2.0)
        if self._retry_thread is not None:
            self._retry_thread.join(timeout=2.0)
        with self._lock:
            session, self._session, self._pub, self._subs = self._session, None, None, []
        if session is not None:
            session.close()


def open_team_link(cfg: TeamConfig, clock: Clock = time.monotonic, wall_clock: Clock = time.time) -> ZenohTeamLink:
    """The team link ``cfg.uri`` names (Zenoh peer or client); ``wall_clock`` times the slots."""
    return ZenohTeamLink(cfg, clock, wall_clock=wall_clock)
