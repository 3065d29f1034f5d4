"""A tick's flight-log record -> the viewer's messages, as plain data (pure: no I/O, no clock, no SDK).

:func:`tick_messages` maps one record of :mod:`rmpf_link.guidance.record` (a dict; any part may
be missing: no vehicle pose yet, an uninitialised target, no ``mpf`` part outside streaming,
``law_frame`` only in 3D) plus the tick's event lines and STATUSTEXTs to the messages of the
topics below; :mod:`rmpf_link.viewing.sink` turns them into ``foxglove-sdk`` messages. Topics
and schemas (docs/viewing.md):

- ``/vehicle/fix``, ``/target/fix``, ``/desired/fix`` (``foxglove.LocationFix``): WGS84 from the
  EKF origin (:class:`~rmpf_link.viewing.frames.WgsProjector`); the target fix carries the
  estimate's position covariance in ENU; none before the origin is known;
- ``/scene`` (``foxglove.SceneUpdate``, once a second: :class:`Cadence`): the path in the
  ``target`` frame as a line, the vehicle and the target as arrows and p_d as a sphere, each
  locked to its frame, so they move with ``/tf`` at the tick rate;
- ``/tf`` (``foxglove.FrameTransforms``): world -> target, world -> vehicle, world -> p_d (and
  world -> vehicle_law in 3D) every tick, map -> world once a second, :mod:`rmpf_link.viewing.frames`;
- ``/mpf`` (``rmpf_link.MpfTick``, JSON, :data:`MPF_SCHEMA`): one message per tick with an
  ``mpf`` part;
- ``/state`` (``foxglove.Log``): every state change, every other event line (rejection
  reports, steering, auto-engage) and every STATUSTEXT sent;
- ``/team/<index>/fix``: in a team (docs/team.md), this member's vehicle, its spacing error in
  the metadata (and ``team_spacing_error_m`` in ``/mpf``); each member's daemon serves its own.

Log time: :class:`TimeAnchor`, UNIX ns = the run's start in UNIX time plus the tick's monotonic
offset from the run's start.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from rmpf_link.model.paths import Circle, Ellipse, FixedPoint, Helix, Lemniscate, Path, TiltedCircle
from rmpf_link.viewing.frames import (
    FRAME_DESIRED,
    FRAME_LAW,
    FRAME_MAP,
    FRAME_TARGET,
    FRAME_VEHICLE,
    FRAME_WORLD,
    Q_MAP_FROM_WORLD,
    Quat,
    Vec3,
    WgsProjector,
    cov_enu_from_ned_diag,
    quat_yaw,
    quat_zyx,
    vec3,
)

TOPIC_VEHICLE_FIX = "/vehicle/fix"
TOPIC_TARGET_FIX = "/target/fix"
TOPIC_DESIRED_FIX = "/desired/fix"
TOPIC_SCENE = "/scene"
TOPIC_TF = "/tf"
TOPIC_MPF = "/mpf"
TOPIC_STATE = "/state"
TEAM_FIX_TOPIC = "/team/{index}/fix"

MPF_SCHEMA_NAME = "rmpf_link.MpfTick"
_NUM = {"type": ["number", "null"]}
_VEC = {"type": ["array", "null"], "items": {"type": ["number", "null"]}}
MPF_SCHEMA: dict[str, Any] = {
    "title": MPF_SCHEMA_NAME,
    "description": "The MPF law's terms at one tick of the rmpf_link daemon (docs/viewing.md); null: not finite",
    "type": "object",
    "properties": {
        "t_mono_s": {"type": "number", "description": "the tick's time on the daemon's monotonic clock (s)"},
        "state": {"type": "string", "description": "the daemon's state (ENGAGED, TARGET_LOST)"},
        "gamma": {**_NUM, "description": "path variable gamma (m for arc-length paths), eq. (3)"},
        "gamma_dot": {**_NUM, "description": "its rate (m/s), eq. (5)"},
        "g_err": {**_NUM, "description": "the path-progress error (m/s), eq. (5)/(20)"},
        "eta": {**_NUM, "description": "eta, eq. (5)"},
        "e_v": {**_VEC, "description": "the MPF error e_v in the target frame (m), eq. (6)"},
        "e_norm_m": {**_NUM, "description": "||e_v|| (m)"},
        "u_raw": {**_VEC, "description": "the law's command before saturation: [v_f, w] planar, [v_f, w_x, w_y, w_z] 3D, eq. (8)/(17)"},
        "u_sat": {**_VEC, "description": "after saturation (Remark III.3)"},
        "u_act": {**_VEC, "description": "after the envelope, stand-off, actuation and the engage ramp"},
        "u_sent": {**_VEC, "description": "as sent in the setpoint (a rudder's yaw rate scheduled)"},
        "actuation": {"type": ["string", "null"], "description": "the planar actuation rule used"},
        "w_v": {**_VEC, "description": "the FOSM term w_v, eq. (9)/(14)"},
        "d_hat_body": {**_VEC, "description": "the disturbance estimate d-hat (body)"},
        "d_v_hat_ned_m_s": {**_VEC, "description": "d-hat_v, NED (m/s), eq. (15)"},
        "d_w_hat_rad_s": {**_NUM, "description": "d-hat_w (rad/s), eq. (16)"},
        "p_d_ned_m": {**_VEC, "description": "the desired point p_d, NED at the EKF origin (m)"},
        "team_spacing_error_m": {**_NUM, "description": "in a team: this member's spacing error e_i (docs/team.md)"},
    },
    "required": ["t_mono_s", "state"],
}

_MPF_KEYS = frozenset(MPF_SCHEMA["properties"]) - {"t_mono_s", "state", "team_spacing_error_m"}

# foxglove.LogLevel values
LEVEL_DEBUG, LEVEL_INFO, LEVEL_WARNING, LEVEL_ERROR, LEVEL_FATAL = 1, 2, 3, 4, 5
LOG_STATE = "rmpf_link.state"  # a transition: "OLD -> NEW: reason"
LOG_EVENT = "rmpf_link.event"  # any other event line of the flight log
LOG_STATUSTEXT = "rmpf_link.statustext"  # a STATUSTEXT sent to the autopilot
_WARNING_STATES = ("COASTING", "TARGET_LOST", "HOLDING", "DISCONNECTED")
_TARGET_METADATA_KEYS = ("kind", "mmsi", "name", "callsign")  # the feed and, for AIS, the vessel

Rgba = tuple[float, float, float, float]
COLOR_VEHICLE: Rgba = (0.12, 0.47, 0.71, 1.0)
COLOR_TARGET: Rgba = (0.84, 0.15, 0.16, 1.0)
COLOR_DESIRED: Rgba = (0.17, 0.63, 0.17, 1.0)
COLOR_TEAM: Rgba = (0.58, 0.40, 0.74, 1.0)
PATH_SAMPLES = 96
SLOW_PERIOD_S = 1.0  # /scene and the map -> world transform go out this often (their entities follow /tf)
_UNIT_Q: Quat = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class TimeAnchor:
    """The run's start on both clocks: a monotonic time maps to UNIX ns as ``unix_s + (t - mono_s)``."""

    mono_s: float
    unix_s: float

    def ns(self, t_mono_s: float) -> int:
        return round(self.unix_s * 1e9) + round((t_mono_s - self.mono_s) * 1e9)

    def mono_s_of(self, log_time_ns: int) -> float:
        """The inverse (to the ns): the monotonic time of a log time."""
        return self.mono_s + (log_time_ns - round(self.unix_s * 1e9)) * 1e-9


