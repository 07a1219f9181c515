"""The ``[scenario]`` configuration table: the time-domain scenario and the report's study grid.

::

    [scenario]                      # defaults: the paper's scenario (adrc_design.paper.scenario)
    kind = "paper"                  # or "sine", "triangle", "steps", "multisine", "chirp", "file"
    duration = 500e-6               # s, a whole number of samples design.h
    amplitude = 0.7                 # paper: reference amplitude, (0, 1]
    frequency = 20e3                # paper: Hz
    reference_gaps = true           # one-sample gaps at the reference's boundaries
    noise_amplitude = 1e-6          # reference units, 0 ... the amplitude (or error_scale)
    seed = 0                        # noise seed, integer >= 0
    robustness = true               # run the robustness study in the report
    hysteresis_scales = [0.8, 1.2]  # the report's (modest) study grid; 1 / 0 / 1 are added
    hysteresis_shifts = [-0.05, 0.05]
    b_scales = [0.7, 1.3]
    delays = [2, 4]                 # input delays in samples (an LTI model's; default its
                                    # delay +-1 when it has one, else not swept)
    limit_scales = [0.8, 1.2]       # amplifier limits scaled (a limited model; default these
                                    # for an LTI model with [plant.simulation] limits)

The robustness grid is what the plant's time-domain model has: the hysteresis rows only with a
hysteresis (listed scales of a model without one are left out, and the report says so), the
``b`` rows always, the delay and limit rows as above; ``delays`` need an LTI model (the piezo
has no delay), ``limit_scales`` a model with amplifier limits, else :class:`ConfigError`.

The reference kinds and their keys (:mod:`sim.references`; times in s, frequencies in Hz):

* ``paper``: ``amplitude``, ``frequency`` (the paper's Fig. 3 reference);
* ``sine``: ``amplitude``, ``frequency``, ``offset``, ``phase_deg``, ``ramp``, ``stop``;
* ``triangle`` (raster scan): ``amplitude``, ``frequency``, ``offset``, ``rounding`` (fraction of
  each stroke spent turning around), ``ramp``, ``stop``;
* ``steps``: ``times``, ``levels`` (lists), ``rise_time``, ``tracking_end``;
* ``multisine``: ``frequencies``, ``amplitudes`` (lists), ``phases_deg`` (default Schroeder's),
  ``offset``, ``ramp``, ``stop``;
* ``chirp``: ``amplitude``, ``f0``, ``f1``, ``sweep_time``, ``method`` (``"linear"`` or
  ``"logarithmic"``), ``offset``, ``ramp``;
* ``file``: ``file`` (CSV with ``t``, ``r`` and optionally ``d_in``, ``d_out``, uniformly sampled;
  relative to the TOML file's folder; its first time is t = 0), ``interpolation`` (``"linear"``
  or ``"hold"``), ``boundaries`` (list), ``tracking_end``; ``duration`` defaults to the file's
  length.

Events, noise and error windows (every kind; the paper kind defaults to the paper's, the others
to none): ``input_disturbance`` and ``output_disturbance`` (lists of ``[time, level]`` pairs: the
level holds from each time on; every time the file writes lies within the run),
``noise_amplitude`` (at most the error scale), ``noise_distribution`` (``"uniform"`` or
``"gaussian"``), ``reference_noise_windows`` and ``feedback_noise_windows`` (lists of
``[start, end]``), ``disturbance_window`` (s after each disturbance event), ``boundary_guard``
(s after each reference boundary left out of the nominal window), ``error_scale`` (divisor of
the error figures, default the reference's amplitude) and ``reference_gaps``. A file's ``d_in`` /
``d_out`` columns become the disturbance events (then the keys may not also be given).

The sample time is the design's ``h`` (the built-in case's 10 ns for a continuous design, which the
time-domain section then discretizes at that ``h``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from sim.references import (
    ChirpReference,
    MultisineReference,
    SampledReference,
    SineReference,
    StepsReference,
    TriangleReference,
    sampled_events,
)
from sim.models import MAX_DELAY
from sim.scenario import Scenario

from adrc_design.errors import ConfigError
from adrc_design.limits import shown
from adrc_design.measured import load_scenario_file
from adrc_design.paper import constants as C
from adrc_design.paper.scenario import PaperReference

from ._fields import DEFAULT_H, check_keys, get_bool, get_number, get_number_list, get_str

__all__ = ["ScenarioConfig", "parse_scenario", "REPORT_SWEEPS", "SCENARIO_KINDS",
           "MAX_SCENARIO_STEPS"]

#: the report's default robustness grid (the nominal point is added to each sweep)
REPORT_SWEEPS = C.REPORT_SWEEPS

#: the longest scenario, in samples (every signal is an array of this length)
MAX_SCENARIO_STEPS = 20_000_000

#: reference kind -> its own keys
SCENARIO_KINDS = {
    "paper": ("amplitude", "frequency"),
    "sine": ("amplitude", "frequency", "offset", "phase_deg", "ramp", "stop"),
    "triangle": ("amplitude", "frequency", "offset", "rounding", "ramp", "stop"),
    "steps": ("times", "levels", "rise_time", "tracking_end"),
    "multisine": ("frequencies", "amplitudes", "phases_deg", "offset", "ramp", "stop"),
    "chirp": ("amplitude", "f0", "f1", "sweep_time", "method", "offset", "ramp"),
    "file": ("file", "interpolation", "boundaries", "tracking_end"),
}

_COMMON = ("kind", "duration", "reference_gaps", "noise_amplitude", "noise_distribution", "seed",
           "input_disturbance", "output_disturbance", "reference_noise_windows",
           "feedback_noise_windows", "disturbance_window", "boundary_guard", "error_scale",
           "robustness", "hysteresis_scales", "hysteresis_shifts", "b_scales", "delays",
           "limit_scales")


@dataclass(frozen=True)
class ScenarioConfig:
    """Validated ``[scenario]`` table (see the module docstring).

    Attributes
    ----------
    kind : str
        The reference kind.
    reference : object
        The reference (a :class:`sim.scenario.Reference`).
    reference_params : dict
        Its parameters as configured (JSON-safe).
    duration, h : float
        Run length and sample time (s).
    seed, noise_amplitude, noise_distribution, reference_noise_windows,
    feedback_noise_windows, input_disturbance, output_disturbance, disturbance_window,
    boundary_guard, error_scale, reference_gaps
        As :class:`sim.scenario.Scenario` takes them.
    robustness : bool
        Run the report's robustness study.
    hysteresis_scales, hysteresis_shifts, b_scales : tuple of float
        Its grid.
    delays : tuple of int or None
        Input delays (samples) of the grid; None: the model's default.
    limit_scales : tuple of float or None
        Amplifier-limit scales of the grid; None: the model's default.
    source : str or None
        The scenario file of ``kind = "file"``.
    """

    kind: str = "paper"
    reference: object = field(default_factory=PaperReference)
    reference_params: dict = field(default_factory=lambda: {"amplitude": C.AMPLITUDE,
                                                            "frequency": C.FREQUENCY},
                                   compare=False, hash=False)
    duration: float = C.DURATION
    h: float = DEFAULT_H
    seed: int = 0
    noise_amplitude: float = C.NOISE_AMPLITUDE
    noise_distribution: str = C.NOISE_DISTRIBUTION
    reference_noise_windows: tuple = C.REFERENCE_NOISE_WINDOWS
    feedback_noise_windows: tuple = C.FEEDBACK_NOISE_WINDOWS
    input_disturbance: tuple = C.INPUT_DISTURBANCE
    output_disturbance: tuple = ()
    disturbance_window: float = C.DISTURBANCE_WINDOW
    boundary_guard: float = C.BOUNDARY_GUARD
    error_scale: float | None = None
    reference_gaps: bool = C.REFERENCE_GAPS
    robustness: bool = True
    hysteresis_scales: tuple = REPORT_SWEEPS["hysteresis_scale"]
    hysteresis_shifts: tuple = REPORT_SWEEPS["hysteresis_shift"]
    b_scales: tuple = REPORT_SWEEPS["b_scale"]
    source: str | None = None
    delays: tuple | None = None
    limit_scales: tuple | None = None

    @property
    def amplitude(self) -> float:
        """The reference's amplitude (reference units)."""
        return float(self.reference.amplitude)

    @property
    def frequency(self) -> float | None:
        """The reference's frequency (Hz) for the periodic kinds, else None."""
        f = getattr(self.reference, "frequency", None)
        return None if f is None else float(f)

    def scenario(self) -> Scenario:
        """The :class:`sim.scenario.Scenario` of these settings.

        Returns
        -------
        sim.scenario.Scenario
        """
        return Scenario(h=self.h, duration=self.duration, reference=self.reference,
                        reference_gaps=self.reference_gaps,
                        input_disturbance=self.input_disturbance,
                        output_disturbance=self.output_disturbance,
                        noise_amplitude=self.noise_amplitude,
                        noise_distribution=self.noise_distribution,
                        reference_noise_windows=self.reference_noise_windows,
                        feedback_noise_windows=self.feedback_noise_windows, seed=self.seed,
                        disturbance_window=self.disturbance_window,
                        boundary_guard=self.boundary_guard, error_scale=self.error_scale)

    def sweeps(self) -> dict:
        """The robustness study grid ``{parameter: values}``."""
        return {"hysteresis_scale": self.hysteresis_scales,
                "hysteresis_shift": self.hysteresis_shifts, "b_scale": self.b_scales}

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {"kind": self.kind, "reference": dict(self.reference_params),
                "amplitude": self.amplitude, "frequency": self.frequency,
                "duration": self.duration, "h": self.h, "seed": self.seed,
                "reference_gaps": self.reference_gaps, "noise_amplitude": self.noise_amplitude,
                "noise_distribution": self.noise_distribution,
                "reference_noise_windows": [list(w) for w in self.reference_noise_windows],
                "feedback_noise_windows": [list(w) for w in self.feedback_noise_windows],
                "input_disturbance": [list(e) for e in self.input_disturbance],
                "output_disturbance": [list(e) for e in self.output_disturbance],
                "disturbance_window": self.disturbance_window,
                "boundary_guard": self.boundary_guard,
                "error_scale": self.amplitude if self.error_scale is None else self.error_scale,
                "robustness": self.robustness, "source": self.source,
                "hysteresis_scales": list(self.hysteresis_scales),
                "hysteresis_shifts": list(self.hysteresis_shifts),
                "b_scales": list(self.b_scales),
                # the model-dependent grids only when the file lists them
                **({} if self.delays is None else {"delays": list(self.delays)}),
                **({} if self.limit_scales is None else
                   {"limit_scales": list(self.limit_scales)})}


