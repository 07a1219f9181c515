"""Fixed point: the integer primitives against exact rational arithmetic, the Q formats, and the
compiled fixed-point C, the pure-Python model and the compiled replay agreeing word for word.

One shared library per module holds every variant (W = 16, 24, 32, 40, 64; orders 1-3; with
and without limits); without a C compiler those tests are skipped, saying so.
"""

from __future__ import annotations

import ctypes
import math
import random
import shutil
import subprocess
from fractions import Fraction

import numpy as np
import pytest

from adrc_design import LADRCDesign
from adrc_design.export import _kernels as K
from adrc_design.export.c import generate_c
from adrc_design.export.fixed import (
    FixedPointController,
    SignalRanges,
    _format_for_range,
    fixed_point_plan,
    mul_round,
    quantize,
    word_max,
)
from adrc_design.export.fixed import replay_fixed, signal_ranges
from adrc_design.paper import paper_case, paper_design, paper_scenario
from adrc_design.studies.wordlength import record_closed_loop

CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc, clang) on PATH")

PAPER = paper_design(h=1e-8)
PAPER_RANGES = SignalRanges(0.7, (8.8e4, 1.6e10), 44.0, source="test")


def _round_half_away(q: Fraction) -> int:
    """Independent reference: nearest integer, halves away from zero."""
    s = -1 if q < 0 else 1
    a = abs(q)
    f = math.floor(a)
    return s * (f + 1 if a - f >= Fraction(1, 2) else f)


def _ref_mul(a, b, shift, W):
    v = _round_half_away(Fraction(a * b) / Fraction(2) ** shift)
    m = word_max(W)
    return max(-m, min(m, v))


# ----------------------------------------------------------------------------- primitives
@pytest.mark.parametrize("W", [16, 24, 32, 33, 48, 64])
def test_mul_round_is_exact_rounding_half_away_from_zero(W):
    rng = random.Random(W)
    m = word_max(W)
    cases = [(3, 1, 1), (-3, 1, 1), (1, 1, 1), (-1, 1, 1), (5, 1, 2), (-6, 1, 2), (m, m, 0),
             (m, m, 2 * W), (-m, m, 2 * W - 2), (m, -m, 127), (m, 1, -W), (0, m, -200), (7, 3, 200)]
    for _ in range(3000):
        cases.append((rng.randint(-m, m), rng.randint(-m, m), rng.randint(-2 * W, 2 * W + 10)))
    for a, b, s in cases:
        assert mul_round(a, b, s, W) == _ref_mul(a, b, s, W), (a, b, s)
        assert K.mulr(a, b, s, m) == _ref_mul(a, b, s, W), (a, b, s)  # the compiled twin


@pytest.mark.parametrize("W", [16, 32, 64])
def test_quantize_is_exact(W):
    rng = random.Random(W + 1)
    m = word_max(W)
    xs = [0.5, -0.5, 1.5, -2.5, 0.49999999999999994, -0.49999999999999994, 1e-300, 2.0**60,
          -(2.0**70), 1e308, 0.7, -0.7]
    xs += [rng.uniform(-4, 4) for _ in range(500)] + [rng.uniform(-1, 1) * 2.0**rng.randint(-60, 70)
                                                      for _ in range(500)]
    for x in xs:
        for f in (0, 3, 29, W, -6, 90):
            ref = max(-m, min(m, _round_half_away(Fraction(x) * Fraction(2) ** f)))
            assert quantize(x, f, W) == ref, (x, f)
            assert K._from_double(x, f, m) == ref, (x, f)
    for x, q in ((math.nan, 0), (math.inf, m), (-math.inf, -m)):
        assert quantize(x, 5, W) == q and K._from_double(x, 5, m) == q


@pytest.mark.parametrize("W", [16, 40, 64])
def test_formats_cover_the_range_with_headroom_and_coefficients_use_the_word(W):
    for rng_, hb in ((0.7, 2), (1.6e10, 0), (3e-6, 3), (44.0, 1)):
        f = _format_for_range(rng_, W, hb)
        assert rng_ * 2**hb <= f.max_value < 2 * rng_ * 2**hb * (1 + 2.0**(2 - W))
    plan = fixed_point_plan(PAPER, W, PAPER_RANGES)
    for c in plan.coefficients.values():
        assert abs(c.q) <= word_max(W)
        assert abs(c.q) >= 2 ** (W - 2) - 1  # no wasted leading bit
        assert c.relative_error <= 2.0 ** (2 - W)


