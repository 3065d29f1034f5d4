"""A team in lockstep: N vehicles, N daemon engines, one target, a lossy team channel (docs/team.md).

Each member is a :class:`~sim.worlds.lockstep.World` (its own SITL vehicle and daemon engine, the same
target trajectory and samples: every member hears the same target publisher). The worlds are
stepped together tick by tick; after each tick every member's team message (if one was due) is
offered, at its slot's instant as the Zenoh team link sends it
(:func:`~rmpf_link.guidance.team_schedule.publish_slot_s`), to a :class:`~sim.channel.Channel` per
receiver (loss, bursts, delay, duplicates, reordering of the existing channel model) and handed
to the receiving engine when it is due, before that engine's next tick. No sockets, no sleeps; reproducible by seed.
A member's autopilot link may be MAVLink or IMC (a DUNE vehicle: :class:`~sim.worlds.lockstep.World` picks it from
``autopilot_link.uri``); the team link is the same for both. The members' γ are compared, so every member
must fly the same path at the same ``controller.gamma_dot_d_m_s`` with the same team section (but its
index); the constructor checks this.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from rmpf_link.analysis.smoothness import EXPERIMENT_SKIP_S, SmoothnessMeter
from rmpf_link.config import Config
from rmpf_link.config.sim import ChannelConfig
from rmpf_link.guidance.team_schedule import slot_wait_s
from sim.channel import Channel, DeliveryQueue
from sim.worlds.lockstep import World


@dataclass
class TeamLog:
    """What a team run keeps per tick: time, then per member its true position and true MPF error."""

    t_s: list[float] = field(default_factory=list)
    pos_ned_m: list[list[tuple[float, float]]] = field(default_factory=list)
    heading_rad: list[list[float]] = field(default_factory=list)
    gamma: list[list[float | None]] = field(default_factory=list)
    mpf_error_m: list[list[float | None]] = field(default_factory=list)
    smoothness: list[SmoothnessMeter] = field(default_factory=list)  # per member: the commands it sent, from EXPERIMENT_SKIP_S


class TeamWorld:
    """N :class:`World` members stepped together with a simulated team link between every pair."""

    def __init__(self, cfgs: list[Config], channel: ChannelConfig, seed: int = 0, link_up: bool = True) -> None:
        rates = {c.daemon.rate_hz for c in cfgs}
        if len(rates) != 1:
            raise ValueError("every member ticks at the same daemon.rate_hz in lockstep")
        for i, c in enumerate(cfgs[1:], 1):
            for key, mine, theirs in _shared(c, cfgs[0]):
                if mine != theirs:
                    raise ValueError(f"member {i}'s {key} differs from member 0's: every member shares it (docs/team.md)")
        self.members = [World(c) for c in cfgs]
        self.period_s = 1.0 / rates.pop()
        n = len(cfgs)
        self._channels = {(i, j): Channel[bytes](channel, seed * 1000 + 31 * i + j) for i in range(n) for j in range(n) if i != j}
        self._queues = [DeliveryQueue[bytes]() for _ in range(n)]
        self.link_up = link_up  # False: the team link is dead (every message lost)
        self.muted: set[int] = set()  # members whose messages are not sent (a member that stops publishing)
        self.log = TeamLog(smoothness=[SmoothnessMeter() for _ in cfgs])
        self._k = 0

    @property
    def t_s(self) -> float:
        return self._k * self.period_s

    def step(self) -> None:
        """Advance every member one daemon tick, then carry the team messages of that tick."""
        self._k += 1
        t = self.t_s
        for i, w in enumerate(self.members):
            offset = w.clock.wall() - w.clock.now_s
            for d in self._queues[i].pop_due(t - 1e-9):
                w.engine.on_team_bytes(d.payload, d.deliver_t_s, offset)
            w.run_until(t)
        for i, w in enumerate(self.members):
            out = w.last_output
            if out is None or out.team_payload is None or not self.link_up or i in self.muted:
                continue
            t_send = t + slot_wait_s(w.clock.wall(), w.cfg.team.publish_rate_hz)
            for j in range(len(self.members)):
                if j != i:
                    self._queues[j].push(self._channels[(i, j)].transmit(t_send, out.team_payload))
        self._record(t)

    def run_until(self, t_end_s: float) -> None:
        while self.t_s < t_end_s - 1e-9:
            self.step()

    def _record(self, t: float) -> None:
        log = self.log
        log.t_s.append(t)
        pos, psi, gam, err = [], [], [], []
        for w, meter in zip(self.members, log.smoothness):
            tr = w.vehicle.truth()
            pos.append((tr.pos_ned_m[0], tr.pos_ned_m[1]))
            psi.append(tr.heading_rad)
            streaming = w.last_output is not None and w.last_output.result.step is not None
            if t >= EXPERIMENT_SKIP_S:
                _measure(meter, w, streaming)
            gam.append(w.last_output.result.step.gamma if streaming else None)  # type: ignore[union-attr]
            e = w.true_mpf_error_m() if streaming else math.nan
            err.append(e if math.isfinite(e) else None)
        log.pos_ned_m.append(pos)
        log.heading_rad.append(psi)
        log.gamma.append(gam)
        log.mpf_error_m.append(err)


def _measure(meter: SmoothnessMeter, w: World, streaming: bool) -> None:
    """One tick of a member's smoothness figures (:mod:`rmpf_link.analysis.smoothness`): what it sent, its gamma_dot and
    the nominal rate it used (the team's coordinated rate, gamma_dot_d while it follows alone)."""
    r = w.last_output.result if w.last_output is not None else None
    if not streaming or r is None or r.step is None or r.setpoint is None:
        meter.gap()
        return
    g = w.engine.guidance
    coord = w.engine.team.last if w.engine.team is not None else None
    yaw_rate, speed = g.sent_motion(r.setpoint)
    meter.add(w.clock.now_s, yaw_rate, speed, r.step.gamma_dot, g.params.gamma_dot_d_m_s if coord is None else coord.nominal_m_s)


def _shared(cfg: Config, other: Config) -> list[tuple[str, object, object]]:
    """The settings every member of a team shares, as (key, cfg's, other's): path, gamma_dot_d, team but its index."""
    return [
        ("path", cfg.path, other.path),
        ("controller.gamma_dot_d_m_s", cfg.controller.gamma_dot_d_m_s, other.controller.gamma_dot_d_m_s),
        ("team (but its index)", replace(cfg.team, index=0), replace(other.team, index=0)),
    ]
