"""Target-link faults in closed loop (daemon + SITL boat + target, in-process, simulated clock, seeded).

Each case asserts what the daemon did (state, streaming), what the user sees (the transition log
line, the STATUSTEXT the ground station gets, the rejection report), the counters, and the
recovery time. The measured times are reported in docs/robustness.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.config import Config, config_from_dict
from rmpf_link.guidance.engine import DaemonEngine
from rmpf_link.guidance.intake import Verdict
from sim.worlds.lockstep import World
from sim.trajectories.base import Trajectory, TruthState

# the SITL boat starting ~10 m off the path, with the boat's minimum speed (config/boat.yaml)
BOAT = {
    "vehicle_sim": {"initial_pos_ned_m": [90.0, 0.0], "initial_heading_rad": -1.57},
    "controller": {"limits": {"speed_min_m_s": 0.3}},
}
WARNING = mav.MAV_SEVERITY_WARNING
COAST_TEXT = "RMPF COASTING: no target fix for 10 s: following its prediction"
LOST_TEXT = "RMPF TARGET_LOST: target timed out: holding it at its last received pose"
TRACK_ERR_M = 3.0  # "back on the path": the nominal run stays within ~1.5 m rms, 4.4 m peak


def config(**sections: dict[str, Any]) -> Config:
    """The boat scenario with sections overridden (one level deep: a section's keys replace)."""
    data = {k: dict(v) for k, v in BOAT.items()}
    for k, v in sections.items():
        data.setdefault(k, {}).update(v)
    return config_from_dict(data)


class RecordingEngine(DaemonEngine):
    """The daemon engine, keeping every target verdict with its arrival time (and the payload)."""

    def __init__(self, cfg: Config, hmac_key: bytes | None = None) -> None:
        super().__init__(cfg, hmac_key=hmac_key, auto_engage=True)
        self.verdicts: list[tuple[float, Verdict]] = []
        self.payloads: list[tuple[bytes, Verdict]] = []

    def on_target_bytes(self, payload: bytes, now_s: float, wall_minus_mono_s: float) -> Verdict:
        v = super().on_target_bytes(payload, now_s, wall_minus_mono_s)
        self.verdicts.append((now_s, v))
        self.payloads.append((payload, v))
        return v


def world(cfg: Config, hmac_key: bytes | None = None, signing_key: bytes | None = None) -> World:
    w = World(cfg, target_key=hmac_key, record=True, engine_factory=lambda c: RecordingEngine(c, hmac_key),
              signing_key=signing_key)
    return w


@dataclass
class Row:
    t_s: float
    state: str
    err_m: float  # true MPF error (against the true target)


def run_ticks(w: World, t_end_s: float) -> list[Row]:
    """Step to ``t_end_s`` recording state and true error at every daemon tick."""
    rows = []
    n = len(w.log.ticks)
    while w.t_s < t_end_s - 1e-9:
        w.step()
        if len(w.log.ticks) != n:
            n = len(w.log.ticks)
            rows.append(Row(w.t_s, w.state, w.true_mpf_error_m()))
    return rows


def events(w: World, t_from_s: float = 0.0) -> list[tuple[float, str]]:
    return [(t, line) for t, line in w.log.events if t >= t_from_s]


def transitions(w: World, t_from_s: float = 0.0) -> list[tuple[float, str]]:
    return [(t, line) for t, line in events(w, t_from_s) if " -> " in line]


def sent_texts(w: World, t_from_s: float = 0.0) -> list[tuple[float, int, str]]:
    return [x for x in w.log.sent_statustexts if x[0] >= t_from_s]


def first_time(rows: list[Row], pred, after_s: float = -math.inf) -> float:
    return next(r.t_s for r in rows if r.t_s >= after_s and pred(r))


def accepted_seqs(w: World) -> list[int]:
    return [v.measurement.seq for _, v in w.engine.verdicts if v.measurement is not None]


def assert_setpoints_within_limits(w: World) -> None:
    lim = w.cfg.controller.limits
    for rec in w.log.ticks:
        u = (rec.get("mpf") or {}).get("u_sent")
        if u is not None:
            assert all(math.isfinite(x) for x in u)
            assert lim.speed_min_m_s - 1e-9 <= u[0] <= lim.speed_max_m_s + 1e-9
            assert abs(u[1]) <= lim.yaw_rate_max_rad_s + 1e-9


def rms(xs: list[float]) -> float:
    return float(np.sqrt(np.mean(np.square(xs))))


# ----------------------------------------------------------------------------- loss


@pytest.mark.parametrize(
    "channel, max_rms_m",
    [
        ({"loss_rate": 0.0}, 3.0),
        ({"loss_rate": 0.5}, 3.0),
        ({"loss_rate": 0.9}, None),  # mean gap 10 s = the estimator timeout: coasting episodes
        ({"loss_model": "gilbert_elliott", "loss_rate": 0.5, "mean_burst_length": 8.0}, None),
    ],
    ids=["loss0", "loss50", "loss90", "bursts50x8"],
)
def test_random_and_bursty_loss_is_counted_and_coasted_through(channel, max_rms_m):
    w = world(config(target_sim={"seed": 3, "channel": channel}))
    rows = run_ticks(w, 200.0)
    g, ch = w.engine.guidance, w.target.counters
    # counted: every delivered sample accepted, every gap in the sequence numbers counted as lost
    seqs = accepted_seqs(w)
    assert g.intake.accepted == ch.delivered == len(seqs)
    assert g.intake.lost_seq == sum(b - a - 1 for a, b in zip(seqs, seqs[1:]))
    assert g.intake.lost_seq == ch.lost - seqs[0] - (ch.offered - 1 - seqs[-1])  # minus leading/trailing losses
    assert g.intake.rejected_total == 0
    # it never stops streaming once engaged: a gap past the timeout is coasted through on the prediction, or, where
    # the prediction is not trusted (the first seconds after a lone sample: std > 3 m), flown on the fallback
    t_eng = first_time(rows, lambda r: r.state == "ENGAGED")
    assert {r.state for r in rows if r.t_s > t_eng} <= {"ENGAGED", "COASTING", "TARGET_LOST"}
    assert w.vehicle.autopilot.counters["guided_timeouts"] == 0
    # each timeout is logged and sent, and ends on the tick of the first sample after it
    coasts = [(t, x) for t, x in transitions(w) if x.startswith("ENGAGED -> COASTING: no target fix for 10 s")]
    lost = [(t, x) for t, x in transitions(w) if x == "ENGAGED -> TARGET_LOST: target timed out: holding it at its last received pose"]
    back = [(t, x) for t, x in transitions(w) if x.endswith("-> ENGAGED: target re-acquired")]
    assert len(coasts) + len(lost) == g.estimator.counters["timeouts"] and len(back) >= len(coasts) + len(lost) - 1
    assert len(coasts) == g.coasting.coasts and g.coasting.held == 0
    warned = [x for _, sev, x in sent_texts(w) if sev == WARNING and (x.startswith(COAST_TEXT) or x == LOST_TEXT)]
    assert len(warned) == len(coasts) + len(lost)
    assert g.estimator.counters["reacquired"] == len(lost)  # every fix ending a coast agreed with the prediction
    arrivals = [t for t, v in w.engine.verdicts if v.measurement is not None]
    for t_back, _ in back:
        assert min(abs(t_back - a) for a in arrivals) <= 0.1 + 1e-9
    if max_rms_m is not None:
        assert rms([r.err_m for r in rows if r.t_s >= 60.0]) < max_rms_m and not lost
    else:
        assert coasts  # the seeded runs do see gaps longer than the 10 s timeout
    print(f"{channel}: {len(coasts)} coasts ({g.coasting.time_s:.1f} s), {len(lost)} held, lost_seq {g.intake.lost_seq}, "
          f"rms true error after 60 s {rms([r.err_m for r in rows if r.t_s >= 60.0]):.2f} m")
    assert_setpoints_within_limits(w)


# ----------------------------------------------------------------------------- outages


@pytest.mark.parametrize("outage_s", [30.0, 90.0, 600.0])
def test_outage_coast_then_fallback_then_holding_then_recovery(outage_s):
    """The defaults: COASTING 10 s after the last sample (the timeout), TARGET_LOST when the coast rule stops trusting
    the prediction (50 s more at most), HOLDING hold_timeout_s (60 s) after that; back on the first sample."""
    start = 40.0
    w = world(config(target_sim={"channel": {"outages_s": [[start, outage_s]]}}))
    rows = run_ticks(w, start + outage_s + 60.0)
    g, ap = w.engine.guidance, w.vehicle.autopilot
    last_before = max(t for t, v in w.engine.verdicts if t < start + outage_s)
    # the estimator's timeout (10 s after the last sample) -> COASTING, on the next tick
    t_coast = first_time(rows, lambda r: r.state == "COASTING")
    assert 10.0 <= t_coast - last_before <= 10.0 + 0.1 + 1e-9
    coast_line = next(x for t, x in transitions(w) if t == t_coast)
    assert coast_line.startswith("ENGAGED -> COASTING: no target fix for 10 s: following its prediction (position std ")
    assert any(t == t_coast and sev == WARNING and x.startswith(COAST_TEXT) for t, sev, x in sent_texts(w))
    lost = [r for r in rows if r.state == "TARGET_LOST"]
    hold = [r for r in rows if r.state == "HOLDING"]
    coast_limit_s = w.cfg.estimator.coast_for("rmpf")
    if outage_s <= 10.0 + coast_limit_s:
        assert not lost and not hold and ap.counters["guided_timeouts"] == 0  # coasted through
        assert g.estimator.counters["reacquired"] == 0
    else:
        # the coast ends within 50 s (the coast time, or sooner if the prediction's std passes 3 m): the fallback
        t_lost = lost[0].t_s
        assert t_lost - t_coast <= coast_limit_s + 0.1 + 1e-9
        lost_line = next(x for t, x in transitions(w) if t == t_lost)
        assert lost_line.startswith("COASTING -> TARGET_LOST: coasted ") and lost_line.endswith(
            "holding the target at its last received pose"
        )
        assert g.coasting.held == 1 and g.estimator.counters["reacquired"] == 1
        if outage_s - (t_lost - last_before) < w.cfg.safety.hold_timeout_s:
            assert not hold and ap.counters["guided_timeouts"] == 0  # streaming the fallback all along
        else:
            # hold_timeout_s (60 s) later: HOLDING, streaming stops, the autopilot's GUID_TIMEOUT holds station
            t_hold = hold[0].t_s
            assert t_hold - t_lost == pytest.approx(w.cfg.safety.hold_timeout_s, abs=0.11)
            assert (t_hold, WARNING, "RMPF HOLDING: target lost for 60 s more than the estimator timeout") in sent_texts(w)
            assert ap.counters["guided_timeouts"] == 1
            t_text = next(t for t, x in w.log.statustexts if x == "target not received last 3secs, stopping")
            last_setpoint = t_hold - 1.0 / w.cfg.daemon.rate_hz  # the tick before HOLDING
            assert 3.0 < t_text - last_setpoint <= 3.0 + 0.03
            # while holding the boat keeps station near where it stopped (current 0.14 m/s)
            held = [p for t, p, _ in w.log.truth if t_hold + 15.0 <= t <= start + outage_s]
            drift = max(math.dist(p[:2], held[0][:2]) for p in held)
            assert drift < 2.0 * w.cfg.vehicle_sim.loiter_radius_m + 1.0
    # recovery: ENGAGED on the tick of the first sample after the outage, then back on the path
    t_first = min(t for t, v in w.engine.verdicts if t >= start + outage_s)
    t_back = first_time(rows, lambda r: r.state == "ENGAGED", after_s=start + outage_s)
    assert t_back - t_first <= 0.1 + 1e-9
    assert transitions(w, t_back)[0][1].endswith("-> ENGAGED: target re-acquired")
    t_ok = first_time(rows, lambda r: r.err_m < TRACK_ERR_M, after_s=t_back)
    assert t_ok - t_back < 60.0
    print(f"outage {outage_s:g} s: coasted {g.coasting.longest_s:.1f} s (std up to {g.coasting.max_pos_std_m:.2f} m), "
          f"re-acquired {t_back - t_first:.2f} s after the first sample, error < {TRACK_ERR_M} m after {t_ok - t_back:.1f} s, "
          f"max true error during the outage {max(r.err_m for r in rows if start <= r.t_s <= start + outage_s):.1f} m")
    assert g.estimator.counters["timeouts"] == 1
    assert g.intake.lost_seq == int(outage_s)  # 1 Hz samples
    assert_setpoints_within_limits(w)


# ----------------------------------------------------------------------------- delay, reordering, duplicates


@pytest.mark.parametrize("delay_s", [0.5, 1.9])
def test_delay_below_max_age_is_compensated(delay_s):
    w = world(config(target_sim={"channel": {"delay_s": delay_s}}))
    rows = run_ticks(w, 120.0)
    g = w.engine.guidance
    assert g.intake.rejected_total == 0
    assert all(v.age_s == pytest.approx(delay_s, abs=0.011) for _, v in w.engine.verdicts)
    assert g.estimator.counters["fused_late"] >= g.intake.accepted - 1  # fused at their source time
    e = rms([r.err_m for r in rows if r.t_s >= 60.0])
    print(f"delay {delay_s:g} s: rms true error {e:.2f} m")
    assert e < 2.0
    assert_setpoints_within_limits(w)


def test_jitter_tail_beyond_max_age_is_rejected_as_stale_and_reported():
    w = world(config(target_sim={"channel": {"delay_s": 1.0, "jitter_s": 0.5}}))
    rows = run_ticks(w, 100.0)
    g = w.engine.guidance
    stale = [v for _, v in w.engine.verdicts if v.reason == "stale"]
    assert stale and all(v.age_s > w.engine.guidance.cfg.target_link.max_age_s for v in stale)
    assert all(v.age_s <= w.engine.guidance.cfg.target_link.max_age_s for _, v in w.engine.verdicts if v.reason == "accepted")
    assert g.intake.rejected["stale"] == len(stale) == g.intake.rejected_total
    reports = [(t, x) for t, _, x in sent_texts(w) if x.startswith("RMPF target rejected: stale ")]
    reported = sum(int(x.rsplit(" ", 1)[1]) for _, x in reports)
    assert reported == sum(1 for t, v in w.engine.verdicts if v.reason == "stale" and t <= reports[-1][0])
    assert any(line.startswith("target samples rejected: stale") and "s old > 2 s" in line for _, line in events(w))
    assert {r.state for r in rows if r.t_s > 10.0} == {"ENGAGED"}


def test_delay_beyond_max_age_never_engages_and_says_why():
    w = world(config(target_sim={"channel": {"delay_s": 2.5}}))
    w.run_until(60.0)
    g = w.engine.guidance
    assert g.intake.accepted == 0 and g.intake.rejected["stale"] == g.intake.rejected_total > 50
    assert w.state == "STANDBY" and w.engine.engage_requests_sent == 0 and not w.vehicle.truth().armed
    reports = [(t, x) for t, _, x in sent_texts(w) if x.startswith("RMPF target rejected:")]
    assert reports[0][0] == pytest.approx(2.5, abs=0.11)  # the first rejection is reported at once
    assert all(b - a >= 10.0 - 1e-9 for (a, _), (b, _) in zip(reports, reports[1:]))  # then every 10 s at most
    assert any("(last: stale: 2.50 s old > 2 s)" in line for _, line in events(w))


def test_reordered_samples_are_rejected_as_out_of_order():
    w = world(config(target_sim={"channel": {"reorder_prob": 0.3, "reorder_delay_s": 1.5}}))
    rows = run_ticks(w, 120.0)
    g, ch = w.engine.guidance, w.target.counters
    seqs = accepted_seqs(w)
    assert seqs == sorted(seqs)  # the estimator only ever sees time order
    ooo = g.intake.rejected["out_of_order"]
    assert 0 < ooo <= ch.held_back and g.intake.accepted + ooo == len(w.engine.verdicts)
    assert g.intake.rejected_total == ooo
    # a held-back sample is out of order exactly when the next one overtook it
    assert g.intake.lost_seq == ooo
    assert rms([r.err_m for r in rows if r.t_s >= 60.0]) < 2.0


def test_duplicates_are_rejected_and_counted_exactly():
    w = world(config(target_sim={"channel": {"duplicate_prob": 0.3}}))
    w.run_until(120.0)
    g, ch = w.engine.guidance, w.target.counters
    assert ch.duplicated > 20
    assert g.intake.rejected["duplicate"] == ch.duplicated == g.intake.rejected_total
    assert g.intake.accepted == ch.offered and g.intake.lost_seq == 0
    assert w.state == "ENGAGED"


# ----------------------------------------------------------------------------- clock skew


@pytest.mark.parametrize("skew_s", [0.3, -1.5])
def test_clock_skew_within_tolerance_is_absorbed_as_age(skew_s):
    """The target's clock is ahead (within the 0.5 s future tolerance) or behind (within max_age_s)."""
    w = world(config())
    w.target_clock_skew_s = skew_s
    rows = run_ticks(w, 120.0)
    g = w.engine.guidance
    assert g.intake.rejected_total == 0 and g.intake.accepted >= 118
    assert all(v.age_s == pytest.approx(-skew_s, abs=0.011) for _, v in w.engine.verdicts)
    # a target clock behind by 1.5 s reads as 1.5 s of latency: the estimate leads by ~1.5 m at 1 m/s
    e = rms([r.err_m for r in rows if r.t_s >= 60.0])
    print(f"clock skew {skew_s:+g} s: rms true error {e:.2f} m")
    assert e < 1.0 + abs(min(skew_s, 0.0)) * 1.2


@pytest.mark.parametrize("skew_s, reason, detail", [(1.0, "future", "1.00 s in the future (clock skew?)"),
                                                    (-3.0, "stale", "3.00 s old > 2 s")])
def test_clock_skew_beyond_tolerance_rejects_everything_and_says_why(skew_s, reason, detail):
    w = world(config())
    w.target_clock_skew_s = skew_s
    w.run_until(40.0)
    g = w.engine.guidance
    assert g.intake.accepted == 0 and g.intake.rejected[reason] == g.intake.rejected_total == 41
    assert w.state == "STANDBY" and not w.vehicle.truth().armed and w.setpoints_received == 0
    lines = [x for _, x in events(w) if x.startswith("target samples rejected: ")]
    assert lines[0].startswith(f"target samples rejected: {reason} 1 (last: {reason}: ")
    assert lines[1] == f"target samples rejected: {reason} 10 (last: {reason}: {detail})"
    assert (WARNING, f"RMPF target rejected: {reason} 10") in [(s, x) for _, s, x in sent_texts(w)]


# ----------------------------------------------------------------------------- implausible targets


class Shifted:
    """A trajectory displaced by ``offset_m`` during [t_from_s, t_to_s) (a teleport or a glitch)."""

    def __init__(self, inner: Trajectory, offset_m: tuple[float, float], t_from_s: float, t_to_s: float = math.inf):
        self.inner, self.offset_m, self.t_from_s, self.t_to_s = inner, offset_m, t_from_s, t_to_s

    def at(self, t_s: float) -> TruthState:
        s = self.inner.at(t_s)
        if self.t_from_s <= t_s < self.t_to_s:
            n, e, d = s.pos_ned_m
            s = replace(s, pos_ned_m=(n + self.offset_m[0], e + self.offset_m[1], d))
        return s


def test_teleporting_target_is_gated_until_it_could_have_got_there():
    jump_m, t_jump = 100.0, 60.0
    w = world(config())
    w.target.trajectory = Shifted(w.target.trajectory, (0.0, jump_m), t_jump)
    rows = run_ticks(w, 180.0)
    tl = w.cfg.target_link
    jumps = [(t, v) for t, v in w.engine.verdicts if v.reason == "implausible_jump"]
    assert jumps[0][0] == pytest.approx(t_jump, abs=0.011)
    t_last_ok = max(t for t, v in w.engine.verdicts if v.measurement is not None and t < t_jump)
    t_again = min(t for t, v in w.engine.verdicts if v.measurement is not None and t > t_jump)
    # the gate max_target_speed * dt + margin first covers the ~100 m jump at dt = (100 - 10) / 5 = 18 s
    gate_s = (jump_m - tl.gate_margin_m) / tl.max_target_speed_m_s
    assert gate_s - 2.0 <= t_again - t_last_ok <= gate_s + 2.0
    assert len(jumps) == round(t_again - t_jump)
    moved = float(jumps[0][1].detail.split()[1])  # "moved 199.5 m in 1.00 s (gate 15.0 m)"
    assert moved == pytest.approx(jump_m, abs=2.0) and jumps[0][1].detail.endswith("in 1.00 s (gate 15.0 m)")
    assert any(x.startswith("RMPF target rejected: implausible_jump") for _, _, x in sent_texts(w))
    # meanwhile: coasting on the prediction from the timeout, then re-acquired where the target now is (the fix
    # disagrees with the prediction: the filter restarts there) and followed to its new place
    t_coast = first_time(rows, lambda r: r.state == "COASTING")
    assert t_coast == pytest.approx(t_last_ok + 10.0, abs=0.11)
    t_back = first_time(rows, lambda r: r.state == "ENGAGED", after_s=t_coast)
    assert t_back == pytest.approx(t_again, abs=0.11)
    assert w.engine.guidance.estimator.counters["reacquired"] == 1
    t_ok = first_time(rows, lambda r: r.err_m < TRACK_ERR_M, after_s=t_back)
    print(f"teleport {jump_m:g} m: re-acquired after {t_again - t_jump:.0f} s, on the path {t_ok - t_back:.0f} s later")
    assert t_ok - t_back < 120.0


def test_single_sample_glitch_is_dropped_without_disturbing_the_estimate():
    w = world(config())
    true_traj = w.target.trajectory
    w.target.trajectory = Shifted(true_traj, (80.0, 0.0), 60.0, 60.5)  # one sample 80 m off
    w.run_until(61.5)
    g = w.engine.guidance
    assert g.intake.rejected["implausible_jump"] == 1 == g.intake.rejected_total
    est = g.estimator.estimate(w.t_s)
    assert math.dist(est.pos_ned_m[:2], true_traj.at(w.t_s).pos_ned_m[:2]) < 1.5
    assert not transitions(w, 59.0) and w.state == "ENGAGED"


def test_target_faster_than_the_vehicle_hits_the_envelope_and_holds():
    w = world(config(target_sim={"trajectory": "straight", "speed_m_s": 4.0}, safety={"max_range_from_target_m": 150.0}))
    rows = run_ticks(w, 160.0)
    t_hold = first_time(rows, lambda r: r.state == "HOLDING")
    reason = next(x for t, x in transitions(w) if t == t_hold)
    assert reason.startswith("ENGAGED -> HOLDING: safety envelope: range from target ")
    assert any(x.startswith("RMPF HOLDING: safety envelope: range from target") for _, _, x in sent_texts(w))
    assert {r.state for r in rows if r.t_s >= t_hold} == {"HOLDING"}
    n = w.setpoints_received
    w.run_until(w.t_s + 10.0)
    assert w.setpoints_received == n and w.vehicle.autopilot.counters["guided_timeouts"] == 1


def test_target_faster_than_the_plausibility_gate_is_never_followed():
    w = world(config(target_sim={"trajectory": "straight", "speed_m_s": 20.0}))  # > max_target_speed 5 m/s
    rows = run_ticks(w, 90.0)
    g = w.engine.guidance
    assert g.intake.accepted == 1 and g.intake.rejected["implausible_jump"] == g.intake.rejected_total == 90
    assert [x for _, x in transitions(w)][-2:] == [
        "ENGAGED -> TARGET_LOST: target timed out: holding it at its last received pose",
        "TARGET_LOST -> HOLDING: target lost for 60 s more than the estimator timeout",
    ]
    assert rows[-1].state == "HOLDING"
