"""C export: the generated ``double`` code against the Python runtime, ``float`` against its
bit-exact model and a derived error bound, the bumpless reset and retune, the non-finite-input
policy, the fast-math guard, atomic writes and the ``export`` verb's input checks.

The generated code is compiled once per module (one shared library holding every variant,
``cc -std=c99 -O2 -ffp-contract=off -Wall -Wextra -pedantic -Werror``) and called through ctypes.
Without a C compiler the compiled tests are skipped, saying so.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import math
import os
import shutil
import subprocess

import numpy as np
import pytest

from adrc_design import LADRCDesign
from adrc_design.cli import main
from adrc_design.export.c import check_out_dir, check_prefix, generate_c, write_c
from adrc_design.export.precision import Float32Controller
from adrc_design.outputs import MARKER
from adrc_design.paper import paper_case, paper_design, paper_scenario

CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc, clang) on PATH")
CFLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-pedantic", "-Werror",
          "-fPIC", "-shared"]

PAPER = paper_design(h=1e-8)
#: (prefix, design, u_min, u_max): the variants compiled into one library, both precisions
VARIANTS = {
    "paper": (PAPER, None, None),
    "paperlim": (PAPER, -1.0, 1.0),
    "o1meas": (LADRCDesign(order=1, b0=2.0, wo=300.0, wc=80.0, h=1e-3, p_on="measured"), -0.5, 2.0),
    "o3": (LADRCDesign(order=3, b0=-5.0, wo=60.0, wc=15.0, h=1e-3), None, 3.0),
    "o2disc": (LADRCDesign(order=2, b0=30.0, wo=400.0, wc=90.0, h=1e-3,
                           controller_tuning="discrete"), -2.0, 2.0),
}


def _compile(sources: dict[str, str], out_dir) -> ctypes.CDLL:
    for name, text in sources.items():
        (out_dir / name).write_text(text, encoding="utf-8")
    lib = out_dir / "libexport.so"
    cfiles = [str(out_dir / n) for n in sources if n.endswith(".c")]
    proc = subprocess.run([CC, *CFLAGS, "-o", str(lib), *cfiles, "-lm"], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    return ctypes.CDLL(str(lib))


class _C:
    """ctypes view of one exported controller, with the runtime's method names."""

    def __init__(self, lib, prefix, real, n):
        N = n + 1
        self.real = real
        self.n = n

        class Coefs(ctypes.Structure):
            _fields_ = [("L", real * N), ("K", real * n), ("B0", real), ("G", real * n),
                        ("decay", real), ("wo", ctypes.c_double), ("wc", ctypes.c_double),
                        ("b0", ctypes.c_double)]

        class State(ctypes.Structure):
            _fields_ = [("z", real * N), ("x", real * N), ("u", real), ("offset", real),
                        ("du", real), ("rate_on", ctypes.c_int), ("r", real), ("y", real),
                        ("d", real * n), ("has_d", ctypes.c_int), ("status", ctypes.c_uint),
                        ("c", Coefs)]

        self.state = State()
        self.ref = ctypes.byref(self.state)
        dbl, vp, dp = ctypes.c_double, ctypes.c_void_p, ctypes.POINTER(ctypes.c_double)
        sig = {"init": ([vp], None), "reset": ([vp, dbl, dbl], ctypes.c_int),
               "step": ([vp, dbl, dbl], dbl), "step_ff": ([vp, dbl, dbl, dp], dbl),
               "step_applied": ([vp, dbl, dbl, dbl], dbl),
               "step_ff_applied": ([vp, dbl, dbl, dp, dbl], dbl),
               "set_rate_limit": ([vp, dbl], ctypes.c_int),
               "retune": ([vp, dbl, dbl, dbl], ctypes.c_int),
               "retune_tau": ([vp, dbl, dbl, dbl, dbl], ctypes.c_int)}
        self.f = {}
        for name, (args, res) in sig.items():
            fn = getattr(lib, f"{prefix}_{name}")
            fn.argtypes, fn.restype = args, res
            self.f[name] = fn
        self.init()

    @staticmethod
    def _d(rd):
        return None if rd is None else (ctypes.c_double * len(rd))(*rd)

    def init(self):
        self.f["init"](self.ref)

    def reset(self, y, u):
        return self.f["reset"](self.ref, y, u)

    def step(self, r, y, rd=None):
        if rd is None:
            return self.f["step"](self.ref, r, y)
        return self.f["step_ff"](self.ref, r, y, self._d(rd))

    def step_applied(self, r, y, ua, rd=None):
        if rd is None:
            return self.f["step_applied"](self.ref, r, y, ua)
        return self.f["step_ff_applied"](self.ref, r, y, self._d(rd), ua)

    def set_rate_limit(self, rate):
        return self.f["set_rate_limit"](self.ref, rate)

    def retune(self, wo, wc, b0, tau=None):
        if tau is None:
            return self.f["retune"](self.ref, wo, wc, b0)
        return self.f["retune_tau"](self.ref, wo, wc, b0, tau)

    @property
    def status(self):
        return self.state.status

    def run(self, r, y):
        step = self.f["step"]
        return np.array([step(self.ref, a, b) for a, b in zip(r.tolist(), y.tolist())])


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    if CC is None:
        pytest.skip("no C compiler (cc, gcc, clang) on PATH")
    srcs = {}
    for name, (d, lo, hi) in VARIANTS.items():
        for prec, suffix in (("double", "d"), ("float", "f")):
            srcs.update(generate_c(d, u_min=lo, u_max=hi, prefix=f"{name}_{suffix}",
                                   precision=prec, harness=False).files())
    return _compile(srcs, tmp_path_factory.mktemp("cexport"))


def _controller(lib, name, prec="double"):
    d = VARIANTS[name][0]
    real = ctypes.c_double if prec == "double" else ctypes.c_float
    return _C(lib, f"{name}_{prec[0]}", real, d.order)


