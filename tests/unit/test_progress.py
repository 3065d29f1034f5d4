"""Steady progress and the one rule that lowers gamma_dot_d (rmpf_link/control/progress.py, feasibility.py)."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.config import Config, config_from_dict
from rmpf_link.control import progress
from rmpf_link.control.factory import path_from_config
from rmpf_link.control.feasibility import FeasibilityWarning, assess, channel_reports, check_config, feasible_gamma_dot_d_m_s
from rmpf_link.control.params import LawParams
from rmpf_link.control.planar import FastPlanarController
from rmpf_link.control.step import MPFController
from rmpf_link.model import laws
from rmpf_link.model.geometry import rot2
from rmpf_link.model.paths import Circle
from rmpf_link.model.poses import TargetState, VehiclePose
from sim.experiments.smoothness import ROV_INFEASIBLE_GAMMA_DOT_D_M_S, plant_config


@settings(max_examples=300, deadline=None)
@given(eta=st.floats(-1e3, 1e3), k=st.floats(0.0, 10.0), gd=st.floats(0.01, 3.0), c_max=st.floats(0.0, 0.99),
       delta=st.floats(0.1, 5.0))  # fmt: skip
def test_the_steady_gain_never_runs_gamma_backwards(eta, k, gd, c_max, delta):
    """(P-1): gamma_dot = nominal + g_err >= 0 for every eta and every nominal in [gd - c, gd + c]."""
    c = c_max * gd
    k_sat = progress.steady_k_eta(k, gd, "sat", gd - c)
    assert k_sat <= k and gd - c + laws.g_err_sat(eta, k_sat) >= -1e-12
    k_dz = progress.steady_k_eta(k, gd, "smooth_dead_zone", gd - c)
    assert k_dz <= k and gd - c + laws.g_err_smooth_dead_zone(eta, k_dz, gd, delta) >= -1e-12


@settings(max_examples=300, deadline=None)
@given(eta=st.floats(-1e3, 1e3), k=st.floats(0.0, 10.0), nominal=st.floats(0.0, 3.0), least=st.floats(-3.0, 3.0),
       delta=st.floats(0.1, 5.0))  # fmt: skip
def test_the_steady_gain_keeps_a_team_members_least_rate(eta, k, nominal, least, delta):
    """(P-1'): gamma_dot = nominal + g_err >= max(0, g_low) for every eta wherever the nominal rate is at least that,
    and the gain is the largest that does: g_err can take the nominal rate down to g_low, not below."""
    gd, low = 1.0, max(0.0, least)
    k_sat = progress.steady_k_eta(k, gd, "sat", nominal, least)
    k_dz = progress.steady_k_eta(k, gd, "smooth_dead_zone", nominal, least)
    assert 0.0 <= k_sat <= k and 0.0 <= k_dz <= k
    if nominal >= low:
        assert nominal + laws.g_err_sat(eta, k_sat) >= low - 1e-12
        assert nominal + laws.g_err_smooth_dead_zone(eta, k_dz, gd, delta) >= low - 1e-12
        assert k_sat == pytest.approx(min(k, nominal - low)) and k_dz == pytest.approx(min(k, (nominal - low) / (2.0 * gd)))
    else:
        assert k_sat == 0.0 == k_dz  # the nominal rate alone: nothing below it


def test_the_least_rate_is_the_steerage_rate_above_zero_and_nothing_without_one():
    """(P-1') closed form: a boat's point at nominal 1.5 m/s where (T-4') is 1.23 m/s keeps 0.27 of k_eta; (P-1) without."""
    assert progress.steady_k_eta(4.0, 1.0, "sat", 1.5, 1.23) == pytest.approx(0.27)
    assert progress.steady_k_eta(4.0, 1.0, "smooth_dead_zone", 1.5, 1.23) == pytest.approx(0.135)
    assert progress.steady_k_eta(4.0, 1.0, "sat", 1.5, -0.7) == progress.steady_k_eta(4.0, 1.0, "sat", 1.5) == 1.5
    assert progress.steady_k_eta(4.0, 1.0, "sat", 1.5, 1.5) == 0.0  # raised to the floor: the point runs at it
    p = progress.plan(Config())
    assert p.k_eta_at(0.0, 1.5, 1.23) == pytest.approx(0.27) and p.k_eta_at(0.5, 1.5, 1.23) == pytest.approx(2.135)
    assert p.k_eta_at(0.0, 1.5) == 1.5 and p.k_eta_at(1.0, 1.5, 1.23) == 4.0  # far from the path: the paper's gain


def test_the_defaults_fly_the_configured_gamma_dot_d_with_k_eta_capped_once_converged():
    p = progress.plan(Config())
    assert (p.gamma_dot_d_m_s, p.k_eta_near, p.k_eta) == (1.0, 1.0, 4.0)
    assert not p.lowered and not p.feasibility.cannot_hold
    assert [kind for kind, _ in p.notes] == ["info"]  # only the k_eta cap is said, no warning
    # (P-2): the cap once e_bar is within 2 eps_w (1 m), the paper's gain from 4 eps_w (2 m), linear between
    s = [progress.unconverged_fraction(e, 0.5) for e in (0.0, 1.0, 1.5, 2.0, 9.0, math.inf)]
    assert s == pytest.approx([0.0, 0.0, 0.5, 1.0, 1.0, 1.0])
    assert [p.k_eta_at(x) for x in s] == pytest.approx([1.0, 1.0, 2.5, 4.0, 4.0, 4.0])
    paper = progress.plan(config_from_dict({"controller": {"progress": "paper"}}))
    assert paper.k_eta_near is None and paper.notes == () and paper.k_eta_at(0.0) == 4.0
    # the law the paper's experiments build is untouched
    assert LawParams.from_config(Config().controller).k_eta == 4.0 == progress.law_params(Config(), p).k_eta


def test_e_bar_starts_at_the_first_error_and_follows_with_its_time_constant():
    assert progress.filtered_error_m(math.inf, 3.0, 0.1) == 3.0  # engaging: unconverged until it is known
    e = 3.0
    for _ in range(100):  # 10 s at 10 Hz of a zero error: one time constant
        e = progress.filtered_error_m(e, 0.0, 0.1)
    assert e == pytest.approx(3.0 * math.exp(-10.0 / progress.CONVERGENCE_TIME_CONSTANT_S))


@settings(max_examples=100, deadline=None)
@given(e=st.lists(st.floats(-3.0, 3.0), min_size=2, max_size=2), heading=st.floats(-3.2, 3.2), gamma=st.floats(-100.0, 100.0),
       g_err=st.sampled_from(["sat", "smooth_dead_zone"]), k=st.floats(0.0, 4.0))  # fmt: skip
def test_the_scalar_kernel_takes_the_ticks_gain_as_mpf_step(e, heading, gamma, g_err, k):
    """A gain passed with the tick: the planar kernel and the reference tick agree to 1e-12."""
    cfg = config_from_dict({"controller": {"g_err": g_err}})
    params = progress.law_params(cfg, progress.plan(cfg))
    path = Circle(20.0)
    tgt = TargetState(np.zeros(2), rot2(0.3), np.array([0.5, -0.8]), 1.0 / 60.0)
    p_d = tgt.pos_ned_m + tgt.rot @ path.position(gamma)
    pose = VehiclePose(p_d - rot2(heading) @ np.array([1.0, 0.0]) + np.array(e), rot2(heading))
    fast, ref = FastPlanarController(params, path, gamma), MPFController(params, path, gamma)
    a, b = fast.step(pose, tgt, 0.1, None, k), ref.step(pose, tgt, 0.1, None, k)
    assert a.g_err == pytest.approx(b.g_err, rel=1e-12, abs=1e-12)
    assert a.gamma_dot == pytest.approx(b.gamma_dot, rel=1e-12, abs=1e-12) and a.u_sat == pytest.approx(b.u_sat, rel=1e-12, abs=1e-12)
    if k <= progress.steady_k_eta(4.0, params.gamma_dot_d_m_s, g_err, params.gamma_dot_d_m_s):
        assert b.gamma_dot >= 0.0  # within the cap (P-1): never backwards


def test_the_issues_rov_warns_and_says_which_gamma_dot_d_would_hold():
    cfg = plant_config("rov", ROV_INFEASIBLE_GAMMA_DOT_D_M_S)
    p = progress.plan(cfg)
    assert [r.name for r in p.feasibility.cannot_hold] == ["speed_m_s"]
    speed = p.feasibility.reports[0]
    assert speed.limit == 1.0 and speed.steady_demand > 1.0
    warnings_ = [text for kind, text in p.notes if kind == "warning"]
    assert len(warnings_) == 1 and "speed_m_s limit 1 cannot hold" in warnings_[0]
    assert f"gamma_dot_d {p.feasibility.feasible_gamma_dot_d_m_s:.3g} m/s (not 0.25) would hold it" in warnings_[0]
    assert not p.lowered and any("stays 0.25" in text for _, text in p.notes)  # off by default
    s = p.summary()
    assert s["cannot_hold"]["speed_m_s"]["limit"] == 1.0 and s["lowered"] is False


def test_lowering_flies_the_largest_feasible_gamma_dot_d():
    cfg = plant_config("rov", ROV_INFEASIBLE_GAMMA_DOT_D_M_S, lower=True)
    p = progress.plan(cfg)
    assert p.lowered and 0.0 < p.gamma_dot_d_m_s < 0.25
    assert p.k_eta_near == pytest.approx(p.gamma_dot_d_m_s)  # (P-1) with the lowered rate
    params = progress.law_params(cfg, p)
    b = cfg.controller.target_bounds
    bounds = (b.speed_max_m_s, b.yaw_rate_max_rad_s, b.disturbance_max_m_s)
    path = path_from_config(cfg.path)
    at = channel_reports(params, path, *bounds)[0]
    above = channel_reports(replace(params, gamma_dot_d_m_s=p.gamma_dot_d_m_s * 1.01), path, *bounds)[0]
    assert at.steady_demand <= at.limit * (1 + 1e-9) < above.steady_demand  # the edge of the feasible interval
    # a team never gets a rate at or below its coordination's reach
    team = progress.plan(cfg, coordination_max_m_s=0.2)
    assert not team.lowered and any("team.max_rate_m_s" in text for _, text in team.notes)


def test_nothing_can_be_feasible_when_the_target_alone_outruns_the_vehicle():
    cfg = config_from_dict({"controller": {"limits": {"speed_max_m_s": 0.9}}, "vehicle": {"full_authority_speed_m_s": 0.9}})
    b = cfg.controller.target_bounds
    params = LawParams.from_config(cfg.controller)
    assert feasible_gamma_dot_d_m_s(params, path_from_config(cfg.path), b.speed_max_m_s, b.yaw_rate_max_rad_s, b.disturbance_max_m_s) == 0.0


def test_the_remark_bound_turns_about_the_vertical():
    """w_t moves a point by w_t times its *horizontal* distance: a path 50 m deep does not raise the bound."""
    def remark(depth: float) -> float:
        cfg = config_from_dict({
            "controller": {"epsilon_m": [1.0, 0.0, 0.0], "k_p": [0.2, 0.2, 0.2]},
            "path": {"type": "tilted_circle", "radius_m": 20.0, "tilt_rad": 0.0, "depth_m": depth},
            "autopilot_link": {"dialect": "ned_velocity"},
        })  # fmt: skip
        return assess(cfg).reports[0].remark_bound

    b = Config().controller.target_bounds
    expected = b.speed_max_m_s + b.yaw_rate_max_rad_s * 20.0 + 1.0 + 0.2 + b.disturbance_max_m_s
    assert remark(0.0) == pytest.approx(expected, rel=1e-6) and remark(50.0) == pytest.approx(expected, rel=1e-6)


def test_check_config_still_warns_on_stderr_for_the_cli():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_config(plant_config("rov", ROV_INFEASIBLE_GAMMA_DOT_D_M_S), "rov.yaml")
    texts = [str(w.message) for w in caught if issubclass(w.category, FeasibilityWarning)]
    assert len(texts) == 1 and texts[0].startswith("rov.yaml: controller.limits: the speed_m_s limit 1 cannot hold")
    assert math.isfinite(assess(Config()).feasible_gamma_dot_d_m_s)
