"""Report section "Time-domain demonstration": the case's scenario, baselines and robustness.

Everything is simulated on the case's own time-domain model (:attr:`adrc_design.case.Case.model`:
the quasilinear piezo, or an LTI plant with its input hysteresis, delay and limits) under its
design (discretized at the default ``h`` if continuous) and its ``[scenario]``; every sentence
is computed from that case's numbers, and the paper is named only for the paper's case
(:attr:`adrc_design.case.Case.is_paper`). What it shows, and where each piece comes from:

* the reference (:func:`adrc_design.studies.figures.plot_reference`, the paper's Fig. 3 for its
  case) or the run itself, the hysteresis loop of the model when it has one and the closed-loop
  map ``r -> y`` (:func:`adrc_design.studies.figures.plot_hysteresis_compensation`), errors and
  control effort with the events (:func:`adrc_design.studies.figures.plot_error_and_control`);
* for the paper's case, the paper's reported figures beside ours
  (:mod:`adrc_design.paper.results`);
* an error budget: the LADRC's nominal figure with each error source the case has switched off
  in turn (the model's hysteresis, delay, amplifier limits; the piezo's spring and elastic
  harmonic; the scenario's disturbances and noise), and sampled ten times faster;
* the comparison table: LADRC and the baselines the case's rule builds
  (:meth:`adrc_design.case.Case.build_baselines`; the absent ones are named with the reason),
  on the nominal plant and a drifted one (+20 % hysteresis where the model has hysteresis,
  else +30 % gain), with the error envelopes over time
  (:func:`adrc_design.studies.figures.plot_error_comparison`);
* the robustness study (:func:`adrc_design.studies.robustness.robustness_study`) on the grid of
  ``[scenario]`` restricted to what the model has (:func:`report_sweeps`).

A case without a time-domain model (measured data without ``[plant.simulation]``) gets one
sentence naming what to add, and nothing simulated.
"""

from __future__ import annotations

import math

import numpy as np

from sim.closed_loop import PlantVariation, SimulationDivergedError, simulate, simulate_batch
from sim.controllers import DiscreteLADRC
from sim.metrics import compute_metrics, compute_metrics_batch
from sim.references import StepsReference
from sim.scenario import format_time

from adrc_design.design import TD_BANDWIDTH_RATIO
from adrc_design.paper.results import PAPER_VALUES, paper_comparison
from adrc_design.report._base import ReportFigure, Section
from adrc_design.report._html import esc, fmt, table
from adrc_design.studies.figures import (
    lag_verdict,
    plot_error_and_control,
    plot_error_comparison,
    plot_hysteresis_compensation,
    plot_reference,
)
from adrc_design.studies.robustness import SWEEP_LABELS, robustness_study
from adrc_design.studies.simulation import (
    gap_spike_pct,
    hysteresis_input,
    make_controller,
    model_traits,
)

__all__ = ["build", "DRIFT", "B_DRIFT", "BUDGET_THRESHOLD", "report_sweeps"]

#: the hysteresis drift of the comparison table (+20 %)
DRIFT = 1.2
#: the gain drift of the comparison table for a model without hysteresis (+30 %)
B_DRIFT = 1.3
#: an error source whose removal changes the nominal figure by less than this fraction is
#: named in a sentence instead of a row of the error budget
BUDGET_THRESHOLD = 0.01
#: the delay grid around a model's delay d (samples), and the limit scales, when [scenario]
#: lists none
DELAY_STEPS = (-1, 1)
LIMIT_SCALES = (0.8, 1.2)

_FIGS = ("nominal", "disturbance", "max", "noise")
_TITLE = "Time-domain demonstration"


def _steps(events) -> list:
    """``[(time, change)]`` of a piecewise-constant disturbance's events (level from 0)."""
    out, prev = [], 0.0
    for t, level in events:
        out.append((t, level - prev))
        prev = level
    return out


def _events_text(events, what: str) -> str:
    """"input disturbance: +0.5 at 20 µs, −0.5 at 40 µs" from the events (levels held)."""
    if not events:
        return ""
    return (f"{what} steps " + ", ".join(f"{d:+g} at {format_time(t)}"
                                         for t, d in _steps(events) if d != 0))


def _simulate_all(names, ctrls, plants, scenario, model, wc, order):
    """Per controller: ``(BatchResult or None, (nominal Metrics, drifted Metrics or None) or
    None, the nominal run's divergence text or None, the drifted run's or None)``.

    The rows are the nominal plant and the drifted one; a drifted run that diverges leaves the
    nominal figures standing (its own column says when and why it diverged)."""
    out = {}
    for name in names:
        res = simulate_batch([ctrls[name]] * len(plants), scenario=scenario, model=model,
                             plants=plants, ideal_wc=wc, ideal_order=order,
                             on_divergence="record")
        if res.diverged[0]:
            out[name] = (None, None, res.divergence[0].summary(),
                         res.divergence[1].summary() if res.diverged[1] else None)
            continue
        m0, m1 = compute_metrics_batch(res, scenario)
        drift_err = res.divergence[1].summary() if res.diverged[1] else None
        out[name] = (res, (m0, None if drift_err else m1), None, drift_err)
    return out


