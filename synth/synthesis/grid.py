"""Exhaustive search over Metzler matrices for the Lyapunov-Metzler H2 design.

Seed 002, section 3.3: the conditions of Theorems 1 and 3 are LMIs once the
Metzler matrix ``Pi`` is fixed, so the design searches a grid of ``Pi`` and
keeps the point of least guaranteed cost.

Grids
-----
Two modes (eq. (77)): ``Pi = [[p, 1-q], [1-p, q]]`` in discrete time with
``p, q`` in ``{0, h, 2h, ...} U {1}``; ``Pi = [[-p, q], [p, -q]]`` in continuous
time with ``p, q`` in ``{0, h, 2h, ...} U {max}``.  Points are ordered with
``p`` major: point ``a * len(q) + b`` is ``(p[a], q[b])``.

``N > 2`` modes: each column of ``Pi`` independently.  Discrete time: the
column lies on the probability simplex with step ``h = 1/k`` (``C(k + N - 1,
N - 1)`` columns, so ``C(k + N - 1, N - 1)^N`` points); continuous time: its
``N - 1`` off-diagonal entries on ``{0, h, ..., max}`` and the diagonal their
negated sum (``(len(values))^((N - 1) N)`` points).  Both grids contain
``Pi = I`` (discrete) and ``Pi = 0`` (continuous), where the conditions
decouple into the single-mode H2 problems, so the switched guaranteed cost is
never above the best single-mode cost.

Execution
---------
Each worker compiles the ``N`` DPP problems of
:mod:`synth.problems.lyapunov_metzler` once (a per-process cache keyed by the
data) and re-solves them at every point of its chunks, handing the data to Clarabel
directly (no cvxpy per solve, see :class:`~synth.problems.lyapunov_metzler.LMProblem`).  ``jobs=1`` runs in
this process without joblib.  At a point where the first objective is
certified infeasible the other ``N - 1`` solves are skipped: feasibility does
not depend on the objective.

Every solution is re-checked in P-form (:func:`synth.verify.lm_h2_lmi.check_lm_h2_lmi`,
a few small eigenvalue problems) before its cost is accepted: near a plant
that no switching can stabilize (an unstable mode out of reach of the input)
the problem is infeasible only in the limit of a singular ``S_i``, and
Clarabel there reports ``Solved`` or ``AlmostSolved`` for matrices that are
not positive definite.  A solution that misses the check narrowly is solved
again in its own coordinates (:func:`solve_point`); one that still fails is an
infeasible point.  So every finite grid cost is certified, not only the best.
"""

from __future__ import annotations

import itertools
import math
import os
import sys
import time
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from typing import Any, TextIO

import numpy as np

from synth.errors import SpecError
from synth.problems import lyapunov_metzler as lmp
from synth.verify.lm_h2_lmi import check_lm_h2_lmi

