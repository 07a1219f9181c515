"""``adrc-design tune``: tune ω_o/ω_c with casadi against the case's simulated scenario.

The case is the paper's, or ``--config``'s. The cost (:mod:`adrc_design.studies.tuning`)
measures the compensation term against ONE fixed yardstick, the ideal loop of the reference
design; it constrains the margins, the peak ``|u|`` (``[tune.limits] u_max``, default 4) and
the saturated fraction (default 1 %). The output lists,
heuristic against tuned, every error figure against ``r`` and against that yardstick, ``|u|``
max, Ms, the phase margin and the stable ``b/b0`` interval, with ``figure_factors`` =
heuristic / tuned per figure. ``improvement_ratio`` is a ratio of normalized costs (see
``improvement_ratio_note``).

Exit status: 0 when a design is reported (converged, or the best feasible point better than
the heuristic of a run stopped early, flagged ``"converged": false``); 1 when the tuning found
no such point (the message says what failed); 2 for invalid input.
"""

from __future__ import annotations

import json
import math
import sys
import time

__all__ = ["HELP", "add_arguments", "run"]

HELP = "tune the observer and controller bandwidths (IPOPT on the simulated scenario)"

_RATIO_NOTE = ("improvement_ratio = heuristic cost / tuned cost, a ratio of normalized costs: each "
               "weighted term is divided by its value at the heuristic, so the heuristic costs "
               "sum(weights); figure_factors give heuristic / tuned for each paper figure")


def add_arguments(parser) -> None:
    """Register the options of ``tune``."""
    parser.add_argument("--config", metavar="FILE",
                        help="TOML file ([design] is the reference design, [tune] the problem)")
    parser.add_argument("--robust", action="store_true",
                        help="average the cost over hysteresis drift, b mismatch and noise seeds")
    parser.add_argument("--population", type=int, default=None, metavar="N",
                        help="with --robust: average over N stages sampled from the [population] "
                             "distributions (each its own drift, resonance and noise), 1 ... 256")
    parser.add_argument("--feedforward", choices=("none", "exact", "preview", "td"), default=None,
                        help="reference feedforward of every design (default: [tune] feedforward, "
                             "none); with feedforward the tune is for the error against r")
    parser.add_argument("--controller-tuning", choices=("continuous", "discrete"), default=None,
                        help="controller gains of every design: from (s + wc)^n (continuous) or "
                             "with every sampled pole at exp(-wc h) (discrete); default: the "
                             "reference design's")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--out", metavar="DIR",
                        help="write result.json and the figures (landscape, path) to DIR")
    from adrc_design.outputs import FORCE_HELP

    parser.add_argument("--force", action="store_true", help=FORCE_HELP)
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _progress(quiet: bool):
    t0 = time.perf_counter()

    def show(msg: str) -> None:
        if not quiet:
            # one write per line: the starts report from forked processes sharing stderr, and
            # print's separate write of the newline would interleave their lines
            sys.stderr.write(f"[tune {time.perf_counter() - t0:6.1f} s] {msg}\n")
            sys.stderr.flush()

    return show


def _failure(res: dict) -> str:
    """What failed, in words (no 'cost inf ... ratio nan')."""
    starts = res["starts"]
    counts: dict = {}
    for st in starts:
        counts[st["status"]] = counts.get(st["status"], 0) + 1
    parts = [f"{n} x {s}" for s, n in counts.items()]
    feas = sum(1 for st in starts if st["feasible"])
    lines = [f"tuning failed: no start converged to a feasible design ({len(starts)} start(s): "
             f"{', '.join(parts) or 'none'}; {feas} ended feasible, none of them better than "
             "the heuristic)"]
    if "grid" in res:
        g = res["grid"]
        lines.append(f"grid check: {'no' if g['best_cost'] is None else 'some'} feasible grid "
                     f"point among {g['points']}"
                     + ("" if g["best_cost"] is None else f" (best cost {g['best_cost']:.4g})"))
    bad = [c for c in res["heuristic_constraints"] if not c["satisfied"]]
    if bad:
        lines.append("the heuristic itself violates: " + ", ".join(
            f"{c['name']} = {c['value'] if isinstance(c['value'], str) else format(c['value'], '.4g')} "
            f"({c['kind']} {c['limit']:.4g})" for c in bad))
    if res.get("infeasible"):
        lines.append("no evaluated design met every constraint: the limits may be unattainable "
                     "in this box")
    else:
        lines.append("raise [tune] max_iter or starts, or widen [tune.box]")
    return "\n".join(lines)


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, (list, tuple)):
        return " … ".join(_fmt(x) for x in v)
    return f"{v:.4g}" if isinstance(v, float) and math.isfinite(v) else str(v)


