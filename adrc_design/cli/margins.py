"""``adrc-design margins``: every stability margin and the noise gain of an LADRC design, and
its tracking error gain ``|e/r|`` without and with reference feedforward."""

from __future__ import annotations

import argparse
import math
import sys

__all__ = ["HELP", "add_arguments", "run", "parse_coefficients", "tf_coefficients",
           "check_plant_counts", "check_extra_delay", "plant_text", "undecided_reason"]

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
                   help=f"frequency of the tracking error gain |e/r|, Hz (default: the paper's "
                        f"reference {paper.FREQUENCY:g} for the paper's design and plant only; "
                        "with your own --order/--b0/--wo/--wc or plant the gain is computed "
                        "only at the frequency you give here, else skipped with a note)")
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


def tf_coefficients(num_text: str, den_text: str, name: str = "--plant-tf"):
    """The checked coefficients of ``--plant-tf NUM DEN`` (leading zeros of NUM dropped).

    The degree is bounded (:func:`adrc_design.limits.check_tf_degree`) before any number is
    converted; the plant must be proper, with a non-zero leading denominator coefficient and a
    numerator not all zeros, and pass :func:`adrc_design.limits.check_tf_coefficients`.

    Parameters
    ----------
    num_text, den_text : str
        Comma-separated coefficients, highest power first.
    name : str, optional
        The option, for messages.

    Returns
    -------
    num, den : list of float

    Raises
    ------
    ValueError
        Naming ``name NUM`` or ``name DEN``.
    """
    from adrc_design.limits import check_tf_coefficients, check_tf_degree

    check_tf_degree(str(num_text).count(",") + 1, str(den_text).count(",") + 1,
                    f"{name} NUM", f"{name} DEN")
    num = parse_coefficients(num_text, f"{name} NUM")
    den = parse_coefficients(den_text, f"{name} DEN")
    if den[0] == 0:
        raise ValueError(f"{name} DEN: the leading coefficient must be non-zero")
    if all(c == 0 for c in num):
        raise ValueError(f"{name} NUM must not be all zeros")
    while num and num[0] == 0:
        num = num[1:]
    if len(num) > len(den):
        raise ValueError(f"{name}: the plant must be proper (len NUM <= len DEN)")
    check_tf_coefficients(num, den, f"{name} NUM", f"{name} DEN")
    return num, den


def _check_loop_gain(num, den, design) -> None:
    """``--plant-tf`` within twelve decades of ``b0 / s^n`` about ``wc`` (the loop gain there):
    beyond, no margin means anything and the normalized analysis under- or overflows. The
    largest ratio at ``wc / 2, wc, 2 wc`` counts (a notch at ``wc`` alone is no mismatch)."""
    import numpy as np  # not at import: every verb's --help imports this module

    s = 1j * design.wc * np.array([0.5, 1.0, 2.0])
    with np.errstate(all="ignore"):
        p = np.polyval(np.array(num) / den[0], s) / np.polyval(np.array(den) / den[0], s)
        ratio = float(np.max(np.abs(p) * np.abs(s) ** design.order)) / abs(design.b0)
    if not (math.isfinite(ratio) and 1e-12 <= ratio <= 1e12):
        shown = f"{ratio:.3g}" if math.isfinite(ratio) else "not a finite double"
        raise ValueError(f"--plant-tf: the plant's gain about wc = {design.wc:.6g} rad/s must be "
                         f"within 1e-12 ... 1e12 times b0 / s^{design.order} (the loop gain), "
                         f"got {shown} times (--b0 = {design.b0:.6g})")


def check_plant_counts(args, measured=None) -> None:
    """Refuse bad ``--unstable-plant-poles`` / ``--plant-integrators`` before any work.

    Both are bounded (:data:`analysis.reliability.MAX_UNSTABLE_PLANT_POLES`,
    :data:`analysis.reliability.MAX_PLANT_INTEGRATORS`) before anything converts them.

    Parameters
    ----------
    args : argparse.Namespace
        With ``unstable_plant_poles``, ``plant_integrators`` and ``plant_frd``.
    measured : bool, optional
        Whether the plant may be measured (default: ``--plant-frd`` given); a count given for
        a plant that is not is refused.

    Returns
    -------
    None

    Raises
    ------
    ValueError
        A count is negative or above its bound, or given without a measured plant.
    """
    from analysis.reliability import MAX_PLANT_INTEGRATORS, MAX_UNSTABLE_PLANT_POLES

    from adrc_design.limits import shown

    if measured is None:
        measured = getattr(args, "plant_frd", None) is not None
    for opt, v, top in (("--unstable-plant-poles", args.unstable_plant_poles,
                         MAX_UNSTABLE_PLANT_POLES),
                        ("--plant-integrators", args.plant_integrators, MAX_PLANT_INTEGRATORS)):
        if not 0 <= v <= top:
            raise ValueError(f"{opt} must be an integer in [0, {top}], got {shown(v)}")
        if v and not measured:
            raise ValueError(f"{opt} applies to a measured plant (--plant-frd) only: a model's "
                             "poles are known")


