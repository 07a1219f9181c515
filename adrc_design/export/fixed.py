"""Fixed-point implementation of a discrete LADRC: Q formats, the integer update, its bit-exact model.

One :class:`FixedPointPlan` is the single description of the integer arithmetic: the C generator
(:mod:`adrc_design.export.c`), the pure-Python model (:class:`FixedPointController`, Python
integers, the reference) and the compiled replay of the word-length study
(:mod:`adrc_design.export._kernels`, numba) all interpret the same list of operations.

Number format
-------------
Every value is a signed ``W``-bit integer ``q`` standing for ``q * 2**-f`` (Q format with ``f``
fractional bits; ``f`` may be negative or exceed ``W`` for very large or very small values).
Saturation is symmetric, ``|q| <= 2**(W-1) - 1``, so that negation never overflows.

* **Signals** share a format per group so that sums and differences of signals are exact:
  ``position`` (``r``, ``y``, the innovation ``e``, the control error ``d`` and ``z1``/``x1``),
  ``z2`` ... ``z{n+1}`` (each estimate ``z_i`` with its prediction ``x_i``) and ``u`` (the
  control before and after the limits). A group's integer bits cover its range times
  ``2**headroom_bits``; the rest of the word are fractional bits.
* **Coefficients** each get the largest ``f`` at which they fit the word, so the relative
  quantization error is below ``2**-(W-2)``. Coefficients exactly 1 or 0 in the ZOH model
  (read off the symbolic ``Phi``) are structural: no multiplication, no term.

Arithmetic (the same in C, the Python model and the compiled replay)
--------------------------------------------------------------------
* a product ``c * s`` is exact (``2W`` bits), then shifted to the target's format by
  ``f_c + f_s - f_target`` bits; right shifts **round half away from zero** (on the magnitude:
  ``floor(|p| / 2**k + 1/2)``), left shifts are exact; the result saturates to ``W`` bits;
* a sum is evaluated left to right, each partial sum saturated to ``W`` bits;
* conversions from ``double`` round half away from zero (C's ``round``) and saturate; NaN
  converts to 0 (an integer has no NaN);
* limits: ``if v > u_max: v = u_max; if v < u_min: v = u_min``, as the float controllers.

Update at sample k (the runtime's order: correct with ``y``, control from the corrected
estimate, clamp, predict with the applied ``u``)::

    e   = y - x1
    z_i = x_i + L_i * e                         i = 1..n+1
    d   = r - z1          (r - y for p_on="measured")
    v   = KV1 * d + KV2 * z2 + ... + KV{n+1} * z{n+1}     KV1 = k1/b0, KVi = -ki/b0, KV{n+1} = -1/b0
    u   = clamp(v)
    x_i = z_i + sum_j PHIij * z_j + Gi * u      (structural zeros and ones of Phi skipped)

The control law is multiplied out (``k_i / b0``) instead of dividing by ``b0``: a division has
no place in a fixed-point datapath.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import check_int, check_real
from ..errors import InvalidParameterError

if TYPE_CHECKING:  # pragma: no cover
    from ..design import LADRCDesign

__all__ = [
    "WORD_BITS_MIN",
    "WORD_BITS_MAX",
    "ROUNDING",
    "DEFAULT_HEADROOM_BITS",
    "QFormat",
    "Coefficient",
    "Term",
    "Assign",
    "SignalRanges",
    "FixedPointPlan",
    "fixed_point_plan",
    "FixedPointController",
    "check_word_bits",
    "word_max",
    "saturate",
    "sat_add",
    "mul_round",
    "quantize",
    "to_float",
    "signal_ranges",
    "replay_fixed",
    "replay_double",
]

#: allowed word lengths
WORD_BITS_MIN = 16
WORD_BITS_MAX = 64
#: the rounding of every right shift and conversion
ROUNDING = "round half away from zero"
#: default headroom above the recorded signal ranges: 2 bits (x4)
DEFAULT_HEADROOM_BITS = 2


# ----------------------------------------------------------------------------- integer primitives
def check_word_bits(word_bits, name: str = "word_bits") -> int:
    """``word_bits`` as an int in ``[16, 64]``.

    Parameters
    ----------
    word_bits : int
    name : str
        Name used in the error message.

    Returns
    -------
    int

    Raises
    ------
    TypeError
        Not an int (or a bool).
    ValueError
        Outside ``[16, 64]``.
    """
    return check_int(name, word_bits, minimum=WORD_BITS_MIN, maximum=WORD_BITS_MAX)


def word_max(word_bits: int) -> int:
    """Largest magnitude of a ``word_bits`` word under symmetric saturation: ``2**(W-1) - 1``.

    Parameters
    ----------
    word_bits : int

    Returns
    -------
    int
    """
    return (1 << (word_bits - 1)) - 1


def saturate(q: int, word_bits: int) -> int:
    """``q`` clipped to ``[-(2**(W-1) - 1), 2**(W-1) - 1]``.

    Parameters
    ----------
    q : int
    word_bits : int

    Returns
    -------
    int
    """
    m = word_max(word_bits)
    return m if q > m else (-m if q < -m else q)


def sat_add(a: int, b: int, word_bits: int) -> int:
    """Saturating sum of two words.

    Parameters
    ----------
    a, b : int
    word_bits : int

    Returns
    -------
    int
    """
    return saturate(a + b, word_bits)


def mul_round(a: int, b: int, shift: int, word_bits: int) -> int:
    """``saturate(round(a * b / 2**shift))``, rounding half away from zero; ``shift < 0`` shifts left.

    Parameters
    ----------
    a, b : int
        Words (the product is exact).
    shift : int
        Right shift (negative: left shift).
    word_bits : int

    Returns
    -------
    int

    Examples
    --------
    >>> mul_round(3, 1, 1, 16), mul_round(-3, 1, 1, 16), mul_round(5, 1, 2, 16)
    (2, -2, 1)
    >>> mul_round(1000, 1000, -10, 16)   # saturates at 2**15 - 1
    32767
    """
    p = a * b
    m = -p if p < 0 else p
    if shift > 0:
        m = ((m >> (shift - 1)) + 1) >> 1
    elif shift < 0:
        m <<= -shift
    mx = word_max(word_bits)
    if m > mx:
        m = mx
    return -m if p < 0 else m


def quantize(x: float, frac: int, word_bits: int) -> int:
    """The word nearest to ``x * 2**frac`` (half away from zero), saturated; NaN gives 0.

    Equal to the generated C's ``round(ldexp(x, frac))`` followed by the saturation test.

    Parameters
    ----------
    x : float
    frac : int
        Fractional bits.
    word_bits : int

    Returns
    -------
    int
    """
    x = float(x)
    if math.isnan(x):
        return 0
    if math.isinf(x):
        return word_max(word_bits) if x > 0 else -word_max(word_bits)
    num, den = x.as_integer_ratio()  # den is a power of two
    k = den.bit_length() - 1
    t = k - frac  # value = num * 2**-t
    m = abs(num)
    if t > 0:
        m = ((m >> (t - 1)) + 1) >> 1
    elif t < 0:
        # a huge left shift only needs to know that it saturates
        m = m << min(-t, word_bits + 1)
    m = min(m, word_max(word_bits))
    return -m if num < 0 else m


def to_float(q: int, frac: int) -> float:
    """``q * 2**-frac`` as a double (``ldexp((double)q, -frac)`` in the generated C).

    Parameters
    ----------
    q : int
    frac : int

    Returns
    -------
    float
    """
    return math.ldexp(float(q), -frac)


# ----------------------------------------------------------------------------- formats
@dataclass(frozen=True)
class QFormat:
    """A signed ``word_bits`` format with ``frac`` fractional bits: ``value = q * 2**-frac``.

    Attributes
    ----------
    frac : int
        Fractional bits (negative: the LSB is ``2**-frac > 1``).
    word_bits : int
        Word length W, sign included.
    """

    frac: int
    word_bits: int

    @property
    def int_bits(self) -> int:
        """Integer bits ``W - 1 - frac`` (sign excluded)."""
        return self.word_bits - 1 - self.frac

    @property
    def lsb(self) -> float:
        """Value of one LSB, ``2**-frac``."""
        return math.ldexp(1.0, -self.frac)

    @property
    def max_value(self) -> float:
        """Largest representable magnitude ``(2**(W-1) - 1) * 2**-frac``."""
        return to_float(word_max(self.word_bits), self.frac)

    def quantize(self, x: float) -> int:
        """The word of ``x`` in this format (:func:`quantize`).

        Parameters
        ----------
        x : float

        Returns
        -------
        int
        """
        return quantize(x, self.frac, self.word_bits)

    def to_float(self, q: int) -> float:
        """The value of the word ``q`` (:func:`to_float`).

        Parameters
        ----------
        q : int

        Returns
        -------
        float
        """
        return to_float(q, self.frac)

    def __str__(self) -> str:
        return f"Q{self.int_bits}.{self.frac}"


def _format_for_range(value_range: float, word_bits: int, headroom_bits: int) -> QFormat:
    """Most fractional bits such that ``value_range * 2**headroom_bits`` fits the word."""
    span = value_range * 2.0**headroom_bits
    if not span > 0.0:
        span = 1.0  # an identically zero signal: any format; keep an integer bit for clarity
    ib = max(math.frexp(span)[1], -(1 << 20))  # span < 2**ib
    return QFormat(word_bits - 1 - ib, word_bits)


def _coefficient_frac(value: float, word_bits: int) -> int:
    """Largest ``f`` with ``|round(value * 2**f)| <= 2**(W-1) - 1`` (``value`` != 0)."""
    e = math.frexp(abs(value))[1]  # 2**(e-1) <= |value| < 2**e, so |value| 2**f < 2**(W-1)
    f = word_bits - 1 - e
    # rounding can still reach 2**(W-1) when |value| is within half an LSB of 2**e
    if abs(Fraction(value)) * Fraction(2) ** f + Fraction(1, 2) >= word_max(word_bits) + 1:
        f -= 1
    return f


@dataclass(frozen=True)
class Coefficient:
    """A coefficient of the integer update: its designed value and its W-bit word.

    Attributes
    ----------
    name : str
        Name in the generated code (``L1``, ``KV2``, ``PHI12``, ``G1``, ``NEGB0``).
    value : float
        Designed (double) value.
    q : int
        The word; the implemented value is ``q * 2**-frac``.
    frac : int
        Its fractional bits.
    """

    name: str
    value: float
    q: int
    frac: int

    @property
    def exact(self) -> Fraction:
        """Implemented value as an exact fraction."""
        return Fraction(self.q) / Fraction(2) ** self.frac if self.frac >= 0 else \
            Fraction(self.q * 2 ** (-self.frac))

    @property
    def quantized(self) -> float:
        """Implemented value as a double (exact for W <= 54)."""
        return to_float(self.q, self.frac)

    @property
    def relative_error(self) -> float:
        """``|quantized - value| / |value|``."""
        return float(abs(self.exact - Fraction(self.value)) / abs(Fraction(self.value)))


@dataclass(frozen=True)
class Term:
    """One term of a sum: ``sign * src`` (plain) or ``coef * src`` rounded by ``shift`` bits.

    Attributes
    ----------
    src : str
        Source signal.
    coef : str or None
        Coefficient name; ``None`` for a plain term.
    sign : int
        +1 or -1 (plain terms).
    shift : int
        ``f_coef + f_src - f_target`` (products).
    """

    src: str
    coef: str | None = None
    sign: int = 1
    shift: int = 0


@dataclass(frozen=True)
class Assign:
    """``target = saturating left-to-right sum of terms`` (or a clamp when ``clamp`` is set).

    Attributes
    ----------
    target : str
    terms : tuple of Term
    clamp : (int or None, int or None) or None
        Lower and upper limit words of a clamp (``target = clamp(terms[0])``).
    """

    target: str
    terms: tuple[Term, ...]
    clamp: tuple[int | None, int | None] | None = None


@dataclass(frozen=True)
class SignalRanges:
    """Largest magnitudes of the controller's signals, from which the Q formats are chosen.

    Every range must also cover the terms and partial sums of the sums computed into that
    format (sums saturate term by term): for ``u`` that is the control law's
    ``k1 d / b0``, ``k2 z2 / b0``, ..., which cancel to a much smaller ``u``.

    Attributes
    ----------
    position : float
        ``r``, ``y``, ``e``, ``d``, ``z1`` (reference units).
    states : tuple of float
        ``z2 ... z{n+1}`` (the derivatives and the total disturbance ``f``).
    u : float
        The control before the limits.
    source : str
        Where the numbers come from (shown in the generated header).
    """

    position: float
    states: tuple[float, ...]
    u: float
    source: str = "given"

    def __post_init__(self) -> None:
        vals = [self.position, *self.states, self.u]
        names = ["position", *(f"z{i + 2}" for i in range(len(self.states))), "u"]
        for n_, v in zip(names, vals):
            check_real(f"range of {n_}", v, what="a finite float > 0")
            if not v > 0:
                raise InvalidParameterError(f"range of {n_} must be a finite float > 0, got {v}")
        object.__setattr__(self, "states", tuple(float(v) for v in self.states))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``position``, ``z2`` ..., ``u``, ``source``)."""
        out: dict[str, Any] = {"position": self.position}
        out.update({f"z{i + 2}": v for i, v in enumerate(self.states)})
        out.update(u=self.u, source=self.source)
        return out


