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
    "check_design_numbers",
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
            f"derivation and the stability verdict do not scale beyond), got {order}")
    ratio = wc / wo
    if not MIN_WC_OVER_WO <= ratio <= MAX_WC_OVER_WO:
        raise InvalidParameterError(
            f"{_name(names, 'wc')} / {_name(names, 'wo')} must be in [{MIN_WC_OVER_WO:g}, "
            f"{MAX_WC_OVER_WO:g}] (k = wo/wc between 0.1 and 1000), got "
            f"{ratio:.3g} (wc = {wc:.6g}, wo = {wo:.6g})")
    lim = GAIN_EXPONENT_LIMIT
    for what, given, log10 in (
            (f"wo^{order + 1}", f"{_name(names, 'wo')} = {wo:.6g}", (order + 1) * math.log10(wo)),
            (f"wc^{order}", f"{_name(names, 'wc')} = {wc:.6g}", order * math.log10(wc)),
            (f"wc^{order} / |b0|", f"{_name(names, 'wc')} = {wc:.6g} and {_name(names, 'b0')} = "
             f"{b0:.6g}", order * math.log10(wc) - math.log10(abs(b0)))):
        if not -lim <= log10 <= lim:
            raise InvalidParameterError(
                f"{given} make the gain {what} = 1e{log10:.0f}, outside 1e-{lim:.0f} ... "
                f"1e{lim:.0f} (every gain must be a finite double)")
    if h is not None:
        x = wo * h
        if not MIN_WO_H <= x <= MAX_WO_H:
            raise InvalidParameterError(
                f"{_name(names, 'wo')} * {_name(names, 'h')} must be in [{MIN_WO_H:g}, "
                f"{MAX_WO_H:g}] (observer poles exp(-wo h) between 0.14 and 1 - 1e-15), got "
                f"{x:.3g} (wo = {wo:.6g} rad/s, h = {h:.6g} s)")
