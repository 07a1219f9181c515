"""Size limits and numerical-reliability checks shared by every analysis in :mod:`analysis`.

Two things can make a frequency-domain result wrong without any error being raised: a matrix
too large to hold (a long computation delay, a dense grid), and floating-point data whose
eigenvalues or responses are not determined to the precision printed.  This module bounds the
first before anything is allocated and estimates the second.

Size limits
-----------
:data:`MAX_STATES` states in any loop, :data:`MAX_POINTS_PER_DECADE` grid points per decade,
:data:`MAX_GRID_POINTS` points in any frequency grid and :data:`MAX_FRD_POINTS` measured points.
Frequency responses are solved in chunks of at most :data:`SOLVE_CHUNK_BYTES` bytes.  A request
beyond a limit raises :class:`ValueError` naming the parameter and its allowed range.

Closed-loop stability verdict
-----------------------------
The eigenvalues are computed on the balanced closed-loop matrix ``A`` normalized by the
frequency scale (continuous) or on the balanced delta-operator matrix ``A - I`` (discrete;
Middleton & Goodwin 1990), and compared with those of exactly equivalent realizations (the
transpose, the state order reversed, both) and of perturbed ones: :data:`PROBE_COUNT`
normwise perturbations ``‖E‖_F = ε ‖A‖_F`` (the backward error of the eigenvalue solver)
and :data:`PROBE_COUNT` entrywise ones of :data:`ENTRY_ROUNDING` units of round-off (the
rounding committed when the loop matrices are assembled); fixed seed, so results are
reproducible.  The spread ``u`` of the spectral abscissa (continuous) or spectral radius
(discrete) over those versions is its numerical uncertainty.  The verdict is *reliable*
when the distance of the abscissa (radius) from the stability boundary exceeds
``SAFETY_FACTOR * u`` plus the round-off tolerance; otherwise stability is reported as
undecided (``None``), never as a guess.  Clustered eigenvalues are the usual cause: an
eigenvalue of multiplicity ``m`` moves by ``O(ε^(1/m))`` under a perturbation ``ε``.

Frequency-response error
------------------------
A response is evaluated on the realization ``(A, B, C)`` and on its transpose
``(Aᵀ, Cᵀ, Bᵀ)`` (same transfer function, different rounding of the linear solves); their
largest relative difference on the grid estimates the evaluation error.  Above
:data:`RESPONSE_RTOL` the margins are flagged unreliable; above :data:`RESPONSE_FATAL` (or
when a solve is exactly singular) they are meaningless and :class:`NumericallyUnreliableError`
is raised.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

__all__ = [
    "ENTRY_ROUNDING",
    "MAX_FRD_POINTS",
    "MAX_GRID_POINTS",
    "MAX_PLANT_INTEGRATORS",
    "MAX_POINTS_PER_DECADE",
    "MAX_STATES",
    "MAX_UNSTABLE_PLANT_POLES",
    "MIN_POINTS_PER_DECADE",
    "PROBE_COUNT",
    "PROBE_GROWTH",
    "RESPONSE_FATAL",
    "RESPONSE_RTOL",
    "SAFETY_FACTOR",
    "SOLVE_CHUNK_BYTES",
    "MeasuredRangeWarning",
    "NumericallyUnreliableError",
    "NumericallyUnreliableWarning",
    "StabilityVerdict",
    "check_grid_size",
    "check_points_per_decade",
    "check_states",
    "spectrum_verdict",
    "warn_unreliable",
]

#: most states a loop (plant + controller + delay) may have; an N-state loop costs O(N^3) per
#: frequency point and O(N^2) memory per point of a batched solve
MAX_STATES = 256
#: grid density bounds for the margin search (points per decade)
MIN_POINTS_PER_DECADE = 20
MAX_POINTS_PER_DECADE = 10_000
#: most points of any frequency grid built here
MAX_GRID_POINTS = 200_000
#: most points of a measured frequency response
MAX_FRD_POINTS = 100_000
#: most integrators of a measured plant: below the data the loop gain grows by 10^k per
#: decade, and beyond a handful of integrators (no physical plant has more) that overflows
MAX_PLANT_INTEGRATORS = 8
#: most unstable poles of a measured plant (a plant has no more poles than states)
MAX_UNSTABLE_PLANT_POLES = 256
#: memory budget of one batched linear solve (bytes)
SOLVE_CHUNK_BYTES = 64 * 2**20
#: random perturbations of each kind in the stability verdict
PROBE_COUNT = 3
#: units of round-off per entry in the entrywise perturbations of the stability verdict
ENTRY_ROUNDING = 8.0
#: growth factor of the probing perturbations over ENTRY_ROUNDING units of round-off
PROBE_GROWTH = 2.0**10
#: the abscissa must be this many uncertainties away from the boundary to be trusted
SAFETY_FACTOR = 2.0
#: relative response error above which margins are flagged unreliable
RESPONSE_RTOL = 1e-6
#: relative response error above which margins are not computed at all
RESPONSE_FATAL = 1e-2

_EPS = float(np.finfo(float).eps)
_SEED = 20070  # fixed: the verdict must not change from one run to the next
_TOL_CONTINUOUS = 1e-10  # normalized abscissa treated as on the boundary (round-off only)
_TOL_DISCRETE = 1e-13  # spectral-radius distance from 1 treated as on the boundary


class NumericallyUnreliableError(ValueError, ArithmeticError):
    """A quantity cannot be computed reliably in double precision from the given data.

    Raised instead of returning a wrong number: e.g. a loop response whose evaluation error
    exceeds :data:`RESPONSE_FATAL`, an exactly singular solve, or :meth:`Loops.is_stable` on
    a loop whose closed-loop eigenvalues do not decide stability.

    The toolkit has this one class: :mod:`adrc_design.errors` exposes this very object (the
    leaf :mod:`analysis` imports nothing of ``adrc_design``), so ``except
    NumericallyUnreliableError`` catches it whichever module it is imported from.  It is a
    :class:`ValueError` (callers that report bad input report this too) and an
    :class:`ArithmeticError` (a failure of the arithmetic, not of the input: the command line
    maps it to exit 1 before ``ValueError``).
    """


class NumericallyUnreliableWarning(UserWarning):
    """Margins were computed but are flagged ``reliable = False`` (see the reasons given)."""


class MeasuredRangeWarning(UserWarning):
    """A result from measured data rests on the edge of, or beyond, the measured range.

    Emitted by the margins of a measured plant when a crossing or a peak lies at or outside
    the measured frequencies, or when the grid does not resolve the response between two
    points; the same text is kept in ``Margins.range_warnings``.
    """


@dataclass(frozen=True)
class StabilityVerdict:
    """Closed-loop stability decided from eigenvalues, with its numerical uncertainty.

    Attributes
    ----------
    stable : bool or None
        True/False when the verdict is reliable, None when it is not.
    reliable : bool
        Whether the eigenvalues decide stability (see the module docstring).
    abscissa : float
        Largest real part (continuous, rad/s) or largest modulus (discrete) of the poles.
    uncertainty : float
        Spread of ``abscissa`` over equivalent and perturbed realizations (same units).
    reason : str
        Why the verdict is unreliable; empty when it is reliable.
    poles : ndarray of complex
        The eigenvalues: rad/s (continuous) or z-plane (discrete).
    """

    stable: bool | None
    reliable: bool
    abscissa: float
    uncertainty: float
    reason: str = ""
    poles: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex), repr=False,
                              compare=False)


def _balance_only(X):
    """Diagonal (power-of-two) balancing of a square matrix, no permutation."""
    with warnings.catch_warnings():
        # scipy warns about an internal cast for some zero rows; the scaling is valid
        warnings.filterwarnings("ignore", "invalid value encountered in cast", RuntimeWarning)
        Y, _ = scipy.linalg.matrix_balance(X, permute=False)
    return Y


def _metric(mu, dt):
    """Abscissa (continuous, of ``mu``) or spectral radius (discrete, of ``1 + mu``)."""
    return float(np.max(np.abs(1.0 + mu))) if dt > 0 else float(np.max(mu.real))


def _directed_distance(a, b) -> float:
    """Largest distance from a point of ``a`` to the nearest point of ``b``."""
    return float(np.max(np.min(np.abs(a[:, None] - b[None, :]), axis=1)))


def _sensitivity(X, mu, dt, a0) -> float:
    """Numerical uncertainty of the abscissa (radius) ``a0`` of the eigenvalues ``mu`` of X.

    Two estimates, the larger is returned:

    * the spread of the abscissa over exactly equivalent realizations (transpose, reversed
      state order): the solver's own error, seen directly;
    * how far the eigenvalues move under perturbations of :data:`PROBE_GROWTH` units of
      round-off (normwise: the solver's backward error; entrywise: the data's rounding),
      scaled back to :data:`ENTRY_ROUNDING` units with the exponent ``1/N`` of an
      ``N``-fold cluster (the worst case: an ``m``-fold cluster moves as ``δ^(1/m)``).
      Distances are measured from the perturbed eigenvalues to the computed ones: a
      cluster spread on a circle of radius ``r`` keeps its abscissa near ``centre + r``
      under every perturbation, so the abscissa spread alone would miss ``r``.
    """
    n = X.shape[0]
    rev = np.arange(n)[::-1]
    spread = 0.0
    for M in (X.T, X[np.ix_(rev, rev)], X.T[np.ix_(rev, rev)]):
        try:
            spread = max(spread, abs(_metric(np.linalg.eigvals(M), dt) - a0))
        except np.linalg.LinAlgError:
            return math.inf
    rng = np.random.default_rng(_SEED)
    normX = np.linalg.norm(X, "fro")
    # the entries as assembled: A itself, i.e. X + I in delta form
    size = np.abs(X + np.eye(n)) if dt > 0 else np.abs(X)
    big = PROBE_GROWTH * ENTRY_ROUNDING * _EPS
    back = PROBE_GROWTH ** (-1.0 / n)
    for _ in range(PROBE_COUNT):
        E = rng.standard_normal((n, n))
        for P in (E * (big * normX / np.linalg.norm(E, "fro")),
                  rng.uniform(-1.0, 1.0, (n, n)) * size * big):
            try:
                moved = np.linalg.eigvals(X + P)
            except np.linalg.LinAlgError:
                return math.inf
            spread = max(spread, back * _directed_distance(moved, mu))
    return spread


def spectrum_verdict(A, dt: float, scale: float = 1.0) -> StabilityVerdict:
    """Stability of ``x' = A x`` (or ``x(k+1) = A x(k)``) with its reliability.

    The eigenvalues are computed on the balanced matrix ``A`` (continuous) or on the balanced
    delta-operator matrix ``A - I`` (discrete; Middleton & Goodwin 1990: near ``z = 1`` the
    shift form loses the digits that matter), then compared with those of equivalent
    realizations and of perturbed ones: :data:`PROBE_COUNT` normwise perturbations of one
    unit of round-off (the eigenvalue solver's backward error) and :data:`PROBE_COUNT`
    entrywise ones of :data:`ENTRY_ROUNDING` units (the rounding committed when the loop
    matrices were assembled).

    Parameters
    ----------
    A : array_like, shape (N, N)
        State matrix: continuous time in units of ``scale`` (``A/ws``), discrete time the
        z-plane matrix itself.
    dt : float
        0 for continuous time, else the sample time (only its sign matters).
    scale : float, optional
        Frequency scale (rad/s) by which a continuous ``A`` was divided; the abscissa, its
        uncertainty and the poles are reported in rad/s.  Ignored for discrete time.

    Returns
    -------
    StabilityVerdict

    Raises
    ------
    ValueError
        ``A`` is not square.
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be a square matrix, got shape {A.shape}")
    unit = 1.0 if dt > 0 else float(scale)
    boundary = 1.0 if dt > 0 else 0.0
    tol = _TOL_DISCRETE if dt > 0 else _TOL_CONTINUOUS
    n = A.shape[0]
    if n == 0:
        return StabilityVerdict(True, True, 0.0, 0.0)
    nan_poles = np.full(n, np.nan + 0j)
    if not np.all(np.isfinite(A)):
        return StabilityVerdict(None, False, math.nan, math.inf,
                                "the closed-loop matrix has non-finite entries", nan_poles)
    X = _balance_only(A - np.eye(n) if dt > 0 else A)
    try:
        mu = np.linalg.eigvals(X)
    except np.linalg.LinAlgError as exc:
        return StabilityVerdict(None, False, math.nan, math.inf,
                                f"the closed-loop eigenvalue solver failed ({exc})", nan_poles)
    poles = (1.0 + mu) if dt > 0 else mu * unit
    a0 = _metric(mu, dt)
    spread = _sensitivity(X, mu, dt, a0)
    d = a0 - boundary
    stable = d < -tol
    if math.isfinite(spread) and abs(d) > SAFETY_FACTOR * spread + tol:
        return StabilityVerdict(bool(stable), True, a0 * unit, spread * unit, "", poles)
    what = "spectral radius" if dt > 0 else "largest real part"
    units = "" if dt > 0 else " rad/s"
    reason = (f"closed-loop eigenvalues numerically unreliable: the {what} of the poles, "
              f"{a0 * unit:.4g}{units}, varies by up to {spread * unit:.3g}{units} between "
              "equivalent realizations and round-off perturbations, so stability cannot be "
              "decided from them (clustered poles are ill-conditioned)")
    return StabilityVerdict(None, False, a0 * unit, spread * unit, reason, poles)


def check_states(n_states: int, *, what: str = "the loop") -> None:
    """Raise ValueError if a realization would exceed :data:`MAX_STATES` states.

    Parameters
    ----------
    n_states : int
        Number of states about to be allocated.
    what : str, optional
        What the states belong to, for the message.

    Returns
    -------
    None

    Raises
    ------
    ValueError
        ``n_states > MAX_STATES``.
    """
    if n_states > MAX_STATES:
        raise ValueError(f"{what} would have {n_states} states; analysis supports at most "
                         f"{MAX_STATES}")


def check_points_per_decade(points_per_decade) -> int:
    """Validate a grid density: an int in ``[MIN_POINTS_PER_DECADE, MAX_POINTS_PER_DECADE]``.

    Parameters
    ----------
    points_per_decade : int
        Requested density.

    Returns
    -------
    int
        The density.

    Raises
    ------
    TypeError
        Not an integer.
    ValueError
        Outside the allowed range.
    """
    if isinstance(points_per_decade, bool) or not isinstance(points_per_decade,
                                                             (int, np.integer)):
        raise TypeError(f"points_per_decade must be an int in [{MIN_POINTS_PER_DECADE}, "
                        f"{MAX_POINTS_PER_DECADE}], got {points_per_decade!r}")
    if not MIN_POINTS_PER_DECADE <= points_per_decade <= MAX_POINTS_PER_DECADE:
        raise ValueError(f"points_per_decade must be an int in [{MIN_POINTS_PER_DECADE}, "
                         f"{MAX_POINTS_PER_DECADE}], got {points_per_decade}")
    return int(points_per_decade)


def check_grid_size(points_per_decade: int, decades: float, extra: int = 0) -> int:
    """Number of points of a log grid, checked against :data:`MAX_GRID_POINTS` first.

    Parameters
    ----------
    points_per_decade : int
        Density.
    decades : float
        Span of the grid in decades.
    extra : int, optional
        Refinement points added to the grid.

    Returns
    -------
    int
        Number of points of the uniform part, ``ceil(points_per_decade * decades) + 1``.

    Raises
    ------
    ValueError
        The grid would exceed :data:`MAX_GRID_POINTS`; the message gives the largest
        ``points_per_decade`` allowed for this span.
    """
    count = int(np.ceil(points_per_decade * decades)) + 1
    if count + extra > MAX_GRID_POINTS:
        top = max(int((MAX_GRID_POINTS - extra - 1) // max(decades, 1e-300)), 0)
        raise ValueError(
            f"points_per_decade must be an int in [{MIN_POINTS_PER_DECADE}, "
            f"{min(top, MAX_POINTS_PER_DECADE)}] for this loop: its grid spans "
            f"{decades:.1f} decades and may hold at most {MAX_GRID_POINTS} points, got "
            f"{points_per_decade}")
    return count


def warn_unreliable(notes) -> None:
    """Emit one :class:`NumericallyUnreliableWarning` listing ``notes`` (if any).

    Parameters
    ----------
    notes : sequence of str
        Reasons.

    Returns
    -------
    None
    """
    if notes:
        warnings.warn("margins unreliable: " + "; ".join(notes),
                      NumericallyUnreliableWarning, stacklevel=3)
