"""Benchmark of the compiled closed-loop simulation: paper scenario, 100-level Preisach
grid, h = 10 ns, 50,000 controller steps, batch 1 and 64; an LTI plant with Hammerstein input
hysteresis; two threads side by side.

Reports, medians over interleaved rounds on this machine (its load average is printed with them):

* the time per trajectory of :func:`sim.closed_loop.simulate_batch` (the whole call: setup,
  noise, kernel) at batch 1 and in a batch of 64 rows, each row its own controller, plant
  variation and noise seed, and their ratio ``batch_speedup`` (per-trajectory time at batch 1 /
  at batch 64: the parallel rows over ``cores``);
* the per-row setup of a batch of 64 rows that share nothing (each its own actuator, controller,
  variation and seed: the exact ZOH, the scaled Everett table, the noise) as a fraction of the
  kernel's time per row (``setup_fraction_batch64``);
* the ratio against a straightforward numpy implementation of the same loop written below
  (Python loop over time, numpy over the batch and over the 5050 relays of the grid; the
  (I + P)^-1 solve as a vectorized search over the levels), run for ``--numpy-steps`` steps
  (default 2,000) and scaled linearly to 50,000 (its cost per step is constant); its output is
  checked against the kernel's over those steps;
* a plain-C twin of the same loop (``benchmarks/closed_loop.c``: exact ZOH plant, current ESO,
  the exact ``(I + P)^-1`` on the memory sequence with the kernel's register fast paths, the
  kernel's operations in their order, the observer size a compile-time constant as in the
  kernel), compiled here with ``cc -O3 -ffp-contract=off``, fed the same inputs (built from the
  public objects) and checked equal to the kernel bit for bit; ``ratio_numba_vs_c`` is the
  kernel's time over C's at batch 1 (the kernel alone: its arguments captured from one
  :func:`simulate_batch` call and replayed), both measured as CPU time of the calling thread
  (``time.thread_time``: the other processes' load does not count), with and without the
  hysteresis solve in C;
* the LTI path: the piezo's small-signal linearization (4 states) as an :class:`sim.models.LTIModel`
  with a 100-level Preisach operator on its input (Hammerstein), same controller and scenario;
* ``nogil``: the kernel ``--threads-rows`` times on one thread, then as many times on each of
  two threads at once (arguments captured from one call); the kernel releases the GIL, so with
  two free cores the two threads take about the time of one (``nogil_two_threads_ratio`` near
  1; 2 if they ran one after the other), which the machine's load blurs; and whatever the
  load, ``nogil_python_progress``: how fast a pure-Python thread (it needs the GIL) runs while
  the kernel runs, relative to its speed alone (0 if the kernel held the GIL).

Usage: ``python benchmarks/closed_loop.py [--json] [--repeats N] [--numpy-steps N] [--no-numpy]
[--threads-rows N]``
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
import threading
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from adrc_design.paper import (
    paper_actuator,
    paper_hysteresis,
    paper_scenario,
)
from sim import _closed_loop_kernels as KERNELS
from sim.actuator import discretize, linearize
from sim.closed_loop import PlantVariation, simulate_batch
from sim.controllers import DiscreteLADRC
from sim.hysteresis import PreisachModel, demagnetizing_history
from sim.models import LTIModel, PiezoModel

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


def build_c(workdir, m=3):
    """Compile benchmarks/closed_loop.c with ``cc -O3 -DM=m`` into ``workdir``; the function.

    Returns ``(function, command)`` or ``(None, reason)`` when no C compiler is found.
    """
    cc = shutil.which(os.environ.get("CC", "cc"))
    if cc is None:
        return None, "no C compiler (cc) on PATH"
    lib = os.path.join(workdir, "closed_loop_twin.so")
    cmd = [cc, *C_FLAGS, f"-DM={m}", "-o", lib, C_SOURCE, "-lm"]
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


def c_inputs(ctrl, sc, actuator, model, plant=None, seed=None):
    """The C twin's inputs built from the public objects (not from the kernel's arguments)."""
    plant = PlantVariation() if plant is None else plant
    d = discretize(actuator.replace(b=actuator.b * plant.b_scale), sc.h)
    state = model.new_state("demagnetized")
    n_ref, n_fb = sc.noise(sc.seed if seed is None else seed)
    c = lambda a: np.ascontiguousarray(a, dtype=np.float64)  # noqa: E731
    s = plant.hysteresis_scale
    return {"m": ctrl.Phi.shape[0], "Phi": c(ctrl.Phi), "Gamma": c(ctrl.Gamma), "H": c(ctrl.H),
            "Lc": c(ctrl.L_c), "K": c(ctrl.k), "b0": float(ctrl.b0),
            "p_meas": int(ctrl.p_on == "measured"), "Ad": c(d.Ad), "Bd": c(d.Bd),
            "u_max": float(actuator.u_max), "n_sub": 1, "hyst": 1, "thr": c(model.thresholds),
            "ev": c(model.everett * s), "shift": float(plant.hysteresis_shift),
            "ist": np.ascontiguousarray(state.istate[0], dtype=np.int64),
            "fst": c(state.fstate[0] * s), "r": c(sc.reference_samples()),
            "d_in": c(sc.input_disturbance_signal()), "d_out": c(sc.output_disturbance_signal()),
            "n_ref": c(n_ref), "n_fb": c(n_fb)}


class CTwin:
    """The compiled twin with output arrays allocated (and touched) once, like the replay's."""

    def __init__(self, fn, inp):
        self.fn, self.inp = fn, inp
        T = inp["r"].size
        self.out = {k: np.zeros(T) for k in ("x", "u", "ua", "v", "f")}

    def run(self, hyst=True):
        """One trajectory; returns (thread CPU seconds, status, outputs copied)."""
        inp, out = self.inp, self.out
        ist, fst = inp["ist"].copy(), inp["fst"].copy()
        sk = ctypes.c_int64(0)
        t0 = time.thread_time()
        st = self.fn(inp["m"], inp["Phi"], inp["Gamma"], inp["H"], inp["Lc"], inp["K"], inp["b0"],
                     inp["p_meas"], inp["Ad"], inp["Bd"], inp["u_max"], inp["n_sub"], int(hyst),
                     inp["thr"].size, inp["thr"], inp["ev"], inp["shift"], ist, fst,
                     inp["r"].size, inp["r"], inp["d_in"], inp["d_out"], inp["n_ref"],
                     inp["n_fb"], 1e3, 1e9, out["x"], out["u"], out["ua"], out["v"], out["f"],
                     ctypes.byref(sk))
        return time.thread_time() - t0, int(st), {k: v.copy() for k, v in out.items()}