#: Largest grid accepted (a guard against an accidental C(k + N - 1, N - 1)^N explosion).
MAX_GRID_POINTS = 200_000
#: Chunks per worker: more than one balances the load and feeds the progress line.
CHUNKS_PER_JOB = 4
#: Grids with at least this many points show a progress line on a terminal (``progress=None``).
PROGRESS_MIN_POINTS = 50
#: Seconds between two updates of the progress line.
PROGRESS_INTERVAL = 0.2
#: With ``jobs=None``, grids smaller than this run in-process (starting workers costs ~1.5 s).
MIN_PARALLEL_POINTS = 32
#: Joblib backends accepted besides ``"dask"``.
BACKENDS = ("loky", "multiprocessing", "threading", "dask")
#: Clarabel settings of every grid solve (and of the final re-solve, so that it reproduces
#: the accepted grid solution).  Iterative refinement off: 13-20 % less solver time, the same
#: costs to 6e-6 on random plants and 4e-7 on IP02; every solution is checked a posteriori.
#: Presolve (it only drops rows with infinite bounds, there are none) and the completion of
#: the chordal dual (the duals are not used) off: a few % less solver time, bit-identical
#: primal solutions.  The tolerances stay Clarabel's defaults.
GRID_SOLVER_OPTIONS: dict[str, Any] = {
    "iterative_refinement_enable": False,
    "presolve_enable": False,
    "chordal_decomposition_complete_dual": False,
}
#: Compiled problem sets kept per process (keyed by the data and formulation).
_CACHE_SIZE = 4
#: A solution failing the a-posteriori check by less than this relative margin is refined.
REFINE_WINDOW = 1e-2
#: Grid values closer than this (relative to the step) are merged when building the axes.
_AXIS_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class MetzlerGrid:
    """The Metzler matrices to search.

    Attributes
    ----------
    discrete : bool
        Class ``M_d`` (eq. (72)) or ``M_c`` (eq. (51)).
    modes : int
        ``N``.
    step, max : float
        Grid step; upper bound of the rates in continuous time (``None`` in
        discrete time).
    points : ndarray, shape (P, N, N)
        The matrices, ``points[k][j, i] = pi_ji``.
    p, q : ndarray or None
        For two modes, the axes of eq. (77); ``points`` is ``p``-major.
    """

    discrete: bool
    modes: int
    step: float
    max: float | None
    points: np.ndarray
    p: np.ndarray | None = None
    q: np.ndarray | None = None

    def __len__(self) -> int:
        return self.points.shape[0]


def pi_matrix(p: float, q: float, *, discrete: bool) -> np.ndarray:
    """The two-mode Metzler matrix of eq. (77) (discrete) or its ``M_c`` analogue.

    Discrete: ``[[p, 1 - q], [1 - p, q]]``; continuous: ``[[-p, q], [p, -q]]``.
    """
    if discrete:
        return np.array([[p, 1.0 - q], [1.0 - p, q]]) + 0.0
    return np.array([[-p, q], [p, -q]]) + 0.0  # + 0.0: no negative zeros in the artifact


def _axis(step: float, top: float) -> np.ndarray:
    k = math.floor(top / step + _AXIS_TOL)
    vals = [min(i * step, top) for i in range(k + 1)]
    if top - vals[-1] > _AXIS_TOL * step:
        vals.append(top)
    return np.array(vals)


def _compositions(total: int, parts: int) -> Iterator[tuple[int, ...]]:
    """All ``parts``-tuples of nonnegative integers summing to ``total``."""
    for bars in itertools.combinations(range(total + parts - 1), parts - 1):
        prev = -1
        out = []
        for b in bars:
            out.append(b - prev - 1)
            prev = b
        out.append(total + parts - 2 - prev)
        yield tuple(out)


def grid_size(modes: int, *, discrete: bool, step: float, max: float | None = None) -> int:
    """Number of points of :func:`metzler_grid` without building it."""
    if modes == 2:
        top = 1.0 if discrete else float(max)
        return len(_axis(step, top)) ** 2
    if discrete:
        k = round(1.0 / step)
        return math.comb(k + modes - 1, modes - 1) ** modes
    return len(_axis(step, float(max))) ** ((modes - 1) * modes)


