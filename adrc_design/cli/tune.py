"""``adrc-design tune``: tune ω_o/ω_c with casadi against the simulated paper scenario."""

from __future__ import annotations

import json
import sys
import time

__all__ = ["HELP", "add_arguments", "run"]

HELP = "tune the observer and controller bandwidths (IPOPT on the simulated scenario)"


def add_arguments(parser) -> None:
    """Register the options of ``tune``."""
    parser.add_argument("--config", metavar="FILE",
                        help="TOML file ([design] is the reference design, [tune] the problem)")
    parser.add_argument("--robust", action="store_true",
                        help="average the cost over hysteresis drift, b mismatch and noise seeds")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--out", metavar="DIR",
                        help="write result.json and the figures (landscape, path) to DIR")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _progress(quiet: bool):
    t0 = time.perf_counter()

    def show(msg: str) -> None:
        if not quiet:
            print(f"[tune {time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    return show


def _table(res: dict) -> str:
    lines = [f"solver status        {res['solver_status']}"]
    if res["success"]:
        lines += [f"tuned   wo = {res['wo']:.6g} rad/s   wc = {res['wc']:.6g} rad/s   "
                  f"b0 = {res['b0']:.6g}   (k = wo/wc = {res['k_ratio']:.3f})"]
    h = res["heuristic"]
    lines += [f"paper   wo = {h['wo']:.6g} rad/s   wc = {h['wc']:.6g} rad/s   b0 = {h['b0']:.6g}",
              f"cost {res['cost'] if res['cost'] is not None else float('inf'):.4g}  vs heuristic "
              f"{res['heuristic_cost']:.4g}  -> improvement ratio "
              f"{res['improvement_ratio'] if res['improvement_ratio'] is not None else float('nan'):.3g}",
              "", f"{'constraint':<26}{'value':>14}{'limit':>14}  ok"]
    for c in res["constraints"]:
        v = c["value"]
        vs = f"{v:14.5g}" if isinstance(v, float) else f"{v:>14}"
        lines.append(f"{c['name']:<26}{vs}{c['kind'] + ' ' + format(c['limit'], '.4g'):>14}  "
                     f"{'yes' if c['satisfied'] else 'NO'}")
    if res["success"]:
        lines.append(f"\nlimited by: active constraints {', '.join(res['active_constraints']) or 'none'}; "
                     f"box edges {', '.join(res['at_bounds']) or 'none'}")
    if "held_out" in res:
        lines.append(f"\nheld-out variations: improvement ratio {res['held_out']['improvement_ratio']:.3g}")
    if "grid" in res:
        g = res["grid"]
        lines.append(f"grid check ({g['points']} points): best cost {g['best_cost']}, "
                     f"optimizer at least as good: {g['optimizer_beats_grid']}")
    lines.append(f"{res['evaluations']} designs simulated in {res['batches']} batches, "
                 f"{res['seconds']:.1f} s")
    return "\n".join(lines)


def run(args) -> int:
    """Run the tuning; exit 0 on success, 1 when the solve failed or is infeasible."""
    from pathlib import Path

    from adrc_design.config import default_config, load_config
    from adrc_design.tuning import tune
    from adrc_design.paper.tuning import held_out_check

    cfg = load_config(args.config) if args.config else default_config()
    tcfg = cfg.table("tune")
    show = _progress(args.quiet)
    problem = tcfg.problem(cfg.design, plant=cfg.plant.lti(cfg.design),
                           robust=True if args.robust else None)
    show(problem.description)
    result = tune(problem, n_spread=tcfg.starts, grid=tcfg.grid or None, seed=tcfg.seed,
                  max_iter=tcfg.max_iter, progress=show)
    out = result.to_dict()
    if result.success:
        show("re-evaluating on held-out variations")
        out["held_out"] = held_out_check(problem, result).to_dict()
    if args.out:
        d = Path(args.out)
        d.mkdir(parents=True, exist_ok=True)
        (d / "result.json").write_text(json.dumps(out, indent=2))
        if result.grid is not None:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(6, 4.8), layout="constrained")
            ax = fig.subplots()
            path = problem.designs(result.path)[:2] if result.path.size else None
            result.grid.plot(ax=ax, reference=problem.reference[:2],
                             tuned=(result.wo, result.wc) if result.success else None, path=path)
            fig.savefig(d / "landscape.png", dpi=120, bbox_inches="tight")
        show(f"wrote {d}")
    if args.json:
        print(json.dumps(out))
    else:
        print(_table(out))
    return 0 if result.success else 1
