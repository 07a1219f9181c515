"""``adrc-design design``: the LADRC bandwidth that meets one frequency-domain target.

The plant is a measured response (``--plant-frd``), a transfer function (``--plant-tf``) or the
plant of a case file (``--config``); the target is one of ``--phase-margin``, ``--ms``,
``--crossover`` or ``--noise-gain`` (:func:`adrc_design.specdesign.design_to_spec`). The free
bandwidth is ``wc`` with ``wo = k wc`` (``--k``, default 3) or with ``--wo`` fixed, or ``wo``
with ``--wc`` fixed.

``b0``: ``--b0`` when given; else identified from the measured response
(:func:`adrc_design.identify.identify_frd`; an untrusted identification is a stated failure),
the high-frequency gain of the transfer function, or the case file's ``[design] b0``.

Exit status: 0 with a design meeting the target (printed with every margin; ``--json``: the
keys of ``margins --json`` plus ``order``, ``b0``, ``wo``, ``wc``); 1 when the target cannot be
met (one line: the best achievable value and where) or ``b0`` cannot be identified; 2 for
invalid input.
"""

from __future__ import annotations

import argparse
import math
import sys

__all__ = ["HELP", "add_arguments", "run"]

HELP = ("Design an LADRC to a specification (phase margin, Ms, crossover or noise gain) on a "
        "measured or modelled plant.")

_TARGETS = (("phase_margin", "--phase-margin", "DEG", "headline phase margin in degrees"),
            ("ms", "--ms", "M", "sensitivity peak Ms = max |S| (> 1)"),
            ("crossover", "--crossover", "RAD_S", "gain-crossover frequency in rad/s"),
            ("noise_gain", "--noise-gain", "MAX_CS", "peak noise gain max |C S|"))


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
    b = parser.add_argument_group("bandwidths (default: k = wo/wc = 3, wc solved for)")
    z = b.add_mutually_exclusive_group()
    z.add_argument("--k", type=float, default=None, help="hold wo = k wc, solve for wc")
    z.add_argument("--wo", type=float, default=None, help="fix wo (rad/s), solve for wc")
    z.add_argument("--wc", type=float, default=None, help="fix wc (rad/s), solve for wo")
    parser.add_argument("--range", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                        help="scan range of the free bandwidth in rad/s (default: from the plant)")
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
    """Refuse bad options before any work."""
    target = next(name for name, *_ in _TARGETS if getattr(args, name) is not None)
    value = getattr(args, target)
    opt = dict((n, o) for n, o, *_ in _TARGETS)[target]
    _positive(opt, value, allow_none=False)
    if target == "ms" and value <= 1:
        raise ValueError(f"--ms must be > 1 (max |S| >= 1 for a loop that rolls off), got {value}")
    if target == "phase_margin" and value >= 180:
        raise ValueError(f"--phase-margin must be in (0, 180) deg, got {value}")
    for name in ("k", "wo", "wc", "h"):
        _positive(f"--{name}", getattr(args, name))
    if args.b0 is not None and not (math.isfinite(args.b0) and args.b0 != 0):
        raise ValueError(f"--b0 must be finite and non-zero, got {args.b0}")
    if args.order is not None and not 1 <= args.order <= 8:
        raise ValueError(f"--order must be an integer in [1, 8], got {args.order}")
    if args.range is not None:
        lo, hi = args.range
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise ValueError(f"--range must satisfy 0 < LO < HI (rad/s), got {lo} {hi}")
    if args.extra_delay < 0:
        raise ValueError(f"--extra-delay must be an integer >= 0, got {args.extra_delay}")
    if args.extra_delay and args.h is None:
        raise ValueError("--extra-delay needs a discrete design (give --h)")
    for opt, v in (("--unstable-plant-poles", args.unstable_plant_poles),
                   ("--plant-integrators", args.plant_integrators)):
        if v < 0:
            raise ValueError(f"{opt} must be an integer >= 0, got {v}")
    return target, value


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


def run(args) -> int:
    """Design to the target and print the design with all its margins.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options of :func:`add_arguments`.

    Returns
    -------
    int
        0 (met), 1 (cannot be met, or b0 cannot be identified).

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
        SpecificationNotMetError,
        design_to_spec,
        high_frequency_gain,
        is_frd,
    )

    from .margins import _notes, plant_text

    target, value = _check(args)
    if args.config is None and (args.plant_integrators or args.unstable_plant_poles) \
            and args.plant_frd is None:
        raise ValueError("--unstable-plant-poles / --plant-integrators apply to a measured "
                         "plant only")
    plant, desc, cfg = _plant(args)
    ident = None
    order = args.order
    upp, pint = args.unstable_plant_poles, args.plant_integrators
    if cfg is not None:
        order = order or int(cfg.design.order)
        upp = upp or int(cfg.plant.params.get("unstable_plant_poles", 0))
        pint = pint or int(cfg.plant.params.get("plant_integrators", 0))
    if args.b0 is not None:
        b0, b0_source = float(args.b0), "given"
        order = order or 2
    elif cfg is not None:
        b0, b0_source = float(cfg.design.b0), f"[design] b0 of {args.config}"
    elif is_frd(plant):
        ident = identify_frd(plant, order=order)
        if not ident.trusted:
            print(f"adrc-design design: error: b0 cannot be identified ({ident.what} cannot be "
                  f"trusted: {'; '.join(ident.reasons)}); give --b0", file=sys.stderr)
            return 1
        b0, order = float(ident.b), int(ident.order)
        b0_source = "identified from the frequency response"
    else:
        order = order or 2
        b0 = high_frequency_gain(plant, order)
        b0_source = "high-frequency gain of the transfer function"
    h = args.h if args.h is not None else (None if cfg is None else cfg.design.h)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = design_to_spec(plant, b0=b0, order=order, target=target, value=value,
                                 k=args.k, wo=args.wo, wc=args.wc, h=h, p_on=args.p_on,
                                 extra_delay=args.extra_delay, unstable_plant_poles=upp,
                                 plant_integrators=pint,
                                 search_range=None if args.range is None else tuple(args.range))
    except SpecificationNotMetError as exc:
        if args.json:
            best = None if exc.best is None else exc.best.to_dict()
            print(json.dumps({"met": False, "message": str(exc), "target": {
                "name": exc.target, "value": exc.value, "best_value": exc.best_value,
                "best_at_rad_s": exc.best_at, "free": exc.free}, "best": best},
                allow_nan=False))
        print(f"adrc-design design: error: {exc}", file=sys.stderr)
        return 1
    d, m = res.design, res.margins
    notes = _notes(m, d, plant)
    if args.json:
        out = res.to_dict()
        out["met"] = True
        out["notes"] = notes
        out["design"] = {**d.to_dict(), "extra_delay": args.extra_delay}
        out["plant"] = desc
        out["b0_source"] = b0_source
        out["identification"] = None if ident is None else ident.to_dict()
        print(json.dumps(out, allow_nan=False))
        return 0
    label = dict((n, o) for n, o, *_ in _TARGETS)[target]
    print(f"target {label.lstrip('-')} = {value:g}: met with {res.free} = "
          f"{getattr(d, res.free):.6g} rad/s (achieved {res.achieved:.6g})")
    print(f"b0 = {b0:.6g} ({b0_source})")
    print(plant_text(m, d, desc, notes))
    return 0
