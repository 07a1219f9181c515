"""Controller parameter containers taken by the closed-loop kernels (plain numbers and arrays).

``sim`` never imports ``adrc_design``: a design is handed down as numbers. Three controllers:

* :class:`DiscreteLADRC` - the discrete linear ADRC of any order ``n`` in the current-estimator
  form of Miklosovic, Radke & Gao (2006) (the discrete update order of the documentation's
  conventions page): at sample ``k`` with the prediction ``q = Phi z(k-1) + Gamma u_a(k-1)``::

      z(k) = q + L_c (y_m(k) - H q)
      u(k) = (k_1 (r(k) - z_1(k)) - k_2 z_2(k) - ... - k_n z_n(k) - z_{n+1}(k)) / b0

  (``z_1`` replaced by ``y_m(k)`` in the P term for ``p_on='measured'``), where ``u_a`` is the
  APPLIED (saturated) control: feeding the observer the applied input is the LADRC's anti-windup.
  With a :class:`ReferenceFeedforward` the law becomes
  ``u(k) = (k_1 (r(k) - z_1) + sum_{i>=2} (c_{i-1} r^(i-1)(k) - k_i z_i) + c_n r^(n)(k) - z_{n+1}) / b0``
  (``c = [k_1, ..., k_n, 1]``: the ideal r -> y map becomes 1), the derivatives taken from
  the scenario's analytic reference, a previewed trajectory or a tracking differentiator.
* :class:`PIDController` - PI feedback with no hysteresis model (optional derivative on the
  measurement, filtered, because the quasilinear plant has an undamped primary resonance that a
  pure PI cannot stabilize; see its docstring). Conditional-integration anti-windup.
* :class:`InverseFeedforwardPID` - the model-based paradigm the paper argues against: a
  feedforward computed by inverting the NOMINAL actuator model (linear dynamics and the nominal
  Preisach operator, ``(I + P)^{-1}``) along a smooth reference trajectory, plus the same PID
  acting on the trajectory error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["DiscreteLADRC", "ReferenceFeedforward", "FEEDFORWARD_SOURCES", "PIDController",
           "InverseFeedforwardPID"]

#: sources of the reference derivatives of the LADRC feedforward
FEEDFORWARD_SOURCES = ("exact", "preview", "td")


def _real(name: str, value: Any, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonneg and value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return value


def _array(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class DiscreteLADRC:
    """Discrete LADRC of order ``n`` (current estimator, observer fed the applied input).

    Parameters
    ----------
    Phi : array_like, shape (n+1, n+1)
        Discrete extended-plant transition matrix (exact ZOH; Miklosovic, Radke & Gao 2006).
    Gamma : array_like, shape (n+1,)
        Input vector (includes ``b0``).
    H : array_like, shape (n+1,)
        Output row (``[1, 0, ..., 0]``).
    L_c : array_like, shape (n+1,)
        Current-estimator gain.
    k : array_like, shape (n,)
        Controller gains on ``z_1..z_n`` (``[Kp, Kd]`` for ``n = 2``).
    b0 : float
        High-frequency gain estimate, finite and != 0.
    h : float
        Sample time (s) the matrices were built for, > 0. The simulation checks it equals the
        scenario's.
    p_on : {'estimate', 'measured'}
        P term on ``z_1`` (default) or on the measured output.
    feedforward : ReferenceFeedforward or None
        Source of the reference derivatives of the feedforward law (None: no feedforward).
    c_ff : array_like, shape (n+1,), optional
        Coefficients of ``r, r', ..., r^(n)`` in ``b0 u`` (default ``[k_1, ..., k_n, 1]``, the
        law that makes the ideal r -> y map 1).

    Notes
    -----
    Build it from an ``adrc_design.LADRCDesign`` with :meth:`from_design` (duck-typed: ``sim`` does
    not import ``adrc_design``) or from your own numbers.
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    H: np.ndarray
    L_c: np.ndarray
    k: np.ndarray
    b0: float
    h: float
    p_on: str = "estimate"
    feedforward: ReferenceFeedforward | None = None
    c_ff: np.ndarray | None = None

    def __post_init__(self) -> None:
        k = np.array(self.k, dtype=float).ravel()
        n = k.shape[0]
        if n < 1:
            raise ValueError("k must have at least one gain (order n >= 1)")
        m = n + 1
        object.__setattr__(self, "k", _array("k", k, (n,)))
        object.__setattr__(self, "Phi", _array("Phi", self.Phi, (m, m)))
        for name in ("Gamma", "H", "L_c"):
            object.__setattr__(self, name, _array(name, np.ravel(np.asarray(getattr(self, name), dtype=float)), (m,)))
        b0 = _real("b0", self.b0)
        if b0 == 0:
            raise ValueError("b0 must be != 0")
        object.__setattr__(self, "b0", b0)
        object.__setattr__(self, "h", _real("h", self.h, positive=True))
        if self.p_on not in ("estimate", "measured"):
            raise ValueError(f"p_on must be 'estimate' or 'measured', got {self.p_on!r}")
        if self.feedforward is not None:
            if not isinstance(self.feedforward, ReferenceFeedforward):
                raise TypeError("feedforward must be a ReferenceFeedforward or None, got "
                                f"{type(self.feedforward).__name__}")
            if self.feedforward.order != n:
                raise ValueError(f"feedforward is of order {self.feedforward.order}, the controller of order {n}")
        c = np.r_[k, 1.0] if self.c_ff is None else self.c_ff
        object.__setattr__(self, "c_ff", _array("c_ff", np.ravel(np.asarray(c, dtype=float)), (m,)))

    @property
    def order(self) -> int:
        """Plant order ``n``."""
        return int(self.k.shape[0])

    @classmethod
    def from_design(cls, design: Any, feedforward: str | None = None, *,
                    lookahead: int | None = None, td_bandwidth: float | None = None) -> "DiscreteLADRC":
        """From any object with the ``adrc_design.LADRCDesign`` interface (needs ``design.h``).

        Reads ``discrete_matrices()`` (Phi, Gamma, H), ``beta_current``, ``k``, ``b0``, ``h``
        and ``p_on``; with feedforward also ``feedforward_gains`` and ``preview_stencil()`` or
        ``tracking_differentiator()``.

        Parameters
        ----------
        design : adrc_design.LADRCDesign or compatible
            A discrete design (``design.h`` set); ``p_on`` defaults to ``"estimate"`` when the
            object has no such attribute.
        feedforward : {None, 'none', 'exact', 'preview', 'td'}
            Source of the reference derivatives (see :class:`ReferenceFeedforward`); None or
            ``'none'``: no feedforward.
        lookahead : int, optional
            ``'preview'``: samples of preview (default: the design's, ``ceil(n / 2)``).
        td_bandwidth : float, optional
            ``'td'``: bandwidth of the tracking differentiator in rad/s (required).

        Returns
        -------
        DiscreteLADRC

        Raises
        ------
        ValueError
            ``design.h`` is missing or None, an unknown ``feedforward``, ``'td'`` without
            ``td_bandwidth``, or the numbers fail the checks of the class.
        """
        if getattr(design, "h", None) is None:
            raise ValueError("design must be discrete (h set) to build a DiscreteLADRC")
        mats = design.discrete_matrices()
        ff = None
        c_ff = None
        if feedforward not in (None, "none"):
            if feedforward not in FEEDFORWARD_SOURCES:
                raise ValueError(f"feedforward must be None, 'none' or one of {FEEDFORWARD_SOURCES}, "
                                 f"got {feedforward!r}")
            n = int(design.order)
            c_ff = design.feedforward_gains
            if feedforward == "exact":
                ff = ReferenceFeedforward("exact", n)
            elif feedforward == "preview":
                ff = ReferenceFeedforward("preview", n, stencil=design.preview_stencil(lookahead))
            else:
                if td_bandwidth is None:
                    raise ValueError("feedforward='td' needs td_bandwidth (rad/s, finite and > 0)")
                td = design.tracking_differentiator(td_bandwidth)
                ff = ReferenceFeedforward("td", n, td_Phi=td.Phi, td_G_prev=td.G_prev,
                                          td_G_curr=td.G_curr, td_bandwidth=td.bandwidth)
        return cls(Phi=mats.Phi, Gamma=mats.Gamma, H=mats.H, L_c=design.beta_current, k=design.k,
                   b0=design.b0, h=design.h, p_on=getattr(design, "p_on", "estimate"),
                   feedforward=ff, c_ff=c_ff)

    def closed_loop_on_model_eigenvalues(self) -> np.ndarray:
        """Eigenvalues of this controller in closed loop with its own discrete model.

        The loop ``X = [x(k), z(k-1), u(k-1)]`` with the true extended plant equal to
        ``(Phi, Gamma, H)`` and zero total disturbance. A correct implementation gives the
        controller poles ``(z - exp(-wc h))`` (approx., for the ZOH model) and the observer poles
        ``exp(-wo h)``: the check of an implementation against its design.

        Returns
        -------
        numpy.ndarray
            The ``2 (n+1) + 1`` complex eigenvalues of the loop on ``[x(k), z(k-1), u(k-1)]``.
        """
        m = self.Phi.shape[0]
        n = m - 1
        Kz = np.zeros(m)
        Kz[0] = self.k[0]
        Kz[1:n] = self.k[1:]
        Kz[n] = 1.0
        Kz = Kz / self.b0
        I = np.eye(m)
        ILH = I - np.outer(self.L_c, self.H)
        nX = 2 * m + 1
        # z(k) = ILH (Phi zp + Gamma up) + L_c H x(k);  u(k) = -Kz z(k)  (r = 0)
        Z = np.zeros((m, nX))
        Z[:, :m] = np.outer(self.L_c, self.H)
        Z[:, m:2 * m] = ILH @ self.Phi
        Z[:, 2 * m] = ILH @ self.Gamma
        if self.p_on == "measured":
            # P term on the measured output y(k) = H x(k) instead of z_1(k)
            Kz[0] = 0.0
            U = -(Kz @ Z)
            U[:m] -= (self.k[0] / self.b0) * self.H
        else:
            U = -(Kz @ Z)
        T = np.zeros((nX, nX))
        # the extended plant state x(k+1) = Phi x(k) + Gamma u(k) (no disturbance)
        T[:m, :m] = self.Phi
        T[:m, :] += np.outer(self.Gamma, U)
        T[m:2 * m, :] = Z
        T[2 * m, :] = U
        return np.linalg.eigvals(T)


