"""Benchmark of population runs: trajectories per second in process, on Dask, and of the bare kernel.

The paper case (LADRC and the two PI baselines; every stage its own actuator, hysteresis, b and
noise) for ``--n`` stages, run

* in this process (:class:`LocalEngine`: one worker thread per core),
* on ``distributed.LocalCluster`` s of 1 worker process x 1 thread, 2 x 1 and 1 x 2 (started
  once each before the timed runs and warmed up, the runs connecting to their schedulers as
  ``--dask tcp://...`` does),
* and as the bare batched kernel: :func:`sim.closed_loop.simulate_batch` on the same rows
  (every row its stage's model, drift, noise seed and controller, built beforehand), in
  batches of the engine's size, numba's threads on every core, nothing else (no sampling, no
  figures, no table);

the engines take turns in each round (a load from other processes hits them alike). Every
run's table is checked equal to the in-process one (the engine must not change the results).

Reported (medians over ``--repeats`` rounds): trajectories per second of each engine and of the
kernel, ``efficiency_vs_kernel`` = in-process rate / kernel rate, the scaling efficiency
``rate(2 workers) / (2 rate(1 worker))``, the Dask overhead per chunk (the wall time of a
1-worker run minus the compute time the worker measured, over the chunks), the collector's limit
(chunks and stages per second this process can store: a part file and its index line per
chunk, of the default chunk's size) and the projected time of 1e4 and 1e6 stages on this machine
and on W workers (each as fast as the 1-worker run, capped by the collector), with the load
average at the start and the end.

Usage: ``python benchmarks/population.py [--json] [--n N] [--chunk K] [--repeats R]
[--duration S] [--no-dask]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from adrc_design.paper import paper_case
from adrc_design.studies.population import (
    DaskEngine,
    LocalEngine,
    PopulationSpec,
    default_chunk,
    population_case,
    run_population,
    sample_stage,
)
from adrc_design.studies.population import engine as E


def _same(a: dict, b: dict) -> bool:
    for k, col in a.items():
        x, y = np.asarray(col), np.asarray(b[k])
        if x.dtype == object:
            if list(x) != list(y):
                return False
        elif not np.array_equal(x, y, equal_nan=True):
            return False
    return True


def _load() -> list:
    return [round(v, 2) for v in os.getloadavg()]


def _cluster(workers: int, threads: int):
    import distributed

    t0 = time.perf_counter()
    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=threads,
                                       processes=True, host="127.0.0.1", dashboard_address=None,
                                       silence_logs=50)
    return cluster, time.perf_counter() - t0


class _Kernel:
    """The bare batched kernel on the rows of the population (everything built beforehand)."""

    def __init__(self, case):
        from sim.controllers import DiscreteLADRC

        spec = case.spec
        stages = [sample_stage(spec, i) for i in range(spec.n)]
        models = [s.model(case.model) for s in stages]
        self.calls = []
        per_call = E._rows_per_call(case.scenario.n_steps)
        ladrc = [d for d in spec.designs if isinstance(case.controllers[d], DiscreteLADRC)]
        pid = [d for d in spec.designs if d not in ladrc]
        for names in (ladrc, pid):
            rows = [(k, d) for k in range(spec.n) for d in names]
            for i in range(0, len(rows), per_call):
                part = rows[i:i + per_call]
                self.calls.append(dict(
                    controllers=[case.controllers[d] for _, d in part],
                    model=[models[k] for k, _ in part],
                    plants=[stages[k].plant_variation() for k, _ in part],
                    seeds=[stages[k].noise_seed for k, _ in part], chunk=len(part),
                    on_divergence="record"))
        self.rows = spec.n * len(spec.designs)
        self.scenario = case.scenario

    def run(self) -> float:
        import numba
        from threadpoolctl import threadpool_limits

        from sim.closed_loop import simulate_batch

        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        with threadpool_limits(limits=1, user_api="blas"):
            t0 = time.perf_counter()
            for kw in self.calls:
                simulate_batch(scenario=self.scenario, **kw)
            return time.perf_counter() - t0


def _collector(case, chunk: int, repeats: int = 40) -> dict:
    """What this process can store per second: one part file and its index line per chunk."""
    case = population_case(paper_case(), spec=case.spec.replace(n=chunk))
    cols = E.simulate_stages(case, 0, chunk)
    rows_per_stage = len(case.spec.designs)
    stages = len(cols["stage"]) // rows_per_stage
    times = []
    with tempfile.TemporaryDirectory() as d:
        root = Path(d)
        (root / "parts").mkdir()
        parts = E._Parts(root)
        for i in range(repeats):
            t0 = time.perf_counter()
            parts.write(i * stages, (i + 1) * stages, cols)
            times.append(time.perf_counter() - t0)
        parts.close()
        size = sum(p.stat().st_size for p in (root / "parts").glob("*/*.parquet")) / repeats
    per_chunk = statistics.median(times)
    return {"chunk_stages": stages, "seconds_per_chunk": per_chunk,
            "chunks_per_s": 1.0 / per_chunk, "stages_per_s": stages / per_chunk,
            "part_bytes": size}


def _projection(stages_per_s_machine: float, stages_per_s_worker: float,
                collector_stages_per_s: float, overhead_s: float, chunk: int) -> dict:
    out = {}
    for n in (10**4, 10**6):
        entry = {"one_machine_s": n / stages_per_s_machine}
        for w in (2, 10, 100, 1000):
            # each worker as fast as the 1-worker run (its own chunk overhead included), the
            # whole capped by what this process can store
            worker_rate = chunk / (chunk / stages_per_s_worker + overhead_s)
            rate = min(w * worker_rate, collector_stages_per_s)
            entry[f"workers_{w}_s"] = n / rate
        out[f"{n:.0e}"] = entry
    out["collector_limited_beyond_workers"] = collector_stages_per_s / (
        chunk / (chunk / stages_per_s_worker + overhead_s))
    return out


def main(argv=None) -> int:
    """Run the benchmark and print the figures (text or one JSON object).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0.
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--n", type=int, default=96, help="stages per run (96)")
    ap.add_argument("--chunk", type=int, default=None,
                    help="stages per chunk (default: the engines' own, sized by work)")
    ap.add_argument("--repeats", type=int, default=3, help="timed rounds (3)")
    ap.add_argument("--duration", type=float, default=None,
                    help="simulated time per trajectory in s (default the paper's 500e-6)")
    ap.add_argument("--no-dask", action="store_true", help="in process and the kernel only")
    args = ap.parse_args(argv)
    if args.n < 1 or (args.chunk is not None and args.chunk < 1) or args.repeats < 1:
        ap.error("--n, --chunk and --repeats must be >= 1")
    log = (lambda *a: print(*a, file=sys.stderr, flush=True))
    load_start = _load()
    import logging

    logging.getLogger("distributed").setLevel(logging.ERROR)  # the clusters' closing chatter

    spec = PopulationSpec(n=args.n, seed=0, duration=args.duration)
    case = population_case(paper_case(), spec=spec)
    traj = spec.n * len(spec.designs)
    steps = case.scenario.n_steps
    log(f"{spec.n} stages x {len(spec.designs)} designs, {steps} steps; warming up ...")
    run_population(dataclasses.replace(case, spec=spec.replace(n=2)), chunk=1)
    kernel = _Kernel(case)
    kernel.run()

    engines = {"in_process": LocalEngine()}
    clusters, info = {}, {}
    try:
        if not args.no_dask:
            import distributed

            for name, (w, t) in {"dask_1": (1, 1), "dask_2": (2, 1), "dask_1x2": (1, 2)}.items():
                log(f"dask: starting a local cluster of {w} worker(s) x {t} thread(s) ...")
                cluster, start = _cluster(w, t)
                clusters[name] = cluster
                engine = DaskEngine(address=cluster.scheduler_address, timeout=30.0)
                t0 = time.perf_counter()  # warm-up: every worker loads the kernels
                run_population(dataclasses.replace(case, spec=spec.replace(n=2 * w * t)),
                               engine=engine, chunk=1)
                warm = time.perf_counter() - t0
                t0 = time.perf_counter()
                distributed.Client(cluster.scheduler_address, timeout=30).close()
                info[name] = {"cluster_start_s": start, "warm_up_s": warm,
                              "connect_s": time.perf_counter() - t0, "workers": w, "threads": t}
                engines[name] = engine
        runs = {name: [] for name in engines}
        kernel_s = []
        for i in range(args.repeats):
            log(f"round {i + 1}/{args.repeats} ...")
            kernel_s.append(kernel.run())
            for name, engine in engines.items():
                if args.chunk is not None:
                    chunk = args.chunk
                elif name == "in_process":  # the default: by work, one chunk per thread
                    chunk = default_chunk(spec.n, len(spec.designs), steps, engine.parallelism)
                else:  # a few chunks per worker thread, for the overhead per chunk
                    w = info[name]["workers"] * info[name]["threads"]
                    chunk = default_chunk(spec.n, len(spec.designs), steps, 4 * w)
                runs[name].append(run_population(case, engine=engine, chunk=chunk))
    finally:
        for cluster in clusters.values():
            cluster.close()
    ref = runs["in_process"][0].result.columns
    identical = all(_same(ref, r.result.columns) for rs in runs.values() for r in rs)
    rows = {}
    for name, rs in runs.items():
        rows[name] = {"seconds": statistics.median(r.seconds for r in rs),
                      "chunk": rs[0].chunk, "chunks": rs[0].computed, **info.get(name, {})}
        if name != "in_process":
            w = info[name]["workers"] * info[name]["threads"]
            # wall time beyond the workers' own compute time, per chunk
            rows[name]["overhead_per_chunk_ms"] = statistics.median(
                1e3 * (r.seconds * w - sum(r.chunk_seconds)) / r.computed for r in rs)
    for v in rows.values():
        v["trajectories_per_s"] = traj / v["seconds"]
    kernel_rate = traj / statistics.median(kernel_s)
    chunk_default = default_chunk(10**6, len(spec.designs), steps, 1)
    coll = _collector(case, chunk_default)
    res = {
        "stages": spec.n, "designs": list(spec.designs), "trajectories": traj, "steps": steps,
        "repeats": args.repeats, "cores": os.cpu_count(),
        "trajectories_per_s_in_process": rows["in_process"]["trajectories_per_s"],
        "kernel_trajectories_per_s": kernel_rate,
        "efficiency_vs_kernel": rows["in_process"]["trajectories_per_s"] / kernel_rate,
        "default_chunk_1e6": chunk_default,
        "collector": coll,
        "identical_tables": identical,
        "engines": rows,
    }
    if "dask_1" in rows:
        r1, r2 = rows["dask_1"]["trajectories_per_s"], rows["dask_2"]["trajectories_per_s"]
        res.update({
            "trajectories_per_s_dask_1": r1, "trajectories_per_s_dask_2": r2,
            "trajectories_per_s_dask_1x2": rows["dask_1x2"]["trajectories_per_s"],
            "scaling_efficiency_2_vs_1": r2 / (2 * r1),
            "dask_overhead_per_chunk_ms": rows["dask_1"]["overhead_per_chunk_ms"],
        })
        per_stage = len(spec.designs)
        res["projection"] = _projection(
            rows["in_process"]["trajectories_per_s"] / per_stage, r1 / per_stage,
            coll["stages_per_s"], rows["dask_1"]["overhead_per_chunk_ms"] / 1e3, chunk_default)
    res["load_average"] = [load_start, _load()]
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"population benchmark: {traj} trajectories ({spec.n} stages x {len(spec.designs)} "
          f"designs), {steps} steps each, {res['cores']} cores, medians of {args.repeats}; load "
          f"{load_start} -> {res['load_average'][1]}")
    print(f"  kernel     : {kernel_rate:7.1f} trajectories/s (bare simulate_batch, every core)")
    for name, v in rows.items():
        extra = "" if name == "in_process" else (
            f"  ({v['workers']} x {v['threads']}; cluster start {v['cluster_start_s']:.1f} s, "
            f"overhead {v['overhead_per_chunk_ms']:.1f} ms/chunk)")
        print(f"  {name:<11}: {v['trajectories_per_s']:7.1f} trajectories/s ({v['seconds']:.2f} s, "
              f"{v['chunks']} chunk(s) of <= {v['chunk']}){extra}")
    print(f"  efficiency in process vs kernel: {res['efficiency_vs_kernel']:.2f}")
    if "scaling_efficiency_2_vs_1" in res:
        print(f"  scaling efficiency, 2 workers vs 1: {res['scaling_efficiency_2_vs_1']:.2f}")
    print(f"  collector: {coll['chunks_per_s']:.0f} chunks/s = {coll['stages_per_s']:.0f} stages/s "
          f"(chunks of {coll['chunk_stages']} stages, {coll['part_bytes'] / 1e3:.0f} kB parts)")
    if "projection" in res:
        for n, p in res["projection"].items():
            if isinstance(p, dict):
                w = ", ".join(f"{k.split('_')[1]} workers {v / 3600:.3g} h" for k, v in p.items()
                              if k.startswith("workers"))
                print(f"  {n} stages: this machine {p['one_machine_s'] / 3600:.3g} h; {w}")
        print(f"  the collector limits beyond about "
              f"{res['projection']['collector_limited_beyond_workers']:.0f} workers")
    print(f"  tables identical across engines: {identical}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
