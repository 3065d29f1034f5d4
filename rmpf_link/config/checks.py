"""The value checks the sections' ``__post_init__`` share; each raises :class:`InvalidValue`."""

from __future__ import annotations

from rmpf_link.config.loader import InvalidValue


def positive(name: str, value: float) -> None:
    """``value`` > 0 (NaN fails), else :class:`InvalidValue` for the key ``name``."""
    if not value > 0.0:
        raise InvalidValue(name, value, "expected a number > 0")


def non_negative(name: str, value: float) -> None:
    """``value`` >= 0 (NaN fails), else :class:`InvalidValue` for the key ``name``."""
    if not value >= 0.0:
        raise InvalidValue(name, value, "expected a number >= 0")
