"""Observers (15), (16): pole-matched discretisation, stability for any dt, exact steady state."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpf_link.model.observers import discrete_gains, rotational_step, translational_step


@given(k1=st.floats(0.01, 20.0), k2=st.floats(0.001, 50.0), h=st.floats(1e-3, 10.0))
@settings(max_examples=300, deadline=None)
def test_discrete_poles_match_continuous(k1, k2, h):
    l1, l2 = discrete_gains(k1, k2, h)
    # error dynamics [e_p, e_d]+ = [[1-L1, (1-L1) h], [-L2, 1 - L2 h]] [e_p, e_d]
    a = np.array([[1 - l1, (1 - l1) * h], [-l2, 1 - l2 * h]])
    eig_d = np.sort_complex(np.linalg.eigvals(a))
    eig_c = np.sort_complex(np.exp(np.roots([1.0, k1, k2]).astype(complex) * h))
    assert np.allclose(eig_d, eig_c, atol=1e-6 + 1e-6 * np.abs(eig_c).max())
    assert np.max(np.abs(eig_d)) < 1.0  # stable for every h


def test_gains_tend_to_continuous():
    l1, l2 = discrete_gains(0.336, 0.028224, 1e-4)
    assert l1 / 1e-4 == pytest.approx(0.336, rel=1e-3)
    assert l2 / 1e-4 == pytest.approx(0.028224, rel=1e-3)


@pytest.mark.parametrize("h", [0.01, 0.1, 1.0, 5.0])
def test_translational_observer_converges_to_constant_current(h):
    gains = (2 * 0.168, 0.168**2)
    d = np.array([0.1, -0.07])
    p = np.zeros(2)
    p_hat, d_hat = p.copy(), np.zeros(2)
    for k in range(int(400 / h)):
        v = np.array([math.cos(0.01 * k * h), math.sin(0.01 * k * h)]) * 1.5
        p = p + (v + d) * h
        p_hat, d_hat = translational_step(p_hat, d_hat, v, p, gains, h)
    assert np.allclose(d_hat, d, atol=1e-6)
    assert np.allclose(p_hat, p, atol=1e-6)


def test_rotational_observer_wraps_and_converges():
    gains = (2 * 0.168, 0.168**2)
    d_w, h = 0.03, 0.1
    psi, psi_hat, d_hat = 3.0, 3.0, 0.0
    for _ in range(4000):  # crosses +pi many times
        psi = math.remainder(psi + (0.2 + d_w) * h, 2 * math.pi)
        psi_hat, d_hat = rotational_step(psi_hat, d_hat, 0.2, psi, gains, h)
        assert -math.pi <= psi_hat < math.pi
    assert d_hat == pytest.approx(d_w, abs=1e-6)
