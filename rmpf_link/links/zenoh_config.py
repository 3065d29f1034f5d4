"""Zenoh session configurations for the target link, and a router (docs/target-links.md).

Every session has multicast and gossip scouting off: it talks only to the endpoints named in
the target URI. Peer mode: the source listens on the locator, the daemon connects (and
re-dials every ``CONNECT_RETRY_MS`` when the source is away). Client mode: both connect to a
router; a Python session opened in ``router`` mode is that router (no ``zenohd`` needed).
The dict builders are pure; :func:`open_session` and :func:`open_router` open sessions.
"""

from __future__ import annotations

import json
from typing import Any, Callable

import zenoh

from rmpf_link.links.base import LinkOpenError

CONNECT_RETRY_MS = {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}


def _base(mode: str, listen: list[str], connect: list[str]) -> dict[str, Any]:
    return {
        "mode": mode,
        "listen": {"endpoints": listen},
        "connect": {"endpoints": connect, "retry": dict(CONNECT_RETRY_MS)},
        # "delay": 0 stops a router waiting 0.5 s at open for scouting that is off anyway
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}, "delay": 0},
    }


def peer_listen(locator: str) -> dict[str, Any]:
    """Peer listening on ``locator`` (the target source's side of ``zenoh://``)."""
    return _base("peer", [locator], [])


def peer_connect(locator: str) -> dict[str, Any]:
    """Peer connecting to ``locator`` (the daemon's side of ``zenoh://``)."""
    return _base("peer", [], [locator])


def client_connect(locator: str) -> dict[str, Any]:
    """Client of the router at ``locator`` (both sides of ``zenoh+client://``)."""
    return _base("client", [], [locator])


def router_listen(locator: str) -> dict[str, Any]:
    """Router listening on ``locator``."""
    return _base("router", [locator], [])


def with_overrides(base: dict[str, Any], overrides: dict[str, Any] | None) -> dict[str, Any]:
    """``base`` with ``overrides`` merged in, mapping by mapping (an override's value wins)."""
    if not overrides:
        return base
    out = dict(base)
    for k, v in overrides.items():
        out[k] = with_overrides(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_overrides(path: str) -> dict[str, Any]:
    """A Zenoh session config fragment from a JSON or YAML file (``target_link.zenoh_config_file``),
    e.g. ``access_control`` rules or ``transport/link/tls`` options; ValueError names the problem."""
    import yaml

    try:
        with open(path, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except OSError as exc:
        raise ValueError(f"zenoh_config_file {path}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"zenoh_config_file {path}: not JSON/YAML ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"zenoh_config_file {path}: expected a mapping of Zenoh config sections")
    return data


def open_session(config: dict[str, Any]) -> zenoh.Session:
    """Open a session from a config dict; failures become :class:`LinkOpenError`."""
    try:
        return zenoh.open(zenoh.Config.from_json5(json.dumps(config)))
    except zenoh.ZError as exc:
        endpoints = config["listen"]["endpoints"] or config["connect"]["endpoints"]
        raise LinkOpenError(f"Zenoh {config['mode']} session on {', '.join(endpoints)}: {exc}") from None


def open_router(locator: str) -> zenoh.Session:
    """A Zenoh router listening on ``locator`` (e.g. ``tcp/127.0.0.1:7460``); close() it when done."""
    return open_session(router_listen(locator))


def direct_callback(fn: Callable[[Any], None]) -> Any:
    """A subscriber handler running ``fn`` on Zenoh's receiving thread.

    zenoh-python's default (``indirect=True``) queues each sample to a Python thread of its own,
    one more thread hand-over (and wake-up) between the network and ``fn``. ``fn`` must be quick
    and must not block: the receiving thread waits for it.
    """
    return zenoh.handlers.Callback(fn, indirect=False)
