"""Robustness of LADRC and the baselines to hysteresis drift and ``b`` mismatch.

The claim under test: LADRC keeps working when the hysteresis changes, with no recalibration,
while model-based compensation must be recalibrated. The study runs a case's scenario on plants
that deviate from its nominal model (:class:`sim.closed_loop.PlantVariation`) while every
controller keeps what it was given:

* the LADRC keeps its tuning (``b0``, ``wo``, ``wc``);
* the PI / PID keep their gains;
* the inverse feedforward keeps its NOMINAL Preisach model and nominal ``b``, ``wn``.

One-parameter sweeps (each through the nominal plant), e.g.:

``hysteresis_scale``
    Preisach density scaled (0.8 ... 1.2: loop height -20 % ... +20 %).
``hysteresis_shift``
    The loop shifted along the input (reference units; ``P_c[v] = P[v - c]``, an offset the
    nominal inverse does not know).
``b_scale``
    The actuator gain ``b = K/m`` scaled (``b0`` unchanged: 0.7 ... 1.3 is ±30 % mismatch).
``delay``
    An LTI model's input delay, in samples (the model's own delay is the nominal point).
``limit_scale``
    The amplifier limits scaled (``u_min`` and ``u_max`` times the value; a limited model).

The first three are :class:`sim.closed_loop.PlantVariation` fields; the last two change the
model itself (one model per row of the batch).

Every controller runs as one batch per kind (:func:`sim.closed_loop.simulate_batch` on the
case's model, numba threads over the rows) with the same noise seed; figures are those of :mod:`sim.metrics`
(compensation error against the ideal loop ``wc^n/(s + wc)^n r`` by default, in % of the
scenario's error scale). A row whose simulation diverges is recorded as diverged (time and
signal), not dropped silently. Progress goes to stderr; Ctrl-C stops between batch chunks.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from sim.closed_loop import PlantVariation, simulate_batch
from sim.metrics import compute_metrics_batch

from adrc_design.case import Case

from .simulation import CONTROLLER_NAMES, make_controller

__all__ = [
    "STUDY_CONTROLLERS",
    "SWEEP_LABELS",
    "METRIC_NAMES",
    "StudyRun",
    "RobustnessStudy",
    "run_controllers",
    "robustness_study",
]

#: the three controllers of the study: LADRC and the two PI baselines
STUDY_CONTROLLERS = ("ladrc", "pi", "inverse-pi")
#: axis labels of the sweep parameters
SWEEP_LABELS = {
    "hysteresis_scale": "hysteresis density scale",
    "hysteresis_shift": "hysteresis shift (ref. units)",
    "b_scale": "b / b_nominal",
    "delay": "input delay [samples]",
    "limit_scale": "amplifier limits × scale",
}
#: the sweep parameters that change the model (the others are PlantVariation fields)
MODEL_SWEEPS = ("delay", "limit_scale")
#: error figures (sim.metrics windows) plus control figures a study records
METRIC_NAMES = ("nominal", "disturbance", "max", "noise", "u_max", "u_rms")
_NOMINAL_VALUE = {"hysteresis_scale": 1.0, "hysteresis_shift": 0.0, "b_scale": 1.0,
                  "limit_scale": 1.0}


def _progress_fn(progress) -> Callable[[str], None]:
    if callable(progress):
        return progress
    if progress:
        return lambda msg: print(f"robustness: {msg}", file=sys.stderr, flush=True)
    return lambda msg: None


def run_controllers(controllers, plants, *, scenario, model, wc: float, order: int,
                    seed: int | None = None, progress=False):
    """Simulate each controller on each plant; per row the Metrics or the divergence.

    Parameters
    ----------
    controllers : dict
        ``{name: sim controller}``.
    plants : sequence of PlantVariation
    scenario : sim.scenario.Scenario
    model : sim.models.LTIModel or sim.models.PiezoModel, or a sequence of them
        The nominal time-domain model the variations apply to, or one model per plant.
    wc : float
        Bandwidth of the ideal loop of the error figures.
    order : int
        Order of the ideal loop.
    seed : int, optional
        Noise seed (all rows the same; default the scenario's).
    progress : bool or callable

    Returns
    -------
    dict
        ``{(name, plant_index): Metrics or SimulationDivergedError}``.
    """
    say = _progress_fn(progress)
    plants = list(plants)
    if isinstance(model, (list, tuple)):
        model = list(model)
        if len(model) != len(plants):
            raise ValueError(f"model: one per plant ({len(plants)}), got {len(model)}")
    out: dict = {}
    for name, ctrl in controllers.items():
        say(f"{name}: {len(plants)} plant variation(s)")
        res = simulate_batch([ctrl] * len(plants), scenario=scenario, model=model, plants=plants,
                             seeds=None if seed is None else [seed], chunk=16, ideal_wc=wc,
                             ideal_order=order, on_divergence="record")
        for i, m in enumerate(compute_metrics_batch(res, scenario)):
            exc = res.divergence[i]
            if exc is None:
                out[(name, i)] = m
                continue
            out[(name, i)] = exc
            say(f"{name}: plant {plants[i]} {exc.summary()}")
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
        When and why it diverged
        (:meth:`sim.closed_loop.SimulationDivergedError.summary`), None if it did not.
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
            ``"max"``, ``"noise"``) in % of the scenario's error scale, or ``"u_max"``/``"u_rms"``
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
    error_scale : float
        The scenario's error scale (the error figures are in % of it).
    nominal : dict
        The nominal value of each swept parameter (the model's own delay for ``delay``).
    """

    controllers: tuple
    sweeps: tuple
    runs: tuple = field(repr=False)
    wc: float
    seed: int
    baselines: dict = field(default_factory=dict, repr=False)
    error_scale: float = 1.0
    nominal: dict = field(default_factory=lambda: dict(_NOMINAL_VALUE), repr=False)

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
            :mod:`sim.metrics` in % of the scenario's error scale, or ``"u_max"``/``"u_rms"`` in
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

        The nominal point is ``hysteresis_scale = 1``, ``hysteresis_shift = 0``,
        ``b_scale = 1``, ``limit_scale = 1`` or the model's own delay (:attr:`nominal`); the
        error figures are taken against the ideal loop.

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
            :mod:`sim.metrics` in % of the scenario's error scale, or ``"u_max"``/``"u_rms"`` in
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
        nominal = self.run(controller, parameter, self.nominal[parameter]).figure(metric)
        return self.run(controller, parameter, value).figure(metric) / nominal

    def table(self, metric: str = "nominal", against: str = "ideal"):
        """``(header, rows)``: one row per (sweep, value), one column per controller.

        Parameters
        ----------
        metric : str, optional
            One of :data:`METRIC_NAMES` (default ``"nominal"``): an error window of
            :mod:`sim.metrics` in % of the scenario's error scale, or ``"u_max"``/``"u_rms"`` in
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
            :mod:`sim.metrics` in % of the scenario's error scale, or ``"u_max"``/``"u_rms"`` in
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
                a.axvline(self.nominal[parameter], color="0.6", lw=0.6, ls=":")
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
        fig.suptitle(f"compensation error / {self.error_scale:g} (vs ideal loop) against plant drift; "
                     "controllers keep their tuning and model", fontsize="medium")
        return fig


def _key(parameter: str, value: float, nominal: dict) -> tuple:
    """One key per distinct plant: every nominal point is the same plant."""
    return ("nominal",) if value == nominal[parameter] else (parameter, value)


def _variant(model, parameter: str, value: float):
    """``(PlantVariation, model)`` of one sweep point (the model changed for MODEL_SWEEPS)."""
    if parameter not in MODEL_SWEEPS:
        if parameter.startswith("hysteresis_") and getattr(model, "hysteresis", None) is None:
            raise ValueError(f"a {parameter} sweep needs a model with hysteresis; the case's "
                             "has none")
        return PlantVariation(**{parameter: value}), model  # validates (scale > 0, finite)
    if parameter == "delay":
        if not hasattr(model, "delay"):
            raise ValueError(f"a delay sweep needs a model with an input delay (an LTI model), "
                             f"got {type(model).__name__}")
        if not (math.isfinite(value) and value >= 0 and value == int(value)):
            raise ValueError(f"delay values must be whole numbers of samples >= 0, got {value!r}")
        return PlantVariation(), model.replace(delay=int(value))
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"limit_scale values must be finite and > 0, got {value!r}")
    if hasattr(model, "actuator"):
        act = model.actuator
        if not math.isfinite(act.u_max):
            raise ValueError("a limit_scale sweep needs a model with amplifier limits")
        return PlantVariation(), model.replace(actuator=act.replace(u_max=act.u_max * value))
    if not (math.isfinite(model.u_min) or math.isfinite(model.u_max)):
        raise ValueError("a limit_scale sweep needs a model with amplifier limits")
    return PlantVariation(), model.replace(u_min=model.u_min * value, u_max=model.u_max * value)


def robustness_study(case: Case, *, sweeps, controllers=None,
                     seed: int | None = None, progress=False) -> RobustnessStudy:
    """Run the robustness study of a case (see the module docstring).

    Parameters
    ----------
    case : adrc_design.case.Case
        Its discrete design (the LADRC; the baselines are built for it by the case's rule),
        scenario and time-domain model (the drifts are applied to it; the inverse feedforward
        keeps the nominal one).
    sweeps : dict
        ``{parameter: values}`` with parameters from :data:`SWEEP_LABELS`; the nominal value
        is added to every sweep.
    controllers : sequence of str
        From :data:`~adrc_design.studies.simulation.CONTROLLER_NAMES`; each must exist for
        the case (a baseline its rule does not build is refused, with the reason). Default:
        :data:`STUDY_CONTROLLERS` that the case has (the LADRC alone without baselines).
    seed : int, optional
        Noise seed (default the scenario's).
    progress : bool or callable
        Progress lines on stderr (or to the callable).

    Returns
    -------
    RobustnessStudy

    Raises
    ------
    ValueError
        Empty or unknown controllers or sweeps, a case without a time-domain model, or
        baselines asked of a case without a baseline rule.
    """
    if not isinstance(case, Case):
        raise TypeError(f"case must be an adrc_design.case.Case, got {type(case).__name__}")
    design, scenario, model = case.design, case.scenario, case.require_model()
    if controllers is None:
        have = case.build_baselines().names if case.baselines is not None else ()
        controllers = tuple(c for c in STUDY_CONTROLLERS if c == "ladrc" or c in have)
    controllers = tuple(controllers)
    if not controllers:
        raise ValueError("controllers must not be empty")
    for c in controllers:
        if c not in CONTROLLER_NAMES:
            raise ValueError(f"controllers must be from {CONTROLLER_NAMES}, got {c!r}")
    sweeps = dict(sweeps)
    if not sweeps:
        raise ValueError("sweeps must not be empty")
    nominal = dict(_NOMINAL_VALUE)
    nominal["delay"] = int(getattr(model, "delay", 0))
    norm_sweeps = []
    for parameter, values in sweeps.items():
        if parameter not in SWEEP_LABELS:
            raise ValueError(f"sweep parameter must be one of {tuple(SWEEP_LABELS)}, "
                             f"got {parameter!r}")
        vals = tuple(sorted({float(v) for v in values}))
        if not vals:
            raise ValueError(f"sweeps[{parameter!r}] must not be empty")
        # every sweep passes through the nominal plant (the degradation reference)
        vals = tuple(sorted(set(vals) | {nominal[parameter]}))
        for v in vals:
            _variant(model, parameter, v)  # validates (scale > 0, finite, a model that has it)
        if parameter == "delay":
            vals = tuple(int(v) for v in vals)
        norm_sweeps.append((parameter, vals))
    baselines = (case.build_baselines() if any(c != "ladrc" for c in controllers) else None)

    # unique plants (the nominal plant is shared by the sweeps)
    points = [(p, v) for p, vals in norm_sweeps for v in vals]
    plants, models, index = [], [], {}
    for p, v in points:
        key = _key(p, v, nominal)
        if key not in index:
            index[key] = len(plants)
            pv, m = _variant(model, p, v)
            plants.append(pv)
            models.append(m)
    ctrls = {c: make_controller(c, design, baselines) for c in controllers}
    say = _progress_fn(progress)
    say(f"{len(controllers)} controller(s) x {len(plants)} plant variation(s)")
    res = run_controllers(ctrls, plants, scenario=scenario,
                          model=models if any(m is not model for m in models) else model,
                          wc=float(design.wc), order=int(design.order), seed=seed,
                          progress=progress)
    runs = []
    for c in controllers:
        for p, v in points:
            i = index[_key(p, v, nominal)]
            r = res[(c, i)]
            if isinstance(r, Exception):
                runs.append(StudyRun(c, p, v, plants[i], None, r.summary()))
            else:
                runs.append(StudyRun(c, p, v, plants[i], r))
    return RobustnessStudy(controllers=controllers, sweeps=tuple(norm_sweeps), runs=tuple(runs),
                           wc=float(design.wc),
                           seed=int(scenario.seed if seed is None else seed),
                           baselines={} if baselines is None else baselines.to_dict(),
                           error_scale=float(scenario.error_scale),
                           nominal={p: nominal[p] for p, _ in norm_sweeps})
