"""The tuning problem of a case: its scenario simulated on its time-domain model.

Cost terms (each a mean square, smooth in the bandwidths, computed on the windows of
:meth:`sim.scenario.Scenario.windows`; lower is better):

``tracking``
    mean (r - y)² over the nominal tracking window, / amplitude² — what the user sees.
``compensation``
    mean (y_ideal - y)² over the nominal and disturbance windows, / amplitude², with
    ``y_ideal`` ONE fixed yardstick for the whole tune: the ideal closed loop of the
    reference design, ω_c,ref^n/(s + ω_c,ref)^n r (with feedforward: the ideal feedforward
    loop, the reference itself). A design is not allowed to improve this term by moving its
    own ideal loop: a faster or slower design is measured against the same target.
``noise``
    mean over the noise windows of the variance of u (control units²): the control
    activity caused by the 1e-6 reference and feedback noise.
``effort``
    mean u² over the whole run.

Reported besides (not weighted): ``u_peak``, the largest ``|u|`` of the controller output
over the run (worst ensemble member), and ``saturated_fraction``, the fraction of samples in
which the amplifier clips (worst member).

Constraints (frequency domain, :mod:`analysis`, on the case's analysis plant at the
design's sample time) with defaults a practitioner accepts: phase margin >= 30°, both
gain margins beyond ±6 dB, Ms <= 2, the peak of ``|C S|`` below the value that turns the
scenario's sensor noise into 5 % of the actuator range, and ω_o h <= 0.25 (the discrete
observer's poles exp(-ω_o h) >= 0.78; Miklosovic, Radke & Gao 2006 keep ω_o h well below 1);
and in the time domain, from the same simulations: ``u_peak <= 4`` control units (a
controller output four times the amplifier's unit range at the reference discontinuities)
and ``saturated_fraction <= 0.01``.

The cost is a ratio: every weighted term is divided by its value at the reference design,
so the reference costs ``sum(weights)`` and ``improvement_ratio = reference cost / tuned
cost`` is a ratio of normalized costs (2.2 / 0.55 = 4 means the weighted, normalized terms
shrank fourfold on average), not a ratio of any one error figure: :func:`compare_designs`
gives those, figure by figure.

With reference feedforward (``feedforward`` of :func:`tuning_problem`) the designed lag is
gone and the tune is for the error against ``r``: default weights
:data:`FEEDFORWARD_WEIGHTS` (tracking 1, compensation 0).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from analysis import loops, margins
from sim.closed_loop import PlantVariation, simulate_batch
from sim.controllers import DiscreteLADRC
from sim.metrics import compute_metrics_batch, ideal_closed_loop

from adrc_design.case import Case
from adrc_design.design import TD_BANDWIDTH_RATIO, LADRCDesign
from adrc_design.specdesign import is_frd, plant_margins

from ._problem import Box, Constraint, TuningProblem

__all__ = [
    "FEEDFORWARD_CHOICES",
    "ROBUST_ENSEMBLE",
    "HELD_OUT_ENSEMBLE",
    "RobustnessLimits",
    "TuningSpec",
    "ScenarioCost",
    "DEFAULT_WEIGHTS",
    "FEEDFORWARD_WEIGHTS",
    "TERM_NAMES",
    "TIME_DOMAIN_NAMES",
    "DesignFigures",
    "TuningComparison",
    "compare_designs",
    "nominal_ensemble",
    "robust_ensemble",
    "held_out_ensemble",
    "margin_constraints",
    "population_members",
    "tuning_problem",
    "HeldOutCheck",
    "held_out_check",
    "TunedPoint",
    "reported_point",
]

TERM_NAMES = ("tracking", "compensation", "noise", "effort")

#: time-domain values reported with the terms and constrained (worst ensemble member)
TIME_DOMAIN_NAMES = ("u_peak", "saturated_fraction")

#: Default weights: tracking and compensation error count fully, noise-induced control
#: activity a fifth (the noise constraint already bounds it), effort not at all (the
#: amplifier saturation bounds it physically).
DEFAULT_WEIGHTS = {"tracking": 1.0, "compensation": 1.0, "noise": 0.2, "effort": 0.0}

#: Default weights with reference feedforward: the error against r (the ideal loop is the
#: reference itself, so the compensation term would count the same error twice).
FEEDFORWARD_WEIGHTS = {"tracking": 1.0, "compensation": 0.0, "noise": 0.2, "effort": 0.0}


@dataclass(frozen=True)
class RobustnessLimits:
    """Constraint limits of the tuner (all overridable).

    Parameters
    ----------
    phase_margin_deg : float
        Minimum phase margin (degrees).
    gain_margin_db : float
        Minimum distance of both gain margins from 0 dB: the decrease margin must be
        <= -gain_margin_db and the increase margin >= +gain_margin_db.
    ms : float
        Maximum sensitivity peak.
    control_noise : float
        Allowed peak control noise (control units) caused by sensor noise of the scenario's
        amplitude: the ceiling of the ``|C S|`` peak is ``control_noise / noise_amplitude``.
    wo_h : float
        Ceiling of ω_o h for the discrete observer.
    u_max : float
        Ceiling of the peak ``|u|`` of the controller output over the scenario, control units
        (default 4), > 0.
    saturated_fraction : float
        Ceiling of the fraction of samples in which the amplifier saturates, in [0, 1]
        (default 0.01).
    """

    phase_margin_deg: float = 30.0
    gain_margin_db: float = 6.0
    ms: float = 2.0
    control_noise: float = 0.05
    wo_h: float = 0.25
    u_max: float = 4.0
    saturated_fraction: float = 0.01

    def __post_init__(self):
        for name in ("phase_margin_deg", "gain_margin_db", "ms", "control_noise", "wo_h",
                     "u_max", "saturated_fraction"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"RobustnessLimits.{name} must be a finite number, got {v!r}")
        if not 0.0 < self.phase_margin_deg < 90.0:
            raise ValueError(f"phase_margin_deg must be in (0, 90), got {self.phase_margin_deg!r}")
        if self.gain_margin_db <= 0:
            raise ValueError(f"gain_margin_db must be > 0, got {self.gain_margin_db!r}")
        if self.ms <= 1.0:
            raise ValueError(f"ms must be > 1, got {self.ms!r}")
        if self.control_noise <= 0 or self.wo_h <= 0:
            raise ValueError("control_noise and wo_h must be > 0")
        if self.u_max <= 0:
            raise ValueError(f"u_max must be > 0 (control units), got {self.u_max!r}")
        if not 0.0 <= self.saturated_fraction <= 1.0:
            raise ValueError(f"saturated_fraction must be in [0, 1], got {self.saturated_fraction!r}")

    def constraints(self, noise_amplitude: float) -> tuple[Constraint, ...]:
        """The constraint set for a scenario with this sensor-noise amplitude.

        Parameters
        ----------
        noise_amplitude : float
            Sensor-noise amplitude of the scenario in reference units (>= 0). With a
            positive amplitude the set includes ``noise_gain_peak <= control_noise /
            noise_amplitude``; with 0 that constraint is left out.

        Returns
        -------
        tuple of Constraint
            Phase margin, both gain margins, sensitivity peak, (noise gain peak), ``wo_h``,
            peak ``|u|`` (``u_peak``) and ``saturated_fraction``, in this order.
        """
        cons = [
            Constraint("phase_margin_deg", "min", self.phase_margin_deg),
            Constraint("gain_margin_decrease_db", "max", -self.gain_margin_db),
            Constraint("gain_margin_increase_db", "min", self.gain_margin_db),
            Constraint("ms", "max", self.ms),
            Constraint("wo_h", "max", self.wo_h),
            Constraint("u_peak", "max", self.u_max),
            Constraint("saturated_fraction", "max", self.saturated_fraction),
        ]
        if noise_amplitude > 0:
            cons.insert(4, Constraint("noise_gain_peak", "max", self.control_noise / noise_amplitude))
        return tuple(cons)


def margin_constraints(plant, *, order: int, h: float, p_on: str = "estimate",
                       controller_tuning: str = "continuous", frd_options: dict | None = None):
    """A constraints function ``(wo, wc, b0) -> values`` from :func:`analysis.margins`.

    Unstable closed loops return -inf phase margin (and NaN elsewhere), which violates
    every constraint. Values are cached per design.

    Parameters
    ----------
    plant : control.LTI
        The plant model the margins are computed on (continuous or with the design's ``h``).
    order : int
        LADRC order n >= 1 of every design tried.
    h : float
        Sample time in s (> 0) of every design tried.
    p_on : {"estimate", "measured"}, optional
        Where the P term acts (default ``"estimate"``).
    controller_tuning : {"continuous", "discrete"}, optional
        The controller gains of every design tried (default ``"continuous"``). Reference
        feedforward does not change the loop, hence none of these values.
    frd_options : dict, optional
        For a measured plant (``FrequencyResponseData``): ``unstable_plant_poles`` and
        ``plant_integrators`` of the Nyquist criterion (default 0 each).

    Returns
    -------
    callable
        ``values(wo, wc, b0) -> dict`` with the keys ``phase_margin_deg``,
        ``gain_margin_decrease_db``, ``gain_margin_increase_db``, ``ms``,
        ``noise_gain_peak`` and ``wo_h``; a missing margin is reported as unlimited
        (``+-inf``).
    """
    cache: dict[tuple, dict] = {}

    def values(wo: float, wc: float, b0: float) -> dict:
        key = (wo, wc, b0)
        if key in cache:
            return cache[key]
        d = LADRCDesign(order=order, b0=b0, wo=wo, wc=wc, h=h, p_on=p_on,
                        controller_tuning=controller_tuning)
        if is_frd(plant):
            with warnings.catch_warnings():
                # range cautions belong in the report's margins, not in every evaluation
                warnings.simplefilter("ignore")
                m = plant_margins(d, plant, **(frd_options or {}))
        else:
            # the values constrained only (no plant-gain interval, Mt, |P S|): half the cost
            m = margins(loops(d.controller_ss(), plant, frequency_scale=wc),
                        points_per_decade=100, extras=False)
        nan = math.nan
        if not m.closed_loop_stable:
            out = {"phase_margin_deg": -math.inf, "gain_margin_decrease_db": nan,
                   "gain_margin_increase_db": nan, "ms": nan, "noise_gain_peak": nan}
        else:
            out = {
                "phase_margin_deg": m.phase_margin_deg if m.phase_margin_deg is not None else math.inf,
                # no decrease margin: the gain may drop to zero (-inf dB)
                "gain_margin_decrease_db": (m.gain_margin_decrease_db
                                            if m.gain_margin_decrease_db is not None else -math.inf),
                "gain_margin_increase_db": (m.gain_margin_increase_db
                                            if m.gain_margin_increase_db is not None else math.inf),
                "ms": m.ms,
                "noise_gain_peak": m.noise_gain_peak,
            }
        out["wo_h"] = wo * h
        if len(cache) > 4096:
            cache.clear()
        cache[key] = out
        return out

    return values


#: the drift ensemble of the robust cost (ours): nominal, density x0.8 / x1.2, loop shift +-0.05,
#: b x0.7 / x1.3, density x1.2 with b x0.8 (field dicts of sim.closed_loop.PlantVariation)
ROBUST_ENSEMBLE = ({}, {"hysteresis_scale": 0.8}, {"hysteresis_scale": 1.2},
                   {"hysteresis_shift": 0.05}, {"hysteresis_shift": -0.05},
                   {"b_scale": 0.7}, {"b_scale": 1.3}, {"hysteresis_scale": 1.2, "b_scale": 0.8})
#: variations NOT in ROBUST_ENSEMBLE, for the held-out re-evaluation of a tuned design
HELD_OUT_ENSEMBLE = ({"hysteresis_scale": 0.9}, {"hysteresis_scale": 1.15, "hysteresis_shift": 0.03},
                     {"b_scale": 0.85}, {"b_scale": 1.2, "hysteresis_scale": 1.1},
                     {"hysteresis_shift": -0.02, "b_scale": 1.1}, {})


def nominal_ensemble(seed: int = 0):
    """The nominal plant with one noise seed.

    Parameters
    ----------
    seed : int
        Noise seed.

    Returns
    -------
    tuple
        ``(plants, seeds)``.
    """
    return (PlantVariation(),), (int(seed),)


def robust_ensemble(seed: int = 0):
    """Plant variations for the robust cost (:data:`ROBUST_ENSEMBLE`), each with a seed.

    Eight members: nominal; density x0.8 and x1.2; loop shifted by ±0.05; b x0.7 and x1.3;
    density x1.2 with b x0.8. Each with its own noise seed (``seed`` .. ``seed + 7``).

    Parameters
    ----------
    seed : int
        First noise seed.

    Returns
    -------
    tuple
        ``(plants, seeds)``.
    """
    plants = tuple(PlantVariation(**v) for v in ROBUST_ENSEMBLE)
    return plants, tuple(int(seed) + i for i in range(len(plants)))


def held_out_ensemble(seed: int = 1000):
    """Variations NOT used by :func:`robust_ensemble` (other drifts and seeds) for re-evaluation.

    Parameters
    ----------
    seed : int
        First noise seed.

    Returns
    -------
    tuple
        ``(plants, seeds)``.
    """
    plants = tuple(PlantVariation(**v) for v in HELD_OUT_ENSEMBLE)
    return plants, tuple(int(seed) + i for i in range(len(plants)))


#: reference feedforward choices of a tune (``"none"``: without)
FEEDFORWARD_CHOICES = ("none", "exact", "preview", "td")


@dataclass(frozen=True)
class TuningSpec:
    """What a case's tune optimizes, under which limits, and how the solver searches.

    Parameters
    ----------
    robust : bool
        Average the cost over :func:`robust_ensemble` instead of the nominal plant.
    aggregate : {"mean", "max"}
        Ensemble aggregation in robust mode.
    tune_b0 : bool
        Make b0 a decision variable too.
    seed : int
        Noise seed of the cost (robust ensembles use ``seed`` .. ``seed + 7``) and of the
        solver's spread starts.
    grid : int
        Grid-check size per axis (0: none).
    starts : int
        Spread starts of the multi-start solver.
    max_iter : int
        IPOPT iterations per start.
    pareto : tuple of float
        Noise weights of the Pareto sweep.
    feedforward : {"none", "exact", "preview", "td"}
        Reference feedforward of every design tried.
    td_bandwidth : float, optional
        Tracking-differentiator bandwidth in rad/s (``feedforward="td"``; default
        :data:`adrc_design.design.TD_BANDWIDTH_RATIO` ω_o of the reference design).
    lookahead : int, optional
        Preview samples (``feedforward="preview"``).
    weights : dict
        Term weights that differ from the defaults (:data:`DEFAULT_WEIGHTS`, or
        :data:`FEEDFORWARD_WEIGHTS` with feedforward).
    limits : dict
        :class:`RobustnessLimits` fields that differ from its defaults.
    box : dict
        ``wo``, ``wc``, ``b0`` ranges ``(low, high)`` that differ from the default box (a factor
        3 around the reference design, b0 within ±30 %).
    """

    robust: bool = False
    aggregate: str = "mean"
    tune_b0: bool = False
    seed: int = 0
    grid: int = 9
    starts: int = 3
    max_iter: int = 60
    pareto: tuple = (0.03, 0.1, 0.3, 1.0, 3.0, 10.0)
    feedforward: str = "none"
    td_bandwidth: float | None = None
    lookahead: int | None = None
    weights: dict = field(default_factory=dict)
    limits: dict = field(default_factory=dict)
    box: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.aggregate not in ("mean", "max"):
            raise ValueError(f"aggregate must be 'mean' or 'max', got {self.aggregate!r}")
        if self.feedforward not in FEEDFORWARD_CHOICES:
            raise ValueError(f"feedforward must be one of {list(FEEDFORWARD_CHOICES)}, got "
                             f"{self.feedforward!r}")
        unknown = set(self.weights) - set(TERM_NAMES)
        if unknown:
            raise ValueError(f"unknown weight(s) {sorted(unknown)} (known: {', '.join(TERM_NAMES)})")
        unknown = set(self.box) - {"wo", "wc", "b0"}
        if unknown:
            raise ValueError(f"unknown box range(s) {sorted(unknown)} (known: wo, wc, b0)")
        self.robustness_limits()  # validates the limits

    def robustness_limits(self) -> RobustnessLimits:
        """The constraint limits (:attr:`limits` over the defaults).

        Returns
        -------
        RobustnessLimits
        """
        return RobustnessLimits(**self.limits)

    def weights_for(self, feedforward: str) -> dict:
        """The full weights with ``feedforward`` (``"none"`` or a source).

        Parameters
        ----------
        feedforward : str
            One of :data:`FEEDFORWARD_CHOICES`.

        Returns
        -------
        dict
        """
        base = DEFAULT_WEIGHTS if feedforward == "none" else FEEDFORWARD_WEIGHTS
        return {**base, **self.weights}

    def box_for(self, design: LADRCDesign) -> Box:
        """The search box around a reference design (:attr:`box` over the default).

        Parameters
        ----------
        design : LADRCDesign
            The reference design.

        Returns
        -------
        Box
        """
        f = 3.0
        b0 = self.box.get("b0", (design.b0 * 0.7, design.b0 * 1.3)) if self.tune_b0 else None
        return Box(wo=self.box.get("wo", (design.wo / f, design.wo * f)),
                   wc=self.box.get("wc", (design.wc / f, design.wc * f)), b0=b0)

    def to_dict(self) -> dict:
        """JSON-safe form (the ``[tune]`` keys)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ScenarioCost:
    """Cost terms of LADRC designs on a case's scenario, simulated as one batch (a TermsFunction).

    Parameters
    ----------
    case : adrc_design.case.Case
        The scenario, the time-domain model and the reference design (its order, P-term
        variant, controller tuning and sample time are those of every design tried; its ``wc``
        is the ONE ideal loop the compensation term is measured against, for every design).
    plants, seeds : sequence
        The ensemble every design is simulated on (same length, or length 1 each).
    aggregate : {"mean", "max"}
        How the ensemble's terms are combined (average or worst case); ``u_peak`` and
        ``saturated_fraction`` always take the worst member.
    models : tuple, optional
        One time-domain model per ensemble member (a sampled population: every stage's own
        resonance and harmonic); empty (default): every member runs on ``case.model``.
    population : PopulationSpec, optional
        The population whose first ``population.n`` stages the ensemble is (a population
        tune): :func:`held_out_check` then re-evaluates on the stages that follow them.
    chunk : int
        Trajectories per simulated batch (bounds memory: 5 signals x the run's samples each).
    u_bound : float
        A trajectory whose controller output exceeds this (control units) counts as diverged
        and gets an infinite cost (:class:`sim.closed_loop.SimulationDivergedError`).
    feedforward : {None, "exact", "preview", "td"}
        Reference feedforward of every design (None: without).
    td_bandwidth : float, optional
        Bandwidth of the tracking differentiator (``feedforward="td"``), rad/s.
    lookahead : int, optional
        Preview samples (``feedforward="preview"``).
    """

    case: Case
    plants: tuple = ()
    seeds: tuple = (0,)
    aggregate: str = "mean"
    models: tuple = ()
    population: object = None
    chunk: int = 64
    u_bound: float = 1e9
    feedforward: str | None = None
    td_bandwidth: float | None = None
    lookahead: int | None = None
    _masks: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _ideal: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _time_domain: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.case, Case):
            raise TypeError(f"case must be an adrc_design.case.Case, got {type(self.case).__name__}")
        self.case.require_model()
        if self.aggregate not in ("mean", "max"):
            raise ValueError(f"aggregate must be 'mean' or 'max', got {self.aggregate!r}")
        if self.feedforward == "none":
            object.__setattr__(self, "feedforward", None)
        if self.feedforward not in (None, "exact", "preview", "td"):
            raise ValueError(f"feedforward must be None, 'none', 'exact', 'preview' or 'td', "
                             f"got {self.feedforward!r}")
        if self.feedforward == "td" and self.td_bandwidth is None:
            raise ValueError("feedforward='td' needs td_bandwidth (rad/s, > 0)")
        if not self.plants:
            object.__setattr__(self, "plants", (PlantVariation(),))
        object.__setattr__(self, "plants", tuple(self.plants))
        object.__setattr__(self, "models", tuple(self.models))
        if self.models and len(self.models) != max(len(self.plants), len(self.seeds)):
            raise ValueError("models must have one entry per ensemble member "
                             f"({max(len(self.plants), len(self.seeds))}), got "
                             f"{len(self.models)}")
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))
        n = max(len(self.plants), len(self.seeds))
        if {len(self.plants), len(self.seeds)} - {1, n}:
            raise ValueError("plants and seeds must have the same length (or length 1)")
        masks = self.scenario.window_masks()
        t = self.scenario.time()
        self._masks.update(
            track=masks["nominal"], comp=masks["nominal"] | masks["disturbance"],
            # one mask per noise window: the variance is taken within each window
            noise=[(t >= a) & (t < b) for a, b in self.scenario.windows()["noise"]])

    @property
    def scenario(self):
        """The scenario every design is simulated on (the case's)."""
        return self.case.scenario

    @property
    def model(self):
        """The nominal time-domain model (the case's)."""
        return self.case.model

    @property
    def order(self) -> int:
        """LADRC order of every design (the reference design's; also the ideal loop's)."""
        return int(self.case.design.order)

    @property
    def p_on(self) -> str:
        """Where the P term acts in every design (the reference design's)."""
        return self.case.design.p_on

    @property
    def controller_tuning(self) -> str:
        """Controller gains of every design (the reference design's)."""
        return self.case.design.controller_tuning

    @property
    def ideal_wc(self) -> float:
        """Bandwidth of the ONE ideal loop the compensation term is measured against: the
        reference design's ω_c, for every design."""
        return float(self.case.design.wc)

    @property
    def ensemble_size(self) -> int:
        """Trajectories simulated per design."""
        return max(len(self.plants), len(self.seeds))

    @property
    def ideal_hold(self) -> str:
        """How the yardstick sees the reference samples: the hold a sampled loop of this tuning
        reproduces (``"foh"`` continuous gains, ``"zoh"`` exact discrete gains)."""
        return "zoh" if self.controller_tuning == "discrete" else "foh"

    def yardstick(self) -> np.ndarray:
        """The fixed ideal response the compensation term is measured against (cached).

        Returns
        -------
        numpy.ndarray
            Shape ``(scenario.n_steps,)``: the ideal loop of bandwidth :attr:`ideal_wc`
            (with this cost's feedforward) driven by the scenario's reference samples.
        """
        if "y" not in self._ideal:
            sc = self.scenario
            smooth = (sc.reference_continuous(sc.time()) if self.feedforward in ("exact", "preview")
                      else None)
            self._ideal["y"] = ideal_closed_loop(
                sc.reference_samples(), self.ideal_wc, sc.h, self.order, self.ideal_hold,
                feedforward=self.feedforward, smooth=smooth, td_bandwidth=self.td_bandwidth)
        return self._ideal["y"]

    def design(self, wo: float, wc: float, b0: float) -> LADRCDesign:
        """The design this cost simulates for ``(wo, wc, b0)``: the reference design with
        these bandwidths and gain estimate (same order, P term, tuning and ``h``).

        Parameters
        ----------
        wo, wc : float
            Bandwidths in rad/s.
        b0 : float
            Gain estimate.

        Returns
        -------
        LADRCDesign
        """
        return self.case.design.replace(b0=float(b0), wo=float(wo), wc=float(wc))

    def controller(self, design: LADRCDesign) -> DiscreteLADRC:
        """The simulated controller of a design (with this cost's feedforward).

        Parameters
        ----------
        design : LADRCDesign
            A discrete design at the case's ``h``.

        Returns
        -------
        sim.controllers.DiscreteLADRC
        """
        return DiscreteLADRC.from_design(design, self.feedforward, lookahead=self.lookahead,
                                         td_bandwidth=self.td_bandwidth)

    def _members(self):
        n = self.ensemble_size
        plants = self.plants * n if len(self.plants) == 1 else self.plants
        seeds = self.seeds * n if len(self.seeds) == 1 else self.seeds
        return plants, seeds

    def _simulate(self, ctrls, plants, seeds, models=None):
        """Simulate rows; a diverged row gets NaN outputs instead of aborting the batch.

        ``models`` gives each row's time-domain model (a sampled population; default the
        case's for every row).
        """
        res = simulate_batch(ctrls, scenario=self.scenario,
                             model=self.model if models is None else list(models),
                             plants=plants, seeds=seeds, chunk=self.chunk, u_bound=self.u_bound,
                             on_divergence="record")
        out = tuple(np.array(a, dtype=float) for a in (res.y, res.u, res.u_applied))
        for a in out:
            a[res.diverged] = np.nan  # the whole row: a diverged design costs infinity
        return out

    def time_domain_values(self, wo: float, wc: float, b0: float) -> dict[str, float]:
        """``u_peak`` and ``saturated_fraction`` of one design (worst ensemble member).

        Taken from the simulation the cost already ran for this design when there was one
        (the tuner evaluates the cost before the constraints), else simulated now.

        Parameters
        ----------
        wo, wc : float
            Bandwidths in rad/s.
        b0 : float
            Gain estimate.

        Returns
        -------
        dict
            ``{"u_peak": ..., "saturated_fraction": ...}``; infinite for a diverged design.
        """
        key = _design_key(wo, wc, b0)
        if key not in self._time_domain:
            self(np.array([float(wo)]), np.array([float(wc)]), np.array([float(b0)]))
        return dict(self._time_domain[key])

    def __call__(self, wo, wc, b0) -> dict[str, np.ndarray]:
        wo, wc, b0 = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (wo, wc, b0))
        m = wo.size
        sc = self.scenario
        plants, seeds = self._members()
        E = len(plants)
        if "r" not in self._ideal:  # the same for every design (computing it costs a few ms)
            self._ideal["r"] = sc.reference_samples()
        r = self._ideal["r"]
        amp2 = sc.amplitude ** 2
        y_ideal = self.yardstick()
        terms = {name: np.empty((m, E)) for name in TERM_NAMES + TIME_DOMAIN_NAMES}
        # rows = designs x ensemble, simulated in chunks so memory stays bounded
        rows = [(i, j) for i in range(m) for j in range(E)]
        ctrl_of = {i: self.controller(self.design(wo[i], wc[i], b0[i])) for i in range(m)}
        step = max(1, int(self.chunk))
        for start in range(0, len(rows), step):
            part = rows[start:start + step]
            y, u, ua = self._simulate([ctrl_of[i] for i, _ in part], [plants[j] for _, j in part],
                                      [seeds[j] for _, j in part],
                                      [self.models[j] for _, j in part] if self.models
                                      else None)
            for (i, j), yi, ui, uai in zip(part, y, u, ua):
                e_r = r - yi
                e_i = y_ideal - yi
                terms["tracking"][i, j] = np.mean(e_r[self._masks["track"]] ** 2) / amp2
                terms["compensation"][i, j] = np.mean(e_i[self._masks["comp"]] ** 2) / amp2
                terms["noise"][i, j] = (np.mean([np.var(ui[mk]) for mk in self._masks["noise"]])
                                        if self._masks["noise"] else 0.0)
                terms["effort"][i, j] = np.mean(ui ** 2)
                ok = np.all(np.isfinite(ui))
                terms["u_peak"][i, j] = float(np.max(np.abs(ui))) if ok else math.inf
                terms["saturated_fraction"][i, j] = float(np.mean(ui != uai)) if ok else math.inf
        agg = np.mean if self.aggregate == "mean" else np.max
        # a NaN member (diverged) makes the design's term NaN -> infinite cost
        out = {k: agg(terms[k], axis=1) for k in TERM_NAMES}
        for k in TIME_DOMAIN_NAMES:
            out[k] = np.max(terms[k], axis=1)
        for i in range(m):
            if len(self._time_domain) > 4096:
                self._time_domain.clear()
            self._time_domain[_design_key(wo[i], wc[i], b0[i])] = {
                k: float(out[k][i]) for k in TIME_DOMAIN_NAMES}
        return out


