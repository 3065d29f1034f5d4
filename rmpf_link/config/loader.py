"""YAML -> frozen, validated dataclasses.

The loader walks a dataclass's type hints: nested dataclasses, ``float``, ``int``,
``bool``, ``str``, ``Literal[...]``, ``tuple[float, ...]`` / ``tuple[T, ...]`` and
``X | None``. Unknown keys, wrong types and the values each section's
``__post_init__`` rejects (by raising :class:`InvalidValue`) become a
:class:`ConfigError` naming the file, the dotted key, what was found and what is
allowed.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args, get_origin, get_type_hints

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value is wrong: says which file, which key, what, and what is allowed."""

    def __init__(self, source: str, key: str, found: object, allowed: str) -> None:
        self.source = source
        self.key = key
        self.found = found
        self.allowed = allowed
        super().__init__(f"{source}: {key or '<root>'}: found {found!r}; {allowed}")


class InvalidValue(ValueError):
    """Raised by a section's validation: ``field`` (relative dotted key), ``found``, ``allowed``."""

    def __init__(self, field: str, found: object, allowed: str) -> None:
        self.field = field
        self.found = found
        self.allowed = allowed
        super().__init__(f"{field}: found {found!r}; {allowed}")


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _type_name(tp: Any) -> str:
    origin = get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in get_args(tp))
    if origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_type_name(args[0])}"
        return "a list of " + str(len(args)) + " values (" + ", ".join(_type_name(a) for a in args) + ")"
    if tp is type(None):
        return "null"
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(tp, str(tp))


def _convert(value: Any, tp: Any, key: str, source: str) -> Any:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if value is None:
            value = {}
        if not isinstance(value, dict):
            raise ConfigError(source, key, value, "expected a mapping")
        return build(tp, value, source=source, prefix=key)
    if origin in (typing.Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, key, source)
            except ConfigError as exc:
                errors.append(exc)
        if len(errors) == 1:
            raise errors[0]
        raise ConfigError(source, key, value, "expected " + _type_name(tp))
    if origin is Literal:
        allowed = get_args(tp)
        if value not in allowed or isinstance(value, bool) != any(isinstance(a, bool) for a in allowed):
            raise ConfigError(source, key, value, "expected " + _type_name(tp))
        return value
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(source, key, value, "expected " + _type_name(tp))
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{key}[{i}]", source) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(source, key, value, "expected " + _type_name(tp))
        return tuple(_convert(v, a, f"{key}[{i}]", source) for i, (v, a) in enumerate(zip(value, args)))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(source, key, value, "expected true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(source, key, value, "expected an integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(source, key, value, "expected a number")
        out = float(value)
        if not math.isfinite(out):
            raise ConfigError(source, key, value, "expected a finite number")
        return out
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(source, key, value, "expected a string")
        return value
    raise TypeError(f"unsupported config type {tp!r} at {key}")  # a schema bug, not a user error


def build(cls: type[T], data: dict[str, Any], source: str = "<dict>", prefix: str = "") -> T:
    """Build dataclass ``cls`` from a mapping, validating every key (see module doc)."""
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for k in data:
        if k not in fields:
            allowed = ", ".join(sorted(fields))
            raise ConfigError(source, _join(prefix, str(k)), k, f"unknown key; allowed keys here: {allowed}")
    kwargs = {k: _convert(v, hints[k], _join(prefix, k), source) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except InvalidValue as exc:
        raise ConfigError(source, _join(prefix, exc.field), exc.found, exc.allowed) from None


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping; a missing file or a YAML syntax error is a :class:`ConfigError`."""
    import yaml  # only when a file is read: the built-in defaults need no YAML parser

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(str(p), "", None, f"cannot read the file ({exc.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(str(p), "", "invalid YAML", str(exc).replace("\n", " ")) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(str(p), "", type(data).__name__, "expected a mapping of sections at the top level")
    return data


def to_dict(obj: Any) -> Any:
    """A config value as plain YAML-able data (tuples become lists)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple):
        return [to_dict(v) for v in obj]
    return obj
