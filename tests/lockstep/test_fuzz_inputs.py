"""Bad input: random and mutated target samples and MAVLink frames fed to the running daemon logic.

The wire decoder alone is fuzzed in tests/test_codec_wire.py (its mutator and sample generator are
reused here); these tests go one level up: bytes into the daemon engine of a lockstep world that is
flying (target samples through ``DaemonEngine.on_target_bytes``, MAVLink through the daemon's
in-memory MAVLink 2 port, parsed for real), >= 100 000 inputs per decoder, plus hypothesis
property tests. The invariant is checked on every output of every tick: no exception, no setpoint
non-finite or outside the configured limits, every log record strict JSON.
"""

from __future__ import annotations

import json
import math
import random
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.codec.wire import TargetSample, encode_sample
from rmpf_link.config import Config
from rmpf_link.mavlink.setpoints import TYPE_MASK_VEL_YAWRATE
from sim.worlds.lockstep import World
from tests.unit.test_codec_wire import mutate, random_sample, samples
from tests.lockstep.test_faults_target import config

N_INPUTS = 100_000
FRAME_BODY_NED, FRAME_LOCAL_NED = 8, 1
SPECIAL_F32 = [math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e-45, -0.0, 0.0, 1e6, -1e6]
SPECIAL_F64 = [math.nan, math.inf, -math.inf, 1e300, -1e300, 5e-324, -0.0, 1e7, -1e7, 2 * math.pi + 1e-9]


class Checker:
    """Checks every output of the engine against the configured limits."""

    def __init__(self, cfg: Config) -> None:
        self.lim = cfg.controller.limits
        self.setpoints = 0
        self.ticks = 0

    def check(self, w: World) -> None:
        out = w.last_output
        assert out is not None
        self.ticks += 1
        json.dumps(out.record, allow_nan=False)  # the flight log's strict JSON
        for m in out.messages:
            if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                self.setpoint(m)

    def setpoint(self, m: mav.MAVLink_message) -> None:
        vals = (m.vx, m.vy, m.vz, m.yaw_rate)
        assert all(math.isfinite(v) for v in vals), vals
        assert m.type_mask == TYPE_MASK_VEL_YAWRATE
        lim, eps = self.lim, 1e-6
        assert abs(m.yaw_rate) <= lim.yaw_rate_max_rad_s + eps
        if m.coordinate_frame == FRAME_BODY_NED:  # ArduPilot: v_f along the body, vy = vz = 0
            assert m.vy == 0.0 and m.vz == 0.0
            speed = m.vx
        else:
            assert m.coordinate_frame == FRAME_LOCAL_NED  # PX4 / NED velocity: the true NED vector
            speed = math.sqrt(m.vx**2 + m.vy**2 + m.vz**2)
        if vals != (0.0, 0.0, 0.0, 0.0):  # the PX4 pre-engage stop setpoint
            assert lim.speed_min_m_s - eps <= speed <= lim.speed_max_m_s + eps, vals
            self.setpoints += 1


def flying_world() -> tuple[World, Checker]:
    w = World(config(), record=False)
    assert w.run_until(30.0, lambda w: w.state == "ENGAGED")
    return w, Checker(w.cfg)


def run_fuzz(w: World, checker: Checker, inputs, per_step: int) -> int:
    """Step the world, feeding ``per_step`` inputs between integration steps; check every tick."""
    fed = 0
    it = iter(inputs)
    done = False
    while not done:
        for _ in range(per_step):
            feed = next(it, None)
            if feed is None:
                done = True
                break
            feed(w)
            fed += 1
        last = w.last_output
        w.step()
        if w.last_output is not last:
            checker.check(w)
    return fed


# ----------------------------------------------------------------------------- target samples


