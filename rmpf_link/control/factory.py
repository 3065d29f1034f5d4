"""The controller for a law: the scalar planar kernel or the general array implementation.

:func:`make_controller` picks :class:`~rmpf_link.control.planar.FastPlanarController` (the
same numbers as :func:`~rmpf_link.control.step.mpf_step` to 1e-12, tested) for n = 2 and
:class:`~rmpf_link.control.step.MPFController` for n = 3; both are a
:class:`~rmpf_link.control.protocol.Controller`.
"""

from __future__ import annotations

from rmpf_link.control.params import LawParams
from rmpf_link.control.planar import FastPlanarController
from rmpf_link.control.protocol import Controller
from rmpf_link.control.step import MPFController
from rmpf_link.model.paths import Path


def make_controller(params: LawParams, path: Path, gamma0: float = 0.0) -> Controller:
    """The scalar fast path for planar laws, the general array implementation for 3D."""
    if params.n == 2:
        return FastPlanarController(params, path, gamma0)
    return MPFController(params, path, gamma0)