def check_extra_delay(value) -> None:
    """``--extra-delay`` in ``[0, MAX_STATES]`` before any work (each sample is one state of
    the analysed loop; the analysis refines the bound with the loop's own states).

    Raises
    ------
    ValueError
        Naming ``--extra-delay``.
    """
    from analysis.reliability import MAX_STATES

    from adrc_design.limits import shown

    if not 0 <= value <= MAX_STATES:
        raise ValueError(f"--extra-delay must be an integer in [0, {MAX_STATES}] samples (each "
                         f"is one state of the analysed loop), got {shown(value)}")


def _plant(args, design):
    import control

    from analysis import ideal_plant

    if getattr(args, "plant_frd", None) is not None:
        from adrc_design.measured import load_frd

        data = load_frd(args.plant_frd)
        return data, "measured " + data.describe()
    if args.plant_tf is not None:
        num, den = tf_coefficients(*args.plant_tf)
        if design is not None:
            _check_loop_gain(num, den, design)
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
    import numpy as np  # not at import: every verb's --help imports this module

    notes = []
    if m.closed_loop_stable is None:
        notes.append(undecided_reason(m))
    elif not m.closed_loop_stable:
        notes.append("the closed loop is UNSTABLE: the margins listed are crossings of an "
                     "unstable loop, not stability margins")
    if design.h is not None and design.wo * design.h > 1.0:
        notes.append(f"wo*h = {design.wo * design.h:.3g} > 1: the sampled observer (poles at "
                     f"exp(-wo h) = {math.exp(-design.wo * design.h):.3g}) is far from its "
                     "continuous design")
    notes += list(getattr(m, "range_warnings", ()))
    # what the data leave undecided besides the verdict (possible crossings)
    notes += [u.text() for u in getattr(m, "undecided", ()) if u.what != "stability"]
    try:
        num, den = plant.num[0][0], plant.den[0][0]
        rel = (len(np.trim_zeros(np.atleast_1d(den), "f")) - len(np.trim_zeros(np.atleast_1d(num), "f")))
    except AttributeError:  # state space: relative degree not read off
        rel = None
    if rel is not None and rel != design.order:
        notes.append(f"the plant's relative degree {rel} differs from the LADRC order "
                     f"{design.order}")
    return notes


def _range(lo, hi, digits=5) -> str:
    from adrc_design.report._html import fmt

    if lo == hi:
        return fmt(lo, digits)
    if hi == math.inf:
        return f">= {fmt(lo, digits)}, not bounded above by the data"
    return f"{fmt(lo, digits)} .. {fmt(hi, digits)}"


def _resolved(ok: bool) -> str:
    return "resolved" if ok else "NOT resolved by the data"


