"""The result of a population run: the per-trajectory table, statistics, yield and ECDF plots.

One row per (stage, design): the stage's parameters and noise seed, every error figure of
:mod:`sim.metrics` against the ideal loop and against ``r`` (% of the scenario's error scale),
the control figures, and whether (when, which signal) the run diverged.

Statistics (:meth:`PopulationResult.statistics`): per design and figure the percentiles p50,
p95, p99 and the maximum over ALL stages, a diverged stage counting as ``+inf`` (a manufacturer
ships every stage: a diverging one is the worst outcome, not a missing value). Percentiles use
the inverted empirical CDF (``numpy.percentile(..., method="inverted_cdf")``): p95 is the
smallest value at least 95 % of the stages do not exceed, always one of the observed values.

Yield (:meth:`PopulationResult.yield_`): the fraction of stages that meet every limit of the
specification (``<=``); a diverged stage meets none. With it the 95 % Wilson score interval
(Wilson 1927), so that a yield from 100 stages is not read as exact.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .spec import (
    ERROR_FIGURES,
    FIGURES,
    LIMIT_KEYS,
    PARAMETERS,
    PopulationSpec,
    check_limits,
)

__all__ = [
    "COLUMNS",
    "ERROR_FIGURES",
    "FIGURES",
    "LIMIT_KEYS",
    "PERCENTILES",
    "PopulationResult",
    "wilson_interval",
]

#: the columns of the table, in order, with their types
COLUMNS = (("stage", "int64"), ("design", "string"),
           *((p, "float64") for p in PARAMETERS), ("noise_seed", "int64"),
           *((f, "float64") for f in FIGURES),
           ("diverged", "bool"), ("diverged_time", "float64"), ("diverged_signal", "string"))
#: the percentiles of the statistics
PERCENTILES = (50, 95, 99)
_LABELS = {"nominal": "nominal", "disturbance": "disturbance", "max": "max (whole run)",
           "noise": "noise"}


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (95 % by default).

    Parameters
    ----------
    k : int
        Successes, ``0 <= k <= n``.
    n : int
        Trials, > 0.
    z : float
        Normal quantile of the confidence level.

    Returns
    -------
    tuple of float
        ``(low, high)`` within [0, 1].
    """
    if n <= 0 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n and n > 0, got k = {k}, n = {n}")
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # the ends are exact at k = 0 and k = n (round-off would leave 1 - 1e-16)
    return (0.0 if k == 0 else max(0.0, mid - half), 1.0 if k == n else min(1.0, mid + half))


