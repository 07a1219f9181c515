"""C99 code of a discrete LADRC design: ``PREFIX.h`` and ``PREFIX.c``, no dynamic memory, plus a
test harness (``PREFIX_vectors.txt``, ``PREFIX_main.c``, ``Makefile``: ``make test``).

API (``PREFIX`` defaults to ``adrc``; every header documents its own)::

    adrc_init(s)                       the exported design, zero state
    adrc_reset(s, y, u)                bumpless start (returns -1 for a non-finite y or u)
    u = adrc_step(s, r, y)             one sample: returns the applied u
    u = adrc_step_ff(s, r, y, rd)      with the reference derivatives (the runtime's feedforward)
    u = adrc_step_applied(s, r, y, ua) the actuator applied ua: the prediction is corrected
    adrc_set_rate_limit(s, rate)       |du/dt| <= rate (+inf: off)
    adrc_retune(s, wo, wc, b0)         new coefficients computed in C, bumpless
    s->status                          ADRC_SATURATED | ADRC_RATE_LIMITED | ADRC_NONFINITE_INPUT

``double`` and ``float`` have all of it; ``fixed`` has everything but the feedforward and the
retune (their numbers would need formats of their own), plus the word API ``adrc_step_q``,
``adrc_step_applied_q``, ``adrc_reset_q``.

The update is the runtime's (:class:`adrc_design.LADRCController`): correct with ``y(k)``, control
from the corrected estimate, rate limit and clamp, predict with the applied ``u`` (Miklosovic,
Radke & Gao 2006); one non-finite-input policy for every precision (the sample is held: zero
innovation, the last applied ``u`` returned and predicted with, ``NONFINITE_INPUT`` in the status).
``-ffast-math`` would remove that check and the IEEE rounding the code relies on: the source
refuses it with ``#error`` unless ``PREFIX_ALLOW_FAST_MATH`` is defined.

Bumpless reset ``reset(y, u)``: the controller takes over a plant held at rest at output ``y``
by the control ``u`` (limited as ``step`` limits it). It sets the estimate and the prediction to
``z = x = [y, 0, ..., 0, f]``, ``f = -b0 u`` (the neighbouring number or word for which the law at
rest gives ``u``, as the runtime chooses it): zero innovation at the next sample if ``y`` has not
moved, no motion, and a total disturbance that balances the held control. The next
``step(y, y)`` then returns ``u`` (exactly where the number format allows) and holding ``r = y``
keeps it there, because that state is the fixed point of the update.

Bumpless retune (double, float): the estimate and the prediction are kept (``f`` moves to
``f + (b0 - b0') u``), the law's change at the last sample decays as an offset with ``tau = 1/wc``
(:meth:`adrc_design.LADRCController.retune`).

How the code is printed
-----------------------
* ``double`` and ``float``: the update is printed from the runtime's own text builders
  (:func:`adrc_design.runtime._law_sources`, ``_sum_source``) on the coefficient struct instead
  of literals: C evaluates every sum left to right as the runtime's Python does, so the
  ``double`` code gives bit-identical results (compiled without floating-point contraction,
  ``-ffp-contract=off``), and the ``float`` code those of the same text run on ``numpy.float32``
  (:class:`~adrc_design.export.precision.Float32Controller`). The retune's coefficients are
  printed by sympy's C99 printer from the symbolic core's closed forms (the expressions the
  numeric design lambdifies): ``L_c`` in ``1 - beta`` (``expm1``), ``beta``, ``h``; the gains of
  ``(s + wc)^n`` or of the exact discrete tuning; ``Gamma`` in ``h``, ``b0``. The exported
  design's numbers are hexadecimal literals (exact).
* ``fixed``: the code is printed from the :class:`~adrc_design.export.fixed.FixedPointPlan`'s
  operation lists, which the bit-exact Python model interprets too, so that C and model cannot
  drift apart.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

from .._validation import check_choice
from ..errors import InvalidParameterError
from ..outputs import atomic_dir, check_output_dir
from .fixed import ROUNDING, FixedPointPlan, word_max

if TYPE_CHECKING:  # pragma: no cover
    from ..design import LADRCDesign

__all__ = ["PRECISIONS", "CSource", "check_prefix", "check_out_dir", "generate_c",
           "make_test_vectors", "write_c", "export_c"]

#: allowed values of ``precision``
PRECISIONS = ("double", "float", "fixed")

_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary".split())
#: the C standard library's headers (C99 and C11): a PREFIX.h of these names would shadow them
_C_HEADERS = frozenset(
    "assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal "
    "stdarg stdbool stddef stdint stdio stdlib string tgmath time wchar wctype stdalign "
    "stdatomic stdnoreturn threads uchar".split())
#: names the C standard reserves for the library's future (C99 7.26): is/to/str/mem/wcs + a
#: lowercase letter, E + a digit or an uppercase letter
_C_RESERVED = re.compile(r"^((is|to|str|mem|wcs)[a-z]|E[0-9A-Z])")
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def check_prefix(prefix) -> str:
    """``prefix`` if it is a usable C identifier for the files and functions, else ValueError.

    Parameters
    ----------
    prefix : str
        Name of the files and of the functions (``PREFIX_step``).

    Returns
    -------
    str

    Raises
    ------
    TypeError
        ``prefix`` is not a string.
    ValueError
        Not an identifier, a C keyword, the name of a C standard header (``stdint`` would write
        a ``stdint.h`` that shadows the system's), reserved (a leading underscore, or a name the
        standard keeps for the library: ``is``/``to``/``str``/``mem``/``wcs`` followed by a
        lowercase letter, ``E`` followed by a digit or an uppercase letter) or longer than 15
        characters (``PREFIX_step_ff_applied`` must fit C99's 31 significant characters).
    """
    if not isinstance(prefix, str):
        raise TypeError(f"prefix must be a string (a C identifier), got {type(prefix).__name__}")
    if prefix.lower() in _C_HEADERS:
        raise InvalidParameterError(
            f"prefix {prefix!r} is the name of a C standard header: {prefix}.h would shadow the "
            "system's <" + prefix.lower() + ".h>; choose another C identifier")
    if not _IDENT.match(prefix) or prefix in _C_KEYWORDS or prefix.startswith("_") \
            or _C_RESERVED.match(prefix) or len(prefix) > 15:
        raise InvalidParameterError(
            f"prefix must be a C identifier (letters, digits, '_', not starting with a digit or "
            f"'_', not a keyword, not a name C reserves for its library such as is.../str..., "
            f"at most 15 characters so that PREFIX_step_ff_applied fits C99's 31), got {prefix!r}")
    return prefix


@dataclass(frozen=True)
class CSource:
    """Generated C: the header and the source text.

    Attributes
    ----------
    prefix : str
    precision : {"double", "float", "fixed"}
    header : str
        Text of ``PREFIX.h``.
    source : str
        Text of ``PREFIX.c``.
    plan : FixedPointPlan or None
        The integer implementation (``precision="fixed"``).
    harness : dict of str to str
        The test harness: ``PREFIX_vectors.txt`` (inputs and expected outputs),
        ``PREFIX_main.c`` (replays them) and ``Makefile`` (``make test``); empty when not made.
    """

    prefix: str
    precision: str
    header: str
    source: str
    plan: FixedPointPlan | None = None
    harness: dict = field(default_factory=dict)

    def files(self) -> dict[str, str]:
        """File name -> text."""
        return {f"{self.prefix}.h": self.header, f"{self.prefix}.c": self.source, **self.harness}


# ----------------------------------------------------------------------------- helpers
def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("adrc-design")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "unknown (not installed)"


def _double_lit(x: float) -> str:
    return float(x).hex()


def _float32(x: float) -> float:
    import numpy as np

    with np.errstate(over="ignore"):  # out of range -> inf, reported by the caller
        return float(np.float32(x))


def _float_lit(x: float) -> str:
    return _float32(x).hex() + "f"


def _coefficient_values(design: "LADRCDesign") -> dict:
    """The runtime's coefficients: ``L`` (n+1), ``K`` (n), ``G`` (the n nonzero entries of
    ``Gamma``), each a list of floats (all from the symbolic core)."""
    n = design.order
    try:
        dm = design.discrete_matrices()
        L, k = design.beta_current, design.k
    except (OverflowError, ZeroDivisionError) as exc:
        raise InvalidParameterError(f"the design's coefficients overflow ({exc}): b0, wo, wc or h "
                                    "out of a usable range") from None
    return {"L": [float(v) for v in L], "K": [float(v) for v in k],
            "G": [float(dm.Gamma[i, 0]) for i in range(n)], "B0": [float(design.b0)],
            "PHI": [float(dm.Phi[i, j]) for i in range(n + 1) for j in range(i + 1, n + 1)]}


def _phi_name(i: int, j: int, N: int) -> str:
    return f"PHI{i + 1}{j + 1}" if N < 10 else f"PHI{i + 1}_{j + 1}"


def _check_coefficients(vals: dict, precision: str) -> None:
    for group, vs in vals.items():
        for i, v in enumerate(vs):
            name = f"{group}{i + 1}" if len(vs) > 1 else group
            if not math.isfinite(v) or v == 0.0 or abs(v) < 2.2250738585072014e-308:
                raise InvalidParameterError(
                    f"coefficient {name} = {v!r} of the design is not a finite, normal double: "
                    "b0, wo, wc or h out of a usable range")
            if precision == "float":
                f = _float32(v)
                if not math.isfinite(f) or abs(f) < 1.1754943508222875e-38:
                    raise InvalidParameterError(
                        f"coefficient {name} = {v!r} is not a normal float (|c| in [1.2e-38, "
                        "3.4e38]): b0, wo, wc or h out of the range of precision 'float'")


def _design_lines(design: "LADRCDesign", u_min, u_max) -> list[str]:
    d = design
    lim = ("none" if u_min is None and u_max is None else
           f"u in [{'-inf' if u_min is None else repr(u_min)}, "
           f"{'+inf' if u_max is None else repr(u_max)}] "
           "(the observer is fed the applied u: the anti-windup of LADRC)")
    tuning = ("continuous gains (k from (s + wc)^n, used unchanged at h)"
              if d.controller_tuning == "continuous" else
              "exact discrete gains (every pole of the sampled ideal loop at exp(-wc h))")
    return [
        f"Design: order n = {d.order}, b0 = {d.b0!r}, wo = {d.wo!r} rad/s, wc = {d.wc!r} rad/s,",
        f"        h = {d.h!r} s ({1.0 / d.h:.6g} Hz), p_on = {d.p_on} "
        f"(P term on {'the estimate z1' if d.p_on == 'estimate' else 'the measured y'})",
        f"Tuning variant: {tuning};",
        f"        observer: current estimator with all n+1 poles at exp(-wo h) = "
        f"{math.exp(-d.wo * d.h):.9g}",
        "        (Miklosovic, Radke & Gao 2006)",
        f"        wo*h = {d.wo * d.h:.6g}, wc*h = {d.wc * d.h:.6g}",
        f"Limits: {lim}",
    ]


def _finding_lines(finding) -> list[str]:
    """The precision check's verdict for the header (a written-anyway finding stands out)."""
    import textwrap

    if finding is None:
        return []
    head = ("Precision check: " if finding.adequate else
            "PRECISION WARNING (written although the check refused it): ")
    text = head + finding.summary() + ". Error figures measured on " + finding.loop + "."
    return ([] if finding.adequate else [""]) + textwrap.wrap(text, 96, subsequent_indent="    ")


