"""Feedback loops of a two-input controller ``u = C_r r - C_y y`` around a SISO plant.

The controller is any python-control LTI system with inputs ``(r, y)`` and output ``u`` (an
LADRC design's ``controller_ss()``); the plant any SISO LTI from ``u`` to ``y``.  From them
:func:`loops` builds, as state-space systems sharing one closed-loop realization:

==========  ================================================  =====================
name        transfer function                                 signal path
==========  ================================================  =====================
``L``       ``C_y P``  (loop broken at the plant input)       --
``S``       ``1 / (1 + L)``                                   d -> plant input
``T``       ``L / (1 + L)``                                   d -> -u
``CS``      ``C_y S``  (noise to control)                     sensor noise n -> -u
``PS``      ``P S``  (input disturbance to output)            d -> y
``ry``      ``P C_r S``  (reference to output)                r -> y
``ru``      ``C_r S``  (reference to control)                 r -> u
==========  ================================================  =====================

with ``C_y`` = minus the controller's ``y -> u`` channel and ``C_r`` its ``r -> u`` channel.
For a discrete controller (``dt = h``) a continuous plant is discretized by zero-order hold at
``h``; ``extra_delay`` samples of computation delay can be inserted at the controller output.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from analysis._scaling import (
    NormalizedSISO,
    balance,
    integrators,
    natural_frequencies,
    pole_scale,
    ss_arrays,
    zoh,
)
from analysis.reliability import (
    MAX_STATES,
    NumericallyUnreliableError,
    StabilityVerdict,
    check_grid_size,
    check_points_per_decade,
    check_states,
    spectrum_verdict,
)

__all__ = ["CHANNELS", "Loops", "discretize_zoh", "ideal_plant", "loops"]

#: the SISO transfer functions a :class:`Loops` holds, in plotting order
CHANNELS = ("L", "S", "T", "CS", "PS", "ry", "ru")


def ideal_plant(b: float, order: int):
    """The ideal LADRC plant ``b / s^n`` as a chain of integrators.

    Parameters
    ----------
    b : float
        High-frequency gain, finite and non-zero.
    order : int
        Number of integrators, ``1 <= order <= MAX_STATES``
        (:data:`analysis.reliability.MAX_STATES`).

    Returns
    -------
    control.StateSpace
        Input ``'u'``, output ``'y'``, states ``y, y', ..., y^(n-1)``, continuous.

    Raises
    ------
    ValueError
        ``order`` is not an integer in ``[1, MAX_STATES]``, or ``b`` is zero or not finite.
    """
    import control

    if (isinstance(order, bool) or not isinstance(order, (int, np.integer))
            or not 1 <= order <= MAX_STATES):
        raise ValueError(f"order must be an integer in [1, {MAX_STATES}], got {order!r}")
    b = float(b)
    if not np.isfinite(b) or b == 0:
        raise ValueError(f"b must be finite and non-zero, got {b}")
    n = int(order)
    A = np.diag(np.ones(n - 1), 1) if n > 1 else np.zeros((1, 1))
    B = np.zeros((n, 1))
    B[-1, 0] = b
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    return control.ss(A, B, C, np.zeros((1, 1)), inputs=["u"], outputs=["y"])


def discretize_zoh(plant, h: float):
    """Zero-order-hold discretization of a continuous SISO plant at sample time ``h``.

    Parameters
    ----------
    plant : control.StateSpace or control.TransferFunction
        Continuous plant.
    h : float
        Sample time in s, > 0.

    Returns
    -------
    control.StateSpace
        Discrete plant with ``dt = h``.

    Raises
    ------
    TypeError
        ``h`` is not a number, or ``plant`` is not a python-control LTI system.
    ValueError
        ``h`` is not finite and > 0, the plant is discrete or has more than
        :data:`analysis.reliability.MAX_STATES` states.
    """
    import control

    h = _check_h(h, "h")
    A, B, C, D, dt = ss_arrays(plant)
    if dt != 0:
        raise ValueError("discretize_zoh needs a continuous plant (dt = 0)")
    check_states(A.shape[0], what="the plant")
    Phi, Gam, Cd, Dd = zoh(A, B, C, D, h)
    return control.ss(Phi, Gam, Cd, Dd, h, inputs=["u"], outputs=["y"])


def _check_h(h, name):
    try:
        h = float(h)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {h!r}") from None
    if not np.isfinite(h) or h <= 0:
        raise ValueError(f"{name} must be finite and > 0, got {h}")
    return h


def _controller_channels(controller):
    """Split a controller into (A, B_r, B_y, C, D_r, D_y, dt) by input name or position."""
    import control

    if not isinstance(controller, (control.StateSpace, control.TransferFunction)):
        raise TypeError(
            "controller must be a python-control StateSpace or TransferFunction with inputs "
            f"(r, y) and output u, got {type(controller).__name__}"
        )
    if controller.ninputs != 2 or controller.noutputs != 1:
        raise ValueError(
            "controller must have 2 inputs (r, y) and 1 output (u), got "
            f"{controller.ninputs} inputs and {controller.noutputs} outputs"
        )
    labels = list(getattr(controller, "input_labels", []))
    if "r" in labels and "y" in labels:
        ir, iy = labels.index("r"), labels.index("y")
    else:
        ir, iy = 0, 1  # documented positional convention (r, y)
    if isinstance(controller, control.TransferFunction):
        # realize each channel separately (scaled), then stack: robust for wide coefficients
        parts = [ss_arrays(controller[0, i]) for i in (ir, iy)]
        dt = parts[0][4]
        A = _blkdiag(parts[0][0], parts[1][0])
        Br = np.vstack([parts[0][1], np.zeros((parts[1][0].shape[0], 1))])
        By = np.vstack([np.zeros((parts[0][0].shape[0], 1)), parts[1][1]])
        C = np.hstack([parts[0][2], parts[1][2]])
        return A, Br, By, C, parts[0][3], parts[1][3], dt
    A, B, C, D, dt = ss_arrays(controller)
    return A, B[:, [ir]], B[:, [iy]], C, D[:, [ir]], D[:, [iy]], dt


def _blkdiag(*mats):
    n = sum(m.shape[0] for m in mats)
    out = np.zeros((n, n))
    i = 0
    for m in mats:
        k = m.shape[0]
        out[i : i + k, i : i + k] = m
        i += k
    return out


@dataclass(frozen=True)
class Loops:
    """The transfer functions of one feedback loop (see the module docstring).

    Attributes
    ----------
    dt : float
        0 for continuous time, else the sample time (s).
    frequency_scale : float
        Frequency (rad/s) by which computations are normalized (``1/dt`` if discrete).
    extra_delay : int
        Samples of computation delay inserted at the controller output.
    plant_gain : float
        Factor applied to the plant (``b/b0`` mismatch studies), 1 nominally.
    controller, plant : control.StateSpace
        The controller as given (r, y -> u) and the plant as used (discretized if discrete,
        scaled by ``plant_gain``).
    L, S, T, CS, PS, ry, ru : control.StateSpace
        SISO loop transfer functions (``CHANNELS``).
    closed_loop : control.StateSpace
        Inputs ``r, d, n`` (reference, input disturbance, sensor noise); outputs
        ``y, u, ua`` (plant output, controller output, plant input ``u + d``).
    """

    dt: float
    frequency_scale: float
    extra_delay: int
    plant_gain: float
    controller: object = field(repr=False)
    plant: object = field(repr=False)
    L: object = field(repr=False)
    S: object = field(repr=False)
    T: object = field(repr=False)
    CS: object = field(repr=False)
    PS: object = field(repr=False)
    ry: object = field(repr=False)
    ru: object = field(repr=False)
    closed_loop: object = field(repr=False)
    _plant_continuous: object = field(repr=False, compare=False, default=None)

    @property
    def discrete(self) -> bool:
        """True for a sampled-data (discrete-time) loop."""
        return self.dt > 0

    @property
    def integrators(self) -> int:
        """Net poles of the loop ``L`` at ``s = 0`` (``z = 1``), from its low-frequency slope
        (an LADRC on ``b/s^n`` has ``n + 1``)."""
        return integrators(self.normalized("L"))

    @property
    def nyquist_rad_s(self) -> float:
        """Nyquist frequency ``π/dt`` (rad/s); ``inf`` for continuous time."""
        return np.pi / self.dt if self.dt > 0 else np.inf

    def closed_loop_poles(self) -> np.ndarray:
        """Closed-loop poles, computed on the normalized, balanced realization.

        Returns
        -------
        ndarray of complex
            s-plane poles in rad/s (continuous) or z-plane poles (discrete).  How far they
            can be trusted is :meth:`stability`'s ``uncertainty``.
        """
        p = self._cl_normalized_poles
        return p * self.frequency_scale if self.dt == 0 else p.copy()

    @functools.cached_property
    def _cl_normalized_poles(self) -> np.ndarray:
        p = self._verdict.poles
        return p / self.frequency_scale if self.dt == 0 else p

    def stability(self) -> StabilityVerdict:
        """Closed-loop stability from the closed-loop poles, with its reliability.

        Continuous: stable when every pole has ``Re(λ)/ws < -1e-10``; discrete: when
        ``|z| < 1 - 1e-13`` (tolerances cover round-off only).  The verdict is trusted only
        when the poles' abscissa (radius) stays on its side of the boundary under equivalent
        realizations and one-ulp perturbations (:func:`analysis.reliability.spectrum_verdict`).

        Returns
        -------
        StabilityVerdict
            ``stable`` is None when the eigenvalues do not decide stability.
        """
        return self._verdict

    @functools.cached_property
    def _verdict(self) -> StabilityVerdict:
        A = np.asarray(self.closed_loop.A, dtype=float).reshape(self.closed_loop.nstates, -1)
        if self.dt == 0:
            A = A / self.frequency_scale
        return spectrum_verdict(A, self.dt, self.frequency_scale)

    def is_stable(self) -> bool:
        """Closed-loop stability as a bool (see :meth:`stability`).

        Returns
        -------
        bool
            True when the closed loop is asymptotically stable.

        Raises
        ------
        NumericallyUnreliableError
            The closed-loop eigenvalues do not decide stability (the reason is given).
        """
        v = self._verdict
        if not v.reliable:
            raise NumericallyUnreliableError(v.reason)
        return bool(v.stable)

    def normalized(self, name: str) -> NormalizedSISO:
        """The normalized, balanced evaluator of channel ``name`` (cached).

        Parameters
        ----------
        name : str
            One of ``CHANNELS``.

        Returns
        -------
        NormalizedSISO
            Evaluator in normalized frequency (see :mod:`analysis._scaling`).

        Raises
        ------
        ValueError
            ``name`` is not one of ``CHANNELS``.
        """
        cache = self._evaluators
        if name not in cache:
            if name not in CHANNELS:
                raise ValueError(f"channel must be one of {CHANNELS}, got {name!r}")
            A, B, C, D, dt = ss_arrays(getattr(self, name))
            cache[name] = NormalizedSISO(A, B, C, D, dt, self.frequency_scale)
        return cache[name]

    @functools.cached_property
    def _evaluators(self) -> dict:
        return {}

    def frequency_response(self, name: str, w) -> np.ndarray:
        """Complex frequency response of channel ``name`` at ``w`` (rad/s).

        Parameters
        ----------
        name : str
            One of ``CHANNELS``.
        w : array_like
            Frequencies in rad/s (>= 0; at most ``π/dt`` for discrete loops).

        Returns
        -------
        ndarray of complex
            The response at each frequency (``inf`` exactly at a pole).

        Raises
        ------
        ValueError
            ``name`` is not a channel, or ``w`` exceeds ``π/dt`` for a discrete loop.
        """
        w = np.atleast_1d(np.asarray(w, dtype=float))
        if self.dt > 0 and np.any(w > np.pi / self.dt * (1 + 1e-12)):
            raise ValueError(
                f"w must be <= the Nyquist frequency pi/dt = {np.pi / self.dt:.6g} rad/s"
            )
        return self.normalized(name)(w)

    def frequency_grid(self, points_per_decade: int = 200) -> np.ndarray:
        """A log frequency grid (rad/s) covering every pole and zero of the loop.

        Spans the non-zero pole/zero magnitudes of ``L`` and of the closed loop by three
        decades either side (up to ``π/dt`` for discrete loops) and is refined around lightly
        damped poles/zeros so that resonance peaks are not stepped over.

        Parameters
        ----------
        points_per_decade : int, optional
            Density of the uniform log part, in ``[MIN_POINTS_PER_DECADE,
            MAX_POINTS_PER_DECADE]`` (:mod:`analysis.reliability`); default 200.

        Returns
        -------
        ndarray
            Increasing frequencies in rad/s, at most ``MAX_GRID_POINTS`` of them.

        Raises
        ------
        TypeError
            ``points_per_decade`` is not an integer.
        ValueError
            ``points_per_decade`` is out of range, or the grid would exceed
            ``MAX_GRID_POINTS`` (the message gives the largest density allowed).
        NumericallyUnreliableError
            The poles or zeros of the loop cannot be computed (eigenvalue solver failure).
        """
        return self.normalized("L").to_rad_s(self._grid_x(points_per_decade))

    def _grid_x(self, points_per_decade: int = 200) -> np.ndarray:
        points_per_decade = check_points_per_decade(points_per_decade)
        ev = self.normalized("L")
        try:
            roots = np.concatenate([ev.poles(), ev.zeros(), self._cl_normalized_poles])
        except np.linalg.LinAlgError as exc:
            raise NumericallyUnreliableError(
                f"the poles and zeros of the loop L cannot be computed ({exc})") from exc
        mag, zeta = natural_frequencies(roots, self.dt)
        if mag.size:
            lo, hi = mag.min() / 1e3, mag.max() * 1e3
        else:
            lo, hi = 1e-3, 1e3
        lo = min(lo, 1e-3)
        if self.dt > 0:
            hi = np.pi
            lo = min(lo, 1e-3 * np.pi)
        else:
            hi = max(hi, 1e3)
        ndec = np.log10(hi / lo)
        light = [(wn, z) for wn, z in zip(mag, zeta) if abs(z) < 0.3 and lo < wn < hi]
        count = check_grid_size(points_per_decade, ndec, extra=64 * len(light))
        x = np.geomspace(lo, hi, count)
        extra = []
        for wn, z in light:
            # an even count never lands exactly on the root
            band = wn * (1.0 + max(abs(z), 1e-6) * np.linspace(-8.0, 8.0, 64))
            extra.append(band[(band > lo) & (band < hi)])
        if extra:
            x = np.unique(np.concatenate([x, *extra]))
        if self.dt > 0:
            x[-1] = np.pi
        return x

    def with_plant_gain(self, rho: float) -> Loops:
        """The same loop with the plant multiplied by ``rho`` (``b/b0`` mismatch).

        Parameters
        ----------
        rho : float
            Factor relative to the plant originally given (not cumulative), finite and > 0.

        Returns
        -------
        Loops

        Raises
        ------
        ValueError
            ``rho`` is not finite and > 0.
        """
        rho = float(rho)
        if not np.isfinite(rho) or rho <= 0:
            raise ValueError(f"plant gain factor rho must be finite and > 0, got {rho}")
        return _build(
            self.controller,
            self.plant,
            dt=self.dt,
            extra_delay=self.extra_delay,
            frequency_scale=self.frequency_scale,
            plant_gain=rho,
            base_gain=self.plant_gain,
            plant_continuous=self._plant_continuous,
        )


def loops(controller, plant, *, extra_delay: int = 0, frequency_scale: float | None = None):
    """Build the :class:`Loops` of a controller ``(r, y) -> u`` around a plant ``u -> y``.

    Parameters
    ----------
    controller : control.StateSpace or control.TransferFunction
        Two inputs, one output.  Inputs are taken by label ``'r'`` and ``'y'`` when present,
        else in the order ``(r, y)``.  Continuous (``dt = 0``) or discrete (``dt = h > 0``).
    plant : control.StateSpace or control.TransferFunction
        SISO plant.  A continuous plant under a discrete controller is discretized by
        zero-order hold at the controller's ``h``; a discrete plant must have ``dt = h``.
    extra_delay : int, optional
        Samples of computation delay (``z^-extra_delay``) at the controller output;
        discrete controllers only.  Each sample is one state: at most
        ``MAX_STATES - (plant states + controller states)``
        (:data:`analysis.reliability.MAX_STATES`).  Default 0.
    frequency_scale : float, optional
        Normalization frequency in rad/s for continuous loops (e.g. ω_c).  Default: the
        geometric mean magnitude of the non-zero closed-loop poles.

    Returns
    -------
    Loops

    Raises
    ------
    TypeError
        ``controller`` or ``plant`` is not a python-control LTI system, or ``extra_delay``
        is not an integer.
    ValueError
        Wrong numbers of inputs/outputs, mismatched sample times, ``extra_delay`` out of
        range (or given with a continuous controller), ``frequency_scale`` not finite and
        > 0, an improper plant, or a loop with more than ``MAX_STATES`` states.
    """
    import control

    if isinstance(extra_delay, bool) or not isinstance(extra_delay, (int, np.integer)):
        raise TypeError(f"extra_delay must be an int >= 0 (samples), got {extra_delay!r}")
    if not isinstance(plant, (control.StateSpace, control.TransferFunction)):
        raise TypeError(
            f"plant must be a python-control StateSpace or TransferFunction, got "
            f"{type(plant).__name__}"
        )
    if plant.ninputs != 1 or plant.noutputs != 1:
        raise ValueError(
            f"plant must be SISO (u -> y), got {plant.noutputs} outputs x {plant.ninputs} inputs"
        )
    Ac, *_, cdt = _controller_channels(controller)
    Ap, _, _, _, pdt = ss_arrays(plant)
    check_states(Ac.shape[0] + Ap.shape[0], what="the loop (plant + controller)")
    top = MAX_STATES - Ac.shape[0] - Ap.shape[0]
    if extra_delay < 0 or (cdt > 0 and extra_delay > top):
        raise ValueError(
            f"extra_delay must be an int in [0, {top}] samples for this loop (each sample is "
            f"one state; plant {Ap.shape[0]} + controller {Ac.shape[0]} states, at most "
            f"{MAX_STATES} in all), got {extra_delay}")
    plant_cont = None
    if cdt == 0:
        if pdt != 0:
            raise ValueError("a continuous controller needs a continuous plant (plant dt = 0)")
        if extra_delay:
            raise ValueError(
                "extra_delay is in samples and needs a discrete controller (dt = h > 0); "
                "got a continuous controller"
            )
    elif pdt == 0:
        plant_cont = plant
        plant = discretize_zoh(plant, cdt)
    elif not np.isclose(pdt, cdt, rtol=1e-12, atol=0):
        raise ValueError(f"plant dt = {pdt} differs from the controller dt = {cdt}")
    if frequency_scale is not None:
        frequency_scale = float(frequency_scale)
        if not np.isfinite(frequency_scale) or frequency_scale <= 0:
            raise ValueError(f"frequency_scale must be finite and > 0, got {frequency_scale}")
    return _build(
        controller,
        plant,
        dt=cdt,
        extra_delay=int(extra_delay),
        frequency_scale=frequency_scale,
        plant_gain=1.0,
        base_gain=1.0,
        plant_continuous=plant_cont,
    )


def _build(controller, plant, *, dt, extra_delay, frequency_scale, plant_gain, base_gain,
           plant_continuous):
    import control

    Ac, Bcr, Bcy, Cc, Dcr, Dcy, _ = _controller_channels(controller)
    Ap, Bp, Cp, Dp, _ = ss_arrays(plant)
    g = plant_gain / base_gain  # the stored plant already carries base_gain
    Bp = Bp * g
    Dp = Dp * g
    # computation delay: u_applied(k) = u(k - m), as m extra controller states
    m = extra_delay
    if m:
        nc = Ac.shape[0]
        Ad = np.zeros((nc + m, nc + m))
        Ad[:nc, :nc] = Ac
        Ad[nc, :nc] = Cc[0]
        if m > 1:
            Ad[nc + 1 :, nc : nc + m - 1] = np.eye(m - 1)
        Bdr = np.vstack([Bcr, Dcr, np.zeros((m - 1, 1))])
        Bdy = np.vstack([Bcy, Dcy, np.zeros((m - 1, 1))])
        Cd = np.zeros((1, nc + m))
        Cd[0, -1] = 1.0
        Ac, Bcr, Bcy, Cc = Ad, Bdr, Bdy, Cd
        Dcr = np.zeros((1, 1))
        Dcy = np.zeros((1, 1))
    npl, nc = Ap.shape[0], Ac.shape[0]
    dcy, dp = float(Dcy[0, 0]), float(Dp[0, 0])
    den = 1.0 - dcy * dp
    if abs(den) < 1e-12:
        raise ValueError("the loop has an algebraic loop with 1 - D_c,y D_p = 0 (ill-posed)")
    E = 1.0 / den
    # plant input u_a = Fx x + Fw [r, d, n]
    Fx = E * np.hstack([dcy * Cp, Cc])
    Fw = E * np.array([[float(Dcr[0, 0]), 1.0, dcy]])
    Yx = np.hstack([Cp, np.zeros((1, nc))]) + dp * Fx
    Yw = dp * Fw
    Bp_ = np.vstack([Bp, np.zeros((nc, 1))])
    Bcy_ = np.vstack([np.zeros((npl, 1)), Bcy])
    Bcr_ = np.vstack([np.zeros((npl, 1)), Bcr])
    A = _blkdiag(Ap, Ac) + Bp_ @ Fx + Bcy_ @ Yx
    Bw = Bp_ @ Fw + Bcr_ @ np.array([[1.0, 0.0, 0.0]]) + Bcy_ @ (Yw + np.array([[0.0, 0.0, 1.0]]))
    Cy_out, Dy_out = Yx, Yw
    Cua, Dua = Fx, Fw
    Cu, Du = Fx, Fw - np.array([[0.0, 1.0, 0.0]])
    Ccl = np.vstack([Cy_out, Cu, Cua])
    Dcl = np.vstack([Dy_out, Du, Dua])
    cl = control.ss(A, Bw, Ccl, Dcl, dt, inputs=["r", "d", "n"], outputs=["y", "u", "ua"])

    def chan(out, inp, sign=1.0, name=None):
        return control.ss(A, Bw[:, [inp]], sign * Ccl[[out]], sign * Dcl[[out]][:, [inp]], dt,
                          name=name)

    S = chan(2, 1, name="S")  # d -> plant input
    T = chan(1, 1, -1.0, name="T")  # d -> -u
    CS = chan(1, 2, -1.0, name="CS")  # n -> -u
    PS = chan(0, 1, name="PS")  # d -> y
    ry = chan(0, 0, name="ry")
    ru = chan(1, 0, name="ru")
    # open loop L = C_y P, input at the plant input, output -u_y
    AL = np.block([[Ap, np.zeros((npl, nc))], [Bcy @ Cp, Ac]])
    BL = np.vstack([Bp, Bcy * dp])
    CL = -np.hstack([dcy * Cp, Cc])
    DL = np.array([[-dcy * dp]])
    L = control.ss(AL, BL, CL, DL, dt, name="L")
    plant_used = control.ss(Ap, Bp, Cp, Dp, dt, inputs=["u"], outputs=["y"])
    if frequency_scale is None:
        if dt > 0:
            frequency_scale = 1.0 / dt
        else:
            Ab, *_ = balance(A, Bw, Ccl, Dcl)
            try:
                frequency_scale = pole_scale(np.linalg.eigvals(Ab)) if A.shape[0] else 1.0
            except np.linalg.LinAlgError as exc:
                raise NumericallyUnreliableError(
                    "the closed-loop poles needed for the default frequency_scale cannot be "
                    f"computed ({exc}); give frequency_scale (rad/s, e.g. the design's ω_c)"
                ) from exc
    elif dt > 0:
        frequency_scale = 1.0 / dt
    return Loops(
        dt=float(dt),
        frequency_scale=float(frequency_scale),
        extra_delay=int(extra_delay),
        plant_gain=float(plant_gain),
        controller=controller,
        plant=plant_used,
        L=L,
        S=S,
        T=T,
        CS=CS,
        PS=PS,
        ry=ry,
        ru=ru,
        closed_loop=cl,
        _plant_continuous=plant_continuous,
    )