def _signal_group(sig: str) -> str:
    if sig in ("r", "y", "e", "d", "x1", "z1"):
        return "position"
    if sig in ("v", "u", "ua", "du"):
        return "u"
    return "z" + sig[1:]  # x_i / z_i


@dataclass(frozen=True)
class FixedPointPlan:
    """Everything the integer implementation of one design needs, for one word length.

    Build it with :func:`fixed_point_plan`. ``step`` lists the update of one sample in order
    (correction, law, clamp, prediction), ``applied`` the correction of the prediction by an
    applied control ``ua`` (``du = ua - u``, ``x_i += G_i du``); the bumpless restart sets
    ``x1 = y``, ``x_i = 0``, ``x{n+1} = f`` with ``f`` the word nearest ``-b0 u`` for which the
    law at rest gives ``u`` (:meth:`FixedPointController.reset_q`).

    Attributes
    ----------
    design : dict
        ``LADRCDesign.to_dict()`` of the design.
    word_bits : int
        W.
    headroom_bits : int
        Bits above the recorded ranges.
    ranges : SignalRanges
    formats : dict of str to QFormat
        Per signal group: ``position``, ``z2`` ..., ``u``.
    coefficients : dict of str to Coefficient
    step : tuple of Assign
    u_limits : (int or None, int or None)
        The limits as words of the ``u`` format.
    u_limits_float : (float or None, float or None)
        The limits as given.
    applied : tuple of Assign
        The applied-control correction of the prediction.
    notes : tuple of str
        Remarks (e.g. a term that rounds to zero at this W, a widened format).
    """

    design: dict
    word_bits: int
    headroom_bits: int
    ranges: SignalRanges
    formats: dict
    coefficients: dict
    step: tuple
    u_limits: tuple
    u_limits_float: tuple
    applied: tuple = field(default=())
    notes: tuple = field(default=())

    @property
    def order(self) -> int:
        """Plant order n."""
        return int(self.design["order"])

    @property
    def n_states(self) -> int:
        """n + 1."""
        return self.order + 1

    def signal_format(self, sig: str) -> QFormat:
        """The format of a signal.

        Parameters
        ----------
        sig : str
            ``r``, ``y``, ``e``, ``d``, ``v``, ``u``, ``x{i}`` or ``z{i}``.

        Returns
        -------
        QFormat
        """
        return self.formats[_signal_group(sig)]

    def signals(self) -> list[str]:
        """Signals of the update in slot order (inputs, states, intermediates)."""
        N = self.n_states
        return (["r", "y"] + [f"x{i}" for i in range(1, N + 1)] + [f"z{i}" for i in range(1, N + 1)]
                + ["e", "d", "v", "u", "ua", "du"])

    @property
    def predict(self) -> tuple:
        """The prediction ``x = Phi z + Gamma u`` (the last ``n + 1`` operations of ``step``)."""
        return self.step[-self.n_states:]

    def reset_shift(self) -> int:
        """Shift of ``x{n+1} = NEGB0 * u`` in the bumpless reset."""
        c = self.coefficients["NEGB0"]
        return c.frac + self.formats["u"].frac - self.signal_format(f"x{self.n_states}").frac

    def law_shift(self) -> int:
        """Shift of the law's term ``KV{n+1} * z{n+1}`` (the whole law at the reset state)."""
        law = next(a for a in self.step if a.target == "v")
        return law.terms[-1].shift

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: formats, coefficients (value, word, frac, relative error)."""
        return {
            "word_bits": self.word_bits,
            "headroom_bits": self.headroom_bits,
            "rounding": ROUNDING,
            "saturation": f"symmetric, |q| <= 2^{self.word_bits - 1} - 1",
            "ranges": self.ranges.to_dict(),
            "formats": {k: {"q": str(f), "frac": f.frac, "lsb": f.lsb, "max": f.max_value}
                        for k, f in self.formats.items()},
            "coefficients": {k: {"value": c.value, "q": c.q, "frac": c.frac,
                                 "relative_error": c.relative_error}
                             for k, c in self.coefficients.items()},
            "u_limits": list(self.u_limits_float),
        }


@functools.lru_cache(maxsize=None)
def _structure(order: int):
    """Structural zeros/ones of the ZOH model from the symbolic core (``sympy`` Integers)."""
    import sympy as sp

    from .. import symbolic

    Phi, Gamma, _ = symbolic.zoh_model(order)
    N = order + 1
    phi = tuple(tuple((0 if Phi[i, j] == 0 else (1 if Phi[i, j] == 1 else None)) for j in range(N))
                for i in range(N))
    gam = tuple(0 if sp.simplify(Gamma[i, 0]) == 0 else None for i in range(N))
    return phi, gam  # tuples: the cached result cannot be changed by a caller


def fixed_point_plan(design: "LADRCDesign", word_bits: int, ranges: SignalRanges, *,
                     u_min: float | None = None, u_max: float | None = None,
                     headroom_bits: int = DEFAULT_HEADROOM_BITS,
                     names: dict | None = None, check: bool = True) -> FixedPointPlan:
    """The integer implementation of a discrete design at word length ``word_bits``.

    Parameters
    ----------
    design : LADRCDesign
        A discrete design (``h`` set).
    word_bits : int
        W in ``[16, 64]``.
    ranges : SignalRanges
        Signal magnitudes (e.g. recorded on the paper scenario). The ``u`` range is widened to
        the limits, and the disturbance estimate's to ``|b0|`` times the largest limit (the
        ``u`` range without limits) where its format would not hold that: the bumpless reset
        sets ``f = -b0 u`` for a held ``u`` up to the limits (the law's term ``-f / b0`` then
        fits ``u``).
    u_min, u_max : float, optional
        Output limits (``u_min < u_max``).
    headroom_bits : int
        Extra integer bits above the ranges, in ``[0, 16]``.
    names : dict, optional
        How the caller names ``ranges``, ``u_min`` and ``u_max`` in messages (the command line
        passes ``--ranges``, ...); default the parameter names.
    check : bool
        Refuse formats that cannot represent the design (below); ``False`` for a plan used only
        for its operation list or coefficients (placeholder ranges).

    Returns
    -------
    FixedPointPlan

    Raises
    ------
    TypeError
        ``design`` is not an ``LADRCDesign``; a number of the wrong type.
    ValueError
        The design is continuous; ``word_bits`` or ``headroom_bits`` out of range; the ranges do
        not match the order; a limit not finite or ``u_min >= u_max``; a coefficient that is not
        finite; ranges whose formats cannot represent the design even at 64 bits (a term of the
        update that rounds to zero for every value of its format, limits the ``u`` format does
        not resolve). At a shorter word the same losses are notes: the precision check judges
        them.
    """
    from ..design import LADRCDesign

    if not isinstance(design, LADRCDesign):
        raise TypeError(f"design must be an LADRCDesign, got {type(design).__name__}")
    if design.h is None:
        raise ValueError("design.h must be a finite float > 0 for a fixed-point controller, got None")
    W = check_word_bits(word_bits)
    hb = check_int("headroom_bits", headroom_bits, minimum=0, maximum=16)
    if not isinstance(ranges, SignalRanges):
        raise TypeError(f"ranges must be a SignalRanges, got {type(ranges).__name__}")
    n = design.order
    N = n + 1
    if len(ranges.states) != n:
        raise ValueError(f"ranges.states must have {n} entries (z2..z{N}) for order {n}, "
                         f"got {len(ranges.states)}")
    lims = []
    for name, v in (("u_min", u_min), ("u_max", u_max)):
        lims.append(None if v is None else check_real(name, v, what="None or a finite float"))
    if lims[0] is not None and lims[1] is not None and not lims[0] < lims[1]:
        raise ValueError(f"u_min must be < u_max, got u_min={lims[0]}, u_max={lims[1]}")

    opt = {"ranges": "ranges", "u_min": "u_min", "u_max": "u_max"} | dict(names or {})
    notes = []
    u_range = max([ranges.u] + [abs(v) for v in lims if v is not None])
    # the reset's f = -b0 u for a held u up to the limits (the u range without limits) must fit
    # the disturbance estimate's format: widened (with the headroom) only where it does not
    states = list(ranges.states)
    held = [abs(v) for v in lims if v is not None]
    f_reset = abs(design.b0) * (max(held) if held else ranges.u)
    if f_reset > _format_for_range(states[-1], W, hb).max_value:
        notes.append(f"the z{N} (disturbance estimate) range is widened from {states[-1]:.4g} to "
                     f"|b0| |u| = {f_reset:.4g}, which a bumpless reset at the limits needs")
        states[-1] = f_reset
    formats = {"position": _format_for_range(ranges.position, W, hb)}
    for i, rng in enumerate(states):
        formats[f"z{i + 2}"] = _format_for_range(rng, W, hb)
    formats["u"] = _format_for_range(u_range, W, hb)
    if formats["u"].lsb > ranges.u:
        raise InvalidParameterError(
            f"the limits {opt['u_min']}={lims[0]}, {opt['u_max']}={lims[1]} are so large that the "
            f"u format's LSB {formats['u'].lsb:.3g} exceeds the control's range {ranges.u:.3g}: "
            "the controller could only output 0")

    try:
        dm = design.discrete_matrices()
        L, k = design.beta_current, design.k
    except (OverflowError, ZeroDivisionError) as exc:
        raise InvalidParameterError(f"the design's coefficients overflow ({exc}): b0, wo, wc or h "
                                    "out of a usable range") from None
    Phi, Gamma = dm.Phi, dm.Gamma[:, 0]
    b0 = design.b0
    phi_s, gam_s = _structure(n)

    values: dict[str, float] = {}
    for i in range(N):
        values[f"L{i + 1}"] = float(L[i])
    values["KV1"] = float(k[0]) / b0
    for i in range(1, n):
        values[f"KV{i + 1}"] = -float(k[i]) / b0
    values[f"KV{N}"] = -1.0 / b0
    for i in range(N):
        for j in range(N):
            if phi_s[i][j] is None:
                values[f"PHI{i + 1}{j + 1}" if N < 10 else f"PHI{i + 1}_{j + 1}"] = float(Phi[i, j])
        if gam_s[i] is None:
            values[f"G{i + 1}"] = float(Gamma[i])
    values["NEGB0"] = -b0
    coefs = {}
    for name, v in values.items():
        if not (math.isfinite(v) and v != 0.0):
            raise InvalidParameterError(f"coefficient {name} = {v!r} of the design is not a finite "
                                        "nonzero number: b0, wo, wc or h out of a usable range")
        f = _coefficient_frac(v, W)
        coefs[name] = Coefficient(name, v, quantize(v, f, W), f)

    def fr(sig):
        return formats[_signal_group(sig)].frac

    def prod(src, cname, target):
        c = coefs[cname]
        return Term(src, cname, 1, c.frac + fr(src) - fr(target))

    step = [Assign("e", (Term("y"), Term("x1", sign=-1)))]
    for i in range(1, N + 1):
        step.append(Assign(f"z{i}", (Term(f"x{i}"), prod("e", f"L{i}", f"z{i}"))))
    step.append(Assign("d", (Term("r"), Term("y" if design.p_on == "measured" else "z1", sign=-1))))
    step.append(Assign("v", (prod("d", "KV1", "v"),)
                       + tuple(prod(f"z{i}", f"KV{i}", "v") for i in range(2, N + 1))))
    fu = formats["u"]
    qlims = tuple(None if v is None else fu.quantize(v) for v in lims)
    step.append(Assign("u", (Term("v"),), clamp=qlims))
    for i in range(N):
        terms = []
        for j in range(N):
            s = phi_s[i][j]
            if s == 1:
                terms.append(Term(f"z{j + 1}"))
            elif s is None:
                nm = f"PHI{i + 1}{j + 1}" if N < 10 else f"PHI{i + 1}_{j + 1}"
                terms.append(prod(f"z{j + 1}", nm, f"x{i + 1}"))
        if gam_s[i] is None:
            terms.append(prod("u", f"G{i + 1}", f"x{i + 1}"))
        step.append(Assign(f"x{i + 1}", tuple(terms)))
    applied = [Assign("du", (Term("ua"), Term("u", sign=-1)))]
    applied += [Assign(f"x{i + 1}", (Term(f"x{i + 1}"), prod("du", f"G{i + 1}", f"x{i + 1}")))
                for i in range(N) if gam_s[i] is None]
    plan = FixedPointPlan(design=design.to_dict(), word_bits=W, headroom_bits=hb, ranges=ranges,
                          formats=formats, coefficients=coefs, step=tuple(step), u_limits=qlims,
                          u_limits_float=tuple(lims), applied=tuple(applied))
    lost = _losses(plan) if check else []
    if lost and W < WORD_BITS_MAX:
        wide = fixed_point_plan(design, WORD_BITS_MAX, ranges, u_min=u_min, u_max=u_max,
                                headroom_bits=hb, names=names)  # raises if 64 bits lose them too
        del wide
    elif lost:
        raise InvalidParameterError(
            f"{opt['ranges']} ({ranges.source}): the formats cannot represent the design even in "
            f"64-bit words: {lost[0]}; the ranges must be the magnitudes the signals reach, in "
            "the units of r, y and u")
    notes += [f"at W = {W}: {msg}" for msg in lost]
    return dataclasses.replace(plan, notes=tuple(notes))


def _losses(plan: FixedPointPlan) -> list[str]:
    """What the formats of ``plan`` lose entirely: product terms that round to zero for every
    value of their source's format, and limits the ``u`` format does not resolve (to 1 %)."""
    out = []
    wmax = word_max(plan.word_bits)
    for a in plan.step + plan.applied:
        for t in a.terms:
            if t.coef is None:
                continue
            q = abs(plan.coefficients[t.coef].q)
            if mul_round(q, wmax, t.shift, plan.word_bits) == 0:
                out.append(f"{t.coef} * {t.src} -> {a.target} rounds to zero for every {t.src} "
                           f"up to {plan.signal_format(t.src).max_value:.3g} (the {a.target} "
                           f"format's LSB is {plan.signal_format(a.target).lsb:.3g})")
    fu = plan.formats["u"]
    for name, lim in zip(("u_min", "u_max"), plan.u_limits_float):
        if lim is not None and lim != 0.0 and abs(fu.to_float(fu.quantize(lim)) - lim) > 0.01 * abs(lim):
            out.append(f"the limit {name} = {lim!r} is not resolved by the u format (LSB "
                       f"{fu.lsb:.3g})")
    return out