@dataclass(frozen=True, eq=False)
class ReferenceFeedforward:
    """Where the LADRC's reference feedforward takes ``r', ..., r^(n)`` from (numbers only).

    Parameters
    ----------
    source : {'exact', 'preview', 'td'}
        ``'exact'``: the analytic derivatives of the scenario's gap-free reference at the
        sample instants (:meth:`sim.scenario.Scenario.reference_derivatives`).
        ``'preview'``: central differences of the gap-free trajectory sampled at ``h``, known
        ``lookahead`` samples in advance (not causal: a trajectory planned ahead).
        ``'td'``: a causal tracking differentiator of order n+1 run on the reference the
        controller sees (noise and one-sample gaps included),
        ``x(k) = td_Phi x(k-1) + td_G_prev r_c(k-1) + td_G_curr r_c(k)``, ``x = [r_f, r_f',
        ..., r_f^(n)]``.
    order : int
        ``n`` (derivatives up to ``r^(n)``), >= 1.
    stencil : array_like, shape (n, 2p+1), optional
        ``'preview'``: weights of ``r((k+m) h)``, ``m = -p..p``, for derivative ``j`` in row
        ``j - 1`` (already divided by ``h^j``).
    td_Phi, td_G_prev, td_G_curr : array_like, optional
        ``'td'``: the sampled differentiator, shapes (n+1, n+1), (n+1,), (n+1,).
    td_bandwidth : float, optional
        ``'td'``: its bandwidth in rad/s (for the ideal loop and the reports), > 0.

    Notes
    -----
    ``adrc_design.LADRCDesign`` supplies the numbers: ``preview_stencil(lookahead)`` and
    ``tracking_differentiator(bandwidth)`` (see :meth:`DiscreteLADRC.from_design`).
    """

    source: str
    order: int
    stencil: np.ndarray | None = None
    td_Phi: np.ndarray | None = None
    td_G_prev: np.ndarray | None = None
    td_G_curr: np.ndarray | None = None
    td_bandwidth: float | None = None

    def __post_init__(self) -> None:
        if self.source not in FEEDFORWARD_SOURCES:
            raise ValueError(f"source must be one of {FEEDFORWARD_SOURCES}, got {self.source!r}")
        if isinstance(self.order, bool) or not isinstance(self.order, (int, np.integer)) or self.order < 1:
            raise ValueError(f"order must be an integer >= 1, got {self.order!r}")
        n = int(self.order)
        object.__setattr__(self, "order", n)
        if self.source == "preview":
            if self.stencil is None:
                raise ValueError("source='preview' needs stencil, shape (n, 2p+1)")
            st = np.array(self.stencil, dtype=float)
            if st.ndim != 2 or st.shape[0] != n or st.shape[1] % 2 != 1 or st.shape[1] < 3:
                raise ValueError(f"stencil must have shape ({n}, 2p+1) with p >= 1, got {st.shape}")
            object.__setattr__(self, "stencil", _array("stencil", st, st.shape))
        if self.source == "td":
            if self.td_Phi is None or self.td_G_prev is None or self.td_G_curr is None:
                raise ValueError("source='td' needs td_Phi, td_G_prev and td_G_curr")
            m = n + 1
            object.__setattr__(self, "td_Phi", _array("td_Phi", self.td_Phi, (m, m)))
            for name in ("td_G_prev", "td_G_curr"):
                object.__setattr__(self, name, _array(name, np.ravel(getattr(self, name)), (m,)))
            if self.td_bandwidth is None:
                raise ValueError("source='td' needs td_bandwidth (rad/s, > 0)")
            object.__setattr__(self, "td_bandwidth", _real("td_bandwidth", self.td_bandwidth, positive=True))

    @property
    def lookahead(self) -> int:
        """Preview samples ``p`` (0 unless ``source='preview'``)."""
        return 0 if self.stencil is None else (self.stencil.shape[1] - 1) // 2

    def describe(self) -> str:
        """One line naming the source and its parameters."""
        if self.source == "exact":
            return "exact: analytic derivatives of the gap-free reference"
        if self.source == "preview":
            return (f"preview: central differences of the sampled trajectory, lookahead "
                    f"{self.lookahead} sample(s)")
        return f"td: tracking differentiator of order {self.order + 1}, bandwidth {self.td_bandwidth:.4g} rad/s"

    def derivative_table(self, scenario: Any) -> np.ndarray:
        """``r^(j)(k h)`` for j = 1..n at every sample, shape (n_steps, n) ('exact', 'preview').

        Parameters
        ----------
        scenario : sim.scenario.Scenario
            The scenario whose reference is differentiated (gap-free: a one-sample gap is a
            glitch of the sampled reference, not of the trajectory).

        Returns
        -------
        ndarray
            Shape ``(scenario.n_steps, n)``.

        Raises
        ------
        ValueError
            For ``source='td'`` (computed inside the loop, from the noisy reference).
        TypeError
            ``'exact'`` with a reference that has no analytic derivatives.
        """
        n = self.order
        if self.source == "exact":
            return np.ascontiguousarray(scenario.reference_derivatives(n)[1:].T)
        if self.source == "preview":
            p = self.lookahead
            T = scenario.n_steps
            # the trajectory from p samples before the start to p samples after the end
            samples = scenario.reference_continuous(np.arange(-p, T + p) * scenario.h)
            out = np.empty((T, n))
            for j in range(n):
                # correlation with the stencil: sum_m w[m] r(k + m)
                out[:, j] = np.correlate(samples, self.stencil[j], mode="valid")
            return out
        raise ValueError("source='td' has no precomputed table: it runs inside the loop")


