"""Simulating a case: its time-domain model, its controllers, divergence recorded per row.

The studies simulate through this module only, so that what a time-domain model is (today the
quasilinear piezo actuator with its optional Preisach operator, :class:`PiezoModel`) is known in
one place:

* :func:`make_controller` - the LADRC of a design, or one of the case's baselines;
* :func:`simulate_one` - one trajectory of a controller on a model;
* :func:`simulate_rows` - a batch of rows; a row that diverges is recorded (when, which signal)
  and the others are kept, never dropped silently;
* :func:`gap_spike_pct` - the one-sample spike of ``r - y`` at the reference gaps.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim.actuator import PiezoParameters
from sim.closed_loop import BatchResult, SimulationDivergedError, simulate, simulate_batch
from sim.controllers import DiscreteLADRC

from adrc_design.baselines import BASELINE_NAMES, Baselines

__all__ = [
    "CONTROLLER_NAMES",
    "PiezoModel",
    "RecordedBatch",
    "gap_spike_pct",
    "make_controller",
    "simulate_one",
    "simulate_rows",
]

#: every controller a case can simulate, in table order: its LADRC and the baselines
CONTROLLER_NAMES = ("ladrc",) + BASELINE_NAMES


@dataclass(frozen=True, eq=False)
class PiezoModel:
    """A time-domain model: the quasilinear piezo actuator and its optional Preisach operator.

    Parameters
    ----------
    actuator : sim.actuator.PiezoParameters
        The linear part, the elastic harmonic and the amplifier limit.
    hysteresis : sim.hysteresis.PreisachModel, optional
        The Preisach operator ``P`` of ``x = (I + P)[v]`` (None: ``x = v``).
    """

    actuator: PiezoParameters
    hysteresis: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.actuator, PiezoParameters):
            raise TypeError(f"actuator must be a sim.actuator.PiezoParameters, got "
                            f"{type(self.actuator).__name__}")

    def replace(self, **changes: Any) -> PiezoModel:
        """A copy with ``changes`` (``actuator``, ``hysteresis``) applied.

        Parameters
        ----------
        **changes
            New field values.

        Returns
        -------
        PiezoModel
        """
        unknown = set(changes) - {"actuator", "hysteresis"}
        if unknown:
            raise TypeError(f"unknown PiezoModel field(s): {sorted(unknown)}")
        return dataclasses.replace(self, **changes)


def _model(model) -> PiezoModel:
    if not isinstance(model, PiezoModel):
        raise TypeError(f"model must be a PiezoModel (the case's time-domain model), got "
                        f"{type(model).__name__}")
    return model


def make_controller(name: str, design, baselines: Baselines | None = None):
    """The simulation controller ``name`` (one of :data:`CONTROLLER_NAMES`) for a design.

    Parameters
    ----------
    name : str
        ``"ladrc"`` or a baseline name.
    design : LADRCDesign
        Discrete design (``h`` set).
    baselines : Baselines, optional
        The case's baselines (needed for every name but ``"ladrc"``).

    Returns
    -------
    sim controller

    Raises
    ------
    ValueError
        Unknown name, a continuous design, or a baseline asked for without ``baselines``.
    """
    if name not in CONTROLLER_NAMES:
        raise ValueError(f"controller must be one of {CONTROLLER_NAMES}, got {name!r}")
    if design.h is None:
        raise ValueError("the time-domain simulation needs a discrete design (design.h > 0)")
    if name == "ladrc":
        return DiscreteLADRC.from_design(design)
    if baselines is None:
        raise ValueError(f"controller {name!r} is a baseline: pass the case's baselines")
    return baselines.controller(name)


def simulate_one(model, controller, *, scenario, **options):
    """One closed-loop trajectory of ``controller`` on ``model`` (:func:`sim.closed_loop.simulate`).

    Parameters
    ----------
    model : PiezoModel
        The time-domain model.
    controller : sim controller
        Sampled at ``scenario.h``.
    scenario : sim.scenario.Scenario
    **options
        Further arguments of :func:`sim.closed_loop.simulate` (``plant``, ``seed``,
        ``ideal_wc``, ``ideal_order``, ``ideal_hold``, bounds).

    Returns
    -------
    sim.closed_loop.SimulationResult

    Raises
    ------
    sim.closed_loop.SimulationDivergedError
        The trajectory left its bounds.
    """
    m = _model(model)
    return simulate(controller, scenario=scenario, actuator=m.actuator, hysteresis=m.hysteresis,
                    **options)


@dataclass(frozen=True)
class RecordedBatch:
    """Rows of a batch, the diverged ones recorded.

    Attributes
    ----------
    result : sim.closed_loop.BatchResult or None
        The rows that stayed bounded, in row order (None when every row diverged).
    rows : tuple of int
        The row index of each row of ``result``.
    diverged : dict
        ``{row: SimulationDivergedError}`` of the rows that diverged (time, signal, value).
    """

    result: BatchResult | None
    rows: tuple
    diverged: dict = field(default_factory=dict)


def _per_row(values, n: int, name: str) -> list:
    if values is None:
        return [None] * n
    values = list(values)
    if len(values) == 1:
        return values * n
    if len(values) != n:
        raise ValueError(f"{name} must have length 1 or {n}, got {len(values)}")
    return values


def simulate_rows(model, controllers: Sequence, *, scenario, plants=None, seeds=None,
                  ideal_wc=None, **options) -> RecordedBatch:
    """Simulate rows as one batch; a diverging row is recorded, the others are kept.

    Parameters
    ----------
    model : PiezoModel
        The time-domain model every row runs on.
    controllers : sequence
        One controller per row (all LADRC or all PID-type, as
        :func:`sim.closed_loop.simulate_batch` requires).
    scenario : sim.scenario.Scenario
    plants, seeds : sequence, optional
        Plant variation and noise seed per row (length 1 or one per row).
    ideal_wc : float or sequence of float, optional
        Ideal-loop bandwidth (one, or one per row).
    **options
        Further arguments of :func:`sim.closed_loop.simulate_batch` (``chunk``,
        ``ideal_order``, ``u_bound``, ...).

    Returns
    -------
    RecordedBatch
    """
    m = _model(model)
    n = len(controllers)
    plants_ = _per_row(plants, n, "plants")
    seeds_ = _per_row(seeds, n, "seeds")
    wcs = _per_row(None if ideal_wc is None else np.atleast_1d(ideal_wc), n, "ideal_wc")

    def run(rows):
        return simulate_batch(
            [controllers[i] for i in rows], scenario=scenario, actuator=m.actuator,
            hysteresis=m.hysteresis, plants=None if plants is None else [plants_[i] for i in rows],
            seeds=None if seeds is None else [seeds_[i] for i in rows],
            ideal_wc=None if ideal_wc is None else [float(wcs[i]) for i in rows], **options)

    diverged: dict = {}
    parts: list = []  # (rows, BatchResult) of the bounded parts, in row order

    def bisect(rows):
        # rows are independent: halve a batch that diverges until the diverging rows stand alone
        try:
            parts.append((rows, run(rows)))
        except SimulationDivergedError as exc:
            if len(rows) == 1:
                diverged[rows[0]] = SimulationDivergedError(rows[0], exc.time, exc.signal,
                                                            exc.value, exc.bound)
                return
            bisect(rows[:len(rows) // 2])
            bisect(rows[len(rows) // 2:])

    if n:
        bisect(list(range(n)))
    if not parts:
        return RecordedBatch(None, (), diverged)
    if len(parts) == 1:
        return RecordedBatch(parts[0][1], tuple(parts[0][0]), diverged)
    rows = tuple(i for r, _ in parts for i in r)
    return RecordedBatch(_stack([b for _, b in parts]), rows, diverged)


def _stack(batches: list) -> BatchResult:
    """The rows of several batches of one scenario as one batch (row order kept)."""
    changes = {}
    for name in ("y", "u", "u_applied", "x", "v", "aux", "u_max", "y_ideal", "ideal_wc"):
        if getattr(batches[0], name) is not None:
            changes[name] = np.concatenate([getattr(b, name) for b in batches])
    for name in ("seeds", "plants"):
        changes[name] = tuple(v for b in batches for v in getattr(b, name))
    return dataclasses.replace(batches[0], **changes)


def gap_spike_pct(result, scenario) -> float:
    """Height of the one-sample spike of ``r - y`` at the reference gaps, in % of the error scale.

    Parameters
    ----------
    result : sim.closed_loop.SimulationResult
        The run.
    scenario : sim.scenario.Scenario
        Its scenario (boundaries, ``h``, ``error_scale``).

    Returns
    -------
    float
        The spike in % of ``scenario.error_scale``.

    At every segment boundary ``k`` (``k > 0``) with ``reference_gaps`` on, the spike is
    ``|e(k) - (e(k-1) + e(k+1)) / 2|`` with ``e = r - y``: the one-sample departure from the
    smooth error. Where the reference moves at slope ``r'`` the hold makes it ``|r'| h``. NaN
    when the scenario has no gaps inside the run.
    """
    if not scenario.reference_gaps:
        return math.nan
    e = np.asarray(result.r) - np.asarray(result.y)
    best = math.nan
    for tb in scenario.boundaries:
        k = int(round(tb / scenario.h))
        if 0 < k < e.size - 1:
            s = abs(e[k] - 0.5 * (e[k - 1] + e[k + 1]))
            best = s if math.isnan(best) else max(best, s)
    return 100.0 * best / scenario.error_scale
