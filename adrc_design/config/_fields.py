"""Readers of TOML values with uniform messages naming the key path (``design.wo``)."""

from __future__ import annotations

import math
from collections.abc import Mapping

from adrc_design.errors import ConfigError
from adrc_design.paper import constants as _paper

__all__ = ["DEFAULT_H", "check_keys", "get_number", "get_str", "get_bool", "get_number_list"]

#: the sample time of a case whose [design] gives none (the built-in case's): a continuous
#: design's time domain runs its discrete implementation at this h
DEFAULT_H = _paper.H


def _key(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def check_keys(table: Mapping, allowed, path: str) -> None:
    """Raise ConfigError for any key of ``table`` not in ``allowed``."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path} must be a table, got {type(table).__name__}")
    allowed = tuple(allowed)
    for k in table:
        if k not in allowed:
            raise ConfigError(
                f"unknown key {_key(path, k)!r} (allowed in [{path}]: {', '.join(allowed)})"
            )


_MISSING = object()


def _absent(name: str, default):
    """The default of an absent key, or the error naming it when it has none."""
    if default is _MISSING:
        raise ConfigError(f"missing key {name!r}")
    return default


def get_number(table: Mapping, key: str, path: str, default=_MISSING, *, integer: bool = False,
               positive: bool = False, minimum: float | None = None, nonzero: bool = False):
    """Read a finite number (or integer) with range checks; ``default`` if absent.

    Raises
    ------
    ConfigError
        Absent without default, wrong type, non-finite or out of range; names the key path.
    """
    name = _key(path, key)
    if key not in table:
        return _absent(name, default)
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"{name} must be {kind}, got {v!r}")
    if integer and not isinstance(v, int):
        raise ConfigError(f"{name} must be an integer, got {v!r}")
    if not math.isfinite(v):
        raise ConfigError(f"{name} must be finite, got {v!r}")
    if positive and not v > 0:
        raise ConfigError(f"{name} must be > 0, got {v!r}")
    if minimum is not None and v < minimum:
        raise ConfigError(f"{name} must be >= {minimum}, got {v!r}")
    if nonzero and v == 0:
        raise ConfigError(f"{name} must be non-zero, got {v!r}")
    return int(v) if integer else float(v)


def get_str(table: Mapping, key: str, path: str, default=_MISSING, *, choices=None) -> str:
    """Read a string, optionally one of ``choices``; ``default`` if absent."""
    name = _key(path, key)
    if key not in table:
        return _absent(name, default)
    v = table[key]
    if not isinstance(v, str):
        raise ConfigError(f"{name} must be a string, got {v!r}")
    if choices is not None and v not in choices:
        raise ConfigError(f"{name} must be one of {', '.join(map(repr, choices))}, got {v!r}")
    return v


def get_bool(table: Mapping, key: str, path: str, default=_MISSING) -> bool:
    """Read a TOML boolean (``true``/``false``); ``default`` if absent."""
    name = _key(path, key)
    if key not in table:
        return _absent(name, default)
    v = table[key]
    if not isinstance(v, bool):
        raise ConfigError(f"{name} must be true or false, got {v!r}")
    return v


def get_number_list(table: Mapping, key: str, path: str, default=_MISSING, *,
                    min_len: int = 1) -> tuple[float, ...]:
    """Read a list of finite numbers (at least ``min_len``)."""
    name = _key(path, key)
    if key not in table:
        return _absent(name, default)
    v = table[key]
    if not isinstance(v, list) or len(v) < min_len:
        raise ConfigError(f"{name} must be a list of at least {min_len} numbers, got {v!r}")
    out = []
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise ConfigError(f"{name}[{i}] must be a finite number, got {x!r}")
        out.append(float(x))
    return tuple(out)


