"""The built-in tuning problem: the paper scenario simulated on the Preisach actuator.

Cost terms (each a mean square, smooth in the bandwidths, computed on the windows of
:meth:`sim.scenario.Scenario.windows`; lower is better):

``tracking``
    mean (r - y)² over the nominal tracking window, / amplitude² — what the user sees.
``compensation``
    mean (y_ideal - y)² over the nominal and disturbance windows, / amplitude², with
    ``y_ideal`` the ideal closed loop ω_c^n/(s + ω_c)^n r — how well hysteresis, resonance
    and disturbances are rejected (the paper's error figures are peaks of this signal).
``noise``
    mean over the noise windows of the variance of u (control units²): the control
    activity caused by the 1e-6 reference and feedback noise.
``effort``
    mean u² over the whole run.

Constraints (frequency domain, :mod:`analysis`, on the actuator's small-signal model at
the design's sample time) with defaults a practitioner accepts: phase margin >= 30°, both
gain margins beyond ±6 dB, Ms <= 2, the peak of ``|C S|`` below the value that turns the
scenario's sensor noise into 5 % of the actuator range, and ω_o h <= 0.25 (the discrete
observer's poles exp(-ω_o h) >= 0.78; Miklosovic, Radke & Gao 2006 keep ω_o h well below 1).
The paper heuristic (ω_o = 4e7/3, ω_c = ω_o/3) satisfies them all, with Ms close to 2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from analysis import loops, margins
from sim.actuator import linearize_ss
from sim.closed_loop import PlantVariation, SimulationDivergedError, simulate_batch
from sim.controllers import DiscreteLADRC
from sim.metrics import ideal_closed_loop

from adrc_design.design import LADRCDesign
from adrc_design.tuning import Box, Constraint, TuningProblem

from . import constants as C
from .design import paper_design
from .plant import paper_actuator, paper_hysteresis
from .scenario import paper_scenario

__all__ = [
    "RobustnessLimits",
    "ScenarioCost",
    "DEFAULT_WEIGHTS",
    "TERM_NAMES",
    "nominal_ensemble",
    "robust_ensemble",
    "held_out_ensemble",
    "margin_constraints",
    "paper_problem",
    "HeldOutCheck",
    "held_out_check",
]

TERM_NAMES = ("tracking", "compensation", "noise", "effort")

#: Default weights: tracking and compensation error count fully, noise-induced control
#: activity a fifth (the noise constraint already bounds it), effort not at all (the
#: amplifier saturation bounds it physically).
DEFAULT_WEIGHTS = {"tracking": 1.0, "compensation": 1.0, "noise": 0.2, "effort": 0.0}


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
    """

    phase_margin_deg: float = 30.0
    gain_margin_db: float = 6.0
    ms: float = 2.0
    control_noise: float = 0.05
    wo_h: float = 0.25

    def __post_init__(self):
        for name in ("phase_margin_deg", "gain_margin_db", "ms", "control_noise", "wo_h"):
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
            Phase margin, both gain margins, sensitivity peak, (noise gain peak) and
            ``wo_h``, in this order.
        """
        cons = [
            Constraint("phase_margin_deg", "min", self.phase_margin_deg),
            Constraint("gain_margin_decrease_db", "max", -self.gain_margin_db),
            Constraint("gain_margin_increase_db", "min", self.gain_margin_db),
            Constraint("ms", "max", self.ms),
            Constraint("wo_h", "max", self.wo_h),
        ]
        if noise_amplitude > 0:
            cons.insert(4, Constraint("noise_gain_peak", "max", self.control_noise / noise_amplitude))
        return tuple(cons)


def margin_constraints(plant, *, order: int, h: float, p_on: str = "estimate"):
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
        d = LADRCDesign(order=order, b0=b0, wo=wo, wc=wc, h=h, p_on=p_on)
        m = margins(loops(d.controller_ss(), plant, frequency_scale=wc), points_per_decade=100)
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
    """Plant variations for the robust cost (:data:`constants.ROBUST_ENSEMBLE`), each with a seed.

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
    plants = tuple(PlantVariation(**v) for v in C.ROBUST_ENSEMBLE)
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
    plants = tuple(PlantVariation(**v) for v in C.HELD_OUT_ENSEMBLE)
    return plants, tuple(int(seed) + i for i in range(len(plants)))


