"""Report section "Frequency-domain analysis": margins, sensitivities, Nyquist and studies.

Everything here is computed by :mod:`analysis` on ``design.controller_ss()`` and the configured
plant, normalized by ω_c (see :mod:`analysis._scaling`).  The helpers :func:`design_loops` and
:func:`design_margins` are shared with the ``adrc-design margins`` command.
"""

from __future__ import annotations

import numpy as np

from analysis import bode_margins, loops, margins, nyquist_plot, sensitivity_plot
from analysis.studies import study_b_ratio, study_k, study_sample_time

from adrc_design.report._base import ReportFigure, Section
from adrc_design.report._html import esc, fmt, table

__all__ = ["build", "design_loops", "design_margins", "margins_rows", "K_GRID", "B_RATIO_GRID",
           "WOH_GRID"]

#: study grids (k = ω_o/ω_c, b/b0, ω_o h); the design's own value is added to each
K_GRID = np.geomspace(1.5, 20.0, 23)
B_RATIO_GRID = np.geomspace(0.05, 20.0, 41)
WOH_GRID = np.geomspace(1e-3, 1.5, 23)


def design_loops(design, plant, *, extra_delay: int = 0):
    """:class:`analysis.Loops` of an LADRC design on a plant, normalized by ω_c.

    Calls :func:`analysis.loops` on ``design.controller_ss()`` (the controller
    ``(r, y) -> u``) with ``frequency_scale = design.wc``.

    Parameters
    ----------
    design : LADRCDesign
        Continuous or discrete (``h`` set) design.
    plant : LTI
        Continuous plant (discretized by zero-order hold for a discrete design).
    extra_delay : int, optional
        Samples of computation delay (discrete designs).

    Returns
    -------
    analysis.Loops

    Raises
    ------
    TypeError
        ``extra_delay`` is not an integer, or ``plant`` is not a python-control LTI system.
    ValueError
        ``extra_delay < 0``, ``extra_delay > 0`` with a continuous design, or ``plant`` is not
        SISO (raised by :func:`analysis.loops`).
    """
    return loops(design.controller_ss(), plant, extra_delay=extra_delay,
                 frequency_scale=float(design.wc))


def design_margins(design, plant, *, extra_delay: int = 0):
    """:class:`analysis.Margins` of an LADRC design on a plant (see :func:`design_loops`).

    Parameters
    ----------
    design : LADRCDesign
        Continuous or discrete (``h`` set) design.
    plant : LTI
        Continuous plant (discretized by zero-order hold for a discrete design).
    extra_delay : int, optional
        Samples of computation delay (discrete designs).

    Returns
    -------
    analysis.Margins
        :func:`analysis.margins` of :func:`design_loops` (default frequency grid).

    Raises
    ------
    TypeError
        ``extra_delay`` is not an integer, or ``plant`` is not a python-control LTI system.
    ValueError
        ``extra_delay < 0``, ``extra_delay > 0`` with a continuous design, or ``plant`` is not
        SISO (raised by :func:`analysis.loops`).
    """
    return margins(design_loops(design, plant, extra_delay=extra_delay))


