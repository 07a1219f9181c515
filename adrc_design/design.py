"""Numeric LADRC designs: gains, matrices and python-control systems from the symbolic core.

Every number handed out here is produced by a function that :mod:`adrc_design.symbolic`
lambdified from its sympy derivation; this module only validates input, calls those
functions and wraps the results (arrays are read-only, systems are python-control objects).
``sympy`` and ``control`` are imported lazily (``control`` imports matplotlib).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import InvalidParameterError
from .limits import check_design_numbers
from . import _validation
from ._validation import (
    check_choice,
    check_int,
    check_nonzero,
    check_optional_positive,
    check_positive,
)

if TYPE_CHECKING:  # pragma: no cover
    import control

    from .runtime import LADRCController

__all__ = [
    "P_ON_VARIANTS",
    "CONTROLLER_TUNINGS",
    "FEEDFORWARD_SOURCES",
    "TD_BANDWIDTH_RATIO",
    "WC_RULE_RATIO",
    "LADRCDesign",
    "TrackingDifferentiator",
    "ReferenceMaps",
    "reference_maps",
    "ESOMatrices",
    "DiscreteESOMatrices",
    "ControllerMatrices",
    "Polynomials",
    "ConditioningWarning",
    "TwoDOF",
    "FilteredPID",
]

#: allowed values of :attr:`LADRCDesign.p_on`: the P term on the estimate ``z1`` or on the
#: measured ``y``
P_ON_VARIANTS = _validation.P_ON_VARIANTS

#: the common bandwidth rule wc = wo / 3 used when ``wc`` is not given (the paper's second
#: heuristic rule, section IV.A; Gao 2003 recommends an observer 3 to 5 times faster than the
#: controller)
WC_RULE_RATIO = _validation.WC_RULE_RATIO

#: allowed values of :attr:`LADRCDesign.controller_tuning`: continuous gains (s + wc)^n, or
#: exact discrete gains with every pole of the sampled ideal loop at exp(-wc h)
CONTROLLER_TUNINGS = _validation.CONTROLLER_TUNINGS


#: sources of the reference derivatives of the feedforward (:func:`reference_maps`, the
#: simulation): none, exact (analytic), preview (central differences of a trajectory known in
#: advance), td (causal tracking differentiator of order n+1)
FEEDFORWARD_SOURCES = ("none", "exact", "preview", "td")
#: default bandwidth of the tracking differentiator, in units of wo (fast enough to follow the
#: reference's derivatives, slow enough to keep the ``|u|`` spike at a reference gap moderate)
TD_BANDWIDTH_RATIO = _validation.TD_BANDWIDTH_RATIO

#: the fields of a design, in the order of :meth:`LADRCDesign.to_dict`
_FIELDS = ("order", "b0", "wo", "wc", "h", "p_on", "controller_tuning")


def _sym():
    # symbolic's numeric functions: the common ones without sympy (kept sources), sympy imported
    # only for the others
    from . import _numeric

    return _numeric


def _ro(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True)
class ESOMatrices:
    """Extended plant ``x' = A x + B u``, ``y = C x`` (paper eqs. 7-8), state ``[y, ..., f]``.

    The total disturbance ``f`` is the last state, modelled as constant (``f' = 0``).

    Attributes
    ----------
    A : numpy.ndarray
        System matrix, shape (n+1, n+1): the chain of integrators ``y -> y' -> ... -> f``
        (ones on the superdiagonal); read-only.
    B : numpy.ndarray
        Input matrix, shape (n+1, 1): ``b0`` in row n (the equation of ``y^(n-1)``), zeros
        elsewhere; read-only.
    C : numpy.ndarray
        Output matrix, shape (1, n+1): ``[1, 0, ..., 0]`` (the measured ``y``); read-only.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray


@dataclass(frozen=True)
class ControllerMatrices:
    """State-space matrices of the controller ``(r, y) -> u``; read-only arrays.

    Iterating yields ``A, B, C, D`` so that ``A, B, C, D = design.controller_matrices()``.

    Attributes
    ----------
    A : numpy.ndarray
        State matrix, shape (n+1, n+1).
    B : numpy.ndarray
        Input matrix, shape (n+1, 2); column 0 multiplies ``r``, column 1 ``y``.
    C : numpy.ndarray
        Output matrix, shape (1, n+1).
    D : numpy.ndarray
        Direct feedthrough from ``(r, y)`` to ``u``, shape (1, 2).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __iter__(self):
        return iter((self.A, self.B, self.C, self.D))


@dataclass(frozen=True)
class Polynomials:
    """Numerator and denominator coefficients (highest power first) of a rational function.

    Iterating yields ``num, den``.

    Attributes
    ----------
    num : numpy.ndarray
        Numerator coefficients, highest power of ``s`` (or ``z``) first, shape (m+1,).
    den : numpy.ndarray
        Denominator coefficients, highest power first, shape (p+1,).
    """

    num: np.ndarray
    den: np.ndarray

    def __iter__(self):
        return iter((self.num, self.den))


class ConditioningWarning(UserWarning):
    """A transfer-function form of a design lost accuracy (use the state-space form)."""


@dataclass(frozen=True)
class DiscreteESOMatrices:
    """Exact ZOH model ``x(k+1) = Phi x(k) + Gamma u(k)``, ``y = H x`` of the extended plant.

    For n = 2: ``Phi = [[1, h, h^2/2], [0, 1, h], [0, 0, 1]]``,
    ``Gamma = [b0 h^2/2, b0 h, 0]^T``, ``H = [1, 0, 0]`` (Miklosovic, Radke & Gao 2006).

    Attributes
    ----------
    Phi : numpy.ndarray
        State transition matrix ``exp(A h)``, shape (n+1, n+1); read-only.
    Gamma : numpy.ndarray
        Input matrix of the zero-order hold, shape (n+1, 1); read-only.
    H : numpy.ndarray
        Output matrix ``[1, 0, ..., 0]``, shape (1, n+1); read-only.
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    H: np.ndarray


@dataclass(frozen=True)
class TwoDOF:
    """Two-degree-of-freedom form ``u = CF r - C y`` (Tian & Gao 2007).

    Attributes
    ----------
    C : control.TransferFunction
        Feedback controller ``y -> -u`` (continuous or discrete).
    CF : control.TransferFunction
        Reference path ``r -> u``; biproper. The prefilter ``F = CF / C`` is improper for
        ``p_on="estimate"`` and is given only as coefficients by :meth:`prefilter`.
    """

    C: Any
    CF: Any

    def prefilter(self) -> Polynomials:
        """Numerator and denominator coefficients (highest power first) of ``F = CF / C``."""
        num = np.asarray(self.CF.num[0][0], dtype=float)
        den = np.asarray(self.C.num[0][0], dtype=float)
        return Polynomials(num, den)


@dataclass(frozen=True)
class FilteredPID:
    """PI/PID-with-filter equivalent of a continuous LADRC feedback part (n = 1, 2).

    ``C(s) = (kp + ki/s + kd s + kdd s^2) / (1 + tf1 s + tf2 s^2)`` exactly. n = 1 with
    ``p_on="estimate"``: PI with first-order filter (``kd = kdd = tf2 = 0``); n = 2: PID with
    second-order filter (``kdd = 0``). ``p_on="measured"`` adds one derivative order.

    Attributes
    ----------
    kp : float
        Proportional gain, in control units per output unit.
    ki : float
        Integral gain, in control units per (output unit s).
    kd : float
        Derivative gain, in control units s per output unit (0 when absent).
    kdd : float
        Second-derivative gain, in control units s^2 per output unit (0 when absent).
    tf1 : float
        First-order coefficient of the filter denominator, in s.
    tf2 : float
        Second-order coefficient of the filter denominator, in s^2 (0 for a first-order
        filter).
    """

    kp: float
    ki: float
    kd: float
    kdd: float
    tf1: float
    tf2: float

    def tf(self):
        """The feedback controller ``C(s)`` as a python-control ``TransferFunction``."""
        import control

        num = np.trim_zeros([self.kdd, self.kd, self.kp, self.ki], "f")
        den = np.trim_zeros([self.tf2, self.tf1, 1.0], "f")
        return control.tf(num, np.polymul(den, [1.0, 0.0]))


@dataclass(frozen=True)
class TrackingDifferentiator:
    """Linear tracking differentiator of order n+1: ``x' = A x + B r``, ``x = [r_f, ..., r_f^(n)]``.

    Characteristic polynomial ``(s + bandwidth)^(n+1)``: ``r_f`` lags ``r`` by about
    ``(n + 1) / bandwidth`` and so do its derivatives (a causal source of the feedforward's
    ``r', ..., r^(n)``).

    Sampled form (discrete designs): the samples are joined by straight lines (first-order
    hold) and the differentiator integrated exactly over each sample, causally:
    ``x(k) = Phi x(k-1) + G_prev r(k-1) + G_curr r(k)``. A zero-order hold would feed the
    top state the staircase's sawtooth, whose sampled response is a bias of order
    ``bandwidth^n r' h`` on ``r^(n)`` (the size of ``r^(n)`` itself at the paper's scale).

    Attributes
    ----------
    bandwidth : float
        ``wd`` in rad/s.
    A : numpy.ndarray
        Shape (n+1, n+1); read-only.
    B : numpy.ndarray
        Shape (n+1,); read-only.
    Phi, G_prev, G_curr : numpy.ndarray or None
        The sampled form above at ``h`` (None when continuous); shapes (n+1, n+1), (n+1,),
        (n+1,).
    h : float or None
        Sample time of the sampled form.
    """

    bandwidth: float
    A: np.ndarray
    B: np.ndarray
    Phi: np.ndarray | None
    G_prev: np.ndarray | None
    G_curr: np.ndarray | None
    h: float | None

    def ss(self):
        """The differentiator as a python-control system (continuous, or discrete with ``h``).

        Returns
        -------
        control.StateSpace
            Input ``r``, outputs ``r_f, r_d1, ..., r_dn``. Discrete: state
            ``xi(k) = x(k) - G_curr r(k)``, ``xi(k+1) = Phi xi(k) + (Phi G_curr + G_prev) r(k)``,
            output ``x(k) = xi(k) + G_curr r(k)``.
        """
        import control

        N = self.A.shape[0]
        outs = ["r_f", *(f"r_d{j}" for j in range(1, N))]
        if self.Phi is None:
            return control.ss(np.array(self.A), np.array(self.B)[:, None], np.eye(N),
                              np.zeros((N, 1)), inputs=["r"], outputs=outs, name="td")
        Phi, gp, gc = (np.array(M) for M in (self.Phi, self.G_prev, self.G_curr))
        return control.ss(Phi, (Phi @ gc + gp)[:, None], np.eye(N), gc[:, None], self.h,
                          inputs=["r"], outputs=outs, name="td")


@dataclass(frozen=True)
class LADRCDesign:
    """A Linear ADRC design of plant order n (continuous, or discrete when ``h`` is set).

    Plant ``y^(n) = f + b u`` with ``b`` estimated by ``b0``; ESO bandwidth ``wo`` (all
    observer poles at ``-wo``, or at ``exp(-wo h)`` in the z-plane), controller bandwidth
    ``wc`` (ideal loop ``(s + wc)^n``). Formulas: Gao 2003; the paper, eqs. 7-15; discrete
    current estimator: Miklosovic, Radke & Gao 2006. All numbers come from
    :mod:`adrc_design.symbolic`.

    Parameters
    ----------
    order : int
        Plant order n >= 1.
    b0 : float
        High-frequency gain estimate, finite and nonzero.
    wo : float
        Observer bandwidth in rad/s, finite and > 0.
    wc : float or None
        Controller bandwidth in rad/s, finite and > 0; ``None`` (default) applies the rule
        ``wc = wo / WC_RULE_RATIO`` (``wo / 3``). The rule is applied once, at construction:
        :meth:`replace` with a new ``wo`` keeps the stored ``wc`` unless ``wc=None`` is passed.
    h : float or None
        Sample time in s (> 0) for the discrete design; ``None`` for continuous.
    p_on : {"estimate", "measured"}
        P term on the estimate ``z1`` (default) or on the measured ``y``.
    controller_tuning : {"continuous", "discrete"}
        ``"continuous"`` (default): the gains of the ideal loop ``(s + wc)^n``, also used by
        the sampled controller (whose poles then only approximate ``exp(-wc h)``).
        ``"discrete"`` (needs ``h``): the gains that put every pole of the sampled ideal loop
        (ZOH chain of n integrators under the current observer) exactly at
        ``exp(-wc h)``; n = 2: ``Kp = (1 - gamma)^2 / h^2``,
        ``Kd = (1 - gamma)(3 + gamma) / (2 h)``.

    Raises
    ------
    TypeError
        A field has the wrong type (``order`` must be an int, not a bool).
    InvalidParameterError
        A field is out of range, NaN or infinite (a ``ValueError``), or
        ``controller_tuning="discrete"`` without ``h``.

    Examples
    --------
    >>> from adrc_design import LADRCDesign
    >>> d = LADRCDesign(order=2, b0=1.78e10, wo=4e7 / 3, h=1e-8)
    >>> round(d.k_ratio, 12)
    3.0
    >>> [float(f"{v:.4g}") for v in d.beta]
    [40000000.0, 533300000000000.0, 2.37e+21]
    >>> LADRCDesign.from_dict(d.to_dict()) == d
    True
    """

    order: int = 2
    b0: float = None  # type: ignore[assignment]  # required: checked in __post_init__
    wo: float = None  # type: ignore[assignment]
    wc: float | None = None
    h: float | None = None
    p_on: str = "estimate"
    controller_tuning: str = "continuous"

    def __post_init__(self) -> None:
        # normalise numeric types (numpy scalars, ints) to Python floats; validate ranges
        set_ = object.__setattr__
        set_(self, "order", check_int("order", self.order, minimum=1))
        if self.b0 is None or self.wo is None:
            raise TypeError("LADRCDesign needs b0 (finite, nonzero) and wo (finite, > 0)")
        set_(self, "b0", check_nonzero("b0", self.b0))
        set_(self, "wo", check_positive("wo", self.wo))
        wc = self.wo / WC_RULE_RATIO if self.wc is None else self.wc
        set_(self, "wc", check_positive("wc", wc))
        set_(self, "h", check_optional_positive("h", self.h))
        set_(self, "p_on", check_choice("p_on", self.p_on, P_ON_VARIANTS))
        # documented ranges (adrc_design.limits) before any derivation: no overflow, no hang
        check_design_numbers(self.order, self.b0, self.wo, self.wc, self.h)
        set_(self, "controller_tuning",
             check_choice("controller_tuning", self.controller_tuning, CONTROLLER_TUNINGS))
        if self.controller_tuning == "discrete" and self.h is None:
            raise InvalidParameterError(
                "controller_tuning='discrete' needs a sample time: h must be a finite float > 0, "
                "got None")

    # ------------------------------------------------------------------ constructors
    def to_dict(self) -> dict[str, Any]:
        """The design as a JSON-ready dict (``h`` is ``None`` for a continuous design).

        Returns
        -------
        dict
            Keys ``order, b0, wo, wc, h, p_on, controller_tuning``; :meth:`from_dict`
            inverts it exactly.
        """
        return {name: getattr(self, name) for name in _FIELDS}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "LADRCDesign":
        """A design from the keys of :meth:`to_dict` (missing keys take their defaults).

        Parameters
        ----------
        data : mapping
            Keys among ``order, b0, wo, wc, h, p_on, controller_tuning``.

        Returns
        -------
        LADRCDesign

        Raises
        ------
        InvalidParameterError
            An unknown key (named), or a value out of range.
        """
        if not isinstance(data, Mapping):
            raise TypeError(f"design data must be a mapping, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_FIELDS))
        if unknown:
            raise InvalidParameterError(f"unknown design key(s) {unknown}; allowed: {list(_FIELDS)}")
        return cls(**dict(data))

    def replace(self, **changes) -> "LADRCDesign":
        """A copy with some fields changed (validated like the constructor).

        Parameters
        ----------
        **changes
            New field values; ``wc=None`` re-applies the rule ``wc = wo / 3``.

        Returns
        -------
        LADRCDesign
        """
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ scalars / gains
    @property
    def k_ratio(self) -> float:
        """Bandwidth ratio ``wo / wc`` (the paper uses 3)."""
        return self.wo / self.wc

    @property
    def is_discrete(self) -> bool:
        """True when a sample time ``h`` is set."""
        return self.h is not None

    def _need_h(self, what: str) -> float:
        if self.h is None:
            raise ValueError(f"{what} needs a sample time: h must be a finite float > 0, got None")
        return self.h

    @functools.cached_property
    def beta(self) -> np.ndarray:
        """Continuous ESO gains ``beta_i = C(n+1, i) wo^i``, shape (n+1,)."""
        return _ro(_sym().eso_gains_func(self.order)(self.wo))

    @functools.cached_property
    def k(self) -> np.ndarray:
        """Controller gains on ``z1..zn``, shape (n,).

        ``controller_tuning="continuous"``: ``[Kp, Kd] = [wc^2, 2 wc]`` for n = 2 (the ideal
        loop ``(s + wc)^n``). ``"discrete"``: the exact discrete gains
        (:func:`adrc_design.symbolic.discrete_controller_gains`), evaluated with
        ``1 - exp(-wc h)`` from ``expm1`` (no cancellation at small ``wc h``).
        """
        if self.controller_tuning == "discrete":
            x = self.wc * self.h
            return _ro(_sym().discrete_controller_gains_func(self.order)(
                -math.expm1(-x), math.exp(-x), self.h))
        return _ro(_sym().controller_gains_func(self.order)(self.wc))

    @functools.cached_property
    def feedforward_gains(self) -> np.ndarray:
        """Coefficients of ``r, r', ..., r^(n)`` in ``b0 u`` with reference feedforward, shape (n+1,).

        ``u0 = sum_i k_i (r^(i-1) - z_i) + r^(n)``: ``[k1, ..., kn, 1]``
        (:func:`adrc_design.symbolic.feedforward_gains`). With exact derivatives the ideal
        loop's r -> y map is 1.
        """
        return _ro(_sym().feedforward_gains_func(self.order)(*self.k.tolist()))

    @property
    def observer_poles(self) -> np.ndarray:
        """Designed continuous observer poles: ``-wo`` with multiplicity n+1."""
        return _ro(np.full(self.order + 1, -self.wo))

    @property
    def controller_poles(self) -> np.ndarray:
        """Designed continuous poles of the ideal loop: ``-wc`` with multiplicity n (the target
        of both tunings; the sampled poles are :attr:`controller_poles_z`)."""
        return _ro(np.full(self.order, -self.wc))

    def _beta_z(self) -> tuple[float, float]:
        """``(1 - beta, beta)`` with ``beta = exp(-wo h)``; ``1 - beta`` via expm1 (exact)."""
        x = self.wo * self._need_h("the discrete observer")
        return -math.expm1(-x), math.exp(-x)

    @functools.cached_property
    def beta_current(self) -> np.ndarray:
        """Current-estimator gains ``L_c``, shape (n+1,), all poles at ``exp(-wo h)``.

        Raises ``ValueError`` for a continuous design (``h`` is None).
        """
        dd, bz = self._beta_z()
        return _ro(_sym().current_gains_func(self.order)(dd, bz, self.h))

    @functools.cached_property
    def beta_predictive(self) -> np.ndarray:
        """Predictive-estimator gains ``L_p = Phi L_c``, shape (n+1,) (needs ``h``)."""
        dd, bz = self._beta_z()
        return _ro(_sym().predictive_gains_func(self.order)(dd, bz, self.h))

    @property
    def observer_poles_z(self) -> np.ndarray:
        """Designed z-plane observer poles: ``exp(-wo h)`` with multiplicity n+1 (needs ``h``)."""
        _, bz = self._beta_z()
        return _ro(np.full(self.order + 1, bz))

    @functools.cached_property
    def controller_poles_z(self) -> np.ndarray:
        """z-plane poles of the sampled ideal loop with this design's gains ``k`` (needs ``h``).

        Eigenvalues of ``Phi_p - Gamma_p k / b0`` for the ZOH chain of n integrators (with
        the current estimator the observer poles separate, so these are the controller poles
        of the whole loop). ``controller_tuning="discrete"``: ``exp(-wc h)`` with multiplicity
        n, up to the rounding of the float gains (a repeated root moves by about
        ``wc h sqrt(eps)``, ~1e-9 at ``wc h = 0.04``). ``"continuous"`` (the continuous ``k``
        kept, Miklosovic et al. 2006): not exactly ``exp(-wc h)``; their mean is, up to terms of
        order ``(wc h)^2``, but the repeated pole splits by about ``+-0.71 (wc h)^1.5`` for
        n = 2 (wider for larger n). Computed as ``1 + wc h eig(N)`` with ``N`` the O(1) scaled
        loop of :func:`adrc_design.symbolic.ideal_discrete_loop_scaled` (no cancellation near
        ``z = 1``).
        """
        n = self.order
        theta = self.wc * self._need_h("the sampled ideal loop")
        q = [float(k) / self.wc ** (n - i) for i, k in enumerate(self.k.tolist())]
        N = np.array(_sym().ideal_discrete_loop_scaled_func(n)(*q, theta), dtype=float)
        roots = 1.0 + theta * np.linalg.eigvals(N)
        roots = roots[np.lexsort((-roots.imag, -roots.real))]
        # real matrix: imaginary parts at rounding level belong to real roots
        tiny = np.abs(roots.imag) <= 1e-12 * np.abs(roots)
        roots = np.where(tiny, roots.real, roots)
        out = roots.real.copy() if np.all(tiny) else roots
        out.flags.writeable = False
        return out

    @property
    def controller_pole_z_target(self) -> float:
        """``exp(-wc h)``: where the exact discrete tuning puts every controller pole (needs ``h``)."""
        return math.exp(-self.wc * self._need_h("the z-plane controller pole"))

    # ------------------------------------------------------------------ matrices
    def eso_matrices(self) -> ESOMatrices:
        """Extended plant ``(A, B, C)`` with ``B = b0 e_n`` (paper eq. 8 for n = 2)."""
        A, B, C = _sym().extended_plant_func(self.order)(self.b0)
        return ESOMatrices(_ro(A), _ro(B), _ro(C))

    def discrete_matrices(self) -> DiscreteESOMatrices:
        """Exact ZOH model ``(Phi, Gamma, H)`` of the extended plant (needs ``h``)."""
        h = self._need_h("discrete_matrices()")
        Phi, Gamma, H = _sym().zoh_func(self.order)(h, self.b0)
        return DiscreteESOMatrices(_ro(Phi), _ro(Gamma), _ro(H))

    def _observer_gains(self) -> np.ndarray:
        return self.beta_current if self.is_discrete else self.beta

    def _gain_args(self, lgains) -> list[float]:
        h = self.h if self.h is not None else 1.0  # ignored by continuous expressions
        return [self.b0, h, self.wo, *self.k.tolist(), *np.asarray(lgains).tolist()]

    def controller_matrices(self, normalized: bool = False, feedforward: bool = False) -> ControllerMatrices:
        """``(A, B, C, D)`` of the controller ``(r, y) -> u`` as read-only arrays.

        Continuous: state ``z`` (ESO estimate), ``z' = A z + B u + L (y - z1)``. Discrete
        (the current-estimator convention of the documentation's conventions page): state
        ``x(k) = Phi zhat(k-1) + Gamma u(k-1)``, direct feedthrough from ``(r(k), y(k))``.

        Parameters
        ----------
        normalized : bool, optional
            ``False`` (default): the state is the (predicted) ESO estimate itself. ``True``:
            the realisation in the diagonally scaled state (``w_i = z_i / wo^(i-1)``
            continuous, ``w_i = h^(i-1) x_i`` discrete): same transfer functions, far better
            conditioned at large ``wo``.
        feedforward : bool, optional
            Add the inputs ``r', ..., r^(n)`` of the reference feedforward
            ``u0 = sum_i k_i (r^(i-1) - z_i) + r^(n)`` (columns between ``r`` and ``y``).
            The feedback part (the ``y`` column, hence the loop ``L``) is unchanged.

        Returns
        -------
        ControllerMatrices
            ``A`` (n+1, n+1), ``B`` (n+1, 2) (columns r, y; (n+1, n+2) with
            ``feedforward``), ``C`` (1, n+1), ``D`` (1, 2) (or (1, n+2)).
        """
        f = _sym().controller_ss_func(self.order, self.p_on, self.is_discrete, bool(normalized),
                                      bool(feedforward))
        return ControllerMatrices(*(_ro(M) for M in f(*self._gain_args(self._observer_gains()))))

    def controller_ss(self, normalized: bool = False, feedforward: bool = False) -> "control.StateSpace":
        """The controller as a python-control ``StateSpace``: inputs ``['r', 'y']``, output ``u``.

        Parameters
        ----------
        normalized : bool, optional
            Realise the controller in the diagonally scaled state (states ``w1..w(n+1)``)
            instead of the ESO estimate (``z1..`` continuous, ``zpred1..`` discrete); see
            :meth:`controller_matrices`. Default ``False``.
        feedforward : bool, optional
            Inputs ``['r', 'r_d1', ..., 'r_dn', 'y']``: the reference derivatives of the
            feedforward law enter as signals (their source, exact, previewed or from a
            tracking differentiator, is outside the controller; see :func:`reference_maps`).
            Default ``False``.

        Returns
        -------
        control.StateSpace
            ``dt = h`` for a discrete design, ``0`` for continuous; n+1 states.
        """
        import control

        A, B, C, D = self.controller_matrices(normalized, feedforward)
        n1 = self.order + 1
        if normalized:
            states = [f"w{i + 1}" for i in range(n1)]
        elif self.is_discrete:
            states = [f"zpred{i + 1}" for i in range(n1)]
        else:
            states = [f"z{i + 1}" for i in range(n1)]
        inputs = ["r", *(f"r_d{j}" for j in range(1, self.order + 1) if feedforward), "y"]
        return control.ss(
            np.array(A), np.array(B), np.array(C), np.array(D),
            dt=self.h if self.is_discrete else 0,
            inputs=inputs, outputs=["u"], states=states,
            name=self._sysname("ladrc_ff" if feedforward else "ladrc"),
        )

    # ------------------------------------------------------------------ feedforward sources
    def preview_stencil(self, lookahead: int | None = None) -> np.ndarray:
        """Central-difference weights of ``r', ..., r^(n)`` on the samples ``k-p .. k+p`` (needs ``h``).

        ``r^(j)(k h) ~ sum_m W[j-1, m+p] r((k+m) h)`` for a trajectory known ``p`` samples in
        advance (:func:`adrc_design.symbolic.central_difference_weights`, divided by
        ``h^j``).

        Parameters
        ----------
        lookahead : int, optional
            Samples ``p`` of preview, ``>= ceil(n / 2)`` (the default): error of order
            ``h^2`` for the highest derivative.

        Returns
        -------
        numpy.ndarray
            Shape (n, 2p+1), read-only.

        Raises
        ------
        ValueError
            A continuous design, or ``lookahead < ceil(n / 2)``.
        """
        h = self._need_h("preview_stencil()")
        n = self.order
        p = -(-n // 2) if lookahead is None else lookahead
        w = _sym().central_difference_weights(n, p)
        return _ro([[float(c) / h ** (j + 1) for c in row] for j, row in enumerate(w)])

    def tracking_differentiator(self, bandwidth: float) -> "TrackingDifferentiator":
        """The linear tracking differentiator of order n+1 (all poles at ``-bandwidth``).

        Its states are ``[r_f, r_f', ..., r_f^(n)]`` with
        ``r_f = wd^(n+1) / (s + wd)^(n+1) r``
        (:func:`adrc_design.symbolic.tracking_differentiator`); for a discrete design also
        its exact ZOH model at ``h``.

        Parameters
        ----------
        bandwidth : float
            ``wd`` in rad/s, finite and > 0; for a discrete design ``wd h`` within the range of
            ``wo h`` (:data:`adrc_design.limits.MIN_WO_H` ... :data:`~adrc_design.limits.MAX_WO_H`:
            its poles ``exp(-wd h)`` are then meaningful samples of the continuous ones).

        Returns
        -------
        TrackingDifferentiator

        Raises
        ------
        InvalidParameterError
            ``bandwidth`` out of range (named).
        """
        from .limits import MAX_WO_H, MIN_WO_H

        wdv = check_positive("bandwidth", bandwidth)
        if self.is_discrete and not MIN_WO_H <= wdv * self.h <= MAX_WO_H:
            raise InvalidParameterError(
                f"bandwidth * h must be in [{MIN_WO_H:g}, {MAX_WO_H:g}] for the sampled tracking "
                f"differentiator, got {wdv * self.h:.3g} (bandwidth = {wdv:.6g} rad/s, "
                f"h = {self.h:.6g} s)")
        n = self.order
        A, B = (np.array(M, dtype=float) for M in _sym().tracking_differentiator_gains_func(n)(wdv))
        B = B[:, 0]
        Phi = gp = gc = None
        if self.is_discrete:
            import scipy.linalg

            # first-order hold, exactly: augment [x, r, dr/dt] with r' = const over the sample;
            # in the scaled state xi_j = x_j / wd^(j-1) every entry is O(wd h)
            N = n + 1
            T = np.diag(wdv ** -np.arange(float(N)))
            Ti = np.diag(wdv ** np.arange(float(N)))
            h = self.h
            M = np.zeros((N + 2, N + 2))
            M[:N, :N] = T @ A @ Ti * h
            M[:N, N] = T @ B * h
            M[N, N + 1] = 1.0  # r(t) = r(k-1) + (r(k) - r(k-1)) t / h over the sample
            E = scipy.linalg.expm(M)
            Phi = Ti @ E[:N, :N] @ T
            F1, F2 = Ti @ E[:N, N], Ti @ E[:N, N + 1]
            gp, gc = F1 - F2, F2
        return TrackingDifferentiator(bandwidth=wdv, A=_ro(A), B=_ro(B),
                                      Phi=None if Phi is None else _ro(Phi),
                                      G_prev=None if gp is None else _ro(gp),
                                      G_curr=None if gc is None else _ro(gc), h=self.h)

    def _sysname(self, base: str) -> str:
        return f"{base}{self.order}" + ("d" if self.is_discrete else "")

    def _tf_coeffs(self):
        f = _sym().two_dof_func(self.order, self.p_on, self.is_discrete)
        num_c, num_cf, den = (np.asarray(c, dtype=float)
                              for c in f(*self._gain_args(self._observer_gains())))
        if self.is_discrete:
            self._check_tf_accuracy(num_c, num_cf, den)
        return num_c, num_cf, den

    #: relative deviation of the z-polynomial form from the state space that triggers a warning
    TF_TOLERANCE = 1e-6

    def _check_tf_accuracy(self, num_c, num_cf, den) -> None:
        """Warn when the z-polynomials have lost accuracy against the normalized state space.

        All poles of a discrete LADRC cluster near z = 1 as ω_o h -> 0, so expanded polynomial
        coefficients cancel when evaluated (reviewed: n = 2 loses ~1e-3 relative at
        ω_o h = 1.3e-3). The state space stays exact; this check compares both at a few
        frequencies around ω_c and ω_o and warns instead of handing out silently wrong numbers.
        """
        import warnings

        A, B, C, D = (np.array(M) for M in self.controller_matrices(normalized=True))
        n1 = A.shape[0]
        worst = 0.0
        for w in (0.1 * self.wc, self.wc, self.wo, min(10.0 * self.wo, 3.0 / self.h)):
            z = np.exp(1j * w * self.h)
            G = C @ np.linalg.solve(z * np.eye(n1) - A, B) + D  # [CF, -C]
            tf = np.array([np.polyval(num_cf, z), -np.polyval(num_c, z)]) / np.polyval(den, z)
            worst = max(worst, float(np.max(np.abs(tf - G[0]) / np.maximum(np.abs(G[0]), 1e-300))))
        if worst > self.TF_TOLERANCE:
            warnings.warn(
                f"transfer-function form of the discrete design (order {self.order}, "
                f"wo*h = {self.wo * self.h:.3g}) deviates from its state space by {worst:.2g} "
                "relative: its z-plane poles cluster near 1 and the polynomial coefficients "
                "cancel; use controller_ss() for analysis", ConditioningWarning, stacklevel=3)

    def controller_tf(self) -> "control.TransferFunction":
        """The controller ``[CF, -C]`` as a 1x2 ``TransferFunction`` (inputs r, y; output u)."""
        import control

        num_c, num_cf, den = self._tf_coeffs()
        return control.tf(
            [[num_cf, -num_c]], [[den, den]], dt=self.h if self.is_discrete else 0,
            inputs=["r", "y"], outputs=["u"], name=self._sysname("ladrc_tf"),
        )

    def two_dof(self) -> TwoDOF:
        """``u = CF r - C y`` with ``C``, ``CF`` python-control TFs (discrete if ``h`` is set)."""
        import control

        num_c, num_cf, den = self._tf_coeffs()
        dt = self.h if self.is_discrete else 0
        C = control.tf(num_c, den, dt=dt, inputs=["y"], outputs=["u"], name=self._sysname("C"))
        CF = control.tf(num_cf, den, dt=dt, inputs=["r"], outputs=["u"], name=self._sysname("CF"))
        return TwoDOF(C=C, CF=CF)

    def filtered_pid(self) -> FilteredPID:
        """PI (n = 1) / PID (n = 2) with filter, equal to the continuous ``C(s)``.

        Raises
        ------
        ValueError
            For a discrete design (use ``replace(h=None)``) or an order other than 1, 2.
        """
        if self.is_discrete:
            raise ValueError("filtered_pid() is defined for continuous designs: h must be None")
        if self.order not in (1, 2):
            raise ValueError(f"order must be 1 or 2 for the PI/PID equivalent, got {self.order}")
        vals = _sym().filtered_pid_func(self.order, self.p_on)(*self._gain_args(self.beta))
        return FilteredPID(*(float(v) for v in vals))

    def runtime(self, u_min: float | None = None, u_max: float | None = None,
                rate_limit: float | None = None) -> "LADRCController":
        """A per-sample controller for your own loop (needs ``h``); see :class:`LADRCController`.

        Parameters
        ----------
        u_min, u_max : float or None, optional
            Limits of the control signal in control units (``u_min < u_max`` when both are
            given); ``None`` (default) leaves that side unlimited. The observer is fed the
            limited value, which is the anti-windup of LADRC.
        rate_limit : float or None, optional
            Largest rate of change of the control in control units per second (> 0);
            ``None`` (default): unlimited.

        Returns
        -------
        LADRCController

        Raises
        ------
        ValueError
            For a continuous design (``h`` is None), ``u_min >= u_max`` or
            ``rate_limit <= 0``.
        """
        from .runtime import LADRCController

        return LADRCController(self, u_min=u_min, u_max=u_max, rate_limit=rate_limit)


# ----------------------------------------------------------------------------- reference maps
@dataclass(frozen=True)
class ReferenceMaps:
    """The reference-to-output and reference-to-error maps of a loop, with a feedforward source.

    Feedforward enters only the reference path: the loop ``L = -C P`` (the ``y`` column of the
    controller) is the same with and without it, so every margin is unchanged.

    Attributes
    ----------
    feedforward : str
        The derivative source: ``"none"``, ``"exact"``, ``"preview"`` or ``"td"``.
    r_to_y : control.StateSpace or control.FrequencyResponseData
        ``T_ry``: a state space for ``"none"`` and ``"td"`` (rational, proper); frequency
        response data on :attr:`omega` for ``"exact"`` and ``"preview"`` (an exact derivative
        has no rational z-domain form, a preview is not causal).
    r_to_e : control.StateSpace or control.FrequencyResponseData
        ``T_re = 1 - T_ry``, the tracking error ``e = r - y`` (same kind as ``r_to_y``).
    omega : numpy.ndarray
        Frequencies (rad/s) of the frequency response data (also used for the state-space
        cases' :meth:`magnitude`).
    """

    feedforward: str
    r_to_y: Any
    r_to_e: Any
    omega: np.ndarray

    def magnitude(self, which: str = "r_to_e") -> np.ndarray:
        """``|T(j omega)|`` on :attr:`omega` of ``"r_to_y"`` or ``"r_to_e"``.

        Parameters
        ----------
        which : {"r_to_y", "r_to_e"}
            The map.

        Returns
        -------
        numpy.ndarray
            Shape (len(omega),).
        """
        sys = getattr(self, check_choice("which", which, ("r_to_y", "r_to_e")))
        return np.abs(_fresp(sys, self.omega))


def _fresp(sys, omega) -> np.ndarray:
    """Complex SISO frequency response of a python-control system at ``omega`` (rad/s)."""
    import control

    if isinstance(sys, control.FrequencyResponseData):
        if sys.omega.shape != np.shape(omega) or not np.allclose(sys.omega, omega):
            raise ValueError("frequency response data evaluated off its own grid")
        return np.asarray(sys.frdata, dtype=complex)[0, 0]
    A, B, C, D = (np.asarray(M, dtype=float) for M in control.ssdata(control.ss(sys)))
    return _eval_ss(A, B, C, D, _points(sys.dt, omega))[:, 0, 0]


def _points(dt, omega) -> np.ndarray:
    omega = np.asarray(omega, dtype=float)
    return np.exp(1j * omega * dt) if dt else 1j * omega


def _eval_ss(A, B, C, D, x) -> np.ndarray:
    """``C (x I - A)^-1 B + D`` at every point of ``x``: shape (len(x), outputs, inputs)."""
    n = A.shape[0]
    out = np.empty((len(x), C.shape[0], B.shape[1]), dtype=complex)
    eye = np.eye(n)
    for i, xi in enumerate(x):
        out[i] = (C @ np.linalg.solve(xi * eye - A, B) if n else 0.0) + D
    return out


def reference_maps(design: LADRCDesign, plant, feedforward: str = "none", *,
                   lookahead: int | None = None, td_bandwidth: float | None = None,
                   omega=None) -> ReferenceMaps:
    """``r -> y`` and ``r -> e`` of the design around ``plant``, with or without feedforward.

    Feedforward ``u0 = sum_i k_i (r^(i-1) - z_i) + r^(n)`` (``design.feedforward_gains``);
    the derivatives ``r^(j)`` come from ``feedforward``:

    * ``"none"``: the law without feedforward (``u = CF r - C y``, Tian & Gao 2007);
    * ``"exact"``: the true derivatives, ``(j omega)^j`` on the frequency axis (also for a
      sampled loop: the derivatives of the continuous reference at the sample instants);
    * ``"preview"``: central differences on ``r(k-p) .. r(k+p)``
      (:meth:`LADRCDesign.preview_stencil`, ``p = lookahead``; discrete designs only);
    * ``"td"``: the states of the tracking differentiator of order n+1 with bandwidth
      ``td_bandwidth`` (:meth:`LADRCDesign.tracking_differentiator`).

    ``T_ry = P (CF + sum_j K_j D_j) / (1 + C P)`` with ``K_j`` the controller's path from
    ``r^(j)`` to ``u`` and ``D_j`` the source's ``j``-th derivative operator; ``T_re = 1 - T_ry``.
    The loop ``C P`` does not change.

    Parameters
    ----------
    design : LADRCDesign
        Continuous or discrete.
    plant : control.StateSpace or control.TransferFunction
        SISO plant ``u -> y``; a continuous plant under a discrete design is discretized by
        zero-order hold at ``h``.
    feedforward : {"none", "exact", "preview", "td"}
        The derivative source.
    lookahead : int, optional
        Preview samples (default ``ceil(n / 2)``).
    td_bandwidth : float, optional
        Bandwidth of the tracking differentiator in rad/s (required for ``"td"``).
    omega : array_like, optional
        Frequencies in rad/s (> 0; below the Nyquist frequency for a discrete design).
        Default: 400 points, log-spaced from ``wc / 1000`` to ``min(100 wo, 0.9 pi / h)``.

    Returns
    -------
    ReferenceMaps

    Raises
    ------
    TypeError
        ``design`` is not an :class:`LADRCDesign` or ``plant`` not a python-control system.
    ValueError
        An unknown ``feedforward``; ``"preview"`` for a continuous design; ``"td"`` without
        ``td_bandwidth``; a non-SISO plant, or a plant whose sample time is not ``h``.
    """
    import control

    if not isinstance(design, LADRCDesign):
        raise TypeError(f"design must be an LADRCDesign, got {type(design).__name__}")
    if not isinstance(plant, (control.StateSpace, control.TransferFunction)):
        raise TypeError(f"plant must be a python-control StateSpace or TransferFunction, "
                        f"got {type(plant).__name__}")
    ff = check_choice("feedforward", feedforward, FEEDFORWARD_SOURCES)
    if plant.ninputs != 1 or plant.noutputs != 1:
        raise ValueError(f"plant must be SISO, got {plant.ninputs} inputs, {plant.noutputs} outputs")
    n, h = design.order, design.h
    P = control.ss(plant)
    if design.is_discrete:
        if not P.dt:
            P = control.c2d(P, h, "zoh")
        elif P.dt != h:  # where the plant meets the design: one sample time, exactly
            raise ValueError(f"plant sample time {P.dt!r} differs from the design's h = {h!r}")
    elif P.dt:
        raise ValueError("a continuous design needs a continuous plant (dt = 0)")
    if ff == "preview" and not design.is_discrete:
        raise ValueError("feedforward='preview' needs a discrete design (samples at h)")
    if ff == "td" and td_bandwidth is None:
        raise ValueError("feedforward='td' needs td_bandwidth (rad/s, finite and > 0)")
    if omega is None:
        top = 100.0 * design.wo if h is None else min(100.0 * design.wo, 0.9 * math.pi / h)
        omega = np.geomspace(design.wc / 1000.0, top, 400)
    omega = np.asarray(omega, dtype=float).ravel()
    if omega.size == 0 or not np.all(np.isfinite(omega) & (omega > 0)):
        raise ValueError("omega must be a non-empty array of finite frequencies > 0 (rad/s)")
    if h is not None and np.any(omega >= math.pi / h):
        raise ValueError(f"omega must stay below the Nyquist frequency pi/h = {math.pi / h:.6g} rad/s")

    K = design.controller_ss(normalized=True, feedforward=ff != "none")
    Kr, Ky = K[0, 0], K[0, K.ninputs - 1]
    # y = P u, u = G_ru r + Ky y  ->  T_ry = (1 - P Ky)^-1 P G_ru  (Ky = -C: negative feedback)
    closed = control.feedback(P, Ky, sign=1)
    if ff in ("none", "td"):
        G = Kr
        if ff == "td":
            td = design.tracking_differentiator(td_bandwidth).ss()
            Kff = K[0, 1:n + 1]
            G = control.parallel(Kr, control.series(td[1:n + 1, 0], Kff))
        T = control.series(G, closed)
        E = control.parallel(control.ss([], [], [], [[1.0]], dt=T.dt), -T)
        return ReferenceMaps(ff, T, E, omega)
    x = _points(K.dt, omega)
    A, B, C, D = (np.asarray(M, dtype=float) for M in control.ssdata(K))
    Kf = _eval_ss(A, B, C, D, x)[:, 0, :]  # columns r, r', ..., r^(n), y
    Ap, Bp, Cp, Dp = (np.asarray(M, dtype=float) for M in control.ssdata(P))
    Pf = _eval_ss(Ap, Bp, Cp, Dp, x)[:, 0, 0]
    if ff == "exact":
        Dj = [(1j * omega) ** j for j in range(1, n + 1)]
    else:
        W = design.preview_stencil(lookahead)
        p = (W.shape[1] - 1) // 2
        shifts = np.exp(1j * np.outer(omega * h, np.arange(-p, p + 1)))  # z^m at z = e^{j w h}
        Dj = [shifts @ W[j - 1] for j in range(1, n + 1)]
    G = Kf[:, 0] + sum(Kf[:, j] * Dj[j - 1] for j in range(1, n + 1))
    T = Pf * G / (1.0 - Pf * Kf[:, n + 1])
    return ReferenceMaps(ff, control.frd(T, omega), control.frd(1.0 - T, omega), omega)
