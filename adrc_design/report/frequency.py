"""Report section "Frequency-domain analysis": margins, sensitivities, Nyquist and studies.

Everything here is computed by :mod:`analysis` on ``design.controller_ss()`` and the configured
plant, normalized by ω_c for a model (see :mod:`analysis._scaling`).  The helpers
:func:`design_loops` and :func:`design_margins` take a model or a measured frequency response.

A measured plant (``[plant] kind = "frd"``) is analysed on its data: stability by the Nyquist
criterion (:func:`analysis.frd_margins`), decided only where the data decide it, every margin
with the bounds the data allow (:mod:`analysis.resolution`), the studies on the same data; the
section says where the data came from (file, rows, frequency range), what they resolve, shows
the cautions about the measured range and overlays the data with the identified
high-frequency asymptote ``b / s^n`` (:func:`adrc_design.identify.identify_frd`) in a Bode
figure.  Every sentence of the definitions is read off the loop (its integrators, its kinds of
gain margin, how stability was decided).
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass

import numpy as np

from adrc_design._validation import check_choice
from adrc_design.design import FEEDFORWARD_SOURCES, LADRCDesign, reference_maps
from adrc_design.design import TD_BANDWIDTH_RATIO
from adrc_design.limits import MAX_WO_H
from adrc_design.report._base import ReportFigure, Section
from adrc_design.report._html import esc, fmt, table
from adrc_design.specdesign import is_frd, plant_margins
from analysis import (
    bode_margins,
    frd_loops,
    loops,
    nyquist_plot,
    sensitivity_plot,
)
from analysis.frd import SUBSAMPLES
from analysis.studies import study_b_ratio, study_k, study_sample_time, sweep

__all__ = ["build", "design_loops", "design_margins", "margins_rows", "plot_measured_bode",
           "K_GRID", "B_RATIO_GRID", "WOH_GRID", "TrackingErrorGain", "TD_BANDWIDTH_RATIO",
           "ROUNDOFF", "TRACKING_RANGE", "tracking_frequency_range", "check_tracking_frequency",
           "delayed_plant", "tracking_maps", "tracking_error_gain", "plot_tracking_maps"]

#: study grids (k = ω_o/ω_c, b/b0, ω_o h); the design's own value is added to each
K_GRID = np.geomspace(1.5, 20.0, 23)
B_RATIO_GRID = np.geomspace(0.05, 20.0, 41)
WOH_GRID = np.geomspace(1e-3, 1.5, 23)


def design_loops(design, plant, *, extra_delay: int = 0, unstable_plant_poles: int = 0,
                 plant_integrators: int = 0):
    """:class:`analysis.Loops` of an LADRC design on a plant, normalized by ω_c.

    Calls :func:`analysis.loops` on ``design.controller_ss()`` (the controller
    ``(r, y) -> u``) with ``frequency_scale = design.wc``, or :func:`analysis.frd_loops` for a
    measured plant.

    Parameters
    ----------
    design : LADRCDesign
        Continuous or discrete (``h`` set) design.
    plant : LTI, control.FrequencyResponseData or MeasuredFRD
        Continuous plant (discretized by zero-order hold for a discrete design).
    extra_delay : int, optional
        Samples of computation delay (discrete designs).
    unstable_plant_poles : int, optional
        Unstable poles of a measured plant (the Nyquist criterion's ``P``).
    plant_integrators : int, optional
        Integrators of a measured plant.

    Returns
    -------
    analysis.Loops or analysis.FRDLoops

    Raises
    ------
    TypeError
        ``extra_delay`` is not an integer, or ``plant`` is not a python-control LTI system.
    ValueError
        ``extra_delay < 0``, ``extra_delay > 0`` with a continuous design, or ``plant`` is not
        SISO (raised by :func:`analysis.loops`).
    """
    if is_frd(plant):
        frd = plant.frd() if hasattr(plant, "frd") else plant
        return frd_loops(design.controller_ss(), frd, unstable_plant_poles=unstable_plant_poles,
                         plant_integrators=plant_integrators, extra_delay=extra_delay)
    return loops(design.controller_ss(), plant, extra_delay=extra_delay,
                 frequency_scale=float(design.wc))


def design_margins(design, plant, *, extra_delay: int = 0, unstable_plant_poles: int = 0,
                   plant_integrators: int = 0):
    """:class:`analysis.Margins` of an LADRC design on a plant (see :func:`design_loops`).

    Parameters
    ----------
    design : LADRCDesign
        Continuous or discrete (``h`` set) design.
    plant : LTI, control.FrequencyResponseData or MeasuredFRD
        Continuous plant (discretized by zero-order hold for a discrete design).
    extra_delay : int, optional
        Samples of computation delay (discrete designs).
    unstable_plant_poles : int, optional
        Unstable poles of a measured plant.
    plant_integrators : int, optional
        Integrators of a measured plant.

    Returns
    -------
    analysis.Margins
        :func:`adrc_design.specdesign.plant_margins` (default frequency grid).

    Raises
    ------
    TypeError
        ``extra_delay`` is not an integer, or ``plant`` is not a python-control LTI system.
    ValueError
        ``extra_delay < 0``, ``extra_delay > 0`` with a continuous design, or ``plant`` is not
        SISO (raised by :func:`analysis.loops`).
    """
    return plant_margins(design, plant, extra_delay=extra_delay,
                         unstable_plant_poles=unstable_plant_poles,
                         plant_integrators=plant_integrators)


def plot_measured_bode(measured, identification, ax=None):
    """Bode diagram of a measured response with the identified asymptote ``b / s^n``.

    Parameters
    ----------
    measured : adrc_design.measured.MeasuredFRD
        The data.
    identification : adrc_design.identify.FrdIdentification
        Its identification (the band is shaded; no asymptote is drawn without a gain).
    ax : sequence of two matplotlib Axes, optional
        (magnitude, phase) axes; a new figure when None.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True)
    else:
        fig = ax[0].figure
    w = np.asarray(measured.omega)
    P = np.asarray(measured.response)
    am, ap = ax
    am.loglog(w, np.abs(P), ".", ms=2.5, color="C0", label=f"measured ({measured.rows} points)")
    ap.semilogx(w, np.rad2deg(np.unwrap(np.angle(P))), ".", ms=2.5, color="C0")
    r = identification
    if r.b is not None:
        model = abs(r.b) / w ** r.order
        ok = "trusted" if r.trusted else "NOT trusted"
        am.loglog(w, model, "-", color="C1", lw=1.2,
                  label=f"identified |b|/ω^{r.order}, b = {r.b:.4g} ({ok})")
        ph = -90.0 * r.order + (0.0 if r.b > 0 else -180.0)
        # the same branch as the unwrapped data at the band's lower end
        lo = r.band_rad_s[0]
        k = int(np.clip(np.searchsorted(w, lo), 0, w.size - 1))
        data_ph = float(np.rad2deg(np.unwrap(np.angle(P)))[k])
        ph += 360.0 * round((data_ph - ph) / 360.0)
        ap.semilogx(w, np.full_like(w, ph), "-", color="C1", lw=1.2)
    for a in ax:
        a.axvspan(*r.band_rad_s, color="C1", alpha=0.12, lw=0, label="fit band" if a is am
                  else None)
        for f in r.resonances_rad_s:
            a.axvline(f, color="C3", lw=0.8, ls=":")
        for f in r.antiresonances_rad_s:
            a.axvline(f, color="C2", lw=0.8, ls=":")
        a.grid(True, which="both", alpha=0.3)
    am.set_ylabel("|P|")
    ap.set_ylabel("phase (deg)")
    ap.set_xlabel("ω (rad/s)")
    am.legend(fontsize=8, loc="lower left")
    am.set_title("Measured frequency response and the identified asymptote "
                 "(dotted: resonances red, anti-resonances green)", fontsize=9)
    return fig