def _table(res: dict, case) -> str:
    if res["wo"] is None:
        return _failure(res)
    h = res["heuristic"]
    # the reference design is the paper's tuning only in the paper's case
    ref = "paper" if case.is_paper else "design"
    flag = "" if res["converged"] else "  (NOT CONVERGED: best feasible point of a run stopped early)"
    lines = [f"solver status        {res['solver_status']}{flag}",
             f"tuned   wo = {res['wo']:.6g} rad/s   wc = {res['wc']:.6g} rad/s   "
             f"b0 = {res['b0']:.6g}   (k = wo/wc = {res['k_ratio']:.3f})",
             f"{ref:<8}wo = {h['wo']:.6g} rad/s   wc = {h['wc']:.6g} rad/s   b0 = {h['b0']:.6g}",
             f"normalized cost {res['cost']:.4g} vs heuristic {res['heuristic_cost']:.4g}: "
             f"improvement ratio {res['improvement_ratio']:.3g} (a ratio of normalized costs)",
             ""]
    cmp = res["comparison"]
    fac = res["figure_factors"]
    lines.append(f"{'figure [% of ' + format(case.scenario.error_scale, 'g') + ']':<28}{'heuristic':>16}{'tuned':>16}{'factor':>9}")
    for block, label in (("errors_vs_reference_pct", "vs r"), ("errors_vs_ideal_pct", "vs fixed ideal")):
        for k in ("nominal", "disturbance", "max", "noise"):
            lines.append(f"{label + ', ' + k:<28}{_fmt(cmp['heuristic'][block][k]):>16}"
                         f"{_fmt(cmp['tuned'][block][k]):>16}{_fmt(fac[block][k]):>9}")
    for key, label in (("u_max", "|u| max"), ("saturated_fraction", "saturated fraction"),
                       ("ms", "Ms"), ("phase_margin_deg", "phase margin [deg]"),
                       ("b_ratio_stable", "stable b/b0")):
        factor = _fmt(fac["u_max"]) if key == "u_max" else ""
        lines.append(f"{label:<28}{_fmt(cmp['heuristic'][key]):>16}{_fmt(cmp['tuned'][key]):>16}"
                     f"{factor:>9}")
    lines += [f"fixed ideal loop: {cmp['yardstick']}", "",
              f"{'constraint':<26}{'value':>14}{'limit':>14}  ok"]
    for c in res["constraints"]:
        v = c["value"]
        vs = f"{v:14.5g}" if isinstance(v, float) else f"{v:>14}"
        lines.append(f"{c['name']:<26}{vs}{c['kind'] + ' ' + format(c['limit'], '.4g'):>14}  "
                     f"{'yes' if c['satisfied'] else 'NO'}")
    lines.append(f"\nlimited by: active constraints {', '.join(res['active_constraints']) or 'none'}; "
                 f"box edges {', '.join(res['at_bounds']) or 'none'}")
    if "held_out" in res:
        lines.append(f"held-out variations: improvement ratio {res['held_out']['improvement_ratio']:.3g}")
    if "grid" in res:
        g = res["grid"]
        lines.append(f"grid check ({g['points']} points): best cost {_fmt(g['best_cost'])}, "
                     f"optimizer at least as good: {g['optimizer_beats_grid']}")
    lines.append(f"{res['evaluations']} designs simulated in {res['batches']} batches, "
                 f"{res['seconds']:.1f} s")
    return "\n".join(lines)


