"""Figures of loops and margins (matplotlib; returned, never shown).

Every function takes ``ax=None`` (a new figure is made) or the axes to draw into, and returns
the :class:`matplotlib.figure.Figure`.  matplotlib is imported inside the functions only, and
only the object-oriented, backend-neutral API is used (safe under Agg).
"""

from __future__ import annotations

import math

import numpy as np

from analysis.loops import Loops
from analysis.margins import Margins, margins

__all__ = ["bode_margins", "nyquist_plot", "sensitivity_plot", "unwrapped_phase_deg"]


def _new_fig(nrows=1, ncols=1, figsize=(7.0, 4.5), **kw):
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, **kw)
    return fig, axes


def _as_margins(obj) -> Margins:
    if isinstance(obj, Margins):
        return obj
    if isinstance(obj, Loops):
        return margins(obj)
    raise TypeError(f"expected Margins or Loops, got {type(obj).__name__}")


def _axes_pair(ax, sharex=True, figsize=(7.0, 5.5)):
    if ax is None:
        fig, axs = _new_fig(2, 1, figsize=figsize, sharex=sharex)
        return fig, axs[0], axs[1]
    try:
        a0, a1 = ax
    except (TypeError, ValueError):
        raise TypeError("ax must be None or a pair of matplotlib Axes") from None
    return a0.figure, a0, a1


def unwrapped_phase_deg(m: Margins, w, values) -> np.ndarray:
    """Continuous phase (deg) of ``L`` on a grid, on the branch used for the margins.

    The unwrapped phase is shifted by a multiple of 360° so that at the reported gain
    crossover it equals ``phase_margin_deg - 180`` (so PM reads off the -180° line); without
    a crossover the first point is put in (-360°, 0°].

    Parameters
    ----------
    m : Margins
        The margins whose headline crossover fixes the branch.
    w : array_like
        Frequencies (rad/s), increasing.
    values : array_like of complex
        ``L`` at ``w``.

    Returns
    -------
    ndarray
        Phase in degrees.
    """
    ph = np.degrees(np.unwrap(np.angle(values)))
    if m.crossover_rad_s is not None and math.isfinite(m.crossover_rad_s):
        i = int(np.argmin(np.abs(np.log(w / m.crossover_rad_s))))
        target = m.phase_margin_deg - 180.0
        ph = ph + 360.0 * np.round((target - ph[i]) / 360.0)
    else:
        ph = ph - 360.0 * np.ceil(ph[0] / 360.0)
    return ph


