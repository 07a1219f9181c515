"""adrc-design: design, analysis and automatic tuning of Linear ADRC.

The public core is :class:`LADRCDesign` (gains, matrices and python-control systems derived
symbolically for any plant order) and :class:`LADRCController` (a per-sample runtime
controller). Importing this package is light: numpy only; sympy is loaded when a design first
needs numbers and python-control when a system is requested.
"""

from .design import (
    PAPER,
    P_ON_VARIANTS,
    ConditioningWarning,
    ControllerMatrices,
    DiscreteESOMatrices,
    ESOMatrices,
    FilteredPID,
    LADRCDesign,
    TwoDOF,
)
from .runtime import LADRCController

__all__ = [
    "PAPER",
    "P_ON_VARIANTS",
    "LADRCDesign",
    "LADRCController",
    "ESOMatrices",
    "DiscreteESOMatrices",
    "ControllerMatrices",
    "ConditioningWarning",
    "TwoDOF",
    "FilteredPID",
]
