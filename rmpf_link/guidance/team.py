"""A team member's view of the others: their reports in, this member's report out, the coordination (no I/O).

:class:`TeamMember` is driven with explicit times on the daemon's monotonic clock, as the
target intake is: :meth:`TeamMember.on_bytes` for every team message that arrives (from the
Zenoh team link, or the lockstep world's lossy channel), :meth:`TeamMember.coordinate` once a
tick (the law's nominal gamma_dot, :mod:`rmpf_link.control.coordination`) and
:meth:`TeamMember.outgoing` once a tick (this member's message when its neighbours need one:
event-triggered, with a heartbeat that shortens with the loss measured on the team link:
:mod:`rmpf_link.guidance.team_schedule`).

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
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rmpf_link.codec import team_wire
from rmpf_link.codec.team_wire import TeamMessage
from rmpf_link.codec.wire import BadTag, DecodeError
from rmpf_link.config.law import PathConfig
from rmpf_link.config.team import TeamConfig
from rmpf_link.control.coordination import Coordination, Neighbour, coordinate, horizontal_distance_m, neighbours_of, wrap
from rmpf_link.control.factory import path_from_config
from rmpf_link.guidance.team_schedule import LOSS_WINDOW_S, LossMeter, heartbeat_interval_s, publish_slot
from rmpf_link.model.poses import TargetState

PUBLISH_SLACK_S = 1e-3  # a tick this close to the heartbeat's time publishes (ticks jitter by microseconds)
RATE_FILTER_S = 1.0  # the time constant of the gamma_dot a member sends (its neighbours' predictor)
REJECTION_REASONS = (
    "malformed", "bad_tag", "other_team_size", "self", "not_a_neighbour", "duplicate", "out_of_order", "stale", "future",
)  # fmt: skip


@dataclass
class _Held:
    msg: TeamMessage
    t_mono_s: float  # the sender's time on this daemon's monotonic clock
    centre_vel_m_s: tuple[float, float] = (0.0, 0.0)  # its escape centre's rate in the target frame (report_rate)
    offset_rate_m_s: tuple[float, float] = (0.0, 0.0)  # and its escape offset's


@dataclass(frozen=True)
class NeighbourCentre:
    """A neighbour's escape circle now, in the target frame (docs/team.md, "Separation"): advanced from its report."""

    index: int
    centre_m: tuple[float, float]  # forward, right: its report's centre c_j moved with its rate over the report's age
    vel_m_s: tuple[float, float]  # dc_j/dt in the target frame (report_rate)
    offset_m: tuple[float, float]  # q_j = c_j - p_j, moved likewise and kept at its length rho_j
    offset_rate_m_s: tuple[float, float]  # dq_j/dt in the target frame
    age_s: float


def escape_centre_m(msg: TeamMessage) -> tuple[float, float]:
    """c_j of (T-7) in the target frame, from a team message: its position plus its escape offset."""
    return (msg.pos_target_m[0] + msg.escape_offset_m[0], msg.pos_target_m[1] + msg.escape_offset_m[1])


def report_rate(
    now_m: tuple[float, float], t_s: float, previous_m: tuple[float, float] | None, previous_t_s: float, max_gap_s: float
) -> tuple[float, float]:
    """How fast a member's escape centre (or offset) moves in the target frame: the difference of its two last reports
    over their interval (zero for a first report, or one more than ``max_gap_s`` after the one before). A member and
    its neighbours apply the same rule to the same messages, so a member knows what its neighbours predict of it."""
    dt = t_s - previous_t_s
    if previous_m is None or not 0.0 < dt <= max_gap_s:
        return (0.0, 0.0)
    return ((now_m[0] - previous_m[0]) / dt, (now_m[1] - previous_m[1]) / dt)


def advanced_report(
    centre_m: tuple[float, float], vel_m_s: tuple[float, float], offset_m: tuple[float, float],
    offset_rate_m_s: tuple[float, float], age_s: float,
) -> tuple[tuple[float, float], tuple[float, float]]:  # fmt: skip
    """(centre, offset) of a report advanced ``age_s`` with their rates; the offset keeps its length rho."""
    c = (centre_m[0] + vel_m_s[0] * age_s, centre_m[1] + vel_m_s[1] * age_s)
    q = (offset_m[0] + offset_rate_m_s[0] * age_s, offset_m[1] + offset_rate_m_s[1] * age_s)
    rho, n = math.hypot(*offset_m), math.hypot(*q)
    return c, ((q[0] * rho / n, q[1] * rho / n) if n > 0.0 else offset_m)