def _budget_runs(design, scenario, model, traits) -> dict:
    """``{label: (design, scenario, model)}``: the case with each error source it has off."""
    runs = {}
    if traits.hysteresis is not None:
        runs["hysteresis off"] = (design, scenario, model.replace(hysteresis=None))
    if traits.kind == "piezo":
        act = model.actuator
        runs["spring (and with it the hysteresis force) off"] = (
            design, scenario, model.replace(actuator=act.replace(wn=1e-6 * act.wn)))
        if act.elastic_harmonic:
            runs["elastic harmonic off"] = (
                design, scenario, model.replace(actuator=act.replace(elastic_harmonic=False)))
    else:
        if traits.delay:
            runs["input delay off"] = (design, scenario, model.replace(delay=0))
        if traits.limited:
            runs["amplifier limits off"] = (design, scenario,
                                            model.replace(u_min=-math.inf, u_max=math.inf))
    # the scenario's sources: the events keep their times (so do the error windows)
    dist = [(k, e) for k, e in (("input", scenario.input_disturbance),
                                ("output", scenario.output_disturbance)) if any(v for _, v in e)]
    if dist:
        off = {f"{k}_disturbance": tuple((t, 0.0) for t, _ in e) for k, e in dist}
        runs[" and ".join(k for k, _ in dist) + " disturbance off"] = (
            design, scenario.replace(**off), model)
    if scenario.noise_amplitude > 0 and (scenario.reference_noise_windows
                                         or scenario.feedback_noise_windows):
        runs["noise off"] = (design, scenario.replace(noise_amplitude=0.0), model)
    fast = model.replace(delay=10 * traits.delay) if traits.delay else model
    runs[_SAMPLING] = (design.replace(h=design.h / 10),
                                           scenario.replace(h=scenario.h / 10), fast)
    return runs


def _error_budget(design, scenario, model, traits, simulated=None) -> tuple[dict, dict]:
    """The LADRC's nominal compensation figure with each error source switched off in turn.

    Returns ``(budget, negligible)``: ``{label: figure or None}`` (None when that run
    diverged) of the runs that change the figure by at least :data:`BUDGET_THRESHOLD` (and
    "as simulated" first), and ``{label: figure}`` of those that change it less. Figures in %
    of the scenario's error scale; the runs are :func:`_budget_runs`. ``simulated``: the
    Metrics of the run as simulated, when the caller already has them.
    """
    wc, order = float(design.wc), int(design.order)
    if simulated is not None:
        base = simulated.errors_vs_ideal.nominal
    else:
        base = compute_metrics(simulate(DiscreteLADRC.from_design(design), scenario=scenario,
                                        model=model, ideal_wc=wc, ideal_order=order),
                               scenario).errors_vs_ideal.nominal
    out, small = {"as simulated": base}, {}
    for label, (d, sc, m) in _budget_runs(design, scenario, model, traits).items():
        try:
            res = simulate(DiscreteLADRC.from_design(d), scenario=sc, model=m, ideal_wc=wc,
                           ideal_order=order)
        except SimulationDivergedError:
            out[label] = None
            continue
        v = compute_metrics(res, sc).errors_vs_ideal.nominal
        if (math.isfinite(base) and base > 0 and math.isfinite(v)
                and abs(v / base - 1) < BUDGET_THRESHOLD):
            small[label] = v
        else:
            out[label] = v
    return out, small


_SAMPLING = "sampled 10x faster (h / 10)"


def _negligible_sentence(negligible: dict) -> str:
    """The runs of the error budget that change the nominal figure by less than
    :data:`BUDGET_THRESHOLD`: the sources switched off, and the finer sampling (a run that
    switches nothing off), each said for what it is."""
    if not negligible:
        return ""
    below = f"by less than {100 * BUDGET_THRESHOLD:g} %"
    off = {k: v for k, v in negligible.items() if k != _SAMPLING}
    parts = []
    if off:
        parts.append("switching off " + " or ".join(k.removesuffix(" off") for k in off)
                     + f" changes it {below} ("
                     + ", ".join(f"{fmt(v, 4)} %" for v in off.values()) + ")")
    if _SAMPLING in negligible:
        parts.append("sampling ten times faster (h / 10, the same bandwidths and events) changes "
                     f"it {below}" + (" too" if off else "")
                     + f" ({fmt(negligible[_SAMPLING], 4)} %)")
    text = "; ".join(parts)
    return " " + text[0].upper() + text[1:] + ": not listed."


def _budget_changes(budget: dict) -> tuple[float, dict]:
    """``(as simulated, {run: figure / as simulated})`` of the runs with a finite figure."""
    base = budget.get("as simulated")
    if base is None or not math.isfinite(base) or base <= 0:
        return math.nan, {}
    return base, {k: v / base for k, v in budget.items()
                  if k != "as simulated" and v is not None and math.isfinite(v)}


def _budget_verdict(changes: dict) -> str:
    """Which run of the error budget lowers the nominal figure most, said for what it is (a
    source switched off, or the finer sampling)."""
    lowest = min(changes, key=changes.get)
    if changes[lowest] >= 0.8:
        return ("no single source dominates (switching any one off"
                + (", or sampling ten times faster," if _SAMPLING in changes else "")
                + " lowers it by less than 20 %)")
    if lowest == _SAMPLING:
        return (f"the largest share is the sampling's: sampling ten times faster (h / 10) "
                f"lowers it ×{fmt(changes[lowest], 3)}")
    return f"the largest share comes from what '{lowest}' removes (×{fmt(changes[lowest], 3)})"