class KernelReplay:
    """Capture the compiled kernel's arguments from one simulate_batch call and replay it.

    Times the kernel alone (thread CPU time), whatever its argument list; every array argument
    is copied before each replay (the kernel advances its states in place), which also touches
    the output pages as the C twin's are.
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
        t0 = time.thread_time()
        self.kernel(*args)
        return time.thread_time() - t0


def _cpu(f):
    def timed():
        t0 = time.thread_time()
        f()
        return time.thread_time() - t0
    return timed


def where_the_time_goes(ctrl, sc, model, repeats, log):
    """The C twin against the numba kernel at batch 1 (thread CPU time), and the LTI path."""
    act = paper_actuator()
    res = {}
    pm = PiezoModel(act, model)
    kw = {"controllers": [ctrl], "scenario": sc, "model": pm}
    ref = simulate_batch(**kw)
    # the LTI path: the piezo's linearization with the Preisach operator on its input
    lin = linearize(act)
    lti = LTIModel(lin.A, lin.B, lin.C, u_min=-act.u_max, u_max=act.u_max,
                   hysteresis=PreisachModel.gaussian(n=100))
    kw_lti = {"controllers": [ctrl], "scenario": sc, "model": lti, "on_divergence": "record"}
    lti_ref = simulate_batch(**kw_lti)
    res["lti_hammerstein_diverged"] = bool(lti_ref.diverged[0])
    replay = KernelReplay().capture(**kw)
    replay_lti = KernelReplay().capture(**kw_lti)
    variants = {"kernel": replay.time, "whole": _cpu(lambda: simulate_batch(**kw)),
                "lti_kernel": replay_lti.time, "lti_whole": _cpu(lambda: simulate_batch(**kw_lti))}
    with tempfile.TemporaryDirectory() as tmp:
        fn, how = build_c(tmp, ctrl.Phi.shape[0])
        res["c_build"] = how
        if fn is not None:
            twin = CTwin(fn, c_inputs(ctrl, sc, act, model))
            _, st, out = twin.run()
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
            _, _, out2 = CTwin(fn, c_inputs(ctrl, sc, act, model, plant=pv)).run()
            res["max_abs_diff_c_vs_numba_drifted"] = float(np.max(np.abs(out2["x"] - ref2.x[0])))
            variants["c"] = lambda: twin.run()[0]
            variants["c0"] = lambda: twin.run(hyst=False)[0]
        log("timing the kernel, the C twin and the LTI path at batch 1 (thread CPU time) ...")
        for f in variants.values():  # warm up (first-touch costs)
            f()
        # interleaved rounds (a load from other processes hits every variant alike); medians
        times = {k: [] for k in variants}
        for _ in range(repeats):
            for k, f in variants.items():
                times[k].append(f())
    med = {k: statistics.median(v) for k, v in times.items()}
    T = sc.n_steps
    ns = lambda t: 1e9 * t / T  # noqa: E731
    res.update({
        "numba_kernel_ms": 1e3 * med["kernel"], "numba_kernel_ns_per_step": ns(med["kernel"]),
        "simulate_batch_cpu_ms": 1e3 * med["whole"],
        "simulate_batch_setup_ms": 1e3 * (med["whole"] - med["kernel"]),
        "lti_hammerstein_kernel_ms": 1e3 * med["lti_kernel"],
        "lti_hammerstein_ns_per_step": ns(med["lti_kernel"]),
        "lti_hammerstein_simulate_batch_ms": 1e3 * med["lti_whole"],
        "ratio_lti_vs_piezo_kernel": statistics.median(
            a / b for a, b in zip(times["lti_kernel"], times["kernel"])),
    })
    if "c" in med:
        res.update({
            "c_ms": 1e3 * med["c"], "c_ns_per_step": ns(med["c"]),
            "c_without_hysteresis_ns_per_step": ns(med["c0"]),
            "ratio_numba_vs_c": statistics.median(
                k / c for k, c in zip(times["kernel"], times["c"])),
            "ratio_simulate_batch_vs_c": statistics.median(
                k / c for k, c in zip(times["whole"], times["c"])),
        })
    return res


def batch_setup(sc, model, log):
    """Per-row setup of 64 rows that share nothing, against the kernel's time per row (CPU)."""
    act = paper_actuator()
    real = KERNELS.closed_loop_serial
    spent = []

    def spy(*args):
        t0 = time.thread_time()
        real(*args)
        spent.append(time.thread_time() - t0)

    from numba import get_num_threads, set_num_threads

    threads = get_num_threads()
    set_num_threads(1)  # the serial kernel: setup and kernel both on this thread
    KERNELS.closed_loop_serial = spy
    fractions, per_row = [], []
    try:
        for rep in range(3):
            eps = 1e-9 * (rep + 1)  # new objects every round: no cache hit
            ctrls = [paper_ladrc(wo=wo * (1 + eps), wc=wo / 3) for wo in np.linspace(1e7, 1.6e7, 64)]
            models = [PiezoModel(act.replace(b=act.b * (1 + 1e-3 * i + eps)), model)
                      for i in range(64)]
            plants = [PlantVariation(hysteresis_scale=s * (1 + eps), b_scale=1 + eps)
                      for s in np.linspace(0.8, 1.2, 64)]
            seeds = list(range(1000 + 64 * rep, 1064 + 64 * rep))
            spent.clear()
            t0 = time.thread_time()
            simulate_batch(ctrls, scenario=sc, model=models, plants=plants, seeds=seeds)
            whole = time.thread_time() - t0
            kernel = sum(spent)
            per_row.append((whole - kernel) / 64)
            fractions.append((whole - kernel) / kernel)
    finally:
        KERNELS.closed_loop_serial = real
        set_num_threads(threads)
    return {"setup_us_per_row_batch64": 1e6 * statistics.median(per_row),
            "setup_fraction_batch64": statistics.median(fractions)}