# ----------------------------------------------------------------------------- tracking maps
#: ``|e/r|`` below this is zero to the precision of ``1 - T_ry`` in double precision (the
#: ideal continuous loop with exact feedforward tracks exactly: its computed error is ~1e-15)
ROUNDOFF = 1e-12

#: the frequencies where the tracking error is evaluated, in units of (wc, wo):
#: ``1e-6 wc <= omega <= 1e6 wo`` (and below the Nyquist frequency pi/h for a discrete design)
TRACKING_RANGE = (1e-6, 1e6)


@dataclass(frozen=True)
class TrackingErrorGain:
    """``|e/r|`` of a loop at one frequency, without and with reference feedforward.

    Attributes
    ----------
    frequency_hz : float
        The frequency (Hz).
    feedforward : str
        The feedforward source compared with none (``"none"`` gives one value only).
    none : float
        ``|T_re(j omega)|`` of the law without feedforward.
    with_feedforward : float or None
        ``|T_re(j omega)|`` with ``feedforward`` (None when it is ``"none"``).
    r_to_y_none, r_to_y_with_feedforward : float or None
        ``|T_ry(j omega)|`` of the same two laws.
    """

    frequency_hz: float
    feedforward: str
    none: float
    with_feedforward: float | None
    r_to_y_none: float
    r_to_y_with_feedforward: float | None

    def to_dict(self) -> dict:
        """JSON-ready: ``{"frequency_hz", "none", <feedforward>}`` (``|e/r|`` values).

        Returns
        -------
        dict
        """
        out = {"frequency_hz": self.frequency_hz, "none": self.none}
        if self.feedforward != "none":
            out[self.feedforward] = self.with_feedforward
        return out

    def text(self) -> str:
        """One line: ``|e/r|`` at the frequency, without and with the feedforward.

        Returns
        -------
        str
        """
        parts = [f"none {_gain_text(self.none)}"]
        if self.feedforward != "none":
            parts.append(f"{self.feedforward} {_gain_text(self.with_feedforward)}")
            if self.with_feedforward >= ROUNDOFF and self.none > 0:
                parts.append(f"ratio {self.none / self.with_feedforward:.3g}")
        return f"|e/r| at {self.frequency_hz:.6g} Hz: " + ", ".join(parts)


def _gain_text(v: float) -> str:
    return f"< {ROUNDOFF:g} (zero to round-off)" if v < ROUNDOFF else f"{v:.4g}"


def tracking_frequency_range(design) -> tuple[float, float]:
    """The frequencies (Hz) where :func:`tracking_error_gain` evaluates the maps.

    ``TRACKING_RANGE[0] wc`` to ``TRACKING_RANGE[1] wo`` in rad/s, and for a discrete design
    strictly below the Nyquist frequency ``1 / (2 h)``.

    Parameters
    ----------
    design : LADRCDesign
        The design.

    Returns
    -------
    (float, float)
        Lowest and highest frequency in Hz (the upper end excluded for a discrete design).
    """
    lo = TRACKING_RANGE[0] * float(design.wc) / (2 * math.pi)
    hi = TRACKING_RANGE[1] * float(design.wo) / (2 * math.pi)
    if design.h is not None:
        hi = min(hi, 0.5 / float(design.h))
    return lo, hi


