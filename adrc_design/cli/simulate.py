"""``adrc-design simulate``: one controller on a case's scenario, in the time domain.

Runs a case (``--config FILE``: its design, time-domain model and scenario,
:attr:`adrc_design.config.Config.case`; without it the paper's,
:func:`adrc_design.paper.paper_case`: its scenario, h = 10 ns, 500 µs, on the Preisach piezo
actuator) with the LADRC (the case's design unless ``--wo/--wc/--b0``) or one of the case's
baselines, on the nominal or a drifted plant, and prints the error figures (in % of the
scenario's error scale) against the ideal closed loop ``wc^n/(s + wc)^n r`` and against ``r``;
for the paper's case the paper's values beside them.

``--feedforward exact|preview|td`` adds the reference feedforward
``u0 = sum_i k_i (r^(i-1) - z_i) + r^(n)`` to the LADRC; its ideal loop is then the reference
itself (a tracking differentiator: its own low-pass), and the figures against ``r`` are the
ones compared with the paper. ``--controller-tuning discrete`` uses the exact discrete gains
(poles at ``exp(-wc h)``); its ideal loop sees the reference held over each sample (ZOH), that
of the continuous gains the interpolated reference (FOH).

Exit status: 0 on success; 2 for invalid input (one line on stderr, via the dispatcher),
among it a case without a time-domain model (a measured plant without
``[plant.simulation]``: the line names what to add) and a baseline the case does not have;
1 when the simulation diverges: the message (one line on stderr) says at what time and which
signal left its bound (with ``--json`` an object ``{"controller", "diverged": {...}}`` is also
printed on stdout). A diverging closed loop is a result about the parameters, not a usage
error, hence its own status.
"""

from __future__ import annotations

import argparse
import math
import sys

# the tracking differentiator's default bandwidth, in units of wo: 3 wo (4e7 rad/s, wd h = 0.4,
# for the paper) is about 100x below the error against r without feedforward; its u spike at
# the one-sample gap grows as wd^2 (12 control units at 3 wo)
# (the design's constant, from where it is defined without numpy: every verb's --help imports
# this module)
from adrc_design._validation import TD_BANDWIDTH_RATIO

__all__ = ["HELP", "add_arguments", "run", "EXIT_DIVERGED"]

HELP = ("Simulate a case's scenario (the paper's, or --config FILE): LADRC or a baseline, "
        "nominal or drifted plant, and print the error figures.")

#: exit status of a diverging simulation
EXIT_DIVERGED = 1

_CONTROLLERS = ("ladrc", "pi", "inverse-pi", "pid", "inverse-pid")
_FEEDFORWARD = ("none", "exact", "preview", "td")