def _random_inputs(seed, n=2000, scale=1.0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-scale, scale, n), rng.uniform(-scale, scale, n)


@pytest.fixture(scope="module")
def paper_loop():
    """r, y seen by the controller in 40 us of the paper's closed loop (disturbance step at 20 us)."""
    from adrc_design.studies.wordlength import record_closed_loop

    return record_closed_loop(paper_case().replace(scenario=paper_scenario(duration=40e-6)))


def _script(design, lo, hi, seed, n_ops=1500, retune_at=(500, 1000)):
    """Random operations exercising the whole API: plain, feedforward and applied-u samples,
    non-finite inputs, rate limits on and off, retunes (wo, wc and b0 together) and resets."""
    rng = np.random.default_rng(seed)
    n = design.order
    scale_u = 0.8 * min(abs(v) for v in (lo, hi) if v is not None) if (lo, hi) != (None, None) else 1.0
    ops = []
    for k in range(n_ops):
        r, y = (float(v) for v in rng.uniform(-1, 1, 2) * 1e-2)
        rd = tuple(float(v) for v in rng.standard_normal(n) * (10.0 * design.wc) ** np.arange(1, n + 1) * 1e-4)
        if k in retune_at:
            f = rng.uniform(0.7, 1.4, 3)
            ops.append(("retune", design.wo * f[0], design.wc * f[1], design.b0 * f[2]))
        elif k % 211 == 17:
            ops.append(("rate", float(rng.choice([math.inf, 0.05 * scale_u / design.h]))))
        elif k % 397 == 50:
            ops.append(("reset", r, float(rng.uniform(-scale_u, scale_u))))
        kind = k % 4
        if k % 53 == 7:  # a non-finite input somewhere
            bad = [math.nan, math.inf, -math.inf][k % 3]
            if kind == 0:
                r = bad
            elif kind == 1:
                y = bad
            elif kind == 2:
                rd = (bad,) + rd[1:]
        ua = float(rng.uniform(-scale_u, scale_u)) if kind == 3 else None
        if k % 53 == 7 and kind == 3:
            ua = math.nan
        ops.append(("step", r, y, rd if kind in (1, 2) else None, ua))
    return ops


def _play(ctl, ops, is_c):
    """Apply a script; returns the u and status of every step."""
    out = []
    for op in ops:
        if op[0] == "retune":
            if is_c:
                assert ctl.retune(*op[1:]) == 0
            else:
                ctl.retune(wo=op[1], wc=op[2], b0=op[3])
        elif op[0] == "rate":
            if is_c:
                assert ctl.set_rate_limit(op[1]) == 0
            else:
                ctl.set_rate_limit(op[1])
        elif op[0] == "reset":
            if is_c:
                assert ctl.reset(op[1], op[2]) == 0
            else:
                ctl.reset(y=op[1], u=op[2])
        else:
            _, r, y, rd, ua = op
            u = ctl.step(r, y, rd) if ua is None else ctl.step_applied(r, y, ua, rd)
            out.append((u, int(ctl.status)))
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


# ----------------------------------------------------------------------------- generation
def test_prefix_must_be_a_c_identifier():
    for good in ("adrc", "piezo_x2", "is_ok", "Stage1", "x" * 15):
        assert check_prefix(good) == good
    for bad in ("9a", "a-b", "", "int", "_x", "a b", "x" * 16, "isfoo", "strxy", "memo", "E2",
                "EDOM"):
        with pytest.raises(ValueError, match="C identifier"):
            check_prefix(bad)
    for header in ("stdint", "math", "stdio", "Float", "threads"):  # would shadow <stdint.h>
        with pytest.raises(ValueError, match="C standard header"):
            check_prefix(header)
    with pytest.raises(TypeError):
        check_prefix(3)


def test_header_records_the_design_the_api_and_the_policies():
    code = generate_c(PAPER, u_min=-1.0, u_max=1.0)
    h = code.header
    for text in ("order n = 2", f"b0 = {PAPER.b0!r}", f"wo = {PAPER.wo!r}", f"wc = {PAPER.wc!r}",
                 f"h = {PAPER.h!r}", "u in [-1.0, 1.0]", "p_on = estimate", "continuous gains",
                 importlib.metadata.version("adrc-design"), "adrc_step_ff(s, r, y, rd)",
                 "adrc_step_applied(s, r, y, ua)", "adrc_set_rate_limit(s, rate)",
                 "adrc_retune(s, wo, wc, b0)", "Non-finite input", "ADRC_NONFINITE_INPUT",
                 "Bumpless retune", "-ffast-math"):
        assert text in h, text
    assert "exact discrete gains" in generate_c(VARIANTS["o2disc"][0], harness=False).header
    assert set(code.files()) == {"adrc.h", "adrc.c", "adrc_vectors.txt", "adrc_main.c", "Makefile"}
    # no dynamic memory, no header beyond the C library's
    includes = [ln for ln in code.source.splitlines() + h.splitlines() if ln.startswith("#include")]
    assert "#include <stdio.h>" in code.harness["adrc_main.c"]  # only the example uses stdio
    assert all(ln in ('#include "adrc.h"', "#include <stdint.h>", "#include <math.h>")
               for ln in includes)
    assert "malloc" not in code.source


def test_generated_sums_keep_the_runtime_order():
    """C and the runtime print the update from the same text builders (left-to-right sums)."""
    src = generate_c(PAPER, harness=False).source
    assert "return (c->K[0] * (r - z0) - c->K[1] * z1 - z2) / c->B0;" in src
    assert "s->x[0] = z0 + c_PHI12 * z1 + c_PHI13 * z2 + s->c.G[0] * u;" in src
    rt = PAPER.runtime().source
    assert "v = ((19753086419753.082) * (r - z0) - (8888888.888888888) * z1 - z2) / (17800000000.0)" in rt