@dataclass(frozen=True, eq=False)
class PopulationResult:
    """The table of a population run, with its statistics.

    Attributes
    ----------
    spec : PopulationSpec
        The population (its ``limits`` are the default specification of :meth:`yield_`).
    columns : dict of str to numpy.ndarray
        The table (:data:`COLUMNS`), rows sorted by stage, then by the order of
        ``spec.designs``.
    """

    spec: PopulationSpec
    columns: Mapping = field(repr=False)

    def __post_init__(self) -> None:
        missing = [c for c, _ in COLUMNS if c not in self.columns]
        if missing:
            raise ValueError(f"the table lacks the columns {missing}")
        n = {len(v) for v in self.columns.values()}
        if len(n) != 1:
            raise ValueError("the table's columns differ in length")

    def __len__(self) -> int:
        return len(self.columns["stage"])

    @property
    def designs(self) -> tuple:
        """The designs compared (``spec.designs``)."""
        return tuple(self.spec.designs)

    def _rows(self, design: str) -> np.ndarray:
        if design not in self.designs:
            raise ValueError(f"design must be one of {self.designs}, got {design!r}")
        return np.asarray(self.columns["design"]) == design

    def values(self, design: str, figure: str) -> np.ndarray:
        """The figure over the stages of one design, diverged stages as ``+inf``.

        Parameters
        ----------
        design : str
            One of :attr:`designs`.
        figure : str
            One of :data:`FIGURES`.

        Returns
        -------
        numpy.ndarray
            In stage order (NaN where the figure's window lies outside the run).
        """
        if figure not in FIGURES:
            raise ValueError(f"figure must be one of {FIGURES}, got {figure!r}")
        m = self._rows(design)
        v = np.asarray(self.columns[figure], dtype=float)[m].copy()
        v[np.asarray(self.columns["diverged"])[m]] = np.inf
        return v

    def statistics(self) -> dict:
        """Percentiles and maximum per design and figure (see the module docstring).

        Returns
        -------
        dict
            ``{design: {"stages": n, "diverged": k, figure: {"p50", "p95", "p99", "max"}}}``;
            a figure whose window lies outside the run has ``None`` values.
        """
        out = {}
        for d in self.designs:
            m = self._rows(d)
            entry = {"stages": int(m.sum()), "diverged": int(np.asarray(self.columns["diverged"])[m].sum())}
            for f in FIGURES:
                v = self.values(d, f)
                if v.size == 0 or np.all(np.isnan(v)):
                    entry[f] = {f"p{q}": None for q in PERCENTILES} | {"max": None}
                    continue
                v = v[~np.isnan(v)]
                entry[f] = {f"p{q}": float(np.percentile(v, q, method="inverted_cdf"))
                            for q in PERCENTILES} | {"max": float(np.max(v))}
            out[d] = entry
        return out

    def yield_(self, limits: Mapping | None = None) -> dict:
        """Fraction of stages meeting every limit, per design.

        Parameters
        ----------
        limits : mapping, optional
            ``{key: upper limit}`` with keys of :data:`LIMIT_KEYS` (default
            ``spec.limits``). A figure that is NaN (its window outside the run) fails.

        Returns
        -------
        dict
            ``{design: {"yield", "passed", "stages", "ci95": [low, high], "per_limit":
            {key: fraction}}}``; with no limits the yield is the fraction not diverged.
        """
        limits = dict(self.spec.limits if limits is None else check_limits(limits))
        out = {}
        for d in self.designs:
            m = self._rows(d)
            ok = ~np.asarray(self.columns["diverged"])[m]
            per = {}
            for k, lim in limits.items():
                v = self.values(d, LIMIT_KEYS[k])
                passed = v <= lim  # NaN and inf fail
                per[k] = float(np.mean(passed)) if passed.size else math.nan
                ok = ok & passed
            n, k_ = int(m.sum()), int(ok.sum())
            out[d] = {"yield": k_ / n if n else math.nan, "passed": k_, "stages": n,
                      "ci95": list(wilson_interval(k_, n)) if n else [math.nan, math.nan],
                      "per_limit": per}
        return out

    def worst(self, design: str, figure: str = "nominal_vs_ideal_pct", k: int = 5) -> list[dict]:
        """The ``k`` stages with the largest figure (diverged first), with their parameters.

        Parameters
        ----------
        design : str
            One of :attr:`designs`.
        figure : str
            One of :data:`FIGURES`.
        k : int
            How many, >= 1.

        Returns
        -------
        list of dict
            Per stage: ``stage``, the parameters, ``noise_seed``, the figure's value
            (``inf`` when diverged) and the divergence message fields.
        """
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"k must be an integer >= 1, got {k!r}")
        m = np.nonzero(self._rows(design))[0]
        v = self.values(design, figure)
        key = np.where(np.isnan(v), -np.inf, v)
        order = np.argsort(-key, kind="stable")[:k]
        rows = []
        for j in order:
            i = m[j]
            row = {"stage": int(self.columns["stage"][i])}
            row.update({p: float(self.columns[p][i]) for p in PARAMETERS})
            row["noise_seed"] = int(self.columns["noise_seed"][i])
            row[figure] = float(v[j])
            row["diverged"] = bool(self.columns["diverged"][i])
            if row["diverged"]:
                row["diverged_time"] = float(self.columns["diverged_time"][i])
                row["diverged_signal"] = str(self.columns["diverged_signal"][i])
            rows.append(row)
        return rows

    def ecdf(self, design: str, figure: str) -> tuple[np.ndarray, np.ndarray]:
        """Empirical CDF of a figure: sorted values and the fraction of stages at or below.

        Parameters
        ----------
        design : str
            One of :attr:`designs`.
        figure : str
            One of :data:`FIGURES`.

        Returns
        -------
        x, p : numpy.ndarray
            Sorted finite values and ``(1..m) / n`` with ``n`` all stages (diverged ones
            never reach the curve's top).
        """
        v = self.values(design, figure)
        n = v.size
        x = np.sort(v[np.isfinite(v)])
        return x, np.arange(1, x.size + 1) / max(n, 1)

    def summary(self) -> dict:
        """JSON-ready summary: the spec, statistics, yield and the worst stages.

        Returns
        -------
        dict
        """
        return {"spec": self.spec.to_dict(), "rows": len(self),
                "statistics": self.statistics(), "yield": self.yield_(),
                "worst_nominal": {d: self.worst(d, "nominal_vs_ideal_pct", 3) for d in self.designs}}

    def plot_ecdf(self, figures=("nominal_vs_ideal_pct", "disturbance_vs_ideal_pct",
                                 "max_vs_ideal_pct", "noise_vs_ideal_pct"), ax=None):
        """ECDF of each figure, one line per design; the specification's limits dotted.

        Parameters
        ----------
        figures : sequence of str
            From :data:`FIGURES`.
        ax : sequence of matplotlib.axes.Axes, optional
            One per figure; ``None`` makes a new figure with one row of panels.

        Returns
        -------
        matplotlib.figure.Figure
        """
        figures = tuple(figures)
        for f in figures:
            if f not in FIGURES:
                raise ValueError(f"figure must be one of {FIGURES}, got {f!r}")
        if ax is None:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(3.2 * len(figures) + 0.6, 3.3), layout="constrained")
            axes = list(np.ravel(fig.subplots(1, len(figures), squeeze=False)))
        else:
            axes = list(np.ravel(np.asarray(ax, dtype=object)))
            if len(axes) != len(figures):
                raise ValueError(f"ax must hold {len(figures)} axes, got {len(axes)}")
            fig = axes[0].figure
        bound = {v: k for k, v in LIMIT_KEYS.items()}
        for a, f in zip(axes, figures):
            drawn = False
            for d in self.designs:
                x, p = self.ecdf(d, f)
                if x.size:
                    a.step(np.r_[x[0], x], np.r_[0.0, p], where="post", lw=1.2, label=d)
                    drawn = True
            lim = self.spec.limits.get(bound.get(f, ""))
            if lim is not None:
                a.axvline(lim, color="k", ls=":", lw=0.9, label="spec")
            if not drawn:
                a.text(0.5, 0.5, "no finite value\n(window outside the run\nor every stage diverged)",
                       transform=a.transAxes, ha="center", va="center", fontsize="small")
            elif f.endswith("_pct") and np.nanmin([np.min(self.ecdf(d, f)[0]) for d in self.designs
                                                   if self.ecdf(d, f)[0].size]) > 0:
                a.set_xscale("log")
            w, _, against = f.partition("_vs_")
            title = f"{_LABELS.get(w, w)} [%] vs {against.removesuffix('_pct')}" if against else f
            a.set_title(title, fontsize="medium")
            a.set_ylim(0, 1.02)
            a.grid(True, which="both", alpha=0.3)
        axes[0].set_ylabel("fraction of stages")
        axes[0].legend(fontsize="small", loc="lower right")
        return fig

    def plot_parameters(self, design: str, figure: str = "nominal_vs_ideal_pct", ax=None):
        """The figure against each varied parameter (a scatter per parameter).

        Parameters
        ----------
        design : str
            One of :attr:`designs`.
        figure : str
            One of :data:`FIGURES`.
        ax : sequence of matplotlib.axes.Axes, optional
            One per varied parameter; ``None`` makes a new figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        varied = self.spec.varied() or tuple(PARAMETERS)[:1]
        if ax is None:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(2.8 * len(varied) + 0.6, 3.0), layout="constrained")
            axes = list(np.ravel(fig.subplots(1, len(varied), squeeze=False, sharey=True)))
        else:
            axes = list(np.ravel(np.asarray(ax, dtype=object)))
            if len(axes) != len(varied):
                raise ValueError(f"ax must hold {len(varied)} axes, got {len(axes)}")
            fig = axes[0].figure
        m = self._rows(design)
        v = self.values(design, figure)
        for a, p in zip(axes, varied):
            x = np.asarray(self.columns[p], dtype=float)[m]
            fin = np.isfinite(v)
            a.plot(x[fin], v[fin], ".", ms=3, alpha=0.6)
            if (~fin & ~np.isnan(v)).any():
                top = np.nanmax(v[fin]) if fin.any() else 1.0
                a.plot(x[np.isinf(v)], np.full(int(np.isinf(v).sum()), top), "x", color="r",
                       label="diverged")
            a.set_xlabel(PARAMETERS[p].label, fontsize="small")
            if figure.endswith("_pct"):
                a.set_yscale("log")
            a.grid(True, which="both", alpha=0.3)
        axes[0].set_ylabel(f"{figure} ({design})")
        return fig

    def to_dict(self) -> dict:
        """Alias of :meth:`summary` (JSON-ready).

        Returns
        -------
        dict
        """
        return self.summary()


def _empty_columns() -> dict:
    out = {}
    for name, kind in COLUMNS:
        out[name] = np.empty(0, dtype=object if kind == "string" else kind)
    return out


def concat_columns(parts: list[Mapping], spec: PopulationSpec) -> dict:
    """Concatenate column dicts and sort the rows by stage, then design order (internal).

    Column by column, so that the peak holds the parts and the result, not a third copy."""
    if not parts:
        return _empty_columns()
    rank = {d: i for i, d in enumerate(spec.designs)}
    design = np.concatenate([np.asarray(p["design"]) for p in parts])
    drank = np.full(design.size, len(rank), dtype=np.int64)
    for d, i in rank.items():
        drank[design == d] = i
    del design
    order = np.lexsort((drank, np.concatenate([np.asarray(p["stage"]) for p in parts])))
    del drank
    return {name: np.concatenate([np.asarray(p[name]) for p in parts])[order]
            for name, _ in COLUMNS}
