"""Automatic tuning of LADRC bandwidths with casadi (IPOPT) against a simulated cost.

The generic machinery (box, cost terms, constraints, multi-start IPOPT, grid check,
Pareto sweep) lives here and knows nothing about the scenario; the built-in paper
scenario problem is assembled in :mod:`adrc_design.paper.tuning`.

casadi is imported only when a tuning actually runs.
"""

from adrc_design.tuning._problem import (
    Box,
    Constraint,
    ConstraintValue,
    ConstraintsFunction,
    TermsFunction,
    TuningProblem,
)
from adrc_design.tuning._solver import (
    GridResult,
    ParetoFront,
    StartResult,
    TuningResult,
    grid_search,
    pareto_front,
    tune,
)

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
]