def bode_margins(m, ax=None):
    """Bode diagram of the loop ``L`` with every margin marked.

    Parameters
    ----------
    m : Margins or Loops
        Margins (or a loop, whose margins are computed).
    ax : pair of matplotlib Axes, optional
        (magnitude, phase) axes; new figure when None.

    Returns
    -------
    matplotlib.figure.Figure
    """
    m = _as_margins(m)
    lp = m.loops
    # wider than the other figures: the margin box sits to the right of the axes
    fig, am, ap = _axes_pair(ax, figsize=(9.5, 5.5))
    w = lp.frequency_grid(points_per_decade=100)
    Lw = lp.frequency_response("L", w)
    mag_db = 20 * np.log10(np.abs(Lw))
    if lp.discrete and abs(Lw[-1]) < 1e-8 * abs(Lw[-2]):
        w, Lw, mag_db = w[:-1], Lw[:-1], mag_db[:-1]  # a zero at z = -1: only round-off left
    ph = unwrapped_phase_deg(m, w, Lw)
    # show the band where the margins live: two decades around every crossing
    marks = [c.rad_s for c in m.gain_crossovers] + [g.rad_s for g in m.gain_margins]
    marks = [v for v in marks if math.isfinite(v) and v > 0]
    if marks:
        keep = (w >= min(marks) / 100) & (w <= max(marks) * 100)
        w, Lw, mag_db, ph = w[keep], Lw[keep], mag_db[keep], ph[keep]
    am.semilogx(w, mag_db, color="C0", lw=1.6)
    am.axhline(0.0, color="0.4", lw=0.8)
    ap.semilogx(w, ph, color="C0", lw=1.6)
    lo, hi = float(np.nanmin(ph)), float(np.nanmax(ph))
    for k in range(int(np.floor((lo + 180) / 360)), int(np.ceil((hi + 180) / 360)) + 1):
        line = -180.0 + 360.0 * k
        if lo - 45 <= line <= hi + 45:
            ap.axhline(line, color="0.4", lw=0.8, ls="--")
    lines = []
    for c in m.gain_crossovers:
        if not math.isfinite(c.rad_s):
            continue
        for a in (am, ap):
            a.axvline(c.rad_s, color="C2", lw=0.8, ls=":")
        p = np.interp(np.log(c.rad_s), np.log(w), ph)
        ap.annotate("", xy=(c.rad_s, p), xytext=(c.rad_s, p - c.phase_margin_deg),
                    arrowprops={"arrowstyle": "<->", "color": "C2", "lw": 1.5})
        am.plot([c.rad_s], [0.0], "o", color="C2", ms=4)
        lines.append(f"PM {c.phase_margin_deg:.2f}° at {c.rad_s:.4g} rad/s")
    # Magnitude limits: the curve itself (inside the band kept above) plus the end of every
    # margin arrow, capped at ±db_cap.  A fixed ±60 dB window clipped the integrators'
    # low-frequency branch and hid the large margins of lightly damped modes and of the
    # Nyquist frequency; beyond ±200 dB (near-poles/zeros on the unit circle) a curve says
    # nothing more, so those margins are only listed in the box and the curve is clipped.
    db_cap = 200.0
    arrowed = [g for g in m.gain_margins
               if math.isfinite(g.rad_s) and g.rad_s > 0 and abs(g.db) <= db_cap]
    ends = [0.0] + [-g.db for g in arrowed]  # 0 dB line and every arrow's far end
    finite = mag_db[np.isfinite(mag_db)]
    if finite.size:
        ends += [float(finite.min()), float(finite.max())]
    lo, hi = min(ends), max(ends)
    for g in m.gain_margins:
        if g not in arrowed:
            lines.append(f"GM {g.db:+.2f} dB ({g.kind}) at {g.rad_s:.4g} rad/s (not drawn)")
            continue
        color = "C3" if g.kind == "decrease" else "C1"
        am.annotate("", xy=(g.rad_s, 0.0), xytext=(g.rad_s, -g.db),
                    arrowprops={"arrowstyle": "<->", "color": color, "lw": 1.5})
        p = np.interp(np.log(g.rad_s), np.log(w), ph)
        ap.plot([g.rad_s], [p], "o", color=color, ms=4)
        for a in (am, ap):
            a.axvline(g.rad_s, color=color, lw=0.8, ls=":")
        lines.append(f"GM {g.db:+.2f} dB ({g.kind}) at {g.rad_s:.4g} rad/s")
    dm = m.delay_margin_s
    if dm is not None:
        lines.append(f"delay margin {dm:.4g} s")
    lines.append("closed loop " + m.stability_text + (
        f" (Nyquist, Z = {m.nyquist.closed_loop_unstable_poles})" if m.nyquist else ""))
    if m.source == "measured":
        lo_w, hi_w = m.frequency_range_rad_s
        lines.append(f"measured plant: {m.frequency_points} points, {lo_w:.3g} to "
                     f"{hi_w:.3g} rad/s")
        if m.range_warnings:
            lines.append(f"{len(m.range_warnings)} range warning(s), see range_warnings")
    if not m.reliable:
        lines.append("numbers flagged unreliable (see reliability_notes)")
    # right of the magnitude axes, outside them, so that it hides no data (constrained
    # layout makes room for it)
    am.text(1.02, 1.0, "\n".join(lines), transform=am.transAxes, ha="left", va="top",
            fontsize=8, bbox={"boxstyle": "round", "fc": "white", "ec": "0.7"})
    if lp.discrete:
        for a in (am, ap):
            a.axvline(lp.nyquist_rad_s, color="0.2", lw=0.8)
        am.text(lp.nyquist_rad_s, 0.02, "π/h ", transform=am.get_xaxis_transform(),
                fontsize=8, ha="right")
    am.set_title("Bode diagram of the loop L = C_y P" + (
        f" (discrete, h = {lp.dt:.3g} s)" if lp.discrete else " (continuous)"), fontsize=10)
    am.set_ylabel("magnitude (dB)")
    ap.set_ylabel("phase (deg)")
    ap.set_xlabel("frequency (rad/s)")
    pad = 0.05 * (hi - lo) + 5.0
    am.set_ylim(max(-db_cap, lo - pad), min(db_cap, hi + pad))
    for a in (am, ap):
        a.grid(True, which="both", alpha=0.3)
    return fig


