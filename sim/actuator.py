"""The quasilinear piezo actuator of the paper and its small-signal linearization.

Model (paper eq. 2, Della Torre's quasilinear form, normalized by the load mass m)::

    x'' = b F - wn^2 v,        x = (I + P)[v],        F = G_e(s) (u_applied + d_in)

* ``x`` position (reference units), ``v`` the internal (pre-hysteresis) elongation,
  ``P`` a Preisach operator (see :mod:`sim.preisach`), ``k/m = wn^2``, ``b = K/m``.
* No viscous damping term: in the quasilinear model dissipation comes from the rate-independent
  hysteresis only (the paper's argument against the semilinear eq. 1).
* ``G_e(s)`` is the elastic harmonic placed in series (paper Fig. 1)::

      G_e(s) = (wp^2 / wz^2) (s^2 + 2 zz wz s + wz^2) / (s^2 + 2 zp wp s + wp^2)

  with unit DC gain, a lightly damped zero pair (anti-resonance) below a lightly damped pole pair
  (resonance), both above the primary resonance.

Paper values (Section IV.A): ``b = 1.78e10`` and the primary resonance ``sqrt(k/m) = 4e5/3`` rad/s
(21.2 kHz). Because ``(4e5/3)^2 = 1.78e10 = b`` the static gain from ``u`` to ``v`` is one: a unit
control signal holds ``v = 1`` (before hysteresis).

Choices where the paper is silent (its coefficients are in a thesis we do not have), and why:

* elastic harmonic: anti-resonance ``wz = 4e5`` rad/s (3 wn, 63.7 kHz) and resonance
  ``wp = 4.4e5`` rad/s (3.3 wn, 70 kHz), both with damping ratio 0.01 (Q = 50, "high Q factor
  devices"). Its high-frequency gain ``(wp/wz)^2 = 1.21`` is a 21 % mismatch between the true and
  the data-sheet ``b`` above 70 kHz, which the LADRC must tolerate (its discrete closed loop with
  the paper tuning stays stable for ``b/b0`` up to at least 3 with this harmonic).
* amplifier saturation ``u_max = 1`` control unit (paper value).
* the hysteresis model (a :class:`sim.preisach.PreisachModel`) is passed separately to the
  simulation; :func:`paper_hysteresis` builds the default one: the Gaussian Preisach density of
  :meth:`PreisachModel.gaussian` on a 100-threshold grid over ``v`` in [-1, 1] with
  ``r_width = 0.3`` (wider relays than the 15 % default of :mod:`sim.preisach`, because here the
  identity in ``I + P`` dilutes the loop) and total weight ``W = 0.65``. Traced by the position
  ``x = +-0.7`` (the paper's amplitude) from the demagnetized state, the ``x``-versus-``v`` loop
  of ``I + P`` then has a maximal vertical width of 17 % of its span (paper: "at times 20 % or
  more"; design notes: 10-20 %), with ``|P| <= 0.26`` and ``|v| <= 0.44``. Initial state:
  demagnetized (AC demagnetization about 0). On the discrete grid the demagnetized output is
  not exactly zero (``P = -0.0065`` for the default), so at ``x = 0`` the solve gives
  ``v = 0.0065`` and the run starts with a small force, in effect a 0.0065-unit input step at
  ``t = 0``; its effect on the nominal figure is ~2e-5 % (measured), so we keep ``x(0) = 0``.

Small-signal linearization: after any input reversal a Preisach operator built from relays of
positive half-width keeps its output constant for small enough input changes, so the
infinitesimal-amplitude plant is the one without ``P`` (``x = v``). :func:`linearize` returns it
(plant states ``[e1, e2, x, x']``, ``e`` the state of ``G_e``), and optionally a plant with an
effective hysteresis slope ``sigma`` (``x = (1 + sigma) v`` locally, i.e. stiffness
``wn^2 / (1 + sigma)``) for large-signal studies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
import scipy.linalg

__all__ = [
    "PiezoParameters",
    "LinearPlant",
    "linearize",
    "linearize_ss",
    "discretize",
    "DiscretePlant",
    "paper_hysteresis",
    "PAPER_HYSTERESIS",
]

#: Parameters of :func:`paper_hysteresis` (passed to ``PreisachModel.gaussian``).
PAPER_HYSTERESIS = {"n": 100, "u_min": -1.0, "u_max": 1.0, "r_center": 0.0, "r_width": 0.3,
                    "s_center": 0.0, "s_width": 0.45, "saturation": 0.65}


def _check_positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")


@dataclass(frozen=True)
class PiezoParameters:
    """Parameters of the quasilinear piezo actuator (normalized units).

    Parameters
    ----------
    b : float
        High-frequency input gain ``K/m`` in reference units / s^2 per control unit
        (paper: 1.78e10, "data sheet value"). > 0.
    wn : float
        Primary resonance ``sqrt(k/m)`` in rad/s (paper: 4e5/3). > 0.
    harmonic_zero : float
        Anti-resonance ``wz`` of the elastic harmonic in rad/s (our choice 4e5 = 3 wn). > 0.
    harmonic_zero_damping : float
        Damping ratio of the zero pair (our choice 0.01). In (0, 1].
    harmonic_pole : float
        Resonance ``wp`` of the elastic harmonic in rad/s (our choice 4.4e5 = 3.3 wn). > 0.
    harmonic_pole_damping : float
        Damping ratio of the pole pair (our choice 0.01). In (0, 1].
    u_max : float
        Amplifier saturation in control units (paper: 1). > 0; ``math.inf`` disables it.
    elastic_harmonic : bool
        Include ``G_e`` (True, default) or use ``F = u`` (False).

    Notes
    -----
    The paper's statement that the primary resonance is ``sqrt(k/m) = 4e5/3`` rad/s and that
    ``b = K/m = 1.78e10`` means ``K = k``: unit static gain from control to ``v``.
    """

    b: float = 1.78e10
    wn: float = 4e5 / 3
    harmonic_zero: float = 4e5
    harmonic_zero_damping: float = 0.01
    harmonic_pole: float = 4.4e5
    harmonic_pole_damping: float = 0.01
    u_max: float = 1.0
    elastic_harmonic: bool = True

    def __post_init__(self) -> None:
        for name in ("b", "wn", "harmonic_zero", "harmonic_pole", "u_max"):
            value = getattr(self, name)
            if name == "u_max" and value == math.inf:
                continue
            _check_positive(name, value)
        for name in ("harmonic_zero_damping", "harmonic_pole_damping"):
            value = getattr(self, name)
            _check_positive(name, value)
            if value > 1:
                raise ValueError(f"{name} must be in (0, 1], got {value!r}")
        if not isinstance(self.elastic_harmonic, (bool, np.bool_)):
            raise TypeError("elastic_harmonic must be a bool")

    def replace(self, **changes: Any) -> "PiezoParameters":
        """Return a copy with ``changes`` applied (validated like the constructor)."""
        names = {f.name for f in fields(self)}
        unknown = set(changes) - names
        if unknown:
            raise TypeError(f"unknown PiezoParameters field(s): {sorted(unknown)}")
        return replace(self, **changes)

    @property
    def harmonic_hf_gain(self) -> float:
        """High-frequency gain of ``G_e``: ``(wp / wz)^2`` (1 without the harmonic)."""
        if not self.elastic_harmonic:
            return 1.0
        return (self.harmonic_pole / self.harmonic_zero) ** 2


@dataclass(frozen=True)
class LinearPlant:
    """Continuous linear part of the actuator, ``xi' = A xi + B [u, w]``, ``x = C xi``.

    Attributes
    ----------
    A : ndarray, shape (4, 4)
        States ``[e1, e2, x, x']`` (``e`` the state of the elastic harmonic ``G_e``).
    B : ndarray, shape (4, 2)
        Column 0: the actuator input ``u`` (applied control plus input disturbance).
        Column 1: the hysteresis input ``w = x - v = P[v]`` entering as the force ``wn^2 w``.
    C : ndarray, shape (1, 4)
        Position ``x``.
    D : ndarray, shape (1, 2)
        Zero.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def _linear_matrices(params: PiezoParameters, stiffness: float) -> LinearPlant:
    """Build (A, B, C, D) with ``stiffness`` multiplying ``x`` in ``x'' = b F - stiffness x + ...``."""
    A = np.zeros((4, 4))
    B = np.zeros((4, 2))
    b, wn = params.b, params.wn
    if params.elastic_harmonic:
        wz, zz = params.harmonic_zero, params.harmonic_zero_damping
        wp, zp = params.harmonic_pole, params.harmonic_pole_damping
        g = (wp / wz) ** 2
        # G_e = g + (strictly proper remainder) realized in controllable form on e = [e1, e2]
        A[0, 1] = 1.0
        A[1, 0] = -wp * wp
        A[1, 1] = -2.0 * zp * wp
        B[1, 0] = 1.0
        ce = g * np.array([wz * wz - wp * wp, 2.0 * zz * wz - 2.0 * zp * wp])
        A[3, 0:2] = b * ce
        B[3, 0] = b * g
    else:
        B[3, 0] = b
    A[2, 3] = 1.0
    A[3, 2] = -stiffness
    B[3, 1] = wn * wn
    C = np.array([[0.0, 0.0, 1.0, 0.0]])
    D = np.zeros((1, 2))
    return LinearPlant(A=A, B=B, C=C, D=D)


def linearize(params: PiezoParameters | None = None, hysteresis_slope: float = 0.0) -> LinearPlant:
    """Small-signal linearization of the actuator, input ``u`` (control units), output ``x``.

    Parameters
    ----------
    params : PiezoParameters, optional
        Defaults to the paper's actuator.
    hysteresis_slope : float, default 0
        Local slope ``sigma`` of the Preisach operator, ``dP/dv``; 0 is the exact
        infinitesimal-amplitude plant (relays of positive half-width do not switch). With
        ``sigma > 0`` the stiffness is ``wn^2 / (1 + sigma)`` and the static gain ``1 + sigma``.
        Must be > -1.

    Returns
    -------
    LinearPlant
        ``(A, B, C, D)`` with ``B``/``D`` of one column (the control input) only.
    """
    params = PiezoParameters() if params is None else params
    if not isinstance(params, PiezoParameters):
        raise TypeError("params must be a PiezoParameters")
    if not math.isfinite(hysteresis_slope) or hysteresis_slope <= -1:
        raise ValueError(f"hysteresis_slope must be finite and > -1, got {hysteresis_slope!r}")
    full = _linear_matrices(params, params.wn**2 / (1.0 + hysteresis_slope))
    return LinearPlant(A=full.A, B=full.B[:, :1].copy(), C=full.C, D=full.D[:, :1].copy())


def linearize_ss(params: PiezoParameters | None = None, hysteresis_slope: float = 0.0):
    """The small-signal linearization as a python-control ``StateSpace`` (input 'u', output 'y').

    See :func:`linearize` for the parameters. States are named ``e1, e2, x, xdot``.
    """
    import control

    lin = linearize(params, hysteresis_slope)
    return control.ss(
        lin.A, lin.B, lin.C, lin.D, inputs=["u"], outputs=["y"], states=["e1", "e2", "x", "xdot"],
        name="piezo",
    )


@dataclass(frozen=True)
class DiscretePlant:
    """Exact zero-order-hold discretization of :class:`LinearPlant` over one substep ``dt``.

    ``xi[j+1] = Ad xi[j] + Bd[:, 0] u + Bd[:, 1] w`` with ``u`` and ``w`` held over the substep.
    """

    dt: float
    Ad: np.ndarray
    Bd: np.ndarray


def discretize(params: PiezoParameters, dt: float) -> DiscretePlant:
    """Exact ZOH discretization of the linear part (inputs ``u`` and hysteresis ``w``) over ``dt``.

    Parameters
    ----------
    params : PiezoParameters
    dt : float
        Substep in seconds, > 0.
    """
    if not isinstance(params, PiezoParameters):
        raise TypeError("params must be a PiezoParameters")
    _check_positive("dt", dt)
    lin = _linear_matrices(params, params.wn**2)
    n, m = lin.B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = lin.A * dt
    M[:n, n:] = lin.B * dt
    E = scipy.linalg.expm(M)
    return DiscretePlant(dt=float(dt), Ad=E[:n, :n].copy(), Bd=E[:n, n:].copy())


def paper_hysteresis(**changes: Any):
    """The default hysteresis of the actuator: a :class:`sim.preisach.PreisachModel`.

    ``PreisachModel.gaussian(**PAPER_HYSTERESIS)`` with ``changes`` applied (module docstring for
    the choice). The simulation starts it demagnetized.
    """
    from .hysteresis import PreisachModel

    unknown = set(changes) - set(PAPER_HYSTERESIS)
    if unknown:
        raise TypeError(f"unknown paper_hysteresis parameter(s): {sorted(unknown)}")
    return PreisachModel.gaussian(**{**PAPER_HYSTERESIS, **changes})
