"""Per-sample discrete LADRC for users who run their own loop: ``u = ctl.step(r, y)``.

Speed: one call costs about a microsecond in plain CPython (see
``benchmarks/runtime_step.py``). The update equations are generated once per controller as
straight-line Python source from the design's numbers (``Phi``, ``Gamma``, ``L_c``, ``k``,
``b0``, all from the symbolic core), with the state in closure cells: no numpy, no loops,
no attribute look-ups inside ``step``. Zero matrix entries are skipped and unit entries are
not multiplied, so the arithmetic is the matrix-vector product written out.

Update at sample k (current estimator of Miklosovic, Radke & Gao 2006: correct with ``y(k)``,
control from the corrected estimate, predict with the APPLIED ``u``; the documentation's
conventions page states the same order for every discrete controller of the toolkit)::

    zhat = xpred + L_c (y - H xpred)                  # correct with y(k)
    u    = (k1 (r - zhat1) - k2 zhat2 - ... - zhat_{n+1}) / b0   (zhat1 -> y for p_on="measured")
    u    = (k1 (r - zhat1) + sum_{i>=2} (c_{i-1} r^(i-1) - k_i zhat_i) + c_n r^(n)
            - zhat_{n+1}) / b0                        # with r_derivatives = (r', ..., r^(n))
    u    = min(max(u, u_prev - du), u_prev + du)      # optional rate limit, du = rate_limit h
    u    = min(max(u, u_min), u_max)                  # optional limits
    xpred = Phi zhat + Gamma u                        # predict with the APPLIED u (anti-windup)

The feedforward coefficients ``c = [k1, ..., kn, 1]`` come from the symbolic core
(:func:`adrc_design.symbolic.feedforward_gains`): with exact derivatives the ideal loop's
r -> y map is 1.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

import math

from ._validation import check_positive, check_real

if TYPE_CHECKING:  # pragma: no cover
    from .design import LADRCDesign

__all__ = ["LADRCController"]


def _lit(x: float) -> str:
    """Exact float literal (repr round-trips), parenthesised so signs compose safely."""
    return f"({float(x)!r})"


def _affine(terms: list[tuple[float, str]]) -> str:
    """Source of ``sum(c * v)``, skipping zeros and not multiplying by one."""
    parts = []
    for c, v in terms:
        if c == 0.0:
            continue
        parts.append(v if c == 1.0 else f"{_lit(c)} * {v}")
    return " + ".join(parts) if parts else "0.0"


def _generate_source(Phi, Gamma, H, L, k, b0, p_on, u_min, u_max, c_ff=None, du_max=None) -> str:
    N = len(L)
    n = N - 1
    xs = [f"x{i}" for i in range(N)]
    zs = [f"z{i}" for i in range(N)]
    ds = [f"d{j}" for j in range(1, n + 1)]
    cells = ", ".join(xs + zs + ["u", "rl", "yl", "dl"])
    lines = [
        "def make(x_init, z_init, u_init, r_init, y_init, d_init):",
        f"    {', '.join(xs)}, = x_init",
        f"    {', '.join(zs)}, = z_init",
        "    u = u_init",
        "    rl = r_init",
        "    yl = y_init",
        "    dl = d_init",
        "",
        "    def step(r, y, r_derivatives=None):",
        f"        nonlocal {cells}",
    ]
    correct = [f"        e = y - ({_affine([(H[j], xs[j]) for j in range(N)])})"]
    for i in range(N):
        correct.append(f"        {zs[i]} = {xs[i]} + {_lit(L[i])} * e")
    p_src = "(r - y)" if p_on == "measured" else f"(r - {zs[0]})"
    law = [f"{_lit(k[0])} * {p_src}"]
    law += [f"{_lit(k[i])} * {zs[i]}" for i in range(1, n)]
    law += [zs[n]]
    plain = f"        v = ({' - '.join(law)}) / {_lit(b0)}"
    if c_ff is None:
        lines += [
            "        if r_derivatives is not None:",
            "            raise TypeError('this update has no feedforward input: r_derivatives "
            "must be None')",
            *correct, plain,
        ]
    else:
        # u0 = k1 (r - z1) + sum_{i>=2} (c_{i-1} r^(i-1) - k_i z_i) + c_n r^(n), left to right
        # (the operation order of the compiled loop); c_n = 1: x * 1.0 == x, not multiplied
        ff = f"{_lit(k[0])} * {p_src}"
        for i in range(1, n):
            ff = f"({ff} + ({_lit(c_ff[i])} * {ds[i - 1]} - {_lit(k[i])} * {zs[i]}))"
        ff = f"{ff} + {ds[n - 1] if c_ff[n] == 1.0 else _lit(c_ff[n]) + ' * ' + ds[n - 1]}"
        # one test per call: the correction is written out in both branches; the derivatives
        # are unpacked first, so a bad argument leaves the state untouched
        lines += [
            "        if r_derivatives is None:",
            *("    " + ln for ln in correct), "    " + plain,
            "        else:",
            "            try:",
            f"                {', '.join(ds)}, = r_derivatives",
            "            except (TypeError, ValueError):",
            f"                raise ValueError('r_derivatives must be a sequence of the {n} reference "
            f"derivatives (r\\', ..., r^({n})), got ' + repr(r_derivatives)) from None",
            *("    " + ln for ln in correct),
            f"            v = ({ff} - {zs[n]}) / {_lit(b0)}",
        ]
    # rate limit relative to the last applied u, then the amplitude limits; comparisons never
    # clamp a NaN silently (NaN fails every test and propagates)
    if du_max is not None:
        lines.append(f"        if v > u + {_lit(du_max)}:")
        lines.append(f"            v = u + {_lit(du_max)}")
        lines.append(f"        elif v < u - {_lit(du_max)}:")
        lines.append(f"            v = u - {_lit(du_max)}")
    if u_max is not None:
        lines.append(f"        if v > {_lit(u_max)}:")
        lines.append(f"            v = {_lit(u_max)}")
    if u_min is not None:
        lines.append(f"        if v < {_lit(u_min)}:")
        lines.append(f"            v = {_lit(u_min)}")
    lines.append("        u = v")
    lines.append("        rl = r")
    lines.append("        yl = y")
    lines.append("        dl = r_derivatives")
    for i in range(N):
        terms = [(Phi[i][j], zs[j]) for j in range(N)] + [(Gamma[i][0], "v")]
        lines.append(f"        {xs[i]} = {_affine(terms)}")
    lines.append("        return v")
    lines += [
        "",
        "    def get():",
        f"        return ({', '.join(zs)},), ({', '.join(xs)},), u, rl, yl, dl",
        "",
        "    return step, get",
    ]
    return "\n".join(lines) + "\n"


class LADRCController:
    """Per-sample discrete LADRC (current estimator) with optional output limits.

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
        ``u0 = sum_i k_i (r^(i-1) - z_i) + r^(n)`` (None: the law without it). Not validated
        per call for speed (except the length of ``r_derivatives``); a NaN input propagates
        to ``u`` (limits never hide it).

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

    A large error saturates; the observer is fed the limited value:

    >>> ctl.step(1.0, 0.0)
    1.0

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

    def _build(self, design: "LADRCDesign") -> None:
        """Generate and compile the update of ``design`` (the state is set by the caller)."""
        dm = design.discrete_matrices()
        du = None if self._rate_limit is None else self._rate_limit * design.h
        src = _generate_source(
            dm.Phi.tolist(), dm.Gamma.tolist(), dm.H[0].tolist(), design.beta_current.tolist(),
            design.k.tolist(), design.b0, design.p_on, self._u_min, self._u_max,
            design.feedforward_gains.tolist(), du,
        )
        ns: dict = {}
        exec(compile(src, f"<LADRCController order {design.order}>", "exec"), ns)  # noqa: S102
        self._design = design
        self._source = src
        self._make = ns["make"]

    def _install(self, x, z, u, r, y, d) -> None:
        self.step, self._get = self._make(tuple(x), tuple(z), float(u), float(r), float(y), d)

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

    def _holding_disturbance(self, u: float, rest: float = 0.0) -> float:
        """``f`` with ``(rest - f) / b0`` as close to ``u`` as floats allow (usually equal).

        ``rest`` is the law's value without the disturbance term, computed as the generated
        code computes it. ``f = rest - b0 u`` up to rounding; the neighbours of that float
        within 4 units in the last place are tried and the one whose law gives ``u`` (or the
        nearest value: when one step of ``f`` moves the quotient by more than one unit of
        ``u``, ``u`` itself may be out of reach) is kept.
        """
        b0 = self._design.b0
        f0 = rest - b0 * u
        best, err = f0, abs((rest - f0) / b0 - u)
        for direction in (-math.inf, math.inf):
            f = f0
            for _ in range(4):
                if err == 0.0:
                    return best
                f = math.nextafter(f, direction)
                e = abs((rest - f) / b0 - u)
                if e < err:
                    best, err = f, e
        return best

    def retune(self, wo: float | None = None, wc: float | None = None, b0: float | None = None) -> None:
        """Change the bandwidths or ``b0`` online, without a jump in ``u``.

        The estimate ``zhat`` (``y``, its derivatives and the total disturbance) is kept; the
        disturbance estimate absorbs the change of the control law: it is set so that the new
        law, at the last sample's ``r``, ``y``, derivatives and estimate, gives the last
        applied ``u`` (to the last bit; bumpless transfer; a change of ``b0`` alone turns
        ``f`` into ``f + (b0_old - b0_new) u``, the same total force). The prediction is
        recomputed with the new model, ``Phi zhat + Gamma_new u``. From the next sample on the
        observer, at its new bandwidth, corrects the estimate and the new gains take over
        smoothly.

        Parameters
        ----------
        wo : float, optional
            New observer bandwidth in rad/s (> 0); default: unchanged.
        wc : float, optional
            New controller bandwidth in rad/s (> 0); default: unchanged (also when only
            ``wo`` changes).
        b0 : float, optional
            New gain estimate (finite, nonzero); default: unchanged.

        Raises
        ------
        TypeError, ValueError
            A value of the wrong type or out of range (named).

        Examples
        --------
        >>> from adrc_design import LADRCDesign
        >>> ctl = LADRCDesign(order=2, b0=2.0, wo=300.0, wc=100.0, h=1e-3).runtime()
        >>> for k in range(20):
        ...     u = ctl.step(1.0, 0.01 * k)
        >>> ctl.retune(wc=50.0)
        >>> ctl.design.wc, ctl.u == u
        (50.0, True)
        """
        changes = {}
        if wo is not None:
            changes["wo"] = wo
        if wc is not None:
            changes["wc"] = wc
        if b0 is not None:
            changes["b0"] = b0
        new = self._design.replace(**changes)
        zs, _, u, r, y, d = self._get()
        self._build(new)
        n = new.order
        k = new.k.tolist()
        c = new.feedforward_gains.tolist()
        # the new law without its disturbance term, in the generated code's operation order
        p = (r - y) if new.p_on == "measured" else (r - zs[0])
        if d is None:
            rest = k[0] * p
            for i in range(1, n):
                rest = rest - k[i] * zs[i]
        else:
            rest = k[0] * p
            for i in range(1, n):
                rest = rest + (c[i] * d[i - 1] - k[i] * zs[i])
            rest = rest + c[n] * d[n - 1]
        z_new = list(zs[:n]) + [self._holding_disturbance(u, rest)]
        dm = new.discrete_matrices()
        x_new = (dm.Phi @ np.array(z_new) + dm.Gamma[:, 0] * u).tolist()
        self._install(x_new, z_new, u, r, y, d)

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
        """Last applied (limited) control; 0.0 after :meth:`reset`."""
        return self._get()[2]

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

