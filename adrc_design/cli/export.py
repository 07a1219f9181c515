"""``adrc-design export``: C99 code of a discrete LADRC design (double, float or fixed point).

Writes ``PREFIX.h`` and ``PREFIX.c`` into ``--out`` atomically (:mod:`adrc_design.outputs`: a
folder that holds other files, such as a firmware source tree, needs ``--force``, which keeps
them). ``--out`` is checked before any work.

The design and its case:

* ``--config FILE``: the file's case; its design, each design option given replacing one of
  its numbers (a new ``--h`` resamples its scenario).
* without it, the design options (the paper's tuning by default; ``--h`` required). When they
  give the paper's design, the case is the paper's (its piezo stage and scenario at ``--h``);
  other numbers have no case: the check runs on the design's own model.

Before writing, the precision is checked (:func:`adrc_design.export.precision.check_precision`:
the quantized closed-loop poles and the error figures against double). The figures are
measured on the case's own closed loop (:class:`adrc_design.studies.wordlength.CaseLoop`: its
model and scenario, the word-length study's loop), or, for design numbers without a case, on
the design's own model ``b0/s^n`` (:class:`adrc_design.export.precision.ChainLoop`). A precision
that cannot hold the design is refused with exit 1, naming the smallest adequate word length or
precision; ``--accept-precision-loss`` writes it anyway, with the finding in the header.

The output limits are ``--u-min``/``--u-max``; a side not given is the amplifier limit of the
case's model (no limit for numbers without a case). The case's closed loop feeds the observer what its
amplifier applied, so the check on a case needs limits that act as the amplifier's on its double
run (those limits, or limits it never reaches): other limits are refused (exit 2), naming the
amplifier's.

For ``--precision fixed`` the Q formats come from the signal ranges of the case's closed loop
(for numbers without a case: of the paper scenario's closed loop run with this design), or from
``--ranges``, with ``--headroom-bits`` of headroom.
"""

from __future__ import annotations

import argparse
import math

from ..limits import MAX_ORDER

__all__ = ["HELP", "add_arguments", "run", "MAX_ORDER"]