def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``simulate`` verb."""
    from adrc_design.paper import constants as paper

    parser.add_argument("--config", metavar="FILE", default=None,
                        help="TOML file of the case ([design], [plant] with its "
                             "[plant.simulation], [scenario]); default: the paper's case")
    parser.add_argument("--controller", choices=_CONTROLLERS, default="ladrc",
                        help="ladrc (default); pi / inverse-pi: the PI baselines (PI by "
                             "the documented rule, with the nominal inverse-hysteresis "
                             "feedforward); pid / inverse-pid: 2-DOF PID placed at (s+wc)^3 "
                             "(the case's rule decides which exist)")
    g = parser.add_argument_group("LADRC design (defaults: the case's; the paper's tuning at "
                                  "h = 10 ns without --config)")
    g.add_argument("--wo", type=float, default=None, help=f"observer bandwidth, rad/s (paper: {paper.WO:g})")
    g.add_argument("--wc", type=float, default=None,
                   help="controller bandwidth, rad/s (default wo/3); also the ideal loop of "
                        "the error figures and the baselines' bandwidth")
    g.add_argument("--b0", type=float, default=None, help=f"gain estimate b0 (paper: {paper.B:g})")
    g.add_argument("--controller-tuning", choices=("continuous", "discrete"), default="continuous",
                   help="controller gains from (s + wc)^n (continuous, default) or with every "
                        "pole of the sampled ideal loop at exp(-wc h) (discrete)")
    f = parser.add_argument_group("reference feedforward (LADRC only)")
    f.add_argument("--feedforward", choices=_FEEDFORWARD, default="none",
                   help="u0 = sum k_i (r^(i-1) - z_i) + r^(n) with the derivatives of the "
                        "reference: exact (analytic), preview (central differences of the "
                        "trajectory known in advance), td (causal tracking differentiator of "
                        "order n+1); none (default)")
    f.add_argument("--td-bandwidth", type=float, default=None, metavar="W",
                   help=f"tracking-differentiator bandwidth, rad/s (default {TD_BANDWIDTH_RATIO:g} wo)")
    f.add_argument("--lookahead", type=int, default=None, metavar="P",
                   help="preview samples P >= ceil(n/2) (default ceil(n/2) = 1)")
    p = parser.add_argument_group("plant drift (the controllers keep their tuning and model)")
    p.add_argument("--hysteresis-scale", type=float, default=1.0, metavar="S",
                   help="hysteresis scale S > 0 (1: nominal; 1.2: +20 %% drift); a model "
                        "with hysteresis only")
    p.add_argument("--hysteresis-shift", type=float, default=0.0, metavar="C",
                   help="loop shifted by C units along its input (0); a model with hysteresis "
                        "only")
    p.add_argument("--b-mismatch", type=float, default=0.0, metavar="M",
                   help="relative error of the plant's gain: b = (1 + M) b_nominal, M > -1 "
                        "(0; ±0.3 is ±30 %%)")
    parser.add_argument("--seed", type=int, default=None, metavar="N",
                        help="noise seed >= 0 (default the scenario's; the paper's: 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="write figures (PNG), traces.npz and result.json into DIR")
    from adrc_design.outputs import FORCE_HELP

    parser.add_argument("--force", action="store_true", help=FORCE_HELP)
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _design(args, paper):
    """The LADRC design of the options (``paper``: the paper's case's design)."""
    wo = paper.wo if args.wo is None else args.wo
    wc = (wo / 3.0 if args.wo is not None else paper.wc) if args.wc is None else args.wc
    b0 = paper.b0 if args.b0 is None else args.b0
    for name, v in (("--wo", wo), ("--wc", wc)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be finite and > 0 (rad/s), got {v}")
    if not (math.isfinite(b0) and b0 != 0):
        raise ValueError(f"--b0 must be finite and non-zero, got {b0}")
    from adrc_design.cli._common import design_from_options

    return design_from_options(**{**paper.to_dict(), "b0": b0, "wo": wo, "wc": wc,
                                  "controller_tuning": args.controller_tuning})


def _feedforward(args, design) -> dict:
    """The feedforward options, checked: ``{"source", "td_bandwidth", "lookahead"}``."""
    src = args.feedforward
    if src != "none" and args.controller != "ladrc":
        raise ValueError(f"--feedforward {src} is an LADRC option; --controller {args.controller} "
                         "has its own reference path")
    if args.td_bandwidth is not None and src != "td":
        raise ValueError("--td-bandwidth needs --feedforward td")
    if args.lookahead is not None and src != "preview":
        raise ValueError("--lookahead needs --feedforward preview")
    wd = None
    if src == "td":
        wd = TD_BANDWIDTH_RATIO * design.wo if args.td_bandwidth is None else args.td_bandwidth
        from adrc_design.limits import MAX_WO_H, MIN_WO_H

        if not (math.isfinite(wd) and wd > 0):
            raise ValueError(f"--td-bandwidth must be finite and > 0 (rad/s), got {wd}")
        if not MIN_WO_H <= wd * design.h <= MAX_WO_H:
            raise ValueError(f"--td-bandwidth * h must be in [{MIN_WO_H:g}, {MAX_WO_H:g}], got "
                             f"{wd * design.h:.3g} (--td-bandwidth {wd:g} rad/s, h = {design.h:g} s)")
    p = None
    if src == "preview":
        from adrc_design.limits import MAX_LOOKAHEAD, shown

        lo = -(-design.order // 2)
        p = lo if args.lookahead is None else args.lookahead
        if not lo <= p <= MAX_LOOKAHEAD:
            raise ValueError(f"--lookahead must be an integer >= ceil(n/2) = {lo} and <= "
                             f"{MAX_LOOKAHEAD} samples, got {shown(p)}")
    return {"source": src, "td_bandwidth": wd, "lookahead": p}


def _plant(args, traits):
    """The plant drift of the options, checked against what the case's model has."""
    from sim.closed_loop import PlantVariation

    s, c, m = args.hysteresis_scale, args.hysteresis_shift, args.b_mismatch
    # drifts of a physical stage: up to a hundredfold density or gain, a shift within +-10
    # reference units (the reference spans +-1); beyond, the plant is not a drifted stage
    if not (math.isfinite(s) and 0 < s <= 100):
        raise ValueError(f"--hysteresis-scale must be in (0, 100], got {s}")
    if not (math.isfinite(c) and -10 <= c <= 10):
        raise ValueError(f"--hysteresis-shift must be in [-10, 10] reference units, got {c}")
    if not (math.isfinite(m) and -1 < m <= 99):
        raise ValueError(f"--b-mismatch must be in (-1, 99] (b = (1 + M) b_nominal), got {m}")
    if traits.hysteresis is None:
        for name, value, nominal in (("--hysteresis-scale", s, 1.0),
                                     ("--hysteresis-shift", c, 0.0)):
            if value != nominal:
                raise ValueError(f"{name}: the case's time-domain model has no hysteresis to "
                                 "drift")
    return PlantVariation(hysteresis_scale=s, hysteresis_shift=c, b_scale=1.0 + m)


