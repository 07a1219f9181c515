"""Figures of hysteresis operators: input/output loops, loop width and asymmetry.

matplotlib is imported inside the functions only (Agg-safe object API; nothing calls
``plt.show()``). Every function takes ``ax=None`` and returns the axes (or the figure).
"""

from __future__ import annotations

import os

import numpy as np

from .measurements import LoopCharacteristics, loop_characteristics
from .preisach import PreisachModel

__all__ = [
    "plot_loop",
    "plot_loop_width",
    "plot_asymmetry",
    "plot_loop_characteristics",
    "plot_density",
    "hysteresis_figure",
    "save_readme_figure",
]


def _axes(ax, figsize=(5.0, 4.0)):
    if ax is not None:
        return ax
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    return fig.add_subplot()


def _validate_pair(u, y):
    u = np.asarray(u, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if u.shape != y.shape:
        raise ValueError(f"u and y must have the same shape, got {u.shape} and {y.shape}")
    if u.ndim not in (1, 2):
        raise ValueError(f"u and y must have shape (time,) or (batch, time), got {u.shape}")
    return u, y


def plot_loop(u, y, ax=None, color_by_time=False, label=None, **kwargs):
    """Plot an input/output record as a hysteresis loop (``y`` against ``u``).

    Parameters
    ----------
    u : array_like, shape (T,) or (B, T)
        Input (a batch is drawn as one curve per trajectory).
    y : array_like, shape (T,) or (B, T)
        Output, the shape of ``u``.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure is made if None.
    color_by_time : bool
        Colour the path by sample index (shows the order in which branches are traced).
    label : str, optional
        Legend label.
    **kwargs
        Passed to ``ax.plot`` (with ``color_by_time``, only ``linewidth`` is used).

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn into.

    Raises
    ------
    ValueError
        ``u`` and ``y`` differ in shape, or are not 1-D or 2-D.
    """
    u, y = _validate_pair(u, y)
    ax = _axes(ax)
    if u.ndim == 1:
        u, y = u[None, :], y[None, :]
    for b in range(u.shape[0]):
        if color_by_time and u.shape[1] > 1:
            from matplotlib.collections import LineCollection

            pts = np.stack([u[b], y[b]], axis=1)
            seg = np.stack([pts[:-1], pts[1:]], axis=1)
            lc = LineCollection(seg, array=np.arange(seg.shape[0]), cmap="viridis",
                                linewidths=kwargs.get("linewidth", 1.2))
            ax.add_collection(lc)
            ax.autoscale_view()
        else:
            ax.plot(u[b], y[b], label=label if b == 0 else None, **kwargs)
    ax.set_xlabel("input u")
    ax.set_ylabel("output y")
    ax.grid(True, alpha=0.3)
    if label is not None:
        ax.legend()
    return ax


def plot_loop_width(characteristics, ax=None, **kwargs):
    """Loop width (in % of each loop's output span) against the input amplitude.

    Parameters
    ----------
    characteristics : LoopCharacteristics or PreisachModel
        Computed figures, or a model (then :func:`sim.hysteresis.loop_characteristics` is run).
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure is made if None.
    **kwargs
        Passed to ``ax.plot`` for the width curve.

    Returns
    -------
    matplotlib.axes.Axes
        The axes, with the major-loop width as a dashed reference line and a legend.

    Raises
    ------
    TypeError
        ``characteristics`` is neither a ``LoopCharacteristics`` nor a ``PreisachModel``.
    """
    lc = _characteristics(characteristics)
    ax = _axes(ax)
    ax.plot(lc.amplitudes, 100 * lc.width, marker="o", ms=3, **kwargs)
    ax.axhline(100 * lc.major_width, ls="--", lw=0.8, color="gray",
               label=f"major loop {100 * lc.major_width:.1f} %")
    ax.set_xlabel(f"amplitude a (loops {lc.center:g} ± a)")
    ax.set_ylabel("max. loop width [% of loop span]")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return ax


def plot_asymmetry(characteristics, ax=None, **kwargs):
    """Point-symmetry defect of the centred loops (in % of span) against amplitude.

    Parameters
    ----------
    characteristics : LoopCharacteristics or PreisachModel
        Computed figures, or a model (then :func:`sim.hysteresis.loop_characteristics` is run).
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure is made if None.
    **kwargs
        Passed to ``ax.plot``.

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn into.

    Raises
    ------
    TypeError
        ``characteristics`` is neither a ``LoopCharacteristics`` nor a ``PreisachModel``.
    """
    lc = _characteristics(characteristics)
    ax = _axes(ax)
    ax.plot(lc.amplitudes, 100 * lc.asymmetry, marker="o", ms=3, **kwargs)
    ax.set_xlabel(f"amplitude a (loops {lc.center:g} ± a)")
    ax.set_ylabel("asymmetry [% of loop span]")
    ax.grid(True, alpha=0.3)
    return ax


def plot_loop_characteristics(characteristics, ax=None):
    """Loop width and asymmetry against amplitude on one axes (asymmetry dashed).

    Both in % of each loop's output span; the width curve is :func:`plot_loop_width` (with
    its major-loop reference line).

    Parameters
    ----------
    characteristics : LoopCharacteristics or PreisachModel
        Computed figures, or a model (then :func:`sim.hysteresis.loop_characteristics` is run).
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure is made if None.

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn into.

    Raises
    ------
    TypeError
        ``characteristics`` is neither a ``LoopCharacteristics`` nor a ``PreisachModel``.
    """
    lc = _characteristics(characteristics)
    ax = plot_loop_width(lc, ax=ax, label="width")
    ax.plot(lc.amplitudes, 100 * lc.asymmetry, ls="--", marker="s", ms=3, label="asymmetry")
    ax.set_ylabel("% of loop span")
    ax.legend()
    return ax


def plot_density(model, ax=None):
    """The relay weights on the Preisach half-plane (``alpha`` against ``beta``).

    Relay ``(i, j)`` with ``alpha = t[i] >= beta = t[j]`` is drawn as a cell coloured by its
    weight (the gridded Preisach density, Mayergoyz 1991); the half ``alpha < beta`` is left
    blank. A colour bar is added to the axes' figure.

    Parameters
    ----------
    model : PreisachModel
        The model whose ``weights`` are drawn over its ``thresholds``.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure is made if None.

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn into.

    Raises
    ------
    TypeError
        ``model`` is not a ``PreisachModel``.
    """
    if not isinstance(model, PreisachModel):
        raise TypeError(f"model must be a PreisachModel, got {type(model).__name__}")
    ax = _axes(ax)
    w = np.where(np.tri(model.n, dtype=bool), model.weights, np.nan)
    t = model.thresholds
    mesh = ax.pcolormesh(t, t, w, shading="nearest", cmap="magma")
    ax.figure.colorbar(mesh, ax=ax, label="weight")
    ax.set_xlabel("β (switch-down threshold)")
    ax.set_ylabel("α (switch-up threshold)")
    ax.set_aspect("equal")
    return ax


def _characteristics(obj):
    if isinstance(obj, LoopCharacteristics):
        return obj
    if isinstance(obj, PreisachModel):
        return loop_characteristics(obj)
    raise TypeError("expected LoopCharacteristics or PreisachModel, got "
                    f"{type(obj).__name__}")


def hysteresis_figure(model=None):
    """Three panels for a model: its loops, their width and asymmetry, and its density.

    Panel 1 is the major loop with nested minor loops, panel 2 the loop width and asymmetry
    against amplitude, panel 3 the density on the Preisach half-plane. The input is a cosine from negative saturation: one full cycle with an amplitude of 1.02
    times half the threshold range (the major loop), then decaying (nested minor loops),
    coloured by time (:func:`plot_loop`); then :func:`plot_loop_characteristics` and
    :func:`plot_density`.

    Parameters
    ----------
    model : PreisachModel, optional
        Default: ``PreisachModel.gaussian()``.

    Returns
    -------
    matplotlib.figure.Figure
        A new figure (13 x 4 in, constrained layout); never shown.
    """
    from matplotlib.figure import Figure

    model = PreisachModel.gaussian() if model is None else model
    fig = Figure(figsize=(13.0, 4.0), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3)
    # decaying oscillation from negative saturation: major loop, then nested minor loops
    k = np.arange(6000)
    u = -np.cos(2 * np.pi * k / 1000) * np.where(k < 1000, 1.0, np.exp(-(k - 1000) / 2500))
    rec = model.record(u * (model.thresholds[-1] - model.thresholds[0]) / 2 * 1.02
                       + 0.5 * (model.thresholds[-1] + model.thresholds[0]))
    plot_loop(rec.u, rec.y, ax=ax1, color_by_time=True)
    ax1.set_title("Preisach operator: major and nested minor loops")
    lc = loop_characteristics(model)
    plot_loop_characteristics(lc, ax=ax2)
    ax2.set_title("centred loops: width and asymmetry")
    plot_density(model, ax=ax3)
    ax3.set_title("density on the Preisach half-plane")
    return fig


def save_readme_figure(path="docs/hysteresis_loops.png", model=None, dpi=110):
    """Write :func:`hysteresis_figure` to ``path`` (PNG) and return the path.

    Parameters
    ----------
    path : str or os.PathLike
        Output file; missing parent folders are created. Default: the README figure
        ``docs/hysteresis_loops.png`` (relative to the working directory).
    model : PreisachModel, optional
        Passed to :func:`hysteresis_figure` (default: the Gaussian model).
    dpi : float
        Resolution of the image.

    Returns
    -------
    str or os.PathLike
        ``path``, as given.
    """
    fig = hysteresis_figure(model)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
