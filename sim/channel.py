"""A lossy, delaying, duplicating, reordering channel, reproducible by seed (pure: time is an argument).

Per offered payload, in this order:
1. scheduled outage: lost while ``start_s <= t < start_s + duration_s``;
2. loss model: Bernoulli with probability ``loss_rate``, or the Gilbert (Gilbert-Elliott with a
   loss-free good state and an always-losing bad state) two-state Markov chain stepped once
   per payload, with P(good -> bad) = p and P(bad -> good) = r chosen so that the long-run loss
   rate is p / (p + r) = ``loss_rate`` and the mean burst (bad-state sojourn) is 1 / r =
   ``mean_burst_length``: r = 1 / B, p = L r / (1 - L);
3. range loss: probability clip((d - d0) / (d1 - d0), 0, 1) at distance d of the sender from
   ``router_pos_ned_m`` (the paper's experiment lost more samples far from its router);
4. a survivor is delivered at t + delay_s + X, X ~ Exponential(mean jitter_s); held back a further
   ``reorder_delay_s`` with probability ``reorder_prob``; and delivered a second time (own delay)
   with probability ``duplicate_prob``.

Each mechanism draws from its own random stream (spawned from the seed) a fixed count of
numbers per payload, so enabling one mechanism does not change the pattern of another.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass, field
from typing import Generic, NamedTuple, Sequence, TypeVar

import numpy as np

from rmpf_link.config.sim import ChannelConfig

P = TypeVar("P")

DROP_OUTAGE = "outage"
DROP_LOSS = "loss"
DROP_RANGE = "range"
_LOST_COUNTER = {DROP_OUTAGE: "lost_outage", DROP_LOSS: "lost_loss_model", DROP_RANGE: "lost_range"}


class Delivery(NamedTuple, Generic[P]):
    deliver_t_s: float
    payload: P


@dataclass
class ChannelCounters:
    """What the channel did, by mechanism."""

    offered: int = 0
    delivered: int = 0  # deliveries, duplicates included
    lost_outage: int = 0
    lost_loss_model: int = 0
    lost_range: int = 0
    duplicated: int = 0
    held_back: int = 0  # reordering: delayed by reorder_delay_s

    @property
    def lost(self) -> int:
        return self.lost_outage + self.lost_loss_model + self.lost_range

    def as_dict(self) -> dict[str, int]:
        return {
            "offered": self.offered,
            "delivered": self.delivered,
            "lost": self.lost,
            "lost_outage": self.lost_outage,
            "lost_loss_model": self.lost_loss_model,
            "lost_range": self.lost_range,
            "duplicated": self.duplicated,
            "held_back": self.held_back,
        }


def gilbert_transition_probs(loss_rate: float, mean_burst_length: float) -> tuple[float, float]:
    """(p good->bad, r bad->good) of the Gilbert chain with the given loss rate and mean burst."""
    r = 1.0 / mean_burst_length
    p = loss_rate * r / (1.0 - loss_rate)
    if p > 1.0:
        raise ValueError(f"loss_rate {loss_rate} is not reachable with mean_burst_length {mean_burst_length}")
    return p, r


def range_loss_probability(distance_m: float, start_m: float, full_m: float) -> float:
    """0 up to ``start_m``, rising linearly to 1 at ``full_m``."""
    return min(max((distance_m - start_m) / (full_m - start_m), 0.0), 1.0)


class Channel(Generic[P]):
    """The channel of the module docstring. ``transmit`` returns the deliveries of one payload."""

    def __init__(self, params: ChannelConfig, seed: int) -> None:
        self.params = params
        streams = np.random.SeedSequence(seed).spawn(5)
        self._rng_loss, self._rng_range, self._rng_delay, self._rng_reorder, self._rng_dup = (
            np.random.Generator(np.random.PCG64(s)) for s in streams
        )
        self._gilbert = (
            gilbert_transition_probs(params.loss_rate, params.mean_burst_length)
            if params.loss_model == "gilbert_elliott"
            else None
        )
        self._bad_state = False
        self.counters = ChannelCounters()

    def in_outage(self, t_s: float) -> bool:
        return any(start <= t_s < start + duration for start, duration in self.params.outages_s)

    def _loss_model_drops(self) -> bool:
        u = float(self._rng_loss.random())
        if self._gilbert is None:
            return u < self.params.loss_rate
        p, r = self._gilbert
        self._bad_state = (u >= r) if self._bad_state else (u < p)
        return self._bad_state

    def _range_drops(self, sender_pos_ned_m: Sequence[float] | None) -> bool:
        u = float(self._rng_range.random())
        router = self.params.router_pos_ned_m
        if router is None:
            return False
        if sender_pos_ned_m is None:
            raise ValueError("this channel has range loss: transmit() needs sender_pos_ned_m")
        d = math.dist(router, tuple(sender_pos_ned_m)[: len(router)])
        return u < range_loss_probability(d, self.params.range_loss_start_m, self.params.range_loss_full_m)

    def _drop_reason(self, t_s: float, sender_pos_ned_m: Sequence[float] | None) -> str | None:
        lost_by_model = self._loss_model_drops()  # the chain steps for every payload
        lost_by_range = self._range_drops(sender_pos_ned_m)
        if self.in_outage(t_s):
            return DROP_OUTAGE
        if lost_by_model:
            return DROP_LOSS
        if lost_by_range:
            return DROP_RANGE
        return None

    def offer(
        self, t_s: float, payload: P, sender_pos_ned_m: Sequence[float] | None = None
    ) -> tuple[list[Delivery[P]], str | None]:
        """(deliveries, drop reason) of ``payload`` offered at ``t_s``; the reason is None unless lost."""
        c = self.counters
        c.offered += 1
        reason = self._drop_reason(t_s, sender_pos_ned_m)
        jitter = self._rng_delay.exponential(1.0, size=2) * self.params.jitter_s
        hold = float(self._rng_reorder.random()) < self.params.reorder_prob
        dup = float(self._rng_dup.random()) < self.params.duplicate_prob
        if reason is not None:
            counter = _LOST_COUNTER[reason]
            setattr(c, counter, getattr(c, counter) + 1)
            return [], reason
        first = t_s + self.params.delay_s + float(jitter[0])
        if hold:
            first += self.params.reorder_delay_s
            c.held_back += 1
        out = [Delivery(first, payload)]
        if dup:
            out.append(Delivery(t_s + self.params.delay_s + float(jitter[1]), payload))
            c.duplicated += 1
        c.delivered += len(out)
        return out, None

    def transmit(self, t_s: float, payload: P, sender_pos_ned_m: Sequence[float] | None = None) -> list[Delivery[P]]:
        """The deliveries (time, payload) of ``payload`` offered at ``t_s``; empty if it is lost."""
        return self.offer(t_s, payload, sender_pos_ned_m)[0]


@dataclass(order=True)
class _Queued(Generic[P]):
    deliver_t_s: float
    order: int
    payload: P = field(compare=False)


class DeliveryQueue(Generic[P]):
    """Deliveries waiting for their time, released in time order (ties in the order pushed)."""

    def __init__(self) -> None:
        self._heap: list[_Queued[P]] = []
        self._order = itertools.count()

    def push(self, deliveries: Sequence[Delivery[P]]) -> None:
        for d in deliveries:
            heapq.heappush(self._heap, _Queued(d.deliver_t_s, next(self._order), d.payload))

    def pop_due(self, t_s: float) -> list[Delivery[P]]:
        """Every delivery with ``deliver_t_s <= t_s``, earliest first."""
        out: list[Delivery[P]] = []
        while self._heap and self._heap[0].deliver_t_s <= t_s:
            q = heapq.heappop(self._heap)
            out.append(Delivery(q.deliver_t_s, q.payload))
        return out

    def next_due_s(self) -> float | None:
        return self._heap[0].deliver_t_s if self._heap else None

    def __len__(self) -> int:
        return len(self._heap)
