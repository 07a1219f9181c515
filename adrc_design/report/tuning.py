"""Report section "Automatic tuning" (``adrc-design report --tune``).

Runs :func:`adrc_design.studies.tuning.tune` on the tuning problem of the case
(:func:`adrc_design.studies.tuning.tuning_problem`: its scenario simulated on its time-domain
model, its ``[tune]`` spec, constraints from :mod:`analysis` on its plant and from the
simulations: peak ``|u|`` and saturated fraction), re-checks the answer on held-out plant
variations, sweeps the Pareto front of compensation error against noise-induced control
activity, and compares the heuristic (the case's design) with the tuned design in every error
figure, against ``r`` and against ONE fixed yardstick (the reference design's ideal loop), with ``|u|`` max, Ms, the phase margin and the stable ``b/b0`` interval. A run stopped
early that found a feasible point better than the heuristic reports it, flagged as not
converged; a failed run says what failed.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from sim.scenario import time_unit

from adrc_design.report._base import ReportFigure, Section
from adrc_design.report._html import esc, fmt, table
from adrc_design.studies.tuning import (
    compare_designs,
    held_out_check,
    pareto_front,
    reported_point,
    tune,
    tuning_problem,
)

__all__ = ["build"]


def _path_figure(result, problem, point):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.2, 4.8), layout="constrained")
    ax = fig.subplots()
    path = problem.designs(result.path)[:2] if result.path.size else None
    result.grid.plot(ax=ax, reference=problem.reference[:2], tuned=(point.wo, point.wc),
                     path=path)
    ax.set_title("cost landscape (grid check) and the IPOPT path")
    return fig


def _time_figure(t, e_h, e_t, u_h, u_t, label, scale, heuristic):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 5.2), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    t = np.asarray(t, dtype=float)
    # the axis unit from the run's span (µs for 500 µs, ms for 100 ms)
    unit, factor = time_unit(float(t[-1] + (t[1] - t[0])) if t.size > 1 else 1.0)
    us = t * factor
    ax1.plot(us, 100 * e_h / scale, lw=0.6, label=heuristic)
    ax1.plot(us, 100 * e_t / scale, lw=0.6, label="tuned")
    ax1.set_ylabel(label)
    ax1.legend(loc="upper right", fontsize="small")
    ax2.plot(us, u_h, lw=0.5, label=heuristic)
    ax2.plot(us, u_t, lw=0.5, label="tuned")
    ax2.set_ylabel("u [control units]")
    ax2.set_xlabel(f"t [{unit}]")
    # the control's own range (the plant's units), with room for the legend
    peak = max(float(np.max(np.abs(u_h), initial=0.0)), float(np.max(np.abs(u_t), initial=0.0)))
    if math.isfinite(peak) and peak > 0:
        ax2.set_ylim(-1.15 * peak, 1.15 * peak)
    return fig


def _failure_html(res, problem) -> str:
    counts: dict = {}
    for st in res.starts:
        counts[st.status] = counts.get(st.status, 0) + 1
    bad = [c for c in res.reference_constraints if not c.satisfied]
    parts = [f"{n} × {esc(s)}" for s, n in counts.items()]
    text = (f"<p class='bad'>Tuning failed: no start converged to a feasible design and no "
            f"feasible point better than the heuristic was found ({len(res.starts)} start(s): "
            f"{', '.join(parts) or 'none'}). No tuned design is reported.")
    if res.grid is not None:
        text += (f" Grid check: {int(res.grid.feasible.sum())} of {res.grid.cost.size} points "
                 "feasible.")
    if bad:
        text += " The heuristic itself violates " + esc(", ".join(
            f"{c.name} ({fmt(c.value)}, {c.kind} {fmt(c.limit)})" for c in bad)) + "."
    return text + "</p>"


def _num(v) -> str:
    return "–" if v is None else fmt(v)


def build(ctx) -> Section:
    """Build the tuning section (see the module docstring).

    Parameters
    ----------
    ctx : ReportContext
        The report's context (configuration, design, plant, progress, cache).

    Returns
    -------
    Section
    """
    case = ctx.case
    tcfg = case.tuning
    if case.model is None:
        why = case.model_missing or "the plant has no time-domain model"
        return Section(title="Automatic tuning", html=f"<p class='bad'>Not tuned: the tuner "
                       f"simulates the case, and {esc(why)}.</p>", summary={"skipped": why})
    problem = tuning_problem(case)
    ctx.progress(f"tuning: {problem.description}")
    res = tune(problem, n_spread=tcfg.starts, grid=tcfg.grid or 9, seed=tcfg.seed,
               max_iter=tcfg.max_iter, progress=ctx.progress)
    ctx.cache["tuning.result"] = res
    point = reported_point(problem, res)
    summary = {"problem": problem.description, "weights": problem.weights,
               "result": res.to_dict(), "converged": bool(res.success),
               "reported_point": None if point is None else point.to_dict()}
    if point is None:
        return Section(title="Automatic tuning", html=_failure_html(res, problem), summary=summary)

    ctx.progress("tuning: heuristic against tuned, figure by figure")
    cmp = compare_designs(problem, point)
    summary["comparison"] = cmp.to_dict()
    summary["figure_factors"] = cmp.figure_factors
    ctx.progress("tuning: held-out variations")
    held = held_out_check(problem, point)
    summary["held_out"] = held.to_dict()

    front = None
    if res.success:
        ctx.progress("tuning: Pareto front (compensation vs noise)")
        pproblem = replace(problem, weights={"tracking": 0.0, "compensation": 1.0, "noise": 1.0,
                                             "effort": 0.0})
        front = pareto_front(pproblem, "compensation", "noise", tcfg.pareto)
        summary["pareto"] = {"noise_weight": front.weights.tolist(),
                             "compensation": front.x.tolist(), "noise": front.y.tolist(),
                             "wo": front.wo.tolist(), "wc": front.wc.tolist()}

    h, t = cmp.heuristic, cmp.tuned
    fac = cmp.figure_factors
    rows = [["ω_o [rad/s]", fmt(h.wo), fmt(t.wo), ""], ["ω_c [rad/s]", fmt(h.wc), fmt(t.wc), ""],
            ["k = ω_o/ω_c", fmt(h.wo / h.wc), fmt(t.wo / t.wc), ""],
            ["b0", fmt(h.b0), fmt(t.b0), ""],
            ["cost (weighted, normalized)", fmt(res.reference_cost), fmt(point.cost), ""]]
    terms_t = problem.terms(*([v] for v in (point.wo, point.wc, point.b0)))
    for k, v in res.reference_terms.items():
        rows.append([f"term: {k}", fmt(v), fmt(float(terms_t[k][0])), ""])
    cons_t = problem.evaluate_constraints(point.wo, point.wc, point.b0)
    for ch, ct in zip(res.reference_constraints, cons_t):
        lim = f" ({ch.kind} {fmt(ch.limit)})"
        rows.append([f"constraint: {ch.name}{lim}", fmt(ch.value), fmt(ct.value)
                     + ("" if ct.satisfied else "  VIOLATED"), ""])
    for block, label in (("errors_vs_reference", "error vs r"),
                         ("errors_vs_ideal", "error vs fixed ideal loop")):
        for name in ("nominal", "disturbance", "max", "noise"):
            rows.append([f"{label}, {name} [%]", fmt(getattr(h, block)[name]),
                         fmt(getattr(t, block)[name]), _num(fac[block + "_pct"][name])])
    rows += [["|u| max", fmt(h.u_max), fmt(t.u_max), _num(fac["u_max"])],
             ["saturated fraction", fmt(h.saturated_fraction), fmt(t.saturated_fraction), ""],
             ["Ms", _num(h.ms), _num(t.ms), ""],
             ["phase margin [°]", _num(h.phase_margin_deg), _num(t.phase_margin_deg), ""],
             ["stable b/b0", " … ".join(fmt(v) for v in h.b_ratio_stable or ()) or "–",
              " … ".join(fmt(v) for v in t.b_ratio_stable or ()) or "–", ""]]
    g = res.grid
    # the reference design is the paper's heuristic only in the paper's case
    heuristic = "paper heuristic" if case.is_paper else "heuristic (the case's design)"
    scale = case.scenario.error_scale
    status = (f"Solver status {esc(res.solver_status)}" if res.success else
              f"<b>Not converged</b> (solver status {esc(point.status)}): the reported design is "
              "the best feasible point of a run stopped early, better than the heuristic but not "
              "certified optimal")
    body = [
        f"<p>Problem: {esc(problem.description)}. Decision variables log ω_o, log ω_c"
        f"{', log b0' if problem.n_vars == 3 else ''} in the box ω_o ∈ "
        f"[{fmt(problem.box.wo[0])}, {fmt(problem.box.wo[1])}], ω_c ∈ "
        f"[{fmt(problem.box.wc[0])}, {fmt(problem.box.wc[1])}] rad/s. Cost = Σ w_i term_i / "
        f"term_i(heuristic) with weights {esc(problem.weights)}, so the heuristic costs "
        f"{fmt(res.reference_cost)}. The compensation term is measured against one fixed "
        f"yardstick for every design: {esc(cmp.yardstick)}. Constraints include the peak |u| "
        "and the saturated fraction of the simulated runs. IPOPT (casadi nlpsol) with the "
        "simulated cost as a casadi Callback whose Jacobian is a central-difference stencil "
        "simulated as one batch; multi-start from the heuristic, the best grid point and spread "
        "points.</p>",
        f"<p><b>Improvement ratio {fmt(point.improvement_ratio)}</b>: heuristic cost / tuned "
        "cost, a ratio of normalized costs (each weighted term divided by the heuristic's), not "
        "of any one error figure: the last column gives heuristic / tuned figure by figure. "
        f"On held-out variations (other drifts and noise seeds) {fmt(held.improvement_ratio)}. "
        f"{status}; {res.evaluations} designs simulated in {res.batches} batches, "
        f"{res.seconds:.1f} s. Grid check: best of {g.cost.size} grid points costs "
        f"{fmt(g.best_cost)}; the optimizer is "
        f"{'at least as good' if point.cost <= g.best_cost * (1 + 1e-9) else '<b>worse</b>'}. "
        "What limits the optimum: active constraints "
        f"{esc(', '.join(res.active_constraints) or 'none')}; decision variables on the edge of "
        f"the box {esc(', '.join(res.at_bounds) or 'none')}.</p>",
        table(["", heuristic, "tuned", "factor (heuristic / tuned)"], rows),
    ]
    tr = cmp.traces
    e = tr["y_ideal"] - tr["y"][0], tr["y_ideal"] - tr["y"][1]
    src = "adrc_design.studies.tuning.tune(adrc_design.studies.tuning.tuning_problem(case))"
    figs = [
        ReportFigure("landscape", "Cost over the (ω_c, ω_o) grid of the grid check (hatched: a "
                     f"constraint violated), the {heuristic}, the best grid point, the tuned "
                     "design and the path of the chosen IPOPT start.",
                     f"GridResult.plot of {src}", _path_figure(res, problem, point)),
    ]
    if front is not None:
        pareto_fig = front.plot(xlabel=f"compensation error: mean (y_ideal - y)² / {scale:g}²",
                                ylabel="noise: variance of u in the noise windows").figure
        figs.append(ReportFigure("pareto", "Pareto front of compensation error against "
                                 "noise-induced control activity (weight of the noise term "
                                 f"swept, annotated) with the {heuristic}.",
                                 "adrc_design.studies.tuning.pareto_front(problem, 'compensation', "
                                 "'noise', weights)", pareto_fig))
    figs.append(ReportFigure(
        "time", f"Error against the fixed yardstick (y_ideal - y, / {scale:g}, the same ideal loop "
        f"for both) and control of the {heuristic} and the tuned design on the "
        f"{esc(ctx.config.table('scenario').kind)} scenario.",
        "adrc_design.studies.tuning.compare_designs(problem, point)",
        _time_figure(tr["t"], e[0], e[1], tr["u"][0], tr["u"][1],
                     f"error vs fixed ideal loop / {scale:g} [%]", scale, heuristic)))
    return Section(title="Automatic tuning", html="\n".join(body), figures=tuple(figs),
                   summary=summary)