def test_retune_is_printed_from_the_symbolic_core():
    """The C retune's expressions are the core's closed forms (n = 2: Miklosovic et al. 2006's
    L_c, the (s + wc)^2 gains, Gamma = [b0 h^2 / 2, b0 h])."""
    src = generate_c(PAPER, harness=False).source
    for text in ("c.L[0] = (double)(d*(beta*(beta + 1) + 1));",
                 "c.L[1] = (double)(pow(d, 2)*((3.0/2.0)*beta + 3.0/2.0)/h);",
                 "c.L[2] = (double)(pow(d, 3)/pow(h, 2));", "c.K[0] = (double)(pow(wc, 2));",
                 "c.K[1] = (double)(2*wc);", "c.G[0] = (double)((1.0/2.0)*b0*pow(h, 2));",
                 "d = -expm1(-wo * h);"):
        assert text in src, text
    disc = generate_c(VARIANTS["o2disc"][0], harness=False).source  # Kp = (1 - g)^2 / h^2, Kd = (1 - g)(3 + g) / 2h
    assert "c.K[0] = (double)(pow(d_gamma, 2)/pow(h, 2));" in disc
    assert "c.K[1] = (double)(d_gamma*((1.0/2.0)*gam + 3.0/2.0)/h);" in disc


@needs_cc
@pytest.mark.parametrize("prec", ["double", "float", "fixed"])
def test_fast_math_is_refused_unless_allowed(tmp_path, prec):
    from adrc_design.export.fixed import SignalRanges, fixed_point_plan

    plan = fixed_point_plan(PAPER, 32, SignalRanges(0.7, (8.8e4, 1.6e10), 44.0)) \
        if prec == "fixed" else None
    code = generate_c(PAPER, precision=prec, plan=plan, harness=False)
    (tmp_path / "adrc.h").write_text(code.header)
    (tmp_path / "adrc.c").write_text(code.source)
    base = [CC, "-std=c99", "-fsyntax-only", str(tmp_path / "adrc.c")]
    bad = subprocess.run(base + ["-ffast-math"], capture_output=True, text=True)
    assert bad.returncode != 0 and "must not be compiled with -ffast-math" in bad.stderr
    ok = subprocess.run(base + ["-ffast-math", "-DADRC_ALLOW_FAST_MATH"], capture_output=True,
                        text=True)
    assert ok.returncode == 0, ok.stderr


# ----------------------------------------------------------------------------- double
@needs_cc
@pytest.mark.parametrize("name", list(VARIANTS))
def test_double_is_bit_identical_to_the_runtime_on_random_inputs(lib, name):
    d, lo, hi = VARIANTS[name]
    r, y = _random_inputs(hash(name) % 1000)
    ctl = d.runtime(u_min=lo, u_max=hi)
    u_py = np.array([ctl.step(a, b) for a, b in zip(r.tolist(), y.tolist())])
    u_c = _controller(lib, name).run(r, y)
    assert np.array_equal(u_c, u_py)  # bit-identical: same operations in the same order
    if lo is not None or hi is not None:
        assert np.any((u_py == lo) | (u_py == hi))  # the limits were exercised


@needs_cc
@pytest.mark.parametrize("name", list(VARIANTS))
def test_the_whole_api_agrees_with_the_runtime(lib, name):
    """Feedforward, applied u, rate limit, retune, reset and non-finite inputs on one random
    script: double equals the runtime bit for bit up to the first retune and to 1e-12 after it
    (the C computes the new coefficients itself); the status words agree throughout."""
    d, lo, hi = VARIANTS[name]
    ops = _script(d, lo, hi, seed=len(name))
    first = next(i for i, op in enumerate([o for o in ops if o[0] in ("step", "retune")])
                 if op[0] == "retune")
    u_py, st_py = _play(d.runtime(u_min=lo, u_max=hi), ops, False)
    c = _controller(lib, name)
    u_c, st_c = _play(c, ops, True)
    assert np.array_equal(u_c[:first], u_py[:first])
    scale = np.max(np.abs(u_py))
    assert np.max(np.abs(u_c - u_py)) <= 1e-12 * scale
    assert np.array_equal(st_c, st_py)
    seen = set(st_py.tolist())  # every status was exercised
    assert any(s & 4 for s in seen) and any(s & 2 for s in seen)
    assert any(s & 1 for s in seen) or (lo, hi) == (None, None)


@needs_cc
@pytest.mark.parametrize("name", list(VARIANTS))
def test_retuned_coefficients_equal_the_runtimes(lib, name):
    """C computes the coefficients of the new design from the printed closed forms; the
    runtime's come from the lambdified ones (both from the symbolic core): equal to 1e-12."""
    d, lo, hi = VARIANTS[name]
    c = _controller(lib, name)
    for f in ((1.3, 0.8, 1.1), (0.75, 1.2, 0.9)):
        new = d.replace(wo=d.wo * f[0], wc=d.wc * f[1], b0=d.b0 * f[2])
        assert c.retune(new.wo, new.wc, new.b0) == 0
        want = {"L": new.beta_current, "K": new.k, "G": new.discrete_matrices().Gamma[:d.order, 0]}
        for key, ref in want.items():
            np.testing.assert_allclose(list(getattr(c.state.c, key)), ref, rtol=1e-12, atol=0)
        assert c.state.c.B0 == new.b0 and c.state.c.decay == pytest.approx(math.exp(-new.wc * new.h), rel=1e-15)


