"""The engine for a configuration's autopilot link: MAVLink (ArduPilot, PX4) or IMC (a DUNE vehicle)."""

from __future__ import annotations

from rmpf_link.config import Config
from rmpf_link.guidance.engine_base import EngineBase


def make_engine(cfg: Config, hmac_key: bytes | None = None, auto_engage: bool | None = None,
                team_key: bytes | None = None, imc_services: str = "") -> EngineBase:  # fmt: skip
    """The engine for ``autopilot_link.uri``: :class:`DuneEngine` for ``imc+udp://``, else :class:`DaemonEngine`.

    ``imc_services``: this daemon's IMC service URL (``imc+udp://IP:PORT/``), which its Announce carries.
    Each engine is imported only when chosen (a MAVLink daemon loads no IMC, an IMC one no pymavlink client).
    """
    if cfg.autopilot_link.protocol == "imc":
        from rmpf_link.guidance.dune_engine import DuneEngine

        return DuneEngine(cfg, hmac_key, auto_engage, team_key, services=imc_services)
    from rmpf_link.guidance.engine import DaemonEngine

    return DaemonEngine(cfg, hmac_key, auto_engage, team_key)