@dataclass(frozen=True)
class PIDController:
    """Discrete PI(D) feedback with conditional-integration anti-windup.

    ``u(k) = kp e(k) + I(k) + D(k)``;  ``I(k+1) = I(k) + ki h e(k)`` except while the applied
    control is saturated and ``e`` pushes further into saturation (then ``I`` is held);
    ``D(k) = a D(k-1) + kd (1 - a) (d(k) - d(k-1)) / h`` with ``a = tf / (tf + h)``
    (backward-Euler derivative through a first-order filter of time constant ``tf``;
    ``D(0) = 0``).

    Without a prefilter ``e = r_c - y_m`` and the derivative acts on ``d = -y_m`` only (no kick
    from reference steps or gaps). With ``prefilter_bandwidth = wf`` the reference first passes
    ``wf^2 / (s + wf)^2`` (exact ZOH) to a smooth trajectory ``r_d``, ``e = r_d - y_m`` and the
    derivative acts on ``d = e`` (a 2-DOF PID aiming at the same ideal closed loop as the LADRC
    when ``wf = wc``).

    Parameters
    ----------
    kp : float
        Proportional gain (control units per reference unit), >= 0.
    ki : float
        Integral gain (1/s), >= 0.
    h : float
        Sample time (s), > 0; must equal the scenario's.
    kd : float, default 0
        Derivative gain (s), >= 0. 0 gives a PI.
    tf : float, default 0
        Derivative-filter time constant (s), >= 0.
    prefilter_bandwidth : float or None
        ``wf`` (rad/s, > 0) of the reference prefilter, or None (default).

    Notes
    -----
    The small-signal actuator has an undamped primary resonance (no viscous damping in the
    quasilinear model). On ``b / (s^2 + wn^2)`` a PI gives the characteristic polynomial
    ``s^3 + (wn^2 + b kp) s + b ki`` whose ``s^2`` coefficient is zero: no PI is asymptotically
    stable on the linear plant (with the elastic harmonic only its tiny damping enters). Hence
    the derivative option; the tuning rule for the baseline is chosen by the caller.
    """

    kp: float
    ki: float
    h: float
    kd: float = 0.0
    tf: float = 0.0
    prefilter_bandwidth: float | None = None

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "tf"):
            object.__setattr__(self, name, _real(name, getattr(self, name), nonneg=True))
        object.__setattr__(self, "h", _real("h", self.h, positive=True))
        if self.prefilter_bandwidth is not None:
            object.__setattr__(self, "prefilter_bandwidth",
                               _real("prefilter_bandwidth", self.prefilter_bandwidth, positive=True))


