"""Resume after an autopilot failsafe (docs/safety.md, "Resume after an autopilot failsafe"): evidence in, decisions out.

Pure: the engine builds an :class:`Observation` (the vehicle's HEARTBEAT state, whether the daemon
streams and could fly it) and the :class:`Evidence` its MAVLink client recorded (STATUSTEXTs with
severity and arrival time, the last EKF_STATUS_REPORT, SYS_STATUS and CURRENT_MODE) every tick,
and :meth:`FailsafeResume.step` returns a :class:`Decision`: whether to send a mode request to the
guided mode (never an arm), and what to log and tell the operator. Times are the daemon's
monotonic clock, passed in.

The rule, for a vehicle the daemon has flown in the guided mode (it streamed since the vehicle
last entered that mode):

1. The first HEARTBEAT showing the vehicle armed in another mode (received at t_m; the last one
   showing the guided mode at t_g) opens an episode. A disarmed vehicle opens none: the daemon
   never arms.
2. Whose change: if the autopilot sends CURRENT_MODE (PX4 v1.15), the first one received from
   t_g on that reports the new mode decides: ``intended_custom_mode`` the guided mode is the
   autopilot's failsafe (the user's choice is still the guided mode), anything else a pilot's or
   a ground station's choice; none within ``CLASSIFY_WAIT_S`` of t_m: not a failsafe. Otherwise
   (ArduPilot, which does not send it) it is the autopilot's failsafe only if, within
   [t_g - ``EVIDENCE_MARGIN_S``, t_m + ``EVIDENCE_MARGIN_S``], the autopilot sent a failsafe
   STATUSTEXT (:func:`is_failsafe_text`: "EKF failsafe!" or "EKF variance", severity CRITICAL or
   worse) *and* a navigation report said unhealthy (:func:`ekf_flags_healthy` false, or a
   SYS_STATUS GPS or AHRS sensor present but not enabled and healthy); anything else is a pilot's
   or a ground station's change, decided at t_m + ``EVIDENCE_MARGIN_S``.
3. A pilot's change is never undone. A failsafe with resume off is reported, nothing more.
4. While waiting, the episode ends without a request if the vehicle is disarmed, its mode
   changes to another one than the failsafe's, or (CURRENT_MODE) the intended mode stops being
   the guided one: a person has taken the vehicle. It ends quietly if the vehicle is back in the
   guided mode by other hands.
5. Cleared: on ArduPilot, "EKF failsafe cleared" received after the failsafe's text; with
   CURRENT_MODE no text is needed. Then every navigation report the autopilot sends
   (EKF_STATUS_REPORT, SYS_STATUS) must be fresh (``REPORT_STALE_S``) and healthy for
   ``healthy_s`` without a break.
6. Then, once the daemon could fly it (target tracked, pose fresh), a mode request to the guided
   mode, resent every ``retry_s`` until the HEARTBEAT shows it, ``max_attempts`` at most; then
   it gives up. The navigation turning unhealthy again restarts the wait of step 5.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

EVIDENCE_MARGIN_S = 1.0  # a failsafe text / unhealthy report counts this far outside [t_g, t_m]
CLASSIFY_WAIT_S = 3.0  # CURRENT_MODE: how long after t_m its report of the new mode may come
REPORT_STALE_S = 3.0  # a navigation report older than this says nothing (not healthy)
MAX_DECISIONS_KEPT = 100

# MAVLink EKF_STATUS_FLAGS: healthy for guidance = all of these, none of the bad ones
EKF_REQUIRED_FLAGS = 1 | 2 | 4 | 8 | 16 | 32  # attitude, velocity h/v, position rel/abs, vertical abs
EKF_BAD_FLAGS = 128 | 1024  # CONST_POS_MODE, UNINITIALIZED
# MAVLink MAV_SYS_STATUS_SENSOR bits the guidance needs healthy
SENSOR_GPS = 32
SENSOR_AHRS = 0x200000
NAV_SENSORS = (SENSOR_GPS, SENSOR_AHRS)
SEVERITY_CRITICAL = 2  # MAV_SEVERITY: 0 emergency, 1 alert, 2 critical
FAILSAFE_TEXTS = ("ekf failsafe", "ekf variance")  # ArduPilot's ekf_check (Rover, Copter)
CLEARED_TEXT = "ekf failsafe cleared"

Severity = Literal["info", "warning"]


@dataclass(frozen=True)
class StatusText:
    """A STATUSTEXT from the autopilot: arrival time, MAV_SEVERITY, text."""

    t_s: float
    severity: int
    text: str


@dataclass(frozen=True)
class EkfReport:
    """The last EKF_STATUS_REPORT: arrival time and flags."""

    t_s: float
    flags: int


@dataclass(frozen=True)
class SysReport:
    """The last SYS_STATUS: arrival time and the onboard_control_sensors bit fields."""

    t_s: float
    present: int
    enabled: int
    health: int


@dataclass(frozen=True)
class ModeReport:
    """The last CURRENT_MODE: arrival time, custom_mode, and whether intended_custom_mode is the guided mode."""

    t_s: float
    custom_mode: int
    intended_guided: bool


@dataclass(frozen=True)
class Evidence:
    """What the autopilot said (recorded by the MAVLink client); ``texts``: the recent ones, oldest first."""

    texts: tuple[StatusText, ...] = ()
    ekf: EkfReport | None = None
    sys: SysReport | None = None
    mode: ModeReport | None = None


@dataclass(frozen=True)
class Observation:
    """The tick: the last HEARTBEAT (fresh? armed, mode, guided, when it came) and what the daemon does."""

    now_s: float
    heartbeat_fresh: bool
    heartbeat_at_s: float
    armed: bool
    custom_mode: int
    mode_name: str  # the mode in words, for the operator
    guided: bool
    streaming: bool  # the daemon streams setpoints this tick
    can_fly: bool  # the daemon would stream if the vehicle were guided (target tracked, pose fresh)


@dataclass(frozen=True)
class Decision:
    """A tick's answer: send the mode request to the guided mode? what to log and tell (None: nothing)."""

    request_guided: bool = False
    note: str | None = None
    severity: Severity = "info"


