"""Simulated measurements on a Preisach model: first-order reversal curves and centred loops.

:func:`measure_forc` records the FORCs of a model at the canonical inputs of its grid (the data
:meth:`sim.hysteresis.PreisachModel.from_forc` identifies a model from);
:func:`loop_characteristics` measures the width and asymmetry of centred minor loops, the
"figures" by which a hysteresis is usually described (the paper's piezo actuator: "at times
20 % or more" of the range).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._common import check_finite, grid_range, real_array
from .forc import ForcData, forc_inputs
from .preisach import PreisachModel

__all__ = ["LoopCharacteristics", "measure_forc", "loop_characteristics"]


@dataclass(frozen=True)
class LoopCharacteristics:
    """Width and asymmetry of centred minor loops ``center +- a`` of a model.

    Parameters
    ----------
    amplitudes : numpy.ndarray
        Input amplitudes ``a`` of the loops.
    width : numpy.ndarray
        Maximal vertical width of each loop (descending minus ascending branch at equal input)
        divided by the loop's output span ``y(center + a) - y(center - a)``.
    asymmetry : numpy.ndarray
        Point-symmetry defect of each loop: the largest
        ``|(y_up(center + d) - y_bottom) - (y_top - y_down(center - d))|`` over ``d``, divided by
        the span (0 for a loop symmetric about its centre).
    center : float
        Centre input of the loops.
    major_width : float
        ``width`` of the major (saturated) loop: the model's headline hysteresis.
    """

    amplitudes: np.ndarray
    width: np.ndarray
    asymmetry: np.ndarray
    center: float
    major_width: float

    def plot(self, ax=None):
        """Loop width and asymmetry against amplitude.

        Draws with :func:`sim.hysteresis.plots.plot_loop_characteristics`.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw into; a new figure is made if None.

        Returns
        -------
        matplotlib.axes.Axes
            The axes drawn into.
        """
        # plots imports this module: importing it at call time avoids the cycle
        from .plots import plot_loop_characteristics

        return plot_loop_characteristics(self, ax=ax)


def measure_forc(model):
    """Simulated FORC measurement of a model at the canonical inputs (:func:`forc_inputs`).

    Parameters
    ----------
    model : PreisachModel
        The model to measure (its own state is not involved: every curve starts from negative
        saturation).

    Returns
    -------
    ForcData

    Raises
    ------
    TypeError
        ``model`` is not a :class:`~sim.hysteresis.PreisachModel`.
    """
    if not isinstance(model, PreisachModel):
        raise TypeError(f"model must be a PreisachModel, got {type(model).__name__}")
    n = model.n
    rev, desc = forc_inputs(model.thresholds)
    out = np.full((n, n + 1), np.nan)
    # one batch trajectory per FORC: up to the reversal input, then down through the levels
    # (each padded with its own reversal value so every row has the same length)
    u = np.empty((n, n + 2))
    for i in range(n):
        path = np.concatenate([[rev[i]], desc[i + 1::-1]])
        u[i, :] = np.concatenate([path, np.full(n + 2 - path.shape[0], path[-1])])
    y = model.apply(u, model.new_state(batch=n))
    for i in range(n):
        # y[i, 1 + (i + 1 - j)] is the output at desc[j]
        js = np.arange(i + 2)
        out[i, js] = y[i, 1 + (i + 1 - js)]
    return ForcData(model.thresholds.copy(), rev, desc, out)


def loop_characteristics(model, amplitudes=None, center=0.0):
    """Width and asymmetry of centred loops ``center +- a`` (the model's "figures").

    Each loop is traced after one full cycle (``center + a -> center - a``, then up and down
    again; by return-point memory the loop is then periodic), sampling the branches at the
    level midpoints inside the loop (never on a threshold).

    Parameters
    ----------
    model : PreisachModel
        The model to measure.
    amplitudes : array_like, optional
        Input amplitudes (> 0). Default: 24 distances from ``center`` to level midpoints, up to
        the major (saturating) loop. (A loop end exactly on a threshold counts as above it, by
        the threshold convention, which makes that loop asymmetric by one cell.)
    center : float
        Centre input of the loops.

    Returns
    -------
    LoopCharacteristics

    Raises
    ------
    TypeError
        ``model`` is not a :class:`~sim.hysteresis.PreisachModel`, or ``amplitudes`` is not
        real.
    ValueError
        ``center`` is not finite, or an amplitude is not finite and > 0.
    """
    if not isinstance(model, PreisachModel):
        raise TypeError(f"model must be a PreisachModel, got {type(model).__name__}")
    if not np.isfinite(center):
        raise ValueError(f"center must be finite, got {center!r}")
    lo, hi = grid_range(model.thresholds)
    a_major = max(hi - center, center - lo)
    _, mids = forc_inputs(model.thresholds)
    if amplitudes is None:
        # distances to level midpoints, so the loop ends never sit on a threshold (where the
        # threshold convention would make an otherwise symmetric loop asymmetric by one cell)
        cand = np.unique(np.round(np.abs(mids - center), 12))
        cand = cand[cand > 0]
        amps = cand[np.unique(np.linspace(0, cand.size - 1, 24).round().astype(int))]
    else:
        amps = real_array(amplitudes, "amplitudes").ravel()
        check_finite(amps, "amplitudes")
        if (amps <= 0).any():
            raise ValueError("amplitudes must be > 0")
    widths = np.empty(amps.shape[0])
    asym = np.empty(amps.shape[0])
    for n_a, a in enumerate(amps):
        widths[n_a], asym[n_a] = _one_loop(model, center, a, mids)
    major_w, _ = _one_loop(model, center, a_major, mids)
    return LoopCharacteristics(amps, widths, asym, float(center), float(major_w))


def _one_loop(model, c, a, mids):
    inner = mids[(mids > c - a) & (mids < c + a)]
    pts = np.concatenate([[c - a], inner, [c + a]])
    mirror = (2 * c - pts)[::-1]  # ascending order again
    mirror = mirror[(mirror > c - a) & (mirror < c + a)]
    mirror = np.concatenate([[c - a], mirror, [c + a]])
    state = model.new_state()
    model.apply(np.array([c + a, c - a]), state)   # one cycle: now at the loop's bottom
    top_state = state.copy()
    model.apply(np.array([c + a]), top_state)        # ... and its top
    y_up = model.apply(pts, state.copy())
    y_dn = model.apply(pts[::-1], top_state.copy())[::-1]
    y_dn_m = model.apply(mirror[::-1], top_state.copy())[::-1]  # descending at mirrored inputs
    y_bot, y_top = y_up[0], y_up[-1]
    span = y_top - y_bot
    if not span > 0:
        return np.nan, np.nan
    width = float(np.max(y_dn - y_up)) / span
    # y_up at c + d against y_dn at c - d: mirror[::-1] holds c - d for d = pts - c
    # (only defined where both sample sets are mirror images, i.e. symmetric level grids)
    if mirror.shape[0] == pts.shape[0] and np.allclose(mirror, (2 * c - pts)[::-1], atol=1e-12):
        asym = float(np.max(np.abs((y_up - y_bot) - (y_top - y_dn_m[::-1])))) / span
    else:
        # asymmetric sampling: compare on the union by holding the branches piecewise constant
        grid = np.union1d(pts, mirror)
        up_g = y_up[np.clip(np.searchsorted(pts, grid, side="right") - 1, 0, pts.size - 1)]
        dn_g = y_dn_m[np.clip(np.searchsorted(mirror, 2 * c - grid, side="right") - 1, 0,
                              mirror.size - 1)]
        asym = float(np.max(np.abs((up_g - y_bot) - (y_top - dn_g)))) / span
    return width, asym