def _fast_math_guard(P: str, p: str) -> list[str]:
    return [f"#if defined(__FAST_MATH__) && !defined({P}_ALLOW_FAST_MATH)",
            f'#error "{p}.c must not be compiled with -ffast-math: it removes the non-finite-input '
            f'check and the IEEE rounding the code relies on (define {P}_ALLOW_FAST_MATH to '
            'override)"', "#endif"]


def _api_lines(p: str, P: str, n: int, real: str, fixed: bool) -> list[str]:
    lines = [
        "API (no dynamic memory; one state per controller; not reentrant on one state):",
        f"    {p}_init(s)                 the exported design, zero state, no rate limit",
        f"    {p}_reset(s, y, u)          bumpless start on a plant at rest at y holding u "
        "(u limited);",
        "                                 returns -1 (state unchanged) for a non-finite y or u",
        f"    u = {p}_step(s, r, y)        one sample: returns the applied u",
    ]
    if not fixed:
        lines += [
            f"    u = {p}_step_ff(s, r, y, rd) with the reference derivatives rd[0..{n - 1}] = "
            f"r', ..., r^({n}):",
            "                                 u0 = k1 (r - z1) + sum_i k_i (r^(i-1) - z_i) + r^(n) "
            "(NULL: step)",
        ]
    lines += [
        f"    u = {p}_step_applied(s, r, y, ua)  for an actuator that applied ua (an external",
        "                                 limiter) since the last sample: the prediction made "
        "with the",
        "                                 returned u is corrected, x += Gamma (ua - u), and the "
        "rate",
        "                                 limit starts from ua",
    ]
    if not fixed:
        lines.append(f"    u = {p}_step_ff_applied(s, r, y, rd, ua)   both")
    lines += [
        f"    {p}_set_rate_limit(s, rate)  |du/dt| <= rate (control units per s; +inf: off); "
        "-1 if rate",
        "                                 is not > 0",
    ]
    if not fixed:
        lines += [
            f"    {p}_retune(s, wo, wc, b0)   new bandwidths / b0, coefficients computed here "
            "from the",
            "                                 closed forms of the symbolic core; bumpless (below); "
            "-1 and",
            "                                 the state unchanged when a value is out of the "
            "toolkit's",
            "                                 documented ranges or a coefficient not a normal "
            f"{real}",
            f"    {p}_retune_tau(s, wo, wc, b0, tau)  the same with the offset's decay time tau "
            "(s)",
        ]
    lines += [
        f"    s->status                   {P}_SATURATED | {P}_RATE_LIMITED | {P}_NONFINITE_INPUT "
        "of the last sample",
        "Non-finite input (the same in double, float and fixed point and in the Python runtime):",
        "    a sample whose r, y, a derivative or ua is NaN or infinite is not used: zero "
        "innovation",
        "    (z = x), the last applied u is held (returned and predicted with), status "
        f"{P}_NONFINITE_INPUT;",
        "    the state stays finite. Compiling with -ffast-math would remove the check: refused "
        "(#error).",
    ]
    if not fixed:
        lines += [
            "Bumpless retune: the estimate z (y, derivatives, f) and the prediction are kept, "
            "f moves to",
            "    f + (b0 - b0') u with b0 (the same y^(n) = f + b0 u); the law's change at the "
            "last sample,",
            "    delta, is carried as an offset: u(k) = law_new(k) + delta decay^k, decay = "
            "exp(-h / tau),",
            "    tau = 1/wc by default: no jump, the new gains act at once.",
        ]
    return lines


def _update_lines(n: int, p_on: str) -> list[str]:
    N = n + 1
    law = f"k1 (r - {'y' if p_on == 'measured' else 'z1'})" + "".join(
        f" - k{i} z{i}" for i in range(2, N)) + f" - z{N}"
    return [
        "Update at each sample (the runtime's order):",
        "    e   = y - x1                         innovation against the prediction",
        f"    z_i = x_i + L_i e,  i = 1..{N}           correct with y(k)",
        f"    v   = ({law}) / b0 (+ the feedforward terms)",
        "    v   = v + offset  (offset = offset decay, after a retune)",
        "    v   = min(max(v, u - du), u + du)    rate limit (when set)",
        "    u   = min(max(v, u_min), u_max)      limits",
        "    x   = Phi z + Gamma u                predict with the APPLIED u",
        "State: z = corrected estimate [y, y', ..., f], x = prediction for the next sample.",
        "Bumpless reset(y, u): z = x = [y, 0, ..., 0, f], f = -b0 u or the neighbouring number",
        "    for which the law at rest gives u exactly (where one exists): zero innovation while",
        "    y holds, and the next step(y, y) returns u (the rest state of the update).",
    ]


def _limits_c(v: str, upper: bool, lower: bool, P: str) -> list[str]:
    """C of the amplitude limits on ``v`` (``c_UMAX``, ``c_UMIN``), setting the status bit."""
    out = []
    for on, op, lim in ((upper, ">", "c_UMAX"), (lower, "<", "c_UMIN")):
        if on:
            out += [f"    if ({v} {op} {lim}) {{", f"        {v} = {lim};",
                    f"        st |= {P}_SATURATED;", "    }"]
    return out


def _holding_f_c(signature: str, typ: str, f0: str, err, nxt: str) -> list[str]:
    """C of the reset's search (the runtime's ``_holding_disturbance``): from ``f0``, up to 4
    neighbours each way (``nxt``), the ``f`` whose law at rest misses ``u`` least (``err(f)``)."""
    return [signature, "{", f"    const {typ} f0 = {f0};", f"    {typ} best = f0, f, e;",
            f"    {typ} err = {err('f0')};", "    int dir, i;",
            "    for (dir = 0; dir < 2; ++dir) {", "        f = f0;",
            "        for (i = 0; i < 4; ++i) {", "            if (err == 0) {",
            "                return best;", "            }", f"            f = {nxt};",
            f"            e = {err('f')};", "            if (e < err) {", "                best = f;",
            "                err = e;", "            }", "        }", "    }", "    return best;",
            "}", ""]


def _comment(lines: list[str]) -> str:
    return "/*\n" + "".join(f" * {ln}".rstrip() + "\n" for ln in lines) + " */\n"


def _guard(prefix: str) -> str:
    return f"{prefix.upper()}_H"


# ----------------------------------------------------------------------------- double / float
def _names_used(text: str, names) -> list[str]:
    return [nm for nm in names if re.search(rf"\b{re.escape(nm)}\b", text)]


def _retune_exprs(design: "LADRCDesign") -> dict:
    """C expressions of the retuned coefficients, printed from the symbolic core's closed forms.

    The same sympy expressions are lambdified into the numbers of :class:`LADRCDesign` (and so
    of the runtime's ``retune``): ``L_c`` in ``d = 1 - beta``, ``beta``, ``h``
    (:func:`adrc_design.symbolic.current_gains_func`), ``k`` from ``(s + wc)^n`` or the exact
    discrete tuning in ``dg = 1 - gamma``, ``gamma``, ``h``, and the input column ``Gamma`` of
    the ZOH model in ``h``, ``b0``.
    """
    import sympy as sp
    from sympy.printing.c import ccode

    from .. import symbolic as S

    n = design.order
    # C names: `gamma` is a libm name on some systems
    ren = {S.gamma: sp.Symbol("gam"), S.wc: sp.Symbol("wc"), S.wo: sp.Symbol("wo")}

    def pr(e):
        return ccode(sp.sympify(e).subs(ren), standard="c99")

    L = [pr(e) for e in S._factored_expr(n)]
    if design.controller_tuning == "discrete":
        K = [pr(S.dg**m * sp.horner(q.as_expr(), wrt=S.gamma) / S.h**e)
             for m, q, e in S.discrete_controller_gains_factored(n)]
    else:
        K = [pr(e) for e in S.controller_gains(n)]
    _, Gam, _ = S.zoh_model(n)
    G = [pr(Gam[i, 0]) for i in range(n)]
    used = set(re.findall(r"\b\w+\b", " ".join(L + K + G)))
    return {"L": L, "K": K, "G": G, "uses": used}