def _budget_sentence(budget: dict, order: int | None = None) -> str:
    """What sets the nominal figure, read from :func:`_error_budget`."""
    base, changes = _budget_changes(budget)
    if not changes:
        return ""
    if order is not None and set(changes) == {_SAMPLING}:
        # nothing to switch off: the figure is the linear loop's own departure from the ideal
        return (f"No error source of this case changes the nominal figure {fmt(base, 3)} % by "
                f"{100 * BUDGET_THRESHOLD:g} % or more: it is the linear loop's own departure "
                f"from the ideal loop, what the observer leaves of the plant's difference from "
                f"b0/s^{order} (sampled ten times faster: {fmt(budget[_SAMPLING], 3)} %).")
    parts = [f"{k}: {fmt(v * base, 3)} % (×{fmt(v, 3)})" for k, v in changes.items()]
    return (f"Error budget of the nominal figure {fmt(base, 3)} %: " + "; ".join(parts)
            + f". So {_budget_verdict(changes)}.")


def _differences(cmp: dict, scenario, budget: dict, wc: float) -> str:
    """Which figures differ from the paper's by more than 30 %, and what the numbers say why
    (the paper's case only)."""
    _, changes = _budget_changes(budget)
    steps = [abs(d) for _, d in _steps(scenario.input_disturbance)]
    why = {
        "nominal": (("the error budget below: " + _budget_verdict(changes)) if changes
                    else "see the error budget below")
                   + "; the paper's measured Preisach weights are not available, ours are a "
                   "smooth Gaussian density",
        # white noise spreads its power evenly up to pi/h: the share above wc is 1 - wc h/pi
        "noise": f"our noise is white (±{scenario.noise_amplitude:g} per {scenario.h:g} s "
                 f"sample), {100 * (1 - wc * scenario.h / math.pi):.3g} % of its power above "
                 "ω_c",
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


def _unmeasured(scenario, metrics) -> str:
    """Which figures of a run are not measured, and why (from the scenario's windows)."""
    why = {}
    for k, events, windows in (
            ("disturbance", scenario.input_disturbance + scenario.output_disturbance, None),
            ("noise", None, scenario.reference_noise_windows + scenario.feedback_noise_windows)):
        v = getattr(metrics.errors_vs_ideal, k)
        if v is not None and math.isfinite(v):
            continue
        if events is not None:
            why[k] = ("the scenario has no disturbance step" if not events else
                      "its window lies outside the run")
        else:
            why[k] = ("the scenario has no noise window" if not windows else
                      "its window lies outside the run")
    if not why:
        return ""
    return ("Not measured: " + "; ".join(f"the {k} figure ({w})" for k, w in why.items())
            + ".")


def _window_note(scenario) -> str:
    """What the nominal window holds when it is not plain tracking (a steps reference)."""
    if isinstance(scenario.reference, StepsReference):
        return (" (measured in the nominal window, which for a steps reference holds the "
                "responses to the reference steps: each controller's rise, overshoot and "
                "ringing after them)")
    return ""


def _findings(comp: dict, case, traits, baselines, drift: dict) -> str:
    """Sentences on the comparison, computed from its numbers and the case."""
    def nom(name, plant="nominal_plant", fig="nominal"):
        # NaN where the run diverged (a drifted run may, the nominal one standing)
        entry = comp[name].get(plant)
        v = None if entry is None else entry["errors_vs_ideal_pct"][fig]
        return math.nan if v is None else v

    ok = [n for n in comp if "diverged" not in comp[n]]
    if "ladrc" not in ok:
        return ""
    d = case.design
    lad = ("the paper-tuned LADRC" if case.is_paper else
           f"this case's LADRC (ω_o = {fmt(float(d.wo), 4)}, ω_c = {fmt(float(d.wc), 4)} rad/s)")
    out = []
    pis = [n for n in ("pi", "inverse-pi") if n in ok]
    if pis and math.isfinite(nom("ladrc")) and nom("ladrc") > 0:
        worst = min(nom(n) / nom("ladrc") for n in pis)
        if math.isfinite(worst):
            size = (f"{worst:.3g}× smaller than" if worst >= 1 else
                    f"{1 / worst:.3g}× larger than")
            head = (f"LADRC's nominal compensation error is {size} the best of the PI baselines "
                    f"({', '.join(pis)}){_window_note(case.scenario)}")
            pi = baselines.pi
            if traits.kind == "piezo" and not pi.feasible:
                why = ("a PI cannot damp the undamped primary resonance"
                       + (", with or without the inverse" if "inverse-pi" in pis else ""))
            elif not pi.feasible:
                why = (f"no PI reaches a phase margin of {pi.phase_margin_target_deg:g}° on this "
                       "plant (the rule's fallback is the most damped stable PI)")
            else:
                why = (f"the PI's crossover is {fmt(pi.crossover_rad_s, 3)} rad/s at a phase "
                       f"margin of {fmt(pi.phase_margin_deg, 3)}°, against the LADRC's "
                       f"ω_c = {fmt(float(d.wc), 3)} rad/s")
            out.append(f"{head}: {why}.")
    if comp["ladrc"].get("drifted_diverged"):
        out.append(f"Under {drift['text']} the LADRC run "
                   f"{comp['ladrc']['drifted_diverged']}.")
    elif math.isfinite(nom("ladrc")) and nom("ladrc") > 0:
        lad_drift = nom("ladrc", "drifted_plant") / nom("ladrc")
        # the first sentence on the nominal figure says what it is measured on
        where = "" if out else _window_note(case.scenario)
        out.append(f"Under {drift['text']} LADRC's nominal error{where} changes by a factor "
                   f"{lad_drift:.3g} (no recalibration).")
    if "inverse-pid" in ok and comp["inverse-pid"].get("drifted_diverged"):
        out.append(f"The calibrated model-based controller (inverse-pid) is "
                   f"{nom('inverse-pid') / nom('ladrc'):.3g}× LADRC's error on the nominal "
                   f"plant; under the drift its run {comp['inverse-pid']['drifted_diverged']}.")
    elif "inverse-pid" in ok:
        r0 = nom("inverse-pid") / nom("ladrc")
        r1 = nom("inverse-pid", "drifted_plant") / nom("inverse-pid")
        r2 = nom("inverse-pid", "drifted_plant") / nom("ladrc", "drifted_plant")
        # what the ratios say: the model's advantage shrinks (or its lag grows) with the drift
        # only when its ratio to LADRC grows
        if r0 < 1 and r2 > r0:
            tail = (": what it gains comes from the model being right, and shrinks as the "
                    "model drifts away")
        elif r0 < 1:
            tail = ": its advantage holds under this drift"
        elif r2 > r0:
            tail = ": behind LADRC already, and further behind under the drift"
        else:
            tail = ""
        out.append(f"The calibrated model-based controller (inverse-pid) is "
                   f"{'better' if r0 < 1 else 'worse'} than LADRC on the nominal plant "
                   f"({r0:.3g}× LADRC's error) and its error changes by {r1:.3g}× under the "
                   f"drift (then {r2:.3g}× LADRC's error){tail}.")
    if "pid" in ok:
        rd = nom("pid", fig="disturbance") / nom("ladrc", fig="disturbance")
        rn = nom("pid") / nom("ladrc")
        if math.isfinite(rd):
            knows = ("which knows b and ω_n" if traits.kind == "piezo" else
                     "placed on " + baselines.pid_model.split(" (")[0])
            which = ("input steps" if case.scenario.input_disturbance
                     and not case.scenario.output_disturbance else
                     "output steps" if not case.scenario.input_disturbance else
                     "disturbance steps")
            # within 5 % the two are not told apart in words (the ratio is quoted)
            how = ("better than" if rd < 0.95 else "worse than" if rd > 1.05 else
                   "about as well as")
            nominal = (f"; its nominal figure is {rn:.3g}× LADRC's" if math.isfinite(rn)
                       else "")
            sc = case.scenario
            # an output step reaches y before any feedback acts: a peak equal to the largest
            # step (within 1 %) for both is the step itself and ranks neither
            outs = [100 * abs(dv) / sc.error_scale for _, dv in _steps(sc.output_disturbance)
                    if dv != 0]
            step = max(outs, default=math.nan)
            if which == "output steps" and all(
                    abs(nom(n, fig="disturbance") / step - 1) < 0.01 for n in ("ladrc", "pid")):
                out.append(f"The disturbance figure of LADRC and of the pole-placed PID is the "
                           f"output step itself ({fmt(step, 3)} % of {sc.error_scale:g}: it "
                           f"reaches y before any feedback acts), so it ranks neither"
                           + (f"; the PID's nominal figure is {rn:.3g}× LADRC's"
                              if math.isfinite(rn) else "") + ".")
            else:
                out.append(f"The pole-placed PID, {knows}, rejects the {which} {how} {lad}: "
                           f"{rd:.3g}× LADRC's disturbance figure{nominal}.")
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


def _paper_comparison(summary, metrics, spike, scenario, awh, budget, wc) -> list:
    """The paper's figures beside ours (the paper's case only): HTML parts."""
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
        + esc(_differences(cmp, scenario, budget, wc)) + "</p>",
    ]