def _design_key(wo, wc, b0) -> tuple:
    """Cache key of a design: 13 significant digits, so that the same design reached through
    a vectorized and a scalar ``exp`` (which may differ in the last bit) is found again."""
    return tuple(float(f"{float(v):.13g}") for v in (wo, wc, b0))


def population_members(case: Case, population, start: int, stop: int) -> tuple:
    """Stages ``start .. stop-1`` of a population as an ensemble of the cost.

    Parameters
    ----------
    case : adrc_design.case.Case
        The case (its time-domain model is the nominal every stage varies).
    population : PopulationSpec
        The population (stage ``i`` depends on its seed and ``i`` only, not on its ``n``).
    start, stop : int
        The stages, ``0 <= start < stop``.

    Returns
    -------
    tuple
        ``(plants, seeds, models)``: each stage's drift, noise seed and model, as
        :func:`adrc_design.studies.population.spec.sample_stage` draws them.
    """
    from ..population.spec import sample_stage

    nominal = case.require_model()
    spec = population if population.n >= stop else population.replace(n=stop)
    stages = [sample_stage(spec, i) for i in range(start, stop)]
    return (tuple(st.plant_variation() for st in stages), tuple(st.noise_seed for st in stages),
            tuple(st.model(nominal) for st in stages))


def tuning_problem(case: Case, *, robust: bool | None = None, feedforward: str | None = None,
                   population=None, plants: Sequence | None = None,
                   seeds: Sequence[int] | None = None) -> TuningProblem:
    """The tuning problem of a case: its scenario simulated on its model, its tuning spec.

    Parameters
    ----------
    case : adrc_design.case.Case
        The case. Its design is the reference design: normalization point of the cost (it
        costs ``sum(weights)``), the fixed yardstick of the compensation term (its ideal loop),
        centre of the default box, and source of the order, P-term variant, controller tuning
        and (unless tuned) b0. Its plant carries the frequency-domain constraints
        (``case.plant_options`` the Nyquist counts of a measured one), its ``tuning``
        (:class:`TuningSpec`; None: the defaults) the weights, limits, box and ensemble.
    robust : bool, optional
        Overrides ``case.tuning.robust``: average the cost over :func:`robust_ensemble`
        (hysteresis drift, b mismatch, seeds) instead of the nominal plant.
    feedforward : {"none", "exact", "preview", "td"}, optional
        Overrides ``case.tuning.feedforward`` (the loop, hence the margins, is unchanged).
    population : PopulationSpec, optional
        Tune over the stages of a sampled population (every stage's drift, model and noise
        seed, as :func:`adrc_design.studies.population.spec.sample_stage` draws them; overrides
        ``robust``, ``plants`` and ``seeds``).
    plants, seeds : sequence, optional
        An explicit ensemble (overrides ``robust``; ``seeds`` default: the spec's seed).

    Returns
    -------
    TuningProblem

    Raises
    ------
    TypeError
        ``case`` is not a :class:`~adrc_design.case.Case`.
    ValueError
        The case has no analysis plant or no time-domain model, or a bad option.
    """
    if not isinstance(case, Case):
        raise TypeError(f"case must be an adrc_design.case.Case, got {type(case).__name__}")
    if case.plant is None:
        raise ValueError(f"the case {case.name!r} has no analysis plant for the tuner's "
                         "frequency-domain constraints")
    spec = TuningSpec() if case.tuning is None else case.tuning
    ref = case.design
    order, p_on = ref.order, ref.p_on
    ff_name = spec.feedforward if feedforward is None else feedforward
    if ff_name not in FEEDFORWARD_CHOICES:
        raise ValueError(f"feedforward must be one of {list(FEEDFORWARD_CHOICES)}, got {ff_name!r}")
    ff = None if ff_name == "none" else ff_name
    td_bandwidth = spec.td_bandwidth if ff == "td" else None
    if ff == "td" and td_bandwidth is None:
        td_bandwidth = TD_BANDWIDTH_RATIO * ref.wo
    lookahead = spec.lookahead if ff == "preview" else None
    models = ()
    if population is not None:
        plants, seeds, models = population_members(case, population, 0, population.n)
    elif plants is None:
        use_robust = spec.robust if robust is None else robust
        plants, seeds = robust_ensemble(spec.seed) if use_robust else nominal_ensemble(spec.seed)
    elif seeds is None:
        seeds = (spec.seed,)
    cost = ScenarioCost(case=case, plants=tuple(plants), seeds=tuple(seeds),
                        aggregate=spec.aggregate, models=models, population=population,
                        feedforward=ff, td_bandwidth=td_bandwidth, lookahead=lookahead)
    limits = spec.robustness_limits()
    scenario = case.scenario
    freq = margin_constraints(case.plant, order=order, h=case.h, p_on=p_on,
                              controller_tuning=ref.controller_tuning,
                              frd_options=dict(case.plant_options) or None)

    def values(wo: float, wc: float, b0: float) -> dict:
        # frequency domain from the margins, time domain from the cost's own simulations
        return {**freq(wo, wc, b0), **cost.time_domain_values(wo, wc, b0)}

    aggregate = spec.aggregate
    mode = f"robust ({cost.ensemble_size} variations, {aggregate})" if cost.ensemble_size > 1 else "nominal"
    if population is not None:
        mode = f"population ({population.n} sampled stages, seed {population.seed}, {aggregate})"
    extra = "" if ff is None else f", feedforward {ff}"
    if ref.controller_tuning == "discrete":
        extra += ", exact discrete controller gains"
    return TuningProblem(
        terms=cost,
        weights=spec.weights_for(ff_name),
        box=spec.box_for(ref),
        reference=(ref.wo, ref.wc, ref.b0),
        constraints=limits.constraints(scenario.noise_amplitude),
        constraints_fn=values,
        description=(f"{_scenario_name(scenario)}, {mode} cost, order {order}, h = {scenario.h:g} s{extra}; "
                     f"compensation against the fixed ideal loop of wc = {ref.wc:.6g} rad/s"),
    )


