"""``rmpf-sim experiment ais``: the paper scenario with the target reported as AIS, position-only vs velocity-fused.

The scenario of :mod:`sim.worlds.scenario` (Sec. IV-D: the 60 m loiter at 1 m/s, the unicycle in a
0.1 + 0.1 m/s current, RMPF-FOSM-DO, control at 10 Hz, 900 s scored after 300 s against the
true target), with the target's reports made as AIS type 1 sentences by
:class:`sim.ais_publisher.AisEncoder` and read back by the daemon's own decoder
(:class:`rmpf_link.codec.marine.MarineFeed`), so the reports carry AIS's resolution (1/10000
minute, 0.1 kn, 0.1 deg, whole degrees of heading, ROT_AIS) and its time stamp (the UTC second).
Reports at fixed intervals of 2, 6, 10 and 30 s and on the Class A schedule
(:func:`sim.ais_publisher.class_a_interval_s`: 3 1/3 s on this loiter, which turns faster than
5 deg / 30 s), plus ``10s_drift``: the same loiter with the bow 80 deg to starboard of the
course (a vessel set sideways), reports every 10 s.

Stated noise of the reports: position 0.1 m^2 per axis (the paper's), heading 1e-4 rad^2 (the
paper's), SOG 0.05 m/s and COG 1 deg standard deviation (:data:`SOG_SD_M_S`, :data:`COG_SD_RAD`);
ROT from the true rate. Both estimations run the paper's Kalman filter with the daemon's defaults
for an AIS feed (timeout 65 s): ``position`` with ``fuse_reported_velocity`` off (position and
heading only), ``fused`` with it on (also SOG/COG as a ground velocity and ROT). The
measurement-noise draws are the same for both (per seed). ``target_lost_s`` is the time the
estimator reported the target lost.

Runs are spread over worker processes; each run takes ~1 s.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from rmpf_link.analysis.smoothness import mean_figures, series_figures
from rmpf_link.codec.marine import MarineFeed, ReportedSample
from rmpf_link.config import Config, EstimatorConfig
from rmpf_link.config.sim import TargetSimConfig
from rmpf_link.control.factory import make_controller
from rmpf_link.control.params import LawParams
from rmpf_link.estimation import make_estimator
from rmpf_link.estimation.types import TargetMeasurement
from rmpf_link.model import laws
from rmpf_link.model.geodesy import GeoOrigin, wgs84_to_ned
from rmpf_link.model.geometry import rot2, wrap_angle_rad
from rmpf_link.model.paths import Circle
from rmpf_link.model.poses import VehiclePose
from sim.ais_publisher import AisEncoder, class_a_interval_s
from sim.plants import PlanarState, planar_rk4
from sim.worlds.scenario import Scenario, grid
from sim.target import MeasuredPose
from sim.trajectories.base import TruthState
from sim.trajectories.closed_form import ExactLoiter

MMSI = 244_000_001
SOG_SD_M_S = 0.05
COG_SD_RAD = math.radians(1.0)
DRIFT_RAD = math.radians(80.0)  # 10s_drift: the heading 80 deg to starboard of the course
T0_UNIX_S = 1_800_000_000.0  # the run's UNIX start (a whole second: reports are on UTC seconds)
INTERVALS: dict[str, float | None] = {"2s": 2.0, "6s": 6.0, "10s": 10.0, "30s": 30.0, "class_a": None, "10s_drift": 10.0}
ESTIMATIONS = ("position", "fused")
LAW = "fosm_do"


@dataclass(frozen=True)
class Crabbing:
    """A trajectory with its heading turned ``offset_rad`` from its course (position and velocity unchanged)."""

    base: ExactLoiter
    offset_rad: float

    def at(self, t_s: float) -> TruthState:
        s = self.base.at(t_s)
        return TruthState(s.t_s, s.pos_ned_m, wrap_angle_rad(s.heading_rad + self.offset_rad), s.vel_ned_m_s, s.yaw_rate_rad_s)


@dataclass
class AisRun:
    rms_error_m: float
    max_error_m: float
    target_lost_s: float
    reports: int
    mean_interval_s: float
    smoothness: dict[str, float | None]  # rmpf_link/analysis/smoothness.py, of the commands sent, after 120 s


def run(case: str, estimation: str, seed: int, sc: Scenario = Scenario()) -> AisRun:
    """One run of ``case`` (a key of :data:`INTERVALS`) with ``estimation`` ``position`` or ``fused``."""
    rng = np.random.default_rng([seed, 14])
    loiter = ExactLoiter()
    target = Crabbing(loiter, DRIFT_RAD) if case.endswith("drift") else loiter
    path = Circle(20.0)
    params = LawParams.from_config(replace(Config().controller, law=LAW, rho_m_s=sc.rho_m_s))
    ctl = make_controller(params, path)
    est_cfg = replace(EstimatorConfig(), type="paper", fuse_reported_velocity=estimation == "fused")
    est_cfg = replace(est_cfg, timeout_s=est_cfg.timeout_for("ais"))
    est = make_estimator(est_cfg)
    sim_cfg = TargetSimConfig(ais_interval_s=INTERVALS[case], ais_static_period_s=0.0)
    origin = GeoOrigin(sim_cfg.origin_lat_deg, sim_cfg.origin_lon_deg, 0.0)
    encoder = AisEncoder(sim_cfg, MMSI, origin)
    feed = MarineFeed("ais", MMSI)
    inv_tv, inv_tr = 1.0 / sc.tau_speed_s, 1.0 / sc.tau_yaw_rate_s
    dn, de = sc.current_ned_m_s
    x = PlanarState(sc.vehicle_start[0], sc.vehicle_start[1], sc.vehicle_start[2], 0.0, 0.0)
    n_ctrl, sub, h, dt, meas_every, _ = grid(sc)
    sd_pos, sd_psi = math.sqrt(sc.meas_var_pos_m2), math.sqrt(sc.meas_var_heading_rad2)

    err = np.empty(n_ctrl)
    sent = np.full((n_ctrl, 3), np.nan)  # speed, yaw rate, gamma_dot of each tick (NaN: nothing sent)
    lost_ticks = 0
    report_times: list[float] = []
    for k in range(n_ctrl):
        t = k * dt
        if k % meas_every == 0:  # the transponder's 1 s grid; the schedule decides what is sent
            truth = target.at(t)
            noise = rng.standard_normal(5)
            sog = math.hypot(truth.vel_ned_m_s[0], truth.vel_ned_m_s[1]) + SOG_SD_M_S * noise[3]
            cog = math.atan2(truth.vel_ned_m_s[1], truth.vel_ned_m_s[0]) + COG_SD_RAD * noise[4]
            m = MeasuredPose(
                k // meas_every, t, T0_UNIX_S + t,
                (truth.pos_ned_m[0] + sd_pos * noise[0], truth.pos_ned_m[1] + sd_pos * noise[1], 0.0),
                wrap_angle_rad(truth.heading_rad + sd_psi * noise[2]),
                (sog * math.cos(cog), sog * math.sin(cog), 0.0), None, truth.yaw_rate_rad_s,
            )  # fmt: skip
            payload = encoder(m)
            if payload:
                fallback = est.estimate(t).heading_rad
                for s in feed.payload(payload, T0_UNIX_S + t, fallback):
                    if not isinstance(s, ReportedSample):
                        continue  # no static data is sent here: no origin shift
                    pos = wgs84_to_ned(s.pos[0], s.pos[1], s.pos[2], origin)
                    vel = None if s.vel_ned_m_s is None else np.array(s.vel_ned_m_s[:2])
                    est.update(TargetMeasurement(
                        s.t_unix_s - T0_UNIX_S, pos[:2], s.heading_rad, None, vel, s.yaw_rate_rad_s, s.heading_measured,
                    ))  # fmt: skip
                    report_times.append(t)
        est.predict(t)
        e_hat = est.estimate(t)
        pose = VehiclePose(np.array([x[0], x[1]]), rot2(x[2]))
        if e_hat.status == "uninitialised":
            u = np.zeros(2)
            err[k] = math.nan
        else:
            lost_ticks += e_hat.status == "lost"
            out = ctl.step(pose, e_hat.target_state(2), dt if k else 0.0)
            u = out.u_sat
            sent[k] = (float(u[0]), float(u[1]), out.gamma_dot)
            truth = target.at(t)
            p_d = laws.desired_point(np.array(truth.pos_ned_m[:2]), rot2(truth.heading_rad), path.position(out.gamma))
            err[k] = float(np.linalg.norm(laws.nose_point(pose.pos_ned_m, pose.rot, params.epsilon_m) - p_d))
        vc = min(max(float(u[0]), 0.0), 2.5)
        rc = min(max(float(u[1]), -0.6), 0.6)
        n_, e_, psi, v, r = x
        for _ in range(sub):
            n_, e_, psi, v, r = planar_rk4(n_, e_, psi, v, r, vc, rc, dn, de, 0.0, h, inv_tv, inv_tr, 0.0)
        x = PlanarState(n_, e_, math.remainder(psi, 2 * math.pi), v, r)

    window = err[int(round(sc.settle_s * sc.control_hz)) :]
    gaps = np.diff(report_times) if len(report_times) > 1 else np.array([math.nan])
    smooth = series_figures(np.arange(n_ctrl) * dt, sent[:, 1], sent[:, 0], sent[:, 2], params.gamma_dot_d_m_s)
    return AisRun(float(np.sqrt(np.nanmean(window**2))), float(np.nanmax(window)), lost_ticks * dt, len(report_times),
                  float(np.mean(gaps)), smooth)  # fmt: skip


def _job(args: tuple[str, str, int, Scenario]) -> AisRun:
    return run(*args)


def experiment_ais(seeds: int, duration_s: float, workers: int) -> dict[str, Any]:
    """Every case and estimation over seeds 0..N-1: the JSON of ``rmpf-sim experiment ais``."""
    sc = Scenario(duration_s=duration_s)
    combos = [(case, est) for case in INTERVALS for est in ESTIMATIONS]
    jobs = [(case, est, s, sc) for case, est in combos for s in range(seeds)]
    if workers <= 1:
        res = [_job(j) for j in jobs]
    else:
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
            res = list(pool.map(_job, jobs, chunksize=2))
    results: dict[str, dict[str, float]] = {}
    for i, (case, est) in enumerate(combos):
        runs = res[i * seeds : (i + 1) * seeds]
        results[f"{case}/{est}"] = {
            "rms_error_m": float(np.mean([r.rms_error_m for r in runs])),
            "max_error_m": float(np.mean([r.max_error_m for r in runs])),
            "target_lost_s": float(np.max([r.target_lost_s for r in runs])),
            "reports": float(np.mean([r.reports for r in runs])),
            "mean_interval_s": float(np.mean([r.mean_interval_s for r in runs])),
            "smoothness": mean_figures([r.smoothness for r in runs]),
        }
    gains = {
        case: 1.0 - results[f"{case}/fused"]["rms_error_m"] / results[f"{case}/position"]["rms_error_m"]
        for case in INTERVALS
    }
    return {
        "scenario": "ais",
        "seeds": seeds,
        "duration_s": duration_s,
        "settle_s": sc.settle_s,
        "controller": LAW,
        "estimator": "paper",
        "noise": {"pos_var_m2": sc.meas_var_pos_m2, "heading_var_rad2": sc.meas_var_heading_rad2,
                  "sog_sd_m_s": SOG_SD_M_S, "cog_sd_rad": COG_SD_RAD},  # fmt: skip
        "class_a_interval_s": class_a_interval_s(1.0, 1.0 / 60.0),
        "results": results,
        "fusion_gain": gains,
    }


def table(data: dict[str, Any]) -> str:
    """The printed table: RMS per case, position vs fused, and the gain."""
    lines = [f"experiment ais: {LAW}, paper filter, mean over {data['seeds']} seed(s), t >= {data['settle_s']:g} s",
             f"{'case':10s} {'position [m]':>13s} {'fused [m]':>10s} {'gain':>6s} {'lost [s]':>9s}"]  # fmt: skip
    r = data["results"]
    for case in INTERVALS:
        p, f = r[f"{case}/position"], r[f"{case}/fused"]
        lost = max(p["target_lost_s"], f["target_lost_s"])
        lines.append(f"{case:10s} {p['rms_error_m']:13.3f} {f['rms_error_m']:10.3f} {data['fusion_gain'][case]:6.1%} {lost:9.1f}")
    return "\n".join(lines)
