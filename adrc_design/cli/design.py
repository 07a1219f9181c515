"""``adrc-design design``: the fastest LADRC that meets a target and every constraint.

The plant is a measured response (``--plant-frd``), a transfer function (``--plant-tf``) or the
plant of a case file (``--config``); the target is one of ``--phase-margin``, ``--ms``,
``--crossover`` or ``--noise-gain`` (:func:`adrc_design.specdesign.design_to_spec`). The free
bandwidth is ``wc`` with ``wo = k wc`` (``--k``, default 3) or with ``--wo`` fixed, or ``wo``
with ``--wc`` fixed; it is scanned within the range where every design number is valid.

Constraints that always apply (defaults: the tuner's): a decided, stable closed loop,
``--max-ms`` (2), ``--min-phase-margin`` (30 deg, at every gain crossover),
``--min-gain-margin`` (6 dB, both margins), ``--max-noise-gain`` (none), ``--max-wo-h`` (2),
and on a measured plant every crossover inside the measured range (``--allow-unmeasured`` lifts
it) and resolved by the data (``--allow-unresolved`` lifts it).

Rule: every root of the target in the range is found; of those meeting every constraint the
largest free bandwidth is taken (the fastest design); the others are listed (``--json``:
``alternatives``, each with its margins and the constraints it breaks).

``b0``: ``--b0`` when given; else identified from the measured response
(:func:`adrc_design.identify.identify_frd`; an untrusted identification is a stated failure),
the high-frequency gain of the transfer function, or the case file's ``[design] b0``.

Exit status, the same with and without ``--json``: 0 with a design meeting the target and
every constraint (printed with every margin; ``--json``: the keys of ``margins --json`` plus
``order``, ``b0``, ``wo``, ``wc``, ``target``, ``constraints``, ``alternatives``); 1 when no root
meets every constraint, the data cannot decide, or ``b0`` cannot be identified (one line on
stderr naming the broken constraint and the best achievable; ``--json`` prints
``{"met": false, ...}``); 2 for invalid input.
"""

from __future__ import annotations

import argparse
import math
import sys

__all__ = ["HELP", "CONSTRAINT_OPTIONS", "add_arguments", "run"]

HELP = ("Design the fastest LADRC that meets a specification (phase margin, Ms, crossover or "
        "noise gain) and every robustness constraint, on a measured or modelled plant.")

_TARGETS = (("phase_margin", "--phase-margin", "DEG", "headline (worst) phase margin in degrees"),
            ("ms", "--ms", "M", "sensitivity peak Ms = max |S| (> 1)"),
            ("crossover", "--crossover", "RAD_S", "headline gain-crossover frequency in rad/s"),
            ("noise_gain", "--noise-gain", "MAX_CS", "peak noise gain max |C S|"))

#: constraint (``Violation.name``) -> the option that sets or lifts it
CONSTRAINT_OPTIONS = {"ms": "--max-ms", "phase_margin": "--min-phase-margin",
                      "gain_margin": "--min-gain-margin", "noise_gain": "--max-noise-gain",
                      "measured": "--allow-unmeasured", "resolved": "--allow-unresolved"}