def margins_rows(columns):
    """Rows of the margins table for ``columns = [(heading, Margins), ...]``.

    Parameters
    ----------
    columns : sequence of (str, analysis.Margins)
        One table column per pair: its heading and the margins shown in it.

    Returns
    -------
    header : list of str
        ``["", heading, ...]``.
    rows : list of list
        One row per quantity: the label, then one cell per column. Cells are strings, except
        the closed-loop stability cell, an ``("html", markup)`` pair for
        :func:`adrc_design.report._html.table`.
    """

    def gm_list(m, kind):
        gs = [g for g in m.gain_margins if g.kind == kind]
        if not gs:
            return "none"
        return "; ".join(f"{g.db:+.2f} dB (×{g.factor:.3g}) at {fmt(g.rad_s)} rad/s" for g in gs)

    def stab(m):
        return ("html", '<span class="ok">stable</span>') if m.closed_loop_stable else (
            "html", '<span class="bad">UNSTABLE</span>')

    def interval(m):
        if m.b_ratio_stable is None:
            return "— (unstable)"
        lo, hi = m.b_ratio_stable
        return f"{fmt(lo)} … {fmt(hi)}"

    def dm(m):
        if m.delay_margin_s is None:
            return "— (unstable)"
        s = fmt(m.delay_margin_s, unit="s")
        if m.dt > 0 and np.isfinite(m.delay_margin_s):
            s += f" ({m.delay_margin_s / m.dt:.3g} samples)"
        return s

    def hf(m):
        if m.dt > 0:
            return f"{fmt(m.noise_gain_hf)} at π/h"
        if m.noise_gain_rolloff_db_dec:
            order = int(-m.noise_gain_rolloff_db_dec / 20)
            return (f"→ 0, {m.noise_gain_rolloff_db_dec:.0f} dB/dec "
                    f"(≈ {fmt(m.noise_gain_hf_coeff)}/ω^{order})")
        return f"→ {fmt(m.noise_gain_hf)}"

    spec = [
        ("closed loop (from its poles)", stab),
        ("phase margin", lambda m: fmt(m.phase_margin_deg, unit="°")),
        ("gain crossover", lambda m: fmt(m.crossover_rad_s, unit="rad/s")),
        ("gain margin(s), decrease", lambda m: gm_list(m, "decrease")),
        ("gain margin(s), increase", lambda m: gm_list(m, "increase")),
        ("delay margin", dm),
        ("Ms = max |S|", lambda m: f"{fmt(m.ms)} at {fmt(m.ms_rad_s)} rad/s"),
        ("Mt = max |T|", lambda m: f"{fmt(m.mt)} at {fmt(m.mt_rad_s)} rad/s"),
        ("peak |C S| (noise → u)", lambda m: f"{fmt(m.noise_gain_peak)} at "
                                             f"{fmt(m.noise_gain_peak_rad_s)} rad/s"),
        ("high-frequency |C S|", hf),
        ("peak |P S| (input disturbance → y)", lambda m: f"{fmt(m.ps_peak)} at "
                                                        f"{fmt(m.ps_peak_rad_s)} rad/s"),
        ("stable plant-gain range b/b0", interval),
    ]
    header = ["", *[h for h, _ in columns]]
    rows = [[label, *[f(m) for _, m in columns]] for label, f in spec]
    return header, rows


def _with_value(grid, v):
    return np.unique(np.concatenate([np.asarray(grid, dtype=float), [float(v)]]))


