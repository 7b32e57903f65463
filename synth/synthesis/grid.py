"""Evaluating Metzler matrices for the Lyapunov-Metzler H2 design, and the exhaustive grid.

Seed 002, section 3.3: the conditions of Theorems 1 and 3 are LMIs once the
Metzler matrix ``Pi`` is fixed, so the design searches a grid of ``Pi``
(:mod:`synth.synthesis.metzler`) and keeps the point of least guaranteed cost.

Execution
---------
Each worker compiles the ``N`` DPP problems of
:mod:`synth.problems.lyapunov_metzler` once (a per-process cache keyed by the
data) and re-solves them at every point of its chunks
(:mod:`synth.problems.cvxpy_bridge`).  Chunks run through :mod:`synth.parallel`
(``Execution(jobs=1)``: in this process).  At a point where the first objective is
certified infeasible the other ``N - 1`` solves are skipped: feasibility does
not depend on the objective.

Evaluators
----------
A point is evaluated by one of two routes (``evaluator``):

``"riccati"``
    the coupled Riccati equations of :mod:`synth.problems.coupled_riccati`
    (one fixed-point problem gives every objective mode; Newton from the
    previous point's gains, or from a gain common to all modes, which
    stabilizes a common plant at every Metzler matrix).  ``"feasible"`` needs
    the verified stabilizing solution, ``"infeasible"`` a certificate; a point
    the iteration does not decide (``"unresolved"``) is solved by the SDPs
    instead (``fallback``), and Newton is tried once more from the SDP's gains,
    which reaches the exact infimum where the SDP found a feasible point.
``"sdp"``
    the ``N`` SDPs of :mod:`synth.problems.lyapunov_metzler`, the seed's
    formulation (about 10-20 ms a point against about 1 ms).

Each point is reported ``"feasible"`` (certified: the stabilizing solution, or
an SDP solution that passed the a-posteriori check), ``"infeasible"`` (a
certificate: the Riccati one, or Clarabel's infeasibility certificate of the
first objective) or ``"unresolved"`` (neither).

Every SDP solution is re-checked in P-form (:func:`synth.problems.lmi_check.check_lm_h2_lmi`,
a few small eigenvalue problems) before its cost is accepted: near a plant
that no switching can stabilize (an unstable mode out of reach of the input)
the problem is infeasible only in the limit of a singular ``S_i``, and
Clarabel there reports ``Solved`` or ``AlmostSolved`` for matrices that are
not positive definite.  A solution that misses the check narrowly is solved
again in its own coordinates (:func:`solve_point`); one that still fails is an
unresolved point.  So every finite grid cost is certified, not only the best.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from synth import parallel, tolerances
from synth.errors import ArgumentError, SolverError
from synth.problems import coupled_riccati as crmod
from synth.problems import lyapunov_metzler as lmp
from synth.problems import riccati_blocks as blocks
from synth.problems.lmi_check import check_lm_h2_lmi
from synth.synthesis.metzler import MetzlerGrid

#: Grids with at least this many points show a progress line (``progress=None``).
PROGRESS_MIN_POINTS = 50
#: With ``jobs=None``, grids smaller than this run in-process (starting workers costs ~1.5 s).
MIN_PARALLEL_POINTS = 32
#: The same for the Riccati evaluator (about 1 ms a point).
MIN_PARALLEL_RICCATI_POINTS = 4000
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
#: Points of one warm-started chain of the Riccati evaluator (the chunk of a worker, for any jobs).
RICCATI_CHAIN = 32
#: Compiled problem sets kept per process (keyed by the data and formulation).
_CACHE_SIZE = 4


#: How a point is evaluated (module docstring).
EVALUATORS = ("riccati", "sdp")
#: Point statuses (module docstring).
FEASIBLE = "feasible"
INFEASIBLE = "infeasible"
UNRESOLVED = "unresolved"
#: Coupled Riccati problems kept per process (keyed by the data).
_RICCATI_CACHE_SIZE = 8
#: Unknowns ``N n(n+1)/2`` of the Lyapunov matrices above which a point the Riccati evaluator leaves
#: unresolved is not handed to the SDPs but stays unresolved (reported as such): an interior point
#: of three IP02 carts on one channel (360 unknowns) takes 21 s of Clarabel, of four carts (840)
#: 8 minutes and 0.8 GB, of eight carts the compile alone exhausts 16 GB.
SDP_FALLBACK_UNKNOWNS = 400


@dataclass(frozen=True, eq=False)
class PointEvaluation:
    """One Metzler matrix evaluated (:func:`evaluate_chunk`).

    Attributes
    ----------
    metzler : ndarray, shape (N, N)
    mode_costs : ndarray, shape (N,)
        The certified value of each objective mode ``x0' P_k x0`` (NaN where
        not certified).
    status : {"feasible", "infeasible", "unresolved"}
    evaluator : {"riccati", "sdp"}
        Which route produced ``mode_costs`` (or the verdict).
    fallback : bool
        The Riccati iteration did not decide the point and the SDPs were solved.
    detail : str
        The Riccati reason or the SDP status, in words.
    sdp_solves : int
        SDP solves spent at the point.
    sdp_time : float
        Seconds inside Clarabel.
    seconds : float
        Wall time of the point.
    gains : tuple of ndarray
        ``K_i`` of the certified solution (a warm start for neighbours), or empty.
    gradients : ndarray or None
        ``gradients[k, j, i] = d(x0' P_k x0) / d pi_ji`` (Riccati, when asked for).
    inaccurate, rejected, refined, errors : int
        SDP bookkeeping: solutions kept with status ``optimal_inaccurate``,
        rejected by the a-posteriori check, accepted after the re-solve in their own
        coordinates, and solves where Clarabel failed.
    """

    metzler: np.ndarray
    mode_costs: np.ndarray
    status: str
    evaluator: str
    fallback: bool = False
    detail: str = ""
    sdp_solves: int = 0
    sdp_time: float = 0.0
    seconds: float = 0.0
    gains: tuple[np.ndarray, ...] = ()
    gradients: np.ndarray | None = None
    inaccurate: int = 0
    rejected: int = 0
    refined: int = 0
    errors: int = 0

    @property
    def cost(self) -> float:
        """Guaranteed cost ``min_k`` of the certified mode costs (NaN if none)."""
        finite = self.mode_costs[np.isfinite(self.mode_costs)]
        return float(finite.min()) if finite.size else float("nan")

    @property
    def objective_mode(self) -> int | None:
        """The mode attaining :attr:`cost` (``None`` if none is certified)."""
        if not np.isfinite(self.mode_costs).any():
            return None
        return int(np.nanargmin(np.where(np.isfinite(self.mode_costs), self.mode_costs, np.inf)))


@dataclass(frozen=True, eq=False)
class ChunkResult:
    """What a worker returns for one chunk of points.

    ``costs[k, i]`` is the certified value of objective mode ``i`` at point
    ``k`` of the chunk (NaN if not certified or skipped); ``evaluations`` the
    points one by one.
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
    path: str = "direct"
    evaluations: tuple[PointEvaluation, ...] = ()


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
    formulation : str
    solver_path : str
        How the solves reached Clarabel: ``"direct"``, or ``"cvxpy (reason)"``
        (:mod:`synth.problems.cvxpy_bridge`).
    evaluator : {"riccati", "sdp"}
        The route asked for (module docstring).
    status : ndarray of str, shape (P,)
        ``"feasible"``, ``"infeasible"`` or ``"unresolved"`` per point.
    evaluated_by : ndarray of str, shape (P,)
        ``"riccati"`` or ``"sdp"`` per point: the route that decided it.
    fallbacks : int
        Points the Riccati iteration left undecided, solved by the SDPs.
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
    solver_path: str = "direct"
    evaluator: str = "sdp"
    status: np.ndarray | None = None
    evaluated_by: np.ndarray | None = None
    fallbacks: int = 0

    @property
    def feasible(self) -> np.ndarray:
        """Boolean mask of the feasible points."""
        return np.isfinite(self.costs)

    @property
    def best_pq(self) -> tuple[float, float] | None:
        """Two modes: ``(p, q)`` of the best point (``None`` if no point is feasible)."""
        if self.grid.modes != 2:
            raise ValueError("(p, q) exists for two modes only")
        if self.best is None:
            return None
        nq = len(self.grid.q)
        return float(self.grid.p[self.best // nq]), float(self.grid.q[self.best % nq])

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
    return chk is not None and min(chk.lyapunov_min_eig) > 0 and min(chk.lmi_margin) >= -tolerances.REFINE_WINDOW


def _check(data: lmp.LMData, Pi: np.ndarray, sol: lmp.PointSolution):
    try:
        P = [np.linalg.inv(S) for S in sol.S]
    except np.linalg.LinAlgError:
        return None
    if not all(np.all(np.isfinite(Pk)) for Pk in P):
        return None
    K = [-(Y @ Pk) for Y, Pk in zip(sol.Y, P)]
    return check_lm_h2_lmi(np.array(data.A), np.array(data.B), list(zip(data.E, data.F)), K, P, Pi,
                           discrete=data.discrete, margin=data.margin)


def certify(data: lmp.LMData, Pi: np.ndarray, sol: lmp.PointSolution) -> bool:
    """Whether a returned ``(S_i, Y_i)`` passes the a-posteriori P-form check.

    ``P_i = S_i^{-1}``, ``K_i = -Y_i P_i``; see :mod:`synth.problems.lmi_check`.
    """
    chk = _check(data, Pi, sol)
    return chk is not None and chk.passed


def solve_point(data: lmp.LMData, formulation: str, problem: lmp.LMProblem, Pi: np.ndarray,
                solver_options: dict[str, Any] | None = None, path: str = "direct") -> PointOutcome:
    """Solve ``problem`` at ``Pi`` and certify the solution, refining it if needed.

    A solution that fails the a-posteriori check by less than
    :data:`synth.tolerances.REFINE_WINDOW` (relative margin), with every ``P_i > 0``, is solved
    once more in its own coordinates (``balance`` = its ``P_i``, a fresh
    compile): the check amplifies the solver's absolute residual by the
    spread of ``S_i`` in the working coordinates, and a mode far from its
    Riccati solution is then measured with a few digits less.  On random
    plants this recovers every such point, moving its cost by at most 6e-5
    relative.  A solution that fails by more, or whose ``P_i`` are not
    positive definite, is rejected (an infeasible point).  ``path`` is passed to
    :meth:`~synth.problems.lyapunov_metzler.LMProblem.solve` (``"cvxpy"``: the
    same solves through ``problem.solve``, for comparison).
    """
    opts = dict(GRID_SOLVER_OPTIONS if solver_options is None else solver_options)
    sol = problem.solve(Pi, extract=True, path=path, **opts)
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
    sol2 = again.solve(Pi, extract=True, path=path, **opts)
    ok = sol2.feasible and certify(data, Pi, sol2)
    return PointOutcome(sol2 if ok else sol, ok, True, 2, sol.solve_time + sol2.solve_time, compile_time)


def sdp_design(data: lmp.LMData, formulation: str, Pi: np.ndarray, k: int, check):
    """The SDP of objective mode ``k`` at ``Pi`` as a design: ``(solution, gains, lyapunov, check)``
    with ``P_i = S_i^{-1}``, ``K_i = -Y_i P_i`` and ``check(gains, lyapunov)`` passed, or ``None``
    (not accepted by :func:`solve_point`, or failing ``check``)."""
    probs, _ = compiled_problems(data, formulation)
    out = solve_point(data, formulation, probs[k], Pi)
    if not out.accepted:
        return None
    sol = out.solution
    lyap = [_inverse_spd(S) for S in sol.S]
    gains = [-(Y @ P) for Y, P in zip(sol.Y, lyap)]
    chk = check(gains, lyap)
    return (out, gains, lyap, chk) if chk.passed else None


def sdp_cross_check(data: lmp.LMData, formulation: str, Pi: np.ndarray, k: int, riccati_cost: float) -> dict:
    """The SDP of objective mode ``k`` at ``Pi`` against the Riccati infimum ``riccati_cost``: the
    record ``{"status", "cost", "relative_difference", "solves"}`` (kept, not used by the design)."""
    probs, _ = compiled_problems(data, formulation)
    out = solve_point(data, formulation, probs[k], Pi)
    sol = out.solution
    cost = float(sol.cost) if out.accepted else None
    rel = None if cost is None else cost / riccati_cost - 1.0
    return {"status": sol.status if out.accepted else ("rejected" if sol.feasible else sol.status),
            "cost": cost, "relative_difference": rel, "solves": out.solves}


_RICCATI: OrderedDict[bytes, crmod.CoupledRiccatiProblem] = OrderedDict()


def riccati_problem(data: lmp.LMData, *, given: bool = False):
    """The coupled Riccati equations of ``data`` (same margin as the SDPs), cached per process.

    Split into independent blocks of states when the data split (a network's members:
    :mod:`synth.problems.riccati_blocks`), else one
    :class:`~synth.problems.coupled_riccati.CoupledRiccatiProblem`.  When ``data`` is balanced
    (per-mode coordinates from the single-mode Riccati solutions), each block is solved in the
    coordinates where its part of the mean of those solutions is ``I`` (``coordinates`` of
    :func:`~synth.problems.coupled_riccati.coupled_riccati_problem`: a congruence common to the
    modes; results in the given coordinates); ``given=True``: in the coordinates as given (the
    second try of a point the first leaves unresolved).
    """
    key = data.key() + (b"given" if given else b"")
    if key in _RICCATI:
        _RICCATI.move_to_end(key)
        return _RICCATI[key]
    prob = blocks.riccati_problem(list(data.A), list(data.B), list(data.E), list(data.F),
                                  discrete=data.discrete, margin=data.margin,
                                  reference=None if given else reference_scale(data))
    _RICCATI[key] = prob
    while len(_RICCATI) > _RICCATI_CACHE_SIZE:
        _RICCATI.popitem(last=False)
    return prob


def reference_scale(data: lmp.LMData) -> np.ndarray | None:
    """The mean ``Pbar`` of the balancing matrices of ``data``, or ``None`` when not balanced.

    ``data.coordinates[i] = L_i^{-T}`` with ``L_i L_i' = P_ref,i`` (plus its floor), so
    ``P_ref,i = (T_i T_i')^{-1}``.
    """
    Ts = data.coordinates
    n = data.n
    if all(np.array_equal(T, np.eye(n)) for T in Ts):
        return None
    return sum(np.linalg.inv(T @ T.T) for T in Ts) / len(Ts)


def _sdp_point(data: lmp.LMData, formulation: str, probs, Pi: np.ndarray, solver_options, path: str):
    """The ``N`` SDPs at ``Pi``, certified (:func:`solve_point`); skips the others once the first is infeasible."""
    N = data.modes
    costs = np.full(N, np.nan)
    gains: tuple[np.ndarray, ...] = ()
    best = np.inf
    solves = rejected = refined = errors = inaccurate = 0
    stime = ctime = 0.0
    certified_infeasible = False
    for i, pr in enumerate(probs):
        out = solve_point(data, formulation, pr, Pi, solver_options, path)
        sol = out.solution
        solves += out.solves
        stime += out.solve_time
        ctime += out.compile_time
        refined += out.refined and out.accepted
        if out.accepted:
            costs[i] = sol.cost
            inaccurate += sol.status == lmp.OPTIMAL_INACCURATE
            if sol.cost < best:
                best = sol.cost
                gains = tuple(-(Y @ _inverse_spd(S)) for S, Y in zip(sol.S, sol.Y))
            continue
        if sol.feasible:
            rejected += 1
        elif sol.status == lmp.UNRESOLVED:
            errors += 1
        elif i == 0 and sol.status == lmp.INFEASIBLE:
            certified_infeasible = True
            break
    if np.isfinite(costs).any():
        status, detail = FEASIBLE, "SDP solution certified by the a-posteriori check"
    elif certified_infeasible:
        status, detail = INFEASIBLE, "Clarabel certified the SDP infeasible"
    else:
        status = UNRESOLVED
        detail = (f"no SDP solution certified ({errors} solver failures, {rejected} rejected by the "
                  "a-posteriori check)")
    book = {"sdp_solves": solves, "sdp_time": stime, "inaccurate": inaccurate, "rejected": rejected,
            "refined": refined, "errors": errors}
    return costs, status, detail, gains, book, ctime


def _inverse_spd(S: np.ndarray) -> np.ndarray:
    P = np.linalg.inv(S)
    return 0.5 * (P + P.T)


def evaluate_point(data: lmp.LMData, formulation: str, evaluator: str, Pi: np.ndarray, *,
                   start: tuple[np.ndarray, ...] | None = None, gradients: bool = False,
                   solver_options: dict[str, Any] | None = None, path: str = "direct") -> PointEvaluation:
    """Evaluate one Metzler matrix (module docstring, "Evaluators").

    Parameters
    ----------
    data : LMData
    formulation : str
        Of the SDPs (the fallback, or the evaluator ``"sdp"``).
    evaluator : {"riccati", "sdp"}
    Pi : ndarray, shape (N, N)
    start : tuple of ndarray, optional
        Gains to start Newton from (a neighbour's).
    gradients : bool
        Also the gradient of every mode's cost with respect to ``Pi`` (Riccati only).
    solver_options, path
        See :func:`solve_point`.
    """
    return _evaluate(data, formulation, evaluator, np.asarray(Pi, float), start, gradients, solver_options,
                     path)[0]


def _evaluate(data, formulation, evaluator, Pi, start, gradients, solver_options, path):
    t0 = time.perf_counter()
    N = data.modes
    ctime = 0.0
    fallback = False
    detail = ""
    if evaluator == "riccati":
        prob = riccati_problem(data)
        r = prob.solve(Pi, x0=data.x0, start=start)
        if r.status == crmod.UNRESOLVED and prob.transformed:
            # The congruence helps Newton on badly scaled plants but can hide the cone certificate
            # of infeasibility (a nearly singular balance, as a network's cost-to-go): try as given.
            r2 = riccati_problem(data, given=True).solve(Pi, x0=data.x0, start=start)
            if r2.status != crmod.UNRESOLVED:
                r = r2
        if r.status == crmod.FEASIBLE:
            grads = _gradients(r, data.x0) if gradients else None
            return (PointEvaluation(Pi, np.array(r.costs, float), FEASIBLE, "riccati", detail=r.reason,
                                    seconds=time.perf_counter() - t0, gains=r.K, gradients=grads), ctime)
        if r.status == crmod.INFEASIBLE:
            return (PointEvaluation(Pi, np.full(N, np.nan), INFEASIBLE, "riccati", detail=r.reason,
                                    seconds=time.perf_counter() - t0), ctime)
        fallback = True
        detail = f"Riccati unresolved ({r.reason}); "
        unknowns = N * data.n * (data.n + 1) // 2
        if unknowns > SDP_FALLBACK_UNKNOWNS:
            return (PointEvaluation(Pi, np.full(N, np.nan), UNRESOLVED, "riccati",
                                    detail=detail + (f"no SDP fallback: its {unknowns} Lyapunov unknowns are above "
                                                     f"{SDP_FALLBACK_UNKNOWNS}"),
                                    seconds=time.perf_counter() - t0), ctime)
    probs, ctime = compiled_problems(data, formulation)
    costs, status, sdp_detail, gains, book, c2 = _sdp_point(data, formulation, probs, Pi, solver_options, path)
    ctime += c2
    if fallback and status == FEASIBLE:
        # The SDP found a feasible point: its gains stabilize, so Newton from them reaches the infimum.
        r = riccati_problem(data).solve(Pi, x0=data.x0, start=gains)
        if r.status == crmod.FEASIBLE:
            grads = _gradients(r, data.x0) if gradients else None
            return (PointEvaluation(Pi, np.array(r.costs, float), FEASIBLE, "riccati", True,
                                    detail + "Newton from the SDP's gains: " + r.reason,
                                    seconds=time.perf_counter() - t0, gains=r.K, gradients=grads, **book),
                    ctime)
    return (PointEvaluation(Pi, costs, status, "sdp", fallback, detail + sdp_detail,
                            seconds=time.perf_counter() - t0, gains=gains, **book), ctime)


def _gradients(r: crmod.CoupledRiccati, x0: np.ndarray) -> np.ndarray | None:
    try:
        return r.gradients(x0)
    except (SolverError, ArgumentError):  # a singular adjoint system: no gradient, the point still counts
        return None


def evaluate_chunk(data: lmp.LMData, formulation: str, evaluator: str, index: int, points: np.ndarray,
                   starts: list | None = None, gradients: bool = False,
                   solver_options: dict[str, Any] | None = None, report: Any = None,
                   path: str = "direct") -> ChunkResult:
    """Evaluate each Metzler matrix of ``points`` (:func:`evaluate_point`); the joblib / dask worker.

    Importable (not a closure), so it pickles by reference; it reuses this
    process's compiled problems.  With the Riccati evaluator the gains of the
    last feasible point start Newton at the next one, unless ``starts[k]``
    gives gains for point ``k``.

    Parameters
    ----------
    data : LMData
    formulation : str
    evaluator : {"riccati", "sdp"}
    index : int
        Chunk number, returned as is.
    points : ndarray, shape (P, N, N)
    starts : list, optional
        Per point, gains to start Newton from, or ``None``.
    gradients : bool
        Also the gradients of the mode costs (Riccati).
    solver_options : dict, optional
        Clarabel settings.
    report : callable, optional
        Called with no argument after each point (in-process progress).
    path : {"direct", "cvxpy"}
        See :func:`solve_point`.
    """
    t0 = time.perf_counter()
    compile_time = 0.0
    if evaluator == "sdp":
        _, compile_time = compiled_problems(data, formulation)
    out = []
    last = None
    for k, Pi in enumerate(points):
        start = starts[k] if starts is not None and starts[k] is not None else last
        ev, ctime = _evaluate(data, formulation, evaluator, np.asarray(Pi, float), start, gradients,
                              solver_options, path)
        compile_time += ctime
        if ev.status == FEASIBLE and ev.evaluator == "riccati":
            last = ev.gains
        out.append(ev)
        if report is not None:
            report()
    N = data.modes
    costs = np.array([e.mode_costs for e in out]).reshape(len(out), N)
    used_sdp = evaluator == "sdp" or any(e.fallback for e in out)
    path_taken = _path_taken(compiled_problems(data, formulation)[0][0], path) if used_sdp else "direct"
    return ChunkResult(index, costs, np.array([e.inaccurate > 0 for e in out], bool),
                       sum(e.errors for e in out), sum(e.rejected for e in out), sum(e.refined for e in out),
                       sum(e.sdp_solves for e in out), sum(e.sdp_time for e in out), time.perf_counter() - t0,
                       compile_time, path_taken, tuple(out))


def solve_chunk(data: lmp.LMData, formulation: str, index: int, points: np.ndarray,
                solver_options: dict[str, Any] | None = None,
                report: Any = None, path: str = "direct") -> ChunkResult:
    """:func:`evaluate_chunk` with the SDP evaluator (the ``N`` objectives at each point)."""
    return evaluate_chunk(data, formulation, "sdp", index, points, None, False, solver_options, report, path)


def _path_taken(problem: lmp.LMProblem, path: str) -> str:
    """``"direct"``, ``"cvxpy (requested)"`` or ``"cvxpy (<why the direct path is unavailable>)"``."""
    if path == "cvxpy":
        return "cvxpy (requested)"
    return "direct" if problem.fallback_reason is None else f"cvxpy ({problem.fallback_reason})"




def solve_grid(
    data: lmp.LMData,
    grid: MetzlerGrid,
    *,
    formulation: str = "compact",
    solver_options: dict[str, Any] | None = None,
    path: str = "direct",
    evaluator: str = "sdp",
    execution: parallel.Execution | None = None,
) -> GridResult:
    """Evaluate the Lyapunov-Metzler conditions at every point of ``grid``.

    Parameters
    ----------
    data : LMData
        From :func:`synth.problems.lyapunov_metzler.lm_data`.
    grid : MetzlerGrid
        From :func:`synth.synthesis.metzler.metzler_grid`, same time base and number of modes.
    formulation : {"compact", "printed", "text"}
    solver_options : dict, optional
        Clarabel settings for every solve (default :data:`GRID_SOLVER_OPTIONS`).
    path : {"direct", "cvxpy"}
        How each solve reaches Clarabel (:mod:`synth.problems.cvxpy_bridge`);
        ``"cvxpy"``: through ``problem.solve`` (the same data and results, about 2 ms
        more per solve; kept for comparison).
    evaluator : {"sdp", "riccati"}
        How each point is evaluated (module docstring); the design
        (:func:`synth.synthesis.lm_h2.lm_h2`) defaults to ``"riccati"``.
    execution : synth.parallel.Execution, optional
        How the grid runs (``None``: :func:`synth.parallel.current`).  ``jobs=None``
        stays in this process for grids of fewer than :data:`MIN_PARALLEL_POINTS` points
        (:data:`MIN_PARALLEL_RICCATI_POINTS` for Riccati ones), unless on dask;
        ``jobs=1`` runs in this process without joblib; ``progress=None`` shows a line
        for grids of at least :data:`PROGRESS_MIN_POINTS` points.

    Returns
    -------
    GridResult
    """
    if grid.discrete != data.discrete or grid.modes != data.modes:
        raise ArgumentError(f"the grid ({grid.modes} modes, {'discrete' if grid.discrete else 'continuous'}) "
                            f"does not match the problem ({data.modes} modes, "
                            f"{'discrete' if data.discrete else 'continuous'})", argument="grid")
    if formulation not in lmp.FORMULATIONS:
        raise ArgumentError(f"expected one of {lmp.FORMULATIONS}, found {formulation!r}", argument="formulation")
    if path not in lmp.PATHS:
        raise ArgumentError(f"expected one of {lmp.PATHS}, found {path!r}", argument="path")
    if evaluator not in EVALUATORS:
        raise ArgumentError(f"expected one of {EVALUATORS}, found {evaluator!r}", argument="evaluator")
    ex = parallel.current(execution)
    backend, scheduler = ex.backend, ex.scheduler
    P = len(grid)
    # A Riccati point costs about a millisecond: worker start-up (about 1.5 s) pays only for big grids.
    threshold = MIN_PARALLEL_POINTS if evaluator == "sdp" else MIN_PARALLEL_RICCATI_POINTS
    small = P < threshold and backend != "dask"
    jobs = ex.workers(tasks=P, small=small)
    bar = parallel.Progress(P, ex.shows_progress(long=P >= PROGRESS_MIN_POINTS),
                            label="lm-h2 grid", unit="points")
    t0 = time.perf_counter()
    if evaluator == "riccati":
        # Newton starts from the previous point's gains within a chunk: chunks of a fixed length,
        # whatever the number of workers, make every point's start, and so the artifact, the same
        # for every --jobs (one chunk per worker gave other starts, other last bits and, once, an
        # SDP fallback more).
        chunks = [c for c in np.array_split(np.arange(P), -(-P // RICCATI_CHAIN)) if c.size]
    else:
        chunks = parallel.split(P, jobs)
    results: list[ChunkResult] = []
    try:
        if jobs == 1:
            results = [evaluate_chunk(data, formulation, evaluator, k, grid.points[idx], None, False,
                                      solver_options, bar.advance, path) for k, idx in enumerate(chunks)]
            used_backend = "in-process"
        else:
            used_backend = backend
            results = _run_parallel(data, formulation, grid, chunks, solver_options, jobs, backend,
                                    scheduler, bar, path, evaluator)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    N = data.modes
    mode_costs = np.full((P, N), np.nan)
    inaccurate = np.zeros(P, bool)
    status = np.full(P, UNRESOLVED, dtype=object)
    evaluated_by = np.full(P, evaluator, dtype=object)
    fallbacks = 0
    for r in results:
        idx = chunks[r.index]
        mode_costs[idx] = r.costs
        inaccurate[idx] = r.inaccurate
        status[idx] = [e.status for e in r.evaluations]
        evaluated_by[idx] = [e.evaluator for e in r.evaluations]
        fallbacks += sum(e.fallback for e in r.evaluations)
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
        solver_path=next((r.path for r in results if r.path != "direct"), "direct"),
        evaluator=evaluator,
        status=status,
        evaluated_by=evaluated_by,
        fallbacks=fallbacks,
    )




def _run_parallel(data: lmp.LMData, formulation: str, grid: MetzlerGrid, chunks: list[np.ndarray],
                  solver_options: dict[str, Any] | None, jobs: int, backend: str, scheduler: str | None,
                  bar: parallel.Progress, path: str = "direct", evaluator: str = "sdp") -> list[ChunkResult]:
    tasks = [(data, formulation, evaluator, k, grid.points[idx], None, False, solver_options, None, path)
             for k, idx in enumerate(chunks)]
    return parallel.run_tasks(evaluate_chunk, tasks, jobs=jobs, backend=backend, scheduler=scheduler,
                              on_result=lambda k, r: bar.advance(len(chunks[k])))
