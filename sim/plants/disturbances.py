"""The disturbance a plant's step holds: a current d (NED) and a rotational d_w, and the process that makes it.

:class:`DisturbanceProcess` generates it over time: a constant + a first-order Gauss-Markov
current (per horizontal axis) + 1-cos gusts in a random horizontal direction, seeded.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import NamedTuple

from rmpf_link.model.geometry import TWO_PI


class Disturbance(NamedTuple):
    """Kinematic disturbance held over a step: current d_v (NED, m/s) and rotational d_w (rad/s)."""

    current_n_m_s: float = 0.0
    current_e_m_s: float = 0.0
    current_d_m_s: float = 0.0
    d_omega_rad_s: float = 0.0


@dataclass(frozen=True, slots=True)
class DisturbanceParams:
    """Current = constant + first-order Gauss-Markov (per horizontal axis) + 1-cos gusts; d_w constant."""

    current_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    varying_sigma_m_s: float = 0.0  # stationary std of the slowly varying part, per horizontal axis
    varying_tau_s: float = 300.0  # its correlation time
    gust_amplitude_m_s: float = 0.0  # peak speed of one gust (random horizontal direction)
    gust_duration_s: float = 5.0
    gust_mean_interval_s: float = 60.0  # mean time between gusts (exponential)
    d_omega_rad_s: float = 0.0
    seed: int = 0


def gust_speed_m_s(t_since_start_s: float, duration_s: float, amplitude_m_s: float) -> float:
    """1-cos gust profile: A/2 (1 - cos(2 pi t / T)) on [0, T], zero outside."""
    if t_since_start_s < 0.0 or t_since_start_s > duration_s:
        return 0.0
    return 0.5 * amplitude_m_s * (1.0 - math.cos(TWO_PI * t_since_start_s / duration_s))


def gauss_markov_step(x: float, phi: float, sigma: float, xi: float) -> float:
    """Exact discretisation of x' = -x/tau + w: x_k+1 = phi x_k + sigma sqrt(1 - phi^2) xi, phi = exp(-dt/tau)."""
    return phi * x + sigma * math.sqrt(1.0 - phi * phi) * xi


class DisturbanceProcess:
    """The disturbance signal over time, reproducible by ``seed``; ``sample(t, dt)`` advances it.

    The varying current starts at zero; gust arrival times are exponential with the
    configured mean interval. ``enabled = False`` (e.g. a disarmed ArduPilot SITL) yields
    zero disturbance while the random processes keep running, so a run is reproducible
    whatever the arming times.
    """

    def __init__(self, params: DisturbanceParams) -> None:
        self.params = params
        self._rng = random.Random(params.seed)
        self._gm_n = 0.0
        self._gm_e = 0.0
        self._phi_dt = -1.0
        self._phi = 1.0
        self._gust_start_s = self._next_gust(0.0) if params.gust_amplitude_m_s > 0.0 else math.inf
        self._gust_dir_rad = self._rng.uniform(-math.pi, math.pi)
        cn, ce, cd = params.current_ned_m_s
        self._const = Disturbance(cn, ce, cd, params.d_omega_rad_s)
        self._static = params.varying_sigma_m_s <= 0.0 and params.gust_amplitude_m_s <= 0.0
        self.current = self._const

    def _next_gust(self, after_s: float) -> float:
        return after_s + self._rng.expovariate(1.0 / self.params.gust_mean_interval_s)

    def sample(self, t_s: float, dt_s: float, enabled: bool = True) -> Disturbance:
        """Advance to time ``t_s`` (by one step of ``dt_s``) and return the disturbance to hold."""
        p = self.params
        if self._static:
            self.current = self._const if enabled else _ZERO
            return self.current
        n, e = self._const.current_n_m_s, self._const.current_e_m_s
        if p.varying_sigma_m_s > 0.0:
            if dt_s != self._phi_dt:
                self._phi_dt, self._phi = dt_s, math.exp(-dt_s / p.varying_tau_s)
            g = self._rng.gauss
            self._gm_n = gauss_markov_step(self._gm_n, self._phi, p.varying_sigma_m_s, g(0.0, 1.0))
            self._gm_e = gauss_markov_step(self._gm_e, self._phi, p.varying_sigma_m_s, g(0.0, 1.0))
            n += self._gm_n
            e += self._gm_e
        if t_s >= self._gust_start_s:
            since = t_s - self._gust_start_s
            if since > p.gust_duration_s:
                self._gust_start_s = self._next_gust(t_s)
                self._gust_dir_rad = self._rng.uniform(-math.pi, math.pi)
            else:
                g_speed = gust_speed_m_s(since, p.gust_duration_s, p.gust_amplitude_m_s)
                n += g_speed * math.cos(self._gust_dir_rad)
                e += g_speed * math.sin(self._gust_dir_rad)
        self.current = Disturbance(n, e, self._const.current_d_m_s, self._const.d_omega_rad_s) if enabled else _ZERO
        return self.current


_ZERO = Disturbance()
