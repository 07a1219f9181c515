"""The casadi/IPOPT tuner, the grid check and the Pareto sweep.

The simulated cost is a black box to casadi: it enters the NLP as a ``casadi.Callback``
whose Jacobian is a central finite-difference stencil evaluated as *one* vectorized
batch simulation (2 n_vars + 1 designs). The robustness constraints (margins, noise
gain, ω_o h) enter as a second callback with a finite-difference Jacobian; they come
from cheap frequency-domain analysis, not from simulation.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ._problem import ConstraintValue, TuningProblem

__all__ = [
    "GridResult",
    "StartResult",
    "TuningResult",
    "ParetoFront",
    "grid_search",
    "tune",
    "pareto_front",
]

Progress = Callable[[str], None]


def _sparse_log_ticks(axis) -> None:
    from matplotlib.ticker import FuncFormatter, LogLocator

    axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
    axis.set_minor_formatter(FuncFormatter(lambda v, _pos: f"{v:.0e}"))

#: relative slack the NLP demands of each constraint (see the IPOPT options in :func:`tune`)
_SLACK_MARGIN = 1e-6


def _silent(_msg: str) -> None:
    pass


class _Counter:
    """Counts simulated designs and batches; records the evaluated path; cooperates with Ctrl-C."""

    def __init__(self, problem: TuningProblem, progress: Progress):
        self.problem = problem
        self.progress = progress
        self.designs = 0
        self.batches = 0
        self.path: list[np.ndarray] = []
        self.interrupted = False
        self._cache: dict[bytes, float] = {}

    def costs(self, theta_rows: np.ndarray) -> np.ndarray:
        """Cost of each row of θ, one batch simulation for the rows not cached."""
        rows = np.atleast_2d(theta_rows)
        keys = [r.tobytes() for r in rows]
        todo = [i for i, k in enumerate(keys) if k not in self._cache]
        if todo:
            wo, wc, b0 = self.problem.designs(rows[todo])
            terms = self.problem.terms(wo, wc, b0)
            cost = self.problem.combine(terms)
            self.designs += len(todo)
            self.batches += 1
            for i, c in zip(todo, cost):
                self._cache[keys[i]] = float(c)
        return np.array([self._cache[k] for k in keys])


def _black_box(ca, name: str, d: int, m: int, value, jacobian, counter: _Counter):
    """A casadi Function ``theta (d) -> name (m)`` evaluated in Python, with a Jacobian callback.

    ``value(theta) -> (m,)`` and ``jacobian(theta) -> (m, d)`` are plain numpy functions.
    casadi turns a Python exception into a failed evaluation; Ctrl-C is remembered on
    ``counter`` so that the tuner re-raises it after IPOPT has unwound.
    """

    def guarded(fn, theta_arg):
        try:
            return fn(np.asarray(theta_arg, dtype=float).ravel())
        except KeyboardInterrupt:
            counter.interrupted = True
            raise

    class Jacobian(ca.Callback):
        def __init__(self, jname, opts):
            ca.Callback.__init__(self)
            self.construct(jname, opts)

        def get_n_in(self):
            return 2  # theta and the (unused) nominal output

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(d, 1) if i == 0 else ca.Sparsity.dense(m, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(m, d)

        def eval(self, arg):
            return [ca.DM(np.reshape(guarded(jacobian, arg[0]), (m, d)))]

    class BlackBox(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.construct(name, {})

        def get_n_in(self):
            return 1

        def get_n_out(self):
            return 1

        def get_name_in(self, i):
            return "theta"

        def get_name_out(self, i):
            return name

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(d, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(m, 1)

        def eval(self, arg):
            return [ca.DM(np.reshape(guarded(value, arg[0]), (m, 1)))]

        def has_jacobian(self):
            return True

        def get_jacobian(self, jname, inames, onames, opts):
            self._jac = Jacobian(jname, opts)  # keep a reference: casadi does not own it
            return self._jac

    return BlackBox()


def _casadi_functions(problem: TuningProblem, counter: _Counter, fd_step: float):
    """The simulated cost and the constraint slacks as casadi Functions of θ.

    The cost's Jacobian is a central-difference stencil of 2 n_vars + 1 designs simulated as
    one batch; the slacks' Jacobian is a central difference of the (cheap) margin analysis.
    """
    import casadi as ca

    d = problem.n_vars
    m = len(problem.constraints)
    offsets = [sgn * fd_step * np.eye(d)[i] for i in range(d) for sgn in (1.0, -1.0)]

    def cost(theta):
        counter.path.append(theta.copy())
        return counter.costs(theta)[:1]

    def cost_gradient(theta):
        c = counter.costs(np.array([theta] + [theta + o for o in offsets]))
        return np.array([(c[1 + 2 * i] - c[2 + 2 * i]) / (2.0 * fd_step) for i in range(d)])

    def slack(theta):
        wo, wc, b0 = problem.designs(theta)
        return problem.slacks(wo[0], wc[0], b0[0])

    def slack_jacobian(theta):
        cols = [(slack(theta + offsets[2 * i]) - slack(theta + offsets[2 * i + 1])) / (2.0 * fd_step)
                for i in range(d)]
        return np.column_stack(cols)

    cost_fn = _black_box(ca, "cost", d, 1, cost, cost_gradient, counter)
    slack_fn = _black_box(ca, "slack", d, m, slack, slack_jacobian, counter) if m else None
    return cost_fn, slack_fn


@dataclass(frozen=True)
class GridResult:
    """Coarse grid check over the tuning box (ω_o × ω_c; b0 at its reference).

    Attributes
    ----------
    wo, wc : ndarray
        Grid axes (rad/s), shapes (n_wo,), (n_wc,).
    cost : ndarray
        Cost on the grid, shape (n_wo, n_wc); +inf where the simulation failed.
    feasible : ndarray of bool
        Where every constraint is satisfied, same shape.
    best_wo, best_wc, best_cost : float
        Best feasible grid point (NaN and +inf when no point is feasible).
    """

    wo: np.ndarray
    wc: np.ndarray
    cost: np.ndarray
    feasible: np.ndarray
    best_wo: float
    best_wc: float
    best_cost: float

    @property
    def any_feasible(self) -> bool:
        """Whether at least one grid point satisfies every constraint."""
        return bool(np.isfinite(self.best_cost))

    def plot(self, ax=None, reference=None, tuned=None, path=None):
        """Cost landscape (log10 of the cost) with the infeasible region hatched.

        Parameters
        ----------
        ax : matplotlib Axes, optional
        reference, tuned : (wo, wc), optional
            Points to mark (the heuristic and the tuned design).
        path : (wo array, wc array), optional
            A search path to draw (e.g. the designs the optimizer evaluated).

        Returns
        -------
        matplotlib.axes.Axes
        """
        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(5.5, 4.5), layout="constrained").subplots()
        logc = np.log10(np.where(np.isfinite(self.cost), self.cost, np.nan))
        mesh = ax.pcolormesh(self.wc, self.wo, logc, shading="nearest", cmap="viridis")
        ax.figure.colorbar(mesh, ax=ax, label="log10 cost (heuristic = log10 Σw)")
        if not self.feasible.all():
            ax.contourf(self.wc, self.wo, (~self.feasible).astype(float), levels=[0.5, 1.5],
                        colors="none", hatches=["//"])
            from matplotlib.patches import Patch

            ax.add_artist(ax.legend(handles=[Patch(facecolor="none", hatch="//",
                                                   label="a constraint violated")],
                                    loc="lower left", fontsize="small"))
        if path is not None and len(path[0]):
            ax.plot(path[1], path[0], "w.-", lw=0.8, ms=3, alpha=0.8, label="optimizer path")
        if reference is not None:
            ax.plot(reference[1], reference[0], "w^", ms=9, label="reference design")
        if tuned is not None:
            ax.plot(tuned[1], tuned[0], "r*", ms=12, label="tuned")
        if self.any_feasible:
            ax.plot(self.best_wc, self.best_wo, "ws", mfc="none", ms=10, label="best grid point")
        ax.set_xscale("log")
        ax.set_yscale("log")
        # a box narrower than two decades labels every minor tick, and the labels collide:
        # label 2x and 5x only
        _sparse_log_ticks(ax.xaxis)
        _sparse_log_ticks(ax.yaxis)
        ax.set_title("cost landscape (grid check)")
        ax.set_xlabel("ω_c [rad/s]")
        ax.set_ylabel("ω_o [rad/s]")
        ax.legend(loc="best", fontsize="small")
        return ax


@dataclass(frozen=True)
class StartResult:
    """One IPOPT run of a multi-start.

    Attributes
    ----------
    theta0 : numpy.ndarray
        Starting point θ = log(q / q_ref), shape (n_vars,), clipped into the box.
    theta : numpy.ndarray
        Point IPOPT returned, shape (n_vars,).
    cost : float
        Reference-normalized cost at ``theta`` (+inf if a term is not finite there).
    status : str
        IPOPT's return status (e.g. ``"Solve_Succeeded"``).
    success : bool
        IPOPT reported success or ``"Solved_To_Acceptable_Level"``.
    feasible : bool
        Every constraint is satisfied at ``theta``.
    iterations : int
        IPOPT iterations (-1 when the solver did not report them).
    """

    theta0: np.ndarray
    theta: np.ndarray
    cost: float
    status: str
    success: bool
    feasible: bool
    iterations: int


@dataclass(frozen=True)
class TuningResult:
    """Outcome of :func:`tune`.

    A failed tuning (no start converged to a feasible point) has ``success=False`` and
    ``wo = wc = b0 = None``: a failed solve is never handed out as a design.

    Attributes
    ----------
    success : bool
        A start converged to a feasible point with a finite cost.
    solver_status : str
        IPOPT's return status of the chosen start; when every start failed,
        ``"Infeasible_Problem_Detected"`` if a start reported it, else the last start's status.
    wo, wc, b0 : float or None
        The tuned design (bandwidths in rad/s, b0 in plant units); ``None`` when the tuning
        failed.
    cost, reference_cost, improvement_ratio : float
        Cost of the tuned design, of the reference (heuristic) design and their ratio
        ``reference_cost / cost`` (> 1 means better than the heuristic).
    terms, reference_terms : dict
        Unweighted cost terms of both designs.
    constraints : tuple of ConstraintValue
        Constraints at the tuned design (empty when the tuning failed).
    reference_constraints : tuple of ConstraintValue
        Constraints at the reference design.
    grid : GridResult or None
        The grid check, when it was run.
    starts : tuple of StartResult
        Every IPOPT run, in start order.
    path : ndarray
        θ of every cost evaluation of the chosen start (for plotting the search).
    evaluations : int
        Designs simulated (all starts, stencils and the grid).
    batches : int
        Batch simulations run.
    seconds : float
        Wall time of the whole tuning.
    reference : (float, float, float)
        The reference design ``(wo, wc, b0)`` the cost is normalized by.
    at_bounds : tuple of str
        Decision variables of the tuned design on the edge of the search box: the optimum is
        limited by the box there, not by a constraint (see :attr:`active_constraints`).
    infeasible : bool
        No start and no grid point satisfied the constraints.
    """

    success: bool
    solver_status: str
    wo: float | None
    wc: float | None
    b0: float | None
    cost: float
    reference_cost: float
    improvement_ratio: float
    terms: dict
    reference_terms: dict
    constraints: tuple[ConstraintValue, ...]
    reference_constraints: tuple[ConstraintValue, ...]
    grid: GridResult | None
    starts: tuple[StartResult, ...]
    path: np.ndarray
    evaluations: int
    batches: int
    seconds: float
    reference: tuple[float, float, float] = field(default=(math.nan,) * 3)
    at_bounds: tuple[str, ...] = ()
    infeasible: bool = False

    @property
    def active_constraints(self) -> tuple[str, ...]:
        """Constraints of the tuned design within 0.1 % (relative) of their limit."""
        return tuple(c.name for c in self.constraints
                     if math.isfinite(c.value) and abs(c.value - c.limit) <= 1e-3 * max(abs(c.limit), 1.0))

    @property
    def beats_grid(self) -> bool | None:
        """Whether the tuned cost is <= the best feasible grid cost (None without a grid)."""
        if self.grid is None or not self.grid.any_feasible:
            return None
        return bool(self.success and self.cost <= self.grid.best_cost * (1 + 1e-9))

    def to_dict(self) -> dict:
        """JSON-friendly summary (the fields of ``adrc-design tune --json``)."""
        def num(x):
            if x is None:
                return None
            x = float(x)
            return x if math.isfinite(x) else None

        out = {
            "success": self.success,
            "solver_status": self.solver_status,
            "wo": num(self.wo),
            "wc": num(self.wc),
            "b0": num(self.b0),
            "k_ratio": num(self.wo / self.wc) if self.success else None,
            "cost": num(self.cost),
            "heuristic_cost": num(self.reference_cost),
            "improvement_ratio": num(self.improvement_ratio),
            "heuristic": {"wo": self.reference[0], "wc": self.reference[1], "b0": self.reference[2]},
            "terms": {k: num(v) for k, v in self.terms.items()},
            "heuristic_terms": {k: num(v) for k, v in self.reference_terms.items()},
            "constraints": [c.to_dict() for c in self.constraints],
            "active_constraints": list(self.active_constraints),
            "at_bounds": list(self.at_bounds),
            "infeasible": self.infeasible,
            "heuristic_constraints": [c.to_dict() for c in self.reference_constraints],
            "starts": [{"theta0": s.theta0.tolist(), "cost": num(s.cost), "status": s.status,
                        "feasible": s.feasible, "iterations": s.iterations} for s in self.starts],
            "evaluations": self.evaluations,
            "batches": self.batches,
            "seconds": self.seconds,
        }
        if self.grid is not None:
            out["grid"] = {"best_wo": num(self.grid.best_wo), "best_wc": num(self.grid.best_wc),
                           "best_cost": num(self.grid.best_cost), "points": int(self.grid.cost.size),
                           "optimizer_beats_grid": self.beats_grid}
        return out


def _log_axis(lo: float, hi: float, n: int) -> np.ndarray:
    return np.exp(np.linspace(math.log(lo), math.log(hi), n))


def grid_search(problem: TuningProblem, n: int | tuple[int, int] = 9, *,
                progress: Progress | None = None, _counter: _Counter | None = None,
                _pool=None) -> GridResult:
    """Evaluate the cost on a log-spaced ω_o × ω_c grid as one batch simulation.

    Parameters
    ----------
    problem : TuningProblem
    n : int or (int, int)
        Points per axis (>= 2).
    progress : callable, optional
        Receives one-line progress messages.

    Returns
    -------
    GridResult
    """
    n_wo, n_wc = (n, n) if isinstance(n, int) else n
    if min(n_wo, n_wc) < 2:
        raise ValueError(f"n must be >= 2 points per axis, got {n!r}")
    progress = progress or _silent
    counter = _counter or _Counter(problem, progress)
    wo_ax = _log_axis(*problem.box.wo, n_wo)
    wc_ax = _log_axis(*problem.box.wc, n_wc)
    WO, WC = np.meshgrid(wo_ax, wc_ax, indexing="ij")
    b0 = problem.reference[2]
    theta = np.column_stack([np.log(WO.ravel() / problem.reference[0]),
                             np.log(WC.ravel() / problem.reference[1])]
                            + ([np.zeros(WO.size)] if problem.n_vars == 3 else []))
    progress(f"grid check: simulating {WO.size} designs in one batch")
    cost = counter.costs(theta).reshape(WO.shape)
    feasible = np.ones(WO.shape, dtype=bool)
    if problem.constraints:
        points = [(float(WO[idx]), float(WC[idx]), float(b0)) for idx in np.ndindex(WO.shape)]
        # the constraints of the grid points, in worker processes when there are some (they
        # inherit the costs' simulations just run, the time-domain values among them)
        pool = _pool() if _pool is not None else None
        values = pool.map(_grid_point, points) if pool is not None else \
            [_feasible(problem, p) for p in points]
        feasible = np.array(values, dtype=bool).reshape(WO.shape)
    feasible &= np.isfinite(cost)
    if feasible.any():
        masked = np.where(feasible, cost, np.inf)
        i, j = np.unravel_index(np.argmin(masked), masked.shape)
        best = (float(wo_ax[i]), float(wc_ax[j]), float(cost[i, j]))
    else:
        best = (math.nan, math.nan, math.inf)
    progress(f"grid check: {int(feasible.sum())}/{feasible.size} feasible, best cost {best[2]:.4g}")
    return GridResult(wo_ax, wc_ax, cost, feasible, *best)


def _default_starts(problem: TuningProblem, n_spread: int, seed: int) -> list[np.ndarray]:
    """The reference (θ = 0) plus spread points drawn from a seeded Latin hypercube."""
    lo, hi = problem.theta_bounds()
    rng = np.random.default_rng(seed)
    starts = [np.clip(np.zeros(problem.n_vars), lo, hi)]
    if n_spread > 0:
        # one stratum per start and variable, kept away from the box edges
        u = (np.array([rng.permutation(n_spread) for _ in range(problem.n_vars)]).T
             + rng.uniform(0.2, 0.8, (n_spread, problem.n_vars))) / n_spread
        starts.extend(lo + u * (hi - lo))
    return starts


def _feasible(problem: TuningProblem, point) -> bool:
    return all(c.satisfied for c in problem.evaluate_constraints(*point))


def _ipopt(problem: TuningProblem, counter: _Counter, fd_step: float, max_iter: int, tol: float):
    """The IPOPT solver of the problem, its cost and slacks evaluated through ``counter``."""
    import casadi as ca

    cost_fn, slack_fn = _casadi_functions(problem, counter, fd_step)
    theta = ca.MX.sym("theta", problem.n_vars)
    nlp = {"x": theta, "f": cost_fn(theta)}
    if slack_fn is not None:
        nlp["g"] = slack_fn(theta)
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": int(max_iter),
            "ipopt.tol": float(tol), "ipopt.acceptable_tol": 1e-4,
            # the slacks are required >= _SLACK_MARGIN with a violation tolerance below it, so a
            # converged point satisfies every constraint exactly, not only to IPOPT's tolerance
            "ipopt.constr_viol_tol": _SLACK_MARGIN / 10, "ipopt.acceptable_constr_viol_tol": _SLACK_MARGIN / 10,
            # the cost is a simulation: do not let IPOPT evaluate outside the box
            "ipopt.bound_relax_factor": 0.0, "ipopt.honor_original_bounds": "yes"}
    # the callbacks are kept with the solver: casadi does not own them
    return ca.nlpsol("ladrc_tuner", "ipopt", nlp, opts), slack_fn is not None, (cost_fn, slack_fn)


@dataclass
class _Run:
    """What every start of one tuning shares (in this process or a forked worker)."""

    problem: TuningProblem
    counter: _Counter
    fd_step: float
    max_iter: int
    tol: float
    total: int
    progress: Progress
    _solver: tuple | None = None

    def start(self, i: int, th0: np.ndarray) -> tuple[StartResult, np.ndarray]:
        """One IPOPT run from ``th0``: its result and the path of its cost evaluations."""
        problem, counter = self.problem, self.counter
        if self._solver is None:
            self._solver = _ipopt(problem, counter, self.fd_step, self.max_iter, self.tol)
        solver, has_g, _ = self._solver
        lo, hi = problem.theta_bounds()
        th0 = np.clip(th0, lo, hi)
        self.progress(f"start {i + 1}/{self.total} from θ = {np.array2string(th0, precision=3)}")
        counter.path = []
        args = {"x0": th0, "lbx": lo, "ubx": hi}
        if has_g:
            args.update(lbg=_SLACK_MARGIN, ubg=np.inf)
        try:
            sol = solver(**args)
        except RuntimeError:
            if counter.interrupted:
                raise KeyboardInterrupt from None
            raise
        if counter.interrupted:
            raise KeyboardInterrupt
        stats = solver.stats()
        th = np.asarray(sol["x"], dtype=float).ravel()
        c = float(counter.costs(th)[0])
        wo, wc, b0 = (float(v[0]) for v in problem.designs(th))
        feas = _feasible(problem, (wo, wc, b0))
        status = str(stats.get("return_status", "unknown"))
        ok = bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level"
        self.progress(f"start {i + 1}: {status}, cost {c:.4g} "
                      f"({'feasible' if feas else 'infeasible'}), {counter.designs} designs "
                      "simulated")
        return (StartResult(th0, th, c, status, ok, feas, int(stats.get("iter_count", -1))),
                np.array(counter.path))


#: the run a forked worker continues (set in the parent just before it forks)
_FORKED: list = []


def _worker_init() -> None:
    import signal

    # Ctrl-C is the parent's to handle (it ends the workers); one core per worker
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        import numba

        numba.set_num_threads(1)
    except ImportError:  # pragma: no cover - numba is a dependency of the simulation
        pass


def _grid_point(point) -> bool:
    return _feasible(_FORKED[0].problem, point)


def _worker_start(task) -> tuple:
    i, th0 = task
    run = _FORKED[0]
    designs, batches = run.counter.designs, run.counter.batches
    result, path = run.start(i, th0)
    return result, path, run.counter.designs - designs, run.counter.batches - batches


class _Workers:
    """Worker processes forked from this one on first use: they inherit the problem, its
    caches and the simulations run so far, so a task is a point or a start, nothing more."""

    def __init__(self, run: _Run, n: int):
        self.run, self.n, self.pool = run, n, None

    def __call__(self):
        if self.pool is None and self.n > 1:
            import multiprocessing
            import warnings

            _FORKED[:] = [self.run]
            try:
                with warnings.catch_warnings():
                    # the parent's threads (BLAS, the compiled loop's pool) are idle while it
                    # waits; the workers use neither pool
                    warnings.simplefilter("ignore", DeprecationWarning)
                    self.pool = multiprocessing.get_context("fork").Pool(
                        self.n, initializer=_worker_init)
            finally:
                _FORKED.clear()
        return self.pool

    def close(self, ok: bool) -> None:
        if self.pool is not None:
            if ok:
                self.pool.close()
            else:
                self.pool.terminate()
            self.pool.join()
            self.pool = None


def _default_workers(workers: int | None, tasks: int) -> int:
    import multiprocessing
    import os

    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        n = workers
    else:
        # one per start on a machine of more than one core: the starts differ in length, and
        # a process per start keeps every core busy until the last ends (the machine shares
        # them); at most 32
        n = 1 if (os.cpu_count() or 1) < 2 else min(tasks, 32)
    if "fork" not in multiprocessing.get_all_start_methods():
        return 1  # the workers inherit the problem by forking
    return max(1, min(n, tasks))


def _single_blas_thread():
    """One BLAS thread while the tuner runs (a no-op without threadpoolctl): its linear algebra
    is on matrices of a few states, where a second OpenBLAS thread only waits (measured: the
    default tune took twice as long with two)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def tune(problem: TuningProblem, *, starts: Sequence[np.ndarray] | None = None, n_spread: int = 3,
         grid: int | tuple[int, int] | None = 9, seed: int = 0, fd_step: float = 1e-2,
         max_iter: int = 60, tol: float = 1e-6, progress: Progress | None = None,
         workers: int | None = None) -> TuningResult:
    """Tune ω_o, ω_c (and optionally b0) with IPOPT, multi-started, checked on a grid.

    Parameters
    ----------
    problem : TuningProblem
    starts : sequence of array, optional
        Starting points in θ (log-ratio to the reference). Default: the reference, the
        best grid point (when a grid is run) and ``n_spread`` seeded spread points.
    n_spread : int
        Number of spread starting points when ``starts`` is not given.
    grid : int or (int, int) or None
        Grid-check resolution, None to skip the check.
    seed : int
        Seed of the spread starting points (the cost itself is seeded by the problem).
    fd_step : float
        Finite-difference step in θ (a relative step of the tuned quantities).
    max_iter, tol : int, float
        IPOPT iteration limit and tolerance.
    progress : callable, optional
        Receives one-line progress messages (the CLI prints them on stderr).
    workers : int, optional
        Processes the starts and the grid's constraints run in (default: one per start on a
        machine of two or more cores, at most 32; 1: all in this process). The grid's simulations run first, as one
        batch in this process; the workers are forked from it after, so they inherit the
        problem and every simulation so far. Each start is a function of its starting point
        alone, so the result does not depend on the workers (``evaluations`` and ``batches``
        count what each process simulated).

    Returns
    -------
    TuningResult

    Raises
    ------
    KeyboardInterrupt
        Re-raised after IPOPT has unwound (and the workers have ended) when the user
        interrupts.
    """
    if not (math.isfinite(fd_step) and 0 < fd_step < 1):
        raise ValueError(f"fd_step must be in (0, 1), got {fd_step!r}")
    if int(max_iter) < 1:
        raise ValueError(f"max_iter must be >= 1, got {max_iter!r}")
    with _single_blas_thread():
        return _tune(problem, starts, n_spread, grid, seed, fd_step, max_iter, tol,
                     progress or _silent, workers)


