"""A search over Metzler matrices for the Lyapunov-Metzler H2 design, in place of the grid.

The guaranteed cost at a Metzler matrix ``Pi`` is ``f(Pi) = min_k c_k(Pi)`` with
``c_k(Pi) = x0' P_k(Pi) x0`` and ``P(Pi)`` the stabilizing solution of the coupled
Riccati equations (:mod:`synth.problems.coupled_riccati`).  Each ``c_k`` is smooth
where the conditions are feasible, and its gradient with respect to every
``pi_ji`` costs one adjoint solve of the same fixed point
(:func:`~synth.problems.coupled_riccati.coupled_riccati_gradient`).  ``f`` is not
convex: on seeded random plants with conflicting outputs the step-0.1 grid has
many grid-local minima (plateaus where one mode alone is optimal, valleys along
the boundary of the simplices), and the best point is often on that boundary
(IP02: the corner ``(p, q) = (0, 0)``).  Minimizing ``f`` is minimizing each
``c_k`` and keeping the least, so the search works on the smooth ``c_k``.

The domain is a product over the columns of ``Pi``: in discrete time each column
on the probability simplex, in continuous time each column's off-diagonal rates
in ``[0, max]`` (the diagonal their negated sum).  Every column has ``N``
*states*: discrete ``e_j`` (go to mode ``j``), continuous ``0`` (stay) or
``max e_j`` (leave for mode ``j``).  The search:

1. **Cover** (one parallel batch): the combinations of column states, the
   decoupled point first (``Pi = I`` / ``Pi = 0``: the single-mode designs, so
   the search never ends above the best single mode), then the cyclic
   permutations, then the others in a seeded order; all ``N^N`` of them up to
   :data:`COVER_CAP` (``N = 2``: 4 points, ``N = 3``: 27); in continuous time then a probe :data:`PROBE`
   of the way out of the decoupled point along each column towards each other
   state (``N (N - 1)`` points), where a mode starting to hand over changes its
   cost fastest: on a plant of the table-4 family a valley at ``(p, q) = (0, 0.8)``
   of ``[0, 4]^2`` (the grid's best) was missed by the edge models from the
   corners alone (1.4 % above).
2. **Edges**: along a segment between two evaluated points that differ in one
   column, each ``c_k`` and its directional derivative are known at both ends;
   the cubic Hermite interpolant predicts an interior minimum.  The lowest
   predictions are evaluated (in batches), each once (:data:`EDGE_REFINE`).  Up
   to :data:`EDGE_SHARE` of the budget left after the cover goes here.
3. **Descents**: spectral projected gradient (Birgin, Martinez, Raydan 2000:
   Barzilai-Borwein step, projection on the product of simplices / boxes,
   Armijo backtracking with quadratic interpolation) on ``c_k``, from the best
   evaluated point of each mode, then from the next best points not near a
   previous start (multistart) while their cost is within :data:`START_GAP` of
   the best; several descents advance together when candidates are evaluated in
   parallel batches.  A descent stops at a first-order stationary point (the
   predicted decrease of a projected step below ``tol`` relative) or when its
   steps stop shrinking the cost by ``tol``.

Every candidate is first screened by necessary conditions that cost no solve
(:meth:`~synth.problems.coupled_riccati.CoupledRiccatiProblem.necessary_condition`:
an uncontrollable eigenvalue with ``pi_ii |lambda|^2 >= 1``, a coupled operator
without inputs of spectral radius ``>= 1``); a pruned candidate is recorded, not
evaluated.  Candidates are evaluated by :func:`synth.synthesis.grid.evaluate_chunk`
(Riccati with the per-point SDP fallback, or the SDPs), in batches through
:func:`synth.parallel.run_tasks`: in this process, with joblib, or on a
``dask.distributed`` cluster (one local cluster for the whole search, or a
running scheduler).  Newton starts at each candidate from the gains of the
nearest evaluated point.

What is proven and what is heuristic: every cost the search reports is
certified at its Metzler matrix (as on the grid); which matrices are tried, and
when to stop, are heuristics: the search may miss the grid's best point (and it
can go below it, off the lattice).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from synth import parallel, tolerances
from synth.errors import ArgumentError
from synth.problems import lyapunov_metzler as lmp
from synth.synthesis import grid as gridmod

#: Default budget (Metzler matrices evaluated): 10 % of the 121-point step-0.1 grid for two
#: modes, 3 % of the 3375-point step-1/4 grid for three modes and more.
DEFAULT_BUDGET_TWO = 12
DEFAULT_BUDGET = 100
#: At most this many combinations of column states in the cover.
COVER_CAP = 64
#: Modes ``N`` whose ``N^N`` vertex combinations the cover lists and permutes (up to 6 modes);
#: above, it draws them at random.
COVER_ENUMERATE = 50_000
#: Share of the budget left after the cover that the edge models may use.
EDGE_SHARE = 0.5
#: How far out of the decoupled point the cover's probes go, as a fraction of a column's range.
PROBE = 0.2
#: Whether an edge evaluation splits its segment into two new models.  Off: each edge model is
#: evaluated once and the descents refine (on the scratch families of benchmarks/search.py the
#: repeated splits crept along one edge by small gains and missed valleys on other edges: 97.9 %
#: of 140 N = 2 plants within 1e-3 with splitting, 99.3 % without, and fewer evaluations).
EDGE_REFINE = False
#: A new descent starts only from a point whose cost is within this relative gap of the best.
START_GAP = 0.25
#: A new descent starts only from a point at least this far (max-norm, relative to the scale)
#: from every point a descent of the same mode passed through.
START_SEPARATION = 0.05
#: Armijo constant of the backtracking line search.
ARMIJO = 1e-4
#: The lattice a search result is compared with in the summary: step 0.1 (N = 2), 1/4 (N >= 3).
REFERENCE_STEP_TWO = 0.1
REFERENCE_STEP = 0.25
#: Phases, as recorded per evaluation.
PHASES = ("cover", "edge", "descent")
#: Stopping reasons.
STOP_BUDGET = "budget"
STOP_CONVERGED = "converged"
STOP_NO_FEASIBLE = "no feasible point"


@dataclass(frozen=True)
class SearchOptions:
    """Options of :func:`search_metzler` (the ``[design.search]`` table).

    Attributes
    ----------
    budget : int, optional
        Most Metzler matrices evaluated; default :data:`DEFAULT_BUDGET_TWO` (two
        modes) or :data:`DEFAULT_BUDGET`.
    starts : int, optional
        Most descents started (default: as many as the budget and
        :data:`START_GAP` allow).
    seed : int
        Seed of the order of the cover's column-state combinations beyond the
        decoupled point and the cyclic permutations (matters when ``N^N``
        exceeds :data:`COVER_CAP` or the budget).
    tol : float
        Relative decrease under which a descent stops, and the least relative
        improvement an edge model must predict.
    batch : int, optional
        Candidates evaluated together (default: the number of workers).
    """

    budget: int | None = None
    starts: int | None = None
    seed: int = 0
    tol: float = 1e-4
    batch: int | None = None


@dataclass(frozen=True, eq=False)
class SearchResult:
    """Outcome of :func:`search_metzler`.

    Attributes
    ----------
    evaluations : tuple of PointEvaluation
        Every evaluated Metzler matrix, in order, with its status and cost
        (:class:`synth.synthesis.grid.PointEvaluation`).
    phases : tuple of str
        Per evaluation: ``"cover"``, ``"edge"`` or ``"descent"``.
    pruned : tuple of (ndarray, str)
        Candidates rejected by a necessary condition without a solve, with the reason.
    best : int or None
        Index of the least certified cost in ``evaluations``.
    best_mode : int or None
        The objective mode attaining it.
    solves : int
        SDP solves (fallbacks, or every point with the SDP evaluator).
    stopped : str
        ``"budget"``, ``"converged"`` or ``"no feasible point"``.
    budget : int
    descents : int
        Descents started.
    wall_time : float
    jobs : int
    backend : str
    evaluator : str
    discrete : bool
    modes : int
    max : float or None
        Continuous time: the largest rate.
    options : SearchOptions
    solver_path : str
    """

    evaluations: tuple[gridmod.PointEvaluation, ...]
    phases: tuple[str, ...]
    pruned: tuple[tuple[np.ndarray, str], ...]
    best: int | None
    best_mode: int | None
    solves: int
    stopped: str
    budget: int
    descents: int
    wall_time: float
    jobs: int
    backend: str
    evaluator: str
    discrete: bool
    modes: int
    max: float | None
    options: SearchOptions = field(default_factory=SearchOptions)
    solver_path: str = "direct"

    @property
    def costs(self) -> np.ndarray:
        """Certified guaranteed cost per evaluation (NaN where none)."""
        return np.array([e.cost for e in self.evaluations])

    @property
    def best_metzler(self) -> np.ndarray | None:
        return None if self.best is None else self.evaluations[self.best].metzler

    @property
    def best_cost(self) -> float | None:
        return None if self.best is None else self.evaluations[self.best].cost

    def ranked(self) -> list[int]:
        """Indices of the feasible evaluations, least cost first."""
        c = self.costs
        return [int(k) for k in np.argsort(np.where(np.isfinite(c), c, np.inf), kind="stable")
                if np.isfinite(c[k])]

    def on_lattice(self, step: float | None = None) -> bool | None:
        """Whether the chosen ``Pi`` lies on the grid of ``step`` (default the reference lattice)."""
        if self.best is None:
            return None
        h = step if step is not None else (REFERENCE_STEP_TWO if self.modes == 2 else REFERENCE_STEP)
        Pi = self.best_metzler
        vals = Pi if self.discrete else Pi[~np.eye(self.modes, dtype=bool)]
        top = 1.0 if self.discrete else float(self.max)
        on = np.isclose(vals / h, np.round(vals / h), atol=1e-9) | np.isclose(vals, top, atol=1e-9)
        return bool(np.all(on))


def default_budget(modes: int) -> int:
    """:data:`DEFAULT_BUDGET_TWO` for two modes, :data:`DEFAULT_BUDGET` otherwise."""
    return DEFAULT_BUDGET_TWO if modes == 2 else DEFAULT_BUDGET


def check_options(options: Any) -> SearchOptions:
    """Validate :class:`SearchOptions` (``ArgumentError`` naming ``search.<field>``)."""
    if options is None:
        return SearchOptions()
    if not isinstance(options, SearchOptions):
        raise ArgumentError(f"expected SearchOptions, found {type(options).__name__}", argument="search")

    def count(v, name, low):
        if v is None:
            return
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
            raise ArgumentError(f"expected an integer >= {low}, found {v!r}", argument=f"search.{name}")

    count(options.budget, "budget", 1)
    count(options.starts, "starts", 0)
    count(options.batch, "batch", 1)
    if isinstance(options.seed, bool) or not isinstance(options.seed, (int, np.integer)) or options.seed < 0:
        raise ArgumentError(f"expected an integer >= 0, found {options.seed!r}", argument="search.seed")
    tol = options.tol
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not (0 < tol < 1):
        raise ArgumentError(f"expected a number in (0, 1), found {tol!r}", argument="search.tol")
    return options


# --- the domain ---------------------------------------------------------------------------------


def _project_simplex(v: np.ndarray) -> np.ndarray:
    """Euclidean projection on the probability simplex (sort-based; shift-invariant, so shifted first)."""
    v = v - v.max()
    u = np.sort(v)[::-1]
    css = np.cumsum(u) - 1.0
    k = np.arange(1, len(v) + 1)
    rho = np.nonzero(u - css / k > 0)[0]
    r = rho[-1] if rho.size else 0
    return np.maximum(v - css[r] / (r + 1), 0.0)


class _Space:
    """The product of the columns' domains (module docstring); points ``X`` are ``N x N`` arrays."""

    def __init__(self, modes: int, discrete: bool, vmax: float | None):
        self.N, self.discrete, self.vmax = modes, discrete, vmax
        self.scale = 1.0 if discrete else float(vmax)
        self.off = ~np.eye(modes, dtype=bool)

    def metzler(self, X: np.ndarray) -> np.ndarray:
        if self.discrete:
            P = np.clip(X, 0.0, None)
            return P / P.sum(axis=0, keepdims=True)
        P = np.where(self.off, np.clip(X, 0.0, self.vmax), 0.0)
        return P - np.diag(P.sum(axis=0)) + 0.0

    def project(self, X: np.ndarray) -> np.ndarray:
        if self.discrete:
            return np.column_stack([_project_simplex(X[:, i]) for i in range(self.N)])
        return np.where(self.off, np.clip(X, 0.0, self.vmax), 0.0)

    def tangent(self, G: np.ndarray) -> np.ndarray:
        """Gradient in ``X`` from the gradient in the entries of ``Pi`` varied alone."""
        if self.discrete:
            return np.array(G, float)
        H = G - np.diag(G)[None, :]
        return np.where(self.off, H, 0.0)

    def state(self, i: int, j: int) -> np.ndarray:
        """Column ``i`` in its state ``j``: go to (discrete) / leave for (continuous) mode ``j``."""
        c = np.zeros(self.N)
        if self.discrete:
            c[j] = 1.0
        elif j != i:
            c[j] = self.vmax
        return c

    def cover(self, seed: int, cap: int) -> list[np.ndarray]:
        N = self.N
        first = [tuple((i + s) % N for i in range(N)) for s in range(N)]  # decoupled, cyclic permutations
        if N ** N <= COVER_ENUMERATE:
            combos = list(itertools.product(range(N), repeat=N))
            rest = [c for c in combos if c not in first]
            order = np.random.default_rng(seed).permutation(len(rest)) if rest else []
            chosen = first + [rest[k] for k in order[:cap]]
        else:
            # N^N vertices (8 modes: 16.7 million) are not listed: uniform draws without repetition.
            rng = np.random.default_rng(seed)
            seen = set(first)
            chosen = list(first)
            while len(chosen) < cap:
                c = tuple(int(j) for j in rng.integers(0, N, N))
                if c not in seen:
                    seen.add(c)
                    chosen.append(c)
        out = []
        for combo in chosen[:cap]:
            out.append(np.column_stack([self.state(i, j) for i, j in enumerate(combo)]))
        # Continuous time: probes a short way out of the decoupled point Pi = 0 along each column:
        # there the cost of a mode that starts to hand over changes fastest (not cubic along the
        # edge), and a valley next to it is missed by the edge models otherwise.  (In discrete time
        # the probes only took budget from the descents: 2 of 20 table-4 plants ended 0.1 % and
        # 0.7 % above the grid with them, none without.)
        base = out[0]
        for i in range(N if not self.discrete else 0):
            for j in range(N):
                if len(out) >= cap or j == i:
                    continue
                X = base.copy()
                X[:, i] = (1 - PROBE) * base[:, i] + PROBE * self.state(i, j)
                out.append(X)
        return out