def _float_law_texts(n: int, p_on: str, c: str):
    """The control law (without and with feedforward) as C text on the coefficients ``c->``."""
    from .. import symbolic as S
    from ..runtime import _law_sources

    k_sym, _ = S.gain_symbols(n)
    if list(S.feedforward_gains(n)) != list(k_sym) + [1]:  # pragma: no cover - a core change
        raise RuntimeError("the feedforward coefficients are no longer [k1, ..., kn, 1]")
    zs = [f"z{i}" for i in range(n + 1)]
    ds = [f"d{j}" for j in range(1, n + 1)]
    k = [f"{c}K[{i}]" for i in range(n)]
    return _law_sources(k, f"{c}B0", p_on, k + [None], zs, ds), zs, ds


def _generate_float(design, u_min, u_max, prefix: str, precision: str, finding=None) -> CSource:
    from ..limits import (GAIN_EXPONENT_LIMIT, MAX_WC_OVER_WO, MAX_WO_H, MIN_WC_OVER_WO,
                          MIN_WO_H)
    from ..runtime import _sum_source
    from .fixed import _structure

    real = "double" if precision == "double" else "float"
    lit = _double_lit if real == "double" else _float_lit
    fx = "" if real == "double" else "f"  # libm suffix
    vals = _coefficient_values(design)
    _check_coefficients(vals, precision)
    n = design.order
    N = n + 1
    P = prefix.upper()
    p = prefix
    phi_s, gam_s = _structure(n)
    assert all(gam_s[i] is None for i in range(n)) and gam_s[n] == 0  # Gamma = [.., 0]^T
    (plain, ff), zs, ds = _float_law_texts(n, design.p_on, "c->")
    dm = design.discrete_matrices()

    head = [f"{p}.h - discrete Linear ADRC, generated by adrc-design {_version()} "
            "(adrc-design export --lang c)", ""]
    head += _design_lines(design, u_min, u_max)
    if real == "double":
        head += ["Precision: double (IEEE 754 binary64), in the operation order of the Python "
                 "runtime", "        (adrc_design.LADRCController): bit-identical to it when "
                 "compiled without", "        contraction (-ffp-contract=off) and without "
                 "-ffast-math (refused: #error)."]
    else:
        head += ["Precision: float (IEEE 754 binary32) coefficients, state and arithmetic "
                 "(inputs and the", "        output converted at the API), in the runtime's "
                 "operation order; needs FLT_EVAL_METHOD == 0,", "        no contraction "
                 "(-ffp-contract=off) and no -ffast-math (refused: #error). The extended",
                 "        state integrates: its rounding adds up over time in open loop (the "
                 "feedback bounds", "        it in closed loop)."]
    head += _finding_lines(finding)
    head += [""] + _api_lines(p, P, n, real, fixed=False) + [""] + _update_lines(n, design.p_on)
    coef_fields = [f"    {real} L[{N}];    /* observer gains L_c (current estimator) */",
                   f"    {real} K[{n}];    /* controller gains k1..kn (the feedforward's too) */",
                   f"    {real} B0;      /* b0 */",
                   f"    {real} G[{n}];    /* Gamma_1..Gamma_n of the ZOH model (b0 h^(n-i+1) / "
                   "(n-i+1)!) */",
                   f"    {real} decay;   /* the retune offset's factor per sample, exp(-h / tau) */",
                   "    double wo, wc, b0;  /* the design's numbers (changed by retune) */"]
    header = _comment(head) + f"""#ifndef {_guard(prefix)}
#define {_guard(prefix)}

#ifdef __cplusplus
extern "C" {{
#endif

#define {P}_ORDER {n}
#define {P}_NSTATE {N}
#define {P}_SATURATED 1u        /* status: u_min/u_max changed the control */
#define {P}_RATE_LIMITED 2u     /* status: the rate limit changed the control */
#define {P}_NONFINITE_INPUT 4u  /* status: a NaN/inf input; the sample was held */

typedef struct {{
{chr(10).join(coef_fields)}
}} {p}_coefs;

typedef struct {{
    {real} z[{N}];    /* corrected estimate zhat(k-1) = [y, y', ..., f] */
    {real} x[{N}];    /* prediction x(k) = Phi zhat(k-1) + Gamma u(k-1) */
    {real} u;       /* last applied (limited) control */
    {real} offset;  /* retune offset added to the law, decays by c.decay per sample */
    {real} du;      /* rate limit per sample (when rate_on) */
    int rate_on;
    {real} r, y;    /* the last used sample's inputs (for retune) */
    {real} d[{n}];    /* its reference derivatives (when has_d) */
    int has_d;
    unsigned status;  /* {P}_SATURATED | {P}_RATE_LIMITED | {P}_NONFINITE_INPUT of the last sample */
    {p}_coefs c;    /* coefficients: the exported design until {p}_retune */
}} {p}_state;

void   {p}_init({p}_state *s);
int    {p}_reset({p}_state *s, double y, double u);
double {p}_step({p}_state *s, double r, double y);
double {p}_step_ff({p}_state *s, double r, double y, const double *r_derivatives);
double {p}_step_applied({p}_state *s, double r, double y, double u_applied);
double {p}_step_ff_applied({p}_state *s, double r, double y, const double *r_derivatives,
                      double u_applied);
int    {p}_set_rate_limit({p}_state *s, double rate);
int    {p}_retune({p}_state *s, double wo, double wc, double b0);
int    {p}_retune_tau({p}_state *s, double wo, double wc, double b0, double tau);

#ifdef __cplusplus
}}
#endif

#endif /* {_guard(prefix)} */
"""
    # ---- source
    src = [_comment([f"{p}.c - generated by adrc-design {_version()}; see {p}.h for the "
                     "design, the API and the update."]), f'#include "{p}.h"', "#include <math.h>",
           "", *_fast_math_guard(P, p), ""]
    src.append(f"static const double c_H = {_double_lit(design.h)};  /* h = {design.h!r} s */")
    src.append("/* Phi (h only; exact hexadecimal literals, decimal value in the comment) */")
    for i in range(N):
        for j in range(N):
            if phi_s[i][j] is None:
                v = float(dm.Phi[i, j])
                src.append(f"static const {real} c_{_phi_name(i, j, N)} = {lit(v)};  /* {v!r} */")
    for name, v in (("UMIN", u_min), ("UMAX", u_max)):
        if v is not None:
            src.append(f"static const {real} c_{name} = {lit(v)};  /* {v!r} */")
    L, K, G = vals["L"], vals["K"], vals["G"]
    decay = math.exp(-design.wc * design.h)

    def arr(xs):
        return "{" + ", ".join(lit(v) for v in xs) + "}"

    src += ["", "/* the exported design's coefficients (decimal values in the header's notes) */",
            f"static const {p}_coefs c_DESIGN = {{",
            f"    {arr(L)},", f"    {arr(K)},", f"    {lit(design.b0)},", f"    {arr(G)},",
            f"    {lit(decay)},",
            f"    {_double_lit(design.wo)}, {_double_lit(design.wc)}, {_double_lit(design.b0)}",
            "};", ""]
    # the law: the runtime's text on the coefficient struct
    law_names = _names_used(plain + " " + ff, zs)
    src += [f"static {real} {p}_law(const {p}_coefs *c, {real} r, {real} y, const {real} *z, "
            f"const {real} *d)", "{"]
    src += [f"    const {real} {nm} = z[{zs.index(nm)}];" for nm in law_names]
    if "y" not in re.findall(r"\b\w+\b", plain + ff):
        src.append("    (void)y;")
    src += ["    if (d == 0) {", f"        return {plain};", "    }", "    {"]
    src += [f"        const {real} {nm} = d[{i}];" for i, nm in enumerate(ds)]
    src += [f"        return {ff};", "    }", "}", ""]
    # the prediction
    pred = []
    for i in range(N):
        terms = []
        for j in range(N):
            if phi_s[i][j] == 0:
                continue
            terms.append((None if phi_s[i][j] == 1 else f"c_{_phi_name(i, j, N)}", zs[j]))
        if gam_s[i] is None:
            terms.append((f"s->c.G[{i}]", "u"))
        pred.append(f"    s->x[{i}] = {_sum_source(terms)};")
    src += [f"static void {p}_predict({p}_state *s)", "{"]
    src += [f"    const {real} {zs[i]} = s->z[{i}];" for i in range(N)]
    src += [f"    const {real} u = s->u;", *pred, "}", ""]
    # the hold of a non-finite sample
    src += [f"static double {p}_hold({p}_state *s)", "{", "    int i;",
            f"    for (i = 0; i < {N}; ++i) {{", "        s->z[i] = s->x[i];", "    }",
            "    if (s->offset != 0) {", "        s->offset = s->offset * s->c.decay;", "    }",
            f"    {p}_predict(s);", f"    s->status = {P}_NONFINITE_INPUT;",
            "    return (double)s->u;", "}", ""]
    # one sample on finite inputs
    clamp = _limits_c("v", u_max is not None, u_min is not None, P)
    src += [f"static double {p}_run({p}_state *s, {real} r, {real} y, const {real} *d)", "{",
            f"    const {p}_coefs *c = &s->c;"]
    src += [f"    const {real} x{i} = s->x[{i}];" for i in range(N)]
    src += [f"    {real} e, v;", "    unsigned st = 0u;", "    int i;", "    e = y - (x0);"]
    src += [f"    s->z[{i}] = x{i} + c->L[{i}] * e;" for i in range(N)]
    src += [f"    v = {p}_law(c, r, y, s->z, d);",
            "    if (s->offset != 0) {", "        s->offset = s->offset * c->decay;",
            "        v = v + s->offset;", "    }",
            "    if (s->rate_on) {",
            "        if (v > s->u + s->du) {", "            v = s->u + s->du;",
            f"            st = {P}_RATE_LIMITED;",
            "        } else if (v < s->u - s->du) {", "            v = s->u - s->du;",
            f"            st = {P}_RATE_LIMITED;", "        }", "    }", *clamp,
            "    s->u = v;", "    s->r = r;", "    s->y = y;", "    s->has_d = d != 0;",
            "    if (d != 0) {", f"        for (i = 0; i < {n}; ++i) {{",
            "            s->d[i] = d[i];", "        }", "    }", "    s->status = st;",
            f"    {p}_predict(s);", "    return (double)v;", "}", ""]
    # the holding disturbance of a bumpless reset, as the runtime chooses it
    FAB, NXT, HUGE = ("fabs", "nextafter", "HUGE_VAL") if real == "double" else \
        ("fabsf", "nextafterf", "HUGE_VALF")
    src += [f"/* f with (0 - f) / b0 == u when a {real} allows (the neighbours of -b0 u within 4 "
            "units in the last place) */"]
    src += _holding_f_c(f"static {real} {p}_holding_f({real} b0, {real} u)", real,
                        "-(b0 * u)", lambda f: f"{FAB}((0 - {f}) / b0 - u)",
                        f"{NXT}(f, dir == 0 ? -{HUGE} : {HUGE})")
    # public API
    src += [f"void {p}_init({p}_state *s)", "{", "    int i;",
            f"    for (i = 0; i < {N}; ++i) {{", "        s->z[i] = 0;", "        s->x[i] = 0;",
            "    }", f"    for (i = 0; i < {n}; ++i) {{", "        s->d[i] = 0;", "    }",
            "    s->u = 0;", "    s->offset = 0;", "    s->du = 0;", "    s->rate_on = 0;",
            "    s->r = 0;", "    s->y = 0;", "    s->has_d = 0;", "    s->status = 0u;",
            "    s->c = c_DESIGN;", "}", ""]
    rclamp = []
    if u_max is not None:
        rclamp.append("    if (uu > c_UMAX) uu = c_UMAX;")
    if u_min is not None:
        rclamp.append("    if (uu < c_UMIN) uu = c_UMIN;")
    src += [f"int {p}_reset({p}_state *s, double y, double u)", "{", "    int i;",
            f"    {real} uu;", "    if (!(isfinite(y) && isfinite(u))) {", "        return -1;",
            "    }", f"    uu = ({real})u;", *rclamp,
            f"    for (i = 0; i < {N}; ++i) {{", "        s->x[i] = 0;", "    }",
            f"    s->x[0] = ({real})y;", f"    s->x[{n}] = {p}_holding_f(s->c.B0, uu);",
            f"    for (i = 0; i < {N}; ++i) {{", "        s->z[i] = s->x[i];", "    }",
            "    s->u = uu;", "    s->offset = 0;", f"    s->r = ({real})y;",
            f"    s->y = ({real})y;", "    s->has_d = 0;", "    s->status = 0u;",
            "    return 0;", "}", ""]
    src += [f"double {p}_step({p}_state *s, double r, double y)", "{",
            "    if (!(isfinite(r) && isfinite(y))) {", f"        return {p}_hold(s);", "    }",
            f"    return {p}_run(s, ({real})r, ({real})y, 0);", "}", ""]
    src += [f"double {p}_step_ff_applied({p}_state *s, double r, double y, "
            "const double *r_derivatives,", f"                      double u_applied)", "{",
            f"    {real} d[{n}], e;", "    int i;",
            "    if (!(isfinite(r) && isfinite(y) && isfinite(u_applied))) {",
            f"        return {p}_hold(s);", "    }", "    if (r_derivatives != 0) {",
            f"        for (i = 0; i < {n}; ++i) {{",
            "            if (!isfinite(r_derivatives[i])) {", f"                return {p}_hold(s);",
            "            }", f"            d[i] = ({real})r_derivatives[i];", "        }", "    }",
            "    /* the prediction was made with s->u; the actuator applied u_applied */",
            f"    e = ({real})u_applied - s->u;"]
    src += [f"    s->x[{i}] = s->x[{i}] + s->c.G[{i}] * e;" for i in range(n)]
    src += [f"    s->u = ({real})u_applied;",
            f"    return {p}_run(s, ({real})r, ({real})y, r_derivatives != 0 ? d : 0);", "}", ""]
    src += [f"double {p}_step_ff({p}_state *s, double r, double y, const double *r_derivatives)",
            "{", f"    {real} d[{n}];", "    int i;", "    if (r_derivatives == 0) {",
            f"        return {p}_step(s, r, y);", "    }",
            "    if (!(isfinite(r) && isfinite(y))) {", f"        return {p}_hold(s);", "    }",
            f"    for (i = 0; i < {n}; ++i) {{", "        if (!isfinite(r_derivatives[i])) {",
            f"            return {p}_hold(s);", "        }",
            f"        d[i] = ({real})r_derivatives[i];", "    }",
            f"    return {p}_run(s, ({real})r, ({real})y, d);", "}", ""]
    src += [f"double {p}_step_applied({p}_state *s, double r, double y, double u_applied)", "{",
            f"    return {p}_step_ff_applied(s, r, y, 0, u_applied);", "}", ""]
    src += [f"int {p}_set_rate_limit({p}_state *s, double rate)", "{", f"    {real} du;",
            "    if (isinf(rate) && rate > 0) {", "        s->rate_on = 0;", "        return 0;",
            "    }", "    if (!(isfinite(rate) && rate > 0)) {", "        return -1;", "    }",
            f"    du = ({real})(rate * c_H);", "    if (!(du > 0)) {", "        return -1;", "    }",
            "    s->du = du;", "    s->rate_on = 1;", "    return 0;", "}", ""]
    # retune: the symbolic core's closed forms, printed
    ex = _retune_exprs(design)
    lim = GAIN_EXPONENT_LIMIT
    src += [f"int {p}_retune_tau({p}_state *s, double wo, double wc, double b0, double tau)", "{",
            "    const double h = c_H;", f"    {p}_coefs c;",
            "    double " + ", ".join(["ratio"] + [v for v in ("d", "beta", "d_gamma", "gam")
                                               if v in ex["uses"]]) + ";",
            f"    {real} v_old;", "    int i;",
            "    if (!(isfinite(wo) && wo > 0 && isfinite(wc) && wc > 0 && isfinite(b0) && b0 != 0"
            " && isfinite(tau) && tau > 0)) {", "        return -1;", "    }",
            "    /* the documented ranges of the toolkit (adrc_design.limits) */",
            "    ratio = wc / wo;",
            f"    if (!(ratio >= {MIN_WC_OVER_WO!r} && ratio <= {MAX_WC_OVER_WO!r} && "
            f"wo * h >= {MIN_WO_H!r} && wo * h <= {MAX_WO_H!r})) {{", "        return -1;", "    }",
            f"    if (fabs({n + 1} * log10(wo)) > {lim!r} || fabs({n} * log10(wc)) > {lim!r} ||",
            f"        fabs({n} * log10(wc) - log10(fabs(b0))) > {lim!r}) {{",
            "        return -1;", "    }",
            ]
    for v, e in (("d", "-expm1(-wo * h)"), ("beta", "exp(-wo * h)"), ("d_gamma", "-expm1(-wc * h)"),
                 ("gam", "exp(-wc * h)")):
        if v in ex["uses"]:
            src.append(f"    {v} = {e};")
    src += [f"    c.L[{i}] = ({real})({e});" for i, e in enumerate(ex["L"])]
    src += [f"    c.K[{i}] = ({real})({e});" for i, e in enumerate(ex["K"])]
    src += [f"    c.B0 = ({real})b0;"]
    src += [f"    c.G[{i}] = ({real})({e});" for i, e in enumerate(ex["G"])]
    src += [f"    c.decay = ({real})exp(-c_H / tau);", "    c.wo = wo;", "    c.wc = wc;",
            "    c.b0 = b0;",
            "    /* every coefficient a normal number of this precision */",
            f"    for (i = 0; i < {N}; ++i) {{", "        if (!isnormal(c.L[i])) {",
            "            return -1;", "        }", "    }",
            f"    for (i = 0; i < {n}; ++i) {{",
            "        if (!isnormal(c.K[i]) || !isnormal(c.G[i])) {", "            return -1;",
            "        }", "    }", "    if (!isnormal(c.B0) || !(c.decay >= 0 && c.decay < 1)) {",
            "        return -1;", "    }",
            "    /* bumpless: keep the estimate (f moves with b0: the same y^(n) = f + b0 u) and",
            "     * carry the law's change as an offset that decays with tau */",
            f"    v_old = {p}_law(&s->c, s->r, s->y, s->z, s->has_d ? s->d : 0) + s->offset;",
            f"    s->z[{n}] = s->z[{n}] + ({real})(s->c.b0 - b0) * s->u;",
            f"    s->x[{n}] = s->z[{n}];",
            f"    s->offset = v_old - {p}_law(&c, s->r, s->y, s->z, s->has_d ? s->d : 0);",
            "    s->c = c;", "    return 0;", "}", ""]
    src += [f"int {p}_retune({p}_state *s, double wo, double wc, double b0)", "{",
            "    if (!(isfinite(wc) && wc > 0)) {", "        return -1;", "    }",
            f"    return {p}_retune_tau(s, wo, wc, b0, 1.0 / wc);", "}", ""]
    return CSource(prefix, precision, header, "\n".join(src))


