"""Numerically robust state-space evaluation for loops at extreme frequency scales.

The paper's design (ω_o = 4e7/3 rad/s, b0 = 1.78e10) gives state-space and polynomial
coefficients that span ~20 decades.  Everything numeric in :mod:`analysis` therefore goes
through this module, which

* normalizes frequency by a scale ``ws`` (continuous time: ``s = ws σ``, so the realization
  becomes ``(A/ws, B/ws, C, D)``; discrete time: ``z = exp(jθ)`` with ``θ = ω h`` is already
  normalized),
* balances the realization with a diagonal similarity (LAPACK ``gebal`` through
  :func:`scipy.linalg.matrix_balance`, powers of two, so it is exact in floating point),
* evaluates frequency responses by batched linear solves (never via polynomial coefficients),
* converts user transfer functions to state space after substituting ``s = ws σ``.

Nothing here knows about LADRC; it works on plain matrices.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import scipy.linalg

from analysis.reliability import MAX_STATES, SOLVE_CHUNK_BYTES

__all__ = [
    "NormalizedSISO",
    "balance",
    "natural_frequencies",
    "pole_scale",
    "ss_arrays",
    "tf_to_ss_scaled",
    "zoh",
]


def ss_arrays(sys):
    """Return ``(A, B, C, D, dt)`` of a python-control LTI system as float arrays.

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
        The system.  Transfer functions are converted with :func:`tf_to_ss_scaled`
        (frequency-scaled realization), not with python-control's companion form.

    Returns
    -------
    tuple
        ``A (n, n)``, ``B (n, m)``, ``C (p, n)``, ``D (p, m)`` and ``dt`` (0.0 for continuous).
    """
    import control

    if isinstance(sys, control.TransferFunction):
        if sys.ninputs != 1 or sys.noutputs != 1:
            raise ValueError(
                f"transfer function must be SISO, got {sys.noutputs} outputs x {sys.ninputs} inputs"
            )
        num = np.atleast_1d(np.asarray(sys.num[0][0], dtype=float))
        den = np.atleast_1d(np.asarray(sys.den[0][0], dtype=float))
        return tf_to_ss_scaled(num, den, _dt_of(sys))
    if not isinstance(sys, control.StateSpace):
        raise TypeError(
            f"expected a python-control StateSpace or TransferFunction, got {type(sys).__name__}"
        )
    A = np.asarray(sys.A, dtype=float).reshape(sys.nstates, sys.nstates)
    B = np.asarray(sys.B, dtype=float).reshape(sys.nstates, sys.ninputs)
    C = np.asarray(sys.C, dtype=float).reshape(sys.noutputs, sys.nstates)
    D = np.asarray(sys.D, dtype=float).reshape(sys.noutputs, sys.ninputs)
    return A, B, C, D, _dt_of(sys)


def _dt_of(sys) -> float:
    dt = sys.dt
    if dt is None or dt is False or dt == 0:
        return 0.0
    if dt is True:
        raise ValueError("discrete system has an unspecified sample time (dt=True); give dt > 0")
    dt = float(dt)
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"sample time dt must be finite and > 0, got {dt}")
    return dt


def balance(A, B, C, D):
    """Balance a realization by a diagonal similarity, inputs/outputs included.

    The augmented matrix ``[[A, B], [C, D]]`` (square-padded) is balanced with
    :func:`scipy.linalg.matrix_balance` without permutation; the state part of the scaling
    is applied as a similarity, the input/output part is folded into ``B`` and ``C`` so the
    transfer function is unchanged (scalings are powers of two: no rounding).

    Parameters
    ----------
    A, B, C, D : array_like
        The realization, shapes ``(n, n)``, ``(n, m)``, ``(p, n)``, ``(p, m)``.

    Returns
    -------
    tuple
        Balanced ``(A, B, C, D)`` and the state scaling vector ``t`` (``x = diag(t) x_bal``).

    Raises
    ------
    ValueError
        Non-finite entries, or a balancing that fails.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    D = np.asarray(D, dtype=float)
    n = A.shape[0]
    if n == 0:
        return A, B, C, D, np.ones(0)
    m, p = B.shape[1], C.shape[0]
    k = n + max(m, p)
    M = np.zeros((k, k))
    M[:n, :n] = A
    M[:n, n : n + m] = B
    M[n : n + p, :n] = C
    if not np.all(np.isfinite(M)):
        raise ValueError("state-space matrices contain non-finite entries")
    # LAPACK's balancing casts an internal int of rows it leaves alone; scipy warns about
    # that cast for some (zero-row) matrices although the scaling it returns is valid
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "invalid value encountered in cast", RuntimeWarning)
        _, (scale, _perm) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
    if not np.all(np.isfinite(scale) & (scale > 0)):
        raise ValueError("balancing failed: non-finite or non-positive diagonal scaling")
    t = scale[:n]
    # one common input/output factor keeps every channel's gain exact
    tio = float(np.exp(np.mean(np.log(scale[n:])))) if k > n else 1.0
    tio = 2.0 ** np.round(np.log2(tio))
    Ab = A * (1.0 / t)[:, None] * t[None, :]
    Bb = B * (1.0 / t)[:, None] * tio
    Cb = C * t[None, :] / tio
    return Ab, Bb, Cb, D.copy(), t


