"""Report section "Time-domain demonstration": the paper's scenario, baselines and robustness.

What it shows, and where each piece comes from:

* the paper's Fig. 3 (reference, :func:`adrc_design.studies.figures.plot_reference`), Fig. 4
  (the actuator's internal loop ``v -> x`` and the closed-loop map ``r -> y`` of the LADRC run,
  :func:`adrc_design.studies.figures.plot_hysteresis_compensation`) and Fig. 5 (errors and
  control effort with the events, :func:`adrc_design.studies.figures.plot_error_and_control`),
  all from the simulation of the case (:attr:`adrc_design.config.Config.case`: the configured
  design, discretized at the default ``h`` if continuous, on its time-domain model and
  ``[scenario]``);
* the paper's reported figures beside ours (:mod:`adrc_design.paper.results`);
* the comparison table: LADRC, the PI baselines (PI by the rule of
  :mod:`adrc_design.baselines`, nominal inverse-hysteresis feedforward + the same PI) and the
  pole-placed PID variants, on the nominal plant and under +20 % hysteresis drift
  (:class:`sim.closed_loop.PlantVariation`), with the error envelopes over time
  (:func:`adrc_design.studies.figures.plot_error_comparison`);
* the robustness study (:func:`adrc_design.studies.robustness.robustness_study`) on the modest grid of
  ``[scenario]`` (every controller keeps its tuning and model).
"""

from __future__ import annotations

import math

from sim.closed_loop import PlantVariation, SimulationDivergedError, simulate, simulate_batch
from sim.controllers import DiscreteLADRC
from sim.metrics import compute_metrics, compute_metrics_batch

from adrc_design.design import TD_BANDWIDTH_RATIO
from adrc_design.paper.results import PAPER_VALUES, paper_comparison
from adrc_design.report._base import ReportFigure, Section
from adrc_design.studies.figures import (
    plot_error_and_control,
    plot_error_comparison,
    plot_hysteresis_compensation,
    plot_reference,
)
from adrc_design.studies.robustness import robustness_study
from adrc_design.studies.simulation import (
    CONTROLLER_NAMES,
    gap_spike_pct,
    make_controller,
)
from adrc_design.report._html import esc, fmt, table

__all__ = ["build", "DRIFT"]

#: the hysteresis drift of the comparison table (+20 %)
DRIFT = 1.2

_FIGS = ("nominal", "disturbance", "max", "noise")


def _simulate_all(names, ctrls, plants, scenario, model, wc, order):
    """Per controller: (BatchResult or None, [Metrics], error message or None)."""
    out = {}
    for name in names:
        res = simulate_batch([ctrls[name]] * len(plants), scenario=scenario, model=model,
                             plants=plants, ideal_wc=wc, ideal_order=order,
                             on_divergence="record")
        if res.diverged.any():
            out[name] = (None, None, str(next(e for e in res.divergence if e is not None)))
            continue
        out[name] = (res, compute_metrics_batch(res, scenario), None)
    return out


def _error_budget(design, scenario, model, simulated=None) -> dict:
    """The LADRC's nominal compensation figure with each disturbance source switched off in turn.

    Returns ``{label: figure or None}`` (None when that run diverged), figures in % of the
    scenario's error scale: as simulated; hysteresis off (``x = v``); linear spring off (the
    stiffness ``wn^2`` made negligible, which also removes the hysteresis force ``wn^2 P``);
    elastic harmonic off; sampled 10 times faster (same continuous design at ``h / 10``).
    ``simulated``: the Metrics of the run as simulated, when the caller already has them.
    """
    wc, order = float(design.wc), int(design.order)
    actuator, hysteresis = model.actuator, model.hysteresis
    runs = {
        "as simulated": (design, scenario, actuator, hysteresis),
        "hysteresis off": (design, scenario, actuator, None),
        "spring (and with it the hysteresis force) off": (
            design, scenario, actuator.replace(wn=1e-6 * actuator.wn), hysteresis),
        "elastic harmonic off": (design, scenario, actuator.replace(elastic_harmonic=False),
                                 hysteresis),
        "sampled 10x faster (h / 10)": (design.replace(h=design.h / 10),
                                        scenario.replace(h=scenario.h / 10), actuator, hysteresis),
    }
    out = {}
    for label, (d, sc, act, hyst) in runs.items():
        if label == "as simulated" and simulated is not None:
            out[label] = simulated.errors_vs_ideal.nominal
            continue
        try:
            res = simulate(DiscreteLADRC.from_design(d), scenario=sc,
                           model=model.replace(actuator=act, hysteresis=hyst), ideal_wc=wc,
                           ideal_order=order)
        except SimulationDivergedError:
            out[label] = None
            continue
        out[label] = compute_metrics(res, sc).errors_vs_ideal.nominal
    return out


