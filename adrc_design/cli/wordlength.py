"""``adrc-design wordlength``: how many bits the paper's LADRC needs in fixed point.

For W = 16 ... 64: the quantized closed-loop poles (deviation from the design as a relative
bandwidth error ``|ln z_q - ln z_d| / (wc h)``), stability, and the paper scenario's error
figures with the quantized controller (the compiled loop with the quantized coefficients plus
the state quantization from a bit-exact replay; see :mod:`adrc_design.export.wordlength`).
``min_word_bits`` is the smallest W from which on every word meets the tolerances.
"""

from __future__ import annotations

import argparse
import math

__all__ = ["HELP", "add_arguments", "run"]

HELP = ("how many bits? quantized poles, stability and the paper's error figures of the "
        "fixed-point LADRC for W = 16 ... 64")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``wordlength`` verb.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The verb's sub-parser.

    Returns
    -------
    None
    """
    parser.add_argument("--tolerance-poles", type=float, default=0.01, metavar="T",
                        help="largest pole deviation |ln zq - ln zd| / (wc h), 0 < T <= 1 "
                             "(%(default)s = 1 %%)")
    parser.add_argument("--tolerance-errors", type=float, default=2.0, metavar="R",
                        help="largest ratio of an error figure to double's, 1 <= R <= 1000 "
                             "(%(default)s)")
    parser.add_argument("--headroom-bits", type=int, default=2, metavar="B",
                        help="integer bits above the recorded signal ranges, 0..16 (%(default)s)")
    parser.add_argument("--word-bits-min", type=int, default=16, metavar="W",
                        help="shortest word studied, 16..64 (%(default)s)")
    parser.add_argument("--word-bits-max", type=int, default=64, metavar="W",
                        help="longest word studied, 16..64 (%(default)s)")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="simulated time in s, 0 < S <= 5e-3 (default: the paper's 500 us)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run(args: argparse.Namespace) -> int:
    """Run the study and print the table (or one JSON object).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options of :func:`add_arguments`.

    Returns
    -------
    int
        0 (a word length that fails is a result, not an error).

    Raises
    ------
    ValueError
        An option out of range (the message names it).
    """
    import json
    import sys

    tp, te = args.tolerance_poles, args.tolerance_errors
    if not (math.isfinite(tp) and 0 < tp <= 1):
        raise ValueError(f"--tolerance-poles must be a finite float in (0, 1], got {tp}")
    if not (math.isfinite(te) and 1 <= te <= 1000):
        raise ValueError(f"--tolerance-errors must be a finite float in [1, 1000], got {te}")
    if not 0 <= args.headroom_bits <= 16:
        raise ValueError(f"--headroom-bits must be an int in [0, 16], got {args.headroom_bits}")
    for opt, w in (("--word-bits-min", args.word_bits_min), ("--word-bits-max", args.word_bits_max)):
        if not 16 <= w <= 64:
            raise ValueError(f"{opt} must be an int in [16, 64], got {w}")
    if args.word_bits_min > args.word_bits_max:
        raise ValueError(f"--word-bits-min must be <= --word-bits-max, got {args.word_bits_min} "
                         f"and {args.word_bits_max}")
    if args.duration is not None and not (math.isfinite(args.duration) and 0 < args.duration <= 5e-3):
        raise ValueError(f"--duration must be a finite float in (0, 5e-3] s, got {args.duration}")

    from ..export.wordlength import wordlength_study
    from ..paper import constants, paper_actuator, paper_design, paper_hysteresis, paper_scenario

    def say(msg):
        if not args.quiet:
            print(f"wordlength: {msg}", file=sys.stderr, flush=True)

    changes = {} if args.duration is None else {"duration": args.duration}
    try:
        scenario = paper_scenario(**changes)
    except ValueError as exc:
        raise ValueError(f"--duration: {exc}") from None
    if scenario.n_steps < 10:
        raise ValueError(f"--duration {args.duration} gives {scenario.n_steps} samples; at least "
                         "10 are needed")
    study = wordlength_study(
        paper_design(h=constants.H), scenario=scenario, actuator=paper_actuator(),
        hysteresis=paper_hysteresis(),
        word_bits=tuple(range(args.word_bits_min, args.word_bits_max + 1)),
        headroom_bits=args.headroom_bits, tolerance_poles=tp, tolerance_errors=te, progress=say)
    if args.json:
        print(json.dumps(study.to_dict(), allow_nan=False))
    else:
        print(study.table())
    return 0