def natural_frequencies(eigs, dt: float):
    """Natural frequencies and damping of poles/zeros in normalized units.

    Parameters
    ----------
    eigs : array_like of complex
        Continuous: normalized s-plane roots.  Discrete: z-plane roots.
    dt : float
        0 for continuous, else discrete (roots mapped by the principal ``log z``, i.e. in
        units of θ = ω h).

    Returns
    -------
    wn, zeta : ndarray
        Magnitudes and damping ratios of the roots that are neither at the origin
        (continuous) / at z = 1 or z = 0 (discrete), nor non-finite.
    """
    e = np.asarray(eigs, dtype=complex).ravel()
    e = e[np.isfinite(e)]
    if dt > 0:
        e = e[np.abs(e) > 1e-300]
        e = np.log(e)
    mag = np.abs(e)
    keep = mag > 1e-12
    mag = mag[keep]
    zeta = np.where(mag > 0, -e[keep].real / np.where(mag > 0, mag, 1.0), 1.0)
    return mag, zeta


def integrators(ev: "NormalizedSISO", x_low: float | None = None) -> int:
    """Net number of poles at s = 0 (z = 1) of a channel, read off its low-frequency slope.

    Parameters
    ----------
    ev : NormalizedSISO
        The channel.
    x_low : float, optional
        A normalized frequency the slope is read below (default: its slowest root).

    Returns
    -------
    int
        Poles minus zeros at s = 0 (z = 1).

    Raises
    ------
    ValueError
        No finite low-frequency asymptote, or a slope that is not a whole number.
    """
    # normalized roots: x = ω/scale (continuous) or θ = ω h (discrete), as eval_x takes
    mag, _ = natural_frequencies(np.concatenate([ev.poles(), ev.zeros()]), ev.dt)
    lowest = float(mag.min()) if mag.size else 1.0
    x = (lowest if x_low is None else min(lowest, float(x_low))) * 1e-4
    v = np.abs(ev.eval_x(np.array([x, x / 10.0])))
    if not np.all(np.isfinite(v)) or np.any(v == 0):
        raise ValueError("the channel has no finite low-frequency asymptote")
    slope = math.log10(v[1] / v[0])
    k = round(slope)
    if abs(slope - k) > 0.05:  # pragma: no cover - a root far below every other one
        raise ValueError("the channel's low-frequency slope is not a whole number of "
                         "integrators")
    return k


def pole_scale(eigs) -> float:
    """Geometric mean magnitude of the non-zero, finite roots (1.0 if there are none).

    Parameters
    ----------
    eigs : array_like of complex
        Roots; those below ``1e-9`` times the largest magnitude count as zero.

    Returns
    -------
    float
    """
    e = np.asarray(eigs, dtype=complex).ravel()
    e = e[np.isfinite(e)]
    mag = np.abs(e)
    if mag.size == 0:
        return 1.0
    big = mag.max()
    mag = mag[mag > 1e-9 * big] if big > 0 else mag[:0]
    if mag.size == 0:
        return 1.0
    return float(np.exp(np.mean(np.log(mag))))