@dataclass(frozen=True)
class HeldOutCheck:
    """The tuned and the reference design re-evaluated on variations not used in the cost.

    Attributes
    ----------
    plants, seeds : tuple
        The held-out ensemble.
    terms, reference_terms : dict
        Mean cost terms of the tuned and of the reference design over the ensemble.
    cost, reference_cost : float
        Weighted cost with the problem's weights, each term normalized by the reference's
        held-out value (so ``reference_cost == sum(weights)``).
    improvement_ratio : float
        ``reference_cost / cost`` on the held-out ensemble.
    """

    plants: tuple
    seeds: tuple
    terms: dict
    reference_terms: dict
    cost: float
    reference_cost: float
    improvement_ratio: float

    def to_dict(self) -> dict:
        """JSON-friendly summary."""
        return {
            "variations": [
                {"hysteresis_scale": p.hysteresis_scale, "hysteresis_shift": p.hysteresis_shift,
                 "b_scale": p.b_scale, "seed": s} for p, s in zip(self.plants, self.seeds)],
            "terms": dict(self.terms), "heuristic_terms": dict(self.reference_terms),
            "cost": self.cost, "heuristic_cost": self.reference_cost,
            "improvement_ratio": self.improvement_ratio,
        }


def held_out_check(problem: TuningProblem, result, *, plants: Sequence | None = None,
                   seeds: Sequence[int] | None = None,
                   models: Sequence | None = None) -> HeldOutCheck:
    """Re-evaluate a tuning result on held-out plant variations and noise seeds.

    Parameters
    ----------
    problem : TuningProblem
        A problem built by :func:`tuning_problem` (its cost is a :class:`ScenarioCost`).
    result : TuningResult or TunedPoint
        A successful tuning of ``problem``, or the point :func:`reported_point` chose.
    plants, seeds : sequence, optional
        The held-out ensemble. Default: :func:`held_out_ensemble` on the case's model; for a
        population tune (``problem.terms.population``) the next ``len(HELD_OUT_ENSEMBLE)``
        stages of the population, each on its own model (stages the cost did not see).
    models : sequence, optional
        One model per held-out member (default: the case's model for every member).

    Returns
    -------
    HeldOutCheck
    """
    if not isinstance(problem.terms, ScenarioCost):
        raise TypeError("held_out_check needs a problem whose terms are a ScenarioCost")
    if not isinstance(result, TunedPoint) and not result.success:
        raise ValueError("held_out_check needs a successful tuning result or a TunedPoint "
                         f"(solver status {result.solver_status!r})")
    terms = problem.terms
    if plants is None:
        if terms.population is not None:
            n = terms.population.n
            plants, seeds, models = population_members(terms.case, terms.population, n,
                                                       n + len(HELD_OUT_ENSEMBLE))
        else:
            plants, seeds = held_out_ensemble()
    seeds = tuple(seeds) if seeds is not None else (0,)
    used = set(zip(terms.plants, terms.seeds))
    overlap = [(p, s) for p, s in zip(plants, seeds) if (p, s) in used]
    if overlap:
        raise ValueError(f"held-out ensemble repeats {len(overlap)} (plant, seed) pair(s) of the cost")
    # the same cost (yardstick, tuning, feedforward), on the held-out ensemble and its models
    cost = dataclasses.replace(terms, plants=tuple(plants), seeds=seeds,
                               models=() if models is None else tuple(models), population=None)
    wo0, wc0, b00 = problem.reference
    both = cost(np.array([wo0, result.wo]), np.array([wc0, result.wc]), np.array([b00, result.b0]))
    ref = {k: float(v[0]) for k, v in both.items()}
    tuned = {k: float(v[1]) for k, v in both.items()}
    j = sum(w * tuned[k] / ref[k] for k, w in problem.weights.items() if w > 0)
    j_ref = float(sum(problem.weights.values()))
    return HeldOutCheck(tuple(plants), seeds, tuned, ref, float(j), j_ref, j_ref / j)