def plant_text(m, design, plant_desc, notes=()) -> str:
    """The margins table printed by ``margins`` (and ``design``).

    A measured plant's margins carry their bounds: the band of each crossover and its
    phase-margin range, each gain margin's range, the peaks' lower and upper bounds, and
    whether the data resolve each; an undecided verdict says so (never "unstable").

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

    measured = m.source == "measured"
    lines = [
        f"LADRC n={design.order}  b0={design.b0:.6g}  wo={design.wo:.6g} rad/s  "
        f"wc={design.wc:.6g} rad/s  k={design.wo / design.wc:.4g}  "
        + (f"h={design.h:.6g} s" if design.h else "continuous") + f"  p_on={design.p_on}",
        f"plant: {plant_desc}",
        "",
    ]
    verdict = ("stable" if m.closed_loop_stable else "UNSTABLE"
               if m.closed_loop_stable is not None else "not decided" if measured
               else "numerically unreliable, not decided")
    if m.stability_method:
        verdict += f" ({m.stability_method})"
    if m.closed_loop_stable is None:
        verdict += ": see the notes"

    def crossover(c):
        s = f"{fmt(c.phase_margin_deg, 5)} deg at {fmt(c.rad_s, 5)} rad/s"
        if measured:
            s += (f" (PM {_range(*c.phase_margin_range_deg, 4)} deg over "
                  f"{_range(*c.rad_s_range, 4)} rad/s; {_resolved(c.resolved)})")
        return s

    top = m.headline_crossover
    rows = [("closed loop", verdict),
            ("phase margin", crossover(top) if top is not None else "none (no crossover)")]
    for c in m.gain_crossovers:
        if c is not top:
            rows.append(("  other crossover", "PM " + crossover(c)))
    if not m.gain_margins:
        rows.append(("gain margin", "none (no phase crossover)"))
    for g in m.gain_margins:
        s = f"{g.db:+.4f} dB (x{g.factor:.5g}) at {fmt(g.rad_s, 5)} rad/s"
        if measured:
            s += f" (x{_range(*g.factor_range, 4)}; {_resolved(g.resolved)})"
        rows.append((f"gain margin ({g.kind})", s))
    if m.delay_margin_s is not None:
        dm = f"{fmt(m.delay_margin_s, 5)} s"
        if measured:
            dm += f" ({_range(*m.delay_margin_range_s, 4)} s)"
    else:
        dm = ("n/a (unstable)" if m.closed_loop_stable is False else
              "not defined (stability not decided)")
    rows.append(("delay margin", dm))
    res = m.resolved_margins

    def peak(value, w, rng, key):
        s = f"{fmt(value, 5)} at {fmt(w, 5)} rad/s"
        if measured:
            s += f" ({_range(*rng, 4)}; {_resolved(res[key])})"
        return s

    rows += [
        ("Ms", peak(m.ms, m.ms_rad_s, m.ms_range, "ms")),
        ("Mt", peak(m.mt, m.mt_rad_s, m.mt_range, "mt")),
        ("noise gain peak |CS|", peak(m.noise_gain_peak, m.noise_gain_peak_rad_s,
                                      m.noise_gain_peak_range, "noise_gain_peak")),
        ("noise gain high freq.", f"{fmt(m.noise_gain_hf, 5)}" + (
            " (at pi/h)" if m.dt > 0 else " (at the highest measured frequency)" if measured
            else (f" (limit; roll-off {m.noise_gain_rolloff_db_dec:.0f} dB/dec)"
                  if m.noise_gain_rolloff_db_dec else " (limit)"))),
        ("|PS| peak", peak(m.ps_peak, m.ps_peak_rad_s, m.ps_peak_range, "ps_peak")),
    ]
    if m.b_ratio_stable is not None:
        lo, hi = m.b_ratio_stable
        b = f"{fmt(lo, 6)} .. {fmt(hi, 6)}"
        if measured:
            (a0, a1), (b0, b1) = m.b_ratio_stable_range
            b += (f" (low end {_range(a0, a1, 4)}, high end {_range(b0, b1, 4)}; "
                  f"{_resolved(res['b_ratio_stable'])})")
    else:
        b = "none (unstable)" if m.closed_loop_stable is False else "not decided"
    rows.append(("stable b/b0", b))
    width = max(len(r[0]) for r in rows)
    lines += [f"{a:<{width}}  {b}" for a, b in rows]
    lines += [f"note: {n}" for n in notes]
    return "\n".join(lines)


def run(args) -> int:
    """Compute and print the margins; 0 with a verdict (an unstable design is a result, not
    an error), 1 without one.

    The design is ``LADRCDesign(order, b0, wo, wc, h, p_on)`` with ``wc = wo / 3`` unless
    given (the paper's rule); the plant is ``--plant-tf``, a measured response
    ``--plant-frd`` (stability by the Nyquist criterion, cautions about the measured range as
    notes) or ``b/s^n`` (``b = b0`` unless ``--b``). Margins from
    :func:`adrc_design.specdesign.plant_margins`.

    The tracking error gain ``|e/r|`` at ``--tracking-frequency`` without and with
    ``--feedforward`` (:func:`adrc_design.report.frequency.tracking_error_gain`, a computation
    delay included) is added as ``tracking_error_gain`` (``{"frequency_hz", "none",
    <feedforward>}``). Without ``--tracking-frequency`` the paper's 20 kHz reference is used
    for the paper's design and plant only (``--order``, ``--b0``, ``--wo``, ``--wc``, ``--b``
    at the paper's values, no ``--plant-tf``; ``--h`` and the implementation options may
    differ); for any other design or plant the gain is null with a note asking for the
    frequency, as it is for a measured plant or a default outside the design's range.
    Feedforward changes only the reference path: the margins are the same for every choice.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options of :func:`add_arguments`.

    Returns
    -------
    int
        0, or 1 when the stability verdict is not decided (:func:`undecided_reason`, one line
        on stderr naming the band and the density it would need); the table (or one JSON
        object with ``--json``) is printed on stdout either way.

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
    check_extra_delay(args.extra_delay)
    if args.extra_delay and args.h is None:
        raise ValueError("--extra-delay needs a discrete design (give --h)")
    check_plant_counts(args)
    plant, desc = _plant(args, design)
    frequency, tracking_note = _tracking_frequency(args, design)
    with warnings.catch_warnings():
        # the measured-range cautions are printed as notes, once
        warnings.simplefilter("ignore")
        try:
            m = plant_margins(design, plant, extra_delay=args.extra_delay,
                              unstable_plant_poles=args.unstable_plant_poles,
                              plant_integrators=args.plant_integrators)
        except ValueError as exc:
            # the loop's own bound of the delay: say it with the option
            if str(exc).startswith("extra_delay "):
                raise ValueError(f"--{str(exc).replace('_', '-', 1)}") from None
            raise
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
    why = undecided_reason(m)
    if why is not None:
        print(f"adrc-design margins: {why}", file=sys.stderr)
        return 1
    return 0


