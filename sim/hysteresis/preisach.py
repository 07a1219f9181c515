"""The discrete Preisach operator, its memory state and its Everett table.

The Preisach operator (Mayergoyz 1991, *Mathematical Models of Hysteresis*; Brokate & Sprekels
1996, *Hysteresis and Phase Transitions*; Krejci 1996, *Hysteresis, Convexity and Dissipation in
Hyperbolic Equations*) on a discretized Preisach half-plane ``alpha >= beta``:
``P[u](t) = sum_ij w[i, j] R_{alpha_i, beta_j}[u](t)`` with relays ``R`` in ``{-1, +1}`` and
weights ``w >= 0`` on a grid of ``N`` strictly increasing thresholds ``t`` (``alpha_i = t[i]``,
``beta_j = t[j]``, ``i >= j``). The output lies in ``[-W, W]``, ``W = sum w``.

Threshold convention (exact): a relay switches up when ``u >= alpha`` and down when
``u < beta``. An input equal to a threshold therefore counts as *above* it, both for switching up
and for not switching down. The compiled kernel and the relay-grid reference
(:mod:`sim.hysteresis.reference`) implement the same rule and agree to round-off even for
inputs that land exactly on thresholds.

Kernel: the memory sequence of dominant extrema with the Everett function, O(1) amortized per
sample, compiled with numba and run in parallel (``prange``) over a batch of trajectories; see
:mod:`sim.hysteresis._kernels` for the per-sample ``@njit`` functions that other compiled code may
call (state and parameter arrays are documented there and handed out by
:meth:`PreisachModel.kernel_arrays` and :class:`PreisachState`). The kernels are imported on the
first call that needs them, never at import.

Also here: the inverse Preisach operator and ``(I + P)^{-1}`` as the quasilinear actuator of the
paper needs it (eq. 2: ``x = (I + P)[v]`` solved for ``v`` each sample), the demagnetizing input
history, and the Gaussian and uniform densities.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

from ._common import (
    check_finite,
    grid_range,
    kernels,
    readonly,
    real_array,
    signal,
    thresholds_array,
)
from .forc import everett_from_forc

__all__ = [
    "PreisachModel",
    "PreisachState",
    "PreisachKernelArrays",
    "HysteresisRecord",
    "everett_table",
    "weights_from_everett",
    "demagnetizing_history",
    "DEFAULT_GAUSSIAN",
]

#: Default parameters of :meth:`PreisachModel.gaussian` (input range [-1, 1], 100 thresholds).
#: ``r_width`` is chosen so that the major loop's maximal vertical width is 15.0 % of the output
#: range (``loop_characteristics(PreisachModel.gaussian()).major_width`` = 0.150, see the tests):
#: a typical piezo hysteresis of 10-20 % of the range (the paper: "at times 20 % or more").
#: ``s_width`` = 0.45 gives a gradual approach to saturation; ``r_center = 0`` puts the
#: largest weight on narrow relays, so reversal curves start with a finite (reversible) slope as
#: in piezoceramics.
DEFAULT_GAUSSIAN = {
    "n": 100,
    "u_min": -1.0,
    "u_max": 1.0,
    "r_center": 0.0,
    "r_width": 0.1032,
    "s_center": 0.0,
    "s_width": 0.45,
    "saturation": 1.0,
}

# samples per compiled call in `apply` (lets Ctrl-C through between chunks, drives progress)
_CHUNK_SAMPLES = 1 << 23
_PROGRESS_SAMPLES = 50_000_000
_PARALLEL_SAMPLES = 20_000


# ----------------------------------------------------------------------------------------------
# Everett function


def everett_table(weights):
    """Everett function of a relay-weight matrix on the threshold levels.

    Parameters
    ----------
    weights : array_like, shape (N, N)
        ``weights[i, j]`` = weight of the relay ``alpha = t[i]``, ``beta = t[j]`` (``i >= j``;
        entries above the diagonal must be zero).

    Returns
    -------
    numpy.ndarray, shape (N + 1, N + 1)
        ``E[M, m] = sum_{m <= j <= i <= M - 1} w[i, j]`` for ``M > m``, zero otherwise: the weight
        switched up when the input rises from level ``m`` to level ``M`` after every relay with
        ``beta >= t[m]`` was down (Mayergoyz 1991, the Everett function on the grid).
    """
    w = np.asarray(weights, dtype=np.float64)
    n = w.shape[0]
    e = np.zeros((n + 1, n + 1))
    # suffix sums over beta, then prefix sums over alpha; w is lower triangular, so the j <= i
    # restriction is automatic
    col = np.cumsum(w[:, ::-1], axis=1)[:, ::-1]
    e[1:, :n] = np.cumsum(col, axis=0)
    e[np.triu_indices(n + 1)] = 0.0
    return e


def weights_from_everett(everett):
    """Relay weights from an Everett table (inverse of :func:`everett_table`).

    ``w[i, j] = E[i+1, j] - E[i, j] - E[i+1, j+1] + E[i, j+1]`` (mixed second difference).

    Parameters
    ----------
    everett : array_like, shape (N + 1, N + 1)
        ``E[M, m]`` for ``M > m``; entries on and above the diagonal are ignored.

    Returns
    -------
    numpy.ndarray, shape (N, N)
        Lower triangular weights.
    """
    e = np.asarray(everett, dtype=np.float64)
    n = e.shape[0] - 1
    e = np.where(np.tri(n + 1, k=-1, dtype=bool), e, 0.0)
    w = e[1:, :-1] - e[:-1, :-1] - e[1:, 1:] + e[:-1, 1:]
    return np.tril(w)


# ----------------------------------------------------------------------------------------------
# data containers


@dataclass(frozen=True)
class PreisachKernelArrays:
    """Arrays of a model and an initial state for the ``@njit`` kernels.

    The layout is documented in :mod:`sim.hysteresis._kernels`. Iterating yields ``(thresholds, everett, istate0, fstate0)``, so
    ``thr, ev, ist0, fst0 = model.kernel_arrays()`` works.

    Parameters
    ----------
    thresholds : numpy.ndarray, float64, shape (N,)
        Strictly increasing relay thresholds (read-only).
    everett : numpy.ndarray, float64, shape (N + 1, N + 1)
        ``everett[M, m]`` Everett table on the levels (``everett[N, 0]`` = total weight;
        read-only).
    istate0 : numpy.ndarray, int64, shape (N + 2,)
        One trajectory's initial memory (a fresh copy; default negative saturation).
    fstate0 : numpy.ndarray, float64, shape (N + 1,)
        Its output stack (a fresh copy).
    """

    thresholds: np.ndarray
    everett: np.ndarray
    istate0: np.ndarray
    fstate0: np.ndarray

    def __iter__(self):
        return iter((self.thresholds, self.everett, self.istate0, self.fstate0))

    @property
    def n(self) -> int:
        """Number of thresholds ``N``."""
        return int(self.thresholds.shape[0])

    @property
    def istate_size(self) -> int:
        """Length of one trajectory's int64 state array (``N + 2``)."""
        return self.n + 2

    @property
    def fstate_size(self) -> int:
        """Length of one trajectory's float64 state array (``N + 1``)."""
        return self.n + 1

    @property
    def total_weight(self) -> float:
        """``W``: the output is ``-W`` in negative and ``+W`` in positive saturation."""
        return float(self.everett[self.n, 0])