NOTHING = Decision()


@dataclass(frozen=True)
class ResumeRules:
    """``safety.resume_*``: on or off, the healthy time before resuming, the mode requests and their period."""

    enabled: bool = False
    healthy_s: float = 10.0
    max_attempts: int = 3
    retry_s: float = 2.0


def is_failsafe_text(t: StatusText) -> bool:
    """An ArduPilot EKF failsafe STATUSTEXT: severity CRITICAL or worse, "EKF failsafe!" or "EKF variance" (not "cleared")."""
    text = t.text.strip().lower()
    return t.severity <= SEVERITY_CRITICAL and text.startswith(FAILSAFE_TEXTS) and not text.startswith(CLEARED_TEXT)


def is_cleared_text(t: StatusText) -> bool:
    """ArduPilot's "EKF failsafe cleared" (severity CRITICAL or worse)."""
    return t.severity <= SEVERITY_CRITICAL and t.text.strip().lower().startswith(CLEARED_TEXT)


def ekf_flags_healthy(flags: int) -> bool:
    """EKF_STATUS_REPORT.flags good for guidance: 1|2|4|8|16|32 all set, 128 (const pos) and 1024 (uninitialised) clear."""
    return flags & EKF_REQUIRED_FLAGS == EKF_REQUIRED_FLAGS and not flags & EKF_BAD_FLAGS


def sys_nav_healthy(r: SysReport) -> bool:
    """SYS_STATUS: every navigation sensor (GPS, AHRS) that is present is enabled and healthy."""
    return all(r.enabled & bit and r.health & bit for bit in NAV_SENSORS if r.present & bit)


def nav_healthy(ev: Evidence, now_s: float) -> bool:
    """Every navigation report the autopilot sends (EKF_STATUS_REPORT, SYS_STATUS) is fresh and healthy; at least one."""
    reports: list[tuple[float, bool]] = []
    if ev.ekf is not None:
        reports.append((ev.ekf.t_s, ekf_flags_healthy(ev.ekf.flags)))
    if ev.sys is not None:
        reports.append((ev.sys.t_s, sys_nav_healthy(ev.sys)))
    return bool(reports) and all(ok and now_s - t <= REPORT_STALE_S for t, ok in reports)


def _unhealthy_report_s(ev: Evidence) -> float | None:
    """The arrival time of the latest navigation report that says unhealthy (None: none does)."""
    times = []
    if ev.ekf is not None and not ekf_flags_healthy(ev.ekf.flags):
        times.append(ev.ekf.t_s)
    if ev.sys is not None and not sys_nav_healthy(ev.sys):
        times.append(ev.sys.t_s)
    return max(times, default=None)


def _latest(t_s: float, seen_s: float | None) -> float:
    return t_s if seen_s is None else max(t_s, seen_s)


@dataclass
class _Episode:
    """One departure from the guided mode, from its HEARTBEAT to its end."""

    left_at_s: float  # t_m
    guided_until_s: float  # t_g
    mode: int  # the mode it left to
    mode_name: str
    phase: Literal["classifying", "waiting", "requesting"] = "classifying"
    failsafe_text_s: float | None = None
    cleared_at_s: float | None = None  # the failsafe reported cleared
    healthy_since_s: float | None = None
    attempts: int = 0
    next_request_s: float = 0.0


