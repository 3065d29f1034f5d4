"""The daemon's flight log: ``flight.jsonl`` (one JSON line per tick and event) and the link's telemetry log.

``flight.jsonl`` is append-only JSON lines. The first line of a session is a header
``{"kind": "header", "version": 1, "config": {...}, "started_unix_s": ..., "rmpf_link_version": ...}``,
then ``{"kind": "tick", "t": ..., ...}`` records (the engine's per-tick dict, ``t`` on the monotonic
clock) and ``{"kind": "event", "t": ..., "text": ...}`` lines.

``telemetry.tlog`` is the standard MAVLink telemetry log that MAVProxy, MAVExplorer and
pymavlink's ``mavutil.mavlink_connection(path)`` read: per packet, an 8-byte big-endian unsigned
timestamp in microseconds since the UNIX epoch, then the raw MAVLink packet (both directions).
With an IMC autopilot link (a DUNE vehicle) it is ``telemetry.lsf`` instead: the raw IMC
packets in both directions, back to back, which is DUNE's own LSF log format (Neptus's log
viewers open it; each packet carries its own UNIX timestamp).

Durability: records are buffered in memory and written with one ``os.write`` of whole lines, so
the file never holds a torn line unless the disk fills or power fails mid-write (a process killed
with SIGKILL loses only what was not yet written). A record is written no later than
``flush_interval_s`` after its own time, measured on the times the caller passes (this module reads
no clock), provided the caller keeps logging or calls :meth:`FlightLog.maybe_flush`; each timed
flush also ``fsync``s unless ``fsync=False``. Reopening a directory appends a new session after
cutting a torn tail left by a crash. :func:`read_flight_log` tolerates a torn last line.

Thread safety: one lock guards both files, so a receiver thread may call :meth:`log_telemetry`
while the control loop logs ticks.
"""

from __future__ import annotations

import json
import math
import os
import struct
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import orjson

from rmpf_link import __version__

FLIGHT_LOG_NAME = "flight.jsonl"
TLOG_NAME = "telemetry.tlog"
LSF_NAME = "telemetry.lsf"
FORMAT_VERSION = 1
DEFAULT_FLUSH_INTERVAL_S = 0.5
_MAX_BUFFER_BYTES = 256 * 1024  # write early if a burst fills this much
_TLOG_STAMP = struct.Struct(">Q")


class FlightLog:
    """Writer of ``flight.jsonl`` and ``telemetry.tlog`` (MAVLink) or ``telemetry.lsf`` (IMC) in ``log_dir`` (created if missing)."""

    def __init__(
        self, log_dir: Path | str, flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S, fsync: bool = True,
        telemetry: Literal["tlog", "lsf"] = "tlog",
    ) -> None:  # fmt: skip
        if not flush_interval_s > 0.0:
            raise ValueError(f"flush_interval_s must be > 0, got {flush_interval_s!r}")
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.flight_path = self.log_dir / FLIGHT_LOG_NAME
        self._stamped = telemetry == "tlog"
        self.telemetry_path = self.log_dir / (TLOG_NAME if self._stamped else LSF_NAME)
        self.flush_interval_s = float(flush_interval_s)
        self.fsync = fsync
        _cut_torn_tail(self.flight_path)
        self._lock = threading.Lock()
        self._flight = _Sink(self.flight_path)
        self._tlog = _Sink(self.telemetry_path)
        self.closed = False
        self.records_written = 0  # lines handed to the OS
        self.packets_logged = 0

    # ------------------------------------------------------------------ flight.jsonl
    def write_header(self, header: Mapping[str, Any]) -> None:
        """Start a session: ``{"kind": "header", "version": 1, **header}``, written at once.

        ``header`` holds ``config`` (plain data) and ``started_unix_s``; ``rmpf_link_version`` is
        filled in if absent.
        """
        rec = {"kind": "header", "version": FORMAT_VERSION, **header}
        rec.setdefault("rmpf_link_version", __version__)
        with self._lock:
            self._flight.append(_json_line(rec), math.nan)
            self._flush_locked(sync=self.fsync)

    def write_tick(self, record: Mapping[str, Any], now_s: float) -> bool:
        """Append one tick record at monotonic ``now_s`` (drives the flush deadline); True if it flushed."""
        line = _json_line({"kind": "tick", **{k: v for k, v in record.items() if k != "kind"}})
        with self._lock:
            self._flight.append(line, now_s)
            return self._maybe_flush_locked(now_s)

    def write_event(self, text: str, now_s: float) -> bool:
        """Append ``{"kind": "event", "t": now_s, "text": text}`` (a transition, a warning); True if it flushed."""
        with self._lock:
            self._flight.append(_json_line({"kind": "event", "t": now_s, "text": text}), now_s)
            return self._maybe_flush_locked(now_s)

    def maybe_flush(self, now_s: float) -> bool:
        """Write out both files if the oldest unwritten flight record is ``flush_interval_s`` old."""
        with self._lock:
            return self._maybe_flush_locked(now_s)

    # ------------------------------------------------------------------ telemetry.tlog / .lsf
    def log_telemetry(self, raw: bytes, t_unix_s: float) -> bool:
        """Append one raw packet (sent or received) at ``t_unix_s``; True if it flushed (:meth:`log_packets`)."""
        return self.log_packets((raw,), t_unix_s)

    def log_packets(self, raws: Sequence[bytes], t_unix_s: float) -> bool:
        """Append raw packets (sent or received) that share the time ``t_unix_s``; True if it flushed.

        MAVLink: each stamped with ``t_unix_s`` (the tlog format); IMC: as they are (each header
        holds its time). The file's own deadline runs on the UNIX times passed here. The packets
        of one drain are one chunk (one stamp packed, one append).
        """
        if self._stamped:
            stamp = _TLOG_STAMP.pack(max(0, round(t_unix_s * 1e6)))
            data = b"".join([stamp + raw for raw in raws])
        else:
            data = b"".join(raws)
        with self._lock:
            self._tlog.append(data, t_unix_s)
            self.packets_logged += len(raws)
            if self._tlog.due(t_unix_s, self.flush_interval_s):
                self._tlog.write(sync=self.fsync)
                return True
            return False

    # ------------------------------------------------------------------ lifetime
    def flush(self) -> None:
        """Write everything buffered now (and fsync if enabled)."""
        with self._lock:
            self._flush_locked(sync=self.fsync)

    def close(self) -> None:
        """Write everything, fsync and close; idempotent."""
        with self._lock:
            if self.closed:
                return
            self._flush_locked(sync=True)
            self._flight.close()
            self._tlog.close()
            self.closed = True

    def __enter__(self) -> FlightLog:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _maybe_flush_locked(self, now_s: float) -> bool:
        if self._flight.due(now_s, self.flush_interval_s) or self._tlog.pending_bytes >= _MAX_BUFFER_BYTES:
            self._flush_locked(sync=self.fsync)
            return True
        return False

    def _flush_locked(self, sync: bool) -> None:
        if self.closed:
            raise ValueError("flight log is closed")
        self.records_written += self._flight.write(sync)
        self._tlog.write(sync)


