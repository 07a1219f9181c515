"""Taking a discrete LADRC design to hardware: C code and fixed-point word lengths.

* :mod:`~adrc_design.export.c` - C99 source of the controller (``double``, ``float`` or
  fixed point), generated from the design's numbers;
* :mod:`~adrc_design.export.fixed` - Q formats, the integer update and its bit-exact model;
* :mod:`~adrc_design.export.precision` - can a precision hold the design? Quantized poles and
  error figures against double on the design's own loop (the export's check), and the bit-exact
  model of the float code;
* :mod:`~adrc_design.export.wordlength` - the word-length study: quantized closed-loop poles and
  the error figures of a case's scenario for W = 16 ... 64 bits.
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