def check_tracking_frequency(design, frequency_hz, name: str = "frequency_hz") -> float:
    """``frequency_hz`` as a float inside :func:`tracking_frequency_range`, or a named error.

    Parameters
    ----------
    design : LADRCDesign
        The design whose range applies.
    frequency_hz : float
        The frequency in Hz.
    name : str, optional
        How the caller names the value in messages (e.g. ``"--tracking-frequency"``).

    Returns
    -------
    float

    Raises
    ------
    TypeError
        Not a real number.
    ValueError
        Not finite, ``<= 0`` or outside the range.
    """
    if isinstance(frequency_hz, bool) or not isinstance(frequency_hz, numbers.Real):
        raise TypeError(f"{name} must be a number (Hz), got {type(frequency_hz).__name__}")
    f = float(frequency_hz)
    if not (math.isfinite(f) and f > 0):
        raise ValueError(f"{name} must be finite and > 0 (Hz), got {f!r}")
    lo, hi = tracking_frequency_range(design)
    discrete = design.h is not None and hi == 0.5 / float(design.h)
    if f < lo or f > hi or (discrete and f >= hi):
        top = (f"below the Nyquist frequency 1/(2h) = {hi:.6g} Hz" if discrete
               else f"<= {TRACKING_RANGE[1]:g} wo = {hi:.6g} Hz")
        raise ValueError(f"{name} must be >= {TRACKING_RANGE[0]:g} wc = {lo:.6g} Hz and {top}, "
                         f"got {f:.6g} Hz")
    return f


def delayed_plant(design, plant, extra_delay: int = 0):
    """The plant seen by the controller with ``extra_delay`` samples of computation delay.

    Parameters
    ----------
    design : LADRCDesign
        Its ``h`` is the sample time of the delay.
    plant : control.StateSpace or control.TransferFunction
        Continuous (discretized here by zero-order hold) or sampled at ``h``.
    extra_delay : int, optional
        Samples by which the control input is delayed (0: the plant itself).

    Returns
    -------
    control.StateSpace or control.TransferFunction
        ``plant`` for ``extra_delay = 0``; else ``z^-d`` times its ZOH equivalent at ``h``.

    Raises
    ------
    TypeError
        ``extra_delay`` is not an integer.
    ValueError
        ``extra_delay < 0``, or ``> 0`` with a continuous design.
    """
    import control

    if isinstance(extra_delay, bool) or not isinstance(extra_delay, numbers.Integral):
        raise TypeError(f"extra_delay must be an integer, got {type(extra_delay).__name__}")
    if extra_delay < 0:
        raise ValueError(f"extra_delay must be >= 0, got {extra_delay}")
    if extra_delay == 0:
        return plant
    if design.h is None:
        raise ValueError("extra_delay needs a discrete design (h)")
    P = control.ss(plant)
    if not P.dt:
        P = control.c2d(P, design.h, "zoh")
    z_d = control.ss(control.tf([1.0], [1.0] + [0.0] * int(extra_delay), dt=P.dt))
    return control.series(z_d, P)


def tracking_maps(design, plant, feedforward: str = "none", *, extra_delay: int = 0,
                  omega=None):
    """:func:`adrc_design.design.reference_maps` with the report's conventions.

    A computation delay is put in front of the plant (:func:`delayed_plant`); ``"td"`` uses a
    tracking differentiator of bandwidth ``TD_BANDWIDTH_RATIO * wo``.

    Parameters
    ----------
    design : LADRCDesign
        Continuous or discrete.
    plant : control.StateSpace or control.TransferFunction
        The plant model (a measured response is not supported by ``reference_maps``).
    feedforward : {"none", "exact", "preview", "td"}
        The derivative source.
    extra_delay : int, optional
        Samples of computation delay (discrete designs).
    omega : array_like, optional
        Frequencies in rad/s (default: that of ``reference_maps``).

    Returns
    -------
    adrc_design.design.ReferenceMaps

    Raises
    ------
    ValueError
        From :func:`delayed_plant` or ``reference_maps`` (an unknown ``feedforward``,
        ``"preview"`` of a continuous design, a ``"td"`` bandwidth out of the sampled range).
    """
    ff = check_choice("feedforward", feedforward, FEEDFORWARD_SOURCES)
    wd = TD_BANDWIDTH_RATIO * float(design.wo) if ff == "td" else None
    return reference_maps(design, delayed_plant(design, plant, extra_delay), ff,
                          td_bandwidth=wd, omega=omega)


