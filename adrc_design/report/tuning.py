"""Report section "Automatic tuning" (``adrc-design report --tune``).

Runs :func:`adrc_design.tuning.tune` on the problem of the configuration's ``[tune]`` table
(the paper scenario simulated on the Preisach actuator, constraints from :mod:`analysis` on
the report's plant), re-checks the answer on held-out plant variations, sweeps the Pareto
front of compensation error against noise-induced control activity, and compares the paper
heuristic with the tuned design in the paper's error figures.
"""

from __future__ import annotations


from dataclasses import replace

from sim.closed_loop import simulate_batch
from sim.controllers import DiscreteLADRC
from sim.metrics import compute_metrics_batch

from adrc_design.paper.tuning import held_out_check
from adrc_design.report._base import ReportFigure, Section
from adrc_design.tuning import pareto_front, tune
from adrc_design.report._html import esc, fmt, table

__all__ = ["build"]


def _path_figure(result, problem):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.2, 4.8), layout="constrained")
    ax = fig.subplots()
    path = problem.designs(result.path)[:2] if result.path.size else None
    result.grid.plot(ax=ax, reference=problem.reference[:2], tuned=(result.wo, result.wc),
                     path=path)
    ax.set_title("cost landscape (grid check) and the IPOPT path")
    return fig


def _time_figure(t, e_h, e_t, u_h, u_t):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 5.2), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    us = t * 1e6
    ax1.plot(us, 100 * e_h / 0.7, lw=0.6, label="paper heuristic")
    ax1.plot(us, 100 * e_t / 0.7, lw=0.6, label="tuned")
    ax1.set_ylabel("compensation error / 0.7 [%]")
    ax1.legend(loc="upper right", fontsize="small")
    ax2.plot(us, u_h, lw=0.5, label="paper heuristic")
    ax2.plot(us, u_t, lw=0.5, label="tuned")
    ax2.set_ylabel("u [control units]")
    ax2.set_xlabel("t [µs]")
    ax2.set_ylim(-4.5, 4.5)
    return fig