# ----------------------------------------------------------------------------- fixed point
def _tier(W: int):
    """(word type, accumulator bits or None for the emulated 128-bit product, literal macro)."""
    if W <= 16:
        return "int16_t", 32, "INT16_C"
    if W <= 32:
        return "int32_t", 64, "INT32_C"
    return "int64_t", None, "INT64_C"


def _fixed_primitives(prefix: str, W: int) -> str:
    word, acc_bits, lit = _tier(W)
    P = prefix.upper()
    wmax = word_max(W)
    type_bits = int(word[3:-2])
    # a word filling its type cannot exceed +WMAX (the test would draw a type-limits warning)
    upper = "" if W == type_bits else f"    if (a > {P}_WMAX) return {P}_WMAX;\n"
    head = f"""/* ---- W = {W}-bit words in {word}: symmetric saturation |q| <= {wmax} ---- */
#define {P}_WMAX (({prefix}_word){lit}({wmax}))
#define {P}_WMAX_D {float(wmax)!r}  /* (double){P}_WMAX, rounded */

static {prefix}_word {prefix}_sat_in({prefix}_word a)
{{
{upper}    if (a < -{P}_WMAX) return -{P}_WMAX;
    return a;
}}

static {prefix}_word {prefix}_abs({prefix}_word a)
{{
    return a < 0 ? -a : a;
}}

/* round(x * 2^f) half away from zero (C99 round), saturated (the API holds non-finite
 * inputs before they get here; a NaN would give 0) */
static {prefix}_word {prefix}_from_double(double x, int f)
{{
    const double v = round(ldexp(x, f));
    if (v != v) return 0;
    if (v >= {P}_WMAX_D) return {P}_WMAX;
    if (v <= -{P}_WMAX_D) return -{P}_WMAX;
    return ({prefix}_word)v;
}}

static double {prefix}_to_double({prefix}_word q, int f)
{{
    return ldexp((double)q, -f);
}}
"""
    if acc_bits is not None:
        acc = f"int{acc_bits}_t"
        uacc = f"uint{acc_bits}_t"
        body = f"""
/* saturating sum (exact in {acc}) */
static {prefix}_word {prefix}_add({prefix}_word a, {prefix}_word b)
{{
    const {acc} t = ({acc})a + ({acc})b;
    if (t > ({acc}){P}_WMAX) return {P}_WMAX;
    if (t < -({acc}){P}_WMAX) return -{P}_WMAX;
    return ({prefix}_word)t;
}}

/* round(a * b / 2^s) half away from zero on the magnitude, saturated; s < 0 shifts left.
 * |a|, |b| <= 2^{W - 1} - 1: the product is exact in {uacc}. */
static {prefix}_word {prefix}_mulr({prefix}_word a, {prefix}_word b, int s)
{{
    const int neg = (a < 0) != (b < 0);
    const {uacc} ma = ({uacc})(a < 0 ? -({acc})a : ({acc})a);
    const {uacc} mb = ({uacc})(b < 0 ? -({acc})b : ({acc})b);
    {uacc} m = ma * mb;
    if (s > 0) {{
        m = (s > {acc_bits}) ? 0u : (((m >> (s - 1)) + 1u) >> 1);
    }} else if (s < 0) {{
        if (m != 0u && (-s >= {acc_bits} || m > (({uacc}){P}_WMAX >> -s))) m = ({uacc}){P}_WMAX;
        else m <<= -s;
    }}
    if (m > ({uacc}){P}_WMAX) m = ({uacc}){P}_WMAX;
    return neg ? ({prefix}_word)(-({acc})m) : ({prefix}_word)m;
}}
"""
    else:
        body = f"""
/* saturating sum without overflow */
static {prefix}_word {prefix}_add({prefix}_word a, {prefix}_word b)
{{
    if (b > 0 && a > {P}_WMAX - b) return {P}_WMAX;
    if (b < 0 && a < -{P}_WMAX - b) return -{P}_WMAX;
    return a + b;
}}

/* round(a * b / 2^s) half away from zero on the magnitude, saturated; s < 0 shifts left.
 * The 128-bit magnitude hi:lo is formed from 32-bit limbs (portable C99, no __int128). */
static {prefix}_word {prefix}_mulr({prefix}_word a, {prefix}_word b, int s)
{{
    const uint64_t M32 = UINT64_C(0xFFFFFFFF);
    const int neg = (a < 0) != (b < 0);
    const uint64_t ma = a < 0 ? (uint64_t)0 - (uint64_t)a : (uint64_t)a;
    const uint64_t mb = b < 0 ? (uint64_t)0 - (uint64_t)b : (uint64_t)b;
    const uint64_t a0 = ma & M32, a1 = ma >> 32, b0 = mb & M32, b1 = mb >> 32;
    const uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    const uint64_t mid = (p00 >> 32) + (p01 & M32) + (p10 & M32);
    uint64_t lo = (mid << 32) | (p00 & M32);
    uint64_t hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
    if (s > 0) {{
        if (s > 128) {{
            hi = 0u;
            lo = 0u;
        }} else {{
            const int t = s - 1;
            if (t >= 64) {{
                lo = hi >> (t - 64);
                hi = 0u;
            }} else if (t > 0) {{
                lo = (lo >> t) | (hi << (64 - t));
                hi >>= t;
            }}
            lo += 1u;
            if (lo == 0u) hi += 1u;
            lo = (lo >> 1) | (hi << 63);
            hi >>= 1;
        }}
    }} else if (s < 0 && (hi != 0u || lo != 0u)) {{
        const int t = -s;
        if (hi != 0u || t >= 64 || lo > ((uint64_t){P}_WMAX >> t)) {{
            hi = 0u;
            lo = (uint64_t){P}_WMAX;
        }} else {{
            lo <<= t;
        }}
    }}
    if (hi != 0u || lo > (uint64_t){P}_WMAX) lo = (uint64_t){P}_WMAX;
    return neg ? -({prefix}_word)lo : ({prefix}_word)lo;
}}
"""
    return head + body