class PreisachState:
    """Memory state of one or a batch of Preisach trajectories (advanced in place).

    Create with :meth:`PreisachModel.new_state`. ``istate`` (int64, shape ``(B, N + 2)``) and
    ``fstate`` (float64, ``(B, N + 1)``) are the arrays of :mod:`sim.hysteresis._kernels`, one row
    per trajectory (``B = 1`` when ``batch`` is None); rows may be passed to the ``@njit``
    per-sample functions directly.

    Parameters
    ----------
    model : PreisachModel
        The model the state belongs to.
    batch : int or None
        Number of trajectories (None: one trajectory with scalar outputs).
    istate : numpy.ndarray, int64, shape (B, N + 2)
        Stacks of dominant extrema (kept by reference, not copied).
    fstate : numpy.ndarray, float64, shape (B, N + 1)
        Output stacks (kept by reference, not copied).
    """

    __slots__ = ("model", "batch", "istate", "fstate")

    def __init__(self, model, batch, istate, fstate):
        self.model = model
        self.batch = batch
        self.istate = istate
        self.fstate = fstate

    @property
    def output(self):
        """Current output: float (``batch`` None) or array ``(B,)``."""
        k = self.istate[:, 0]
        y = self.fstate[np.arange(k.shape[0]), k]
        return float(y[0]) if self.batch is None else y.copy()

    @property
    def level(self):
        """Current input level ``#{m : t[m] <= u}``: int or array ``(B,)``."""
        k = self.istate[:, 0]
        q = self.istate[np.arange(k.shape[0]), 1 + k]
        return int(q[0]) if self.batch is None else q.copy()

    def memory(self, index=0):
        """Stack of dominant extrema (levels) of one trajectory, oldest first.

        Parameters
        ----------
        index : int
            Trajectory of the batch.

        Returns
        -------
        numpy.ndarray, int64
            ``[0, e_1, e_2, ...]``: odd entries are maxima, even entries minima, the last is the
            current level (a copy).
        """
        k = int(self.istate[index, 0])
        return self.istate[index, 1:k + 2].copy()

    def copy(self):
        """An independent copy.

        Returns
        -------
        PreisachState
            Same model and batch, copied arrays.
        """
        return PreisachState(self.model, self.batch, self.istate.copy(), self.fstate.copy())

    def __repr__(self):
        return f"PreisachState(batch={self.batch}, output={self.output!r})"


