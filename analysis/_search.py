"""Crossings and peaks of a sampled loop response: the search both margin paths share.

:func:`analysis.margins.margins` (a model, exact at every frequency) and
:func:`analysis.frd.frd_margins` (a measured plant, known within a bound between its points)
describe their loop as a :class:`Sampled` response and call the functions here:

* :func:`gain_crossings` and :func:`phase_crossings`: sign changes of ``ln|L|`` (of
  ``sin ∠L`` where ``Re L < 0``) on the grid, refined by Brent's method on the response;
* :func:`refine_peak`: the grid maximum of a magnitude refined by bounded minimization.

With an uncertainty (``Sampled.radius`` / ``Sampled.region``) each crossing becomes a
*cluster*: the consecutive grid segments on which the bound allows the level (``|L| = 1``,
``∠L = -180°``).  Crossings of the interpolant inside one cluster cannot be told apart by
the data and are one crossing, reported with the band of the cluster and the range of the
companion quantity (phase margin, loop gain) over it.  A cluster in which the interpolant
does not cross the level, or crosses it an even number of times, may hold no crossing at all.
Without uncertainty (a model) every crossing is its own cluster of zero width.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from analysis._results import sign_changes

__all__ = ["Cluster", "Sampled", "gain_crossings", "phase_crossings", "refine_peak",
           "refine_root", "sector_distance"]

#: a sign change seen on the grid and gone on re-evaluation
VANISHED = "a crossing seen on the grid vanished when the response was re-evaluated"


@dataclass
class Sampled:
    """A loop response on a grid of log-frequencies, with its uncertainty per segment.

    Attributes
    ----------
    u : ndarray
        Grid of ``ln ω`` (in the caller's units), increasing.
    L : ndarray of complex
        The loop response on the grid.
    evaluate : callable
        ``evaluate(u_array) -> L`` (the model, or the interpolant of the data).
    to_rad_s : callable
        ``to_rad_s(u) -> ω`` in rad/s.
    phase : ndarray
        ``∠L`` on the grid, unwrapped along it (default ``np.unwrap(np.angle(L))``).
    valid : ndarray of bool, optional
        Per segment: where crossings are searched and refined (default all).
    radius : ndarray, optional
        Per segment: the bound on ``|ln L - ln L_grid|`` (a tube around the chord in
        ``(ln|L|, ∠L)``); None for an exact response.
    region : ndarray of bool, optional
        Per segment: the response is only known to lie in the box ``box`` there.
    box : tuple of four ndarray, optional
        Per segment ``(ln|L| low, ln|L| high, ∠L low, ∠L high)`` (unwrapped phase, on the
        branch of ``phase``), used where ``region``.
    trusted : ndarray of bool, optional
        Per segment: the data resolve the response there (default all); a crossing on an
        untrusted segment is not resolved, whatever its bound.
    merge_gap : ndarray, optional
        Per segment: bands of the same level closer together than this (in ``u``) after it
        are one band (the data's spacing); default none merged.
    """

    u: np.ndarray
    L: np.ndarray
    evaluate: Callable
    to_rad_s: Callable
    phase: np.ndarray | None = None
    valid: np.ndarray | None = None
    radius: np.ndarray | None = None
    region: np.ndarray | None = None
    box: tuple | None = None
    trusted: np.ndarray | None = None
    merge_gap: np.ndarray | None = None

    def __post_init__(self):
        if self.phase is None:
            self.phase = np.unwrap(np.angle(self.L))
        if self.valid is None:
            self.valid = np.ones(self.u.size - 1, dtype=bool)
        if self.trusted is None:
            self.trusted = np.ones(self.u.size - 1, dtype=bool)

    @property
    def exact(self) -> bool:
        """True without uncertainty (a model)."""
        return self.radius is None


@dataclass
class Cluster:
    """One crossing of a level, or a band where the bound allows one.

    Attributes
    ----------
    roots : list of float
        Refined crossings of the sampled response inside (``u``).
    u_range : tuple of float
        Where the level may be crossed.
    other_range : tuple of float
        Range of the companion quantity there (``∠L`` for gain crossings, ``ln|L|`` for phase
        crossings; unbounded ends are infinite).
    certain : bool
        The level is crossed an odd number of times for sure (it lies on different sides
        at the two ends of the band).
    resolved : bool
        ``certain``, and the band holds an odd number of roots and only trusted segments.
    level : float
        The level crossed (0 for ``ln|L|``; an odd multiple of π for the phase).
    """

    roots: list
    u_range: tuple
    other_range: tuple
    certain: bool
    resolved: bool
    level: float = 0.0


def refine_root(f, u0, u1, notes):
    """Root of ``f`` in ``[u0, u1]`` by Brent's method.

    Parameters
    ----------
    f : callable
        ``f(u) -> float``.
    u0, u1 : float
        The bracket.
    notes : list of str
        A note is appended (once) when the sign change does not survive re-evaluation.

    Returns
    -------
    float or None
        None when ``f`` has the same sign at both ends (an inaccurate response).
    """
    f0, f1 = f(u0), f(u1)
    if f0 == 0:
        return u0
    if not (np.isfinite(f0) and np.isfinite(f1)) or f0 * f1 > 0:
        if VANISHED not in notes:
            notes.append(VANISHED)
        return None
    if f1 == 0:
        return u1
    return brentq(f, u0, u1, xtol=1e-14, rtol=1e-15)


def _tube(x0, x1, y0, y1, r):
    """Per segment: where ``|x(t)| <= r`` for ``x`` linear from ``x0`` to ``x1``.

    Returns ``(hit, t_lo, t_hi, y_lo, y_hi)``: the parameter range in ``[0, 1]`` and the range
    of ``y`` (linear too) over it, widened by ``r``.
    """
    dx = x1 - x0
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (-r - x0) / dx
        tb = (r - x0) / dx
    flat = dx == 0
    t_lo = np.where(flat, 0.0, np.minimum(ta, tb))
    t_hi = np.where(flat, 1.0, np.maximum(ta, tb))
    hit = np.where(flat, np.abs(x0) <= r, (t_hi >= 0.0) & (t_lo <= 1.0))
    t_lo, t_hi = np.clip(t_lo, 0.0, 1.0), np.clip(t_hi, 0.0, 1.0)
    ya = y0 + (y1 - y0) * t_lo
    yb = y0 + (y1 - y0) * t_hi
    return hit, t_lo, t_hi, np.minimum(ya, yb) - r, np.maximum(ya, yb) + r


def _clusters(s: Sampled, x0, x1, y0, y1, levels, roots, box_x, box_y):
    """Group the roots, and the bands where the bound allows the level, into clusters.

    Per segment: ``x0``/``x1`` the crossing variable at its ends (relative to the segment's
    level), ``y0``/``y1`` the companion; ``box_x``/``box_y`` the ``(low, high)`` ranges of both
    on region segments.
    """
    if s.exact:
        return [Cluster([ur], (ur, ur), (math.nan, math.nan), True, True, float(levels[j]))
                for j, ur in roots]
    n = s.u.size - 1
    hit, t_lo, t_hi, y_lo, y_hi = _tube(x0, x1, y0, y1, np.asarray(s.radius, dtype=float))
    reg = s.region if s.region is not None else np.zeros(n, dtype=bool)
    if box_x is not None and np.any(reg):
        hit = np.where(reg, (box_x[0] <= 0.0) & (box_x[1] >= 0.0), hit)
        t_lo = np.where(reg, 0.0, t_lo)
        t_hi = np.where(reg, 1.0, t_hi)
        y_lo = np.where(reg, box_y[0], y_lo)
        y_hi = np.where(reg, box_y[1], y_hi)
    by_segment = {}
    for j, ur in roots:
        by_segment.setdefault(j, []).append(ur)
        frac = (ur - s.u[j]) / (s.u[j + 1] - s.u[j])
        hit[j] = True  # a root's segment always belongs to a cluster
        t_lo[j] = min(t_lo[j], frac)
        t_hi[j] = max(t_hi[j], frac)
    raw = []  # [j0, j1, roots, u_lo, u_hi, other_lo, other_hi]
    j = 0
    while j < n:
        if not hit[j]:
            j += 1
            continue
        j0 = j
        # consecutive segments whose bands touch at their shared point, at the same level
        while (j + 1 < n and hit[j + 1] and t_hi[j] >= 1.0 and t_lo[j + 1] <= 0.0
               and levels[j + 1] == levels[j]):
            j += 1
        j1 = j
        j += 1
        raw.append([j0, j1, [ur for k in range(j0, j1 + 1) for ur in by_segment.get(k, [])],
                    float(s.u[j0] + t_lo[j0] * (s.u[j0 + 1] - s.u[j0])),
                    float(s.u[j1] + t_hi[j1] * (s.u[j1 + 1] - s.u[j1])),
                    float(np.min(y_lo[j0:j1 + 1])), float(np.max(y_hi[j0:j1 + 1]))])
    # bands closer together than the data's spacing are one band
    gap = s.merge_gap if s.merge_gap is not None else np.zeros(n)
    merged = []
    for c in raw:
        if (merged and levels[c[0]] == levels[merged[-1][0]]
                and c[3] - merged[-1][4] < gap[merged[-1][1]]):
            top = merged[-1]
            top[1], top[2] = c[1], top[2] + c[2]
            top[4], top[5], top[6] = c[4], min(top[5], c[5]), max(top[6], c[6])
        else:
            merged.append(c)
    out = []
    for j0, j1, rts, u_lo, u_hi, o_lo, o_hi in merged:
        # the level lies on different sides at the two ends of the band: crossed for sure
        certain = bool(np.sign(x0[j0]) * np.sign(x1[j1]) < 0)
        resolved = (certain and not np.any(reg[j0:j1 + 1])
                    and bool(np.all(s.trusted[j0:j1 + 1])) and len(rts) % 2 == 1)
        out.append(Cluster(rts, (u_lo, u_hi), (o_lo, o_hi), certain, bool(resolved),
                           float(levels[j0])))
    return out


def gain_crossings(s: Sampled, notes) -> list:
    """Gain crossovers ``|L| = 1`` of a sampled response, as clusters (module docstring).

    Parameters
    ----------
    s : Sampled
        The response.
    notes : list of str
        Reliability notes (appended to).

    Returns
    -------
    list of Cluster
        ``other_range`` is the range of the unwrapped ``∠L`` (radians; NaN when exact).
    """
    lm = np.log(np.abs(s.L))
    roots = _roots(s, lm, lambda v: float(np.log(np.abs(v))), s.valid, notes)
    bx = by = None
    if s.box is not None:
        bx, by = (s.box[0], s.box[1]), (s.box[2], s.box[3])
    return _clusters(s, lm[:-1], lm[1:], s.phase[:-1], s.phase[1:],
                     np.zeros(s.u.size - 1), roots, bx, by)


def phase_crossings(s: Sampled, notes) -> list:
    """Phase crossovers (``L`` real and negative) of a sampled response, as clusters.

    A sign flip of ``Im L`` where ``L`` jumps through an undamped pole or zero (``|Im L|``
    not small after refinement) is not a crossing.

    Parameters
    ----------
    s : Sampled
        The response.
    notes : list of str
        Reliability notes (appended to).

    Returns
    -------
    list of Cluster
        ``other_range`` is the range of ``ln|L|`` (NaN when exact); ``level`` the odd
        multiple of π crossed.
    """
    absL = np.abs(s.L)
    left_half = (s.L.real[:-1] < 0) & (s.L.real[1:] < 0)
    roots = _roots(s, s.L.imag / absL, lambda v: float(v.imag / abs(v)), s.valid & left_half,
                   notes, accept=lambda v: v.real < 0 and abs(v.imag) <= 1e-6 * abs(v))
    # the odd multiple of π nearest each segment's middle phase: the level it may cross
    levels = _odd_pi(0.5 * (s.phase[:-1] + s.phase[1:]))
    lm = np.log(absL)
    bx = by = None
    if s.box is not None and s.region is not None:
        a_lo, a_hi, p_lo, p_hi = s.box
        lev = _odd_pi(0.5 * (p_lo + p_hi))
        levels = np.where(s.region, lev, levels)
        bx, by = (p_lo - levels, p_hi - levels), (a_lo, a_hi)
    return _clusters(s, s.phase[:-1] - levels, s.phase[1:] - levels, lm[:-1], lm[1:],
                     levels, roots, bx, by)


def _roots(s: Sampled, x, value, where, notes, accept=None) -> list:
    """``(segment, u)`` of the sign changes of ``x`` on the segments ``where``, refined by
    Brent's method on ``value(evaluate(u))``; ``accept(L)`` may reject a refined root."""
    def f(uu):
        return value(s.evaluate(np.array([uu]))[0])

    out = []
    for j in sign_changes(x):
        if not where[j]:
            continue
        ur = s.u[j] if x[j] == 0 else refine_root(f, s.u[j], s.u[j + 1], notes)
        if ur is None or (accept is not None and not accept(s.evaluate(np.array([ur]))[0])):
            continue
        out.append((int(j), float(ur)))
    return out


def _odd_pi(p):
    """The odd multiple of π nearest each value."""
    return math.pi * (2.0 * np.floor(np.asarray(p) / (2 * math.pi)) + 1.0)


def refine_peak(u, values, f, lo=None, hi=None):
    """The grid maximum of a magnitude, refined by bounded minimization of ``-f``.

    Parameters
    ----------
    u : ndarray
        Grid.
    values : ndarray
        The magnitude on the grid.
    f : callable
        ``f(u) -> float``, the magnitude anywhere on the grid's span.
    lo, hi : float, optional
        Limits of the refinement (default the grid's ends).

    Returns
    -------
    (int, float, float)
        Grid index of the maximum, its refined location and value.
    """
    j = int(np.argmax(values))
    best_u, best = float(u[j]), float(values[j])
    if 0 < j < len(u) - 1 and math.isfinite(best):
        a = float(u[j - 1]) if lo is None else max(float(u[j - 1]), lo)
        b = float(u[j + 1]) if hi is None else min(float(u[j + 1]), hi)
        if b > a:
            res = minimize_scalar(lambda uu: -f(uu), bounds=(a, b), method="bounded",
                                  options={"xatol": 1e-12})
            if -res.fun > best:
                best, best_u = float(-res.fun), float(res.x)
    return j, best_u, best


def sector_distance(a_lo, a_hi, p_lo, p_hi, point=-1.0 + 0j):
    """Distance from ``point`` to the annular sectors ``{e^{a + jp}: a, p in the box}``.

    Parameters
    ----------
    a_lo, a_hi : array_like
        Bounds of ``ln`` of the modulus (``-inf`` / ``inf`` allowed).
    p_lo, p_hi : array_like
        Bounds of the argument (radians, ``p_lo <= p_hi``; a span of 2π or more is the whole
        annulus).
    point : complex, optional
        The point (default -1).

    Returns
    -------
    ndarray
        The distances (0 where the point lies in the sector).
    """
    a_lo, a_hi, p_lo, p_hi = np.broadcast_arrays(*(np.asarray(v, dtype=float)
                                                    for v in (a_lo, a_hi, p_lo, p_hi)))
    rho, th = abs(point), math.atan2(point.imag, point.real)
    with np.errstate(over="ignore"):
        r_lo, r_hi = np.exp(a_lo), np.exp(a_hi)
    # is the point's argument inside the phase range (mod 2π)?
    k = np.ceil((p_lo - th) / (2 * math.pi))
    inside = (th + 2 * math.pi * k <= p_hi) | (p_hi - p_lo >= 2 * math.pi)
    radial = np.abs(rho - np.clip(rho, r_lo, r_hi))
    out = np.full(a_lo.shape, np.inf)
    for edge in (p_lo, p_hi):
        c = np.cos(th - edge)
        rstar = np.clip(rho * c, r_lo, r_hi)
        d = np.sqrt(np.maximum(rho**2 + rstar**2 - 2 * rho * rstar * c, 0.0))
        out = np.minimum(out, d)
    return np.where(inside, radial, out)