def target_inputs(rng: random.Random, n: int):
    """Mutated fresh samples (most), adversarial valid ones, random samples and random bytes."""

    def fresh(w: World) -> TargetSample:
        g = w.engine.guidance
        est = g.estimator.estimate(w.t_s)
        pos = tuple(float(x) for x in est.pos_ned_m[:2]) + (0.0,) if g.intake.accepted else (0.0, 0.0, 0.0)
        return TargetSample(
            seq=rng.randrange(2**32),
            t_unix_s=w.clock.wall() - rng.uniform(-0.45, 1.9),
            frame="ned",
            pos=(pos[0] + rng.gauss(0, 3), pos[1] + rng.gauss(0, 3), 0.0),
            heading_rad=rng.uniform(-2 * math.pi, 2 * math.pi),
            vel_ned_m_s=tuple(rng.uniform(-577, 577) for _ in range(3)) if rng.random() < 0.3 else None,
            cov=None,
            source_id=1 if rng.random() < 0.9 else rng.randrange(2**32),
        )

    def adversarial(w: World) -> bytes:
        s = fresh(w)
        kind = rng.randrange(5)
        if kind == 0:  # extreme but valid positions
            p = rng.choice([1e7, -1e7, 9.99e6, 1e-300, 0.0])
            s = TargetSample(s.seq, s.t_unix_s, "ned", (p, -p, p), s.heading_rad, s.vel_ned_m_s, None, s.source_id)
        elif kind == 1:  # WGS84, poles and antimeridian
            lat_lon_alt = (rng.choice([90.0, -90.0, 41.185]), rng.choice([180.0, -180.0, -8.704]), rng.uniform(-1e5, 1e5))
            s = TargetSample(s.seq, s.t_unix_s, "wgs84", lat_lon_alt, s.heading_rad, None, None, s.source_id)
        elif kind == 2:  # sequence numbers at the wrap
            s = TargetSample(rng.choice([0, 1, 2**32 - 1]), s.t_unix_s, s.frame, s.pos, s.heading_rad, s.vel_ned_m_s,
                             None, s.source_id)
        elif kind == 3:  # covariances at the limits
            v = rng.choice([0.0, 1e14, 1e-300])
            cov = (v, 0.0, 0.0, 0.0, v, 0.0, 0.0, v, 0.0, v)
            s = TargetSample(s.seq, s.t_unix_s, s.frame, s.pos, s.heading_rad, s.vel_ned_m_s, cov, s.source_id)
        return encode_sample(s)

    def feed(make):
        return lambda w: w.engine.on_target_bytes(make(w), w.t_s, w.clock.wall_offset_s)

    for i in range(n):
        r = i % 10
        if r < 6:
            yield feed(lambda w: mutate(rng, encode_sample(fresh(w))))
        elif r < 8:
            yield feed(adversarial)
        elif r < 9:
            yield feed(lambda w: mutate(rng, encode_sample(random_sample(rng))))
        else:
            yield feed(lambda w: rng.randbytes(rng.randrange(200)))


@pytest.mark.slow
def test_100k_random_and_mutated_target_samples_into_a_flying_daemon():
    w, checker = flying_world()
    g = w.engine.guidance
    before = g.intake.accepted + g.intake.rejected_total
    fed = run_fuzz(w, checker, target_inputs(random.Random(7), N_INPUTS), per_step=10)
    assert fed == N_INPUTS
    assert g.intake.accepted + g.intake.rejected_total - before >= N_INPUTS  # plus the genuine stream
    reasons = {r for r, n in g.intake.rejected.items() if n}
    assert {"decode_error", "stale", "future", "duplicate", "out_of_order", "implausible_jump", "wrong_source"} <= reasons
    assert checker.setpoints > 500  # it kept streaming, so the invariant was exercised
    est = g.estimator.estimate(w.t_s)
    assert all(math.isfinite(x) for x in est.pos_ned_m) and math.isfinite(est.heading_rad)


# ----------------------------------------------------------------------------- MAVLink


def f32(rng: random.Random) -> float:
    """A float32: special values, random bit patterns (NaNs and infinities included) or plausible numbers."""
    r = rng.random()
    if r < 0.1:
        return rng.choice(SPECIAL_F32)
    if r < 0.25:
        return struct.unpack("<f", rng.randbytes(4))[0]
    return rng.uniform(-200.0, 200.0)


def mavlink_message(rng: random.Random, t_ms: int) -> mav.MAVLink_message:
    """A well-formed message with hostile values, of a type the daemon reads (mostly) or not."""
    k = rng.randrange(50)  # a hostile HEARTBEAT (rarely: else the daemon is kept out of GUIDED all along)
    u32 = rng.choice([t_ms, t_ms, t_ms, 0, 2**32 - 1, rng.randrange(2**32)])
    if k == 0:
        return mav.MAVLink_heartbeat_message(rng.randrange(256), rng.choice([3, 12, 8, rng.randrange(256)]),
                                             rng.randrange(256), rng.randrange(2**32), rng.randrange(256), 3)
    k = k % 10
    if k in (1, 2, 3):
        return mav.MAVLink_local_position_ned_message(u32, *(f32(rng) for _ in range(6)))
    if k in (4, 5, 6, 0):
        return mav.MAVLink_attitude_message(u32, *(f32(rng) for _ in range(6)))
    if k == 7:
        big = [rng.randrange(-(2**31), 2**31) for _ in range(3)]
        return mav.MAVLink_gps_global_origin_message(*big, rng.randrange(2**63))
    if k == 8:
        return mav.MAVLink_command_ack_message(rng.randrange(65536), rng.randrange(256), 0, 0, 1, 191)
    return mav.MAVLink_statustext_message(rng.randrange(256), rng.randbytes(rng.randrange(51)), rng.randrange(65536),
                                          rng.randrange(256))