# --- one-dimensional models -----------------------------------------------------------------------


def hermite_minimum(c0: float, d0: float, c1: float, d1: float) -> tuple[float, float]:
    """Minimum over ``t`` in ``[0, 1]`` of the cubic with ``c(0), c'(0), c(1), c'(1)`` given.

    Returns ``(t, c(t))``.
    """
    a = 2.0 * (c0 - c1) + d0 + d1
    b = 3.0 * (c1 - c0) - 2.0 * d0 - d1
    cands = [0.0, 1.0]
    if abs(a) > 1e-14 * (abs(b) + abs(d0) + 1e-300):
        disc = b * b - 3.0 * a * d0
        if disc >= 0:
            r = math.sqrt(disc)
            cands += [t for t in ((-b + r) / (3 * a), (-b - r) / (3 * a)) if 0 < t < 1]
    elif b > 0:
        t = -d0 / (2 * b)
        if 0 < t < 1:
            cands.append(t)
    vals = [((a * t + b) * t + d0) * t + c0 for t in cands]
    k = int(np.argmin(vals))
    return cands[k], float(vals[k])


# --- the driver -------------------------------------------------------------------------------------


@dataclass
class _Point:
    X: np.ndarray
    ev: gridmod.PointEvaluation
    grads: list[np.ndarray] | None  # per mode, in X coordinates