class Fix(NamedTuple):
    topic: str
    log_time_ns: int
    frame_id: str
    lat_deg: float
    lon_deg: float
    alt_m: float
    cov_enu: tuple[float, ...] | None
    color: Rgba
    metadata: tuple[tuple[str, str], ...] = ()


class Transform(NamedTuple):
    parent: str
    child: str
    translation: Vec3
    rotation: Quat


class Transforms(NamedTuple):
    topic: str
    log_time_ns: int
    transforms: tuple[Transform, ...]


class Arrow(NamedTuple):
    """An arrow along +x of ``frame_id`` (frame-locked), ``length_m`` long."""

    id: str
    frame_id: str
    length_m: float
    color: Rgba


class Scene(NamedTuple):
    """The scene's entities, each locked to its frame (so it follows ``/tf`` between updates)."""

    topic: str
    log_time_ns: int
    arrows: tuple[Arrow, ...]
    p_d: bool  # a sphere locked to the p_d frame
    path_points_target: tuple[Vec3, ...] | None  # the path's line in the target frame, if given


class JsonMessage(NamedTuple):
    topic: str
    log_time_ns: int
    data: dict[str, Any]


class LogLine(NamedTuple):
    topic: str
    log_time_ns: int
    level: int
    name: str
    message: str


ViewMessage = Fix | Transforms | Scene | JsonMessage | LogLine


