"""Readers of TOML values with uniform messages naming the key path (``design.wo``).

Every reader refuses a value it cannot hold before converting it: an integer beyond 64 bits
(TOML's integers are 64-bit; a longer one would overflow the float conversion), a list longer
than :data:`MAX_LIST_LENGTH` (or the caller's bound). A refusal prints the value as written
with enough digits to tell it from the limit it breaks (:func:`adrc_design.limits.shown`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from adrc_design.errors import ConfigError
from adrc_design.limits import shown
from adrc_design.paper import constants as _paper

__all__ = ["DEFAULT_H", "INT_LIMIT", "MAX_LIST_LENGTH", "check_keys", "get_number", "get_str",
           "get_bool", "get_number_list", "check_integer_size"]

#: TOML integers are 64-bit: a value must lie in [-INT_LIMIT, INT_LIMIT - 1]
INT_LIMIT = 2**63
#: the longest list of numbers a key takes unless its reader says less
MAX_LIST_LENGTH = 10_000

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


def check_integer_size(name: str, v) -> None:
    """Refuse an integer beyond 64 bits (before anything converts it to a float).

    Raises
    ------
    ConfigError
        ``v`` is an int outside ``[-2^63, 2^63 - 1]``; names ``name``.
    """
    if isinstance(v, int) and not isinstance(v, bool) and not -INT_LIMIT <= v < INT_LIMIT:
        raise ConfigError(f"{name} = {shown(v)} is beyond a 64-bit integer (TOML integers lie "
                          "in -2^63 ... 2^63 - 1)")


def get_number(table: Mapping, key: str, path: str, default=_MISSING, *, integer: bool = False,
               positive: bool = False, minimum: float | None = None,
               maximum: float | None = None, nonzero: bool = False):
    """Read a finite number (or integer) with range checks; ``default`` if absent.

    Raises
    ------
    ConfigError
        Absent without default, wrong type, an integer beyond 64 bits, non-finite or out of
        range (``minimum``/``maximum`` inclusive); names the key path.
    """
    name = _key(path, key)
    if key not in table:
        return _absent(name, default)
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"{name} must be {kind}, got {v!r}")
    check_integer_size(name, v)
    if integer and not isinstance(v, int):
        raise ConfigError(f"{name} must be an integer, got {v!r}")
    if not math.isfinite(v):
        raise ConfigError(f"{name} must be finite, got {v!r}")
    if positive and not v > 0:
        raise ConfigError(f"{name} must be > 0, got {shown(v, 0.0)}")
    if minimum is not None and v < minimum:
        raise ConfigError(f"{name} must be >= {minimum:g}, got {shown(v, minimum)}")
    if maximum is not None and v > maximum:
        raise ConfigError(f"{name} must be <= {maximum:g}, got {shown(v, maximum)}")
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
                    min_len: int = 1, max_len: int = MAX_LIST_LENGTH) -> tuple[float, ...]:
    """Read a list of finite numbers (``min_len`` ... ``max_len`` of them)."""
    name = _key(path, key)
    if key not in table:
        return _absent(name, default)
    v = table[key]
    if not isinstance(v, list) or len(v) < min_len:
        raise ConfigError(f"{name} must be a list of at least {min_len} numbers, got "
                          f"{_brief(v)}")
    if len(v) > max_len:
        raise ConfigError(f"{name} has {len(v):,} entries; it takes at most {max_len:,}")
    out = []
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ConfigError(f"{name}[{i}] must be a finite number, got {x!r}")
        check_integer_size(f"{name}[{i}]", x)
        if not math.isfinite(x):
            raise ConfigError(f"{name}[{i}] must be a finite number, got {x!r}")
        out.append(float(x))
    return tuple(out)


def _brief(v) -> str:
    text = repr(v)
    return text if len(text) <= 80 else text[:60] + f"... ({type(v).__name__})"
