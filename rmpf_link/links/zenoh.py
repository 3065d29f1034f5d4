"""Zenoh target links (``zenoh://`` peer, ``zenoh+client://`` through a router), both directions.

The source's side listens on the locator (peer) or connects to the router (client) and
publishes; the daemon's side connects and subscribes. Session configurations (scouting off,
re-dialling) are :mod:`rmpf_link.links.zenoh_config`'s. Publishing uses congestion control
DROP (a pose is perishable: the next one replaces it; the simulator never stalls), ``express``
(no batching delay) and interactive priority; :attr:`ZenohPublisher.has_subscribers` reports
Zenoh's matching status for diagnostics.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import zenoh

from rmpf_link.codec.target_uri import TargetUri
from rmpf_link.links import zenoh_config
from rmpf_link.links.base import DEFAULT_KEY_EXPR, Clock, LinkOpenError, PublishCounters, Receiver, Sink


class ZenohSubscriber:
    """Subscribes to ``key_expr``: peer mode connecting to the source's locator, or client mode via a router.

    Zenoh calls the sink on its receiving thread (:func:`~rmpf_link.links.zenoh_config.direct_callback`:
    no hand-over to a Python thread in between). In client mode with no router yet, opening is
    retried in the background every ``retry_s`` (counted in ``open_failures``); peer mode
    re-dials by itself. :attr:`connected` is set once a session is open.
    """

    def __init__(
        self,
        uri: TargetUri,
        sink: Sink,
        *,
        key_expr: str = DEFAULT_KEY_EXPR,
        clock: Clock = time.monotonic,
        retry_s: float = 0.5,
        overrides: dict[str, Any] | None = None,
    ) -> None:
        if not uri.is_zenoh:
            raise ValueError(f"not a Zenoh URI: {uri.raw}")
        self._uri = uri
        self._sink = sink
        self._clock = clock
        self._key_expr = key_expr
        self._retry_s = retry_s
        self._overrides = overrides
        self._rx = Receiver(uri.kind)
        self.open_failures = 0
        self.connected = threading.Event()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._session: Any = None
        self._subscriber: Any = None
        self._retry_thread: threading.Thread | None = None
        if not self._try_open():
            self._retry_thread = threading.Thread(target=self._retry, name="rmpf-target-zenoh-open", daemon=True)
            self._retry_thread.start()

    def _config(self) -> dict[str, Any]:
        if self._uri.kind == "zenoh":
            base = zenoh_config.peer_connect(self._uri.locator)
        else:
            base = zenoh_config.client_connect(self._uri.locator)
        return zenoh_config.with_overrides(base, self._overrides)

    def _try_open(self) -> bool:
        try:
            session = zenoh_config.open_session(self._config())
        except LinkOpenError as exc:
            if self._uri.kind == "zenoh":
                raise  # peer mode opens without its peer: this is a real error (bad config)
            self.open_failures += 1
            self._rx.counters.last_error = str(exc)
            return False
        with self._lock:
            if self._stop.is_set():
                session.close()
                return True
            self._session = session
            self._subscriber = session.declare_subscriber(self._key_expr, zenoh_config.direct_callback(self._on_sample))
        self.connected.set()
        return True

    def _retry(self) -> None:
        while not self._stop.wait(self._retry_s):
            if self._try_open():
                return

    def _on_sample(self, sample: Any) -> None:
        self._rx.deliver(self._sink, sample.payload.to_bytes(), self._clock(), str(sample.key_expr))

    def stats(self) -> dict[str, Any]:
        out = self._rx.counters.as_dict()
        out["open_failures"] = self.open_failures
        out["connected"] = self.connected.is_set()
        return out

    def close(self) -> None:
        self._stop.set()
        if self._retry_thread is not None:
            self._retry_thread.join(timeout=2.0)
        with self._lock:
            session, self._session = self._session, None
        if session is not None:
            session.close()


class ZenohPublisher:
    """Publishes on ``key_expr``: peer mode listening on the URI's locator, or client of its router.

    Raises :class:`~rmpf_link.links.base.LinkOpenError` if the locator cannot be listened on
    (peer) or no router answers (client; the caller may retry).
    """

    def __init__(self, uri: TargetUri, key_expr: str = DEFAULT_KEY_EXPR, overrides: dict[str, Any] | None = None) -> None:
        if not uri.is_zenoh:
            raise ValueError(f"not a Zenoh URI: {uri.raw}")
        cfg = zenoh_config.peer_listen(uri.locator) if uri.kind == "zenoh" else zenoh_config.client_connect(uri.locator)
        self._session = zenoh_config.open_session(zenoh_config.with_overrides(cfg, overrides))
        self._pub = self._session.declare_publisher(
            key_expr,
            congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.INTERACTIVE_HIGH,
            express=True,
        )
        self._counters = PublishCounters()
        self._lock = threading.Lock()

    @property
    def has_subscribers(self) -> bool:
        """Whether any subscriber matches the key expression now (Zenoh matching status)."""
        return bool(self._pub.matching_status.matching)

    def publish(self, payload: bytes) -> None:
        with self._lock:
            try:
                self._pub.put(payload)
            except Exception as exc:  # zenoh.ZError (e.g. session closing): lost, counted
                self._counters.send_errors += 1
                self._counters.last_error = str(exc)
            else:
                self._counters.published += 1

    def stats(self) -> dict[str, Any]:
        out = self._counters.as_dict()
        out["has_subscribers"] = self.has_subscribers
        return out

    def close(self) -> None:
        with self._lock:
            self._session.close()