def _budget_sentence(budget: dict) -> str:
    """What sets the nominal figure, read from :func:`_error_budget`."""
    base = budget.get("as simulated")
    if base is None or not math.isfinite(base) or base <= 0:
        return ""
    changes = {k: v / base for k, v in budget.items()
               if k != "as simulated" and v is not None and math.isfinite(v)}
    if not changes:
        return ""
    lowest = min(changes, key=changes.get)
    parts = [f"{k}: {fmt(v * base, 3)} % (×{fmt(v, 3)})" for k, v in changes.items()]
    verdict = (f"the largest share comes from what '{lowest}' removes"
               if changes[lowest] < 0.8 else
               "no single source dominates (switching any one off lowers it by less than 20 %)")
    return (f"Error budget of the nominal figure {fmt(base, 3)} %: " + "; ".join(parts)
            + f". So {verdict}.")


def _differences(cmp: dict, scenario, budget: dict) -> str:
    """Which figures differ from the paper's by more than 30 %, and what the numbers say why."""
    steps = [abs(b - a) for (_, a), (_, b) in zip(((0.0, 0.0),) + scenario.input_disturbance,
                                                 scenario.input_disturbance)]
    why = {
        "nominal": (_budget_sentence(budget) or "see the error budget")
                   + " (the paper's measured Preisach weights are not available; ours are a "
                   "smooth Gaussian density)",
        "noise": f"our noise is white (±{scenario.noise_amplitude:g} per {scenario.h:g} s "
                 "sample), most of its power above ω_c",
        "disturbance": (f"the peak after a {max(steps):g}-unit input step is set by ω_o and ω_c "
                        "(the total-disturbance estimate lags the step by ~3/ω_o)")
                       if steps else "the scenario has no input-disturbance step",
        "max": "the gap spike is a ω h of the reference, independent of the controller",
    }
    parts = []
    for k, c in cmp.items():
        r = c["ratio"]
        if not math.isfinite(r):
            parts.append(f"{k}: not measured (its window lies outside the run)")
        elif not (0.77 < r < 1.3):
            parts.append(f"{k} {'smaller' if r < 1 else 'larger'} by a factor "
                         f"{(1 / r if r < 1 else r):.2g} ({why[k]})")
    if not parts:
        return "Every figure is within 30 % of the paper's."
    return "Figures more than 30 % from the paper's: " + "; ".join(parts) + "."


