"""The paper's scenario (Sec. IV-D) run in lockstep, in-process: pure simulation, no I/O.

Target exactly on a 60 m counter-clockwise loiter at 1 m/s, its pose measured at 1 Hz with
noise (0.1 m^2, 1e-4 rad^2); the vehicle a unicycle with first-order inner loops (tau_v 1 s,
tau_r 0.5 s), limits v_f in [0, 2.5] m/s, |w| <= 0.6 rad/s, in a current of 0.1 m/s north +
0.1 m/s east, starting at rest at (100, -30) heading north; control at 10 Hz, plant RK4 at
100 Hz. The MPF error is scored against the *true* target: ||p_bar_v - p_d|| with p_d from
the true pose and the controller's gamma.

``Scenario(plant="lauv")`` flies the same scenario with the LSTS Light AUV of DUNE's simulation
(:data:`sim.plants.LAUV`: top speed 1.8 m/s, no reverse, 30 deg/s heading rate, no turning
without way on) and the controller's limits set to it (0..1.7 m/s, as the authors' DUNE task,
and 30 deg/s), with gamma_dot_d lowered to 0.5 m/s: the paper's path point moves at up to
~2.3 m/s over ground, more than the LAUV has (Remark III.3). Its commands go through the
daemon's actuation rules for a vehicle that turns only with way on
(:mod:`rmpf_link.control.actuation`, class ``rudder`` with the LAUV's full-authority speed, as
the daemon flies an LAUV), the observers seeing the actuated command; ``rudder_rules=False``
sends the law's command as written, which stalls the LAUV: the law asks for 0 m/s while its
path point is behind, and a vehicle at rest cannot turn towards it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal, NamedTuple

import numpy as np

from rmpf_link.analysis.smoothness import series_figures
from rmpf_link.model import laws
from rmpf_link.config import Config, ControllerConfig, EstimatorConfig
from rmpf_link.control import actuation
from rmpf_link.control.actuation import ActuationParams
from rmpf_link.control.factory import make_controller
from rmpf_link.control.params import LawParams
from rmpf_link.model.poses import VehiclePose
from rmpf_link.estimation import make_estimator
from rmpf_link.estimation.types import TargetMeasurement
from rmpf_link.model.geometry import rot2
from rmpf_link.model.paths import Circle
from sim.plants import (
    LAUV,
    LAUV_FULL_AUTHORITY_SPEED_M_S,
    LAUV_YAW_RATE_MAX_RAD_S,
    PlanarParams,
    PlanarState,
    clip,
    planar_rk4,
    saturate_speed,
)
from sim.trajectories.closed_form import ExactLoiter

CONTROLLERS = ("nominal", "fosm", "fosm_do")
ESTIMATORS = {"paper": "paper", "improved": "ct_ekf"}
Plant = Literal["unicycle", "lauv"]
PLANTS: tuple[Plant, ...] = ("unicycle", "lauv")
LAUV_CONTROLLER_SPEED_MAX_M_S = 1.7  # the authors' DUNE task limits the LAUV to 0..1.7 m/s
LAUV_GAMMA_DOT_D_M_S = 0.5  # Remark III.3: within what a 1.8 m/s vehicle can give the path point


@dataclass(frozen=True)
class Scenario:
    """Every number of the paper scenario; change one to run a variant (loss, outage, current)."""

    duration_s: float = 900.0
    settle_s: float = 300.0
    control_hz: float = 10.0
    plant_hz: float = 100.0
    meas_hz: float = 1.0
    meas_var_pos_m2: float = 0.1
    meas_var_heading_rad2: float = 1e-4
    current_ned_m_s: tuple[float, float] = (0.1, 0.1)
    vehicle_start: tuple[float, float, float] = (100.0, -30.0, 0.0)  # north, east, heading
    tau_speed_s: float = 1.0
    tau_yaw_rate_s: float = 0.5
    loss_rate: float = 0.0  # Bernoulli loss of each target measurement
    burst_length: float = 1.0  # mean burst length (Gilbert-Elliott) when loss_rate > 0
    outage: tuple[float, float] | None = None  # (start_s, duration_s): no measurements
    rho_m_s: float = 0.2
    record: bool = False  # keep time series (for plots)
    plant: Plant = "unicycle"  # lauv: sim.plants.LAUV and its limits (module doc)
    rudder_rules: bool = True  # lauv: the daemon's actuation rules (module doc); False: the law as written


class Grid(NamedTuple):
    """The scenario's time grid: control ticks, plant sub-steps, measurement instants."""

    n_ctrl: int  # control ticks in the run
    sub: int  # plant steps per control tick
    h: float  # plant step (s)
    dt: float  # control period (s)
    meas_every: int  # control ticks between target measurements
    n_meas: int  # measurement instants (some may be lost)


