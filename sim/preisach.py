"""Exact, compiled Preisach hysteresis and related operators.

The Preisach operator (Mayergoyz 1991, *Mathematical Models of Hysteresis*; Brokate & Sprekels
1996, *Hysteresis and Phase Transitions*; Krejci 1996, *Hysteresis, Convexity and Dissipation in
Hyperbolic Equations*) on a discretized Preisach half-plane ``alpha >= beta``:
``P[u](t) = sum_ij w[i, j] R_{alpha_i, beta_j}[u](t)`` with relays ``R`` in ``{-1, +1}`` and
weights ``w >= 0`` on a grid of ``N`` strictly increasing thresholds ``t`` (``alpha_i = t[i]``,
``beta_j = t[j]``, ``i >= j``). The output lies in ``[-W, W]``, ``W = sum w``.

Threshold convention (exact): a relay switches up when ``u >= alpha`` and down when
``u < beta``. An input equal to a threshold therefore counts as *above* it, both for switching up
and for not switching down. The compiled kernel and the relay-grid reference
(:mod:`sim.hysteresis_reference`) implement the same rule and agree to round-off even for
inputs that land exactly on thresholds.

Kernel: the memory sequence of dominant extrema with the Everett function, O(1) amortized per
sample, compiled with numba and run in parallel (``prange``) over a batch of trajectories; see
:mod:`sim._preisach_kernels` for the per-sample ``@njit`` functions that other compiled code may
call (state and parameter arrays are documented there and handed out by
:meth:`PreisachModel.kernel_arrays` and :class:`PreisachState`).

Also here: the play operator, the Prandtl-Ishlinskii operator with its closed-form inverse, the
inverse Preisach operator, and ``(I + P)^{-1}`` as the quasilinear actuator of the paper needs it
(eq. 2: ``x = (I + P)[v]`` solved for ``v`` each sample).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "PreisachModel",
    "PreisachState",
    "PreisachKernelArrays",
    "HysteresisRecord",
    "LoopCharacteristics",
    "ForcData",
    "everett_table",
    "weights_from_everett",
    "forc_inputs",
    "measure_forc",
    "loop_characteristics",
    "demagnetizing_history",
    "play",
    "PrandtlIshlinskii",
    "DEFAULT_GAUSSIAN",
]

#: Default parameters of :meth:`PreisachModel.gaussian` (input range [-1, 1], 100 thresholds).
#: ``r_width`` is chosen so that the major loop's maximal vertical width is 15.0 % of the output
#: range (``loop_characteristics(PreisachModel.gaussian()).major_width`` = 0.150, see the tests):
#: a typical piezo hysteresis of 10-20 % (design notes section 4; the paper: "at times 20 % or
#: more"). ``s_width`` = 0.45 gives a gradual approach to saturation; ``r_center = 0`` puts the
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


def _kernels():
    # imported lazily: importing `sim` must not import numba or compile anything
    from sim import _preisach_kernels

    return _preisach_kernels


# ----------------------------------------------------------------------------------------------
# validation helpers


def _real_array(x, name):
    try:
        a = np.asarray(x)
    except Exception as exc:  # pragma: no cover - exotic objects
        raise TypeError(f"{name} must be an array of real numbers") from exc
    if a.dtype == object or not (np.issubdtype(a.dtype, np.integer) or
                                 np.issubdtype(a.dtype, np.floating) or a.dtype == bool):
        raise TypeError(f"{name} must be an array of real numbers, got dtype {a.dtype}")
    return np.asarray(a, dtype=np.float64)  # no copy for float64 input


def _check_finite(a, name):
    # one pass without a temporary: any NaN/inf makes the sum non-finite; only then (or on an
    # overflowing sum of finite values) locate the offending entry
    if a.size and np.isfinite(np.add.reduce(a, axis=None)):
        return
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = idx[0] if len(idx) == 1 else idx
        raise ValueError(f"{name} must be finite (no NaN or inf); entry {where} is {a[idx]}")


def _signal(u, name="u"):
    a = _real_array(u, name)
    if a.ndim not in (1, 2):
        raise ValueError(f"{name} must have shape (time,) or (batch, time), got shape {a.shape}")
    _check_finite(a, name)
    return a


def _thresholds(thresholds):
    t = _real_array(thresholds, "thresholds")
    if t.ndim != 1 or t.shape[0] < 1:
        raise ValueError(f"thresholds must be a 1-D array of at least 1 value, got shape {t.shape}")
    _check_finite(t, "thresholds")
    d = np.diff(t)
    if (d <= 0).any():
        k = int(np.flatnonzero(d <= 0)[0])
        raise ValueError(
            "thresholds must be strictly increasing; "
            f"thresholds[{k}] = {t[k]!r} >= thresholds[{k + 1}] = {t[k + 1]!r}")
    return np.ascontiguousarray(t)


def _readonly(a):
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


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

    Returns
    -------
    numpy.ndarray, shape (N, N), lower triangular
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
    """Arrays of a model (and an initial state) for the ``@njit`` kernels of
    :mod:`sim._preisach_kernels` (layout documented there).

    Iterating yields ``(thresholds, everett, istate0, fstate0)``, so
    ``thr, ev, ist0, fst0 = model.kernel_arrays()`` works.

    Attributes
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
    ``fstate`` (float64, ``(B, N + 1)``) are the arrays of :mod:`sim._preisach_kernels`, one row
    per trajectory (``B = 1`` when ``batch`` is None); rows may be passed to the ``@njit``
    per-sample functions directly.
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
        """Stack of dominant extrema (levels) of trajectory ``index``, oldest first."""
        k = int(self.istate[index, 0])
        return self.istate[index, 1:k + 2].copy()

    def copy(self):
        """An independent copy."""
        return PreisachState(self.model, self.batch, self.istate.copy(), self.fstate.copy())

    def __repr__(self):
        return f"PreisachState(batch={self.batch}, output={self.output!r})"