def tracking_error_gain(design, plant, frequency_hz: float, feedforward: str = "exact", *,
                        extra_delay: int = 0) -> TrackingErrorGain:
    """``|e/r|`` and ``|y/r|`` at ``frequency_hz`` without and with ``feedforward``.

    Parameters
    ----------
    design : LADRCDesign
        Continuous or discrete.
    plant : control.StateSpace or control.TransferFunction
        The plant model.
    frequency_hz : float
        Inside :func:`tracking_frequency_range`.
    feedforward : {"none", "exact", "preview", "td"}, optional
        The source compared with the law without feedforward (default ``"exact"``).
    extra_delay : int, optional
        Samples of computation delay (discrete designs).

    Returns
    -------
    TrackingErrorGain

    Raises
    ------
    TypeError
        ``design`` is not an LADRCDesign, or a non-numeric ``frequency_hz``.
    ValueError
        ``frequency_hz`` out of range, or as :func:`tracking_maps`.
    """
    if not isinstance(design, LADRCDesign):
        raise TypeError(f"design must be an LADRCDesign, got {type(design).__name__}")
    f = check_tracking_frequency(design, frequency_hz)
    ff = check_choice("feedforward", feedforward, FEEDFORWARD_SOURCES)
    w = np.array([2 * math.pi * f])
    base = tracking_maps(design, plant, "none", extra_delay=extra_delay, omega=w)
    e0, y0 = float(base.magnitude("r_to_e")[0]), float(base.magnitude("r_to_y")[0])
    e1 = y1 = None
    if ff != "none":
        m = tracking_maps(design, plant, ff, extra_delay=extra_delay, omega=w)
        e1, y1 = float(m.magnitude("r_to_e")[0]), float(m.magnitude("r_to_y")[0])
    return TrackingErrorGain(f, ff, e0, e1, y0, y1)


def plot_tracking_maps(maps, *, marker_hz: float | None = None, ax=None):
    """Magnitudes of ``r -> y`` (top) and ``r -> e`` (bottom) for several feedforward sources.

    Parameters
    ----------
    maps : sequence of adrc_design.design.ReferenceMaps
        One curve per map (labelled by its ``feedforward``).
    marker_hz : float, optional
        A frequency (Hz) marked by a dashed vertical line (the reference's).
    ax : sequence of two matplotlib Axes, optional
        (``r -> y``, ``r -> e``) axes; a new figure when None.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True)
    else:
        fig = ax[0].figure
    ay, ae = ax
    for i, m in enumerate(maps):
        label = "no feedforward" if m.feedforward == "none" else f"feedforward: {m.feedforward}"
        ay.semilogx(m.omega, 20 * np.log10(m.magnitude("r_to_y")), color=f"C{i}", label=label)
        # the round-off floor, not zero, is what a log axis can show
        ae.loglog(m.omega, np.maximum(m.magnitude("r_to_e"), ROUNDOFF * 1e-3), color=f"C{i}",
                  label=label)
    if marker_hz is not None:
        for a in ax:
            a.axvline(2 * math.pi * marker_hz, color="0.4", ls="--", lw=0.9)
    ae.axhline(ROUNDOFF, color="0.6", ls=":", lw=0.8, label="round-off level")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    ay.set_ylabel("|r → y| (dB)")
    ae.set_ylabel("|r → e|, e = r - y")
    ae.set_xlabel("ω (rad/s)")
    ay.legend(fontsize=8, loc="lower left")
    ae.legend(fontsize=8, loc="lower right")
    ay.set_title("Reference tracking with and without feedforward (dashed: the reference "
                 "frequency)", fontsize=9)
    return fig


def margins_rows(columns):
    """Rows of the margins table for ``columns = [(heading, Margins), ...]``.

    A measured plant's cells carry the bounds the data allow (``lo … hi``) and say where
    the data do not resolve a margin; an undecided verdict reads "not decided", never
    "unstable".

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

    def rng(m, lo, hi, unit=""):
        if m.source != "measured":
            return ""
        top = "∞" if hi == math.inf else fmt(hi)
        if top == fmt(lo):
            return " (bounds equal to the digits shown)"
        return f" ({fmt(lo)} … {top}{(' ' + unit) if unit else ''})"

    def flag(m, ok):
        return "" if m.source != "measured" or ok else ", not resolved by the data"

    def absent(m):
        return "— (unstable)" if m.closed_loop_stable is False else "— (not decided)"

    def gm_list(m, kind):
        gs = [g for g in m.gain_margins if g.kind == kind]
        if not gs:
            return "none"
        out = []
        for g in gs:
            f = f"×{g.factor:.3g}"
            if m.source == "measured":
                lo, hi = g.factor_range
                f += f", ×{fmt(lo)} … {'∞' if hi == math.inf else fmt(hi)}"
            out.append(f"{g.db:+.2f} dB ({f}) at {fmt(g.rad_s)} rad/s{flag(m, g.resolved)}")
        return "; ".join(out)

    def stab(m):
        if m.closed_loop_stable is None:
            text = ("not decided by the data" if m.source == "measured"
                    else "numerically unreliable")
            return ("html", f'<span class="bad">{text}</span>')
        return ("html", '<span class="ok">stable</span>') if m.closed_loop_stable else (
            "html", '<span class="bad">UNSTABLE</span>')

    def pm(m):
        c = m.headline_crossover
        if c is None:
            return fmt(None)
        return (fmt(m.phase_margin_deg, unit="°") + rng(m, *c.phase_margin_range_deg, "°")
                + flag(m, m.resolved_margins["phase_margin"]))

    def wgc(m):
        c = m.headline_crossover
        if c is None:
            return fmt(None)
        return fmt(m.crossover_rad_s, unit="rad/s") + rng(m, *c.rad_s_range)

    def interval(m):
        if m.b_ratio_stable is None:
            return absent(m)
        lo, hi = m.b_ratio_stable
        s = f"{fmt(lo)} … {fmt(hi)}"
        if m.source == "measured":
            (a0, a1), (b0, b1) = m.b_ratio_stable_range
            s += (f" (low end {fmt(a0)} … {fmt(a1)}, high end {fmt(b0)} … {fmt(b1)}"
                  f"{flag(m, m.resolved_margins['b_ratio_stable'])})")
        return s

    def dm(m):
        if m.delay_margin_s is None:
            return absent(m)
        s = fmt(m.delay_margin_s, unit="s")
        if m.dt > 0 and np.isfinite(m.delay_margin_s):
            s += f" ({m.delay_margin_s / m.dt:.3g} samples)"
        return s + rng(m, *m.delay_margin_range_s, "s")

    def peak(name):
        def cell(m):
            return (f"{fmt(getattr(m, name))} at {fmt(getattr(m, name + '_rad_s'))} rad/s"
                    + rng(m, *getattr(m, name + "_range")) + flag(m, m.resolved_margins[name]))
        return cell

    def ps(m):
        return (f"{fmt(m.ps_peak)} at {fmt(m.ps_peak_rad_s)} rad/s" + rng(m, *m.ps_peak_range)
                + flag(m, m.resolved_margins["ps_peak"]))

    def hf(m):
        if m.dt > 0:
            return f"{fmt(m.noise_gain_hf)} at π/h"
        if m.noise_gain_rolloff_db_dec:
            order = int(-m.noise_gain_rolloff_db_dec / 20)
            return (f"→ 0, {m.noise_gain_rolloff_db_dec:.0f} dB/dec "
                    f"(≈ {fmt(m.noise_gain_hf_coeff)}/ω^{order})")
        if m.source == "measured":
            return f"{fmt(m.noise_gain_hf)} at the highest measured frequency"
        return f"→ {fmt(m.noise_gain_hf)}"

    spec = [
        ("closed loop (" + ("from its poles" if columns and columns[0][1].stability_method
                            == "closed-loop poles" else "Nyquist criterion") + ")", stab),
        ("phase margin", pm),
        ("gain crossover", wgc),
        ("gain margin(s), decrease", lambda m: gm_list(m, "decrease")),
        ("gain margin(s), increase", lambda m: gm_list(m, "increase")),
        ("delay margin", dm),
        ("Ms = max |S|", peak("ms")),
        ("Mt = max |T|", peak("mt")),
        ("peak |C S| (noise → u)", peak("noise_gain_peak")),
        ("high-frequency |C S|", hf),
        ("peak |P S| (input disturbance → y)", ps),
        ("stable plant-gain range b/b0", interval),
    ]
    header = ["", *[h for h, _ in columns]]
    rows = [[label, *[f(m) for _, m in columns]] for label, f in spec]
    return header, rows


