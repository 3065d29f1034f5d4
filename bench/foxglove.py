"""The Foxglove view's cost to the daemon: tick lateness with a stuck viewer, CPU with a live one.

Three rigs of :mod:`bench.daemon` (``rmpf-link run --auto-engage`` at 10 Hz against ``rmpf-sim
vehicle`` and ``rmpf-sim target``) run side by side over the same window, so the machine's load
falls on all three alike:

* ``neither``: ``--no-mcap``, no server (the baseline);
* ``live``: ``flight.mcap`` and ``--foxglove 127.0.0.1:0`` with one client that subscribes to
  every channel and reads everything;
* ``stuck``: ``flight.mcap`` and ``--foxglove`` with one client that subscribes to every channel
  and then never reads (its socket buffers fill; the server drops for it).

``foxglove_tick_lateness_ms_p99_delta`` = the stuck rig's ``summary.json`` lateness p99 minus the
baseline's (goal <= 1 ms); ``foxglove_cpu_percent_overhead`` = the live rig's daemon CPU (% of one
core, ``/proc/PID/stat`` over the window) minus the baseline's (goal <= 0.5). The full run's
window is 30 s (the issue's "never reads for 30 s"), ~45 s of wall time with start-up; quick: two
rigs (``neither``, and one daemon with both clients) for 3 s, ~20 s.

:class:`FoxgloveClient` speaks the Foxglove WebSocket protocol with the ``websockets`` library
(subprotocol ``foxglove.sdk.v1``), independently of the SDK; the process tests use it too.
"""

from __future__ import annotations

import json
import struct
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from bench.common import (
    Child,
    Figures,
    cli,
    engaged,
    free_port,
    measure_window,
    stop_all,
    tick_records,
    wait_until,
    write_yaml,
)
from bench.daemon import config, period_errors

SUBPROTOCOL = "foxglove.sdk.v1"  # wire-identical to foxglove.websocket.v1
OP_MESSAGE_DATA = 0x01


class FoxgloveClient:
    """A Foxglove WebSocket client: serverInfo, advertisements, subscriptions, message data.

    ``read=False`` makes a stuck viewer: after :meth:`subscribe` nothing more is read (the
    library's receive queue is one frame, so the TCP buffers fill and the server must drop).
    """

    def __init__(self, url: str, timeout_s: float = 10.0) -> None:
        from websockets.sync.client import connect

        self.ws = connect(
            url, subprotocols=[SUBPROTOCOL], max_size=None, max_queue=1, open_timeout=timeout_s, compression=None,
            ping_interval=None, close_timeout=1.0, legacy=True,  # no keepalive: a stuck client stays connected
        )  # fmt: skip
        self.server_info: dict[str, Any] = {}
        self.channels: dict[int, dict[str, Any]] = {}  # id -> advertisement
        self.subscriptions: dict[int, str] = {}  # subscription id -> topic
        self.received: list[tuple[str, int, float]] = []  # (topic, log time ns, monotonic receive time)
        self.texts: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def _handle(self, frame: str | bytes) -> None:
        now = time.monotonic()
        if isinstance(frame, bytes):
            if frame and frame[0] == OP_MESSAGE_DATA:
                sub, ns = struct.unpack_from("<IQ", frame, 1)
                with self._lock:
                    self.received.append((self.subscriptions.get(sub, "?"), ns, now))
            return
        msg = json.loads(frame)
        with self._lock:
            self.texts.append(msg)
            if msg.get("op") == "serverInfo":
                self.server_info = msg
            elif msg.get("op") == "advertise":
                for c in msg.get("channels", []):
                    self.channels[int(c["id"])] = c

    def wait_channels(self, topics: set[str], timeout_s: float) -> dict[str, dict[str, Any]]:
        """Read until serverInfo and an advertisement of every topic in ``topics`` arrived."""
        deadline = time.monotonic() + timeout_s
        while True:
            by_topic = {c["topic"]: c for c in self.channels.values()}
            if self.server_info and topics <= set(by_topic):
                return by_topic
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"advertised {sorted(by_topic)}, waiting for {sorted(topics)}")
            self._handle(self.ws.recv(timeout=left))

    def subscribe(self, topics: set[str] | None = None) -> None:
        """Subscribe to ``topics`` (default: every advertised channel), one subscription each."""
        subs = []
        for cid, c in sorted(self.channels.items()):
            if topics is None or c["topic"] in topics:
                sid = len(self.subscriptions) + 1
                self.subscriptions[sid] = c["topic"]
                subs.append({"id": sid, "channelId": cid})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def start_reading(self) -> None:
        """Read everything on a thread from now on (until :meth:`close`)."""

        def loop() -> None:
            while not self._stop.is_set():
                try:
                    frame = self.ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                except Exception:  # the server went away
                    return
                self._handle(frame)

        self._thread = threading.Thread(target=loop, daemon=True)
        self._thread.start()

    def times(self, topic: str) -> list[float]:
        with self._lock:
            return [t for top, _, t in self.received if top == topic]

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        try:
            self.ws.close()
        except Exception:
            pass