def _text(d: dict) -> str:
    des = d["design"]
    paper = d["case"]["is_paper"]
    pv = d["paper_values"]["errors_pct"] if paper else None
    ff = d.get("feedforward", {}).get("source", "none") not in ("none", None)
    if d["controller"] == "ladrc":
        head = (f"controller ladrc  (wo={des['wo']:.6g} wc={des['wc']:.6g} b0={des['b0']:.6g}, "
                f"h={des['h']:g} s, {des['controller_tuning']} gains; feedforward "
                f"{d['feedforward']['description']})")
    else:
        # a baseline: the LADRC design only sets the ideal loop its errors are measured against
        head = (f"controller {d['controller']}  (baseline; errors vs the ideal loop of "
                f"wc={des['wc']:.6g}, h={des['h']:g} s)")
    pl = d["plant"]
    drift = (f"plant: hysteresis scale {pl['hysteresis_scale']:g}, shift "
             f"{pl['hysteresis_shift']:g}, b/b_nominal {pl['b_scale']:g}"
             if d["case"]["hysteresis"] else f"plant: b/b_nominal {pl['b_scale']:g}")
    lines = [head] if paper else [head, f"case {d['case']['name']}: {d['case']['model']}"]
    es = f"error / {d['error_scale']:g} [%]"
    lines += [f"{drift}; seed {d['seed']}", "",
              f"{es:<16}{'vs ideal loop':>15}{'vs reference':>15}" + (f"{'paper':>9}" if paper
                                                                      else "")]
    for k in ("nominal", "disturbance", "max", "noise"):
        a, b = d["errors_vs_ideal_pct"][k], d["errors_vs_reference_pct"][k]
        fa = f"{a:>15.4g}" if a is not None else f"{'n/a':>15}"
        fb = f"{b:>15.4g}" if b is not None else f"{'n/a':>15}"
        lines.append(f"{k:<16}{fa}{fb}" + (f"{pv[k]:>9.3g}" if paper else ""))
    spike = d["reference_gap_spike_pct"]
    if paper:
        cmp = d["paper_comparison"]
        if ff:
            lines += [
                "",
                "ours / paper: " + ", ".join(f"{k} {cmp[k]['ratio']:.3g}" for k in cmp)
                + "  (vs reference: with feedforward the ideal loop is the reference itself)",
            ]
        else:
            lines += [
                f"{'gap spike':<16}{'':>15}{spike:>15.4g}{pv['max']:>9.3g}",
                "",
                # the gap spike is a*w*h for any controller: it says nothing about a baseline
                "ours / paper: " + ", ".join(f"{k} {cmp[k]['ratio']:.3g}" for k in cmp
                                             if d["controller"] == "ladrc" or k != "max")
                + ("  (nominal, disturbance, noise: vs ideal loop; max: the gap spike)"
                   if d["controller"] == "ladrc" else "  (vs ideal loop)"),
            ]
    elif spike is not None:
        lines.append(f"{'gap spike':<16}{'':>15}{spike:>15.4g}")
    lim = d["case"]["limits"]
    sat = (f"saturated {100 * d['saturated_fraction']:.3g} % of samples (limits {lim})"
           if lim != "none" else "no amplifier limit")
    lines += ["", f"u_max {d['u_max']:.4g}  u_rms {d['u_rms']:.4g}  {sat}"
              + ("  (paper: |u| < 1 except at discontinuities, < 4)" if paper else "")]
    if paper:
        lines.append(
            "With feedforward the paper's figures compare with the 'vs reference' column; its "
            "max is the one-sample gap at 50 us." if ff else
            "The paper's nominal, disturbance and noise figures compare with the 'vs ideal loop' "
            "column (the compensation error); its max (one sample at the reference gap at 50 us) "
            "with the one-sample spike of r - y at the gaps ('gap spike').")
    lines += [f"note: {n}" for n in d.get("notes", ())]
    return "\n".join(lines)


