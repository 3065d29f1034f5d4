"""The viewer's pure tier: tick records -> Foxglove messages (frames, fixes, /mpf, /state), no I/O."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.model.geodesy import GeoOrigin, wgs84_to_ned
from rmpf_link.model.geometry import rot3_from_euler
from rmpf_link.model.paths import Circle, FixedPoint, Helix, Line
from rmpf_link.viewing import messages as vm
from rmpf_link.viewing.frames import (
    FRAME_DESIRED,
    FRAME_LAW,
    FRAME_MAP,
    FRAME_TARGET,
    FRAME_VEHICLE,
    FRAME_WORLD,
    Q_MAP_FROM_WORLD,
    cov_enu_from_ned_diag,
    quat_yaw,
    quat_zyx,
    WgsProjector,
    vec3,
)

ORIGIN = GeoOrigin(41.185, -8.704, 12.0)
WGS = WgsProjector(ORIGIN)
ANCHOR = vm.TimeAnchor(mono_s=1000.0, unix_s=1_797_000_000.25)


def _rotate(q, v):
    x, y, z, w = q
    m = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip
    return m @ np.asarray(v, dtype=float)


def record(**over):
    rec = {
        "t": 1012.5,
        "state": "ENGAGED",
        "vehicle": {"pos_ned_m": [10.0, -4.0], "heading_rad": 0.3},
        "target": {"status": "tracking", "pos_ned_m": [30.0, 5.0], "heading_rad": -1.0, "cov_diag": [4.0, 9.0, 0.1]},
        "mpf": {"gamma": 3.0, "gamma_dot": 1.1, "g_err": 0.1, "eta": 0.2, "e_v": [1.0, -2.0], "e_norm_m": math.sqrt(5.0),
                "u_raw": [2.0, 0.1], "u_sat": [2.0, 0.1], "u_act": [1.9, 0.1], "u_sent": [1.9, 0.12], "actuation": "law",
                "w_v": [0.0, 0.1], "d_hat_body": [0.0, 0.0], "d_v_hat_ned_m_s": [0.01, 0.02], "d_w_hat_rad_s": 0.0,
                "p_d_ned_m": [12.0, -3.0]},
        "link": {"accepted": 5, "rejected": 0, "lost_seq": 0},
    }  # fmt: skip
    rec.update(over)
    return rec


def by_topic(msgs):
    out = {}
    for m in msgs:
        out.setdefault(m.topic, []).append(m)
    return out


def test_a_streaming_tick_gives_every_topic_at_the_tick_unix_time():
    msgs = vm.tick_messages(record(), ANCHOR, WGS)
    topics = by_topic(msgs)
    assert set(topics) == {vm.TOPIC_TF, vm.TOPIC_VEHICLE_FIX, vm.TOPIC_TARGET_FIX, vm.TOPIC_DESIRED_FIX, vm.TOPIC_SCENE, vm.TOPIC_MPF}
    ns = round(1_797_000_000.25 * 1e9) + round(12.5 * 1e9)
    assert {m.log_time_ns for m in msgs} == {ns}
    mpf = topics[vm.TOPIC_MPF][0].data
    assert mpf["t_mono_s"] == 1012.5 and mpf["state"] == "ENGAGED" and mpf["e_v"] == [1.0, -2.0]
    assert set(mpf) - {"t_mono_s", "state"} <= set(vm.MPF_SCHEMA["properties"])
    assert vm.MPF_SCHEMA["title"] == vm.MPF_SCHEMA_NAME == "rmpf_link.MpfTick"
    fix = topics[vm.TOPIC_TARGET_FIX][0]
    assert fix.cov_enu == (9.0, 0, 0, 0, 4.0, 0, 0, 0, 0)  # ENU: east variance first
    assert ("status", "tracking") in fix.metadata


def test_fixes_are_the_ned_positions_in_wgs84_about_the_ekf_origin():
    topics = by_topic(vm.tick_messages(record(), ANCHOR, WGS))
    for topic, ned in ((vm.TOPIC_VEHICLE_FIX, [10.0, -4.0, 0.0]), (vm.TOPIC_TARGET_FIX, [30.0, 5.0, 0.0]),
                       (vm.TOPIC_DESIRED_FIX, [12.0, -3.0, 0.0])):  # fmt: skip
        f = topics[topic][0]
        back = wgs84_to_ned(f.lat_deg, f.lon_deg, f.alt_m, ORIGIN)
        assert np.allclose(back, ned, atol=1e-6), topic


@settings(max_examples=60, deadline=None)
@given(
    lat=st.floats(-80.0, 80.0), lon=st.floats(-179.0, 179.0),
    n=st.floats(-5000.0, 5000.0), e=st.floats(-5000.0, 5000.0), d=st.floats(-100.0, 100.0),
)  # fmt: skip
def test_vehicle_fix_round_trips_to_a_millimetre(lat, lon, n, e, d):
    origin = GeoOrigin(lat, lon, 0.0)
    rec = record(vehicle={"pos_ned_m": [n, e, d], "heading_rad": 0.0})
    f = by_topic(vm.tick_messages(rec, ANCHOR, WgsProjector(origin)))[vm.TOPIC_VEHICLE_FIX][0]
    assert np.linalg.norm(wgs84_to_ned(f.lat_deg, f.lon_deg, f.alt_m, origin) - [n, e, d]) < 1e-3


def test_no_origin_no_fixes_but_frames_scene_and_mpf():
    topics = by_topic(vm.tick_messages(record(), ANCHOR, None))
    assert set(topics) == {vm.TOPIC_TF, vm.TOPIC_SCENE, vm.TOPIC_MPF}


def test_missing_parts_are_tolerated():
    rec = {"t": 1001.0, "state": "DISCONNECTED", "target": {"status": "uninitialised", "age_s": None}}
    topics = by_topic(vm.tick_messages(rec, ANCHOR, WGS))
    assert set(topics) == {vm.TOPIC_TF, vm.TOPIC_SCENE}
    (tf,) = topics[vm.TOPIC_TF]
    assert [(x.parent, x.child) for x in tf.transforms] == [(FRAME_MAP, FRAME_WORLD)]
    assert vm.tick_messages({"state": "X"}, ANCHOR, WGS) == []  # no time, nothing to stamp


def test_frames_map_enu_world_ned_and_the_body_frames():
    rec = record(law_frame={"roll_rad": 0.1, "pitch_rad": -0.2, "heading_rad": 0.3})
    (tf,) = by_topic(vm.tick_messages(rec, ANCHOR, WGS))[vm.TOPIC_TF]
    tfs = {x.child: x for x in tf.transforms}
    assert set(tfs) == {FRAME_WORLD, FRAME_TARGET, FRAME_VEHICLE, FRAME_LAW, FRAME_DESIRED}
    assert all(tfs[c].parent == FRAME_WORLD for c in (FRAME_TARGET, FRAME_VEHICLE, FRAME_LAW, FRAME_DESIRED))
    assert tfs[FRAME_DESIRED].translation == (12.0, -3.0, 0.0)
    # world is NED: north -> ENU y, east -> ENU x, down -> -z
    assert np.allclose(_rotate(Q_MAP_FROM_WORLD, [1, 0, 0]), [0, 1, 0])
    assert np.allclose(_rotate(Q_MAP_FROM_WORLD, [0, 1, 0]), [1, 0, 0])
    assert np.allclose(_rotate(Q_MAP_FROM_WORLD, [0, 0, 1]), [0, 0, -1])
    assert tfs[FRAME_VEHICLE].translation == (10.0, -4.0, 0.0)
    assert np.allclose(_rotate(tfs[FRAME_LAW].rotation, [1, 2, 3]), rot3_from_euler(0.1, -0.2, 0.3) @ [1, 2, 3])


@settings(max_examples=50, deadline=None)
@given(r=st.floats(-3.0, 3.0), p=st.floats(-1.5, 1.5), y=st.floats(-3.2, 3.2))
def test_quaternions_are_unit_and_match_the_rotation_matrices(r, p, y):
    q = quat_zyx(r, p, y)
    assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-12)
    assert np.allclose(_rotate(q, [0.3, -1.0, 2.0]), rot3_from_euler(r, p, y) @ [0.3, -1.0, 2.0], atol=1e-9)
    assert np.allclose(quat_yaw(y), quat_zyx(0.0, 0.0, y))


def test_state_lines_transition_events_and_statustexts():
    rec = record(transition={"from": "ENGAGED", "to": "TARGET_LOST", "reason": "no sample for 3 s"})
    line = "ENGAGED -> TARGET_LOST: no sample for 3 s"
    events = [line, "target samples rejected: future 2 (last: future: 3 s ahead)", "error: vehicle not supported: plane"]
    texts = [(4, "RMPF TARGET_LOST: no sample for 3 s"), (6, "RMPF steering rudder: x"), (2, "RMPF refused: plane")]
    logs = by_topic(vm.tick_messages(rec, ANCHOR, WGS, events, texts))[vm.TOPIC_STATE]
    assert [(m.name, m.level) for m in logs] == [
        (vm.LOG_STATE, vm.LEVEL_WARNING),  # the transition, once (its event line is not repeated)
        (vm.LOG_EVENT, vm.LEVEL_WARNING),
        (vm.LOG_EVENT, vm.LEVEL_ERROR),
        (vm.LOG_STATUSTEXT, vm.LEVEL_WARNING),
        (vm.LOG_STATUSTEXT, vm.LEVEL_INFO),
        (vm.LOG_STATUSTEXT, vm.LEVEL_ERROR),
    ]
    assert logs[0].message == line and vm.parse_transition(logs[0].message) == ("ENGAGED", "TARGET_LOST")
    assert vm.parse_transition("steering rudder: reason") is None


def test_later_features_team_fixes_and_ais_metadata():
    feed = {"kind": "ais", "mmsi": 263012345, "name": "MV SEAGULL"}
    rec = record(team={"alone": False, "nominal_m_s": 1.0, "correction_m_s": 0.1, "yield": 1.0, "spacing_error_m": 0.5})
    topics = by_topic(vm.tick_messages(rec, ANCHOR, WGS, feed=feed, team_index=2))
    assert topics[vm.TOPIC_TARGET_FIX][0].metadata == (
        ("status", "tracking"), ("kind", "ais"), ("mmsi", "263012345"), ("name", "MV SEAGULL"))  # fmt: skip
    team_fix = topics["/team/2/fix"][0]
    assert team_fix.metadata == (("spacing_error_m", "0.5"),)
    assert team_fix.lat_deg == topics[vm.TOPIC_VEHICLE_FIX][0].lat_deg
    assert topics[vm.TOPIC_MPF][0].data["team_spacing_error_m"] == 0.5
    alone = by_topic(vm.tick_messages(record(team={"alone": True}), ANCHOR, WGS, team_index=0))
    assert alone["/team/0/fix"][0].metadata == (("alone", "true"),) and "team_spacing_error_m" not in alone[vm.TOPIC_MPF][0].data
    assert "/team/2/fix" not in by_topic(vm.tick_messages(rec, ANCHOR, WGS))  # not in a team
    unknown = {"kind": "rmpf", "mmsi": None, "name": None}
    rec = record(target={**record()["target"], "name": "from the record"})
    meta = by_topic(vm.tick_messages(rec, ANCHOR, WGS, feed=unknown))[vm.TOPIC_TARGET_FIX][0].metadata
    assert meta == (("status", "tracking"), ("kind", "rmpf"), ("name", "from the record"))


def test_scene_arrows_pd_and_the_path_only_when_given():
    rec = record()
    (scene,) = by_topic(vm.tick_messages(rec, ANCHOR, WGS))[vm.TOPIC_SCENE]
    assert {a.frame_id for a in scene.arrows} == {FRAME_VEHICLE, FRAME_TARGET}
    assert scene.p_d and scene.path_points_target is None
    pts = vm.path_polyline(Circle(20.0), 3.0)
    (scene,) = by_topic(vm.tick_messages(rec, ANCHOR, WGS, path_points=pts))[vm.TOPIC_SCENE]
    assert scene.path_points_target == pts and len(pts) == vm.PATH_SAMPLES
    assert np.allclose([math.hypot(x, y) for x, y, _ in pts], 20.0)
    assert np.allclose(pts[0], pts[-1], atol=1e-9)  # one closed lap
    assert len(vm.path_polyline(FixedPoint((-20.0, 0.0)), 0.0)) == 1
    assert math.isclose(math.dist(*vm.path_polyline(Line((0.0, 0.0), (1.0, 0.0)), 5.0)[::95]), 100.0)
    helix = vm.path_polyline(Helix(10.0, 4.0), 0.0)
    assert math.isclose(helix[0][2] - helix[-1][2], 4.0)  # one turn climbs climb_per_turn


def test_time_anchor_round_trips_to_the_nanosecond():
    for t in (1000.0, 1000.123456789, 4600.5):
        assert abs(ANCHOR.mono_s_of(ANCHOR.ns(t)) - t) < 2e-9


def test_helpers_reject_non_finite_and_short_input():
    assert vec3([1.0, None]) is None and vec3([1.0]) is None and vec3(None) is None
    assert vec3([1.0, 2.0]) == (1.0, 2.0, 0.0)
    assert cov_enu_from_ned_diag([math.nan, 1.0]) is None and cov_enu_from_ned_diag([]) is None


@settings(max_examples=80, deadline=None)
@given(
    st.fixed_dictionaries({"t": st.floats(0.0, 1e5)}, optional={
        "state": st.sampled_from(["ENGAGED", "STANDBY"]),
        "vehicle": st.fixed_dictionaries({}, optional={"pos_ned_m": st.lists(st.none() | st.floats(-1e4, 1e4), max_size=3),
                                                      "heading_rad": st.none() | st.floats(-10, 10)}),
        "target": st.fixed_dictionaries({}, optional={"status": st.sampled_from(["tracking", "lost", "uninitialised"]),
                                                     "pos_ned_m": st.lists(st.none() | st.floats(-1e4, 1e4), max_size=3),
                                                     "cov_diag": st.lists(st.none() | st.floats(0, 1e3), max_size=7)}),
        "mpf": st.fixed_dictionaries({}, optional={"p_d_ned_m": st.lists(st.none() | st.floats(-1e4, 1e4), max_size=3)}),
        "law_frame": st.fixed_dictionaries({}, optional={"roll_rad": st.none() | st.floats(-3, 3)}),
        "transition": st.fixed_dictionaries({"from": st.text(max_size=5), "to": st.text(max_size=5)}),
    })  # fmt: skip
)
def test_any_partial_record_gives_messages_without_raising(rec):
    msgs = vm.tick_messages(rec, ANCHOR, WGS, ["an event"], [(6, "text")])
    assert msgs and all(m.log_time_ns == ANCHOR.ns(rec["t"]) for m in msgs)


def test_the_slow_parts_go_out_once_a_second_and_a_closed_path_is_drawn_once():
    fast = by_topic(vm.tick_messages(record(), ANCHOR, WGS, slow=False))
    assert vm.TOPIC_SCENE not in fast
    assert FRAME_WORLD not in {x.child for x in fast[vm.TOPIC_TF][0].transforms}  # map -> world is constant
    c = vm.Cadence(Circle(20.0))
    due = [c.due(1000.0 + 0.1 * k) for k in range(25)]
    assert [k for k, d in enumerate(due) if d] == [0, 10, 20]
    first = c.path_points(record())
    assert c.path_points(record(mpf={**record()["mpf"], "gamma": 50.0})) is first
    h = vm.Cadence(Helix(10.0, 4.0))
    assert h.path_points(record()) != h.path_points(record(mpf={**record()["mpf"], "gamma": 50.0}))
    assert vm.Cadence(None).path_points(record()) is None


def test_the_layout_in_docs_is_the_generated_one_and_names_our_topics():
    import json
    from pathlib import Path

    from rmpf_link.viewing.layout import layout_json

    doc = Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json"
    assert doc.read_text() == layout_json(), "regenerate: python -m rmpf_link.viewing.layout > docs/foxglove-layout.json"
    text = json.dumps(json.loads(doc.read_text()))
    for topic in (vm.TOPIC_VEHICLE_FIX, vm.TOPIC_TARGET_FIX, vm.TOPIC_DESIRED_FIX, vm.TOPIC_SCENE, vm.TOPIC_STATE):
        assert f'"{topic}' in text, topic
    for field in ("e_norm_m", "u_raw[0]", "u_sent[1]"):
        assert f"{vm.TOPIC_MPF}.{field}" in text and field.split("[")[0] in vm.MPF_SCHEMA["properties"]


@settings(max_examples=60, deadline=None)
@given(lat=st.floats(-85.0, 85.0), lon=st.floats(-180.0, 180.0), n=st.floats(-2e4, 2e4), e=st.floats(-2e4, 2e4), d=st.floats(-500.0, 500.0))
def test_the_float_projector_is_geodesys_ned_to_wgs84(lat, lon, n, e, d):
    from rmpf_link.model.geodesy import ned_to_wgs84

    origin = GeoOrigin(lat, lon, 10.0)
    (lat1, lon1, alt1), (lat2, lon2, alt2) = WgsProjector(origin)((n, e, d)), ned_to_wgs84([n, e, d], origin)
    assert abs(lat1 - lat2) < 1e-11 and abs(lon1 - lon2) < 1e-11 and abs(alt1 - alt2) < 1e-6  # float rounding only
