"""The ``team`` section: cooperative MPF, several vehicles on one moving path (docs/team.md).

Off unless ``team.name`` is set. Checks that need the path (spacing against its length) are
the root's (:meth:`rmpf_link.config.schema.Config.__post_init__`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from rmpf_link.config.checks import non_negative, positive
from rmpf_link.config.loader import InvalidValue

TEAM_NAME = re.compile(r"^[A-Za-z0-9_-]{1,32}$")  # one Zenoh key-expression chunk, no wildcards
MAX_MEMBERS = 64


@dataclass(frozen=True)
class TeamConfig:
    """This member of a team sharing one moving path (coordination of gamma, docs/team.md)."""

    name: str | None = None  # None: no team (the daemon follows alone); else the team's name in its key expressions
    index: int = 0  # this member, 0 .. members - 1
    members: int = 1
    spacing_m: tuple[float, ...] | None = None  # each member's offset along the path (gamma units; None: even on a closed path)
    gain_1_s: float = 0.5  # k_c of the consensus term (0: coordination off, each member follows alone)
    max_rate_m_s: float = 0.5  # |consensus term| bound; must stay below controller.gamma_dot_d_m_s
    publish_rate_hz: float = 5.0  # the most a member publishes: one message in each 1 / rate slot of UNIX time, sent at its instant
    event_threshold_m: float = 0.25  # publish when gamma departs this far (arc) from what the others predict; 0: every 1 / publish_rate_hz
    heartbeat_s: float = 2.0  # and at least this often (a member that sent nothing for neighbour_timeout_s drops out)
    neighbour_timeout_s: float = 5.0  # a neighbour's report older than this drops out
    max_clock_skew_s: float = 0.5  # a report stamped further in the future than this is rejected (clocks must be synchronised)
    topology: Literal["all", "ring", "explicit"] = "all"  # ring/explicit: only those keys are subscribed (large teams)
    neighbours: tuple[int, ...] = ()  # topology explicit: this member's neighbours
    min_separation_m: float = 5.0  # the least distance between members: closer than 2x to one ahead, yield; the command never lets it shrink (0: off)
    separation_margin_m: float = 2.0  # what the separation's barrier keeps beyond min_separation_m (currents, a wider turn, a mutual report blackout)
    separation_lag_s: float = 1.0  # how long the vehicle takes to follow a new speed or turn rate (the barrier brakes its escape over it)
    uri: str = "zenoh://tcp/127.0.0.1:7463"  # zenoh:// (peers; member 0 listens there) or zenoh+client:// (a router)
    key_expr: str = "rmpf/team"  # members publish on KEY/NAME/INDEX
    hmac_key_file: str | None = None  # a passphrase file (key = SHA-256, as target_link.hmac_key_file): team messages are tagged and checked

    def __post_init__(self) -> None:
        if self.name is not None and not TEAM_NAME.match(self.name):
            raise InvalidValue("name", self.name, "expected 1-32 letters, digits, '_' or '-' (a key-expression chunk)")
        if not 1 <= self.members <= MAX_MEMBERS:
            raise InvalidValue("members", self.members, f"expected 1..{MAX_MEMBERS}")
        if not 0 <= self.index < self.members:
            raise InvalidValue("index", self.index, f"expected 0..{self.members - 1} (members is {self.members})")
        non_negative("gain_1_s", self.gain_1_s)
        non_negative("max_rate_m_s", self.max_rate_m_s)
        positive("publish_rate_hz", self.publish_rate_hz)
        non_negative("event_threshold_m", self.event_threshold_m)
        positive("heartbeat_s", self.heartbeat_s)
        positive("neighbour_timeout_s", self.neighbour_timeout_s)
        if self.heartbeat_s < 1.0 / self.publish_rate_hz:
            raise InvalidValue(
                "heartbeat_s", self.heartbeat_s, f"expected at least 1 / publish_rate_hz = {1.0 / self.publish_rate_hz:g} s"
            )
        if self.heartbeat_s >= self.neighbour_timeout_s:
            raise InvalidValue(
                "heartbeat_s", self.heartbeat_s,
                f"expected less than neighbour_timeout_s ({self.neighbour_timeout_s:g} s), or a quiet member times out",
            )  # fmt: skip
        non_negative("max_clock_skew_s", self.max_clock_skew_s)
        non_negative("min_separation_m", self.min_separation_m)
        non_negative("separation_margin_m", self.separation_margin_m)
        non_negative("separation_lag_s", self.separation_lag_s)
        if self.spacing_m is not None and len(self.spacing_m) != self.members:
            raise InvalidValue("spacing_m", list(self.spacing_m), f"expected one offset per member ({self.members})")
        if self.topology == "explicit":
            bad = [j for j in self.neighbours if not (0 <= j < self.members) or j == self.index]
            if bad or not self.neighbours:
                raise InvalidValue(
                    "neighbours", list(self.neighbours), f"expected other members' indices in 0..{self.members - 1}, not {self.index}"
                )
        elif self.neighbours:
            raise InvalidValue("neighbours", list(self.neighbours), "only with topology: explicit")
        if not self.uri.startswith(("zenoh://", "zenoh+client://")):
            raise InvalidValue("uri", self.uri, "expected zenoh://LOCATOR (peers on one host) or zenoh+client://LOCATOR (a router)")
        if not self.key_expr or any(c in self.key_expr for c in "*$?#") or self.key_expr.endswith("/"):
            raise InvalidValue("key_expr", self.key_expr, "expected a key expression without wildcards or a trailing '/'")

    @property
    def enabled(self) -> bool:
        """A team is configured (it may still have one member, or coordination off)."""
        return self.name is not None

    def member_key(self, index: int) -> str:
        """The key expression member ``index`` publishes on."""
        return f"{self.key_expr}/{self.name}/{index}"

    @property
    def subscription_key(self) -> str:
        """Every member's key expression (the team's wildcard)."""
        return f"{self.key_expr}/{self.name}/*"