def test_plan_follows_the_zoh_structure_and_the_shift_rule():
    plan = fixed_point_plan(PAPER, 32, PAPER_RANGES, u_min=-1.0, u_max=1.0)
    assert set(plan.coefficients) == {"L1", "L2", "L3", "KV1", "KV2", "KV3", "PHI12", "PHI13",
                                      "PHI23", "G1", "G2", "NEGB0"}  # no G3, no PHI2x below diag
    for a in plan.step:
        for t in a.terms:
            if t.coef is not None:
                c = plan.coefficients[t.coef]
                assert t.shift == c.frac + plan.signal_format(t.src).frac - plan.signal_format(a.target).frac
            else:  # plain terms only between signals of one format: exact
                assert plan.signal_format(t.src) == plan.signal_format(a.target)
    k, b0 = PAPER.k, PAPER.b0
    vals = {n: c.value for n, c in plan.coefficients.items()}
    assert vals["KV1"] == k[0] / b0 and vals["KV2"] == -k[1] / b0 and vals["KV3"] == -1 / b0
    assert plan.u_limits == (-(2 ** plan.formats["u"].frac), 2 ** plan.formats["u"].frac)


def test_plan_rejects_bad_input():
    with pytest.raises(ValueError, match="word_bits"):
        fixed_point_plan(PAPER, 12, PAPER_RANGES)
    with pytest.raises(TypeError):
        fixed_point_plan(PAPER, 32.0, PAPER_RANGES)
    with pytest.raises(ValueError, match="ranges.states"):
        fixed_point_plan(PAPER, 32, SignalRanges(1.0, (1.0,), 1.0))
    with pytest.raises(ValueError, match="u_min must be < u_max"):
        fixed_point_plan(PAPER, 32, PAPER_RANGES, u_min=1.0, u_max=0.0)
    with pytest.raises(ValueError, match="range of z3"):
        SignalRanges(1.0, (1.0, math.nan), 1.0)
    with pytest.raises(ValueError):
        fixed_point_plan(paper_design(), 32, PAPER_RANGES)  # continuous


# ----------------------------------------------------------------------------- C == model
#: (name, design, W, u_min, u_max, ranges)
VARIANTS = [
    ("q16", PAPER, 16, -1.0, 1.0, PAPER_RANGES),
    ("q24", PAPER, 24, -1.0, 1.0, PAPER_RANGES),
    ("q32", PAPER, 32, None, None, PAPER_RANGES),
    ("q40", PAPER, 40, -1.0, 1.0, PAPER_RANGES),
    ("q64", PAPER, 64, -1.0, 1.0, PAPER_RANGES),
    ("o1m", LADRCDesign(order=1, b0=2.0, wo=300.0, wc=80.0, h=1e-3, p_on="measured"), 20, -0.5, 2.0,
     SignalRanges(1.0, (50.0,), 30.0)),
    ("o3", LADRCDesign(order=3, b0=-5.0, wo=60.0, wc=15.0, h=1e-3), 48, None, 3.0,
     SignalRanges(1.0, (30.0, 900.0, 5e3), 2e3)),
    # a reset at 4 of 5 needs f = -10, beyond the given z2 range 1.25 (x 4 headroom)
    ("o1reset", LADRCDesign(order=1, b0=2.5, wo=200.0, wc=50.0, h=1e-3), 32, -5.0, 5.0,
     SignalRanges(1.0, (1.25,), 5.5)),
]
PLANS = {name: fixed_point_plan(d, W, rg, u_min=lo, u_max=hi)
         for name, d, W, lo, hi, rg in VARIANTS}


def _word(W):
    return ctypes.c_int16 if W <= 16 else (ctypes.c_int32 if W <= 32 else ctypes.c_int64)


class _Q:
    """ctypes view of one exported fixed-point controller."""

    def __init__(self, lib, name, plan):
        w = _word(plan.word_bits)
        N = plan.n_states

        class State(ctypes.Structure):
            _fields_ = [("z", w * N), ("x", w * N), ("u", w), ("du", w), ("rate_on", ctypes.c_int),
                        ("status", ctypes.c_uint)]

        self.s = State()
        self.ref = ctypes.byref(self.s)
        self.init = lambda: getattr(lib, f"{name}_init")(self.ref)
        vp, dbl = ctypes.c_void_p, ctypes.c_double
        for attr, cname, args, res in (
                ("_step_q", "step_q", [vp, w, w], w), ("_reset_q", "reset_q", [vp, w, w], None),
                ("_step_applied_q", "step_applied_q", [vp, w, w, w], w),
                ("_step", "step", [vp, dbl, dbl], dbl), ("_reset", "reset", [vp, dbl, dbl], ctypes.c_int),
                ("_step_applied", "step_applied", [vp, dbl, dbl, dbl], dbl),
                ("_set_rate_limit", "set_rate_limit", [vp, dbl], ctypes.c_int)):
            fn = getattr(lib, f"{name}_{cname}")
            fn.argtypes, fn.restype = args, res
            setattr(self, attr, fn)
        self.N = N
        self.init()

    def state(self):
        return ({f"x{i + 1}": self.s.x[i] for i in range(self.N)}
                | {f"z{i + 1}": self.s.z[i] for i in range(self.N)} | {"u": self.s.u})


