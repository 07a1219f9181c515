"""C99 code of a discrete LADRC design: ``PREFIX.h`` and ``PREFIX.c``, no dynamic memory.

API (``PREFIX`` defaults to ``adrc``)::

    typedef struct { ... } adrc_state;                      /* estimate, prediction, last u */
    void   adrc_init(adrc_state *s);                       /* zero state */
    void   adrc_reset(adrc_state *s, double y, double u);  /* bumpless start */
    double adrc_step(adrc_state *s, double r, double y);   /* one sample: returns the applied u */

plus, for ``precision="fixed"``, the same on words: ``adrc_reset_q`` and ``adrc_step_q``.

The update is the runtime's (:class:`adrc_design.LADRCController`): correct with ``y(k)``, control
from the corrected estimate, clamp, predict with the applied ``u`` (Miklosovic, Radke & Gao 2006).

Bumpless reset ``reset(y, u)``: the controller takes over a plant held at rest at output ``y``
by the control ``u`` (limited as ``step`` limits it). It sets the estimate and the prediction to
``z = x = [y, 0, ..., 0, -b0 u]``: zero innovation at the next sample if ``y`` has not moved
(``z1 = y``), no motion (derivatives 0), and a total disturbance ``f = -b0 u`` that balances the
held control (``y^(n) = f + b0 u = 0``). The next ``step(y, y)`` then returns ``u`` up to one
rounding (exactly in most cases) and holding ``r = y`` keeps it there, because that state is the
fixed point of the update; a reference ``r != y`` adds only the proportional step
``k1 (r - y) / b0``.

How the code is printed
-----------------------
* ``double`` and ``float``: the update expressions are sympy expressions in named symbols,
  built unevaluated in the runtime's operation order and printed by sympy's C99 printer
  (``sympy.printing.c.ccode`` with ``order="none"``, which keeps the argument order and
  parenthesises nested sums): C then evaluates every sum left to right as the runtime's Python
  does, and the ``double`` code gives bit-identical results (compiled without floating-point
  contraction, ``-ffp-contract=off``, and without ``-ffast-math``). Zero entries of the ZOH
  model are dropped and unit entries not multiplied, as in the runtime. The numbers are named
  ``static const`` coefficients with hexadecimal literals (exact) rather than printed decimals.
* ``fixed``: the printer does not serve here: the operations (products rounded by a constant
  shift with saturation, saturating sums) are not sympy expressions. The code is printed from the
  :class:`~adrc_design.export.fixed.FixedPointPlan`'s operation list, which the bit-exact
  Python model interprets too, so that C and model cannot drift apart.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from .._validation import check_choice
from ..errors import InvalidParameterError
from ..outputs import atomic_dir, check_output_dir
from .fixed import ROUNDING, FixedPointPlan, word_max

if TYPE_CHECKING:  # pragma: no cover
    from ..design import LADRCDesign

__all__ = ["PRECISIONS", "CSource", "check_prefix", "check_out_dir", "generate_c", "write_c",
           "export_c"]

#: allowed values of ``precision``
PRECISIONS = ("double", "float", "fixed")

_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary".split())
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def check_prefix(prefix) -> str:
    """``prefix`` if it is a valid C identifier (not a keyword, not reserved), else ValueError.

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
        Not an identifier, a C keyword, reserved (leading underscore) or longer than 31
        characters (C99's guaranteed significant length of external names).
    """
    if not isinstance(prefix, str):
        raise TypeError(f"prefix must be a string (a C identifier), got {type(prefix).__name__}")
    if not _IDENT.match(prefix) or prefix in _C_KEYWORDS or prefix.startswith("_") \
            or len(prefix) > 24:
        raise InvalidParameterError(
            f"prefix must be a C identifier (letters, digits, '_', not starting with a digit or "
            f"'_', not a keyword, at most 24 characters so that PREFIX_reset_q fits C99's 31), "
            f"got {prefix!r}")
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
    """

    prefix: str
    precision: str
    header: str
    source: str
    plan: FixedPointPlan | None = None

    def files(self) -> dict[str, str]:
        """File name -> text."""
        return {f"{self.prefix}.h": self.header, f"{self.prefix}.c": self.source}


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


def _coefficients(design: "LADRCDesign"):
    """Runtime coefficients and the structure of the ZOH model (from the symbolic core)."""
    from .fixed import _structure

    n = design.order
    N = n + 1
    try:
        dm = design.discrete_matrices()
        L, k = design.beta_current, design.k
    except (OverflowError, ZeroDivisionError) as exc:
        raise InvalidParameterError(f"the design's coefficients overflow ({exc}): b0, wo, wc or h "
                                    "(--b0, --wo, --wc, --h) out of a usable range") from None
    phi_s, gam_s = _structure(n)
    vals = {f"L{i + 1}": float(L[i]) for i in range(N)}
    vals.update({f"K{i + 1}": float(k[i]) for i in range(n)})
    vals["B0"] = float(design.b0)
    for i in range(N):
        for j in range(N):
            if phi_s[i][j] is None:
                vals[_phi_name(i, j, N)] = float(dm.Phi[i, j])
        if gam_s[i] is None:
            vals[f"G{i + 1}"] = float(dm.Gamma[i, 0])
    return vals, phi_s, gam_s


def _phi_name(i: int, j: int, N: int) -> str:
    return f"PHI{i + 1}{j + 1}" if N < 10 else f"PHI{i + 1}_{j + 1}"


def _check_coefficients(vals: dict, precision: str) -> None:
    for name, v in vals.items():
        if not math.isfinite(v) or v == 0.0 or abs(v) < 2.2250738585072014e-308:
            raise InvalidParameterError(
                f"coefficient {name} = {v!r} of the design is not a finite, normal double: "
                "b0, wo, wc or h (--b0, --wo, --wc, --h) out of a usable range")
        if precision == "float":
            f = _float32(v)
            if not math.isfinite(f) or abs(f) < 1.1754943508222875e-38:
                raise InvalidParameterError(
                    f"coefficient {name} = {v!r} is not a normal float (|c| in [1.2e-38, 3.4e38]): "
                    "b0, wo, wc or h (--b0, --wo, --wc, --h) out of the range of --precision float")


def _design_lines(design: "LADRCDesign", u_min, u_max) -> list[str]:
    d = design
    lim = ("none" if u_min is None and u_max is None else
           f"u in [{'-inf' if u_min is None else repr(u_min)}, "
           f"{'+inf' if u_max is None else repr(u_max)}] "
           "(the observer is fed the applied u: the anti-windup of LADRC)")
    return [
        f"Design: order n = {d.order}, b0 = {d.b0!r}, wo = {d.wo!r} rad/s, wc = {d.wc!r} rad/s,",
        f"        h = {d.h!r} s ({1.0 / d.h:.6g} Hz), p_on = {d.p_on} "
        f"(P term on {'the estimate z1' if d.p_on == 'estimate' else 'the measured y'})",
        "Tuning variant: continuous gains (k from (s + wc)^n, used unchanged at h; observer: "
        "current",
        f"        estimator with all n+1 poles at exp(-wo h) = {math.exp(-d.wo * d.h):.9g}, "
        "Miklosovic, Radke & Gao 2006)",
        f"        wo*h = {d.wo * d.h:.6g}, wc*h = {d.wc * d.h:.6g}",
        f"Limits: {lim}",
    ]


def _update_lines(n: int, p_on: str) -> list[str]:
    N = n + 1
    law = f"k1 (r - {'y' if p_on == 'measured' else 'z1'})" + "".join(
        f" - k{i} z{i}" for i in range(2, N)) + f" - z{N}"
    return [
        "Update at each sample (the runtime's order):",
        "    e   = y - x1                         innovation against the prediction",
        f"    z_i = x_i + L_i e,  i = 1..{N}           correct with y(k)",
        f"    u   = ({law}) / b0",
        "    u   = min(max(u, u_min), u_max)      limits (NaN is not hidden)",
        "    x   = Phi z + Gamma u                predict with the APPLIED u",
        "State: z = corrected estimate [y, y', ..., f], x = prediction for the next sample.",
        "Bumpless reset(y, u): z = x = [y, 0, ..., 0, -b0 u] with u limited: zero innovation",
        "    while y holds, and the next step(y, y) returns u (the rest state of the update).",
    ]


def _comment(lines: list[str]) -> str:
    return "/*\n" + "".join(f" * {ln}".rstrip() + "\n" for ln in lines) + " */\n"


def _guard(prefix: str) -> str:
    return f"{prefix.upper()}_H"


# ----------------------------------------------------------------------------- double / float
def _float_update(design, vals, phi_s, gam_s, u_min, u_max, real: str) -> list[str]:
    """Body of ``step`` printed by sympy's C printer in the runtime's operation order."""
    import sympy as sp
    from sympy.printing.c import ccode

    n = design.order
    N = n + 1
    S = {name: sp.Symbol(name) for name in
         ["r", "y", "e", "v"] + [f"x{i}" for i in range(1, N + 1)] + [f"z{i}" for i in range(1, N + 1)]}
    C = {name: sp.Symbol(f"c_{name}") for name in vals}

    def add(a, b):
        return sp.Add(a, b, evaluate=False)

    def mul(*args):
        return sp.Mul(*args, evaluate=False)

    def neg(a):
        return sp.Mul(sp.Integer(-1), a, evaluate=False) if not isinstance(a, sp.Mul) else \
            sp.Mul(sp.Integer(-1), *a.args, evaluate=False)

    def pr(expr):
        return ccode(expr, order="none")

    out = [f"    {pr(S['e'])} = {pr(add(S['y'], neg(S['x1'])))};"]
    for i in range(1, N + 1):
        out.append(f"    z{i} = {pr(add(S[f'x{i}'], mul(C[f'L{i}'], S['e'])))};")
    p_src = S["y"] if design.p_on == "measured" else S["z1"]
    law = mul(C["K1"], add(S["r"], neg(p_src)))
    for i in range(2, N):
        law = add(law, neg(mul(C[f"K{i}"], S[f"z{i}"])))
    law = add(law, neg(S[f"z{N}"]))
    out.append(f"    v = {pr(mul(law, sp.Pow(C['B0'], -1, evaluate=False)))};")
    if u_max is not None:
        out.append("    if (v > c_UMAX) v = c_UMAX;")
    if u_min is not None:
        out.append("    if (v < c_UMIN) v = c_UMIN;")
    for i in range(N):
        expr = None
        for j in range(N):
            s = phi_s[i][j]
            if s == 0:
                continue
            t = S[f"z{j + 1}"] if s == 1 else mul(C[_phi_name(i, j, N)], S[f"z{j + 1}"])
            expr = t if expr is None else add(expr, t)
        if gam_s[i] is None:
            t = mul(C[f"G{i + 1}"], S["v"])
            expr = t if expr is None else add(expr, t)
        out.append(f"    s->x[{i}] = {pr(expr) if expr is not None else '0'};")
    for i in range(N):
        out.append(f"    s->z[{i}] = z{i + 1};")
    out.append("    s->u = v;")
    out.append(f"    return {'(double)v' if real == 'float' else 'v'};")
    return out


def _generate_float(design, u_min, u_max, prefix: str, precision: str) -> CSource:
    real = "double" if precision == "double" else "float"
    lit = _double_lit if real == "double" else _float_lit
    vals, phi_s, gam_s = _coefficients(design)
    _check_coefficients(vals, precision)
    n = design.order
    N = n + 1
    P = prefix.upper()
    head = [f"{prefix}.h - discrete Linear ADRC, generated by adrc-design {_version()} "
            "(adrc-design export --lang c)", ""]
    head += _design_lines(design, u_min, u_max)
    if real == "double":
        head += ["Precision: double (IEEE 754 binary64), in the operation order of the Python "
                 "runtime", "        (adrc_design.LADRCController): bit-identical to it when "
                 "compiled without", "        contraction (-ffp-contract=off) and without "
                 "-ffast-math."]
    else:
        head += ["Precision: float (IEEE 754 binary32) coefficients, state and arithmetic "
                 "(inputs and the", "        output converted at the API), in the runtime's "
                 "operation order; needs FLT_EVAL_METHOD == 0.",
                 "        The extended state integrates: its rounding adds up over time in "
                 "open loop (the", "        feedback bounds it in closed loop)."]
    head += [""] + _update_lines(n, design.p_on)
    header = _comment(head) + f"""#ifndef {_guard(prefix)}
#define {_guard(prefix)}

#ifdef __cplusplus
extern "C" {{
#endif

#define {P}_ORDER {n}
#define {P}_NSTATE {N}

typedef struct {{
    {real} z[{N}];  /* corrected estimate zhat(k-1) = [y, y', ..., f] */
    {real} x[{N}];  /* prediction x(k) = Phi zhat(k-1) + Gamma u(k-1) */
    {real} u;     /* last applied (limited) control */
}} {prefix}_state;

void   {prefix}_init({prefix}_state *s);                       /* zero state */
void   {prefix}_reset({prefix}_state *s, double y, double u);  /* bumpless start */
double {prefix}_step({prefix}_state *s, double r, double y);   /* one sample: returns the applied u */

#ifdef __cplusplus
}}
#endif

#endif /* {_guard(prefix)} */
"""
    src = [_comment([f"{prefix}.c - generated by adrc-design {_version()}; see {prefix}.h "
                     "for the design and the update."]), f'#include "{prefix}.h"', "",
           "/* coefficients (hexadecimal literals are exact; decimal value in the comment) */"]
    for name, v in vals.items():
        src.append(f"static const {real} c_{name} = {lit(v)};  /* {v!r} */")
    for name, v in (("UMIN", u_min), ("UMAX", u_max)):
        if v is not None:
            src.append(f"static const {real} c_{name} = {lit(v)};  /* {v!r} */")
    src += ["", f"void {prefix}_init({prefix}_state *s)", "{", "    int i;",
            f"    for (i = 0; i < {N}; ++i) {{", "        s->z[i] = 0;", "        s->x[i] = 0;",
            "    }", "    s->u = 0;", "}", "",
            f"void {prefix}_reset({prefix}_state *s, double y_in, double u_in)", "{",
            "    int i;", f"    const {real} y = ({real})y_in;", f"    {real} u = ({real})u_in;"]
    if u_max is not None:
        src.append("    if (u > c_UMAX) u = c_UMAX;")
    if u_min is not None:
        src.append("    if (u < c_UMIN) u = c_UMIN;")
    src += [f"    for (i = 0; i < {N}; ++i) {{", "        s->x[i] = 0;", "    }",
            "    s->x[0] = y;", f"    s->x[{n}] = -(c_B0 * u);  /* f = -b0 u balances the held u */",
            f"    for (i = 0; i < {N}; ++i) {{", "        s->z[i] = s->x[i];", "    }",
            "    s->u = u;", "}", "",
            f"double {prefix}_step({prefix}_state *s, double r_in, double y_in)", "{",
            f"    const {real} r = ({real})r_in;", f"    const {real} y = ({real})y_in;"]
    src += [f"    const {real} x{i + 1} = s->x[{i}];" for i in range(N)]
    src.append(f"    {real} e, v, " + ", ".join(f"z{i + 1}" for i in range(N)) + ";")
    src += _float_update(design, vals, phi_s, gam_s, u_min, u_max, real)
    src += ["}", ""]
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

/* round(x * 2^f) half away from zero (C99 round), saturated; NaN -> 0 */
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


def _generate_fixed(design, plan: FixedPointPlan, prefix: str) -> CSource:
    n = design.order
    N = n + 1
    W = plan.word_bits
    word, acc_bits, lit = _tier(W)
    P = prefix.upper()
    u_min, u_max = plan.u_limits_float
    fu = plan.formats["u"]
    fpos = plan.formats["position"]
    head = [f"{prefix}.h - discrete Linear ADRC in {W}-bit fixed point, generated by adrc-design "
            f"{_version()}", "(adrc-design export --lang c --precision fixed)", ""]
    head += _design_lines(design, u_min, u_max)
    head += [
        f"Precision: fixed point, W = {W}-bit words in {word}; products "
        + (f"exact in int{acc_bits}_t" if acc_bits else "exact in 128 bits (from 32-bit limbs)")
        + ";",
        f"        every product is shifted to its target format with {ROUNDING}",
        "        (on the magnitude) and saturated; sums run left to right, each partial sum",
        f"        saturated; saturation is symmetric, |q| <= 2^{W - 1} - 1; doubles convert with",
        "        round() (half away from zero), saturated, NaN -> 0.",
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
    head += [""] + _update_lines(n, design.p_on)
    head += ["Raw API: PREFIX_step_q / PREFIX_reset_q take and return words in the formats "
             "above (r, y:", "        position; u: u); inputs beyond the word are saturated."]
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
""" + "".join(f"#define {P}_FRAC_Z{i} {plan.formats[f'z{i}'].frac}\n" for i in range(2, N + 1)) + f"""
typedef {word} {prefix}_word;

typedef struct {{
    {prefix}_word z[{N}];  /* corrected estimate zhat(k-1) = [y, y', ..., f] */
    {prefix}_word x[{N}];  /* prediction x(k) = Phi zhat(k-1) + Gamma u(k-1) */
    {prefix}_word u;     /* last applied (limited) control */
}} {prefix}_state;

void   {prefix}_init({prefix}_state *s);                       /* zero state */
void   {prefix}_reset({prefix}_state *s, double y, double u);  /* bumpless start */
double {prefix}_step({prefix}_state *s, double r, double y);   /* one sample: returns the applied u */
void   {prefix}_reset_q({prefix}_state *s, {prefix}_word y, {prefix}_word u);
{prefix}_word {prefix}_step_q({prefix}_state *s, {prefix}_word r, {prefix}_word y);

#ifdef __cplusplus
}}
#endif

