"""``adrc-design report``: the self-contained HTML + JSON design report."""

from __future__ import annotations

import argparse
import sys

__all__ = ["HELP", "add_arguments", "run"]

HELP = ("Write the design report (index.html, summary.json, figures/) for the paper's design "
        "or a TOML config.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``report`` verb."""
    parser.add_argument("--config", metavar="FILE", default=None,
                        help="TOML file with [design], [plant], [analysis], [scenario] and "
                             "[tune] tables (default: the paper's design at h = 10 ns on the "
                             "piezo plant)")
    parser.add_argument("--out", metavar="DIR", default="report",
                        help="output directory (default: report/)")
    from adrc_design.outputs import FORCE_HELP

    parser.add_argument("--force", action="store_true", help=FORCE_HELP)
    parser.add_argument("--tune", action="store_true",
                        help="add the automatic-tuning section (runs the tuner, ~1 min)")
    parser.add_argument("--wordlength", action="store_true",
                        help="add the fixed-point word-length section (~10 s)")
    parser.add_argument("--population", action="store_true",
                        help="add the population section ([population] table; ~20 s for 256 "
                             "stages)")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run(args) -> int:
    """Build the report and print the path of index.html.

    Returns 0, or 1 (one line on stderr, the report written all the same) when the stability
    verdict of the design's loop is not decided, as ``margins`` does
    (:func:`adrc_design.cli.margins.undecided_reason`).
    """
    from adrc_design.cli.margins import undecided_reason
    from adrc_design.config import default_config, load_config
    from adrc_design.outputs import check_output_dir
    from adrc_design.report import OPTIONAL_SECTIONS, SECTIONS, build_report

    check_output_dir(args.out, "--out", verb="report", force=args.force)  # before any work
    config = default_config() if args.config is None else load_config(args.config)
    wanted = {"tuning": args.tune, "wordlength": args.wordlength, "population": args.population}
    sections = [k for k in SECTIONS if k not in OPTIONAL_SECTIONS or wanted.get(k, False)]
    res = build_report(config, args.out, sections=sections, quiet=args.quiet, out_option="--out",
                       force=args.force)
    print(res.index_html)
    margins = res.summary.get("frequency", {}).get("margins")
    why = None if margins is None else undecided_reason(margins)
    if why is not None:
        print(f"adrc-design report: {why}", file=sys.stderr)
        return 1
    return 0