def report_sweeps(scfg, traits) -> tuple[dict, list]:
    """The robustness grid of ``[scenario]`` restricted to what the model has.

    ``hysteresis_scale`` and ``hysteresis_shift`` only with a hysteresis; ``b_scale`` always;
    ``delay`` for an LTI model with a delay (its own ``±1`` sample by default) or when
    ``[scenario]`` lists ``delays``; ``limit_scale`` for an LTI model whose
    ``[plant.simulation]`` sets limits (``0.8, 1.2`` by default) or when ``[scenario]`` lists
    ``limit_scales`` for a limited model.

    Returns
    -------
    sweeps : dict
        ``{parameter: values}`` for :func:`adrc_design.studies.robustness.robustness_study`.
    left_out : list of str
        What the model does not have, one phrase each (for the report).
    """
    base = scfg.sweeps()
    sweeps, left = {}, []
    for p in traits.drift_parameters():
        sweeps[p] = base[p]
    if traits.hysteresis is None:
        left.append("no hysteresis rows: the model has no hysteresis")
    delays = getattr(scfg, "delays", None)
    if delays is not None:
        sweeps["delay"] = delays
    elif traits.kind == "lti" and traits.delay:
        sweeps["delay"] = tuple(traits.delay + s for s in DELAY_STEPS if traits.delay + s >= 0)
    limits = getattr(scfg, "limit_scales", None)
    if limits is not None:
        sweeps["limit_scale"] = limits
    elif traits.kind == "lti" and traits.limited:
        sweeps["limit_scale"] = LIMIT_SCALES
    return sweeps, left


def _no_model(case, notes) -> Section:
    why = case.model_missing or "the plant has no time-domain model"
    body = [f"<p>{esc(n)}</p>" for n in notes if not n.startswith("No time-domain model")]
    body.append(f"<p class='bad'>Nothing is simulated: {esc(why)}.</p>")
    return Section(title=_TITLE, html="\n".join(body),
                   summary={"skipped": why, "notes": notes})