def run(args) -> int:
    """Run the tuning; exit 0 when a design is reported, 1 when none was found."""
    from pathlib import Path

    from analysis import json_safe

    from adrc_design.config import default_config, load_config
    from adrc_design.studies.tuning import (
        compare_designs,
        held_out_check,
        reported_point,
        tune,
        tuning_problem,
    )

    from adrc_design.outputs import atomic_dir, check_output_dir

    if args.force and args.out is None:
        raise ValueError("--force needs --out DIR (the folder to write into)")
    if args.out is not None:
        check_output_dir(args.out, "--out", verb="tune", force=args.force)  # before the tune
    if args.population is not None:
        if not args.robust:
            raise ValueError("--population N needs --robust (it defines the robust ensemble)")
        if not 1 <= args.population <= 256:
            raise ValueError(f"--population must be an int in [1, 256] stages (each costs one "
                             f"simulation per design tried), got {args.population}")
    cfg = load_config(args.config) if args.config else default_config()
    case = cfg.case
    if args.population is not None and case.population is None:
        raise ValueError("--population needs a [population] table in --config (the "
                         "distributions the stages are drawn from)")
    tcfg = case.tuning
    show = _progress(args.quiet)
    if args.controller_tuning is not None:
        if cfg.design.h is None:
            raise ValueError("--controller-tuning needs a discrete [design] (h, s)")
        case = case.with_design(case.design.replace(controller_tuning=args.controller_tuning))
    problem = tuning_problem(
        case, robust=True if args.robust else None, feedforward=args.feedforward,
        population=None if args.population is None else case.population.replace(n=args.population))
    show(problem.description)
    result = tune(problem, n_spread=tcfg.starts, grid=tcfg.grid or None, seed=tcfg.seed,
                  max_iter=tcfg.max_iter, progress=show)
    out = result.to_dict()
    out["problem"] = problem.description
    out["weights"] = dict(problem.weights)
    out["improvement_ratio_note"] = _RATIO_NOTE
    out["converged"] = bool(result.success)
    point = reported_point(problem, result)
    if point is not None and not point.converged:
        show(f"not converged ({point.status}); reporting the best feasible point found")
        out.update(wo=point.wo, wc=point.wc, b0=point.b0, k_ratio=point.wo / point.wc,
                   cost=point.cost, improvement_ratio=point.improvement_ratio,
                   constraints=[c.to_dict() for c in problem.evaluate_constraints(
                       point.wo, point.wc, point.b0)])
        out["active_constraints"] = []
        out["at_bounds"] = []
    if point is not None:
        show("heuristic against tuned: the paper's figures")
        comparison = compare_designs(problem, point)
        out["comparison"] = comparison.to_dict()
        out["figure_factors"] = comparison.figure_factors
        out["u_max"] = comparison.tuned.u_max
        show("re-evaluating on held-out variations")
        out["held_out"] = held_out_check(problem, point).to_dict()
    out = json_safe(out)
    if args.out is not None:
        d = Path(args.out)
        # written whole (no half folder, no stale landscape from an earlier run)
        with atomic_dir(d, "--out", verb="tune", force=args.force) as tmp:
            (tmp / "result.json").write_text(json.dumps(out, indent=2, allow_nan=False))
            if result.grid is not None:
                from matplotlib.figure import Figure

                fig = Figure(figsize=(6, 4.8), layout="constrained")
                ax = fig.subplots()
                path = problem.designs(result.path)[:2] if result.path.size else None
                result.grid.plot(ax=ax, reference=problem.reference[:2],
                                 tuned=(point.wo, point.wc) if point is not None else None,
                                 path=path)
                fig.savefig(tmp / "landscape.png", dpi=120, bbox_inches="tight")
        show(f"wrote {d}")
    if args.json:
        print(json.dumps(out, allow_nan=False))
    else:
        print(_table(out, case))
    if point is None:
        print(f"adrc-design tune: error: {_failure(out).splitlines()[0]}", file=sys.stderr)
    return 0 if point is not None else 1
