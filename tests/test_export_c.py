"""C export: the generated ``double`` code against the Python runtime, ``float`` against a derived
error bound, the bumpless reset, atomic writes and the ``export`` verb's input checks.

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
from adrc_design.outputs import MARKER
from adrc_design.paper import paper_actuator, paper_design, paper_hysteresis, paper_scenario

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
    """ctypes view of one exported controller (``prefix``, real type, state size)."""

    def __init__(self, lib, prefix, real, n_states):
        self.real = real

        class State(ctypes.Structure):
            _fields_ = [("z", real * n_states), ("x", real * n_states), ("u", real)]

        self.state = State()
        self._init = getattr(lib, f"{prefix}_init")
        self._reset = getattr(lib, f"{prefix}_reset")
        self._step = getattr(lib, f"{prefix}_step")
        self._reset.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
        self._step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
        self._step.restype = ctypes.c_double
        self._init.argtypes = [ctypes.c_void_p]
        self.init()

    def init(self):
        self._init(ctypes.byref(self.state))

    def reset(self, y, u):
        self._reset(ctypes.byref(self.state), y, u)

    def step(self, r, y):
        return self._step(ctypes.byref(self.state), r, y)

    def run(self, r, y):
        ref = ctypes.byref(self.state)
        return np.array([self._step(ref, a, b) for a, b in zip(r.tolist(), y.tolist())])


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    if CC is None:
        pytest.skip("no C compiler (cc, gcc, clang) on PATH")
    srcs = {}
    for name, (d, lo, hi) in VARIANTS.items():
        for prec, suffix in (("double", "d"), ("float", "f")):
            srcs.update(generate_c(d, u_min=lo, u_max=hi, prefix=f"{name}_{suffix}",
                                   precision=prec).files())
    return _compile(srcs, tmp_path_factory.mktemp("cexport"))


def _controller(lib, name, prec="double"):
    d = VARIANTS[name][0]
    real = ctypes.c_double if prec == "double" else ctypes.c_float
    return _C(lib, f"{name}_{prec[0]}", real, d.order + 1)


def _random_inputs(seed, n=2000, scale=1.0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-scale, scale, n), rng.uniform(-scale, scale, n)


@pytest.fixture(scope="module")
def paper_loop():
    """r, y seen by the controller in 40 us of the paper's closed loop (disturbance step at 20 us)."""
    from adrc_design.export.wordlength import record_closed_loop

    sc = paper_scenario(duration=40e-6)
    return record_closed_loop(PAPER, scenario=sc, actuator=paper_actuator(),
                              hysteresis=paper_hysteresis())


# ----------------------------------------------------------------------------- generation
def test_prefix_must_be_a_c_identifier():
    assert check_prefix("adrc") == "adrc" and check_prefix("piezo_x2") == "piezo_x2"
    for bad in ("9a", "a-b", "", "int", "_x", "a b", "x" * 25):
        with pytest.raises(ValueError, match="C identifier"):
            check_prefix(bad)
    with pytest.raises(TypeError):
        check_prefix(3)


def test_header_records_the_design_and_the_toolkit_version():
    code = generate_c(PAPER, u_min=-1.0, u_max=1.0)
    h = code.header
    for text in ("order n = 2", f"b0 = {PAPER.b0!r}", f"wo = {PAPER.wo!r}", f"wc = {PAPER.wc!r}",
                 f"h = {PAPER.h!r}", "u in [-1.0, 1.0]", "p_on = estimate", "continuous gains",
                 importlib.metadata.version("adrc-design")):
        assert text in h, text
    assert set(code.files()) == {"adrc.h", "adrc.c"}
    # no dynamic memory, no header beyond the C library's
    includes = [ln for ln in code.source.splitlines() + h.splitlines() if ln.startswith("#include")]
    assert all(ln in ('#include "adrc.h"', "#include <stdint.h>", "#include <math.h>")
               for ln in includes)
    assert "malloc" not in code.source


def test_generated_sums_keep_the_runtime_order():
    """The sympy printer keeps the runtime's left-to-right order (nested parentheses)."""
    src = generate_c(PAPER).source
    assert "v = ((c_K1*(r - z1) - c_K2*z2) - z3)/c_B0;" in src
    assert "s->x[0] = ((z1 + c_PHI12*z2) + c_PHI13*z3) + c_G1*v;" in src
    rt = PAPER.runtime().source
    assert "v = ((19753086419753.082) * (r - z0) - (8888888.888888888) * z1 - z2) / (17800000000.0)" in rt


# ----------------------------------------------------------------------------- double
@needs_cc
@pytest.mark.parametrize("name", list(VARIANTS))
def test_double_is_bit_identical_to_the_runtime_on_random_inputs(lib, name):
    d, lo, hi = VARIANTS[name]
    r, y = _random_inputs(hash(name) % 1000)
    ctl = d.runtime(u_min=lo, u_max=hi)
    u_py = np.array([ctl.step(a, b) for a, b in zip(r.tolist(), y.tolist())])
    u_c = _controller(lib, name).run(r, y)
    rel = np.max(np.abs(u_c - u_py)) / np.max(np.abs(u_py))
    assert rel <= 1e-12
    assert np.array_equal(u_c, u_py)  # bit-identical: same operations in the same order
    if lo is not None or hi is not None:
        assert np.any((u_py == lo) | (u_py == hi))  # the limits were exercised