def metzler_grid(modes: int, *, discrete: bool, step: float, max: float | None = None) -> MetzlerGrid:
    """Build the grid of Metzler matrices searched by the design (module docstring).

    Parameters
    ----------
    modes : int
        ``N >= 2``.
    discrete : bool
    step : float
        Discrete time: in ``(0, 1]``, and ``1/step`` an integer when ``N > 2``.
        Continuous time: ``> 0``.
    max : float, optional
        Continuous time only, required: the largest rate ``pi_ji``, ``> 0``.

    Raises
    ------
    SpecError
        On a step or bound out of range (key ``design.grid.step`` /
        ``design.grid.max``), or a grid of more than :data:`MAX_GRID_POINTS`.
    """
    if modes < 2:
        raise SpecError(f"expected at least 2 modes, found {modes}", key="design.outputs")
    step = _positive(step, "design.grid.step")
    if discrete:
        if step > 1.0:
            raise SpecError(f"expected a step in (0, 1] (p, q are probabilities), found {step:g}",
                            key="design.grid.step")
        if max is not None:
            raise SpecError("max applies to continuous-time designs only (discrete: p, q in [0, 1])",
                            key="design.grid.max")
        if modes > 2 and abs(1.0 / step - round(1.0 / step)) > 1e-9 * (1.0 / step):
            raise SpecError(f"with {modes} modes each column lies on a simplex: expected a step 1/k, "
                            f"found {step:g}", key="design.grid.step")
    else:
        if max is None:
            raise SpecError("a continuous-time grid needs max (the largest rate pi_ji)",
                            key="design.grid.max")
        max = _positive(max, "design.grid.max")
    size = grid_size(modes, discrete=discrete, step=step, max=max)
    if size > MAX_GRID_POINTS:
        raise SpecError(f"the grid has {size} points (more than {MAX_GRID_POINTS}); use a larger step",
                        key="design.grid.step")
    if modes == 2:
        axis = _axis(step, 1.0 if discrete else max)
        pts = np.array([pi_matrix(p, q, discrete=discrete) for p in axis for q in axis])
        return MetzlerGrid(discrete, 2, step, max, pts, axis.copy(), axis.copy())
    if discrete:
        k = round(1.0 / step)
        columns = [np.array(c, float) / k for c in _compositions(k, modes)]
    else:
        vals = _axis(step, max)
        columns = []
        for off in itertools.product(vals, repeat=modes - 1):
            columns.append(np.array(off))
    mats = []
    for combo in itertools.product(range(len(columns)), repeat=modes):
        Pi = np.empty((modes, modes))
        for i, c in enumerate(combo):
            col = columns[c]
            if discrete:
                Pi[:, i] = col
            else:
                Pi[np.arange(modes) != i, i] = col
                Pi[i, i] = 0.0 - col.sum()
        mats.append(Pi)
    return MetzlerGrid(discrete, modes, step, max, np.array(mats))