@dataclass
class _Descent:
    k: int
    point: _Point
    prev_X: np.ndarray | None = None
    prev_g: np.ndarray | None = None
    # line search state
    direction: np.ndarray | None = None
    slope: float = 0.0
    lam: float = 1.0
    done: bool = False
    path: list[np.ndarray] = field(default_factory=list)

    @property
    def cost(self) -> float:
        return float(self.point.ev.mode_costs[self.k])


class _Search:
    def __init__(self, data: lmp.LMData, space: _Space, options: SearchOptions, budget: int, evaluator: str,
                 formulation: str, jobs: int, backend: str, scheduler: str | None, bar: parallel.Progress,
                 solver_options: dict[str, Any] | None):
        self.data, self.sp, self.opt, self.budget = data, space, options, budget
        self.evaluator, self.formulation = evaluator, formulation
        self.jobs, self.backend, self.scheduler, self.bar = jobs, backend, scheduler, bar
        self.solver_options = solver_options
        self.points: list[_Point] = []
        self.phases: list[str] = []
        self.pruned: list[tuple[np.ndarray, str]] = []
        self.batch = max(1, options.batch or jobs)
        self.descents: list[_Descent] = []
        self.started = 0
        self.prob = gridmod.riccati_problem(data)
        self.paths: set[str] = set()

    # -- evaluation ----------------------------------------------------------------------------------
    def left(self) -> int:
        return self.budget - len(self.points)

    def find(self, X: np.ndarray) -> _Point | None:
        tol = tolerances.SAME_POINT * self.sp.scale
        for p in self.points:
            if np.abs(p.X - X).max() <= tol:
                return p
        return None

    def nearest_gains(self, X: np.ndarray):
        best, dist = None, np.inf
        for p in self.points:
            if p.ev.status == gridmod.FEASIBLE and p.ev.gains:
                d = float(np.abs(p.X - X).max())
                if d < dist:
                    best, dist = p.ev.gains, d
        return best

    def evaluate(self, Xs: list[np.ndarray], phase: str) -> list[_Point | None]:
        """Evaluate candidates (deduplicated, pruned, within the budget); ``None`` where not evaluated."""
        out: list[_Point | None] = [None] * len(Xs)
        todo: list[tuple[int, np.ndarray, np.ndarray]] = []
        for a, X in enumerate(Xs):
            X = self.sp.project(X)
            old = self.find(X)
            if old is not None:
                out[a] = old
                continue
            if any(np.abs(Y - X).max() <= tolerances.SAME_POINT * self.sp.scale for _, Y, _ in todo):
                continue
            Pi = self.sp.metzler(X)
            why = self.prob.necessary_condition(Pi)
            if why is not None:
                self.pruned.append((Pi, why))
                continue
            if len(self.points) + len(todo) >= self.budget:
                break
            todo.append((a, X, Pi))
        if not todo:
            return out
        starts = [self.nearest_gains(X) for _, X, _ in todo]
        pis = np.array([Pi for _, _, Pi in todo])
        chunks = parallel.split(len(todo), self.jobs, chunks_per_job=1)
        if self.jobs <= 1 and self.backend != "dask":
            res = [gridmod.evaluate_chunk(self.data, self.formulation, self.evaluator, 0, pis, starts, True,
                                          self.solver_options)]
            chunks = [np.arange(len(todo))]
        else:
            tasks = [(self.data, self.formulation, self.evaluator, c, pis[idx], [starts[i] for i in idx], True,
                      self.solver_options) for c, idx in enumerate(chunks)]
            res = parallel.run_tasks(gridmod.evaluate_chunk, tasks, jobs=self.jobs, backend=self.backend,
                                     scheduler=self.scheduler)
        for r in res:
            self.paths.add(r.path)
            for i, ev in zip(chunks[r.index], r.evaluations):
                a, X, _ = todo[i]
                grads = None
                if ev.gradients is not None and np.all(np.isfinite(ev.gradients)):
                    grads = [self.sp.tangent(G) for G in ev.gradients]
                p = _Point(X, ev, grads)
                self.points.append(p)
                self.phases.append(phase)
                out[a] = p
                self.bar.advance()
        return out

    def best_cost(self, k: int | None = None) -> float:
        vals = [p.ev.cost if k is None else p.ev.mode_costs[k] for p in self.points]
        vals = [v for v in vals if np.isfinite(v)]
        return min(vals) if vals else math.inf

    # -- phases ----------------------------------------------------------------------------------------
    def run(self) -> str:
        cover = self.sp.cover(self.opt.seed, min(COVER_CAP, self.budget))
        self.evaluate(cover, "cover")
        if not any(p.ev.status == gridmod.FEASIBLE for p in self.points):
            return STOP_NO_FEASIBLE if self.left() > 0 else STOP_BUDGET
        self.edges(int(EDGE_SHARE * self.left()))
        if self.left() <= 0:
            return STOP_BUDGET
        return self.descend()

    def segment_models(self, pa: _Point, pb: _Point, modes=None) -> list[tuple[float, float, int]]:
        """Predicted interior minima ``(value, t, k)`` of the cubic models along ``pa -> pb``."""
        out = []
        if pa.grads is None or pb.grads is None:
            return out
        D = pb.X - pa.X
        if np.abs(D).max() < 2 * tolerances.SEARCH_STEP * self.sp.scale:
            return out
        for k in range(self.sp.N) if modes is None else modes:
            c0, c1 = pa.ev.mode_costs[k], pb.ev.mode_costs[k]
            if not (np.isfinite(c0) and np.isfinite(c1)):
                continue
            d0, d1 = float(np.sum(pa.grads[k] * D)), float(np.sum(pb.grads[k] * D))
            t, v = hermite_minimum(c0, d0, c1, d1)
            if 0 < t < 1 and v < min(c0, c1) * (1 - self.opt.tol):
                out.append((v, t, k))
        return out

    def edges(self, share: int) -> None:
        N = self.sp.N
        queue: list[tuple[float, int, _Point, _Point, float]] = []
        feas = [p for p in self.points if p.grads is not None]
        for a, b in itertools.combinations(range(len(feas)), 2):
            pa, pb = feas[a], feas[b]
            cols = [i for i in range(N) if np.abs(pa.X[:, i] - pb.X[:, i]).max() > 0]
            if len(cols) == 1:
                queue += [(v, k, pa, pb, t) for v, t, k in self.segment_models(pa, pb)]
        used = 0
        while queue and used < share and self.left() > 0:
            queue.sort(key=lambda q: q[0])
            take, rest, seen = [], [], []
            for q in queue:
                X = q[2].X + q[4] * (q[3].X - q[2].X)
                if len(take) < min(self.batch, share - used) and not any(
                        np.abs(X - Y).max() < tolerances.SEARCH_STEP * self.sp.scale for Y in seen):
                    take.append(q)
                    seen.append(X)
                else:
                    rest.append(q)
            queue = rest
            pts = self.evaluate(seen, "edge")
            used += len(take)
            for (v, k, pa, pb, t), p in zip(take, pts):
                if not EDGE_REFINE or p is None or not np.isfinite(p.ev.mode_costs[k]):
                    continue
                for qa, qb in ((pa, p), (p, pb)):
                    queue += [(v2, k, qa, qb, t2) for v2, t2, _ in self.segment_models(qa, qb, [k])]

    def new_descent(self) -> _Descent | None:
        if self.opt.starts is not None and self.started >= self.opt.starts:
            return None
        best = self.best_cost()
        sep = START_SEPARATION * self.sp.scale
        cands = []
        for p in self.points:
            if p.grads is None:
                continue
            for k in range(self.sp.N):
                c = p.ev.mode_costs[k]
                if not np.isfinite(c) or c > best * (1 + START_GAP):
                    continue
                if any(d.k == k and any(np.abs(p.X - Y).max() < sep for Y in d.path) for d in self.descents):
                    continue
                cands.append((c, k, p))
        if not cands:
            return None
        c, k, p = min(cands, key=lambda t: t[0])
        d = _Descent(k, p, path=[p.X])
        self.descents.append(d)
        self.started += 1
        return d

    def propose(self, d: _Descent) -> np.ndarray | None:
        """The next trial point of descent ``d`` (a new projected step or a backtrack), or ``None`` if done."""
        sc = self.sp.scale
        if d.direction is not None:  # backtracking
            if d.lam * np.abs(d.direction).max() < tolerances.SEARCH_STEP * sc:
                d.done = True
                return None
            return d.point.X + d.lam * d.direction
        X, g = d.point.X, d.point.grads[d.k]
        if not np.all(np.isfinite(g)) or np.abs(g).max() == 0:
            d.done = True
            return None
        eps = 1e-6 * sc / np.abs(g).max()
        pg = (self.sp.project(X - eps * g) - X) / eps  # -g in the tangent cone
        top = np.abs(pg).max()
        if top == 0:
            d.done = True
            return None
        t = 0.25 * sc / top
        if d.prev_X is not None:
            s = (X - d.prev_X).ravel()
            y = (g - d.prev_g).ravel()
            sy = float(s @ y)
            if sy > 0:
                t = float(s @ s) / sy
        t = min(t, 2.0 * sc / top)
        D = self.sp.project(X - t * g) - X
        slope = float(np.sum(g * D))
        if -slope < self.opt.tol * d.cost or np.abs(D).max() < tolerances.SEARCH_STEP * sc:
            d.done = True
            return None
        d.direction, d.slope, d.lam = D, slope, 1.0
        return X + D

    def accept(self, d: _Descent, p: _Point | None) -> None:
        """Armijo test of the trial ``p`` of descent ``d``; quadratic-interpolation backtracking otherwise."""
        c0 = d.cost
        c = math.inf if p is None else float(p.ev.mode_costs[d.k])
        if p is not None and np.isfinite(c) and c <= c0 + ARMIJO * d.lam * d.slope and p.grads is not None:
            d.prev_X, d.prev_g = d.point.X, d.point.grads[d.k]
            d.point = p
            d.path.append(p.X)
            d.direction = None
            if (c0 - c) < self.opt.tol * c0:
                d.done = True
            return
        lam = d.lam
        denom = 2.0 * (c - c0 - lam * d.slope)
        new = -d.slope * lam * lam / denom if np.isfinite(c) and denom > 0 else lam / 4
        d.lam = min(max(new, lam / 10), lam / 2)

    def descend(self) -> str:
        while self.left() > 0:
            active = [d for d in self.descents if not d.done]
            while len(active) < self.batch:
                d = self.new_descent()
                if d is None:
                    break
                active.append(d)
            if not active:
                return STOP_CONVERGED
            trials = []
            for d in sorted(active, key=lambda d: d.cost)[: self.batch]:
                X = self.propose(d)
                if X is not None:
                    trials.append((d, X))
            if not trials:
                continue
            pts = self.evaluate([X for _, X in trials], "descent")
            for (d, X), p in zip(trials, pts):
                if p is None and self.left() <= 0:
                    break
                self.accept(d, p)
        return STOP_BUDGET


