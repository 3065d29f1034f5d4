"""The Zenoh router's locator, checked: what ``rmpf-link router`` (:mod:`rmpf_link.cli.router`) listens on.

No ``zenohd`` binary is needed: a Python session opened in ``router`` mode
(:func:`rmpf_link.links.zenoh_config.open_router`) routes for client sessions
(``zenoh+client://LOCATOR`` on both the target source and the daemon), so a fleet spread over
several hosts meets at one address (docs/target-links.md). Scouting is off: clients name the
router's locator explicitly.
"""

from __future__ import annotations

from rmpf_link.codec.target_uri import TargetUriError, parse_target_uri

DEFAULT_LISTEN = "tcp/0.0.0.0:7447"


def check_locator(locator: str) -> str:
    """``locator`` if it is a Zenoh locator (same rules as a ``zenoh+client://`` URI); ValueError saying why."""
    try:
        return parse_target_uri(f"zenoh+client://{locator}").locator
    except TargetUriError as exc:
        raise ValueError(exc.reason) from None
