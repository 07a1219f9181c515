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
    u    = min(max(u, u_min), u_max)                  # optional limits
    xpred = Phi zhat + Gamma u                        # predict with the APPLIED u (anti-windup)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ._validation import check_real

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


def _generate_source(Phi, Gamma, H, L, k, b0, p_on, u_min, u_max) -> str:
    N = len(L)
    n = N - 1
    xs = [f"x{i}" for i in range(N)]
    zs = [f"z{i}" for i in range(N)]
    cells = ", ".join(xs + zs + ["u"])
    lines = [
        "def make(x_init, z_init):",
        f"    {', '.join(xs)}, = x_init",
        f"    {', '.join(zs)}, = z_init",
        "    u = 0.0",
        "",
        "    def step(r, y):",
        f"        nonlocal {cells}",
        f"        e = y - ({_affine([(H[j], xs[j]) for j in range(N)])})",
    ]
    for i in range(N):
        lines.append(f"        {zs[i]} = {xs[i]} + {_lit(L[i])} * e")
    p_src = "(r - y)" if p_on == "measured" else f"(r - {zs[0]})"
    law = [f"{_lit(k[0])} * {p_src}"]
    law += [f"{_lit(k[i])} * {zs[i]}" for i in range(1, n)]
    law += [zs[n]]
    lines.append(f"        v = ({' - '.join(law)}) / {_lit(b0)}")
    # limits: compare, never clamp NaN silently (NaN fails both tests and propagates)
    if u_max is not None:
        lines.append(f"        if v > {_lit(u_max)}:")
        lines.append(f"            v = {_lit(u_max)}")
    if u_min is not None:
        lines.append(f"        if v < {_lit(u_min)}:")
        lines.append(f"            v = {_lit(u_min)}")
    lines.append("        u = v")
    for i in range(N):
        terms = [(Phi[i][j], zs[j]) for j in range(N)] + [(Gamma[i][0], "v")]
        lines.append(f"        {xs[i]} = {_affine(terms)}")
    lines.append("        return v")
    lines += [
        "",
        "    def get():",
        f"        return ({', '.join(zs)},), ({', '.join(xs)},), u",
        "",
        "    def put(xv, zv, uv):",
        f"        nonlocal {cells}",
        f"        {', '.join(xs)}, = xv",
        f"        {', '.join(zs)}, = zv",
        "        u = uv",
        "",
        "    return step, get, put",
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

    Raises
    ------
    TypeError
        ``design`` is not an :class:`~adrc_design.design.LADRCDesign`, or a limit is not a
        real number.
    ValueError
        The design is continuous (``h`` is None), a limit is not finite, or
        ``u_min >= u_max``.

    Attributes
    ----------
    step : callable
        ``step(r, y) -> u``: one sample (floats in, float out). Not validated per call for
        speed; a NaN input propagates to ``u`` (limits never hide it).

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

    def __init__(self, design: "LADRCDesign", u_min: float | None = None, u_max: float | None = None):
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
        self._design = design
        self._u_min = u_min
        self._u_max = u_max
        dm = design.discrete_matrices()
        src = _generate_source(
            dm.Phi.tolist(), dm.Gamma.tolist(), dm.H[0].tolist(), design.beta_current.tolist(),
            design.k.tolist(), design.b0, design.p_on, u_min, u_max,
        )
        ns: dict = {}
        exec(compile(src, f"<LADRCController order {design.order}>", "exec"), ns)  # noqa: S102
        self._source = src
        self._make = ns["make"]
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, z0=None) -> None:
        """Restart: estimate and prediction ``z0`` (zeros by default), last ``u`` 0.

        Parameters
        ----------
        z0 : array_like, shape (n+1,), optional
            Initial state estimate ``[y, y', ..., f]``; the first :meth:`step` corrects it
            with the first measurement.

        Raises
        ------
        ValueError
            ``z0`` has the wrong shape or is not finite.
        TypeError
            ``z0`` is not an array of real numbers.

        Examples
        --------
        >>> from adrc_design import LADRCDesign
        >>> ctl = LADRCDesign(order=1, b0=1.0, wo=20.0, wc=5.0, h=1e-3).runtime()
        >>> _ = ctl.step(1.0, 0.0)
        >>> ctl.reset([0.5, 0.0])
        >>> ctl.z.tolist(), ctl.u
        ([0.5, 0.0], 0.0)
        """
        N = self._design.order + 1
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
        self.step, self._get, self._put = self._make(vals, vals)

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
    def source(self) -> str:
        """The generated Python source of the update (for inspection)."""
        return self._source

    def __repr__(self) -> str:
        d = self._design
        return (
            f"LADRCController(order={d.order}, b0={d.b0!r}, wo={d.wo!r}, wc={d.wc!r}, h={d.h!r}, "
            f"p_on={d.p_on!r}, u_min={self._u_min!r}, u_max={self._u_max!r})"
        )

