"""Benchmark of population runs: trajectories per second in process and on Dask.

The paper case (LADRC and the two PI baselines; every stage its own actuator, hysteresis, b and
noise) for ``--n`` stages in chunks of ``--chunk``, run

* in this process (:class:`LocalEngine`),
* on a ``distributed.LocalCluster`` of 1 and of 2 worker processes (one thread each), started
  once per size before the timed runs and warmed up (every worker has loaded the kernels), the
  runs connecting to its scheduler as ``--dask tcp://...`` does; the engines take turns in
  each round (a load from other processes hits them alike).

Reported (medians over ``--repeats`` runs): trajectories per second of each engine, the scaling
efficiency ``rate(2 workers) / (2 rate(1 worker))``, the Dask overhead per chunk (the wall time of
a 1-worker run minus the compute time the worker measured in its chunks, over the chunks), the
connect time per run and the cluster start-up. Every run's table is checked equal to the
in-process one (the engine must not change the results).

Usage: ``python benchmarks/population.py [--json] [--n N] [--chunk K] [--repeats R]
[--duration S]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from adrc_design.paper import paper_case
from adrc_design.studies.population import (
    DaskEngine,
    LocalEngine,
    PopulationSpec,
    population_case,
    run_population,
)


def _same(a: dict, b: dict) -> bool:
    for k, col in a.items():
        x, y = np.asarray(col), np.asarray(b[k])
        if x.dtype == object:
            if list(x) != list(y):
                return False
        elif not np.array_equal(x, y, equal_nan=True):
            return False
    return True


def _cluster(workers: int):
    import distributed

    t0 = time.perf_counter()
    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None, silence_logs=40)
    return cluster, time.perf_counter() - t0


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
    ap.add_argument("--n", type=int, default=32, help="stages per run (32)")
    ap.add_argument("--chunk", type=int, default=4, help="stages per chunk (4)")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per engine (3)")
    ap.add_argument("--duration", type=float, default=None,
                    help="simulated time per trajectory in s (default the paper's 500e-6)")
    args = ap.parse_args(argv)
    if args.n < 1 or args.chunk < 1 or args.repeats < 1:
        ap.error("--n, --chunk and --repeats must be >= 1")
    log = (lambda *a: print(*a, file=sys.stderr, flush=True))

    spec = PopulationSpec(n=args.n, seed=0, duration=args.duration)
    case = population_case(paper_case(), spec=spec)
    traj = spec.n * len(spec.designs)
    chunks = -(-spec.n // args.chunk)
    log(f"{spec.n} stages x {len(spec.designs)} designs, {case.scenario.n_steps} steps, "
        f"{chunks} chunks of {args.chunk}; warming up in process ...")
    run_population(dataclasses.replace(case, spec=spec.replace(n=1)), chunk=1)

    import distributed

    clusters, info = {}, {}
    try:
        for w in (1, 2):
            log(f"dask: starting a local cluster of {w} worker(s) ...")
            cluster, start = _cluster(w)
            clusters[w] = cluster
            engine = DaskEngine(address=cluster.scheduler_address, timeout=30.0)
            # warm-up: every worker loads the modules and the compiled kernels
            t0 = time.perf_counter()
            run_population(dataclasses.replace(case, spec=spec.replace(n=2 * w)), engine=engine,
                           chunk=1)
            warm_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            distributed.Client(cluster.scheduler_address, timeout=30).close()
            info[w] = {"engine": engine, "cluster_start_s": start, "warm_up_s": warm_s,
                       "connect_s": time.perf_counter() - t0}
        # interleaved rounds: a load from other processes hits every engine alike
        runs = {"in_process": [], "dask_1": [], "dask_2": []}
        engines = {"in_process": LocalEngine(), "dask_1": info[1]["engine"],
                   "dask_2": info[2]["engine"]}
        for i in range(args.repeats):
            log(f"round {i + 1}/{args.repeats} ...")
            for name, engine in engines.items():
                runs[name].append(run_population(case, engine=engine, chunk=args.chunk))
    finally:
        for cluster in clusters.values():
            cluster.close()
    ref = runs["in_process"][0].result.columns
    identical = all(_same(ref, r.result.columns) for rs in runs.values() for r in rs)
    rows = {"in_process": {"seconds": statistics.median(r.seconds for r in runs["in_process"])}}
    for w in (1, 2):
        rs = runs[f"dask_{w}"]
        rows[f"dask_{w}"] = {
            "seconds": statistics.median(r.seconds for r in rs),
            **{k: v for k, v in info[w].items() if k != "engine"},
            # wall time beyond the workers' own compute time, per chunk (1 worker: serial)
            "overhead_per_chunk_ms": statistics.median(
                1e3 * (r.seconds * w - sum(r.chunk_seconds)) / r.computed for r in rs),
        }
    for v in rows.values():
        v["trajectories_per_s"] = traj / v["seconds"]
    res = {
        "stages": spec.n, "designs": list(spec.designs), "trajectories": traj,
        "steps": case.scenario.n_steps, "chunk": args.chunk, "chunks": chunks,
        "repeats": args.repeats, "cores": os.cpu_count(),
        "trajectories_per_s_in_process": rows["in_process"]["trajectories_per_s"],
        "trajectories_per_s_dask_1": rows["dask_1"]["trajectories_per_s"],
        "trajectories_per_s_dask_2": rows["dask_2"]["trajectories_per_s"],
        "scaling_efficiency_2_vs_1": rows["dask_2"]["trajectories_per_s"]
        / (2 * rows["dask_1"]["trajectories_per_s"]),
        "dask_overhead_per_chunk_ms": rows["dask_1"]["overhead_per_chunk_ms"],
        "dask_1_vs_in_process_per_chunk_ms": 1e3 * (rows["dask_1"]["seconds"]
                                                   - rows["in_process"]["seconds"]) / chunks,
        "identical_tables": identical,
        "engines": rows,
    }
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"population benchmark: {traj} trajectories ({spec.n} stages x {len(spec.designs)} "
          f"designs), {res['steps']} steps each, {chunks} chunks of {args.chunk}, "
          f"{res['cores']} cores, medians of {args.repeats}")
    for name, v in rows.items():
        extra = "" if name == "in_process" else (
            f"  (cluster start {v['cluster_start_s']:.1f} s, warm-up {v['warm_up_s']:.1f} s, "
            f"connect {1e3 * v['connect_s']:.0f} ms)")
        print(f"  {name:<11}: {v['trajectories_per_s']:7.1f} trajectories/s "
              f"({v['seconds']:.2f} s){extra}")
    print(f"  scaling efficiency, 2 workers vs 1: {res['scaling_efficiency_2_vs_1']:.2f}")
    print(f"  Dask overhead per chunk: {res['dask_overhead_per_chunk_ms']:.1f} ms (wall minus "
          f"worker compute, 1 worker); vs in process {res['dask_1_vs_in_process_per_chunk_ms']:.1f} "
          f"ms per chunk")
    print(f"  tables identical across engines: {identical}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
