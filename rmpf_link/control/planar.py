"""The planar law as one kernel: the daemon's scalar tick and the batched Monte Carlo run the same statements.

One tick of robust MPF for n = 2, :func:`planar_step`, written once over a small namespace of
operations (:class:`~rmpf_link.control.planar_ops.Ops`). Over
:data:`~rmpf_link.control.planar_ops.SCALAR_OPS` (``math`` and the builtins) it runs on
Python floats with no numpy call on the hot path (whose fixed cost is ~0.5-1 us per call and
which :func:`~rmpf_link.control.step.mpf_step` makes ~40 times a tick); over
``sim.experiments.batch.NUMPY_OPS`` the same statements run on arrays, one entry per Monte Carlo run. The
kernel uses only ``+ - * /``, comparisons of Python scalars (``dt``, the law's flags) and the
operations of the namespace, so both paths compute the same numbers in the same order.
``bench/RESULTS.md`` has the measurements that showed no slowdown against the two hand-written
copies it replaced (``python -m bench``: ``control_step_us_p50``, ``monte_carlo_100_paper_s``).

1. observers (15), (16), pole-matched (:mod:`rmpf_link.model.observers`), driven by the previous
   tick's saturated command and the mid-interval heading (FOSM-DO only);
2. p_d (3), e_v (6), eta (20), g_err, gamma_dot (5);
3. u_v of (8) with w_v of (9)/(14) and, for FOSM-DO, d_hat of (17); per-channel saturation
   (NaN counts as 0, infinities clip);
4. gamma by forward Euler (never wrapped).

The order, the formulas and the association of every product are those of ``mpf_step``, so
results agree to a few ulps: tests/unit/test_fast_planar.py holds the scalar path to
``mpf_step`` (1e-12 on random states, every law and path) and tests/unit/test_batch.py holds
the batched path to the scalar scenario runs (1e-9 on the scored figures).
Rotations enter as (cos, sin) of the heading: R(psi) = [[c, -s], [s, c]] (body -> NED).

Pure functional core: :func:`planar_step` maps (law, path evaluator, state, pose, target, dt)
to (new state, output). :class:`FastPlanarController` is a drop-in for
:class:`~rmpf_link.control.step.MPFController` (``step(pose, target, dt) -> StepOutput``,
``reset``, ``state`` as a :class:`~rmpf_link.control.step.ControllerState`) for planar configs.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from rmpf_link.control.approach import RateRule, feasible_rate
from rmpf_link.control.params import LawParams
from rmpf_link.control.planar_ops import SCALAR_OPS, Ops, PathEval, path_evaluator
from rmpf_link.control.step import ControllerState, StepOutput
from rmpf_link.model.observers import ObserverState, discrete_gains
from rmpf_link.model.paths import Path
from rmpf_link.model.poses import TargetState, VehiclePose

_TWO_PI = 2.0 * math.pi


class PlanarLaw(NamedTuple):
    """The parameters of :class:`~rmpf_link.control.step.LawParams` as floats (n = 2)."""

    use_do: bool  # FOSM-DO: observers and d_hat (17)
    rho_m_s: float  # effective rho of (9)/(14): 0 for the nominal law
    boundary_layer_m: float
    gamma_dot_d_m_s: float
    k_eta: float
    smooth_dead_zone: bool
    dead_zone_delta: float
    obs_t: tuple[float, float]  # (K1, K2) of (15)
    obs_r: tuple[float, float]  # (k_w1, k_w2) of (16)
    eps1: float
    eps2: float
    kp00: float
    kp01: float
    kp10: float
    kp11: float
    pi00: float  # Delta_eps^dagger of (8)
    pi01: float
    pi10: float
    pi11: float
    u_min0: float
    u_min1: float
    u_max0: float
    u_max1: float


def planar_law(params: LawParams) -> PlanarLaw:
    """Extract the floats of a planar :class:`LawParams` (ValueError for n != 2)."""
    if params.n != 2:
        raise ValueError(f"the fast path is planar: n = {params.n}")
    kp, pi, lo, hi = params.k_p, params.delta_pinv, params.u_min, params.u_max
    assert lo is not None and hi is not None
    return PlanarLaw(
        params.law == "fosm_do",
        float(params.rho_effective),
        float(params.boundary_layer_m),
        float(params.gamma_dot_d_m_s),
        float(params.k_eta),
        params.g_err != "sat",
        float(params.dead_zone_delta),
        (float(params.observer_translational[0]), float(params.observer_translational[1])),
        (float(params.observer_rotational[0]), float(params.observer_rotational[1])),
        float(params.epsilon_m[0]),
        float(params.epsilon_m[1]),
        float(kp[0, 0]),
        float(kp[0, 1]),
        float(kp[1, 0]),
        float(kp[1, 1]),
        float(pi[0, 0]),
        float(pi[0, 1]),
        float(pi[1, 0]),
        float(pi[1, 1]),
        float(lo[0]),
        float(lo[1]),
        float(hi[0]),
        float(hi[1]),
    )


class FastState(NamedTuple):
    """gamma, the observers (15)-(16) and the last saturated command with the heading it was sent at."""

    gamma: float
    observer_started: bool = False
    pos_hat_n_m: float = 0.0
    pos_hat_e_m: float = 0.0
    heading_hat_rad: float = 0.0
    d_v_hat_n_m_s: float = 0.0
    d_v_hat_e_m_s: float = 0.0
    d_w_hat_rad_s: float = 0.0
    has_last: bool = False  # a previous command (and pose rotation) exists
    last_speed_m_s: float = 0.0
    last_yaw_rate_rad_s: float = 0.0
    last_cos: float = 1.0  # the previous pose's rotation (cos, sin of its heading)
    last_sin: float = 0.0


_LAST_SPEED = FastState._fields.index("last_speed_m_s")  # followed by last_yaw_rate_rad_s
assert FastState._fields[_LAST_SPEED + 1] == "last_yaw_rate_rad_s"


class FastOutput(NamedTuple):
    """What a tick computes (the fields of :class:`StepOutput`, as floats)."""

    speed_cmd_m_s: float  # u_cmd after saturation
    yaw_rate_cmd_rad_s: float
    speed_raw_m_s: float  # u before saturation
    yaw_rate_raw_rad_s: float
    e_x_m: float  # e_v (6), body frame
    e_y_m: float
    e_norm_m: float
    gamma: float
    gamma_dot: float
    g_err: float
    eta: float
    w_x: float  # w_v (9)/(14)
    w_y: float
    d_hat_x: float  # d_hat (17), body frame
    d_hat_y: float
    d_v_hat_n_m_s: float
    d_v_hat_e_m_s: float
    d_w_hat_rad_s: float
    p_d_n_m: float
    p_d_e_m: float


@lru_cache(maxsize=256)
def _gains(k1: float, k2: float, h: float) -> tuple[float, float]:
    """:func:`~rmpf_link.model.observers.discrete_gains`, memoised (the tick period is nearly constant)."""
    return discrete_gains(k1, k2, h)


def planar_step(
    law: PlanarLaw,
    path: PathEval,
    s: FastState,
    north_m: float,
    east_m: float,
    cos_psi: float,
    sin_psi: float,
    target_n_m: float,
    target_e_m: float,
    target_cos: float,
    target_sin: float,
    target_vn_m_s: float,
    target_ve_m_s: float,
    target_yaw_rate_rad_s: float,
    dt: float,
    ops: Ops = SCALAR_OPS,
    nominal_m_s: float | None = None,
    k_eta: float | None = None,
    rate_rule: RateRule | None = None,
) -> tuple[FastState, FastOutput]:
    """One planar tick (see the module docstring); ``dt`` is the time since the previous tick (0 on the first).

    With ``ops`` an array namespace (``sim.experiments.batch.NUMPY_OPS``), the positions, rotations, target
    and the fields of ``s`` are arrays (one entry per run) and so is every output; ``dt``, the
    flags of ``s`` and ``law`` stay Python scalars shared by all runs. ``nominal_m_s`` replaces
    gamma_dot_d in (5) (a team's coordination, (T-3) of docs/team.md; None: gamma_dot_d);
    ``k_eta`` replaces the law's k_eta in g_err for this tick (the daemon's steady progress,
    (P-2) of :mod:`rmpf_link.control.progress`; None: the law's); ``rate_rule`` applies (J-1) of
    :mod:`rmpf_link.control.approach` to gamma_dot (scalar ops only; None: (5) as it stands).
    """
    c, sn = cos_psi, sin_psi
    # 1. observers (15), (16)
    started, pn, pe, ph, dn, de, dw = (
        s.observer_started, s.pos_hat_n_m, s.pos_hat_e_m, s.heading_hat_rad, s.d_v_hat_n_m_s, s.d_v_hat_e_m_s, s.d_w_hat_rad_s,
    )  # fmt: skip
    if law.use_do:
        heading = ops.atan2(sn, c)
        if not started:
            started, pn, pe, ph, dn, de, dw = True, north_m, east_m, heading, 0.0, 0.0, 0.0
        elif s.has_last and dt > 0.0:
            psi0 = ops.atan2(s.last_sin, s.last_cos)
            psi_mid = psi0 + 0.5 * ops.remainder(heading - psi0, _TWO_PI)
            u0 = s.last_speed_m_s
            vn, ve = u0 * ops.cos(psi_mid), u0 * ops.sin(psi_mid)
            l1, l2 = _gains(law.obs_t[0], law.obs_t[1], dt)
            pred_n, pred_e = pn + (vn + dn) * dt, pe + (ve + de) * dt
            rn, re = north_m - pred_n, east_m - pred_e
            pn, pe, dn, de = pred_n + l1 * rn, pred_e + l1 * re, dn + l2 * rn, de + l2 * re
            l1, l2 = _gains(law.obs_r[0], law.obs_r[1], dt)
            pred = ph + (s.last_yaw_rate_rad_s + dw) * dt
            r = ops.wrap(heading - pred)
            ph, dw = ops.wrap(pred + l1 * r), dw + l2 * r
    # 2. path dynamics
    gamma = s.gamma
    px, py, tx, ty = path(gamma)
    tc, ts = target_cos, target_sin
    p_d_n = target_n_m + (tc * px + -ts * py)
    p_d_e = target_e_m + (ts * px + tc * py)
    e1, e2 = law.eps1, law.eps2
    diff_n = (north_m + (c * e1 + -sn * e2)) - p_d_n
    diff_e = (east_m + (sn * e1 + c * e2)) - p_d_e
    ex, ey = c * diff_n + sn * diff_e, -sn * diff_n + c * diff_e
    gn, ge = tc * tx + -ts * ty, ts * tx + tc * ty  # R_t dp/dgamma (NED)
    hx, hy = c * gn + sn * ge, -sn * gn + c * ge  # R_v^T R_t dp/dgamma (body)
    eta = -(ex * hx + ey * hy)
    if k_eta is None:
        k_eta = law.k_eta
    if law.smooth_dead_zone:
        d = law.dead_zone_delta
        g_err = -k_eta * law.gamma_dot_d_m_s * (ops.tanh(eta + d) + ops.tanh(eta - d))
    else:
        g_err = -k_eta * ops.minimum(ops.maximum(eta, -1.0), 1.0)
    gamma_dot = (law.gamma_dot_d_m_s if nominal_m_s is None else nominal_m_s) + g_err
    # 3. law (8) with (14) and (17)
    e_norm = ops.sqrt(ex * ex + ey * ey)
    k = law.rho_m_s / ops.maximum(e_norm, law.boundary_layer_m)
    wx, wy = k * ex, k * ey
    if law.use_do:
        dhx = (c * dn + sn * de) + -e2 * dw
        dhy = (-sn * dn + c * de) + e1 * dw
    else:
        dhx = dhy = 0.0
    w = target_yaw_rate_rad_s
    in_x, in_y = -w * py + tx * gamma_dot, w * px + ty * gamma_dot
    fn, fe = target_vn_m_s + (tc * in_x + -ts * in_y), target_ve_m_s + (ts * in_x + tc * in_y)
    ffx, ffy = c * fn + sn * fe, -sn * fn + c * fe
    bx = (-(law.kp00 * ex + law.kp01 * ey) + ffx) - (wx + dhx)
    by = (-(law.kp10 * ex + law.kp11 * ey) + ffy) - (wy + dhy)
    u0_raw = law.pi00 * bx + law.pi01 * by
    u1_raw = law.pi10 * bx + law.pi11 * by
    if rate_rule is not None:  # (J-1) of control/approach.py, scalar only (the batch never passes it)
        b0, b1 = law.pi00 * hx + law.pi01 * hy, law.pi10 * hx + law.pi11 * hy  # du/dgamma_dot
        nominal = law.gamma_dot_d_m_s if nominal_m_s is None else nominal_m_s
        g_bound = k_eta * (2.0 * law.gamma_dot_d_m_s if law.smooth_dead_zone else 1.0)
        rate = feasible_rate(
            rate_rule, (u0_raw, u1_raw), (b0, b1), (law.u_min0, law.u_min1), (law.u_max0, law.u_max1),
            ops.sqrt(e1 * e1 + e2 * e2), gamma_dot, nominal, g_bound,
        )  # fmt: skip
        shift = rate - gamma_dot
        gamma_dot, g_err = rate, g_err + shift
        u0_raw, u1_raw = u0_raw + b0 * shift, u1_raw + b1 * shift
    u0 = ops.saturate(u0_raw, law.u_min0, law.u_max0)
    u1 = ops.saturate(u1_raw, law.u_min1, law.u_max1)
    # 4. gamma by forward Euler
    new = FastState(
        gamma + gamma_dot * dt if dt > 0.0 else gamma, started, pn, pe, ph, dn, de, dw, True, u0, u1, c, sn
    )
    out = FastOutput(
        u0, u1, u0_raw, u1_raw, ex, ey, e_norm, gamma, gamma_dot, g_err, eta, wx, wy, dhx, dhy, dn, de, dw, p_d_n, p_d_e
    )
    return new, out


def _scalar(w: object) -> float:
    return w if isinstance(w, float) else float(np.asarray(w, dtype=float).reshape(-1)[0])


class FastPlanarController:
    """Drop-in for :class:`~rmpf_link.control.step.MPFController` on planar configs, on :func:`planar_step`.

    ``state`` reads and writes a :class:`ControllerState` (as the daemon does to make the
    observers see the command actually sent); :meth:`set_last_command` does the same cheaper.
    """

    def __init__(self, params: LawParams, path: Path, gamma0: float = 0.0) -> None:
        self.params = params
        self.path = path
        self.law = planar_law(params)
        self._eval = path_evaluator(path)
        self._s = FastState(float(gamma0))

    def reset(self, gamma0: float = 0.0) -> None:
        """Restart the manoeuvre: gamma and the observers reset."""
        self._s = FastState(float(gamma0))

    @property
    def fast_state(self) -> FastState:
        return self._s

    @property
    def gamma(self) -> float:
        """The path parameter now (cheaper than :attr:`state`)."""
        return self._s.gamma

    @property
    def state(self) -> ControllerState:
        s = self._s
        obs = None
        if s.observer_started:
            obs = ObserverState(
                np.array([s.pos_hat_n_m, s.pos_hat_e_m]),
                np.array([s.d_v_hat_n_m_s, s.d_v_hat_e_m_s]),
                s.heading_hat_rad,
                s.d_w_hat_rad_s,
            )
        if not s.has_last:
            return ControllerState(s.gamma, obs, None, None)
        c, sn = s.last_cos, s.last_sin
        return ControllerState(
            s.gamma, obs, np.array([s.last_speed_m_s, s.last_yaw_rate_rad_s]), np.array([[c, -sn], [sn, c]])
        )

    @state.setter
    def state(self, st: ControllerState) -> None:
        obs = st.observer
        has_last = st.last_u_cmd is not None and st.last_rot is not None
        u = st.last_u_cmd if has_last else (0.0, 0.0)
        self._s = FastState(
            float(st.gamma),
            obs is not None,
            *((float(obs.pos_hat_ned_m[0]), float(obs.pos_hat_ned_m[1]), float(obs.heading_hat_rad),
               float(obs.d_v_hat_ned_m_s[0]), float(obs.d_v_hat_ned_m_s[1]), float(obs.d_w_hat_rad_s))
              if obs is not None else (0.0,) * 6),
            has_last,
            float(u[0]),  # type: ignore[index]
            float(u[1]),  # type: ignore[index]
            float(st.last_rot[0, 0]) if has_last else 1.0,  # type: ignore[index]
            float(st.last_rot[1, 0]) if has_last else 0.0,  # type: ignore[index]
        )  # fmt: skip

    def set_last_command(self, u_sent: np.ndarray) -> None:
        """The command actually sent (after envelope and ramp) drives the observers at the next tick."""
        s = self._s  # FastState(*fields) with the two replaced: NamedTuple._replace costs more than the tick's law
        self._s = FastState(*s[:_LAST_SPEED], float(u_sent[0]), float(u_sent[1]), *s[_LAST_SPEED + 2 :])

    def step(
        self, pose: VehiclePose, target: TargetState, dt: float, nominal_m_s: float | None = None, k_eta: float | None = None,
        rate_rule: RateRule | None = None,
    ) -> StepOutput:  # fmt: skip
        p, r = pose.pos_ned_m, pose.rot
        tp, tr, tv = target.pos_ned_m, target.rot, target.vel_ned_m_s
        self._s, o = planar_step(
            self.law, self._eval, self._s,
            float(p[0]), float(p[1]), float(r[0, 0]), float(r[1, 0]),
            float(tp[0]), float(tp[1]), float(tr[0, 0]), float(tr[1, 0]), float(tv[0]), float(tv[1]),
            _scalar(target.omega_rad_s), float(dt), SCALAR_OPS, nominal_m_s, k_eta, rate_rule,
        )  # fmt: skip
        return to_step_output(o)


def to_step_output(o: FastOutput) -> StepOutput:
    """The :class:`StepOutput` (numpy arrays) of a :class:`FastOutput`: its vectors are views of one array."""
    v = np.fromiter(o[:6] + o[11:17] + o[18:], float, 14)  # u_sat, u_raw, e_v, w_v, d_hat_body, d_v_hat, p_d
    return StepOutput(
        v[0:2], v[2:4], v[4:6], o.e_norm_m, o.gamma, o.gamma_dot, o.g_err, o.eta, v[6:8], v[8:10], v[10:12],
        o.d_w_hat_rad_s, v[12:14],
    )  # fmt: skip