def build(ctx) -> Section:
    """Build the frequency-domain section (see the module docstring).

    Margins of the design (plus its continuous counterpart and, with no configured delay,
    one extra sample of delay for a discrete design), Bode / sensitivity / Nyquist figures and
    the studies over ``k = wo/wc`` (:data:`K_GRID`), ``b/b0`` (:data:`B_RATIO_GRID`) and
    ``wo h`` (:data:`WOH_GRID`). Stores the design's margins in
    ``ctx.cache["frequency.margins"]``.

    Parameters
    ----------
    ctx : adrc_design.report.ReportContext
        Design, plant, configuration (``analysis.extra_delay``), cache and progress callback.

    Returns
    -------
    adrc_design.report.Section
    """
    d, plant = ctx.design, ctx.plant
    delay = ctx.config.analysis.extra_delay
    plant_desc = ctx.config.plant.description
    ctx.progress("margins of the design")
    m = design_margins(d, plant, extra_delay=delay)
    ctx.cache["frequency.margins"] = m
    cols = [(("discrete, h = " + fmt(d.h, unit="s")) if d.h else "continuous", m)]
    extra = {}
    if d.h is not None:
        mc = design_margins(d.replace(h=None), plant)
        cols.append(("continuous counterpart", mc))
        extra["margins_continuous"] = mc.to_dict()
        if delay == 0:
            md = design_margins(d, plant, extra_delay=1)
            cols.append(("discrete + 1 sample delay", md))
            extra["margins_extra_delay_1"] = md.to_dict()
    k = float(d.wo / d.wc)
    src_loop = (f"analysis.loops(LADRCDesign(order={d.order}, b0={d.b0:.6g}, wo={d.wo:.6g}, "
                f"wc={d.wc:.6g}, h={d.h}, p_on={d.p_on!r}).controller_ss(), plant"
                f"{', extra_delay=%d' % delay if delay else ''})")
    figs = [
        ReportFigure("bode", "Bode diagram of the loop L = C_y P (loop broken at the plant "
                     "input) with every gain crossover (phase margin, green), gain-decrease "
                     "(red) and gain-increase (orange) margin marked.",
                     f"analysis.plots.bode_margins(analysis.margins({src_loop}))",
                     bode_margins(m)),
        ReportFigure("sensitivities", "Left: |S| and |T| with their peaks Ms and Mt. Right: "
                     "sensor noise to control |C S| and input disturbance to output |P S|.",
                     f"analysis.plots.sensitivity_plot(analysis.margins({src_loop}))",
                     sensitivity_plot(m)),
        ReportFigure("nyquist", "Nyquist diagram of L with the unit circle and the Ms circle "
                     "(centre -1, radius 1/Ms); dots mark the gain margins on the negative "
                     "real axis.", f"analysis.plots.nyquist_plot(analysis.margins({src_loop}))",
                     nyquist_plot(m)),
    ]
    ctx.progress("study over k = wo/wc")
    sk = study_k(lambda kk: d.replace(wo=kk * float(d.wc)).controller_ss(), plant,
                 _with_value(K_GRID, k), marker=k, extra_delay=delay)
    figs.append(ReportFigure(
        "study-k", f"Margins, sensitivity peaks and peak noise gain |C S| against "
        f"k = ω_o/ω_c at fixed ω_c = {d.wc:.4g} rad/s (dashed: this design, k = {k:.3g}).",
        "analysis.studies.study_k(k -> design.replace(wo=k*wc).controller_ss(), plant, k grid)",
        sk.plot()))
    ctx.progress("study over b/b0")
    sb = study_b_ratio(d.controller_ss(), plant, B_RATIO_GRID, extra_delay=delay)
    figs.append(ReportFigure(
        "study-b-ratio", "Margins against the plant-gain mismatch b/b0 (the plant scaled, the "
        "controller unchanged); shaded: closed loop unstable.",
        "analysis.studies.study_b_ratio(design.controller_ss(), plant, b/b0 grid)", sb.plot()))
    studies = {"k": sk.to_dict(), "b_ratio": sb.to_dict()}
    woh = None if d.h is None else float(d.wo * d.h)
    ctx.progress("study over wo*h")
    grid = WOH_GRID if woh is None else _with_value(WOH_GRID, woh)
    sh = study_sample_time(lambda hh: d.replace(h=hh).controller_ss(), plant,
                           grid / float(d.wo), wo=float(d.wo), marker=woh, extra_delay=delay)
    figs.append(ReportFigure(
        "study-sample-time", "Margins of the discrete (current-estimator) implementation "
        "against ω_o h" + (f" (dashed: this design, ω_o h = {woh:.3g})" if woh else "")
        + "; the left end approaches the continuous design.",
        "analysis.studies.study_sample_time(h -> design.replace(h=h).controller_ss(), plant, "
        "h grid)", sh.plot()))
    studies["wo_h"] = sh.to_dict()

    header, rows = margins_rows(cols)
    woh_txt = f", ω_o h = {woh:.4g}" if woh else ""
    timing = ("sample time h = " + esc(fmt(float(d.h), 6)) + " s (current estimator)"
              if d.h else "continuous time")
    body = [
        f"<p>Design: order n = {d.order}, b0 = {esc(fmt(float(d.b0), 6))}, "
        f"ω_o = {esc(fmt(float(d.wo), 6))} rad/s, ω_c = {esc(fmt(float(d.wc), 6))} rad/s "
        f"(k = ω_o/ω_c = {k:.4g}{woh_txt}), P term on {esc(d.p_on)}; "
        f"{timing}"
        f"{', plus %d sample(s) of computation delay' % delay if delay else ''}.</p>",
        f"<p>Plant: {esc(plant_desc)}"
        f"{' (zero-order-hold discretized at h)' if d.h else ''}.</p>",
        table(header, rows),
        "<p>Definitions. L = C_y P with C_y the controller's y → u channel negated; "
        "S = 1/(1+L), T = L/(1+L). Stability is decided from the closed-loop poles. A "
        "<i>decrease</i> gain margin is a phase crossover where |L| &gt; 1: the loop gain may "
        "drop by that factor before instability (LADRC on b/s² is conditionally stable: the "
        "observer's integrator gives L a triple integrator). An <i>increase</i> margin is where "
        "|L| &lt; 1. The stable plant-gain range b/b0 lies between the nearest decrease and "
        "increase margins and is confirmed from the closed-loop poles. The delay margin is the "
        "smallest extra loop delay that puts a gain crossover on -1. All quantities are "
        "computed in frequency normalized by ω_c on balanced realizations (the paper's scale "
        "spans ~20 decades) and found by root refinement on a dense grid.</p>",
    ]
    summary = {"margins": m.to_dict(), **extra, "k_ratio": k, "wo_h": woh,
               "plant": ctx.config.plant.to_dict(), "studies": studies}
    return Section(title="Frequency-domain analysis", html="\n".join(body),
                   figures=tuple(figs), summary=summary)