def build(ctx) -> Section:
    """Build the time-domain section (see the module docstring)."""
    notes = []
    case = ctx.case
    d, scenario, model = case.design, case.scenario, case.model
    if ctx.design.h is None:
        notes.append(f"The configured design is continuous; the simulation runs its discrete "
                     f"(current-estimator) implementation at h = {d.h:g} s.")
    plant_cfg = ctx.config.plant
    if plant_cfg.kind == "piezo" and plant_cfg.params.get("hysteresis_slope", 0.0) != 0.0:
        notes.append("[plant] hysteresis_slope only shapes the linearization; the "
                     "simulation uses the Preisach operator itself.")
    notes += list(case.notes)
    if model is None:
        return _no_model(case, notes)
    traits = model_traits(model)
    if traits.kind == "piezo" and not case.notes and traits.hysteresis is None:
        notes.append("The configured actuator has no hysteresis: x = v in the simulation.")
    scfg = ctx.config.table("scenario")
    paper = case.is_paper
    wc, order = float(d.wc), int(d.order)

    # the baselines the case's rule builds (the others are named with their reason)
    baselines, names = None, ("ladrc",)
    if case.baselines is not None:
        ctx.progress("time domain: tuning the baselines on the case's plant model")
        try:
            baselines = case.build_baselines()
            ctx.cache["timedomain.baselines"] = baselines
            names = ("ladrc",) + baselines.names
        except ValueError as exc:
            # a design the baseline rules cannot follow (e.g. too slow a sample time) is a
            # finding about the baselines, not a reason to lose the report
            notes.append(f"The baselines could not be built for this design ({exc}); only the "
                         "LADRC is simulated.")
    else:
        notes.append("The case has no baseline rule: only the LADRC is simulated.")
    if baselines is not None and not baselines.names:
        reasons = sorted(set(baselines.absent.values()))
        notes.append("No baseline exists for this case (" + "; ".join(reasons)
                     + "): only the LADRC is simulated.")
    ctrls = {n: make_controller(n, d, baselines) for n in names}
    if traits.hysteresis is not None:
        drift = {"plant": PlantVariation(hysteresis_scale=DRIFT), "value": DRIFT,
                 "text": f"+{100 * (DRIFT - 1):.0f} % hysteresis drift",
                 "column": f"nominal at {DRIFT:g}× density"}
    else:
        drift = {"plant": PlantVariation(b_scale=B_DRIFT), "value": B_DRIFT,
                 "text": f"+{100 * (B_DRIFT - 1):.0f} % plant gain (b/b_nominal = {B_DRIFT:g})",
                 "column": f"nominal at {B_DRIFT:g}× b"}
    plants = [PlantVariation(), drift["plant"]]
    ctx.progress(f"time domain: {len(names)} controllers, nominal and drifted plant")
    runs = _simulate_all(names, ctrls, plants, scenario, model, wc, order)
    ctx.cache["timedomain.runs"] = runs

    figs = []
    # the reference of kind "paper" has segments worth a figure of their own; the others are
    # shown with the output they produce
    segmented = scfg.kind == "paper"
    if segmented:
        figs.append(ReportFigure(
            "fig3-reference", ("Paper Fig. 3: the test reference" if paper else
                               "The reference (kind \"paper\")")
            + f" (amplitude {scenario.amplitude:g}, "
            f"{scenario.reference.frequency / 1e3:g} kHz; A: ramp-up from rest, B: decaying "
            "oscillation" + (" tracing nested minor loops" if traits.hysteresis is not None
                             else "") + ", C: sin⁴ excursion, then quiescent). Dotted: "
            "segment boundaries" + (", with one-sample gaps" if scenario.reference_gaps else "")
            + ".", "adrc_design.studies.figures.plot_reference(case.scenario)",
            plot_reference(scenario)))
    summary = {"scenario": scfg.to_dict(), "design": {"wo": float(d.wo), "wc": wc,
                                                      "b0": float(d.b0), "h": float(d.h)}}
    if traits.kind == "piezo":
        act = model.actuator
        summary["actuator"] = {k: getattr(act, k) for k in (
            "b", "wn", "harmonic_zero", "harmonic_zero_damping", "harmonic_pole",
            "harmonic_pole_damping", "u_max", "elastic_harmonic")}
    else:
        summary["model"] = {"kind": "lti", "order": traits.order,
                            "hysteresis": traits.hysteresis_name or None,
                            "delay_samples": traits.delay, "u_min": traits.u_min,
                            "u_max": traits.u_max}
    summary["baselines"] = {} if baselines is None else baselines.to_dict()
    summary["notes"] = notes
    if traits.hysteresis is None and traits.kind == "lti" and not paper:
        summary["drift"] = {"b_scale": B_DRIFT}
    body = [f"<p>{esc(n)}</p>" for n in notes]
    events = "; ".join(e for e in (
        _events_text(scenario.input_disturbance, "input disturbance"),
        _events_text(scenario.output_disturbance, "output disturbance")) if e) or \
        "no disturbance steps"
    # the one-sample gap error where r moves at its peak slope, in % of error_scale
    rate = getattr(scenario.reference, "peak_rate", None)
    if rate is None and hasattr(scenario.reference, "frequency"):
        rate = scenario.amplitude * 2 * math.pi * scenario.reference.frequency
    awh = 100 * rate * scenario.h / scenario.error_scale if rate is not None else math.nan
    noise = (f"noise ±{scenario.noise_amplitude:g} in the shaded windows"
             if scenario.noise_amplitude > 0 and (scenario.reference_noise_windows
                                                 or scenario.feedback_noise_windows)
             else "no noise")
    scale_is = ("the reference amplitude" if scenario.error_scale == scenario.amplitude
                else "the scenario's error_scale")
    plant_text = (traits.describe(d.h).replace("m x'' + k v = F", "paper eq. 2: m x'' + k v = F")
                  if paper else traits.describe(d.h))
    body.append(
        f"<p>Simulation: {esc(plant_text)} under the discrete LADRC "
        f"(ω_o = {esc(fmt(float(d.wo), 5))}, ω_c = {esc(fmt(wc, 5))} rad/s, "
        f"b0 = {esc(fmt(float(d.b0), 5))}, h = {esc(fmt(float(d.h), 3))} s)"
        f"{' and the baselines' if len(names) > 1 else ''}, on "
        f"the {esc(scfg.kind)} scenario of {esc(format_time(scenario.duration))} "
        f"({scenario.n_steps} "
        f"samples; {esc(events)}; {esc(noise)}, seed {scenario.seed}). Errors are in % of "
        f"{scenario.error_scale:g} ({scale_is}), against the ideal loop "
        f"ω_c^{order}/(s+ω_c)^{order} r (the compensation error) and against r.</p>")

    lad_res, lad_m, lad_err, _ = runs["ladrc"]
    if lad_res is None:
        body.append(f"<p class='bad'>The LADRC run diverged: {esc(lad_err)}</p>")
        return Section(title=_TITLE, html="\n".join(body),
                       figures=tuple(figs), summary={**summary, "ladrc_diverged": lad_err},
                       alerts=(f"the LADRC simulation diverged: {lad_err}",))
    alerts = []
    sat = lad_m[0].saturated_fraction
    if traits.limited and sat > 0.01:
        alerts.append(f"the amplifier saturates {fmt(100 * sat, 3)} % of the time in the LADRC run "
                      f"(|u| up to {fmt(lad_m[0].u_max, 3)} against the limits "
                      f"{traits.limits_text()}): the error figures measure saturation, not the "
                      "design")
    lad = lad_res.trajectory(0)
    ctx.progress("time domain: error budget (each error source off in turn)")
    # the nominal-plant row of the comparison batch is the plain LADRC run (batch rows equal
    # one-by-one runs): reuse it instead of simulating it twice more
    budget, negligible = _error_budget(d, scenario, model, traits, simulated=lad_m[0])
    summary["error_budget_nominal_pct"] = budget
    spike = gap_spike_pct(lad, scenario)
    summary["ladrc"] = {**lad_m[0].to_dict(), "reference_gap_spike_pct": spike}
    if paper:
        body += _paper_comparison(summary, lad_m[0], spike, scenario, awh, budget, wc)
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
    if best is not None and not isinstance(plain, str) and best[0] > 0:
        # the ideal loop's own lag over the nominal window, against what the compensation
        # leaves: which one the error against r is made of
        mask = scenario.window_masks()["nominal"]
        lag_pct = (100 * float(np.max(np.abs(lad.r - lad.y_ideal)[mask])) / scenario.error_scale
                   if mask.any() and lad.y_ideal is not None else math.nan)
        ff_sentence = (f"Against r, the nominal error is {fmt(plain.errors_vs_reference.nominal, 3)} % "
                       f"without feedforward ("
                       + lag_verdict(lag_pct, plain.errors_vs_ideal.nominal) + ") and "
                       f"{fmt(best[0], 3)} % with {best[1]} feedforward "
                       f"({fmt(plain.errors_vs_reference.nominal / best[0], 3)}× smaller).")
    body += [
        "<h3>Tracking the reference itself: feedforward</h3>",
        "<p>The same LADRC with the reference feedforward u0 = Σ k_i (r^(i−1) − z_i) + r^(n): "
        "exact (the reference's analytic derivatives), preview (differences of the known "
        f"trajectory), td (a causal tracking differentiator at {TD_BANDWIDTH_RATIO:g} ω_o). "
        "Feedforward leaves the loop L and every margin unchanged. " + esc(ff_sentence) + "</p>",
        table(["feedforward"] + [f"{k} vs r [%]" for k in _FIGS]
              + ["nominal vs ideal loop [%]", "max |u|"], ff_rows),
    ]
    small = _negligible_sentence(negligible)
    body += [
        "<p>Error budget: the LADRC's nominal compensation figure with each error source this "
        "case has switched off in turn (same design, scenario and noise)." + esc(small)
        + "</p>",
        table(["run", f"nominal, % of {scenario.error_scale:g}", "÷ as simulated"],
              [[k, "diverged" if v is None else fmt(v, 3),
                "—" if v is None or not budget["as simulated"] else
                fmt(v / budget["as simulated"], 3)] for k, v in budget.items()]),
        f"<p>{esc(_budget_sentence(budget, order))}</p>" if not paper else "",
    ]
    if not segmented:
        figs.append(ReportFigure(
            "response", f"The {scfg.kind} reference r and the LADRC's output y (top), its "
            + ("control u before and after the amplifier limits (bottom)." if traits.limited
               else "control u (bottom; no amplifier limit)."),
            "sim.closed_loop.SimulationResult.plot()", lad.plot()))
    if traits.hysteresis is not None:
        if traits.kind == "piezo":
            what = ("(a) the hysteresis inside the actuator, position x against the internal "
                    "elongation v along the LADRC run")
            fig4 = plot_hysteresis_compensation(lad)
        else:
            what = (f"(a) the plant's {traits.hysteresis_name} input hysteresis, its output v "
                    "against its input (the applied control"
                    + (", delayed" if traits.delay else "") + ", plus the input disturbance) "
                    "along the LADRC run")
            fig4 = plot_hysteresis_compensation(lad, hysteresis_input=hysteresis_input(
                lad, scenario))
        figs.append(ReportFigure(
            "fig4-hysteresis", ("Paper Fig. 4: " if paper else "") + what
            + "; (b) the closed-loop map from r to y (a straight line but for the designed "
            "phase lag of the ideal loop and what the compensation leaves).",
            "adrc_design.studies.figures.plot_hysteresis_compensation("
            "simulate(DiscreteLADRC.from_design(design)))", fig4))
    marks = "; ".join(e for e in (
        _events_text(scenario.input_disturbance, "red dashed: input disturbance"),
        _events_text(scenario.output_disturbance, "red dash-dot: output disturbance")) if e)
    kinds = [k for k, w in (("reference (blue)", scenario.reference_noise_windows),
                            ("feedback (orange)", scenario.feedback_noise_windows)) if w]
    noise_marks = (f"; shaded: {' and '.join(kinds)} noise windows"
                   if scenario.noise_amplitude > 0 and kinds else "")
    figs.append(ReportFigure(
        "fig5-error-control", ("Paper Fig. 5: " if paper else "")
        + "compensation error (against the ideal loop), tracking error (against r) and control "
        "effort of the LADRC" + (f"; {marks}" if marks else "") + noise_marks
        + ("; dotted: reference boundaries" if any(0 < t <= scenario.duration
                                                   for t in scenario.boundaries) else "") + ".",
        "adrc_design.studies.figures.plot_error_and_control(result, scenario, wc, order=n)",
        plot_error_and_control(lad, scenario, wc, order=order)))

    # -------------------------------------------------------------- comparison
    comp_rows, comp = [], {}
    traj = {}
    diverged_notes = []
    for name in names:
        res, ms, err, drift_err = runs[name]
        if res is None:
            comp_rows.append([name, ("html", f"<span class='bad'>{esc(err)}</span>")] + [""] * 8)
            comp[name] = {"diverged": err, "drifted_diverged": drift_err}
            diverged_notes.append(f"{name} {err} on the nominal plant.")
            continue
        m0, m1 = ms
        traj[name] = res.trajectory(0)
        comp[name] = {"nominal_plant": m0.to_dict(),
                      "drifted_plant": None if m1 is None else m1.to_dict(),
                      "drift": drift["value"]}
        if m1 is None:
            # the nominal run stands; only the drifted column says when the drift diverged
            comp[name]["drifted_diverged"] = drift_err
            diverged_notes.append(f"{name} {drift_err} under {drift['text']}.")
            drifted = [("html", f"<span class='bad'>{esc(drift_err.split(' (')[0])}</span>"),
                       "—"]
        else:
            drifted = [fmt(m1.errors_vs_ideal.nominal, 3),
                       fmt(m1.errors_vs_ideal.nominal / m0.errors_vs_ideal.nominal, 3)]
        comp_rows.append([name] + [fmt(getattr(m0.errors_vs_ideal, k), 3) for k in _FIGS]
                         + drifted + [fmt(m0.u_max, 3), fmt(m0.u_rms, 3),
                                      fmt(100 * m0.saturated_fraction, 2)])
    summary["comparison"] = comp
    ctx.cache["timedomain.comparison"] = comp
    findings = _findings(comp, case, traits, baselines, drift)
    summary["findings"] = findings
    body.append("<h3>LADRC against the baselines</h3>")
    body.append("<p>" + esc(_baselines_text(baselines, traits, scenario)) + "</p>")
    body += [
        table(["controller", "nominal", "disturbance", "max", "noise", drift["column"],
               "drift ratio", "max |u|", "rms u", "saturated [%]"], comp_rows),
        f"<p>Errors against the ideal loop, % of {scenario.error_scale:g}; 'drift ratio' is the "
        f"nominal figure under {drift['text']} over the nominal one (the controllers keep "
        "their tuning" + (", the feedforward its nominal model" if any(
            n.startswith("inverse-") for n in names) else "") + ").</p>",
        ("<p class='bad'>" + esc(" ".join(diverged_notes)) + "</p>"
         if diverged_notes else ""),
        f"<p><b>Findings.</b> {esc(findings)}</p>",
    ]
    unmeasured = _unmeasured(scenario, lad_m[0])
    if unmeasured:
        body.insert(-1, f"<p>{esc(unmeasured)}</p>")
    if traj:
        # about a thousand blocks over the run (0.5 µs for the paper's 500 µs), at least a sample
        block = max(scenario.h, scenario.duration / 1000)
        nb = max(1, int(round(block / scenario.h)))
        figs.append(ReportFigure(
            "comparison-errors", "Compensation error of each controller over time (peak per "
            + (format_time(nb * scenario.h) if nb > 1 else f"sample of {format_time(scenario.h)}")
            + ", log scale), nominal plant, same noise.",
            "adrc_design.studies.figures.plot_error_comparison({name: simulate(controller)}, "
            "scenario, wc, order=n, block=duration / 1000)",
            plot_error_comparison(traj, scenario, wc, order=order, block=block)))

    # -------------------------------------------------------------- robustness
    if scfg.robustness:
        sweeps, left_out = report_sweeps(scfg, traits)
        ctx.progress("time domain: robustness study")
        alive = tuple(n for n in names if comp[n].get("diverged") is None)
        study = robustness_study(case, controllers=alive, sweeps=sweeps, progress=ctx.progress)
        ctx.cache["timedomain.robustness"] = study
        summary["robustness"] = study.to_dict()
        header, rows = study.table("nominal")
        hd, rd = study.table("disturbance")
        swept = ", ".join(SWEEP_LABELS[p] for p in sweeps)
        keeps = ["LADRC: b0, ω_o, ω_c", "PI/PID: gains"]
        if any(n.startswith("inverse-") for n in alive):
            keeps.append("inverse feedforward: the nominal Preisach model, b and ω_n")
        title = ("hysteresis drift and b mismatch" if traits.hysteresis is not None
                 else "b mismatch") + (", delay" if "delay" in sweeps else "") + \
            (", amplifier limits" if "limit_scale" in sweeps else "")
        body += [
            f"<h3>Robustness: {esc(title)}</h3>",
            f"<p>Each controller keeps its tuning ({esc('; '.join(keeps))}) while the plant "
            f"drifts, one parameter at a time: {esc(swept)}"
            + (f" ({esc('; '.join(left_out))})" if left_out else "") + ".</p>",
            f"<p>Nominal-window compensation error [% of {scenario.error_scale:g}]:</p>",
            table(header, rows),
        ]
        if scenario.windows()["disturbance"]:
            body += [f"<p>Disturbance-window compensation error [% of "
                     f"{scenario.error_scale:g}]:</p>", table(hd, rd)]
        lost = [r for r in study.runs if r.diverged is not None]
        if lost:
            # a "diverged" cell says that; here when and what, from the run's own error
            body.append("<p>Diverged runs: " + "; ".join(
                esc(f"{r.controller} at {SWEEP_LABELS.get(r.parameter, r.parameter)} = "
                    f"{r.value:g} {r.diverged}")
                for r in lost) + ".</p>")
        figs.append(ReportFigure(
            "robustness", "Each error figure against each drift parameter for every controller "
            "(log scale; dotted: the nominal plant).",
            "adrc_design.studies.robustness.robustness_study(case, sweeps=[scenario] grid).plot()",
            study.plot()))
    summary["alerts"] = alerts
    return Section(title=_TITLE, html="\n".join(b for b in body if b),
                   figures=tuple(figs), summary=summary, alerts=tuple(alerts))