@dataclass(frozen=True, eq=False)
class InverseFeedforwardPID:
    """Nominal-model inversion feedforward plus :class:`PIDController` (model-based baseline).

    The reference ``r`` (as the controller sees it, noise included) drives a reference model
    ``wf^2 / (s + wf)^2`` (exact ZOH), giving a smooth trajectory ``r_d`` with ``r_d'``. Over each
    sample the feedforward is the exact inverse of the nominal quasilinear model
    ``x'' = b F - wn^2 v``, ``x = (I + P_nom)[v]`` along ``r_d``::

        u_ff(k) = (a_d(k) + wn^2 v_d(k)) / b_nom,   v_d(k) = (I + P_nom)^{-1}[r_d(k + 1/2)]

    with ``a_d(k) = (r_d'((k+1)h) - r_d'(kh)) / h`` the mean trajectory acceleration over the
    sample and ``r_d(k + 1/2)`` the mean of the trajectory at both ends (``P_nom`` advanced
    sample by sample on its own memory state, started demagnetized like the plant), and
    ``u_ff = G_e^-1[F_ff]`` inverts the nominal elastic harmonic (biproper and stable: its poles
    are the harmonic's lightly damped zeros; exact ZOH) unless ``harmonic`` is None. The
    reference model is driven by the sample's midpoint value extrapolated from the last two
    reference samples, so that ``r_d`` follows the continuous model driven by the interpolated
    reference (the timing of the ideal loop of :mod:`sim.metrics`). The PID acts on
    ``e = r_d - y_m`` (its own ``prefilter_bandwidth`` is ignored: this class's is used), with
    the derivative on the error.

    Parameters
    ----------
    pid : PIDController
    b_nom : float
        Nominal input gain ``K/m``. > 0.
    wn_nom : float
        Nominal primary resonance in rad/s. > 0.
    prefilter_bandwidth : float
        ``wf`` in rad/s (the LADRC's ``wc`` makes ``r_d`` its ideal closed loop). > 0.
    hysteresis : optional
        The NOMINAL hysteresis model the feedforward inverts (a :mod:`sim.hysteresis`
        operator, the same kind the simulation takes). ``None`` inverts the linear dynamics
        only.
    harmonic : tuple (wz, zz, wp, zp) or None
        Nominal elastic harmonic to invert; None (default): not inverted.
    """

    pid: PIDController
    b_nom: float
    wn_nom: float
    prefilter_bandwidth: float
    hysteresis: Any = None
    harmonic: tuple | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.pid, PIDController):
            raise TypeError("pid must be a PIDController")
        for name in ("b_nom", "wn_nom", "prefilter_bandwidth"):
            object.__setattr__(self, name, _real(name, getattr(self, name), positive=True))
        if self.harmonic is not None:
            try:
                wz, zz, wp, zp = self.harmonic
            except (TypeError, ValueError):
                raise TypeError("harmonic must be None or a tuple (wz, zz, wp, zp)") from None
            vals = tuple(_real(f"harmonic[{i}]", v, positive=True) for i, v in enumerate((wz, zz, wp, zp)))
            object.__setattr__(self, "harmonic", vals)

    @property
    def h(self) -> float:
        """Sample time (that of the PID)."""
        return self.pid.h
