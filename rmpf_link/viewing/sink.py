"""The I/O tier of the viewer: ``foxglove-sdk`` channels, the MCAP writer, the WebSocket server, the tick hook.

:class:`FoxgloveSink` owns one ``foxglove.Context`` with a channel per topic of
:mod:`rmpf_link.viewing.messages`, and on it an MCAP writer (``DIR/flight.mcap``) and/or a
WebSocket server (the Foxglove WebSocket protocol, read-only: no capabilities advertised, so no
client publishing, services or parameters). Logging a message is a call into the SDK's native
code on the caller's thread: it encodes the message (protobuf for the ``foxglove.*`` schemas,
JSON for ``/mpf``), appends it to the MCAP chunk in memory and puts it on each subscribed
client's queue; it never waits for a client. The server's own threads (native, outside the GIL)
send the queues. A client that does not read loses messages: its queue holds
:data:`MESSAGE_BACKLOG` messages and the oldest data message is dropped when it is full (the
SDK's policy; it reports no count to Python); if its control queue fills, the SDK disconnects it.

The daemon loop's hook (``GuidanceLoop(viewer=...)``) is :class:`TickViewer`: each tick's
record, event lines and STATUSTEXTs become messages, handed to the SDK every
:data:`PUBLISH_PERIOD_S` (the ticks since the last hand-over, each with its own log time); the
MCAP writer is flushed (the chunk is closed and written to the OS) at the flight log's flush
interval, so a ``kill -9`` loses at most that plus the hand-over period (< 1 s). It never raises
into the loop: an error is counted and printed once.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import orjson

from rmpf_link.model.geodesy import GeoOrigin
from rmpf_link.model.paths import Path as LawPath
from rmpf_link.viewing import messages as vm
from rmpf_link.viewing.frames import FRAME_DESIRED, FRAME_TARGET, WgsProjector

MESSAGE_BACKLOG = 1024  # per client (the SDK's default, stated here so docs/viewing.md can name it)
# Ticks are handed to the SDK in batches this far apart: the second tick of a batch runs on warm
# caches, which cuts the viewer's CPU by about a third at 10 Hz; the view lags by at most this much.
PUBLISH_PERIOD_S = 0.2
STATUSTEXT = "STATUSTEXT"


class FoxgloveSink:
    """Channels for every topic, with an MCAP file and/or a live server on them (both optional).

    ``server`` is ``(host, port)``; port 0 picks a free one (:attr:`port` is the bound port).
    ``metadata`` goes into the MCAP file as the ``rmpf_link`` metadata record; ``context`` shares
    an existing ``foxglove.Context`` (the replay's server is on it).
    """

    def __init__(
        self,
        mcap_path: Path | None = None,
        server: tuple[str, int] | None = None,
        metadata: Mapping[str, str] | None = None,
        name: str = "rmpf_link",
        context: Any | None = None,
    ) -> None:
        import foxglove
        from foxglove import channels as ch
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        self._fg = _Sdk()
        self.context = context if context is not None else foxglove.Context()
        self.mcap_path = mcap_path
        self.writer = None
        self.server = None
        self.published = 0
        if mcap_path is not None:
            options = MCAPWriteOptions(compression=MCAPCompression.Zstd, compression_threads=0, profile="")
            self.writer = foxglove.open_mcap(mcap_path, context=self.context, writer_options=options)
            if metadata:
                self.writer.write_metadata("rmpf_link", dict(metadata))
        ctx = self.context
        self._fix: dict[str, Any] = {
            t: ch.LocationFixChannel(t, context=ctx) for t in (vm.TOPIC_VEHICLE_FIX, vm.TOPIC_TARGET_FIX, vm.TOPIC_DESIRED_FIX)
        }
        self._scene = ch.SceneUpdateChannel(vm.TOPIC_SCENE, context=ctx)
        self._tf = ch.FrameTransformsChannel(vm.TOPIC_TF, context=ctx)
        self._log = ch.LogChannel(vm.TOPIC_STATE, context=ctx)
        self._mpf = foxglove.Channel(vm.TOPIC_MPF, schema=vm.MPF_SCHEMA, context=ctx)
        if server is not None:
            host, port = server
            self.server = foxglove.start_server(
                name=name, host=host, port=port, capabilities=[], context=ctx, message_backlog_size=MESSAGE_BACKLOG
            )
        self._ch = ch
        self._send: dict[type, Callable[[Any], None]] = {
            vm.Fix: self._send_fix,
            vm.Transforms: lambda m: self._tf.log(self._fg.transforms(m), log_time=m.log_time_ns),
            vm.Scene: lambda m: self._scene.log(self._fg.scene(m), log_time=m.log_time_ns),
            vm.JsonMessage: lambda m: self._mpf.log(orjson.dumps(m.data), log_time=m.log_time_ns),
            vm.LogLine: lambda m: self._log.log(self._fg.log(m), log_time=m.log_time_ns),
        }

    @property
    def port(self) -> int | None:
        return None if self.server is None else int(self.server.port)

    def write_metadata(self, name: str, data: Mapping[str, str]) -> None:
        if self.writer is not None:
            self.writer.write_metadata(name, dict(data))

    def publish(self, msgs: Iterable[vm.ViewMessage]) -> None:
        """Log each message on its channel (a ``/team/<i>/fix`` channel is made at its first message)."""
        send = self._send
        n = 0
        for m in msgs:
            send[type(m)](m)
            n += 1
        self.published += n

    def _send_fix(self, m: vm.Fix) -> None:
        chan = self._fix.get(m.topic)
        if chan is None:
            chan = self._fix[m.topic] = self._ch.LocationFixChannel(m.topic, context=self.context)
        chan.log(self._fg.fix(m), log_time=m.log_time_ns)

    def flush(self) -> None:
        """Close the MCAP chunk being built and hand it to the OS."""
        if self.writer is not None:
            self.writer.flush()

    def close(self) -> None:
        """Finish the MCAP file (summary, index) and stop the server; idempotent."""
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        if self.server is not None:
            self.server.stop()
            self.server = None


class TickViewer:
    """The loop's per-tick hook: record -> messages -> the sink; the MCAP flushed at ``flush_interval_s``."""

    def __init__(
        self,
        sink: FoxgloveSink,
        anchor: vm.TimeAnchor,
        origin: Callable[[], GeoOrigin | None],
        path: LawPath | None,
        flush_interval_s: float,
        feed: Callable[[], Mapping[str, Any]] | None = None,
        team_index: int | None = None,
    ) -> None:
        self.sink = sink
        self._feed = feed
        self._team_index = team_index
        self.anchor = anchor
        self._origin = origin
        self._cadence = vm.Cadence(path)
        self.flush_interval_s = flush_interval_s
        self._next_flush_s = -math.inf
        self._next_publish_s = -math.inf
        self._pending: list[tuple[Any, list[str], list[tuple[int, str]], float]] = []
        self._wgs84: WgsProjector | None = None
        self.ticks = 0
        self.errors = 0

    def on_tick(self, out: Any, now_s: float) -> None:
        """One tick's :class:`~rmpf_link.guidance.engine.TickOutput` at monotonic ``now_s``; never raises."""
        try:
            self._tick(out, now_s)
        except Exception as exc:  # a viewer fault must not stop the follow
            self.errors += 1
            if self.errors == 1:
                print(f"warning: foxglove viewer: {type(exc).__name__}: {exc} (counted, not repeated)", file=sys.stderr, flush=True)

    def _tick(self, out: Any, now_s: float) -> None:
        texts = [(int(m.severity), _text(m.text)) for m in out.messages if m.get_type() == STATUSTEXT]
        self._pending.append((out.record, out.log_lines, texts, now_s))
        self.ticks += 1
        if now_s >= self._next_publish_s:
            self._publish_pending()
            self._next_publish_s = now_s + PUBLISH_PERIOD_S
        if now_s >= self._next_flush_s:
            self.sink.flush()
            self._next_flush_s = now_s + self.flush_interval_s

    def _publish_pending(self) -> None:
        pending, self._pending = self._pending, []  # first: a failure below drops them, never piles them up
        origin = self._origin()
        if origin is not None and (self._wgs84 is None or self._wgs84.origin != origin):
            self._wgs84 = WgsProjector(origin)  # the first origin, or a new one (the autopilot reset it)
            self.sink.write_metadata("ekf_origin", {"lat_deg": repr(origin.lat_deg), "lon_deg": repr(origin.lon_deg), "alt_m": repr(origin.alt_m)})
        feed = self._feed() if self._feed is not None and pending else None
        wgs84 = self._wgs84 if origin is not None else None
        for record, lines, texts, now_s in pending:
            slow = self._cadence.due(now_s)
            points = self._cadence.path_points(record) if slow else None
            self.sink.publish(vm.tick_messages(record, self.anchor, wgs84, lines, texts, points, slow, feed, self._team_index))

    def summary(self) -> dict[str, Any]:
        """The ``foxglove`` part of ``summary.json``."""
        return {
            "mcap": None if self.sink.mcap_path is None else str(self.sink.mcap_path),
            "port": self.sink.port,
            "ticks": self.ticks,
            "messages": self.sink.published,
            "errors": self.errors,
            "client_drop_policy": f"oldest dropped past {MESSAGE_BACKLOG} queued per client (not counted by the SDK)",
        }

    def close(self) -> None:
        """Publish what is pending, finish the MCAP file, stop the server."""
        try:
            self._publish_pending()
        finally:
            self.sink.close()


def _text(raw: Any) -> str:
    if isinstance(raw, (bytes, bytearray)):
        raw = raw.decode("utf-8", "replace")
    return str(raw).rstrip("\x00")


class _Sdk:
    """Plain messages -> ``foxglove.messages`` objects (the constant parts built once)."""

    def __init__(self) -> None:
        from foxglove import messages as m

        self.m = m
        self._identity = m.Pose(position=m.Vector3(x=0.0, y=0.0, z=0.0), orientation=m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))
        self._levels = {lv.value: lv for lv in (m.LogLevel.Debug, m.LogLevel.Info, m.LogLevel.Warning, m.LogLevel.Error, m.LogLevel.Fatal)}
        self._arrows: dict[tuple[str, float], Any] = {}
        self._colors: dict[tuple[float, ...], Any] = {}
        self._pairs: dict[tuple[str, str], Any] = {}
        self._sphere = m.SpherePrimitive(pose=self._identity, size=m.Vector3(x=1.0, y=1.0, z=1.0), color=self._color(vm.COLOR_DESIRED))
        self._stamp_ns = -1
        self._stamp_obj: Any = None

    def _color(self, rgba: tuple[float, float, float, float]) -> Any:
        c = self._colors.get(rgba)
        if c is None:
            c = self._colors[rgba] = self.m.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
        return c

    def _stamp(self, m: Any, ns: int) -> Any:
        if ns != self._stamp_ns:  # one Timestamp for all the messages of a tick
            self._stamp_ns, self._stamp_obj = ns, m.Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)
        return self._stamp_obj

    def _pair(self, kv: tuple[str, str]) -> Any:
        p = self._pairs.get(kv)
        if p is None:
            if len(self._pairs) > 256:
                self._pairs.clear()
            p = self._pairs[kv] = self.m.KeyValuePair(key=kv[0], value=kv[1])
        return p

    def fix(self, f: vm.Fix) -> Any:
        m = self.m
        kw: dict[str, Any] = {}
        if f.cov_enu is not None:
            kw = {"position_covariance": list(f.cov_enu),
                  "position_covariance_type": m.LocationFixPositionCovarianceType.DiagonalKnown}  # fmt: skip
        return m.LocationFix(
            timestamp=self._stamp(m, f.log_time_ns), frame_id=f.frame_id, latitude=f.lat_deg, longitude=f.lon_deg,
            altitude=f.alt_m, color=self._color(f.color),
            metadata=[self._pair(kv) for kv in f.metadata], **kw,
        )  # fmt: skip

    def transforms(self, t: vm.Transforms) -> Any:
        m = self.m
        stamp = self._stamp(m, t.log_time_ns)
        return m.FrameTransforms(transforms=[
            m.FrameTransform(
                timestamp=stamp, parent_frame_id=x.parent, child_frame_id=x.child,
                translation=m.Vector3(x=x.translation[0], y=x.translation[1], z=x.translation[2]),
                rotation=m.Quaternion(x=x.rotation[0], y=x.rotation[1], z=x.rotation[2], w=x.rotation[3]),
            )
            for x in t.transforms
        ])  # fmt: skip

    def scene(self, s: vm.Scene) -> Any:
        m = self.m
        stamp = self._stamp(m, s.log_time_ns)
        entities = []
        for a in s.arrows:
            prim = self._arrows.get((a.id, a.length_m))
            if prim is None:
                prim = self._arrows[(a.id, a.length_m)] = m.ArrowPrimitive(
                    pose=self._identity, shaft_length=0.7 * a.length_m, shaft_diameter=0.15 * a.length_m,
                    head_length=0.3 * a.length_m, head_diameter=0.35 * a.length_m, color=self._color(a.color),
                )  # fmt: skip
            entities.append(m.SceneEntity(timestamp=stamp, frame_id=a.frame_id, id=a.id, frame_locked=True, arrows=[prim]))
        if s.p_d:
            entities.append(m.SceneEntity(timestamp=stamp, frame_id=FRAME_DESIRED, id="p_d", frame_locked=True, spheres=[self._sphere]))
        if s.path_points_target is not None:
            line = m.LinePrimitive(
                type=m.LinePrimitiveLineType.LineStrip, pose=self._identity, thickness=2.0, scale_invariant=True,
                points=[m.Point3(x=p[0], y=p[1], z=p[2]) for p in s.path_points_target], color=self._color(vm.COLOR_DESIRED),
            )  # fmt: skip
            entities.append(m.SceneEntity(timestamp=stamp, frame_id=FRAME_TARGET, id="path", frame_locked=True, lines=[line]))
        return m.SceneUpdate(entities=entities)

    def log(self, line: vm.LogLine) -> Any:
        m = self.m
        return m.Log(timestamp=self._stamp(m, line.log_time_ns), level=self._levels.get(line.level, m.LogLevel.Unknown), message=line.message, name=line.name)


