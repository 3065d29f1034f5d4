"""Configuration: YAML -> frozen, validated :class:`Config`; the public API of the configuration.

``schema`` holds the root :class:`Config`; the daemon's sections are ``law`` (controller, path),
``estimator`` (and the per-feed defaults), ``links`` (target and autopilot links), ``daemon``
(safety, daemon, vehicle), ``motion``, ``imc`` and ``team``; ``sim`` the simulators' sections,
``loader`` the YAML -> dataclass walk and its errors, ``checks`` the shared value checks.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rmpf_link.config.daemon import DaemonConfig, SafetyConfig, VehicleConfig
from rmpf_link.config.estimator import EstimatorConfig
from rmpf_link.config.law import ControllerConfig, LimitsConfig, ObserverConfig, PathConfig, TargetBoundsConfig
from rmpf_link.config.links import AutopilotLinkConfig, TargetLinkConfig
from rmpf_link.config.loader import ConfigError, InvalidValue, build, load_yaml, to_dict
from rmpf_link.config.schema import Config
from rmpf_link.config.sim import DemoConfig, TargetSimConfig, VehicleSimConfig

__all__ = [
    "AutopilotLinkConfig",
    "Config",
    "ConfigError",
    "ControllerConfig",
    "DaemonConfig",
    "DemoConfig",
    "EstimatorConfig",
    "InvalidValue",
    "LimitsConfig",
    "ObserverConfig",
    "PathConfig",
    "SafetyConfig",
    "TargetBoundsConfig",
    "TargetLinkConfig",
    "TargetSimConfig",
    "VehicleConfig",
    "VehicleSimConfig",
    "config_from_dict",
    "load_config",
    "to_dict",
]


def config_from_dict(data: dict[str, Any], source: str = "<dict>") -> Config:
    """Build and validate a :class:`Config` from plain data (missing keys take defaults)."""
    return build(Config, data, source=source)


def load_config(path: str | Path | None = None) -> Config:
    """Load a YAML file into a :class:`Config`; ``None`` gives the defaults.

    Raises :class:`ConfigError` naming the file, the key, what was found and what is allowed.
    """
    if path is None:
        return Config()
    return config_from_dict(load_yaml(path), source=str(path))
