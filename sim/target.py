"""The target simulator, steppable (pure: simulated and UNIX times are arguments).

trajectory -> measured pose at ``publish_rate_hz`` on the grid t_k = k / rate (Gaussian noise:
``meas_var_pos_m2`` per axis, ``meas_var_heading_rad2``, optionally velocity) with sequence
number k and source time in UNIX seconds -> bytes (the core wire format, HMAC-tagged when a
key is given, or a MAVLink FOLLOW_TARGET / GLOBAL_POSITION_INT frame) -> the lossy channel ->
payloads due for sending. The process (``sim.mains.target``) and lockstep runs drive the same
:class:`TargetSimulator`; only who sends the due payloads differs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Literal

import numpy as np

from rmpf_link.codec.wire import TargetSample, encode_sample
from rmpf_link.config.sim import TargetSimConfig
from rmpf_link.model.geodesy import GeoOrigin, ned_to_wgs84
from rmpf_link.model.geometry import wrap_angle_rad
from sim.channel import Channel, ChannelCounters, DeliveryQueue
from sim.trajectories import trajectory_from_config
from sim.trajectories.base import Trajectory, TruthState

U32_MASK = 0xFFFFFFFF


@dataclass(frozen=True, slots=True)
class MeasuredPose:
    """One noisy measurement of the target, as published."""

    seq: int
    t_sim_s: float  # on the simulator's clock (0 at start)
    t_unix_s: float  # source time stamped into the sample
    pos_ned_m: tuple[float, float, float]
    heading_rad: float
    vel_ned_m_s: tuple[float, float, float] | None
    cov: tuple[float, ...] | None  # wire covariance of [N, E, D, heading] (upper triangle) or None
    yaw_rate_rad_s: float | None = None  # the true rate of turn (AIS ROT)


PoseEncoder = Callable[[MeasuredPose], bytes]


@dataclass(frozen=True, slots=True)
class PublishRecord:
    """What happened at one sample instant: truth, measurement and the channel's verdict."""

    truth: TruthState
    measured: MeasuredPose
    deliver_at_s: tuple[float, ...]  # simulator times of its deliveries (empty: lost)
    drop_reason: str | None


@dataclass(frozen=True, slots=True)
class Outgoing:
    """A payload whose delivery time has come: hand it to the publisher now."""

    seq: int
    payload: bytes
    deliver_t_s: float


def wire_encoder(
    key: bytes | None, source_id: int, frame: Literal["ned", "wgs84"] = "ned", origin: GeoOrigin | None = None
) -> PoseEncoder:
    """Encode with the core wire format; ``frame="wgs84"`` converts about ``origin``."""
    if frame == "wgs84" and origin is None:
        raise ValueError("frame 'wgs84' needs an origin")

    def encode(m: MeasuredPose) -> bytes:
        pos = m.pos_ned_m if frame == "ned" else ned_to_wgs84(m.pos_ned_m, origin)  # type: ignore[arg-type]
        sample = TargetSample(m.seq, m.t_unix_s, frame, tuple(pos), m.heading_rad, m.vel_ned_m_s, m.cov, source_id)  # type: ignore[arg-type]
        return encode_sample(sample, key)

    return encode


def mavlink_encoder(
    origin: GeoOrigin,
    system_id: int,
    component_id: int,
    message: Literal["follow_target", "global_position_int"] = "follow_target",
    key: bytes | None = None,
) -> PoseEncoder:
    """Encode as one MAVLink 2 frame (WGS84 about ``origin``; time = ms since the simulator started).

    FOLLOW_TARGET carries the heading in ``attitude_q`` and velocity when measured (its
    ``est_capabilities`` say which); GLOBAL_POSITION_INT always carries a velocity (zero when
    not measured) and the heading in ``hdg``. With ``key`` frames are MAVLink 2 signed.
    """
    from rmpf_link.mavlink.target_messages import MavlinkTargetEncoder  # pymavlink only when MAVLink is used

    frames = MavlinkTargetEncoder(system_id, component_id, key)

    def encode(m: MeasuredPose) -> bytes:
        lat, lon, alt = ned_to_wgs84(m.pos_ned_m, origin)
        time_ms = int(round(m.t_sim_s * 1000.0))
        if message == "follow_target":
            pos_var = None if m.cov is None else (m.cov[0], m.cov[4], m.cov[7])
            return frames.follow_target(time_ms, lat, lon, alt, m.heading_rad, m.vel_ned_m_s, pos_var, m.t_unix_s)
        return frames.global_position_int(
            time_ms, lat, lon, alt, -m.pos_ned_m[2], m.heading_rad, m.vel_ned_m_s, m.t_unix_s
        )

    return encode


