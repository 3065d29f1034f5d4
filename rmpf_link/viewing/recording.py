"""``flight.mcap`` on disk: which file a run writes, the recordings of a directory, reading one back.

A run writes ``DIR/flight.mcap``; a restart with the same ``--log DIR`` keeps it and writes
``flight-1.mcap`` (then ``flight-2.mcap``, ...), as ``flight.jsonl`` keeps earlier sessions before
a new header. :func:`read_records` streams a file front to back with the ``mcap`` library's
:class:`~mcap.stream_reader.StreamReader`, so a file cut short by ``kill -9`` reads up to its
last complete chunk. :func:`ticks_from_mcap` rebuilds tick records (the parts the plots use)
from ``/tf``, ``/mpf`` and ``/state``: ``rmpf-link plot`` reads either log.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rmpf_link.viewing import messages as vm
from rmpf_link.viewing.frames import FRAME_TARGET, FRAME_VEHICLE

MCAP_NAME = "flight.mcap"
_NUMBERED = re.compile(r"^flight-(\d+)\.mcap$")


def next_mcap_path(log_dir: Path) -> Path:
    """``flight.mcap``, or the first free ``flight-N.mcap`` when earlier runs left theirs."""
    p = log_dir / MCAP_NAME
    n = 0
    while p.exists():
        n += 1
        p = log_dir / f"flight-{n}.mcap"
    return p


def recordings(log_dir: Path) -> list[Path]:
    """The directory's MCAP recordings in the order they were written."""
    found = [(0, log_dir / MCAP_NAME)] if (log_dir / MCAP_NAME).is_file() else []
    for p in log_dir.glob("flight-*.mcap"):
        m = _NUMBERED.match(p.name)
        if m:
            found.append((int(m.group(1)), p))
    return [p for _, p in sorted(found)]


@dataclass
class Recording:
    """What a stream read found: metadata records by name, then the messages in file order."""

    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    truncated: bool = False


@dataclass(frozen=True)
class RawMessage:
    topic: str
    log_time_ns: int
    data: bytes
    schema: Any  # the mcap Schema record (name, encoding, data), None for a schemaless channel
    message_encoding: str

    @property
    def schema_name(self) -> str:
        return self.schema.name if self.schema is not None else ""


def read_records(path: Path, rec: Recording | None = None) -> Iterator[RawMessage]:
    """Every message of ``path`` in file order; ``rec`` collects the metadata (and whether the end was cut)."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    rec = rec if rec is not None else Recording()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    with path.open("rb") as f:
        reader = StreamReader(f)
        try:
            for r in reader.records:
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = r
                elif isinstance(r, Metadata):
                    rec.metadata[r.name] = dict(r.metadata)
                elif isinstance(r, Message):
                    c = channels[r.channel_id]
                    yield RawMessage(c.topic, r.log_time, r.data, schemas.get(c.schema_id), c.message_encoding)
        except (McapError, EOFError, ValueError):  # a file cut short (kill -9) ends at its last whole record
            rec.truncated = True


def header_from_metadata(metadata: dict[str, dict[str, str]]) -> dict[str, Any] | None:
    """The flight log's header as the MCAP ``rmpf_link`` metadata carries it (None if absent)."""
    meta = metadata.get("rmpf_link")
    if meta is None:
        return None
    header: dict[str, Any] = {k: v for k, v in meta.items() if k != "config_json"}
    if "config_json" in meta:
        header["config"] = json.loads(meta["config_json"])
    return header


def anchor_from_metadata(metadata: dict[str, dict[str, str]]) -> vm.TimeAnchor | None:
    meta = metadata.get("rmpf_link") or {}
    try:
        return vm.TimeAnchor(float(meta["started_mono_s"]), float(meta["started_unix_s"]))
    except (KeyError, ValueError):
        return None


def ticks_from_mcap(paths: Sequence[Path]) -> tuple[dict[str, Any] | None, list[dict[str, Any]]]:
    """``(header, ticks)`` rebuilt from recordings: one tick per ``/tf`` log time.

    A tick has ``t`` (monotonic, from the file's time anchor), ``state`` (from the vehicle fix's
    metadata or ``/mpf``, else the last ``/state`` transition), ``vehicle`` and ``target`` positions and headings (from the
    ``world -> vehicle`` / ``world -> target`` transforms) and the ``mpf`` part (from ``/mpf``).
    Link counters are not in the recording.
    """
    from mcap_protobuf.decoder import DecoderFactory

    factory = DecoderFactory()
    header: dict[str, Any] | None = None
    ticks: list[dict[str, Any]] = []
    for path in paths:
        rec = Recording()
        by_ns: dict[int, dict[str, Any]] = {}
        state = "DISCONNECTED"
        decoders: dict[str, Any] = {}
        order: list[int] = []
        for m in read_records(path, rec):
            if m.topic == vm.TOPIC_TF:
                dec = _decoder(decoders, factory, m)
                tick = by_ns.setdefault(m.log_time_ns, {"state": state})
                if m.log_time_ns not in order:
                    order.append(m.log_time_ns)
                for tf in dec(m.data).transforms:
                    part = {FRAME_VEHICLE: "vehicle", FRAME_TARGET: "target"}.get(tf.child_frame_id)
                    if part is not None:
                        q = tf.rotation
                        heading = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
                        tick[part] = {"pos_ned_m": [tf.translation.x, tf.translation.y, tf.translation.z], "heading_rad": heading}
            elif m.topic == vm.TOPIC_VEHICLE_FIX:  # the fix's metadata carries the state of every tick with a pose
                meta = {kv.key: kv.value for kv in _decoder(decoders, factory, m)(m.data).metadata}
                if "state" in meta:
                    by_ns.setdefault(m.log_time_ns, {})["state"] = state = meta["state"]
            elif m.topic == vm.TOPIC_MPF:
                data = json.loads(m.data)
                tick = by_ns.setdefault(m.log_time_ns, {"state": state})
                tick["state"] = state = str(data.get("state", state))
                tick["mpf"] = {k: v for k, v in data.items() if k not in ("t_mono_s", "state")}
            elif m.topic == vm.TOPIC_STATE and m.schema_name == "foxglove.Log":
                log = _decoder(decoders, factory, m)(m.data)
                if log.name == vm.LOG_STATE:
                    tr = vm.parse_transition(log.message)
                    if tr is not None:
                        state = tr[1]
                        by_ns.setdefault(m.log_time_ns, {})["state"] = state
        anchor = anchor_from_metadata(rec.metadata) or vm.TimeAnchor(0.0, 0.0)
        if header is None:
            header = header_from_metadata(rec.metadata)
        for ns in order:
            tick = by_ns[ns]
            ticks.append({"t": anchor.mono_s_of(ns), "kind": "tick", **tick})
    return header, ticks


def _decoder(cache: dict[str, Any], factory: Any, m: RawMessage) -> Any:
    """The protobuf decoder of a topic's schema (``mcap-protobuf-support``), made once."""
    dec = cache.get(m.topic)
    if dec is None:
        dec = cache[m.topic] = factory.decoder_for(m.message_encoding, m.schema)
    return dec