@dataclass(frozen=True)
class TunedPoint:
    """The design a tuning run reports: the converged optimum, or the best feasible point found.

    Attributes
    ----------
    wo, wc, b0 : float
        The design (rad/s, rad/s, plant units).
    cost : float
        Its normalized cost (the reference costs ``sum(weights)``).
    improvement_ratio : float
        ``reference cost / cost``.
    converged : bool
        IPOPT converged there (``False``: the best feasible point of a run stopped early,
        e.g. by ``max_iter``, that beats the reference: usable, not certified optimal).
    status : str
        IPOPT's return status of the start that found it.
    """

    wo: float
    wc: float
    b0: float
    cost: float
    improvement_ratio: float
    converged: bool
    status: str

    def to_dict(self) -> dict:
        """JSON-ready."""
        return dataclasses.asdict(self)


def reported_point(problem: TuningProblem, result) -> TunedPoint | None:
    """What a tuning run can honestly hand out.

    The converged optimum when ``result.success``; otherwise the best start that ended
    feasible with a finite cost below the reference's (flagged ``converged=False``); ``None``
    when there is no such point.

    Parameters
    ----------
    problem : TuningProblem
        The tuned problem.
    result : TuningResult
        The outcome of :func:`adrc_design.studies.tuning.tune`.

    Returns
    -------
    TunedPoint or None
    """
    ref_cost = problem.reference_cost
    if result.success:
        return TunedPoint(result.wo, result.wc, result.b0, result.cost, result.improvement_ratio,
                          True, result.solver_status)
    cands = [st for st in result.starts
             if st.feasible and math.isfinite(st.cost) and st.cost < ref_cost]
    if not cands:
        return None
    best = min(cands, key=lambda st: st.cost)
    wo, wc, b0 = (float(v[0]) for v in problem.designs(best.theta))
    return TunedPoint(wo, wc, b0, float(best.cost), ref_cost / float(best.cost), False, best.status)