def _write_out(out_dir, res, scenario, design, summary, traits, force=False) -> list:
    import json
    from pathlib import Path

    import numpy as np

    from adrc_design.outputs import atomic_dir
    from adrc_design.studies.figures import (
        plot_error_and_control,
        plot_hysteresis_compensation,
        plot_reference,
    )
    from adrc_design.studies.simulation import hysteresis_input

    out = Path(out_dir)
    figs = {"fig3_reference.png": plot_reference(scenario)}
    # the hysteresis loop where the model has one: the piezo's x(v), an input hysteresis' v(u)
    if traits.kind == "piezo":
        figs["fig4_hysteresis.png"] = plot_hysteresis_compensation(res)
    elif traits.hysteresis is not None:
        figs["fig4_hysteresis.png"] = plot_hysteresis_compensation(
            res, hysteresis_input=hysteresis_input(res, scenario))
    figs["fig5_error_control.png"] = plot_error_and_control(res, scenario, float(design.wc),
                                                            order=design.order)
    names = ["traces.npz", *figs, "result.json"]
    # the folder is written whole: an interrupted run leaves no truncated traces.npz
    with atomic_dir(out, "--out", verb="simulate", force=force) as tmp:
        np.savez_compressed(tmp / "traces.npz", **res.arrays())
        for name, fig in figs.items():
            fig.savefig(tmp / name, dpi=110)
        (tmp / "result.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n",
                                         encoding="utf-8")
    return [out / n for n in names]


def _case(args):
    """The case of ``--config`` (the paper's without it)."""
    if args.config is None:
        from adrc_design.paper import paper_case

        return paper_case()
    from adrc_design.config import load_config

    return load_config(args.config).case


