"""Monte Carlo of the paper scenario: many seeds at once, vectorised across runs and spread over cores.

:func:`run_vectorised` steps N runs of :func:`sim.worlds.scenario.run` together, each operation a
numpy call on arrays of N (one per run): the same target, the same measurement noise draws
(per seed, in the same order), the paper's Kalman filter, the law and the plant's RK4 of
:func:`sim.plants.planar_rk4`. The law is not a copy: it is the daemon's own kernel
:func:`rmpf_link.control.planar.planar_step` run over :data:`NUMPY_OPS` (its operations
elementwise). The filter and the RK4 are written out with the same formulas and the same
association of every product, so the numbers equal the scalar runs' to rounding (a few ulps
per step; tests/unit/test_batch.py checks 1e-9 on the scored figures). The covariance and the gain of the
paper filter do not depend on the measurements, and with no loss every run fuses at the same
times, so one covariance and gain (computed by the filter's own code) serve all runs and only
the states are batched.

Vectorised: the base paper scenario and its current / rho / start / lag variants with the
``paper`` estimator, any law. Anything else (link loss, outages, the CT-EKF, recorded series)
runs the scalar :func:`sim.worlds.scenario.run` per seed. :func:`run_batch` picks the path and
splits the seeds over worker processes either way.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from typing import Sequence

import numpy as np

from rmpf_link.config import Config, EstimatorConfig
from rmpf_link.control.params import LawParams
from rmpf_link.control.planar import FastState, planar_law, planar_step
from rmpf_link.control.planar_ops import Ops, path_evaluator
from rmpf_link.estimation.kalman import kf_update_leading
from rmpf_link.estimation.paper_kf import PaperCVModel
from rmpf_link.model.paths import Circle
from sim.worlds import scenario
from sim.worlds.scenario import RunResult, Scenario
from sim.trajectories.closed_form import ExactLoiter

TWO_PI = 2.0 * math.pi
PATH_RADIUS_M = 20.0  # the scenario's path (sim.worlds.scenario: Circle(20.0))
_UNIT_Z = tuple(np.eye(3))


def vectorisable(estimator: str, sc: Scenario) -> bool:
    """True if :func:`run_vectorised` covers this configuration."""
    return estimator == "paper" and sc.loss_rate == 0.0 and sc.outage is None and not sc.record


def wrap(a: np.ndarray) -> np.ndarray:
    """:func:`rmpf_link.model.geometry.wrap_angle_rad` elementwise, the same expression: [-pi, pi).

    The one angle wrap of the batched path (the law's, through :data:`NUMPY_OPS`, and the
    filter's); tests/unit/test_batch.py checks it equals the scalar function bit for bit.
    """
    return (a + math.pi) % TWO_PI - math.pi


def ieee_remainder_2pi(a: np.ndarray) -> np.ndarray:
    """``math.remainder(a, 2 pi)`` elementwise, exactly for |a| < 3 pi (the plant's heading after one tick)."""
    return a - np.rint(a / TWO_PI) * TWO_PI


def _law_params(law: str, sc: Scenario) -> LawParams:
    return LawParams.from_config(replace(Config().controller, law=law, rho_m_s=sc.rho_m_s))


def _saturate(a: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``planar_ops._saturate`` elementwise: NaN counts as 0, then ``minimum(maximum(a, lo), hi)``."""
    return np.minimum(np.maximum(np.nan_to_num(a, nan=0.0, posinf=np.inf, neginf=-np.inf), lo), hi)


def _remainder(a: np.ndarray, p: float) -> np.ndarray:
    """``math.remainder(a, p)`` elementwise for ``p`` = 2 pi (see :func:`ieee_remainder_2pi`)."""
    assert p == TWO_PI
    return ieee_remainder_2pi(a)


NUMPY_OPS = Ops(
    cos=np.cos, sin=np.sin, atan2=np.arctan2, tanh=np.tanh, sqrt=np.sqrt, minimum=np.minimum, maximum=np.maximum,
    remainder=_remainder, wrap=wrap, saturate=_saturate,
)  # fmt: skip
"""The kernel's operations elementwise (:class:`rmpf_link.control.planar_ops.Ops`): one array entry per run."""


class _BatchLaw:
    """:func:`rmpf_link.control.planar.planar_step` over :data:`NUMPY_OPS` (Circle path, fixed dt after the first tick)."""

    def __init__(self, params: LawParams, path: Circle, n: int) -> None:
        self.law = planar_law(params)  # ValueError unless planar
        self.path = path_evaluator(path, NUMPY_OPS)
        self.state = FastState(np.zeros(n))

    def step(self, x, y, c, s, tn, te, tc, ts, tvn, tve, tw, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One tick for every run: returns (u0, u1, gamma at this tick)."""
        self.state, o = planar_step(self.law, self.path, self.state, x, y, c, s, tn, te, tc, ts, tvn, tve, tw, dt, NUMPY_OPS)
        return o.speed_cmd_m_s, o.yaw_rate_cmd_rad_s, o.gamma


def _rk4_unicycle(n, e, psi, v, r, vc, rc, dn: float, de: float, h: float, inv_tv: float, inv_tr: float):
    """:func:`sim.plants.planar_rk4` for the unicycle (full authority, d_w = 0) on arrays, same association."""
    h2 = 0.5 * h
    cos, sin = np.cos, np.sin
    k1n, k1e, k1p = v * cos(psi), v * sin(psi), r
    k1v, k1r = (vc - v) * inv_tv, (rc - r) * inv_tr
    p2, v2, r2 = psi + h2 * (k1p + 0.0), v + h2 * k1v, r + h2 * k1r
    k2n, k2e, k2p = v2 * cos(p2), v2 * sin(p2), r2
    k2v, k2r = (vc - v2) * inv_tv, (rc - r2) * inv_tr
    p3, v3, r3 = psi + h2 * (k2p + 0.0), v + h2 * k2v, r + h2 * k2r
    k3n, k3e, k3p = v3 * cos(p3), v3 * sin(p3), r3
    k3v, k3r = (vc - v3) * inv_tv, (rc - r3) * inv_tr
    p4, v4, r4 = psi + h * (k3p + 0.0), v + h * k3v, r + h * k3r
    k4n, k4e, k4p = v4 * cos(p4), v4 * sin(p4), r4
    k4v, k4r = (vc - v4) * inv_tv, (rc - r4) * inv_tr
    s = h / 6.0
    return (
        n + s * (k1n + 2.0 * (k2n + k3n) + k4n) + h * dn,
        e + s * (k1e + 2.0 * (k2e + k3e) + k4e) + h * de,
        psi + s * (k1p + 2.0 * (k2p + k3p) + k4p) + h * 0.0,
        v + s * (k1v + 2.0 * (k2v + k3v) + k4v),
        r + s * (k1r + 2.0 * (k2r + k3r) + k4r),
    )


def run_vectorised(law: str, seeds: Sequence[int], sc: Scenario = Scenario()) -> list[RunResult]:
    """``[sim.worlds.scenario.run(law, "paper", s, sc) for s in seeds]``, computed together (see the module doc)."""
    if not vectorisable("paper", sc):
        raise ValueError("run_vectorised covers the paper estimator without loss, outage or recording")
    if sc.duration_s <= sc.settle_s:
        raise ValueError(f"duration {sc.duration_s} s must be longer than the settle time {sc.settle_s} s")
    n_runs = len(seeds)
    target = ExactLoiter()
    path = Circle(PATH_RADIUS_M)
    params = _law_params(law, sc)
    ctl = _BatchLaw(params, path, n_runs)
    est_cfg = replace(EstimatorConfig(), type="paper")
    model = PaperCVModel(est_cfg)
    inv_tv, inv_tr = 1.0 / sc.tau_speed_s, 1.0 / sc.tau_yaw_rate_s
    dn, de = sc.current_ned_m_s

    n_ctrl, sub, h, dt, meas_every, n_meas = scenario.grid(sc)
    noise_pos = np.empty((n_runs, n_meas, 2))
    noise_psi = np.empty((n_runs, n_meas))
    for i, seed in enumerate(seeds):  # the scalar run's draws (no loss: the mask draws nothing)
        noise_pos[i], noise_psi[i] = scenario.measurement_noise(sc, np.random.default_rng(seed), n_meas)
    eps0, eps1 = float(params.epsilon_m[0]), float(params.epsilon_m[1])
    r_path, sense_r = path.radius_m, (-1.0 if path.direction == "ccw" else 1.0) * path.radius_m

    xn = np.full(n_runs, float(sc.vehicle_start[0]))
    xe = np.full(n_runs, float(sc.vehicle_start[1]))
    xpsi = np.full(n_runs, float(sc.vehicle_start[2]))
    xv, xr = np.zeros(n_runs), np.zeros(n_runs)
    kf_x = np.zeros((n_runs, 6))
    kf_p = model.P0
    t_state = 0.0
    dummy_x = np.zeros(6)
    err = np.empty((n_ctrl, n_runs))
    u_hist = np.empty((n_ctrl, 2, n_runs))
    for k in range(n_ctrl):
        t = k * dt
        if k > 0:  # predict to this tick (inside update() at a sample tick: the same F, Q)
            step_dt = t - t_state
            F, Q = model.transition(step_dt)
            kf_x = kf_x @ F.T
            kf_x[:, 2] = wrap(kf_x[:, 2])
            kf_p = model.predict((dummy_x, kf_p), step_dt)[1]
            t_state = t
        if k % meas_every == 0:
            j = k // meas_every
            truth = target.at(t)
            zn = truth.pos_ned_m[0] + noise_pos[:, j, 0]
            ze = truth.pos_ned_m[1] + noise_pos[:, j, 1]
            zpsi = truth.heading_rad + noise_psi[:, j]
            if k == 0:
                kf_x = np.stack([zn, ze, wrap(zpsi), np.zeros(n_runs), np.zeros(n_runs), np.zeros(n_runs)], axis=1)
                kf_p = model.P0
            else:
                zh = kf_x[:, 2] + wrap(zpsi - kf_x[:, 2])
                # the filter's own gain K: its update of x = 0 with z = e_j is K e_j (K does not depend on x, z)
                gain = np.column_stack([kf_update_leading(dummy_x, kf_p, e_j, model.R)[0] for e_j in _UNIT_Z])
                innov = np.stack([zn - kf_x[:, 0], ze - kf_x[:, 1], zh - kf_x[:, 2]], axis=1)
                kf_x = kf_x + innov @ gain.T
                kf_x[:, 2] = wrap(kf_x[:, 2])
                kf_p = model.update((dummy_x, kf_p), np.zeros(2), 0.0)[1]
        t_psi = kf_x[:, 2]
        c, s = np.cos(xpsi), np.sin(xpsi)
        u0, u1, gamma = ctl.step(
            xn, xe, c, s, kf_x[:, 0], kf_x[:, 1], np.cos(t_psi), np.sin(t_psi), kf_x[:, 3], kf_x[:, 4], kf_x[:, 5],
            dt if k else 0.0,
        )  # fmt: skip
        truth = target.at(t)
        tc, ts = math.cos(truth.heading_rad), math.sin(truth.heading_rad)
        a = path.phase_rad + gamma / r_path
        px, py = r_path * np.cos(a), sense_r * np.sin(a)
        pdn = truth.pos_ned_m[0] + (tc * px + -ts * py)
        pde = truth.pos_ned_m[1] + (ts * px + tc * py)
        en = (xn + (c * eps0 + -s * eps1)) - pdn
        ee = (xe + (s * eps0 + c * eps1)) - pde
        err[k] = np.sqrt(en * en + ee * ee)
        u_hist[k, 0], u_hist[k, 1] = u0, u1
        vc = np.minimum(np.maximum(u0, 0.0), 2.5)
        rc = np.minimum(np.maximum(u1, -0.6), 0.6)
        for _ in range(sub):
            xn, xe, xpsi, xv, xr = _rk4_unicycle(xn, xe, xpsi, xv, xr, vc, rc, dn, de, h, inv_tv, inv_tr)
        xpsi = ieee_remainder_2pi(xpsi)

    start = int(round(sc.settle_s * sc.control_hz))
    window = err[start:]
    span = sc.duration_s - sc.settle_s
    du = np.abs(np.diff(u_hist[start:], axis=0)).sum(axis=0) / span  # (2, n_runs)
    rms = np.sqrt(np.nanmean(window**2, axis=0))
    mx = np.nanmax(window, axis=0)
    return [RunResult(float(rms[i]), float(mx[i]), float(du[0, i]), float(du[1, i])) for i in range(n_runs)]


def _chunk_job(job: tuple[str, str, tuple[int, ...], Scenario]) -> list[RunResult]:
    law, estimator, seeds, sc = job
    if vectorisable(estimator, sc):
        return run_vectorised(law, seeds, sc)
    return [scenario.run(law, estimator, s, sc) for s in seeds]


def run_batch(
    law: str, estimator: str, seeds: Sequence[int], sc: Scenario = Scenario(), workers: int | None = None
) -> list[RunResult]:
    """Results of ``sim.worlds.scenario.run(law, estimator, s, sc)`` for every seed, in order, over ``workers`` processes."""
    seeds = tuple(int(s) for s in seeds)
    workers = max(1, min(workers or os.cpu_count() or 1, len(seeds)))
    chunks = [seeds[i::workers] for i in range(workers)]
    jobs = [(law, estimator, ch, sc) for ch in chunks if ch]
    if len(jobs) == 1:
        parts = [_chunk_job(jobs[0])]
    else:
        with ProcessPoolExecutor(max_workers=len(jobs)) as pool:
            parts = list(pool.map(_chunk_job, jobs))
    by_seed = {s: r for ch, res in zip(chunks, parts) for s, r in zip(ch, res)}
    return [by_seed[s] for s in seeds]