def sensitivity_plot(m, ax=None):
    """Magnitudes of ``S``, ``T`` (left) and ``C S``, ``P S`` (right) with their peaks.

    Parameters
    ----------
    m : Margins or Loops
    ax : pair of matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    m = _as_margins(m)
    lp = m.loops
    if ax is None:
        fig, (a0, a1) = _new_fig(1, 2, figsize=(10.0, 4.0))
    else:
        fig, a0, a1 = _axes_pair(ax)
    w = lp.frequency_grid()
    db = {n: 20 * np.log10(np.abs(lp.frequency_response(n, w))) for n in ("S", "T", "CS", "PS")}
    a0.semilogx(w, db["S"], color="C0", label=f"|S|, Ms = {m.ms:.3g}")
    a0.semilogx(w, db["T"], color="C1", label=f"|T|, Mt = {m.mt:.3g}")
    for val, wv, c in ((m.ms, m.ms_rad_s, "C0"), (m.mt, m.mt_rad_s, "C1")):
        if math.isfinite(wv) and wv > 0:
            a0.plot([wv], [20 * np.log10(val)], "o", color=c, ms=4)
    a0.axhline(0.0, color="0.4", lw=0.8)
    a0.set_ylim(max(-80.0, float(np.nanmin(db["T"]))), 20 * np.log10(max(m.ms, m.mt)) + 10)
    a0.set_title("sensitivity S and complementary sensitivity T", fontsize=10)
    a0.set_ylabel("magnitude (dB)")
    a1.semilogx(w, db["CS"], color="C2", label=f"|C S| noise -> u, peak {m.noise_gain_peak:.3g}")
    a1.semilogx(w, db["PS"], color="C3", label=f"|P S| d -> y, peak {m.ps_peak:.3g}")
    for val, wv, c in ((m.noise_gain_peak, m.noise_gain_peak_rad_s, "C2"),
                       (m.ps_peak, m.ps_peak_rad_s, "C3")):
        if math.isfinite(wv) and wv > 0 and val > 0:
            a1.plot([wv], [20 * np.log10(val)], "o", color=c, ms=4)
    top = max(float(np.nanmax(db["CS"])), float(np.nanmax(db["PS"])))
    a1.set_ylim(top - 180.0, top + 10.0)
    a1.set_title("noise to control C S, input disturbance to output P S", fontsize=10)
    a1.set_ylabel("magnitude (dB, own units)")
    for a in (a0, a1):
        a.set_xlabel("frequency (rad/s)")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8, loc="best")
        if lp.discrete:
            a.axvline(lp.nyquist_rad_s, color="0.2", lw=0.8)
    return fig


def nyquist_plot(m, ax=None):
    """Nyquist curve of ``L`` with the unit circle, the Ms circle and the gain margins.

    The Ms circle (centre -1, radius 1/Ms) touches the curve at the peak of ``|S|``.  The
    view is a window around -1 large enough to show every phase crossover; the
    low-frequency branch of loops with integrators leaves it.

    Parameters
    ----------
    m : Margins or Loops
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    m = _as_margins(m)
    lp = m.loops
    if ax is None:
        fig, ax = _new_fig(figsize=(6.0, 5.5))
    else:
        fig = ax.figure
    w = lp.frequency_grid(points_per_decade=400)
    Lw = lp.frequency_response("L", w)
    ax.plot(Lw.real, Lw.imag, color="C0", lw=1.4, label="L(jω), ω > 0")
    ax.plot(Lw.real, -Lw.imag, color="C0", lw=0.8, ls="--", label="ω < 0")
    t = np.linspace(0, 2 * np.pi, 400)
    ax.plot(np.cos(t), np.sin(t), color="0.5", lw=0.8, label="unit circle")
    r = 1.0 / m.ms
    ax.plot(-1 + r * np.cos(t), r * np.sin(t), color="C3", lw=1.0,
            label=f"Ms circle (1/Ms = {r:.3g})")
    ax.plot([-1], [0], "x", color="k", ms=8)
    reach = [1.0 / g.factor for g in m.gain_margins if 1.0 / g.factor < 50]
    R = max(2.0, 1.25 * max(reach, default=1.0))
    labelled = []
    for g in m.gain_margins:
        x = -1.0 / g.factor
        if abs(x) <= R:
            ax.plot([x], [0.0], "o", ms=4, color="C3" if g.kind == "decrease" else "C1")
            # label only points that are apart (several crossings can sit near the origin)
            if abs(g.db) <= 60 and all(abs(x - xl) > 0.08 * R for xl in labelled):
                ax.annotate(f"{g.db:+.1f} dB", (x, 0.0), textcoords="offset points",
                            xytext=(0, 8 if len(labelled) % 2 == 0 else -14), fontsize=8,
                            ha="center")
                labelled.append(x)
    ax.set_xlim(-R, 0.6 * R)
    ax.set_ylim(-0.8 * R, 0.8 * R)
    ax.set_aspect("equal", adjustable="box")
    ax.axhline(0.0, color="0.7", lw=0.6)
    ax.axvline(0.0, color="0.7", lw=0.6)
    ax.set_xlabel("Re L")
    ax.set_ylabel("Im L")
    ax.set_title("Nyquist diagram of L", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(True, alpha=0.3)
    return fig