def _definitions(m, frd: bool, kw: dict) -> str:
    """The definitions paragraph, every claim read off this loop's margins."""
    lp = m.loops
    k = lp.integrators
    if frd:
        stab = ("Stability is decided by the Nyquist criterion, Z = N + P, with "
                f"{lp.unstable_plant_poles} unstable plant pole(s) as configured and "
                f"{lp.controller_unstable_poles} of the controller's, and only where the -1 "
                "point lies outside the interpolation bound of L (elsewhere the data cannot "
                "decide, and the report says where and how many points per decade it would "
                "need).")
        ints = (f"L has {k} integrator(s): {lp.controller_integrators} of the controller and "
                f"{lp.plant_integrators} declared for the plant.")
    else:
        stab = "Stability is decided from the closed-loop poles."
        ints = f"L has {k} integrator(s) (its low-frequency slope)."
    dec = [g for g in m.gain_margins if g.kind == "decrease"]
    inc = [g for g in m.gain_margins if g.kind == "increase"]
    if m.closed_loop_stable and dec and inc:
        cond = (" This loop is conditionally stable: it has both kinds, and lowering its gain "
                "beyond the nearest decrease margin destabilizes it.")
    elif m.closed_loop_stable and dec:
        cond = " This loop has decrease margins only: lowering its gain destabilizes it."
    else:
        cond = ""
    check = ("counted by the Nyquist criterion at one plant gain inside each interval, between "
             "bands of b/b0 the data leave undecided" if frd else
             "confirmed from the closed-loop poles at one plant gain inside each interval")
    if frd:
        how = (f"The controller is evaluated exactly (normalized by {lp.frequency_scale:.4g} "
               "rad/s, the geometric mean of the measured range); the plant is the measured "
               "response, interpolated linearly in ln P between its points, and every margin "
               "carries the bound the data allow there (curvature and noise of the data): "
               "crossings and peaks are searched on the measured points and "
               f"{SUBSAMPLES} points per interval and refined on the interpolant.")
    else:
        roots = np.concatenate([np.atleast_1d(lp.L.poles()), np.atleast_1d(lp.L.zeros())])
        roots = roots[np.isfinite(roots)]
        if lp.dt > 0:
            roots = np.log(roots[np.abs(roots) > 0]) / lp.dt
        mag = np.abs(roots)
        mag = mag[mag > 1e-9 * mag.max()] if mag.size else mag
        span = (f" (the poles and zeros of L span {math.log10(mag.max() / mag.min()):.1f} "
                "decades)" if mag.size > 1 else "")
        how = ("All quantities are computed in frequency normalized by "
               f"{lp.frequency_scale:.4g} rad/s on balanced realizations{span} and found by root "
               "refinement on a dense grid.")
    return ("<p>Definitions. L = C_y P with C_y the controller's y → u channel negated; "
            f"S = 1/(1+L), T = L/(1+L). {stab} A <i>decrease</i> gain margin is a phase "
            "crossover where |L| &gt; 1: the loop gain may drop by that factor before "
            "instability; an <i>increase</i> margin is one where |L| &lt; 1. "
            f"{esc(ints)}{cond} The stable plant-gain range b/b0 lies between the nearest "
            f"decrease and increase margins and is {check}. The delay margin is the smallest "
            f"extra loop delay that puts a gain crossover on -1. {esc(how)}</p>")