@needs_cc
def test_retune_refuses_what_the_runtime_refuses(lib):
    c = _controller(lib, "paperlim")
    c.step(1e-4, 0.0)
    before = bytes(c.state)
    ctl = PAPER.runtime(u_min=-1.0, u_max=1.0)
    for wo, wc, b0, tau in ((math.nan, PAPER.wc, PAPER.b0, None), (PAPER.wo, -1.0, PAPER.b0, None),
                            (PAPER.wo, PAPER.wc, 0.0, None), (PAPER.wo, PAPER.wo * 20, PAPER.b0, None),
                            (3e8, 1e8, PAPER.b0, None), (PAPER.wo, PAPER.wc, PAPER.b0, 0.0),
                            (PAPER.wo, PAPER.wc, PAPER.b0, 1e300)):
        assert c.retune(wo, wc, b0, tau) == -1
        assert bytes(c.state) == before
        with pytest.raises(ValueError):
            ctl.retune(wo=wo, wc=wc, b0=b0, tau=tau)
    assert c.set_rate_limit(0.0) == -1 and c.set_rate_limit(math.nan) == -1
    assert c.reset(math.nan, 0.0) == -1 and bytes(c.state) == before


@needs_cc
def test_double_is_bit_identical_on_the_paper_closed_loop(lib, paper_loop):
    ctl = PAPER.runtime(u_min=-1.0, u_max=1.0)
    u_py = np.array([ctl.step(a, b) for a, b in zip(paper_loop.r.tolist(), paper_loop.y.tolist())])
    # the runtime replay is the loop's controller: it reproduces the compiled loop's applied u
    np.testing.assert_allclose(u_py, paper_loop.u, rtol=0, atol=1e-9)
    u_c = _controller(lib, "paperlim").run(paper_loop.r, paper_loop.y)
    assert np.array_equal(u_c, u_py)


@needs_cc
def test_init_is_the_zero_state_of_the_exported_design(lib):
    c = _controller(lib, "paper")
    c.step(0.3, 0.1)
    c.retune(PAPER.wo, 2 * PAPER.wc, PAPER.b0)
    c.init()
    assert list(c.state.z) == [0.0] * 3 and list(c.state.x) == [0.0] * 3 and c.state.u == 0.0
    assert list(c.state.c.K) == PAPER.k.tolist() and c.state.offset == 0.0
    assert c.step(0.0, 0.0) == 0.0


# ----------------------------------------------------------------------------- bumpless
@needs_cc
@pytest.mark.parametrize("name", ["paperlim", "o1meas", "o3"])
@pytest.mark.parametrize("prec", ["double", "float"])
def test_bumpless_reset(lib, name, prec):
    """reset(y, u) sets the runtime's rest state (z = x = [y, 0, ..., f], f = -b0 u or the
    neighbour for which the law gives u): the next step(y, y) returns u, and r = y keeps it."""
    d, lo, hi = VARIANTS[name]
    c = _controller(lib, name, prec)
    ref = (d.runtime if prec == "double" else lambda **kw: Float32Controller(d, **kw))(
        u_min=lo, u_max=hi)
    rng = np.random.default_rng(5)
    for y, u in zip(rng.uniform(-0.7, 0.7, 20).tolist(), rng.uniform(-0.4, 0.4, 20).tolist()):
        c.run(*_random_inputs(1, 50))  # some history, which the reset must erase
        assert c.reset(y, u) == 0
        ref.reset(y=y, u=u)
        assert list(c.state.x) == ref.z_pred.tolist() and list(c.state.z) == ref.z.tolist()
        u1 = c.step(y, y)
        assert u1 == ref.step(y, y)
        assert c.state.z[0] == c.state.x[0] or prec == "float"
        if prec == "double":
            assert abs(u1 - u) <= math.ulp(u)  # the held control, to the last bit
        # holding r = y keeps it: the reset state is the update's fixed point
        us = c.run(np.full(500, y), np.full(500, y))
        assert np.max(np.abs(us - u1)) <= 1e-9 * max(1.0, abs(u)) * (1 if prec == "double" else 1e4)


@needs_cc
def test_reset_limits_a_u_beyond_the_limits(lib):
    c = _controller(lib, "paperlim")
    assert c.reset(-0.1, 5.0) == 0 and c.state.u == 1.0


@needs_cc
@pytest.mark.parametrize("prec", ["double", "float"])
def test_retune_is_bumpless_in_c(lib, prec):
    """C retune: the estimate kept, the offset the runtime's (to 1e-12 in double; the float
    model's in float), and the next 50 samples on the paper sine equal the runtime's."""
    c = _controller(lib, "paper", prec)
    ref = PAPER.runtime() if prec == "double" else Float32Controller(PAPER)
    Phi, Gam = PAPER.discrete_matrices().Phi[:2, :2], PAPER.discrete_matrices().Gamma[:2, 0]
    w = 2 * math.pi * 20e3
    xp = np.zeros(2)
    for k in range(2050):
        if k == 2000:
            z_before = list(c.state.z)
            assert c.retune(PAPER.wo, 6e6, PAPER.b0) == 0
            ref.retune(wc=6e6)
            assert list(c.state.z) == z_before
            tol = 1e-12 if prec == "double" else 1e-6
            assert c.state.offset == pytest.approx(float(ref.offset), rel=tol)
        r = 0.7 * math.sin(w * k * PAPER.h)
        u, u_ref = c.step(r, xp[0]), ref.step(r, xp[0])
        assert u == pytest.approx(u_ref, rel=1e-12 if prec == "double" else 1e-4, abs=1e-12)
        xp = Phi @ xp + Gam * u


# ----------------------------------------------------------------------------- float
@needs_cc
@pytest.mark.parametrize("name", list(VARIANTS))
def test_float_equals_its_bit_exact_model(lib, name):
    """The float C and Float32Controller (the runtime's text on float32) agree bit for bit on
    the whole API, non-finite inputs included, up to the first retune (whose coefficients each
    side computes in double: equal to a float rounding after it)."""
    d, lo, hi = VARIANTS[name]
    ops = _script(d, lo, hi, seed=7 + len(name))
    first = next(i for i, op in enumerate([o for o in ops if o[0] in ("step", "retune")])
                 if op[0] == "retune")
    u_m, st_m = _play(Float32Controller(d, u_min=lo, u_max=hi), ops, False)
    u_c, st_c = _play(_controller(lib, name, "float"), ops, True)
    assert np.array_equal(u_c[:first], u_m[:first]) and np.array_equal(st_c[:first], st_m[:first])
    assert np.max(np.abs(u_c - u_m)) <= 1e-5 * np.max(np.abs(u_m))
    assert np.all(np.isfinite(u_c))