def _pairs(table, key, path, default, what):
    name = f"{path}.{key}"
    if key not in table:
        return default
    v = table[key]
    if not isinstance(v, list):
        raise ConfigError(f"{name} must be a list of [{what}] pairs, got {v!r}")
    out = []
    for i, pair in enumerate(v):
        if (not isinstance(pair, list) or len(pair) != 2
                or any(isinstance(x, bool) or not isinstance(x, (int, float))
                       or not math.isfinite(x) for x in pair)):
            raise ConfigError(f"{name}[{i}] must be a pair [{what}] of finite numbers, got "
                              f"{pair!r}")
        out.append((float(pair[0]), float(pair[1])))
    return tuple(out)


def _reference(kind, table, path, h):
    """(reference, params, file source, file events or None, file duration or None)."""
    keys = SCENARIO_KINDS[kind]
    vals = {}
    lists = ("times", "levels", "frequencies", "amplitudes", "phases_deg", "boundaries")
    strings = ("method", "interpolation", "file")
    for k in keys:
        if k not in table:
            continue
        if k in lists:
            vals[k] = get_number_list(table, k, path)
        elif k in strings:
            vals[k] = get_str(table, k, path)
        else:
            vals[k] = get_number(table, k, path)
    # at least ten samples per period: a faster reference is not resolved by the sampled loop
    # (and its derivatives, for feedforward, overflow long before it looks absurd)
    for key in ("frequency", "f0", "f1", "frequencies"):
        fs = vals.get(key)
        for f in (fs if isinstance(fs, (list, tuple)) else [fs]):
            if f is not None and f > 1.0 / (10.0 * h):
                raise ConfigError(f"{path}.{key} must be at most 1 / (10 h) = {0.1 / h:.4g} Hz "
                                  f"(ten samples per period), got {f!r}")
    if kind == "paper":
        amp = vals.get("amplitude", C.AMPLITUDE)
        if not 0 < amp <= 1:
            raise ConfigError(f"{path}.amplitude must be in (0, 1], got {amp!r}")
        freq = vals.get("frequency", C.FREQUENCY)
        if not freq > 0:
            raise ConfigError(f"{path}.frequency must be > 0, got {freq!r}")
        return PaperReference(amplitude=amp, frequency=freq), {"amplitude": amp,
                                                              "frequency": freq}, None, None, None
    need = {"sine": ("amplitude", "frequency"), "triangle": ("amplitude", "frequency"),
            "steps": ("times", "levels"), "multisine": ("frequencies", "amplitudes"),
            "chirp": ("amplitude", "f0", "f1", "sweep_time"), "file": ("file",)}[kind]
    for k in need:
        if k not in vals:
            raise ConfigError(f"missing key '{path}.{k}' (needed by kind = \"{kind}\")")
    cls = {"sine": SineReference, "triangle": TriangleReference, "steps": StepsReference,
           "multisine": MultisineReference, "chirp": ChirpReference}.get(kind)
    try:
        if cls is not None:
            return cls(**vals), dict(vals), None, None, None
        # kind == "file"
        from adrc_design.config import resolve_path

        f = resolve_path(table, "file", path)
        try:
            data = load_scenario_file(f)
        except ValueError as exc:
            raise ConfigError(f"{path}.file: {exc}") from None
        t = data.t - data.t[0]
        ref = SampledReference(t, data.r, interpolation=vals.get("interpolation", "linear"),
                               boundaries=vals.get("boundaries", (0.0,)),
                               tracking_end=vals.get("tracking_end"))
        span = float(t[-1] + data.dt)
        n = math.floor(span / h * (1 + 1e-12))
        events = {}
        for col in ("d_in", "d_out"):
            v = getattr(data, col)
            if v is not None:
                events[col] = (t, v)
        params = {**{k: v for k, v in vals.items() if k != "file"}, "file": str(f),
                  "rows": data.rows, "dt": data.dt}
        return ref, params, str(f), events, n * h
    except (ValueError, TypeError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"[{path}] kind = \"{kind}\": {exc}") from None