def _tune(problem, starts, n_spread, grid, seed, fd_step, max_iter, tol, progress,
          workers) -> TuningResult:
    import casadi  # noqa: F401 - fail before any simulation when the solver is missing

    t0 = time.perf_counter()
    counter = _Counter(problem, progress)
    ref_terms = problem.reference_terms()
    ref_cons = problem.evaluate_constraints(*problem.reference)
    n_starts = len(starts) if starts is not None else n_spread + 1 + bool(grid)
    run = _Run(problem, counter, fd_step, int(max_iter), tol, n_starts, progress)
    pool = _Workers(run, _default_workers(workers, n_starts))
    ok = False
    try:
        grid_result = (grid_search(problem, grid, progress=progress, _counter=counter, _pool=pool)
                       if grid else None)
        if starts is None:
            starts = _default_starts(problem, n_spread, seed)
            if grid_result is not None and grid_result.any_feasible:
                best = problem.theta_of(grid_result.best_wo, grid_result.best_wc,
                                        problem.reference[2])
                # the grid's best is often its centre, the heuristic start itself (up to
                # round-off in θ): a second IPOPT run from there repeats the first
                if not any(np.max(np.abs(best - s)) <= 1e-12 for s in starts):
                    starts.insert(1, best)
        starts = [np.asarray(s, dtype=float).ravel() for s in starts]
        run.total = len(starts)
        workers_pool = pool() if len(starts) > 1 else None
        if workers_pool is not None:
            done = workers_pool.map(_worker_start, list(enumerate(starts)), chunksize=1)
            results = [r for r, *_ in done]
            paths = [p for _, p, *_ in done]
            counter.designs += sum(d for *_, d, _ in done)
            counter.batches += sum(b for *_, b in done)
        else:
            results, paths = [], []
            for i, th0 in enumerate(starts):
                r, p = run.start(i, th0)
                results.append(r)
                paths.append(p)
        ok = True
    finally:
        pool.close(ok)

    good = [i for i, r in enumerate(results) if r.success and r.feasible and math.isfinite(r.cost)]
    seconds = time.perf_counter() - t0
    common = dict(reference_cost=problem.reference_cost, reference_terms=ref_terms,
                  reference_constraints=ref_cons, grid=grid_result, starts=tuple(results),
                  evaluations=counter.designs, batches=counter.batches, seconds=seconds,
                  reference=problem.reference)
    if not good:
        statuses = [r.status for r in results]
        status = ("Infeasible_Problem_Detected" if "Infeasible_Problem_Detected" in statuses
                  else (statuses[-1] if statuses else "no_start"))
        infeasible = not any(r.feasible for r in results) and not (
            grid_result is not None and grid_result.any_feasible)
        return TuningResult(success=False, solver_status=status, wo=None, wc=None, b0=None,
                            cost=math.inf, improvement_ratio=math.nan, terms={}, constraints=(),
                            path=paths[-1] if paths else np.empty((0, 0)),
                            infeasible=infeasible, **common)
    best = min(good, key=lambda i: results[i].cost)
    r = results[best]
    lo, hi = problem.theta_bounds()
    wo, wc, b0 = (float(v[0]) for v in problem.designs(r.theta))
    raw = problem.terms(np.array([wo]), np.array([wc]), np.array([b0]))
    terms = {k: float(np.asarray(v).ravel()[0]) for k, v in raw.items()}
    # θ is a log-ratio: 1e-6 is a relative distance of 1e-6 to the edge of the box
    at_bounds = tuple(name for name, t, a, b in zip(problem.box.names, r.theta, lo, hi)
                      if min(t - a, b - t) <= 1e-6)
    return TuningResult(success=True, solver_status=r.status, wo=wo, wc=wc, b0=b0, cost=r.cost,
                        improvement_ratio=problem.reference_cost / r.cost, terms=terms,
                        constraints=problem.evaluate_constraints(wo, wc, b0), path=paths[best],
                        at_bounds=at_bounds, **common)


