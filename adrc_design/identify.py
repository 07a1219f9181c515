"""Identification of what an LADRC design needs from measured data: the order n and the gain b.

LADRC needs of the plant only its order ``n`` and its high-frequency gain ``b`` (the plant
behaves as ``y^(n) = b u + ...`` at high frequency / at small times); everything else is the
total disturbance the observer estimates (Gao 2003). Three measurements give them:

Frequency response (:func:`identify_frd`)
    Above its last resonance a plant of relative degree ``n`` follows ``|P(jw)| w^n -> |b|``.
    Resonances and anti-resonances are located as peaks and notches of ``|P| w^n`` (at least
    :data:`FEATURE_PROMINENCE` above their surroundings); the fit band starts
    :data:`BAND_SEPARATION` times above the highest of them and ends at the highest measured
    frequency (or is given). In the band ``log|P| + n log w = log|b| + c (w_lo/w)^2`` is fitted
    by least squares: ``c`` is the leading correction of the asymptote (the next term of
    ``P(s) s^n / b = 1 + a_1/s + a_2/s^2 + ...`` in magnitude), so ``b`` is the asymptote
    extrapolated to infinite frequency. The order is the nearest integer to minus the slope of
    ``log|P|`` in the band when not given. The sign of ``b`` is read from the phase of
    ``P (jw)^n`` extrapolated to ``w = 0`` in the band (a straight line in ``w``: its slope is
    the loop's pure delay, reported as ``delay_s``).
Step or impulse response (:func:`identify_step`)
    From rest, ``y(t) = b I^n[u](t) (1 + O(t))``, ``I^n`` the n-fold integral of the input:
    for a step of height ``u``, ``y ~ b u t^n / n!``. In a window from the input change on,
    ``y = b I^n[u] + c_1 I^{n+1}[u] + c_2 I^{n+2}[u]`` is fitted by least squares, the
    repeated integrals of the input (held between samples) computed exactly: the extra terms
    are the series' next ones (``P(s) s^n / b = 1 + a_1/s + a_2/s^2 + ...``), so the window
    may reach where ``t^n`` alone no longer holds. The window is the longest of a geometric
    scan (up to :data:`STEP_WINDOW_FRACTION` of the time the output first reaches half its
    largest excursion) in which those terms carry at most :data:`STEP_CORRECTION_TARGET` of
    the response, or is given. A known delay shifts the input; ``fit_delay`` adds an
    ``I^{n-1}`` term for a start-time offset (``delay_s = -c_{-1} / b``). The early response
    sees the plant at its highest frequencies, so ``b`` is the high-frequency gain only when
    the samples resolve times below ``1 / w`` of the fastest mode (sample fast, keep the
    sensor noise low: the response grows as ``t^n`` from zero).
First-order reversal curves (:func:`identify_forc`)
    The Preisach density by Mayergoyz's identification (the weights of
    :func:`sim.hysteresis.everett_from_forc`, as :meth:`sim.hysteresis.PreisachModel.from_forc`
    computes them); measurement noise makes some mixed differences negative, and then the
    weights are the non-negative least-squares fit to the curves. The residual is the RMS
    difference between the measured curves and those of the identified model, over the
    output span.

Trust
-----
Every result says whether it can be trusted (``trusted``) and why not (``reasons``): a residual
above its bound (:data:`FRD_RESIDUAL_BOUND`, :data:`STEP_RESIDUAL_BOUND`,
:data:`FORC_RESIDUAL_BOUND`), a band or window outside the data or with too few points, a
resonance inside the band, a slope that is not a whole order, a correction so large that the
asymptote is not reached, or a gain too uncertain. :meth:`FrdIdentification.require_trusted`
(and the others) raise :class:`UntrustedIdentificationError` with those reasons instead of
handing out a number.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ._validation import check_int
from .errors import AdrcDesignError, InvalidParameterError
from .limits import MAX_ORDER as _LIMITS_MAX_ORDER
from .measured import ForcMeasurement, MeasuredFRD, StepResponse

__all__ = [
    "UntrustedIdentificationError",
    "FrdIdentification",
    "StepIdentification",
    "ForcIdentification",
    "identify_frd",
    "identify_step",
    "identify_forc",
    "find_features",
    "repeated_integrals",
    "FEATURE_PROMINENCE",
    "BAND_SEPARATION",
    "MIN_BAND_POINTS",
    "FRD_RESIDUAL_BOUND",
    "SLOPE_TOLERANCE",
    "CORRECTION_BOUND",
    "GAIN_UNCERTAINTY_BOUND",
    "STEP_WINDOW_FRACTION",
    "STEP_HALF_LEVEL",
    "MIN_WINDOW_POINTS",
    "STEP_WINDOW_SCAN",
    "STEP_CORRECTION_TARGET",
    "STEP_UNCERTAINTY_BOUND",
    "STEP_RESIDUAL_BOUND",
    "DEAD_TIME_NOISE_FACTOR",
    "DEAD_TIME_SHARE",
    "DEAD_TIME_LEVEL",
    "DEAD_TIME_SCAN",
    "FORC_RESIDUAL_BOUND",
    "FORC_NEGATIVE_BOUND",
    "NNLS_MAX_THRESHOLDS",
    "MAX_ORDER",
]

#: a peak or notch of ``|P| w^n`` this many times above/below its surroundings is a resonance
#: / anti-resonance (3 dB)
FEATURE_PROMINENCE = math.sqrt(2.0)
#: the automatic band starts this many times above the highest resonance or anti-resonance
BAND_SEPARATION = 3.0
#: fewest measured points in a fit band
MIN_BAND_POINTS = 6
#: largest RMS relative residual of the FRD fit (``log`` magnitude) that is trusted
FRD_RESIDUAL_BOUND = 0.05
#: largest distance of the band's log-log slope from ``-n`` that is trusted
SLOPE_TOLERANCE = 0.25
#: largest asymptote correction ``|c|`` at the band's lower end (``|P| w^n`` within 30 % of b)
CORRECTION_BOUND = 0.3
#: largest relative 2-sigma uncertainty of b that is trusted
GAIN_UNCERTAINTY_BOUND = 0.05
#: the automatic step window ends at this fraction of the half-excursion time
STEP_WINDOW_FRACTION = 0.5
#: the half-excursion time: where ``|y - y0|`` first reaches this fraction of its largest value
STEP_HALF_LEVEL = 0.5
#: fewest samples in a step window
MIN_WINDOW_POINTS = 12
#: candidate window lengths scanned (geometric) when the window is not given
STEP_WINDOW_SCAN = 16
#: the automatic window is the longest whose higher-order terms stay below this share
STEP_CORRECTION_TARGET = 0.1
#: largest relative 2-sigma uncertainty of b from a step that is trusted
STEP_UNCERTAINTY_BOUND = 0.1
#: largest RMS residual of the step fit, relative to the largest ``|y - y0|`` in the window
STEP_RESIDUAL_BOUND = 0.05
#: the output is at rest while within this many standard deviations of its noise before the
#: input changes (the dead-time check of :func:`identify_step`)
DEAD_TIME_NOISE_FACTOR = 5.0
#: a dead time is reported when it is at least this share of the time the output takes to
#: reach :data:`DEAD_TIME_LEVEL` of its largest excursion
DEAD_TIME_SHARE = 0.05
#: the level (fraction of the largest excursion) the dead-time check times the rise to
DEAD_TIME_LEVEL = 0.05
#: largest RMS FORC residual relative to the output span that is trusted
FORC_RESIDUAL_BOUND = 0.02
#: largest fraction of the density's mass that may be negative (and set to zero) when the grid
#: is too large for the least-squares fit
FORC_NEGATIVE_BOUND = 0.05
#: largest grid fitted by non-negative least squares (its matrix has N (N + 1) / 2 columns)
NNLS_MAX_THRESHOLDS = 60
#: largest order identified: the largest the toolkit designs for
#: (:data:`adrc_design.limits.MAX_ORDER`)
MAX_ORDER = _LIMITS_MAX_ORDER


class UntrustedIdentificationError(AdrcDesignError):
    """An identification cannot be trusted; the message says why (the CLI exits 1)."""


def _reasons_text(reasons) -> str:
    return "; ".join(reasons)


class _Trust:
    """``require_trusted`` shared by the results (fields ``trusted``, ``reasons``)."""

    def require_trusted(self):
        """Return ``self`` if trusted, else raise with the reasons.

        Returns
        -------
        self

        Raises
        ------
        UntrustedIdentificationError
            ``trusted`` is False; the message lists ``reasons``.
        """
        if not self.trusted:
            raise UntrustedIdentificationError(
                f"{self.what} cannot be trusted: {_reasons_text(self.reasons)}")
        return self


# --------------------------------------------------------------------------------------
def find_features(omega, response, order: int, prominence: float = FEATURE_PROMINENCE):
    """Resonances and anti-resonances: peaks and notches of ``|P(jw)| w^order``.

    Parameters
    ----------
    omega : array_like
        Frequencies (rad/s), increasing.
    response : array_like of complex
        The response at ``omega``.
    order : int
        The tilt ``n`` removed before looking for peaks (the plant's relative degree).
    prominence : float, optional
        Factor (> 1) by which a peak must stand above (a notch below) its surroundings.

    Returns
    -------
    resonances : numpy.ndarray
        Peak frequencies (rad/s), increasing.
    antiresonances : numpy.ndarray
        Notch frequencies (rad/s), increasing.
    """
    from scipy.signal import find_peaks

    w = np.asarray(omega, dtype=float)
    q = np.log(np.abs(np.asarray(response))) + order * np.log(w)
    p = math.log(float(prominence))
    peaks, _ = find_peaks(q, prominence=p)
    notches, _ = find_peaks(-q, prominence=p)
    return w[peaks], w[notches]


def _as_frd(data) -> MeasuredFRD:
    if isinstance(data, MeasuredFRD):
        return data
    try:
        import control
    except ImportError:  # pragma: no cover - control is a dependency
        control = None
    if control is not None and isinstance(data, control.FrequencyResponseData):
        return MeasuredFRD(omega=np.asarray(data.omega, dtype=float),
                           response=np.asarray(data.frdata, dtype=complex).reshape(-1))
    if isinstance(data, tuple) and len(data) == 2:
        return MeasuredFRD(omega=data[0], response=data[1])
    raise TypeError("frd must be a MeasuredFRD, a control.FrequencyResponseData or a tuple "
                    f"(omega, response), got {type(data).__name__}")


def _check_order(order):
    if order is None:
        return None
    return check_int("order", order, minimum=1, maximum=MAX_ORDER)


def _lstsq(X, y):
    """Least squares with the coefficients' standard errors and the residual vector."""
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    res = y - X @ coef
    dof = max(X.shape[0] - X.shape[1], 1)
    s2 = float(res @ res) / dof
    try:
        cov = s2 * np.linalg.inv(X.T @ X)
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        se = np.full(X.shape[1], math.inf)
    return coef, se, res


@dataclass(frozen=True)
class FrdIdentification(_Trust):
    """Order and high-frequency gain from a frequency response (see :func:`identify_frd`).

    Attributes
    ----------
    order : int
        Relative degree ``n`` used (given, or the nearest integer to minus the band's slope).
    b : float or None
        ``b`` such that ``P(jw) ~ b / (jw)^n`` at high frequency; None when the band has too
        few points to fit.
    band_rad_s : tuple of float
        The fit band ``(lo, hi)`` (rad/s).
    points : int
        Measured points in the band.
    residual : float or None
        RMS of the fit's residual in ``log|P|`` (a relative magnitude error).
    slope : float or None
        Least-squares slope of ``log|P|`` against ``log w`` in the band (``-n`` ideally).
    correction : float or None
        The asymptote correction ``c``: ``|P| w^n = |b| e^c`` at the band's lower end.
    b_uncertainty : float or None
        Relative 2-sigma uncertainty of ``b`` from the fit.
    delay_s : float or None
        Pure delay read from the phase slope in the band (s).
    phase_offset_deg : float or None
        Phase of ``P (jw)^n / sign(b)`` extrapolated to ``w = 0`` in the band (degrees; 0
        for a plant with the assumed order and no further phase).
    resonances_rad_s : tuple of float
        Peaks of ``|P| w^n`` found.
    antiresonances_rad_s : tuple of float
        Notches of ``|P| w^n`` found.
    frequency_range_rad_s : tuple of float
        The measured range.
    trusted : bool
        Whether the result can be used.
    reasons : tuple of str
        Why not (empty when trusted).
    source : str or None
        The file the data came from.
    band_given : bool
        Whether the band was given (else chosen above the last resonance).
    """

    order: int
    b: float | None
    band_rad_s: tuple
    points: int
    residual: float | None
    slope: float | None
    correction: float | None
    b_uncertainty: float | None
    delay_s: float | None
    phase_offset_deg: float | None
    resonances_rad_s: tuple
    antiresonances_rad_s: tuple
    frequency_range_rad_s: tuple
    trusted: bool
    reasons: tuple = ()
    source: str | None = None
    band_given: bool = False

    what = "the identification from the frequency response"

    def model(self):
        """The identified asymptote ``b / s^n`` as a python-control transfer function.

        Returns
        -------
        control.TransferFunction

        Raises
        ------
        UntrustedIdentificationError
            No gain was fitted.
        """
        import control

        if self.b is None:
            raise UntrustedIdentificationError(f"{self.what} has no gain: "
                                               f"{_reasons_text(self.reasons)}")
        return control.tf([self.b], [1.0] + [0.0] * self.order, inputs="u", outputs="y")

    def to_dict(self) -> dict:
        """JSON-ready (keys as the attributes, ``kind = "frd"``).

        Returns
        -------
        dict
        """
        return {"kind": "frd", "source": self.source, "order": self.order, "b": self.b,
                "band_rad_s": list(self.band_rad_s), "band_given": self.band_given,
                "points": self.points, "residual": self.residual,
                "residual_bound": FRD_RESIDUAL_BOUND, "slope": self.slope,
                "correction": self.correction, "b_uncertainty": self.b_uncertainty,
                "delay_s": self.delay_s, "phase_offset_deg": self.phase_offset_deg,
                "resonances_rad_s": list(self.resonances_rad_s),
                "antiresonances_rad_s": list(self.antiresonances_rad_s),
                "frequency_range_rad_s": list(self.frequency_range_rad_s),
                "trusted": self.trusted, "reasons": list(self.reasons)}


def identify_frd(frd, *, order: int | None = None, band=None) -> FrdIdentification:
    """Order and high-frequency gain ``b`` from a measured frequency response.

    Parameters
    ----------
    frd : MeasuredFRD, control.FrequencyResponseData or (omega, response)
        The measured response ``u -> y`` (continuous time, rad/s).
    order : int, optional
        The relative degree ``n`` (1 ... :data:`MAX_ORDER`); default: from the slope.
    band : (float, float), optional
        The fit band in rad/s; default: from :data:`BAND_SEPARATION` times the highest
        resonance or anti-resonance (or the top decade when none is found) to the highest
        measured frequency.

    Returns
    -------
    FrdIdentification
        ``trusted`` False (with ``reasons``) when the fit cannot be trusted; ``b`` is None
        only when the band has too few points to fit at all.

    Raises
    ------
    TypeError
        ``frd`` is of another type, or ``order`` is not an int.
    ValueError
        ``order`` out of range, ``band`` not two finite numbers ``0 < lo < hi``, or the data
        are malformed (:class:`~adrc_design.measured.MeasuredFRD`).
    """
    data = _as_frd(frd)
    order = _check_order(order)
    w, P = np.asarray(data.omega), np.asarray(data.response)
    lo_w, hi_w = data.frequency_range_rad_s
    lw, lm = np.log(w), np.log(np.abs(P))
    reasons = []
    if band is not None:
        band = _check_band(band)
    # the order: given, or from the slope of the top of the range (refined in the band below)
    if order is None:
        top = w >= w[-1] / 3.0 if np.sum(w >= w[-1] / 3.0) >= MIN_BAND_POINTS else \
            np.arange(w.size) >= w.size - MIN_BAND_POINTS
        if band is not None:
            inb = (w >= band[0]) & (w <= band[1])
            top = inb if inb.sum() >= 2 else top
        s = float(np.polyfit(lw[top], lm[top], 1)[0])
        n = int(min(MAX_ORDER, max(1, round(-s))))
        order_given = False
    else:
        n = order
        order_given = True
    for _ in range(2):  # a second pass when the band's slope says another order
        res, pk = _fit_band(w, P, lw, lm, n, band)
        if order_given or res["slope"] is None:
            break
        n2 = int(min(MAX_ORDER, max(1, round(-res["slope"]))))
        if n2 == n:
            break
        n = n2
    (lo, hi), sel = res["band"], res["sel"]
    resonances, notches = pk
    points = int(sel.sum())
    if band is not None:
        if band[0] < lo_w * (1 - 1e-9) or band[1] > hi_w * (1 + 1e-9):
            reasons.append(f"the band {band[0]:.4g} to {band[1]:.4g} rad/s lies outside the "
                           f"measured range {lo_w:.4g} to {hi_w:.4g} rad/s")
        inside = [f for f in (*resonances, *notches) if band[0] <= f <= band[1]]
        if inside:
            reasons.append(f"a resonance or anti-resonance at {inside[-1]:.4g} rad/s lies "
                           "inside the band")
    elif res["no_room"]:
        reasons.append(f"the data end at {hi_w:.4g} rad/s, less than {BAND_SEPARATION:g} times "
                       f"above the last resonance or anti-resonance at {res['last']:.4g} rad/s: "
                       "the high-frequency asymptote is not measured")
    if points < MIN_BAND_POINTS:
        reasons.append(f"{points} measured point(s) in the band {lo:.4g} to {hi:.4g} rad/s, "
                       f"a fit needs at least {MIN_BAND_POINTS}")
        return FrdIdentification(
            order=n, b=None, band_rad_s=(float(lo), float(hi)), points=points, residual=None,
            slope=None, correction=None, b_uncertainty=None, delay_s=None,
            phase_offset_deg=None, resonances_rad_s=tuple(map(float, resonances)),
            antiresonances_rad_s=tuple(map(float, notches)),
            frequency_range_rad_s=(lo_w, hi_w), trusted=False, reasons=tuple(reasons),
            source=data.source, band_given=band is not None)
    slope = res["slope"]
    if abs(slope + n) > SLOPE_TOLERANCE:
        reasons.append(f"the magnitude's slope in the band is {20 * slope:.1f} dB/decade, not "
                       f"the {-20 * n} dB/decade of order {n}")
    if res["residual"] > FRD_RESIDUAL_BOUND:
        reasons.append(f"the fit residual {res['residual']:.3g} exceeds the bound "
                       f"{FRD_RESIDUAL_BOUND:g}")
    if abs(res["correction"]) > CORRECTION_BOUND:
        reasons.append(f"|P| w^{n} is still {100 * (math.exp(res['correction']) - 1):+.0f} % "
                       "from its asymptote at the band's lower end: the band lies too close "
                       "to a resonance")
    if res["b_unc"] > GAIN_UNCERTAINTY_BOUND:
        reasons.append(f"b is uncertain by +-{100 * res['b_unc']:.1f} % (2 sigma), more than "
                       f"{100 * GAIN_UNCERTAINTY_BOUND:g} %")
    off = res["phase0"]
    if min(abs(off), math.pi - abs(off)) > math.radians(45):
        reasons.append(f"the phase of P (jw)^{n} in the band extrapolates to "
                       f"{math.degrees(off):.0f} deg at w = 0, neither 0 (b > 0) nor 180 deg "
                       f"(b < 0): the order {n} does not fit the phase")
    sign = 1.0 if abs(off) <= math.pi / 2 else -1.0
    phase_offset = off if sign > 0 else off - math.copysign(math.pi, off)
    return FrdIdentification(
        order=n, b=sign * res["b"], band_rad_s=(float(lo), float(hi)), points=points,
        residual=float(res["residual"]), slope=float(slope), correction=float(res["correction"]),
        b_uncertainty=float(res["b_unc"]), delay_s=float(res["delay"]),
        phase_offset_deg=float(math.degrees(phase_offset)),
        resonances_rad_s=tuple(map(float, resonances)),
        antiresonances_rad_s=tuple(map(float, notches)), frequency_range_rad_s=(lo_w, hi_w),
        trusted=not reasons, reasons=tuple(reasons), source=data.source,
        band_given=band is not None)


def _check_band(band):
    try:
        lo, hi = (float(v) for v in band)
    except (TypeError, ValueError):
        raise TypeError(f"band must be two numbers (lo, hi) in rad/s, got {band!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise InvalidParameterError(f"band must satisfy 0 < lo < hi (rad/s, finite), got "
                                    f"({lo!r}, {hi!r})")
    return lo, hi


def _fit_band(w, P, lw, lm, n, band):
    resonances, notches = find_features(w, P, n)
    last = max([*resonances, *notches], default=None)
    no_room = False
    if band is not None:
        lo, hi = band
    elif last is not None:
        lo, hi = BAND_SEPARATION * last, w[-1]
        if lo >= hi:
            no_room = True
    else:
        lo, hi = max(w[0], w[-1] / 10.0), w[-1]
    sel = (w >= lo * (1 - 1e-12)) & (w <= hi * (1 + 1e-12))
    out = {"band": (lo, hi), "sel": sel, "no_room": no_room, "last": last, "slope": None}
    if sel.sum() < MIN_BAND_POINTS:
        return out, (resonances, notches)
    x, y = lw[sel], lm[sel]
    out["slope"] = float(np.polyfit(x, y, 1)[0])
    # log|P| + n log w = log|b| + c (w_lo/w)^2: the asymptote and its leading correction
    wl = float(w[sel][0])
    X = np.column_stack([np.ones(x.size), (wl / w[sel]) ** 2])
    coef, se, r = _lstsq(X, y + n * x)
    out.update(b=float(math.exp(coef[0])), correction=float(coef[1]),
               residual=float(np.sqrt(np.mean(r * r))), b_unc=float(2.0 * se[0]))
    # phase of P (jw)^n: a line in w through the band; its slope is a pure delay
    ph = np.unwrap(np.angle(P[sel] * (1j * w[sel]) ** n))
    k, c0 = np.polyfit(w[sel], ph, 1)
    out["delay"] = float(-k)
    out["phase0"] = float(math.remainder(c0, 2 * math.pi))
    return out, (resonances, notches)


# --------------------------------------------------------------------------------------
def repeated_integrals(t, u, orders) -> dict:
    """Exact repeated integrals ``I^m[u]`` of an input held between samples.

    ``u[k]`` holds over ``[t[k], t[k+1])``; ``I^0 = u`` and ``I^m(t) = int_{t_0}^t I^{m-1}``.
    On each interval ``I^m(t_k + s) = sum_{j=0}^{m} I^{m-j}(t_k) s^j / j!`` (``I^0 = u[k]``),
    which is exact for the held input.

    Parameters
    ----------
    t : array_like
        Sample times (s), increasing.
    u : array_like
        The input at ``t``.
    orders : iterable of int
        The ``m >= 1`` wanted.

    Returns
    -------
    dict
        ``m -> I^m`` at ``t`` (arrays).
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    orders = sorted({int(m) for m in orders})
    if not orders or orders[0] < 1:
        raise InvalidParameterError(f"orders must be integers >= 1, got {orders}")
    top = orders[-1]
    ds = np.diff(t)
    fact = np.array([math.factorial(j) for j in range(top + 1)], dtype=float)
    out = np.zeros((top, t.size))  # row m-1 holds I^m
    cur = np.zeros(top)
    # I^m(t_k + s) = sum_{j=0}^{m-1} I^{m-j}(t_k) s^j/j! + u_k s^m/m!: one triangular
    # Toeplitz matrix per interval (the same one for every interval of a uniform grid)
    idx = np.arange(top)
    lag = idx[:, None] - idx[None, :]  # m - m' >= 0 below the diagonal
    last_s, M, v = None, None, None
    for k in range(t.size - 1):
        s = ds[k]
        if s != last_s:
            pw = s ** np.arange(top + 1) / fact
            M = np.where(lag >= 0, pw[np.clip(lag, 0, top)], 0.0)
            v = pw[1:]
            last_s = s
        cur = M @ cur + u[k] * v
        out[:, k + 1] = cur
    return {m: out[m - 1] for m in orders}


@dataclass(frozen=True)
class StepIdentification(_Trust):
    """Order and gain from a step or impulse response (see :func:`identify_step`).

    Attributes
    ----------
    order : int
        ``n`` used (given, or from the log-log slope of the response in the window).
    b : float or None
        The gain; None when the window has too few samples.
    window_s : tuple of float
        The fit window ``(start, end)`` (s, the file's times); the start is where the input
        changes.
    points : int
        Samples in the window.
    residual : float or None
        RMS residual of the fit over the largest ``|y - y0|`` in the window.
    b_uncertainty : float or None
        Relative 2-sigma uncertainty of ``b``.
    delay_s : float or None
        Start-time offset / small delay from the ``I^{n-1}`` term (s).
    correction : float or None
        Share of the response at the window's end carried by the ``I^{n+1}``, ``I^{n+2}``
        terms (0 for a pure ``b u t^n / n!``).
    input_change : float
        Largest ``|u - u0|`` (the step height, or the pulse height).
    slope : float or None
        Log-log slope of ``|y - y0|`` against time in the window's upper half (``n`` for a
        step, ``n - 1`` for a short pulse, before the input's own slope is removed).
    trusted : bool
        Whether the result can be used.
    reasons : tuple of str
        Why not (empty when trusted).
    source : str or None
        The file the data came from.
    window_given : bool
        Whether the window was given.
    dead_time_s : float or None
        The dead time the response shows when the fit cannot be trusted and the output stays
        at rest after the input changes (beyond ``delay``), else None: give it as ``delay``.
    """

    order: int
    b: float | None
    window_s: tuple
    points: int
    residual: float | None
    b_uncertainty: float | None
    delay_s: float | None
    correction: float | None
    input_change: float
    slope: float | None
    trusted: bool
    reasons: tuple = ()
    source: str | None = None
    window_given: bool = False
    dead_time_s: float | None = None

    what = "the identification from the step response"

    def to_dict(self) -> dict:
        """JSON-ready (keys as the attributes, ``kind = "step"``).

        Returns
        -------
        dict
        """
        return {"kind": "step", "source": self.source, "order": self.order, "b": self.b,
                "window_s": list(self.window_s), "window_given": self.window_given,
                "points": self.points, "residual": self.residual,
                "residual_bound": STEP_RESIDUAL_BOUND, "b_uncertainty": self.b_uncertainty,
                "delay_s": self.delay_s, "correction": self.correction,
                "input_change": self.input_change, "slope": self.slope,
                "dead_time_s": self.dead_time_s,
                "trusted": self.trusted, "reasons": list(self.reasons)}


def _as_step(data) -> StepResponse:
    if isinstance(data, StepResponse):
        return data
    if isinstance(data, tuple) and len(data) == 3:
        return StepResponse(t=data[0], u=data[1], y=data[2])
    raise TypeError(f"step must be a StepResponse or a tuple (t, u, y), got "
                    f"{type(data).__name__}")


def identify_step(step, *, order: int | None = None, window=None, delay: float = 0.0,
                  fit_delay: bool = False) -> StepIdentification:
    """Order and gain ``b`` from the early part of a step (or impulse) response.

    Parameters
    ----------
    step : StepResponse or (t, u, y)
        The response from rest; the input is held between samples.
    order : int, optional
        ``n`` (1 ... :data:`MAX_ORDER`); default: from the log-log slopes of the output and
        of the input's integral early in the response.
    window : (float, float), optional
        The fit window in the file's times (s). Default: it starts where the input changes
        (plus ``delay``) and its length is the longest of :data:`STEP_WINDOW_SCAN` candidates
        up to :data:`STEP_WINDOW_FRACTION` of the half-excursion time whose higher-order terms
        stay below :data:`STEP_CORRECTION_TARGET` of the response.
    delay : float, optional
        A known delay between input and output (s, >= 0; e.g. ``delay_s`` of
        :func:`identify_frd`): the input is shifted by it.
    fit_delay : bool, optional
        Also fit a start-time offset (the ``I^{n-1}`` term; noisier).

    Returns
    -------
    StepIdentification

    Raises
    ------
    TypeError
        ``step`` is of another type, ``order`` is not an int, or ``window`` is not two
        numbers.
    ValueError
        ``order`` out of range, ``window`` not ``start < end``, ``delay`` negative, the input
        never changes or the output never moves.

    Notes
    -----
    An untrusted fit whose output stays at rest after the input changes (a dead time the
    series does not model, :func:`_dead_time`) is fitted again with delays from half to twice
    that estimate (:data:`DEAD_TIME_SCAN` of them, then refined); when one of those fits is
    trusted, the one reason names that delay (``dead_time_s``; the fit's other failures
    follow from the dead time), else the first reason gives the estimate. The result returned
    is always the fit with the given ``delay``, untrusted.
    """
    data = _as_step(step)
    order = _check_order(order)
    delay = float(delay)
    if not (math.isfinite(delay) and delay >= 0):
        raise InvalidParameterError(f"delay must be finite and >= 0 (s), got {delay!r}")
    res = _identify_step(data, order, window, delay, fit_delay)
    if res.trusted or res.dead_time_s is None:
        return res
    d0 = res.dead_time_s
    best = _best_delay(lambda d: _identify_step(data, order, window, delay + d, fit_delay),
                       d0)
    if best is None:
        return res
    d, fit = best
    why = (f"the output stays at rest for about {delay + d:.3g} s after the input changes: a "
           "dead time the early-time series does not model; with it as the delay the fit is "
           f"trusted (n = {fit.order}, b = {fit.b:.4g})")
    # the other reasons describe a fit over the dead time: this one replaces them
    return dataclasses.replace(res, reasons=(why,), dead_time_s=delay + d)


#: delays tried (then refined) when a step response shows a dead time
DEAD_TIME_SCAN = 31


def _best_delay(fit_at, d0):
    """``(d, fit)``: a delay in ``[d0 / 2, 2 d0]`` whose fit is trusted (the smallest residual
    of the scan, among the trusted fits when there are any, refined), or None."""
    from scipy.optimize import minimize_scalar

    grid = np.linspace(0.5 * d0, 2.0 * d0, DEAD_TIME_SCAN)

    def cost(r):
        return r.residual if r.residual is not None and math.isfinite(r.residual) else math.inf

    seen = {}

    def fit(d):
        d = float(d)
        if d not in seen:
            seen[d] = fit_at(d)
        return seen[d]

    fits = [fit(d) for d in grid]
    costs = np.array([cost(r) if r.trusted else math.inf for r in fits])
    if not np.isfinite(costs).any():
        costs = np.array([cost(r) for r in fits])
    i = int(np.argmin(costs))
    if not math.isfinite(costs[i]):
        return None
    step = grid[1] - grid[0]
    minimize_scalar(lambda d: cost(fit(d)), bounds=(max(grid[i] - step, 0.0), grid[i] + step),
                    method="bounded", options={"xatol": 1e-3 * step, "maxiter": 20})
    trusted = [(cost(r), d) for d, r in seen.items() if r.trusted]
    if not trusted:
        return None
    d = min(trusted)[1]
    return d, seen[d]


def _identify_step(data, order, window, delay, fit_delay) -> StepIdentification:
    """:func:`identify_step` on checked arguments, with the dead-time estimate of an untrusted
    fit (:func:`_dead_time`)."""
    t, u, y = np.asarray(data.t), np.asarray(data.u), np.asarray(data.y)
    name = data.source or "step response"
    du_all = u - u[0]
    scale_u = float(np.max(np.abs(du_all)))
    if not scale_u > 0:
        raise InvalidParameterError(f"{name}: the input u never changes")
    k0 = int(np.argmax(np.abs(du_all) > 1e-9 * scale_u))
    t0 = float(t[k0]) + delay
    y0 = float(np.mean(y[:k0])) if k0 > 0 else float(y[0])
    dy = y - y0
    after = t >= t0
    dmax = float(np.max(np.abs(dy[after]))) if after.any() else 0.0
    if not dmax > 0:
        raise InvalidParameterError(f"{name}: the output y never moves after the input changes")
    reach = np.nonzero(after & (np.abs(dy) >= STEP_HALF_LEVEL * dmax))[0]
    t_half = float(t[reach[0]]) - t0
    dt = float(np.median(np.diff(t)))
    reasons = []
    if window is not None:
        try:
            w0, w1 = (float(v) for v in window)
        except (TypeError, ValueError):
            raise TypeError(f"window must be two numbers (start, end) in s, got "
                            f"{window!r}") from None
        if not (math.isfinite(w0) and math.isfinite(w1) and w0 < w1):
            raise InvalidParameterError(f"window must satisfy start < end (s, finite), got "
                                        f"({w0!r}, {w1!r})")
        if w0 < t[0] or w1 > t[-1]:
            reasons.append(f"the window {w0:.6g} to {w1:.6g} s lies outside the data "
                           f"({t[0]:.6g} to {t[-1]:.6g} s)")
        if w0 < t0 - 1e-9 * max(dt, abs(t0)):
            reasons.append(f"the window starts at {w0:.6g} s, before the response can start at "
                           f"{t0:.6g} s")
        t_max = w1
    else:
        t_max = t0 + STEP_WINDOW_FRACTION * t_half
    # the input's integrals from the start of the change, shifted by the delay, evaluated up
    # to the longest window considered
    stop = min(t.size, int(np.searchsorted(t, t_max, side="right")) + 1)
    ts = t[k0:stop]

    def integrals(orders):
        got = repeated_integrals(ts, du_all[k0:stop], orders)
        out = {}
        for m, v in got.items():
            full = np.zeros(t.size)
            full[k0:stop] = np.interp(ts - delay, ts, v, left=0.0) if delay else v
            out[m] = full
        return out

    slope = None
    n = order if order is not None else 2
    if order is None:
        i1 = integrals([1])[1]
        upper = (after & (t >= t0 + 0.5 * (t_max - t0)) & (t <= t_max) & (np.abs(dy) > 0)
                 & (np.abs(i1) > 0))
        if upper.sum() >= 3:
            lt = np.log(t[upper] - t0 + dt * 1e-9)
            slope = float(np.polyfit(lt, np.log(np.abs(dy[upper])), 1)[0])
            s_in = float(np.polyfit(lt, np.log(np.abs(i1[upper])), 1)[0])
            est = slope - s_in + 1.0
            n = int(min(MAX_ORDER, max(1, round(est))))
            if abs(est - round(est)) > 0.3:
                reasons.append(f"the response grows as t^{slope:.2f} early on, not as a whole "
                               "power: the order is unclear (give the order)")
    ints = integrals(range(max(n - 1, 1), n + 3))
    lead = [ints[n - 1] if n >= 2 else du_all * (t >= t[k0])] if fit_delay else []
    cols = lead + [ints[n], ints[n + 1], ints[n + 2]]
    ib = len(lead)

    def fit(a, e):
        sel = (t >= a) & (t <= e) & after
        pts = int(sel.sum())
        if pts < MIN_WINDOW_POINTS:
            return None, pts
        X = np.column_stack([c[sel] for c in cols])
        # scale the columns so the solve is well conditioned (times may be microseconds)
        norms = np.maximum(np.max(np.abs(X), axis=0), 1e-300)
        coef, se, r = _lstsq(X / norms, dy[sel])
        coef, se = coef / norms, se / norms
        b = float(coef[ib])
        end = int(np.nonzero(sel)[0][-1])
        main = abs(b * cols[ib][end])
        corr = float(abs(sum(coef[j] * cols[j][end] for j in range(ib + 1, len(cols))))
                     / max(main, 1e-300))
        peak = float(np.max(np.abs(dy[sel])))
        # an output still at rest in the whole window (a dead time) fits nothing
        residual = float(np.sqrt(np.mean(r * r))) / peak if peak > 0 else math.inf
        return {"b": b, "unc": float(2.0 * se[ib] / abs(b)) if b != 0 else math.inf,
                "corr": corr, "residual": residual,
                "delay": float(-coef[0] / b) if fit_delay and b != 0 and n >= 2 else None,
                "window": (float(a), float(e))}, pts

    if window is not None:
        best, points = fit(w0, w1)
    else:
        best, points = None, 0
        t_min = t0 + MIN_WINDOW_POINTS * dt
        for e in np.geomspace(max(t_min - t0, dt), max(t_max - t0, dt), STEP_WINDOW_SCAN) + t0:
            res, pts = fit(t0, e)
            if res is not None and res["corr"] <= STEP_CORRECTION_TARGET:
                best, points = res, pts
        if best is None:
            best, points = fit(t0, t_max)
            if best is not None:
                reasons.append(f"the higher-order terms carry {100 * best['corr']:.0f} % of the "
                               "response in every window: the early-time series does not hold "
                               "at these samples (sample faster)")
    if best is None:
        w_end = w1 if window is not None else t_max
        reasons.append(f"{points} sample(s) in the window {t0 if window is None else w0:.6g} to "
                       f"{w_end:.6g} s, a fit needs at least {MIN_WINDOW_POINTS}")
        dead = _dead_time(t, y, k0, t0, dy, dmax, n, reasons)
        return StepIdentification(order=n, b=None, window_s=(t0 if window is None else w0,
                                                             w_end),
                                  points=points, residual=None, b_uncertainty=None,
                                  delay_s=None, correction=None, input_change=scale_u,
                                  slope=slope, trusted=False, reasons=tuple(reasons),
                                  source=data.source, window_given=window is not None,
                                  dead_time_s=dead)
    if best["residual"] > STEP_RESIDUAL_BOUND:
        reasons.append(f"the fit residual {best['residual']:.3g} exceeds the bound "
                       f"{STEP_RESIDUAL_BOUND:g}")
    if best["unc"] > STEP_UNCERTAINTY_BOUND:
        reasons.append(f"b is uncertain by +-{100 * best['unc']:.1f} % (2 sigma), more than "
                       f"{100 * STEP_UNCERTAINTY_BOUND:g} %: the window is too short or the "
                       "response too noisy")
    if window is not None and best["corr"] > 2 * STEP_CORRECTION_TARGET:
        reasons.append(f"the higher-order terms carry {100 * best['corr']:.0f} % of the response "
                       "at the window's end: the window is too long for the early-time series")
    dead = _dead_time(t, y, k0, t0, dy, dmax, n, reasons) if reasons else None
    return StepIdentification(order=n, b=best["b"], window_s=best["window"], points=points,
                              residual=best["residual"], b_uncertainty=best["unc"],
                              delay_s=best["delay"] if fit_delay else (delay or None),
                              correction=best["corr"], input_change=scale_u, slope=slope,
                              trusted=not reasons, reasons=tuple(reasons), source=data.source,
                              window_given=window is not None, dead_time_s=dead)


def _dead_time(t, y, k0, t0, dy, dmax, n, reasons):
    """The dead time an untrusted step response shows, or None; its reason goes first.

    The output is at rest while within :data:`DEAD_TIME_NOISE_FACTOR` standard deviations of
    the samples before the input changes (at least 1e-6 of its largest excursion). For
    ``y ~ c (t - t0 - D)^n`` the times ``t_q`` it leaves that band ``theta`` and ``t_b`` it
    reaches the level ``L`` (:data:`DEAD_TIME_LEVEL` of the excursion) satisfy
    ``t_q - D = (theta / L)^(1/n) (t_b - D)``, which gives ``D``; it is reported when it is at
    least :data:`DEAD_TIME_SHARE` of ``t_b`` and three samples. A larger assumed order gives a
    smaller ``D``: the estimate errs towards no dead time.
    """
    pre = y[:k0]
    sigma = float(np.std(pre)) if pre.size >= 5 else 0.0
    theta = max(DEAD_TIME_NOISE_FACTOR * sigma, 1e-6 * dmax)
    level = max(10.0 * theta, DEAD_TIME_LEVEL * dmax)
    if not level < dmax:
        return None
    after = t >= t0
    left = np.nonzero(after & (np.abs(dy) > theta))[0]
    reach = np.nonzero(after & (np.abs(dy) >= level))[0]
    if not (left.size and reach.size):
        return None
    tq, tb = float(t[left[0]]) - t0, float(t[reach[0]]) - t0
    rho = (theta / level) ** (1.0 / n)
    d = (tq - rho * tb) / (1.0 - rho)
    dt = float(np.median(np.diff(t)))
    if not d >= max(3.0 * dt, DEAD_TIME_SHARE * tb):
        return None
    reasons.insert(0, f"the output stays at rest for about {d:.3g} s after the input changes at "
                      f"{t0:.6g} s: a dead time the early-time series does not model (give it "
                      "as the delay)")
    return float(d)


# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ForcIdentification(_Trust):
    """A Preisach model identified from first-order reversal curves (:func:`identify_forc`).

    Attributes
    ----------
    model : sim.hysteresis.PreisachModel
        The identified operator (negative weights set to zero).
    thresholds : int
        Number of relay thresholds (the grid's inputs minus one).
    input_range : tuple of float
        The grid's lowest and highest input.
    total_weight : float
        Sum of the weights (half the output span of the major loop).
    residual : float
        RMS difference between the measured curves and the model's, over the measured output
        span.
    negative_weight_fraction : float
        Mass of the negative differences of the exact identification over the positive mass
        (0 for noise-free curves; a measure of the noise).
    trusted : bool
        Whether the model can be used.
    reasons : tuple of str
        Why not.
    source : str or None
        The file the data came from.
    points : int
        Measured points used.
    method : str
        ``"exact"`` (Mayergoyz's differences), ``"nnls"`` (non-negative least squares) or
        ``"clipped"`` (negative weights set to zero).
    """

    model: object = field(repr=False)
    thresholds: int
    input_range: tuple
    total_weight: float
    residual: float
    negative_weight_fraction: float
    trusted: bool
    reasons: tuple = ()
    source: str | None = None
    points: int = 0
    method: str = "exact"

    what = "the hysteresis identified from the FORCs"

    def to_dict(self) -> dict:
        """JSON-ready (``kind = "forc"``; the model itself is left out).

        Returns
        -------
        dict
        """
        return {"kind": "forc", "source": self.source, "thresholds": self.thresholds,
                "input_range": list(self.input_range), "total_weight": self.total_weight,
                "points": self.points, "method": self.method, "residual": self.residual,
                "residual_bound": FORC_RESIDUAL_BOUND,
                "negative_weight_fraction": self.negative_weight_fraction,
                "negative_weight_bound": FORC_NEGATIVE_BOUND,
                "trusted": self.trusted, "reasons": list(self.reasons)}


def identify_forc(forc) -> ForcIdentification:
    """A Preisach model from first-order reversal curves (Mayergoyz 1991).

    The weights are the mixed second differences of the Everett table
    (:func:`sim.hysteresis.everett_from_forc`, :func:`sim.hysteresis.weights_from_everett`);
    when noise makes some of them negative (more than round-off), the weights are instead
    the non-negative least-squares fit to the curves (``method = "nnls"``; the output is
    linear in the weights: on the curve reversing at ``d_{i+1}``, at ``d_j``, relay
    ``(t_k, t_l)`` is up exactly when ``k <= i`` and ``l < j``) for grids of up to
    :data:`NNLS_MAX_THRESHOLDS` thresholds, and the negative weights are set to zero above
    that (``method = "clipped"``).

    Parameters
    ----------
    forc : ForcMeasurement
        The curves (:func:`adrc_design.measured.load_forc`).

    Returns
    -------
    ForcIdentification

    Raises
    ------
    TypeError
        ``forc`` is not a :class:`~adrc_design.measured.ForcMeasurement`.
    ValueError
        The curves show no hysteresis (the identified density is zero).
    """
    from sim.hysteresis import PreisachModel, everett_from_forc, weights_from_everett

    if not isinstance(forc, ForcMeasurement):
        raise TypeError(f"forc must be a ForcMeasurement, got {type(forc).__name__}")
    data = forc.forc_data()
    n = int(data.thresholds.size)
    w = weights_from_everett(everett_from_forc(data))
    pos = float(w[w > 0].sum())
    neg = float(-w[w < 0].sum())
    if not pos > 0:
        raise InvalidParameterError(f"{forc.source or 'FORC data'}: the curves show no "
                                    "hysteresis (the identified density is zero)")
    frac = neg / pos
    meas = np.asarray(forc.outputs)
    ii, jj = np.nonzero(np.isfinite(meas))
    kk, ll = np.tril_indices(n)
    reasons = []
    if frac <= 1e-9:
        method = "exact"
        weights = np.where(w > 0, w, 0.0)
    elif n <= NNLS_MAX_THRESHOLDS:
        from scipy.optimize import nnls

        method = "nnls"
        A = np.where((kk[None, :] <= ii[:, None]) & (ll[None, :] < jj[:, None]), 1.0, -1.0)
        x, _ = nnls(A, meas[ii, jj], maxiter=50 * A.shape[1])
        weights = np.zeros((n, n))
        weights[kk, ll] = x
    else:
        method = "clipped"
        weights = np.where(w > 0, w, 0.0)
        if frac > FORC_NEGATIVE_BOUND:
            reasons.append(f"{100 * frac:.2g} % of the density came out negative (set to zero), "
                           f"more than {100 * FORC_NEGATIVE_BOUND:g} %: the curves are too noisy "
                           f"for this grid (grids of up to {NNLS_MAX_THRESHOLDS} thresholds "
                           "are fitted instead)")
    model = PreisachModel(data.thresholds, weights)
    # the model's curves at the measured points, from the relay states (see above): the up
    # relays' weight is a 2-D prefix sum, so no (points x relays) matrix is formed
    wl = np.zeros((n, n))
    wl[kk, ll] = weights[kk, ll]
    cum = np.cumsum(np.cumsum(wl, axis=0), axis=1)
    up_weight = np.where(jj > 0, cum[ii, np.maximum(jj - 1, 0)], 0.0)
    fit = 2.0 * up_weight - float(wl.sum())
    span = float(np.max(meas[ii, jj]) - np.min(meas[ii, jj]))
    residual = float(np.sqrt(np.mean((fit - meas[ii, jj]) ** 2)) / span) if span > 0 else 0.0
    if residual > FORC_RESIDUAL_BOUND:
        reasons.append(f"the identified model misses the curves by {100 * residual:.2g} % of the "
                       f"span (RMS), more than {100 * FORC_RESIDUAL_BOUND:g} %")
    return ForcIdentification(
        model=model, thresholds=n,
        input_range=(float(forc.inputs[0]), float(forc.inputs[-1])),
        total_weight=float(model.total_weight), residual=residual,
        negative_weight_fraction=float(frac), trusted=not reasons, reasons=tuple(reasons),
        source=forc.source, points=int(ii.size), method=method)
