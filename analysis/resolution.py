"""How well a measured frequency response determines the response between its points.

A measured plant ``P`` is known at its points only; between them :mod:`analysis.frd`
interpolates ``f = ln P = ln|P| + j∠P`` (phase unwrapped) linearly in ``u = ln ω``.  This module
bounds the error of that interpolation on every interval and says where the data do not resolve
the response at all.

The bound
---------
For a function ``f`` with two continuous derivatives on ``[u_0, u_1]`` and its chord ``p``, the
Peano form of the interpolation remainder,
``f(u) - p(u) = -∫ G(u, t) f''(t) dt`` with ``G >= 0`` and ``∫ G dt = (u - u_0)(u_1 - u)/2``,
gives (for complex ``f`` too)::

    |f(u) - p(u)| <= (u - u_0)(u_1 - u)/2 · max |f''|  <=  (Δ²/8) · max |f''|,   Δ = u_1 - u_0.

``max |f''|`` is estimated from the data: the second divided differences
``c_k = 2 f[u_{k-1}, u_k, u_{k+1}]`` at both ends of the interval (``c_k`` is ``f''`` at a point
of ``[u_{k-1}, u_{k+1}]``).  The curvature part of the bound on interval ``i`` is::

    δ_curv,i = CURVATURE_SAFETY · (Δ_i²/8) · max(|c_i|, |c_{i+1}|).

With the safety factor 2 the bound covers the true error with a factor of about two to spare
on lightly damped modes (damping 0.003 to 0.3, 10 to 1200 points per decade, many placements
of the grid) and on a pure delay, wherever the interval is not flagged (below); the tests
compare it with the true error of known transfer functions.

Measurement noise is not curvature: the points themselves are off by the noise, and the chord
inherits that error.  The noise is estimated once for the whole response, from the median of
the third differences ``f_{k+2} - 3 f_{k+1} + 3 f_k - f_{k-1}``, whose standard deviation is
``σ √20`` for white noise of standard deviation ``σ`` in each of ``ln|P|`` and ``∠P``, while a
smooth response leaves only about ``Δ³ f'''`` in them: their median over the response is set
by the noise wherever most of the response is smooth (noise and a sharp feature cannot be told
apart at one point; the bulk of a measured response is smooth).  The noise part is ``δ_noise = NOISE_SIGMAS · hypot(σ_mag, σ_phase)``
(a complex Gaussian point exceeds it with probability ``exp(-NOISE_SIGMAS²/2) ≈ 1e-4``).  The
bound on interval ``i`` is ``δ_i = δ_curv,i + δ_noise``: the true ``ln P`` lies within
``δ_i`` of the chord, both in ``ln|P|`` and in phase (radians).

What the data cannot resolve
----------------------------
The estimate of ``f''`` needs ``f''`` to vary little over neighbouring intervals.  A lightly
damped pole or zero pair of damping ``ζ`` at ``ω_n`` is, near ``u_n = ln ω_n``,
``∓ln(u - u_n - jζ)`` up to smooth terms: a logarithmic singularity at distance ``ζ`` from
the real axis, whose phase turns by π over a band of width about ``2ζ`` in ``u``.  The second
differences see it only when the grid spacing ``Δ`` is well below ``ζ``.  An interval is
*flagged* (not resolved) when

* the plant's phase changes by more than :data:`FLAG_PHASE_DEG` (20°) between its two points
  (a mode centred on the interval turns the phase by ``2 atan(Δ/2ζ)``: 20° means
  ``Δ ≈ 0.35 ζ``; a phase turning by more than 180° between points would also be aliased), or
* ``ln|P|`` changes by more than :data:`FLAG_LOG_MAGNITUDE` (0.25, about 2.2 dB) beyond the
  local power law (the slope of the neighbouring interval of smaller slope, zero where the
  neighbours' slopes differ in sign): a steep but straight stretch of a Bode plot is
  interpolated exactly in ``ln``-``ln`` and is not flagged.

On a flagged interval the curvature estimate may miss the mode.  What is assumed there (and
only there) is that the response holds at most one lightly damped pole or zero pair of the
stable, minimum-phase kind near the interval.  Its centre lies in some interval ``k``, whose
phase step is then at least ``atan(Δ_k/ζ)`` (the least a mode centred anywhere in an interval
turns it, reached at the interval's ends), so a step ``s_k < 90°`` bounds the damping from
below, ``ζ >= Δ_k / tan(s_k)``, and ``|f''| <= 1/ζ² <= (tan(s_k)/Δ_k)²`` on every interval.
A flagged interval whose own and neighbours' steps are all below 90° takes the bound of such
a mode instead of the curvature estimate: with ``M = max_k (tan s_k / Δ_k)²`` over
``k = i-1, i, i+1``, the smaller of the Peano bound ``(Δ_i²/8) M`` and the bound of a
logarithmic singularity at distance at least ``M^(-1/2)``, ``½ ln(1 + Δ_i² M) + s_i`` (its
modulus varies by at most the ratio of its largest to its smallest distance, its phase
monotonically by the step itself), times :data:`MODE_SAFETY` (the rest of the response adds
its own curvature; the tests find the true error within 0.8 of this bound).  With a step of 90° or more on the interval or a neighbour the mode may be
arbitrarily sharp: such a flagged interval is *unbounded*, the data bound only its phase,
which moves monotonically between the two measured values along the branch the magnitude
indicates when the step is ambiguous (above :data:`AMBIGUOUS_PHASE_DEG`: a magnitude peak is
a pole pair, the phase falls; a notch is a zero pair, the phase rises); its magnitude may
exceed the larger measured value without bound when the interval may hold a peak (one of its
points is the largest of the four around it) and fall below the smaller one without bound
when it may hold a notch.  An interval two away from such a step keeps at least one interval
``Δ`` from the mode, so ``|f''| <= 1/Δ²`` there.  Features narrower than the grid that leave
no trace at the points (a pole and a zero pair inside one interval, a phase aliased by a
whole turn) cannot be seen by any method and are not covered.

Density needed
--------------
A flagged interval bounds the damping of the mode it may hold: a phase step ``Δφ`` over
``Δ`` needs ``ζ <= Δ / (2 tan(Δφ/2))`` (the step is largest with the mode centred), a magnitude
step ``Δm`` beyond the power law needs ``ζ <= Δ / (e^{2Δm} - 1)^(1/2)``.  Resolving that mode
needs a spacing at most ``ζ`` times the flag's own ratio, so :meth:`Resolution.points_per_decade`
reports ``ln 10 / Δ_needed``, a lower bound on the density (the mode may be sharper still).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "AMBIGUOUS_PHASE_DEG",
    "CURVATURE_SAFETY",
    "FLAG_LOG_MAGNITUDE",
    "FLAG_PHASE_DEG",
    "MODE_SAFETY",
    "NOISE_SIGMAS",
    "Resolution",
    "resolution",
]

#: a plant phase step (degrees) between neighbours above which an interval is flagged
FLAG_PHASE_DEG = 20.0
#: a change of ``ln|P|`` beyond the local power law above which an interval is flagged
FLAG_LOG_MAGNITUDE = 0.25
#: factor on the curvature estimate (the true error is within half of it where not flagged)
CURVATURE_SAFETY = 2.0
#: factor on the bound of one lightly damped mode on a flagged interval (the rest of the
#: response adds its own curvature)
MODE_SAFETY = 1.25
#: noise standard deviations in the bound of a point's value
NOISE_SIGMAS = 3.0
#: a wrapped phase step (degrees) above which its direction is read from the magnitude
AMBIGUOUS_PHASE_DEG = 120.0

#: median of |x| for a standard normal x
_MEDIAN_ABS_NORMAL = 0.6744897501960817


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class Resolution:
    """The interpolation error bound of a measured response (see the module docstring).

    Interval ``i`` lies between ``omega[i]`` and ``omega[i + 1]``.

    Attributes
    ----------
    omega : ndarray, shape (n,)
        Measured frequencies (rad/s), increasing.
    log_response : ndarray of complex, shape (n,)
        ``ln|P| + j∠P`` with the phase unwrapped along the inferred branches.
    bound : ndarray, shape (n - 1,)
        ``δ_i``: the bound on ``|ln P - chord|`` on each interval (curvature plus noise).
    curvature_bound : ndarray, shape (n - 1,)
        Its curvature part ``δ_curv,i``.
    noise_bound : float
        Its noise part ``δ_noise`` (the same on every interval).
    noise_sigma : float
        The estimated noise ``hypot(σ_mag, σ_phase)`` of one point (``ln`` units).
    flagged : ndarray of bool, shape (n - 1,)
        Intervals the data do not resolve.
    unbounded : ndarray of bool, shape (n - 1,)
        Flagged intervals on which the data bound nothing but the phase range: a phase step
        of 90° or more on the interval or a neighbour (see the module docstring).
    phase_step_deg : ndarray, shape (n - 1,)
        The plant's phase step over each interval (degrees, on the inferred branch).
    magnitude_excess : ndarray, shape (n - 1,)
        The change of ``ln|P|`` beyond the local power law.
    peak, notch : ndarray of bool, shape (n - 1,)
        The interval may hold a magnitude peak (notch): one of its points is the largest
        (smallest) of the four around it.
    kind : tuple of str
        Per interval: ``"pole"`` or ``"zero"`` where an ambiguous phase step was read as a
        pole (zero) pair, ``"step"`` where it was taken the shorter way, ``""`` otherwise.
    """

    omega: np.ndarray = field(repr=False)
    log_response: np.ndarray = field(repr=False)
    bound: np.ndarray = field(repr=False)
    curvature_bound: np.ndarray = field(repr=False)
    noise_bound: float
    noise_sigma: float
    flagged: np.ndarray = field(repr=False)
    unbounded: np.ndarray = field(repr=False)
    phase_step_deg: np.ndarray = field(repr=False)
    magnitude_excess: np.ndarray = field(repr=False)
    peak: np.ndarray = field(repr=False)
    notch: np.ndarray = field(repr=False)
    kind: tuple = field(repr=False)

    @property
    def intervals(self) -> int:
        """Number of intervals (points - 1)."""
        return int(self.bound.size)

    @property
    def spacing(self) -> np.ndarray:
        """``Δ_i = ln(ω_{i+1}/ω_i)`` of every interval."""
        return np.diff(np.log(self.omega))

    def interval_of(self, w: float) -> int | None:
        """Index of the interval holding frequency ``w`` (rad/s); None outside the data.

        Parameters
        ----------
        w : float
            Frequency (rad/s).

        Returns
        -------
        int or None
        """
        if not (self.omega[0] <= w <= self.omega[-1]):
            return None
        return int(min(np.searchsorted(self.omega, w, side="right") - 1, self.intervals - 1))

    def is_resolved(self, w_lo: float, w_hi: float | None = None) -> bool:
        """True when no interval overlapping ``[w_lo, w_hi]`` (rad/s) is flagged.

        Parameters
        ----------
        w_lo, w_hi : float
            The band (``w_hi`` defaults to ``w_lo``); parts outside the data are ignored.

        Returns
        -------
        bool
        """
        w_hi = w_lo if w_hi is None else w_hi
        lo = np.searchsorted(self.omega, w_lo, side="right") - 1
        hi = np.searchsorted(self.omega, w_hi, side="left")
        lo, hi = max(int(lo), 0), min(int(hi), self.intervals)
        return not bool(np.any(self.flagged[lo:max(hi, lo + 1)]))

    def spacing_needed(self, i: int, *, distance: float | None = None) -> float | None:
        """The spacing ``Δ`` (in ``ln ω``) interval ``i`` would need.

        Parameters
        ----------
        i : int
            The interval.
        distance : float, optional
            For a resolved interval: how far (``ln`` units) the point of interest lies from
            the chord; the spacing then makes the curvature part at most half of what is
            left of it after the noise part.

        Returns
        -------
        float or None
            None when only less noise would help (``distance`` within the noise part).
        """
        delta = float(self.spacing[i])
        need = delta
        if self.flagged[i]:
            step = min(abs(math.radians(float(self.phase_step_deg[i]))), math.radians(170.0))
            flag = math.radians(FLAG_PHASE_DEG)
            if step > flag:
                need = min(need, delta * math.tan(flag / 2) / math.tan(step / 2))
            excess = min(abs(float(self.magnitude_excess[i])), 20.0)
            if excess > FLAG_LOG_MAGNITUDE:
                need = min(need, delta * math.sqrt(math.expm1(2 * FLAG_LOG_MAGNITUDE)
                                                   / math.expm1(2 * excess)))
            return need
        if distance is None:
            return need
        room = distance - self.noise_bound
        if room <= 0:
            return None
        curv = float(self.curvature_bound[i])
        if curv <= 0.5 * room:
            return need
        return need * math.sqrt(0.5 * room / curv)

    def points_per_decade(self, i: int, *, distance: float | None = None) -> float | None:
        """Density (points per decade) interval ``i`` would need (see :meth:`spacing_needed`).

        Parameters
        ----------
        i : int
            The interval.
        distance : float, optional
            As for :meth:`spacing_needed`.

        Returns
        -------
        float or None
            None when the noise, not the density, limits the interval.
        """
        need = self.spacing_needed(i, distance=distance)
        return None if need is None else math.log(10.0) / need

    def current_points_per_decade(self, i: int) -> float:
        """The data's density on interval ``i`` (points per decade).

        Parameters
        ----------
        i : int
            The interval.

        Returns
        -------
        float
        """
        return math.log(10.0) / float(self.spacing[i])


def _wrap(a):
    return np.remainder(np.asarray(a) + np.pi, 2 * np.pi) - np.pi


def _unwrap(P, logm):
    """Unwrapped phase and per-interval kind (the branch of ambiguous steps)."""
    d = _wrap(np.diff(np.angle(P)))
    n = P.size
    kinds = [""] * (n - 1)
    big = math.radians(AMBIGUOUS_PHASE_DEG)
    for i in np.nonzero(np.abs(d) > big)[0]:
        inner = logm[i] + logm[i + 1]
        outer = logm[max(i - 1, 0)] + logm[min(i + 2, n - 1)]
        if inner > outer:  # a magnitude peak: a pole pair, the phase falls
            kinds[i] = "pole"
            if d[i] > 0:
                d[i] -= 2 * math.pi
        elif inner < outer:  # a notch: a zero pair, the phase rises
            kinds[i] = "zero"
            if d[i] < 0:
                d[i] += 2 * math.pi
        else:
            kinds[i] = "step"
    phase = np.concatenate([[np.angle(P[0])], np.angle(P[0]) + np.cumsum(d)])
    return phase, tuple(kinds)


def resolution(omega, response) -> Resolution:
    """The interpolation error bound of a measured response (module docstring).

    Parameters
    ----------
    omega : array_like
        At least 4 frequencies (rad/s), finite, > 0 and strictly increasing.
    response : array_like of complex
        The response at ``omega``, finite and non-zero.

    Returns
    -------
    Resolution

    Raises
    ------
    ValueError
        Fewer than 4 points, mismatched lengths, or frequencies or values out of range.
    """
    w = np.array(omega, dtype=float).ravel()  # copies: frozen below
    P = np.array(response, dtype=complex).ravel()
    if w.shape != P.shape:
        raise ValueError(f"omega and response must have the same length, got {w.size} and "
                         f"{P.size}")
    if w.size < 4:
        raise ValueError(f"a measured response needs at least 4 points, got {w.size}")
    if not (np.all(np.isfinite(w)) and np.all(w > 0) and np.all(np.diff(w) > 0)):
        raise ValueError("omega must be finite, > 0 and strictly increasing")
    if not np.all(np.isfinite(P)) or np.any(P == 0):
        raise ValueError("the response must be finite and non-zero")
    u = np.log(w)
    logm = np.log(np.abs(P))
    phase, kinds = _unwrap(P, logm)
    f = logm + 1j * phase
    du = np.diff(u)
    slope = np.diff(f) / du
    # second divided differences (x2): f'' at a point of [u_{k-1}, u_{k+1}], k = 1 .. n-2
    curv = np.abs(2.0 * np.diff(slope) / (u[2:] - u[:-2]))
    M = np.empty(du.size)
    M[0], M[-1] = curv[0], curv[-1]
    M[1:-1] = np.maximum(curv[:-1], curv[1:])
    curvature_bound = CURVATURE_SAFETY * du**2 / 8.0 * M
    # noise: third differences, robust over the whole response (a smooth response leaves
    # about Δ³ f''' in them, white noise of deviation σ leaves σ √20)
    d3 = f[3:] - 3.0 * f[2:-1] + 3.0 * f[1:-2] - f[:-3]
    s_mag = float(np.median(np.abs(d3.real))) / (_MEDIAN_ABS_NORMAL * math.sqrt(20.0))
    s_ph = float(np.median(np.abs(d3.imag))) / (_MEDIAN_ABS_NORMAL * math.sqrt(20.0))
    sigma = math.hypot(s_mag, s_ph)
    noise_bound = NOISE_SIGMAS * sigma
    # the practical flags
    dphi = np.diff(phase)
    dm = np.diff(logm)
    s = dm / du
    left = np.concatenate([[s[0]], s[:-1]])
    right = np.concatenate([s[1:], [s[-1]]])
    trend = np.where(left * right > 0, np.sign(left) * np.minimum(np.abs(left), np.abs(right)),
                     0.0)
    excess = dm - trend * du
    flagged = (np.abs(dphi) > math.radians(FLAG_PHASE_DEG)) | (np.abs(excess)
                                                                > FLAG_LOG_MAGNITUDE)
    # may the interval hold a peak / a notch of the magnitude?
    n = w.size
    idx = np.arange(n - 1)
    lo_n, hi_n = np.maximum(idx - 1, 0), np.minimum(idx + 2, n - 1)
    inner_max = np.maximum(logm[:-1], logm[1:])
    inner_min = np.minimum(logm[:-1], logm[1:])
    outer_max = np.maximum(logm[lo_n], logm[hi_n])
    outer_min = np.minimum(logm[lo_n], logm[hi_n])
    peak = inner_max >= outer_max
    notch = inner_min <= outer_min
    # the mode a flagged interval may hold: its phase steps bound its damping from below
    step = np.minimum(np.abs(dphi), math.pi)
    big = step >= math.pi / 2
    near = big.copy()
    near[1:] |= big[:-1]
    near[:-1] |= big[1:]
    unbounded = flagged & near
    with np.errstate(over="ignore"):
        m_mode = np.where(big, np.inf, (np.tan(step) / du) ** 2)
    m_near = m_mode.copy()
    m_near[1:] = np.maximum(m_near[1:], m_mode[:-1])
    m_near[:-1] = np.maximum(m_near[:-1], m_mode[1:])
    # a sharp mode two intervals away: at least one interval's width from this one
    far = np.zeros(du.size, dtype=bool)
    far[2:] |= big[:-2]
    far[:-2] |= big[2:]
    gap = np.minimum(np.concatenate([[np.inf], du[:-1]]), np.concatenate([du[1:], [np.inf]]))
    m_far = np.where(far, 1.0 / gap**2, 0.0)
    bounded = flagged & ~unbounded
    with np.errstate(invalid="ignore", over="ignore"):
        peano = du**2 / 8.0 * m_near
        # a logarithmic singularity deviates from its chord by at most the log of its
        # largest to its smallest distance, plus the (monotone) phase step
        logb = 0.5 * np.log1p(du**2 * m_near) + step
    # a quarter more for the rest of the response, whose own curvature adds to the mode's
    mode_bound = np.where(bounded, MODE_SAFETY * np.minimum(peano, logb), 0.0)
    curvature_bound = np.where(bounded, mode_bound, curvature_bound)
    curvature_bound = np.maximum(curvature_bound, du**2 / 8.0 * m_far)
    arrays = {"bound": curvature_bound + noise_bound, "curvature_bound": curvature_bound,
              "flagged": flagged, "phase_step_deg": np.degrees(dphi),
              "magnitude_excess": excess, "peak": peak, "notch": notch, "omega": w,
              "unbounded": unbounded,
              "log_response": f}
    for v in arrays.values():
        v.flags.writeable = False
    return Resolution(noise_bound=float(noise_bound), noise_sigma=float(sigma), kind=kinds,
                      **arrays)