def _resolution_html(m) -> str:
    """What the measured data resolve: noise, unresolved bands, undecided verdicts."""
    r = m.resolution
    if r is None:
        return ""
    flagged = np.nonzero(r.flagged)[0]
    noise = (f"The data's noise is about {r.noise_sigma:.2g} in ln P (σ of one point: "
             f"{100 * r.noise_sigma:.2g} % in magnitude, {math.degrees(r.noise_sigma):.2g}° in "
             "phase, estimated from the third differences)")
    bands = (f"; {flagged.size} of its {r.intervals} intervals are not resolved by the grid "
             "(a phase step above 20° or a magnitude change above 0.25 in ln|P| beyond the "
             "local slope, listed in the cautions)" if flagged.size else
             "; every interval is resolved")
    names = {"phase_margin": "the phase margin", "gain_crossovers": "the gain crossovers",
             "gain_margins": "the gain margins", "delay_margin": "the delay margin",
             "ms": "Ms", "mt": "Mt", "noise_gain_peak": "the peak |C S|",
             "ps_peak": "the peak |P S|", "b_ratio_stable": "the stable b/b0 range"}
    unresolved = [names[k] for k, ok in m.resolved_margins.items() if not ok and k in names]
    verdict = ("The stability verdict is decided by the data."
               if m.closed_loop_stable is not None else
               "<b>The data cannot decide the stability verdict</b>: "
               + esc("; ".join(u.text() for u in m.undecided if u.what == "stability")
                     or "; ".join(m.reliability_notes)) + ".")
    margins_ = ("Every margin is resolved: the ranges in the table are its bounds."
                if not unresolved else
                "Not resolved by the data: " + esc(", ".join(unresolved))
                + " (the table gives the bounds the data allow).")
    return f"<p>Resolution of the measured data. {esc(noise + bands)}. {verdict} {margins_}</p>"


def _with_value(grid, v):
    return np.unique(np.concatenate([np.asarray(grid, dtype=float), [float(v)]]))


def _tracking(ctx, d, plant, frd: bool, delay: int):
    """Figure, paragraph and summary of the reference-tracking maps (none vs exact)."""
    if frd:
        note = ("The reference-tracking maps r → y and r → e are not computed for a measured "
                "plant: adrc_design.design.reference_maps takes a model (state space or "
                "transfer function) only. Feedforward leaves the loop L, hence every margin "
                "above, unchanged.")
        return None, f"<p>{esc(note)}</p>", {"skipped": note}
    scen = ctx.config.tables.get("scenario")
    f_ref = getattr(scen, "frequency", None)
    lo, hi = tracking_frequency_range(d)
    why = "the scenario's reference frequency"
    if f_ref is None or not lo <= f_ref < hi:
        why = (("the scenario's reference has no single frequency" if f_ref is None else
                f"the scenario's reference frequency {fmt(f_ref, 4)} Hz is outside "
                f"{fmt(lo, 4)} … {fmt(hi, 4)} Hz") + ": ω_c/10 instead")
        f_ref = float(d.wc) / 10 / (2 * math.pi)
    ctx.progress("reference-tracking maps")
    g = tracking_error_gain(d, plant, f_ref, "exact", extra_delay=delay)
    maps = [tracking_maps(d, plant, ff, extra_delay=delay) for ff in ("none", "exact")]
    fig = ReportFigure(
        "tracking", "Reference tracking: |r → y| and |r → e| (e = r - y) without feedforward "
        "and with the exact-derivative feedforward u0 = Σ k_i (r^(i-1) - z_i) + r^(n) "
        "(dashed: the reference frequency). Values below the dotted line are zero to "
        "round-off.",
        f"adrc_design.report.frequency.plot_tracking_maps([reference_maps(design, plant, ff) "
        f"for ff in ('none', 'exact')], marker_hz={f_ref:.6g})",
        plot_tracking_maps(maps, marker_hz=f_ref))
    e0, e1 = g.none, g.with_feedforward
    if e1 < ROUNDOFF:
        cmp_ = (f"with exact feedforward it is zero to round-off (below {ROUNDOFF:g}): the loop "
                "tracks r exactly")
    else:
        cmp_ = (f"with exact feedforward {esc(fmt(e1, 4))} ({e0 / e1:.3g} times smaller), "
                "the rest being the observer's estimation error of the total "
                "disturbance")
    # what the designed closed loop alone leaves, |1 - wc^n/(jw + wc)^n|: the lag is named
    # as the cause only when the loop's own |e/r| is that size
    s_ = 2j * math.pi * f_ref
    lag = abs(1 - (float(d.wc) / (s_ + float(d.wc))) ** int(d.order))
    ratio = e0 / lag if lag > 0 else math.inf
    lag_text = (f"|1 − ω_c^{int(d.order)}/(jω + ω_c)^{int(d.order)}| = {fmt(lag, 4)} of the "
                "designed closed loop alone")
    if 0.9 <= ratio <= 1.1:
        lag_is = f"within 10 % of the {lag_text}: the designed lag sets it"
    else:
        lag_is = (f"{ratio:.3g}× the {lag_text}: at this frequency the loop departs from its "
                  "design")
    html = (f"<p>Reference tracking at {esc(fmt(f_ref, 5))} Hz ({why}): without feedforward "
            f"the tracking error gain |e/r| is {esc(fmt(e0, 4))} (|y/r| = "
            f"{esc(fmt(g.r_to_y_none, 6))}), {esc(lag_is)}; {cmp_}. "
            "Feedforward changes only the reference path: the loop L and every margin above "
            "are the same with and without it.</p>")
    summary = {**g.to_dict(), "reason": why, "r_to_y_none": g.r_to_y_none,
               "r_to_y_exact": g.r_to_y_with_feedforward}
    return fig, html, summary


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
    with warnings.catch_warnings():
        # the measured-range cautions are shown once, from the design's margins
        warnings.simplefilter("ignore")
        return _build(ctx)


