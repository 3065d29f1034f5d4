"""A team in lockstep (sim/worlds/team.py, sim/experiments/team.py): coordination, a mixed IMC/MAVLink team, a dead link,
a silent member, hostile messages (docs/team.md)."""

from __future__ import annotations

import dataclasses
import math
import random

import pytest

from rmpf_link.analysis.smoothness import FIGURES
from rmpf_link.cli import main as cli_main
from rmpf_link.codec import team_wire
from rmpf_link.config.sim import ChannelConfig
from rmpf_link.guidance.dune_engine import DuneEngine
from rmpf_link.guidance.engine import DaemonEngine
from sim.experiments import team as E
from sim.worlds.lockstep import World
from sim.worlds.team import TeamWorld


@pytest.mark.parametrize("members", [3, 5])
def test_coordinated_team_at_30_percent_bursty_loss(members):
    """The experiment's goal rows: spacing <= 1 m, every member's MPF error <= 1 m, never closer than the separation."""
    r = E.run_case(E.grid_case(members, 0.3, True))
    assert r["name"] == f"n{members}_loss0.3_coordinated" and r["member_links"] == ["mavlink"] * members
    assert all(r["engaged"])
    assert r["spacing_error_rms_m"] <= 1.0
    assert max(r["mpf_error_rms_m"]) <= 1.0
    assert r["min_distance_m"] >= 5.0
    assert r["team_messages_lost"] > 0  # the channel did lose messages
    assert r["team_messages_published_per_s_per_member"] > 3.0  # the measured loss shortened the heartbeat


@pytest.mark.parametrize("seed", [1, 2])
def test_consensus_converges_from_random_phases_with_every_link_up(seed):
    on = E.run_case(E.grid_case(3, 0.0, True), seed=seed, duration_s=450.0)
    assert on["spacing_error_rms_m"] <= 1.0 and all(on["engaged"])
    assert on["team_messages_published_per_s_per_member"] < 1.0  # a clean link: the 2 s heartbeat and events (docs/team.md)


def test_every_case_has_a_unique_name_and_its_members_links():
    names = [c.name for c in E.CASES]
    assert len(set(names)) == len(names) == 15
    assert {"n3_loss0_coordinated", "n3_loss0.3_coordinated", "n5_loss0.6_independent", "mixed_imc_mavlink"} <= set(names)
    assert E.MIXED.member_links == ("imc", "mavlink", "mavlink") and (E.MIXED.loss, E.MIXED.coordination) == (0.3, True)
    assert all(c.member_links == ("mavlink",) * c.members for c in E.CASES if c is not E.MIXED)
    assert (E.PACKED.name, E.PACKED.members, E.PACKED.min_separation_m, E.PACKED.start) == ("packed_20", 20, 2.0, "packed")
    assert (E.PAPER_SPEED.name, E.PAPER_SPEED.members, E.PAPER_SPEED.loss) == ("paper_speed_3", 3, 0.3)
    assert E.PACKED.target_speed_m_s == E.PAPER_SPEED.target_speed_m_s == 1.0


def test_the_packed_start_is_the_bench_s_fleet_on_its_places():
    cfg = E.member_config(0, 20, True, (0.0, 0.0), 0.0, (0.0, 0.0), 0)
    poses = E.packed_starts(20, 0, cfg.path)
    gaps = [math.dist(poses[i][0], poses[(i + 1) % 20][0]) for i in range(20)]
    assert min(gaps) == pytest.approx(4.27, abs=0.01) and max(gaps) == pytest.approx(8.23, abs=0.01)  # 6.3 m, +-0.05 rad
    assert all(h == E.TARGET_START_HEADING_RAD for _, h, _ in poses)  # facing the target's heading: half must turn round
    assert all(math.dist(p, E.TARGET_START_NED_M) == pytest.approx(cfg.path.radius_m) for p, _, _ in poses)


@pytest.mark.parametrize(("seed", "duration_s"), [(0, 150.0), (2, 60.0)])
def test_a_packed_team_of_20_never_comes_closer_than_its_separation(seed, duration_s):
    """packed_20 over its start, where half the boats turn round in the crowd (the goal: from the first engagement).
    Seed 2: two boats that lose each other's reports at once for 3.8 s, 5 s after the engagement (1.21 m with the
    earlier 1 m margin m_0, docs/team.md)."""
    r = E.run_case(E.PACKED, seed=seed, duration_s=duration_s, settle_s=duration_s - 30.0)
    assert r["min_separation_m"] == 2.0 and all(r["engaged"])
    assert r["min_distance_m"] >= r["min_separation_m"]