@dataclass
class FailsafeResume:
    """The rule of the module doc, one tick at a time; ``counters`` and ``decisions`` go to ``summary.json``."""

    rules: ResumeRules
    counters: dict[str, int] = field(
        default_factory=lambda: {
            "failsafes": 0, "pilot_mode_changes": 0, "mode_requests": 0, "resumes": 0, "abandoned": 0, "gave_up": 0,
        }
    )  # fmt: skip
    decisions: list[dict[str, Any]] = field(default_factory=list)
    _episode: _Episode | None = None
    _was_guided: bool = False
    _guided_hb_s: float = float("-inf")
    _flown: bool = False  # streamed since the vehicle last entered the guided mode
    _mode_reports: bool = False  # the autopilot sends CURRENT_MODE
    _fs_text_s: float | None = None  # latest failsafe text seen
    _cleared_text_s: float | None = None  # latest "cleared" text seen
    _unhealthy_s: float | None = None  # latest unhealthy navigation report seen
    _absorbed: Evidence | None = None  # the evidence last absorbed (absorbing the same again changes nothing)

    def step(self, obs: Observation, ev: Evidence) -> Decision:
        """This tick's decision (module doc)."""
        if ev is not self._absorbed:
            self._absorb(ev)
            self._absorbed = ev
        if not obs.heartbeat_fresh:
            return NOTHING  # nothing known about the vehicle now: wait for its HEARTBEAT
        ep = self._episode
        if ep is None:
            self._watch(obs)
            ep = self._episode
            return NOTHING if ep is None else self._classify(obs, ev, ep)
        if obs.guided:
            self._episode = None
            self._enter_guided(obs)
            if ep.phase == "requesting":
                self.counters["resumes"] += 1
                return self._note(obs, "resumed", f"resumed: back in the guided mode {obs.now_s - ep.left_at_s:.1f} s "
                                  f"after the failsafe took it (mode request {ep.attempts}/{self.rules.max_attempts})")  # fmt: skip
            return NOTHING  # a person (or the autopilot) put it back in the guided mode
        if ep.phase == "classifying":
            return self._classify(obs, ev, ep)
        person = self._taken_by_a_person(obs, ev, ep)
        if person is not None:
            self._episode = None
            self.counters["abandoned"] += 1
            return self._note(obs, "abandoned", f"not resuming: {person}", "warning")
        if not self._cleared(ev, ep) or not nav_healthy(ev, obs.now_s):
            ep.healthy_since_s = None
            if ep.phase == "requesting":
                ep.phase = "waiting"
            return NOTHING
        if ep.healthy_since_s is None:
            ep.healthy_since_s = obs.now_s
        if obs.now_s - ep.healthy_since_s < self.rules.healthy_s or not obs.can_fly:
            return NOTHING
        if ep.phase == "waiting" or obs.now_s >= ep.next_request_s:
            if ep.attempts >= self.rules.max_attempts:
                self._episode = None
                self.counters["gave_up"] += 1
                return self._note(obs, "gave_up", f"not resuming: the vehicle stayed in {obs.mode_name} after "
                                  f"{ep.attempts} mode requests", "warning")  # fmt: skip
            ep.phase, ep.attempts = "requesting", ep.attempts + 1
            ep.next_request_s = obs.now_s + self.rules.retry_s
            self.counters["mode_requests"] += 1
            healthy = obs.now_s - ep.healthy_since_s
            return self._note(obs, "request", f"failsafe cleared, navigation healthy for {healthy:.0f} s: requesting the "
                              f"guided mode ({ep.attempts}/{self.rules.max_attempts})", request=True)  # fmt: skip
        return NOTHING

    def summary(self) -> dict[str, Any]:
        """``summary.json``'s ``failsafe_resume``: on or off, the counters, the decisions (time, kind, text)."""
        return {"enabled": self.rules.enabled, **self.counters, "decisions": list(self.decisions)}

    # ------------------------------------------------------------------ pieces
    def _absorb(self, ev: Evidence) -> None:
        """Latch the latest failsafe text, cleared text and unhealthy report (times only grow)."""
        for t in ev.texts:
            if is_failsafe_text(t):
                self._fs_text_s = _latest(t.t_s, self._fs_text_s)
            elif is_cleared_text(t):
                self._cleared_text_s = _latest(t.t_s, self._cleared_text_s)
        bad = _unhealthy_report_s(ev)
        if bad is not None:
            self._unhealthy_s = _latest(bad, self._unhealthy_s)
        self._mode_reports = self._mode_reports or ev.mode is not None

    def _enter_guided(self, obs: Observation) -> None:
        self._was_guided, self._guided_hb_s = True, obs.heartbeat_at_s
        self._flown = self._flown or obs.streaming

    def _watch(self, obs: Observation) -> None:
        """No episode: follow the guided mode; leaving it armed, having flown it, opens one."""
        if obs.guided:
            if not self._was_guided:
                self._flown = False  # a new guided session
            self._enter_guided(obs)
            return
        left = self._was_guided
        self._was_guided = False
        if left and self._flown and obs.armed:
            self._episode = _Episode(obs.heartbeat_at_s, self._guided_hb_s, obs.custom_mode, obs.mode_name)
        self._flown = False

    def _classify(self, obs: Observation, ev: Evidence, ep: _Episode) -> Decision:
        verdict = self._verdict(obs, ev, ep)
        if verdict is None:
            return NOTHING
        failsafe, why = verdict
        if not failsafe:
            self._episode = None
            self.counters["pilot_mode_changes"] += 1
            if not self.rules.enabled:
                return NOTHING
            return self._note(obs, "pilot", f"{ep.mode_name} selected by a pilot or ground station ({why}): not resuming")
        self.counters["failsafes"] += 1
        if not self.rules.enabled:
            self._episode = None
            return self._note(obs, "failsafe", f"autopilot failsafe to {ep.mode_name} ({why}): not resuming "
                              "(safety.resume_after_failsafe is off)", "warning")  # fmt: skip
        ep.phase, ep.failsafe_text_s = "waiting", self._fs_text_s
        return self._note(obs, "failsafe", f"autopilot failsafe to {ep.mode_name} ({why}): resuming when it has cleared",
                          "warning")  # fmt: skip

    def _verdict(self, obs: Observation, ev: Evidence, ep: _Episode) -> tuple[bool, str] | None:
        """(failsafe?, the evidence in words), or None while undecided (rule 2)."""
        if self._mode_reports:
            m = ev.mode
            if m is not None and m.t_s >= ep.guided_until_s and m.custom_mode == ep.mode:
                if m.intended_guided:
                    return True, "CURRENT_MODE: the guided mode is still the intended one"
                return False, "CURRENT_MODE: another mode is intended"
            if obs.now_s - ep.left_at_s > CLASSIFY_WAIT_S:
                return False, f"no CURRENT_MODE reporting it within {CLASSIFY_WAIT_S:g} s"
            return None
        lo, hi = ep.guided_until_s - EVIDENCE_MARGIN_S, ep.left_at_s + EVIDENCE_MARGIN_S
        text = self._fs_text_s is not None and lo <= self._fs_text_s <= hi
        health = self._unhealthy_s is not None and lo <= self._unhealthy_s <= hi
        if text and health:
            return True, "EKF failsafe STATUSTEXT and navigation unhealthy"
        if obs.now_s <= hi:
            return None
        missing = "no failsafe STATUSTEXT" if not text else "navigation reported healthy"
        return False, missing

    def _taken_by_a_person(self, obs: Observation, ev: Evidence, ep: _Episode) -> str | None:
        """Why the episode ended by a person's hand (rule 4), or None."""
        if not obs.armed:
            return "the vehicle was disarmed"
        if obs.custom_mode != ep.mode:
            return f"the mode changed to {obs.mode_name} during the failsafe (a pilot or ground station)"
        m = ev.mode
        if m is not None and m.t_s > ep.left_at_s and m.custom_mode == obs.custom_mode and not m.intended_guided:
            return "CURRENT_MODE: another mode is intended now"
        return None

    def _cleared(self, ev: Evidence, ep: _Episode) -> bool:
        """Rule 5's first half: the failsafe reported cleared (ArduPilot's text after the failsafe's; CURRENT_MODE: always)."""
        if self._mode_reports:
            return True
        if ep.cleared_at_s is None:
            after = ep.failsafe_text_s if ep.failsafe_text_s is not None else ep.left_at_s
            if self._cleared_text_s is not None and self._cleared_text_s > after:
                ep.cleared_at_s = self._cleared_text_s
        return ep.cleared_at_s is not None

    def _note(self, obs: Observation, kind: str, text: str, severity: Severity = "info", request: bool = False) -> Decision:
        self.decisions.append({"t_s": round(obs.now_s, 3), "decision": kind, "text": text})
        del self.decisions[:-MAX_DECISIONS_KEPT]
        return Decision(request, text, severity)