def _build(ctx) -> Section:
    d, plant = ctx.design, ctx.plant
    delay = ctx.config.analysis.extra_delay
    pcfg = ctx.config.plant
    plant_desc = pcfg.description
    frd = is_frd(plant)
    kw = ({"unstable_plant_poles": int(pcfg.params.get("unstable_plant_poles", 0)),
           "plant_integrators": int(pcfg.params.get("plant_integrators", 0))} if frd else {})
    ctx.progress("margins of the design")
    m = design_margins(d, plant, extra_delay=delay, **kw)
    ctx.cache["frequency.margins"] = m
    cols = [(("discrete, h = " + fmt(d.h, unit="s")) if d.h else "continuous", m)]
    extra = {}
    if d.h is not None:
        mc = design_margins(d.replace(h=None), plant, **kw)
        cols.append(("continuous counterpart", mc))
        extra["margins_continuous"] = mc.to_dict()
        if delay == 0:
            md = design_margins(d, plant, extra_delay=1, **kw)
            cols.append(("discrete + 1 sample delay", md))
            extra["margins_extra_delay_1"] = md.to_dict()
    k = float(d.wo / d.wc)
    ctor = (f"LADRCDesign(order={d.order}, b0={d.b0:.6g}, wo={d.wo:.6g}, wc={d.wc:.6g}, "
            f"h={d.h}, p_on={d.p_on!r}).controller_ss()")
    if frd:
        src_loop = (f"analysis.frd_loops({ctor}, measured plant"
                    + "".join(f", {n}={v}" for n, v in kw.items() if v)
                    + (f", extra_delay={delay}" if delay else "") + ")")
    else:
        src_loop = (f"analysis.loops({ctor}, plant"
                    f"{', extra_delay=%d' % delay if delay else ''})")
    figs = []
    measured = pcfg.extras.get("measured") if frd else None
    ident = pcfg.extras.get("identification") if frd else None
    if measured is not None and ident is not None:
        figs.append(ReportFigure(
            "measured-bode", "The measured frequency response (dots) and the identified "
            f"high-frequency asymptote b/s^{ident.order} (line) over its fit band (shaded); "
            "dotted lines mark the resonances and anti-resonances found in the data.",
            f"adrc_design.report.frequency.plot_measured_bode(load_frd({measured.source!r}), "
            "identify_frd(...))", plot_measured_bode(measured, ident)))
    figs += [
        ReportFigure("bode", "Bode diagram of the loop L = C_y P (loop broken at the plant "
                     "input) with every gain crossover (phase margin, green), gain-decrease "
                     "(red) and gain-increase (orange) margin marked"
                     + (", on the measured points." if frd else "."),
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
    k_grid = _with_value(K_GRID, k)
    if d.h is not None:
        # only designs inside the documented range wo h <= MAX_WO_H (adrc_design.limits)
        k_grid = k_grid[k_grid * float(d.wc) * d.h <= MAX_WO_H]
    if frd:
        sk = sweep(k_grid, lambda kk: design_loops(d.replace(wo=kk * float(d.wc)), plant,
                                                   extra_delay=delay, **kw),
                   parameter="k", label="k = ω_o / ω_c", marker=k)
    else:
        sk = study_k(lambda kk: d.replace(wo=kk * float(d.wc)).controller_ss(), plant,
                     k_grid, marker=k, extra_delay=delay)
    figs.append(ReportFigure(
        "study-k", f"Margins, sensitivity peaks and peak noise gain |C S| against "
        f"k = ω_o/ω_c at fixed ω_c = {d.wc:.4g} rad/s (dashed: this design, k = {k:.3g}).",
        "analysis.studies.study_k(k -> design.replace(wo=k*wc).controller_ss(), plant, k grid)",
        sk.plot()))
    ctx.progress("study over b/b0")
    if frd:
        base = design_loops(d, plant, extra_delay=delay, **kw)
        sb = sweep(B_RATIO_GRID, base.with_plant_gain, parameter="b_ratio", label="b / b0",
                   marker=1.0)
    else:
        sb = study_b_ratio(d.controller_ss(), plant, B_RATIO_GRID, extra_delay=delay)
    figs.append(ReportFigure(
        "study-b-ratio", "Margins against the plant-gain mismatch b/b0 (the plant scaled, the "
        "controller unchanged); shaded: closed loop unstable.",
        "analysis.studies.study_b_ratio(design.controller_ss(), plant, b/b0 grid)", sb.plot()))
    studies = {"k": sk.to_dict(), "b_ratio": sb.to_dict()}
    woh = None if d.h is None else float(d.wo * d.h)
    ctx.progress("study over wo*h")
    grid = WOH_GRID if woh is None else _with_value(WOH_GRID, woh)
    dropped = ""
    if frd:
        # every documented wo h whose Nyquist frequency leaves the loop some measured points
        # (the design's own value always)
        w_meas = np.asarray(measured.omega if measured is not None else plant.omega)
        keep = [x for x in grid if x <= MAX_WO_H
                and np.count_nonzero(w_meas <= math.pi * float(d.wo) / x) >= 4]
        if woh is not None and woh not in keep:
            keep = sorted([*keep, woh])
        dropped = (f" ω_o h up to {max(keep):.3g} is shown: above it fewer than four measured "
                   "points lie below the Nyquist frequency π/h." if len(keep) < len(grid)
                   and keep else "")
        grid = np.asarray(keep if keep else grid[:1])
        sh = sweep(grid, lambda x: design_loops(d.replace(h=x / float(d.wo)), plant,
                                                extra_delay=delay, **kw),
                   parameter="wo_h", label="ω_o h", marker=woh)
    else:
        sh = study_sample_time(lambda hh: d.replace(h=hh).controller_ss(), plant,
                               grid / float(d.wo), wo=float(d.wo), marker=woh,
                               extra_delay=delay)
    figs.append(ReportFigure(
        "study-sample-time", "Margins of the discrete (current-estimator) implementation "
        "against ω_o h" + (f" (dashed: this design, ω_o h = {woh:.3g})" if woh else "")
        + "; the left end approaches the continuous design."
        + (" The measured response is converted to each sample time with the first term of "
           "the aliasing sum: approximate where |P| above π/h is not negligible." if frd else "")
        + dropped,
        "analysis.studies.study_sample_time(h -> design.replace(h=h).controller_ss(), plant, "
        "h grid)", sh.plot()))
    studies["wo_h"] = sh.to_dict()
    track_fig, track_html, track_summary = _tracking(ctx, d, plant, frd, delay)
    if track_fig is not None:
        figs.append(track_fig)

    header, rows = margins_rows(cols)
    woh_txt = f", ω_o h = {woh:.4g}" if woh else ""
    timing = ("sample time h = " + esc(fmt(float(d.h), 6)) + " s (current estimator)"
              if d.h else "continuous time")
    hold = (" (zero-order-hold equivalent at h: the first term of the aliasing sum on the "
            "measured points)" if frd else " (zero-order-hold discretized at h)") if d.h else ""
    body = [
        f"<p>Design: order n = {d.order}, b0 = {esc(fmt(float(d.b0), 6))}, "
        f"ω_o = {esc(fmt(float(d.wo), 6))} rad/s, ω_c = {esc(fmt(float(d.wc), 6))} rad/s "
        f"(k = ω_o/ω_c = {k:.4g}{woh_txt}), P term on {esc(d.p_on)}; "
        f"{timing}"
        f"{', plus %d sample(s) of computation delay' % delay if delay else ''}.</p>",
        f"<p>Plant: {esc(plant_desc)}{hold}.</p>",
    ]
    summary_plant = {}
    if frd and measured is not None:
        lo, hi = measured.frequency_range_rad_s
        body.append(
            f"<p>Where the plant comes from: the file {esc(str(measured.source))}, "
            f"{measured.rows} measured points from {esc(fmt(lo, 4))} to {esc(fmt(hi, 4))} rad/s "
            f"({esc(fmt(lo / (2 * math.pi), 4))} to {esc(fmt(hi / (2 * math.pi), 4))} Hz), "
            f"columns {esc(', '.join(measured.columns))}. Every margin below is computed on "
            "these points (interpolated between them in log frequency, within the bound the "
            "data allow); stability by the Nyquist criterion with "
            f"{kw['unstable_plant_poles']} unstable plant pole(s) "
            f"and {kw['plant_integrators']} plant integrator(s) as configured.</p>")
        if ident is not None:
            if ident.b is not None:
                idt = (f"order n = {ident.order}, b = {esc(fmt(ident.b, 5))} "
                       f"(b/b0 = {ident.b / float(d.b0):.4g}) from the band "
                       f"{esc(fmt(ident.band_rad_s[0], 4))} to {esc(fmt(ident.band_rad_s[1], 4))} "
                       f"rad/s ({ident.points} points), residual {ident.residual:.3g}")
            else:
                idt = "no gain"
            verdict = ("trusted" if ident.trusted else "<b>not trusted</b>: "
                       + esc("; ".join(ident.reasons)))
            body.append(f"<p>Identified from the data (adrc_design.identify.identify_frd): "
                        f"{idt}; {verdict}.</p>")
        summary_plant = {"file": measured.source, "rows": measured.rows,
                         "frequency_range_rad_s": [lo, hi],
                         "identification": None if ident is None else ident.to_dict()}
    cautions = list(dict.fromkeys([*m.range_warnings, *m.reliability_notes,
                                   *(u.text() for u in m.undecided)]))
    if cautions:
        body.append("<p>Cautions:</p><ul>" + "".join(f"<li>{esc(c)}</li>" for c in cautions)
                    + "</ul>")
    body += [
        table(header, rows),
        _definitions(m, frd, kw),
        _resolution_html(m),
        track_html,
    ]
    summary = {"margins": m.to_dict(), **extra, "k_ratio": k, "wo_h": woh,
               "plant": pcfg.to_dict(), "studies": studies, "tracking": track_summary}
    if summary_plant:
        summary["plant_data"] = summary_plant
    return Section(title="Frequency-domain analysis", html="\n".join(body),
                   figures=tuple(figs), summary=summary)
