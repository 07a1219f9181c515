"""First-order reversal curves (FORCs) on a threshold grid, and the Everett function they give.

A FORC rises from negative saturation to a reversal input and then descends; on a grid of
thresholds the canonical inputs are the level midpoints (:func:`forc_inputs`), which never sit on
a threshold. The Everett function follows from the FORC outputs ``f`` as
``E(M, m) = (f(M, M) - f(M, m)) / 2`` (Mayergoyz 1991, the identification of the Preisach model
from first-order reversal curves); the relay weights are its mixed second differences
(:func:`sim.hysteresis.weights_from_everett`).

:meth:`sim.hysteresis.PreisachModel.from_forc` identifies a model from :class:`ForcData`;
:func:`sim.hysteresis.measure_forc` simulates the measurement on a model (it lives in
:mod:`sim.hysteresis.measurements`, above the model, so that this module stays below it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._common import check_finite, grid_range, real_array, thresholds_array

__all__ = ["ForcData", "forc_inputs", "everett_from_forc"]


@dataclass(frozen=True)
class ForcData:
    """First-order reversal curves on the levels of a threshold grid.

    Parameters
    ----------
    thresholds : numpy.ndarray, shape (N,)
        Relay thresholds of the grid the curves were taken on.
    reversal_inputs : numpy.ndarray, shape (N,)
        FORC ``i`` rises from negative saturation to ``reversal_inputs[i]`` (just above
        ``t[i]``: the canonical input of level ``i + 1``).
    descent_inputs : numpy.ndarray, shape (N + 1,)
        It then descends through ``descent_inputs[j]`` for ``j = i + 1, i, ..., 0``
        (``descent_inputs[j]`` is the canonical input of level ``j``; ``j = i + 1`` is the
        reversal point itself).
    outputs : numpy.ndarray, shape (N, N + 1)
        ``outputs[i, j]`` = output at ``descent_inputs[j]`` on FORC ``i`` (NaN for ``j > i + 1``).
    """

    thresholds: np.ndarray
    reversal_inputs: np.ndarray
    descent_inputs: np.ndarray
    outputs: np.ndarray


def forc_inputs(thresholds):
    """Canonical FORC inputs of a grid: the level midpoints.

    ``descent_inputs[j]`` is the midpoint of level ``j`` (``[t[j-1], t[j])``; the outer levels
    extend half a spacing beyond the grid) and ``reversal_inputs[i] = descent_inputs[i + 1]``.

    Parameters
    ----------
    thresholds : array_like, shape (N,)
        Strictly increasing, finite relay thresholds.

    Returns
    -------
    reversal_inputs : numpy.ndarray, shape (N,)
        Reversal input of each FORC.
    descent_inputs : numpy.ndarray, shape (N + 1,)
        Canonical input of each level.

    Raises
    ------
    TypeError
        ``thresholds`` is not an array of real numbers.
    ValueError
        ``thresholds`` is not 1-D, not finite or not strictly increasing.
    """
    t = thresholds_array(thresholds)
    lo, hi = grid_range(t)
    # keep in sync with the compiled `level_input` in sim/hysteresis/_kernels.py (the same
    # midpoints; tests/test_preisach_njit.py compares them)
    mids = np.concatenate([[lo], 0.5 * (t[:-1] + t[1:]), [hi]])
    return mids[1:].copy(), mids


def everett_from_forc(forc):
    """Everett table from first-order reversal curves (Mayergoyz 1991).

    ``E[i + 1, j] = (f[i, i + 1] - f[i, j]) / 2`` for ``j <= i``: half the output drop along FORC
    ``i`` from its reversal point down to level ``j``. Exact for FORCs of a model on the same
    grid measured at the canonical inputs (:func:`forc_inputs`).

    Parameters
    ----------
    forc : ForcData
        Curves on ``N`` thresholds; only ``outputs[i, :i + 2]`` is read.

    Returns
    -------
    numpy.ndarray, shape (N + 1, N + 1)
        The Everett table (zero on and above the diagonal), as
        :func:`sim.hysteresis.everett_table` lays it out.

    Raises
    ------
    TypeError
        ``forc`` is not a :class:`ForcData`, or its arrays are not real numbers.
    ValueError
        The thresholds are not strictly increasing and finite, ``outputs`` does not have shape
        ``(N, N + 1)``, or a value that is read is not finite.
    """
    if not isinstance(forc, ForcData):
        raise TypeError(f"forc must be a ForcData, got {type(forc).__name__}")
    t = thresholds_array(forc.thresholds)
    n = t.shape[0]
    f = real_array(forc.outputs, "forc.outputs")
    if f.shape != (n, n + 1):
        raise ValueError(f"forc.outputs must have shape (N, N + 1) = ({n}, {n + 1}), "
                         f"got {f.shape}")
    e = np.zeros((n + 1, n + 1))
    for i in range(n):
        row = f[i, :i + 2]
        check_finite(row, f"forc.outputs[{i}, :{i + 2}]")
        e[i + 1, :i + 1] = 0.5 * (row[i + 1] - row[:i + 1])
    return e