@dataclass(frozen=True)
class HysteresisRecord:
    """An input/output record of a hysteresis operator.

    Parameters
    ----------
    t : numpy.ndarray
        Sample index (or time) of each sample.
    y : numpy.ndarray
        Output.
    u : numpy.ndarray
        Input.
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray

    def plot(self, ax=None, **kwargs):
        """Plot ``y`` against ``u`` (:func:`sim.hysteresis.plots.plot_loop`).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw into; a new figure is made if None.
        **kwargs
            Passed to :func:`sim.hysteresis.plots.plot_loop`.

        Returns
        -------
        matplotlib.axes.Axes
            The axes drawn into.
        """
        # plots imports this module: importing it at call time avoids the cycle
        from .plots import plot_loop

        return plot_loop(self.u, self.y, ax=ax, **kwargs)


# ----------------------------------------------------------------------------------------------
# the model


@dataclass(frozen=True, eq=False)
class PreisachModel:
    """Discrete Preisach operator on a threshold grid.

    Parameters
    ----------
    thresholds : array_like, shape (N,)
        Strictly increasing, finite relay thresholds ``t``.
    weights : array_like, shape (N, N)
        ``weights[i, j] >= 0`` is the weight of the relay ``alpha = t[i]``, ``beta = t[j]``;
        must be zero above the diagonal (``i < j`` is not in the half-plane).

    Attributes
    ----------
    everett : numpy.ndarray, shape (N + 1, N + 1)
        Everett table of the weights (:func:`everett_table`; read-only).

    Raises
    ------
    TypeError
        ``thresholds`` or ``weights`` is not an array of real numbers.
    ValueError
        ``thresholds`` is not 1-D, finite and strictly increasing; ``weights`` is not of shape
        ``(N, N)``, not finite, negative somewhere, or non-zero above the diagonal.

    Notes
    -----
    Relays switch up when ``u >= alpha`` and down when ``u < beta`` (module docstring). Build
    models with :meth:`gaussian`, :meth:`uniform`, :meth:`from_forc` or :meth:`from_everett`,
    or directly from a weight matrix.

    Examples
    --------
    >>> import numpy as np
    >>> from sim.hysteresis import PreisachModel
    >>> model = PreisachModel.gaussian()
    >>> u = 0.9 * np.sin(np.linspace(0, 6 * np.pi, 1000))
    >>> y = model.apply(u)                      # from negative saturation
    >>> state = model.new_state("demagnetized")
    >>> y1 = model.apply(u[:500], state)        # streaming: state advances in place
    >>> y2 = model.apply(u[500:], state)
    """

    thresholds: np.ndarray
    weights: np.ndarray
    everett: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        t = thresholds_array(self.thresholds)
        w = real_array(self.weights, "weights")
        n = t.shape[0]
        if w.shape != (n, n):
            raise ValueError(f"weights must have shape (N, N) = ({n}, {n}) to match thresholds, "
                             f"got {w.shape}")
        check_finite(w, "weights")
        if (w < 0).any():
            idx = tuple(int(i) for i in np.argwhere(w < 0)[0])
            raise ValueError(f"weights (the Preisach density) must be >= 0; weights{list(idx)} = "
                             f"{w[idx]!r}")
        upper = np.triu(w, k=1)
        if (upper != 0).any():
            idx = tuple(int(i) for i in np.argwhere(upper != 0)[0])
            raise ValueError(f"weights must be zero above the diagonal (alpha >= beta only); "
                             f"weights{list(idx)} = {w[idx]!r}")
        object.__setattr__(self, "thresholds", readonly(t))
        object.__setattr__(self, "weights", readonly(w))
        object.__setattr__(self, "everett", readonly(everett_table(w)))

    # -- construction --------------------------------------------------------------------------

    @staticmethod
    def grid(n=100, u_min=-1.0, u_max=1.0):
        """Thresholds at the ``n`` cell midpoints of ``[u_min, u_max]``.

        ``u <= u_min`` then means negative and ``u >= u_max`` positive saturation.

        Parameters
        ----------
        n : int
            Number of thresholds (>= 1).
        u_min : float
            Lower end of the input range.
        u_max : float
            Upper end of the input range (> ``u_min``).

        Returns
        -------
        numpy.ndarray, shape (n,)
            Strictly increasing thresholds, exactly symmetric about 0 when the range is.

        Raises
        ------
        ValueError
            ``n`` is not an integer >= 1, or the range is not finite with ``u_min < u_max``.
        """
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
            raise ValueError(f"n must be an integer >= 1, got {n!r}")
        if not (np.isfinite(u_min) and np.isfinite(u_max) and u_max > u_min):
            raise ValueError(f"need finite u_min < u_max, got u_min={u_min!r}, u_max={u_max!r}")
        # exactly symmetric about the middle when it is 0 (t[i] == -t[n-1-i])
        mid = 0.5 * (u_min + u_max)
        half = 0.5 * (u_max - u_min)
        return mid + half * ((2.0 * np.arange(n) + 1.0 - n) / n)

    @classmethod
    def gaussian(cls, n=100, u_min=-1.0, u_max=1.0, r_center=0.0,
                 r_width=DEFAULT_GAUSSIAN["r_width"], s_center=0.0,
                 s_width=DEFAULT_GAUSSIAN["s_width"], saturation=1.0):
        """Two-dimensional Gaussian density in ``(r, s) = ((alpha - beta)/2, (alpha + beta)/2)``.

        ``mu(r, s) = exp(-(r - r_center)^2 / (2 r_width^2) - (s - s_center)^2 / (2 s_width^2))``
        on ``r >= 0``, sampled at the relays of :meth:`grid` (``n`` cell-midpoint thresholds in
        ``[u_min, u_max]``), each weight = density x cell area (half a cell on the diagonal),
        scaled so the total weight is ``saturation`` (output range ``[-saturation, saturation]``).

        The defaults (:data:`DEFAULT_GAUSSIAN`) are piezo-like: the major loop's maximal vertical
        width is 15 % of the output range.

        Parameters
        ----------
        n : int
            Number of thresholds (the grid is ``n x n``).
        u_min : float
            Lower end of the input range covered by the grid.
        u_max : float
            Upper end of the input range covered by the grid.
        r_center : float
            Centre (>= 0) in the half-width direction ``r``.
        r_width : float
            Width (> 0) in the half-width direction ``r``.
        s_center : float
            Centre in the mean-threshold direction ``s``.
        s_width : float
            Width (> 0) in the mean-threshold direction ``s``.
        saturation : float
            Total weight ``W`` > 0.

        Returns
        -------
        PreisachModel

        Raises
        ------
        ValueError
            A width or ``saturation`` is not finite and > 0, ``r_center`` is negative or not
            finite, ``s_center`` is not finite, the grid is invalid (:meth:`grid`), or the density
            vanishes on the grid.
        """
        for name, val in (("r_width", r_width), ("s_width", s_width), ("saturation", saturation)):
            if not (np.isfinite(val) and val > 0):
                raise ValueError(f"{name} must be finite and > 0, got {val!r}")
        if not (np.isfinite(r_center) and r_center >= 0):
            raise ValueError(f"r_center must be finite and >= 0, got {r_center!r}")
        if not np.isfinite(s_center):
            raise ValueError(f"s_center must be finite, got {s_center!r}")
        t = cls.grid(n, u_min, u_max)
        a = t[:, None]
        b = t[None, :]
        r = 0.5 * (a - b)
        s = 0.5 * (a + b)
        mu = np.exp(-0.5 * ((r - r_center) / r_width) ** 2 - 0.5 * ((s - s_center) / s_width) ** 2)
        return cls(t, _normalize(mu, saturation, "gaussian"))

    @classmethod
    def uniform(cls, n=100, u_min=-1.0, u_max=1.0, saturation=1.0):
        """Uniform density on the triangle ``u_min <= beta <= alpha <= u_max``.

        Cell weights are equal (half on the diagonal) and sum to ``saturation``.

        Parameters
        ----------
        n : int
            Number of thresholds (:meth:`grid`).
        u_min : float
            Lower end of the input range.
        u_max : float
            Upper end of the input range.
        saturation : float
            Total weight ``W`` > 0.

        Returns
        -------
        PreisachModel

        Raises
        ------
        ValueError
            ``saturation`` is not finite and > 0, or the grid is invalid (:meth:`grid`).
        """
        if not (np.isfinite(saturation) and saturation > 0):
            raise ValueError(f"saturation must be finite and > 0, got {saturation!r}")
        t = cls.grid(n, u_min, u_max)
        return cls(t, _normalize(np.ones((n, n)), saturation, "uniform"))

    @classmethod
    def from_everett(cls, thresholds, everett, tol=1e-12):
        """Model from an Everett table on the levels of ``thresholds``.

        Parameters
        ----------
        thresholds : array_like, shape (N,)
            Strictly increasing, finite relay thresholds.
        everett : array_like, shape (N + 1, N + 1)
            ``E[M, m]`` for ``M > m`` (see :func:`everett_table`); the rest is ignored.
        tol : float
            Mixed differences in ``[-tol * W, 0)`` are round-off and are set to 0; anything more
            negative is an error (the Everett table of a non-negative density is required).

        Returns
        -------
        PreisachModel

        Raises
        ------
        TypeError
            An argument is not an array of real numbers.
        ValueError
            Invalid thresholds, ``everett`` of the wrong shape or not finite below the diagonal,
            or a negative identified density.
        """
        t = thresholds_array(thresholds)
        n = t.shape[0]
        e = real_array(everett, "everett")
        if e.shape != (n + 1, n + 1):
            raise ValueError(f"everett must have shape (N + 1, N + 1) = ({n + 1}, {n + 1}), "
                             f"got {e.shape}")
        lower = np.tri(n + 1, k=-1, dtype=bool)
        check_finite(e[lower], "everett (below the diagonal)")
        w = weights_from_everett(e)
        scale = max(float(np.abs(w).sum()), np.finfo(float).tiny)
        neg = w < -tol * scale
        if neg.any():
            idx = tuple(int(i) for i in np.argwhere(neg)[0])
            raise ValueError(
                f"the identified density is negative at weights{list(idx)} = {w[idx]!r}: the "
                "data are not the Everett function of a Preisach operator on this grid")
        return cls(t, np.where(w < 0, 0.0, w))

    @classmethod
    def from_forc(cls, forc, tol=1e-12):
        """Identify a model from first-order reversal curves (:class:`~sim.hysteresis.ForcData`).

        ``E(M, m) = (f(M, M) - f(M, m)) / 2`` (Mayergoyz 1991: the Everett function from FORCs,
        :func:`sim.hysteresis.everett_from_forc`), then weights by mixed second differences.
        Exact for FORCs of a model on the same grid measured at the canonical inputs
        (:func:`sim.hysteresis.forc_inputs`, :func:`sim.hysteresis.measure_forc`).

        Parameters
        ----------
        forc : sim.hysteresis.ForcData
            The curves.
        tol : float
            Relative tolerance for round-off negative weights (see :meth:`from_everett`).

        Returns
        -------
        PreisachModel

        Raises
        ------
        TypeError
            ``forc`` is not a :class:`~sim.hysteresis.ForcData`.
        ValueError
            The curves are malformed (:func:`sim.hysteresis.everett_from_forc`) or give a
            negative density.
        """
        e = everett_from_forc(forc)  # checks the type first
        return cls.from_everett(forc.thresholds, e, tol=tol)

    # -- properties ----------------------------------------------------------------------------

    @property
    def n(self) -> int:
        """Number of thresholds ``N``."""
        return int(self.thresholds.shape[0])

    @property
    def total_weight(self) -> float:
        """``W = sum w``: the output range is ``[-W, W]``."""
        return float(self.everett[self.n, 0])

    def kernel_arrays(self, state=None, index=0) -> PreisachKernelArrays:
        """Arrays for the ``@njit`` per-sample kernels (:mod:`sim.hysteresis._kernels`).

        Parameters
        ----------
        state : PreisachState, optional
            Initial memory to hand out (trajectory ``index`` of it); default negative saturation.
        index : int
            Trajectory of ``state`` to copy.

        Returns
        -------
        PreisachKernelArrays
            ``thresholds`` (N,), ``everett`` (N+1, N+1) (float64, C-contiguous, read-only) and
            copies ``istate0`` (N+2,) int64, ``fstate0`` (N+1,) float64 of the initial state.

        Raises
        ------
        TypeError
            ``state`` is not a :class:`PreisachState`.
        ValueError
            ``state`` belongs to another model, or ``index`` is out of range.

        Examples
        --------
        >>> from sim.hysteresis import _kernels as K
        >>> thr, ev, ist, fst = model.kernel_arrays()                     # doctest: +SKIP
        >>> # inside @njit code, per sample of one trajectory:
        >>> # v = K.inverse_identity_plus_preisach(ist, fst, thr, ev, x)
        """
        if state is None:
            state = self.new_state()
        else:
            self._check_state(state)
        nb = state.istate.shape[0]
        if not (0 <= int(index) < nb):
            raise ValueError(f"index must be in [0, {nb}), got {index!r}")
        return PreisachKernelArrays(self.thresholds, self.everett,
                                    state.istate[int(index)].copy(),
                                    state.fstate[int(index)].copy())

    # -- state ---------------------------------------------------------------------------------

    def new_state(self, initial="negative", batch=None, history=None, center=0.0):
        """A fresh memory state.

        Parameters
        ----------
        initial : {"negative", "positive", "demagnetized", "history"}
            ``"negative"``/``"positive"``: all relays down / up. ``"demagnetized"``: the state left
            by AC demagnetization about ``center`` (:func:`demagnetizing_history`: relays with
            ``(alpha + beta)/2 < center`` up, the others down). ``"history"``: the state after
            applying ``history`` from negative saturation.
        batch : int or None
            Number of trajectories (None: one trajectory, scalar outputs / ``(T,)`` signals).
        history : array_like, shape (T,) or (batch, T)
            Input history for ``initial="history"`` (a 1-D history is used for every trajectory).
        center : float
            Centre of the demagnetizing oscillation.

        Returns
        -------
        PreisachState

        Raises
        ------
        ValueError
            ``batch`` is not None or an integer >= 1; ``initial`` is unknown; ``history`` is
            given without ``initial="history"``, missing with it, not finite, or has another
            number of trajectories than ``batch``; ``center`` is not finite.
        """
        if batch is not None:
            if not isinstance(batch, (int, np.integer)) or isinstance(batch, bool) or batch < 1:
                raise ValueError(f"batch must be None or an integer >= 1, got {batch!r}")
            batch = int(batch)
        nb = 1 if batch is None else batch
        ist = np.zeros((nb, self.n + 2), dtype=np.int64)
        fst = np.zeros((nb, self.n + 1))
        fst[:, 0] = -self.total_weight
        state = PreisachState(self, batch, ist, fst)
        if initial == "negative":
            if history is not None:
                raise ValueError('history is only used with initial="history"')
            return state
        if initial == "positive":
            ist[:, 0] = 1
            ist[:, 2] = self.n
            fst[:, 1] = self.total_weight
            return state
        if initial == "demagnetized":
            h = demagnetizing_history(self.thresholds, center)
            self.apply(np.broadcast_to(h, (nb, h.shape[0])), _as_batch(state))
            return state
        if initial == "history":
            if history is None:
                raise ValueError('initial="history" needs history= (an input array)')
            h = signal(history, "history")
            if h.ndim == 1:
                h = np.broadcast_to(h, (nb, h.shape[0]))
            elif h.shape[0] != nb:
                raise ValueError(f"history has {h.shape[0]} trajectories, batch is {nb}")
            self.apply(h, _as_batch(state))
            return state
        raise ValueError('initial must be one of "negative", "positive", "demagnetized", '
                         f'"history", got {initial!r}')

    def _check_state(self, state):
        if not isinstance(state, PreisachState):
            raise TypeError(f"state must be a PreisachState (model.new_state()), "
                            f"got {type(state).__name__}")
        if state.model is not self:
            other = state.model
            if not (other.n == self.n and np.array_equal(other.thresholds, self.thresholds)
                    and np.array_equal(other.everett, self.everett)):
                raise ValueError("state belongs to a different Preisach model")

    def _prepare(self, u, state, name, initial="negative"):
        a = signal(u, name)
        if state is None:
            state = self.new_state(initial, batch=None if a.ndim == 1 else a.shape[0])
        else:
            self._check_state(state)
        if a.ndim == 1:
            if state.batch is not None:
                raise ValueError(f"{name} has shape {a.shape} (one trajectory) but the state has "
                                 f"batch={state.batch}; pass shape ({state.batch}, time)")
            a2 = a[None, :]
        else:
            if state.batch is None:
                raise ValueError(f"{name} has shape {a.shape} (batch, time) but the state is for "
                                 "one trajectory (batch=None); pass shape (time,)")
            if a.shape[0] != state.batch:
                raise ValueError(f"{name} has {a.shape[0]} trajectories but the state has "
                                 f"batch={state.batch}")
            a2 = a
        return np.ascontiguousarray(a2), state, a.ndim

    def _run(self, name, a2, state, label):
        out = np.empty_like(a2)
        nb, nt = a2.shape
        # threads only pay off for several trajectories and enough samples
        parallel = nb >= 2 and nb * nt >= _PARALLEL_SAMPLES
        kernel = getattr(kernels(), name + ("_batch" if parallel else "_serial"))
        # compiled calls on contiguous pieces (no copies): time chunks of a single trajectory,
        # groups of rows of a batch; Ctrl-C is honoured between pieces
        if nb == 1:
            step = _CHUNK_SAMPLES
            pieces = [(slice(None), slice(a, min(nt, a + step))) for a in range(0, nt, step)]
        else:
            rows = max(2, _CHUNK_SAMPLES // max(nt, 1))
            pieces = [(slice(b, min(nb, b + rows)), slice(None)) for b in range(0, nb, rows)]
        show = nb * nt >= _PROGRESS_SAMPLES
        for n_done, (rs, ts) in enumerate(pieces, 1):
            kernel(state.istate[rs], state.fstate[rs], self.thresholds, self.everett,
                   a2[rs, ts], out[rs, ts])
            if show:
                print(f"\r{label}: {100.0 * n_done / len(pieces):5.1f} %", end="",
                      file=sys.stderr)
        if show:
            print(file=sys.stderr)
        return out

    # -- operators -----------------------------------------------------------------------------

    def apply(self, u, state=None, initial="negative"):
        """Output ``P[u]`` of a whole input record.

        Parameters
        ----------
        u : array_like, shape (T,) or (B, T)
            Finite input samples; one trajectory or a batch.
        state : PreisachState, optional
            Memory to start from; advanced in place (so consecutive calls stream: chunked
            application equals one pass). Its batch must match ``u``.
        initial : str
            Initial state when ``state`` is None (see :meth:`new_state`).

        Returns
        -------
        numpy.ndarray
            Same shape as ``u``.

        Raises
        ------
        TypeError
            ``u`` is not an array of real numbers, or ``state`` is not a :class:`PreisachState`.
        ValueError
            ``u`` is not 1-D or 2-D or not finite, its batch does not match ``state``, or
            ``state`` belongs to another model.
        """
        a2, state, ndim = self._prepare(u, state, "u", initial)
        y = self._run("apply", a2, state, "Preisach")
        return y[0] if ndim == 1 else y

    def step(self, state, u):
        """Advance ``state`` by one input sample and return the output (closed loops in Python).

        Parameters
        ----------
        state : PreisachState
            Memory, advanced in place.
        u : float or array_like, shape (B,)
            Scalar for ``batch=None``, one value per trajectory otherwise.

        Returns
        -------
        float or numpy.ndarray, shape (B,)

        Raises
        ------
        TypeError
            ``state`` is not a :class:`PreisachState`, or ``u`` is not real.
        ValueError
            ``u`` has the wrong shape for the state's batch or is not finite.
        """
        self._check_state(state)
        a = real_array(u, "u")
        if state.batch is None:
            if a.ndim != 0:
                raise ValueError(f"u must be a scalar for a state with batch=None, got shape "
                                 f"{a.shape}")
            y = self.apply(a.reshape(1), state)
            return float(y[0])
        if a.shape != (state.batch,):
            raise ValueError(f"u must have shape ({state.batch},), got {a.shape}")
        return self.apply(a[:, None], state)[:, 0]

    def inverse(self, y, state=None, initial="negative"):
        """Inverse Preisach operator: inputs ``u`` with ``P[u] = y`` sample by sample.

        Each sample moves to the level nearest to the current one whose output reaches ``y``
        (rising: the lowest level with output ``>= y``; falling: the highest with ``<= y``) and
        returns that level's canonical input (midpoint between its thresholds). For reachable
        targets (outputs the operator can take from the current memory, e.g. any record
        ``P[u']``) the round trip is exact: ``P[inverse(y)] == y``. Otherwise ``P[u]`` is the
        first attainable output beyond ``y`` (the relay grid makes ``P`` piecewise constant).

        Parameters
        ----------
        y : array_like, shape (T,) or (B, T)
            Targets within ``[-W, W]``.
        state : PreisachState, optional
            Memory (advanced in place, with the inputs returned).
        initial : str
            Initial state when ``state`` is None.

        Returns
        -------
        numpy.ndarray
            Inputs, same shape as ``y``.

        Raises
        ------
        TypeError
            ``y`` is not an array of real numbers, or ``state`` is not a :class:`PreisachState`.
        ValueError
            ``y`` is not 1-D or 2-D, not finite or outside ``[-W, W]``, or does not match
            ``state``.
        """
        a2, state, ndim = self._prepare(y, state, "y", initial)
        w = self.total_weight
        bad = np.abs(a2) > w * (1 + 1e-14)
        if bad.any():
            b, k = (int(i) for i in np.argwhere(bad)[0])
            raise ValueError(f"y must lie within the output range [-{w}, {w}]; sample {k} "
                             f"(trajectory {b}) is {a2[b, k]!r}")
        u = self._run("inverse_preisach", a2, state, "inverse Preisach")
        return u[0] if ndim == 1 else u

    def inverse_identity_plus(self, x, state=None, initial="negative"):
        """``v = (I + P)^{-1}[x]``: solve ``x = v + P[v]`` for ``v`` each sample (paper eq. 2).

        ``v + P[v]`` is strictly increasing in ``v`` on the current memory state, with upward jumps
        where relays switch; it is solved exactly by a monotone search over the levels
        (``v = x - y_q`` on the level ``q`` that contains it), so ``v`` carries only the rounding
        of that one subtraction. The inverse is continuous in ``x`` with flat parts: when ``x``
        falls inside a jump at threshold ``t_m``, ``v = t_m`` and the relays at ``t_m`` are left
        on the side the input came from (details:
        :func:`sim.hysteresis._kernels.inverse_identity_plus_preisach`), so ``v + P[v]`` differs
        from ``x`` by less than that jump.

        Parameters
        ----------
        x : array_like, shape (T,) or (B, T)
            Finite targets of ``v + P[v]``.
        state : PreisachState, optional
            Memory of ``P`` (advanced in place with the solved ``v``).
        initial : str
            Initial state when ``state`` is None.

        Returns
        -------
        numpy.ndarray
            ``v``, same shape as ``x``.

        Raises
        ------
        TypeError
            ``x`` is not an array of real numbers, or ``state`` is not a :class:`PreisachState`.
        ValueError
            ``x`` is not 1-D or 2-D or not finite, or does not match ``state``.
        """
        a2, state, ndim = self._prepare(x, state, "x", initial)
        v = self._run("inverse_identity_plus", a2, state, "(I + P)^-1")
        return v[0] if ndim == 1 else v

    def record(self, u, state=None, initial="negative"):
        """Input/output record of an input: ``(t = sample index, y = P[u], u)``.

        Parameters
        ----------
        u : array_like, shape (T,)
            Finite input samples.
        state : PreisachState, optional
            Memory to start from (advanced in place).
        initial : str
            Initial state when ``state`` is None (see :meth:`new_state`).

        Returns
        -------
        HysteresisRecord

        Raises
        ------
        TypeError
            As :meth:`apply`.
        ValueError
            As :meth:`apply`.
        """
        y = self.apply(u, state, initial)
        u = np.asarray(u, dtype=np.float64)
        return HysteresisRecord(np.arange(u.shape[-1]), y, u)

    def major_loop(self, points=400):
        """Record of the major loop from negative saturation up to positive saturation and back.

        Parameters
        ----------
        points : int
            Samples each way (>= 2) over the grid's range plus half a cell at both ends.

        Returns
        -------
        HysteresisRecord
            ``2 * points`` samples.

        Raises
        ------
        ValueError
            ``points`` is not an integer >= 2.
        """
        if not isinstance(points, (int, np.integer)) or points < 2:
            raise ValueError(f"points must be an integer >= 2, got {points!r}")
        lo, hi = grid_range(self.thresholds)
        up = np.linspace(lo, hi, points)
        return self.record(np.concatenate([up, up[::-1]]))


def _as_batch(state):
    # the same arrays viewed as a batch state (a batch=None state becomes a batch of 1)
    return PreisachState(state.model, state.istate.shape[0], state.istate, state.fstate)


def _normalize(mu, saturation, name):
    n = mu.shape[0]
    w = np.tril(mu).astype(np.float64)
    w[np.diag_indices(n)] *= 0.5  # diagonal cells are half cells of the half-plane
    total = w.sum()
    if not (total > 0 and np.isfinite(total)):
        raise ValueError(f"the {name} density vanishes on the grid (total weight {total!r}); "
                         "widen it or move it onto the grid")
    return w * (saturation / total)


# ----------------------------------------------------------------------------------------------
# demagnetization


def demagnetizing_history(thresholds, center=0.0):
    """Input history of AC demagnetization about ``center`` (from negative saturation).

    The input alternates ``center + a_k, center - a_k`` with amplitudes ``a_k`` decreasing from
    beyond the grid (saturating every relay) to zero: one pair per gap between the sorted
    distinct distances ``|t_m - center|`` (``a_k`` = the gap midpoints, so no input lands on a
    threshold), at most ``N + 1`` pairs. A relay ``(alpha, beta)`` is left up exactly when some
    late pair reaches ``alpha`` without reaching below ``beta``, which gives the staircase
    along the line ``alpha + beta = 2 center``: **relays with mean threshold
    ``s = (alpha + beta)/2 < center`` end up, relays with ``s >= center`` end down** (those
    exactly on the line last see a minimum). For a density symmetric about ``center`` the
    output is therefore ``-`` (the weight on the line ``s = center``), one anti-diagonal row of
    cells, which vanishes as the grid is refined (exactly 0 when no relay lies on the line).

    Parameters
    ----------
    thresholds : array_like, shape (N,)
        Strictly increasing, finite relay thresholds.
    center : float
        Centre of the oscillation.

    Returns
    -------
    numpy.ndarray, shape (2 K,), K <= N + 1
        The inputs ``center + a_1, center - a_1, center + a_2, ...``.

    Raises
    ------
    TypeError
        ``thresholds`` is not an array of real numbers.
    ValueError
        Invalid thresholds, or ``center`` not finite.
    """
    t = thresholds_array(thresholds)
    if not np.isfinite(center):
        raise ValueError(f"center must be finite, got {center!r}")
    d = np.unique(np.concatenate([[0.0], np.abs(t - center)]))
    amps = np.concatenate([[2.0 * d[-1] + 1.0], 0.5 * (d[1:] + d[:-1])[::-1]])
    return np.stack([center + amps, center - amps], axis=1).ravel()
