"""Loopback ports picked at run time (bind port 0), never the well-known ones other programs use."""

from __future__ import annotations

import socket

WELL_KNOWN_PORTS = frozenset({14550, 5760, 5762, 7447})  # MAVLink GCS, ArduPilot SITL serial, Zenoh


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port the OS hands out on 127.0.0.1 (UDP by default; ``socket.SOCK_STREAM`` for TCP)."""
    while True:
        with socket.socket(socket.AF_INET, kind) as s:
            s.bind(("127.0.0.1", 0))
            port = int(s.getsockname()[1])
        if port not in WELL_KNOWN_PORTS:
            return port


def free_tcp_port() -> int:
    """:func:`free_port` for TCP (Zenoh locators)."""
    return free_port(socket.SOCK_STREAM)