def _fixed_expr(plan: FixedPointPlan, terms, prefix: str) -> str:
    expr = None
    for t in terms:
        if t.coef is None:
            val = t.src if t.sign > 0 else f"-{t.src}"
        else:
            val = f"{prefix}_mulr(c_{t.coef}, {t.src}, {t.shift})"
        expr = val if expr is None else f"{prefix}_add({expr}, {val})"
    return expr


def _generate_fixed(design, plan: FixedPointPlan, prefix: str, finding=None) -> CSource:
    n = design.order
    N = n + 1
    W = plan.word_bits
    word, acc_bits, lit = _tier(W)
    P = prefix.upper()
    p = prefix
    wd = f"{p}_word"
    u_min, u_max = plan.u_limits_float
    fu = plan.formats["u"]
    fpos = plan.formats["position"]
    head = [f"{p}.h - discrete Linear ADRC in {W}-bit fixed point, generated by adrc-design "
            f"{_version()}", "(adrc-design export --lang c --precision fixed)", ""]
    head += _design_lines(design, u_min, u_max)
    head += [
        f"Precision: fixed point, W = {W}-bit words in {word}; products "
        + (f"exact in int{acc_bits}_t" if acc_bits else "exact in 128 bits (from 32-bit limbs)")
        + ";",
        f"        every product is shifted to its target format with {ROUNDING}",
        "        (on the magnitude) and saturated; sums run left to right, each partial sum",
        f"        saturated; saturation is symmetric, |q| <= 2^{W - 1} - 1; finite doubles convert",
        "        with round() (half away from zero), saturated (non-finite ones: see below).",
        f"Signal formats (value = q * 2^-f), from the ranges ({plan.ranges.source}) with "
        f"{plan.headroom_bits} bits of headroom:",
    ]
    rng = plan.ranges.to_dict()
    for g, f in plan.formats.items():
        who = {"position": "r, y, e, d, z1/x1", "u": "v (before the limits), u"}.get(g, f"{g}/x{g[1:]}")
        head.append(f"    {g:<9} {str(f):<10} f = {f.frac:<4} LSB {f.lsb:.4g}  max {f.max_value:.4g}"
                    f"  (range {rng[g]:.4g}; {who})")
    head.append("Coefficients (value = q * 2^-f):")
    for c in plan.coefficients.values():
        head.append(f"    {c.name:<6} f = {c.frac:<4} q = {c.q:<21} {c.value:<24.17g} "
                    f"rel. err. {c.relative_error:.2g}")
    for note in plan.notes:
        head.append(f"Note: {note}")
    head += _finding_lines(finding)
    head += [""] + _api_lines(p, P, n, "fixed", fixed=True)
    head += ["    Words: {p}_step_q(s, r, y), {p}_step_applied_q(s, r, y, ua), {p}_reset_q(s, y, u) "
             "take and".format(p=p),
             "    return words in the formats above (r, y: position; u, ua: u); words beyond W "
             "bits are saturated.",
             "    Not in fixed point: the reference feedforward and retune (their numbers would "
             "need formats",
             "    of their own: export again)."]
    head += [""] + _update_lines(n, design.p_on)
    header = _comment(head) + f"""#ifndef {_guard(prefix)}
#define {_guard(prefix)}

#include <stdint.h>

#ifdef __cplusplus
extern "C" {{
#endif

#define {P}_ORDER {n}
#define {P}_NSTATE {N}
#define {P}_WORD_BITS {W}
#define {P}_FRAC_POSITION {fpos.frac}  /* r, y, z1 */
#define {P}_FRAC_U {fu.frac}
""" + "".join(f"#define {P}_FRAC_Z{i} {plan.formats[f'z{i}'].frac}\n" for i in range(2, N + 1)) + f"""#define {P}_SATURATED 1u        /* status: u_min/u_max changed the control */
#define {P}_RATE_LIMITED 2u     /* status: the rate limit changed the control */
#define {P}_NONFINITE_INPUT 4u  /* status: a NaN/inf input; the sample was held */

typedef {word} {wd};

typedef struct {{
    {wd} z[{N}];  /* corrected estimate zhat(k-1) = [y, y', ..., f] */
    {wd} x[{N}];  /* prediction x(k) = Phi zhat(k-1) + Gamma u(k-1) */
    {wd} u;     /* last applied (limited) control */
    {wd} du;    /* rate limit per sample, u format (when rate_on) */
    int rate_on;
    unsigned status;  /* {P}_SATURATED | {P}_RATE_LIMITED | {P}_NONFINITE_INPUT of the last sample */
}} {p}_state;

void   {p}_init({p}_state *s);
int    {p}_reset({p}_state *s, double y, double u);
double {p}_step({p}_state *s, double r, double y);
double {p}_step_applied({p}_state *s, double r, double y, double u_applied);
int    {p}_set_rate_limit({p}_state *s, double rate);
void   {p}_reset_q({p}_state *s, {wd} y, {wd} u);
{wd} {p}_step_q({p}_state *s, {wd} r, {wd} y);
{wd} {p}_step_applied_q({p}_state *s, {wd} r, {wd} y, {wd} u_applied);

#ifdef __cplusplus
}}
#endif

#endif /* {_guard(prefix)} */
"""
    src = [_comment([f"{p}.c - generated by adrc-design {_version()}; see {p}.h for "
                     "the design, the formats and the update."]),
           f'#include "{p}.h"', "#include <math.h>", "", *_fast_math_guard(P, p), "",
           _fixed_primitives(prefix, W),
           f"static const double c_H = {_double_lit(design.h)};  /* h = {design.h!r} s */",
           "/* coefficients: q (value = q * 2^-f) */"]
    for c in plan.coefficients.values():
        src.append(f"static const {wd} c_{c.name} = {lit}({c.q});  /* f = {c.frac}: "
                   f"{c.value!r} */")
    lo_q, hi_q = plan.u_limits
    for name, q in (("UMIN", lo_q), ("UMAX", hi_q)):
        if q is not None:
            src.append(f"static const {wd} c_{name} = {lit}({q});  /* {fu.to_float(q)!r} */")
    clamp = ["    if (s->rate_on) {",
             f"        const {wd} hi = {p}_add(s->u, s->du), lo = {p}_add(s->u, -s->du);",
             f"        if (u > hi) {{", "            u = hi;", f"            st = {P}_RATE_LIMITED;",
             "        } else if (u < lo) {", "            u = lo;",
             f"            st = {P}_RATE_LIMITED;", "        }", "    }"]
    clamp += _limits_c("u", hi_q is not None, lo_q is not None, P)
    rlimit = [ln for q, ln in ((hi_q, "    if (u > c_UMAX) u = c_UMAX;"),
                                (lo_q, "    if (u < c_UMIN) u = c_UMIN;")) if q is not None]
    # the prediction, from the plan's operations
    src += ["", f"static void {p}_predict({p}_state *s)", "{"]
    src += [f"    const {wd} z{i + 1} = s->z[{i}];" for i in range(N)]
    src += [f"    const {wd} u = s->u;"]
    for a in plan.predict:
        src.append(f"    s->x[{int(a.target[1:]) - 1}] = {_fixed_expr(plan, a.terms, prefix)};")
    src += ["}", "",
            f"static {wd} {p}_hold({p}_state *s)", "{", "    int i;",
            f"    for (i = 0; i < {N}; ++i) {{", "        s->z[i] = s->x[i];", "    }",
            f"    {p}_predict(s);", f"    s->status = {P}_NONFINITE_INPUT;", "    return s->u;",
            "}", ""]
    # the reset's f: the word nearest -b0 u for which the law at rest gives u
    src += _holding_f_c(f"static {wd} {p}_holding_f({wd} u)", wd,
                        f"{p}_mulr(c_NEGB0, u, {plan.reset_shift()})",
                        lambda f: f"{p}_abs({p}_add({p}_mulr(c_KV{N}, {f}, {plan.law_shift()}), -u))",
                        f"{p}_add(f, dir == 0 ? -1 : 1)")
    src += [f"void {p}_init({p}_state *s)", "{", "    int i;",
            f"    for (i = 0; i < {N}; ++i) {{", "        s->z[i] = 0;", "        s->x[i] = 0;",
            "    }", "    s->u = 0;", "    s->du = 0;", "    s->rate_on = 0;", "    s->status = 0u;",
            "}", "",
            f"void {p}_reset_q({p}_state *s, {wd} y_in, {wd} u_in)",
            "{", "    int i;", f"    const {wd} y = {p}_sat_in(y_in);",
            f"    {wd} u = {p}_sat_in(u_in);", *rlimit,
            f"    for (i = 0; i < {N}; ++i) {{", "        s->x[i] = 0;", "    }",
            "    s->x[0] = y;", f"    s->x[{n}] = {p}_holding_f(u);",
            f"    for (i = 0; i < {N}; ++i) {{", "        s->z[i] = s->x[i];", "    }",
            "    s->u = u;", "    s->status = 0u;", "}", "",
            f"int {p}_reset({p}_state *s, double y, double u)", "{",
            "    if (!(isfinite(y) && isfinite(u))) {", "        return -1;", "    }",
            f"    {p}_reset_q(s, {p}_from_double(y, {P}_FRAC_POSITION), "
            f"{p}_from_double(u, {P}_FRAC_U));", "    return 0;", "}", "",
            f"{wd} {p}_step_q({p}_state *s, {wd} r_in, {wd} y_in)", "{",
            f"    const {wd} r = {p}_sat_in(r_in);",
            f"    const {wd} y = {p}_sat_in(y_in);"]
    src += [f"    const {wd} x{i + 1} = s->x[{i}];" for i in range(N)]
    src.append(f"    {wd} e, d, v, u, " + ", ".join(f"z{i + 1}" for i in range(N)) + ";")
    src.append("    unsigned st = 0u;")
    for a in plan.step[:-N]:
        if a.clamp is not None:
            src.append("    u = v;")
            src += clamp
            continue
        src.append(f"    {a.target} = {_fixed_expr(plan, a.terms, prefix)};")
    src += [f"    s->z[{i}] = z{i + 1};" for i in range(N)]
    src += ["    s->u = u;", "    s->status = st;", f"    {p}_predict(s);", "    return u;", "}", ""]
    # the applied control corrects the prediction
    src += [f"{wd} {p}_step_applied_q({p}_state *s, {wd} r, {wd} y, {wd} u_applied)", "{",
            f"    const {wd} ua = {p}_sat_in(u_applied);", f"    const {wd} u = s->u;"]
    xs_used = sorted({t.src for a in plan.applied for t in a.terms if t.src.startswith("x")})
    src += [f"    const {wd} {x} = s->x[{int(x[1:]) - 1}];" for x in xs_used]
    src.append(f"    {wd} du;")
    for a in plan.applied:
        if a.target.startswith("x"):
            src.append(f"    s->x[{int(a.target[1:]) - 1}] = {_fixed_expr(plan, a.terms, prefix)};")
        else:
            src.append(f"    {a.target} = {_fixed_expr(plan, a.terms, prefix)};")
    src += ["    s->u = ua;", f"    return {p}_step_q(s, r, y);", "}", ""]
    # doubles
    src += [f"double {p}_step({p}_state *s, double r, double y)", "{",
            "    if (!(isfinite(r) && isfinite(y))) {",
            f"        return {p}_to_double({p}_hold(s), {P}_FRAC_U);", "    }",
            f"    return {p}_to_double({p}_step_q(s, {p}_from_double(r, {P}_FRAC_POSITION), "
            f"{p}_from_double(y, {P}_FRAC_POSITION)), {P}_FRAC_U);", "}", "",
            f"double {p}_step_applied({p}_state *s, double r, double y, double u_applied)", "{",
            "    if (!(isfinite(r) && isfinite(y) && isfinite(u_applied))) {",
            f"        return {p}_to_double({p}_hold(s), {P}_FRAC_U);", "    }",
            f"    return {p}_to_double({p}_step_applied_q(s, {p}_from_double(r, {P}_FRAC_POSITION), "
            f"{p}_from_double(y, {P}_FRAC_POSITION),",
            f"                             {p}_from_double(u_applied, {P}_FRAC_U)), {P}_FRAC_U);",
            "}", "",
            f"int {p}_set_rate_limit({p}_state *s, double rate)", "{", f"    {wd} q;",
            "    if (isinf(rate) && rate > 0) {", "        s->rate_on = 0;", "        return 0;",
            "    }", "    if (!(isfinite(rate) && rate > 0)) {", "        return -1;", "    }",
            f"    q = {p}_from_double(rate * c_H, {P}_FRAC_U);", "    if (q < 1) {",
            "        return -1;", "    }", "    s->du = q;", "    s->rate_on = 1;", "    return 0;",
            "}", ""]
    return CSource(prefix, "fixed", header, "\n".join(src), plan)