def mutate_frame(rng: random.Random, frame: bytes) -> bytes:
    b = bytearray(frame)
    op = rng.randrange(5)
    if op == 0:
        for _ in range(rng.randint(1, 3)):
            i = rng.randrange(len(b) * 8)
            b[i // 8] ^= 1 << (i % 8)
    elif op == 1:
        del b[rng.randrange(len(b)) :]
    elif op == 2:
        b = bytearray(rng.randbytes(rng.randrange(8))) + b + bytearray(rng.randbytes(rng.randrange(8)))
    elif op == 3:
        b[rng.randrange(len(b))] = rng.randrange(256)
    else:
        b[0] = 0xFE  # a MAVLink 1 start byte on a MAVLink 2 frame
    return bytes(b)


def mavlink_inputs(rng: random.Random, n: int):
    """Frames from the autopilot's ids (1, 1) (mostly) or others: hostile values with valid CRCs,
    mutated frames, random bytes."""
    codecs = {ids: mav.MAVLink(None, srcSystem=ids[0], srcComponent=ids[1]) for ids in [(1, 1), (1, 2), (7, 1), (255, 190)]}
    for c in codecs.values():
        c.robust_parsing = True

    def packed(w: World) -> bytes:
        ids = (1, 1) if rng.random() < 0.85 else rng.choice(list(codecs))
        return mavlink_message(rng, int(w.t_s * 1000)).pack(codecs[ids])

    for i in range(n):
        r = i % 10
        if r < 4:
            yield lambda w: w.inject_to_daemon(packed(w))
        elif r < 9:
            yield lambda w: w.inject_to_daemon(mutate_frame(rng, packed(w)))
        else:
            yield lambda w: w.inject_to_daemon(rng.randbytes(rng.randrange(300)))


@pytest.mark.slow
def test_100k_random_and_mutated_mavlink_frames_into_a_flying_daemon():
    w, checker = flying_world()
    c = w.engine.client
    fed = run_fuzz(w, checker, mavlink_inputs(random.Random(11), N_INPUTS), per_step=5)
    assert fed == N_INPUTS
    assert c.counters["invalid_rx"] > 1000  # non-finite telemetry and off-globe origins dropped, counted
    assert c.counters["ignored_rx"] > 1000  # other systems' frames
    assert checker.setpoints > 200  # hostile poses often hold it (envelope, stale pose): still exercised
    # the genuine link still works once the noise stops
    w.run_until(w.t_s + 5.0)
    w.run_until(w.t_s + 60.0, lambda w: w.state == "ENGAGED")
    assert w.state == "ENGAGED"


# ----------------------------------------------------------------------------- hypothesis


@pytest.fixture(scope="module")
def flying() -> World:
    return flying_world()[0]


finite32 = st.floats(width=32, allow_nan=True, allow_infinity=True)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(["LOCAL_POSITION_NED", "ATTITUDE"]), values=st.lists(finite32, min_size=6, max_size=6),
       boot_ms=st.integers(0, 2**32 - 1))
def test_hostile_telemetry_never_reaches_the_setpoints(flying, kind, values, boot_ms):
    w = flying
    checker = Checker(w.cfg)
    msg = (mav.MAVLink_local_position_ned_message if kind == "LOCAL_POSITION_NED" else mav.MAVLink_attitude_message)(
        boot_ms, *values)
    w.inject_to_daemon(msg.pack(mav.MAVLink(None, srcSystem=1, srcComponent=1)))
    for _ in range(12):  # one tick at least
        last = w.last_output
        w.step()
        if w.last_output is not last:
            checker.check(w)
    assert checker.ticks >= 1
    ctrl = w.engine.guidance.controller.state
    assert math.isfinite(ctrl.gamma) and all(math.isfinite(x) for x in ctrl.observer.pos_hat_ned_m)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(sample=samples(), age_s=st.floats(-0.49, 1.99), near=st.booleans())
def test_hostile_target_samples_never_reach_the_setpoints(flying, sample, age_s, near):
    w = flying
    checker = Checker(w.cfg)
    if near:  # inside the plausibility gate, so that it reaches the estimator
        est = w.engine.guidance.estimator.estimate(w.t_s)
        pos = (float(est.pos_ned_m[0]) + sample.pos[0] % 5.0, float(est.pos_ned_m[1]), sample.pos[2])
        sample = TargetSample(sample.seq, w.clock.wall() - age_s, "ned", pos, sample.heading_rad, sample.vel_ned_m_s,
                              sample.cov, 1)
    w.engine.on_target_bytes(encode_sample(sample), w.t_s, w.clock.wall_offset_s)
    for _ in range(12):
        last = w.last_output
        w.step()
        if w.last_output is not last:
            checker.check(w)
    est = w.engine.guidance.estimator.estimate(w.t_s)
    assert all(math.isfinite(x) for x in est.pos_ned_m) and math.isfinite(est.heading_rad)
