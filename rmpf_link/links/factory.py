"""The daemon's side of a target link: a subscriber that hands each datum to the daemon's sink.

The subscriber of :mod:`rmpf_link.links.target_sub` delivers each datum from its own thread
(UDP reader, Zenoh callback) straight to ``sink`` (the daemon loop's
:meth:`~rmpf_link.daemon.loop.GuidanceLoop.on_target_datum`, which fuses it under the loop's
lock), so the estimator absorbs a sample on arrival with no queue and no wake-up in between.
A flood is bounded by the link itself: the kernel's socket buffer (UDP) or Zenoh's.

MAVLink targets (FOLLOW_TARGET / GLOBAL_POSITION_INT) carry the sender's boot-time clock, not
UNIX time: :class:`SenderClockAnchor` maps it onto the daemon's clock at the first message
(re-anchoring when the sender's clock jumps back, i.e. it rebooted), so ordering and
duplicate checks still work on the sender's own timestamps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rmpf_link.codec.wire import FRAME_WGS84, TargetSample
from rmpf_link.config import TargetLinkConfig
from rmpf_link.links.zenoh_config import load_overrides
from rmpf_link.links.target_sub import MavlinkTargetPosition, Sink, TargetSubscriber, open_subscriber
from rmpf_link.codec.target_uri import TargetUriError, parse_target_uri

REBOOT_JUMP_S = 10.0

__all__ = ["SenderClockAnchor", "TargetUriError", "open_target_source", "parse_target_uri", "sample_from_mavlink"]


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


def open_target_source(cfg: TargetLinkConfig, clock: Any, sink: Sink, key: bytes | None = None, bus: Any = None) -> TargetSubscriber:
    """Open the daemon's side of ``cfg.uri``, delivering to ``sink`` on the link's own thread.

    A MAVLink target link checks MAVLink 2 signatures with ``key``; ``target_link.zenoh_config_file``
    is merged into a Zenoh session's config.
    """
    uri = parse_target_uri(cfg.uri)
    overrides = load_overrides(cfg.zenoh_config_file) if cfg.zenoh_config_file else None
    return open_subscriber(
        uri, sink, key_expr=cfg.key_expr, key=key if uri.is_mavlink else None, clock=clock.monotonic, bus=bus,
        zenoh_overrides=overrides,
    )  # fmt: skip
