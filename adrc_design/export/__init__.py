"""Taking a discrete LADRC design to hardware: C code, fixed point and the precision check.

* :mod:`~adrc_design.export.c` - C99 source of the controller (``double``, ``float`` or
  fixed point), generated from the design's numbers;
* :mod:`~adrc_design.export.fixed` - Q formats, the integer update, its bit-exact model, its
  compiled replays and the signal ranges of recorded inputs;
* :mod:`~adrc_design.export.precision` - can a precision hold the design? The quantized
  closed-loop poles (the exact pole measure), error figures against double on a loop (the
  design's own by default: the export's check), and the bit-exact model of the float code.

The word-length study over a case, and a case's closed loop as the check's loop, are a study
(:mod:`adrc_design.studies.wordlength`): this package knows no case.
"""

from .c import CSource, export_c, generate_c, make_test_vectors, write_c
from .fixed import (
    FixedPointController,
    FixedPointPlan,
    QFormat,
    SignalRanges,
    fixed_point_plan,
)
from .precision import (
    Float32Controller,
    PrecisionFinding,
    check_precision,
)

__all__ = [
    "CSource",
    "export_c",
    "generate_c",
    "write_c",
    "make_test_vectors",
    "check_precision",
    "PrecisionFinding",
    "Float32Controller",
    "FixedPointController",
    "FixedPointPlan",
    "QFormat",
    "SignalRanges",
    "fixed_point_plan",
]
