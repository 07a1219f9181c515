"""The documented range of every design number, with its physical or numerical meaning.

One place for the limits the toolkit enforces before it computes anything, so that a value out of
range is refused at once with a message naming the parameter (the caller passes the name the user
wrote: ``--wo``, ``design.wo``) instead of overflowing, hanging or returning wrong numbers later.

* **order n**: 1 ... :data:`MAX_ORDER` (7). The symbolic derivation grows quickly with n (about
  6 s at n = 7, 13 s at 8, minutes beyond), and the closed-loop verdict is numerically decidable
  only up to n = 7 (continuous) / 8 (discrete) at the paper's scale.
* **wo h**: :data:`MIN_WO_H` (1e-15) ... :data:`MAX_WO_H` (2). The discrete observer poles are
  ``exp(-wo h)``: below, they equal 1 to all 16 digits; above 2 they are below 0.14 (nearly
  deadbeat) and wo no longer describes the sampled observer (pi is the Nyquist limit).
* **wc / wo**: :data:`MIN_WC_OVER_WO` (1e-3) ... :data:`MAX_WC_OVER_WO` (10). A controller far
  slower than its observer wastes the estimate's bandwidth, one far faster acts on estimates that
  lag it (the usual rule is wo = 3 ... 10 wc; Gao 2003).
* **gains**: ``wo^(n+1)``, ``wc^n`` and ``wc^n / b0`` within 1e-250 ... 1e250. Every derived
  number must stay a finite, normal double with room for the products the analysis forms.
* **a plant's transfer function**: denominator degree at most :data:`MAX_TF_DEGREE` (20).
  Polynomial coefficients in double precision do not determine the roots of a higher degree
  (Wilkinson's polynomial of degree 20 is the classic example: a relative change of 1e-10 in
  one coefficient moves its roots into the complex plane), so the closed-loop verdict of such a
  plant cannot be decided; and the analysis' cost grows as the cube of the states. A plant of
  higher order is given as a measured frequency response instead.
* **a plant in state space**: at most :data:`MAX_SS_STATES` (64) states. A balanced
  realization determines its roots well, but the analysis' cost grows as the cube of the
  loop's states and a report evaluates hundreds of loops: 120 states take about 7 minutes of
  a report here, 64 about one. A larger model is reduced first, or measured.
* **frequencies**: :data:`FREQUENCY_RANGE`, 1e-12 ... 1e15 rad/s, for a measured frequency
  response and the poles and zeros of a transfer function: from a period of 200,000 years to
  one of a femtosecond, so every power w^n the identification and the analysis form stays a
  double (a pole below the range is an integrator: write it as 0).
* **preview lookahead**: 1 ... :data:`MAX_LOOKAHEAD` (32) samples. The central differences of
  order n need ``ceil(n / 2)`` samples; longer stencils add delay to the reference path and
  their exact weights cost seconds to derive beyond.
* **Preisach thresholds**: at most :data:`MAX_PREISACH_THRESHOLDS` (400), whether configured or
  identified from FORCs: the operator updates ``N (N + 1) / 2`` relays (80,200) every sample.

Every refusal prints the value the caller gave (:func:`shown`) with enough digits to tell it
from the limit it breaks.
"""

from __future__ import annotations

import math

from .errors import InvalidParameterError

__all__ = [
    "MAX_ORDER",
    "MIN_WO_H",
    "MAX_WO_H",
    "MIN_WC_OVER_WO",
    "MAX_WC_OVER_WO",
    "GAIN_EXPONENT_LIMIT",
    "MAX_TF_DEGREE",
    "MAX_SS_STATES",
    "FREQUENCY_RANGE",
    "MAX_LOOKAHEAD",
    "MAX_PREISACH_THRESHOLDS",
    "check_design_numbers",
    "check_tf_degree",
    "check_tf_coefficients",
    "shown",
]

#: largest plant order the toolkit designs for
MAX_ORDER = 7
#: range of wo * h for a discrete design
MIN_WO_H = 1e-15
MAX_WO_H = 2.0
#: range of the bandwidth ratio wc / wo
MIN_WC_OVER_WO = 1e-3
MAX_WC_OVER_WO = 10.0
#: decimal exponent bound of the derived gains
GAIN_EXPONENT_LIMIT = 250.0
#: highest denominator degree of a plant given as a transfer function
MAX_TF_DEGREE = 20
#: most states of a plant given in state space
MAX_SS_STATES = 64
#: the frequencies (rad/s) of a measured response and of a transfer function's roots
FREQUENCY_RANGE = (1e-12, 1e15)
#: longest preview (samples) of the central-difference feedforward
MAX_LOOKAHEAD = 32
#: most relay thresholds of a Preisach operator
MAX_PREISACH_THRESHOLDS = 400


def shown(value, *limits, digits: int = 3) -> str:
    """``value`` as a refusal prints it: distinguishable from every limit it is compared to.

    Parameters
    ----------
    value : int or float
        The caller's value.
    *limits : float
        The limits the message prints beside it (``:g``).
    digits : int, optional
        Significant digits to start from.

    Returns
    -------
    str
        ``f"{value:.{d}g}"`` with the fewest digits ``d >= digits`` that print differently from
        every limit (up to 17, the round trip of a double); an integer of more than 20 digits
        as its first 12 digits and its length.

    Examples
    --------
    >>> shown(9.99999e-16, 1e-15)
    '9.99999e-16'
    >>> shown(2.5, 2.0)
    '2.5'
    """
    if isinstance(value, int) and not isinstance(value, bool):
        text = str(value)
        return text if len(text) <= 20 else f"{text[:12]}... ({len(text.lstrip('-'))} digits)"
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        return repr(value)
    for d in range(digits, 18):
        text = f"{v:.{d}g}"
        if v in limits or all(text != f"{lim:.{d}g}" for lim in limits):
            return text
    return repr(v)


