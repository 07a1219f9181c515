"""Every stability margin of a loop, found robustly on a normalized frequency response.

Method (all on the normalized, balanced realizations of :mod:`analysis._scaling`):

* **Closed-loop stability** from the closed-loop poles (``Re λ < 0`` continuous,
  ``|z| < 1`` discrete), never inferred from margins.
* **Gain crossovers**: sign changes of ``log|L|`` on a dense log grid (200 points/decade,
  refined around lightly damped roots), each refined by Brent's method.  Phase margin at each
  ``PM_i = ∠L + 180°`` wrapped to ``(-180°, 180°]``; the reported phase margin is the smallest.
* **Phase crossovers** (``L`` real negative): sign changes of ``sin ∠L = Im L/|L|`` where
  ``Re L < 0``, refined by Brent's method, plus the end points ω = 0, ω = π/h (discrete) and
  ω → ∞ (continuous) where ``L`` is real.  Each gives a gain margin ``1/|L|``, labelled
  ``"decrease"`` when ``|L| > 1`` there (the loop gain may drop by that factor) and
  ``"increase"`` otherwise.  An LADRC loop on ``b/s^2`` has one of each (design notes §2).
* **Delay margin** ``min_i ((∠L_i + π) mod 2π) / ω_i`` over the gain crossovers: the smallest
  added delay that puts a crossover on -1 (stable loops only).
* **Peaks** of ``|S|`` (Ms), ``|T|`` (Mt), ``|C S|`` (noise to control) and ``|P S|``: grid
  maximum refined by bounded scalar minimization, end points included.
* **Plant-gain interval**: the closed loop with plant ``ρ P`` has poles on the stability
  boundary exactly at ``ρ = 1/|L(jω_pc)|`` of the phase crossovers; between consecutive
  candidates stability is constant and is decided from the closed-loop poles.

The python-control function ``stability_margins`` works on an unnormalized, coarsely sampled
response and reports one gain margin; we compare against it only in tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from analysis.loops import Loops

__all__ = ["GainMargin", "GainCrossover", "Peak", "Margins", "margins", "json_safe"]


@dataclass(frozen=True)
class GainMargin:
    """One gain margin at a phase crossover (``L`` real and negative).

    Attributes
    ----------
    db : float
        ``-20 log10 |L(jω)|``: positive for an increase margin, negative for a decrease one.
    factor : float
        ``1/|L(jω)|``, the loop-gain factor that puts the Nyquist curve on -1.
    rad_s : float
        Phase-crossover frequency in rad/s (``0``, ``π/h`` or ``inf`` at end points).
    kind : str
        ``"decrease"`` (``|L| > 1``: the gain may drop by ``factor``) or ``"increase"``.
    """

    db: float
    factor: float
    rad_s: float
    kind: str


@dataclass(frozen=True)
class GainCrossover:
    """One gain crossover ``|L(jω)| = 1``: frequency (rad/s) and phase margin (deg)."""

    rad_s: float
    phase_margin_deg: float


@dataclass(frozen=True)
class Peak:
    """Supremum of a magnitude over frequency: ``value`` at ``rad_s`` (``inf`` if at ω → ∞)."""

    value: float
    rad_s: float


@dataclass(frozen=True)
class Margins:
    """All margins of one loop (see the module docstring for definitions).

    Attributes
    ----------
    closed_loop_stable : bool
        From the closed-loop poles.
    closed_loop_poles : ndarray
        rad/s (continuous) or z-plane (discrete).
    dt : float
        0 (continuous) or the sample time (s).
    phase_margin_deg, crossover_rad_s : float or None
        The smallest phase margin and its gain-crossover frequency; None without crossover.
    gain_crossovers : tuple of GainCrossover
        All gain crossovers, by frequency.
    gain_margins : tuple of GainMargin
        All phase crossovers, by frequency.
    delay_margin_s : float or None
        Smallest destabilizing added delay (``inf`` without crossover); None if the closed
        loop is unstable (not meaningful there).
    ms, ms_rad_s, mt, mt_rad_s : float
        Peaks of ``|S|`` and ``|T|`` and their frequencies.
    noise_gain_peak, noise_gain_peak_rad_s : float
        Peak of ``|C S|`` (sensor noise to control, control units per output unit).
    noise_gain_hf : float
        High-frequency value of ``|C S|``: its limit as ω → ∞ (continuous) or its value at
        the Nyquist frequency (discrete).
    noise_gain_rolloff_db_dec : float or None
        Continuous only: high-frequency slope of ``|C S|`` in dB/decade (``-20`` × relative
        degree); ``noise_gain_hf_coeff`` ``c`` with ``|C S| ≈ c / ω^m`` there.
    ps_peak, ps_peak_rad_s : float
        Peak of ``|P S|`` (input disturbance to output).
    b_ratio_stable : tuple of float or None
        ``(low, high)`` interval of plant-gain factors ``b/b0`` containing 1 with a stable
        closed loop (``0``/``inf`` when unbounded); None if the nominal loop is unstable.
    b_ratio_stable_intervals : tuple of tuple
        Every interval of plant-gain factors with a stable closed loop.
    frequency_scale : float
        Normalization used (rad/s).
    loops : Loops
        The analysed loop (for plotting).
    """

    closed_loop_stable: bool
    closed_loop_poles: np.ndarray = field(repr=False, compare=False)
    dt: float
    phase_margin_deg: float | None
    crossover_rad_s: float | None
    gain_crossovers: tuple
    gain_margins: tuple
    delay_margin_s: float | None
    ms: float
    ms_rad_s: float
    mt: float
    mt_rad_s: float
    noise_gain_peak: float
    noise_gain_peak_rad_s: float
    noise_gain_hf: float
    noise_gain_rolloff_db_dec: float | None
    noise_gain_hf_coeff: float | None
    ps_peak: float
    ps_peak_rad_s: float
    b_ratio_stable: tuple | None
    b_ratio_stable_intervals: tuple
    frequency_scale: float
    loops: Loops = field(repr=False, compare=False)

    @property
    def gain_margin_decrease_db(self) -> float | None:
        """The decrease margin nearest to 0 dB (the one bounding ``b_ratio_stable`` below)."""
        dec = [g.db for g in self.gain_margins if g.kind == "decrease"]
        return max(dec) if dec else None

    @property
    def gain_margin_increase_db(self) -> float | None:
        """The increase margin nearest to 0 dB (bounding ``b_ratio_stable`` above)."""
        inc = [g.db for g in self.gain_margins if g.kind == "increase"]
        return min(inc) if inc else None

    def to_dict(self) -> dict:
        """A JSON-safe dict of the margins.

        Conventions: ``+inf`` is written as the string ``"inf"`` (``float("inf")`` reads it
        back); quantities that do not exist or are not meaningful are ``None`` (JSON null);
        no NaN is ever written.
        """
        d = {
            "closed_loop_stable": bool(self.closed_loop_stable),
            "discrete": self.dt > 0,
            "dt_s": self.dt if self.dt > 0 else None,
            "phase_margin_deg": self.phase_margin_deg,
            "crossover_rad_s": self.crossover_rad_s,
            "gain_crossovers": [
                {"rad_s": c.rad_s, "phase_margin_deg": c.phase_margin_deg}
                for c in self.gain_crossovers
            ],
            "gain_margins": [
                {"db": g.db, "factor": g.factor, "rad_s": g.rad_s, "kind": g.kind}
                for g in self.gain_margins
            ],
            "gain_margin_decrease_db": self.gain_margin_decrease_db,
            "gain_margin_increase_db": self.gain_margin_increase_db,
            "delay_margin_s": self.delay_margin_s,
            "ms": self.ms,
            "ms_rad_s": self.ms_rad_s,
            "mt": self.mt,
            "mt_rad_s": self.mt_rad_s,
            "noise_gain_peak": self.noise_gain_peak,
            "noise_gain_peak_rad_s": self.noise_gain_peak_rad_s,
            "noise_gain_hf": self.noise_gain_hf,
            "noise_gain_rolloff_db_dec": self.noise_gain_rolloff_db_dec,
            "ps_peak": self.ps_peak,
            "ps_peak_rad_s": self.ps_peak_rad_s,
            "b_ratio_stable": list(self.b_ratio_stable) if self.b_ratio_stable else None,
            "b_ratio_stable_intervals": [list(iv) for iv in self.b_ratio_stable_intervals],
            "closed_loop_poles": _poles_json(self.closed_loop_poles),
        }
        return json_safe(d)

    def plot(self, ax=None):
        """Bode diagram of ``L`` with the margins marked (:func:`analysis.plots.bode_margins`)."""
        from analysis.plots import bode_margins

        return bode_margins(self, ax=ax)


def _poles_json(p):
    p = np.asarray(p, dtype=complex)
    order = np.lexsort((p.imag, p.real))
    return [[float(v.real), float(v.imag)] for v in p[order]]


def json_safe(obj):
    """Recursively convert to JSON-safe Python: ``inf`` -> ``"inf"``/``"-inf"``, NaN -> None."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    return obj