def grid(sc: Scenario) -> Grid:
    n_ctrl = int(round(sc.duration_s * sc.control_hz))
    meas_every = int(round(sc.control_hz / sc.meas_hz))
    return Grid(n_ctrl, int(round(sc.plant_hz / sc.control_hz)), 1.0 / sc.plant_hz, 1.0 / sc.control_hz,
                meas_every, n_ctrl // meas_every + 1)  # fmt: skip


def measurement_noise(sc: Scenario, rng: np.random.Generator, n_meas: int) -> tuple[np.ndarray, np.ndarray]:
    """The target-pose noise of every measurement instant: (n_meas, 2) positions and (n_meas,) headings."""
    return (
        rng.normal(0.0, math.sqrt(sc.meas_var_pos_m2), size=(n_meas, 2)),
        rng.normal(0.0, math.sqrt(sc.meas_var_heading_rad2), size=n_meas),
    )


@dataclass
class RunResult:
    rms_error_m: float
    max_error_m: float
    chattering_v: float
    chattering_r: float
    series: dict[str, np.ndarray] = field(default_factory=dict)
    smoothness: dict[str, float | None] = field(default_factory=dict)  # rmpf_link/analysis/smoothness.py, after 120 s


def _controller_config(law: str, sc: Scenario) -> ControllerConfig:
    base = replace(Config().controller, law=law, rho_m_s=sc.rho_m_s)
    if sc.plant == "unicycle":
        return base
    limits = replace(base.limits, speed_max_m_s=LAUV_CONTROLLER_SPEED_MAX_M_S, yaw_rate_max_rad_s=LAUV_YAW_RATE_MAX_RAD_S)
    return replace(base, limits=limits, gamma_dot_d_m_s=LAUV_GAMMA_DOT_D_M_S)


def rudder_params(sc: Scenario) -> ActuationParams | None:
    """The actuation rules the LAUV's commands go through (None: the law's command is sent as is)."""
    if sc.plant == "unicycle" or not sc.rudder_rules:
        return None
    lim = _controller_config("fosm_do", sc).limits
    steerage = Config().vehicle.steerage_speed_m_s
    return ActuationParams("rudder", LAUV_FULL_AUTHORITY_SPEED_M_S, steerage, lim.speed_min_m_s, lim.speed_max_m_s, lim.yaw_rate_max_rad_s)


def plant_params(sc: Scenario) -> PlanarParams:
    """The scenario's vehicle: the paper's unicycle (Sec. IV-D) or the LAUV."""
    return LAUV if sc.plant == "lauv" else PlanarParams(sc.tau_speed_s, sc.tau_yaw_rate_s, 0.0, 2.5, 0.6)


def _loss_mask(sc: Scenario, n: int, rng: np.random.Generator) -> np.ndarray:
    """True where a measurement is delivered: Gilbert-Elliott bursts with the scenario's rate."""
    keep = np.ones(n, dtype=bool)
    if sc.loss_rate > 0.0:
        if sc.burst_length <= 1.0:
            keep = rng.random(n) >= sc.loss_rate
        else:
            p_bg = 1.0 / sc.burst_length  # bad -> good
            p_gb = sc.loss_rate * p_bg / max(1.0 - sc.loss_rate, 1e-9)  # good -> bad
            bad = rng.random() < sc.loss_rate
            u = rng.random(n)
            for k in range(n):
                keep[k] = not bad
                bad = (u[k] >= p_bg) if bad else (u[k] < p_gb)
    return keep


def estimator_config(estimator: str) -> EstimatorConfig:
    """``paper``: the filter of Sec. IV-B as the paper has it, its estimate what the law gets (no smoothing),
    held at its 10 s timeout (no coasting); ``ct_ekf``: the daemon's pipeline with the improved filter (the
    CT-EKF, blended by the default ``auto``, coasting as the daemon does)."""
    if estimator == "paper":
        return replace(EstimatorConfig(), type="paper", smoothing="none", coast_s=0.0)
    return replace(EstimatorConfig(), type=estimator)


def run(law: str, estimator: str, seed: int, sc: Scenario = Scenario()) -> RunResult:
    """One lockstep run; ``estimator`` is ``paper`` or ``ct_ekf`` (:func:`estimator_config`)."""
    if sc.duration_s <= sc.settle_s:
        raise ValueError(f"duration {sc.duration_s} s must be longer than the settle time {sc.settle_s} s")
    rng = np.random.default_rng(seed)
    target = ExactLoiter()
    path = Circle(20.0)
    params = LawParams.from_config(_controller_config(law, sc))
    ctl = make_controller(params, path)
    est = make_estimator(estimator_config(estimator))
    plant = plant_params(sc)
    inv_tv, inv_tr = 1.0 / plant.tau_speed_s, 1.0 / plant.tau_yaw_rate_s
    v_full, a_max, r_max = plant.full_authority_speed_m_s, plant.authority_max, plant.yaw_rate_max_rad_s
    inv_v_full = 1.0 / v_full if v_full > 0.0 else 0.0
    rudder = rudder_params(sc)
    turn_side = 0
    dn, de = sc.current_ned_m_s
    x = PlanarState(sc.vehicle_start[0], sc.vehicle_start[1], sc.vehicle_start[2], 0.0, 0.0)

    n_ctrl, sub, h, dt, meas_every, n_meas = grid(sc)
    keep = _loss_mask(sc, n_meas, rng)
    noise_pos, noise_psi = measurement_noise(sc, rng, n_meas)
    eps = params.epsilon_m

    err = np.empty(n_ctrl)
    u_hist = np.empty((n_ctrl, 2))
    gamma_dot = np.full(n_ctrl, math.nan)
    rec = {k: np.empty((n_ctrl, 2)) for k in ("vehicle", "target", "p_d", "target_est")} if sc.record else {}
    for k in range(n_ctrl):
        t = k * dt
        if k % meas_every == 0:
            j = k // meas_every
            in_outage = sc.outage is not None and sc.outage[0] <= t < sc.outage[0] + sc.outage[1]
            if keep[j] and not in_outage:
                truth = target.at(t)
                est.update(
                    TargetMeasurement(
                        t, np.array(truth.pos_ned_m[:2]) + noise_pos[j], truth.heading_rad + noise_psi[j], seq=j
                    )
                )
        est.predict(t)
        e_hat = est.estimate(t)
        pose = VehiclePose(np.array([x[0], x[1]]), rot2(x[2]))
        if e_hat.status == "uninitialised":
            u = np.zeros(2)
            err[k] = math.nan
        else:
            out = ctl.step(pose, e_hat.target_state(2), dt if k else 0.0)
            u = out.u_sat
            if rudder is not None:  # as the daemon's tick: actuated, seen by the observers, rate scheduled (rule 3)
                speed, bearing = actuation.desired_velocity(float(out.u_raw[0]), float(out.u_raw[1]), float(eps[0]), float(eps[1]))
                a = actuation.actuate(rudder, turn_side, speed, bearing, float(u[0]), float(u[1]))
                turn_side = a.turn_side
                ctl.set_last_command(np.array([a.speed_m_s, a.yaw_rate_rad_s]))
                u = np.array([a.speed_m_s, actuation.yaw_rate_setpoint(rudder, a.speed_m_s, a.yaw_rate_rad_s)])
            gamma_dot[k] = out.gamma_dot
            truth = target.at(t)
            p_d_true = laws.desired_point(np.array(truth.pos_ned_m[:2]), rot2(truth.heading_rad), path.position(out.gamma))
            err[k] = float(np.linalg.norm(laws.nose_point(pose.pos_ned_m, pose.rot, eps) - p_d_true))
            if sc.record:
                rec["p_d"][k] = p_d_true
                rec["target"][k] = truth.pos_ned_m[:2]
                rec["target_est"][k] = e_hat.pos_ned_m[:2]
        if sc.record:
            rec["vehicle"][k] = pose.pos_ned_m
        u_hist[k] = u
        vc = saturate_speed(plant, float(u[0]))
        rc = clip(float(u[1]), -r_max, r_max)
        n_, e_, psi, v, r = x
        for _ in range(sub):
            n_, e_, psi, v, r = planar_rk4(n_, e_, psi, v, r, vc, rc, dn, de, 0.0, h, inv_tv, inv_tr, inv_v_full, a_max)
        # math.remainder, not wrap_angle_rad: it is exact, and sim/experiments/batch.py's ieee_remainder_2pi
        # reproduces it bit for bit (the batched Monte Carlo equals this scalar run)
        x = PlanarState(n_, e_, math.remainder(psi, 2 * math.pi), v, r)

    start = int(round(sc.settle_s * sc.control_hz))
    window = err[start:]
    span = sc.duration_s - sc.settle_s
    du = np.abs(np.diff(u_hist[start:], axis=0)).sum(axis=0) / span
    result = RunResult(
        rms_error_m=float(np.sqrt(np.nanmean(window**2))),
        max_error_m=float(np.nanmax(window)),
        chattering_v=float(du[0]),
        chattering_r=float(du[1]),
        smoothness=series_figures(np.arange(n_ctrl) * dt, u_hist[:, 1], u_hist[:, 0], gamma_dot, params.gamma_dot_d_m_s),
    )
    if sc.record:
        result.series = {"t": np.arange(n_ctrl) * dt, "error_m": err, "u": u_hist, **rec}
    return result


