"""The quasilinear piezo actuator (paper eq. 2) and its small-signal linearization.

Model (paper eq. 2, Della Torre's quasilinear form, normalized by the load mass m)::

    x'' = b F - wn^2 v,        x = (I + P)[v],        F = G_e(s) (u_applied + d_in)

* ``x`` position (reference units), ``v`` the internal (pre-hysteresis) elongation,
  ``P`` a Preisach operator (see :mod:`sim.hysteresis`), ``k/m = wn^2``, ``b = K/m``.
* No viscous damping term: in the quasilinear model dissipation comes from the rate-independent
  hysteresis only (the paper's argument against the semilinear eq. 1).
* ``G_e(s)`` is the elastic harmonic placed in series (paper Fig. 1)::

      G_e(s) = (wp^2 / wz^2) (s^2 + 2 zz wz s + wz^2) / (s^2 + 2 zp wp s + wp^2)

  with unit DC gain, a lightly damped zero pair (anti-resonance) below a lightly damped pole pair
  (resonance), both above the primary resonance.

The toolkit's built-in case (:mod:`adrc_design.paper.plant`) sets the paper's values and our
choices where it is silent; this module has no defaults for them. The hysteresis model (a
:class:`sim.hysteresis.PreisachModel`) is passed separately to the simulation.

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
]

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
        High-frequency input gain ``K/m`` in reference units / s^2 per control unit. > 0.
    wn : float
        Primary resonance ``sqrt(k/m)`` in rad/s. > 0.
    harmonic_zero : float or None
        Anti-resonance ``wz`` of the elastic harmonic in rad/s, > 0 (needed when
        ``elastic_harmonic``).
    harmonic_zero_damping : float or None
        Damping ratio of the zero pair, in (0, 1].
    harmonic_pole : float or None
        Resonance ``wp`` of the elastic harmonic in rad/s, > 0.
    harmonic_pole_damping : float or None
        Damping ratio of the pole pair, in (0, 1].
    u_max : float
        Amplifier saturation in control units, > 0; ``math.inf`` (the default) disables it.
    elastic_harmonic : bool
        Include ``G_e`` (needs the four harmonic parameters) or use ``F = u`` (False, default).

    Notes
    -----
    With ``wn**2 == b`` (the paper's actuator: ``K = k``) the static gain from control to ``v``
    is one.
    """

    b: float
    wn: float
    harmonic_zero: float | None = None
    harmonic_zero_damping: float | None = None
    harmonic_pole: float | None = None
    harmonic_pole_damping: float | None = None
    u_max: float = math.inf
    elastic_harmonic: bool = False

    def __post_init__(self) -> None:
        for name in ("b", "wn", "u_max"):
            value = getattr(self, name)
            if name == "u_max" and value == math.inf:
                continue
            _check_positive(name, value)
        if not isinstance(self.elastic_harmonic, (bool, np.bool_)):
            raise TypeError("elastic_harmonic must be a bool")
        if not self.elastic_harmonic:
            return
        for name in ("harmonic_zero", "harmonic_pole"):
            if getattr(self, name) is None:
                raise ValueError(f"{name} must be given (finite and > 0) when elastic_harmonic is true")
            _check_positive(name, getattr(self, name))
        for name in ("harmonic_zero_damping", "harmonic_pole_damping"):
            value = getattr(self, name)
            if value is None:
                raise ValueError(f"{name} must be given (in (0, 1]) when elastic_harmonic is true")
            _check_positive(name, value)
            if value > 1:
                raise ValueError(f"{name} must be in (0, 1], got {value!r}")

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


def _linear_matrices(params: PiezoParameters, stiffness: float, b: float | None = None) -> LinearPlant:
    """Build (A, B, C, D), ``stiffness`` multiplying ``x`` in ``x'' = b F - stiffness x + ...``.

    ``b`` overrides ``params.b`` (a gain mismatch without a copy of the parameters).
    """
    A = np.zeros((4, 4))
    B = np.zeros((4, 2))
    b = params.b if b is None else b
    wn = params.wn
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


def linearize(params: PiezoParameters, hysteresis_slope: float = 0.0) -> LinearPlant:
    """Small-signal linearization of the actuator, input ``u`` (control units), output ``x``.

    Parameters
    ----------
    params : PiezoParameters
        The actuator.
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
    if not isinstance(params, PiezoParameters):
        raise TypeError("params must be a PiezoParameters")
    if not math.isfinite(hysteresis_slope) or hysteresis_slope <= -1:
        raise ValueError(f"hysteresis_slope must be finite and > -1, got {hysteresis_slope!r}")
    full = _linear_matrices(params, params.wn**2 / (1.0 + hysteresis_slope))
    return LinearPlant(A=full.A, B=full.B[:, :1].copy(), C=full.C, D=full.D[:, :1].copy())


def linearize_ss(params: PiezoParameters, hysteresis_slope: float = 0.0):
    """The small-signal linearization as a python-control ``StateSpace`` (input 'u', output 'y').

    Parameters
    ----------
    params : PiezoParameters
        The actuator.
    hysteresis_slope : float, default 0
        Local slope of the Preisach operator (see :func:`linearize`).

    Returns
    -------
    control.StateSpace
        States ``e1, e2, x, xdot``.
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

    Attributes
    ----------
    dt : float
        The substep in s, > 0.
    Ad : numpy.ndarray, shape (4, 4)
        ``exp(A dt)`` on the states ``[e1, e2, x, x']`` of :class:`LinearPlant`.
    Bd : numpy.ndarray, shape (4, 2)
        Held-input matrices: column 0 for the actuator input ``u``, column 1 for the
        hysteresis input ``w``.
    """

    dt: float
    Ad: np.ndarray
    Bd: np.ndarray


def discretize(params: PiezoParameters, dt: float) -> DiscretePlant:
    """Exact ZOH discretization of the linear part (inputs ``u`` and hysteresis ``w``) over ``dt``.

    Parameters
    ----------
    params : PiezoParameters
        The actuator; its linear part (stiffness ``wn^2`` on ``x``) is discretized.
    dt : float
        Substep in seconds, > 0.

    Returns
    -------
    DiscretePlant

    Raises
    ------
    TypeError
        ``params`` is not a :class:`PiezoParameters`.
    ValueError
        ``dt`` is not finite and > 0.
    """
    if not isinstance(params, PiezoParameters):
        raise TypeError("params must be a PiezoParameters")
    _check_positive("dt", dt)
    return _zoh(params, params.b, dt)


def _zoh(params: PiezoParameters, b: float, dt: float) -> DiscretePlant:
    # discretize() with the input gain b in place of params.b (no validation: callers did it)
    lin = _linear_matrices(params, params.wn**2, b)
    n, m = lin.B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = lin.A * dt
    M[:n, n:] = lin.B * dt
    E = scipy.linalg.expm(M)
    return DiscretePlant(dt=float(dt), Ad=E[:n, :n].copy(), Bd=E[:n, n:].copy())