FIGURES = ("nominal", "disturbance", "max", "noise")


@dataclass(frozen=True)
class DesignFigures:
    """The error figures and the robustness numbers of one design on the tune's scenario.

    Attributes
    ----------
    wo, wc, b0 : float
        The design.
    errors_vs_reference : dict
        ``nominal, disturbance, max, noise`` of ``r - y`` in % of the amplitude.
    errors_vs_ideal : dict
        The same figures of ``y_ideal - y`` against the tune's fixed yardstick.
    u_max : float
        Peak ``|u|`` of the controller output (control units).
    saturated_fraction : float
        Fraction of samples in which the amplifier saturates.
    ms : float or None
        Sensitivity peak on the constraints' plant (None: the loop is unstable there).
    phase_margin_deg : float or None
        Headline phase margin (degrees).
    b_ratio_stable : tuple or None
        The interval of ``b / b0`` around 1 for which the loop stays stable.
    """

    wo: float
    wc: float
    b0: float
    errors_vs_reference: dict
    errors_vs_ideal: dict
    u_max: float
    saturated_fraction: float
    ms: float | None
    phase_margin_deg: float | None
    b_ratio_stable: tuple | None

    def to_dict(self) -> dict:
        """JSON-ready (the CLI's keys ``errors_vs_reference_pct``, ``errors_vs_ideal_pct``)."""
        return {"wo": self.wo, "wc": self.wc, "b0": self.b0,
                "errors_vs_reference_pct": dict(self.errors_vs_reference),
                "errors_vs_ideal_pct": dict(self.errors_vs_ideal), "u_max": self.u_max,
                "saturated_fraction": self.saturated_fraction, "ms": self.ms,
                "phase_margin_deg": self.phase_margin_deg,
                "b_ratio_stable": None if self.b_ratio_stable is None else list(self.b_ratio_stable)}


