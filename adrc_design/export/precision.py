"""Is a precision enough for this design? The check the export runs before it writes code.

The exported controller computes in ``double``, ``float`` or a ``W``-bit fixed point. Two things
can go wrong when the arithmetic is coarser than the design needs, and the check measures both:

1. **Poles.** The coefficients rounded to the precision move the closed-loop poles. The measure
   is the word-length study's (:func:`adrc_design.export.wordlength.pole_deviation`): the
   largest ``|ln z_q - ln z_d| / (wc h)`` over the poles of the implemented update in closed loop
   with the design's own model (the ZOH chain of n integrators of gain ``b0``), computed from
   the exact rational value of every rounded coefficient (the observer's ``n + 1``-fold pole at
   ``exp(-wo h)`` moves most: a relative coefficient error ``delta`` moves it by about
   ``delta^(1/(n+1))``).
2. **Error figures.** The rounding of every operation (the state's too) changes what the loop
   does. The quantized controller, bit-exact (:class:`Float32Controller` for ``float``,
   :class:`~adrc_design.export.fixed.FixedPointController` for fixed point), runs a closed loop
   beside the ``double`` runtime, and their error figures are compared.

The loop is an argument (:class:`PrecisionLoop`): :class:`ChainLoop` is the design's own model
with a persistent excitation (a reference sine and an input disturbance with a sine and a step)
scaled to the signal ranges of the fixed-point formats and to the output limits. Another loop
(a case's plant) plugs in through the same two members.

A precision is adequate when the pole deviation is within ``tolerance_poles`` (1 %, the
word-length study's default) and every error figure is within ``tolerance_errors`` (2x) of the
double controller's; :func:`check_precision` also names the smallest adequate word length or
precision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Callable, Protocol

import numpy as np

from ..errors import InvalidParameterError, NumericallyUnreliableError
from ..runtime import LADRCController

if TYPE_CHECKING:  # pragma: no cover
    from ..design import LADRCDesign
    from .fixed import FixedPointPlan

__all__ = [
    "Float32Controller",
    "InsufficientPrecisionError",
]

#: the largest float32 and the magnitude from which a double rounds to infinity in float32
_FLT_MAX = float(np.finfo(np.float32).max)
_FLT_OVERFLOW = 2.0**128 - 2.0**103


def _f32(x) -> np.float32:
    """``(float)x`` as C converts a double (round to nearest); NaN for what is not a finite
    float (the C then holds the sample, as it does for infinity: one path, and numpy raises no
    floating-point warning on NaN arithmetic)."""
    x = float(x)
    if not abs(x) < _FLT_OVERFLOW:
        return np.float32(math.nan)
    return np.float32(x)


class Float32Controller(LADRCController):
    """Bit-exact model of the exported ``float`` C (the runtime's update in IEEE binary32).

    The runtime's generated update runs on ``numpy.float32`` state and inputs: every operation
    of the same text, in the same order, rounds to binary32 as the C does (coefficients and
    inputs converted as C converts a double to float). The generated C and this model agree bit
    for bit on every input (the tests compile the C and compare); the outputs are doubles, as
    the C API returns them.

    Parameters
    ----------
    design : LADRCDesign
    u_min, u_max : float, optional
    rate_limit : float, optional
        As :class:`~adrc_design.runtime.LADRCController`.

    Examples
    --------
    >>> from adrc_design import LADRCDesign
    >>> d = LADRCDesign(order=2, b0=2.0, wo=300.0, wc=100.0, h=1e-3)
    >>> ctl = Float32Controller(d)
    >>> u = ctl.step(1.0, 0.0)
    >>> u == float(__import__("numpy").float32(u)) and abs(u - d.runtime().step(1.0, 0.0)) < 1e-3
    True
    """

    _real = np.float32

    def _install(self, x, z, u, r, y, d, o=0.0, st=0) -> None:
        super()._install(x, z, u, r, y, d, o, st)
        raw_step, raw_applied = self.step, self.step_applied

        def step(r, y, r_derivatives=None):
            dd = None if r_derivatives is None else tuple(_f32(v) for v in r_derivatives)
            return float(raw_step(_f32(r), _f32(y), dd))

        def step_applied(r, y, u_applied, r_derivatives=None):
            dd = None if r_derivatives is None else tuple(_f32(v) for v in r_derivatives)
            return float(raw_applied(_f32(r), _f32(y), _f32(u_applied), dd))

        self.step, self.step_applied = step, step_applied

    def retune(self, wo=None, wc=None, b0=None, *, tau=None) -> None:
        """As :meth:`LADRCController.retune`, refused when ``exp(-h / tau)`` rounds to 1 in float."""
        new_wc = self._design.wc if wc is None else wc
        t = (1.0 / new_wc) if tau is None else tau
        if isinstance(t, (int, float)) and t > 0 and not _f32(math.exp(-self._design.h / t)) < 1:
            raise ValueError(f"tau = {t!r} s: exp(-h / tau) rounds to 1 in float")
        super().retune(wo, wc, b0, tau=tau)

    @property
    def u(self) -> float:
        """Last applied control (a double, as the C API returns it)."""
        return float(self._get()[2])


class InsufficientPrecisionError(NumericallyUnreliableError):
    """The chosen precision cannot hold the design (poles or error figures out of tolerance)."""