def to_f16(x: float) -> float:
    """x as the wire's float16 carries it (the escape offset: what a member's neighbours will read)."""
    return float(np.float16(x))


@dataclass
class TeamStats:
    """Counters and running figures for ``summary.json`` (docs/team.md, "Observability")."""

    received: int = 0
    accepted: int = 0
    lost: int = 0
    rejected: Counter[str] = field(default_factory=Counter)
    published: int = 0
    published_events: int = 0  # of those, sent before the heartbeat because gamma departed from the prediction
    seen: set[int] = field(default_factory=set)
    spacing_sq_sum: float = 0.0
    spacing_n: int = 0
    min_distance_m: float = math.inf
    separation_yield_ticks: int = 0
    separation_filter_ticks: int = 0  # ticks the separation filter changed the command ((T-11))
    least_barrier_m: float = math.inf  # the least h_ij of (T-10) seen


def target_frame_position_m(pos_ned_m: Sequence[float], target: TargetState) -> tuple[float, ...]:
    """R_t^T (p - p_t): a vehicle's position in the (estimated) target frame, planar or 3D, as team messages carry it."""
    n = len(target.pos_ned_m)
    rel = np.asarray(target.rot).T @ (np.asarray(pos_ned_m[:n], dtype=float) - target.pos_ned_m)
    return tuple(float(x) for x in rel)


