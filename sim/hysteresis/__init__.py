"""Hysteresis operators: Preisach (exact, compiled), play and Prandtl-Ishlinskii, identification
from first-order reversal curves, and loop figures.

Modules
-------
:mod:`~sim.hysteresis.preisach`
    :class:`PreisachModel` (the operator, its inverses and densities), :class:`PreisachState`,
    :class:`PreisachKernelArrays`, :class:`HysteresisRecord`, the Everett table
    (:func:`everett_table`, :func:`weights_from_everett`) and :func:`demagnetizing_history`.
:mod:`~sim.hysteresis.forc`
    :class:`ForcData`, the canonical FORC inputs (:func:`forc_inputs`) and the Everett table
    from FORCs (:func:`everett_from_forc`, used by :meth:`PreisachModel.from_forc`).
:mod:`~sim.hysteresis.measurements`
    Simulated measurements on a model: :func:`measure_forc`, :func:`loop_characteristics`
    (:class:`LoopCharacteristics`).
:mod:`~sim.hysteresis.prandtl_ishlinskii`
    :func:`play` and :class:`PrandtlIshlinskii`.
:mod:`~sim.hysteresis.plots`
    Figures (matplotlib imported inside the functions).
:mod:`~sim.hysteresis.reference`
    Plain, slow reference implementations for the tests and benchmarks.
:mod:`~sim.hysteresis._kernels`
    The numba kernels and the per-sample interface for other compiled code.

Importing this package imports numpy only: the numba kernels are imported (and compiled or
loaded from the cache) on the first call that needs them.
"""

from .forc import ForcData, everett_from_forc, forc_inputs
from .measurements import LoopCharacteristics, loop_characteristics, measure_forc
from .prandtl_ishlinskii import PrandtlIshlinskii, play
from .preisach import (
    DEFAULT_GAUSSIAN,
    HysteresisRecord,
    PreisachKernelArrays,
    PreisachModel,
    PreisachState,
    demagnetizing_history,
    everett_table,
    weights_from_everett,
)

__all__ = [
    "PreisachModel",
    "PreisachState",
    "PreisachKernelArrays",
    "HysteresisRecord",
    "LoopCharacteristics",
    "ForcData",
    "PrandtlIshlinskii",
    "play",
    "everett_table",
    "weights_from_everett",
    "everett_from_forc",
    "forc_inputs",
    "measure_forc",
    "loop_characteristics",
    "demagnetizing_history",
    "DEFAULT_GAUSSIAN",
]
