"""Serve a recorded run over the Foxglove WebSocket protocol at X times real time.

Sources, in order of preference: the directory's MCAP recordings (:func:`recording.recordings`;
each message re-sent with its own schema, encoding and log time), else ``flight.jsonl`` with the
EKF origin from ``telemetry.tlog`` (:func:`tlog.origin_from_tlog`; the messages are built as the
daemon builds them, :func:`messages.tick_messages`, with the header's ``started_unix_s`` and the
first tick as the time anchor; STATUSTEXTs are not in that log, the event lines are).

Pacing: message k goes out at ``start + (log_time_k - log_time_0) / speed`` on the monotonic
clock, in log-time order; playback starts when the first client subscribes (plus
:data:`START_GRACE_S`, so a client subscribing channel by channel misses nothing) unless
``wait_for_client`` is False. The server advertises only the Time capability (it broadcasts
the replay's clock): read-only.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rmpf_link.daemon.flightlog import FLIGHT_LOG_NAME, TLOG_NAME, read_flight_log
from rmpf_link.viewing import messages as vm
from rmpf_link.viewing import recording
from rmpf_link.viewing.frames import WgsProjector
from rmpf_link.viewing.sink import FoxgloveSink
from rmpf_link.viewing.tlog import origin_from_tlog

START_GRACE_S = 0.5
REPLAY_BACKLOG = 1 << 16  # per client: a fast replay (--speed 50) must not outrun a client into drops


class ReplayError(ValueError):
    """A log directory that cannot be replayed (no recording, no origin)."""


@dataclass(frozen=True)
class Timed:
    log_time_ns: int
    send: Callable[[], None]


def _subscribed_listener(event: threading.Event) -> Any:
    from foxglove.websocket import ServerListener

    class Listener(ServerListener):  # the SDK calls this on its own thread; it only sets an event
        def on_subscribe(self, client: Any, channel: Any) -> None:
            event.set()

    return Listener()


class Replay:
    """A server on ``(host, port)`` and the timed messages of ``log_dir`` (``source``: "mcap" or "jsonl")."""

    def __init__(self, log_dir: Path, host: str, port: int) -> None:
        import foxglove
        from foxglove.websocket import Capability

        self.log_dir = log_dir
        self.subscribed = threading.Event()
        self.context = foxglove.Context()
        paths = recording.recordings(log_dir)
        if paths:
            self.source = "mcap"
            self._items = self._from_mcap(paths)
            self._sink: FoxgloveSink | None = None
        elif (log_dir / FLIGHT_LOG_NAME).is_file():
            self.source = "jsonl"
            self._sink = FoxgloveSink(context=self.context)
            self._items = self._from_jsonl(log_dir)
        else:
            raise ReplayError(f"{log_dir}: no {recording.MCAP_NAME} nor {FLIGHT_LOG_NAME} in it")
        self._items.sort(key=lambda m: m.log_time_ns)  # stable: a tick's messages keep their order
        self.server = foxglove.start_server(
            name="rmpf_link replay", host=host, port=port, capabilities=[Capability.Time], context=self.context,
            server_listener=_subscribed_listener(self.subscribed), message_backlog_size=REPLAY_BACKLOG,
        )  # fmt: skip
        self.sent = 0

    @property
    def port(self) -> int:
        return int(self.server.port)

    def __len__(self) -> int:
        return len(self._items)

    def _from_mcap(self, paths: list[Path]) -> list[Timed]:
        import foxglove

        channels: dict[tuple[str, str, str], Any] = {}
        items: list[Timed] = []
        for path in paths:
            for m in recording.read_records(path):
                key = (m.topic, m.schema_name, m.message_encoding)
                chan = channels.get(key)
                if chan is None:
                    s = m.schema
                    schema = foxglove.Schema(name=s.name, encoding=s.encoding, data=s.data) if s is not None else None
                    chan = channels[key] = foxglove.Channel(m.topic, schema=schema, message_encoding=m.message_encoding, context=self.context)
                items.append(Timed(m.log_time_ns, _sender(chan, m.data, m.log_time_ns)))
        return items

    def _from_jsonl(self, log_dir: Path) -> list[Timed]:
        from rmpf_link.config import config_from_dict
        from rmpf_link.control.factory import path_from_config

        header, ticks, events = read_flight_log(log_dir / FLIGHT_LOG_NAME)
        tlog = log_dir / TLOG_NAME
        origin = origin_from_tlog(tlog) if tlog.is_file() else None
        if origin is None:
            raise ReplayError(f"{log_dir}: no GPS_GLOBAL_ORIGIN in {TLOG_NAME}: the fixes need the EKF origin")
        if not ticks:
            raise ReplayError(f"{log_dir / FLIGHT_LOG_NAME}: no tick records")
        header = header or {}
        unix0 = float(header.get("started_unix_s") or 0.0)
        anchor = vm.TimeAnchor(float(ticks[0]["t"]), unix0)
        path = None
        if isinstance(header.get("config"), dict):
            try:
                path = path_from_config(config_from_dict(header["config"], source="flight.jsonl header").path)
            except ValueError:
                path = None  # an older config this version cannot read: no path line
        by_t: dict[float, list[str]] = {}  # events carry the tick's time unrounded, records to 1e-6
        for e in events:
            by_t.setdefault(round(float(e.get("t") or 0.0), 6), []).append(str(e.get("text", "")))
        sink = self._sink
        assert sink is not None
        items: list[Timed] = []
        cadence = vm.Cadence(path)
        wgs84 = WgsProjector(origin)
        for rec in ticks:
            t = float(rec["t"])
            slow = cadence.due(t)
            points = cadence.path_points(rec) if slow else None
            msgs = vm.tick_messages(rec, anchor, wgs84, by_t.pop(round(t, 6), []), (), points, slow)
            for m in msgs:
                items.append(Timed(m.log_time_ns, _publisher(sink, m)))
        return items

    def run(self, speed: float, should_stop: Callable[[], bool], wait: Callable[[float], object],
            wait_for_client: bool = True) -> int:  # fmt: skip
        """Send everything at ``speed`` x real time; the number sent (fewer if stopped)."""
        if wait_for_client:
            while not self.subscribed.is_set():
                if should_stop():
                    return 0
                wait(0.05)
            wait(START_GRACE_S)
        if not self._items:
            return 0
        t0 = time.monotonic()
        ns0 = self._items[0].log_time_ns
        for item in self._items:
            due = t0 + (item.log_time_ns - ns0) * 1e-9 / speed
            while True:
                if should_stop():
                    return self.sent
                remaining = due - time.monotonic()
                if remaining <= 0.0:
                    break
                wait(min(remaining, 0.05))
            item.send()
            self.sent += 1
            if self.sent % 64 == 0:
                self.server.broadcast_time(item.log_time_ns)
        self.server.broadcast_time(self._items[-1].log_time_ns)
        return self.sent

    def close(self) -> None:
        self.server.stop()


def _sender(chan: Any, data: bytes, ns: int) -> Callable[[], None]:
    return lambda: chan.log(data, log_time=ns)


def _publisher(sink: FoxgloveSink, m: vm.ViewMessage) -> Callable[[], None]:
    return lambda: sink.publish((m,))