# ----------------------------------------------------------------------------- test harness
def _hex(x: float) -> str:
    x = float(x)
    return x.hex() if math.isfinite(x) else ("nan" if x != x else ("inf" if x > 0 else "-inf"))


def make_test_vectors(design: "LADRCDesign", precision: str, *, plan: FixedPointPlan | None = None,
                 u_min: float | None = None, u_max: float | None = None,
                 n_samples: int = 600) -> tuple[str, float]:
    """Test vectors of the exported API: inputs and the expected outputs, one operation a line.

    The inputs are a closed loop of the design's own model
    (:class:`~adrc_design.export.precision.ChainLoop`, scaled to the limits and, for fixed
    point, the plan's ranges), with every entry point interleaved: feedforward samples (exact
    derivatives of the reference), applied-u samples, a rate limit set and removed, a retune,
    a bumpless reset, non-finite inputs and refused calls. The expected outputs come from the
    Python models: :class:`~adrc_design.runtime.LADRCController` (double),
    :class:`~adrc_design.export.precision.Float32Controller` (float),
    :class:`~adrc_design.export.fixed.FixedPointController` (fixed). Numbers are C99
    hexadecimal floats (exact); ``nan``, ``inf``, ``-inf`` as ``strtod`` reads them.

    Lines: ``t TOL`` (the largest accepted ``|u - u_expected|``), ``S r y u status``,
    ``F r y d1 .. dn u status``, ``A r y ua u status``, ``R rate ret``, ``T wo wc b0 ret``,
    ``Z y u ret`` (``ret``: the expected return value, 0 or -1).

    Parameters
    ----------
    design : LADRCDesign
    precision : {"double", "float", "fixed"}
    plan : FixedPointPlan, optional
        Required for ``"fixed"``.
    u_min, u_max : float, optional
        The limits (for ``"fixed"`` the plan's).
    n_samples : int
        Samples in the file.

    Returns
    -------
    text : str
    tolerance : float
        0 for fixed point (bit-exact), ``1e-12`` (double) or ``1e-5`` (float) times the largest
        expected ``|u|``: the C's own retune computes its coefficients with the platform's libm.
    """
    import numpy as np

    from .fixed import FixedPointController
    from .precision import ChainLoop, Float32Controller

    n = design.order
    if precision == "fixed":
        u_min, u_max = plan.u_limits_float
        model = FixedPointController(plan)
    elif precision == "float":
        model = Float32Controller(design, u_min=u_min, u_max=u_max)
    else:
        model = design.runtime(u_min=u_min, u_max=u_max)
    loop = ChainLoop(design, u_min=u_min, u_max=u_max, ranges=None if plan is None else plan.ranges)
    y_all, u_all = loop._simulate(design.runtime(u_min=u_min, u_max=u_max), loop.r, loop.d)
    idx = np.linspace(0, loop.n_samples - 1, n_samples).round().astype(int)
    A, wr = loop.amplitude, design.wc / 10.0
    u_scale = max(1e-300, float(np.max(np.abs(u_all))))
    ff = precision != "fixed"
    lines, us = [], []

    def call(fn, *args):
        try:
            fn(*args)
            return 0
        except ValueError:
            return -1

    def rec(prefix_vals, u):
        st = int(model.status)
        us.append(u)
        lines.append(" ".join(prefix_vals + [_hex(u), str(st)]))

    last_u = 0.0
    for j, k in enumerate(idx.tolist()):
        r, y = float(loop.r[k]), float(y_all[k])
        t = k * design.h
        if j == n_samples // 5:
            rate = 0.02 * u_scale / design.h
            lines.append(f"R {_hex(rate)} {call(model.set_rate_limit, rate)}")
            lines.append(f"R {_hex(-1.0)} {call(model.set_rate_limit, -1.0)}")
        if j == 2 * n_samples // 5:
            lines.append(f"R inf {call(model.set_rate_limit, math.inf)}")
        if j == n_samples // 2 and ff:
            new = (design.wo * 1.1, design.wc * 1.25, design.b0 * 0.9)
            lines.append(f"T {' '.join(_hex(v) for v in new)} "
                         f"{call(lambda a, b, c: model.retune(wo=a, wc=b, b0=c), *new)}")
            lines.append(f"T nan {_hex(design.wc)} {_hex(design.b0)} "
                         f"{call(lambda: model.retune(wo=math.nan))}")
        if j == 3 * n_samples // 4:
            u0 = 0.5 * last_u
            lines.append(f"Z {_hex(y)} {_hex(u0)} "
                         f"{call(lambda: model.reset(y, u0) if precision == 'fixed' else model.reset(y=y, u=u0))}")
            lines.append(f"Z nan 0x0p+0 {call(lambda: model.reset(math.nan, 0.0) if precision == 'fixed' else model.reset(y=math.nan, u=0.0))}")
        if j % 53 == 17:  # a non-finite input
            r, y = (math.nan, y) if j % 2 else (r, -math.inf if j % 3 else math.inf)
        if ff and j % 7 == 3:
            d = [A * wr**i * math.sin(wr * t + i * math.pi / 2) for i in range(1, n + 1)]
            rec(["F", _hex(r), _hex(y)] + [_hex(v) for v in d], model.step(r, y, d))
        elif j % 11 == 5:
            ua = 0.8 * last_u if j % 4 else math.nan
            rec(["A", _hex(r), _hex(y), _hex(ua)], model.step_applied(r, y, ua))
        else:
            rec(["S", _hex(r), _hex(y)], model.step(r, y))
        last_u = us[-1]
    scale = max(abs(v) for v in us) if us else 1.0
    tol = 0.0 if precision == "fixed" else (1e-12 if precision == "double" else 1e-5) * scale
    src = {"double": "the Python runtime (adrc_design.LADRCController)",
           "float": "its bit-exact float model (adrc_design.export.precision.Float32Controller)",
           "fixed": "the bit-exact fixed-point model (adrc_design.export.fixed.FixedPointController)"}
    head = [f"# test vectors of the exported controller, expected outputs from {src[precision]}",
            f"# generated by adrc-design {_version()}; inputs: {loop.description}",
            "# lines: t TOL | S r y u status | F r y d1..dn u status | A r y ua u status | "
            "R rate ret | T wo wc b0 ret | Z y u ret", f"t {_hex(tol)}"]
    return "\n".join(head + lines) + "\n", tol