@pytest.fixture(scope="module")
def qlib(tmp_path_factory):
    if CC is None:
        pytest.skip("no C compiler (cc, gcc, clang) on PATH")
    d = tmp_path_factory.mktemp("fixed")
    cfiles = []
    for name, des, W, lo, hi, _ in VARIANTS:
        code = generate_c(des, u_min=lo, u_max=hi, precision="fixed", plan=PLANS[name], prefix=name,
                          harness=False)
        for fn, text in code.files().items():
            (d / fn).write_text(text, encoding="utf-8")
        cfiles.append(str(d / f"{name}.c"))
    lib = d / "libfixed.so"
    proc = subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", "-fPIC",
                           "-shared", "-o", str(lib), *cfiles, "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return ctypes.CDLL(str(lib))


@pytest.fixture(scope="module")
def paper_inputs():
    sc = paper_scenario(duration=30e-6)
    rec = record_closed_loop(paper_case().replace(scenario=sc))
    return rec.r, rec.y


@needs_cc
@pytest.mark.parametrize("name", [v[0] for v in VARIANTS])
def test_compiled_fixed_point_equals_the_model_on_raw_words(qlib, name):
    """Random words over the whole range (saturation, clamping, large shifts): identical."""
    plan = PLANS[name]
    c = _Q(qlib, name, plan)
    m = FixedPointController(plan)
    W = plan.word_bits
    rng = random.Random(W)
    mx = word_max(W)
    typ_max = 2 ** (8 * ctypes.sizeof(_word(W)) - 1) - 1
    for scale in (mx, mx >> (W // 2), 1000):
        c.init()
        m.init()
        for _ in range(1500):
            r, y = rng.randint(-scale, scale), rng.randint(-scale, scale)
            assert c._step_q(c.ref, r, y) == m.step_q(r, y)
        assert c.state() == m.state
    # words beyond W bits (and the type's extremes) are saturated on entry, in both
    for r, y in ((typ_max, -typ_max - 1), (-typ_max - 1, typ_max), (mx, -mx)):
        assert c._step_q(c.ref, r, y) == m.step_q(r, y)
    c._reset_q(c.ref, mx // 3, -mx // 5)
    m.reset_q(mx // 3, -mx // 5)
    assert c.state() == m.state


@needs_cc
@pytest.mark.parametrize("name", ["q16", "q32", "q64", "o1m", "o3"])
def test_compiled_fixed_point_equals_the_model_on_doubles(qlib, paper_inputs, name):
    plan = PLANS[name]
    c = _Q(qlib, name, plan)
    m = FixedPointController(plan)
    if name.startswith("q"):
        r, y = paper_inputs
        r, y = r[:1200], y[:1200]
    else:
        rng = np.random.default_rng(3)
        r, y = rng.uniform(-0.9, 0.9, 1500), rng.uniform(-0.9, 0.9, 1500)
    r = np.concatenate([r, [math.nan, math.inf, -1e300, 0.5]])
    y = np.concatenate([y, [0.1, -math.inf, 1e300, math.nan]])
    uc = [c._step(c.ref, a, b) for a, b in zip(r.tolist(), y.tolist())]
    um = [m.step(a, b) for a, b in zip(r.tolist(), y.tolist())]
    assert uc == um
    c._reset(c.ref, 0.25, 0.4)
    m.reset(0.25, 0.4)
    assert c.state() == m.state


def test_compiled_replay_equals_the_model(paper_inputs):
    """The numba replay of the word-length study is the same integer update."""
    r, y = paper_inputs
    r, y = r[:800], y[:800]
    for name in ("q16", "q32", "q64", "o1m", "o3"):
        plan = PLANS[name]
        m = FixedPointController(plan)
        uq = replay_fixed(plan, r, y)
        fp = plan.signal_format("r")
        assert uq.tolist() == [m.step_q(fp.quantize(a), fp.quantize(b))
                               for a, b in zip(r.tolist(), y.tolist())], name


def test_fixed_point_converges_to_double_with_the_word_length(paper_inputs):
    """On the paper's inputs, with ranges recorded there: no saturation, and the error against
    the double runtime shrinks with W (about 2**-W)."""
    r, y = paper_inputs
    rg = signal_ranges(PAPER, r, y, u_min=-1.0, u_max=1.0)
    ctl = PAPER.runtime(u_min=-1.0, u_max=1.0)
    u_d = np.array([ctl.step(a, b) for a, b in zip(r.tolist(), y.tolist())])
    errs = {}
    for W in (20, 28, 36, 48):
        plan = fixed_point_plan(PAPER, W, rg, u_min=-1.0, u_max=1.0)
        m = FixedPointController(plan)
        peak = 0
        u = []
        for a, b in zip(r.tolist(), y.tolist()):
            u.append(m.step(a, b))
            peak = max(peak, max(abs(v) for v in m.s.values()))
        assert peak < word_max(W)  # the recorded ranges with headroom: nothing saturates
        errs[W] = float(np.max(np.abs(np.array(u) - u_d)))
    assert errs[20] > errs[28] > errs[36] > errs[48]
    # open loop, the rounding in the integrating f estimate adds up: 4e-3 at W = 28 (measured)
    assert errs[48] < 1e-8 and errs[28] < 1e-2


def test_fixed_point_bumpless_reset():
    """reset(y, u) then step(y, y) returns u to within the rounding of f = -b0 u (a few LSB)."""
    plan = PLANS["q32"]
    m = FixedPointController(plan)
    fu = plan.formats["u"]
    for y, u in ((0.3, 0.2), (-0.5, -0.45), (0.0, 0.0), (0.1, 0.9)):
        m.reset(y, u)
        assert m.s["x1"] == plan.signal_format("y").quantize(y) and m.s["x2"] == 0
        u1 = m.step(y, y)
        assert m.s["e"] == 0  # zero innovation
        assert abs(u1 - u) <= 4 * fu.lsb + abs(fu.to_float(fu.quantize(u)) - u)


# ----------------------------------------------------------------------------- the fuller API
def _fixed_script(plan, seed, n_ops=1200):
    """Random double inputs over the whole API: plain and applied-u samples, non-finite inputs,
    rate limits on and off and resets (within the limits)."""
    rng = np.random.default_rng(seed)
    lo, hi = plan.u_limits_float
    um = 0.8 * min([abs(v) for v in (lo, hi) if v is not None] or [1.0])
    pos = plan.ranges.position
    ops = []
    for k in range(n_ops):
        r, y = (float(v) for v in rng.uniform(-0.5, 0.5, 2) * pos)
        if k % 173 == 11:
            ops.append(("rate", float(rng.choice([math.inf, 0.02 * um / plan.design["h"]]))))
        if k % 311 == 40:
            ops.append(("reset", r, float(rng.uniform(-um, um))))
        if k % 41 == 5:
            bad = [math.nan, math.inf, -math.inf][k % 3]
            r, y = (bad, y) if k % 2 else (r, bad)
        ua = float(rng.uniform(-um, um)) if k % 3 == 2 else None
        if k % 97 == 8:
            ua = math.nan
        ops.append(("step", r, y, ua))
    return ops


@needs_cc
@pytest.mark.parametrize("name", [v[0] for v in VARIANTS])
def test_the_whole_api_agrees_with_the_model(qlib, name):
    """Reset, rate limit, applied u, non-finite inputs: C and the model word for word, status too."""
    plan = PLANS[name]
    c = _Q(qlib, name, plan)
    m = FixedPointController(plan)
    seen = set()
    for op in _fixed_script(plan, seed=len(name)):
        if op[0] == "rate":
            assert c._set_rate_limit(c.ref, op[1]) == 0
            m.set_rate_limit(op[1])
        elif op[0] == "reset":
            assert c._reset(c.ref, op[1], op[2]) == 0
            m.reset(op[1], op[2])
        else:
            _, r, y, ua = op
            if ua is None:
                assert c._step(c.ref, r, y) == m.step(r, y)
            else:
                assert c._step_applied(c.ref, r, y, ua) == m.step_applied(r, y, ua)
            assert c.s.status == m.status
            seen.add(m.status)
        assert c.state() == m.state
    assert any(st & 4 for st in seen) and any(st & 2 for st in seen)
    assert c._reset(c.ref, math.nan, 0.0) == -1 and c._set_rate_limit(c.ref, -1.0) == -1
    assert c.state() == m.state
    with pytest.raises(ValueError):
        m.reset(math.nan, 0.0)


@needs_cc
def test_reset_of_a_held_control_near_the_limit_returns_it(qlib):
    """Order 1, b0 = 2.5, u in [-5, 5], ranges 1, 1.25, 5.5, W = 32: reset(y=0, u=4) then
    step(0, 0) returns 4.0 (f = -10 needs the z2 format widened to |b0| u_max)."""
    plan = PLANS["o1reset"]
    assert plan.formats["z2"].max_value >= 2.5 * 5.0
    assert any("widened" in note for note in plan.notes)
    m = FixedPointController(plan)
    m.reset(0.0, 4.0)
    assert m.step(0.0, 0.0) == 4.0
    c = _Q(qlib, "o1reset", plan)
    c._reset(c.ref, 0.0, 4.0)
    assert c._step(c.ref, 0.0, 0.0) == 4.0


@pytest.mark.parametrize("name", ["o1m", "o3", "o1reset", "q24"])
def test_reset_is_exact(name):
    """reset(y, u) then step(y, y) returns the word of u itself whenever one step of the f word
    moves the law at rest by at most one u word (the reset picks the f whose law gives u), and
    the nearest reachable word otherwise (one f step = |KV_N| 2^-shift u words, derived from
    the plan; o3's formats give 1.6)."""
    plan = PLANS[name]
    m = FixedPointController(plan)
    fu, fp = plan.formats["u"], plan.signal_format("y")
    N = plan.n_states
    spacing = Fraction(abs(plan.coefficients[f"KV{N}"].q)) / Fraction(2) ** plan.law_shift()
    lo, hi = plan.u_limits_float
    rng = np.random.default_rng(1)
    us = rng.uniform(-1.0 if lo is None else lo, 1.0 if hi is None else hi, 300)
    ys = rng.uniform(-0.5, 0.5, 300) * plan.ranges.position
    worst = 0
    for y, u in zip(ys.tolist(), us.tolist()):
        m.reset(y, u)
        miss = abs(m.step_q(fp.quantize(y), fp.quantize(y)) - fu.quantize(u))
        worst = max(worst, miss)
        # the reachable words round(k spacing) leave gaps of at most ceil(spacing)
        assert miss <= math.ceil(spacing) // 2
    assert worst == 0 or spacing > 1


@pytest.mark.parametrize("ranges", [SignalRanges(1e300, (1.0, 1.0), 1.0),
                                    SignalRanges(1e300, (1e300, 1e300), 1e300),
                                    SignalRanges(1.0, (1.0, 1.0), 1e300)])
def test_ranges_that_cannot_represent_the_design_are_refused(ranges):
    """Formats in which a term of the update is identically zero even at 64 bits, or that do not
    resolve the limits: refused, naming the ranges as the caller names them."""
    d = LADRCDesign(order=2, b0=3.0, wo=300.0, wc=100.0, h=1e-3)
    with pytest.raises(ValueError, match="--ranges .*cannot represent the design"):
        fixed_point_plan(d, 32, ranges, u_min=-1.0, u_max=1.0, names={"ranges": "--ranges"})


def test_a_term_lost_only_to_the_word_length_is_a_note():
    """The paper design at W = 16 loses PHI13 * z3 -> x1 (h^2/2 times the z3 format is below the
    position LSB); at 64 bits nothing is lost: a note for the precision check, no refusal."""
    plan = fixed_point_plan(PAPER, 16, PAPER_RANGES, u_min=-1.0, u_max=1.0)
    assert any("W = 16" in n and "PHI13 * z3 -> x1 rounds to zero" in n for n in plan.notes)
    assert not any("rounds to zero" in n for n in fixed_point_plan(PAPER, 64, PAPER_RANGES).notes)


def test_messages_name_what_the_caller_calls_things():
    """The library names its own parameters (u_min, ranges) unless the caller passes its names:
    the word-length study has no --u-min, the export command has."""
    d = LADRCDesign(order=1, b0=2.0, wo=300.0, wc=80.0, h=1e-3)
    rg = SignalRanges(1.0, (50.0,), 1e-6)
    with pytest.raises(ValueError) as exc:
        fixed_point_plan(d, 16, rg, u_min=-1e6, u_max=1e6)
    assert "u_min=" in str(exc.value) and "--u-min" not in str(exc.value)
    with pytest.raises(ValueError, match="--u-min=-1000000.0, --u-max=1000000.0"):
        fixed_point_plan(d, 16, rg, u_min=-1e6, u_max=1e6, names={"u_min": "--u-min",
                                                                   "u_max": "--u-max"})