@dataclass(frozen=True)
class HysteresisRecord:
    """An input/output record of a hysteresis operator.

    Attributes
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
        """Plot ``y`` against ``u`` (:func:`sim.hysteresis_plots.plot_loop`); returns the axes."""
        from sim.hysteresis_plots import plot_loop

        return plot_loop(self.u, self.y, ax=ax, **kwargs)


@dataclass(frozen=True)
class LoopCharacteristics:
    """Width and asymmetry of centred minor loops ``center +- a`` of a model.

    Attributes
    ----------
    amplitudes : numpy.ndarray
        Input amplitudes ``a`` of the loops.
    width : numpy.ndarray
        Maximal vertical width of each loop (descending minus ascending branch at equal input)
        divided by the loop's output span ``y(center + a) - y(center - a)``.
    asymmetry : numpy.ndarray
        Point-symmetry defect of each loop: the largest
        ``|(y_up(center + d) - y_bottom) - (y_top - y_down(center - d))|`` over ``d``, divided by
        the span (0 for a loop symmetric about its centre).
    center : float
        Centre input of the loops.
    major_width : float
        ``width`` of the major (saturated) loop: the model's headline hysteresis.
    """

    amplitudes: np.ndarray
    width: np.ndarray
    asymmetry: np.ndarray
    center: float
    major_width: float

    def plot(self, ax=None):
        """Loop width and asymmetry against amplitude; returns the axes."""
        from sim.hysteresis_plots import plot_loop_characteristics

        return plot_loop_characteristics(self, ax=ax)


@dataclass(frozen=True)
class ForcData:
    """First-order reversal curves on the levels of a threshold grid.

    Attributes
    ----------
    thresholds : numpy.ndarray, shape (N,)
    reversal_inputs : numpy.ndarray, shape (N,)
        FORC ``i`` rises from negative saturation to ``reversal_inputs[i]`` (just above
        ``t[i]``: the canonical input of level ``i + 1``).
    descent_inputs : numpy.ndarray, shape (N + 1,)
        and then descends through ``descent_inputs[j]`` for ``j = i + 1, i, ..., 0``
        (``descent_inputs[j]`` is the canonical input of level ``j``; ``j = i + 1`` is the
        reversal point itself).
    outputs : numpy.ndarray, shape (N, N + 1)
        ``outputs[i, j]`` = output at ``descent_inputs[j]`` on FORC ``i`` (NaN for ``j > i + 1``).
    """

    thresholds: np.ndarray
    reversal_inputs: np.ndarray
    descent_inputs: np.ndarray
    outputs: np.ndarray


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

    Notes
    -----
    Relays switch up when ``u >= alpha`` and down when ``u < beta`` (module docstring). Build
    models with :meth:`gaussian`, :meth:`uniform`, :meth:`from_forc` or :meth:`from_everett`,
    or directly from a weight matrix.

    Examples
    --------
    >>> import numpy as np
    >>> from sim.preisach import PreisachModel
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
        t = _thresholds(self.thresholds)
        w = _real_array(self.weights, "weights")
        n = t.shape[0]
        if w.shape != (n, n):
            raise ValueError(f"weights must have shape (N, N) = ({n}, {n}) to match thresholds, "
                             f"got {w.shape}")
        _check_finite(w, "weights")
        if (w < 0).any():
            idx = tuple(int(i) for i in np.argwhere(w < 0)[0])
            raise ValueError(f"weights (the Preisach density) must be >= 0; weights{list(idx)} = "
                             f"{w[idx]!r}")
        upper = np.triu(w, k=1)
        if (upper != 0).any():
            idx = tuple(int(i) for i in np.argwhere(upper != 0)[0])
            raise ValueError(f"weights must be zero above the diagonal (alpha >= beta only); "
                             f"weights{list(idx)} = {w[idx]!r}")
        object.__setattr__(self, "thresholds", _readonly(t))
        object.__setattr__(self, "weights", _readonly(w))
        object.__setattr__(self, "everett", _readonly(everett_table(w)))

    # -- construction --------------------------------------------------------------------------

    @staticmethod
    def grid(n=100, u_min=-1.0, u_max=1.0):
        """``n`` thresholds at the cell midpoints of ``[u_min, u_max]``, so that ``u <= u_min``
        means negative and ``u >= u_max`` positive saturation."""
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
        u_min, u_max : float
            Input range covered by the grid.
        r_center, r_width : float
            Centre (>= 0) and width (> 0) in the half-width direction ``r``.
        s_center, s_width : float
            Centre and width (> 0) in the mean-threshold direction ``s``.
        saturation : float
            Total weight ``W`` > 0.

        Returns
        -------
        PreisachModel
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
        """Uniform density on the triangle ``u_min <= beta <= alpha <= u_max`` (cell weights
        equal, half on the diagonal), total weight ``saturation``."""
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
        everett : array_like, shape (N + 1, N + 1)
            ``E[M, m]`` for ``M > m`` (see :func:`everett_table`); the rest is ignored.
        tol : float
            Mixed differences in ``[-tol * W, 0)`` are round-off and are set to 0; anything more
            negative is an error (the Everett table of a non-negative density is required).
        """
        t = _thresholds(thresholds)
        n = t.shape[0]
        e = _real_array(everett, "everett")
        if e.shape != (n + 1, n + 1):
            raise ValueError(f"everett must have shape (N + 1, N + 1) = ({n + 1}, {n + 1}), "
                             f"got {e.shape}")
        lower = np.tri(n + 1, k=-1, dtype=bool)
        _check_finite(e[lower], "everett (below the diagonal)")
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
        """Identify a model from first-order reversal curves (:class:`ForcData`).

        ``E(M, m) = (f(M, M) - f(M, m)) / 2`` (Mayergoyz 1991: the Everett function from FORCs),
        then weights by mixed second differences. Exact for FORCs of a model on the same grid
        measured at the canonical inputs (:func:`forc_inputs`, :func:`measure_forc`).

        Parameters
        ----------
        forc : ForcData
        tol : float
            Relative tolerance for round-off negative weights (see :meth:`from_everett`).
        """
        if not isinstance(forc, ForcData):
            raise TypeError(f"forc must be a ForcData, got {type(forc).__name__}")
        t = _thresholds(forc.thresholds)
        n = t.shape[0]
        f = _real_array(forc.outputs, "forc.outputs")
        if f.shape != (n, n + 1):
            raise ValueError(f"forc.outputs must have shape (N, N + 1) = ({n}, {n + 1}), "
                             f"got {f.shape}")
        e = np.zeros((n + 1, n + 1))
        for i in range(n):
            row = f[i, :i + 2]
            _check_finite(row, f"forc.outputs[{i}, :{i + 2}]")
            e[i + 1, :i + 1] = 0.5 * (row[i + 1] - row[:i + 1])
        return cls.from_everett(t, e, tol=tol)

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
        """Arrays for the ``@njit`` per-sample kernels (:mod:`sim._preisach_kernels`).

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

        Examples
        --------
        >>> from sim import _preisach_kernels as K
        >>> thr, ev, ist, fst = model.kernel_arrays()                     # doctest: +SKIP
        >>> # inside @njit code, per sample of one trajectory:
        >>> # y = K.preisach_update(ist, fst, thr, ev, u)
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
            h = _signal(history, "history")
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
        a = _signal(u, name)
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
        kernel = getattr(_kernels(), name + ("_batch" if parallel else "_serial"))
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
            print("", file=sys.stderr)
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
        """
        a2, state, ndim = self._prepare(u, state, "u", initial)
        y = self._run("apply", a2, state, "Preisach")
        return y[0] if ndim == 1 else y

    def step(self, state, u):
        """Advance ``state`` by one input sample and return the output (closed loops in Python).

        Parameters
        ----------
        state : PreisachState
        u : float or array_like, shape (B,)
            Scalar for ``batch=None``, one value per trajectory otherwise.

        Returns
        -------
        float or numpy.ndarray, shape (B,)
        """
        self._check_state(state)
        a = _real_array(u, "u")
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
        (``v = x - y_q`` on the level ``q`` that contains it), far inside the 1e-12 the issue
        asks. The inverse is continuous in ``x`` with flat parts: when ``x`` falls inside a jump at
        threshold ``t_m``, ``v = t_m`` and the relays at ``t_m`` are left on the side the input
        came from (details: :func:`sim._preisach_kernels.inverse_identity_plus_preisach`), so
        ``v + P[v]`` differs from ``x`` by less than that jump.

        Parameters
        ----------
        x : array_like, shape (T,) or (B, T)
        state : PreisachState, optional
            Memory of ``P`` (advanced in place with the solved ``v``).
        initial : str
            Initial state when ``state`` is None.

        Returns
        -------
        numpy.ndarray
            ``v``, same shape as ``x``.
        """
        a2, state, ndim = self._prepare(x, state, "x", initial)
        v = self._run("inverse_identity_plus", a2, state, "(I + P)^-1")
        return v[0] if ndim == 1 else v

    def record(self, u, state=None, initial="negative"):
        """:class:`HysteresisRecord` ``(t = sample index, y = P[u], u)`` of a 1-D input."""
        y = self.apply(u, state, initial)
        u = np.asarray(u, dtype=np.float64)
        return HysteresisRecord(np.arange(u.shape[-1]), y, u)

    def major_loop(self, points=400):
        """Record of the major loop: from negative saturation up to positive saturation and back
        down, ``points`` samples each way over the grid's range (plus half a cell)."""
        if not isinstance(points, (int, np.integer)) or points < 2:
            raise ValueError(f"points must be an integer >= 2, got {points!r}")
        lo, hi = _range(self.thresholds)
        up = np.linspace(lo, hi, points)
        return self.record(np.concatenate([up, up[::-1]]))