@dataclass(frozen=True)
class TuningComparison:
    """Heuristic against tuned, figure by figure, on the tune's nominal scenario.

    Attributes
    ----------
    yardstick_wc : float
        Bandwidth of the fixed ideal loop the ``errors_vs_ideal`` figures are measured
        against (the reference design's, for both designs).
    yardstick : str
        One line describing it.
    heuristic, tuned : DesignFigures
        The two designs.
    figure_factors : dict
        ``heuristic / tuned`` of every figure (``errors_vs_reference_pct``,
        ``errors_vs_ideal_pct``: > 1 means the tuned design is better) and of ``u_max``.
    traces : dict
        ``t``, ``y_ideal`` and per design ``y`` and ``u`` (for figures; not compared).
    """

    yardstick_wc: float
    yardstick: str
    heuristic: DesignFigures
    tuned: DesignFigures
    figure_factors: dict
    traces: dict = field(default_factory=dict, repr=False, compare=False)

    def to_dict(self) -> dict:
        """JSON-ready (without the traces)."""
        return {"yardstick_wc": self.yardstick_wc, "yardstick": self.yardstick,
                "heuristic": self.heuristic.to_dict(), "tuned": self.tuned.to_dict(),
                "figure_factors": self.figure_factors}


def _ratio(a: float, b: float) -> float:
    return a / b if (math.isfinite(a) and math.isfinite(b) and b > 0) else math.nan


