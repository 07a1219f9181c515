"""Robustness of LADRC and the baselines to hysteresis drift and ``b`` mismatch (paper case).

The paper's central claim is that LADRC keeps working when the hysteresis changes, with no
recalibration, while model-based compensation must be recalibrated. The study runs the paper
scenario on plants that deviate from the nominal one (:class:`sim.closed_loop.PlantVariation`)
while every controller keeps what it was given:

* the LADRC keeps its tuning (``b0``, ``wo``, ``wc``);
* the PI / PID keep their gains;
* the inverse feedforward keeps its NOMINAL Preisach model and nominal ``b``, ``wn``.

Three one-parameter sweeps (each through the nominal plant):

``hysteresis_scale``
    Preisach density scaled by 0.8 ... 1.2 (loop height -20 % ... +20 %).
``hysteresis_shift``
    The loop shifted along the input by -0.1 ... +0.1 reference units
    (``P_c[v] = P[v - c]``; an offset the nominal inverse does not know).
``b_scale``
    The actuator gain ``b = K/m`` scaled by 0.7 ... 1.3 (``b0`` unchanged: ±30 % mismatch).

Every controller runs as one batch per kind (:func:`sim.closed_loop.simulate_batch`, numba
threads over the rows) with the same noise seed; figures are those of :mod:`sim.metrics`
(compensation error against the ideal loop ``wc^2/(s + wc)^2 r`` by default, in % of 0.7).
A row whose simulation diverges is recorded as diverged (time and signal), not dropped
silently. Progress goes to stderr; Ctrl-C stops between batch chunks.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from sim.closed_loop import PlantVariation, SimulationDivergedError, simulate_batch
from sim.controllers import DiscreteLADRC
from sim.metrics import compute_metrics_batch

from . import constants as C
from .baselines import BASELINE_NAMES, Baselines, paper_baselines
from .design import paper_design
from .plant import paper_actuator, paper_hysteresis
from .scenario import paper_scenario

__all__ = [
    "CONTROLLER_NAMES",
    "STUDY_CONTROLLERS",
    "SWEEP_LABELS",
    "DEFAULT_SWEEPS",
    "METRIC_NAMES",
    "StudyRun",
    "RobustnessStudy",
    "make_controller",
    "run_controllers",
    "robustness_study",
]

#: every controller the time-domain tools know, in table order
CONTROLLER_NAMES = ("ladrc",) + BASELINE_NAMES
#: the three controllers of the study: LADRC and the two PI baselines
STUDY_CONTROLLERS = ("ladrc", "pi", "inverse-pi")
#: axis labels of the sweep parameters
SWEEP_LABELS = {
    "hysteresis_scale": "hysteresis density scale",
    "hysteresis_shift": "hysteresis shift (ref. units)",
    "b_scale": "b / b_nominal",
}
#: the full study grid (the report uses a smaller one)
DEFAULT_SWEEPS = C.ROBUSTNESS_SWEEPS
#: error figures (sim.metrics windows) plus control figures a study records
METRIC_NAMES = ("nominal", "disturbance", "max", "noise", "u_max", "u_rms")
_NOMINAL_VALUE = {"hysteresis_scale": 1.0, "hysteresis_shift": 0.0, "b_scale": 1.0}


def make_controller(name: str, design, baselines: Baselines | None = None):
    """The simulation controller ``name`` (one of :data:`CONTROLLER_NAMES`) for a design.

    Parameters
    ----------
    name : str
        ``"ladrc"`` or a baseline name.
    design : LADRCDesign
        Discrete design (``h`` set); the baselines use its ``h`` and ``wc``.
    baselines : Baselines, optional
        Default :func:`adrc_design.paper.baselines.paper_baselines` for the design.
    """
    if name not in CONTROLLER_NAMES:
        raise ValueError(f"controller must be one of {CONTROLLER_NAMES}, got {name!r}")
    if design.h is None:
        raise ValueError("the time-domain simulation needs a discrete design (design.h > 0)")
    if name == "ladrc":
        return DiscreteLADRC.from_design(design)
    bl = paper_baselines(design) if baselines is None else baselines
    return bl.controller(name)


def _progress_fn(progress) -> Callable[[str], None]:
    if callable(progress):
        return progress
    if progress:
        return lambda msg: print(f"robustness: {msg}", file=sys.stderr, flush=True)
    return lambda msg: None


def run_controllers(controllers, plants, *, scenario, wc: float, order: int = 2, actuator=None,
                    hysteresis=None, seed: int | None = None, progress=False):
    """Simulate each controller on each plant; per row the Metrics or the divergence.

    Parameters
    ----------
    controllers : dict
        ``{name: sim controller}``.
    plants : sequence of PlantVariation
    scenario : sim.scenario.Scenario
    wc : float
        Bandwidth of the ideal loop of the error figures.
    order : int
        Order of the ideal loop.
    actuator : sim.actuator.PiezoParameters, optional
        The true actuator (default the paper's).
    hysteresis : sim.hysteresis.PreisachModel, optional
        The true hysteresis (default the paper's).
    seed : int, optional
        Noise seed (all rows the same).
    progress : bool or callable

    Returns
    -------
    dict
        ``{(name, plant_index): Metrics or SimulationDivergedError}``.
    """
    say = _progress_fn(progress)
    actuator = paper_actuator() if actuator is None else actuator
    hysteresis = paper_hysteresis() if hysteresis is None else hysteresis
    plants = list(plants)
    out: dict = {}
    for name, ctrl in controllers.items():
        todo = list(range(len(plants)))
        say(f"{name}: {len(todo)} plant variation(s)")
        while todo:
            try:
                res = simulate_batch([ctrl] * len(todo), scenario=scenario, actuator=actuator,
                                     hysteresis=hysteresis, plants=[plants[i] for i in todo],
                                     seeds=None if seed is None else [seed] * len(todo),
                                     chunk=16, ideal_wc=wc, ideal_order=order)
            except SimulationDivergedError as exc:
                # record the diverging row and rerun the others
                bad = todo.pop(exc.row)
                out[(name, bad)] = exc
                say(f"{name}: plant {plants[bad]} diverged at t = {exc.time * 1e6:.3f} us "
                    f"({exc.signal})")
                continue
            for i, m in zip(todo, compute_metrics_batch(res, scenario)):
                out[(name, i)] = m
            todo = []
    return out


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class StudyRun:
    """One simulated point of the study.

    Attributes
    ----------
    controller : str
    parameter : str
        The swept parameter (a :class:`PlantVariation` field).
    value : float
    plant : PlantVariation
    metrics : sim.metrics.Metrics or None
        None if the run diverged.
    diverged : str or None
        The divergence message (time and signal) if it diverged.
    """

    controller: str
    parameter: str
    value: float
    plant: Any
    metrics: Any
    diverged: str | None = None

    def figure(self, name: str, against: str = "ideal") -> float:
        """Metric ``name`` (:data:`METRIC_NAMES`) of this run; NaN if it diverged.

        Parameters
        ----------
        name : str
            One of :data:`METRIC_NAMES`: an error window (``"nominal"``, ``"disturbance"``,
            ``"max"``, ``"noise"``) in % of the error scale 0.7, or ``"u_max"``/``"u_rms"``
            of the controller output in control units.
        against : {"ideal", "reference"}, optional
            Error against the ideal loop (default) or against the reference ``r``; ignored
            for the control figures.

        Returns
        -------
        float
            The figure, or NaN when the run diverged.
        """
        if self.metrics is None:
            return math.nan
        if name in ("u_max", "u_rms"):
            return float(getattr(self.metrics, name))
        figs = self.metrics.errors_vs_ideal if against == "ideal" else \
            self.metrics.errors_vs_reference
        return float(getattr(figs, name))


@dataclass(frozen=True)
class RobustnessStudy:
    """Result of :func:`robustness_study`.

    Attributes
    ----------
    controllers : tuple of str
    sweeps : tuple of (parameter, values)
    runs : tuple of StudyRun
        One per controller and sweep point (the nominal plant is simulated once and shared).
    wc : float
        Ideal-loop bandwidth of the error figures.
    seed : int
        Noise seed.
    baselines : dict
        Summary of the baseline tunings.
    """

    controllers: tuple
    sweeps: tuple
    runs: tuple = field(repr=False)
    wc: float = C.WC
    seed: int = 0
    baselines: dict = field(default_factory=dict, repr=False)

    def run(self, controller: str, parameter: str, value: float) -> StudyRun:
        """The run of ``controller`` at ``parameter = value``.

        Parameters
        ----------
        controller : str
            Controller name, one of :attr:`controllers`.
        parameter : {"hysteresis_scale", "hysteresis_shift", "b_scale"}
            The swept :class:`PlantVariation` field.
        value : float
            The sweep point, matched to a relative tolerance of 1e-12.

        Returns
        -------
        StudyRun

        Raises
        ------
        KeyError
            The study has no such run.
        """
        for r in self.runs:
            if r.controller == controller and r.parameter == parameter and \
                    math.isclose(r.value, value, rel_tol=1e-12, abs_tol=1e-15):
                return r
        raise KeyError(f"no run ({controller!r}, {parameter!r}, {value!r}) in the study")

    def curve(self, controller: str, parameter: str, metric: str = "nominal",
              against: str = "ideal") -> tuple[np.ndarray, np.ndarray]:
        """``(values, figures)`` of one controller along one sweep (NaN where diverged).

        Parameters
        ----------
        controller : str
            Controller name, one of :attr:`controllers`.
        parameter : {"hysteresis_scale", "hysteresis_shift", "b_scale"}
            The swept :class:`PlantVariation` field.
        metric : str, optional
            One of :data:`METRIC_NAMES` (default ``"nominal"``): an error window of
            :mod:`sim.metrics` in % of the error scale 0.7, or ``"u_max"``/``"u_rms"`` in
            control units.
        against : {"ideal", "reference"}, optional
            Error against the ideal loop ``wc^2/(s + wc)^2 r`` (default, the compensation
            error) or against the reference ``r``; ignored for the control figures.

        Returns
        -------
        values, figures : numpy.ndarray
            The sweep points in increasing order and the figure at each, shape (m,).

        Raises
        ------
        ValueError
            ``metric`` or ``against`` is not an allowed value.
        KeyError
            The study has no runs of ``controller`` along ``parameter``.
        """
        if metric not in METRIC_NAMES:
            raise ValueError(f"metric must be one of {METRIC_NAMES}, got {metric!r}")
        if against not in ("ideal", "reference"):
            raise ValueError(f"against must be 'ideal' or 'reference', got {against!r}")
        rows = sorted((r for r in self.runs if r.controller == controller
                       and r.parameter == parameter), key=lambda r: r.value)
        if not rows:
            raise KeyError(f"no runs for ({controller!r}, {parameter!r})")
        return (np.array([r.value for r in rows]),
                np.array([r.figure(metric, against) for r in rows]))

    def degradation(self, controller: str, parameter: str, value: float,
                    metric: str = "nominal") -> float:
        """Ratio of a figure at ``parameter = value`` to its nominal value.

        The nominal point is ``hysteresis_scale = 1``, ``hysteresis_shift = 0`` or
        ``b_scale = 1``; the error figures are taken against the ideal loop.

        Parameters
        ----------
        controller : str
            Controller name, one of :attr:`controllers`.
        parameter : {"hysteresis_scale", "hysteresis_shift", "b_scale"}
            The swept :class:`PlantVariation` field.
        value : float
            The sweep point.
        metric : str, optional
            One of :data:`METRIC_NAMES` (default ``"nominal"``): an error window of
            :mod:`sim.metrics` in % of the error scale 0.7, or ``"u_max"``/``"u_rms"`` in
            control units.

        Returns
        -------
        float
            Figure at ``value`` divided by the nominal figure (1 means no degradation; NaN
            when either run diverged).

        Raises
        ------
        KeyError
            The study lacks the run at ``value`` or at the nominal point.
        """
        nominal = self.run(controller, parameter, _NOMINAL_VALUE[parameter]).figure(metric)
        return self.run(controller, parameter, value).figure(metric) / nominal

    def table(self, metric: str = "nominal", against: str = "ideal"):
        """``(header, rows)``: one row per (sweep, value), one column per controller.

        Parameters
        ----------
        metric : str, optional
            One of :data:`METRIC_NAMES` (default ``"nominal"``): an error window of
            :mod:`sim.metrics` in % of the error scale 0.7, or ``"u_max"``/``"u_rms"`` in
            control units.
        against : {"ideal", "reference"}, optional
            Error against the ideal loop ``wc^2/(s + wc)^2 r`` (default, the compensation
            error) or against the reference ``r``; ignored for the control figures.

        Returns
        -------
        header : list of str
            ``["parameter", "value", *controllers]``.
        rows : list of list of str
            The figures formatted with 4 significant digits, ``"diverged"`` where a run
            diverged.
        """
        header = ["parameter", "value", *self.controllers]
        rows = []
        for parameter, values in self.sweeps:
            for v in values:
                row = [parameter, f"{v:g}"]
                for c in self.controllers:
                    r = self.run(c, parameter, v)
                    row.append("diverged" if r.metrics is None else
                               f"{r.figure(metric, against):.4g}")
                rows.append(row)
        return header, rows

    def markdown(self, metric: str = "nominal", against: str = "ideal") -> str:
        """:meth:`table` as a Markdown table (figures in % of the error scale).

        Parameters
        ----------
        metric : str, optional
            One of :data:`METRIC_NAMES` (default ``"nominal"``): an error window of
            :mod:`sim.metrics` in % of the error scale 0.7, or ``"u_max"``/``"u_rms"`` in
            control units.
        against : {"ideal", "reference"}, optional
            Error against the ideal loop ``wc^2/(s + wc)^2 r`` (default, the compensation
            error) or against the reference ``r``; ignored for the control figures.

        Returns
        -------
        str
            A header line, a separator line and one line per sweep point.
        """
        header, rows = self.table(metric, against)
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready: per controller and sweep the values and every metric."""
        out = {"controllers": list(self.controllers), "wc": self.wc, "seed": self.seed,
               "baselines": self.baselines, "sweeps": {}}
        for parameter, values in self.sweeps:
            sw = {"values": list(values)}
            for c in self.controllers:
                d = {}
                for m in METRIC_NAMES:
                    d[m] = [None if math.isnan(y) else y for y in self.curve(c, parameter, m)[1]]
                d["nominal_vs_reference"] = [None if math.isnan(y) else y for y in
                                             self.curve(c, parameter, "nominal", "reference")[1]]
                d["diverged"] = [self.run(c, parameter, v).diverged for v in values]
                sw[c] = d
            out["sweeps"][parameter] = sw
        return out

    def plot(self, ax=None, metrics=("nominal", "disturbance", "max", "noise")):
        """Each metric against each sweep parameter, one line per controller.

        Parameters
        ----------
        ax : 2-D array of Axes, optional
            ``(len(sweeps), len(metrics))`` axes; a new figure if None.
        metrics : sequence of str
            From :data:`METRIC_NAMES`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        metrics = tuple(metrics)
        for m in metrics:
            if m not in METRIC_NAMES:
                raise ValueError(f"metric must be one of {METRIC_NAMES}, got {m!r}")
        nr, nc = len(self.sweeps), len(metrics)
        if ax is None:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(3.0 * nc + 1.0, 2.5 * nr + 1.1), layout="constrained")
            axes = np.atleast_2d(fig.subplots(nr, nc, squeeze=False))
        else:
            axes = np.asarray(ax, dtype=object).reshape(nr, nc)
            fig = axes[0, 0].figure
        markers = {"ladrc": "o", "pi": "s", "inverse-pi": "^", "pid": "D", "inverse-pid": "v"}
        for i, (parameter, _) in enumerate(self.sweeps):
            for j, metric in enumerate(metrics):
                a = axes[i, j]
                for c in self.controllers:
                    x, y = self.curve(c, parameter, metric)
                    a.plot(x, y, marker=markers.get(c, "o"), ms=4, lw=1.0, label=c)
                    bad = np.isnan(y)
                    if bad.any():
                        a.plot(x[bad], np.full(bad.sum(), np.nanmin(y) if (~bad).any() else 1.0),
                               "x", color="r", ms=7)
                if metric not in ("u_max", "u_rms"):
                    a.set_yscale("log")
                a.axvline(_NOMINAL_VALUE[parameter], color="0.6", lw=0.6, ls=":")
                a.grid(True, which="both", alpha=0.3)
                if i == 0:
                    a.set_title(metric if metric.startswith("u_") else f"{metric} error [%]",
                                fontsize="medium")
                a.set_xlabel(SWEEP_LABELS.get(parameter, parameter), fontsize="small")
        # one key for all panels, outside them (inside the first panel it hid the pi line)
        handles, labels = axes[0, 0].get_legend_handles_labels()
        if not handles:
            pass
        elif ax is None:
            fig.legend(handles, labels, loc="outside lower center", ncol=len(labels),
                       fontsize="small")
        else:
            axes[0, -1].legend(handles, labels, fontsize="small", loc="upper left",
                               bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
        fig.suptitle("compensation error / 0.7 (vs ideal loop) against plant drift; "
                     "controllers keep their tuning and model", fontsize="medium")
        return fig


def robustness_study(design=None, *, controllers=STUDY_CONTROLLERS, sweeps=None, scenario=None,
                     actuator=None, hysteresis=None, baselines: Baselines | None = None,
                     seed: int | None = None, progress=False) -> RobustnessStudy:
    """Run the robustness study (see the module docstring).

    Parameters
    ----------
    design : LADRCDesign, optional
        Discrete LADRC design (default the paper's at h = 10 ns).
    controllers : sequence of str
        From :data:`CONTROLLER_NAMES` (default :data:`STUDY_CONTROLLERS`).
    sweeps : dict, optional
        ``{parameter: values}`` with parameters from :data:`SWEEP_LABELS` (default
        :data:`DEFAULT_SWEEPS`).
    scenario : sim.scenario.Scenario, optional
        Default the paper scenario at ``design.h``.
    actuator : sim.actuator.PiezoParameters, optional
        The nominal actuator (default the paper's).
    hysteresis : sim.hysteresis.PreisachModel, optional
        The nominal hysteresis (default :func:`adrc_design.paper.plant.paper_hysteresis`);
        the plant's drifts are applied to it, the inverse feedforward keeps it unchanged.
    baselines : Baselines, optional
        Default :func:`adrc_design.paper.baselines.paper_baselines` for the design and actuator.
    seed : int, optional
        Noise seed (default the scenario's).
    progress : bool or callable
        Progress lines on stderr (or to the callable).

    Returns
    -------
    RobustnessStudy
    """
    design = paper_design(h=C.H) if design is None else design
    if design.h is None:
        raise ValueError("robustness_study needs a discrete design (design.h > 0)")
    controllers = tuple(controllers)
    if not controllers:
        raise ValueError("controllers must not be empty")
    for c in controllers:
        if c not in CONTROLLER_NAMES:
            raise ValueError(f"controllers must be from {CONTROLLER_NAMES}, got {c!r}")
    sweeps = dict(DEFAULT_SWEEPS if sweeps is None else sweeps)
    if not sweeps:
        raise ValueError("sweeps must not be empty")
    norm_sweeps = []
    for parameter, values in sweeps.items():
        if parameter not in SWEEP_LABELS:
            raise ValueError(f"sweep parameter must be one of {tuple(SWEEP_LABELS)}, "
                             f"got {parameter!r}")
        vals = tuple(sorted({float(v) for v in values}))
        if not vals:
            raise ValueError(f"sweeps[{parameter!r}] must not be empty")
        # every sweep passes through the nominal plant (the degradation reference)
        vals = tuple(sorted(set(vals) | {_NOMINAL_VALUE[parameter]}))
        for v in vals:
            PlantVariation(**{parameter: v})  # validates (scale > 0, finite)
        norm_sweeps.append((parameter, vals))
    scenario = paper_scenario(h=float(design.h)) if scenario is None else scenario
    actuator = paper_actuator() if actuator is None else actuator
    if abs(scenario.h - design.h) > 1e-12 * design.h:
        raise ValueError(f"scenario.h = {scenario.h!r} differs from design.h = {design.h!r}")
    hysteresis = paper_hysteresis() if hysteresis is None else hysteresis
    if baselines is None and any(c != "ladrc" for c in controllers):
        baselines = paper_baselines(design, actuator=actuator, hysteresis=hysteresis)

    # unique plants (the nominal plant is shared by the sweeps)
    points = [(p, v) for p, vals in norm_sweeps for v in vals]
    plants, index = [], {}
    for p, v in points:
        pv = PlantVariation(**{p: v})
        if pv not in index:
            index[pv] = len(plants)
            plants.append(pv)
    ctrls = {c: make_controller(c, design, baselines) for c in controllers}
    say = _progress_fn(progress)
    say(f"{len(controllers)} controller(s) x {len(plants)} plant variation(s)")
    res = run_controllers(ctrls, plants, scenario=scenario, wc=float(design.wc),
                          order=int(design.order), actuator=actuator, hysteresis=hysteresis,
                          seed=seed, progress=progress)
    runs = []
    for c in controllers:
        for p, v in points:
            pv = PlantVariation(**{p: v})
            r = res[(c, index[pv])]
            if isinstance(r, Exception):
                runs.append(StudyRun(c, p, v, pv, None, str(r)))
            else:
                runs.append(StudyRun(c, p, v, pv, r))
    return RobustnessStudy(controllers=controllers, sweeps=tuple(norm_sweeps), runs=tuple(runs),
                           wc=float(design.wc),
                           seed=int(scenario.seed if seed is None else seed),
                           baselines={} if baselines is None else baselines.to_dict())