def _model_sweeps(table, path, plant):
    """``(delays, limit_scales)`` of the grid, checked against the plant's model."""
    model = getattr(plant, "simulation", None)
    delays = lscales = None
    if "delays" in table:
        v = table["delays"]
        if (not isinstance(v, list) or not v
                or any(isinstance(x, bool) or not isinstance(x, int) for x in v)):
            raise ConfigError(f"{path}.delays must be a list of integers (samples), got {v!r}")
        if any(not 0 <= x <= MAX_DELAY for x in v):
            raise ConfigError(f"{path}.delays must be in [0, {MAX_DELAY}] samples, got {v!r}")
        if not hasattr(model, "delay"):
            raise ConfigError(f"{path}.delays: the plant's time-domain model has no input "
                              "delay to vary (an LTI plant's [plant.simulation] has one)")
        delays = tuple(v)
    if "limit_scales" in table:
        lscales = get_number_list(table, "limit_scales", path)
        if any(x <= 0 for x in lscales):
            raise ConfigError(f"{path}.limit_scales must all be > 0, got {list(lscales)}")
        lo = getattr(model, "u_min", None)
        hi = getattr(model, "u_max", getattr(getattr(model, "actuator", None), "u_max", None))
        if hi is None or not (math.isfinite(hi) or (lo is not None and math.isfinite(lo))):
            raise ConfigError(f"{path}.limit_scales: the plant's time-domain model has no "
                              "amplifier limits to vary")
    return delays, lscales