def nogil_threads(ctrl, sc, model, rows, log):
    """The kernel ``rows`` times on one thread, then ``rows`` times on each of two threads at once.

    The kernel alone (arguments captured from one call, a copy per run, made before the clock
    starts). With two free cores two threads take about the time of one
    (``nogil_two_threads_ratio`` near 1; 2 if they ran one after the other) -- a figure the
    machine's load blurs. What the load does not blur: a pure-Python counting thread, which
    needs the GIL, counts on while the main thread is inside the kernel only if the kernel
    released it. ``nogil_python_progress`` is its count during three long kernel calls (20 times
    the scenario) over its count alone in the same time, ``nogil_python_progress_gil_held`` the
    same around a compiled loop without ``nogil`` (the control: a thread switch between the
    clock and the call leaks a little; the switch interval is set to 0.1 ms meanwhile).
    """
    replay = KernelReplay().capture(controllers=[ctrl], scenario=sc,
                                    model=PiezoModel(paper_actuator(), model))

    def work(copies):
        for args in copies:
            replay.kernel(*args)

    def copies():
        return [tuple(a.copy() if isinstance(a, np.ndarray) else a for a in replay.args)
                for _ in range(rows)]

    log(f"nogil: the kernel {rows} times on one thread, then {rows} times on each of two ...")
    work(copies())
    mine = copies()
    t0 = time.perf_counter()
    work(mine)
    one = time.perf_counter() - t0
    threads = [threading.Thread(target=work, args=(copies(),)) for _ in range(2)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    two = time.perf_counter() - t0

    # the counter check on long calls (20x the scenario): the leak of a thread switch between
    # the clock and the call is then small against the call
    long = KernelReplay().capture(controllers=[ctrl], scenario=sc.replace(duration=20 * sc.duration),
                                  model=PiezoModel(paper_actuator(), model))
    count = [0]
    stop = threading.Event()

    def counter():
        while not stop.is_set():
            count[0] += 1

    from numba import njit

    @njit  # the control: a compiled loop that keeps the GIL
    def held(n):
        acc = 0.0
        for i in range(n):
            acc += (i % 7) * 1e-9
        return acc

    held(10)
    t0 = time.perf_counter()
    held(10_000_000)
    n_held = int(10_000_000 * 0.03 / max(time.perf_counter() - t0, 1e-6))  # about 30 ms

    def progress(run, rate):
        during = spent = 0.0
        for _ in range(3):
            c0, t0 = count[0], time.perf_counter()
            run()
            spent += time.perf_counter() - t0
            during += count[0] - c0
        return during / (rate * spent)

    switch = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    try:
        th = threading.Thread(target=counter)
        th.start()
        time.sleep(0.05)
        c0, t0 = count[0], time.perf_counter()
        time.sleep(0.2)  # the counter alone (the main thread sleeps: GIL released)
        rate = (count[0] - c0) / (time.perf_counter() - t0)
        copy = lambda: tuple(a.copy() if isinstance(a, np.ndarray) else a for a in long.args)  # noqa: E731
        kernel = progress(lambda: long.kernel(*copy()), rate)
        control = progress(lambda: held(n_held), rate)
        stop.set()
        th.join()
    finally:
        sys.setswitchinterval(switch)
    return {"nogil_one_thread_s": one, "nogil_two_threads_s": two,
            "nogil_two_threads_ratio": two / one, "nogil_rows_per_thread": rows,
            "nogil_python_progress": kernel, "nogil_python_progress_gil_held": control}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeats", type=int, default=9, help="timed repeats (median), default 9")
    ap.add_argument("--numpy-steps", type=int, default=2000, help="steps of the numpy loop")
    ap.add_argument("--no-numpy", action="store_true", help="skip the numpy reference loop")
    ap.add_argument("--threads-rows", type=int, default=16,
                    help="trajectories per thread of the nogil check, default 16")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.numpy_steps < 10 or args.threads_rows < 1:
        ap.error("--repeats and --threads-rows must be >= 1 and --numpy-steps >= 10")

    load_start = os.getloadavg()[0]
    sc = paper_scenario()
    model = paper_hysteresis()
    pm = PiezoModel(paper_actuator(), model)
    steps = sc.n_steps
    ctrl1 = [paper_ladrc()]
    wos = np.linspace(1.0e7, 1.6e7, 64)
    ctrl64 = [paper_ladrc(wo=wo, wc=wo / 3) for wo in wos]
    plants64 = [PlantVariation(hysteresis_scale=s) for s in np.linspace(0.8, 1.2, 64)]
    seeds64 = list(range(64))

    log = (lambda *a: print(*a, file=sys.stderr, flush=True))
    log("compiling / warming up ...")
    run1 = lambda: simulate_batch(ctrl1, scenario=sc, model=pm)  # noqa: E731
    run64 = lambda: simulate_batch(ctrl64, scenario=sc, model=pm, plants=plants64,  # noqa: E731
                                   seeds=seeds64)
    run1()
    run64()
    # interleaved rounds: batch 1 and batch 64 see the same load; wall time (64 rows use every
    # core), medians
    t1, t64 = [], []
    for _ in range(max(3, args.repeats // 2)):
        for _ in range(2):
            t0 = time.perf_counter()
            run1()
            t1.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        run64()
        t64.append((time.perf_counter() - t0) / 64)
    ms1 = 1e3 * statistics.median(t1)
    ms64 = 1e3 * statistics.median(t64)

    res = {"ms_per_trajectory_batch1": ms1, "ms_per_trajectory_batch64": ms64,
           "batch_speedup": ms1 / ms64, "cores": os.cpu_count(), "steps": steps,
           "levels": model.n}
    res.update(batch_setup(sc, model, log))
    res.update(where_the_time_goes(ctrl1[0], sc, model, args.repeats, log))
    res.update(nogil_threads(ctrl1[0], sc, model, args.threads_rows, log))
    if not args.no_numpy:
        # numpy reference, shortened and scaled; and its agreement with the kernel on those steps
        ns = min(args.numpy_steps, steps)
        ns64 = max(10, ns // 4)  # batch 64 is timed on fewer steps (its cost is linear in them)
        log(f"numpy loop, batch 1 on {ns} steps and batch 64 on {ns64} steps ...")
        tn1, y_np = time_numpy(ctrl1, sc, model, [1.0], ns)
        short = sc.replace(duration=ns * sc.h)
        y_nb = simulate_batch(ctrl1, scenario=short, model=pm).x
        # the same batch of 64 as the compiled run: numpy's per-trajectory cost falls with the
        # batch (the Python overhead per step is shared), so a smaller batch would flatter the
        # kernel
        tn64, _ = time_numpy(ctrl64, sc, model, [p.hysteresis_scale for p in plants64], ns64)
        np_ms1 = 1e3 * tn1 * steps / ns
        np_ms64 = 1e3 * tn64 / 64 * steps / ns64
        res.update({
            "numpy_ms_per_trajectory_batch1": np_ms1,
            "numpy_ms_per_trajectory_batch64": np_ms64,
            "speedup_vs_numpy_batch1": np_ms1 / ms1,
            "speedup_vs_numpy_batch64": np_ms64 / ms64,
            "speedup_vs_numpy": min(np_ms1 / ms1, np_ms64 / ms64),
            "numpy_steps_scaled_from": ns,
            "numpy_batch64_steps_scaled_from": ns64,
            "max_abs_diff_numpy_vs_kernel": float(np.max(np.abs(y_np - y_nb))),
        })
    res["load_average"] = [load_start, os.getloadavg()[0]]
    _print(res, args.json)
    return 0


def _print(res, as_json):
    """Print the results: one JSON object, or the lines of text."""
    if as_json:
        print(json.dumps(res))
        return
    steps, levels = res["steps"], res["levels"]
    ms1, ms64 = res["ms_per_trajectory_batch1"], res["ms_per_trajectory_batch64"]
    la = res["load_average"]
    print(f"closed loop, paper scenario, {levels}-level Preisach, {steps} steps (h = 10 ns); "
          f"{res['cores']} cores, load average {la[0]:.2f} -> {la[1]:.2f}")
    print(f"  simulate_batch, batch 1 : {ms1:8.2f} ms per trajectory (median, wall)")
    print(f"  simulate_batch, batch 64: {ms64:8.2f} ms per trajectory   batch_speedup = "
          f"{res['batch_speedup']:.2f} (target >= {0.8 * res['cores']:.1f})")
    print(f"  per-row setup, 64 rows sharing nothing: {res['setup_us_per_row_batch64']:.0f} us "
          f"({100 * res['setup_fraction_batch64']:.0f} % of the kernel's time per row)")
    if "numpy_ms_per_trajectory_batch1" in res:
        np_ms1, np_ms64 = res["numpy_ms_per_trajectory_batch1"], res["numpy_ms_per_trajectory_batch64"]
        print(f"  numpy,    batch 1 : {np_ms1:8.1f} ms per trajectory (scaled from "
              f"{res['numpy_steps_scaled_from']} steps)")
        print(f"  numpy,    batch 64: {np_ms64:8.1f} ms per trajectory (scaled from "
              f"{res['numpy_batch64_steps_scaled_from']} steps)")
        print(f"  speedup vs numpy  : {np_ms1 / ms1:8.0f}x (batch 1), {np_ms64 / ms64:.0f}x (batch 64)")
        print(f"  numpy vs kernel   : max |x difference| = "
              f"{res['max_abs_diff_numpy_vs_kernel']:.2e} over {res['numpy_steps_scaled_from']} steps")
    print(f"  kernel at batch 1 (thread CPU time): {res['numba_kernel_ms']:.2f} ms "
          f"({res['numba_kernel_ns_per_step']:.0f} ns/step); the whole simulate_batch "
          f"{res['simulate_batch_cpu_ms']:.2f} ms (setup {res['simulate_batch_setup_ms']:.2f} ms)")
    if "c_ms" in res:
        d = res["max_abs_diff_c_vs_numba"]
        print(f"  C twin ({res['c_build']})")
        print(f"    equal to numba  : max |diff| x {d['x']:.1e}, u {d['u']:.1e}, v {d['v']:.1e}, "
              f"z3 {d['z3']:.1e}; drifted plant x {res['max_abs_diff_c_vs_numba_drifted']:.1e}")
        print(f"    C               : {res['c_ms']:8.2f} ms ({res['c_ns_per_step']:.0f} ns/step; "
              f"{res['c_without_hysteresis_ns_per_step']:.0f} ns/step without the hysteresis)")
        print(f"    ratio_numba_vs_c = {res['ratio_numba_vs_c']:.2f} (target <= 1.2)")
    else:
        print(f"  C twin            : skipped ({res.get('c_build')})")
    print(f"  LTI + Hammerstein Preisach (4 states, 100 levels): kernel "
          f"{res['lti_hammerstein_kernel_ms']:.2f} ms ({res['lti_hammerstein_ns_per_step']:.0f} "
          f"ns/step, {res['ratio_lti_vs_piezo_kernel']:.2f} x the piezo kernel), simulate_batch "
          f"{res['lti_hammerstein_simulate_batch_ms']:.2f} ms"
          + ("  [diverged]" if res["lti_hammerstein_diverged"] else ""))
    print(f"  nogil: the kernel {res['nogil_rows_per_thread']} times on 1 thread "
          f"{res['nogil_one_thread_s']:.3f} s, on each of 2 threads at once "
          f"{res['nogil_two_threads_s']:.3f} s (ratio {res['nogil_two_threads_ratio']:.2f}; "
          f"1 = in parallel, 2 = one after the other); a Python thread runs at "
          f"{100 * res['nogil_python_progress']:.0f} % of its own speed while the kernel runs, "
          f"{100 * res['nogil_python_progress_gil_held']:.0f} % beside a loop that holds the GIL")


if __name__ == "__main__":
    try:  # idle OpenBLAS threads spinning beside the compiled loop would slow every variant
        from threadpoolctl import threadpool_limits
    except ImportError:
        raise SystemExit(main()) from None
    with threadpool_limits(limits=1, user_api="blas"):
        raise SystemExit(main())