class NormalizedSISO:
    """A SISO realization normalized in frequency and balanced, for evaluation.

    Parameters
    ----------
    A, B, C, D : array_like
        Physical realization (SISO: ``B (n, 1)``, ``C (1, n)``, ``D (1, 1)``).
    dt : float
        0 for continuous time, else the sample time (s).
    scale : float
        Frequency scale ``ws`` (rad/s) for continuous time; ignored for discrete time where
        the normalized frequency is ``θ = ω dt``.

    Notes
    -----
    ``x`` always denotes normalized frequency: ``x = ω / ws`` (continuous) or ``x = ω dt``
    (discrete).  :meth:`to_rad_s` and :meth:`to_x` convert.
    """

    def __init__(self, A, B, C, D, dt: float, scale: float):
        A = np.asarray(A, dtype=float)
        B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
        C = np.asarray(C, dtype=float).reshape(-1, A.shape[0])
        D = np.asarray(D, dtype=float).reshape(C.shape[0], B.shape[1])
        if B.shape[1] != 1 or C.shape[0] != 1:
            raise ValueError("NormalizedSISO needs a single-input single-output realization")
        self.dt = float(dt)
        self.scale = float(scale) if self.dt == 0 else 1.0 / self.dt
        if self.dt == 0:
            A = A / self.scale
            B = B / self.scale
        self.A, self.B, self.C, self.D, _ = balance(A, B, C, D)
        self.n = self.A.shape[0]
        self.d = float(self.D[0, 0])

    # --- unit conversion -------------------------------------------------------------
    def to_rad_s(self, x):
        """Normalized frequency -> rad/s.

        Parameters
        ----------
        x : array_like
            Normalized frequencies.

        Returns
        -------
        ndarray
        """
        return np.asarray(x, dtype=float) * self.scale

    def to_x(self, w):
        """rad/s -> normalized frequency.

        Parameters
        ----------
        w : array_like
            Frequencies in rad/s.

        Returns
        -------
        ndarray
        """
        return np.asarray(w, dtype=float) / self.scale

    # --- evaluation ------------------------------------------------------------------
    def point(self, x):
        """Complex variable (``jx`` or ``exp(jx)``) at normalized frequency ``x``.

        Parameters
        ----------
        x : array_like
            Normalized frequencies.

        Returns
        -------
        ndarray of complex
        """
        x = np.asarray(x, dtype=float)
        return np.exp(1j * x) if self.dt > 0 else 1j * x

    def eval_x(self, x):
        """Response at normalized frequencies ``x``.

        Parameters
        ----------
        x : array_like
            Normalized frequencies.

        Returns
        -------
        ndarray of complex
        """
        x = np.atleast_1d(np.asarray(x, dtype=float))
        return self.eval_point(self.point(x))

    def eval_point(self, s):
        """Response at complex points ``s`` of the normalized variable.

        Parameters
        ----------
        s : array_like of complex
            Points of the normalized variable (``jx`` or ``exp(jx)``).

        Returns
        -------
        ndarray of complex
            The response; ``inf`` where ``sI - A`` is exactly singular in floating point
            (a pole hit exactly).
        """
        s = np.atleast_1d(np.asarray(s, dtype=complex)).ravel()
        if self.n == 0:
            return np.full(s.shape, self.d, dtype=complex)
        # the root and peak searches evaluate one point at a time, thousands of times per
        # margins: the fixed operands are built once (the same operations on the same values,
        # so the same result to the bit)
        fixed = self.__dict__.get("_fixed")
        if fixed is None:
            fixed = self._fixed = (np.eye(self.n)[None], self.A[None],
                                   self.B.astype(complex)[None], self.C[None])
        eye, A, Bc, C = fixed
        # a nearly singular sI - A overflows to inf/nan: returned as such (the callers decide
        # "not evaluable reliably" from it), not announced as a RuntimeWarning on stderr
        with np.errstate(over="ignore", invalid="ignore"):
            if s.size == 1:
                try:
                    X = np.linalg.solve(s[:, None, None] * eye - A, Bc)
                    return (C @ X)[:, 0, 0] + self.d
                except np.linalg.LinAlgError:
                    return np.array([complex(np.inf, 0.0)])
            out = np.empty(s.size, dtype=complex)
            # bounded memory: one chunk of (points, n, n) complex matrices at a time
            chunk = max(1, int(SOLVE_CHUNK_BYTES // (16 * self.n * self.n)))
            Bc = Bc[0]
            for i in range(0, s.size, chunk):
                ss = s[i : i + chunk]
                M = ss[:, None, None] * eye - A
                try:
                    X = np.linalg.solve(M, np.broadcast_to(Bc, (ss.size, self.n, 1)))
                    out[i : i + ss.size] = (C @ X)[:, 0, 0] + self.d
                except np.linalg.LinAlgError:
                    for j, Mj in enumerate(M):  # find the exactly singular points
                        try:
                            out[i + j] = (self.C @ np.linalg.solve(Mj, Bc))[0, 0] + self.d
                        except np.linalg.LinAlgError:
                            out[i + j] = complex(np.inf, 0.0)
        return out

    def transposed(self) -> NormalizedSISO:
        """The dual realization ``(Aᵀ, Cᵀ, Bᵀ, D)``: same response, different rounding.

        Returns
        -------
        NormalizedSISO
            Evaluator in the same normalized units (not re-balanced).
        """
        dual = object.__new__(NormalizedSISO)
        dual.dt, dual.scale, dual.n, dual.d = self.dt, self.scale, self.n, self.d
        dual.A, dual.B, dual.C, dual.D = self.A.T.copy(), self.C.T.copy(), self.B.T.copy(), \
            self.D.copy()
        return dual

    def __call__(self, w):
        """Response at physical frequencies ``w`` (rad/s)."""
        return self.eval_x(self.to_x(w))

    def poles(self):
        """Poles in normalized units (continuous: ``λ / ws``; discrete: z).

        Returns
        -------
        ndarray of complex
        """
        if self.n == 0:
            return np.zeros(0, dtype=complex)
        return np.linalg.eigvals(self.A)

    def zeros(self):
        """Finite transmission zeros in normalized units (generalized eigenvalues).

        Returns
        -------
        ndarray of complex
            Zeros of magnitude below ``1e8`` (farther ones are numerically infinite).
        """
        n = self.n
        if n == 0:
            return np.zeros(0, dtype=complex)
        P = np.block([[self.A, self.B], [self.C, self.D]])
        Q = np.zeros_like(P)
        Q[:n, :n] = np.eye(n)
        alpha, beta = scipy.linalg.eig(P, Q, right=False, homogeneous_eigvals=True)
        alpha = np.asarray(alpha).ravel()
        beta = np.asarray(beta).ravel()
        finite = np.abs(beta) > 1e-9 * np.maximum(np.abs(alpha), 1e-300)
        z = alpha[finite] / beta[finite]
        # generalized eigenvalues far out are numerically infinite zeros
        return z[np.abs(z) < 1e8]

    def dc(self):
        """Value at ω = 0 if finite (no pole at s = 0 / z = 1), else None.

        Returns
        -------
        complex or None
        """
        at = 1.0 if self.dt > 0 else 0.0
        p = self.poles()
        if p.size and np.min(np.abs(p - at)) < 1e-10:
            return None
        return complex(self.eval_point(np.array([at]))[0])


def tf_to_ss_scaled(num, den, dt: float = 0.0, scale: float | None = None):
    """Realize a SISO transfer function without forming badly scaled companion matrices.

    For continuous time the polynomial variable is first normalized, ``s = ws σ``, with ``ws``
    the geometric mean magnitude of the non-zero roots of numerator and denominator (or
    ``scale``); the observable canonical form is built in σ and mapped back
    (``A = ws A_σ``, ``B = ws B_σ``), then balanced.

    Parameters
    ----------
    num, den : array_like
        Coefficients, highest power first.
    dt : float, optional
        0 (continuous) or the sample time.
    scale : float, optional
        Frequency scale for the normalization (continuous only).

    Returns
    -------
    tuple
        ``(A, B, C, D, dt)``.
    """
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if den.size == 0:
        raise ValueError("transfer function denominator is zero")
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise ValueError("transfer function coefficients must be finite")
    if num.size == 0:
        num = np.zeros(1)
    if num.size > den.size:
        raise ValueError(
            f"transfer function must be proper: numerator degree {num.size - 1} > "
            f"denominator degree {den.size - 1}"
        )
    n = den.size - 1
    if n > MAX_STATES:
        raise ValueError(f"transfer function denominator degree must be in [0, {MAX_STATES}] "
                         f"(the most states analysis supports), got {n}")
    ws = 1.0
    if dt == 0 and n > 0:
        if scale is None:
            roots = np.concatenate([np.roots(den), np.roots(num) if num.size > 1 else []])
            ws = pole_scale(roots)
        else:
            ws = float(scale)
    # coefficient of s^i times ws^i (so the polynomial is in σ), then monic denominator
    pw_den = ws ** np.arange(n, -1, -1, dtype=float)
    d = den * pw_den
    nm = np.zeros(n + 1)
    nm[n + 1 - num.size :] = num
    nm = nm * pw_den
    lead = d[0]
    d = d / lead
    nm = nm / lead
    D = np.array([[nm[0]]])
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), D, float(dt)
    r = nm[1:] - nm[0] * d[1:]  # strictly proper remainder
    # observable canonical form: x' = A x + B u, y = x_1
    A = np.zeros((n, n))
    A[:, 0] = -d[1:]
    A[: n - 1, 1:] = np.eye(n - 1)
    B = r.reshape(n, 1)
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    A = A * ws
    B = B * ws
    A, B, C, D, _ = balance(A, B, C, D)
    return A, B, C, D, float(dt)


def zoh(A, B, C, D, h: float):
    """Zero-order-hold discretization at sample time ``h`` (exact, via a matrix exponential).

    The realization is balanced first; ``expm([[A h, B h], [0, 0]])`` gives ``Φ`` and ``Γ``.

    Parameters
    ----------
    A, B, C, D : array_like
        Continuous realization.
    h : float
        Sample time (s).

    Returns
    -------
    tuple
        ``(Φ, Γ, C, D)`` of the discrete realization.
    """
    A, B, C, D, _ = balance(A, B, C, D)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * h
    M[:n, n:] = B * h
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:], C.copy(), D.copy()