# --------------------------------------------------------------------------------------
def margins(lp: Loops, *, points_per_decade: int = 200) -> Margins:
    """Compute every margin of a loop.

    Parameters
    ----------
    lp : Loops
        From :func:`analysis.loops.loops`.
    points_per_decade : int, optional
        Density of the search grid before root refinement (default 200).

    Returns
    -------
    Margins
    """
    if not isinstance(lp, Loops):
        raise TypeError(f"margins() needs a Loops object, got {type(lp).__name__}")
    if points_per_decade < 20:
        raise ValueError(f"points_per_decade must be >= 20, got {points_per_decade}")
    ev = lp.normalized("L")
    x = lp._grid_x(points_per_decade)
    Lx = ev.eval_x(x)
    to_w = ev.to_rad_s
    stable = lp.is_stable()

    # --- gain crossovers ----------------------------------------------------------------
    logmag = np.log(np.abs(Lx))
    u = np.log(x)

    def f_mag(uu):
        return float(np.log(np.abs(ev.eval_x(np.exp(uu))[0])))

    crossings = []
    for i in _sign_changes(logmag):
        ur = u[i] if logmag[i] == 0 else brentq(f_mag, u[i], u[i + 1], xtol=1e-14, rtol=1e-15)
        xr = float(np.exp(ur))
        phi = float(np.angle(ev.eval_x(xr)[0]))
        pm = _wrap_pi(phi + np.pi)
        crossings.append(GainCrossover(rad_s=float(to_w(xr)), phase_margin_deg=math.degrees(pm)))
    if lp.dt == 0 and abs(ev.d) == 1.0:  # pragma: no cover - degenerate: |L| -> 1 at infinity
        crossings.append(GainCrossover(rad_s=math.inf, phase_margin_deg=math.degrees(
            _wrap_pi(np.angle(ev.d) + np.pi))))
    if crossings:
        worst = min(crossings, key=lambda c: c.phase_margin_deg)
        pm_deg, wgc = worst.phase_margin_deg, worst.rad_s
    else:
        pm_deg, wgc = None, None

    # --- delay margin -------------------------------------------------------------------
    if not stable:
        dm = None
    elif not crossings:
        dm = math.inf if abs(ev.d) < 1.0 else 0.0
    else:
        cand = []
        for c in crossings:
            if not math.isfinite(c.rad_s):
                cand.append(0.0)
                continue
            rot = math.radians(c.phase_margin_deg) % (2 * math.pi)
            cand.append(rot / c.rad_s)
        if lp.dt == 0 and abs(ev.d) >= 1.0:
            cand.append(0.0)  # |L(j∞)| >= 1: any delay destabilizes
        dm = float(min(cand))

    # --- phase crossovers -> gain margins ----------------------------------------------
    sinphi = Lx.imag / np.abs(Lx)
    interior = slice(0, len(x) - 1) if lp.dt > 0 else slice(0, len(x))
    gms_raw = []  # (x, |L|)

    def f_sin(uu):
        v = ev.eval_x(np.exp(uu))[0]
        return float(v.imag / abs(v))

    s_in = sinphi[interior]
    re_in = Lx.real[interior]
    for i in _sign_changes(s_in):
        if not (re_in[i] < 0 and re_in[i + 1] < 0):
            continue
        ur = u[i] if s_in[i] == 0 else brentq(f_sin, u[i], u[i + 1], xtol=1e-14, rtol=1e-15)
        xr = float(np.exp(ur))
        v = ev.eval_x(xr)[0]
        # a sign flip through an undamped pole/zero (phase jumps by π) is not a crossing
        if v.real < 0 and abs(v.imag) <= 1e-6 * abs(v):
            gms_raw.append((float(to_w(xr)), abs(v)))
    # end points where L is real
    dc = ev.dc()
    if dc is not None and dc.real < 0 and abs(dc.imag) <= 1e-9 * abs(dc):
        gms_raw.append((0.0, abs(dc)))
    if lp.dt > 0:
        v = ev.eval_point(np.array([-1.0 + 0j]))[0]
        # a zero at z = -1 (ZOH of b/s^n has one) leaves only round-off there: no crossing
        if v.real < 0 and abs(v) > 1e-8 * abs(Lx[-2]):
            gms_raw.append((math.pi / lp.dt, abs(v)))
    elif ev.d < 0:
        gms_raw.append((math.inf, abs(ev.d)))
    gms = tuple(
        GainMargin(
            db=float(-20 * np.log10(mag)),
            factor=float(1.0 / mag),
            rad_s=float(w),
            kind="decrease" if mag > 1 else "increase",
        )
        for w, mag in sorted(gms_raw)
    )

    # --- peaks --------------------------------------------------------------------------
    ms = _peak(lp, "S", x)
    mt = _peak(lp, "T", x)
    cs = _peak(lp, "CS", x)
    ps = _peak(lp, "PS", x)
    cs_hf, roll, coeff = _hf(lp, x)

    # --- plant-gain interval ------------------------------------------------------------
    intervals, nominal = _gain_intervals(lp, [g.factor for g in gms])

    return Margins(
        closed_loop_stable=stable,
        closed_loop_poles=lp.closed_loop_poles(),
        dt=lp.dt,
        phase_margin_deg=pm_deg,
        crossover_rad_s=wgc,
        gain_crossovers=tuple(crossings),
        gain_margins=gms,
        delay_margin_s=dm,
        ms=ms.value,
        ms_rad_s=ms.rad_s,
        mt=mt.value,
        mt_rad_s=mt.rad_s,
        noise_gain_peak=cs.value,
        noise_gain_peak_rad_s=cs.rad_s,
        noise_gain_hf=cs_hf,
        noise_gain_rolloff_db_dec=roll,
        noise_gain_hf_coeff=coeff,
        ps_peak=ps.value,
        ps_peak_rad_s=ps.rad_s,
        b_ratio_stable=nominal,
        b_ratio_stable_intervals=intervals,
        frequency_scale=lp.frequency_scale,
        loops=lp,
    )