def compare_designs(problem: TuningProblem, point) -> TuningComparison:
    """The error figures of the reference (heuristic) design and of a tuned point.

    Both are simulated on the problem's scenario with the nominal plant and the cost's first
    noise seed, with the cost's feedforward and controller tuning; the ``errors_vs_ideal``
    figures of BOTH are measured against the same fixed yardstick (the reference design's
    ideal loop, :meth:`ScenarioCost.yardstick`), the ``errors_vs_reference`` against ``r``.
    The margins come from :func:`analysis.margins` on the case's analysis plant.

    Parameters
    ----------
    problem : TuningProblem
        A problem built by :func:`tuning_problem`.
    point : TunedPoint or TuningResult
        The tuned design (``wo``, ``wc``, ``b0`` attributes).

    Returns
    -------
    TuningComparison

    Raises
    ------
    TypeError
        The problem's cost is not a :class:`ScenarioCost`.
    sim.closed_loop.SimulationDivergedError
        One of the two designs diverges on the nominal plant.
    """
    cost = problem.terms
    if not isinstance(cost, ScenarioCost):
        raise TypeError("compare_designs needs a problem whose terms are a ScenarioCost")
    plant, options = cost.case.plant, cost.case.plant_options
    sc = cost.scenario
    designs = [cost.design(*problem.reference), cost.design(point.wo, point.wc, point.b0)]
    batch = simulate_batch([cost.controller(d) for d in designs], scenario=sc, model=cost.model,
                           plants=[PlantVariation()], seeds=[cost.seeds[0]], u_bound=cost.u_bound)
    yard = cost.yardstick()
    batch = dataclasses.replace(batch, y_ideal=np.vstack([yard, yard]),
                                ideal_wc=np.full(2, cost.ideal_wc))
    mets = compute_metrics_batch(batch, sc)
    figs = []
    for d, m in zip(designs, mets):
        if is_frd(plant):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the report's margins carry the cautions
                mg = plant_margins(d, plant, **options)
        else:
            mg = margins(loops(d.controller_ss(), plant, frequency_scale=d.wc),
                         points_per_decade=100)
        stable = bool(mg.closed_loop_stable)
        figs.append(DesignFigures(
            wo=d.wo, wc=d.wc, b0=d.b0, errors_vs_reference=m.errors_vs_reference.to_dict(),
            errors_vs_ideal=m.errors_vs_ideal.to_dict(), u_max=m.u_max,
            saturated_fraction=m.saturated_fraction, ms=mg.ms if stable else None,
            phase_margin_deg=mg.phase_margin_deg if stable else None,
            b_ratio_stable=tuple(mg.b_ratio_stable) if stable and mg.b_ratio_stable else None))
    h, t = figs
    factors = {
        "errors_vs_reference_pct": {k: _ratio(h.errors_vs_reference[k], t.errors_vs_reference[k])
                                    for k in FIGURES},
        "errors_vs_ideal_pct": {k: _ratio(h.errors_vs_ideal[k], t.errors_vs_ideal[k])
                                for k in FIGURES},
        "u_max": _ratio(h.u_max, t.u_max),
    }
    what = ("the ideal feedforward loop (the reference itself)" if cost.feedforward in ("exact", "preview")
            else f"wc^{cost.order} / (s + wc)^{cost.order}" + (" with the tracking differentiator"
                                                            if cost.feedforward == "td" else ""))
    yardstick = (f"ideal loop of the reference design, wc = {cost.ideal_wc:.6g} rad/s ({what}, "
                 f"{cost.ideal_hold.upper()} of the samples), the same for every design of the tune")
    traces = {"t": batch.t, "y_ideal": yard, "y": batch.y, "u": batch.u}
    return TuningComparison(cost.ideal_wc, yardstick, h, t, factors, traces)


def _scenario_name(scenario) -> str:
    """How a problem's description names its scenario: after its reference's kind."""
    ref = getattr(scenario, "reference", None)
    return f"{type(ref).__name__.removesuffix('Reference').lower() or 'custom'} scenario"

