"""Speed of ``LADRCController.step`` against a naive numpy-matrix implementation.

Both run in this process on the same inputs; the script prints the median microseconds per
call over several repeats and the ratio numpy / generated, for two configurations: ``plain``
(amplitude limits, as the paper's amplifier) and ``full`` (amplitude limits, a rate limit and
the reference feedforward with ``r_derivatives`` given every call). It also checks that both
implementations return the same u (so the comparison is between equal computations).

Usage::

    python benchmarks/runtime_step.py [--orders 1 2 3 4] [--calls 20000] [--repeats 15] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

from adrc_design import LADRCDesign

__all__ = ["NumpyLADRC", "measure", "main"]


class NumpyLADRC:
    """Baseline: the runtime's update written with numpy matrices (what one writes first).

    Current estimator (Miklosovic, Radke & Gao 2006) with the output rate-limited and clipped
    to ``[u_min, u_max]`` and the applied ``u`` fed to the observer; the reference feedforward
    ``u0 = sum_i k_i (r^(i-1) - z_i) + r^(n)`` when derivatives are given.

    Parameters
    ----------
    design : LADRCDesign
        A discrete design (``h`` set).
    u_min, u_max : float
        Output limits.
    du_max : float or None
        Largest change of ``u`` per sample (None: no rate limit).
    """

    def __init__(self, design: LADRCDesign, u_min: float, u_max: float, du_max: float | None = None):
        m = design.discrete_matrices()
        self.Phi = np.array(m.Phi)
        self.Gamma = np.array(m.Gamma[:, 0])
        self.L = np.array(design.beta_current)
        N = design.order + 1
        self.Kz = np.r_[design.k, 1.0]
        self.k1 = float(design.k[0])
        self.c = np.array(design.feedforward_gains[1:])
        self.b0 = design.b0
        self.u_min, self.u_max = u_min, u_max
        self.du = du_max
        self.x = np.zeros(N)
        self.z = np.zeros(N)
        self.u = 0.0

    def step(self, r: float, y: float, r_derivatives=None) -> float:
        """One sample: correct the estimate with ``y``, compute, limit and apply ``u``, predict.

        Parameters
        ----------
        r, y : float
            Reference and measured output at this sample.
        r_derivatives : sequence of float, optional
            ``(r', ..., r^(n))`` for the feedforward.

        Returns
        -------
        float
            The applied (limited) control ``u``.
        """
        self.z = self.x + self.L * (y - self.x[0])
        u0 = self.k1 * r - self.Kz @ self.z
        if r_derivatives is not None:
            u0 += self.c @ np.asarray(r_derivatives)
        u = u0 / self.b0
        if self.du is not None:
            u = min(max(u, self.u - self.du), self.u + self.du)
        u = min(max(u, self.u_min), self.u_max)
        self.u = u
        self.x = self.Phi @ self.z + self.Gamma * u
        return u


def _time_calls(step, rs, ys, ds) -> float:
    if ds is None:
        t0 = time.perf_counter()
        for r, y in zip(rs, ys):
            step(r, y)
        return time.perf_counter() - t0
    t0 = time.perf_counter()
    for r, y, d in zip(rs, ys, ds):
        step(r, y, d)
    return time.perf_counter() - t0


def measure(order: int, calls: int, repeats: int, config: str = "plain") -> dict:
    """Median us/call of the generated controller and the numpy baseline for one order.

    The paper's tuning (``b0 = 1.78e10``, ``wo = 4e7/3``, ``wc = wo/3``) at ``h = 10 ns``,
    limits ``[-1, 1]``; ``config="full"`` adds a rate limit of ``1e8`` control units per s
    (1 per sample) and the reference feedforward (derivatives of the sine reference passed as
    a tuple every call). Progress goes to stderr as one carriage-return (``\\r``) updated
    line per order, ended with a newline (also when interrupted).

    Parameters
    ----------
    order : int
        Plant order of the design.
    calls : int
        Controller calls per timed repeat.
    repeats : int
        Timed repeats (medians are taken over them).
    config : {"plain", "full"}
        The configuration measured (see above).

    Returns
    -------
    dict
        ``order``, ``config``, ``us_per_call`` (generated), ``numpy_us_per_call`` and
        ``ratio_numpy_over_generated``.

    Raises
    ------
    RuntimeError
        The two implementations return different ``u`` on the first 500 samples.
    ValueError
        An unknown ``config``.
    """
    if config not in ("plain", "full"):
        raise ValueError(f"config must be 'plain' or 'full', got {config!r}")
    wo = 4e7 / 3
    d = LADRCDesign(order=order, b0=1.78e10, wo=wo, wc=wo / 3, h=10e-9)
    full = config == "full"
    rate = 1e8 if full else None
    fast = d.runtime(u_min=-1.0, u_max=1.0, rate_limit=rate)
    slow = NumpyLADRC(d, -1.0, 1.0, None if rate is None else rate * d.h)
    rng = np.random.default_rng(0)
    # Python floats, as a user loop would pass them
    w = 2e-3 / d.h
    t = np.arange(calls) * d.h
    rs = (0.7 * np.sin(w * t)).tolist()
    ys = (np.array(rs) + 1e-4 * rng.standard_normal(calls)).tolist()
    ds = None
    if full:
        ds = [tuple(float(0.7 * w**j * np.sin(w * tk + j * np.pi / 2)) for j in range(1, order + 1))
              for tk in t.tolist()]
    # same computation: compare outputs on a prefix
    for i in range(500):
        args = (rs[i], ys[i]) if ds is None else (rs[i], ys[i], ds[i])
        a, b = fast.step(*args), slow.step(*args)
        if not abs(a - b) <= 1e-9 * max(1.0, abs(b)):
            raise RuntimeError(f"implementations disagree at order {order} ({config}): {a} vs {b}")
    t_fast, t_slow = [], []
    try:
        for rep in range(repeats):
            fast.reset()
            slow.x[:] = 0.0
            slow.u = 0.0
            t_fast.append(_time_calls(fast.step, rs, ys, ds) / calls * 1e6)
            t_slow.append(_time_calls(slow.step, rs, ys, ds) / calls * 1e6)
            # flush: line-buffered stderr would hold a \r-terminated line back
            print(f"order {order} {config}: repeat {rep + 1}/{repeats}", file=sys.stderr, end="\r",
                  flush=True)
    finally:
        # end the \r line, also on KeyboardInterrupt, so what follows is not printed over it
        print(file=sys.stderr, flush=True)
    mf, ms = statistics.median(t_fast), statistics.median(t_slow)
    return {"order": order, "config": config, "us_per_call": mf, "numpy_us_per_call": ms,
            "ratio_numpy_over_generated": ms / mf}


def main(argv=None) -> int:
    """Run the benchmark and print a table (or JSON with ``--json``).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default: ``sys.argv[1:]``); see the module docstring.

    Returns
    -------
    int
        0, or 130 when interrupted (KeyboardInterrupt).
    """
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--orders", type=int, nargs="+", default=[1, 2, 3, 4])
    p.add_argument("--calls", type=int, default=20000)
    p.add_argument("--repeats", type=int, default=15)
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    try:
        rows = [measure(n, a.calls, a.repeats, cfg) for n in a.orders for cfg in ("plain", "full")]
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    if a.json:
        print(json.dumps({"calls": a.calls, "repeats": a.repeats, "results": rows}))
    else:
        print(f"{'order':>5} {'config':>7} {'generated us/call':>18} {'numpy us/call':>14} {'ratio':>7}")
        for row in rows:
            print(f"{row['order']:>5} {row['config']:>7} {row['us_per_call']:>18.3f} "
                  f"{row['numpy_us_per_call']:>14.3f} {row['ratio_numpy_over_generated']:>7.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
