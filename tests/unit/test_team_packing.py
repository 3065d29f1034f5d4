"""The packing check (T-12) of rmpf_link.control.team_packing, against its closed form."""

from __future__ import annotations

import math
import warnings

import pytest

from rmpf_link.config import config_from_dict
from rmpf_link.control.feasibility import FeasibilityWarning, check_config
from rmpf_link.control.progress import plan
from rmpf_link.control.team_packing import packing_clearance_m, packing_problem

BOAT = {"controller": {"limits": {"speed_min_m_s": 0.6}}}  # the demo's boat: rho = v_full / w_max = 1 / 0.6 m


def team(members: int, **extra):
    d = {**BOAT, "team": {"name": "t", "index": 0, "members": members, "min_separation_m": 2.0}}
    for section, values in extra.items():
        d[section] = {**d.get(section, {}), **values}
    return config_from_dict(d, source="test")


def test_clearance_is_two_escape_circles_the_separation_and_the_margins():
    assert packing_clearance_m(1.0 / 0.6, 2.0, 1.0, 0.25) == pytest.approx(4.0 / 0.6 + 2.0 + 1.0 + 0.5)


def test_twenty_boats_on_the_default_circle_at_the_papers_speed_are_too_tight():
    text = packing_problem(team(20))
    clearance = 4.0 / 0.6 + 4.5  # d_min 2 m, m_0 2 m, two event thresholds of 0.25 m
    assert text is not None
    assert f"{2.0 * math.pi * 20.0 / 20:.1f} m apart" in text and f"{clearance:.1f} m" in text
    assert f"at most {int(2.0 * math.pi * 20.0 // clearance)} members" in text
    assert "faster than 0.40 m/s" in text  # gamma_dot_d 1 m/s less the boat's least speed 0.6 m/s


@pytest.mark.parametrize(
    "cfg",
    [
        team(3),  # 41.9 m apart
        team(20, vehicle={"steering": "pivot"}),  # it can stop
        team(20, controller={"target_bounds": {"speed_max_m_s": 0.35}}),  # never fast enough to make them turn round
        team(20, team={"spacing_m": [2.0 * math.pi * 20.0 * i / 20 for i in range(20)]}),  # explicit offsets
        team(20, team={"min_separation_m": 0.0}),  # no separation to hold
        config_from_dict(BOAT, source="test"),  # alone
    ],
)
def test_no_problem_where_the_members_can_form(cfg):
    assert packing_problem(cfg) is None


def test_the_problem_is_reported_at_start_up_and_by_check_config():
    cfg = team(20)
    assert any(level == "warning" and text.startswith("team: 20 members") for level, text in plan(cfg, 0.5).notes)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FeasibilityWarning)
        check_config(cfg, source="f.yaml")
    assert any(str(w.message).startswith("f.yaml: team: 20 members") for w in caught)