class _Sink:
    """An append-only file written in whole chunks by ``os.write``, with its oldest pending time."""

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        self._chunks: list[bytes] = []
        self._count = 0
        self.pending_bytes = 0
        self._oldest_s: float | None = None

    def append(self, chunk: bytes, t_s: float) -> None:
        if self._fd < 0:
            raise ValueError("flight log is closed")
        self._chunks.append(chunk)
        self._count += 1
        self.pending_bytes += len(chunk)
        if self._oldest_s is None and not math.isnan(t_s):
            self._oldest_s = t_s

    def due(self, now_s: float, interval_s: float) -> bool:
        if not self._chunks:
            return False
        if self.pending_bytes >= _MAX_BUFFER_BYTES:
            return True
        return self._oldest_s is not None and now_s - self._oldest_s >= interval_s

    def write(self, sync: bool) -> int:
        """Hand the pending chunks to the OS; the number of chunks written."""
        if not self._chunks:
            return 0
        data = memoryview(b"".join(self._chunks))
        while data:  # a regular file takes it in one call; loop only on a short write
            data = data[os.write(self._fd, data) :]
        if sync:
            os.fsync(self._fd)
        count = self._count
        self._chunks, self._count, self.pending_bytes, self._oldest_s = [], 0, 0, None
        return count

    def close(self) -> None:
        os.close(self._fd)
        self._fd = -1


def _cut_torn_tail(path: Path) -> None:
    """Drop an unterminated last line (a crash mid-write) so a reopened log appends whole lines."""
    if not path.exists():
        return
    with path.open("rb+") as f:
        size = f.seek(0, os.SEEK_END)
        if size == 0:
            return
        f.seek(size - 1)
        if f.read(1) == b"\n":
            return
        block, end = 4096, size
        while end > 0:
            start = max(0, end - block)
            f.seek(start)
            nl = f.read(end - start).rfind(b"\n")
            if nl >= 0:
                f.truncate(start + nl + 1)
                return
            end = start
        f.truncate(0)


def _json_line(obj: Mapping[str, Any]) -> bytes:
    """One strict JSON line (orjson: non-finite floats become null, numpy values plain numbers)."""
    return orjson.dumps(obj, default=_plain, option=_ORJSON_OPTIONS)


_ORJSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS | orjson.OPT_APPEND_NEWLINE


def _plain(obj: Any) -> Any:
    """Other sequences (sets) and array-likes as plain JSON values."""
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, (set, frozenset)):
        return sorted(obj, key=repr)
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


def read_flight_log(path: Path | str) -> tuple[dict[str, Any] | None, list[dict[str, Any]], list[dict[str, Any]]]:
    """``(header, ticks, events)`` of a ``flight.jsonl`` (or of the directory holding one).

    The header is the first session's (a reopened log holds one header per session; ticks and
    events of all sessions are returned in file order). A torn last line (a crash mid-write) is
    ignored; an invalid line anywhere else raises :class:`ValueError` naming the line.
    """
    p = Path(path)
    if p.is_dir():
        p = p / FLIGHT_LOG_NAME
    header: dict[str, Any] | None = None
    ticks: list[dict[str, Any]] = []
    events: list[dict[str, Any]] = []
    lines = p.read_bytes().split(b"\n")
    last = len(lines) - 1  # the element after the final newline ("" for a clean file)
    for i, raw in enumerate(lines):
        if not raw.strip():
            continue
        try:
            rec = json.loads(raw)
        except ValueError as exc:
            if i == last:
                break  # torn tail
            raise ValueError(f"{p}:{i + 1}: not a JSON line ({exc})") from None
        if not isinstance(rec, dict):
            raise ValueError(f"{p}:{i + 1}: expected a JSON object, got {type(rec).__name__}")
        kind = rec.get("kind")
        if kind == "tick":
            ticks.append(rec)
        elif kind == "event":
            events.append(rec)
        elif kind == "header":
            if header is None:
                header = rec
        else:
            raise ValueError(f"{p}:{i + 1}: unknown record kind {kind!r}")
    return header, ticks, events
