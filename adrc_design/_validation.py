"""Shared input validators: clear ``TypeError``/``InvalidParameterError`` naming the parameter and range.

Every public entry point validates with these helpers instead of ``assert`` so that bad input
fails loudly and consistently (the CLI prints the message as one line). Nothing is clamped.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable

from .errors import InvalidParameterError

__all__ = [
    "P_ON_VARIANTS",
    "CONTROLLER_TUNINGS",
    "WC_RULE_RATIO",
    "TD_BANDWIDTH_RATIO",
    "check_int",
    "check_real",
    "check_positive",
    "check_nonzero",
    "check_choice",
    "check_optional_positive",
]

# A design's allowed values and default rules, here without numpy so that the command line's
# options (every verb's --help) can name them; :mod:`adrc_design.design` documents them.
P_ON_VARIANTS = ("estimate", "measured")
CONTROLLER_TUNINGS = ("continuous", "discrete")
WC_RULE_RATIO = 3.0
TD_BANDWIDTH_RATIO = 3.0


def _type_name(value) -> str:
    return type(value).__name__


def check_int(name: str, value, *, minimum: int | None = 1, maximum: int | None = None) -> int:
    """Return ``value`` as ``int`` if it is an integer (not a bool) within range.

    Raises
    ------
    TypeError
        ``value`` is a bool or not an integral number.
    ValueError
        ``value`` is outside ``[minimum, maximum]``.
    """
    rng = _int_range(minimum, maximum)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an int {rng}, got {_type_name(value)} {value!r}")
    value = int(value)
    if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        raise InvalidParameterError(f"{name} must be an int {rng}, got {value}")
    return value


def _int_range(minimum, maximum) -> str:
    if minimum is not None and maximum is not None:
        return f"in [{minimum}, {maximum}]"
    if minimum is not None:
        return f">= {minimum}"
    if maximum is not None:
        return f"<= {maximum}"
    return "(any)"


def check_real(name: str, value, *, what: str = "a finite float") -> float:
    """Return ``value`` as ``float`` if it is a finite real number (not a bool).

    Raises
    ------
    TypeError
        ``value`` is a bool, complex, a string or not a real number.
    ValueError
        ``value`` is NaN or infinite.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be {what}, got {_type_name(value)} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InvalidParameterError(f"{name} must be {what}, got {value}")
    return value


def check_positive(name: str, value) -> float:
    """Finite float > 0 (``TypeError``/``ValueError`` otherwise)."""
    what = "a finite float > 0"
    value = check_real(name, value, what=what)
    if not value > 0.0:
        raise InvalidParameterError(f"{name} must be {what}, got {value}")
    return value


def check_nonzero(name: str, value) -> float:
    """Finite float != 0 (``TypeError``/``ValueError`` otherwise)."""
    what = "a finite nonzero float"
    value = check_real(name, value, what=what)
    if value == 0.0:
        raise InvalidParameterError(f"{name} must be {what}, got {value}")
    return value


def check_optional_positive(name: str, value) -> float | None:
    """``None`` or a finite float > 0."""
    if value is None:
        return None
    what = "None or a finite float > 0"
    value = check_real(name, value, what=what)
    if not value > 0.0:
        raise InvalidParameterError(f"{name} must be {what}, got {value}")
    return value


def check_choice(name: str, value, choices: Iterable[str]) -> str:
    """``value`` must be one of ``choices`` (strings)."""
    choices = tuple(choices)
    if not isinstance(value, str):
        raise TypeError(f"{name} must be one of {choices}, got {_type_name(value)} {value!r}")
    if value not in choices:
        raise InvalidParameterError(f"{name} must be one of {choices}, got {value!r}")
    return value
