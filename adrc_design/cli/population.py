"""``adrc-design population``: every design on a population of differing stages, with the yield.

Draws ``n`` stages from the ``[population]`` distributions (hysteresis density and shift, ``b``,
for a piezo plant the resonance and the elastic harmonic; a noise seed), simulates every design
of the comparison on each (controllers keep their tuning and model), and prints per design and
figure the p50, p95, p99 and maximum over the stages (a diverged stage counts as infinite) and
the yield against ``[population.spec]``. In process the chunks run on every core. With
``--out DIR`` the per-trajectory table is written as Parquet parts
``DIR/parts/<shard>/part-<start>-<stop>.parquet`` (one per chunk, atomically, listed in
``DIR/index.csv``), with ``manifest.json`` and ``summary.json``; ``--resume`` completes an
interrupted run, or extends it to a larger ``--n``. ``--dask local:W`` (or ``local:WxT``) runs
the chunks on a local cluster of W worker processes (of T threads), ``--dask tcp://host:port``
on a running scheduler; the results are the same whatever the engine, the workers or
``--chunk``.

Exit status: 0 on success (diverged stages are part of the result); 1 when chunks failed twice
(the others are reported and kept, ``--resume`` computes the failed ones again); 2 for invalid
input, including an unusable ``--out``, an unreachable scheduler and a population that does not
fit in memory; 130 after Ctrl-C (every finished chunk is kept in ``--out``).
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["HELP", "add_arguments", "run"]

HELP = ("Simulate every design on a population of differing stages (local or Dask) and print "
        "percentiles and the yield.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``population`` verb."""
    parser.add_argument("--config", metavar="FILE", default=None,
                        help="TOML file with a [population] table (default: the built-in "
                             "population on the paper's case)")
    parser.add_argument("--n", type=int, default=None, metavar="N",
                        help="stages (overrides [population] n; default 100)")
    parser.add_argument("--seed", type=int, default=None, metavar="S",
                        help="root seed >= 0 (overrides [population] seed)")
    parser.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                        help="simulated time per trajectory (default: the paper's 500e-6)")
    parser.add_argument("--dask", metavar="ADDRESS", default=None,
                        help="'local[:W[xT]]': a local cluster of W worker processes of T "
                             "threads (default one single-threaded process per core); "
                             "'tcp://host:port': a running scheduler; default: in this process, "
                             "on every core")
    parser.add_argument("--dask-timeout", type=float, default=10.0, metavar="SECONDS",
                        help="wait this long for the scheduler, at most 600 (default 10)")
    parser.add_argument("--chunk", type=int, default=None, metavar="K",
                        help="stages per chunk (overrides [population] chunk; default: about "
                             "0.5 s of simulation each)")
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="write the Parquet table, manifest.json and summary.json into DIR "
                             "(a folder holding a population run needs --resume, or --force to "
                             "start over)")
    parser.add_argument("--resume", action="store_true",
                        help="complete the interrupted run in --out DIR, or extend it to a "
                             "larger --n (finished chunks are not recomputed)")
    from adrc_design.outputs import FORCE_HELP

    parser.add_argument("--force", action="store_true", help=FORCE_HELP)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


_SHOWN = ("nominal_vs_ideal_pct", "disturbance_vs_ideal_pct", "max_vs_ideal_pct",
          "noise_vs_ideal_pct", "nominal_vs_reference_pct", "max_vs_reference_pct", "u_max",
          "saturated_fraction")


def _num(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, str):  # "inf" after json_safe
        return v
    return f"{v:.4g}"


def _text(summary: dict) -> str:
    spec = summary["spec"]
    run = summary["run"]
    lines = [(f"population: {spec['n']} stages, seed {spec['seed']}, designs "
             f"{', '.join(spec['designs'])}; {run['engine']}, "
             f"{run['seconds']:.1f} s ({run['computed']} chunk(s) of <= {run['chunk']} computed, "
             f"{run['reused']} reused)")]
    if run["failed"]:
        missing = sum(b - a for a, b, _ in run["failed"])
        lines.append(f"INCOMPLETE: {len(run['failed'])} chunk(s) failed twice, {missing} stage(s) "
                     f"missing from the statistics (first: stages {run['failed'][0][0]}-"
                     f"{run['failed'][0][1] - 1}: {run['failed'][0][2]})")
    varied = [f"{k} {v['dist']}" for k, v in spec["parameters"].items() if v["dist"] != "fixed"]
    lines.append("varied: " + (", ".join(varied) if varied else "nothing (every stage nominal)"))
    limits = ", ".join(f"{k} <= {v:g}" for k, v in spec["limits"].items()) or "none (not diverged)"
    lines.append(f"specification: {limits}")
    for d in spec["designs"]:
        st, y = summary["statistics"][d], summary["yield"][d]
        lo, hi = y["ci95"]
        lines += ["", (f"{d}: yield {100 * y['yield']:.1f} % ({y['passed']}/{y['stages']}, 95 % CI "
                      f"{100 * lo:.1f}-{100 * hi:.1f} %), diverged {st['diverged']}"),
                  f"  {'figure':<28}{'p50':>11}{'p95':>11}{'p99':>11}{'max':>11}"]
        for f in _SHOWN:
            s = st[f]
            lines.append(f"  {f:<28}{_num(s['p50']):>11}{_num(s['p95']):>11}"
                         f"{_num(s['p99']):>11}{_num(s['max']):>11}")
    lines += ["", ("Errors in % of the error scale (the reference amplitude unless "
                   "[scenario] error_scale); vs ideal: the compensation error against "
                   "wc^n/(s+wc)^n r; a diverged stage counts as inf.")]
    if summary.get("out"):
        lines.append(f"table: {summary['out']}/parts/*/*.parquet (index: index.csv); "
                     f"summary: {summary['out']}/summary.json")
    return "\n".join(lines)