@dataclass(frozen=True)
class ParetoFront:
    """Trade-off between two cost terms, swept through the weight of the second.

    Attributes
    ----------
    weights : ndarray
        Weight of ``y_term`` of each point.
    x, y : ndarray
        The two (unweighted) terms of each tuned design.
    wo, wc : ndarray
        Tuned bandwidths of each point (NaN where that tuning failed).
    x_term, y_term : str
    reference_x, reference_y : float
        The terms of the reference (heuristic) design.
    """

    weights: np.ndarray
    x: np.ndarray
    y: np.ndarray
    wo: np.ndarray
    wc: np.ndarray
    x_term: str
    y_term: str
    reference_x: float
    reference_y: float

    def plot(self, ax=None, xlabel: str | None = None, ylabel: str | None = None):
        """Plot the front with the heuristic design; returns the Axes.

        Parameters
        ----------
        ax : matplotlib Axes, optional
        xlabel, ylabel : str, optional
            Axis labels (default: the term names).
        """
        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(5.5, 4), layout="constrained").subplots()
        ok = np.isfinite(self.x) & np.isfinite(self.y)
        ax.plot(self.x[ok], self.y[ok], "o-", label="tuned (weight sweep)")
        for w, x, y in zip(self.weights[ok], self.x[ok], self.y[ok]):
            ax.annotate(f"{w:.2g}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
        ax.plot([self.reference_x], [self.reference_y], "k^", ms=9, label="reference design")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel or self.x_term)
        ax.set_ylabel(ylabel or self.y_term)
        ax.legend(loc="best", fontsize="small")
        return ax


