"""Paths: analytic tangents equal numerical derivatives; arc length; sense of rotation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.config import PathConfig
from rmpf_link.control.factory import path_from_config
from rmpf_link.model.paths import Circle, Ellipse, FixedPoint, Helix, Lemniscate, Line, TiltedCircle

PATHS = [
    Circle(20.0),
    Circle(15.0, phase_rad=1.0, direction="cw"),
    Ellipse(25.0, 15.0),
    Ellipse(25.0, 15.0, phase_rad=0.5, direction="cw"),
    Lemniscate(20.0),
    Line((1.0, 2.0), (3.0, 4.0)),
    Line((0.0, 0.0, 5.0), (1.0, 1.0, -1.0)),
    FixedPoint((-20.0, 5.0)),
    Helix(20.0, 5.0, depth_m=10.0),
    Helix(10.0, -3.0, direction="cw"),
    TiltedCircle(20.0, 0.4, depth_m=5.0),
]
ARC_LENGTH = [Circle, Line, Helix, TiltedCircle]


@pytest.mark.parametrize("path", PATHS, ids=lambda p: type(p).__name__)
@given(gamma=st.floats(-500.0, 500.0))
@settings(max_examples=50, deadline=None)
def test_tangent_is_derivative(path, gamma):
    h = 1e-5
    num = (path.position(gamma + h) - path.position(gamma - h)) / (2 * h)
    assert path.position(gamma).shape == (path.n,)
    assert np.allclose(path.tangent(gamma), num, atol=1e-6)
    if type(path) in ARC_LENGTH:
        assert np.linalg.norm(path.tangent(gamma)) == pytest.approx(1.0, abs=1e-12)


def test_paper_circle_is_ccw_seen_from_above():
    """The circle of Sec. IV-A with y to starboard (docs/paper.md): p = R [cos(g/R), -sin(g/R)] runs counter-clockwise."""
    c = Circle(20.0)
    assert np.allclose(c.position(0.0), [20.0, 0.0])
    assert np.allclose(c.position(20.0 * math.pi / 2), [0.0, -20.0])  # a quarter turn: to port
    # z-component of p x p' in a right-handed (x fwd, y stbd, z down) frame: negative = ccw seen from above (-z)
    p, t = c.position(3.0), c.tangent(3.0)
    assert p[0] * t[1] - p[1] * t[0] < 0.0
    assert Circle(20.0, direction="cw").position(1.0)[1] > 0.0


def test_helix_climbs_and_tilted_circle_is_planar():
    h = Helix(20.0, 5.0, depth_m=10.0)
    assert h.position(0.0)[2] == pytest.approx(10.0)
    length = 2 * math.pi * math.hypot(20.0, 5.0 / (2 * math.pi))
    assert h.position(length)[2] == pytest.approx(5.0)  # one turn: 5 m up (z is down)
    assert np.allclose(h.position(length)[:2], h.position(0.0)[:2])
    tc = TiltedCircle(20.0, 0.4)
    normal = np.array([0.0, -math.sin(0.4), math.cos(0.4)])
    for g in np.linspace(0, 100, 7):
        assert tc.position(g) @ normal == pytest.approx(0.0, abs=1e-9)
        assert np.linalg.norm(tc.position(g)) == pytest.approx(20.0)


@pytest.mark.parametrize("kind", ["circle", "ellipse", "lemniscate", "line", "point", "helix", "tilted_circle"])
def test_path_from_config(kind):
    p = path_from_config(PathConfig(type=kind))
    assert p.n == PathConfig(type=kind).n
    assert np.all(np.isfinite(p.position(1.0))) and p.tangent(1.0).shape == (p.n,)