class TeamMember:
    """This daemon's side of the team (module docstring): pure, times passed in."""

    def __init__(self, cfg: TeamConfig, path: PathConfig, gamma_dot_d_m_s: float, key: bytes | None = None) -> None:
        self.cfg = cfg
        self.period = path.gamma_period
        self.path = path_from_config(path)  # where a neighbour's path point has gone since its report
        self.offsets = cfg.spacing_m  # None: even spacing, the members keep their order ((T-1), docs/team.md)
        self.neighbours = frozenset(neighbours_of(cfg.index, cfg.members, cfg.topology, cfg.neighbours))
        self.gamma_dot_d = gamma_dot_d_m_s
        self.key = key
        self.stats = TeamStats()
        self._held: dict[int, _Held] = {}
        self._seq = 0
        self._last_slot: int | None = None  # the slot of the last message: one message a slot
        self._sent: tuple[float, float, float] | None = None  # the last message's (time, gamma, rate)
        self._rate = 0.0
        self._rate_t_s: float | None = None
        self._loss = LossMeter(LOSS_WINDOW_S)
        self.last: Coordination | None = None
        self._offset = (0.0, 0.0)  # this vehicle's escape offset c - p (target frame), as the wire carries it
        self._sent_escape: tuple[float, tuple[float, float], tuple[float, float]] | None = None  # last message's (t_unix, c, q)
        self._sent_rates = ((0.0, 0.0), (0.0, 0.0))  # ... and the rates its neighbours take for them (report_rate)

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
            lost = gap - 1 if 1 < gap < 0x80000000 else 0  # a restarted sender (seq from 0 again) counts no loss
            self.stats.lost += lost
            self._loss.add(arrival_s, lost)
        prev_t = 0.0 if held is None else held.msg.t_unix_s
        gap = self.cfg.neighbour_timeout_s
        vel = report_rate(escape_centre_m(m), m.t_unix_s, None if held is None else escape_centre_m(held.msg), prev_t, gap)
        turn = report_rate(m.escape_offset_m, m.t_unix_s, None if held is None else held.msg.escape_offset_m, prev_t, gap)
        self._held[m.index] = _Held(m, t_mono, vel, turn)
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

    def centres(self, now_s: float) -> list[NeighbourCentre]:
        """Every fresh neighbour's escape circle now (docs/team.md, "Separation"): its reported centre advanced
        with its centre velocity over the report's age, in the target frame."""
        out = []
        for j, (m, age) in sorted(self.fresh(now_s).items()):
            held = self._held[j]
            c, q = advanced_report(escape_centre_m(m), held.centre_vel_m_s, m.escape_offset_m, held.offset_rate_m_s, age)
            out.append(NeighbourCentre(j, c, held.centre_vel_m_s, q, held.offset_rate_m_s, age))
        return out

    def coordinate(
        self, now_s: float, gamma: float, pos_target_m: tuple[float, ...], yield_floor_m_s: float = -math.inf,
        escape_offset_m: tuple[float, float] = (0.0, 0.0),
    ) -> Coordination | None:  # fmt: skip
        """The coordination of this tick (:func:`~rmpf_link.control.coordination.coordinate`); None: no fresh neighbour.

        ``pos_target_m``: this vehicle in the target frame (:func:`target_frame_position_m`), as the
        neighbours report theirs: distances between members need no common EKF origin.
        ``yield_floor_m_s``: (T-4'), the least rate the separation yield may leave.
        ``escape_offset_m``: this vehicle's escape circle (T-7), c - p in the target frame, for its next message.
        """
        self._offset = (to_f16(escape_offset_m[0]), to_f16(escape_offset_m[1]))
        fresh = self.fresh(now_s)
        if not fresh or (self.cfg.topology != "all" and len(fresh) < len(self.neighbours)):
            # ring / explicit: the gaps are to those neighbours; with one of them unheard a member
            # would take the other for the whole team and make half a lap for it: follow alone
            self.last = None
            return None
        neighbours = [self._neighbour(j, m, age, pos_target_m) for j, (m, age) in sorted(fresh.items())]
        c = self.cfg
        out = coordinate(
            gamma, self.offsets, c.index, neighbours, self.period, self.gamma_dot_d, c.gain_1_s, c.max_rate_m_s,
            c.min_separation_m, yield_floor_m_s,
        )  # fmt: skip
        st = self.stats
        st.spacing_sq_sum += out.spacing_error_m * out.spacing_error_m
        st.spacing_n += 1
        st.min_distance_m = min(st.min_distance_m, min(n.distance_m for n in neighbours))
        if out.yield_factor < 1.0:
            st.separation_yield_ticks += 1
        self.last = out
        return out

    def _neighbour(self, j: int, m: TeamMessage, age_s: float, pos_target_m: tuple[float, ...]) -> Neighbour:
        """Neighbour j now: gamma advanced with its rate; its position moved along the path with it.

        A vehicle tracks its path point, so in the target frame it has moved by about
        p_d(gamma_now) - p_d(gamma_sent) since its report. Only worked out when that could bring
        it within the separation's reach (the arc bounds the chord): the others keep the
        reported distance.
        """
        g_now = m.gamma + m.gamma_dot * age_s
        d = horizontal_distance_m(pos_target_m, m.pos_target_m)
        if d - abs(g_now - m.gamma) < 2.0 * self.cfg.min_separation_m:
            shift = self.path.position(g_now) - self.path.position(m.gamma)
            moved = (m.pos_target_m[0] + float(shift[0]), m.pos_target_m[1] + float(shift[1]))
            d = horizontal_distance_m(pos_target_m, moved)
        return Neighbour(j, g_now, d)

    # ------------------------------------------------------------------ out
    def outgoing(
        self,
        now_s: float,
        wall_minus_mono_s: float,
        gamma: float,
        gamma_dot: float,
        pos_target_m: tuple[float, ...],
        e_norm_m: float,
        engaged: bool,
    ) -> bytes | None:
        """This member's message when one is due, else None: call once a tick (docs/team.md, "When a member publishes").

        Event-triggered (logic-based communication, Aguiar and Pascoal 2007): the neighbours
        predict gamma_j(t) = gamma_sent + rate_sent (t - t_sent) from the last message; a member
        publishes when its gamma departs from that prediction by ``team.event_threshold_m`` (at
        most one message in each slot of the 1 / ``team.publish_rate_hz`` grid, :func:`publish_slot`,
        which the link sends it in) or a heartbeat after its last message (``team.heartbeat_s``,
        shorter on a lossy link: :func:`heartbeat_interval_s`).
        The rate it sends is gamma_dot low-passed over ``RATE_FILTER_S`` (gamma_dot itself
        carries the tracking term g_err, noisy with the target estimate).
        """
        rate = self._smoothed_rate(now_s, gamma_dot)
        c = self.cfg
        t_unix_s = now_s + wall_minus_mono_s
        slot = publish_slot(t_unix_s, c.publish_rate_hz)
        if self._last_slot is not None and slot <= self._last_slot:
            return None
        sent = self._sent
        heartbeat = self.heartbeat_s(now_s)
        p = (float(pos_target_m[0]), float(pos_target_m[1]), float(pos_target_m[2]) if len(pos_target_m) > 2 else 0.0)
        centre = (p[0] + self._offset[0], p[1] + self._offset[1])
        if sent is not None and c.event_threshold_m > 0.0 and now_s - sent[0] < heartbeat - PUBLISH_SLACK_S:
            predicted = sent[1] + sent[2] * (now_s - sent[0])
            if abs(wrap(gamma - predicted, self.period)) < c.event_threshold_m and self._centre_predicted(now_s - sent[0], centre):
                return None
            self.stats.published_events += 1
        self._last_slot = slot
        self._sent = (now_s, gamma, rate)
        prev = self._sent_escape
        prev_t = 0.0 if prev is None else prev[0]
        self._sent_rates = (
            report_rate(centre, t_unix_s, None if prev is None else prev[1], prev_t, c.neighbour_timeout_s),
            report_rate(self._offset, t_unix_s, None if prev is None else prev[2], prev_t, c.neighbour_timeout_s),
        )
        self._sent_escape = (t_unix_s, centre, self._offset)
        spacing = abs(self.last.spacing_error_m) if self.last is not None else 0.0
        msg = TeamMessage(c.index, c.members, self._seq, t_unix_s, gamma, rate, p, e_norm_m, spacing, engaged, self._offset)
        self._seq = (self._seq + 1) & 0xFFFFFFFF
        self.stats.published += 1
        return team_wire.encode(msg, self.key)

    def _centre_predicted(self, since_s: float, centre: tuple[float, float]) -> bool:
        """This vehicle's escape centre and offset are each within ``team.event_threshold_m`` of where its neighbours
        put them (:meth:`centres`: the last message's, advanced with their rates)."""
        sent = self._sent_escape
        if sent is None:
            return False
        c, q = advanced_report(sent[1], self._sent_rates[0], sent[2], self._sent_rates[1], since_s)
        d = self.cfg.event_threshold_m
        return math.hypot(centre[0] - c[0], centre[1] - c[1]) < d and math.hypot(self._offset[0] - q[0], self._offset[1] - q[1]) < d

    def report_due_s(self, now_s: float) -> float:
        """How old a neighbour's report may grow before another should have come: its heartbeat (taken as this
        member's own, for the losses measured here) and up to a slot's wait and a tick on either side."""
        return self.heartbeat_s(now_s) + 2.0 / self.cfg.publish_rate_hz

    def heartbeat_s(self, now_s: float) -> float:
        """The heartbeat for the losses measured until ``now_s`` (:func:`heartbeat_interval_s`)."""
        return heartbeat_interval_s(self.cfg, *self._loss.at(now_s))

    def measured_loss(self, now_s: float) -> float:
        """The fraction of the neighbours' messages lost (seq gaps) over about the last ``LOSS_WINDOW_S``."""
        return self._loss.fraction(now_s)

    def _smoothed_rate(self, now_s: float, gamma_dot: float) -> float:
        """gamma_dot through a first-order low-pass of time constant ``RATE_FILTER_S`` (exact for any tick interval)."""
        if self._rate_t_s is None:
            self._rate = gamma_dot
        else:
            a = 1.0 - math.exp(-max(0.0, now_s - self._rate_t_s) / RATE_FILTER_S)
            self._rate += a * (gamma_dot - self._rate)
        self._rate_t_s = now_s
        return self._rate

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
            "separation_filter_ticks": st.separation_filter_ticks,
            "least_barrier_m": st.least_barrier_m if math.isfinite(st.least_barrier_m) else None,
            "messages": {
                "published": st.published, "published_events": st.published_events,
                "received": st.received, "accepted": st.accepted, "lost": st.lost,
                "rejected": {r: st.rejected[r] for r in REJECTION_REASONS if st.rejected[r]},
            },  # fmt: skip
        }