def tick_messages(
    record: Mapping[str, Any],
    anchor: TimeAnchor,
    wgs84: WgsProjector | None,
    events: Sequence[str] = (),
    statustexts: Sequence[tuple[int, str]] = (),
    path_points: tuple[Vec3, ...] | None = None,
    slow: bool = True,
    feed: Mapping[str, Any] | None = None,
    team_index: int | None = None,
) -> list[ViewMessage]:
    """Every message of one tick, all stamped with the tick's log time (UNIX ns).

    ``wgs84`` projects NED about the EKF origin (None: the origin is not known yet, no fixes).

    ``feed`` is the target feed's identity (``{"kind", "mmsi", "name"}``, the engine's
    ``target_feed()``): its known fields go into the target fix's metadata (an AIS vessel's MMSI
    and name), as do the same keys when a record's ``target`` part carries them. ``team_index``
    is this daemon's index in a team (``team.index``, docs/team.md): its vehicle is also
    ``/team/<index>/fix``, with the tick's spacing error in the metadata.

    ``slow`` adds the parts that need not go out every tick (:class:`Cadence`): the ``/scene``
    update (every entity is locked to a frame of ``/tf``, so it moves with it between updates) and
    the constant map -> world transform; ``path_points`` (:func:`path_polyline`) go into that scene.
    """
    t = record.get("t")
    if t is None:
        return []
    ns = anchor.ns(float(t))
    out: list[ViewMessage] = []
    state = str(record.get("state", "?"))
    vehicle = record.get("vehicle") or {}
    target = record.get("target") or {}
    mpf = record.get("mpf")
    v_pos = vec3(vehicle.get("pos_ned_m"))
    t_pos = vec3(target.get("pos_ned_m")) if target.get("status") not in (None, "uninitialised") else None
    p_d = vec3(mpf.get("p_d_ned_m")) if mpf else None

    tfs = [Transform(FRAME_MAP, FRAME_WORLD, (0.0, 0.0, 0.0), Q_MAP_FROM_WORLD)] if slow else []
    if t_pos is not None:
        tfs.append(Transform(FRAME_WORLD, FRAME_TARGET, t_pos, quat_yaw(_finite(target.get("heading_rad")))))
    if v_pos is not None:
        tfs.append(Transform(FRAME_WORLD, FRAME_VEHICLE, v_pos, quat_yaw(_finite(vehicle.get("heading_rad")))))
        law = record.get("law_frame")
        if isinstance(law, Mapping):
            q = quat_zyx(_finite(law.get("roll_rad")), _finite(law.get("pitch_rad")), _finite(law.get("heading_rad")))
            tfs.append(Transform(FRAME_WORLD, FRAME_LAW, v_pos, q))
    if p_d is not None:
        tfs.append(Transform(FRAME_WORLD, FRAME_DESIRED, p_d, _UNIT_Q))
    if tfs:
        out.append(Transforms(TOPIC_TF, ns, tuple(tfs)))

    if wgs84 is not None:
        if v_pos is not None:
            out.append(_fix(TOPIC_VEHICLE_FIX, ns, FRAME_VEHICLE, v_pos, wgs84, None, COLOR_VEHICLE, (("state", state),)))
        if t_pos is not None:
            meta = [("status", str(target.get("status")))]
            known = {**(feed or {}), **{k: target[k] for k in _TARGET_METADATA_KEYS if target.get(k) is not None}}
            meta += [(k, str(known[k])) for k in _TARGET_METADATA_KEYS if known.get(k) is not None]
            cov = cov_enu_from_ned_diag(target.get("cov_diag"))
            out.append(_fix(TOPIC_TARGET_FIX, ns, FRAME_TARGET, t_pos, wgs84, cov, COLOR_TARGET, tuple(meta)))
        if p_d is not None:
            out.append(_fix(TOPIC_DESIRED_FIX, ns, FRAME_DESIRED, p_d, wgs84, None, COLOR_DESIRED))
        team = record.get("team")
        if team_index is not None and v_pos is not None and isinstance(team, Mapping):
            spacing = team.get("spacing_error_m")
            meta = (("spacing_error_m", str(spacing)),) if spacing is not None else (("alone", "true"),)
            out.append(_fix(TEAM_FIX_TOPIC.format(index=team_index), ns, FRAME_VEHICLE, v_pos, wgs84, None, COLOR_TEAM, meta))

    if slow:
        arrows = []
        if v_pos is not None:
            arrows.append(Arrow("vehicle", FRAME_VEHICLE, 3.0, COLOR_VEHICLE))
        if t_pos is not None:
            arrows.append(Arrow("target", FRAME_TARGET, 4.0, COLOR_TARGET))
        out.append(Scene(TOPIC_SCENE, ns, tuple(arrows), p_d is not None, path_points if t_pos is not None else None))

    if mpf:
        out.append(JsonMessage(TOPIC_MPF, ns, mpf_data(record)))
    out.extend(state_lines(record, ns, events, statustexts))
    return out