# ----------------------------------------------------------------------------- bit-exact model
class FixedPointController:
    """Bit-exact model of the generated fixed-point C, in Python integers (the reference).

    Parameters
    ----------
    plan : FixedPointPlan

    Notes
    -----
    ``step_q`` / ``step_applied_q`` / ``reset_q`` work on words (the generated ``PREFIX_step_q``
    ...); ``step`` / ``step_applied`` / ``reset`` take doubles as the generated ``PREFIX_step``
    ... do: a non-finite input holds the sample (zero innovation, the last applied ``u`` held
    and predicted with, :attr:`status` ``NONFINITE_INPUT``: the policy of every exported
    precision and of :class:`~adrc_design.runtime.LADRCController`), finite ones are converted
    with :func:`quantize` (saturated). Raw words are saturated to ``W`` bits first, as in C.

    Examples
    --------
    >>> from adrc_design import LADRCDesign
    >>> from adrc_design.export.fixed import FixedPointController, SignalRanges, fixed_point_plan
    >>> d = LADRCDesign(order=1, b0=1.0, wo=20.0, wc=5.0, h=1e-3)
    >>> plan = fixed_point_plan(d, 24, SignalRanges(1.0, (1.0,), 1.0))
    >>> ctl = FixedPointController(plan)
    >>> u = ctl.step(1.0, 0.0)
    >>> abs(u - d.runtime().step(1.0, 0.0)) < 1e-4
    True
    """

    def __init__(self, plan: FixedPointPlan):
        if not isinstance(plan, FixedPointPlan):
            raise TypeError(f"plan must be a FixedPointPlan, got {type(plan).__name__}")
        self._plan = plan
        self._W = plan.word_bits
        self._c = {k: c.q for k, c in plan.coefficients.items()}
        self._h = float(plan.design["h"])
        self.init()

    @property
    def plan(self) -> FixedPointPlan:
        """The plan this model implements."""
        return self._plan

    def init(self) -> None:
        """Zero state, no rate limit (``PREFIX_init``)."""
        N = self._plan.n_states
        self.s = {f"x{i}": 0 for i in range(1, N + 1)}
        self.s.update({f"z{i}": 0 for i in range(1, N + 1)})
        self.s["u"] = 0
        self.rate_on = False
        self.du = 0
        self.status = 0

    def _run(self, ops) -> None:
        W = self._W
        c = self._c
        s = self.s
        for a in ops:
            if a.clamp is not None:
                s[a.target] = self._clamp(s[a.terms[0].src])
                continue
            acc = None
            for t in a.terms:
                if t.coef is None:
                    val = s[t.src] if t.sign > 0 else -s[t.src]
                else:
                    val = mul_round(c[t.coef], s[t.src], t.shift, W)
                acc = val if acc is None else sat_add(acc, val, W)
            s[a.target] = acc

    def _clamp(self, q: int) -> int:
        """Rate limit (from the last applied ``u``), then the limits; sets :attr:`status`."""
        W = self._W
        st = 0
        if self.rate_on:
            hi_r, lo_r = sat_add(self.s["u"], self.du, W), sat_add(self.s["u"], -self.du, W)
            if q > hi_r:
                q, st = hi_r, 2
            elif q < lo_r:
                q, st = lo_r, 2
        lo, hi = self._plan.u_limits
        if hi is not None and q > hi:
            q, st = hi, st | 1
        if lo is not None and q < lo:
            q, st = lo, st | 1
        self.status = st
        return q

    def _limit(self, q: int) -> int:
        lo, hi = self._plan.u_limits
        if hi is not None and q > hi:
            q = hi
        if lo is not None and q < lo:
            q = lo
        return q

    def _holding_f(self, u_q: int) -> int:
        """The ``f`` word nearest ``-b0 u`` (within 4 LSB) for which the law at rest gives ``u``."""
        W = self._W
        c = self._c
        N = self._plan.n_states
        kv, shift = c[f"KV{N}"], self._plan.law_shift()

        def err(f):
            return abs(sat_add(mul_round(kv, f, shift, W), -u_q, W))

        f0 = mul_round(c["NEGB0"], u_q, self._plan.reset_shift(), W)
        best, e0 = f0, err(f0)
        for step in (-1, 1):
            f = f0
            for _ in range(4):
                if e0 == 0:
                    return best
                f = sat_add(f, step, W)
                e = err(f)
                if e < e0:
                    best, e0 = f, e
        return best

    def reset_q(self, y_q: int, u_q: int) -> None:
        """Bumpless restart on words: ``x1 = z1 = y``, derivatives 0, ``x{n+1} = z{n+1} = f``.

        ``f`` is the word nearest ``-b0 u`` for which the law at rest gives ``u``: the next
        ``step_q(y, y)`` returns ``u`` exactly when a word allows (``PREFIX_reset_q``).

        Parameters
        ----------
        y_q : int
            Output word (position format).
        u_q : int
            Held control word (u format), limited as ``step_q`` limits.
        """
        W = self._W
        N = self._plan.n_states
        y_q = saturate(int(y_q), W)
        u_q = self._limit(saturate(int(u_q), W))
        vals = [y_q] + [0] * (N - 2) + [self._holding_f(u_q)]
        for i in range(1, N + 1):
            self.s[f"x{i}"] = vals[i - 1]
            self.s[f"z{i}"] = vals[i - 1]
        self.s["u"] = u_q
        self.status = 0

    def reset(self, y: float, u: float) -> None:
        """Bumpless restart from doubles (converted as the generated C does).

        Parameters
        ----------
        y : float
            Current output.
        u : float
            Held control.

        Raises
        ------
        ValueError
            ``y`` or ``u`` not finite (the C returns -1 and keeps its state).
        """
        if not (math.isfinite(y) and math.isfinite(u)):
            raise ValueError(f"reset needs a finite y and u, got {y!r} and {u!r}")
        self.reset_q(self._plan.signal_format("y").quantize(y), self._plan.formats["u"].quantize(u))

    def set_rate_limit(self, rate: float) -> None:
        """``|du/dt| <= rate`` (control units per s), ``+inf`` removes it (``PREFIX_set_rate_limit``).

        The limit per sample is the word of ``rate h`` in the u format.

        Parameters
        ----------
        rate : float
            Largest rate of change in control units per second (> 0), or ``math.inf``.

        Raises
        ------
        ValueError
            ``rate`` not > 0, or so small that ``rate h`` rounds to no word (the C returns -1).
        """
        if rate == math.inf:
            self.rate_on = False
            return
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"rate must be > 0 (or +inf: no limit), got {rate!r}")
        q = self._plan.formats["u"].quantize(rate * self._h)
        if q < 1:
            raise ValueError(f"rate {rate!r}: rate h rounds to no word of the u format")
        self.du, self.rate_on = q, True

    def hold(self) -> int:
        """The non-finite-input sample: zero innovation, ``u`` held and predicted with."""
        N = self._plan.n_states
        for i in range(1, N + 1):
            self.s[f"z{i}"] = self.s[f"x{i}"]
        self._run(self._plan.predict)
        self.status = 4
        return self.s["u"]

    def step_q(self, r_q: int, y_q: int) -> int:
        """One sample on words.

        Parameters
        ----------
        r_q, y_q : int
            Reference and measurement words (position format; saturated first).

        Returns
        -------
        int
            The applied control word.
        """
        W = self._W
        self.s["r"] = saturate(int(r_q), W)
        self.s["y"] = saturate(int(y_q), W)
        self._run(self._plan.step)
        return self.s["u"]

    def step_applied_q(self, r_q: int, y_q: int, ua_q: int) -> int:
        """One sample after the actuator applied ``ua`` (u format) instead of the last ``u``.

        Parameters
        ----------
        r_q, y_q : int
            Reference and measurement words (position format).
        ua_q : int
            The applied control word (u format): the prediction is corrected by
            ``Gamma (ua - u)`` first and the rate limit starts from it.

        Returns
        -------
        int
            The applied control word.
        """
        self.s["ua"] = saturate(int(ua_q), self._W)
        self._run(self._plan.applied)
        self.s["u"] = self.s["ua"]
        return self.step_q(r_q, y_q)

    def step(self, r: float, y: float) -> float:
        """One sample from doubles (converted as the generated C does).

        Parameters
        ----------
        r, y : float
            Reference and measurement.

        Returns
        -------
        float
            The applied control.
        """
        fu = self._plan.formats["u"]
        if not (math.isfinite(r) and math.isfinite(y)):
            return fu.to_float(self.hold())
        fp = self._plan.signal_format("r")
        return fu.to_float(self.step_q(fp.quantize(r), fp.quantize(y)))

    def step_applied(self, r: float, y: float, u_applied: float) -> float:
        """:meth:`step_applied_q` from doubles (a non-finite input holds the sample).

        Parameters
        ----------
        r, y : float
            Reference and measurement.
        u_applied : float
            What the actuator applied since the last sample.

        Returns
        -------
        float
            The applied control.
        """
        fu = self._plan.formats["u"]
        if not (math.isfinite(r) and math.isfinite(y) and math.isfinite(u_applied)):
            return fu.to_float(self.hold())
        fp = self._plan.signal_format("r")
        return fu.to_float(self.step_applied_q(fp.quantize(r), fp.quantize(y),
                                               fu.quantize(u_applied)))

    @property
    def u(self) -> float:
        """Last applied control as a double."""
        return self._plan.formats["u"].to_float(self.s["u"])

    @property
    def state(self) -> dict:
        """Copy of the words ``x1..``, ``z1..``, ``u``."""
        N = self._plan.n_states
        keys = [f"x{i}" for i in range(1, N + 1)] + [f"z{i}" for i in range(1, N + 1)] + ["u"]
        return {k: self.s[k] for k in keys}


