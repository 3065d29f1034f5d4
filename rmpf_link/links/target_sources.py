"""The daemon's view of a target link: a queue its loop can ``select`` on.

The subscriber of :mod:`rmpf_link.links.target_sub` delivers each datum from its own thread
(UDP reader, Zenoh callback); :class:`TargetSource` queues it and writes one byte to a
socketpair, so the loop's ``select`` wakes at once and the estimator absorbs the sample on
arrival. The queue is bounded (oldest dropped and counted) so a flood cannot grow memory.

MAVLink targets (FOLLOW_TARGET / GLOBAL_POSITION_INT) carry the sender's boot-time clock, not
UNIX time: :class:`SenderClockAnchor` maps it onto the daemon's clock at the first message
(re-anchoring when the sender's clock jumps back, i.e. it rebooted), so ordering and
duplicate checks still work on the sender's own timestamps.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass
from typing import Any

from rmpf_link.codec.wire import FRAME_WGS84, TargetSample
from rmpf_link.config import TargetLinkConfig
from rmpf_link.links.zenoh_config import load_overrides
from rmpf_link.links.target_sub import DatumQueue, MavlinkTargetPosition, TargetDatum, open_subscriber
from rmpf_link.links.target_uri import TargetUriError, parse_target_uri

QUEUE_LENGTH = 64
REBOOT_JUMP_S = 10.0

__all__ = ["SenderClockAnchor", "TargetSource", "TargetUriError", "open_target_source", "parse_target_uri", "sample_from_mavlink"]


@dataclass
class SenderClockAnchor:
    """Maps a sender's millisecond clock to UNIX seconds, anchored at the first message."""

    offset_s: float | None = None
    last_s: float | None = None

    def to_unix(self, sender_ms: int, arrival_unix_s: float) -> float:
        s = sender_ms / 1000.0
        if self.offset_s is None or (self.last_s is not None and s < self.last_s - REBOOT_JUMP_S):
            self.offset_s = arrival_unix_s - s
        self.last_s = s
        return s + self.offset_s


def sample_from_mavlink(pos: MavlinkTargetPosition, t_unix_s: float, heading_fallback_rad: float) -> TargetSample:
    """A WGS84 :class:`TargetSample` from a MAVLink target position (heading unknown: the fallback)."""
    heading = pos.heading_rad if pos.heading_rad is not None else heading_fallback_rad
    return TargetSample(
        seq=pos.time_ms & 0xFFFFFFFF,
        t_unix_s=t_unix_s,
        frame=FRAME_WGS84,
        pos=(pos.lat_deg, pos.lon_deg, pos.alt_m),
        heading_rad=heading,
        vel_ned_m_s=pos.vel_ned_m_s,
        source_id=pos.system_id,
    )


class TargetSource:
    """A subscriber plus a wake-up socket and a bounded queue."""

    def __init__(self, cfg: TargetLinkConfig, monotonic: Any, mavlink_key: bytes | None = None, bus: Any = None) -> None:
        self._queue = DatumQueue(maxlen=QUEUE_LENGTH)
        self._rx, self._tx = socket.socketpair()
        self._rx.setblocking(False)
        self._tx.setblocking(False)

        def sink(datum: TargetDatum) -> None:
            self._queue(datum)
            try:
                self._tx.send(b"\0")
            except (BlockingIOError, OSError):
                pass  # the loop is already awake with bytes pending

        overrides = load_overrides(cfg.zenoh_config_file) if cfg.zenoh_config_file else None
        self.sub = open_subscriber(
            cfg.uri, sink, key_expr=cfg.key_expr, key=mavlink_key, clock=monotonic, bus=bus, zenoh_overrides=overrides
        )

    @property
    def dropped(self) -> int:
        return self._queue.dropped

    def fileno(self) -> int:
        return self._rx.fileno()

    def drain(self) -> list[TargetDatum]:
        try:
            while self._rx.recv(4096):
                pass
        except (BlockingIOError, OSError):
            pass
        return self._queue.drain()

    def stats(self) -> dict[str, Any]:
        return {**self.sub.stats(), "queue_dropped": self._queue.dropped}

    def close(self) -> None:
        self.sub.close()
        self._rx.close()
        self._tx.close()


def open_target_source(cfg: TargetLinkConfig, clock: Any, key: bytes | None = None, bus: Any = None) -> TargetSource:
    """Open the daemon's side of ``cfg.uri``; a MAVLink target link checks MAVLink 2 signatures with ``key``."""
    uri = parse_target_uri(cfg.uri)
    return TargetSource(cfg, clock.monotonic, mavlink_key=key if uri.is_mavlink else None, bus=bus)
