"""A team member's view of the others: their reports in, this member's report out, the coordination (no I/O).

:class:`TeamMember` is driven with explicit times on the daemon's monotonic clock, as the
target intake is: :meth:`TeamMember.on_bytes` for every team message that arrives (from the
Zenoh team link, or the lockstep world's lossy channel), :meth:`TeamMember.coordinate` once a
tick (the law's nominal gamma_dot, :mod:`rmpf_link.control.coordination`) and
:meth:`TeamMember.outgoing` once a tick (this member's message, at ``team.publish_rate_hz``).

Clocks (docs/team.md, "Time"): members' clocks are synchronised (NTP/chrony or GPS time, as
the target link assumes for our wire format). Each message carries its sender's UNIX time;
a report is placed on this daemon's monotonic clock with the wall-minus-monotonic offset the
loop measures, advanced to now with its own gamma_dot, and dropped when older than
``team.neighbour_timeout_s``. Reports stamped more than ``team.max_clock_skew_s`` in the
future are rejected (``future``). Per sender only a strictly newer report replaces the one
held: a duplicate (same seq) or an older one (reordered or replayed) is rejected and counted;
a gap in seq counts the missing messages as lost. With ``team.hmac_key_file`` every message must
carry a valid tag (``bad_tag``).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from rmpf_link.codec import team_wire
from rmpf_link.codec.team_wire import TeamMessage
from rmpf_link.codec.wire import BadTag, DecodeError
from rmpf_link.config.schema import PathConfig
from rmpf_link.config.team import TeamConfig
from rmpf_link.control.coordination import Coordination, Neighbour, coordinate, horizontal_distance_m, neighbours_of

PUBLISH_SLACK_S = 1e-3  # a tick this close to the publish time publishes (ticks jitter by microseconds)
REJECTION_REASONS = (
    "malformed", "bad_tag", "other_team_size", "self", "not_a_neighbour", "duplicate", "out_of_order", "stale", "future",
)  # fmt: skip


@dataclass
class _Held:
    msg: TeamMessage
    t_mono_s: float  # the sender's time on this daemon's monotonic clock


@dataclass
class TeamStats:
    """Counters and running figures for ``summary.json`` (docs/team.md, "Observability")."""

    received: int = 0
    accepted: int = 0
    lost: int = 0
    rejected: Counter[str] = field(default_factory=Counter)
    published: int = 0
    seen: set[int] = field(default_factory=set)
    spacing_sq_sum: float = 0.0
    spacing_n: int = 0
    min_distance_m: float = math.inf
    separation_yield_ticks: int = 0


class TeamMember:
    """This daemon's side of the team (module docstring): pure, times passed in."""

    def __init__(self, cfg: TeamConfig, path: PathConfig, gamma_dot_d_m_s: float, key: bytes | None = None) -> None:
        self.cfg = cfg
        self.period = path.gamma_period
        self.offsets = cfg.spacing_m  # None: even spacing, the members keep their order ((T-1), docs/team.md)
        self.neighbours = frozenset(neighbours_of(cfg.index, cfg.members, cfg.topology, cfg.neighbours))
        self.gamma_dot_d = gamma_dot_d_m_s
        self.key = key
        self.stats = TeamStats()
        self._held: dict[int, _Held] = {}
        self._seq = 0
        self._next_publish_s = -math.inf
        self.last: Coordination | None = None

    # ------------------------------------------------------------------ in
    def on_bytes(self, payload: bytes, arrival_s: float, wall_minus_mono_s: float) -> str | None:
        """A team message arrived at ``arrival_s``: held (None) or rejected (the reason, counted)."""
        st = self.stats
        st.received += 1
        reason = self._check(payload, arrival_s, wall_minus_mono_s)
        if reason is not None:
            st.rejected[reason] += 1
        else:
            st.accepted += 1
        return reason

    def _check(self, payload: bytes, arrival_s: float, wall_minus_mono_s: float) -> str | None:
        try:
            m = team_wire.decode(payload, self.key)
        except BadTag:
            return "bad_tag"
        except DecodeError:
            return "malformed"
        if m.members != self.cfg.members:
            return "other_team_size"
        if m.index == self.cfg.index:
            return "self"
        if m.index not in self.neighbours:
            return "not_a_neighbour"
        t_mono = m.t_unix_s - wall_minus_mono_s
        if t_mono > arrival_s + self.cfg.max_clock_skew_s:
            return "future"
        if arrival_s - t_mono > self.cfg.neighbour_timeout_s:
            return "stale"
        held = self._held.get(m.index)
        if held is not None:
            if m.seq == held.msg.seq:
                return "duplicate"
            if m.t_unix_s <= held.msg.t_unix_s:
                return "out_of_order"
            gap = (m.seq - held.msg.seq) & 0xFFFFFFFF
            if 1 < gap < 0x80000000:  # a restarted sender (seq from 0 again) counts no loss
                self.stats.lost += gap - 1
        self._held[m.index] = _Held(m, t_mono)
        self.stats.seen.add(m.index)
        return None

    # ------------------------------------------------------------------ the tick
    def fresh(self, now_s: float) -> dict[int, tuple[TeamMessage, float]]:
        """Neighbours whose report is younger than the timeout: (message, its age in s)."""
        out = {}
        for j, h in self._held.items():
            age = now_s - h.t_mono_s
            if age <= self.cfg.neighbour_timeout_s:
                out[j] = (h.msg, max(0.0, age))
        return out

    def coordinate(self, now_s: float, gamma: float, pos_ned_m: tuple[float, ...]) -> Coordination | None:
        """The coordination of this tick (:func:`~rmpf_link.control.coordination.coordinate`); None: no fresh neighbour."""
        fresh = self.fresh(now_s)
        if not fresh or (self.cfg.topology != "all" and len(fresh) < len(self.neighbours)):
            # ring / explicit: the gaps are to those neighbours; with one of them unheard a member
            # would take the other for the whole team and make half a lap for it: follow alone
            self.last = None
            return None
        neighbours = [
            Neighbour(j, m.gamma + m.gamma_dot * age, horizontal_distance_m(pos_ned_m, m.pos_ned_m))
            for j, (m, age) in sorted(fresh.items())
        ]
        c = self.cfg
        out = coordinate(
            gamma, self.offsets, c.index, neighbours, self.period, self.gamma_dot_d, c.gain_1_s, c.max_rate_m_s,
            c.min_separation_m,
        )  # fmt: skip
        st = self.stats
        st.spacing_sq_sum += out.spacing_error_m * out.spacing_error_m
        st.spacing_n += 1
        st.min_distance_m = min(st.min_distance_m, min(n.distance_m for n in neighbours))
        if out.yield_factor < 1.0:
            st.separation_yield_ticks += 1
        self.last = out
        return out

    # ------------------------------------------------------------------ out
    def outgoing(
        self,
        now_s: float,
        wall_minus_mono_s: float,
        gamma: float,
        gamma_dot: float,
        pos_ned_m: tuple[float, ...],
        e_norm_m: float,
        engaged: bool,
    ) -> bytes | None:
        """This member's message when one is due (``team.publish_rate_hz``), else None."""
        if now_s < self._next_publish_s - PUBLISH_SLACK_S:
            return None
        nxt = self._next_publish_s + 1.0 / self.cfg.publish_rate_hz
        self._next_publish_s = nxt if nxt > now_s else now_s + 1.0 / self.cfg.publish_rate_hz  # no catch-up bursts
        spacing = abs(self.last.spacing_error_m) if self.last is not None else 0.0
        p = (float(pos_ned_m[0]), float(pos_ned_m[1]), float(pos_ned_m[2]) if len(pos_ned_m) > 2 else 0.0)
        msg = TeamMessage(
            self.cfg.index, self.cfg.members, self._seq, now_s + wall_minus_mono_s, gamma, gamma_dot, p, e_norm_m, spacing, engaged
        )
        self._seq = (self._seq + 1) & 0xFFFFFFFF
        self.stats.published += 1
        return team_wire.encode(msg, self.key)

    # ------------------------------------------------------------------ summary
    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` ``team`` figures."""
        st = self.stats
        return {
            "name": self.cfg.name,
            "index": self.cfg.index,
            "members": self.cfg.members,
            "neighbours": sorted(self.neighbours),
            "neighbours_seen": sorted(st.seen),
            "spacing_error_m_rms": math.sqrt(st.spacing_sq_sum / st.spacing_n) if st.spacing_n else None,
            "min_distance_m": st.min_distance_m if math.isfinite(st.min_distance_m) else None,
            "separation_yield_ticks": st.separation_yield_ticks,
            "messages": {
                "published": st.published, "received": st.received, "accepted": st.accepted, "lost": st.lost,
                "rejected": {r: st.rejected[r] for r in REJECTION_REASONS if st.rejected[r]},
            },  # fmt: skip
        }