@dataclass(frozen=True)
class ScenarioCost:
    """Cost terms of LADRC designs on a scenario, simulated as one batch (a TermsFunction).

    Parameters
    ----------
    scenario : sim.scenario.Scenario
    order : int
        LADRC order (the ideal closed loop has the same order).
    p_on : {"estimate", "measured"}
    plants, seeds : sequence
        The ensemble every design is simulated on (same length, or length 1 each).
    aggregate : {"mean", "max"}
        How the ensemble's terms are combined (average or worst case).
    actuator : sim.actuator.PiezoParameters, optional
        The true actuator (default the paper's).
    hysteresis : optional
        The true plant's Preisach model (default the paper actuator's).
    chunk : int
        Trajectories per simulated batch (bounds memory: 5 signals x 50,000 samples each).
    u_bound : float
        A trajectory whose controller output exceeds this (control units) counts as diverged
        and gets an infinite cost (:class:`sim.closed_loop.SimulationDivergedError`).
    """

    scenario: object
    order: int = 2
    p_on: str = "estimate"
    plants: tuple = ()
    seeds: tuple = (0,)
    aggregate: str = "mean"
    actuator: object = None
    hysteresis: object = None
    chunk: int = 64
    u_bound: float = 1e9
    _masks: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.aggregate not in ("mean", "max"):
            raise ValueError(f"aggregate must be 'mean' or 'max', got {self.aggregate!r}")
        if not self.plants:
            object.__setattr__(self, "plants", (PlantVariation(),))
        if self.actuator is None:
            object.__setattr__(self, "actuator", paper_actuator())
        if self.hysteresis is None:
            object.__setattr__(self, "hysteresis", paper_hysteresis())
        object.__setattr__(self, "plants", tuple(self.plants))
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
    def ensemble_size(self) -> int:
        """Trajectories simulated per design."""
        return max(len(self.plants), len(self.seeds))

    def _members(self):
        n = self.ensemble_size
        plants = self.plants * n if len(self.plants) == 1 else self.plants
        seeds = self.seeds * n if len(self.seeds) == 1 else self.seeds
        return plants, seeds

    def _simulate(self, ctrls, plants, seeds):
        """Simulate rows; a diverged row gets NaN outputs instead of aborting the batch."""
        try:
            res = simulate_batch(ctrls, scenario=self.scenario, actuator=self.actuator,
                                 hysteresis=self.hysteresis, plants=plants, seeds=seeds,
                                 chunk=self.chunk, u_bound=self.u_bound)
            return res.y, res.u
        except SimulationDivergedError:
            if len(ctrls) == 1:
                T = self.scenario.n_steps
                return np.full((1, T), np.nan), np.full((1, T), np.nan)
            mid = len(ctrls) // 2
            y1, u1 = self._simulate(ctrls[:mid], plants[:mid], seeds[:mid])
            y2, u2 = self._simulate(ctrls[mid:], plants[mid:], seeds[mid:])
            return np.vstack([y1, y2]), np.vstack([u1, u2])

    def __call__(self, wo, wc, b0) -> dict[str, np.ndarray]:
        wo, wc, b0 = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (wo, wc, b0))
        m = wo.size
        sc = self.scenario
        plants, seeds = self._members()
        E = len(plants)
        r = sc.reference_samples()
        amp2 = sc.amplitude ** 2
        terms = {name: np.empty((m, E)) for name in TERM_NAMES}
        # rows = designs x ensemble, simulated in chunks so memory stays bounded
        rows = [(i, j) for i in range(m) for j in range(E)]
        ctrl_of = {}
        for i in range(m):
            d = LADRCDesign(order=self.order, b0=float(b0[i]), wo=float(wo[i]), wc=float(wc[i]),
                            h=sc.h, p_on=self.p_on)
            ctrl_of[i] = DiscreteLADRC.from_design(d)
        ideal = {}
        step = max(1, int(self.chunk))
        for start in range(0, len(rows), step):
            part = rows[start:start + step]
            y, u = self._simulate([ctrl_of[i] for i, _ in part], [plants[j] for _, j in part],
                                  [seeds[j] for _, j in part])
            for (i, j), yi, ui in zip(part, y, u):
                if wc[i] not in ideal:
                    ideal[wc[i]] = ideal_closed_loop(r, float(wc[i]), sc.h, self.order)
                e_r = r - yi
                e_i = ideal[wc[i]] - yi
                terms["tracking"][i, j] = np.mean(e_r[self._masks["track"]] ** 2) / amp2
                terms["compensation"][i, j] = np.mean(e_i[self._masks["comp"]] ** 2) / amp2
                terms["noise"][i, j] = (np.mean([np.var(ui[mk]) for mk in self._masks["noise"]])
                                        if self._masks["noise"] else 0.0)
                terms["effort"][i, j] = np.mean(ui ** 2)
        agg = np.mean if self.aggregate == "mean" else np.max
        # a NaN member (diverged) makes the design's term NaN -> infinite cost
        return {k: agg(v, axis=1) for k, v in terms.items()}