def build(ctx) -> Section:
    """Build the tuning section (see the module docstring)."""
    tcfg = ctx.config.table("tune")
    problem = tcfg.problem(ctx.design, plant=ctx.plant)
    ctx.progress(f"tuning: {problem.description}")
    res = tune(problem, n_spread=tcfg.starts, grid=tcfg.grid or 9, seed=tcfg.seed,
               max_iter=tcfg.max_iter, progress=ctx.progress)
    ctx.cache["tuning.result"] = res
    summary = {"problem": problem.description, "weights": problem.weights,
               "result": res.to_dict()}
    if not res.success:
        body = (f"<p class='bad'>Tuning failed: solver status {esc(res.solver_status)}. "
                "No tuned design is reported.</p>")
        return Section(title="Automatic tuning", html=body, summary=summary)

    ctx.progress("tuning: held-out variations")
    held = held_out_check(problem, res)
    summary["held_out"] = held.to_dict()

    ctx.progress("tuning: Pareto front (compensation vs noise)")
    pproblem = replace(problem, weights={"tracking": 0.0, "compensation": 1.0, "noise": 1.0,
                                         "effort": 0.0})
    front = pareto_front(pproblem, "compensation", "noise", tcfg.pareto)
    summary["pareto"] = {"noise_weight": front.weights.tolist(),
                         "compensation": front.x.tolist(), "noise": front.y.tolist(),
                         "wo": front.wo.tolist(), "wc": front.wc.tolist()}

    # the paper's error figures, heuristic vs tuned, on the nominal scenario
    scen = problem.terms.scenario
    d_h = ctx.design
    d_t = d_h.replace(wo=res.wo, wc=res.wc, b0=res.b0)
    batch = simulate_batch([DiscreteLADRC.from_design(d_h), DiscreteLADRC.from_design(d_t)],
                           scenario=scen, actuator=problem.terms.actuator,
                           hysteresis=problem.terms.hysteresis,
                           ideal_wc=[d_h.wc, d_t.wc], ideal_order=d_h.order)
    met = compute_metrics_batch(batch, scen)
    summary["metrics"] = {"heuristic": met[0].to_dict(), "tuned": met[1].to_dict()}

    rows = [["ω_o [rad/s]", fmt(d_h.wo), fmt(d_t.wo)], ["ω_c [rad/s]", fmt(d_h.wc), fmt(d_t.wc)],
            ["k = ω_o/ω_c", fmt(d_h.wo / d_h.wc), fmt(d_t.wo / d_t.wc)],
            ["b0", fmt(d_h.b0), fmt(d_t.b0)],
            ["cost (weighted, normalized)", fmt(res.reference_cost), fmt(res.cost)]]
    for k in res.terms:
        rows.append([f"term: {k}", fmt(res.reference_terms[k]), fmt(res.terms[k])])
    for ch, ct in zip(res.reference_constraints, res.constraints):
        lim = f" ({ch.kind} {fmt(ch.limit)})"
        rows.append([f"constraint: {ch.name}{lim}", fmt(ch.value), fmt(ct.value)
                     + ("" if ct.satisfied else "  VIOLATED")])
    for name in ("nominal", "disturbance", "max", "noise"):
        rows.append([f"error vs ideal, {name} [%]",
                     fmt(getattr(met[0].errors_vs_ideal, name)),
                     fmt(getattr(met[1].errors_vs_ideal, name))])
    for name in ("nominal", "max"):
        rows.append([f"error vs reference, {name} [%]",
                     fmt(getattr(met[0].errors_vs_reference, name)),
                     fmt(getattr(met[1].errors_vs_reference, name))])
    rows += [["|u| max", fmt(met[0].u_max), fmt(met[1].u_max)],
             ["u RMS", fmt(met[0].u_rms), fmt(met[1].u_rms)]]
    g = res.grid
    body = [
        f"<p>Problem: {esc(problem.description)}. Decision variables log ω_o, log ω_c"
        f"{', log b0' if problem.n_vars == 3 else ''} in the box ω_o ∈ "
        f"[{fmt(problem.box.wo[0])}, {fmt(problem.box.wo[1])}], ω_c ∈ "
        f"[{fmt(problem.box.wc[0])}, {fmt(problem.box.wc[1])}] rad/s. Cost = Σ w_i term_i / "
        f"term_i(heuristic) with weights {esc(problem.weights)}, so the heuristic costs "
        f"{fmt(res.reference_cost)}. IPOPT (casadi nlpsol) with the simulated cost as a "
        "casadi Callback whose Jacobian is a central-difference stencil simulated as one "
        "batch; multi-start from the heuristic, the best grid point and spread points.</p>",
        f"<p><b>Improvement ratio {fmt(res.improvement_ratio)}</b> (heuristic cost / tuned "
        f"cost); on held-out variations (other drifts and noise seeds) "
        f"{fmt(held.improvement_ratio)}. Solver status {esc(res.solver_status)}; "
        f"{res.evaluations} designs simulated in {res.batches} batches, {res.seconds:.1f} s. "
        f"Grid check: best of {g.cost.size} grid points costs {fmt(g.best_cost)}; the optimizer "
        f"is {'at least as good' if res.beats_grid else '<b>worse</b>'}. What limits the optimum: "
        f"active constraints {esc(', '.join(res.active_constraints) or 'none')}; decision "
        f"variables on the edge of the box {esc(', '.join(res.at_bounds) or 'none')}.</p>",
        table(["", "paper heuristic", "tuned"], rows),
    ]
    e = batch.y_ideal[0] - batch.y[0], batch.y_ideal[1] - batch.y[1]
    src = "adrc_design.tuning.tune(adrc_design.paper.tuning.paper_problem(...))"
    pareto_fig = front.plot(xlabel="compensation error: mean (y_ideal - y)² / 0.7²",
                            ylabel="noise: variance of u in the noise windows").figure
    figs = (
        ReportFigure("landscape", "Cost over the (ω_c, ω_o) grid of the grid check (hatched: a "
                     "constraint violated), the paper heuristic, the best grid point, the tuned "
                     "design and the path of the chosen IPOPT start.",
                     f"GridResult.plot of {src}", _path_figure(res, problem)),
        ReportFigure("pareto", "Pareto front of compensation error against noise-induced "
                     "control activity (weight of the noise term swept, annotated) with the "
                     "paper heuristic.", "adrc_design.tuning.pareto_front(problem, "
                     "'compensation', 'noise', weights)", pareto_fig),
        ReportFigure("time", "Compensation error (y_ideal - y, / 0.7) and control of the paper "
                     "heuristic and the tuned design on the paper scenario.",
                     "sim.closed_loop.simulate_batch([heuristic, tuned], ideal_wc=...)",
                     _time_figure(batch.t, e[0], e[1], batch.u[0], batch.u[1])),
    )
    return Section(title="Automatic tuning", html="\n".join(body), figures=figs, summary=summary)
