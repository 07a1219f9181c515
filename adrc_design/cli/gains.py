"""``adrc-design gains``: the LADRC gains of one design (the paper's tuning by default)."""

from __future__ import annotations

import argparse
import json
import math

__all__ = ["HELP", "add_arguments", "run", "gains_dict"]

HELP = "print the observer and controller gains of an LADRC design (paper tuning by default)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``gains`` verb."""
    # the allowed values without numpy: every verb's --help builds this parser
    from .._validation import CONTROLLER_TUNINGS, P_ON_VARIANTS
    from ..paper import constants as paper

    parser.add_argument("--order", type=int, default=paper.ORDER, metavar="N",
                        help="plant order n >= 1 (default: %(default)s)")
    parser.add_argument("--b0", type=float, default=paper.B, metavar="B",
                        help="high-frequency gain estimate, nonzero (default: %(default)g)")
    parser.add_argument("--wo", type=float, default=paper.WO, metavar="W",
                        help="observer bandwidth in rad/s, > 0 (default: %(default)g)")
    parser.add_argument("--wc", type=float, default=None, metavar="W",
                        help="controller bandwidth in rad/s, > 0 (default: wo/3, the paper's rule)")
    parser.add_argument("--h", type=float, default=None, metavar="H",
                        help="sample time in s, > 0: adds the discrete current/predictive "
                             "estimator gains (default: continuous only)")
    parser.add_argument("--p-on", choices=P_ON_VARIANTS, default="estimate",
                        help="P term on the estimate z1 or the measured y (default: %(default)s)")
    parser.add_argument("--controller-tuning", choices=CONTROLLER_TUNINGS, default="continuous",
                        help="continuous: k from (s + wc)^n (default); discrete (needs --h): k "
                             "placing every pole of the sampled ideal loop at exp(-wc h)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def _poles(values) -> list:
    """Real poles as floats; if any is complex, all as [re, im] pairs (JSON has no complex)."""
    arr = list(values)
    if all(complex(v).imag == 0.0 for v in arr):
        return [float(complex(v).real) for v in arr]
    return [[complex(v).real, complex(v).imag] for v in arr]


def gains_dict(design) -> dict:
    """The JSON payload of ``adrc-design gains`` for a design.

    Keys: ``order, b0, wo, wc, k_ratio, p_on, controller_tuning, beta, k,
    feedforward_gains, observer_poles, controller_poles`` and, for a discrete design, ``h,
    beta_current, beta_predictive, observer_poles_z, controller_poles_z`` (the sampled ideal
    loop with the design's ``k``; floats when all real, else ``[re, im]`` pairs) and
    ``controller_pole_z_target`` (``exp(-wc h)``, where the discrete tuning puts them).

    Parameters
    ----------
    design : LADRCDesign
        The design to describe.

    Returns
    -------
    dict
        JSON-ready.
    """
    out = {
        "order": design.order,
        "b0": design.b0,
        "wo": design.wo,
        "wc": design.wc,
        "k_ratio": design.k_ratio,
        "p_on": design.p_on,
        "controller_tuning": design.controller_tuning,
        "beta": design.beta.tolist(),
        "k": design.k.tolist(),
        "feedforward_gains": design.feedforward_gains.tolist(),
        "observer_poles": design.observer_poles.tolist(),
        "controller_poles": design.controller_poles.tolist(),
    }
    if design.h is not None:
        out.update(
            h=design.h,
            beta_current=design.beta_current.tolist(),
            beta_predictive=design.beta_predictive.tolist(),
            observer_poles_z=design.observer_poles_z.tolist(),
            controller_poles_z=_poles(design.controller_poles_z),
            controller_pole_z_target=design.controller_pole_z_target,
        )
    return out


def _fmt(v) -> str:
    if isinstance(v, list):
        return f"{v[0]:.6g}{v[1]:+.6g}j"
    return f"{v:.6g}"


def _table(g: dict) -> str:
    n = g["order"]
    lines = [
        f"LADRC design: order {n}, P term on {g['p_on']}, {g['controller_tuning']} controller gains"
        + (f", sampled at h = {g['h']:.6g} s" if "h" in g else ", continuous"),
        f"  b0 = {g['b0']:.6g}   wo = {g['wo']:.6g} rad/s   wc = {g['wc']:.6g} rad/s   "
        f"wo/wc = {g['k_ratio']:.6g}",
        "",
    ]
    cols = ["i", "beta_i (ESO)", "k_i (control)"]
    if "h" in g:
        cols += ["beta_current_i", "beta_predictive_i"]
    rows = []
    for i in range(n + 1):
        row = [str(i + 1), _fmt(g["beta"][i]), _fmt(g["k"][i]) if i < n else "-"]
        if "h" in g:
            row += [_fmt(g["beta_current"][i]), _fmt(g["beta_predictive"][i])]
        rows.append(row)
    widths = [max(len(c), *(len(r[j]) for r in rows)) for j, c in enumerate(cols)]
    lines.append("  " + "  ".join(c.rjust(w) for c, w in zip(cols, widths)))
    for r in rows:
        lines.append("  " + "  ".join(c.rjust(w) for c, w in zip(r, widths)))
    lines.append("")
    lines.append(f"  observer poles: -wo x {n + 1}; controller poles: -wc x {n}")
    lines.append("  feedforward (coefficients of r, r', ..., r^(n) in b0 u): "
                 + ", ".join(_fmt(c) for c in g["feedforward_gains"]))
    if "h" in g:
        lines.append(f"  z-plane observer poles: exp(-wo h) = {g['observer_poles_z'][0]:.9g} x {n + 1}")
        lines.append("  z-plane controller poles (sampled ideal loop): "
                     + ", ".join(_fmt(p) for p in g["controller_poles_z"])
                     + f"  [exp(-wc h) = {g['controller_pole_z_target']:.9g}]")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Print the gains; invalid values raise ValueError/TypeError (exit 2, one line)."""
    from ..paper import constants as paper
    from ._common import design_from_options

    if args.wc is None and not (math.isfinite(args.wo) and args.wo > 0):
        # name the given option rather than the derived wc
        raise ValueError(f"wo must be a finite float > 0, got {args.wo}")
    if args.wc is not None:
        wc = args.wc
    elif args.wo == paper.WO:
        wc = paper.WC  # exactly 4e7/9, as paper_design()
    else:
        wc = None  # the design's rule wc = wo / 3
    if args.controller_tuning == "discrete" and args.h is None:
        raise ValueError("--controller-tuning discrete needs --h (the sample time in s, > 0)")
    design = design_from_options(order=args.order, b0=args.b0, wo=args.wo, wc=wc, h=args.h,
                                 p_on=args.p_on, controller_tuning=args.controller_tuning)
    g = gains_dict(design)
    notes = []
    if design.h is not None and design.wo * design.h > 1.0:
        # the same caution margins gives: the sampled observer is far from its continuous design
        notes.append(f"wo*h = {design.wo * design.h:.3g} > 1: the sampled observer is far from "
                     "its continuous design (the paper samples two decades faster)")
    g["notes"] = notes
    if args.json:
        print(json.dumps(g))
    else:
        print(_table(g))
        for n in notes:
            print(f"note: {n}")
    return 0
