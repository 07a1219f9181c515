"""adrc-design: design, analysis and automatic tuning of Linear ADRC.

The public core is :class:`LADRCDesign` (gains, matrices and python-control systems derived
symbolically for any plant order) and :class:`LADRCController` (a per-sample runtime
controller). Importing this package is light: numpy only; sympy is loaded when a design first
needs numbers and python-control when a system is requested.

Layers: the core (:mod:`~adrc_design.symbolic`, :mod:`~adrc_design.design`,
:mod:`~adrc_design.runtime`, :mod:`~adrc_design.tuning`, :mod:`~adrc_design.baselines`,
:mod:`~adrc_design.errors`); the paper as one case study (:mod:`adrc_design.paper`); the
application (:mod:`adrc_design.config`, :mod:`adrc_design.report`, :mod:`adrc_design.cli`).
"""

from .design import (
    P_ON_VARIANTS,
    WC_RULE_RATIO,
    ConditioningWarning,
    ControllerMatrices,
    DiscreteESOMatrices,
    ESOMatrices,
    FilteredPID,
    LADRCDesign,
    TwoDOF,
)
from .errors import AdrcDesignError, ConfigError, InvalidParameterError, NumericallyUnreliableError
from .runtime import LADRCController

__all__ = [
    "P_ON_VARIANTS",
    "WC_RULE_RATIO",
    "AdrcDesignError",
    "InvalidParameterError",
    "ConfigError",
    "NumericallyUnreliableError",
    "LADRCDesign",
    "LADRCController",
    "ESOMatrices",
    "DiscreteESOMatrices",
    "ControllerMatrices",
    "ConditioningWarning",
    "TwoDOF",
    "FilteredPID",
]