HELP = "write C99 code (PREFIX.h, PREFIX.c) of a discrete LADRC design: double, float or fixed point"
#: how the library's parameters are called on this command line
_NAMES = {"ranges": "--ranges", "u_min": "--u-min", "u_max": "--u-max", "word_bits": "--word-bits"}
#: at most this many samples in the closed loop that records the default ranges
_MAX_RANGE_STEPS = 5_000_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``export`` verb.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The verb's sub-parser.

    Returns
    -------
    None
    """
    from .._validation import P_ON_VARIANTS  # without numpy (every verb's --help)
    from ..paper import constants as paper

    parser.add_argument("--lang", choices=("c",), required=True, help="target language (c)")
    parser.add_argument("--config", metavar="FILE", default=None,
                        help="TOML file of the case: its [design] (the options below replace "
                             "its numbers), and its plant model and scenario for the precision "
                             "check and the fixed-point ranges")
    g = parser.add_argument_group("design (defaults: --config's design, else the paper's tuning)")
    g.add_argument("--order", type=int, default=None, metavar="N",
                   help=f"plant order, 1 <= N <= {MAX_ORDER} ({paper.ORDER})")
    g.add_argument("--b0", type=float, default=None, metavar="B",
                   help="gain estimate b0, finite and nonzero (1.78e10)")
    g.add_argument("--wo", type=float, default=None, metavar="W",
                   help="observer bandwidth in rad/s, > 0 (4e7/3)")
    g.add_argument("--wc", type=float, default=None, metavar="W",
                   help="controller bandwidth in rad/s, > 0 (default wo/3, the paper's rule)")
    g.add_argument("--p-on", choices=P_ON_VARIANTS, default=None,
                   help="P term on the estimate z1 or the measured y (estimate)")
    g.add_argument("--h", type=float, default=None, metavar="H",
                   help="sample time in s, > 0 (required without --config; the paper's 100 MHz "
                        "is 1e-8)")
    g.add_argument("--u-min", type=float, default=None, metavar="U",
                   help="lower output limit (default: the case's amplifier limit; none for "
                        "design numbers without a case)")
    g.add_argument("--u-max", type=float, default=None, metavar="U",
                   help="upper output limit (default: as --u-min)")
    o = parser.add_argument_group("output")
    o.add_argument("--out", required=True, metavar="DIR",
                   help="directory for PREFIX.h and PREFIX.c (created if missing)")
    from ..outputs import FORCE_HELP

    o.add_argument("--force", action="store_true", help=FORCE_HELP)
    o.add_argument("--prefix", default="adrc", metavar="NAME",
                   help="C identifier of the files, type and functions (%(default)s)")
    o.add_argument("--precision", choices=("double", "float", "fixed"), default="double",
                   help="arithmetic of the code (%(default)s)")
    f = parser.add_argument_group("fixed point (--precision fixed)")
    f.add_argument("--word-bits", type=int, default=None, metavar="W",
                   help="word length, 16 <= W <= 64 (32)")
    f.add_argument("--headroom-bits", type=int, default=None, metavar="B",
                   help="integer bits above the signal ranges, 0 <= B <= 16 (2)")
    f.add_argument("--ranges", default=None, metavar="P,Z2,...,U",
                   help="signal ranges instead of the case's closed loop: position (r, y, z1), "
                        "z2 ... z{n+1}, u (covering the control law's terms), comma-separated, > 0")
    parser.add_argument("--accept-precision-loss", action="store_true",
                        help="write the code even when the precision check finds that the "
                             "precision cannot hold the design (the finding goes in the header)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _finite(name: str, v: float, *, positive: bool = False, nonzero: bool = False) -> float:
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    if positive and not v > 0:
        raise ValueError(f"{name} must be a finite float > 0, got {v}")
    if nonzero and v == 0:
        raise ValueError(f"{name} must be finite and nonzero, got {v}")
    return v


def _parse_ranges(text: str, order: int):
    from ..export.fixed import SignalRanges

    parts = [t.strip() for t in str(text).split(",")]
    want = order + 2
    if len(parts) != want:
        raise ValueError(f"--ranges needs {want} comma-separated values for order {order} "
                         f"(position, {', '.join(f'z{i}' for i in range(2, order + 2))}, u), "
                         f"got {len(parts)}")
    vals = []
    for t in parts:
        try:
            v = float(t)
        except ValueError:
            raise ValueError(f"--ranges must be comma-separated numbers, got {text!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"--ranges values must be finite and > 0, got {text!r}")
        vals.append(v)
    return SignalRanges(vals[0], tuple(vals[1:-1]), vals[-1], source="given (--ranges)")


def _design_and_case(args, *, h, b0, wo, wc):
    """The design of the options and its case (None: numbers without a case).

    With ``--config`` the file's case, its design's numbers replaced by the options given; without,
    the options (the paper's tuning by default), whose case is the paper's when they give its
    design.
    """
    from ..paper import constants as paper
    from ..paper import paper_case, paper_design
    from ._common import design_from_options

    given = {k: v for k, v in (("order", args.order), ("b0", b0), ("wo", wo), ("wc", wc),
                               ("h", h), ("p_on", args.p_on)) if v is not None}
    if args.config is not None:
        from ..config import load_config

        case = load_config(args.config).case
        fields = case.design.to_dict()
        if "wo" in given and "wc" not in given:
            fields["wc"] = None  # wo/3, the rule without a case too
        fields.update(given)
        design = design_from_options(**fields)
        if design.to_dict() != case.design.to_dict():
            try:
                case = case.with_design(design)
            except ValueError as exc:  # only a new h resamples the scenario
                raise ValueError(f"--h: the case's scenario cannot be sampled at it: {exc}") from None
        return design, case
    if h is None:
        raise ValueError("--h is required without --config (the sample time in s, > 0; the "
                         "paper's 100 MHz is 1e-8)")
    fields = {"order": paper.ORDER, "b0": paper.B, "wo": paper.WO, "wc": None, "h": h,
              "p_on": "estimate", **given}
    if fields["wc"] is None and fields["wo"] == paper.WO:
        fields["wc"] = paper.WC  # exactly 4e7/9, as paper_design()
    design = design_from_options(**fields)
    try:  # the paper's case when these are its numbers, and its scenario fits h
        return design, (paper_case().with_design(design)
                        if design.to_dict() == paper_design(h=h).to_dict() else None)
    except ValueError:
        return design, None


def _check_case(case, args) -> None:
    """Before any work: the case can give the check its closed loop."""
    where = "--config" if args.config is not None else "the paper's case"
    try:
        case.require_model()
    except ValueError as exc:
        raise ValueError(f"{where}: {exc} (the precision check runs its closed loop; "
                         "--precision double needs none)") from None
    n = case.scenario.n_steps
    if n > _MAX_RANGE_STEPS:
        raise ValueError(f"{where}: the case's scenario has {n} samples, more than the check's "
                         f"{_MAX_RANGE_STEPS}")


def _case_loop(case, u_min, u_max, args, say):
    """The check's loop on the case (its double run recorded once)."""
    from ..errors import InvalidParameterError
    from ..studies.wordlength import CaseLoop

    say(f"recording the closed loop of the case {case.name!r} ({case.scenario.n_steps} steps)")
    try:
        return CaseLoop(case, u_limits=(u_min, u_max))
    except InvalidParameterError as exc:
        opt = ("--u-min, --u-max" if str(exc).startswith("u_limits") else
               "--config" if args.config is not None else "the paper's case")
        raise InvalidParameterError(f"{opt}: {exc}") from None


def _paper_ranges(design, u_min, u_max, say):
    """Signal ranges of design numbers without a case: the paper scenario's closed loop."""
    from sim.closed_loop import SimulationDivergedError

    from ..export.fixed import signal_ranges
    from ..paper import paper_case, paper_scenario
    from sim.scenario import format_time

    from ..studies.wordlength import record_closed_loop

    why = (f"--precision fixed without --ranges records the signal ranges on the paper "
           f"scenario's closed loop at --h {design.h!r}")
    try:
        case = paper_case().with_design(design)
    except ValueError:
        lasts = format_time(paper_scenario().duration, ascii=True)
        raise ValueError(f"{why}, which that sample time does not fit (the scenario lasts "
                         f"{lasts}): give --ranges") from None
    scenario = case.scenario
    if scenario.n_steps > _MAX_RANGE_STEPS or scenario.n_steps < 100:
        raise ValueError(f"{why}: {scenario.n_steps} samples, outside 100 ... {_MAX_RANGE_STEPS}: "
                         "give --ranges")
    say(f"recording signal ranges on the paper's closed loop ({scenario.n_steps} steps)")
    try:
        rec = record_closed_loop(case)
    except SimulationDivergedError as exc:
        raise ValueError(f"the design does not stabilize the paper's plant, so it gives no "
                         f"default ranges ({exc}): give --ranges") from None
    lasts = format_time(scenario.duration, ascii=True)
    return signal_ranges(design, rec.r, rec.y, u_min=u_min, u_max=u_max,
                         source=f"paper scenario, {lasts} closed loop")


def run(args: argparse.Namespace) -> int:
    """Generate and write the code; print the files (or one JSON object).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options of :func:`add_arguments`.

    Returns
    -------
    int
        0 on success.

    Raises
    ------
    ValueError
        An option out of range (the message names it); ``--out`` not usable.
    TypeError
        A value of the wrong type.
    """
    import json
    import sys

    from ..export.c import check_out_dir, check_prefix, generate_c, write_c

    def say(msg):
        if not args.quiet:
            print(f"export: {msg}", file=sys.stderr, flush=True)

    check_out_dir(args.out, force=args.force)  # before any work
    try:
        check_prefix(args.prefix)
    except ValueError as exc:
        raise ValueError(f"--prefix: {exc}") from None
    if args.order is not None and not 1 <= args.order <= MAX_ORDER:
        raise ValueError(f"--order must be an int in [1, {MAX_ORDER}] (the toolkit's documented "
                         f"range), got {args.order}")
    h = None if args.h is None else _finite("--h", args.h, positive=True)
    b0 = None if args.b0 is None else _finite("--b0", args.b0, nonzero=True)
    wo = None if args.wo is None else _finite("--wo", args.wo, positive=True)
    wc = None if args.wc is None else _finite("--wc", args.wc, positive=True)
    u_min = None if args.u_min is None else _finite("--u-min", args.u_min)
    u_max = None if args.u_max is None else _finite("--u-max", args.u_max)
    if u_min is not None and u_max is not None and not u_min < u_max:
        raise ValueError(f"--u-min must be < --u-max, got {u_min} and {u_max}")
    fixed = args.precision == "fixed"
    for opt, val in (("--word-bits", args.word_bits), ("--headroom-bits", args.headroom_bits),
                     ("--ranges", args.ranges)):
        if val is not None and not fixed:
            raise ValueError(f"{opt} applies to --precision fixed only")
    W = 32 if args.word_bits is None else args.word_bits
    if not 16 <= W <= 64:
        raise ValueError(f"--word-bits must be an int in [16, 64], got {W}")
    hb = 2 if args.headroom_bits is None else args.headroom_bits
    if not 0 <= hb <= 16:
        raise ValueError(f"--headroom-bits must be an int in [0, 16], got {hb}")

    design, case = _design_and_case(args, h=h, b0=b0, wo=wo, wc=wc)
    given_ranges = None if args.ranges is None else _parse_ranges(args.ranges, design.order)
    defaulted = case is not None and case.model is not None and (u_min is None or u_max is None)
    if defaulted:
        from ..studies.wordlength import amplifier_limits

        amp = amplifier_limits(case.model)
        u_min = amp[0] if u_min is None else u_min
        u_max = amp[1] if u_max is None else u_max
        if not (u_min is None or u_max is None or u_min < u_max):
            raise ValueError(f"--u-min/--u-max: [{u_min}, {u_max}] with the amplifier limits of "
                             f"the case {case.name!r} ({amp[0]}, {amp[1]}) is empty: give both")
    from ..errors import InvalidParameterError, NumericallyUnreliableError
    from ..export.fixed import fixed_point_plan
    from ..export.precision import _check_stable, check_precision

    try:  # before any work: a sampled loop the design cannot hold on its own model
        _check_stable(design)
    except InvalidParameterError as exc:
        raise InvalidParameterError(f"--wc, --h: {exc}") from None

    def plan_for(ranges):
        return fixed_point_plan(design, W, ranges, u_min=u_min, u_max=u_max, headroom_bits=hb,
                                names=_NAMES)

    plan = plan_for(given_ranges) if fixed and given_ranges is not None else None
    if case is not None and args.precision != "double":
        _check_case(case, args)
    if defaulted:
        say(f"output limits [{u_min}, {u_max}] (the amplifier's of the case {case.name!r} where "
            "--u-min/--u-max are not given)")
    # double is the reference of the figures: only its poles are checked, on no loop
    loop = None if case is None or args.precision == "double" else _case_loop(
        case, u_min, u_max, args, say)
    if fixed and plan is None:
        plan = plan_for(loop.ranges() if loop is not None else
                        _paper_ranges(design, u_min, u_max, say))
    finding = check_precision(design, args.precision, plan=plan, u_min=u_min, u_max=u_max,
                              loop=loop, progress=say)
    if not finding.adequate:
        hint = ""
        if finding.smallest_adequate is not None:
            kind, Wmin = finding.smallest_adequate
            hint = (f" (--word-bits {Wmin})" if kind == "fixed" else f" (--precision {kind})")
        if not args.accept_precision_loss:
            raise NumericallyUnreliableError(
                f"the precision cannot hold the design: {finding.summary()}{hint}; nothing "
                "written (--accept-precision-loss writes it anyway)")
        print(f"export: warning: written with --accept-precision-loss: {finding.summary()}{hint}",
              file=sys.stderr, flush=True)
    code = generate_c(design, u_min=u_min, u_max=u_max, prefix=args.prefix,
                      precision=args.precision, plan=plan, finding=finding)
    files = write_c(code, args.out, force=args.force)
    summary = {"files": [str(p) for p in files], "precision": args.precision,
               "design": design.to_dict(), "u_limits": [u_min, u_max], "prefix": args.prefix,
               "case": None if case is None else case.name,
               "precision_check": finding.to_dict()}
    if plan is not None:
        summary["fixed_point"] = plan.to_dict()
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        for p in files:
            print(p)
        if plan is not None:
            print(f"{W}-bit fixed point, formats: " + ", ".join(
                f"{g} {f}" for g, f in plan.formats.items()) + f" (ranges: {plan.ranges.source}, "
                f"{hb} bits headroom)")
    return 0
