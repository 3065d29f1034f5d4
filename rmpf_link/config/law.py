"""The control law's sections: ``controller`` and ``path`` (Reis et al., Sec. III; defaults Sec. IV).

``controller``: law (8) with FOSM (9)/(14) and the disturbance observer (15)-(17), its path
dynamics (5), (20), the actuation limits and the bounds assumed on the target (Remark III.3);
``path``: the desired path p_d^t(gamma) in the target frame. Each section validates itself in ``__post_init__`` by raising
:class:`~rmpf_link.config.loader.InvalidValue`; the loader adds the file and key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from rmpf_link.config.checks import non_negative, positive
from rmpf_link.config.loader import InvalidValue


# ----------------------------------------------------------------------------- helpers


def observer_gains_from_rise_time(rise_time_s: float) -> tuple[float, float]:
    """Critically damped 2nd-order observer gains [k1, k2] = [2 w_n, w_n^2], w_n = 3.36 / t_rise.

    3.36 is the 10-90 % rise time of a critically damped second-order system in units of 1/w_n.
    """
    w_n = 3.36 / rise_time_s
    return 2.0 * w_n, w_n * w_n


# ----------------------------------------------------------------------------- controller


@dataclass(frozen=True)
class ObserverConfig:
    """Disturbance observers (15), (16). Gains from ``rise_time_s`` unless given explicitly."""

    rise_time_s: float = 20.0  # critically damped, ~20 s rise (the paper): w_n = 3.36 / rise_time_s
    translational_gains: tuple[float, float] | None = None  # [K1, K2] per axis (1/s, 1/s^2)
    rotational_gains: tuple[float, float] | None = None  # [k_w1, k_w2]

    def __post_init__(self) -> None:
        positive("rise_time_s", self.rise_time_s)
        for name in ("translational_gains", "rotational_gains"):
            g = getattr(self, name)
            if g is not None and not (g[0] > 0 and g[1] > 0):
                raise InvalidValue(name, list(g), "expected two gains > 0 (observer stable)")

    def translational(self) -> tuple[float, float]:
        return self.translational_gains or observer_gains_from_rise_time(self.rise_time_s)

    def rotational(self) -> tuple[float, float]:
        return self.rotational_gains or observer_gains_from_rise_time(self.rise_time_s)


@dataclass(frozen=True)
class LimitsConfig:
    """Actuation limits; per-channel saturation of u_v (Remark III.3)."""

    speed_min_m_s: float = 0.0  # lower forward-speed limit while engaged (boats need way on)
    speed_max_m_s: float = 2.5  # forward speed v_f upper limit
    yaw_rate_max_rad_s: float = 0.6  # |w| (planar) / |w_z| (3D) limit
    roll_rate_max_rad_s: float = 0.6  # 3D only
    pitch_rate_max_rad_s: float = 0.6  # 3D only

    def __post_init__(self) -> None:
        non_negative("speed_min_m_s", self.speed_min_m_s)
        positive("speed_max_m_s", self.speed_max_m_s)
        if self.speed_min_m_s >= self.speed_max_m_s:
            raise InvalidValue(
                "speed_min_m_s", self.speed_min_m_s, f"expected less than speed_max_m_s ({self.speed_max_m_s})"
            )
        for name in ("yaw_rate_max_rad_s", "roll_rate_max_rad_s", "pitch_rate_max_rad_s"):
            positive(name, getattr(self, name))


@dataclass(frozen=True)
class TargetBoundsConfig:
    """Bounds assumed on the target's motion, used only for feasibility checks (Remark III.3)."""

    speed_max_m_s: float = 1.0  # the fastest the target is expected to move
    yaw_rate_max_rad_s: float = 1.0 / 60.0  # the fastest it is expected to turn
    disturbance_max_m_s: float = 0.15  # bound on ||d|| (e.g. current speed)

    def __post_init__(self) -> None:
        non_negative("speed_max_m_s", self.speed_max_m_s)
        non_negative("yaw_rate_max_rad_s", self.yaw_rate_max_rad_s)
        non_negative("disturbance_max_m_s", self.disturbance_max_m_s)