def _range(t):
    """Inputs of the lowest and highest level (one half-spacing outside the grid)."""
    if t.shape[0] == 1:
        return t[0] - 1.0, t[0] + 1.0
    return t[0] - 0.5 * (t[1] - t[0]), t[-1] + 0.5 * (t[-1] - t[-2])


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
# FORC, demagnetization, loop figures


def forc_inputs(thresholds):
    """Canonical FORC inputs of a grid: ``(reversal_inputs (N,), descent_inputs (N + 1,))``.

    ``descent_inputs[j]`` is the midpoint of level ``j`` (``[t[j-1], t[j])``; the outer levels
    extend half a spacing beyond the grid) and ``reversal_inputs[i] = descent_inputs[i + 1]``."""
    t = _thresholds(thresholds)
    lo, hi = _range(t)
    mids = np.concatenate([[lo], 0.5 * (t[:-1] + t[1:]), [hi]])
    return mids[1:].copy(), mids


def measure_forc(model):
    """Simulated FORC measurement of a model at the canonical inputs (:func:`forc_inputs`).

    Returns
    -------
    ForcData
    """
    if not isinstance(model, PreisachModel):
        raise TypeError(f"model must be a PreisachModel, got {type(model).__name__}")
    n = model.n
    rev, desc = forc_inputs(model.thresholds)
    out = np.full((n, n + 1), np.nan)
    # one batch trajectory per FORC: up to the reversal input, then down through the levels
    # (each padded with its own reversal value so every row has the same length)
    u = np.empty((n, n + 2))
    for i in range(n):
        path = np.concatenate([[rev[i]], desc[i + 1::-1]])
        u[i, :] = np.concatenate([path, np.full(n + 2 - path.shape[0], path[-1])])
    y = model.apply(u, model.new_state(batch=n))
    for i in range(n):
        # y[i, 1 + (i + 1 - j)] is the output at desc[j]
        js = np.arange(i + 2)
        out[i, js] = y[i, 1 + (i + 1 - js)]
    return ForcData(model.thresholds.copy(), rev, desc, out)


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
    center : float

    Returns
    -------
    numpy.ndarray, shape (2 K,), K <= N + 1
    """
    t = _thresholds(thresholds)
    if not np.isfinite(center):
        raise ValueError(f"center must be finite, got {center!r}")
    d = np.unique(np.concatenate([[0.0], np.abs(t - center)]))
    amps = np.concatenate([[2.0 * d[-1] + 1.0], 0.5 * (d[1:] + d[:-1])[::-1]])
    return np.stack([center + amps, center - amps], axis=1).ravel()


def loop_characteristics(model, amplitudes=None, center=0.0):
    """Width and asymmetry of centred loops ``center +- a`` (the model's "figures").

    Each loop is traced after one full cycle (``center + a -> center - a``, then up and down
    again; by return-point memory the loop is then periodic), sampling the branches at the
    level midpoints inside the loop (never on a threshold).

    Parameters
    ----------
    model : PreisachModel
    amplitudes : array_like, optional
        Input amplitudes (> 0). Default: 24 distances from ``center`` to level midpoints, up to
        the major (saturating) loop. (A loop end exactly on a threshold counts as above it, by
        the threshold convention, which makes that loop asymmetric by one cell.)
    center : float

    Returns
    -------
    LoopCharacteristics
    """
    if not isinstance(model, PreisachModel):
        raise TypeError(f"model must be a PreisachModel, got {type(model).__name__}")
    if not np.isfinite(center):
        raise ValueError(f"center must be finite, got {center!r}")
    lo, hi = _range(model.thresholds)
    a_major = max(hi - center, center - lo)
    _, mids = forc_inputs(model.thresholds)
    if amplitudes is None:
        # distances to level midpoints, so the loop ends never sit on a threshold (where the
        # threshold convention would make an otherwise symmetric loop asymmetric by one cell)
        cand = np.unique(np.round(np.abs(mids - center), 12))
        cand = cand[cand > 0]
        amps = cand[np.unique(np.linspace(0, cand.size - 1, 24).round().astype(int))]
    else:
        amps = _real_array(amplitudes, "amplitudes").ravel()
        _check_finite(amps, "amplitudes")
        if (amps <= 0).any():
            raise ValueError("amplitudes must be > 0")
    widths = np.empty(amps.shape[0])
    asym = np.empty(amps.shape[0])
    for n_a, a in enumerate(amps):
        widths[n_a], asym[n_a] = _one_loop(model, center, a, mids)
    major_w, _ = _one_loop(model, center, a_major, mids)
    return LoopCharacteristics(amps, widths, asym, float(center), float(major_w))


def _one_loop(model, c, a, mids):
    inner = mids[(mids > c - a) & (mids < c + a)]
    pts = np.concatenate([[c - a], inner, [c + a]])
    mirror = (2 * c - pts)[::-1]  # ascending order again
    mirror = mirror[(mirror > c - a) & (mirror < c + a)]
    mirror = np.concatenate([[c - a], mirror, [c + a]])
    state = model.new_state()
    model.apply(np.array([c + a, c - a]), state)   # one cycle: now at the loop's bottom
    top_state = state.copy()
    model.apply(np.array([c + a]), top_state)        # ... and its top
    y_up = model.apply(pts, state.copy())
    y_dn = model.apply(pts[::-1], top_state.copy())[::-1]
    y_dn_m = model.apply(mirror[::-1], top_state.copy())[::-1]  # descending at mirrored inputs
    y_bot, y_top = y_up[0], y_up[-1]
    span = y_top - y_bot
    if not span > 0:
        return np.nan, np.nan
    width = float(np.max(y_dn - y_up)) / span
    # y_up at c + d against y_dn at c - d: mirror[::-1] holds c - d for d = pts - c
    # (only defined where both sample sets are mirror images, i.e. symmetric level grids)
    if mirror.shape[0] == pts.shape[0] and np.allclose(mirror, (2 * c - pts)[::-1], atol=1e-12):
        asym = float(np.max(np.abs((y_up - y_bot) - (y_top - y_dn_m[::-1])))) / span
    else:
        # asymmetric sampling: compare on the union by holding the branches piecewise constant
        grid = np.union1d(pts, mirror)
        up_g = y_up[np.clip(np.searchsorted(pts, grid, side="right") - 1, 0, pts.size - 1)]
        dn_g = y_dn_m[np.clip(np.searchsorted(mirror, 2 * c - grid, side="right") - 1, 0,
                              mirror.size - 1)]
        asym = float(np.max(np.abs((up_g - y_bot) - (y_top - dn_g)))) / span
    return width, asym


# ----------------------------------------------------------------------------------------------
# play and Prandtl-Ishlinskii


def play(u, radius, initial=0.0):
    """Play (backlash) operator ``p_r[u](t) = max(u(t) - r, min(u(t) + r, p_r(t - 1)))``
    (Krejci 1996; Brokate & Sprekels 1996).

    Parameters
    ----------
    u : array_like, shape (T,) or (B, T)
    radius : float
        ``r >= 0``.
    initial : float or array_like, shape (B,)
        ``p_r(-1)``, the state before the first sample.

    Returns
    -------
    numpy.ndarray
        Same shape as ``u``.
    """
    a = _signal(u)
    if not (np.isfinite(radius) and radius >= 0):
        raise ValueError(f"radius must be finite and >= 0, got {radius!r}")
    a2 = np.ascontiguousarray(a if a.ndim == 2 else a[None, :])
    p0 = _real_array(initial, "initial")
    _check_finite(p0, "initial")
    p = np.ascontiguousarray(np.broadcast_to(p0, (a2.shape[0],)).reshape(-1, 1).copy())
    out = np.empty((a2.shape[0], 1, a2.shape[1]))
    _kernels().play_batch(p, np.array([float(radius)]), a2, out)
    return out[0, 0] if a.ndim == 1 else out[:, 0, :]


@dataclass(frozen=True, eq=False)
class PrandtlIshlinskii:
    """Prandtl-Ishlinskii operator ``y = a0 u + sum_i weights[i] p_{radii[i]}[u]``.

    Parameters
    ----------
    radii : array_like, shape (R,)
        Strictly increasing play radii ``r_i >= 0``.
    weights : array_like, shape (R,)
        Play weights; the loading curve ``phi(r) = a0 r + sum_i w_i (r - r_i)^+`` must be strictly
        increasing (all slopes ``a0 + sum_{i <= j} w_i > 0``), which makes the operator
        invertible. Non-negative weights are the usual (monotone) case.
    a0 : float
        Weight of the linear (radius-0) part, > 0.

    Notes
    -----
    The inverse is again a Prandtl-Ishlinskii operator (Krejci 1996; Brokate & Sprekels 1996,
    the composition rule of plays): radii ``r'_j = phi(r_j)``, ``a0' = 1 / a0``, weights
    ``w'_j = 1 / A_j - 1 / A_(j-1)`` with slopes ``A_j = a0 + sum_{i <= j} w_i`` (``A_(-1) = a0``),
    and play states ``p'_j = A_j p_j + sum_{i > j} w_i p_i`` (:meth:`inverse_state`).
    """

    radii: np.ndarray
    weights: np.ndarray
    a0: float = 1.0

    def __post_init__(self):
        r = _real_array(self.radii, "radii")
        w = _real_array(self.weights, "weights")
        if r.ndim != 1 or r.shape[0] < 1:
            raise ValueError(f"radii must be a 1-D array of at least 1 value, got shape {r.shape}")
        if w.shape != r.shape:
            raise ValueError(f"weights must have the shape of radii {r.shape}, got {w.shape}")
        _check_finite(r, "radii")
        _check_finite(w, "weights")
        if (r < 0).any():
            raise ValueError("radii must be >= 0")
        if (np.diff(r) <= 0).any():
            raise ValueError("radii must be strictly increasing")
        if not (np.isfinite(self.a0) and self.a0 > 0):
            raise ValueError(f"a0 must be finite and > 0, got {self.a0!r}")
        slopes = self.a0 + np.cumsum(w)
        if (slopes <= 0).any():
            j = int(np.flatnonzero(slopes <= 0)[0])
            raise ValueError(f"the loading curve must be strictly increasing: slope "
                             f"a0 + sum(weights[:{j + 1}]) = {slopes[j]!r} <= 0")
        object.__setattr__(self, "radii", _readonly(r))
        object.__setattr__(self, "weights", _readonly(w))
        object.__setattr__(self, "a0", float(self.a0))

    def new_state(self, batch=None, history=None):
        """Play states ``(R,)`` or ``(B, R)``: zero (virgin) or after ``history`` from zero."""
        nb = 1 if batch is None else int(batch)
        p = np.zeros((nb, self.radii.shape[0]))
        if history is not None:
            h = _signal(history, "history")
            h2 = np.broadcast_to(h, (nb, h.shape[-1])) if h.ndim == 1 else h
            if h2.shape[0] != nb:
                raise ValueError(f"history has {h2.shape[0]} trajectories, batch is {nb}")
            self._run(np.ascontiguousarray(h2), p)
        return p[0] if batch is None else p

    def _run(self, a2, p):
        y = np.empty_like(a2)
        _kernels().prandtl_ishlinskii_batch(p, self.radii, self.weights, self.a0, a2, y)
        return y

    def apply(self, u, state=None):
        """Output for a whole record ``u`` (``(T,)`` or ``(B, T)``); ``state`` (play states from
        :meth:`new_state`) is advanced in place."""
        a = _signal(u)
        if state is None:
            state = self.new_state(None if a.ndim == 1 else a.shape[0])
        st = np.asarray(state)
        want = (self.radii.shape[0],) if a.ndim == 1 else (a.shape[0], self.radii.shape[0])
        if st.shape != want or st.dtype != np.float64:
            raise ValueError(f"state must be a float64 array of shape {want}, got "
                             f"{st.shape} {st.dtype}")
        p = st.reshape(-1, self.radii.shape[0])
        if not p.flags.c_contiguous or not p.flags.writeable:
            raise ValueError("state must be a writeable C-contiguous array")
        y = self._run(np.ascontiguousarray(a if a.ndim == 2 else a[None, :]), p)
        return y[0] if a.ndim == 1 else y

    def loading_curve(self, r):
        """``phi(r) = a0 r + sum_i w_i (r - r_i)^+`` (the virgin curve from zero)."""
        r = np.asarray(r, dtype=np.float64)
        return self.a0 * r + np.sum(self.weights * np.maximum(r[..., None] - self.radii, 0.0),
                                    axis=-1)

    def inverse(self):
        """The inverse operator in closed form (class Notes)."""
        slopes = self.a0 + np.cumsum(self.weights)
        prev = np.concatenate([[self.a0], slopes[:-1]])
        radii = self.loading_curve(self.radii)
        return PrandtlIshlinskii(radii, 1.0 / slopes - 1.0 / prev, 1.0 / self.a0)

    def inverse_state(self, state):
        """Play states of :meth:`inverse` matching the forward states ``state``:
        ``p'_j = A_j p_j + sum_{i > j} w_i p_i``."""
        p = np.asarray(state, dtype=np.float64)
        w = self.weights
        slopes = self.a0 + np.cumsum(w)
        wp = w * p
        tail = np.cumsum(wp[..., ::-1], axis=-1)[..., ::-1] - wp  # sum_{i > j} w_i p_i
        return np.ascontiguousarray(slopes * p + tail)
