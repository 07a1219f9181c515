"""The controllers of a case and what every time-domain study reads of a run.

* :data:`CONTROLLER_NAMES`, :func:`make_controller` - the LADRC of a design, or one of the
  case's baselines;
* :func:`gap_spike_pct` - the one-sample spike of ``r - y`` at the reference gaps.

The studies simulate with :func:`sim.closed_loop.simulate_batch` on the case's time-domain model
(``model=case.model``, any :mod:`sim.models` kind), recording a diverging row
(``on_divergence="record"``) instead of losing the others.
"""

from __future__ import annotations

import math

import numpy as np

from sim.controllers import DiscreteLADRC

from adrc_design.baselines import BASELINE_NAMES, Baselines

__all__ = ["CONTROLLER_NAMES", "gap_spike_pct", "make_controller"]

#: every controller a case can simulate, in table order: its LADRC and the baselines
CONTROLLER_NAMES = ("ladrc",) + BASELINE_NAMES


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