def _float_bound(design, r, y, u_min, u_max):
    """First-order bound on |u_float(k) - u_double(k)| of the generated float code.

    Derivation. Every float operation returns ``x (1 + d)``, ``|d| <= u = 2**-24`` (round to
    nearest), and so does every coefficient and input conversion. Along the double trajectory
    (whose own errors are 2**29 times smaller), each sample ``k`` injects local errors bounded
    by magnitudes of that sample's terms:

    * ``e = y - x1``: ``u (|y| + |e|)`` (conversion of y, subtraction);
    * ``z_i = x_i + L_i e``: ``u (2 |L_i e| + |z_i|)`` (coefficient, product, sum);
    * ``v = (k1 a - k2 z2 - ... - z_N) / b0``, ``a = r - z1`` (or ``r - y``):
      ``(|k1| eta_a + u (2 |k1 a| + sum_i (2 |k_i z_i| + |t_i|) + |t_N|)) / |b0| + 2 u |v|``
      with ``eta_a = u (|r| + |a|)`` (``u (|r| + |y| + |a|)`` for p_on="measured") and
      ``t_i`` the partial sums;
    * a limit: ``u |limit|`` when the double is limited (then the error of v is cut off);
    * ``x_i = sum of terms``: ``u (2 sum |product terms| + sum |partial sums|)``.

    They propagate through the linear update, exact to first order: with the prediction error
    ``ex``, ``ez = (I - L H) ex + L eta_e + eta_z``, ``ev = -Kz ez + eta_v`` (``Kz`` the control
    row over b0), ``eu = s ev`` (``s = 0`` when limited, else 1), ``ex+ = Phi ez + Gamma eu +
    eta_x``. The bound at ``k`` is ``sum_j |G(k, j)| eta_j`` with ``G`` the time-varying response
    of ``eu(k)`` to the injections of sample ``j`` (accumulated exactly here, O(T^2)). It neglects
    second-order terms (relative ``u``, covered by the test's 1 % margin) and assumes no sample
    lies within the bound of a limit (checked by the caller). With the integrating disturbance
    estimate the response does not decay: the bound grows with time, in open loop.
    """
    u = 2.0**-24
    n = design.order
    N = n + 1
    dm = design.discrete_matrices()
    Phi, Gam = np.array(dm.Phi), np.array(dm.Gamma)[:, 0]
    L = np.array(design.beta_current)
    k = np.array(design.k)
    b0 = design.b0
    meas = design.p_on == "measured"
    Kz = np.zeros(N)
    Kz[0] = 0.0 if meas else k[0]
    Kz[1:n] = k[1:]
    Kz[n] = 1.0
    Kz /= b0
    ILH = np.eye(N) - np.outer(L, np.eye(N)[0])
    M = 2 * N + 2  # injections: e, z (N), v, x (N)
    T = len(r)
    bound = np.zeros(T)
    bound_v = np.zeros(T)
    P = np.zeros((0, N, M))  # response of the current prediction error to past injections
    W = np.zeros((0, M))
    x = np.zeros(N)
    for t in range(T):
        e = y[t] - x[0]
        z = x + L * e
        a = r[t] - (y[t] if meas else z[0])
        terms = [k[0] * a] + [-k[i] * z[i] for i in range(1, n)] + [-z[n]]
        part = np.cumsum(terms)
        v = part[-1] / b0
        clamped = (u_max is not None and v > u_max) or (u_min is not None and v < u_min)
        vc = min(max(v, -np.inf if u_min is None else u_min), np.inf if u_max is None else u_max)
        eta = np.zeros(M)
        eta[0] = u * (abs(y[t]) + abs(e))
        eta[1:N + 1] = u * (2 * np.abs(L * e) + np.abs(z))
        eta_a = u * (abs(r[t]) + abs(a) + (abs(y[t]) if meas else 0.0))
        eta[N + 1] = (abs(k[0]) * eta_a + u * (2 * sum(abs(tt) for tt in terms[:-1])
                                                + sum(abs(p) for p in part[1:]))) / abs(b0) \
            + 2 * u * abs(v) + (u * abs(vc) if clamped else 0.0)
        xn = np.zeros(N)
        for i in range(N):
            prods = [Phi[i, j] * z[j] for j in range(N) if Phi[i, j] != 0 and j != i]
            prods += [Gam[i] * vc] if Gam[i] != 0 else []
            seq = [z[i]] + prods
            xn[i] = sum(seq)
            eta[N + 2 + i] = u * (2 * sum(abs(p) for p in prods) + sum(abs(q) for q in np.cumsum(seq)[1:]))
        s = 0.0 if clamped else 1.0
        # linear maps of this sample: ex -> eu, ex+ ; injections -> eu, ex+
        Cx = -s * (Kz @ ILH)
        Dk = np.zeros(M)
        Dk[0] = -s * (Kz @ L)
        Dk[1:N + 1] = -s * Kz
        Dk[N + 1] = 1.0 if not clamped else 0.0
        Ax = Phi @ ILH + np.outer(Gam, Cx)
        Bk = np.zeros((N, M))
        Bk[:, 0] = Phi @ L + Gam * Dk[0]
        Bk[:, 1:N + 1] = Phi + np.outer(Gam, Dk[1:N + 1])
        Bk[:, N + 1] = Gam * Dk[N + 1]
        Bk[:, N + 2:] = np.eye(N)
        if clamped:  # the limit's own rounding enters u directly
            Dk[N + 1] = 1.0
            Bk[:, N + 1] = Gam
        contrib = np.abs(np.einsum("a,jam->jm", Cx, P)) * W if len(P) else np.zeros((0, M))
        bound[t] = contrib.sum() + np.abs(Dk) @ eta
        cv = -(Kz @ ILH)
        dv = np.zeros(M)
        dv[0], dv[1:N + 1], dv[N + 1] = -(Kz @ L), -Kz, 1.0
        bound_v[t] = (np.abs(np.einsum("a,jam->jm", cv, P)) * W).sum() + np.abs(dv) @ eta
        P = np.einsum("ab,jbm->jam", Ax, P) if len(P) else P
        P = np.concatenate([P, Bk[None]], axis=0)
        W = np.concatenate([W, eta[None]], axis=0)
        x = xn
        if u_max is not None or u_min is not None:
            lims = [lim for lim in (u_min, u_max) if lim is not None]
            assert min(abs(v - lim) for lim in lims) > bound_v[t], "sample within the bound of a limit"
    return bound * (1 + 2.0**-29)