def encoder_from_config(cfg: TargetSimConfig, mavlink: bool, key: bytes | None) -> PoseEncoder:
    """The encoder a target URI needs: MAVLink frames for ``mavlink+udp`` (signed with ``key``),
    else the wire format (HMAC-tagged with ``key``)."""
    origin = GeoOrigin(cfg.origin_lat_deg, cfg.origin_lon_deg, cfg.origin_alt_m)
    if mavlink:
        return mavlink_encoder(origin, cfg.mavlink_system_id, cfg.mavlink_component_id, cfg.mavlink_message, key)
    return wire_encoder(key, cfg.source_id, cfg.wire_frame, origin)


class TargetSimulator:
    """Samples, measures, encodes and channels the target; call :meth:`advance` with rising times."""

    def __init__(
        self,
        cfg: TargetSimConfig,
        encode: PoseEncoder,
        trajectory: Trajectory | None = None,
        seed: int | None = None,
    ) -> None:
        self.cfg = cfg
        self.trajectory = trajectory if trajectory is not None else trajectory_from_config(cfg)
        seed = cfg.seed if seed is None else seed
        self._encode = encode
        self._rng = np.random.default_rng([seed, 1])  # measurement noise; the channel has its own streams
        self._channel: Channel[tuple[int, bytes]] = Channel(cfg.channel, seed)
        self._queue: DeliveryQueue[tuple[int, bytes]] = DeliveryQueue()
        self._k = 0
        self._sd_pos = math.sqrt(cfg.meas_var_pos_m2)
        self._sd_heading = math.sqrt(cfg.meas_var_heading_rad2)
        self._sd_vel = math.sqrt(cfg.meas_var_vel_m2_s2)
        var_d = cfg.meas_var_pos_m2 if cfg.dimensions == 3 else 0.0
        v = cfg.meas_var_pos_m2
        self._cov = (v, 0.0, 0.0, 0.0, v, 0.0, 0.0, var_d, 0.0, cfg.meas_var_heading_rad2) if cfg.include_covariance else None

    @property
    def counters(self) -> ChannelCounters:
        return self._channel.counters

    @property
    def samples_taken(self) -> int:
        return self._k

    def next_sample_s(self) -> float:
        return self._k / self.cfg.publish_rate_hz

    def next_event_s(self) -> float:
        """Simulator time of the next sample or delivery, whichever is first."""
        due = self._queue.next_due_s()
        return self.next_sample_s() if due is None else min(due, self.next_sample_s())

    def measure(self, seq: int, t_sim_s: float, t_unix_s: float, truth: TruthState) -> MeasuredPose:
        """The noisy measurement of ``truth`` (advances the noise stream)."""
        noise = self._rng.standard_normal(7)
        n, e, d = truth.pos_ned_m
        pos = (n + self._sd_pos * noise[0], e + self._sd_pos * noise[1], d)
        if self.cfg.dimensions == 3:
            pos = (pos[0], pos[1], d + self._sd_pos * noise[2])
        heading = wrap_angle_rad(truth.heading_rad + self._sd_heading * noise[3])
        vel = None
        if self.cfg.include_velocity:
            vn, ve, vd = truth.vel_ned_m_s
            vd = vd + self._sd_vel * noise[6] if self.cfg.dimensions == 3 else vd
            vel = (vn + self._sd_vel * noise[4], ve + self._sd_vel * noise[5], vd)
        return MeasuredPose(seq, t_sim_s, t_unix_s, tuple(float(x) for x in pos), heading, vel, self._cov, truth.yaw_rate_rad_s)  # type: ignore[arg-type]

    def advance(self, t_sim_s: float, t_unix_s: float) -> tuple[list[PublishRecord], list[Outgoing]]:
        """Take every sample due by ``t_sim_s`` and release every delivery due by then.

        ``t_unix_s`` is the UNIX time at ``t_sim_s``; a sample taken at t_k is stamped
        ``t_unix_s - (t_sim_s - t_k)``.
        """
        records: list[PublishRecord] = []
        while self.next_sample_s() <= t_sim_s:
            t_k = self.next_sample_s()
            seq = self._k & U32_MASK
            truth = self.trajectory.at(t_k)
            measured = self.measure(seq, t_k, t_unix_s - (t_sim_s - t_k), truth)
            payload = self._encode(measured)
            if not payload:  # nothing due at this instant (an AIS reporting schedule)
                self._k += 1
                continue
            deliveries, reason = self._channel.offer(t_k, (seq, payload), truth.pos_ned_m)
            self._queue.push(deliveries)
            records.append(PublishRecord(truth, measured, tuple(d.deliver_t_s for d in deliveries), reason))
            self._k += 1
        due = [Outgoing(d.payload[0], d.payload[1], d.deliver_t_s) for d in self._queue.pop_due(t_sim_s)]
        return records, due
