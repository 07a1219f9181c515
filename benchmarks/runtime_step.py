"""Speed of ``LADRCController.step`` against a naive numpy-matrix implementation.

Both run in this process on the same inputs; the script prints the median microseconds per
call over several repeats and the ratio numpy / generated. It also checks that both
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
    """Baseline: the CONTRACT.md update written with numpy matrices (what one writes first).

    Current estimator (Miklosovic, Radke & Gao 2006) with the output clipped to
    ``[u_min, u_max]`` and the clipped ``u`` fed to the observer.

    Parameters
    ----------
    design : LADRCDesign
        A discrete design (``h`` set).
    u_min, u_max : float
        Output limits.
    """

    def __init__(self, design: LADRCDesign, u_min: float, u_max: float):
        m = design.discrete_matrices()
        self.Phi = np.array(m.Phi)
        self.Gamma = np.array(m.Gamma[:, 0])
        self.L = np.array(design.beta_current)
        N = design.order + 1
        self.Kz = np.r_[design.k, 1.0]
        self.k1 = float(design.k[0])
        self.b0 = design.b0
        self.u_min, self.u_max = u_min, u_max
        self.x = np.zeros(N)
        self.z = np.zeros(N)

    def step(self, r: float, y: float) -> float:
        """One sample: correct the estimate with ``y``, compute and clip ``u``, predict.

        Parameters
        ----------
        r, y : float
            Reference and measured output at this sample.

        Returns
        -------
        float
            The applied (clipped) control ``u``.
        """
        self.z = self.x + self.L * (y - self.x[0])
        u = (self.k1 * r - self.Kz @ self.z) / self.b0
        u = min(max(u, self.u_min), self.u_max)
        self.x = self.Phi @ self.z + self.Gamma * u
        return u


def _time_calls(step, rs, ys) -> float:
    t0 = time.perf_counter()
    for r, y in zip(rs, ys):
        step(r, y)
    return time.perf_counter() - t0


def measure(order: int, calls: int, repeats: int) -> dict:
    """Median us/call of the generated controller and the numpy baseline for one order.

    The paper's tuning (``b0 = 1.78e10``, ``wo = 4e7/3``, ``wc = wo/3``) at ``h = 10 ns``,
    limits ``[-1, 1]``. Progress goes to stderr as one carriage-return (``\\r``) updated
    line per order, ended with a newline (also when interrupted).

    Parameters
    ----------
    order : int
        Plant order of the design.
    calls : int
        Controller calls per timed repeat.
    repeats : int
        Timed repeats (medians are taken over them).

    Returns
    -------
    dict
        ``order``, ``us_per_call`` (generated), ``numpy_us_per_call`` and
        ``ratio_numpy_over_generated``.

    Raises
    ------
    RuntimeError
        The two implementations return different ``u`` on the first 500 samples.
    """
    wo = 4e7 / 3
    d = LADRCDesign(order=order, b0=1.78e10, wo=wo, wc=wo / 3, h=10e-9)
    fast = d.runtime(u_min=-1.0, u_max=1.0)
    slow = NumpyLADRC(d, -1.0, 1.0)
    rng = np.random.default_rng(0)
    # Python floats, as a user loop would pass them
    rs = (0.7 * np.sin(np.arange(calls) * 2e-3)).tolist()
    ys = (np.array(rs) + 1e-4 * rng.standard_normal(calls)).tolist()
    # same computation: compare outputs on a prefix
    for r, y in zip(rs[:500], ys[:500]):
        a, b = fast.step(r, y), slow.step(r, y)
        if not abs(a - b) <= 1e-9 * max(1.0, abs(b)):
            raise RuntimeError(f"implementations disagree at order {order}: {a} vs {b}")
    t_fast, t_slow = [], []
    try:
        for rep in range(repeats):
            fast.reset()
            slow.x[:] = 0.0
            t_fast.append(_time_calls(fast.step, rs, ys) / calls * 1e6)
            t_slow.append(_time_calls(slow.step, rs, ys) / calls * 1e6)
            # flush: line-buffered stderr would hold a \r-terminated line back
            print(f"order {order}: repeat {rep + 1}/{repeats}", file=sys.stderr, end="\r",
                  flush=True)
    finally:
        # end the \r line, also on KeyboardInterrupt, so what follows is not printed over it
        print(file=sys.stderr, flush=True)
    mf, ms = statistics.median(t_fast), statistics.median(t_slow)
    return {"order": order, "us_per_call": mf, "numpy_us_per_call": ms, "ratio_numpy_over_generated": ms / mf}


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
        rows = [measure(n, a.calls, a.repeats) for n in a.orders]
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    if a.json:
        print(json.dumps({"calls": a.calls, "repeats": a.repeats, "results": rows}))
    else:
        print(f"{'order':>5} {'generated us/call':>18} {'numpy us/call':>14} {'ratio':>7}")
        for row in rows:
            print(f"{row['order']:>5} {row['us_per_call']:>18.3f} {row['numpy_us_per_call']:>14.3f} "
                  f"{row['ratio_numpy_over_generated']:>7.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
