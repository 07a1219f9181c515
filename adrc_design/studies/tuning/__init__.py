"""Automatic tuning of LADRC bandwidths with casadi (IPOPT) against a simulated cost.

One package, two parts:

* the solver, which knows nothing about scenarios: box, cost terms, constraints, multi-start
  IPOPT, grid check, Pareto sweep (:class:`TuningProblem`, :func:`tune`, :func:`grid_search`,
  :func:`pareto_front`);
* the problem of a case (:mod:`~adrc_design.studies.tuning.cost`): the case's scenario
  simulated on its time-domain model as the cost (:class:`ScenarioCost`), the margins on its
  analysis plant as constraints, the case's :class:`TuningSpec` (:func:`tuning_problem`), and
  what a run reports (:func:`reported_point`, :func:`compare_designs`,
  :func:`held_out_check`).

Example (the paper's case)::

    from adrc_design.paper import paper_case
    from adrc_design.studies.tuning import tune, tuning_problem

    result = tune(tuning_problem(paper_case()))

The names of :mod:`~adrc_design.studies.tuning.cost` load on first use (it imports the
simulation); casadi is imported only when a tuning actually runs.
"""

from importlib import import_module

from ._problem import (
    Box,
    Constraint,
    ConstraintsFunction,
    ConstraintValue,
    TermsFunction,
    TuningProblem,
)
from ._solver import (
    GridResult,
    ParetoFront,
    StartResult,
    TuningResult,
    grid_search,
    pareto_front,
    tune,
)

#: names of the case's problem, loaded from .cost on first use (PEP 562)
_COST = ("DEFAULT_WEIGHTS", "FEEDFORWARD_WEIGHTS", "FEEDFORWARD_CHOICES", "TERM_NAMES",
         "TIME_DOMAIN_NAMES", "RobustnessLimits", "TuningSpec", "ScenarioCost", "tuning_problem",
         "compare_designs", "held_out_check", "reported_point", "TunedPoint", "HeldOutCheck",
         "DesignFigures", "TuningComparison", "margin_constraints", "nominal_ensemble",
         "robust_ensemble", "held_out_ensemble", "population_members", "ROBUST_ENSEMBLE",
         "HELD_OUT_ENSEMBLE")

__all__ = [
    "Box",
    "Constraint",
    "ConstraintValue",
    "ConstraintsFunction",
    "TermsFunction",
    "TuningProblem",
    "GridResult",
    "ParetoFront",
    "StartResult",
    "TuningResult",
    "grid_search",
    "pareto_front",
    "tune",
    *_COST,
]


def __getattr__(name):
    if name not in _COST:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.cost"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_COST))
