"""Every stability margin of a loop, found robustly on a normalized frequency response.

Method (all on the normalized, balanced realizations of :mod:`analysis._scaling`):

* **Closed-loop stability** from the closed-loop poles (``Re λ < 0`` continuous,
  ``|z| < 1`` discrete), never inferred from margins, and only when the eigenvalues decide
  it: :func:`analysis.reliability.spectrum_verdict` compares them with those of equivalent
  and one-ulp perturbed realizations.  Otherwise ``closed_loop_stable`` is None and the
  result says "numerically unreliable".
* **Gain crossovers**: sign changes of ``log|L|`` on a dense log grid (200 points/decade,
  refined around lightly damped roots), each refined by Brent's method.  Phase margin at each
  ``PM_i = ∠L + 180°`` wrapped to ``(-180°, 180°]``.  The headline ``phase_margin_deg`` is the
  crossover with the smallest ``|PM_i|``, reported with its sign (ties: the lower frequency),
  as in python-control's ``stability_margins``; every crossover stays in ``gain_crossovers``.
* **Phase crossovers** (``L`` real negative): sign changes of ``sin ∠L = Im L/|L|`` where
  ``Re L < 0``, refined by Brent's method, plus the end points ω = 0, ω = π/h (discrete) and
  ω → ∞ (continuous) where ``L`` is real.  Each gives a gain margin ``1/|L|``, labelled
  ``"decrease"`` when ``|L| > 1`` there (the loop gain may drop by that factor) and
  ``"increase"`` otherwise.  An LADRC loop on ``b/s^2`` has one of each: its loop has a
  triple integrator and is conditionally stable (Tian & Gao 2007).
* **Delay margin** ``min_i ((∠L_i + π) mod 2π) / ω_i`` over the gain crossovers: the smallest
  added delay that puts a crossover on -1 (reliably stable loops only).
* **Peaks** of ``|S|`` (Ms), ``|T|`` (Mt), ``|C S|`` (noise to control) and ``|P S|``: grid
  maximum refined by bounded scalar minimization, end points included.
* **Plant-gain interval**: the closed loop with plant ``ρ P`` has poles on the stability
  boundary exactly at ``ρ = 1/|L(jω_pc)|`` of the phase crossovers; between consecutive
  candidates stability is constant and is decided from the closed-loop poles.
* **Numerical reliability**: ``L`` is also evaluated on the dual realization and ``S`` is
  compared with ``1/(1 + L)``; a relative disagreement above
  :data:`analysis.reliability.RESPONSE_RTOL` flags the result (``reliable = False``, with a
  :class:`~analysis.reliability.NumericallyUnreliableWarning`), one above
  :data:`~analysis.reliability.RESPONSE_FATAL` raises
  :class:`~analysis.reliability.NumericallyUnreliableError`.

The python-control function ``stability_margins`` works on an unnormalized, coarsely sampled
response and reports one gain margin; we compare against it only in tests.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from analysis._results import (
    GainCrossover,
    GainMargin,
    Margins,
    NyquistCount,
    Peak,
    UndecidedInterval,
    delay_margin,
    gain_margin,
    headline,
    json_safe,
    wrap_pi,
)
from analysis._search import Sampled, gain_crossings, phase_crossings, refine_peak
from analysis.frd import FRDLoops, frd_margins
from analysis.loops import Loops
from analysis.reliability import (
    RESPONSE_FATAL,
    RESPONSE_RTOL,
    NumericallyUnreliableError,
    check_points_per_decade,
    warn_unreliable,
)

__all__ = [
    "GainCrossover",
    "GainMargin",
    "Margins",
    "NyquistCount",
    "Peak",
    "UndecidedInterval",
    "json_safe",
    "margins",
]

#: the response error is relative for ``1e-8 <= |L| <= 1e8`` (±160 dB, where every margin lies),
#: absolute below, and not measured above (there S ≈ 1/L is negligible)
_ERROR_FLOOR = 1e-8
_ERROR_CEILING = 1e8
#: S is compared with 1/(1 + L) where ``|S| >= 1e-3`` (the band of every peak)
_S_FLOOR = 1e-3


# --------------------------------------------------------------------------------------
def margins(lp: Loops | FRDLoops, *, points_per_decade: int = 200, extras: bool = True) -> Margins:
    """Compute every margin of a loop.

    Parameters
    ----------
    lp : Loops or FRDLoops
        From :func:`analysis.loops.loops`, or from :func:`analysis.frd.frd_loops` for a
        measured plant (then :func:`analysis.frd.frd_margins` computes the margins).
    points_per_decade : int, optional
        Density of the search grid before root refinement, an int in
        ``[MIN_POINTS_PER_DECADE, MAX_POINTS_PER_DECADE]`` (:mod:`analysis.reliability`);
        default 200.  Ignored for a measured plant, whose grid is the measured one.
    extras : bool, optional
        Model only: also compute Mt, the ``|P S|`` peak, the high-frequency ``|C S|``, the
        delay margin and the stable plant-gain intervals (default). ``False`` leaves them out
        (``mt``, ``ps_peak``, ``noise_gain_hf`` and their frequencies NaN, ``delay_margin_s``
        and ``b_ratio_stable`` None, ``b_ratio_stable_intervals`` empty) at about half the cost:
        for a tuner whose constraints read only stability, the phase and gain margins, Ms and
        the ``|C S|`` peak, which are the same values either way.

    Returns
    -------
    Margins
        ``reliable`` is False (and a ``NumericallyUnreliableWarning`` is emitted) when the
        closed-loop poles do not decide stability or the responses are uncertain beyond
        ``RESPONSE_RTOL``.

    Raises
    ------
    TypeError
        ``lp`` is neither a :class:`Loops` nor an ``FRDLoops``, or ``points_per_decade`` is
        not an integer.
    ValueError
        ``points_per_decade`` out of range, or the grid would exceed ``MAX_GRID_POINTS``.
    NumericallyUnreliableError
        The loop response cannot be evaluated to better than ``RESPONSE_FATAL`` (relative),
        or a linear solve is exactly singular on the grid.
    """
    if isinstance(lp, FRDLoops):
        return frd_margins(lp)
    if not isinstance(lp, Loops):
        raise TypeError(f"margins() needs a Loops or FRDLoops object, got {type(lp).__name__}")
    points_per_decade = check_points_per_decade(points_per_decade)
    notes = []
    ev = lp.normalized("L")
    x = lp._grid_x(points_per_decade)
    Lx = ev.eval_x(x)
    response_error = _response_error(ev, x, Lx)
    if not math.isfinite(response_error):
        raise NumericallyUnreliableError(
            "the loop response L cannot be evaluated reliably in double precision: a linear "
            "solve is exactly singular or overflows on the frequency grid (a loop of too "
            f"high order: L has {ev.n} states)")
    if response_error > RESPONSE_FATAL:
        raise NumericallyUnreliableError(
            "the loop response L cannot be evaluated reliably in double precision: two "
            f"equivalent realizations differ by up to {response_error:.3g} (relative) on the "
            f"frequency grid (a loop of too high order, L has {ev.n} states, or too wide a "
            "frequency span)")
    if response_error > RESPONSE_RTOL:
        notes.append(f"the loop response L is uncertain by up to {response_error:.2g} "
                     "(relative) between equivalent realizations")
    to_w = ev.to_rad_s
    verdict = lp.stability()
    stable = verdict.stable
    if not verdict.reliable:
        notes.append(verdict.reason)

    # --- gain crossovers ----------------------------------------------------------------
    u = np.log(x)
    sampled = Sampled(u=u, L=Lx, evaluate=lambda uu: ev.eval_x(np.exp(uu)),
                      to_rad_s=lambda uu: float(to_w(math.exp(uu))))
    crossings = []
    for c in gain_crossings(sampled, notes):
        (ur,) = c.roots
        xr = math.exp(ur)
        pm = wrap_pi(float(np.angle(ev.eval_x(xr)[0])) + np.pi)
        crossings.append(GainCrossover(rad_s=float(to_w(xr)), phase_margin_deg=math.degrees(pm)))
    if lp.dt == 0 and abs(ev.d) == 1.0:  # pragma: no cover - degenerate: |L| -> 1 at infinity
        crossings.append(GainCrossover(rad_s=math.inf, phase_margin_deg=math.degrees(
            wrap_pi(np.angle(ev.d) + np.pi))))
    top = headline(crossings)
    pm_deg, wgc = (None, None) if top is None else (top.phase_margin_deg, top.rad_s)
    dm = delay_margin(crossings, stable, lp.dt == 0 and abs(ev.d) >= 1.0) if extras else None

    # --- phase crossovers -> gain margins ----------------------------------------------
    if lp.dt > 0:  # the Nyquist frequency is an end point, not an interior crossing
        sampled.valid[-1] = False
    gms_raw = []  # (w, |L|)
    for c in phase_crossings(sampled, notes):
        (ur,) = c.roots
        xr = math.exp(ur)
        gms_raw.append((float(to_w(xr)), abs(ev.eval_x(xr)[0])))
    # end points where L is real
    dc = ev.dc()
    if dc is not None and dc.real < 0 and abs(dc.imag) <= 1e-9 * abs(dc):
        gms_raw.append((0.0, abs(dc)))
    if lp.dt > 0:
        v = ev.eval_point(np.array([-1.0 + 0j]))[0]
        # a zero at z = -1 (ZOH of b/s^n has one) leaves only round-off there: no crossing
        if v.real < 0 and abs(v) > 1e-8 * abs(Lx[-2]):
            gms_raw.append((math.pi / lp.dt, abs(v)))
    elif ev.d < 0:
        gms_raw.append((math.inf, abs(ev.d)))
    gms = tuple(gain_margin(w, mag) for w, mag in sorted(gms_raw))

    # --- peaks --------------------------------------------------------------------------
    s_error, Sx = _sensitivity_error(lp, x, Lx)
    if s_error > RESPONSE_RTOL:
        notes.append(f"the closed-loop responses (S, T, CS, PS) are uncertain by up to "
                     f"{s_error:.2g} (relative): the closed-loop realization and 1/(1 + L) "
                     "disagree")
    ms = _peak(lp, "S", x, Sx)
    cs = _peak(lp, "CS", x)
    if extras:
        mt = _peak(lp, "T", x)
        ps = _peak(lp, "PS", x)
        cs_hf, roll, coeff = _hf(lp, x)
        # --- plant-gain interval --------------------------------------------------------
        intervals, nominal, interval_note = _gain_intervals(lp, [g.factor for g in gms])
        if interval_note:
            notes.append(interval_note)
    else:  # not computed: NaN (the fields are floats), no interval
        mt = ps = Peak(value=math.nan, rad_s=math.nan)
        cs_hf, roll, coeff, nominal = math.nan, None, None, None
        intervals = ()
    warn_unreliable(notes)

    return Margins(
        closed_loop_stable=stable,
        closed_loop_poles=lp.closed_loop_poles(),
        dt=lp.dt,
        phase_margin_deg=pm_deg,
        crossover_rad_s=wgc,
        gain_crossovers=tuple(crossings),
        gain_margins=gms,
        delay_margin_s=dm,
        ms=ms.value,
        ms_rad_s=ms.rad_s,
        mt=mt.value,
        mt_rad_s=mt.rad_s,
        noise_gain_peak=cs.value,
        noise_gain_peak_rad_s=cs.rad_s,
        noise_gain_hf=cs_hf,
        noise_gain_rolloff_db_dec=roll,
        noise_gain_hf_coeff=coeff,
        ps_peak=ps.value,
        ps_peak_rad_s=ps.rad_s,
        b_ratio_stable=nominal,
        b_ratio_stable_intervals=intervals,
        frequency_scale=lp.frequency_scale,
        loops=lp,
        reliable=not notes,
        reliability_notes=tuple(notes),
        stability_method="closed-loop poles",
        stability_uncertainty=verdict.uncertainty,
        source="model",
        frequency_range_rad_s=(float(to_w(x[0])), float(to_w(x[-1]))),
        frequency_points=int(x.size),
        response_error=float(max(response_error, s_error)),
    )


def _relative_difference(a, b, floor) -> float:
    """Largest ``|a - b| / max(|a|, floor)``; ``inf`` when either is non-finite."""
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return math.inf
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(a), floor), initial=0.0))


def _response_error(ev, x, Lx) -> float:
    """Evaluation error of ``L`` on the grid: the dual realization against the primal."""
    LT = ev.transposed().eval_x(x)
    if not (np.all(np.isfinite(Lx)) and np.all(np.isfinite(LT))):
        return math.inf
    keep = np.abs(Lx) <= _ERROR_CEILING
    return _relative_difference(Lx[keep], LT[keep], _ERROR_FLOOR)


def _sensitivity_error(lp: Loops, x, Lx) -> tuple:
    """Disagreement of ``S`` from the closed-loop realization with ``1/(1 + L)``, and ``S``
    on the grid (the peak search reads it again)."""
    Sx = lp.normalized("S").eval_x(x)
    with np.errstate(divide="ignore", invalid="ignore"):
        ref = 1.0 / (1.0 + Lx)
    if not np.all(np.isfinite(Sx)):
        return math.inf, Sx
    keep = np.abs(ref) >= _S_FLOOR
    return _relative_difference(ref[keep], Sx[keep], _S_FLOOR), Sx


def _peak(lp: Loops, name: str, x, on_grid=None) -> Peak:
    ev = lp.normalized(name)
    _, best_u, best = refine_peak(np.log(x), np.abs(ev.eval_x(x) if on_grid is None else on_grid),
                                  lambda uu: abs(ev.eval_x(np.exp(uu))[0]))
    best_x = math.exp(best_u)
    # limits beyond the grid
    if lp.dt == 0 and abs(ev.d) > best:
        return Peak(value=abs(ev.d), rad_s=math.inf)
    dc = ev.dc()
    if dc is not None and abs(dc) > best:
        return Peak(value=abs(dc), rad_s=0.0)
    return Peak(value=best, rad_s=float(ev.to_rad_s(best_x)))


def _hf(lp: Loops, x):
    """High-frequency behaviour of |C S|: (limit or Nyquist value, slope dB/dec, coeff)."""
    ev = lp.normalized("CS")
    if lp.dt > 0:
        return float(abs(ev.eval_point(np.array([-1.0 + 0j]))[0])), None, None
    # well beyond every root the response is c / σ^m: read m off one decade
    x1 = float(x[-1])
    v1, v2 = np.abs(ev.eval_x(np.array([x1, 10 * x1])))
    if v1 == 0:
        return 0.0, None, None
    slope = np.log10(v2 / v1)
    m = round(-slope)
    if m <= 0:
        return float(abs(ev.d)), 0.0, float(abs(ev.d))
    coeff = float(v2 * (10 * x1) ** m * lp.frequency_scale**m)
    return 0.0, float(-20 * m), coeff


def _gain_intervals(lp: Loops, factors):
    """Stable plant-gain intervals, the one containing 1 (or None), and a note (or "")."""
    cands = sorted({float(f) for f in factors if np.isfinite(f) and f > 0})
    edges = [0.0, *cands, math.inf]
    intervals = []
    for lo, hi in itertools.pairwise(edges):
        if lo == 0.0 and hi == math.inf:
            probe = 1.0
        elif lo == 0.0:
            probe = hi / 2.0
        elif hi == math.inf:
            probe = lo * 2.0
        else:
            probe = math.sqrt(lo * hi)
        trial = lp if probe == 1.0 and lp.plant_gain == 1.0 else lp.with_plant_gain(
            probe * lp.plant_gain)
        v = trial.stability()
        if not v.reliable:
            return (), None, (f"the stable plant-gain intervals are unknown: at b/b0 = "
                              f"{probe:.4g} the closed-loop eigenvalues are numerically "
                              "unreliable")
        if v.stable:
            if intervals and intervals[-1][1] == lo:
                intervals[-1] = (intervals[-1][0], hi)  # a touching crossing: merge
            else:
                intervals.append((lo, hi))
    nominal = None
    if lp.stability().stable:
        for lo, hi in intervals:
            if lo < 1.0 < hi:
                nominal = (lo, hi)
        if nominal is None:  # pragma: no cover - 1 on a boundary yet stable: round-off
            nominal = min(intervals, key=lambda iv: min(abs(iv[0] - 1), abs(iv[1] - 1)),
                          default=None)
    return tuple(intervals), nominal, ""
