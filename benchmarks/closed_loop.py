"""Benchmark of the compiled closed-loop simulation: paper scenario, 100-level Preisach
grid, h = 10 ns, 50,000 controller steps, batch 1 and 64.

Reports the median time per trajectory of :func:`sim.closed_loop.simulate_batch` (the whole call:
setup, noise, kernel) and the ratio against a straightforward numpy implementation of the same
loop written below (Python loop over time, numpy over the batch and over the 5050 relays of the
grid; the (I + P)^-1 solve as a vectorized search over the levels). The numpy loop is run for
``--numpy-steps`` steps (default 2,000) and its time scaled linearly to 50,000 steps (its cost
per step is constant: the relay grid is the same size every step); its output is checked
against the compiled kernel's over those steps.

A plain-C twin of the same loop (``benchmarks/closed_loop.c``: exact ZOH plant, current ESO,
the exact ``(I + P)^-1`` on the memory sequence, the numba kernels' operations in their order) is
compiled here with ``cc -O3 -ffp-contract=off``, fed the same inputs (the public objects: the
controller's matrices, :func:`sim.actuator.discretize`, :func:`sim.closed_loop.hysteresis_arrays`,
the scenario's signals and noise) and checked equal to the numba result; ``ratio_numba_vs_c``
is the numba kernel's time over C's at batch 1 (the kernel alone: its arguments are captured from
one :func:`simulate_batch` call and replayed). Where the time goes: the setup of
:func:`simulate_batch` around the kernel, the share of the hysteresis solve (C without it), and
two numba copies of the row kernel written here: one with the kernel's former structure (the
plant update and the hysteresis solve as calls with array arguments, the ``Ad[b]``/``Bd[b]``
views taken every sample) and one with its present structure (views hoisted, the plant state in
scalars, the hysteresis solve skipped while ``x - P`` stays on its level), which the kernel now
has: the second copy and the kernel should time alike.

Usage: ``python benchmarks/closed_loop.py [--json] [--repeats N] [--numpy-steps N] [--no-numpy]``
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from adrc_design.paper import (
    paper_actuator,
    paper_hysteresis,
    paper_scenario,
)
from sim import _closed_loop_kernels as KERNELS
from sim.actuator import discretize
from sim.closed_loop import PlantVariation, simulate_batch
from sim.models import _preisach_parts
from sim.controllers import DiscreteLADRC
from sim.hysteresis import demagnetizing_history

B_PAPER, H = 1.78e10, 1e-8


def paper_ladrc(wo=4e7 / 3, wc=4e7 / 9, b0=B_PAPER, h=H):
    """Second-order discrete LADRC, closed-form current-estimator gains (Miklosovic, Radke &
    Gao 2006)."""
    be = math.exp(-wo * h)
    Lc = [1 - be**3, 1.5 / h * (1 - be) ** 2 * (1 + be), (1 - be) ** 3 / h**2]
    return DiscreteLADRC([[1, h, h * h / 2], [0, 1, h], [0, 0, 1]], [b0 * h * h / 2, b0 * h, 0],
                         [1, 0, 0], Lc, [wc**2, 2 * wc], b0, h)


# ------------------------------------------------------------------ numpy reference loop
class NumpyLoop:
    """The same loop in numpy: LADRC, exact-ZOH plant, relay-grid Preisach with (I + sP)^-1.

    The solve walks the threshold levels from the current one, adding the weight of the relays
    that switch at each threshold, with the kernel's jump convention (sim.hysteresis._kernels).
    """

    def __init__(self, ctrls, scenario, model, scales):
        self.nb = len(ctrls)
        self.sc = scenario
        self.Phi = np.stack([c.Phi for c in ctrls])
        self.Gam = np.stack([c.Gamma for c in ctrls])
        self.Lc = np.stack([c.L_c for c in ctrls])
        self.K = np.stack([c.k for c in ctrls])
        self.b0 = np.array([c.b0 for c in ctrls])
        d = discretize(paper_actuator(), scenario.h)
        self.Ad, self.Bd = d.Ad, d.Bd
        self.t = model.thresholds
        self.n = self.t.size
        ii, jj = np.tril_indices(self.n)
        self.ai, self.bj = ii, jj                   # threshold indices of alpha and beta
        self.w = model.weights[ii, jj]
        self.s = np.asarray(scales, dtype=float)
        R = -np.ones((self.nb, self.w.size))          # negative saturation, then demagnetize
        hist = demagnetizing_history(self.t)
        for u in hist:
            R = np.where(u >= self.t[ii], 1.0, np.where(u < self.t[jj], -1.0, R))
        self.R = R
        self.level = np.full(self.nb, int(np.searchsorted(self.t, hist[-1], side="right")))

    def solve(self, b, x):
        """v with x = v + s P[v] for row b; switches the relays and updates the level."""
        t, n, s, R = self.t, self.n, self.s[b], self.R[b]
        P = s * (R @ self.w)
        v0 = x - P
        c = self.level[b]
        lo = t[c - 1] if c > 0 else -np.inf
        hi = t[c] if c < n else np.inf
        if lo <= v0 < hi:
            return v0
        if v0 >= hi:  # rising: down relays with alpha = t[q] switch up at t[q]
            down = R < 0
            sw = np.bincount(self.ai[down], weights=self.w[down], minlength=n)
            acc = 0.0
            for q in range(c, n):
                acc_new = acc + 2 * s * sw[q]
                vq = x - (P + acc_new)
                if vq < t[q]:  # inside the jump at t[q]: stop below it
                    R[down & (self.ai < q)] = 1.0
                    self.level[b] = q
                    return t[q]
                if q + 1 == n or vq < t[q + 1]:
                    R[down & (self.ai <= q)] = 1.0
                    self.level[b] = q + 1
                    return vq
                acc = acc_new
        # falling: up relays with beta = t[q] switch down below t[q]
        up = R > 0
        sw = np.bincount(self.bj[up], weights=self.w[up], minlength=n)
        acc = 0.0
        for q in range(c - 1, -1, -1):
            acc_new = acc + 2 * s * sw[q]
            vq = x - (P - acc_new)
            if vq >= t[q]:  # inside the jump at t[q]: v = t[q], relays at t[q] stay up
                R[up & (self.bj > q)] = -1.0
                self.level[b] = q + 1
                return t[q]
            if q == 0 or vq >= t[q - 1]:
                R[up & (self.bj >= q)] = -1.0
                self.level[b] = q
                return vq
            acc = acc_new
        raise AssertionError("unreachable")

    def run(self, steps, noise):
        sc, nb = self.sc, self.nb
        r = sc.reference_samples()[:steps]
        d_in = sc.input_disturbance_signal()[:steps]
        n_ref, n_fb = noise
        xi = np.zeros((nb, 4))
        z = np.zeros((nb, 3))
        up = np.zeros(nb)
        x_out = np.empty((nb, steps))
        w = -np.array([self.solve(b, 0.0) for b in range(nb)])
        for k in range(steps):
            x = xi[:, 2]
            x_out[:, k] = x
            ym = x + n_fb[k]
            q = np.einsum("bij,bj->bi", self.Phi, z) + self.Gam * up[:, None]
            z = q + self.Lc * (ym - q[:, 0])[:, None]
            u = (self.K[:, 0] * (r[k] + n_ref[k] - z[:, 0]) - self.K[:, 1] * z[:, 1] - z[:, 2]) / self.b0
            up = np.clip(u, -1.0, 1.0)
            xi = xi @ self.Ad.T + np.outer(up + d_in[k], self.Bd[:, 0]) + np.outer(w, self.Bd[:, 1])
            v = np.array([self.solve(b, xi[b, 2]) for b in range(nb)])
            w = xi[:, 2] - v
        return x_out


def time_numpy(ctrls, sc, model, scales, steps):
    loop = NumpyLoop(ctrls, sc, model, scales)
    n_ref, n_fb = sc.noise()
    t0 = time.perf_counter()
    y = loop.run(steps, (n_ref, n_fb))
    return time.perf_counter() - t0, y


# ------------------------------------------------------------------ the plain-C twin
C_SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "closed_loop.c")
C_FLAGS = ("-O3", "-ffp-contract=off", "-fPIC", "-shared")


def build_c(workdir):
    """Compile benchmarks/closed_loop.c with ``cc -O3`` into ``workdir``; the loaded function.

    Returns ``(function, command)`` or ``(None, reason)`` when no C compiler is found.
    """
    cc = shutil.which(os.environ.get("CC", "cc"))
    if cc is None:
        return None, "no C compiler (cc) on PATH"
    lib = os.path.join(workdir, "closed_loop_twin.so")
    cmd = [cc, *C_FLAGS, "-o", lib, C_SOURCE, "-lm"]
    subprocess.run(cmd, check=True, capture_output=True)
    fn = ctypes.CDLL(lib).ladrc_closed_loop
    d = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    i = np.ctypeslib.ndpointer(dtype=np.int64, flags="C_CONTIGUOUS")
    i64, f64 = ctypes.c_int64, ctypes.c_double
    fn.argtypes = [i64, d, d, d, d, d, f64, i64,            # m, Phi, Gamma, H, Lc, K, b0, p_meas
                   d, d, f64, i64, i64,                      # Ad, Bd, u_max, n_sub, hyst
                   i64, d, d, f64, i, d,                     # N, thresholds, everett, shift, ist, fst
                   i64, d, d, d, d, d, f64, f64,             # T, r, d_in, d_out, n_ref, n_fb, bounds
                   d, d, d, d, d, ctypes.POINTER(ctypes.c_int64)]
    fn.restype = i64
    return fn, " ".join(os.path.basename(c) if c == C_SOURCE else c for c in cmd)


def hysteresis_arrays(model):
    """``(thresholds, everett, istate0, fstate0)`` of the demagnetized start of ``model``."""
    _, ist, fst = _preisach_parts(model)
    return model.thresholds, model.everett, ist, fst


def c_inputs(ctrl, sc, actuator, model, plant=None, seed=None):
    """The C twin's inputs built from the public objects (not from the kernel's arguments)."""
    h = sc.h
    plant = PlantVariation() if plant is None else plant
    d = discretize(actuator.replace(b=actuator.b * plant.b_scale), h)
    thr, ev, ist, fst = hysteresis_arrays(model)
    n_ref, n_fb = sc.noise(sc.seed if seed is None else seed)
    c = lambda a: np.ascontiguousarray(a, dtype=np.float64)
    return {"m": ctrl.Phi.shape[0], "Phi": c(ctrl.Phi), "Gamma": c(ctrl.Gamma), "H": c(ctrl.H),
                "Lc": c(ctrl.L_c), "K": c(ctrl.k), "b0": float(ctrl.b0), "p_meas": int(ctrl.p_on == "measured"),
                "Ad": c(d.Ad), "Bd": c(d.Bd), "u_max": float(actuator.u_max), "n_sub": 1, "hyst": 1,
                "thr": c(thr), "ev": c(ev * plant.hysteresis_scale), "shift": float(plant.hysteresis_shift),
                "ist": np.ascontiguousarray(ist, dtype=np.int64), "fst": c(fst * plant.hysteresis_scale),
                "r": c(sc.reference_samples()), "d_in": c(sc.input_disturbance_signal()),
                "d_out": c(sc.output_disturbance_signal()), "n_ref": c(n_ref), "n_fb": c(n_fb)}


def run_c(fn, inp, hyst=True):
    """One C trajectory; returns (seconds, status, outputs dict)."""
    T = inp["r"].size
    out = {k: np.empty(T) for k in ("x", "u", "ua", "v", "f")}
    ist, fst = inp["ist"].copy(), inp["fst"].copy()
    sk = ctypes.c_int64(0)
    t0 = time.perf_counter()
    st = fn(inp["m"], inp["Phi"], inp["Gamma"], inp["H"], inp["Lc"], inp["K"], inp["b0"],
            inp["p_meas"], inp["Ad"], inp["Bd"], inp["u_max"], inp["n_sub"], int(hyst),
            inp["thr"].size, inp["thr"], inp["ev"], inp["shift"], ist, fst,
            T, inp["r"], inp["d_in"], inp["d_out"], inp["n_ref"], inp["n_fb"], 1e3, 1e9,
            out["x"], out["u"], out["ua"], out["v"], out["f"], ctypes.byref(sk))
    return time.perf_counter() - t0, int(st), out


class KernelReplay:
    """Capture the arguments of the compiled kernel from one simulate_batch call and replay it.

    Times the kernel alone, whatever its argument list (the capture does not depend on it);
    every array argument is copied before each replay (the kernel advances its states in place).
    """

    def __init__(self, name="closed_loop_serial"):
        self.name = name
        self.args = None

    def capture(self, **simulate_kwargs):
        real = getattr(KERNELS, self.name)

        def spy(*args):
            self.args = args
            return real(*args)

        setattr(KERNELS, self.name, spy)
        try:
            simulate_batch(**simulate_kwargs)
        finally:
            setattr(KERNELS, self.name, real)
        self.kernel = real
        return self

    def time(self):
        args = tuple(a.copy() if isinstance(a, np.ndarray) else a for a in self.args)
        t0 = time.perf_counter()
        self.kernel(*args)
        return time.perf_counter() - t0


def _numba_copies():
    """Two numba copies of the LADRC row kernel (n_sub = 1, one trajectory, no feedforward).

    ``as_today``: the kernel's former structure (row-indexed 2-D arrays, the plant update
    and the hysteresis solve as calls with array arguments, the views ``Ad[b]``/``Bd[b]`` taken
    every sample). ``fast``: the same arithmetic in the same order with the views hoisted out
    of the loop, the plant state and matrices in scalars, and the hysteresis solve called only
    when ``x - P`` leaves the current level (the no-switch test on registers,
    ``sim.hysteresis._kernels.identity_plus_level_bounds``): the kernel's present structure.
    """
    from numba import njit

    from sim.hysteresis._kernels import inverse_identity_plus_preisach as solve

    @njit(nogil=True)
    def plant_today(xi, xn, Ad, Bd, u_in, w, ist, fst, thr, ev, shift):
        for a in range(4):
            acc = Bd[a, 0] * u_in + Bd[a, 1] * w
            for c in range(4):
                acc += Ad[a, c] * xi[c]
            xn[a] = acc
        for a in range(4):
            xi[a] = xn[a]
        x = xi[2]
        return x - (shift + solve(ist, fst, thr, ev, x - shift))

    @njit(nogil=True)
    def as_today(b, Phi, Gamma, H, Lc, K, b0, Ad, Bd, um, thr, ev, shift, ist, fst,
                 r, d_in, d_out, n_ref, n_fb, x_out):
        m = Phi.shape[1]
        n = m - 1
        z = np.zeros(m)
        q = np.zeros(m)
        xi = np.zeros(4)
        xn = np.zeros(4)
        uprev = 0.0
        w = -(shift + solve(ist, fst, thr, ev, 0.0 - shift))
        for k in range(r.shape[0]):
            x = xi[2]
            x_out[b, k] = x
            ym = x + d_out[k] + n_fb[k]
            rk = r[k] + n_ref[k]
            for a in range(m):
                acc = Gamma[b, a] * uprev
                for c in range(m):
                    acc += Phi[b, a, c] * z[c]
                q[a] = acc
            innov = ym
            for a in range(m):
                innov -= H[b, a] * q[a]
            for a in range(m):
                z[a] = q[a] + Lc[b, a] * innov
            u0 = K[b, 0] * (rk - z[0])
            for a in range(1, n):
                u0 -= K[b, a] * z[a]
            u = (u0 - z[n]) / b0[b]
            ua = u
            if ua > um:
                ua = um
            elif ua < -um:
                ua = -um
            uprev = ua
            w = plant_today(xi, xn, Ad[b], Bd[b], ua + d_in[k], w, ist, fst, thr, ev, shift)

    @njit(nogil=True)
    def today_full(b, Phi, Gamma, H, Lc, K, b0, Ad, Bd, um, thr, ev, shift, ist, fst,
                   r, d_in, d_out, n_ref, n_fb, j, x_out, u_out, ua_out, v_out, f_out, status):
        # as_today plus what the kernel also does per sample: the five outputs, the divergence
        # checks, the noise rows of a 2-D table
        m = Phi.shape[1]
        n = m - 1
        z = np.zeros(m)
        q = np.zeros(m)
        xi = np.zeros(4)
        xn = np.zeros(4)
        uprev = 0.0
        w = -(shift + solve(ist, fst, thr, ev, 0.0 - shift))
        for k in range(r.shape[0]):
            x = xi[2]
            x_out[b, k] = x
            v_out[b, k] = x - w
            if not (abs(x) <= 1e3):
                status[b] = 1
                break
            ym = x + d_out[k] + n_fb[j, k]
            rk = r[k] + n_ref[j, k]
            for a in range(m):
                acc = Gamma[b, a] * uprev
                for c in range(m):
                    acc += Phi[b, a, c] * z[c]
                q[a] = acc
            innov = ym
            for a in range(m):
                innov -= H[b, a] * q[a]
            for a in range(m):
                z[a] = q[a] + Lc[b, a] * innov
            u0 = K[b, 0] * (rk - z[0])
            for a in range(1, n):
                u0 -= K[b, a] * z[a]
            u = (u0 - z[n]) / b0[b]
            if not math.isfinite(z[n]) or not math.isfinite(z[0]):
                status[b] = 3
                break
            if not (abs(u) <= 1e9):
                status[b] = 2
                break
            ua = u
            if ua > um:
                ua = um
            elif ua < -um:
                ua = -um
            uprev = ua
            u_out[b, k] = u
            ua_out[b, k] = ua
            f_out[b, k] = z[n]
            w = plant_today(xi, xn, Ad[b], Bd[b], ua + d_in[k], w, ist, fst, thr, ev, shift)

    @njit(nogil=True)
    def fast(Phi, Gamma, H, Lc, K, b0, Ad, Bd, um, thr, ev, shift, ist, fst,
             r, d_in, d_out, n_ref, n_fb, x_out, fastpath):
        m = Phi.shape[1]
        n = m - 1
        nthr = thr.shape[0]
        z = np.zeros(m)
        q = np.zeros(m)
        x0 = x1 = x2 = x3 = 0.0
        a00, a01, a02, a03 = Ad[0, 0], Ad[0, 1], Ad[0, 2], Ad[0, 3]
        a10, a11, a12, a13 = Ad[1, 0], Ad[1, 1], Ad[1, 2], Ad[1, 3]
        a20, a21, a22, a23 = Ad[2, 0], Ad[2, 1], Ad[2, 2], Ad[2, 3]
        a30, a31, a32, a33 = Ad[3, 0], Ad[3, 1], Ad[3, 2], Ad[3, 3]
        b00, b01, b10, b11 = Bd[0, 0], Bd[0, 1], Bd[1, 0], Bd[1, 1]
        b20, b21, b30, b31 = Bd[2, 0], Bd[2, 1], Bd[3, 0], Bd[3, 1]
        uprev = 0.0
        w = -(shift + solve(ist, fst, thr, ev, 0.0 - shift))
        top = ist[0]
        lev = ist[1 + top]
        out = fst[top]
        lo = thr[lev - 1] if lev > 0 else -np.inf
        hi = thr[lev] if lev < nthr else np.inf
        for k in range(r.shape[0]):
            x = x2
            x_out[k] = x
            ym = x + d_out[k] + n_fb[k]
            rk = r[k] + n_ref[k]
            for a in range(m):
                acc = Gamma[a] * uprev
                for c in range(m):
                    acc += Phi[a, c] * z[c]
                q[a] = acc
            innov = ym
            for a in range(m):
                innov -= H[a] * q[a]
            for a in range(m):
                z[a] = q[a] + Lc[a] * innov
            u0 = K[0] * (rk - z[0])
            for a in range(1, n):
                u0 -= K[a] * z[a]
            u = (u0 - z[n]) / b0
            ua = u
            if ua > um:
                ua = um
            elif ua < -um:
                ua = -um
            uprev = ua
            ui = ua + d_in[k]
            # the same sums in the same order as the kernel (bit-identical results)
            n0 = b00 * ui + b01 * w + a00 * x0 + a01 * x1 + a02 * x2 + a03 * x3
            n1 = b10 * ui + b11 * w + a10 * x0 + a11 * x1 + a12 * x2 + a13 * x3
            n2 = b20 * ui + b21 * w + a20 * x0 + a21 * x1 + a22 * x2 + a23 * x3
            n3 = b30 * ui + b31 * w + a30 * x0 + a31 * x1 + a32 * x2 + a33 * x3
            x0, x1, x2, x3 = n0, n1, n2, n3
            xs = x2 - shift
            vv = xs - out
            if not (fastpath and vv >= lo and vv < hi):
                vv = solve(ist, fst, thr, ev, xs)
                top = ist[0]
                lev = ist[1 + top]
                out = fst[top]
                lo = thr[lev - 1] if lev > 0 else -np.inf
                hi = thr[lev] if lev < nthr else np.inf
            w = x2 - (shift + vv)

    return as_today, today_full, fast


def where_the_time_goes(ctrl, sc, model, repeats, log):
    """The C twin against the numba kernel at batch 1, and the profile of the difference."""
    act = paper_actuator()
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        fn, how = build_c(tmp)
        res["c_build"] = how
        if fn is None:
            return res
        inp = c_inputs(ctrl, sc, act, model)
        kw = {"controllers": [ctrl], "scenario": sc, "actuator": act, "hysteresis": model}
        ref = simulate_batch(**kw)
        _, st, out = run_c(fn, inp)
        res["c_status"] = st
        res["max_abs_diff_c_vs_numba"] = {
            "x": float(np.max(np.abs(out["x"] - ref.x[0]))),
            "u": float(np.max(np.abs(out["u"] - ref.u[0]))),
            "v": float(np.max(np.abs(out["v"] - ref.v[0]))),
            "z3": float(np.max(np.abs(out["f"] - ref.aux[0]))),
        }
        # a drifted plant (scale, shift, b) exercises the scaled table and the shift
        pv = PlantVariation(hysteresis_scale=1.2, hysteresis_shift=0.03, b_scale=0.9)
        ref2 = simulate_batch(**kw, plants=[pv])
        _, _, out2 = run_c(fn, c_inputs(ctrl, sc, act, model, plant=pv))
        res["max_abs_diff_c_vs_numba_drifted"] = float(np.max(np.abs(out2["x"] - ref2.x[0])))

        replay = KernelReplay().capture(**kw)
        as_today, today_full, fast = _numba_copies()
        T = sc.n_steps
        thr, ev, ist0, fst0 = (np.asarray(a) for a in hysteresis_arrays(model))
        d = discretize(act, sc.h)
        n_ref, n_fb = sc.noise()
        r, d_in, d_out = sc.reference_samples(), sc.input_disturbance_signal(), \
            sc.output_disturbance_signal()
        x_today = np.empty((1, T))
        x_fast = np.empty(T)

        def t_today():
            ist, fst = ist0.copy(), fst0.copy()
            t0 = time.perf_counter()
            as_today(0, ctrl.Phi[None], ctrl.Gamma[None], ctrl.H[None], ctrl.L_c[None],
                     ctrl.k[None], np.array([ctrl.b0]), d.Ad[None], d.Bd[None], act.u_max,
                     thr, ev, 0.0, ist, fst, r, d_in, d_out, n_ref, n_fb, x_today)
            return time.perf_counter() - t0

        def t_fast(fastpath=True):
            ist, fst = ist0.copy(), fst0.copy()
            t0 = time.perf_counter()
            fast(ctrl.Phi, ctrl.Gamma, ctrl.H, ctrl.L_c, ctrl.k, ctrl.b0, d.Ad, d.Bd, act.u_max,
                 thr, ev, 0.0, ist, fst, r, d_in, d_out, n_ref, n_fb, x_fast, fastpath)
            return time.perf_counter() - t0

        outs = [np.empty((1, T)) for _ in range(5)]
        x_kp = np.empty(T)

        def t_full():
            ist, fst = ist0.copy(), fst0.copy()
            t0 = time.perf_counter()
            today_full(0, ctrl.Phi[None], ctrl.Gamma[None], ctrl.H[None], ctrl.L_c[None],
                       ctrl.k[None], np.array([ctrl.b0]), d.Ad[None], d.Bd[None], act.u_max,
                       thr, ev, 0.0, ist, fst, r, d_in, d_out, n_ref[None], n_fb[None], 0, *outs,
                       np.zeros(1, dtype=np.int64))
            return time.perf_counter() - t0

        def t_whole():
            t0 = time.perf_counter()
            simulate_batch(**kw)
            return time.perf_counter() - t0

        log("timing the C twin, the numba kernel and its copies at batch 1 ...")
        t_today(), t_fast(), t_fast(False), t_full()  # compile the copies
        replay.time(), run_c(fn, inp)  # and warm the replay and the twin (first-touch costs)
        # interleaved rounds (a load from other processes hits every variant alike); medians
        variants = {"c": lambda: run_c(fn, inp)[0], "c0": lambda: run_c(fn, inp, hyst=False)[0],
                    "kernel": replay.time, "whole": t_whole, "today": t_today,
                    "full": t_full, "hoisted": lambda: t_fast(False), "fast": t_fast}
        times = {k: [] for k in variants}
        for _ in range(repeats):
            for k, f in variants.items():
                times[k].append(f())
        med = {k: statistics.median(v) for k, v in times.items()}
        tc, tc0, tk, tw = med["c"], med["c0"], med["kernel"], med["whole"]
        ta, tfull, tf0, tf = med["today"], med["full"], med["hoisted"], med["fast"]
        ratio = statistics.median(k / c for k, c in zip(times["kernel"], times["c"]))
        ratio_fast = statistics.median(k / c for k, c in zip(times["fast"], times["c"]))
        ns = lambda t: 1e9 * t / T
        res.update({
            "c_ms": 1e3 * tc, "c_ns_per_step": ns(tc),
            "c_without_hysteresis_ns_per_step": ns(tc0),
            "numba_kernel_ms": 1e3 * tk, "numba_kernel_ns_per_step": ns(tk),
            "simulate_batch_ms": 1e3 * tw,
            "simulate_batch_setup_ms": 1e3 * (tw - tk),
            "ratio_numba_vs_c": ratio,
            "ratio_simulate_batch_vs_c": tw / tc,
            "copy_former_ns_per_step": ns(ta),
            "copy_former_with_outputs_ns_per_step": ns(tfull),
            "copy_hoisted_ns_per_step": ns(tf0),
            "copy_fast_ns_per_step": ns(tf),
            "ratio_copy_fast_vs_c": ratio_fast,
            "copy_fast_max_abs_diff_x": float(np.max(np.abs(x_fast - ref.x[0]))),
            "copy_former_max_abs_diff_x": float(np.max(np.abs(x_today[0] - ref.x[0]))),
            "hysteresis_level_changes": int(np.count_nonzero(np.diff(
                np.searchsorted(thr, ref.v[0] , side="right")))),
        })
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeats", type=int, default=7, help="timed repeats (median), default 7")
    ap.add_argument("--numpy-steps", type=int, default=2000, help="steps of the numpy loop")
    ap.add_argument("--no-numpy", action="store_true", help="skip the numpy reference loop")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.numpy_steps < 10:
        ap.error("--repeats must be >= 1 and --numpy-steps >= 10")

    sc = paper_scenario()
    model = paper_hysteresis()
    steps = sc.n_steps
    ctrl1 = [paper_ladrc()]
    wos = np.linspace(1.0e7, 1.6e7, 64)
    ctrl64 = [paper_ladrc(wo=wo, wc=wo / 3) for wo in wos]
    plants64 = [PlantVariation(hysteresis_scale=s) for s in np.linspace(0.8, 1.2, 64)]

    log = (lambda *a: print(*a, file=sys.stderr, flush=True))
    log("compiling / warming up ...")
    simulate_batch(ctrl1, scenario=sc, actuator=paper_actuator(), hysteresis=model)
    simulate_batch(ctrl64, scenario=sc, actuator=paper_actuator(), hysteresis=model, plants=plants64)

    t1 = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        simulate_batch(ctrl1, scenario=sc, actuator=paper_actuator(), hysteresis=model)
        t1.append(time.perf_counter() - t0)
    t64 = []
    for _ in range(max(3, args.repeats // 2)):
        t0 = time.perf_counter()
        simulate_batch(ctrl64, scenario=sc, actuator=paper_actuator(), hysteresis=model, plants=plants64)
        t64.append((time.perf_counter() - t0) / 64)
    ms1 = 1e3 * statistics.median(t1)
    ms64 = 1e3 * statistics.median(t64)

    twin = where_the_time_goes(ctrl1[0], sc, model, args.repeats, log)
    if args.no_numpy:
        res = {"ms_per_trajectory_batch1": ms1, "ms_per_trajectory_batch64": ms64,
               "steps": steps, "levels": model.n, "cores": os.cpu_count(), **twin}
        _print(res, args.json)
        return 0
    # numpy reference, shortened and scaled; and its agreement with the kernel on those steps
    ns = min(args.numpy_steps, steps)
    ns64 = max(10, ns // 4)  # batch 64 is timed on fewer steps (its cost is linear in them)
    log(f"numpy loop, batch 1 on {ns} steps and batch 64 on {ns64} steps ...")
    tn1, y_np = time_numpy(ctrl1, sc, model, [1.0], ns)
    short = sc.replace(duration=ns * sc.h)
    y_nb = simulate_batch(ctrl1, scenario=short, actuator=paper_actuator(), hysteresis=model).x
    max_diff = float(np.max(np.abs(y_np - y_nb)))
    # the same batch of 64 as the compiled run: numpy's per-trajectory cost falls with the
    # batch (the Python overhead per step is shared), so a smaller batch would flatter the kernel
    tn64, _ = time_numpy(ctrl64, sc, model, [p.hysteresis_scale for p in plants64], ns64)
    np_ms1 = 1e3 * tn1 * steps / ns
    np_ms64 = 1e3 * tn64 / 64 * steps / ns64
    res = {
        "ms_per_trajectory_batch1": ms1,
        "ms_per_trajectory_batch64": ms64,
        "numpy_ms_per_trajectory_batch1": np_ms1,
        "numpy_ms_per_trajectory_batch64": np_ms64,
        "speedup_vs_numpy_batch1": np_ms1 / ms1,
        "speedup_vs_numpy_batch64": np_ms64 / ms64,
        "speedup_vs_numpy": min(np_ms1 / ms1, np_ms64 / ms64),
        "numpy_steps_scaled_from": ns,
        "numpy_batch64_steps_scaled_from": ns64,
        "max_abs_diff_numpy_vs_kernel": max_diff,
        "steps": steps,
        "levels": model.n,
        "cores": os.cpu_count(),
        **twin,
    }
    _print(res, args.json)
    return 0


def _print(res, as_json):
    """Print the results: one JSON object, or the lines of text."""
    if as_json:
        print(json.dumps(res))
        return
    steps, levels = res["steps"], res["levels"]
    ms1, ms64 = res["ms_per_trajectory_batch1"], res["ms_per_trajectory_batch64"]
    print(f"closed loop, paper scenario, {levels}-level Preisach, {steps} steps (h = 10 ns)")
    print(f"  compiled, batch 1 : {ms1:8.2f} ms per trajectory (median)   target <= 20")
    print(f"  compiled, batch 64: {ms64:8.2f} ms per trajectory (median)   target <= 10")
    if "numpy_ms_per_trajectory_batch1" in res:
        np_ms1, np_ms64 = res["numpy_ms_per_trajectory_batch1"], res["numpy_ms_per_trajectory_batch64"]
        print(f"  numpy,    batch 1 : {np_ms1:8.1f} ms per trajectory (scaled from "
              f"{res['numpy_steps_scaled_from']} steps)")
        print(f"  numpy,    batch 64: {np_ms64:8.1f} ms per trajectory (scaled from "
              f"{res['numpy_batch64_steps_scaled_from']} steps)")
        print(f"  speedup vs numpy  : {np_ms1 / ms1:8.0f}x (batch 1), {np_ms64 / ms64:.0f}x (batch 64)")
        print(f"  numpy vs kernel   : max |x difference| = "
              f"{res['max_abs_diff_numpy_vs_kernel']:.2e} over {res['numpy_steps_scaled_from']} steps")
    if "c_ms" not in res:
        print(f"  C twin            : skipped ({res.get('c_build')})")
        return
    d = res["max_abs_diff_c_vs_numba"]
    print(f"  C twin ({res['c_build']})")
    print(f"    equal to numba  : max |diff| x {d['x']:.1e}, u {d['u']:.1e}, v {d['v']:.1e}, "
          f"z3 {d['z3']:.1e}; drifted plant x {res['max_abs_diff_c_vs_numba_drifted']:.1e}")
    print(f"    C               : {res['c_ms']:8.2f} ms ({res['c_ns_per_step']:.0f} ns/step; "
          f"{res['c_without_hysteresis_ns_per_step']:.0f} ns/step without the hysteresis solve)")
    print(f"    numba kernel    : {res['numba_kernel_ms']:8.2f} ms ({res['numba_kernel_ns_per_step']:.0f} "
          f"ns/step)   ratio_numba_vs_c = {res['ratio_numba_vs_c']:.2f} (target <= 1.5)")
    print(f"    simulate_batch  : {res['simulate_batch_ms']:8.2f} ms (setup around the kernel "
          f"{res['simulate_batch_setup_ms']:.2f} ms)")
    print(f"    numba copies    : former structure {res['copy_former_ns_per_step']:.0f} ns/step "
          f"({res['copy_former_with_outputs_ns_per_step']:.0f} with the kernel's outputs and "
          f"checks), views hoisted + plant in scalars {res['copy_hoisted_ns_per_step']:.0f}, "
          f"+ register fast path {res['copy_fast_ns_per_step']:.0f} ns/step "
          f"(= {res['ratio_copy_fast_vs_c']:.2f} x C; max |x diff| "
          f"{res['copy_fast_max_abs_diff_x']:.1e})")


if __name__ == "__main__":
    try:  # idle OpenBLAS threads spinning beside the compiled loop would slow every variant
        from threadpoolctl import threadpool_limits
    except ImportError:
        raise SystemExit(main()) from None
    with threadpool_limits(limits=1, user_api="blas"):
        raise SystemExit(main())