def check_tf_degree(num_len: int, den_len: int, num_name: str, den_name: str) -> None:
    """Refuse a transfer function of more than :data:`MAX_TF_DEGREE` before any work.

    Parameters
    ----------
    num_len, den_len : int
        Numbers of coefficients of the numerator and the denominator.
    num_name, den_name : str
        How the caller names them (``"--plant-tf NUM"``, ``"plant.den"``).

    Raises
    ------
    InvalidParameterError
        The denominator's (or the numerator's) degree is above :data:`MAX_TF_DEGREE`.
    """
    for name, n in ((den_name, den_len), (num_name, num_len)):
        if n - 1 > MAX_TF_DEGREE:
            raise InvalidParameterError(
                f"{name} has {n:,} coefficients (degree {n - 1:,}): a transfer function of "
                f"degree at most {MAX_TF_DEGREE} is analysed (its coefficients do not determine "
                "the roots of a higher degree; give a measured frequency response instead)")


def check_tf_coefficients(num, den, num_name: str, den_name: str) -> None:
    """Refuse coefficients the analysis cannot normalize: ratios to the leading denominator
    coefficient that overflow, and roots outside :data:`FREQUENCY_RANGE` (zero roots, pure
    integrators or differentiators, are fine).

    Parameters
    ----------
    num, den : sequence of float
        Finite coefficients, highest power first; ``den[0] != 0``.
    num_name, den_name : str
        How the caller names them.

    Raises
    ------
    InvalidParameterError
        Naming the coefficient list.
    """
    import numpy as np

    num, den = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    with np.errstate(all="ignore"):
        for name, c in ((num_name, num), (den_name, den)):
            bad = np.nonzero(~np.isfinite(c / den[0]))[0]
            if bad.size:
                raise InvalidParameterError(
                    f"{name}: coefficient {c[bad[0]]:g} over the leading denominator "
                    f"coefficient {den[0]:g} overflows a double (scale both)")
        lo, hi = FREQUENCY_RANGE
        for name, c in ((den_name, den), (num_name, num)):
            r = np.abs(np.roots(c))
            bad = r[(r != 0) & ~((r >= lo) & (r <= hi))]
            if bad.size:
                raise InvalidParameterError(
                    f"{name} has a root at {bad[0]:.3g} rad/s, outside {lo:g} ... {hi:g} rad/s "
                    "(a root far below it is an integrator or differentiator: give its "
                    "coefficient as 0)")


def _name(names: dict, key: str) -> str:
    return names.get(key, key)


def check_design_numbers(order: int, b0: float, wo: float, wc: float, h: float | None,
                         names: dict | None = None) -> None:
    """Refuse a design whose numbers are out of the documented ranges (module docstring).

    Parameters
    ----------
    order : int
        Plant order n.
    b0 : float
        High-frequency gain estimate (finite, nonzero).
    wo : float
        Observer bandwidth in rad/s (finite, > 0).
    wc : float
        Controller bandwidth in rad/s (finite, > 0).
    h : float or None
        Sample time in s, or None for a continuous design.
    names : dict, optional
        How the caller names each parameter (``{"wo": "--wo"}``); default the field names.

    Raises
    ------
    InvalidParameterError
        A number or a combination is out of range; the message names the parameter(s), the
        allowed range and the value.
    """
    names = {} if names is None else names
    if order > MAX_ORDER:
        raise InvalidParameterError(
            f"{_name(names, 'order')} must be an int in [1, {MAX_ORDER}] (the symbolic "
            f"derivation and the stability verdict do not scale beyond), got {shown(order)}")
    ratio = wc / wo
    if not MIN_WC_OVER_WO <= ratio <= MAX_WC_OVER_WO:
        raise InvalidParameterError(
            f"{_name(names, 'wc')} / {_name(names, 'wo')} must be in [{MIN_WC_OVER_WO:g}, "
            f"{MAX_WC_OVER_WO:g}] (k = wo/wc between 0.1 and 1000), got "
            f"{shown(ratio, MIN_WC_OVER_WO, MAX_WC_OVER_WO)} (wc = {wc:.6g}, wo = {wo:.6g})")
    lim = GAIN_EXPONENT_LIMIT
    for what, given, log10 in (
            (f"wo^{order + 1}", f"{_name(names, 'wo')} = {wo:.6g}", (order + 1) * math.log10(wo)),
            (f"wc^{order}", f"{_name(names, 'wc')} = {wc:.6g}", order * math.log10(wc)),
            (f"wc^{order} / |b0|", f"{_name(names, 'wc')} = {wc:.6g} and {_name(names, 'b0')} = "
             f"{b0:.6g}", order * math.log10(wc) - math.log10(abs(b0)))):
        if not -lim <= log10 <= lim:
            exp = (f"1e{log10:.0f}" if abs(round(log10)) != lim
                   else f"10^{shown(log10, lim, -lim, digits=4)}")
            raise InvalidParameterError(
                f"{given} make the gain {what} = {exp}, outside 1e-{lim:.0f} ... "
                f"1e{lim:.0f} (every gain must be a finite double)")
    if h is not None:
        x = wo * h
        if not MIN_WO_H <= x <= MAX_WO_H:
            raise InvalidParameterError(
                f"{_name(names, 'wo')} * {_name(names, 'h')} must be in [{MIN_WO_H:g}, "
                f"{MAX_WO_H:g}] (observer poles exp(-wo h) between 0.14 and 1 - 1e-15), got "
                f"{shown(x, MIN_WO_H, MAX_WO_H)} (wo = {wo:.6g} rad/s, h = {h:.6g} s)")