def _wrap_pi(a: float) -> float:
    """Wrap an angle to (-π, π]."""
    a = math.remainder(a, 2 * math.pi)
    return math.pi if a == -math.pi else a


def _sign_changes(v) -> np.ndarray:
    """Indices i with a sign change (or exact zero at i) between v[i] and v[i+1]."""
    v = np.asarray(v)
    s = np.sign(v)
    return np.nonzero((s[:-1] * s[1:] < 0) | ((s[:-1] == 0) & (s[1:] != 0)))[0]


def _peak(lp: Loops, name: str, x) -> Peak:
    ev = lp.normalized(name)
    mag = np.abs(ev.eval_x(x))
    i = int(np.argmax(mag))
    best_x, best = float(x[i]), float(mag[i])
    if 0 < i < len(x) - 1:
        lo, hi = np.log(x[i - 1]), np.log(x[i + 1])
        res = minimize_scalar(
            lambda uu: -abs(ev.eval_x(np.exp(uu))[0]),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-12},
        )
        if -res.fun > best:
            best, best_x = float(-res.fun), float(np.exp(res.x))
    # limits beyond the grid
    if lp.dt == 0 and abs(ev.d) > best:
        return Peak(value=abs(ev.d), rad_s=math.inf)
    dc = ev.dc()
    if dc is not None and abs(dc) > best:
        return Peak(value=abs(dc), rad_s=0.0)
    return Peak(value=best, rad_s=float(ev.to_rad_s(best_x)))