@needs_cc
@pytest.mark.parametrize("name, inputs", [("paper", "random"), ("paperlim", "random"),
                                          ("o1meas", "random"), ("paperlim", "paper")])
def test_float_stays_within_the_derived_bound(lib, paper_loop, name, inputs):
    d, lo, hi = VARIANTS[name]
    if inputs == "random":
        r, y = _random_inputs(11, 600, 1e-2)
    else:
        r, y = paper_loop.r[:1500], paper_loop.y[:1500]
    ctl = d.runtime(u_min=lo, u_max=hi)
    u_d = np.array([ctl.step(a, b) for a, b in zip(r.tolist(), y.tolist())])
    u_f = _controller(lib, name, "float").run(r, y)
    err = np.abs(u_f - u_d)
    bound = _float_bound(d, r, y, lo, hi)
    assert np.all(err <= 1.01 * bound), float(np.max(err / bound))
    assert np.max(err) > 0  # it really computes in float
    # the bound is not vacuous: within a few decades of what happens
    assert np.max(err) >= 1e-4 * np.max(bound)


# ----------------------------------------------------------------------------- files
def test_write_is_atomic_into_a_new_directory(tmp_path):
    out = tmp_path / "a" / "b"
    files = write_c(generate_c(PAPER, harness=False), out)
    assert sorted(p.name for p in files) == ["adrc.c", "adrc.h"]
    assert sorted(os.listdir(out)) == [MARKER, "adrc.c", "adrc.h"]  # no staging directory left
    assert sorted(os.listdir(tmp_path / "a")) == ["b"]


def test_write_replaces_files_in_an_existing_directory(tmp_path):
    (tmp_path / "keep.txt").write_text("x")
    (tmp_path / "adrc.c").write_text("old")
    with pytest.raises(ValueError, match="'adrc.c'.*--force"):  # files it did not write
        write_c(generate_c(PAPER, harness=False), tmp_path)
    write_c(generate_c(PAPER, harness=False), tmp_path, force=True)
    assert sorted(os.listdir(tmp_path)) == [MARKER, "adrc.c", "adrc.h", "keep.txt"]
    assert (tmp_path / "adrc.c").read_text().startswith("/*")


def test_out_that_is_a_file_or_unwritable_is_rejected(tmp_path):
    f = tmp_path / "f"
    f.write_text("")
    with pytest.raises(ValueError, match="--out .* not a folder"):
        check_out_dir(f)
    with pytest.raises(ValueError, match="--out"):
        check_out_dir(f / "sub")
    with pytest.raises(ValueError, match="--out '/proc/x'"):
        check_out_dir("/proc/x")