class Cadence:
    """When the slow parts of :func:`tick_messages` are due: the first tick, then every ``period_s`` (times passed in).

    It also keeps the path's line: computed when due, and kept for a closed path (the same lap
    whatever gamma is).
    """

    def __init__(self, path: Path | None, period_s: float = SLOW_PERIOD_S) -> None:
        self.path = path
        self.period_s = period_s
        self._next_s = -math.inf
        self._points: tuple[Vec3, ...] | None = None

    def due(self, t_s: float) -> bool:
        if t_s < self._next_s:
            return False
        self._next_s = t_s + self.period_s
        return True

    def path_points(self, record: Mapping[str, Any]) -> tuple[Vec3, ...] | None:
        """The path's line for this record's gamma (None without a path)."""
        if self.path is None:
            return None
        if self._points is not None:
            return self._points
        gamma = (record.get("mpf") or {}).get("gamma")
        points = path_polyline(self.path, float(gamma) if gamma is not None else 0.0)
        if path_is_closed(self.path):
            self._points = points
        return points


def mpf_data(record: Mapping[str, Any]) -> dict[str, Any]:
    """The ``/mpf`` message of a record with an ``mpf`` part (:data:`MPF_SCHEMA`)."""
    data: dict[str, Any] = {k: v for k, v in (record.get("mpf") or {}).items() if k in _MPF_KEYS}
    data["t_mono_s"] = record["t"]
    data["state"] = str(record.get("state", "?"))
    team = record.get("team")
    if isinstance(team, Mapping) and team.get("spacing_error_m") is not None:
        data["team_spacing_error_m"] = team["spacing_error_m"]
    return data