def run(args) -> int:
    """Run the population study; see the module docstring."""
    import json
    import os
    from pathlib import Path

    from adrc_design.config import default_config, load_config
    from adrc_design.studies.population import (
        parse_engine,
        population_case,
        run_population,
    )
    from adrc_design.studies.population.engine import (
        MAX_TIMEOUT,
        check_memory,
        check_output,
        run_size,
    )
    from adrc_design.studies.population.spec import MAX_N
    from analysis import json_safe

    if args.n is not None and not 1 <= args.n <= MAX_N:
        raise ValueError(f"--n must be an integer in [1, {MAX_N}], got {args.n}")
    if args.seed is not None and args.seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {args.seed}")
    if args.chunk is not None and not 1 <= args.chunk <= 10**6:
        raise ValueError(f"--chunk must be an integer in [1, 1000000], got {args.chunk}")
    if args.duration is not None and not (args.duration > 0 and args.duration < float("inf")):
        raise ValueError(f"--duration must be finite and > 0 (s), got {args.duration}")
    if not (0 < args.dask_timeout <= MAX_TIMEOUT):
        raise ValueError(f"--dask-timeout must be in (0, {MAX_TIMEOUT:g}] s, got "
                         f"{args.dask_timeout}")
    if args.resume and args.out is None:
        raise ValueError("--resume needs --out DIR (the directory of the run to complete)")
    if args.force and args.out is None:
        raise ValueError("--force needs --out DIR (the folder to write into)")
    engine = parse_engine(args.dask, args.dask_timeout)

    cfg = default_config() if args.config is None else load_config(args.config)
    pc = cfg.table("population")
    n = args.n
    if n is None and args.resume:  # complete the run as it was started
        n = run_size(args.out)
    changes = {k: v for k, v in (("n", n), ("seed", args.seed),
                                 ("duration", args.duration)) if v is not None}
    spec = cfg.case.population.replace(**changes)
    chunk = pc.chunk if args.chunk is None else args.chunk
    # every check before any work: inputs, memory bound, output directory, scheduler
    probe = population_case(cfg.case, spec=spec, tuned=pc.tuned, build_controllers=False)
    check_memory(probe.spec, probe.scenario.n_steps, threads=engine.local_threads,
                 duration_option="--duration" if args.duration is not None
                 else "the scenario's duration")
    if args.out is not None:
        check_output(args.out, resume=args.resume, fingerprint=probe.fingerprint,
                     force=args.force, n=spec.n)
    engine.check()

    def say(msg: str) -> None:
        if not args.quiet:
            print(f"population: {msg}", file=sys.stderr, flush=True)

    if any(d != "ladrc" and d != "tuned" for d in probe.spec.designs):
        say("building the baselines for the case's model")
    case = population_case(cfg.case, spec=spec, tuned=pc.tuned)
    res = run_population(case, engine=engine, out=args.out, resume=args.resume, chunk=chunk,
                         progress=say, force=args.force)
    summary = res.result.summary()
    summary["run"] = {"engine": res.engine, "seconds": res.seconds, "chunks": res.chunks,
                      "computed": res.computed, "reused": res.reused, "chunk": res.chunk,
                      "failed": [list(f) for f in res.failed],
                      "fingerprint": case.fingerprint, "steps": case.scenario.n_steps}
    summary["out"] = None if args.out is None else str(args.out)
    summary = json_safe(summary)
    if args.out is not None:
        p = Path(args.out) / "summary.json"
        tmp = p.with_name(f".summary.json.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        os.replace(tmp, p)
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(_text(summary))
    if res.failed:
        a, b, msg = res.failed[0]
        print(f"adrc-design population: error: {len(res.failed)} chunk(s) failed twice (first: "
              f"stages {a}-{b - 1}: {msg}); "
              + ("--resume computes them again" if args.out is not None
                 else "run with --out DIR to keep the finished chunks"), file=sys.stderr)
        return 1
    return 0
