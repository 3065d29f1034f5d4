"""Target intake: every received sample is validated before it can reach the estimator (pure).

A sample passes, in order: the wire codec (structure, values, HMAC when a key is configured),
the source filter, the clock checks (stale: older than ``max_age_s`` on arrival; from the
future beyond ``FUTURE_TOLERANCE_S``), ordering (duplicate: same seq or same source time as
the last accepted; out of order: older than it; both also stop replays), and a plausibility
gate: the distance from the last accepted position may not exceed what the target could have
moved since, ``max_target_speed_m_s * dt + gate_margin_m``. The gate widens with the time since
the last accepted sample, so a target is re-acquired after a long outage. Every rejection is
counted by reason; none raises. Gaps in the sequence numbers of accepted samples are counted as
lost (``lost_seq``) only for a feed that numbers its samples (:attr:`TargetIntake.sequenced`):
the wire format does; MAVLink FOLLOW_TARGET / GLOBAL_POSITION_INT do not (their ``seq`` is the
sender's time in ms, 1000 apart at 1 Hz).

What a target link delivers is a :class:`TargetDatum`: wire bytes, the values of a MAVLink
target message that the link has parsed (and, with a key, checked the signature of), or NMEA
0183 lines (AIS or GPS), which the engine's marine feed (:mod:`rmpf_link.codec.marine`) turns
into samples. A sample's reported velocity (the wire format's, FOLLOW_TARGET's when flagged,
AIS / NMEA SOG and COG), rate of turn and whether its heading was measured go on to the
estimator, which fuses what is present (``estimator.fuse_reported_velocity``).

Times: the sample carries its source time in UNIX seconds; the daemon runs on a monotonic
clock. ``wall_minus_mono_s`` (the daemon's UNIX time minus its monotonic time, read once per
call at the shell) converts one into the other; clocks are assumed synchronised (GPS/NTP) and
what they disagree by shows up as sample age.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rmpf_link.codec.wire import BadTag, DecodeError, TargetSample, decode_sample
from rmpf_link.estimation.types import TargetMeasurement
from rmpf_link.mavlink.target_messages import MavlinkTargetPosition
from rmpf_link.model.geodesy import GeoOrigin, wgs84_to_ned

FUTURE_TOLERANCE_S = 0.5

REJECT_REASONS = (
    "decode_error",
    "bad_tag",
    "unauthenticated",
    "wrong_source",
    "no_origin",
    "stale",
    "future",
    "duplicate",
    "out_of_order",
    "implausible_jump",
)


@dataclass(frozen=True, slots=True)
class TargetDatum:
    """One received target datum: exactly one of ``wire`` (bytes), ``mavlink``, ``nmea`` and ``sample`` is set."""

    arrival_s: float  # local arrival time on the subscriber's clock (time.monotonic by default)
    transport: str  # the URI kind it came over
    wire: bytes | None = None
    mavlink: MavlinkTargetPosition | None = None
    nmea: bytes | None = None  # NMEA 0183 lines (AIS or GPS sentences), decoded by the engine's marine feed
    sample: TargetSample | None = None  # decoded by its link, stamped on the sender's UNIX clock (IMC EstimatedState / RemoteState)
    sender: str = ""  # "HOST:PORT" for UDP kinds, the Zenoh key expression for Zenoh


@dataclass(frozen=True)
class IntakeParams:
    max_age_s: float = 2.0
    max_target_speed_m_s: float = 5.0
    gate_margin_m: float = 10.0
    hmac_key: bytes | None = None
    source_id: int | None = None  # accept only this source (None: the first one seen)


@dataclass(frozen=True)
class Verdict:
    """The outcome of one sample: a measurement for the estimator, or a rejection reason."""

    measurement: TargetMeasurement | None
    reason: str  # "accepted" or one of REJECT_REASONS
    detail: str = ""
    age_s: float = math.nan


@dataclass
class TargetIntake:
    """Validation state across samples (last accepted sample, counters)."""

    params: IntakeParams
    origin: GeoOrigin | None = None  # for WGS84 samples: the autopilot's EKF origin
    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: {r: 0 for r in REJECT_REASONS})
    lost_seq: int = 0  # gaps in the sequence numbers of accepted samples (link loss estimate)
    sequenced: bool = True  # the feed numbers its samples (False: MAVLink target messages, no loss count)
    _source: int | None = None
    _last_t: float = -math.inf
    _last_seq: int | None = None
    _last_ne_m: tuple[float, float] | None = None  # the last accepted position (north, east): the gate's reference

    def shift_reference(self, d_ned_m: np.ndarray) -> None:
        """The feed now measures a point ``d_ned_m`` from the old one (an AIS antenna -> hull centre): gate from there."""
        if self._last_ne_m is not None:
            self._last_ne_m = (self._last_ne_m[0] + float(d_ned_m[0]), self._last_ne_m[1] + float(d_ned_m[1]))

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def _reject(self, reason: str, detail: str, age: float = math.nan) -> Verdict:
        self.rejected[reason] += 1
        return Verdict(None, reason, detail, age)

    def accept_bytes(self, payload: bytes, arrival_mono_s: float, wall_minus_mono_s: float) -> Verdict:
        """Decode and validate a wire-format sample that arrived at ``arrival_mono_s``."""
        try:
            sample = decode_sample(payload, key=self.params.hmac_key)
        except BadTag as exc:
            return self._reject("bad_tag", str(exc))
        except DecodeError as exc:
            return self._reject("decode_error", str(exc))
        return self.accept_sample(sample, arrival_mono_s, wall_minus_mono_s, authenticated=self.params.hmac_key is not None)

    def accept_sample(
        self, sample: TargetSample, arrival_mono_s: float, wall_minus_mono_s: float, authenticated: bool = False
    ) -> Verdict:
        """Validate a decoded sample (or one built from a MAVLink FOLLOW_TARGET by the link)."""
        if self.params.hmac_key is not None and not authenticated:
            return self._reject("unauthenticated", "a target key is configured: only HMAC-tagged samples are accepted")
        wanted = self.params.source_id if self.params.source_id is not None else self._source
        if wanted is not None and sample.source_id != wanted:
            return self._reject("wrong_source", f"source {sample.source_id}, following {wanted}")
        t_mono = sample.t_unix_s - wall_minus_mono_s
        age = arrival_mono_s - t_mono
        if age > self.params.max_age_s:
            return self._reject("stale", f"{age:.2f} s old > {self.params.max_age_s:g} s", age)
        if age < -FUTURE_TOLERANCE_S:
            return self._reject("future", f"{-age:.2f} s in the future (clock skew?)", age)
        if sample.seq == self._last_seq or t_mono == self._last_t:
            return self._reject("duplicate", f"seq {sample.seq}", age)
        if t_mono < self._last_t:
            return self._reject("out_of_order", f"{self._last_t - t_mono:.3f} s older than the last accepted", age)
        if sample.frame == "wgs84":
            if self.origin is None:
                return self._reject("no_origin", "WGS84 sample before the autopilot's EKF origin is known", age)
            pos = wgs84_to_ned(sample.pos[0], sample.pos[1], sample.pos[2], self.origin)
            north, east = float(pos[0]), float(pos[1])
        else:
            pos = np.asarray(sample.pos, dtype=float)
            north, east = float(sample.pos[0]), float(sample.pos[1])
        last = self._last_ne_m
        if last is not None:
            dt = t_mono - self._last_t
            dn, de = north - last[0], east - last[1]
            jump = math.sqrt(dn * dn + de * de)
            allowed = self.params.max_target_speed_m_s * dt + self.params.gate_margin_m
            if jump > allowed:
                return self._reject("implausible_jump", f"moved {jump:.1f} m in {dt:.2f} s (gate {allowed:.1f} m)", age)
        if self.sequenced and self._last_seq is not None and sample.seq > self._last_seq + 1:
            self.lost_seq += sample.seq - self._last_seq - 1
        self._source = sample.source_id
        self._last_t, self._last_seq, self._last_ne_m = t_mono, sample.seq, (north, east)
        self.accepted += 1
        vel = sample.vel_ned_m_s
        meas = TargetMeasurement(
            t_mono, pos, float(sample.heading_rad), sample.seq,
            vel_ne_m_s=None if vel is None else np.array(vel[:2], dtype=float),
            yaw_rate_rad_s=getattr(sample, "yaw_rate_rad_s", None),  # marine feeds (codec.marine.ReportedSample)
            heading_measured=getattr(sample, "heading_measured", True),
        )  # fmt: skip
        return Verdict(meas, "accepted", "", age)