def test_three_boats_hold_their_spacing_at_the_paper_s_target_speed():
    """paper_speed_3: spacing <= 1 m RMS and every member's MPF error <= 0.5 m with the target at 1 m/s, 30 % loss."""
    r = E.run_case(E.PAPER_SPEED)
    assert r["name"] == "paper_speed_3" and r["target_speed_m_s"] == 1.0 and all(r["engaged"])
    assert r["spacing_error_rms_m"] <= 1.0
    assert max(r["mpf_error_rms_m"]) <= 0.5
    assert r["min_distance_m"] >= r["min_separation_m"] == 5.0
    assert set(r["smoothness"]) >= {"yaw_rate_sign_flips_per_s", "progress_ratio"} and r["smoothness"]["progress_ratio"] > 0.5


def test_the_lauv_member_is_config_lauv_yaml_and_shares_the_team_s_settings():
    cfgs = [E.member_config(i, 3, True, (0.0, 0.0), 0.0, (0.0, 0.0), 0, link) for i, link in enumerate(E.MIXED.member_links)]
    lauv, boat = cfgs[0], cfgs[1]
    assert lauv.autopilot_link.protocol == "imc" and (lauv.vehicle_sim.dialect, lauv.vehicle_sim.plant) == ("dune", "lauv")
    assert boat.autopilot_link.protocol != "imc" and boat.vehicle_sim.plant == "boat"
    lim = lauv.controller.limits
    assert (lim.speed_max_m_s, lim.yaw_rate_max_rad_s, lauv.vehicle.full_authority_speed_m_s) == (1.7, 0.5236, 1.4)
    assert lauv.controller.k_eta == pytest.approx(lauv.controller.gamma_dot_d_m_s + lauv.team.max_rate_m_s)  # E.lauv_k_eta
    assert boat.controller.k_eta == 4.0  # the boats: the paper's gain, as in every other case
    for c in cfgs[1:]:
        assert (c.path, c.controller.gamma_dot_d_m_s) == (lauv.path, lauv.controller.gamma_dot_d_m_s)
        assert dataclasses.replace(c.team, index=0) == dataclasses.replace(lauv.team, index=0)


def test_a_team_whose_members_do_not_share_the_path_or_the_team_section_is_refused():
    cfgs = members()
    other_path = dataclasses.replace(cfgs[2], path=dataclasses.replace(cfgs[2].path, radius_m=25.0))
    with pytest.raises(ValueError, match="member 2's path"):
        TeamWorld([*cfgs[:2], other_path], ChannelConfig())
    other_team = dataclasses.replace(cfgs[1], team=dataclasses.replace(cfgs[1].team, max_rate_m_s=0.3))
    with pytest.raises(ValueError, match="member 1's team"):
        TeamWorld([cfgs[0], other_team, cfgs[2]], ChannelConfig())


def test_one_lauv_over_imc_and_two_ardupilot_boats_on_one_moving_path():
    """The mixed case (issue 23): the team goals of the boats' coordinated rows, every MPF error <= 0.5 m."""
    tw = E.fly(E.MIXED)
    r = E.score(tw, E.SETTLE_S)
    assert [type(w.engine) for w in tw.members] == [DuneEngine, DaemonEngine, DaemonEngine]
    assert tw.members[0].received_by_vehicle["DesiredSpeed"] > 0  # IMC references to the LAUV
    assert tw.members[1].received_by_vehicle["SET_POSITION_TARGET_LOCAL_NED"] > 0  # MAVLink setpoints to a boat
    assert all(r["engaged"])
    assert max(r["mpf_error_rms_m"]) <= 0.5
    assert r["spacing_error_rms_m"] <= 1.0
    assert r["min_distance_m"] >= 5.0
    for i, w in enumerate(tw.members):  # each member hears both others, whatever their autopilot link
        assert set(w.engine.team.fresh(tw.t_s)) == {0, 1, 2} - {i}
    assert r["team_messages_lost"] > 0


def test_the_experiment_s_rows_follow_its_cases_with_names_and_links(monkeypatch):
    monkeypatch.setattr(E, "CASES", (E.grid_case(3, 0.0, True), E.MIXED))
    data = E.experiment_team(40.0, workers=1)
    assert [(r["name"], r["member_links"]) for r in data["cases"]] == [
        ("n3_loss0_coordinated", ["mavlink"] * 3), ("mixed_imc_mavlink", ["imc", "mavlink", "mavlink"])
    ]
    text = E.table(data)
    assert "mixed_imc_mavlink" in text and "imc,mavlink,mavlink" in text and "3 mavlink" in text
    for r in data["cases"]:
        assert r["min_separation_m"] == 5.0 and r["min_distance_m"] is not None and set(r["smoothness"]) == set(FIGURES)