#: library parameter -> option, for the library's errors
_NAMES = {"k": "--k", "wo": "--wo", "wc": "--wc", "h": "--h", "b0": "--b0", "order": "--order",
          "search_range": "--range", "scan_points": "--scan-points",
          "max_ms": "--max-ms", "min_phase_margin_deg": "--min-phase-margin",
          "min_gain_margin_db": "--min-gain-margin", "max_noise_gain": "--max-noise-gain",
          "max_wo_h": "--max-wo-h", **{n: o for n, o, *_ in _TARGETS}}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``design`` verb.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The verb's sub-parser.

    Returns
    -------
    None
    """
    parser.description = (
        f"{HELP} Every root of the target in the scanned range is found; of those that meet "
        "every constraint the largest free bandwidth is taken (the fastest design), the others "
        "are listed. Exit 0: met; 1: no root meets every constraint or the data cannot decide "
        "(the broken constraint and the best achievable are named); 2: invalid input.")
    p = parser.add_argument_group("plant (one of)")
    x = p.add_mutually_exclusive_group(required=True)
    x.add_argument("--plant-frd", metavar="FILE", help="measured frequency response CSV")
    x.add_argument("--plant-tf", nargs=2, metavar=("NUM", "DEN"),
                   help="transfer function, comma-separated coefficients, highest power first")
    x.add_argument("--config", metavar="FILE", help="the plant (and defaults) of a case file")
    p.add_argument("--unstable-plant-poles", type=int, default=0, metavar="N",
                   help="unstable poles of the measured plant (0)")
    p.add_argument("--plant-integrators", type=int, default=0, metavar="N",
                   help="integrators of the measured plant (0)")
    t = parser.add_argument_group("target (one of)")
    y = t.add_mutually_exclusive_group(required=True)
    for name, opt, meta, text in _TARGETS:
        y.add_argument(opt, type=float, default=None, metavar=meta, dest=name, help=text)
    c = parser.add_argument_group(
        "constraints (always apply; defaults: the tuner's; a measured plant's margins must lie "
        "inside the measured range and be resolved by the data, its stability decided)")
    c.add_argument("--max-ms", type=float, default=None, metavar="M",
                   help="ceiling of Ms = max |S| (2; inf lifts it)")
    c.add_argument("--min-phase-margin", type=float, default=None, metavar="DEG",
                   help="smallest |PM| at every gain crossover, deg in [0, 180) (30)")
    c.add_argument("--min-gain-margin", type=float, default=None, metavar="DB",
                   help="every gain margin beyond +-DB (6)")
    c.add_argument("--max-noise-gain", type=float, default=None, metavar="MAX_CS",
                   help="ceiling of the noise-gain peak max |C S| (none)")
    c.add_argument("--max-wo-h", type=float, default=None, metavar="X",
                   help="ceiling of wo h of a discrete design, in (1e-15, 2] (2); the scan "
                        "stays below it")
    c.add_argument("--allow-unmeasured", action="store_true",
                   help="accept crossovers outside the measured range")
    c.add_argument("--allow-unresolved", action="store_true",
                   help="accept margins the data do not resolve (stability must still be "
                        "decided)")
    b = parser.add_argument_group("bandwidths (default: k = wo/wc = 3, wc solved for)")
    z = b.add_mutually_exclusive_group()
    z.add_argument("--k", type=float, default=None,
                   help="hold wo = k wc, solve for wc (k in [0.1, 1000])")
    z.add_argument("--wo", type=float, default=None, help="fix wo (rad/s), solve for wc")
    z.add_argument("--wc", type=float, default=None, help="fix wc (rad/s), solve for wo")
    parser.add_argument("--range", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                        help="scan range of the free bandwidth in rad/s, within the range where "
                             "every design number is valid (default: from the plant)")
    parser.add_argument("--scan-points", type=int, default=None, metavar="N",
                        help="points of the initial scan, 4 ... 400 (default: 6 a decade)")
    parser.add_argument("--h", type=float, default=None,
                        help="sample time in s of a discrete design (default: continuous)")
    parser.add_argument("--b0", type=float, default=None,
                        help="gain estimate (default: identified from the plant)")
    parser.add_argument("--order", type=int, default=None, metavar="N",
                        help="LADRC order n (default: identified, or 2)")
    parser.add_argument("--p-on", choices=("estimate", "measured"), default="estimate",
                        help="P term on the estimate z1 or on the measured y (estimate)")
    parser.add_argument("--extra-delay", type=int, default=0, metavar="SAMPLES",
                        help="samples of computation delay (discrete designs; 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _positive(name, v, *, allow_none=True):
    if v is None and allow_none:
        return
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be finite and > 0, got {v}")


def _check(args):
    """Refuse bad options before any work; (target, value, constraints)."""
    from adrc_design.limits import MAX_ORDER, shown
    from adrc_design.specdesign import DesignConstraints

    from .margins import check_extra_delay, check_plant_counts

    target = next(name for name, *_ in _TARGETS if getattr(args, name) is not None)
    value = getattr(args, target)
    opt = _NAMES[target]
    _positive(opt, value, allow_none=False)
    if target == "ms" and value <= 1:
        raise ValueError(f"--ms must be > 1 (max |S| >= 1 for a loop that rolls off), got {value}")
    if target == "phase_margin" and value >= 180:
        raise ValueError(f"--phase-margin must be in (0, 180) deg, got {value}")
    for name in ("wo", "wc", "h"):
        _positive(f"--{name}", getattr(args, name))
    if args.k is not None and not (math.isfinite(args.k) and 0.1 <= args.k <= 1000):
        raise ValueError(f"--k must be in [0.1, 1000] (wo = k wc; wc/wo in [0.001, 10]), got "
                         f"{args.k:g}")
    if args.b0 is not None and not (math.isfinite(args.b0) and args.b0 != 0):
        raise ValueError(f"--b0 must be finite and non-zero, got {args.b0}")
    if args.order is not None and not 1 <= args.order <= MAX_ORDER:
        raise ValueError(f"--order must be an integer in [1, {MAX_ORDER}], got "
                         f"{shown(args.order)}")
    if args.range is not None:
        lo, hi = args.range
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise ValueError(f"--range must satisfy 0 < LO < HI (rad/s), got {lo:g} {hi:g}")
    if args.scan_points is not None and not 4 <= args.scan_points <= 400:
        raise ValueError(f"--scan-points must be an integer in [4, 400], got "
                         f"{shown(args.scan_points)}")
    check_extra_delay(args.extra_delay)
    if args.extra_delay and args.h is None and args.config is None:
        raise ValueError("--extra-delay needs a discrete design (give --h)")
    # a case file's plant may be measured: its counts are bounded, not refused
    check_plant_counts(args, measured=args.config is not None or None)
    cons = DesignConstraints.from_options(
        _NAMES, max_ms=args.max_ms, min_phase_margin_deg=args.min_phase_margin,
        min_gain_margin_db=args.min_gain_margin, max_noise_gain=args.max_noise_gain,
        max_wo_h=args.max_wo_h, require_measured=not args.allow_unmeasured,
        require_resolved=not args.allow_unresolved)
    return target, value, cons


def _plant(args):
    """(plant, description, config or None)."""
    if args.plant_frd is not None:
        from adrc_design.measured import load_frd

        data = load_frd(args.plant_frd)
        return data, "measured " + data.describe(), None
    if args.plant_tf is not None:
        from types import SimpleNamespace

        from .margins import _plant as tf_plant

        plant, desc = tf_plant(SimpleNamespace(plant_tf=args.plant_tf, b=None), None)
        return plant, desc, None
    from adrc_design.config import load_config

    cfg = load_config(args.config)
    return cfg.plant.lti(cfg.design), cfg.plant.description, cfg


def _broken_text(violations) -> str:
    return "; ".join(f"{v.text} ({CONSTRAINT_OPTIONS[v.name]})" if v.name in CONSTRAINT_OPTIONS
                     else v.text for v in violations)


def _candidate_lines(cands, free) -> list[str]:
    lines = []
    for c in cands:
        what = ("meets every constraint" if c.meets else "breaks " + _broken_text(c.violations))
        lines.append(f"  {free} = {c.x:.6g} rad/s (wo = {c.design.wo:.6g}, wc = "
                     f"{c.design.wc:.6g}; achieved {c.achieved:.6g}): {what}")
    return lines


def run(args) -> int:
    """Design to the target and print the design with all its margins.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options of :func:`add_arguments`.

    Returns
    -------
    int
        0 (met), 1 (not met, the data cannot decide, or b0 cannot be identified).

    Raises
    ------
    ValueError
        Invalid options, a malformed file, or a plant whose relative degree differs from the
        order when b0 is taken from its transfer function.
    """
    import json
    import warnings

    from adrc_design.identify import identify_frd
    from adrc_design.specdesign import (
        SELECTION_RULE,
        SpecificationNotMetError,
        design_to_spec,
        high_frequency_gain,
        is_frd,
    )

    from .margins import _notes, plant_text

    target, value, cons = _check(args)
    plant, desc, cfg = _plant(args)
    ident = None
    order = args.order
    upp, pint = args.unstable_plant_poles, args.plant_integrators
    names = dict(_NAMES)
    if cfg is not None:
        order = order or int(cfg.design.order)
        upp = upp or int(cfg.plant.params.get("unstable_plant_poles", 0))
        pint = pint or int(cfg.plant.params.get("plant_integrators", 0))
    if args.b0 is not None:
        b0, b0_source = float(args.b0), "given"
        order = order or 2
    elif cfg is not None:
        b0, b0_source = float(cfg.design.b0), f"[design] b0 of {args.config}"
        names["b0"] = "[design] b0"
    elif is_frd(plant):
        ident = identify_frd(plant, order=order)
        if not ident.trusted:
            msg = (f"b0 cannot be identified ({ident.what} cannot be trusted: "
                   f"{'; '.join(ident.reasons)}); give --b0")
            if args.json:
                print(json.dumps({"met": False, "undecided": False, "message": msg,
                                  "plant": desc, "identification": ident.to_dict()},
                                 allow_nan=False))
            print(f"adrc-design design: error: {msg}", file=sys.stderr)
            return 1
        b0, order = float(ident.b), int(ident.order)
        b0_source = "identified from the frequency response"
        names["b0"] = "b0 (identified)"
    else:
        order = order or 2
        b0 = high_frequency_gain(plant, order)
        b0_source = "high-frequency gain of the transfer function"
        names["b0"] = "b0 (the plant's high-frequency gain)"
    h = args.h
    if h is None and cfg is not None:
        h = cfg.design.h
        names["h"] = "[design] h"
    head = {"plant": desc, "b0_source": b0_source, "order": order, "b0": b0,
            "identification": None if ident is None else ident.to_dict()}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = design_to_spec(plant, b0=b0, order=order, target=target, value=value,
                                 k=args.k, wo=args.wo, wc=args.wc, h=h, p_on=args.p_on,
                                 extra_delay=args.extra_delay, unstable_plant_poles=upp,
                                 plant_integrators=pint,
                                 search_range=None if args.range is None else tuple(args.range),
                                 scan_points=args.scan_points, constraints=cons, names=names)
    except SpecificationNotMetError as exc:
        opts = sorted({CONSTRAINT_OPTIONS[v.name] for v in exc.violations
                       if v.name in CONSTRAINT_OPTIONS})
        line = str(exc) + (f" (options: {', '.join(opts)})" if opts else "")
        if args.json:
            print(json.dumps({**exc.to_dict(), **head, "message": line}, allow_nan=False))
        elif exc.candidates:
            print(f"roots of the target ({len(exc.candidates)}), none meeting every "
                  "constraint:")
            print("\n".join(_candidate_lines(exc.candidates, exc.free)))
        print(f"adrc-design design: error: {line}", file=sys.stderr)
        return 1
    d, m = res.design, res.margins
    notes = _notes(m, d, plant)
    if args.json:
        out = res.to_dict()
        out["met"] = True
        out["notes"] = notes
        out["design"] = {**d.to_dict(), "extra_delay": args.extra_delay}
        out.update({k: v for k, v in head.items() if k not in ("order", "b0")})
        print(json.dumps(out, allow_nan=False))
        return 0
    label = _NAMES[target]
    print(f"target {label.lstrip('-')} = {value:g}: met with {res.free} = "
          f"{getattr(d, res.free):.6g} rad/s (achieved {res.achieved:.6g})")
    print(f"constraints: {cons.describe(measured=is_frd(plant), discrete=h is not None)}")
    print(f"rule: {SELECTION_RULE}")
    if res.alternatives:
        print(f"other roots ({len(res.alternatives)}):")
        print("\n".join(_candidate_lines(res.alternatives, res.free)))
    print(f"b0 = {b0:.6g} ({b0_source})")
    print(plant_text(m, d, desc, notes))
    return 0
