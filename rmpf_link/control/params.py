"""The law's explicit parameters (8)-(17): gains, epsilon, limits, observer gains (:class:`LawParams`)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Literal

import numpy as np

from rmpf_link.model import laws
from rmpf_link.model.geometry import Array

if TYPE_CHECKING:
    from rmpf_link.config import ControllerConfig


LawName = Literal["nominal", "fosm", "fosm_do"]


@dataclass(frozen=True)
class LawParams:
    """Explicit parameters of the law; build with :meth:`from_config` or directly."""

    k_p: Array
    epsilon_m: Array
    law: LawName = "fosm_do"
    rho_m_s: float = 0.2
    boundary_layer_m: float = 0.5
    gamma_dot_d_m_s: float = 1.0
    k_eta: float = 4.0
    g_err: Literal["sat", "smooth_dead_zone"] = "sat"
    dead_zone_delta: float = 1.0
    observer_translational: tuple[float, float] = (2 * 0.168, 0.168**2)
    observer_rotational: tuple[float, float] = (2 * 0.168, 0.168**2)
    u_min: Array | None = None  # per channel; defaults from the paper's limits
    u_max: Array | None = None
    delta: Array = field(init=False, repr=False)  # derived: Delta_eps of (7)
    delta_pinv: Array = field(init=False, repr=False)  # derived: its pseudo-inverse, used in (8)

    def __post_init__(self) -> None:
        n = self.epsilon_m.shape[0]
        object.__setattr__(self, "delta", laws.delta_epsilon(self.epsilon_m))
        object.__setattr__(self, "delta_pinv", laws.delta_epsilon_pinv(self.epsilon_m))
        if self.u_min is None:
            object.__setattr__(self, "u_min", np.array([0.0] + [-0.6] * (n - 1 if n == 2 else 3)))
        if self.u_max is None:
            object.__setattr__(self, "u_max", np.array([2.5] + [0.6] * (n - 1 if n == 2 else 3)))

    @property
    def n(self) -> int:
        return int(self.epsilon_m.shape[0])

    @property
    def rho_effective(self) -> float:
        """rho used in (9)/(14): 0 for the nominal law."""
        return 0.0 if self.law == "nominal" else self.rho_m_s

    @classmethod
    def from_config(cls, cfg: ControllerConfig) -> LawParams:
        """From a :class:`~rmpf_link.config.ControllerConfig`."""
        lim = cfg.limits
        if cfg.n == 2:
            u_min = np.array([lim.speed_min_m_s, -lim.yaw_rate_max_rad_s])
            u_max = np.array([lim.speed_max_m_s, lim.yaw_rate_max_rad_s])
        else:
            rates = np.array([lim.roll_rate_max_rad_s, lim.pitch_rate_max_rad_s, lim.yaw_rate_max_rad_s])
            u_min = np.concatenate(([lim.speed_min_m_s], -rates))
            u_max = np.concatenate(([lim.speed_max_m_s], rates))
        return cls(
            k_p=cfg.k_p_matrix(),
            epsilon_m=np.asarray(cfg.epsilon_m, dtype=float),
            law=cfg.law,
            rho_m_s=cfg.rho_m_s,
            boundary_layer_m=cfg.boundary_layer_m,
            gamma_dot_d_m_s=cfg.gamma_dot_d_m_s,
            k_eta=cfg.k_eta,
            g_err=cfg.g_err,
            dead_zone_delta=cfg.dead_zone_delta,
            observer_translational=cfg.observer.translational(),
            observer_rotational=cfg.observer.rotational(),
            u_min=u_min,
            u_max=u_max,
        )

    def with_law(self, law: LawName) -> LawParams:
        return replace(self, law=law)