def members(n: int = 3, seed: int = 0) -> list:
    return [E.member_config(i, n, True, p, h, c, seed) for i, (p, h, c) in enumerate(E.starts(n, seed, 10.0))]


def test_with_the_team_link_dead_each_member_is_exactly_a_lone_daemon():
    cfgs = members()
    tw = TeamWorld(cfgs, ChannelConfig(), link_up=False)
    tw.run_until(120.0)
    lone = World(dataclasses.replace(cfgs[1], team=dataclasses.replace(cfgs[1].team, name=None)))
    sent_lone = []
    for k in range(1, 1201):
        lone.run_until(k * 0.1)
        out = lone.last_output
        sent_lone.append(None if out is None or out.result.command is None else out.result.command.tolist())
    # the same run again, as a member that hears nobody: every command bit-identical
    tw2 = TeamWorld(cfgs, ChannelConfig(), link_up=False)
    sent_member = []
    for _ in range(1200):
        tw2.step()
        out = tw2.members[1].last_output
        sent_member.append(None if out is None or out.result.command is None else out.result.command.tolist())
    assert sent_member == sent_lone and any(s is not None for s in sent_lone)
    assert tw.members[1].engine.team.stats.received == 0


def test_a_member_that_stops_publishing_times_out_and_the_others_spread_over_the_path():
    tw = TeamWorld(members(), ChannelConfig())
    tw.run_until(200.0)
    tw.muted.add(2)
    tw.run_until(480.0)
    for w in tw.members[:2]:
        assert w.state == "ENGAGED" and w.engine.guidance.mpf_error_summary()["rms_last_60s"] < 1.0
        assert set(w.engine.team.fresh(tw.t_s)) == {1 - tw.members.index(w)}  # member 2 dropped out
    g0, g1 = (w.engine.guidance.controller.gamma for w in tw.members[:2])
    period = 2 * math.pi * 20.0
    assert abs(((g1 - g0) % period) - period / 2) < 2.0  # the two left spread half a lap apart


def test_garbage_forged_and_replayed_team_messages_are_rejected_and_counted(tmp_path):
    key = bytes(range(32))
    cfgs = members()
    w = World(cfgs[0])
    w.engine = type(w.engine)(cfgs[0], auto_engage=True, team_key=key)
    w.run_until(30.0)
    rng = random.Random(0)
    for _ in range(500):
        w.engine.on_team_bytes(bytes(rng.randrange(256) for _ in range(rng.randrange(120))), w.t_s, w.clock.wall() - w.t_s)
    real = team_wire.TeamMessage(1, 3, 5, w.clock.wall(), 3.0, 1.0, (60.0, 20.0, 0.0), 0.2, 0.0, True)
    assert w.engine.on_team_bytes(team_wire.encode(real), w.t_s, w.clock.wall() - w.t_s) == "bad_tag"  # untagged
    assert w.engine.on_team_bytes(team_wire.encode(real, bytes(32)), w.t_s, w.clock.wall() - w.t_s) == "bad_tag"
    good = team_wire.encode(real, key)
    assert w.engine.on_team_bytes(good, w.t_s, w.clock.wall() - w.t_s) is None
    w.run_until(40.0)
    assert w.engine.on_team_bytes(good, w.t_s, w.clock.wall() - w.t_s) in ("duplicate", "stale")  # replayed 10 s later
    s = w.engine.summary(40.0)["team"]["messages"]
    assert s["accepted"] == 1 and s["rejected"] == {"malformed": 500, "bad_tag": 2, "stale": 1}
    assert w.state == "ENGAGED"


@pytest.mark.parametrize(
    "team, key",
    [
        ({"name": "t", "members": 3, "index": 3}, "team.index"),
        ({"name": "t", "members": 3, "spacing_m": [0, 10]}, "team.spacing_m"),
        ({"name": "t", "members": 3, "max_rate_m_s": 1.5}, "team.max_rate_m_s"),
        ({"name": "t", "members": 3, "gain_1_s": -1}, "team.gain_1_s"),
        ({"name": "bad name!"}, "team.name"),
        ({"name": "t", "members": 3, "heartbeat_s": 5.0}, "team.heartbeat_s"),  # not below the 5 s timeout
        ({"name": "t", "members": 3, "heartbeat_s": 0.1}, "team.heartbeat_s"),  # shorter than 1 / 5 Hz
        ({"name": "t", "members": 3, "event_threshold_m": -0.1}, "team.event_threshold_m"),
    ],
)
def test_team_config_errors_exit_2_naming_the_key(tmp_path, capsys, team, key):
    import yaml

    p = tmp_path / "team.yaml"
    p.write_text(yaml.safe_dump({"team": team}))
    assert cli_main(["check-config", str(p)]) == 2
    assert key in capsys.readouterr().err