def parse_scenario(table: Mapping, path: str, parsed: dict) -> ScenarioConfig:
    """``[scenario]``: validate (key paths in messages) and build a :class:`ScenarioConfig`."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path} must be a table")
    kind = get_str(table, "kind", path, "paper", choices=tuple(SCENARIO_KINDS))
    check_keys(table, (*_COMMON, *SCENARIO_KINDS[kind]), path)
    design = parsed["design"]
    # the design owns the sample time (a continuous one runs at the default h)
    h = float(design.h) if design.h is not None else DEFAULT_H
    ref, params, source, file_events, file_duration = _reference(kind, table, path, h)
    paper = kind == "paper"
    default_duration = C.DURATION if paper else file_duration
    if "duration" in table:
        duration = get_number(table, "duration", path, positive=True)
    elif default_duration is not None:
        duration = default_duration
    else:
        raise ConfigError(f"missing key '{path}.duration' (needed by kind = \"{kind}\")")
    n = duration / h
    if n > MAX_SCENARIO_STEPS:
        raise ConfigError(f"{path}.duration must be at most {MAX_SCENARIO_STEPS:g} samples "
                          f"h = {h:g} s, got {duration!r} ({n:.3g} samples)")
    if abs(n - round(n)) > 1e-6 * max(1.0, n) or round(n) < 2:
        raise ConfigError(f"{path}.duration must be a whole number (>= 2) of samples "
                          f"h = {h:g} s, got {duration!r}")
    far = max((float(b) for b in ref.boundaries), default=0.0)
    if not far / h < 1e15:
        raise ConfigError(f"[{path}]: the reference's shape changes at {far:.3g} s, beyond 1e15 "
                          f"samples h = {h:g} s (check its frequency and times)")
    noise = get_number(table, "noise_amplitude", path, C.NOISE_AMPLITUDE if paper else 0.0,
                       minimum=0.0)
    dist = get_str(table, "noise_distribution", path, C.NOISE_DISTRIBUTION,
                   choices=("uniform", "gaussian"))
    seed = get_number(table, "seed", path, 0, integer=True, minimum=0)
    d_in = _pairs(table, "input_disturbance", path, C.INPUT_DISTURBANCE if paper else (),
                  "time, level")
    d_out = _pairs(table, "output_disturbance", path, (), "time, level")
    for key, events in (("input_disturbance", d_in), ("output_disturbance", d_out)):
        late = [i for i, (t, _) in enumerate(events) if t >= duration]
        if key in table and late:  # the events the file writes act within the run
            i = late[0]
            raise ConfigError(f"{path}.{key}[{i}] at t = {events[i][0]:g} s lies beyond the "
                              f"run ({path}.duration = {duration:g} s): it would never act")
    if file_events:
        for col, key in (("d_in", "input_disturbance"), ("d_out", "output_disturbance")):
            if col in file_events:
                if key in table:
                    raise ConfigError(f"{path}.{key}: the scenario file has a {col} column "
                                      "already (give one of them)")
                ev = sampled_events(*file_events[col], h, duration)
                d_in, d_out = (ev, d_out) if col == "d_in" else (d_in, ev)
    rnw = _pairs(table, "reference_noise_windows", path,
                 C.REFERENCE_NOISE_WINDOWS if paper else (), "start, end")
    fnw = _pairs(table, "feedback_noise_windows", path,
                 C.FEEDBACK_NOISE_WINDOWS if paper else (), "start, end")
    dwin = get_number(table, "disturbance_window", path, C.DISTURBANCE_WINDOW, positive=True)
    guard = get_number(table, "boundary_guard", path, C.BOUNDARY_GUARD if paper else 0.0,
                       minimum=0.0)
    escale = get_number(table, "error_scale", path, None, positive=True)
    scale = float(ref.amplitude) if escale is None else escale
    if scale > 0 and noise > scale:
        # sensor noise beyond the signal it measures leaves nothing to track
        which = (f"{path}.error_scale" if escale is not None else f"{path}.amplitude"
                 if "amplitude" in table else "the reference's amplitude")
        if "noise_amplitude" in table:
            raise ConfigError(f"{path}.noise_amplitude must be at most {which} = {scale:g}, "
                              f"got {shown(noise, scale)}")
        raise ConfigError(f"{which} = {shown(scale, noise)} is below the default "
                          f"noise_amplitude {noise:g}: the noise must not exceed the signal "
                          f"(give {path}.noise_amplitude)")
    gaps = get_bool(table, "reference_gaps", path, C.REFERENCE_GAPS if paper else False)
    scales = get_number_list(table, "hysteresis_scales", path, REPORT_SWEEPS["hysteresis_scale"])
    if any(v <= 0 for v in scales):
        raise ConfigError(f"{path}.hysteresis_scales must all be > 0, got {list(scales)}")
    shifts = get_number_list(table, "hysteresis_shifts", path, REPORT_SWEEPS["hysteresis_shift"])
    bsc = get_number_list(table, "b_scales", path, REPORT_SWEEPS["b_scale"])
    if any(v <= 0 for v in bsc):
        raise ConfigError(f"{path}.b_scales must all be > 0, got {list(bsc)}")
    delays, lscales = _model_sweeps(table, path, parsed.get("plant"))
    cfg = ScenarioConfig(kind=kind, reference=ref, reference_params=params, duration=duration,
                         h=h, seed=seed, noise_amplitude=noise, noise_distribution=dist,
                         reference_noise_windows=rnw, feedback_noise_windows=fnw,
                         input_disturbance=d_in, output_disturbance=d_out,
                         disturbance_window=dwin, boundary_guard=guard, error_scale=escale,
                         reference_gaps=gaps, robustness=get_bool(table, "robustness", path,
                                                                  True),
                         hysteresis_scales=tuple(scales), hysteresis_shifts=tuple(shifts),
                         b_scales=tuple(bsc), source=source, delays=delays,
                         limit_scales=lscales)
    try:
        cfg.scenario()  # the generic checks (events, windows) with their messages
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"[{path}]: {exc}") from None
    return cfg
