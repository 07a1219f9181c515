"""Per-sample discrete LADRC for users who run their own loop: ``u = ctl.step(r, y)``.

Speed: one call costs about half a microsecond in plain CPython (see
``benchmarks/runtime_step.py``). The update equations are generated once per controller as
straight-line Python source from the design's numbers (``Phi``, ``Gamma``, ``L_c``, ``k``,
``b0``, all from the symbolic core), with the state in closure cells: no numpy, no loops,
no attribute look-ups inside ``step``. Zero matrix entries are skipped and unit entries are
not multiplied, so the arithmetic is the matrix-vector product written out.

Update at sample k (current estimator of Miklosovic, Radke & Gao 2006: correct with ``y(k)``,
control from the corrected estimate, predict with the APPLIED ``u``; the documentation's
conventions page states the same order for every discrete controller of the toolkit)::

    zhat = xpred + L_c (y - H xpred)                  # correct with y(k)
    v    = (k1 (r - zhat1) - k2 zhat2 - ... - zhat_{n+1}) / b0   (zhat1 -> y for p_on="measured")
    v    = (k1 (r - zhat1) + sum_{i>=2} (c_{i-1} r^(i-1) - k_i zhat_i) + c_n r^(n)
            - zhat_{n+1}) / b0                        # with r_derivatives = (r', ..., r^(n))
    o    = o g;  v = v + o                            # after a retune: the law's change decays
    u    = min(max(v, u_prev - du), u_prev + du)      # optional rate limit, du = rate_limit h
    u    = min(max(u, u_min), u_max)                  # optional limits
    xpred = Phi zhat + Gamma u                        # predict with the APPLIED u (anti-windup)

The feedforward coefficients ``c = [k1, ..., kn, 1]`` come from the symbolic core
(:func:`adrc_design.symbolic.feedforward_gains`): with exact derivatives the ideal loop's
r -> y map is 1. ``o`` is the retune offset (:meth:`LADRCController.retune`), ``g = exp(-wc h)``.

Non-finite input, the one policy of every implementation (this runtime, the exported C in double,
float and fixed point, and the fixed-point model): a sample with a NaN or infinite ``r``, ``y``,
reference derivative or ``u_applied`` is not used. The correction takes zero innovation
(``zhat = xpred``), the last applied ``u`` is held (returned, and predicted with), the status
word is :attr:`Status.NONFINITE_INPUT`; the state stays finite and the next finite sample
continues from it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ._validation import check_nonzero, check_positive, check_real

if TYPE_CHECKING:  # pragma: no cover
    from .design import LADRCDesign

__all__ = ["LADRCController", "Status"]


class Status:
    """Bits of the status word of the last sample (the exported C's ``PREFIX_SATURATED`` ... have
    these values; :attr:`LADRCController.status` is their OR).

    Attributes
    ----------
    SATURATED
        The amplitude limits ``u_min``/``u_max`` changed the control.
    RATE_LIMITED
        The rate limit changed the control.
    NONFINITE_INPUT
        An input was NaN or infinite: the sample was not used and ``u`` held.
    """

    SATURATED = 1
    RATE_LIMITED = 2
    NONFINITE_INPUT = 4


def _lit(x: float) -> str:
    """Exact float literal (repr round-trips), parenthesised so signs compose safely."""
    return f"({float(x)!r})"


def _sum_source(terms: list[tuple[str | None, str]]) -> str:
    """Source of ``c1 * v1 + c2 * v2 + ...`` (evaluated left to right in Python and in C).

    ``terms`` are (coefficient text, or None for a unit coefficient, variable). The exported C
    prints its update with these builders too, so that both evaluate the same operations in
    the same order.
    """
    parts = [v if c is None else f"{c} * {v}" for c, v in terms]
    return " + ".join(parts) if parts else "0.0"


def _affine(terms: list[tuple[float, str]]) -> str:
    """Source of ``sum(c * v)`` with literal coefficients, skipping zeros, not multiplying by one."""
    return _sum_source([(None if c == 1.0 else _lit(c), v) for c, v in terms if c != 0.0])


def _law_sources(k, b0, p_on, c_ff, zs, ds) -> tuple[str, str]:
    """Source of the control law without and with feedforward (the same text serves ``step``,
    ``retune`` and the exported C).

    ``k``, ``b0`` and ``c_ff`` (the feedforward coefficients, None for a unit one) are source
    text (literals or C names); ``zs``, ``ds`` the names of the estimate and the derivatives.
    """
    n = len(k)
    p_src = "(r - y)" if p_on == "measured" else f"(r - {zs[0]})"
    law = [f"{k[0]} * {p_src}"] + [f"{k[i]} * {zs[i]}" for i in range(1, n)] + [zs[n]]
    plain = f"({' - '.join(law)}) / {b0}"
    # u0 = k1 (r - z1) + sum_{i>=2} (c_{i-1} r^(i-1) - k_i z_i) + c_n r^(n), left to right
    ff = f"{k[0]} * {p_src}"
    for i in range(1, n):
        ff = f"({ff} + ({_sum_source([(c_ff[i], ds[i - 1])])} - {k[i]} * {zs[i]}))"
    ff = f"{ff} + {_sum_source([(c_ff[n], ds[n - 1])])}"
    return plain, f"({ff} - {zs[n]}) / {b0}"


def _generate_source(Phi, Gamma, H, L, k, b0, p_on, u_min, u_max, c_ff, du_max, decay) -> str:
    """Straight-line Python of ``step``, ``step_applied``, the law (for ``retune``) and the state.

    ``decay`` is the factor ``exp(-wc h)`` by which the retune offset shrinks per sample.
    """
    N = len(L)
    n = N - 1
    xs = [f"x{i}" for i in range(N)]
    zs = [f"z{i}" for i in range(N)]
    ds = [f"d{j}" for j in range(1, n + 1)]
    cells = ", ".join(xs + zs + ["u", "rl", "yl", "dl", "o", "st"])
    plain, ff = _law_sources([_lit(v) for v in k], _lit(b0), p_on,
                             [None if c == 1.0 else _lit(c) for c in c_ff], zs, ds)
    unpack = [
        "            try:",
        f"                {', '.join(ds)}, = r_derivatives",
        f"                fd = {' + '.join(f'({d} - {d})' for d in ds)}",
        "            except (TypeError, ValueError):",
        f"                raise ValueError('r_derivatives must be a sequence of the {n} reference "
        f"derivatives (r\\', ..., r^({n})) as real numbers, got ' + repr(r_derivatives)) from None",
    ]
    def predict(u_name):  # x = Phi z + Gamma u with the applied control named u_name
        return [f"        {xs[i]} = "
                + _affine([(Phi[i][j], zs[j]) for j in range(N)] + [(Gamma[i][0], u_name)])
                for i in range(N)]

    correct = [f"        e = y - ({_affine([(H[j], xs[j]) for j in range(N)])})"]
    correct += [f"        {zs[i]} = {xs[i]} + {_lit(L[i])} * e" for i in range(N)]
    lines = [
        "def make(x_init, z_init, u_init, r_init, y_init, d_init, o_init, st_init):",
        f"    {', '.join(xs)}, = x_init",
        f"    {', '.join(zs)}, = z_init",
        "    u = u_init",
        "    rl = r_init",
        "    yl = y_init",
        "    dl = d_init",
        "    o = o_init",
        "    st = st_init",
        "",
        "    def hold():",
        "        # a non-finite input: zero innovation, the last applied u held, time passes",
        f"        nonlocal {cells}",
        *(f"        {zs[i]} = {xs[i]}" for i in range(N)),
        "        if o:",
        f"            o = o * {_lit(decay)}",
        *predict("u"),
        f"        st = {Status.NONFINITE_INPUT}",
        "        return u",
        "",
        "    def step(r, y, r_derivatives=None):",
        f"        nonlocal {cells}",
        # one test per call: the check and the correction are written out in both branches
        "        if r_derivatives is None:",
        "            try:",
        "                if (r - r) + (y - y) != 0.0:",
        "                    return hold()",
        "            except TypeError:",
        "                raise TypeError('r and y must be real numbers, got ' + type(r).__name__ + "
        "' and ' + type(y).__name__) from None",
        *("    " + ln for ln in correct),
        f"            v = {plain}",
        "            dl = None",
        "        else:",
        *unpack,
        "            try:",
        "                if (r - r) + (y - y) + fd != 0.0:",
        "                    return hold()",
        "            except TypeError:",
        "                raise TypeError('r and y must be real numbers, got ' + type(r).__name__ + "
        "' and ' + type(y).__name__) from None",
        *("    " + ln for ln in correct),
        f"            v = {ff}",
        f"            dl = ({', '.join(ds)},)",
        "        if o:",
        f"            o = o * {_lit(decay)}",
        "            v = v + o",
        "        st = 0",
    ]
    # rate limit relative to the last applied u, then the amplitude limits; the comparisons
    # run on finite numbers only (non-finite inputs were held above)
    if du_max is not None:
        lines += [f"        if v > u + {_lit(du_max)}:", f"            v = u + {_lit(du_max)}",
                  f"            st = {Status.RATE_LIMITED}",
                  f"        elif v < u - {_lit(du_max)}:", f"            v = u - {_lit(du_max)}",
                  f"            st = {Status.RATE_LIMITED}"]
    if u_max is not None:
        lines += [f"        if v > {_lit(u_max)}:", f"            v = {_lit(u_max)}",
                  f"            st = st | {Status.SATURATED}"]
    if u_min is not None:
        lines += [f"        if v < {_lit(u_min)}:", f"            v = {_lit(u_min)}",
                  f"            st = st | {Status.SATURATED}"]
    lines += ["        u = v", "        rl = r", "        yl = y",
              *predict("v"),  # v == u here, a local: faster than the closure cell
              "        return v", ""]
    corr = [f"        {xs[i]} = {xs[i]} + {_lit(Gamma[i][0])} * e" for i in range(N)
            if Gamma[i][0] != 0.0]
    lines += [
        "    def step_applied(r, y, u_applied, r_derivatives=None):",
        f"        nonlocal {cells}",
        "        if r_derivatives is None:",
        "            fd = 0.0",
        "        else:",
        *unpack,
        "        try:",
        "            bad = (r - r) + (y - y) + (u_applied - u_applied) + fd != 0.0",
        "        except TypeError:",
        "            raise TypeError('r, y and u_applied must be real numbers') from None",
        "        if bad:",
        "            return hold()",
        "        # the prediction was made with u; the actuator applied u_applied",
        "        e = u_applied - u",
        *corr,
        "        u = u_applied",
        "        return step(r, y, r_derivatives)",
        "",
        "    def get():",
        f"        return ({', '.join(zs)},), ({', '.join(xs)},), u, rl, yl, dl, o, st",
        "",
        "    return step, step_applied, get",
        "",
        "",
        "def law(r, y, d, z):",
        f"    {', '.join(zs)}, = z",
        "    if d is None:",
        f"        return {plain}",
        f"    {', '.join(ds)}, = d",
        f"    return {ff}",
    ]
    return "\n".join(lines) + "\n"


class LADRCController:
    """Per-sample discrete LADRC (current estimator) with optional output and rate limits.

    Parameters
    ----------
    design : LADRCDesign
        A discrete design (``design.h`` set).
    u_min, u_max : float, optional
        Output limits; ``u_min < u_max`` when both are given. The observer is fed the
        applied (limited) ``u``, which is LADRC's anti-windup.
    rate_limit : float, optional
        Largest rate of change of the applied control, control units per second (> 0): the
        control moves at most ``rate_limit * h`` per sample from the last applied value
        (before the amplitude limits). The observer is fed the applied value.

    Raises
    ------
    TypeError
        ``design`` is not an :class:`~adrc_design.design.LADRCDesign`, or a limit is not a
        real number.
    ValueError
        The design is continuous (``h`` is None), a limit is not finite, ``u_min >= u_max``
        or ``rate_limit <= 0``.

    Attributes
    ----------
    step : callable
        ``step(r, y, r_derivatives=None) -> u``: one sample (floats in, float out);
        ``r_derivatives`` = ``(r', ..., r^(n))`` adds the reference feedforward
        ``u0 = sum_i k_i (r^(i-1) - z_i) + r^(n)`` (None: the law without it). Every input
        is checked before the state changes (a wrong ``r_derivatives`` raises ValueError, a
        non-number ``r``/``y`` TypeError); a non-finite input holds the sample (module
        docstring) and sets :attr:`status`.
    step_applied : callable
        ``step_applied(r, y, u_applied, r_derivatives=None) -> u``: as ``step``, for a loop
        whose actuator did not apply the last returned ``u`` (an external limiter, a manual
        override): ``u_applied`` is what it applied since the previous sample. The prediction
        made with the returned ``u`` is corrected first, ``xpred += Gamma (u_applied - u)``,
        and the rate limit starts from ``u_applied``. With ``u_applied`` equal to the last
        returned ``u`` it is ``step``, to the last bit.

    Notes
    -----
    The implemented update equals :meth:`LADRCDesign.controller_ss` without limits
    (its state is :attr:`z_pred`); the tests check that the closed loop with an exact ZOH
    plant has the designed eigenvalues.

    Examples
    --------
    One sample of the paper's design with the amplifier limits of the paper scenario:

    >>> from adrc_design import LADRCDesign
    >>> ctl = LADRCDesign(order=2, b0=1.78e10, wo=4e7 / 3, h=10e-9).runtime(u_min=-1.0, u_max=1.0)
    >>> u = ctl.step(1e-4, 0.0)            # r(k), y(k) -> u(k)
    >>> ctl.u == u and -1.0 <= u <= 1.0
    True

    A large error saturates; the observer is fed the limited value, the status says so:

    >>> from adrc_design.runtime import Status
    >>> ctl.step(1.0, 0.0), ctl.status == Status.SATURATED
    (1.0, True)

    A NaN measurement is not used: the last applied control is held.

    >>> ctl.step(1.0, float("nan")), ctl.status == Status.NONFINITE_INPUT
    (1.0, True)

    With the reference derivatives, the feedforward law (``r'``, ``r''`` for n = 2):

    >>> ctl.reset()
    >>> u_ff = ctl.step(1e-4, 0.0, (10.0, -3e5))

    Without limits the update is the discrete state space of ``controller_matrices()``,
    whose state is :attr:`z_pred`:

    >>> import numpy as np
    >>> design = LADRCDesign(order=2, b0=1.0, wo=30.0, wc=10.0, h=1e-3)
    >>> ctl = design.runtime()
    >>> A, B, C, D = design.controller_matrices()
    >>> x = np.zeros(3)
    >>> for r, y in [(1.0, 0.0), (1.0, 0.01), (1.0, 0.03)]:
    ...     u = ctl.step(r, y)
    ...     assert np.isclose(u, (C @ x + D @ [r, y]).item(), rtol=1e-12, atol=0.0)
    ...     x = A @ x + B @ [r, y]
    >>> bool(np.allclose(ctl.z_pred, x, rtol=1e-12, atol=0.0))
    True
    """

    def __init__(self, design: "LADRCDesign", u_min: float | None = None, u_max: float | None = None,
                 rate_limit: float | None = None):
        from .design import LADRCDesign

        if not isinstance(design, LADRCDesign):
            raise TypeError(f"design must be an LADRCDesign, got {type(design).__name__}")
        if design.h is None:
            raise ValueError("design.h must be a finite float > 0 for a runtime controller, got None")
        if u_min is not None:
            u_min = check_real("u_min", u_min, what="None or a finite float")
        if u_max is not None:
            u_max = check_real("u_max", u_max, what="None or a finite float")
        if u_min is not None and u_max is not None and not u_min < u_max:
            raise ValueError(f"u_min must be < u_max, got u_min={u_min}, u_max={u_max}")
        if rate_limit is not None:
            rate_limit = check_positive("rate_limit", rate_limit)
        self._u_min = u_min
        self._u_max = u_max
        self._rate_limit = rate_limit
        self._build(design)
        self.reset()

    def _build(self, design: "LADRCDesign", decay: float | None = None) -> None:
        """Generate and compile the update of ``design`` (the state is set by the caller).

        ``decay``: factor of the retune offset per sample (default ``exp(-wc h)``).
        """
        dm = design.discrete_matrices()
        du = None if self._rate_limit is None else self._rate_limit * design.h
        src = _generate_source(
            dm.Phi.tolist(), dm.Gamma.tolist(), dm.H[0].tolist(), design.beta_current.tolist(),
            design.k.tolist(), design.b0, design.p_on, self._u_min, self._u_max,
            design.feedforward_gains.tolist(), du,
            math.exp(-design.wc * design.h) if decay is None else decay,
        )
        ns: dict = {}
        exec(compile(src, f"<LADRCController order {design.order}>", "exec"), ns)  # noqa: S102
        self._decay = decay
        self._design = design
        self._source = src
        self._make = ns["make"]
        self._law = ns["law"]

    #: the number type of the state (a model of the exported float C runs the same code on
    #: ``numpy.float32``)
    _real = float

    def _install(self, x, z, u, r, y, d, o=0.0, st=0) -> None:
        f = self._real
        self.step, self.step_applied, self._get = self._make(
            tuple(f(v) for v in x), tuple(f(v) for v in z), f(u), f(r), f(y),
            None if d is None else tuple(f(v) for v in d), f(o), int(st))

    # ------------------------------------------------------------------ state
    def reset(self, z0=None, *, y: float | None = None, u: float | None = None) -> None:
        """Restart: from an estimate ``z0`` (zeros by default), or bumplessly from ``y`` and ``u``.

        ``reset()`` / ``reset(z0)``: estimate and prediction ``z0``, last ``u`` 0.
        ``reset(y=y0, u=u0)``: a bumpless start on a plant at rest at ``y0`` holding ``u0``
        (e.g. a manual mode): the estimate ``[y0, 0, ..., 0, f]`` with the disturbance estimate
        ``f = -b0 u0`` (the input that holds the plant still cancels it), the prediction equal
        to it (zero innovation at the next sample) and the last applied control ``u0`` (the
        rate limit starts from it). The next :meth:`step` with ``r = y = y0`` returns ``u0``
        (to the last bit: exactly, unless no float ``f`` makes ``-f / b0`` round to it).
        Either way the retune offset and the status are cleared.

        Parameters
        ----------
        z0 : array_like, shape (n+1,), optional
            Initial state estimate ``[y, y', ..., f]``; the first :meth:`step` corrects it
            with the first measurement.
        y : float, optional
            Bumpless start: the measured output at rest (needs ``u`` too).
        u : float, optional
            Bumpless start: the control being applied, within the limits.

        Raises
        ------
        ValueError
            ``z0`` has the wrong shape or is not finite; ``y``/``u`` not finite, given without
            each other or together with ``z0``, or ``u`` outside ``[u_min, u_max]``.
        TypeError
            ``z0`` is not an array of real numbers, or ``y``/``u`` not real numbers.

        Examples
        --------
        >>> from adrc_design import LADRCDesign
        >>> ctl = LADRCDesign(order=1, b0=1.0, wo=20.0, wc=5.0, h=1e-3).runtime()
        >>> _ = ctl.step(1.0, 0.0)
        >>> ctl.reset([0.5, 0.0])
        >>> ctl.z.tolist(), ctl.u
        ([0.5, 0.0], 0.0)
        >>> ctl.reset(y=0.2, u=0.3)       # bumpless: at rest at 0.2 holding 0.3
        >>> ctl.step(0.2, 0.2)
        0.3
        """
        N = self._design.order + 1
        if y is not None or u is not None:
            if z0 is not None:
                raise ValueError("reset takes z0 or (y, u), not both")
            if y is None or u is None:
                raise ValueError("a bumpless reset needs both y and u")
            y = check_real("y", y)
            u = check_real("u", u)
            if (self._u_min is not None and u < self._u_min) or (self._u_max is not None and u > self._u_max):
                raise ValueError(f"u must lie within the limits [{self._u_min}, {self._u_max}], got {u}")
            zb = [y] + [0.0] * (N - 2) + [self._holding_disturbance(u)]
            self._install(zb, zb, u, y, y, None)
            return
        if z0 is None:
            vals = (0.0,) * N
        else:
            arr = np.asarray(z0)
            if arr.shape != (N,):
                raise ValueError(f"z0 must have shape ({N},), got {arr.shape}")
            if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
                raise TypeError(f"z0 must be real numbers, got dtype {arr.dtype}")
            if not np.all(np.isfinite(arr)):
                raise ValueError("z0 must be finite (no NaN or inf)")
            vals = tuple(float(v) for v in arr)
        self._install(vals, vals, 0.0, 0.0, 0.0, None)

    def _holding_disturbance(self, u: float) -> float:
        """``f`` with ``-f / b0`` as close to ``u`` as floats allow (usually equal).

        ``f = -b0 u`` up to rounding; the neighbours of that float within 4 units in the last
        place are tried and the one whose law (at rest: ``(0 - f) / b0``, as the generated
        code computes it) gives ``u``, or the nearest value, is kept (when one step of ``f``
        moves the quotient by more than one unit of ``u``, ``u`` itself may be out of reach).
        """
        real = self._real
        nextafter = math.nextafter if real is float else np.nextafter
        b0, u = real(self._design.b0), real(u)
        f0 = -(b0 * u)
        best, err = f0, abs((0.0 - f0) / b0 - u)
        for direction in (real(-math.inf), real(math.inf)):
            f = f0
            for _ in range(4):
                if err == 0.0:
                    return best
                f = nextafter(f, direction)
                e = abs((0.0 - f) / b0 - u)
                if e < err:
                    best, err = f, e
        return best

    def retune(self, wo: float | None = None, wc: float | None = None, b0: float | None = None, *,
               tau: float | None = None) -> None:
        """Change the bandwidths or ``b0`` online; the control continues smoothly.

        What is kept: the estimate ``zhat`` (``y``, its derivatives and the total disturbance
        ``f``: they estimate physical quantities, which a retune does not change), the
        prediction for the next sample, the last applied ``u`` (the rate limit's start), the
        last inputs. A change of ``b0`` turns ``f`` into ``f + (b0 - b0_new) u`` (the same
        ``y^(n) = f + b0 u``; the prediction is unchanged). What changes at once: the gains
        ``k``, ``b0``, the observer gains (the new ``wo`` acts from the next correction) and
        the decay factor ``g = exp(-h / tau)``. What decays: the difference ``delta`` between
        the old law (with its own offset) and the new one at the last sample's inputs and
        estimate is carried as an offset, ``u(k) = law_new(k) + delta g^k`` for the k-th
        sample after the call. So ``u`` does not jump: at the k-th sample it has left the
        course the old controller would have taken by about ``|delta| (1 - g^k)`` (the
        offset's decay; the new gains add their own reaction to the state as it moves). The
        change is not absorbed into ``f``: that would corrupt the next prediction
        (``Delta u ~ -k2 h Delta f / b0`` at the next sample) while the observer re-estimates
        ``f`` at its own, faster bandwidth.

        How large ``delta`` is depends on the state: in a high-gain loop the law's terms nearly
        cancel, and new gains at the old state ask for much more. The offset is an input the
        observer knows (it is part of the applied ``u``), so the new loop's dynamics and
        disturbance rejection act at once; ``tau`` sets only how fast the loop's operating
        point moves to the new law's (a tracking error needs an acceleration ``~ Delta e /
        tau^2`` to move): the default ``1 / wc_new`` is the new loop's own time scale; a
        longer ``tau`` blends more gently.

        Parameters
        ----------
        wo : float, optional
            New observer bandwidth in rad/s (> 0); default: unchanged.
        wc : float, optional
            New controller bandwidth in rad/s (> 0); default: unchanged (also when only
            ``wo`` changes).
        b0 : float, optional
            New gain estimate (finite, nonzero); default: unchanged.
        tau : float, optional
            Decay time of the offset in s (> 0); default ``1 / wc`` of the new design.

        Raises
        ------
        TypeError, ValueError
            A value of the wrong type or out of the documented range (named); the controller
            is then unchanged.

        Examples
        --------
        >>> from adrc_design import LADRCDesign
        >>> ctl = LADRCDesign(order=2, b0=2.0, wo=300.0, wc=100.0, h=1e-3).runtime()
        >>> for k in range(20):
        ...     u = ctl.step(1.0, 0.01 * k)
        >>> ctl.retune(wc=50.0)
        >>> ctl.design.wc, ctl.u == u, ctl.offset != 0.0
        (50.0, True, True)
        """
        changes = {}
        if wo is not None:
            changes["wo"] = check_positive("wo", wo)
        if wc is not None:
            changes["wc"] = check_positive("wc", wc)
        if b0 is not None:
            changes["b0"] = check_nonzero("b0", b0)
        new = self._design.replace(**changes)
        tau = 1.0 / new.wc if tau is None else check_positive("tau", tau)
        decay = math.exp(-new.h / tau)
        if not decay < 1.0:
            raise ValueError(f"tau must be a finite float > 0 short enough that exp(-h / tau) < 1 "
                             f"(h = {new.h!r} s), got {tau!r}")
        self._check_retuned(new)
        zs, xs, u, r, y, d, o, st = self._get()
        old_law = self._law
        v_old = old_law(r, y, d, zs) + o
        n = new.order
        # the same y^(n) = f + b0 u with the new b0; the prediction's f row follows
        f = zs[n] + (self._design.b0 - new.b0) * u
        z_new = list(zs[:n]) + [f]
        x_new = list(xs[:n]) + [f]
        self._build(new, decay)
        offset = v_old - self._law(r, y, d, z_new)
        self._install(x_new, z_new, u, r, y, d, offset, st)

    def set_rate_limit(self, rate_limit: float | None) -> None:
        """Set (or remove: None or +inf) the rate limit; the state is kept.

        Parameters
        ----------
        rate_limit : float or None
            Largest ``|du/dt|`` in control units per second (> 0).

        Raises
        ------
        TypeError, ValueError
            Not None, +inf or a finite float > 0.
        """
        if rate_limit is not None and not (isinstance(rate_limit, float) and rate_limit == math.inf):
            rate_limit = check_positive("rate_limit", rate_limit)
        else:
            rate_limit = None
        state = self._get()
        self._rate_limit = rate_limit
        self._build(self._design, self._decay)
        self._install(*state[1::-1], *state[2:])

    def _check_retuned(self, design: "LADRCDesign") -> None:
        """Refuse a retuned design whose coefficients are not normal numbers of the state type."""
        dm = design.discrete_matrices()
        n = design.order
        coefs = (("L", design.beta_current.tolist()), ("k", design.k.tolist()),
                 ("Gamma", dm.Gamma[:n, 0].tolist()), ("b0", [design.b0]))
        tiny = float(np.finfo(self._real).tiny)
        big = float(np.finfo(self._real).max)
        for name, vs in coefs:
            for v in vs:
                if not tiny <= abs(v) <= big:
                    raise ValueError(f"retune: the coefficient {name} = {v!r} of the new design is "
                                     f"not a normal {np.dtype(self._real).name} number")

    @property
    def z(self) -> np.ndarray:
        """Current estimate ``zhat(k) = [y, y', ..., y^(n-1), f]`` (a copy)."""
        return np.array(self._get()[0])

    @property
    def z_pred(self) -> np.ndarray:
        """Prediction for the next sample, ``Phi zhat + Gamma u`` (the controller_ss state; a copy)."""
        return np.array(self._get()[1])

    @property
    def u(self) -> float:
        """Last applied (limited) control; 0.0 after :meth:`reset` (``u0`` after ``reset(y=, u=)``)."""
        return self._get()[2]

    @property
    def offset(self) -> float:
        """Retune offset added to the law, shrinking by ``exp(-wc h)`` per sample (0.0 without retune)."""
        return self._get()[6]

    @property
    def status(self) -> int:
        """Status word of the last sample: an OR of the :class:`Status` bits (0 after :meth:`reset`)."""
        return self._get()[7]

    @property
    def design(self) -> "LADRCDesign":
        """The design this controller implements."""
        return self._design

    @property
    def u_min(self) -> float | None:
        """Lower output limit (None: unlimited)."""
        return self._u_min

    @property
    def u_max(self) -> float | None:
        """Upper output limit (None: unlimited)."""
        return self._u_max

    @property
    def rate_limit(self) -> float | None:
        """Largest ``|du/dt|`` of the applied control in control units per s (None: unlimited)."""
        return self._rate_limit

    @property
    def source(self) -> str:
        """The generated Python source of the update (for inspection)."""
        return self._source

    def __repr__(self) -> str:
        d = self._design
        return (
            f"LADRCController(order={d.order}, b0={d.b0!r}, wo={d.wo!r}, wc={d.wc!r}, h={d.h!r}, "
            f"p_on={d.p_on!r}, controller_tuning={d.controller_tuning!r}, u_min={self._u_min!r}, "
            f"u_max={self._u_max!r}, rate_limit={self._rate_limit!r})"
        )
