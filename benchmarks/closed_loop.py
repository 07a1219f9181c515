"""Benchmark of the compiled closed-loop simulation (issue 5): paper scenario, 100-level Preisach
grid, h = 10 ns, 50,000 controller steps, batch 1 and 64.

Reports the median time per trajectory of :func:`sim.closed_loop.simulate_batch` (the whole call:
setup, noise, kernel) and the ratio against a straightforward numpy implementation of the same
loop written below (Python loop over time, numpy over the batch and over the 5050 relays of the
grid; the (I + P)^-1 solve as a vectorized search over the levels). The numpy loop is run for
``--numpy-steps`` steps (default 2,000) and its time scaled linearly to 50,000 steps (its cost
per step is constant: the relay grid is the same size every step); its output is checked
against the compiled kernel's over those steps.

Usage: ``python benchmarks/closed_loop.py [--json] [--repeats N] [--numpy-steps N]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from adrc_design.paper import (  # noqa: E402
    paper_actuator,
    paper_hysteresis,  # noqa: E402
    paper_scenario,
)
from sim.actuator import discretize  # noqa: E402
from sim.closed_loop import PlantVariation, simulate_batch  # noqa: E402
from sim.controllers import DiscreteLADRC  # noqa: E402
from sim.hysteresis import demagnetizing_history  # noqa: E402

B_PAPER, H = 1.78e10, 1e-8


def paper_ladrc(wo=4e7 / 3, wc=4e7 / 9, b0=B_PAPER, h=H):
    """Second-order discrete LADRC, closed-form current-estimator gains (design notes §3)."""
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeats", type=int, default=7, help="timed repeats (median), default 7")
    ap.add_argument("--numpy-steps", type=int, default=2000, help="steps of the numpy loop")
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
    }
    if args.json:
        print(json.dumps(res))
    else:
        print(f"closed loop, paper scenario, {model.n}-level Preisach, {steps} steps (h = 10 ns)")
        print(f"  compiled, batch 1 : {ms1:8.2f} ms per trajectory (median of {len(t1)})   target <= 20")
        print(f"  compiled, batch 64: {ms64:8.2f} ms per trajectory (median of {len(t64)})   target <= 10")
        print(f"  numpy,    batch 1 : {np_ms1:8.1f} ms per trajectory (scaled from {ns} steps)")
        print(f"  numpy,    batch 64: {np_ms64:8.1f} ms per trajectory (scaled from {ns64} steps)")
        print(f"  speedup vs numpy  : {np_ms1 / ms1:8.0f}x (batch 1), {np_ms64 / ms64:.0f}x (batch 64)")
        print(f"  numpy vs kernel   : max |x difference| = {max_diff:.2e} over {ns} steps")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