@dataclass(frozen=True)
class ControllerConfig:
    """Law (8) with FOSM (9)/(14) and the disturbance observer (17); path dynamics (5), (20)."""

    law: Literal["nominal", "fosm", "fosm_do"] = "fosm_do"  # nominal MPF (rho = 0), FOSM (9)/(14), FOSM + observer (17)
    k_p: tuple[float, ...] | tuple[tuple[float, ...], ...] = (0.2, 0.2)  # diagonal or full n x n
    epsilon_m: tuple[float, ...] = (1.0, 0.0)  # the controlled point in the body frame; 2 values planar, 3 for 3D
    rho_m_s: float = 0.2  # sliding-mode gain rho of (9), (10)
    boundary_layer_m: float = 0.5  # epsilon_w of (14)
    gamma_dot_d_m_s: float = 1.0  # nominal path speed (5)
    k_eta: float = 4.0  # g_err = -k_eta sat(eta_v) (Sec. III-C); k_eta >= gamma_dot_d lets it stop gamma
    g_err: Literal["sat", "smooth_dead_zone"] = "sat"  # the paper's sat, or the authors' tanh dead zone
    dead_zone_delta: float = 1.0  # only for g_err = smooth_dead_zone
    # the daemon's path parameter (control/progress.py): steady caps k_eta so gamma_dot never runs backwards
    progress: Literal["steady", "paper"] = "steady"
    lower_gamma_dot_d: bool = False  # lower gamma_dot_d to the largest feasible value when the limits cannot hold it
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    target_bounds: TargetBoundsConfig = field(default_factory=TargetBoundsConfig)

    def __post_init__(self) -> None:
        n = len(self.epsilon_m)
        if n not in (2, 3):
            raise InvalidValue("epsilon_m", list(self.epsilon_m), "expected 2 (planar) or 3 (3D) values")
        kp = self.k_p_matrix()
        if kp.shape != (n, n):
            raise InvalidValue(
                "k_p", _plain(self.k_p), f"expected {n} diagonal values or an {n}x{n} matrix (n from epsilon_m)"
            )
        if not np.all(np.isfinite(kp)) or np.min(np.linalg.eigvalsh(0.5 * (kp + kp.T))) <= 0.0:
            raise InvalidValue("k_p", _plain(self.k_p), "expected a positive-definite gain matrix")
        from rmpf_link.model.laws import delta_epsilon  # local: laws import nothing from config

        if np.linalg.matrix_rank(delta_epsilon(np.asarray(self.epsilon_m))) < n:
            allowed = "epsilon_1 != 0" if n == 2 else "epsilon not zero (Delta_eps must have full rank 3)"
            raise InvalidValue("epsilon_m", list(self.epsilon_m), f"Delta_eps is rank deficient; expected {allowed}")
        non_negative("rho_m_s", self.rho_m_s)
        positive("boundary_layer_m", self.boundary_layer_m)
        non_negative("gamma_dot_d_m_s", self.gamma_dot_d_m_s)
        non_negative("k_eta", self.k_eta)
        positive("dead_zone_delta", self.dead_zone_delta)

    @property
    def n(self) -> int:
        return len(self.epsilon_m)

    def k_p_matrix(self) -> np.ndarray:
        kp = np.asarray(self.k_p, dtype=float)
        return np.diag(kp) if kp.ndim == 1 else kp


def _plain(v: object) -> object:
    return [_plain(x) for x in v] if isinstance(v, tuple) else v


# ----------------------------------------------------------------------------- path


PathType = Literal["circle", "ellipse", "lemniscate", "line", "point", "helix", "tilted_circle"]


@dataclass(frozen=True)
class PathConfig:
    """Desired path p_d^t(gamma) in the target frame (x forward, y starboard, z down)."""

    type: PathType = "circle"
    radius_m: float = 20.0  # circle, helix, tilted_circle; lemniscate half-width
    phase_rad: float = 0.0  # start angle of gamma = 0 (0 = ahead of the target)
    direction: Literal["ccw", "cw"] = "ccw"  # sense of increasing gamma seen from above
    semi_major_m: float = 25.0  # ellipse, along target x
    semi_minor_m: float = 15.0  # ellipse, along target y
    offset_m: tuple[float, ...] = (0.0, 0.0)  # point: the offset; line: a point on it
    line_direction: tuple[float, ...] = (1.0, 0.0)  # line: direction in the target frame
    climb_per_turn_m: float = 5.0  # helix: rise per turn (up, i.e. -z)
    depth_m: float = 0.0  # 3D paths: z of the path's centre (positive down)
    tilt_rad: float = 0.3  # tilted_circle: tilt about target x

    def __post_init__(self) -> None:
        for name in ("radius_m", "semi_major_m", "semi_minor_m"):
            positive(name, getattr(self, name))
        if len(self.offset_m) not in (2, 3):
            raise InvalidValue("offset_m", list(self.offset_m), "expected 2 or 3 values")
        if len(self.line_direction) not in (2, 3) or math.hypot(*self.line_direction) == 0.0:
            raise InvalidValue("line_direction", list(self.line_direction), "expected a non-zero 2- or 3-vector")

    @property
    def gamma_period(self) -> float | None:
        """The gamma after which a closed path repeats (2 pi R for circles, which are arc-length); None: open."""
        if self.type in ("circle", "tilted_circle", "lemniscate"):
            return 2.0 * math.pi * self.radius_m
        if self.type == "ellipse":
            return 2.0 * math.pi * self.semi_major_m
        return None

    @property
    def n(self) -> int:
        if self.type in ("helix", "tilted_circle"):
            return 3
        if self.type in ("line", "point"):
            return len(self.offset_m if self.type == "point" else self.line_direction)
        return 2