def _main_c(prefix: str, precision: str, n: int) -> str:
    p = prefix
    ff = precision != "fixed"
    cases = [
        "        case 'S':",
        f"            if (k < 4) return fail(lineno, \"S needs r y u status\");",
        f"            u = {p}_step(&s, v[0], v[1]);",
        "            check(&st, lineno, u, v[2], s.status, v[3]);",
        "            break;",
        "        case 'A':",
        f"            if (k < 5) return fail(lineno, \"A needs r y ua u status\");",
        f"            u = {p}_step_applied(&s, v[0], v[1], v[2]);",
        "            check(&st, lineno, u, v[3], s.status, v[4]);",
        "            break;",
        "        case 'R':",
        f"            if (k < 2) return fail(lineno, \"R needs rate ret\");",
        f"            ret(&st, lineno, {p}_set_rate_limit(&s, v[0]), v[1]);",
        "            break;",
        "        case 'Z':",
        f"            if (k < 3) return fail(lineno, \"Z needs y u ret\");",
        f"            ret(&st, lineno, {p}_reset(&s, v[0], v[1]), v[2]);",
        "            break;",
    ]
    if ff:
        cases += [
            "        case 'F':",
            f"            if (k < {n + 4}) return fail(lineno, \"F needs r y d1..d{n} u status\");",
            f"            u = {p}_step_ff(&s, v[0], v[1], v + 2);",
            f"            check(&st, lineno, u, v[{n + 2}], s.status, v[{n + 3}]);",
            "            break;",
            "        case 'T':",
            f"            if (k < 4) return fail(lineno, \"T needs wo wc b0 ret\");",
            f"            ret(&st, lineno, {p}_retune(&s, v[0], v[1], v[2]), v[3]);",
            "            break;",
        ]
    return f"""/* {p}_main.c - replays {p}_vectors.txt through the exported controller (make test);
 * generated by adrc-design {_version()}. Exit status 0 when every output, status word and
 * return value matches (outputs within the file's tolerance t), 1 otherwise. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "{p}.h"

typedef struct {{
    long samples, mismatches;
    double tol, worst;
}} stats;

static int fail(long lineno, const char *what)
{{
    fprintf(stderr, "{p}_vectors.txt:%ld: %s\\n", lineno, what);
    return 2;
}}

static void check(stats *st, long lineno, double u, double u_exp, unsigned status, double status_exp)
{{
    const double d = fabs(u - u_exp);
    st->samples++;
    if (d > st->worst) st->worst = d;
    if (!(d <= st->tol) || status != (unsigned)status_exp) {{
        if (st->mismatches < 10)
            printf("line %ld: u = %.17g (expected %.17g), status %u (expected %u)\\n", lineno, u,
                   u_exp, status, (unsigned)status_exp);
        st->mismatches++;
    }}
}}

static void ret(stats *st, long lineno, int got, double expected)
{{
    if (got != (int)expected) {{
        printf("line %ld: returned %d (expected %d)\\n", lineno, got, (int)expected);
        st->mismatches++;
    }}
}}

int main(int argc, char **argv)
{{
    const char *path = argc > 1 ? argv[1] : "{p}_vectors.txt";
    FILE *f = fopen(path, "r");
    char line[4096];
    long lineno = 0;
    stats st = {{0, 0, 0.0, 0.0}};
    {p}_state s;
    if (f == NULL) {{
        fprintf(stderr, "cannot open %s\\n", path);
        return 2;
    }}
    {p}_init(&s);
    while (fgets(line, sizeof line, f) != NULL) {{
        double v[32];
        int k = 0;
        char *p = line + 1, *end;
        double u;
        lineno++;
        if (line[0] == '#' || line[0] == '\\n') continue;
        while (k < 32) {{
            const double x = strtod(p, &end);
            if (end == p) break;
            v[k++] = x;
            p = end;
        }}
        switch (line[0]) {{
        case 't':
            if (k < 1) return fail(lineno, "t needs the tolerance");
            st.tol = v[0];
            break;
{chr(10).join(cases)}
        default:
            return fail(lineno, "unknown operation");
        }}
        (void)u;
    }}
    fclose(f);
    printf("{p}: %ld samples, %ld mismatches, largest |u - u_expected| = %.3g (tolerance %.3g)\\n",
           st.samples, st.mismatches, st.worst, st.tol);
    return st.mismatches == 0 && st.samples > 0 ? 0 : 1;
}}
"""