def _findings(comp: dict) -> str:
    """Sentences on the comparison, computed from its numbers."""
    def nom(name, plant="nominal_plant", fig="nominal"):
        return comp[name][plant]["errors_vs_ideal_pct"][fig]

    ok = [n for n in comp if "diverged" not in comp[n]]
    if "ladrc" not in ok:
        return ""
    out = []
    pis = [n for n in ("pi", "inverse-pi") if n in ok]
    if pis:
        worst = min(nom(n) / nom("ladrc") for n in pis)
        out.append(f"LADRC's nominal compensation error is {worst:.3g}× smaller than the best of "
                   f"the PI baselines ({', '.join(pis)}): a PI cannot damp the "
                   "undamped primary resonance, with or without the inverse.")
    lad_drift = nom("ladrc", "drifted_plant") / nom("ladrc")
    out.append(f"Under +{100 * (DRIFT - 1):.0f} % hysteresis drift LADRC's nominal error changes "
               f"by a factor {lad_drift:.3g} (no recalibration).")
    if "inverse-pid" in ok:
        r0 = nom("inverse-pid") / nom("ladrc")
        r1 = nom("inverse-pid", "drifted_plant") / nom("inverse-pid")
        r2 = nom("inverse-pid", "drifted_plant") / nom("ladrc", "drifted_plant")
        out.append(f"The calibrated model-based controller (inverse-pid) is "
                   f"{'better' if r0 < 1 else 'worse'} than LADRC on the nominal plant "
                   f"({r0:.3g}× LADRC's error) and degrades by {r1:.3g}× under the drift "
                   f"(then {r2:.3g}× LADRC's error): what it gains comes from the model being "
                   "right, and shrinks as the model drifts away.")
    if "pid" in ok:
        rd = nom("pid", fig="disturbance") / nom("ladrc", fig="disturbance")
        if rd < 1:
            out.append(f"The pole-placed PID, which knows b and ω_n, rejects the input steps "
                       f"better than the paper-tuned LADRC ({rd:.3g}× its disturbance figure).")
    return " ".join(out)


def _feedforward_runs(design, scenario, model, plain=None) -> dict:
    """The LADRC with each reference-feedforward source the scenario allows: ``{source: Metrics
    or error message}``. ``exact`` needs analytic derivatives (a DifferentiableReference);
    ``preview`` differentiates the known trajectory; ``td`` is causal (bandwidth
    ``TD_BANDWIDTH_RATIO`` wo). ``plain``: the Metrics without feedforward, when the caller
    already has them."""
    sources = ["none", "preview", "td"]
    if callable(getattr(scenario.reference, "derivatives", None)):
        sources.insert(1, "exact")
    out = {}
    for src in sources:
        if src == "none" and plain is not None:
            out[src] = plain
            continue
        kw = {"td_bandwidth": TD_BANDWIDTH_RATIO * float(design.wo)} if src == "td" else {}
        try:
            ctrl = DiscreteLADRC.from_design(design, None if src == "none" else src, **kw)
            res = simulate(ctrl, scenario=scenario, model=model, ideal_wc=float(design.wc),
                           ideal_order=int(design.order))
            out[src] = compute_metrics(res, scenario)
        except (SimulationDivergedError, ValueError) as exc:
            out[src] = str(exc)
    return out


def _paper_comparison(summary, metrics, spike, scenario, awh, budget) -> list:
    """The paper's figures beside ours (the paper scenario only): HTML parts."""
    cmp = paper_comparison(metrics, spike)
    summary["paper_comparison"] = cmp
    rows = []
    labels = {"nominal": "nominal (undisturbed tracking)", "disturbance": "disturbance (10 µs "
              "after each step)", "max": "max (one sample at the reference gaps)",
              "noise": "noise windows"}
    for k in _FIGS:
        c = cmp[k]
        rows.append([labels[k], fmt(c["paper"], 3), fmt(c["ours"], 4), fmt(c["ratio"], 3),
                     c["source"]])
    rows.append(["max |u| (controller output)", f"< {PAPER_VALUES['u_max_bound']:g} (< 1 "
                 "except at discontinuities)", fmt(metrics.u_max, 4), "—", "u_max"])
    return [
        "<h3>The paper's figures and ours (LADRC, paper scenario)</h3>",
        table([f"figure, error / {scenario.error_scale:g} [%]", "paper", "ours", "ours / paper",
               "our figure"], rows),
        "<p>The paper's nominal, disturbance and noise figures are of the size of the "
        "compensation error (y_ideal − y); the error against r is dominated by the designed "
        f"tracking lag 2ω/ω_c of the ideal loop at {scenario.reference.frequency / 1e3:g} kHz "
        f"({fmt(metrics.errors_vs_reference.nominal, 3)} % "
        "here), which no feedback of this bandwidth removes. The paper's max is the one-sample "
        "spike of r − y at the reference gaps, largest where r moves at its peak slope "
        f"(a ω h = {fmt(awh, 3)} %). "
        + esc(_differences(cmp, scenario, budget)) + "</p>",
    ]


