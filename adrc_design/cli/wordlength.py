"""``adrc-design wordlength``: how many bits a case's LADRC needs in fixed point.

For W = 16 ... 64: the quantized closed-loop poles (deviation from the design as a relative
bandwidth error ``|ln z_q - ln z_d| / (wc h)``), stability, and the case's error figures with
the quantized controller on its own closed loop (the compiled loop with the quantized
coefficients plus the state quantization from a bit-exact replay; see
:mod:`adrc_design.studies.wordlength`). The case is ``--config FILE``'s, the paper's without.
``min_word_bits`` is the smallest W from which on every word meets the tolerances.
"""

from __future__ import annotations

import argparse
import math

__all__ = ["HELP", "add_arguments", "run"]

HELP = ("how many bits? quantized poles, stability and the case's error figures of the "
        "fixed-point LADRC for W = 16 ... 64")

#: at most this many samples in the study's closed loops (one row per word length)
MAX_STEPS = 500_000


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
    parser.add_argument("--config", metavar="FILE", default=None,
                        help="TOML file of the case: its [design], [plant] model and [scenario] "
                             "(default: the paper's case)")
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
                        help="simulated time in s, a whole number of samples, at most "
                             f"{MAX_STEPS} (default: the case scenario's)")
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
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration must be a finite float > 0 (s), got {args.duration}")

    from ..config import default_config, load_config
    from ..studies.wordlength import wordlength_study

    def say(msg):
        if not args.quiet:
            print(f"wordlength: {msg}", file=sys.stderr, flush=True)

    case = (default_config() if args.config is None else load_config(args.config)).case
    scenario = case.scenario
    if args.duration is not None:
        n = args.duration / case.h
        if not n <= MAX_STEPS:
            raise ValueError(f"--duration must be at most {MAX_STEPS} samples of h = {case.h:g} s, "
                             f"got {args.duration} ({n:.3g} samples)")
        try:
            scenario = scenario.replace(duration=args.duration)
        except ValueError as exc:
            raise ValueError(f"--duration: {exc}") from None
    if args.duration is not None and scenario.n_steps < 10:
        raise ValueError(f"--duration {args.duration} gives {scenario.n_steps} samples; at least "
                         "10 are needed")
    if scenario.n_steps > MAX_STEPS:
        raise ValueError(f"--duration: the case's scenario has {scenario.n_steps} samples, more "
                         f"than the study's {MAX_STEPS}: give a shorter --duration")
    try:
        case = case.replace(scenario=scenario)
        case.require_model()
    except ValueError as exc:
        where = "--config" if args.config is not None else "the case"
        raise ValueError(f"{where}: {exc}") from None
    study = wordlength_study(
        case, word_bits=tuple(range(args.word_bits_min, args.word_bits_max + 1)),
        headroom_bits=args.headroom_bits, tolerance_poles=tp, tolerance_errors=te, progress=say)
    if args.json:
        print(json.dumps(study.to_dict(), allow_nan=False))
    else:
        print(study.table())
    return 0