def parse_host_port(text: str, option: str = "--foxglove") -> tuple[str, int]:
    """``HOST:PORT`` (or ``PORT``: on 127.0.0.1); port 0 lets the OS pick. Raises ValueError naming ``option``."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = "127.0.0.1", text
    host = host.strip("[]") or "127.0.0.1"
    try:
        p = int(port)
    except ValueError:
        raise ValueError(f"{option} {text!r}: expected HOST:PORT, e.g. 127.0.0.1:8765 (port 0 picks a free one)") from None
    if not 0 <= p <= 65535:
        raise ValueError(f"{option} {text!r}: port must be 0..65535")
    return host, p


def open_tick_viewer(
    log_dir: Path,
    mcap: bool,
    server: tuple[str, int] | None,
    anchor: vm.TimeAnchor,
    origin: Callable[[], GeoOrigin | None],
    path: LawPath | None,
    flush_interval_s: float,
    header: Mapping[str, Any],
    feed: Callable[[], Mapping[str, Any]] | None = None,
    team_index: int | None = None,
) -> TickViewer | None:
    """The daemon's viewer: ``flight.mcap`` (or the next free ``flight-N.mcap``) and/or a live server; None if neither.

    Raises OSError / RuntimeError when the server cannot bind (the daemon exits 2 before READY).
    """
    if not mcap and server is None:
        return None
    from rmpf_link.viewing.recording import next_mcap_path

    metadata = {
        "started_unix_s": repr(anchor.unix_s),
        "started_mono_s": repr(anchor.mono_s),
        "rmpf_link_version": str(header.get("rmpf_link_version", "")),
        "config_json": orjson.dumps(header.get("config") or {}).decode(),
    }
    sink = FoxgloveSink(next_mcap_path(log_dir) if mcap else None, server, metadata)
    return TickViewer(sink, anchor, origin, path, flush_interval_s, feed, team_index)