def search_metzler(
    data: lmp.LMData,
    *,
    max: float | None = None,
    options: SearchOptions | None = None,
    evaluator: str = "riccati",
    formulation: str = "compact",
    solver_options: dict[str, Any] | None = None,
    execution: parallel.Execution | None = None,
) -> SearchResult:
    """Search the Metzler matrix of least guaranteed cost (module docstring).

    Parameters
    ----------
    data : LMData
        From :func:`synth.problems.lyapunov_metzler.lm_data`.
    max : float, optional
        Continuous time only, required there: the largest rate ``pi_ji``.
    options : SearchOptions, optional
    evaluator : {"riccati", "sdp"}
        How each candidate is evaluated (:mod:`synth.synthesis.grid`).  The
        search uses the Riccati gradients; with ``"sdp"`` (no gradients) it
        evaluates the cover only.
    formulation : {"compact", "printed", "text"}
        Of the SDPs.
    solver_options : dict, optional
        Clarabel settings of the SDP solves.
    execution : synth.parallel.Execution, optional
        How the batches run (``None``: :func:`synth.parallel.current`).  ``jobs``: the
        workers evaluating a batch, ``None`` meaning 1 here (a candidate takes about a
        millisecond) unless on dask; on dask without a ``scheduler``, one local cluster of
        ``jobs`` workers for the whole search; ``progress=None``: no progress line.

    Returns
    -------
    SearchResult

    Raises
    ------
    ArgumentError
        Bad options (``search.budget``, ...), ``max`` missing or given in discrete
        time, an unknown evaluator or backend.
    """
    t0 = time.perf_counter()
    opt = check_options(options)
    N = data.modes
    if data.discrete:
        if max is not None:
            raise ArgumentError("max applies to continuous-time designs only (discrete: columns on the "
                                "simplex)", argument="max")
    else:
        if max is None:
            raise ArgumentError("a continuous-time search needs max (the largest rate pi_ji)", argument="max")
        try:
            max = float(max)
        except (TypeError, ValueError):
            raise ArgumentError(f"expected a number > 0, found {max!r}", argument="max") from None
        if not (math.isfinite(max) and max > 0):
            raise ArgumentError(f"expected a number > 0, found {max!r}", argument="max")
    if evaluator not in gridmod.EVALUATORS:
        raise ArgumentError(f"expected one of {gridmod.EVALUATORS}, found {evaluator!r}", argument="evaluator")
    if formulation not in lmp.FORMULATIONS:
        raise ArgumentError(f"expected one of {lmp.FORMULATIONS}, found {formulation!r}",
                            argument="formulation")
    ex = parallel.current(execution)
    backend, scheduler = ex.backend, ex.scheduler
    budget = opt.budget or default_budget(N)
    jobs = ex.workers(tasks=budget, small=backend != "dask")
    bar = parallel.Progress(budget, ex.shows_progress(long=False), label="lm-h2 search",
                            unit="evaluations")
    space = _Space(N, data.discrete, max)
    used_backend = "in-process" if jobs <= 1 and backend != "dask" else backend
    try:
        if backend == "dask" and scheduler is None:
            # One local cluster for the whole search; every batch connects to it.
            with parallel.dask_client(None, jobs) as client:
                s = _Search(data, space, opt, budget, evaluator, formulation, jobs, backend,
                            client.scheduler.address, bar, solver_options)
                stopped = s.run()
        else:
            s = _Search(data, space, opt, budget, evaluator, formulation, jobs, backend, scheduler, bar,
                        solver_options)
            stopped = s.run()
    finally:
        bar.close()
    evs = tuple(p.ev for p in s.points)
    costs = np.array([e.cost for e in evs]) if evs else np.zeros(0)
    best = best_mode = None
    if np.isfinite(costs).any():
        best = int(np.nanargmin(np.where(np.isfinite(costs), costs, np.inf)))
        best_mode = evs[best].objective_mode
    return SearchResult(
        evaluations=evs, phases=tuple(s.phases), pruned=tuple(s.pruned), best=best, best_mode=best_mode,
        solves=sum(e.sdp_solves for e in evs), stopped=stopped, budget=budget, descents=s.started,
        wall_time=time.perf_counter() - t0, jobs=jobs, backend=used_backend, evaluator=evaluator,
        discrete=data.discrete, modes=N, max=max, options=opt,
        solver_path=next((p for p in sorted(s.paths) if p != "direct"), "direct"))