def _baselines_text(baselines, traits, scenario) -> str:
    """Which baselines this case has, how each was tuned, and why the others are absent."""
    if baselines is None:
        return "No baselines: the LADRC alone."
    # what every controller meets in this case (and only what it has)
    same = [w for w, on in (
        ("noise", scenario.noise_amplitude > 0 and any(
            a < scenario.duration for a, _ in scenario.reference_noise_windows
            + scenario.feedback_noise_windows)),
        ("disturbances", any(v for _, v in scenario.input_disturbance + scenario.output_disturbance)),
        ("amplifier limits", traits.limited)) if on]
    listed = (", ".join(same[:-1]) + " and " + same[-1]) if len(same) > 1 else "".join(same)
    parts = ["Baselines" + (f" (every one sees the same {listed})" if same else "") + "."]
    pi, pid = baselines.pi, baselines.pid
    on = "the piezo small-signal model" if traits.kind == "piezo" else (
        baselines.basis or "the plant's linear model")
    if pi is not None:
        parts.append(f"pi: PI feedback"
                     + (" with no hysteresis model" if traits.hysteresis is not None else "")
                     + f", tuned on {on} by the rule of "
                     "adrc_design.baselines (largest bandwidth with phase margin ≥ 45°, else the "
                     f"most damped stable PI). {pi.describe()}")
        if "inverse-pi" in baselines.names:
            parts.append("inverse-pi: inverse-hysteresis feedforward from the NOMINAL Preisach "
                         "model (the model-based paradigm LADRC is compared with) plus the same "
                         "PI.")
    if pid is not None:
        # the piezo's PID knows the actuator model's b and ω_n (the case's, data sheet or
        # identified): named with their values where the rule states them
        known = (f" (b = {fmt(baselines.b_nom, 4)}, ω_n = {fmt(baselines.wn_nom, 4)} rad/s)"
                 if getattr(baselines, "b_nom", None) is not None
                 and getattr(baselines, "wn_nom", None) is not None else "")
        placed = (f"b/(s² + ω_n²), the actuator model's gain and primary resonance{known}"
                  if traits.kind == "piezo" else baselines.pid_model)
        parts.append(f"pid: a 2-DOF PID placed at (s + ω_c)³ on {placed}, with a 1/(10 ω_c) "
                     "derivative filter and the prefilter ω_c²/(s + ω_c)² (phase margin "
                     f"{fmt(pid.phase_margin_deg, 3)}°, Ms = {fmt(pid.ms, 3)} on the plant's "
                     "model).")
        if "inverse-pid" in baselines.names:
            parts.append("inverse-pid: the same PID with the nominal inverse feedforward.")
    by_reason: dict = {}
    for n, why in baselines.absent.items():
        by_reason.setdefault(why, []).append(n)
    for why, ns in by_reason.items():
        parts.append(f"Not in this comparison: {', '.join(ns)} ({why}).")
    if not baselines.names:
        parts.append("(The rule's PI candidates are fixed; adrc_design.baselines.tune_pi "
                     "takes other grids from Python.)")
    elif "pi" in baselines.absent and "no PI among" in baselines.absent["pi"]:
        parts.append("(The rule's PI candidates are fixed; adrc_design.baselines.tune_pi "
                     "takes other grids from Python.)")
    return " ".join(parts)
