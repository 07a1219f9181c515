"""Speed of the compiled Preisach operator against baselines run in the same process.

Model: the default Gaussian density on a 100 x 100 threshold grid (``PreisachModel.gaussian()``).
Inputs: 100,000 samples of an amplitude-modulated sine and of a bounded (reflected) random walk;
batch 1 (each signal alone) and batch 64 (64 different trajectories, numba ``prange`` over the
available cores). The batch target compares the batch with the same 64 trajectories applied one
call at a time (their random walks differ from the two named signals, so those are not the
like-for-like baseline). Times are medians over repeats, after a warm-up call (JIT compile excluded;
the kernels use ``cache=True``), and are reported per 100,000 samples per trajectory.

Baselines (same process):
* the relay-grid reference (:class:`sim.hysteresis.reference.RelayGrid`), numpy over the 5050
  relays, stepped by a Python loop over time. It is timed on the first ``--relay-samples``
  samples (default 2,000) and scaled linearly to 100,000 (its cost per sample is constant);
* the pure-Python memory sequence (:func:`sim.hysteresis.reference.memory_sequence_python`) on
  the full signals.

Accuracy: the largest absolute difference between the compiled kernel and the relay grid on
the timed prefix of both signals plus a record whose samples land exactly on thresholds, and
against the pure-Python memory sequence on the full signals.

Usage: ``python benchmarks/hysteresis.py [--repeats 7] [--json] [--figure loops.png]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

from sim.hysteresis import PreisachModel
from sim.hysteresis.reference import RelayGrid, memory_sequence_python

__all__ = ["main", "signals"]

N_SAMPLES = 100_000
TARGET_MS = 5.0
TARGET_SPEEDUP = 200.0


def signals(n=N_SAMPLES, seed=0, phase=0.0):
    """The two benchmark inputs: an AM sine and a bounded random walk (both within +-1.05).

    Parameters
    ----------
    n : int
        Samples of each signal.
    seed : int
        Seed of the random walk's steps.
    phase : float
        Phase of the AM sine's carrier (rad).

    Returns
    -------
    dict of str to numpy.ndarray
        ``{"am_sine": ..., "random_walk": ...}``, each of shape ``(n,)``.
    """
    k = np.arange(n)
    am = 1.05 * np.sin(2 * np.pi * k / 2000 + phase) * (0.55 + 0.45 * np.sin(2 * np.pi * k / 37000))
    rng = np.random.default_rng(seed)
    walk = np.empty(n)
    x = 0.0
    steps = rng.normal(0.0, 0.02, n)
    for i in range(n):
        # reflect at +-1.05 (bounded random walk)
        x += steps[i]
        if x > 1.05:
            x = 2.1 - x
        elif x < -1.05:
            x = -2.1 - x
        walk[i] = x
    return {"am_sine": am, "random_walk": walk}


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _log(msg):
    print(msg, file=sys.stderr, flush=True)


def main(argv=None):
    """Run the benchmark and print the table (or one JSON object with ``--json``).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status 0.
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7, help="timing repeats (median)")
    parser.add_argument("--relay-samples", type=int, default=2000,
                        help="samples for the numpy relay-grid baseline (scaled to 100k)")
    parser.add_argument("--batch", type=int, default=64, help="size of the large batch")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--figure", metavar="PNG", default=None,
                        help="also write the loop figure of the default model to this file")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.relay_samples < 10 or args.batch < 2:
        parser.error("need --repeats >= 1, --relay-samples >= 10, --batch >= 2")

    import numba

    model = PreisachModel.gaussian()
    _log(f"model: {model.n} thresholds ({model.n * (model.n + 1) // 2} relays), "
         f"numba {numba.__version__}, {numba.get_num_threads()} threads")
    sig = signals()
    names = list(sig)

    # warm-up (compiles or loads the cached kernels)
    model.apply(sig["am_sine"][:1000])
    model.apply(np.stack([sig["am_sine"][:1000]] * 2 * args.batch)[:args.batch])
    model.inverse_identity_plus(sig["am_sine"][:1000])

    rows = {}
    _log("timing compiled kernel, batch 1 ...")
    for name in names:
        u = sig[name]
        rows[(name, "batch1")] = _median_time(lambda u=u: model.apply(u), args.repeats)

    _log(f"timing compiled kernel, batch {args.batch} ...")
    rng = np.random.default_rng(1)
    batch = np.empty((args.batch, N_SAMPLES))
    for b in range(args.batch):
        s = signals(seed=100 + b, phase=rng.uniform(0, 2 * np.pi))
        batch[b] = s[names[b % 2]]
    t_batch = _median_time(lambda: model.apply(batch), args.repeats)
    t_batch_per = t_batch / args.batch
    # the same trajectories one call each: the like-for-like baseline of the batch target
    # (the two named signals are not the batch's workload: its random walks differ)
    t_batch_loop = _median_time(lambda: [model.apply(row) for row in batch],
                                max(1, min(3, args.repeats))) / args.batch

    _log("timing (I + P)^-1, batch 1 ...")
    x = sig["am_sine"] + model.apply(sig["am_sine"])
    t_inv = _median_time(lambda: model.inverse_identity_plus(x), args.repeats)

    _log(f"timing numpy relay grid on {args.relay_samples} samples ...")
    relay_times = {}
    for name in names:
        u = sig[name][:args.relay_samples]
        t = _median_time(lambda u=u: RelayGrid(model.thresholds, model.weights).apply(u),
                         max(1, min(3, args.repeats)))
        relay_times[name] = t * N_SAMPLES / args.relay_samples

    _log("timing pure-Python memory sequence on 100k samples ...")
    py_times = {}
    for name in names:
        u = sig[name]
        py_times[name] = _median_time(lambda u=u: memory_sequence_python(model.thresholds,
                                                                         model.weights, u),
                                      max(1, min(3, args.repeats)))

    _log("accuracy ...")
    err_relay = 0.0
    t = model.thresholds
    on = np.random.default_rng(2).choice(np.concatenate([t, t, sig["random_walk"][:200]]), 2000)
    checks = [sig[n][:args.relay_samples] for n in names] + [on]
    for u in checks:
        ref = RelayGrid(t, model.weights).apply(u)
        err_relay = max(err_relay, float(np.max(np.abs(model.apply(u) - ref))))
    err_py = 0.0
    for name in names:
        ref = np.array(memory_sequence_python(t, model.weights, sig[name]))
        err_py = max(err_py, float(np.max(np.abs(model.apply(sig[name]) - ref))))
    inv_err = float(np.max(np.abs(model.inverse_identity_plus(x) - sig["am_sine"])))

    ms = {k: 1e3 * v for k, v in rows.items()}  # signals are exactly 100k samples
    ms_b1 = statistics.median(ms.values())  # median over the two signals
    ms_b64 = 1e3 * t_batch_per
    ms_b64_loop = 1e3 * t_batch_loop
    relay_ms = statistics.median(1e3 * v for v in relay_times.values())
    py_ms = statistics.median(1e3 * v for v in py_times.values())
    result = {
        "grid": f"{model.n}x{model.n}",
        "samples": N_SAMPLES,
        "threads": int(numba.get_num_threads()),
        "ms_per_100k_batch1": ms_b1,
        "ms_per_100k_batch1_by_signal": {n: ms[(n, "batch1")] for n in names},
        "ms_per_100k_batch64": ms_b64,
        "ms_per_100k_batch64_rows_one_by_one": ms_b64_loop,
        "batch": args.batch,
        "ms_per_100k_inverse_identity_plus_batch1": 1e3 * t_inv,
        "ms_per_100k_numpy_relay": relay_ms,
        "numpy_relay_timed_samples": args.relay_samples,
        "ms_per_100k_pure_python_memory_sequence": py_ms,
        "speedup_vs_numpy_relay": relay_ms / ms_b1,
        "speedup_vs_numpy_relay_batch64": relay_ms / ms_b64,
        "speedup_vs_pure_python": py_ms / ms_b1,
        "max_abs_error_vs_reference": err_relay,
        "max_abs_error_vs_pure_python": err_py,
        "max_abs_error_inverse_identity_plus_round_trip": inv_err,
        "targets_met": {
            "ms_per_100k_le_5": ms_b1 <= TARGET_MS and ms_b64 <= TARGET_MS,
            "speedup_ge_200": relay_ms / ms_b1 >= TARGET_SPEEDUP,
            "batch64_faster_per_trajectory": ms_b64 < ms_b64_loop,
        },
    }
    if args.figure:
        from sim.hysteresis.plots import save_readme_figure

        result["figure"] = save_readme_figure(args.figure, model)
        _log(f"figure written to {result['figure']}")
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"Preisach operator, {result['grid']} grid, default Gaussian, 100,000 samples; "
          f"{result['threads']} threads; medians")
    print(f"{'kernel':<44}{'ms / 100k / trajectory':>24}{'ratio':>12}")
    for name in names:
        print(f"{'compiled, batch 1, ' + name:<44}{ms[(name, 'batch1')]:>24.2f}"
              f"{relay_ms / ms[(name, 'batch1')]:>11.0f}x")
    print(f"{f'compiled, batch {args.batch} (prange), per trajectory':<44}{ms_b64:>24.2f}"
          f"{relay_ms / ms_b64:>11.0f}x")
    print(f"{f'compiled, the same {args.batch} rows one by one':<44}{ms_b64_loop:>24.2f}"
          f"{relay_ms / ms_b64_loop:>11.0f}x")
    print(f"{'(I + P)^-1 compiled, batch 1, am_sine':<44}{1e3 * t_inv:>24.2f}"
          f"{relay_ms / (1e3 * t_inv):>11.0f}x")
    print(f"{'pure-Python memory sequence':<44}{py_ms:>24.1f}{relay_ms / py_ms:>11.1f}x")
    print(f"{f'numpy relay grid (timed on {args.relay_samples}, scaled)':<44}{relay_ms:>24.0f}"
          f"{1.0:>11.1f}x")
    print("ratio = numpy relay-grid time / row time")
    print(f"speed-up vs numpy relay grid (batch 1): {result['speedup_vs_numpy_relay']:.0f}x; "
          f"vs pure Python: {result['speedup_vs_pure_python']:.0f}x")
    print(f"max |error| vs relay grid: {err_relay:.2e}; vs pure Python: {err_py:.2e}; "
          f"(I+P)^-1 round trip: {inv_err:.2e}")
    for k, v in result["targets_met"].items():
        print(f"target {k}: {'met' if v else 'NOT met'}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