def _makefile(prefix: str) -> str:
    p = prefix
    return f"""# Build and replay the test vectors of {p}: make test (generated by adrc-design {_version()}).
# The strict flags are the ones the toolkit's tests use; add your own in CFLAGS.
CC ?= cc
STRICT_CFLAGS = -std=c99 -O2 -ffp-contract=off -Wall -Wextra -pedantic -Werror
LDLIBS = -lm

test: {p}_test
\t./{p}_test {p}_vectors.txt

{p}_test: {p}_main.c {p}.c {p}.h
\t$(CC) $(STRICT_CFLAGS) $(CFLAGS) -o $@ {p}_main.c {p}.c $(LDLIBS)

clean:
\trm -f {p}_test

.PHONY: test clean
"""


# ----------------------------------------------------------------------------- public API
def generate_c(design: "LADRCDesign", *, u_min: float | None = None, u_max: float | None = None,
               prefix: str = "adrc", precision: str = "double",
               plan: FixedPointPlan | None = None, finding=None,
               harness: bool = True) -> CSource:
    """C99 header and source of a discrete design.

    Parameters
    ----------
    design : LADRCDesign
        A discrete design (``h`` set).
    u_min, u_max : float, optional
        Output limits (``u_min < u_max``); for ``"fixed"`` they are the plan's.
    prefix : str
        C identifier for the files, the state type and the functions (default ``"adrc"``).
    precision : {"double", "float", "fixed"}
        Arithmetic of the generated code.
    plan : FixedPointPlan, optional
        Required for ``"fixed"`` (:func:`adrc_design.export.fixed.fixed_point_plan`).
    finding : PrecisionFinding, optional
        The precision check's verdict (:func:`adrc_design.export.precision.check_precision`),
        recorded in the header (an inadequate one as a warning).
    harness : bool
        Also make the test harness (:func:`make_test_vectors`, ``PREFIX_main.c``, ``Makefile``).

    Returns
    -------
    CSource

    Raises
    ------
    TypeError
        ``design`` is not an ``LADRCDesign``; a limit or the prefix of the wrong type.
    ValueError
        Continuous design; invalid prefix or precision; limits not finite or not ordered;
        a coefficient that the precision cannot represent; ``plan`` missing for ``"fixed"``, or
        a plan of another design or with other limits.
    """
    from .._validation import check_real
    from ..design import LADRCDesign

    if not isinstance(design, LADRCDesign):
        raise TypeError(f"design must be an LADRCDesign, got {type(design).__name__}")
    if design.h is None:
        raise ValueError("design.h must be a finite float > 0 for C code, got None")
    prefix = check_prefix(prefix)
    precision = check_choice("precision", precision, PRECISIONS)
    lims = [None if v is None else check_real(nm, v, what="None or a finite float")
            for nm, v in (("u_min", u_min), ("u_max", u_max))]
    if lims[0] is not None and lims[1] is not None and not lims[0] < lims[1]:
        raise ValueError(f"u_min must be < u_max, got u_min={lims[0]}, u_max={lims[1]}")
    if precision == "fixed":
        if not isinstance(plan, FixedPointPlan):
            raise ValueError("precision 'fixed' needs a FixedPointPlan (fixed_point_plan(...))")
        if plan.design != design.to_dict():
            raise ValueError("plan was made for another design")
        if tuple(plan.u_limits_float) != tuple(lims):
            raise ValueError(f"plan limits {plan.u_limits_float} differ from u_min, u_max {tuple(lims)}")
        code = _generate_fixed(design, plan, prefix, finding)
    else:
        if lims[0] is not None and precision == "float" and lims[1] is not None and \
                not _float32(lims[0]) < _float32(lims[1]):
            raise ValueError("u_min and u_max round to the same float")
        code = _generate_float(design, lims[0], lims[1], prefix, precision, finding)
    if not harness:
        return code
    vectors, _ = make_test_vectors(design, precision, plan=plan, u_min=lims[0], u_max=lims[1])
    return replace(code, harness={f"{prefix}_vectors.txt": vectors,
                                  f"{prefix}_main.c": _main_c(prefix, precision, design.order),
                                  "Makefile": _makefile(prefix)})


def check_out_dir(out_dir, force: bool = False) -> Path:
    """Validate an output directory before any work: ValueError naming ``--out`` otherwise.

    The toolkit's rules for output folders (:func:`adrc_design.outputs.check_output_dir`): a
    missing or empty folder, or one holding only a previous export, is fine; one holding other
    files (a firmware source tree) needs ``force``.

    Parameters
    ----------
    out_dir : str or os.PathLike
    force : bool
        Write into a folder that holds other files, keeping them.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        It exists and is not a folder, lies below a file, nothing can be created there, or it
        holds files the export did not write (without ``force``).
    """
    # the toolkit's one check of output folders (same messages for every command)
    return check_output_dir(out_dir, "--out", verb="export", force=force)


def write_c(code: CSource, out_dir, force: bool = False) -> list[Path]:
    """Write the files of ``code`` (:meth:`CSource.files`) into ``out_dir`` atomically.

    Through :func:`adrc_design.outputs.atomic_dir`: a new ``out_dir`` appears whole, a previous
    export there is replaced whole; with ``force`` (a firmware source tree) each file is
    renamed into place and the folder's other files stay. Nothing is left behind on failure.

    Parameters
    ----------
    code : CSource
    out_dir : str or os.PathLike
    force : bool
        Write into a folder that holds other files, keeping them.

    Returns
    -------
    list of pathlib.Path
        The written files.

    Raises
    ------
    ValueError
        ``out_dir`` is not usable (see :func:`check_out_dir`).
    """
    out = Path(out_dir)
    with atomic_dir(out, "--out", verb="export", force=force) as stage:
        for name, text in code.files().items():
            with open(stage / name, "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text)
    return [out / name for name in code.files()]


def export_c(design: "LADRCDesign", out_dir, *, force: bool = False,
             accept_precision_loss: bool = False, loop=None, **kwargs) -> list[Path]:
    """Check the precision, :func:`generate_c`, then :func:`write_c`; returns the written paths.

    Parameters
    ----------
    design : LADRCDesign
    out_dir : str or os.PathLike
    force : bool
        Write into a folder that holds other files, keeping them (see :func:`write_c`).
    accept_precision_loss : bool
        Write even when the precision cannot hold the design (the finding goes in the header).
    loop : PrecisionLoop, optional
        The loop of the precision check (default the design's own model,
        :class:`~adrc_design.export.precision.ChainLoop`).
    **kwargs
        Keywords of :func:`generate_c`.

    Returns
    -------
    list of pathlib.Path

    Raises
    ------
    NumericallyUnreliableError
        The precision cannot hold the design (poles or error figures out of tolerance) and
        ``accept_precision_loss`` is false; nothing is written.
    """
    from ..errors import NumericallyUnreliableError
    from .precision import check_precision

    check_out_dir(out_dir, force)
    finding = check_precision(design, kwargs.get("precision", "double"), plan=kwargs.get("plan"),
                              u_min=kwargs.get("u_min"), u_max=kwargs.get("u_max"), loop=loop)
    if not finding.adequate and not accept_precision_loss:
        raise NumericallyUnreliableError(f"the precision cannot hold the design: {finding.summary()}")
    return write_c(generate_c(design, finding=finding, **kwargs), out_dir, force)
