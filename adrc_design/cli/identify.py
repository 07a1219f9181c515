"""``adrc-design identify``: order n and gain b (or a Preisach density) from measured data.

One of ``--frd FILE`` (frequency response), ``--step FILE`` (step or impulse response) or
``--forc FILE`` (first-order reversal curves); the file formats are those of
:mod:`adrc_design.measured`, the methods those of :mod:`adrc_design.identify`.

Exit status: 0 with a trusted result; 1 when the identification cannot be trusted (one line on
stderr says why, and for a step response whose output stays at rest after the input changes
names the ``--delay`` with which the fit holds; with ``--json`` the object on stdout has
``"trusted": false``, the reasons and ``"b": null``, the fitted value under ``"b_fit"``); 2 for
invalid input, a malformed file included (one line naming the option, the file, the line and
the column).
"""

from __future__ import annotations

import argparse
import math
import sys

__all__ = ["HELP", "add_arguments", "run"]

HELP = ("Identify the order n and the high-frequency gain b from a measured frequency or step "
        "response, or a Preisach density from FORCs.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``identify`` verb.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The verb's sub-parser.

    Returns
    -------
    None
    """
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--frd", metavar="FILE",
                     help="frequency response CSV: freq_hz or omega_rad_s, then re, im or mag "
                          "(or mag_db), phase_deg")
    src.add_argument("--step", metavar="FILE",
                     help="step or impulse response CSV: t, u, y (from rest)")
    src.add_argument("--forc", metavar="FILE",
                     help="first-order reversal curves CSV: alpha, beta, y")
    parser.add_argument("--order", type=int, default=None, metavar="N",
                        help="the plant's order (relative degree) n >= 1 (default: from the "
                             "data)")
    parser.add_argument("--band", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                        help="FRD fit band in rad/s (default: from 3 times the last resonance "
                             "to the highest measured frequency)")
    parser.add_argument("--window", type=float, nargs=2, default=None, metavar=("T0", "T1"),
                        help="step fit window in s, the file's times (default: the longest "
                             "early window where t^n holds)")
    parser.add_argument("--delay", type=float, default=0.0, metavar="S",
                        help="known input-to-output delay of the step response in s (0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _check(args) -> None:
    """Refuse bad options before any work (one-line ValueErrors)."""
    from adrc_design.limits import MAX_ORDER, shown

    if args.order is not None and not 1 <= args.order <= MAX_ORDER:
        raise ValueError(f"--order must be an integer in [1, {MAX_ORDER}], got "
                         f"{shown(args.order)}")
    if args.band is not None:
        if args.frd is None:
            raise ValueError("--band applies to --frd only")
        lo, hi = args.band
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise ValueError(f"--band must satisfy 0 < LO < HI (rad/s, finite), got {lo} {hi}")
    if args.window is not None:
        if args.step is None:
            raise ValueError("--window applies to --step only")
        a, b = args.window
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise ValueError(f"--window must satisfy T0 < T1 (s, finite), got {a} {b}")
    if not (math.isfinite(args.delay) and args.delay >= 0):
        raise ValueError(f"--delay must be finite and >= 0 (s), got {args.delay}")
    if args.delay and args.step is None:
        raise ValueError("--delay applies to --step only")
    if args.forc is not None and args.order is not None:
        raise ValueError("--order does not apply to --forc")


def _text(res) -> str:
    d = res.to_dict()
    lines = [f"identification from {d['source']} ({d['kind']})"]
    if d["kind"] == "forc":
        lines += [f"thresholds      {d['thresholds']} on inputs {d['input_range'][0]:.6g} .. "
                  f"{d['input_range'][1]:.6g}",
                  f"total weight    {d['total_weight']:.6g}",
                  f"method          {d['method']}",
                  f"residual        {d['residual']:.3g} of the output span (RMS; bound "
                  f"{d['residual_bound']:g})",
                  f"negative mass   {d['negative_weight_fraction']:.3g} of the exact "
                  "identification (noise)"]
    else:
        b = "none" if d["b"] is None else f"{d['b']:.6g}"
        lines += [f"order n         {d['order']}", f"b               {b}"]
        if d["kind"] == "frd":
            lo, hi = d["band_rad_s"]
            lines += [f"band            {lo:.6g} .. {hi:.6g} rad/s ({d['points']} points"
                      f"{', given' if d['band_given'] else ', above the last resonance'})"]
            if d["resonances_rad_s"]:
                lines.append("resonances      " + ", ".join(f"{w:.5g}" for w in
                                                           d["resonances_rad_s"]) + " rad/s")
            if d["antiresonances_rad_s"]:
                lines.append("anti-resonances " + ", ".join(f"{w:.5g}" for w in
                                                           d["antiresonances_rad_s"]) + " rad/s")
            if d["delay_s"] is not None:
                lines.append(f"delay           {d['delay_s']:.4g} s (phase slope in the band)")
        else:
            a, e = d["window_s"]
            lines.append(f"window          {a:.6g} .. {e:.6g} s ({d['points']} samples"
                         f"{', given' if d['window_given'] else ''})")
        if d["residual"] is not None:
            lines.append(f"residual        {d['residual']:.3g} (RMS; bound {d['residual_bound']:g})")
        if d["b_uncertainty"] is not None:
            lines.append(f"b uncertainty   +-{100 * d['b_uncertainty']:.2g} % (2 sigma)")
    lines.append("trusted         " + ("yes" if d["trusted"] else "NO: " + "; ".join(d["reasons"])))
    return "\n".join(lines)


def run(args) -> int:
    """Identify and print; 0 when trusted, 1 when not (one line on stderr says why).

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options of :func:`add_arguments`.

    Returns
    -------
    int
        0 (trusted) or 1 (untrusted).

    Raises
    ------
    ValueError
        Bad options, or a malformed file (:class:`adrc_design.measured.MeasuredDataError`).
    """
    import json

    from analysis import json_safe

    from adrc_design.identify import identify_forc, identify_frd, identify_step
    from adrc_design.measured import load_forc, load_frd, load_step

    _check(args)
    if args.frd is not None:
        res = identify_frd(load_frd(args.frd), order=args.order,
                           band=None if args.band is None else tuple(args.band))
    elif args.step is not None:
        res = identify_step(load_step(args.step), order=args.order,
                            window=None if args.window is None else tuple(args.window),
                            delay=args.delay)
    else:
        res = identify_forc(load_forc(args.forc))
    if args.json:
        d = res.to_dict()
        if "b" in d:
            d["b_fit"] = d["b"]
            if not res.trusted:
                d["b"] = None
        print(json.dumps(json_safe(d), allow_nan=False))
    else:
        print(_text(res))
    if not res.trusted:
        hint = ""
        if getattr(res, "dead_time_s", None) is not None:
            hint = f" (give --delay {res.dead_time_s:.3g})"
        print(f"adrc-design identify: error: {res.what} cannot be trusted: "
              f"{'; '.join(res.reasons)}{hint}", file=sys.stderr)
        return 1
    return 0
