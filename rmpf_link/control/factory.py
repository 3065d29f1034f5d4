"""The path and the controller a configuration describes.

:func:`path_from_config` builds p_d^t(gamma) from ``PathConfig``. The controller for a law: the scalar planar kernel or the general array implementation.

:func:`make_controller` picks :class:`~rmpf_link.control.planar.FastPlanarController` (the
same numbers as :func:`~rmpf_link.control.step.mpf_step` to 1e-12, tested) for n = 2 and
:class:`~rmpf_link.control.step.MPFController` for n = 3; both satisfy
:class:`~rmpf_link.control.protocol.Controller`.
"""

from __future__ import annotations

from rmpf_link.config import PathConfig
from rmpf_link.control.params import LawParams
from rmpf_link.control.planar import FastPlanarController
from rmpf_link.control.step import MPFController
from rmpf_link.model.paths import Circle, Ellipse, FixedPoint, Helix, Lemniscate, Line, TiltedCircle, Path


def make_controller(params: LawParams, path: Path, gamma0: float = 0.0) -> FastPlanarController | MPFController:
    """The scalar fast path for planar laws, the general array implementation for 3D."""
    if params.n == 2:
        return FastPlanarController(params, path, gamma0)
    return MPFController(params, path, gamma0)


def path_from_config(cfg: PathConfig) -> Path:
    """Build the path a :class:`~rmpf_link.config.PathConfig` describes."""
    t = cfg.type
    if t == "circle":
        return Circle(cfg.radius_m, cfg.phase_rad, cfg.direction)
    if t == "ellipse":
        return Ellipse(cfg.semi_major_m, cfg.semi_minor_m, cfg.phase_rad, cfg.direction)
    if t == "lemniscate":
        return Lemniscate(cfg.radius_m, cfg.phase_rad, cfg.direction)
    if t == "line":
        origin = tuple(cfg.offset_m[: len(cfg.line_direction)]) + (0.0,) * (len(cfg.line_direction) - len(cfg.offset_m))
        return Line(origin, tuple(cfg.line_direction))
    if t == "point":
        return FixedPoint(tuple(cfg.offset_m))
    if t == "helix":
        return Helix(cfg.radius_m, cfg.climb_per_turn_m, cfg.depth_m, cfg.phase_rad, cfg.direction)
    if t == "tilted_circle":
        return TiltedCircle(cfg.radius_m, cfg.tilt_rad, cfg.depth_m, cfg.phase_rad, cfg.direction)
    raise ValueError(f"unknown path type {t!r}")