class ViewRig:
    """Target, vehicle and a daemon with ``extra`` arguments, on fresh loopback ports."""

    def __init__(self, work: Path, name: str, extra: list[str]) -> None:
        work.mkdir(parents=True, exist_ok=True)
        self.log_dir = work / "daemon-log"
        c = str(write_yaml(work / "rig.yaml", config(10.0)))
        p_mav, p_tgt = free_port(), free_port()
        target_uri = f"zenoh://tcp/127.0.0.1:{p_tgt}"
        self.children: list[Child] = []
        try:
            self.target = self._start(work, f"{name}-target", cli("rmpf-sim", "target", "--config", c, "--target", target_uri))
            self.daemon = self._start(work, f"{name}-daemon", cli(
                "rmpf-link", "run", "--config", c, "--mavlink", f"udpin:127.0.0.1:{p_mav}", "--target", target_uri,
                "--log", str(self.log_dir), "--auto-engage", *extra))  # fmt: skip
            self.target.wait_line("READY", 30.0)
            ready = self.daemon.wait_line("READY", 30.0)
            self.url = ready.split("foxglove=", 1)[1].split()[0] if "foxglove=" in ready else None
            self.vehicle = self._start(work, f"{name}-vehicle", cli("rmpf-sim", "vehicle", "--config", c, "--mavlink", f"udpout:127.0.0.1:{p_mav}"))
            self.vehicle.wait_line("READY", 30.0)
            wait_until(lambda: engaged(self.log_dir / "flight.jsonl"), 40.0, f"the {name} daemon to engage")
        except BaseException:
            stop_all(self.children)
            raise

    def _start(self, work: Path, name: str, argv: list[str]) -> Child:
        child = Child(name, argv, work)
        self.children.append(child)
        return child

    def stop(self) -> dict[str, Any]:
        rc = self.daemon.stop()
        stop_all(self.children)
        p = self.log_dir / "summary.json"
        out = json.loads(p.read_text()) if p.exists() else {}
        out["exit_code"] = rc
        return out


def _rig(work: Path, kind: str, window_s: float) -> dict[str, Any]:
    """One rig: ``neither``, ``live`` (a reading client), ``stuck`` (a client that never reads) or ``both``."""
    rig = ViewRig(work / kind, kind, ["--no-mcap"] if kind == "neither" else ["--foxglove", "127.0.0.1:0"])
    clients: list[FoxgloveClient] = []
    try:
        for reads in {"neither": (), "live": (True,), "stuck": (False,), "both": (True, False)}[kind]:
            client = FoxgloveClient(str(rig.url))
            clients.append(client)
            client.wait_channels({"/vehicle/fix", "/tf", "/mpf"}, 10.0)
            client.subscribe()
            if reads:
                client.start_reading()
        time.sleep(1.0)  # past the engage ramp's first ticks
        t_from = time.monotonic()
        usage = measure_window({"daemon": rig.daemon.pid}, window_s)
        t_to = time.monotonic()
        received = sum(len(c.received) for c in clients)
    finally:
        for c in clients:
            c.close()
        summ = rig.stop()
    ticks = tick_records(rig.log_dir / "flight.jsonl")
    return {
        "kind": kind,
        "window_s": window_s,
        "daemon_cpu_percent": usage["daemon"]["cpu_percent"],
        "machine": usage["_machine"],
        "lateness_ms": summ.get("loop", {}).get("lateness_ms", {}),
        "window_jitter": period_errors(ticks, 10.0, t_from, t_to),
        "overruns": summ.get("loop", {}).get("overruns"),
        "foxglove": summ.get("foxglove"),
        "client_messages_received": received,
        "exit_code": summ.get("exit_code"),
    }


def run(quick: bool) -> Figures:
    """Full: three rigs side by side for 30 s; quick (completeness, not timing): two for 3 s, both clients on one."""
    window = 3.0 if quick else 30.0
    kinds = ("neither", "both") if quick else ("neither", "live", "stuck")
    with tempfile.TemporaryDirectory(prefix="bench-foxglove-") as d:
        with ThreadPoolExecutor(max_workers=len(kinds)) as pool:
            futs = {k: pool.submit(_rig, Path(d), k, window) for k in kinds}
            res = {k: f.result() for k, f in futs.items()}
    base = res["neither"]
    live, stuck = (res["both"], res["both"]) if quick else (res["live"], res["stuck"])
    fig = Figures()
    fig.top = {
        "foxglove_tick_lateness_ms_p99_delta": round(stuck["lateness_ms"].get("p99", float("nan")) - base["lateness_ms"].get("p99", float("nan")), 3),
        "foxglove_cpu_percent_overhead": round(live["daemon_cpu_percent"] - base["daemon_cpu_percent"], 3),
    }
    fig.detail = {"foxglove_detail": res}
    return fig