# ----------------------------------------------------------------------------- the verb
def test_cli_export_writes_compilable_code(tmp_path, capsys):
    out = tmp_path / "gen"
    assert main(["export", "--lang", "c", "--h", "1e-8", "--u-min", "-1", "--u-max", "1",
                 "--out", str(out), "--prefix", "piezo", "--json"]) == 0
    import json

    d = json.loads(capsys.readouterr().out)
    assert d["precision"] == "double" and d["design"]["h"] == 1e-8
    assert sorted(os.listdir(out)) == [MARKER, "Makefile", "piezo.c", "piezo.h", "piezo_main.c",
                                       "piezo_vectors.txt"]
    assert "b0 = 17800000000.0" in (out / "piezo.h").read_text()
    if CC is not None:
        proc = subprocess.run([CC, "-std=c99", "-Wall", "-Werror", "-c", str(out / "piezo.c"), "-o",
                               str(tmp_path / "p.o")], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr


#: the order-1 design whose bumpless reset the fixed formats must hold
ORDER1 = ["--order", "1", "--b0", "2.5", "--wo", "200", "--wc", "50", "--h", "1e-3", "--u-min", "-5",
          "--u-max", "5"]


@needs_cc
@pytest.mark.parametrize("prec", ["double", "float", "fixed"])
def test_exported_make_test_passes(tmp_path, prec):
    """The export folder's harness: `make test` builds PREFIX_main.c with the strict flags and
    replays the vectors (every entry point, non-finite inputs, refused calls); here each output
    matches the Python model exactly. A corrupted expectation makes it fail."""
    if shutil.which("make") is None:
        pytest.skip("no make on PATH")
    out = tmp_path / prec
    extra = ["--ranges", "1,1.25,5.5"] if prec == "fixed" else []
    assert main(["export", "--lang", "c", *ORDER1, "--precision", prec, *extra, "--out", str(out),
                 "--prefix", "ctl", "--quiet"]) == 0
    assert sorted(os.listdir(out)) == [MARKER, "Makefile", "ctl.c", "ctl.h", "ctl_main.c",
                                       "ctl_vectors.txt"]
    vec = (out / "ctl_vectors.txt").read_text()
    ops = {ln[0] for ln in vec.splitlines() if ln and ln[0] != "#"}
    assert ops == ({"t", "S", "A", "R", "Z"} | (set() if prec == "fixed" else {"F", "T"}))
    assert "nan" in vec and "inf" in vec  # non-finite inputs are replayed
    proc = subprocess.run(["make", "-C", str(out), "test"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "-std=c99" in proc.stdout and "-Werror" in proc.stdout
    assert "0 mismatches, largest |u - u_expected| = 0 " in proc.stdout, proc.stdout
    # the harness can fail: one expected u off by a thousandth
    lines = vec.splitlines()
    i = next(i for i, ln in enumerate(lines) if ln.startswith("S ") and "nan" not in ln and "inf" not in ln)
    f = lines[i].split()
    f[3] = float.hex(float.fromhex(f[3]) * 1.001 + 1e-3)
    lines[i] = " ".join(f)
    (out / "ctl_vectors.txt").write_text("\n".join(lines) + "\n")
    bad = subprocess.run(["make", "-C", str(out), "test"], capture_output=True, text=True)
    assert bad.returncode != 0 and "1 mismatches" in bad.stdout


def test_cli_export_fixed_with_given_ranges(tmp_path, capsys):
    assert main(["export", "--lang", "c", "--h", "1e-8", "--out", str(tmp_path), "--precision",
                 "fixed", "--word-bits", "32", "--ranges", "1,1e5,2e10,50", "--quiet"]) == 0
    hdr = (tmp_path / "adrc.h").read_text()
    assert "32-bit fixed point" in hdr and "given (--ranges)" in hdr
    assert "round half away from zero" in hdr
    assert "Precision check: 32-bit fixed point" in hdr and ": adequate." in hdr


#: the order-3 design whose poles float cannot hold (b0 = -40, wo = 3000, wc = 800, h = 1e-4)
ORDER3 = ["--order", "3", "--b0", "-40", "--wo", "3000", "--wc", "800", "--h", "1e-4", "--p-on",
          "measured", "--u-min", "-2", "--u-max", "3", "--precision", "float"]


def test_cli_export_refuses_a_precision_that_cannot_hold_the_design(tmp_path, capsys):
    """Float moves the order-3 design's observer poles by 4.4 % of wc h (> 1 %): exit 1, one
    line naming double, nothing written; --accept-precision-loss writes it with the finding."""
    out = tmp_path / "o"
    assert main(["export", "--lang", "c", *ORDER3, "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--precision double" in err, err
    assert "poles moved 4.44 % > 1 %" in err and "the observer's" in err
    assert not out.exists()
    assert main(["export", "--lang", "c", *ORDER3, "--out", str(out), "--quiet",
                 "--accept-precision-loss", "--json"]) == 0
    import json

    d = json.loads(capsys.readouterr().out)
    assert d["precision_check"]["adequate"] is False
    assert d["precision_check"]["smallest_adequate"] == ["double", None]
    hdr = (out / "adrc.h").read_text()
    assert "PRECISION WARNING" in hdr and "poles moved 4.44 %" in hdr


def test_precision_check_names_the_smallest_adequate_word():
    """Order 1 (b0 = 2.5, wo = 200, wc = 50, h = 1e-3, u in [-5, 5], ranges 1, 1.25, 5.5): at
    W = 16 the error figures are 3.3x double's; the smallest word from which on every longer
    one holds the poles, with figures within 2x, is named."""
    from adrc_design.export.fixed import SignalRanges, fixed_point_plan
    from adrc_design.export.precision import check_precision

    d = LADRCDesign(order=1, b0=2.5, wo=200.0, wc=50.0, h=1e-3)
    rg = SignalRanges(1.0, (1.25,), 5.5)
    f = check_precision(d, "fixed", plan=fixed_point_plan(d, 16, rg, u_min=-5.0, u_max=5.0))
    assert not f.adequate and f.error_ratio > 2 and "error figures" in f.failed[-1]
    kind, W = f.smallest_adequate
    assert kind == "fixed" and 16 < W <= 20
    ok = check_precision(d, "fixed", plan=fixed_point_plan(d, W, rg, u_min=-5.0, u_max=5.0),
                         search=False)
    assert ok.adequate and ok.error_ratio <= 2 and ok.pole_deviation <= 0.01
    below = check_precision(d, "fixed", plan=fixed_point_plan(d, W - 1, rg, u_min=-5.0, u_max=5.0),
                            search=False)
    assert not below.adequate


@pytest.mark.parametrize("argv, option", [
    (["--h", "nan"], "--h"), (["--h", "inf"], "--h"), (["--h", "-1e-8"], "--h"),
    (["--h", "0"], "--h"), (["--h", "abc"], "--h"), (["--h", "1e300"], "--h"), ([], "--h"),
    (["--h", "1e-8", "--b0", "0"], "--b0"), (["--h", "1e-8", "--b0", "nan"], "--b0"),
    (["--h", "1e-8", "--wo", "-3"], "--wo"), (["--h", "1e-8", "--wo", "1e300"], "--wo"),
    (["--h", "1e-8", "--wc", "inf"], "--wc"), (["--h", "1e-8", "--wc", "x"], "--wc"),
    (["--h", "1e-8", "--order", "0"], "--order"), (["--h", "1e-8", "--order", "100000"], "--order"),
    (["--h", "1e-8", "--order", "2.5"], "--order"),
    (["--h", "1e-8", "--u-min", "nan"], "--u-min"), (["--h", "1e-8", "--u-max", "-inf"], "--u-max"),
    (["--h", "1e-8", "--u-min", "1", "--u-max", "-1"], "--u-min"),
    (["--h", "1e-8", "--prefix", "3x"], "--prefix"), (["--h", "1e-8", "--prefix", "while"], "--prefix"),
    (["--h", "1e-8", "--precision", "half"], "--precision"),
    (["--h", "1e-8", "--precision", "fixed", "--word-bits", "15"], "--word-bits"),
    (["--h", "1e-8", "--precision", "fixed", "--word-bits", "65"], "--word-bits"),
    (["--h", "1e-8", "--precision", "fixed", "--word-bits", "-32"], "--word-bits"),
    (["--h", "1e-8", "--precision", "fixed", "--word-bits", "3.5"], "--word-bits"),
    (["--h", "1e-8", "--word-bits", "32"], "--word-bits"),
    (["--h", "1e-8", "--precision", "fixed", "--headroom-bits", "99"], "--headroom-bits"),
    (["--h", "1e-8", "--precision", "fixed", "--ranges", "1,2,nan,4"], "--ranges"),
    (["--h", "1e-8", "--precision", "fixed", "--ranges", "1,2"], "--ranges"),
    (["--h", "1e-8", "--precision", "fixed", "--ranges", "1,-2,3,4"], "--ranges"),
    (["--h", "1e-8", "--precision", "float", "--b0", "1e300"], "--b0"),
    (["--h", "1e-8", "--precision", "fixed", "--ranges", "1,1e5,2e10,50", "--u-max", "1e300"],
     "--u-max"),
    (["--h", "1e-8", "--lang", "rust"], "--lang"),
    (["--h", "1e-8", "--prefix", "stdint"], "--prefix"),
    (["--h", "1e-8", "--precision", "fixed", "--ranges", "1e300,1,1,1"], "--ranges"),
    (["--h", "1e-8", "--precision", "fixed", "--ranges", "1e300,1e300,1e300,1e300", "--u-min", "-1",
      "--u-max", "1"], "--ranges"),
    (["--order", "1", "--b0", "2.5", "--wo", "200", "--wc", "50", "--h", "1e-3", "--precision",
      "fixed"], "--ranges"),
    (["--h", "1e-8", "--order", "8"], "--order"),
    # a design whose sampled loop its own model cannot hold (wc h = 1.5 with continuous gains)
    (["--b0", "1", "--wo", "1000", "--wc", "1000", "--h", "1.5e-3"], "--wc"),
    # order 7 is within the documented range: the next check refuses b0
    (["--h", "1e-3", "--order", "7", "--wo", "100", "--b0", "0"], "--b0"),
])
def test_cli_export_bad_input_is_one_line_naming_the_option(tmp_path, capsys, argv, option):
    base = ["export"] + ([] if "--lang" in argv else ["--lang", "c"]) + ["--out", str(tmp_path / "o")]
    code = _main_code(base + argv)
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and option in err, err
    assert not (tmp_path / "o").exists()  # nothing written


@pytest.mark.parametrize("out", ["/proc/x", "FILE"])
def test_cli_export_unwritable_out_fails_before_any_work(tmp_path, capsys, monkeypatch, out):
    if out == "FILE":
        out = str(tmp_path / "file")
        (tmp_path / "file").write_text("")
    import adrc_design.export.c as cmod

    def boom(*a, **k):  # the design must not even be generated
        raise AssertionError("work started before --out was checked")

    monkeypatch.setattr(cmod, "generate_c", boom)
    assert _main_code(["export", "--lang", "c", "--h", "1e-8", "--out", out]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--out" in err


def _main_code(argv):
    try:
        return main(argv)
    except SystemExit as exc:  # argparse errors (wrong type, missing, bad choice)
        return exc.code



def test_the_paper_design_in_float_and_double():
    """The README's statement: float moves the paper design's observer poles by 1.25 % of
    wc h (> 1 %) while its error figures match double's (within 10 %); double holds it."""
    from adrc_design.export.precision import check_precision

    f = check_precision(PAPER, "float", u_min=-1.0, u_max=1.0)
    assert not f.adequate and round(100 * f.pole_deviation, 2) == 1.25
    assert f.worst_pole == "observer" and f.error_ratio < 1.1
    assert f.smallest_adequate == ("double", None)
    d = check_precision(PAPER, "double", u_min=-1.0, u_max=1.0)
    assert d.adequate and d.pole_deviation < 1e-4


@needs_cc
@pytest.mark.parametrize("prec", ["double", "float"])
def test_feedforward_and_applied_u_in_closed_loop(lib, prec):
    """The paper design on its model tracking a 20 kHz sine with exact derivatives, behind an
    external limiter at +-0.3 that the controller learns of through step_ff_applied: C and the
    runtime (float: its model) in the same closed loop, bit for bit; the limiter really acted."""
    c = _controller(lib, "paperlim", prec)
    ref = (PAPER.runtime if prec == "double" else lambda **kw: Float32Controller(PAPER, **kw))(
        u_min=-1.0, u_max=1.0)
    dm = PAPER.discrete_matrices()
    Phi, Gam = dm.Phi[:2, :2], dm.Gamma[:2, 0]
    w, A = 2 * math.pi * 20e3, 0.7
    xc, xr = np.zeros(2), np.zeros(2)
    ua_c = ua_r = 0.0
    limited = 0
    for k in range(3000):
        t = k * PAPER.h
        r, rd = A * math.sin(w * t), (A * w * math.cos(w * t), -A * w * w * math.sin(w * t))
        uc = c.step_applied(r, xc[0], ua_c, rd)
        ur = ref.step_applied(r, xr[0], ua_r, rd)
        assert uc == ur and c.status == ref.status
        ua_c, ua_r = min(max(uc, -0.3), 0.3), min(max(ur, -0.3), 0.3)  # the external limiter
        limited += ua_c != uc
        xc, xr = Phi @ xc + Gam * ua_c, Phi @ xr + Gam * ua_r
    assert limited > 100


def test_cli_fixed_without_ranges_at_a_foreign_sample_time_names_both_options(capsys, tmp_path):
    code = _main_code(["export", "--lang", "c", *ORDER1, "--precision", "fixed", "--out",
                       str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "--ranges" in err and "--h 0.001" in err and "duration must be" not in err