#endif /* {_guard(prefix)} */
"""
    src = [_comment([f"{prefix}.c - generated by adrc-design {_version()}; see {prefix}.h for "
                     "the design, the formats and the update."]),
           f'#include "{prefix}.h"', "#include <math.h>", "",
           _fixed_primitives(prefix, W),
           "/* coefficients: q (value = q * 2^-f) */"]
    for c in plan.coefficients.values():
        src.append(f"static const {prefix}_word c_{c.name} = {lit}({c.q});  /* f = {c.frac}: "
                   f"{c.value!r} */")
    lo_q, hi_q = plan.u_limits
    for name, q in (("UMIN", lo_q), ("UMAX", hi_q)):
        if q is not None:
            src.append(f"static const {prefix}_word c_{name} = {lit}({q});  /* "
                       f"{fu.to_float(q)!r} */")
    clamp = []
    if hi_q is not None:
        clamp.append("    if (u > c_UMAX) u = c_UMAX;")
    if lo_q is not None:
        clamp.append("    if (u < c_UMIN) u = c_UMIN;")
    src += ["", f"void {prefix}_init({prefix}_state *s)", "{", "    int i;",
            f"    for (i = 0; i < {N}; ++i) {{", "        s->z[i] = 0;", "        s->x[i] = 0;",
            "    }", "    s->u = 0;", "}", "",
            f"void {prefix}_reset_q({prefix}_state *s, {prefix}_word y_in, {prefix}_word u_in)",
            "{", "    int i;", f"    const {prefix}_word y = {prefix}_sat_in(y_in);",
            f"    {prefix}_word u = {prefix}_sat_in(u_in);"] + clamp + [
            f"    for (i = 0; i < {N}; ++i) {{", "        s->x[i] = 0;", "    }",
            "    s->x[0] = y;",
            f"    s->x[{n}] = {prefix}_mulr(c_NEGB0, u, {plan.reset_shift()});  /* f = -b0 u */",
            f"    for (i = 0; i < {N}; ++i) {{", "        s->z[i] = s->x[i];", "    }",
            "    s->u = u;", "}", "",
            f"void {prefix}_reset({prefix}_state *s, double y, double u)", "{",
            f"    {prefix}_reset_q(s, {prefix}_from_double(y, {P}_FRAC_POSITION), "
            f"{prefix}_from_double(u, {P}_FRAC_U));", "}", "",
            f"{prefix}_word {prefix}_step_q({prefix}_state *s, {prefix}_word r_in, "
            f"{prefix}_word y_in)", "{",
            f"    const {prefix}_word r = {prefix}_sat_in(r_in);",
            f"    const {prefix}_word y = {prefix}_sat_in(y_in);"]
    src += [f"    const {prefix}_word x{i + 1} = s->x[{i}];" for i in range(N)]
    src.append(f"    {prefix}_word e, d, v, u, " + ", ".join(f"z{i + 1}" for i in range(N)) + ";")
    for a in plan.step:
        if a.clamp is not None:
            src.append("    u = v;")
            src += clamp
            continue
        if a.target.startswith("x"):
            src.append(f"    s->x[{int(a.target[1:]) - 1}] = {_fixed_expr(plan, a.terms, prefix)};")
        else:
            src.append(f"    {a.target} = {_fixed_expr(plan, a.terms, prefix)};")
    src += [f"    s->z[{i}] = z{i + 1};" for i in range(N)]
    src += ["    s->u = u;", "    return u;", "}", "",
            f"double {prefix}_step({prefix}_state *s, double r, double y)", "{",
            f"    return {prefix}_to_double({prefix}_step_q(s, "
            f"{prefix}_from_double(r, {P}_FRAC_POSITION), {prefix}_from_double(y, {P}_FRAC_POSITION)), "
            f"{P}_FRAC_U);", "}", ""]
    return CSource(prefix, "fixed", header, "\n".join(src), plan)


# ----------------------------------------------------------------------------- public API
def generate_c(design: "LADRCDesign", *, u_min: float | None = None, u_max: float | None = None,
               prefix: str = "adrc", precision: str = "double",
               plan: FixedPointPlan | None = None) -> CSource:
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
        return _generate_fixed(design, plan, prefix)
    if lims[0] is not None and precision == "float" and lims[1] is not None and \
            not _float32(lims[0]) < _float32(lims[1]):
        raise ValueError("u_min and u_max round to the same float")
    return _generate_float(design, lims[0], lims[1], prefix, precision)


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
    """Write ``PREFIX.h`` and ``PREFIX.c`` into ``out_dir`` atomically.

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


def export_c(design: "LADRCDesign", out_dir, *, force: bool = False, **kwargs) -> list[Path]:
    """:func:`generate_c` then :func:`write_c`; returns the written paths.

    Parameters
    ----------
    design : LADRCDesign
    out_dir : str or os.PathLike
    force : bool
        Write into a folder that holds other files, keeping them (see :func:`write_c`).
    **kwargs
        Keywords of :func:`generate_c`.

    Returns
    -------
    list of pathlib.Path
    """
    check_out_dir(out_dir, force)
    return write_c(generate_c(design, **kwargs), out_dir, force)