def run(args) -> int:
    """Simulate and print the figures (text or ``--json``); see the module docstring."""
    import json

    from analysis import json_safe

    from adrc_design.paper.results import PAPER_VALUES, paper_comparison
    from adrc_design.studies.simulation import gap_spike_pct, make_controller, model_traits
    from sim.closed_loop import SimulationDivergedError, simulate
    from sim.metrics import compute_metrics

    if args.seed is not None and args.seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {args.seed}")
    if args.force and args.out is None:
        raise ValueError("--force needs --out DIR (the folder to write into)")
    if args.out is not None:
        from adrc_design.outputs import check_output_dir

        check_output_dir(args.out, "--out", verb="simulate", force=args.force)  # before any work
    case = _case(args)
    model = case.require_model()  # a case without one: exit 2, naming what to add
    traits = model_traits(model)
    design = _design(args, case.design)
    ffo = _feedforward(args, design)
    plant = _plant(args, traits)
    case = case.with_design(design)
    scenario = case.scenario if args.seed is None else case.scenario.replace(seed=args.seed)
    paper = case.is_paper

    def say(msg):
        if not args.quiet:
            print(f"simulate: {msg}", file=sys.stderr, flush=True)

    baselines = None
    if args.controller != "ladrc":
        say("tuning the baselines on the case's plant model")
        baselines = case.build_baselines()
        if args.controller not in baselines.names:
            raise ValueError(f"--controller {args.controller}: the case {case.name!r} has no "
                             f"such baseline: {baselines.absent[args.controller]}")
    if ffo["source"] != "none":
        from sim.controllers import DiscreteLADRC

        controller = DiscreteLADRC.from_design(design, ffo["source"], lookahead=ffo["lookahead"],
                                               td_bandwidth=ffo["td_bandwidth"])
        ffo["description"] = controller.feedforward.describe()
    else:
        controller = make_controller(args.controller, design, baselines)
        ffo["description"] = "none"
    say(f"{args.controller} on the {'paper' if paper else case.name + ' case'} scenario "
        f"({scenario.n_steps} steps)")
    base = {
        "controller": args.controller,
        "design": design.to_dict(),
        "feedforward": ffo,
        "plant": {"hysteresis_scale": plant.hysteresis_scale,
                  "hysteresis_shift": plant.hysteresis_shift, "b_scale": plant.b_scale},
        "seed": scenario.seed,
        "case": {"name": case.name, "is_paper": paper, "model": traits.describe(case.h),
                 "hysteresis": traits.hysteresis is not None, "limits": traits.limits_text()},
        "error_scale": float(scenario.error_scale),
    }
    if baselines is not None:
        base["baseline"] = (baselines.pi.to_dict() if args.controller.endswith("pi")
                            else baselines.pid.to_dict())
    try:
        # the ideal loop a sampled loop reproduces: interpolated reference (continuous gains)
        # or the reference held over each sample (exact discrete gains)
        res = simulate(controller, scenario=scenario, model=model, plant=plant,
                       ideal_wc=float(design.wc), ideal_order=design.order,
                       ideal_hold="zoh" if design.controller_tuning == "discrete" else "foh")
    except SimulationDivergedError as exc:
        print(f"adrc-design simulate: error: {exc}", file=sys.stderr)
        if args.json:
            base["diverged"] = {"time_s": exc.time, "signal": exc.signal, "value": exc.value,
                                "bound": exc.bound, "message": str(exc)}
            print(json.dumps(json_safe(base), allow_nan=False))
        return EXIT_DIVERGED
    m = compute_metrics(res, scenario)
    spike = gap_spike_pct(res, scenario)
    summary = {**base, **m.to_dict(), "reference_gap_spike_pct": spike}
    with_ff = ffo["source"] != "none"
    notes = []
    if paper:
        summary["paper_values"] = PAPER_VALUES
        summary["paper_comparison"] = paper_comparison(m, spike, feedforward=with_ff)
        if with_ff:
            summary["comparison_note"] = (
                "with feedforward the ideal loop is the reference itself (no designed lag): "
                "every paper figure compares with errors_vs_reference_pct; errors_vs_ideal_pct "
                "is the compensation error against the feedforward loop's ideal response")
            notes = ["the max error against r is the one-sample reference gap at 50 us: the "
                     "feedforward takes the derivatives of the gap-free reference while the P "
                     "term sees the held sample, and the loop follows the trajectory, not the "
                     "hold (a*w*h = 0.126 % for that one sample)"]
        else:
            summary["comparison_note"] = (
                "nominal, disturbance and noise compare with errors_vs_ideal_pct (the "
                "compensation error); the paper's max (one sample at the reference gap at "
                "50 us) with reference_gap_spike_pct; errors_vs_reference_pct is dominated by "
                "the designed 2 w/wc tracking lag of the ideal loop at 20 kHz (--feedforward "
                "removes it)")
            notes = ["the gap spike is a*w*h of the reference for any controller: it confirms "
                     "the scenario, not the compensation"]
    elif with_ff and scenario.reference_gaps:
        notes.append("the max error against r includes the one-sample reference gaps: the "
                     "feedforward takes the derivatives of the gap-free reference while the P "
                     "term sees the held sample")
    if with_ff and ffo["source"] == "td":
        notes.append("the tracking differentiator differentiates the held sample too: its "
                     "derivatives kick at the gap (the u spike at 50 us grows as wd^2)"
                     if paper else "the tracking differentiator's derivatives kick at every "
                     "jump of the sampled reference (the u spike grows as wd^2)")
    if traits.limited and m.saturated_fraction > 0.5:
        notes.append(f"the amplifier saturates {100 * m.saturated_fraction:.3g} % of the time "
                     f"(limits {traits.limits_text()}): the loop is not in its linear regime "
                     "and the error figures measure saturation, not the design")
    summary["notes"] = notes
    summary = json_safe(summary)
    if args.out is not None:
        say(f"writing {args.out}/")
        summary["files"] = [str(p) for p in _write_out(args.out, res, scenario, design, summary,
                                                         traits, args.force)]
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(_text(summary))
    return 0
