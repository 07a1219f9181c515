"""Report section "Fixed-point word length": how many bits keep the implemented loop the designed one.

Runs :func:`adrc_design.studies.wordlength.wordlength_study` on the report's case (its discrete
design, scenario and time-domain model, the model's amplifier limits): for every word length the quantized closed-loop
poles (their largest distance from the designed ones in units of ω_c), stability, and the error
figures of the quantized controller against double; the smallest word from which every longer
one meets both tolerances. Built on request (``adrc-design report --wordlength``).
"""

from __future__ import annotations

import numpy as np

from adrc_design.studies.wordlength import wordlength_study
from adrc_design.report._base import ReportFigure, Section
from adrc_design.report._html import esc, fmt, table

__all__ = ["build", "plot_wordlength"]


def plot_wordlength(study, ax=None):
    """Pole deviation and error ratio against the word length, with the tolerances.

    Parameters
    ----------
    study : WordLengthStudy
        The study to draw.
    ax : sequence of two matplotlib Axes, optional
        Where to draw (pole deviation, error ratio); a new figure when omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if ax is None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(8.0, 5.0), layout="constrained")
        axes = fig.subplots(2, 1, sharex=True)
    else:
        axes = ax
        fig = axes[0].figure
    w = np.array([r.word_bits for r in study.rows])
    dev = np.array([100 * r.pole_deviation for r in study.rows])
    ratio = np.array([r.error_ratio for r in study.rows], dtype=float)
    axes[0].semilogy(w, dev, "o-", ms=3, lw=0.9, label="largest pole deviation")
    axes[0].axhline(100 * study.tolerance_poles, color="C3", ls="--", lw=0.8, label="tolerance")
    axes[0].axhline(100 * study.double_pole_deviation, color="0.5", ls=":", lw=0.8,
                    label="double coefficients")
    axes[0].set_ylabel("pole deviation [% of ω_c]")
    axes[0].legend(fontsize="small")
    axes[1].semilogy(w, ratio, "o-", ms=3, lw=0.9, color="C1", label="error figure / double")
    axes[1].axhline(study.tolerance_errors, color="C3", ls="--", lw=0.8, label="tolerance")
    axes[1].set_ylabel("worst error ratio")
    axes[1].set_xlabel("word length W [bits]")
    axes[1].legend(fontsize="small")
    if study.min_word_bits is not None:
        for a in axes:
            a.axvline(study.min_word_bits, color="C2", lw=0.8)
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    return fig


def build(ctx) -> Section:
    """Build the word-length section (see the module docstring).

    Parameters
    ----------
    ctx : adrc_design.report.ReportContext
        Design, configuration (its ``[scenario]``) and progress callback.

    Returns
    -------
    adrc_design.report.Section
    """
    case = ctx.case
    if case.model is None:  # the error figures are the case's closed loop's
        why = case.model_missing or "the plant has no time-domain model"
        return Section(title="Fixed-point word length", html=f"<p class='bad'>No word-length "
                       f"study: its error figures are the case's closed loop's, and {esc(why)}."
                       "</p>", summary={"skipped": why})
    ctx.progress("word length: quantized poles and error figures for W = 16 ... 64")
    study = wordlength_study(case, progress=ctx.progress)
    rows = [[str(r.word_bits), fmt(100 * r.pole_deviation, 3), r.worst_pole,
             "yes" if r.stable else "NO", fmt(r.error_ratio, 3),
             "yes" if r.meets else ", ".join(r.failed)]
            for r in study.rows if r.word_bits <= 40 or r.word_bits % 8 == 0]
    whose = sorted({r.worst_pole for r in study.rows})
    worst = (f"{'an' if whose[0] == 'observer' else 'a'} {whose[0]} pole at every word length "
             "studied" if len(whose) == 1 else
             "an observer pole at W = " + ", ".join(str(r.word_bits) for r in study.rows
                                                    if r.worst_pole == "observer")
             + " and a controller pole at the others")
    verdict = (f"The smallest word length is <b>{study.min_word_bits} bits</b>: "
               if study.min_word_bits is not None else "<b>No word length meets the tolerances</b>: ")
    body = [
        f"<p>{verdict}{esc(study.min_word_bits_reason)}</p>",
        f"<p>Tolerances: every closed-loop pole within {fmt(100 * study.tolerance_poles, 3)} % "
        f"of the design, measured as |ln z<sub>q</sub> − ln z<sub>d</sub>| / (ω<sub>c</sub> h) "
        f"(the s-plane distance in units of ω<sub>c</sub>); the pole that moves most is "
        f"{esc(worst)}. Error figures within {fmt(study.tolerance_errors, 3)}× of double; Q formats "
        f"from the scenario's signal ranges with {study.headroom_bits} bits of headroom. "
        f"Method: {esc(study.method)}</p>",
        table(["W", "pole deviation [% of ω_c]", "worst pole", "stable", "error ratio", "meets"],
              rows),
    ]
    figs = (ReportFigure("curves", "Largest closed-loop pole deviation (top) and worst error "
                         "figure relative to double (bottom) against the word length; green: "
                         "the smallest word length that meets both from there on.",
                         "adrc_design.studies.wordlength.wordlength_study(case)",
                         plot_wordlength(study)),)
    return Section(title="Fixed-point word length", html="\n".join(body), figures=figs,
                   summary=study.to_dict())