def _hf(lp: Loops, x):
    """High-frequency behaviour of |C S|: (limit or Nyquist value, slope dB/dec, coeff)."""
    ev = lp.normalized("CS")
    if lp.dt > 0:
        return float(abs(ev.eval_point(np.array([-1.0 + 0j]))[0])), None, None
    # well beyond every root the response is c / σ^m: read m off one decade
    x1 = float(x[-1])
    v1, v2 = np.abs(ev.eval_x(np.array([x1, 10 * x1])))
    if v1 == 0:
        return 0.0, None, None
    slope = np.log10(v2 / v1)
    m = int(round(-slope))
    if m <= 0:
        return float(abs(ev.d)), 0.0, float(abs(ev.d))
    coeff = float(v2 * (10 * x1) ** m * lp.frequency_scale**m)
    return 0.0, float(-20 * m), coeff


def _gain_intervals(lp: Loops, factors):
    """Stable intervals of the plant-gain factor and the one containing 1 (or None)."""
    cands = sorted({float(f) for f in factors if np.isfinite(f) and f > 0})
    edges = [0.0, *cands, math.inf]
    intervals = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        if lo == 0.0 and hi == math.inf:
            probe = 1.0
        elif lo == 0.0:
            probe = hi / 2.0
        elif hi == math.inf:
            probe = lo * 2.0
        else:
            probe = math.sqrt(lo * hi)
        ok = lp.is_stable() if probe == 1.0 and lp.plant_gain == 1.0 else (
            lp.with_plant_gain(probe * lp.plant_gain).is_stable()
        )
        if ok:
            if intervals and intervals[-1][1] == lo:
                intervals[-1] = (intervals[-1][0], hi)  # a touching crossing: merge
            else:
                intervals.append((lo, hi))
    nominal = None
    if lp.is_stable():
        for lo, hi in intervals:
            if lo < 1.0 < hi:
                nominal = (lo, hi)
        if nominal is None:  # pragma: no cover - 1 on a boundary yet stable: round-off
            nominal = min(intervals, key=lambda iv: min(abs(iv[0] - 1), abs(iv[1] - 1)),
                          default=None)
    return tuple(intervals), nominal
