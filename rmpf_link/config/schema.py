"""The configuration schema of rmpf_link: :class:`Config`, the root, and the rules across its sections.

Every command reads the sections it needs; ``config/default.yaml`` is valid for all. The daemon's
sections live beside it by concern: :mod:`rmpf_link.config.law` (``controller``, ``path``),
:mod:`rmpf_link.config.estimator` (``estimator`` and the per-feed defaults),
:mod:`rmpf_link.config.links` (``target_link``, ``autopilot_link``), :mod:`rmpf_link.config.daemon`
(``safety``, ``daemon``, ``vehicle``), :mod:`rmpf_link.config.motion` and
:mod:`rmpf_link.config.team`; the simulators' in :mod:`rmpf_link.config.sim`. :class:`Config`
holds them all. Defaults are the paper's values (Reis et al., Sec. IV; the scenario of Sec. IV-D).
Each section validates itself in ``__post_init__`` by raising
:class:`~rmpf_link.config.loader.InvalidValue`; the loader adds the file and key; :class:`Config`
checks what spans sections.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from rmpf_link.config.daemon import DaemonConfig, SafetyConfig, VehicleConfig
from rmpf_link.config.estimator import EstimatorConfig
from rmpf_link.config.law import ControllerConfig, PathConfig
from rmpf_link.config.links import AutopilotLinkConfig, TargetLinkConfig
from rmpf_link.config.loader import InvalidValue
from rmpf_link.config.sim import DemoConfig, TargetSimConfig, VehicleSimConfig
from rmpf_link.config.team import TeamConfig


# ----------------------------------------------------------------------------- root


@dataclass(frozen=True)
class Config:
    """The whole configuration."""

    controller: ControllerConfig = field(default_factory=ControllerConfig)
    path: PathConfig = field(default_factory=PathConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    target_link: TargetLinkConfig = field(default_factory=TargetLinkConfig)
    autopilot_link: AutopilotLinkConfig = field(default_factory=AutopilotLinkConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    daemon: DaemonConfig = field(default_factory=DaemonConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    team: TeamConfig = field(default_factory=TeamConfig)
    vehicle_sim: VehicleSimConfig = field(default_factory=VehicleSimConfig)
    target_sim: TargetSimConfig = field(default_factory=TargetSimConfig)
    demo: DemoConfig = field(default_factory=DemoConfig)

    def with_feed_defaults(self) -> Config:
        """This configuration with the unset per-feed values filled in for ``target_link.uri``'s feed.

        Done where the daemon's parts are built (the guidance), not here in ``__post_init__``, so
        ``dataclasses.replace`` of the URI never carries the previous feed's values along.
        """
        feed = self.target_link.feed
        return replace(
            self,
            estimator=replace(self.estimator, timeout_s=self.estimator.timeout_for(feed), coast_s=self.estimator.coast_for(feed)),
            target_link=replace(self.target_link, max_age_s=self.target_link.max_age_for(feed)),
        )

    def __post_init__(self) -> None:
        if self.path.n != self.controller.n:
            raise InvalidValue(
                "path.type",
                self.path.type,
                f"a {self.path.n}D path needs a {self.path.n}D controller (controller.epsilon_m has {self.controller.n} values)",
            )
        v_max = self.controller.limits.speed_max_m_s
        if self.vehicle.full_authority_speed_m_s > v_max:
            raise InvalidValue(
                "vehicle.full_authority_speed_m_s",
                self.vehicle.full_authority_speed_m_s,
                f"expected <= controller.limits.speed_max_m_s ({v_max:g}): a rudder vehicle turns at full rate at this speed",
            )
        if self.controller.n == 3 and self.vehicle.steering == "rudder":
            raise InvalidValue(
                "vehicle.steering",
                self.vehicle.steering,
                "3D (epsilon_m with 3 values) needs a vehicle that can turn at any speed: expected auto, pivot or holonomic",
            )
        if self.controller.n == 3 and self.autopilot_link.protocol == "imc":
            raise InvalidValue(
                "autopilot_link.uri", self.autopilot_link.uri,
                "3D paths are not flown over IMC yet (a planar path at autopilot_link.imc.depth_m is): "
                "expected a MAVLink connection string for a 3D path (docs/imc.md)",
            )  # fmt: skip
        if self.controller.n == 3:
            self._check_3d()
        if self.team.enabled:
            self._check_team()

    def _check_team(self) -> None:
        """The team's spacing fits the path and its coordination never runs a member backwards (docs/team.md)."""
        t, period = self.team, self.path.gamma_period
        gd = self.controller.gamma_dot_d_m_s
        if t.max_rate_m_s >= gd:
            raise InvalidValue(
                "team.max_rate_m_s", t.max_rate_m_s,
                f"expected less than controller.gamma_dot_d_m_s ({gd:g}): coordination must never stop or reverse a member",
            )  # fmt: skip
        if t.spacing_m is None:
            if period is None and t.members > 1:
                raise InvalidValue(
                    "team.spacing_m", None, f"an open path ({self.path.type}) has no even spacing: give one offset per member"
                )
            return
        if period is not None and not all(0.0 <= x < period for x in t.spacing_m):
            raise InvalidValue(
                "team.spacing_m", list(t.spacing_m), f"expected offsets in [0, {period:.4g}) (the {self.path.type}'s length)"
            )
        if len(set(t.spacing_m)) != len(t.spacing_m):
            raise InvalidValue("team.spacing_m", list(t.spacing_m), "expected a different offset for each member")

    def _check_3d(self) -> None:
        """3D flies the upright frame of docs/3d.md: epsilon along the body x axis, a NED-velocity setpoint."""
        e = self.controller.epsilon_m
        if not (e[0] > 0.0 and e[1] == 0.0 and e[2] == 0.0):
            raise InvalidValue(
                "controller.epsilon_m",
                list(e),
                "3D needs the controlled point straight ahead, [e1, 0, 0] with e1 > 0: the upright body frame "
                "has no roll of its own, and only then does the roll rate not move the point (docs/3d.md)",
            )
        if self.autopilot_link.dialect == "ardupilot":
            raise InvalidValue(
                "autopilot_link.dialect",
                self.autopilot_link.dialect,
                "3D needs a NED-velocity setpoint, but the ardupilot dialect sends a body-frame forward speed "
                "(BODY_NED, no vertical speed): set ned_velocity for ArduSub or ArduCopter, px4 for PX4 (docs/3d.md)",
            )