def paper_problem(*, robust: bool = False, weights: dict | None = None,
                  limits: RobustnessLimits | None = None, box: Box | None = None,
                  tune_b0: bool = False, scenario=None, reference: LADRCDesign | None = None,
                  plant=None, seed: int = 0, aggregate: str = "mean",
                  plants: Sequence | None = None, seeds: Sequence[int] | None = None) -> TuningProblem:
    """The tuning problem of the built-in paper scenario.

    Parameters
    ----------
    robust : bool
        Average the cost over :func:`robust_ensemble` (hysteresis drift, b mismatch, seeds)
        instead of the nominal plant.
    weights : dict, optional
        Term weights (default :data:`DEFAULT_WEIGHTS`).
    limits : RobustnessLimits, optional
    box : Box, optional
        Default: ω_o and ω_c within a factor 3 of the paper heuristic (b0 within ±30 % of
        the data-sheet value when ``tune_b0``).
    tune_b0 : bool
        Make b0 a decision variable too.
    scenario : sim.scenario.Scenario, optional
        Default: the paper's.
    reference : LADRCDesign, optional
        The reference design: normalization point of the cost (it costs ``sum(weights)``),
        centre of the default box, and source of the order, P-term variant and (fixed) b0.
        Default: the paper heuristic :func:`adrc_design.paper.paper_design`.
    plant : python-control LTI, optional
        Plant of the frequency-domain constraints (default: the actuator's small-signal
        model, :func:`sim.actuator.linearize_ss`).
    seed : int
        Noise seed of the cost (robust ensembles use ``seed`` .. ``seed + 7``).
    aggregate : {"mean", "max"}
        Ensemble aggregation in robust mode.
    plants, seeds : sequence, optional
        An explicit ensemble (overrides ``robust``).

    Returns
    -------
    TuningProblem
    """
    scenario = paper_scenario() if scenario is None else scenario
    ref = paper_design() if reference is None else reference
    if not isinstance(ref, LADRCDesign):
        raise TypeError(f"reference must be an LADRCDesign, got {type(ref).__name__}")
    order, p_on = ref.order, ref.p_on
    if box is None:
        box = Box(wo=(ref.wo / 3, ref.wo * 3), wc=(ref.wc / 3, ref.wc * 3),
                  b0=(ref.b0 * 0.7, ref.b0 * 1.3) if tune_b0 else None)
    if plants is None:
        plants, seeds = robust_ensemble(seed) if robust else nominal_ensemble(seed)
    elif seeds is None:
        seeds = (seed,)
    cost = ScenarioCost(scenario=scenario, order=order, p_on=p_on, plants=tuple(plants),
                        seeds=tuple(seeds), aggregate=aggregate)
    limits = RobustnessLimits() if limits is None else limits
    plant = linearize_ss(paper_actuator()) if plant is None else plant
    mode = f"robust ({cost.ensemble_size} variations, {aggregate})" if cost.ensemble_size > 1 else "nominal"
    return TuningProblem(
        terms=cost,
        weights=dict(DEFAULT_WEIGHTS if weights is None else weights),
        box=box,
        reference=(ref.wo, ref.wc, ref.b0),
        constraints=limits.constraints(scenario.noise_amplitude),
        constraints_fn=margin_constraints(plant, order=order, h=scenario.h, p_on=p_on),
        description=f"paper scenario, {mode} cost, order {order}, h = {scenario.h:g} s",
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
                   seeds: Sequence[int] | None = None) -> HeldOutCheck:
    """Re-evaluate a tuning result on held-out plant variations and noise seeds.

    Parameters
    ----------
    problem : TuningProblem
        A problem built by :func:`paper_problem` (its cost is a :class:`ScenarioCost`).
    result : TuningResult
        A successful tuning of ``problem``.
    plants, seeds : sequence, optional
        The held-out ensemble (default :func:`held_out_ensemble`).

    Returns
    -------
    HeldOutCheck
    """
    if not isinstance(problem.terms, ScenarioCost):
        raise TypeError("held_out_check needs a problem whose terms are a ScenarioCost")
    if not result.success:
        raise ValueError("held_out_check needs a successful tuning result "
                         f"(solver status {result.solver_status!r})")
    if plants is None:
        plants, seeds = held_out_ensemble()
    seeds = tuple(seeds) if seeds is not None else (0,)
    used = set(zip(problem.terms.plants, problem.terms.seeds))
    overlap = [(p, s) for p, s in zip(plants, seeds) if (p, s) in used]
    if overlap:
        raise ValueError(f"held-out ensemble repeats {len(overlap)} (plant, seed) pair(s) of the cost")
    cost = ScenarioCost(scenario=problem.terms.scenario, order=problem.terms.order,
                        p_on=problem.terms.p_on, plants=tuple(plants), seeds=seeds,
                        actuator=problem.terms.actuator, hysteresis=problem.terms.hysteresis)
    wo0, wc0, b00 = problem.reference
    both = cost(np.array([wo0, result.wo]), np.array([wc0, result.wc]), np.array([b00, result.b0]))
    ref = {k: float(v[0]) for k, v in both.items()}
    tuned = {k: float(v[1]) for k, v in both.items()}
    j = sum(w * tuned[k] / ref[k] for k, w in problem.weights.items() if w > 0)
    j_ref = float(sum(problem.weights.values()))
    return HeldOutCheck(tuple(plants), seeds, tuned, ref, float(j), j_ref, j_ref / j)