def pareto_front(problem: TuningProblem, x_term: str, y_term: str, weights: Sequence[float], *,
                 progress: Progress | None = None, **tune_kwargs) -> ParetoFront:
    """Sweep the weight of ``y_term`` and tune at each weight (warm-started, no grid).

    Parameters
    ----------
    problem : TuningProblem
        Its weight of ``x_term`` is kept; the weight of ``y_term`` is swept.
    x_term, y_term : str
        Terms computed by ``problem.terms``.
    weights : sequence of float
        Weights of ``y_term`` (>= 0).
    progress : callable, optional
    **tune_kwargs
        Passed to :func:`tune` (``grid`` defaults to None here).

    Returns
    -------
    ParetoFront
    """
    progress = progress or _silent
    ref = problem.reference_terms()
    for t in (x_term, y_term):
        if t not in ref:
            raise ValueError(f"unknown cost term {t!r}; the cost computes {', '.join(ref)}")
    tune_kwargs.setdefault("grid", None)
    tune_kwargs.setdefault("n_spread", 0)
    ws = np.asarray(list(weights), dtype=float)
    xs, ys, wos, wcs = (np.full(ws.size, np.nan) for _ in range(4))
    start = np.zeros(problem.n_vars)
    for i, w in enumerate(ws):
        progress(f"pareto point {i + 1}/{ws.size}: weight of {y_term} = {w:g}")
        p = replace(problem, weights={**problem.weights, y_term: float(w)})
        # warm start and the heuristic; one of them when they are the same point
        both = [start] if not np.any(start) else [start, np.zeros(problem.n_vars)]
        res = tune(p, starts=both, progress=None, **tune_kwargs)
        if res.success:
            xs[i], ys[i] = res.terms[x_term], res.terms[y_term]
            wos[i], wcs[i] = res.wo, res.wc
            start = problem.theta_of(res.wo, res.wc, res.b0)
    return ParetoFront(ws, xs, ys, wos, wcs, x_term, y_term, ref[x_term], ref[y_term])
