"""Private helpers shared by the hysteresis modules: input checks, the input range of a threshold
grid, and lazy access to the compiled kernels."""

from __future__ import annotations

import numpy as np

__all__ = ["real_array", "check_finite", "signal", "thresholds_array", "readonly", "grid_range",
           "kernels"]


def kernels():
    """The compiled kernel module :mod:`sim.hysteresis._kernels`, imported on first use.

    Importing :mod:`sim` or :mod:`sim.hysteresis` must not import numba or compile anything, so
    every caller reaches the kernels through this function.

    Returns
    -------
    module
        :mod:`sim.hysteresis._kernels`.
    """
    from . import _kernels

    return _kernels


def real_array(x, name):
    """``x`` as a float64 array (no copy for float64 input).

    Parameters
    ----------
    x : array_like
        Real numbers (integers, floats or booleans).
    name : str
        Parameter name for the error message.

    Returns
    -------
    numpy.ndarray
        float64.

    Raises
    ------
    TypeError
        ``x`` is not an array of real numbers.
    """
    try:
        a = np.asarray(x)
    except Exception as exc:  # pragma: no cover - exotic objects
        raise TypeError(f"{name} must be an array of real numbers") from exc
    if a.dtype == object or not (np.issubdtype(a.dtype, np.integer) or
                                 np.issubdtype(a.dtype, np.floating) or a.dtype == bool):
        raise TypeError(f"{name} must be an array of real numbers, got dtype {a.dtype}")
    return np.asarray(a, dtype=np.float64)  # no copy for float64 input


def check_finite(a, name):
    """Raise unless every entry of ``a`` is finite.

    Parameters
    ----------
    a : numpy.ndarray
        Float array to check.
    name : str
        Parameter name for the error message.

    Raises
    ------
    ValueError
        An entry is NaN or infinite (the message names the first one).
    """
    # one pass without a temporary: any NaN/inf makes the sum non-finite; only then (or on an
    # overflowing sum of finite values) locate the offending entry
    if a.size and np.isfinite(np.add.reduce(a, axis=None)):
        return
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = idx[0] if len(idx) == 1 else idx
        raise ValueError(f"{name} must be finite (no NaN or inf); entry {where} is {a[idx]}")


def signal(u, name="u"):
    """A finite input record of shape ``(T,)`` or ``(B, T)`` as float64.

    Parameters
    ----------
    u : array_like
        The record.
    name : str
        Parameter name for the error message.

    Returns
    -------
    numpy.ndarray
        float64, the shape of ``u``.

    Raises
    ------
    TypeError
        ``u`` is not an array of real numbers.
    ValueError
        ``u`` is not 1-D or 2-D, or not finite.
    """
    a = real_array(u, name)
    if a.ndim not in (1, 2):
        raise ValueError(f"{name} must have shape (time,) or (batch, time), got shape {a.shape}")
    check_finite(a, name)
    return a


def thresholds_array(thresholds):
    """Strictly increasing, finite relay thresholds as a C-contiguous float64 array.

    Parameters
    ----------
    thresholds : array_like, shape (N,)
        At least one value.

    Returns
    -------
    numpy.ndarray, shape (N,)

    Raises
    ------
    TypeError
        Not an array of real numbers.
    ValueError
        Not 1-D with at least one value, not finite, or not strictly increasing.
    """
    t = real_array(thresholds, "thresholds")
    if t.ndim != 1 or t.shape[0] < 1:
        raise ValueError(f"thresholds must be a 1-D array of at least 1 value, got shape {t.shape}")
    check_finite(t, "thresholds")
    d = np.diff(t)
    if (d <= 0).any():
        k = int(np.flatnonzero(d <= 0)[0])
        raise ValueError(
            "thresholds must be strictly increasing; "
            f"thresholds[{k}] = {t[k]!r} >= thresholds[{k + 1}] = {t[k + 1]!r}")
    return np.ascontiguousarray(t)


def readonly(a):
    """A read-only float64 copy of ``a``.

    Parameters
    ----------
    a : array_like
        Values to copy.

    Returns
    -------
    numpy.ndarray
        float64, not writeable.
    """
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


def grid_range(t):
    """Inputs of the lowest and highest level: one half-spacing outside the grid.

    A single threshold gets ``t[0] -+ 1``. The compiled ``level_input`` uses the same rule.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Strictly increasing thresholds (not checked).

    Returns
    -------
    tuple of float
        ``(low, high)``.
    """
    if t.shape[0] == 1:
        return t[0] - 1.0, t[0] + 1.0
    return t[0] - 0.5 * (t[1] - t[0]), t[-1] + 0.5 * (t[-1] - t[-2])
