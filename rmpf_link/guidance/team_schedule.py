"""When a team member publishes (no I/O): the shared slot grid and the heartbeat the measured loss sets.

docs/team.md, "When a member publishes": every member sends on the same 1 / ``team.publish_rate_hz``
grid of its (synchronised) UNIX clock (:func:`publish_slot`), at least once per heartbeat, which
shortens with the loss bursts a :class:`LossMeter` measures from seq gaps (:func:`heartbeat_interval_s`).
"""

from __future__ import annotations

import math

from rmpf_link.config.team import TeamConfig

SLOT_TOLERANCE = 1e-4  # of a slot (20 us at 5 Hz): a time this close after a slot's instant leaves in that slot
LOSS_WINDOW_S = 10.0  # the time constant of the team-link loss a member measures (seq gaps)
MISS_PROBABILITY = 1e-4  # the heartbeat keeps P(a loss burst outlasts neighbour_timeout_s), per message, below this


class LossMeter:
    """Team-link losses from seq gaps, exponentially weighted over ``window_s``: messages received,
    lost, and loss bursts (a gap of g > 1 is one burst of g - 1 lost messages)."""

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self.got = self.lost = self.bursts = 0.0
        self._t_s: float | None = None

    def _decay(self, now_s: float) -> None:
        if self._t_s is not None and now_s > self._t_s:
            f = math.exp(-(now_s - self._t_s) / self.window_s)
            self.got *= f
            self.lost *= f
            self.bursts *= f
        self._t_s = now_s if self._t_s is None else max(self._t_s, now_s)

    def add(self, now_s: float, lost: int) -> None:
        """One message received after ``lost`` missing ones from the same sender."""
        self._decay(now_s)
        self.got += 1.0
        if lost > 0:
            self.lost += lost
            self.bursts += 1.0

    def fraction(self, now_s: float) -> float:
        """The fraction of messages lost."""
        self._decay(now_s)
        total = self.got + self.lost
        return self.lost / total if total > 0.0 else 0.0

    def at(self, now_s: float) -> tuple[float, float]:
        """(s, q): the fraction of messages that start a loss burst, the chance a lost one is followed by another."""
        self._decay(now_s)
        total = self.got + self.lost
        if total <= 0.0 or self.lost <= 0.0:
            return 0.0, 0.0
        return self.bursts / total, 1.0 - self.bursts / self.lost


def heartbeat_interval_s(cfg: TeamConfig, burst_start: float, burst_continue: float) -> float:
    """The longest gap between this member's messages on the team link measured (docs/team.md, "When a member publishes").

    A neighbour times this member out when a loss burst outlasts ``neighbour_timeout_s`` = T,
    i.e. spans T / h messages: with s the fraction of messages that start a burst and q the
    chance that a lost message is followed by another (q = 1 - 1 / mean burst length),
    s q^(T/h - 1) <= ``MISS_PROBABILITY`` gives h <= T / (1 + ln(s / MISS_PROBABILITY) / ln(1 / q)),
    clamped to [1 / ``publish_rate_hz``, ``heartbeat_s``]: a clean link gets the heartbeat, a
    lossy one up to the full rate.
    """
    lo, hi = 1.0 / cfg.publish_rate_hz, cfg.heartbeat_s
    if burst_start <= MISS_PROBABILITY:
        return hi
    q = min(max(burst_continue, 1e-9), 1.0 - 1e-9)
    h = cfg.neighbour_timeout_s / (1.0 + math.log(burst_start / MISS_PROBABILITY) / math.log(1.0 / q))
    return max(lo, min(hi, h))


def publish_slot(t_unix_s: float, publish_rate_hz: float) -> int:
    """The slot a message made at ``t_unix_s`` leaves in (docs/team.md, "When a member publishes"):
    k, with k / ``publish_rate_hz`` the first instant of that grid of UNIX time at or after it.

    Every member sends on the same grid of its (synchronised) clock, so the team's messages
    reach each member together, in one wake-up of its receiving side rather than one each.
    """
    return math.ceil(t_unix_s * publish_rate_hz - SLOT_TOLERANCE)


def publish_slot_s(t_unix_s: float, publish_rate_hz: float) -> float:
    """The UNIX time of :func:`publish_slot`: when the link sends a message made at ``t_unix_s``."""
    return publish_slot(t_unix_s, publish_rate_hz) / publish_rate_hz


def slot_wait_s(t_unix_s: float, publish_rate_hz: float) -> float:
    """How long a message made at ``t_unix_s`` waits for its slot's instant: in [0, 1 / ``publish_rate_hz``]."""
    return min(max(0.0, publish_slot_s(t_unix_s, publish_rate_hz) - t_unix_s), 1.0 / publish_rate_hz)