def _positive(value: Any, key: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SpecError(f"expected a number, found {value!r}", key=key) from None
    if not math.isfinite(v) or v <= 0:
        raise SpecError(f"expected a number > 0, found {value}", key=key)
    return v


@dataclass(frozen=True, eq=False)
class ChunkResult:
    """What a worker returns for one chunk of points.

    ``costs[k, i]`` is the optimal value of objective mode ``i`` at point
    ``k`` of the chunk (NaN if infeasible or skipped).
    """

    index: int
    costs: np.ndarray
    inaccurate: np.ndarray
    solver_errors: int
    rejected: int
    refined: int
    solves: int
    solve_time: float
    wall_time: float
    compile_time: float


@dataclass(frozen=True, eq=False)
class GridResult:
    """The searched grid and its outcome.

    Attributes
    ----------
    grid : MetzlerGrid
    mode_costs : ndarray, shape (P, N)
        Optimal value of each objective mode at each point, NaN where
        infeasible.
    costs : ndarray, shape (P,)
        Guaranteed cost ``min_i`` of ``mode_costs`` (NaN where infeasible).
    inaccurate : ndarray of bool, shape (P,)
        Points where a solve ended ``optimal_inaccurate``.
    best : int or None
        Index of the least guaranteed cost, ``None`` if no point is feasible.
    best_mode : int or None
        The objective mode attaining it.
    solver_errors : int
        Solves where Clarabel raised (recorded as infeasible).
    rejected : int
        Solutions that failed the a-posteriori check (recorded as infeasible).
    refined : int
        Solutions accepted after the re-solve in their own coordinates.
    solves : int
        Number of solves.
    solve_time : float
        Seconds inside Clarabel, summed over all solves (all workers).
    wall_time : float
        Seconds for the whole search, as seen by the caller.
    compile_time : float
        Seconds spent building and compiling problems, summed over workers.
    jobs : int
    backend : str
    """

    grid: MetzlerGrid
    mode_costs: np.ndarray
    costs: np.ndarray
    inaccurate: np.ndarray
    best: int | None
    best_mode: int | None
    solver_errors: int
    rejected: int
    refined: int
    solves: int
    solve_time: float
    wall_time: float
    compile_time: float
    jobs: int
    backend: str
    formulation: str = "compact"

    @property
    def feasible(self) -> np.ndarray:
        """Boolean mask of the feasible points."""
        return np.isfinite(self.costs)

    def cost_table(self) -> list[list[float | None]]:
        """Two modes: ``cost[a][b]`` at ``p[a], q[b]``, ``None`` where infeasible."""
        if self.grid.modes != 2:
            raise ValueError("the (p, q) table exists for two modes only")
        nq = len(self.grid.q)
        return [[_json_float(c) for c in self.costs[a * nq:(a + 1) * nq]] for a in range(len(self.grid.p))]


def _json_float(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


_PROBLEMS: OrderedDict[tuple[bytes, str], tuple[lmp.LMProblem, ...]] = OrderedDict()


def compiled_problems(data: lmp.LMData, formulation: str) -> tuple[tuple[lmp.LMProblem, ...], float]:
    """The ``N`` problems of :func:`synth.problems.lyapunov_metzler.build_all`, cached per process.

    Returns the problems and the seconds spent building and compiling them
    (0 on a cache hit).  Each problem is compiled once (DPP) and its Clarabel
    data tabulated as an affine map of the parameters
    (:meth:`~synth.problems.lyapunov_metzler.LMProblem.prepare`); a solve then
    evaluates the map and calls Clarabel directly, without cvxpy.
    """
    key = (data.key(), formulation)
    if key in _PROBLEMS:
        _PROBLEMS.move_to_end(key)
        return _PROBLEMS[key], 0.0
    t0 = time.perf_counter()
    probs = lmp.build_all(data, formulation=formulation)
    for pr in probs:
        # Compile now (and tabulate the parameters -> Clarabel data map), so the
        # first grid point is not charged with it.
        pr.prepare()
    _PROBLEMS[key] = probs
    while len(_PROBLEMS) > _CACHE_SIZE:
        _PROBLEMS.popitem(last=False)
    return probs, time.perf_counter() - t0


@dataclass(frozen=True, eq=False)
class PointOutcome:
    """A certified solve at one point for one objective mode (:func:`solve_point`).

    Attributes
    ----------
    solution : PointSolution
        The accepted solution (its ``S``, ``Y`` in the original coordinates),
        or the failed one.
    accepted : bool
        Whether it passed the a-posteriori check (possibly after refinement).
    refined : bool
        Whether it needed the re-solve in its own coordinates.
    solves : int
        Solves spent (1 or 2).
    solve_time : float
        Seconds inside Clarabel, all solves.
    """

    solution: lmp.PointSolution
    accepted: bool
    refined: bool
    solves: int
    solve_time: float
    compile_time: float = 0.0


def _loosely_feasible(data: lmp.LMData, Pi: np.ndarray, sol: lmp.PointSolution) -> bool:
    chk = _check(data, Pi, sol)
    return chk is not None and min(chk.lyapunov_min_eig) > 0 and min(chk.lmi_margin) >= -REFINE_WINDOW


def _check(data: lmp.LMData, Pi: np.ndarray, sol: lmp.PointSolution):
    try:
        P = [np.linalg.inv(S) for S in sol.S]
    except np.linalg.LinAlgError:
        return None
    if not all(np.all(np.isfinite(Pk)) for Pk in P):
        return None
    K = [-(Y @ Pk) for Y, Pk in zip(sol.Y, P)]
    return check_lm_h2_lmi(np.array(data.A), np.array(data.B), list(zip(data.E, data.F)), K, P, Pi,
                           discrete=data.discrete)


def certify(data: lmp.LMData, Pi: np.ndarray, sol: lmp.PointSolution) -> bool:
    """Whether a returned ``(S_i, Y_i)`` passes the a-posteriori P-form check.

    ``P_i = S_i^{-1}``, ``K_i = -Y_i P_i``; see :mod:`synth.verify.lm_h2_lmi`.
    """
    chk = _check(data, Pi, sol)
    return chk is not None and chk.passed


def solve_point(data: lmp.LMData, formulation: str, problem: lmp.LMProblem, Pi: np.ndarray,
                solver_options: dict[str, Any] | None = None, via: str = "clarabel") -> PointOutcome:
    """Solve ``problem`` at ``Pi`` and certify the solution, refining it if needed.

    A solution that fails the a-posteriori check by less than
    :data:`REFINE_WINDOW` (relative margin), with every ``P_i > 0``, is solved
    once more in its own coordinates (``balance`` = its ``P_i``, a fresh
    compile): the check amplifies the solver's absolute residual by the
    spread of ``S_i`` in the working coordinates, and a mode far from its
    Riccati solution is then measured with a few digits less.  On random
    plants this recovers every such point, moving its cost by at most 6e-5
    relative.  A solution that fails by more, or whose ``P_i`` are not
    positive definite, is rejected (an infeasible point).  ``via`` is passed to
    :meth:`~synth.problems.lyapunov_metzler.LMProblem.solve` (``"cvxpy"``: the
    same solves through ``problem.solve``, for comparison).
    """
    opts = dict(GRID_SOLVER_OPTIONS if solver_options is None else solver_options)
    sol = problem.solve(Pi, extract=True, via=via, **opts)
    if not sol.feasible:
        return PointOutcome(sol, False, False, 1, sol.solve_time)
    if certify(data, Pi, sol):
        return PointOutcome(sol, True, False, 1, sol.solve_time)
    if not _loosely_feasible(data, Pi, sol):
        return PointOutcome(sol, False, False, 1, sol.solve_time)
    t0 = time.perf_counter()
    own = lmp.rebalanced(data, [np.linalg.inv(S) for S in sol.S])
    again = lmp.build(own, objective_mode=problem.objective_mode, formulation=formulation)
    compile_time = time.perf_counter() - t0
    sol2 = again.solve(Pi, extract=True, via=via, **opts)
    ok = sol2.feasible and certify(data, Pi, sol2)
    return PointOutcome(sol2 if ok else sol, ok, True, 2, sol.solve_time + sol2.solve_time, compile_time)


def solve_chunk(data: lmp.LMData, formulation: str, index: int, points: np.ndarray,
                solver_options: dict[str, Any] | None = None,
                report: Any = None, via: str = "clarabel") -> ChunkResult:
    """Solve the ``N`` objectives at each Metzler matrix of ``points`` (:func:`solve_point`).

    The joblib / dask worker: importable (not a closure), so it pickles by
    reference, and it reuses this process's compiled problems.

    Parameters
    ----------
    data : LMData
    formulation : str
    index : int
        Chunk number, returned as is.
    points : ndarray, shape (P, N, N)
    solver_options : dict, optional
        Clarabel settings.
    report : callable, optional
        Called with no argument after each point (in-process progress).
    via : {"clarabel", "cvxpy"}
        See :func:`solve_point`.
    """
    t0 = time.perf_counter()
    probs, compile_time = compiled_problems(data, formulation)
    N = data.modes
    costs = np.full((len(points), N), np.nan)
    inaccurate = np.zeros(len(points), bool)
    errors = solves = rejected = refined = 0
    stime = 0.0
    for k, Pi in enumerate(points):
        for i, pr in enumerate(probs):
            out = solve_point(data, formulation, pr, Pi, solver_options, via)
            sol = out.solution
            solves += out.solves
            stime += out.solve_time
            compile_time += out.compile_time
            refined += out.refined and out.accepted
            if out.accepted:
                costs[k, i] = sol.cost
                inaccurate[k] |= sol.status == lmp.OPTIMAL_INACCURATE
                continue
            if sol.feasible:
                rejected += 1
            elif sol.detail.startswith("SolverError"):
                errors += 1
            elif i == 0 and sol.detail == "infeasible":
                break
        if report is not None:
            report()
    return ChunkResult(index, costs, inaccurate, errors, rejected, refined, solves, stime,
                       time.perf_counter() - t0, compile_time)


class _Progress:
    """A one-line progress report on stderr, redrawn with a carriage return."""

    def __init__(self, total: int, enabled: bool, stream: TextIO | None = None, label: str = "lm-h2 grid"):
        self.total = total
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.label = label
        self.done = 0
        self.t0 = time.perf_counter()
        self._last = 0.0

    def advance(self, k: int = 1) -> None:
        self.done += k
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < PROGRESS_INTERVAL and self.done < self.total:
            return
        self._last = now
        pct = 100.0 * self.done / max(self.total, 1)
        self.stream.write(f"\r{self.label}: {self.done}/{self.total} points ({pct:3.0f}%) "
                          f"{now - self.t0:6.1f} s")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def _want_progress(progress: bool | None, total: int) -> bool:
    if progress is not None:
        return bool(progress)
    isatty = getattr(sys.stderr, "isatty", None)
    return bool(isatty and isatty()) and total >= PROGRESS_MIN_POINTS


def _resolve_jobs(jobs: int | None) -> int:
    if jobs is None:
        return os.cpu_count() or 1
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1:
        raise SpecError(f"expected a number of workers >= 1 (or None for all cores), found {jobs!r}",
                        key="jobs")
    return int(jobs)


@contextmanager
def _dask_client(scheduler: str | None, jobs: int) -> Iterator[Any]:
    """A dask.distributed client: at ``scheduler``, or a temporary local cluster.

    joblib's dask backend needs a ``Client`` to exist before
    ``parallel_config(backend="dask")``.
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise SpecError("backend 'dask' needs the optional dependency dask[distributed] "
                        "(pip install 'synth[distributed]')", key="backend") from None
    if scheduler is not None:
        client = Client(scheduler)
        cluster = None
    else:
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _chunks(P: int, jobs: int) -> list[np.ndarray]:
    n = min(P, jobs * CHUNKS_PER_JOB) if jobs > 1 else 1
    return [c for c in np.array_split(np.arange(P), max(n, 1)) if c.size]


def solve_grid(
    data: lmp.LMData,
    grid: MetzlerGrid,
    *,
    formulation: str = "compact",
    jobs: int | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    progress: bool | None = None,
    solver_options: dict[str, Any] | None = None,
    via: str = "clarabel",
) -> GridResult:
    """Solve the Lyapunov-Metzler problems at every point of ``grid``.

    Parameters
    ----------
    data : LMData
        From :func:`synth.problems.lyapunov_metzler.lm_data`.
    grid : MetzlerGrid
        From :func:`metzler_grid`, same time base and number of modes.
    formulation : {"compact", "printed", "text"}
    jobs : int, optional
        Parallel workers; default all cores (in-process for grids of fewer
        than :data:`MIN_PARALLEL_POINTS` points); ``1`` runs in this process
        without joblib.
    backend : {"loky", "multiprocessing", "threading", "dask"}
        The joblib backend.  ``"dask"`` imports dask lazily.
    scheduler : str, optional
        With ``backend="dask"``: the address of a running scheduler
        (``"tcp://host:8786"``); ``None`` starts a local cluster of ``jobs``
        worker processes for this search.
    progress : bool, optional
        Progress line on stderr; default: only on a terminal and for grids of
        at least :data:`PROGRESS_MIN_POINTS` points.
    solver_options : dict, optional
        Clarabel settings for every solve (default :data:`GRID_SOLVER_OPTIONS`).
    via : {"clarabel", "cvxpy"}
        ``"clarabel"``: each solve hands the compiled problem's data to
        Clarabel directly; ``"cvxpy"``: through ``problem.solve`` (the same
        data and results, about 2 ms more per solve; kept for comparison).

    Returns
    -------
    GridResult
    """
    if grid.discrete != data.discrete or grid.modes != data.modes:
        raise SpecError(f"the grid ({grid.modes} modes, {'discrete' if grid.discrete else 'continuous'}) "
                        f"does not match the problem ({data.modes} modes, "
                        f"{'discrete' if data.discrete else 'continuous'})", key="design.grid")
    if formulation not in lmp.FORMULATIONS:
        raise SpecError(f"expected one of {lmp.FORMULATIONS}, found {formulation!r}", key="design.formulation")
    if via not in lmp.VIA:
        raise SpecError(f"expected one of {lmp.VIA}, found {via!r}", key="via")
    if backend not in BACKENDS:
        raise SpecError(f"expected one of {BACKENDS}, found {backend!r}", key="backend")
    if scheduler is not None and backend != "dask":
        raise SpecError("a scheduler address is only used with backend='dask'", key="scheduler")
    P = len(grid)
    jobs = 1 if jobs is None and P < MIN_PARALLEL_POINTS and backend != "dask" else _resolve_jobs(jobs)
    bar = _Progress(P, _want_progress(progress, P))
    t0 = time.perf_counter()
    chunks = _chunks(P, jobs)
    results: list[ChunkResult] = []
    try:
        if jobs == 1:
            results.append(solve_chunk(data, formulation, 0, grid.points, solver_options, bar.advance, via))
            used_backend = "in-process"
        else:
            used_backend = backend
            results = _run_parallel(data, formulation, grid, chunks, solver_options, jobs, backend,
                                    scheduler, bar, via)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    N = data.modes
    mode_costs = np.full((P, N), np.nan)
    inaccurate = np.zeros(P, bool)
    for r in results:
        idx = chunks[r.index] if jobs > 1 else np.arange(P)
        mode_costs[idx] = r.costs
        inaccurate[idx] = r.inaccurate
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(mode_costs)
        costs = np.where(finite.any(axis=1), np.nanmin(np.where(finite, mode_costs, np.inf), axis=1), np.nan)
    best = best_mode = None
    if np.isfinite(costs).any():
        best = int(np.nanargmin(costs))
        best_mode = int(np.nanargmin(mode_costs[best]))
    return GridResult(
        grid=grid,
        mode_costs=mode_costs,
        costs=costs,
        inaccurate=inaccurate,
        best=best,
        best_mode=best_mode,
        solver_errors=sum(r.solver_errors for r in results),
        rejected=sum(r.rejected for r in results),
        refined=sum(r.refined for r in results),
        solves=sum(r.solves for r in results),
        solve_time=sum(r.solve_time for r in results),
        wall_time=wall,
        compile_time=sum(r.compile_time for r in results),
        jobs=jobs,
        backend=used_backend,
        formulation=formulation,
    )


def _run_parallel(data: lmp.LMData, formulation: str, grid: MetzlerGrid, chunks: list[np.ndarray],
                  solver_options: dict[str, Any] | None, jobs: int, backend: str, scheduler: str | None,
                  bar: _Progress, via: str = "clarabel") -> list[ChunkResult]:
    import joblib

    tasks = (joblib.delayed(solve_chunk)(data, formulation, k, grid.points[idx], solver_options, None, via)
             for k, idx in enumerate(chunks))
    ctx = _dask_client(scheduler, jobs) if backend == "dask" else nullcontext()
    out: list[ChunkResult] = []
    with ctx, joblib.parallel_config(backend=backend, n_jobs=jobs):
        parallel = joblib.Parallel(return_as="generator_unordered")
        for r in parallel(tasks):
            out.append(r)
            bar.advance(len(chunks[r.index]))
    return out