@needs_cc
def test_double_is_bit_identical_on_the_paper_closed_loop(lib, paper_loop):
    ctl = PAPER.runtime(u_min=-1.0, u_max=1.0)
    u_py = np.array([ctl.step(a, b) for a, b in zip(paper_loop.r.tolist(), paper_loop.y.tolist())])
    # the runtime replay is the loop's controller: it reproduces the compiled loop's applied u
    np.testing.assert_allclose(u_py, paper_loop.u, rtol=0, atol=1e-9)
    u_c = _controller(lib, "paperlim").run(paper_loop.r, paper_loop.y)
    assert np.array_equal(u_c, u_py)


@needs_cc
def test_init_is_the_zero_state(lib):
    c = _controller(lib, "paper")
    c.step(0.3, 0.1)
    c.init()
    assert list(c.state.z) == [0.0] * 3 and list(c.state.x) == [0.0] * 3 and c.state.u == 0.0
    assert c.step(0.0, 0.0) == 0.0


# ----------------------------------------------------------------------------- bumpless reset
@needs_cc
@pytest.mark.parametrize("name", ["paperlim", "o1meas", "o3"])
def test_bumpless_reset(lib, name):
    """reset(y, u): z = x = [y, 0, ..., -b0 u]; zero innovation; the next step(y, y) returns u."""
    d, lo, hi = VARIANTS[name]
    N = d.order + 1
    c = _controller(lib, name)
    rng = np.random.default_rng(5)
    for y, u in zip(rng.uniform(-0.7, 0.7, 20).tolist(), rng.uniform(-0.4, 0.4, 20).tolist()):
        c.run(*_random_inputs(1, 50))  # some history, which the reset must erase
        c.reset(y, u)
        assert list(c.state.x) == [y] + [0.0] * (N - 2) + [-(d.b0 * u)]
        assert list(c.state.z) == list(c.state.x) and c.state.u == u
        u1 = c.step(y, y)
        assert c.state.z[0] == y  # zero innovation: the estimate did not move
        assert abs(u1 - u) <= 4 * np.spacing(abs(u))  # the held control, to a rounding
        # holding r = y keeps it: the reset state is the update's fixed point
        us = c.run(np.full(500, y), np.full(500, y))
        assert np.max(np.abs(us - u)) <= 1e-9 * max(1.0, abs(u))
        # a reference step adds the proportional term k1 (r - y) / b0 only
        c.reset(y, u)
        dr = 0.01 * abs(d.b0 / d.k[0])  # a 0.01 control-unit step, inside the limits
        u2 = c.step(y + dr, y)
        assert u2 == pytest.approx(u + d.k[0] * dr / d.b0, rel=1e-9, abs=1e-12)


@needs_cc
def test_reset_equals_the_runtime_restarted_at_the_rest_state(lib):
    """C reset(y, u) then any inputs == runtime.reset([y, 0, -b0 u]) then the same inputs, bit for bit;
    a u beyond the limits is limited first."""
    c = _controller(lib, "paperlim")
    ctl = PAPER.runtime(u_min=-1.0, u_max=1.0)
    r, y = _random_inputs(9, 500, 1e-3)
    for y0, u0 in ((0.2, 0.3), (-0.1, 5.0)):
        c.reset(y0, u0)
        ul = min(max(u0, -1.0), 1.0)
        assert c.state.u == ul
        ctl.reset([y0, 0.0, -(PAPER.b0 * ul)])
        u_py = np.array([ctl.step(a, b) for a, b in zip(r.tolist(), y.tolist())])
        assert np.array_equal(c.run(r, y), u_py)


# ----------------------------------------------------------------------------- float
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
    files = write_c(generate_c(PAPER), out)
    assert sorted(p.name for p in files) == ["adrc.c", "adrc.h"]
    assert sorted(os.listdir(out)) == [MARKER, "adrc.c", "adrc.h"]  # no staging directory left
    assert sorted(os.listdir(tmp_path / "a")) == ["b"]


def test_write_replaces_files_in_an_existing_directory(tmp_path):
    (tmp_path / "keep.txt").write_text("x")
    (tmp_path / "adrc.c").write_text("old")
    with pytest.raises(ValueError, match="'adrc.c'.*--force"):  # files it did not write
        write_c(generate_c(PAPER), tmp_path)
    write_c(generate_c(PAPER), tmp_path, force=True)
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
    assert sorted(os.listdir(out)) == [MARKER, "piezo.c", "piezo.h"]
    assert "b0 = 17800000000.0" in (out / "piezo.h").read_text()
    if CC is not None:
        proc = subprocess.run([CC, "-std=c99", "-Wall", "-Werror", "-c", str(out / "piezo.c"), "-o",
                               str(tmp_path / "p.o")], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr


def test_cli_export_fixed_with_given_ranges(tmp_path, capsys):
    assert main(["export", "--lang", "c", "--h", "1e-8", "--out", str(tmp_path), "--precision",
                 "fixed", "--word-bits", "24", "--ranges", "1,1e5,2e10,50", "--quiet"]) == 0
    hdr = (tmp_path / "adrc.h").read_text()
    assert "24-bit fixed point" in hdr and "given (--ranges)" in hdr
    assert "round half away from zero" in hdr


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
