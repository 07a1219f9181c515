"""Margins and noise gain over a grid of one design parameter.

The studies are generic: :func:`sweep` takes any ``build(value) -> Loops``; the wrappers
:func:`study_k`, :func:`study_b_ratio` and :func:`study_sample_time` cover the three studies of
an LADRC design (k = ω_o/ω_c, plant-gain mismatch b/b0, ω_o h), taking a controller factory so
that :mod:`analysis` stays independent of how controllers are designed.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from analysis.loops import Loops, loops
from analysis.margins import Margins, json_safe, margins

__all__ = ["MarginStudy", "study_b_ratio", "study_k", "study_sample_time", "sweep"]

_FIELDS = (
    "phase_margin_deg",
    "crossover_rad_s",
    "gain_margin_decrease_db",
    "gain_margin_increase_db",
    "delay_margin_s",
    "ms",
    "mt",
    "noise_gain_peak",
    "noise_gain_hf",
    "b_ratio_low",
    "b_ratio_high",
)


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class MarginStudy:
    """Margins over a parameter grid (NaN where a quantity does not exist).

    Attributes
    ----------
    parameter : str
        Short name of the swept parameter (``"k"``, ``"b_ratio"``, ``"wo_h"``, ...).
    label : str
        Axis label.
    values : ndarray
        The grid.
    stable : ndarray of bool
        Closed-loop stability at each value (from the closed-loop poles); False where it is
        numerically unreliable.
    phase_margin_deg, crossover_rad_s, gain_margin_decrease_db, gain_margin_increase_db,
    delay_margin_s, ms, mt, noise_gain_peak, noise_gain_hf, b_ratio_low, b_ratio_high : ndarray
        As in :class:`analysis.margins.Margins` (decrease/increase margins: the ones nearest
        0 dB; ``b_ratio_*``: ends of the stable plant-gain interval, NaN if unstable).
    marker : float or None
        A value to mark in plots (e.g. the design's choice).
    margins : tuple of Margins
        The full results.
    reliable : ndarray of bool
        ``Margins.reliable`` at each value (all True when not given).
    """

    parameter: str
    label: str
    values: np.ndarray
    stable: np.ndarray
    phase_margin_deg: np.ndarray
    crossover_rad_s: np.ndarray
    gain_margin_decrease_db: np.ndarray
    gain_margin_increase_db: np.ndarray
    delay_margin_s: np.ndarray
    ms: np.ndarray
    mt: np.ndarray
    noise_gain_peak: np.ndarray
    noise_gain_hf: np.ndarray
    b_ratio_low: np.ndarray
    b_ratio_high: np.ndarray
    marker: float | None = None
    margins: tuple = field(default=(), repr=False, compare=False)
    reliable: np.ndarray | None = None

    def __post_init__(self):
        if self.reliable is None:
            object.__setattr__(self, "reliable", np.ones(np.shape(self.values), dtype=bool))

    def to_dict(self) -> dict:
        """JSON-safe dict of the arrays (NaN -> None, inf -> "inf").

        Returns
        -------
        dict
        """
        d = {"parameter": self.parameter, "label": self.label,
             "values": self.values, "stable": self.stable, "reliable": self.reliable,
             "marker": self.marker}
        d.update({f: getattr(self, f) for f in _FIELDS})
        return json_safe(d)

    def plot(self, ax=None, *, noise_unit: float = 1.0, noise_label: str = "peak |C S|"):
        """Curves of the margins, peaks and noise gain against the parameter.

        Points with an unstable closed loop are left out of the curves (their "margins" are
        not margins) and shaded; so are points whose stability is numerically unreliable.

        Parameters
        ----------
        ax : sequence of 3 matplotlib Axes, optional
            (margins, peaks, noise) axes; a new figure when None.
        noise_unit : float, optional
            Divide the noise gain by this (e.g. ``wc**2 / b0`` for a scale-free curve).
        noise_label : str, optional
            Label of the noise-gain axis.

        Returns
        -------
        matplotlib.figure.Figure
        """
        if ax is None:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(11.0, 4.2), layout="constrained")
            axs = fig.subplots(1, 3)
        else:
            axs = list(ax)
            if len(axs) != 3:
                raise TypeError("ax must be None or a sequence of 3 Axes")
            fig = axs[0].figure
        x = self.values
        log = bool(np.all(x > 0) and x.max() / x.min() > 20)
        a0, a1, a2 = axs

        def ok(v):  # margins of an unstable loop are not margins: leave those points out
            return np.where(self.stable & self.reliable, v, np.nan)

        a0.plot(x, ok(self.phase_margin_deg), color="C0", label="PM (deg)")
        a0.plot(x, ok(self.gain_margin_increase_db), color="C1", label="GM increase (dB)")
        a0.plot(x, ok(-self.gain_margin_decrease_db), color="C3",
                label="|GM decrease| (dB)")
        a0.axhline(0.0, color="0.5", lw=0.7)
        a0.set_title("margins", fontsize=10)
        a1.plot(x, ok(self.ms), color="C0", label="Ms")
        a1.plot(x, ok(self.mt), color="C1", label="Mt")
        a1.set_title("sensitivity peaks", fontsize=10)
        a2.plot(x, ok(self.noise_gain_peak) / noise_unit, color="C2", label=noise_label)
        a2.set_yscale("log")
        a2.set_title("noise to control", fontsize=10)
        for a in axs:
            if log:
                from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

                a.set_xscale("log")
                subs = (1.0, 2.0, 5.0) if x.max() / x.min() <= 1e3 else (1.0,)
                a.xaxis.set_major_locator(LogLocator(base=10.0, subs=subs))
                a.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
                a.xaxis.set_minor_formatter(NullFormatter())
            a.set_xlabel(self.label)
            a.grid(True, which="both", alpha=0.3)
            if not np.all(self.stable):
                _shade_unstable(a, x, self.stable)
                a.set_xlim(x.min(), x.max())
            if not np.all(self.reliable):
                _shade_unstable(a, x, self.reliable, color="0.5",
                                label="numerically unreliable")
                a.set_xlim(x.min(), x.max())
            if self.marker is not None:
                a.axvline(self.marker, color="k", lw=1.0, ls="--", label="design")
            # below each panel: inside, a key would sit on the curves it explains
            a.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2,
                     frameon=False)
        return fig


def _shade_unstable(ax, x, stable, color="C3", label="closed loop unstable"):
    bad = ~np.asarray(stable, dtype=bool)
    i = 0
    first = True
    while i < len(x):
        if bad[i]:
            j = i
            while j + 1 < len(x) and bad[j + 1]:
                j += 1
            lo = x[i - 1] if i > 0 else x[i]
            hi = x[j + 1] if j + 1 < len(x) else x[j]
            ax.axvspan(lo, hi, color=color, alpha=0.12, lw=0, label=label if first else None)
            first = False
            i = j + 1
        else:
            i += 1


def _row(m: Margins) -> dict:
    nan = math.nan

    def num(v):
        return nan if v is None else float(v)

    lo, hi = m.b_ratio_stable if m.b_ratio_stable else (nan, nan)
    return {
        "phase_margin_deg": num(m.phase_margin_deg),
        "crossover_rad_s": num(m.crossover_rad_s),
        "gain_margin_decrease_db": num(m.gain_margin_decrease_db),
        "gain_margin_increase_db": num(m.gain_margin_increase_db),
        "delay_margin_s": num(m.delay_margin_s),
        "ms": m.ms,
        "mt": m.mt,
        "noise_gain_peak": m.noise_gain_peak,
        "noise_gain_hf": m.noise_gain_hf,
        "b_ratio_low": lo,
        "b_ratio_high": hi,
    }


def sweep(values, build: Callable[[float], Loops], *, parameter: str, label: str | None = None,
          marker: float | None = None, progress: bool = False) -> MarginStudy:
    """Margins of ``build(v)`` for every ``v`` in ``values``.

    Parameters
    ----------
    values : array_like
        1-D grid of parameter values (finite).
    build : callable
        ``build(value) -> Loops``.
    parameter : str
        Name of the parameter.
    label : str, optional
        Axis label (default ``parameter``).
    marker : float, optional
        Value to mark in plots.
    progress : bool, optional
        Print ``parameter i/N`` to stderr while running.

    Returns
    -------
    MarginStudy
    """
    vals = np.asarray(values, dtype=float).ravel()
    if vals.size == 0:
        raise ValueError("values must contain at least one parameter value")
    if not np.all(np.isfinite(vals)):
        raise ValueError("values must be finite")
    rows, ms = [], []
    for i, v in enumerate(vals):
        if progress:
            print(f"\r{parameter}: {i + 1}/{vals.size}", end="", file=sys.stderr, flush=True)
        m = margins(build(float(v)))
        ms.append(m)
        rows.append(_row(m))
    if progress:
        print(file=sys.stderr)
    arrays = {f: np.array([r[f] for r in rows], dtype=float) for f in _FIELDS}
    return MarginStudy(
        parameter=parameter,
        label=label or parameter,
        values=vals,
        stable=np.array([m.closed_loop_stable is True for m in ms], dtype=bool),
        reliable=np.array([m.reliable for m in ms], dtype=bool),
        marker=None if marker is None else float(marker),
        margins=tuple(ms),
        **arrays,
    )


def study_k(make_controller: Callable[[float], object], plant, k_values, *,
            marker: float | None = None, extra_delay: int = 0,
            progress: bool = False) -> MarginStudy:
    """Margins against the bandwidth ratio k = ω_o/ω_c.

    Parameters
    ----------
    make_controller : callable
        ``make_controller(k)`` returns the controller (r, y -> u) for ratio ``k``.
    plant : LTI
        The plant (discretized automatically under a discrete controller).
    k_values : array_like
        Grid of k (> 0).
    marker : float, optional
        k to mark in plots.
    extra_delay : int, optional
        Samples of computation delay (discrete controllers; :func:`analysis.loops.loops`).
    progress : bool, optional
        Print progress to stderr.

    Returns
    -------
    MarginStudy

    Raises
    ------
    ValueError
        A value of ``k_values`` is not > 0 (and whatever :func:`analysis.loops.loops`
        raises for the controllers made).
    """
    k = np.asarray(k_values, dtype=float)
    if np.any(~(k > 0)):
        raise ValueError("k_values must all be > 0")
    return sweep(k, lambda v: loops(make_controller(v), plant, extra_delay=extra_delay),
                 parameter="k", label="k = ω_o / ω_c", marker=marker, progress=progress)


def study_b_ratio(controller, plant, ratios, *, extra_delay: int = 0,
                  progress: bool = False) -> MarginStudy:
    """Margins against the plant-gain mismatch b/b0 (the plant scaled by each ratio).

    Parameters
    ----------
    controller : LTI
        The controller (r, y -> u), designed for ``b0``.
    plant : LTI
        The nominal plant (gain ``b0``).
    ratios : array_like
        Grid of b/b0 (> 0).
    extra_delay : int, optional
        Samples of computation delay (discrete controllers).
    progress : bool, optional
        Print progress to stderr.

    Returns
    -------
    MarginStudy

    Raises
    ------
    ValueError
        A ratio is not > 0 (and whatever :func:`analysis.loops.loops` raises).
    """
    r = np.asarray(ratios, dtype=float)
    if np.any(~(r > 0)):
        raise ValueError("ratios must all be > 0")
    base = loops(controller, plant, extra_delay=extra_delay)
    return sweep(r, base.with_plant_gain, parameter="b_ratio", label="b / b0", marker=1.0,
                 progress=progress)


def study_sample_time(make_controller: Callable[[float], object], plant, h_values, *, wo: float,
                      marker: float | None = None, extra_delay: int = 0,
                      progress: bool = False) -> MarginStudy:
    """Margins of the discrete design against ω_o h.

    Parameters
    ----------
    make_controller : callable
        ``make_controller(h)`` returns the discrete controller at sample time ``h``.
    plant : LTI
        Continuous plant (zero-order-hold discretized at each ``h``).
    h_values : array_like
        Sample times (s, > 0).
    wo : float
        Observer bandwidth (rad/s) for the axis ω_o h.
    marker : float, optional
        ω_o h to mark.
    extra_delay : int, optional
        Samples of computation delay.
    progress : bool, optional
        Print progress to stderr.

    Returns
    -------
    MarginStudy

    Raises
    ------
    ValueError
        A sample time is not > 0, or ``wo`` is not finite and > 0.
    """
    h = np.asarray(h_values, dtype=float)
    if np.any(~(h > 0)):
        raise ValueError("h_values must all be > 0")
    wo = float(wo)
    if not (np.isfinite(wo) and wo > 0):
        raise ValueError(f"wo must be finite and > 0, got {wo}")
    return sweep(wo * h, lambda x: loops(make_controller(x / wo), plant, extra_delay=extra_delay),
                 parameter="wo_h", label="ω_o h", marker=marker, progress=progress)