def build(ctx) -> Section:
    """Build the time-domain section (see the module docstring)."""
    notes = []
    case = ctx.case
    d, scenario, model = case.design, case.scenario, case.model
    if ctx.design.h is None:
        notes.append(f"The configured design is continuous; the simulation runs its discrete "
                     f"(current-estimator) implementation at h = {d.h:g} s.")
    plant_cfg = ctx.config.plant
    actuator, hysteresis = model.actuator, model.hysteresis
    if plant_cfg.kind == "piezo" and plant_cfg.params.get("hysteresis_slope", 0.0) != 0.0:
        notes.append("[plant] hysteresis_slope only shapes the linearization; the "
                     "simulation uses the Preisach operator itself.")
    notes += list(case.notes)
    if not case.notes and hysteresis is None:
        notes.append("The configured actuator has no hysteresis: x = v in the simulation.")
    scfg = ctx.config.table("scenario")
    on_paper_scenario = scfg.kind == "paper"
    wc, order = float(d.wc), int(d.order)

    names = CONTROLLER_NAMES if order == 2 else ("ladrc",)
    if hysteresis is None:  # nothing for an inverse to invert
        names = tuple(n for n in names if not n.startswith("inverse-"))
    baselines = None
    if order == 2:
        ctx.progress("time domain: tuning the baselines on the piezo small-signal model")
        try:
            baselines = case.build_baselines()
            ctx.cache["timedomain.baselines"] = baselines
        except ValueError as exc:
            # a design the baseline rules cannot follow (e.g. too slow a sample time) is a
            # finding about the baselines, not a reason to lose the report
            names = ("ladrc",)
            notes.append(f"The baselines could not be built for this design ({exc}); only the "
                         "LADRC is simulated.")
    else:
        notes.append("The baselines are built for the second-order actuator; with a design of "
                     f"order {order} only the LADRC is simulated.")
    ctrls = {n: make_controller(n, d, baselines) for n in names}
    plants = [PlantVariation(), PlantVariation(hysteresis_scale=DRIFT)]
    ctx.progress(f"time domain: {len(names)} controllers, nominal and +20 % drifted plant")
    runs = _simulate_all(names, ctrls, plants, scenario, model, wc, order)
    ctx.cache["timedomain.runs"] = runs

    figs = []
    if on_paper_scenario:
        figs.append(ReportFigure(
            "fig3-reference", f"Paper Fig. 3: the test reference (amplitude {scenario.amplitude:g}, "
            f"{scenario.reference.frequency / 1e3:g} kHz; A: ramp-up from rest, B: decaying "
            "oscillation tracing nested minor loops, C: sin⁴ excursion, then quiescent). Dotted: "
            "segment boundaries, where the paper's reference has one-sample gaps.",
            "adrc_design.studies.figures.plot_reference(case.scenario)",
            plot_reference(scenario)))
    summary = {"scenario": scfg.to_dict(), "design": {"wo": float(d.wo), "wc": wc,
                                                      "b0": float(d.b0), "h": float(d.h)},
               "actuator": {k: getattr(actuator, k) for k in (
                   "b", "wn", "harmonic_zero", "harmonic_zero_damping", "harmonic_pole",
                   "harmonic_pole_damping", "u_max", "elastic_harmonic")},
               "baselines": {} if baselines is None else baselines.to_dict(), "notes": notes}
    body = [f"<p>{esc(n)}</p>" for n in notes]
    steps = ", ".join(f"{t * 1e6:g}" for t, _ in scenario.input_disturbance)
    # the one-sample gap error where r moves at its peak slope, in % of error_scale
    rate = getattr(scenario.reference, "peak_rate", None)
    if rate is None and hasattr(scenario.reference, "frequency"):
        rate = scenario.amplitude * 2 * math.pi * scenario.reference.frequency
    awh = 100 * rate * scenario.h / scenario.error_scale if rate is not None else math.nan
    harm = "elastic harmonic in series, " if actuator.elastic_harmonic else ""
    hyst = "Preisach " if hysteresis is not None else "hysteresis-free "
    body.append(
        f"<p>Simulation: the quasilinear {hyst}piezo actuator (paper eq. 2, {harm}amplifier "
        f"saturation ±{actuator.u_max:g}) under the discrete LADRC "
        f"(ω_o = {esc(fmt(float(d.wo), 5))}, ω_c = {esc(fmt(wc, 5))} rad/s, "
        f"b0 = {esc(fmt(float(d.b0), 5))}, h = {esc(fmt(float(d.h), 3))} s)"
        f"{' and the baselines' if baselines is not None else ''}, on "
        f"the {esc(scfg.kind)} scenario of {scenario.duration * 1e6:g} µs ({scenario.n_steps} "
        f"samples; input disturbance steps at {steps or 'none'} µs, "
        f"noise ±{scenario.noise_amplitude:g} in the shaded windows, seed "
        f"{scenario.seed}). Errors are in % of {scenario.error_scale:g} (the reference amplitude), "
        f"against the ideal loop ω_c²/(s+ω_c)² r (the compensation error) and against r.</p>")

    lad_res, lad_m, lad_err = runs["ladrc"]
    if lad_res is None:
        body.append(f"<p class='bad'>The LADRC run diverged: {esc(lad_err)}</p>")
        return Section(title="Time-domain demonstration", html="\n".join(body),
                       figures=tuple(figs), summary={**summary, "ladrc_diverged": lad_err},
                       alerts=(f"the LADRC simulation diverged: {lad_err}",))
    alerts = []
    sat = lad_m[0].saturated_fraction
    if sat > 0.01:
        alerts.append(f"the amplifier saturates {fmt(100 * sat, 3)} % of the time in the LADRC run "
                      f"(|u| up to {fmt(lad_m[0].u_max, 3)} against the limit "
                      f"±{actuator.u_max:g}): the error figures measure saturation, not the design")
    lad = lad_res.trajectory(0)
    ctx.progress("time domain: error budget (each disturbance source off in turn)")
    # the nominal-plant row of the comparison batch is the plain LADRC run (batch rows equal
    # one-by-one runs): reuse it instead of simulating it twice more
    budget = _error_budget(d, scenario, model, simulated=lad_m[0])
    summary["error_budget_nominal_pct"] = budget
    spike = gap_spike_pct(lad, scenario)
    summary["ladrc"] = {**lad_m[0].to_dict(), "reference_gap_spike_pct": spike}
    if on_paper_scenario:
        body += _paper_comparison(summary, lad_m[0], spike, scenario, awh, budget)
    ctx.progress("time domain: the LADRC with reference feedforward")
    ff = _feedforward_runs(d, scenario, model, plain=lad_m[0])
    summary["feedforward"] = {k: (v.to_dict() if not isinstance(v, str) else {"failed": v})
                              for k, v in ff.items()}
    ff_rows = []
    for src, m in ff.items():
        if isinstance(m, str):
            ff_rows.append([src, ("html", f"<span class='bad'>{esc(m)}</span>")] + [""] * 5)
            continue
        ff_rows.append([src] + [fmt(getattr(m.errors_vs_reference, k), 3) for k in _FIGS]
                       + [fmt(m.errors_vs_ideal.nominal, 3), fmt(m.u_max, 3)])
    best = min((m.errors_vs_reference.nominal, k) for k, m in ff.items()
               if not isinstance(m, str) and k != "none") if len(ff) > 1 else None
    plain = ff.get("none")
    ff_sentence = ""
    if best is not None and not isinstance(plain, str):
        ff_sentence = (f"Against r, the nominal error is {fmt(plain.errors_vs_reference.nominal, 3)} % "
                       f"without feedforward (the designed lag of the ideal loop) and "
                       f"{fmt(best[0], 3)} % with {best[1]} feedforward "
                       f"({fmt(plain.errors_vs_reference.nominal / best[0], 3)}× smaller).")
    body += [
        "<h3>Tracking the reference itself: feedforward</h3>",
        "<p>The same LADRC with the reference feedforward u0 = Σ k_i (r^(i−1) − z_i) + r^(n): "
        "exact (the reference's analytic derivatives), preview (differences of the known "
        "trajectory), td (a causal tracking differentiator at 3 ω_o). Feedforward leaves the "
        "loop L and every margin unchanged. " + esc(ff_sentence) + "</p>",
        table(["feedforward"] + [f"{k} vs r [%]" for k in _FIGS]
              + ["nominal vs ideal loop [%]", "max |u|"], ff_rows),
    ]
    body += [
        "<p>Error budget: the LADRC's nominal compensation figure with each disturbance source "
        "switched off in turn (same design, scenario and noise):</p>",
        table(["run", f"nominal, % of {scenario.error_scale:g}", "÷ as simulated"],
              [[k, "diverged" if v is None else fmt(v, 3),
                "—" if v is None or not budget["as simulated"] else
                fmt(v / budget["as simulated"], 3)] for k, v in budget.items()]),
    ]
    if not on_paper_scenario:
        figs.append(ReportFigure(
            "response", f"The {scfg.kind} reference r and the LADRC's output y (top), its "
            "control u before and after the amplifier limit (bottom).",
            "sim.closed_loop.SimulationResult.plot()", lad.plot()))
    if hysteresis is not None:
        figs.append(ReportFigure(
            "fig4-hysteresis", "Paper Fig. 4: (a) the hysteresis inside the actuator, position x "
            "against the internal elongation v along the LADRC run; (b) the closed-loop map from r "
            "to y, nearly linear (what remains is the designed phase lag of the ideal loop).",
            "adrc_design.studies.figures.plot_hysteresis_compensation("
            "simulate(DiscreteLADRC.from_design(design)))",
            plot_hysteresis_compensation(lad)))
    levels = sorted({abs(v) for _, v in scenario.input_disturbance if v})
    figs.append(ReportFigure(
        "fig5-error-control", ("Paper Fig. 5: " if on_paper_scenario else "")
        + "compensation error (against the ideal loop), tracking error (against r) and control "
        "effort of the LADRC; red dashed: input disturbance steps"
        + (f" ±{', '.join(f'{v:g}' for v in levels)}" if levels else "")
        + "; shaded: reference (blue) and feedback (orange) noise windows; dotted: reference "
        "boundaries.",
        "adrc_design.studies.figures.plot_error_and_control(result, scenario, wc, order=n)",
        plot_error_and_control(lad, scenario, wc, order=order)))

    # -------------------------------------------------------------- comparison
    comp_rows, comp = [], {}
    traj = {}
    for name in names:
        res, ms, err = runs[name]
        if res is None:
            comp_rows.append([name, ("html", f"<span class='bad'>diverged</span>")] + [""] * 8)
            comp[name] = {"diverged": err}
            continue
        m0, m1 = ms
        traj[name] = res.trajectory(0)
        comp[name] = {"nominal_plant": m0.to_dict(), "drifted_plant": m1.to_dict(),
                      "drift": DRIFT}
        comp_rows.append([name] + [fmt(getattr(m0.errors_vs_ideal, k), 3) for k in _FIGS]
                         + [fmt(m1.errors_vs_ideal.nominal, 3),
                            fmt(m1.errors_vs_ideal.nominal / m0.errors_vs_ideal.nominal, 3),
                            fmt(m0.u_max, 3), fmt(m0.u_rms, 3),
                            fmt(100 * m0.saturated_fraction, 2)])
    summary["comparison"] = comp
    ctx.cache["timedomain.comparison"] = comp
    findings = _findings(comp)
    summary["findings"] = findings
    body.append("<h3>LADRC against the baselines</h3>")
    if baselines is not None:
        pi, pid = baselines.pi, baselines.pid
        body.append(
            "<p>Baselines (every one sees the same noise, saturation and disturbances): "
            "<b>pi</b> and <b>inverse-pi</b> are the two PI baselines: PI feedback with no hysteresis "
            "model, tuned on the piezo small-signal model by the rule of adrc_design.baselines "
            "(largest bandwidth with phase margin ≥ 45°, else the most damped stable PI), and "
            "the model-based paradigm the paper argues against, inverse-hysteresis feedforward "
            "from the "
            "NOMINAL Preisach model plus the same PI. " + esc(pi.describe()) + " A stronger linear "
            f"baseline, <b>pid</b>: a 2-DOF PID placed at (s + ω_c)³ on b/(s² + ω_n²) with a "
            f"1/(10 ω_c) derivative filter and the prefilter ω_c²/(s + ω_c)² (phase margin "
            f"{fmt(pid.phase_margin_deg, 3)}°, Ms = {fmt(pid.ms, 3)} on the piezo model), and "
            "<b>inverse-pid</b>, the same with the nominal inverse feedforward.</p>")
    body += [
        table(["controller", "nominal", "disturbance", "max", "noise",
               f"nominal at {DRIFT:g}× density", "drift ratio", "max |u|", "rms u",
               "saturated [%]"], comp_rows),
        f"<p>Errors against the ideal loop, % of {scenario.error_scale:g}; 'drift ratio' is the "
        "nominal figure under "
        f"+{100 * (DRIFT - 1):.0f} % hysteresis drift over the nominal one (the controllers keep "
        "their tuning, the feedforward its nominal model).</p>",
        f"<p><b>Findings.</b> {esc(findings)}</p>",
    ]
    if traj:
        figs.append(ReportFigure(
            "comparison-errors", "Compensation error of each controller over time (peak per "
            "0.5 µs, log scale), nominal plant, same noise.",
            "adrc_design.studies.figures.plot_error_comparison({name: simulate(controller)}, "
            "scenario, wc, order=n)",
            plot_error_comparison(traj, scenario, wc, order=order)))

    # -------------------------------------------------------------- robustness
    if scfg.robustness and hysteresis is None:
        body.append("<p>Robustness study skipped: the actuator has no hysteresis to drift.</p>")
    elif scfg.robustness:
        ctx.progress("time domain: robustness study")
        alive = tuple(n for n in names if comp[n].get("diverged") is None)
        study = robustness_study(case, controllers=alive, sweeps=scfg.sweeps(),
                                 progress=ctx.progress)
        ctx.cache["timedomain.robustness"] = study
        summary["robustness"] = study.to_dict()
        header, rows = study.table("nominal")
        hd, rd = study.table("disturbance")
        body += [
            "<h3>Robustness: hysteresis drift and b mismatch</h3>",
            "<p>Each controller keeps its tuning (LADRC: b0, ω_o, ω_c; PI/PID: gains; inverse "
            "feedforward: the nominal Preisach model, b and ω_n) while the plant's Preisach "
            "density is scaled, its loop shifted along the input, or its gain b changed.</p>",
            f"<p>Nominal-window compensation error [% of {scenario.error_scale:g}]:</p>",
            table(header, rows),
            f"<p>Disturbance-window compensation error [% of {scenario.error_scale:g}]:</p>",
            table(hd, rd),
        ]
        figs.append(ReportFigure(
            "robustness", "Each error figure against each drift parameter for every controller "
            "(log scale; dotted: the nominal plant).",
            "adrc_design.studies.robustness.robustness_study(case, sweeps=[scenario] grid).plot()",
            study.plot()))
    summary["alerts"] = alerts
    return Section(title="Time-domain demonstration", html="\n".join(body),
                   figures=tuple(figs), summary=summary, alerts=tuple(alerts))
