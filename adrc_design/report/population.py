"""Report section "Population": every design on a population of differing stages (optional).

Built only on request (it simulates ``n`` stages times the designs): the ``[population]`` table
of the configuration (:mod:`adrc_design.config.population`) run in this process by
:func:`adrc_design.studies.population.run_population`. It shows the distributions, the yield of
each design against ``[population.spec]`` with its 95 % interval, the percentiles of the error
figures, their empirical CDFs (:meth:`PopulationResult.plot_ecdf`), the case design's figure
against each varied parameter and the parameters of the worst stages.
"""

from __future__ import annotations

from sim.scenario import format_time

from adrc_design.report._base import ReportFigure, Section
from adrc_design.report._html import esc, fmt, table
from adrc_design.studies.population import (
    PARAMETERS,
    inapplicable_parameters,
    population_case,
    run_population,
)
from adrc_design.studies.population.spec import LIMIT_KEYS

__all__ = ["build"]

_ERR = ("nominal_vs_ideal_pct", "disturbance_vs_ideal_pct", "max_vs_ideal_pct",
        "noise_vs_ideal_pct")


def build(ctx) -> Section:
    """Build the population section (see the module docstring).

    Parameters
    ----------
    ctx : ReportContext
        The report's context (its configuration's ``[population]`` table).

    Returns
    -------
    Section
    """
    pc = ctx.config.table("population")
    spec = ctx.case.population
    ctx.progress(f"population: {spec.n} stages x {len(spec.designs)} designs")
    case = population_case(ctx.case, tuned=pc.tuned)
    run = run_population(case, chunk=pc.chunk, progress=lambda m: ctx.progress(f"population: {m}"))
    res = run.result
    stats, yields = res.statistics(), res.yield_()
    n = str(case.order).translate(str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹"))
    skip = inapplicable_parameters(case.model)
    shown = [k for k in PARAMETERS if k not in skip]  # what the case's model has
    inverse = [d for d in res.designs if d.startswith("inverse-")]
    keeps = (f" ({', '.join(inverse)}: the inverse feedforward keeps the nominal hysteresis "
             "model and plant)") if inverse else ""
    body = [
        (f"<p>{spec.n} stages drawn with seed {spec.seed} (stage i from "
        "numpy.random.SeedSequence(seed).spawn(n)[i]) on the case's "
        f"{esc(type(case.model).__name__)}; every design keeps its tuning and model{keeps} and "
        "runs on every stage with the stage's noise; scenario "
        f"{format_time(case.scenario.duration)} ({case.scenario.n_steps} samples); "
        f"{run.seconds:.1f} s {esc(run.engine)}. Errors in % of "
        f"{case.scenario.error_scale:g} against the ideal loop "
        f"ω_c{n}/(s+ω_c){n} r; a diverged stage counts as infinite.</p>"),
        table(["parameter", "distribution (truncated by resampling)"],
              [[PARAMETERS[k].label, d.describe()] for k, d in spec.parameters.items()
               if k in shown]),
    ]
    if run.failed:  # the statistics below lack these stages: say so first
        missing = sum(b - a for a, b, _ in run.failed)
        body.insert(0, f"<p><b>Incomplete:</b> {len(run.failed)} chunk(s) of stages failed "
                       f"twice ({missing} of {spec.n} stages missing from every figure below; "
                       f"first: stages {run.failed[0][0]}-{run.failed[0][1] - 1}, "
                       f"{esc(run.failed[0][2])}).</p>")
    limits = "; ".join(f"{LIMIT_KEYS[k]} ≤ {v:g}"
                       for k, v in spec.limits.items()) or "none (the yield counts stages that "\
        "did not diverge)"
    rows = []
    for d in res.designs:
        y = yields[d]
        rows.append([d, fmt(100 * y["yield"], 4), f"{y['passed']}/{y['stages']}",
                     f"{fmt(100 * y['ci95'][0], 3)}–{fmt(100 * y['ci95'][1], 3)}",
                     str(stats[d]["diverged"])])
    body += [f"<h3>Yield</h3><p>Specification: {esc(limits)}.</p>",
             table(["design", "yield [%]", "passed", "95 % interval [%]", "diverged"], rows)]
    srows = []
    for d in res.designs:
        for f in _ERR:
            s = stats[d][f]
            srows.append([d, f] + [fmt(s[k], 4) for k in ("p50", "p95", "p99", "max")])
    body += ["<h3>Percentiles</h3>", table(["design", "figure", "p50", "p95", "p99", "max"], srows)]
    wrows = []
    for d in res.designs:
        for w in res.worst(d, "nominal_vs_ideal_pct", 3):
            wrows.append([d, str(w["stage"])] + [fmt(w[p], 4) for p in shown]
                         + ["diverged" if w["diverged"] else fmt(w["nominal_vs_ideal_pct"], 4)])
    body += ["<h3>The worst stages (nominal compensation error)</h3>",
             table(["design", "stage", *shown, "nominal [%]"], wrows)]
    first = res.designs[0]
    figs = (
        ReportFigure("ecdf", "Empirical CDF over the stages of each error figure (against the "
                     "ideal loop), one line per design; dotted: the specification.",
                     "PopulationResult.plot_ecdf()", res.plot_ecdf()),
        ReportFigure("parameters", f"{first}: nominal compensation error of each stage against "
                     "each varied parameter (red x: diverged).",
                     f"PopulationResult.plot_parameters({first!r})", res.plot_parameters(first)),
    )
    summary = {**res.summary(), "seconds": run.seconds,
               "failed": [list(f) for f in run.failed]}
    return Section(title="Population", html="\n".join(body), figures=figs, summary=summary)
