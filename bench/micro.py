"""Micro-benchmarks: one control step, the estimators, and the pymavlink / numpy baselines (in-process).

Every call is timed alone (perf_counter_ns) over inputs cycled from a pre-drawn set, so the
percentiles are per call. The headline control step is the scalar fast path
(:func:`rmpf_link.control.planar.planar_step`) of FOSM-DO on the paper's circle with path
dynamics and saturation; the numpy step (:func:`rmpf_link.control.step.mpf_step`) is beside it.
With ``estimator.smoothing: blend`` (the daemon's default) the law gets the estimate through
:meth:`~rmpf_link.estimation.smoothing.CorrectionBlender.apply` every tick, so the headline is that
call on a live blend followed by the core step on its output (``fast_core_smoothed``); the core
alone (``fast_core``) is beside it, and the estimators' figures are the filters alone
(``smoothing: none``) with the smoothing's own costs in ``estimator_us_detail.smoothing``.
The IMC codec (issue 23) is timed the same way: ``imc_decode_us_p50`` parses one EstimatedState
datagram (header, CRC and payload), ``imc_encode_us_p50`` builds and packs one DesiredHeadingRate
(what the DUNE link does every tick), beside the pymavlink pack / parse baselines.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace
from typing import Any, Callable

os.environ.setdefault("MAVLINK20", "1")

import numpy as np  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from bench.common import Figures, summary, time_batch_us, time_calls_us  # noqa: E402
from rmpf_link.imc import messages as imc  # noqa: E402
from rmpf_link.imc.codec import ImcCodec  # noqa: E402
from rmpf_link.config import Config, EstimatorConfig  # noqa: E402
from rmpf_link.control.params import LawParams  # noqa: E402
from rmpf_link.control.step import MPFController
from rmpf_link.model.poses import TargetState, VehiclePose
from rmpf_link.estimation import make_estimator  # noqa: E402
from rmpf_link.estimation.smoothing import Blend, CorrectionBlender  # noqa: E402
from rmpf_link.estimation.types import Kinematics, TargetMeasurement  # noqa: E402
from rmpf_link.control.planar import FastPlanarController, FastState, planar_law, planar_step  # noqa: E402
from rmpf_link.control.planar_ops import path_evaluator  # noqa: E402
from rmpf_link.model.geometry import rot2, rot3_from_euler  # noqa: E402
from rmpf_link.model.paths import Circle, Helix  # noqa: E402

LAWS = ("nominal", "fosm", "fosm_do")
N_INPUTS = 512


def _planar_inputs(rng: np.random.Generator) -> list[tuple[VehiclePose, TargetState]]:
    out = []
    for _ in range(N_INPUTS):
        tp = rng.normal(0.0, 40.0, 2)
        out.append(
            (
                VehiclePose(tp + rng.normal(0.0, 25.0, 2), rot2(rng.uniform(-math.pi, math.pi))),
                TargetState(tp, rot2(rng.uniform(-math.pi, math.pi)), rng.normal(0.0, 1.0, 2), float(rng.normal(0, 0.02))),
            )
        )
    return out


def _cycle(items: list[Any]) -> Callable[[], Any]:
    """A function returning the items in turn, forever."""
    it = iter(())

    def nxt() -> Any:
        nonlocal it
        try:
            return next(it)
        except StopIteration:
            it = iter(items)
            return next(it)

    return nxt


def _blend_inputs(rng: np.random.Generator) -> list[tuple[Blend, float, Kinematics]]:
    """Live blends (a fix's correction of ~0.1 m / 0.01 rad, 0 <= s < 1 into it) and the filter states they apply to."""
    out = []
    for _ in range(N_INPUTS):
        q = (*rng.normal(0.0, 0.1, 3).tolist(), float(rng.normal(0.0, 0.01)))
        w = (*rng.normal(0.0, 0.02, 3).tolist(), float(rng.normal(0.0, 0.002)))
        filt = Kinematics(rng.normal(0.0, 40.0, 3), float(rng.uniform(-math.pi, math.pi)), rng.normal(0.0, 1.0, 3), float(rng.normal(0, 0.02)))
        out.append((Blend(0.0, q, w, w), float(rng.uniform(0.0, 0.99)), filt))
    return out


def _law_steps(law: str, inputs: list[tuple[VehiclePose, TargetState]], n: int) -> dict[str, np.ndarray]:
    """Per-call times of the scalar core (alone, and after the smoothing), the drop-in class and numpy ``mpf_step``."""
    params = LawParams.from_config(replace(Config().controller, law=law))
    path = Circle(20.0)
    pl, ev = planar_law(params), path_evaluator(path)
    scalars = [
        (float(p.pos_ned_m[0]), float(p.pos_ned_m[1]), float(p.rot[0, 0]), float(p.rot[1, 0]),
         float(t.pos_ned_m[0]), float(t.pos_ned_m[1]), float(t.rot[0, 0]), float(t.rot[1, 0]),
         float(t.vel_ned_m_s[0]), float(t.vel_ned_m_s[1]), float(t.omega_rad_s))
        for p, t in inputs
    ]  # fmt: skip
    nxt = _cycle(scalars)
    state = [planar_step(pl, ev, FastState(0.0), *scalars[0], 0.0)[0]]

    def core() -> None:
        state[0] = planar_step(pl, ev, state[0], *nxt(), 0.1)[0]

    blender = CorrectionBlender(1.0)
    nxt_blend = _cycle(list(zip(_blend_inputs(np.random.default_rng(3)), scalars)))

    def core_smoothed() -> None:  # what the law gets (estimator.smoothing: blend), then the step on it
        (b, t, filt), sc = nxt_blend()
        k = blender.apply(b, t, filt)
        pn, pe, _ = k.pos_ned_m.tolist()
        vn, ve, _ = k.vel_ned_m_s.tolist()
        c, s_ = math.cos(k.heading_rad), math.sin(k.heading_rad)
        state[0] = planar_step(pl, ev, state[0], *sc[:4], pn, pe, c, s_, vn, ve, k.yaw_rate_rad_s, 0.1)[0]

    fast_ctl, np_ctl = FastPlanarController(params, path), MPFController(params, path)
    nxt_obj = _cycle(inputs)
    fast_ctl.step(*inputs[0], 0.0)
    np_ctl.step(*inputs[0], 0.0)
    return {
        "fast_core": time_calls_us(core, n),
        "fast_core_smoothed": time_calls_us(core_smoothed, n),
        "fast_dropin": time_calls_us(lambda: fast_ctl.step(*nxt_obj(), 0.1), n),
        "numpy_mpf_step": time_calls_us(lambda: np_ctl.step(*nxt_obj(), 0.1), max(n // 4, 500)),
    }


def control_steps(n: int) -> tuple[dict[str, Any], np.ndarray]:
    """Per law: scalar core, drop-in class and numpy mpf_step; plus 3D mpf_step. Returns (detail, headline samples)."""
    rng = np.random.default_rng(0)
    inputs = _planar_inputs(rng)
    detail: dict[str, Any] = {}
    headline = np.empty(0)
    for law in LAWS:
        samples = _law_steps(law, inputs, n)
        for kind, us in samples.items():
            detail[f"planar/{law}/{kind}"] = summary(us)
        if law == "fosm_do":
            headline = samples["fast_core_smoothed"]
    cfg3 = replace(Config().controller, epsilon_m=(1.0, 0.0, 0.0), k_p=(0.2, 0.2, 0.2))
    ctl3 = MPFController(LawParams.from_config(cfg3), Helix())
    inputs3 = [
        (
            VehiclePose(rng.normal(0, 20, 3), rot3_from_euler(*rng.uniform(-0.3, 0.3, 2), rng.uniform(-3, 3))),
            TargetState(rng.normal(0, 20, 3), rot3_from_euler(0, 0, rng.uniform(-3, 3)), rng.normal(0, 1, 3), np.array([0, 0, 0.02])),
        )
        for _ in range(64)
    ]
    nxt3 = _cycle(inputs3)
    ctl3.step(*inputs3[0], 0.0)
    detail["3d/fosm_do/numpy_mpf_step"] = summary(time_calls_us(lambda: ctl3.step(*nxt3(), 0.1), max(n // 4, 500)))
    return detail, headline


def estimators(n: int) -> dict:
    """predict (to the next tick) and update (a sample at the filter's time) of both filters, timed separately.

    ``jittered``: tick times 0.1 k + N(0, 0.3 ms), as a real loop's (every dt differs); ``grid``:
    exactly 0.1 k (dt repeats, so a filter caching its matrices by dt hits the cache). The
    filters alone (``smoothing: none``); ``smoothing``: what ``blend`` adds, per update (the
    correction's jump) and per tick (``estimate`` with the blend applied, against without).
    """
    rng = np.random.default_rng(1)
    out: dict = {}
    for kind, jitter in (("paper", "jittered"), ("paper", "grid"), ("ct_ekf", "jittered")):
        est = make_estimator(replace(EstimatorConfig(), type=kind, smoothing="none"))
        t = 0.0
        est.update(TargetMeasurement(t, np.array([60.0, 0.0]), -math.pi / 2, seq=0))
        pred, upd = np.empty(n), np.empty(n)
        clock = time.perf_counter_ns
        for i in range(n + 200):
            t = 0.1 * (i + 1) + (float(rng.normal(0.0, 3e-4)) if jitter == "jittered" else 0.0)
            phi = t / 60.0
            meas = TargetMeasurement(
                t, np.array([60 * math.cos(phi), 60 * math.sin(phi)]) + rng.normal(0, 0.3, 2), phi + math.pi / 2, seq=i + 1
            )
            t0 = clock()
            est.predict(t)
            t1 = clock()
            est.update(meas)
            t2 = clock()
            if i >= 200:
                pred[i - 200], upd[i - 200] = (t1 - t0) / 1e3, (t2 - t1) / 1e3
        out[f"{kind}/{jitter}"] = {"predict_us": summary(pred), "update_us": summary(upd)}
    out["smoothing"] = _smoothing_costs(max(n // 4, 500))
    return out


def _smoothing_costs(n: int) -> dict:
    """The paper filter with and without ``smoothing: blend`` on a 1 Hz loiter at 10 Hz: update and estimate per call."""
    out: dict = {}
    for mode in ("none", "blend"):
        est = make_estimator(replace(EstimatorConfig(), type="paper", smoothing=mode))
        rng = np.random.default_rng(4)
        upd, estm = [], []
        clock = time.perf_counter_ns
        for k in range(10 * n + 100):
            t = 0.1 * k
            est.predict(t)
            if k % 10 == 0:
                phi = t / 60.0
                meas = TargetMeasurement(t, np.array([60 * math.cos(phi), 60 * math.sin(phi)]) + rng.normal(0, 0.3, 2), phi + math.pi / 2, seq=k)
                t0 = clock()
                est.update(meas)
                if k >= 100:
                    upd.append((clock() - t0) / 1e3)
            t0 = clock()
            est.estimate(t)
            if k >= 100:
                estm.append((clock() - t0) / 1e3)
        out[mode] = {"update_us": summary(upd), "estimate_us": summary(estm)}
    return out


def pymavlink_baselines(n: int) -> dict:
    """Pack (MAVLink 2, CRC) of a SET_POSITION_TARGET_LOCAL_NED and parse of a GLOBAL_POSITION_INT, per message."""
    m = mav.MAVLink(None, srcSystem=1, srcComponent=191)
    sp = mav.MAVLink_set_position_target_local_ned_message(1234, 1, 1, 8, 1479, 0, 0, 0, 1.2, 0, 0, 0, 0, 0, 0, 0.1)
    pack_us = time_batch_us(lambda: sp.pack(m, force_mavlink1=False), n)
    build_pack_us = time_batch_us(
        lambda: mav.MAVLink_set_position_target_local_ned_message(1234, 1, 1, 8, 1479, 0, 0, 0, 1.2, 0, 0, 0, 0, 0, 0, 0.1).pack(m),
        n,
    )
    gpi = mav.MAVLink_global_position_int_message(1000, 411850000, -87040000, 0, 0, 10, -20, 0, 9000)
    frame = bytes(gpi.pack(mav.MAVLink(None, srcSystem=1, srcComponent=1)))
    rx = mav.MAVLink(None, srcSystem=255, srcComponent=0)
    rx.robust_parsing = True

    def parse() -> None:
        msgs = rx.parse_buffer(frame)
        assert msgs and msgs[0].get_type() == "GLOBAL_POSITION_INT"

    parse_us = time_batch_us(parse, n)
    return {
        "pack_us": round(pack_us, 3),
        "construct_and_pack_us": round(build_pack_us, 3),
        "parse_us": round(parse_us, 3),
        "frame_bytes": len(frame),
    }


def imc_codec(n: int) -> dict:
    """Per-call times of the IMC codec: parse one EstimatedState datagram; build and pack one DesiredHeadingRate.

    The datagrams are pre-encoded with different values (as a vehicle's stream), the heading rates
    differ call to call; the pack-only figure reuses one message object.
    """
    rng = np.random.default_rng(2)
    vehicle = ImcCodec(209, 12)
    datagrams = [
        vehicle.pack(imc.EstimatedState(0.7188, -0.1527, 0.0, *(float(v) for v in rng.normal(0.0, 10.0, 17))), 1.7e9 + 0.05 * k)
        for k in range(N_INPUTS)
    ]
    companion = ImcCodec(0x4001, 0xFF)
    assert companion.parse(datagrams[0])[0].NAME == "EstimatedState"
    nxt_datagram = _cycle(datagrams)
    rates = _cycle([float(v) for v in rng.uniform(-0.5, 0.5, N_INPUTS)])
    t = [1.7e9]

    def encode() -> None:
        t[0] += 0.1
        companion.pack(imc.DesiredHeadingRate(value=rates()), t[0], dst=209)

    reused = imc.DesiredHeadingRate()

    def pack_only() -> None:
        reused.value = rates()
        companion.pack(reused, 1.7e9, dst=209)

    return {
        "estimated_state_parse_us": summary(time_calls_us(lambda: companion.parse(nxt_datagram()), n)),
        "desired_heading_rate_build_and_pack_us": summary(time_calls_us(encode, n)),
        "desired_heading_rate_pack_only_us": summary(time_calls_us(pack_only, n)),
        "estimated_state_datagram_bytes": len(datagrams[0]),
        "desired_heading_rate_packet_bytes": len(companion.pack(imc.DesiredHeadingRate(), 0.0)),
    }


def numpy_baselines(n: int) -> dict:
    """Per-call cost of the small numpy operations the numpy law is made of."""
    r, v, a = rot2(0.3), np.array([1.0, 2.0]), np.array([0.5, -0.1])
    return {
        "matvec_2x2_us": round(time_batch_us(lambda: r @ v, n), 3),
        "add_2_us": round(time_batch_us(lambda: np.add(v, a), n), 3),
        "array_from_2_floats_us": round(time_batch_us(lambda: np.array([1.0, 2.0]), n), 3),
        "norm_2_us": round(time_batch_us(lambda: np.linalg.norm(v), n), 3),
    }


def run(quick: bool) -> Figures:
    n = 5_000 if quick else 50_000
    ctl_detail, headline = control_steps(n)
    est = estimators(2_000 if quick else 20_000)
    mavb = pymavlink_baselines(n)
    npb = numpy_baselines(n)
    imcb = imc_codec(n)
    s = summary(headline)
    fig = Figures()
    fig.top = {
        "control_step_us_p50": s["p50"],
        "control_step_us_p99": s["p99"],
        "estimator_predict_us_p50": est["paper/jittered"]["predict_us"]["p50"],
        "estimator_update_us_p50": est["paper/jittered"]["update_us"]["p50"],
        "baseline_pymavlink_pack_us": mavb["pack_us"],
        "baseline_pymavlink_parse_us": mavb["parse_us"],
        "baseline_numpy_call_us": npb["matvec_2x2_us"],
        "imc_decode_us_p50": imcb["estimated_state_parse_us"]["p50"],
        "imc_encode_us_p50": imcb["desired_heading_rate_build_and_pack_us"]["p50"],
    }
    fig.detail = {
        "control_step_us_detail": {
            "headline": "planar/fosm_do/fast_core_smoothed (CorrectionBlender.apply on a live blend, then "
            "rmpf_link.control.planar.planar_step, circle path, sat g_err)",
            **ctl_detail,
        },
        "estimator_us_detail": {"headline": "paper/jittered", **est},
        "baseline_pymavlink_detail": mavb,
        "baseline_numpy_detail": {"headline": "matvec_2x2_us (R @ v, the typical call of mpf_step)", **npb},
        "imc_codec_detail": {
            "headline": "ImcCodec.parse of one EstimatedState datagram; ImcCodec.pack of a new DesiredHeadingRate",
            **imcb,
        },
    }
    return fig