def undecided_reason(m) -> str | None:
    """One line saying why the stability verdict is not decided, or None when it is.

    The exit status of ``margins`` and ``report`` follows it: an undecided verdict (data that
    cannot decide, counts inconsistent with the curve, numerics that cannot be trusted) exits
    1, in text and JSON alike.

    Parameters
    ----------
    m : analysis.Margins or dict
        The margins, or their :meth:`~analysis.Margins.to_dict` (as in a report summary).

    Returns
    -------
    str or None
        ``"stability not decided by the data between ..."`` naming the band and the density
        it would need, or ``"stability not decided: ..."`` with the reason (counts that
        contradict the curve, a measured range that ends too early, numerics).
    """
    d = m if isinstance(m, dict) else m.to_dict()
    if d["closed_loop_stable"] is not None:
        return None
    items = [u["text"] for u in d.get("undecided", ()) if u["what"] == "stability"]
    if items:
        return "; ".join(items)
    return "stability not decided: " + ("; ".join(d["reliability_notes"]) or "numerically "
                                         "unreliable")


def _check_tracking_options(args) -> None:
    """The new options' refusals that need no design (before any heavy import)."""
    if args.controller_tuning == "discrete" and args.h is None:
        raise ValueError("--controller-tuning discrete needs a discrete design (give --h)")
    if args.feedforward == "preview" and args.h is None:
        raise ValueError("--feedforward preview needs a discrete design (give --h)")
    f = args.tracking_frequency
    if f is not None and not (math.isfinite(f) and f > 0):
        raise ValueError(f"--tracking-frequency must be finite and > 0 (Hz), got {f!r}")


def _own_case_options(args) -> list:
    """The design and plant options that make the case the user's own, not the paper's."""
    from adrc_design.paper import constants as paper

    own = []
    for opt, value, ref in (("--order", args.order, paper.ORDER), ("--b0", args.b0, paper.B),
                            ("--wo", args.wo, paper.WO)):
        if value != ref:
            own.append(opt)
    # --wc: the paper's wc = wo/3 (the default) or its own 4e7/9
    if args.wc is not None and not math.isclose(args.wc, paper.WC, rel_tol=1e-12):
        own.append("--wc")
    if getattr(args, "b", None) is not None and args.b != paper.B:
        own.append("--b")
    if getattr(args, "plant_tf", None) is not None:
        own.append("--plant-tf")
    return own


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
    f = float(paper.FREQUENCY)
    own = _own_case_options(args)
    if own:
        # the paper's reference frequency says nothing about the user's own reference
        return None, (f"tracking error gain not computed: no reference frequency for this "
                      f"design and plant ({', '.join(own)} given; the default {f:g} Hz is the "
                      "paper's reference): give --tracking-frequency HZ")
    lo, hi = tracking_frequency_range(design)
    if lo <= f < hi:
        return f, None
    return None, (f"tracking error gain not computed: the default --tracking-frequency "
                  f"{f:g} Hz is outside this design's range {lo:.4g} ... {hi:.4g} Hz (give "
                  "--tracking-frequency)")