# ----------------------------------------------------------------------------- replays
def replay_double(plan: FixedPointPlan, r, y, coefficients="quantized"):
    """The plan's update in double arithmetic on recorded inputs (compiled; open loop).

    The operation list of ``plan`` (the integer update's, limits included) runs from zero state
    on ``r``, ``y`` with real coefficients and no rounding of the signals: the twin of the
    integer update that differs from it by the signal quantization only (with the quantized
    coefficients), or the designed controller (with the designed ones).

    Parameters
    ----------
    plan : FixedPointPlan
    r, y : array_like
        Reference and measurement as the controller sees them (same length).
    coefficients : {"quantized", "designed"} or mapping of str to float
        The coefficient values: the plan's words, the designed values, or one value per
        coefficient name of the plan (e.g. another precision's).

    Returns
    -------
    u : ndarray
        The control at every sample.
    peaks : dict of str to float
        The largest magnitude of every signal (and partial sum computed into it).
    """
    from . import _kernels as K

    enc = K.encode(plan, coefficients)
    r = np.ascontiguousarray(r, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    u = np.empty(r.shape[0])
    mx = np.zeros(enc["n_slots"])
    K.replay_float(enc["op_target"], enc["op_kind"], enc["op_start"], enc["op_end"],
                   enc["t_src"], enc["t_kind"], enc["t_sign"], enc["t_val"], enc["n_slots"],
                   enc["slot_r"], enc["slot_y"], enc["slot_u"], enc["has_lo"], enc["has_hi"],
                   enc["lo_f"], enc["hi_f"], r, y, u, mx)
    return u, dict(zip(plan.signals(), mx.tolist()))


def replay_fixed(plan: FixedPointPlan, r, y) -> np.ndarray:
    """The bit-exact integer update of ``plan`` on recorded inputs (compiled; open loop).

    Word for word :class:`FixedPointController` (``step``) from its initial state.

    Parameters
    ----------
    plan : FixedPointPlan
    r, y : array_like
        Reference and measurement as the controller sees them (same length).

    Returns
    -------
    ndarray of int64
        The control word at every sample (``u = q * 2**-plan.formats["u"].frac``).
    """
    from . import _kernels as K

    enc = K.encode(plan)
    r = np.ascontiguousarray(r, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    uq = np.empty(r.shape[0], dtype=np.int64)
    K.replay_fixed(enc["op_target"], enc["op_kind"], enc["op_start"], enc["op_end"],
                   enc["t_src"], enc["t_kind"], enc["t_sign"], enc["t_q"], enc["t_shift"],
                   enc["n_slots"], enc["slot_r"], enc["slot_y"], enc["slot_u"], enc["wmax"],
                   enc["frac_in"], enc["has_lo"], enc["has_hi"], enc["lo_q"], enc["hi_q"],
                   r, y, uq)
    return uq


def signal_ranges(design: "LADRCDesign", r, y, *, u_min: float | None = None,
                  u_max: float | None = None, source: str = "recorded") -> SignalRanges:
    """Largest magnitudes of the controller's signals on recorded inputs ``r``, ``y``.

    The update (the operation list of :func:`fixed_point_plan`, designed coefficients, double
    arithmetic) runs from zero state on the inputs; the position range covers ``r``, ``y``,
    ``e``, ``d`` and ``z1``/``x1``, each state range ``z_i``/``x_i``, the ``u`` range the control
    before the limits; each range also covers the terms and partial sums of the sums computed
    into that format (in the control law, ``k2 z2 / b0`` is far larger than ``u``).

    Parameters
    ----------
    design : LADRCDesign
    r, y : array_like
        Reference and measurement as the controller sees them.
    u_min, u_max : float, optional
        The controller's limits.
    source : str
        Description kept in the result.

    Returns
    -------
    SignalRanges

    Raises
    ------
    ValueError
        ``r`` and ``y`` differ in length, are empty or not finite, or the replay is not finite.
    """
    r = np.asarray(r, dtype=float)
    y = np.asarray(y, dtype=float)
    if r.ndim != 1 or r.shape != y.shape or r.size == 0:
        raise ValueError(f"r and y must be 1-D of one nonzero length, got {r.shape} and {y.shape}")
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(y))):
        raise ValueError("r and y must be finite")
    n = design.order
    probe = fixed_point_plan(design, WORD_BITS_MAX, SignalRanges(1.0, (1.0,) * n, 1.0),
                             u_min=u_min, u_max=u_max, headroom_bits=0, check=False)
    _, mx = replay_double(probe, r, y, "designed")
    if not all(math.isfinite(v) for v in mx.values()):
        raise ValueError("the controller's signals are not finite on these inputs")
    N = n + 1
    pos = max(mx[s] for s in ("r", "y", "e", "d", "x1", "z1"))
    states = tuple(max(mx[f"x{i}"], mx[f"z{i}"]) for i in range(2, N + 1))
    tiny = 1e-300
    return SignalRanges(max(pos, tiny), tuple(max(v, tiny) for v in states),
                        max(mx["v"], mx["u"], tiny), source=source)
