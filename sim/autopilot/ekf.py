"""The autopilot's navigation filter as a companion sees it, with the GPS on and off (docs/sitl.md, "GPS loss").

Emulated on ArduPilot's EKF3 and its EKF check (Rover 4.7: the failsafe 8.3 s after the GPS was
lost), the same timing for PX4. With ``failsafe_delay_s`` = D (``vehicle_sim.ekf_failsafe_delay_s``),
the GPS lost at t_l:

- the GPS is unhealthy at once (SYS_STATUS);
- the EKF dead-reckons until t_l + D - ``EKF_CHECK_S``: its position leaves the truth as an
  uncorrected accelerometer bias b (``DEAD_RECKONING_BIAS_M_S2``, north) makes it,
  1/2 b tau^2 (velocity b tau, tau the time since the loss), EKF_STATUS_REPORT loses
  POS_HORIZ_ABS and its variances grow;
- then it has no horizontal position (constant-position mode: CONST_POS_MODE, no horizontal
  velocity or position flags, the AHRS unhealthy): ArduPilot sends no LOCAL_POSITION_NED then,
  and refuses the position modes;
- ``EKF_CHECK_S`` of position checks failing while armed (ArduPilot's ekf_check: 10 checks at
  10 Hz) is the failsafe; disarming clears it at once.

The GPS back at t_b: the EKF uses it again ``REACQUIRE_S`` later (the position back on the truth,
the flags healthy), and ``EKF_CHECK_S`` of good checks after that clear the failsafe. Pure: times
are arguments; :meth:`Ekf.step` returns the events for the autopilot to act on and announce.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mav

EKF_CHECK_S = 1.0  # ArduPilot's ekf_check: 10 iterations at 10 Hz to trigger, and as many to clear
REACQUIRE_S = 1.0  # the GPS back -> the EKF fuses it again
DEAD_RECKONING_BIAS_M_S2 = 0.05  # the uncorrected accelerometer bias while dead-reckoning (north)

# EKF_STATUS_REPORT.flags (MAVLink EKF_STATUS_FLAGS)
_ALWAYS = mav.EKF_ATTITUDE | mav.EKF_VELOCITY_VERT | mav.EKF_POS_VERT_ABS  # attitude, and the barometer's height
FLAGS_HEALTHY = (
    _ALWAYS | mav.EKF_VELOCITY_HORIZ | mav.EKF_POS_HORIZ_REL | mav.EKF_POS_HORIZ_ABS | mav.EKF_PRED_POS_HORIZ_REL
    | mav.EKF_PRED_POS_HORIZ_ABS
)  # 831, what a healthy ArduPilot EKF3 reports
FLAGS_DEAD_RECKONING = _ALWAYS | mav.EKF_VELOCITY_HORIZ | mav.EKF_POS_HORIZ_REL | mav.EKF_PRED_POS_HORIZ_REL  # 303
FLAGS_NO_POSITION = _ALWAYS | mav.EKF_CONST_POS_MODE  # 165, also before the first GPS fix
VARIANCE_GOOD = 0.05
VARIANCE_LOST = 1.0

# events of Ekf.step
LOST_POSITION = "lost_position"
FAILSAFE = "failsafe"
USING_GPS = "using_gps"
CLEARED = "cleared"


class Ekf:
    """GPS switch, dead reckoning, constant-position mode and the failsafe check (module doc)."""

    def __init__(self, failsafe_delay_s: float) -> None:
        if failsafe_delay_s < EKF_CHECK_S:
            raise ValueError(f"failsafe_delay_s {failsafe_delay_s:g} < the {EKF_CHECK_S:g} s of the EKF check")
        self.failsafe_delay_s = failsafe_delay_s
        self.gps_enabled = True
        self.dead_reckoning = False
        self.no_position = False  # constant-position mode
        self.failsafe = False
        self._lost_at_s: float | None = None  # GPS off since
        self._back_at_s: float | None = None  # GPS on again since, not yet fused
        self._dr_since_s = 0.0
        self._bad_since_s: float | None = None  # armed, position checks failing since
        self._good_since_s: float | None = None  # in failsafe, position checks passing since

    @property
    def position_ok(self) -> bool:
        """A horizontal position the autopilot (and its position modes) can use."""
        return not self.no_position

    def set_gps(self, enabled: bool, t_s: float) -> None:
        """The GPS switched off or on at ``t_s`` (SIM_GPS1_ENABLE, the lockstep World, PX4's failure injection)."""
        if enabled == self.gps_enabled:
            return
        self.gps_enabled = enabled
        if enabled:
            self._lost_at_s = None
            self._back_at_s = t_s if (self.dead_reckoning or self.no_position) else None
            return
        self._lost_at_s, self._back_at_s = t_s, None
        if not self.no_position and not self.dead_reckoning:
            self.dead_reckoning, self._dr_since_s = True, t_s

    def step(self, t_s: float, armed: bool) -> list[str]:
        """Advance to ``t_s``: the events now (``LOST_POSITION``, ``FAILSAFE``, ``USING_GPS``, ``CLEARED``)."""
        if armed and self._lost_at_s is None and self._back_at_s is None and not (self.no_position or self.failsafe):
            self._bad_since_s = None  # the healthy, armed case of the checks below (every control step): no event
            return []
        events: list[str] = []
        lost = self._lost_at_s
        if lost is not None and not self.no_position and t_s - lost >= self.failsafe_delay_s - EKF_CHECK_S:
            self.no_position, self.dead_reckoning = True, False
            events.append(LOST_POSITION)
        back = self._back_at_s
        if back is not None and t_s - back >= REACQUIRE_S:
            self._back_at_s = None
            self.no_position = self.dead_reckoning = False
            events.append(USING_GPS)
        if not armed:
            self._bad_since_s = self._good_since_s = None
            if self.failsafe:
                self.failsafe = False
                events.append(CLEARED)
        elif not self.position_ok:
            self._good_since_s = None
            if self._bad_since_s is None:
                self._bad_since_s = t_s
            if not self.failsafe and t_s - self._bad_since_s >= EKF_CHECK_S:
                self.failsafe = True
                events.append(FAILSAFE)
        else:
            self._bad_since_s = None
            if self.failsafe:
                if self._good_since_s is None:
                    self._good_since_s = t_s
                if t_s - self._good_since_s >= EKF_CHECK_S:
                    self.failsafe, self._good_since_s = False, None
                    events.append(CLEARED)
        return events

    def flags(self) -> int:
        """EKF_STATUS_REPORT.flags now."""
        if self.no_position:
            return FLAGS_NO_POSITION
        return FLAGS_DEAD_RECKONING if self.dead_reckoning else FLAGS_HEALTHY

    def variance(self, t_s: float) -> float:
        """The velocity and horizontal-position test ratios of EKF_STATUS_REPORT: growing while dead-reckoning."""
        if self.no_position:
            return VARIANCE_LOST
        if not self.dead_reckoning:
            return VARIANCE_GOOD
        span = max(self.failsafe_delay_s - EKF_CHECK_S, 1e-9)
        return min(VARIANCE_LOST, VARIANCE_GOOD + (VARIANCE_LOST - VARIANCE_GOOD) * (t_s - self._dr_since_s) / span)

    def drift(self, t_s: float) -> tuple[float, float]:
        """(north position error m, north velocity error m/s) of the estimate: 0 unless dead-reckoning."""
        if not self.dead_reckoning:
            return 0.0, 0.0
        tau = t_s - self._dr_since_s
        return 0.5 * DEAD_RECKONING_BIAS_M_S2 * tau * tau, DEAD_RECKONING_BIAS_M_S2 * tau
