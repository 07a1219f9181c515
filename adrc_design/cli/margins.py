"""``adrc-design margins``: every stability margin and the noise gain of an LADRC design, and
its tracking error gain ``|e/r|`` without and with reference feedforward."""

from __future__ import annotations

import argparse
import math

import numpy as np

__all__ = ["HELP", "add_arguments", "run", "parse_coefficients", "check_plant_counts", "plant_text"]

HELP = "Stability margins and noise gain of an LADRC design (the paper's tuning by default)."

def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the ``margins`` verb.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The verb's sub-parser; the design, plant and ``--json`` options are added to it.

    Returns
    -------
    None
    """
    from ..paper import constants as paper

    g = parser.add_argument_group("design (defaults: the paper's tuning, continuous time)")
    g.add_argument("--order", type=int, default=paper.ORDER, metavar="N",
                   help="plant order n >= 1 (2)")
    g.add_argument("--b0", type=float, default=paper.B, help="gain estimate b0 (%(default)g)")
    g.add_argument("--wo", type=float, default=paper.WO,
                   help="observer bandwidth, rad/s (%(default)g)")
    g.add_argument("--wc", type=float, default=None,
                   help="controller bandwidth, rad/s (default wo/3, the paper's rule)")
    g.add_argument("--h", type=float, default=None,
                   help="sample time in s for the discrete design (default: continuous)")
    g.add_argument("--p-on", choices=("estimate", "measured"), default="estimate",
                   help="P term on the estimate z1 or on the measured y (estimate)")
    g.add_argument("--extra-delay", type=int, default=0, metavar="SAMPLES",
                   help="samples of computation delay (discrete designs; 0)")
    g.add_argument("--controller-tuning", choices=("continuous", "discrete"),
                   default="continuous",
                   help="controller gains from (s + wc)^n (continuous, default) or with every "
                        "pole of the sampled ideal loop at exp(-wc h) (discrete; needs --h)")
    t = parser.add_argument_group(
        "reference tracking (feedforward changes the maps r -> y, r -> e only: L and every "
        "margin stay the same)")
    t.add_argument("--feedforward", choices=("none", "exact", "preview", "td"), default="exact",
                   help="u0 = sum k_i (r^(i-1) - z_i) + r^(n) with the derivatives of r: exact "
                        "(analytic, default), preview (central differences, discrete designs), "
                        "td (tracking differentiator, bandwidth 3 wo); compared with none")
    t.add_argument("--tracking-frequency", type=float, default=None, metavar="HZ",
                   help=f"frequency of the tracking error gain |e/r|, Hz (default "
                        f"{paper.FREQUENCY:g}, the paper's reference; skipped with a note when "
                        "the default is outside the design's range)")
    p = parser.add_argument_group("plant (default: b/s^n with b = b0)")
    x = p.add_mutually_exclusive_group()
    x.add_argument("--plant-tf", nargs=2, metavar=("NUM", "DEN"),
                   help="plant transfer function, comma-separated coefficients, highest power "
                        "first, e.g. --plant-tf 1.78e10 1,0,0")
    x.add_argument("--plant-frd", metavar="FILE",
                   help="measured frequency response CSV (freq_hz or omega_rad_s, then re, im "
                        "or mag/mag_db, phase_deg); stability by the Nyquist criterion")
    x.add_argument("--b", type=float, default=None, help="gain b of the ideal plant b/s^n")
    p.add_argument("--unstable-plant-poles", type=int, default=0, metavar="N",
                   help="unstable poles of the measured plant (the Nyquist criterion's P; 0)")
    p.add_argument("--plant-integrators", type=int, default=0, metavar="N",
                   help="integrators of the measured plant, closed analytically below the "
                        "data (0)")
    parser.add_argument("--json", action="store_true",
                        help='one JSON object (infinity as "inf", absent values as null)')


def parse_coefficients(text: str, name: str) -> list[float]:
    """Comma-separated finite numbers -> list; ValueError naming ``name`` otherwise.

    Parameters
    ----------
    text : str
        E.g. ``"1,0,0"``; whitespace around each entry is ignored (non-strings are converted
        with ``str``).
    name : str
        Name of the option, used in the error message (e.g. ``"--plant-tf DEN"``).

    Returns
    -------
    list of float
        The numbers in the given order.

    Raises
    ------
    ValueError
        An entry is empty or not a number, or is not finite (inf, nan).
    """
    parts = [t.strip() for t in str(text).split(",")]
    out = []
    for t in parts:
        try:
            v = float(t)
        except ValueError:
            raise ValueError(f"{name} must be comma-separated numbers, got {text!r}") from None
        if not math.isfinite(v):
            raise ValueError(f"{name} coefficients must be finite, got {text!r}")
        out.append(v)
    return out


def check_plant_counts(args) -> None:
    """Refuse bad ``--unstable-plant-poles`` / ``--plant-integrators`` before any work.

    Parameters
    ----------
    args : argparse.Namespace
        With ``unstable_plant_poles``, ``plant_integrators`` and ``plant_frd``.

    Returns
    -------
    None

    Raises
    ------
    ValueError
        A count is negative, or given without a measured plant.
    """
    for opt, v in (("--unstable-plant-poles", args.unstable_plant_poles),
                   ("--plant-integrators", args.plant_integrators)):
        if v < 0:
            raise ValueError(f"{opt} must be an integer >= 0, got {v}")
        if v and getattr(args, "plant_frd", None) is None:
            raise ValueError(f"{opt} applies to a measured plant (--plant-frd) only: a model's "
                             "poles are known")


def _plant(args, design):
    import control

    from analysis import ideal_plant

    if getattr(args, "plant_frd", None) is not None:
        from adrc_design.measured import load_frd

        data = load_frd(args.plant_frd)
        return data, "measured " + data.describe()
    if args.plant_tf is not None:
        num = parse_coefficients(args.plant_tf[0], "--plant-tf NUM")
        den = parse_coefficients(args.plant_tf[1], "--plant-tf DEN")
        if den[0] == 0:
            raise ValueError("--plant-tf DEN: the leading coefficient must be non-zero")
        if all(c == 0 for c in num):
            raise ValueError("--plant-tf NUM must not be all zeros")
        while num and num[0] == 0:
            num = num[1:]
        if len(num) > len(den):
            raise ValueError("--plant-tf: the plant must be proper (len NUM <= len DEN)")
        return control.tf(num, den), f"tf({num}, {den})"
    b = design.b0 if args.b is None else args.b
    if not (math.isfinite(b) and b != 0):
        raise ValueError(f"--b must be finite and non-zero, got {b}")
    # the loop gain is b / b0: beyond six decades of mismatch no margin means anything, and the
    # normalized analysis would under- or overflow
    if not 1e-6 <= abs(b / design.b0) <= 1e6:
        raise ValueError(f"--b must be within 1e-6 ... 1e6 times b0 = {design.b0:.6g} (the loop "
                         f"gain b/b0), got {b:.6g} (b/b0 = {b / design.b0:.3g})")
    return ideal_plant(b, design.order), f"{b:.6g}/s^{design.order}"


def _notes(m, design, plant) -> list[str]:
    """Cautions a control engineer should read next to the numbers."""
    notes = []
    if m.closed_loop_stable is None:
        notes.append("closed-loop stability is not decided: "
                     + ("; ".join(m.reliability_notes) or "numerically unreliable"))
    elif not m.closed_loop_stable:
        notes.append("the closed loop is UNSTABLE: the margins listed are crossings of an "
                     "unstable loop, not stability margins")
    if design.h is not None and design.wo * design.h > 1.0:
        notes.append(f"wo*h = {design.wo * design.h:.3g} > 1: the sampled observer is far from "
                     "its continuous design (the paper samples two decades faster)")
    notes += list(getattr(m, "range_warnings", ()))
    try:
        num, den = plant.num[0][0], plant.den[0][0]
        rel = (len(np.trim_zeros(np.atleast_1d(den), "f")) - len(np.trim_zeros(np.atleast_1d(num), "f")))
    except AttributeError:  # state space: relative degree not read off
        rel = None
    if rel is not None and rel != design.order:
        notes.append(f"the plant's relative degree {rel} differs from the LADRC order "
                     f"{design.order}")
    return notes


def plant_text(m, design, plant_desc, notes=()) -> str:
    """The margins table printed by ``margins`` (and ``design``).

    Parameters
    ----------
    m : analysis.Margins
        The margins.
    design : LADRCDesign
        The design they belong to.
    plant_desc : str
        One line describing the plant.
    notes : sequence of str, optional
        Cautions printed after the table.

    Returns
    -------
    str
    """
    from adrc_design.report._html import fmt

    lines = [
        f"LADRC n={design.order}  b0={design.b0:.6g}  wo={design.wo:.6g} rad/s  "
        f"wc={design.wc:.6g} rad/s  k={design.wo / design.wc:.4g}  "
        + (f"h={design.h:.6g} s" if design.h else "continuous") + f"  p_on={design.p_on}",
        f"plant: {plant_desc}",
        "",
    ]
    verdict = ("numerically unreliable" if m.closed_loop_stable is None else
               "stable" if m.closed_loop_stable else "UNSTABLE")
    if m.stability_method:
        verdict += f" ({m.stability_method})"
    rows = [("closed loop", verdict),
            ("phase margin", f"{fmt(m.phase_margin_deg, 5)} deg at {fmt(m.crossover_rad_s, 5)} "
                             "rad/s" if m.phase_margin_deg is not None else "none (no crossover)")]
    for c in m.gain_crossovers:
        if c.rad_s != m.crossover_rad_s:
            rows.append(("  other crossover", f"PM {fmt(c.phase_margin_deg, 5)} deg at "
                                              f"{fmt(c.rad_s, 5)} rad/s"))
    if not m.gain_margins:
        rows.append(("gain margin", "none (no phase crossover)"))
    for g in m.gain_margins:
        rows.append((f"gain margin ({g.kind})", f"{g.db:+.4f} dB (x{g.factor:.5g}) at "
                                                f"{fmt(g.rad_s, 5)} rad/s"))
    rows += [
        ("delay margin", "n/a (unstable)" if m.delay_margin_s is None
         else f"{fmt(m.delay_margin_s, 5)} s"),
        ("Ms", f"{fmt(m.ms, 5)} at {fmt(m.ms_rad_s, 5)} rad/s"),
        ("Mt", f"{fmt(m.mt, 5)} at {fmt(m.mt_rad_s, 5)} rad/s"),
        ("noise gain peak |CS|", f"{fmt(m.noise_gain_peak, 5)} at "
                                 f"{fmt(m.noise_gain_peak_rad_s, 5)} rad/s"),
        ("noise gain high freq.", f"{fmt(m.noise_gain_hf, 5)}" + (
            " (at pi/h)" if m.dt > 0 else (f" (limit; roll-off {m.noise_gain_rolloff_db_dec:.0f}"
                                           " dB/dec)" if m.noise_gain_rolloff_db_dec else
                                           " (limit)"))),
        ("|PS| peak", f"{fmt(m.ps_peak, 5)} at {fmt(m.ps_peak_rad_s, 5)} rad/s"),
        ("stable b/b0", "none (unstable)" if m.b_ratio_stable is None else
         f"{fmt(m.b_ratio_stable[0], 6)} .. {fmt(m.b_ratio_stable[1], 6)}"),
    ]
    width = max(len(r[0]) for r in rows)
    lines += [f"{a:<{width}}  {b}" for a, b in rows]
    lines += [f"note: {n}" for n in notes]
    return "\n".join(lines)


def run(args) -> int:
    """Compute and print the margins; 0 on success (an unstable design is a result, not an
    error).

    The design is ``LADRCDesign(order, b0, wo, wc, h, p_on)`` with ``wc = wo / 3`` unless
    given (the paper's rule); the plant is ``--plant-tf``, a measured response
    ``--plant-frd`` (stability by the Nyquist criterion, cautions about the measured range as
    notes) or ``b/s^n`` (``b = b0`` unless ``--b``). Margins from
    :func:`adrc_design.specdesign.plant_margins`.

    The tracking error gain ``|e/r|`` at ``--tracking-frequency`` (default the paper's 20 kHz)
    without and with ``--feedforward``
    (:func:`adrc_design.report.frequency.tracking_error_gain`, a computation delay included)
    is added as ``tracking_error_gain`` (``{"frequency_hz", "none", <feedforward>}``; null with
    a note for a measured plant, or when the default frequency is outside the design's range).
    Feedforward changes only the reference path: the margins are the same for every choice.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options of :func:`add_arguments`.

    Returns
    -------
    int
        0; the table (or one JSON object with ``--json``) is printed on stdout.

    Raises
    ------
    ValueError
        ``--extra-delay`` negative or given without ``--h``; ``--plant-tf`` coefficients
        invalid, improper or with a zero leading denominator / all-zero numerator; ``--b``
        zero or not finite; a malformed ``--plant-frd`` file; a negative plant count or one
        given without ``--plant-frd``; ``--controller-tuning discrete`` or ``--feedforward
        preview`` without ``--h``; ``--feedforward td`` whose bandwidth ``3 wo`` times ``--h``
        is above the sampled range; ``--tracking-frequency`` not finite, ``<= 0`` or outside
        :func:`adrc_design.report.frequency.tracking_frequency_range`; or design parameters
        rejected by ``LADRCDesign``.
    TypeError
        Design parameters of the wrong type (from ``LADRCDesign``).
    """
    import json
    import warnings

    from adrc_design.cli._common import design_from_options
    from adrc_design.specdesign import plant_margins

    _check_tracking_options(args)
    design = design_from_options(order=args.order, b0=args.b0, wo=args.wo, wc=args.wc, h=args.h,
                                 p_on=args.p_on, controller_tuning=args.controller_tuning)
    if args.extra_delay < 0:
        raise ValueError(f"--extra-delay must be an integer >= 0, got {args.extra_delay}")
    if args.extra_delay and args.h is None:
        raise ValueError("--extra-delay needs a discrete design (give --h)")
    check_plant_counts(args)
    plant, desc = _plant(args, design)
    frequency, tracking_note = _tracking_frequency(args, design)
    with warnings.catch_warnings():
        # the measured-range cautions are printed as notes, once
        warnings.simplefilter("ignore")
        m = plant_margins(design, plant, extra_delay=args.extra_delay,
                          unstable_plant_poles=args.unstable_plant_poles,
                          plant_integrators=args.plant_integrators)
    notes = _notes(m, design, plant)
    gain = None
    if getattr(args, "plant_frd", None) is not None:
        tracking_note = ("tracking error gain not computed: the reference maps need a plant "
                         "model, not a measured response")
    elif frequency is not None:
        from adrc_design.report.frequency import tracking_error_gain

        gain = tracking_error_gain(design, plant, frequency, args.feedforward,
                                   extra_delay=args.extra_delay)
    if tracking_note:
        notes.append(tracking_note)
    if args.json:
        d = m.to_dict()
        d["notes"] = notes
        d["design"] = {**design.to_dict(), "extra_delay": args.extra_delay}
        d["plant"] = desc
        d["feedforward"] = args.feedforward
        d["tracking_error_gain"] = None if gain is None else gain.to_dict()
        print(json.dumps(d, allow_nan=False))
    else:
        text = plant_text(m, design, desc, notes)
        if gain is not None:
            text += "\n" + gain.text()
        text += ("\nreference feedforward changes r -> y and r -> e only: the loop L and every "
                 "margin above are the same with and without it")
        print(text)
    return 0


def _check_tracking_options(args) -> None:
    """The new options' refusals that need no design (before any heavy import)."""
    if args.controller_tuning == "discrete" and args.h is None:
        raise ValueError("--controller-tuning discrete needs a discrete design (give --h)")
    if args.feedforward == "preview" and args.h is None:
        raise ValueError("--feedforward preview needs a discrete design (give --h)")
    f = args.tracking_frequency
    if f is not None and not (math.isfinite(f) and f > 0):
        raise ValueError(f"--tracking-frequency must be finite and > 0 (Hz), got {f!r}")


def _tracking_frequency(args, design):
    """``(frequency_hz or None, note or None)``: checked option, or the paper's default."""
    from adrc_design.limits import MAX_WO_H
    from adrc_design.paper import constants as paper
    from adrc_design.report.frequency import (
        TD_BANDWIDTH_RATIO,
        check_tracking_frequency,
        tracking_frequency_range,
    )

    if args.feedforward == "td" and args.h is not None:
        wdh = TD_BANDWIDTH_RATIO * design.wo * args.h
        if wdh > MAX_WO_H:
            raise ValueError(f"--feedforward td: the tracking differentiator's bandwidth "
                             f"{TD_BANDWIDTH_RATIO:g} wo times --h is {wdh:.3g}, above "
                             f"{MAX_WO_H:g} (lower --wo or --h)")
    if args.tracking_frequency is not None:
        return check_tracking_frequency(design, args.tracking_frequency,
                                        "--tracking-frequency"), None
    lo, hi = tracking_frequency_range(design)
    f = float(paper.FREQUENCY)
    if lo <= f < hi:
        return f, None
    return None, (f"tracking error gain not computed: the default --tracking-frequency "
                  f"{f:g} Hz is outside this design's range {lo:.4g} ... {hi:.4g} Hz (give "
                  "--tracking-frequency)")
