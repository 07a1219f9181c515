"""``adrc-design export``: C99 code of a discrete LADRC design (double, float or fixed point).

Writes ``PREFIX.h`` and ``PREFIX.c`` into ``--out`` atomically (:mod:`adrc_design.outputs`: a
folder that holds other files, such as a firmware source tree, needs ``--force``, which keeps
them). ``--out`` is checked before any work. For
``--precision fixed`` the Q formats come from the signal ranges of the paper's closed loop run
with this design (default) or from ``--ranges``, with ``--headroom-bits`` of headroom.
"""

from __future__ import annotations

import argparse
import math

__all__ = ["HELP", "add_arguments", "run", "MAX_ORDER"]

HELP = "write C99 code (PREFIX.h, PREFIX.c) of a discrete LADRC design: double, float or fixed point"

#: largest plant order exported (the symbolic derivation and the code grow with n)
MAX_ORDER = 6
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
    from ..design import P_ON_VARIANTS
    from ..paper import constants as paper

    parser.add_argument("--lang", choices=("c",), required=True, help="target language (c)")
    g = parser.add_argument_group("design (defaults: the paper's tuning)")
    g.add_argument("--order", type=int, default=paper.ORDER, metavar="N",
                   help=f"plant order, 1 <= N <= {MAX_ORDER} (%(default)s)")
    g.add_argument("--b0", type=float, default=paper.B, metavar="B",
                   help="gain estimate b0, finite and nonzero (1.78e10)")
    g.add_argument("--wo", type=float, default=paper.WO, metavar="W",
                   help="observer bandwidth in rad/s, > 0 (4e7/3)")
    g.add_argument("--wc", type=float, default=None, metavar="W",
                   help="controller bandwidth in rad/s, > 0 (default wo/3, the paper's rule)")
    g.add_argument("--p-on", choices=P_ON_VARIANTS, default="estimate",
                   help="P term on the estimate z1 or the measured y (%(default)s)")
    g.add_argument("--h", type=float, required=True, metavar="H",
                   help="sample time in s, > 0 (required; the paper's 100 MHz is 1e-8)")
    g.add_argument("--u-min", type=float, default=None, metavar="U", help="lower output limit")
    g.add_argument("--u-max", type=float, default=None, metavar="U", help="upper output limit")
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
                   help="signal ranges instead of the paper's closed loop: position (r, y, z1), "
                        "z2 ... z{n+1}, u (covering the control law's terms), comma-separated, > 0")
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


def _paper_ranges(design, u_min, u_max, say):
    from sim.closed_loop import SimulationDivergedError

    from ..export.wordlength import record_closed_loop, signal_ranges
    from ..paper import paper_actuator, paper_hysteresis, paper_scenario

    scenario = paper_scenario(h=design.h)
    if scenario.n_steps > _MAX_RANGE_STEPS or scenario.n_steps < 100:
        raise ValueError(f"--h {design.h!r} gives {scenario.n_steps} samples of the paper scenario "
                         "for the default ranges: give --ranges")
    say(f"recording signal ranges on the paper's closed loop ({scenario.n_steps} steps)")
    try:
        rec = record_closed_loop(design, scenario=scenario, actuator=paper_actuator(),
                                 hysteresis=paper_hysteresis())
    except SimulationDivergedError as exc:
        raise ValueError(f"the design does not stabilize the paper's plant, so it gives no "
                         f"default ranges ({exc}): give --ranges") from None
    return signal_ranges(design, rec.r, rec.y, u_min=u_min, u_max=u_max,
                         source=f"paper scenario, {scenario.duration * 1e6:g} us closed loop")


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
    if not 1 <= args.order <= MAX_ORDER:
        raise ValueError(f"--order must be an int in [1, {MAX_ORDER}], got {args.order}")
    h = _finite("--h", args.h, positive=True)
    b0 = _finite("--b0", args.b0, nonzero=True)
    wo = _finite("--wo", args.wo, positive=True)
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

    from ._common import design_from_options
    from ..paper import constants as paper

    if wc is None and wo == paper.WO:
        wc = paper.WC  # exactly 4e7/9, as paper_design()
    design = design_from_options(order=args.order, b0=b0, wo=wo, wc=wc, h=h, p_on=args.p_on)
    plan = None
    if fixed:
        from ..export.fixed import fixed_point_plan

        ranges = (_parse_ranges(args.ranges, design.order) if args.ranges is not None
                  else _paper_ranges(design, u_min, u_max, say))
        plan = fixed_point_plan(design, W, ranges, u_min=u_min, u_max=u_max, headroom_bits=hb)
    code = generate_c(design, u_min=u_min, u_max=u_max, prefix=args.prefix,
                      precision=args.precision, plan=plan)
    files = write_c(code, args.out, force=args.force)
    summary = {"files": [str(p) for p in files], "precision": args.precision,
               "design": design.to_dict(), "u_limits": [u_min, u_max], "prefix": args.prefix}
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