def state_lines(
    record: Mapping[str, Any], ns: int, events: Sequence[str], statustexts: Sequence[tuple[int, str]]
) -> list[LogLine]:
    """``/state``: the transition (structured, from the record), the other event lines, the STATUSTEXTs."""
    out = []
    skip = None
    tr = record.get("transition")
    if isinstance(tr, Mapping):
        skip = f"{tr.get('from')} -> {tr.get('to')}: {tr.get('reason')}"
        level = LEVEL_WARNING if tr.get("to") in _WARNING_STATES else LEVEL_INFO
        out.append(LogLine(TOPIC_STATE, ns, level, LOG_STATE, skip))
    for line in events:
        if line != skip:
            out.append(LogLine(TOPIC_STATE, ns, event_level(line), LOG_EVENT, line))
    for severity, text in statustexts:
        out.append(LogLine(TOPIC_STATE, ns, statustext_level(severity), LOG_STATUSTEXT, text))
    return out


def event_level(line: str) -> int:
    """An event line's level: errors, warnings (rejections, refusals, disarms), else info."""
    low = line.lower()
    if low.startswith("error"):
        return LEVEL_ERROR
    if "rejected" in low or low.startswith("warning") or "disarm" in low:
        return LEVEL_WARNING
    return LEVEL_INFO


def statustext_level(severity: int) -> int:
    """MAV_SEVERITY (0 emergency ... 7 debug) -> foxglove.LogLevel."""
    if severity <= 1:
        return LEVEL_FATAL
    if severity <= 3:
        return LEVEL_ERROR
    if severity == 4:
        return LEVEL_WARNING
    return LEVEL_INFO if severity <= 6 else LEVEL_DEBUG


def parse_transition(message: str) -> tuple[str, str] | None:
    """``(old, new)`` of a :data:`LOG_STATE` message ``"OLD -> NEW: reason"``."""
    head = message.split(":", 1)[0]
    if " -> " not in head:
        return None
    old, new = head.split(" -> ", 1)
    return old.strip(), new.strip()


def path_span(path: Path) -> float:
    """The stretch of gamma the scene draws: one lap of a closed path, one turn of a helix, 100 m of a line."""
    if isinstance(path, (Circle, Lemniscate, TiltedCircle)):
        return 2.0 * math.pi * path.radius_m
    if isinstance(path, Ellipse):
        return 2.0 * math.pi * path.semi_major_m
    if isinstance(path, Helix):
        return 2.0 * math.pi * math.hypot(path.radius_m, path.climb_per_turn_m / (2.0 * math.pi))
    if isinstance(path, FixedPoint):
        return 0.0
    return 100.0  # Line, or a path type this module does not know


def path_is_closed(path: Path) -> bool:
    """A closed path's lap centred on any gamma is the same line: :func:`path_polyline` need not be redone."""
    return isinstance(path, (Circle, Ellipse, Lemniscate, TiltedCircle, FixedPoint))


def path_polyline(path: Path, gamma: float, samples: int = PATH_SAMPLES) -> tuple[Vec3, ...]:
    """Points of the path (target frame) over :func:`path_span` centred on ``gamma``."""
    span = path_span(path)
    g0 = gamma - 0.5 * span
    n = 1 if span == 0.0 else samples
    pts = []
    for i in range(n):
        p = vec3(path.position(g0 + span * i / max(1, n - 1)).tolist())
        if p is not None:
            pts.append(p)
    return tuple(pts)


def _fix(
    topic: str, ns: int, frame: str, pos: Vec3, wgs84: WgsProjector, cov: tuple[float, ...] | None, color: Rgba,
    metadata: tuple[tuple[str, str], ...] = (),
) -> Fix:  # fmt: skip
    lat, lon, alt = wgs84(pos)
    return Fix(topic, ns, frame, lat, lon, alt, cov, color, metadata)


def _finite(x: Any) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return 0.0
    return v if math.isfinite(v) else 0.0
