"""Searches over periodic schedules: every cyclic order (round robin), or Lyndon words by length.

:func:`best_round_robin` and :func:`best_periodic` share a :class:`SolutionCache` of periodic
Riccati solutions; the Lyndon-word enumeration counts before it builds; :func:`sequence_cycle`
reads the cycle of a coordinator's mode sequence (a seed) and :func:`required_members` the
members a network's schedule must serve.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from synth.errors import ArgumentError
from synth.linear import LinearModel
from synth.sampling import QuadraticCost
from synth.synthesis.schedules.modes import OPTIMAL, check_count, check_schedule, check_x0, mode_data, quadratic_form
from synth.synthesis.schedules.periodic import PeriodicSolution, periodic_split, split_modes

#: Modes up to which :func:`best_round_robin` enumerates every cyclic order ((N-1)! orders: 120 at 6).
ROUND_ROBIN_EXACT = 6
#: Largest ``exact_up_to`` accepted (9! = 362880 orders at 10 modes, solved one by one: hours).
ROUND_ROBIN_EXACT_LIMIT = 9
#: Cyclic orders the local search of :func:`best_round_robin` solves above ROUND_ROBIN_EXACT modes.
ROUND_ROBIN_BUDGET = 120
#: Seed of its random restarts.
ROUND_ROBIN_SEED = 0
#: Longest period any schedule search generates or accepts (Lyndon words, seeds).
MAX_PERIOD = 64
#: Most modes (symbols) of a schedule enumeration.
MAX_MODES = 64
#: Largest count budget accepted (schedules considered by one search).
MAX_BUDGET = 10**6
#: Words a budgeted enumeration may consider (solved or pruned unsolved) per schedule of its budget.
WORDS_PER_SOLVE = 20
#: Most words :func:`lyndon_words` returns as a list (the count is computed before anything is built).
MAX_LYNDON_LIST = 10**6


@dataclass(frozen=True, eq=False)
class ScheduleSearch:
    """Outcome of a search over periodic schedules.

    Attributes
    ----------
    schedule : tuple of int or None
        The best schedule, rotated so that it starts at the best phase
        (``None`` if none is stabilizing).
    cost : float
        Its cost from ``x0`` (``inf`` if none).
    solution : PeriodicSolution or None
        Periodic solution of ``schedule`` (phase 0 = the best start).
    evaluated : tuple of (tuple of int, float)
        Each schedule tried (canonical rotation) and its best cost over the start phases.
    pruned : int
        Schedules skipped without a Riccati solve (they leave an unstable mode unserved).
    infeasible : int
        Schedules tried and found non-stabilizing.
    method : str
        How the candidates were chosen: ``"exhaustive"`` (every cyclic order),
        ``"local search"`` (:func:`best_round_robin` above :data:`ROUND_ROBIN_EXACT` modes),
        ``"enumeration"`` (:func:`best_periodic`: Lyndon words by increasing length, then ``seeds``).
    complete_length : int
        Every schedule of least period ``<= complete_length`` was considered (0: none;
        :func:`best_periodic` only).
    longest : int
        The longest period considered (the partial length when a budget stopped the enumeration).
    considered : int
        Words considered by the enumeration (solved or pruned).
    stopped_by : str
        ``"complete"`` (every candidate considered), ``"max_length"``, ``"count budget"``,
        ``"time budget"`` or ``"order budget"`` (the local search).
    seeded : int
        Schedules of ``seeds`` evaluated beyond the enumeration (:func:`best_periodic`).
    """

    schedule: tuple[int, ...] | None
    cost: float
    solution: PeriodicSolution | None
    evaluated: tuple[tuple[tuple[int, ...], float], ...]
    pruned: int
    infeasible: int
    method: str = "exhaustive"
    complete_length: int = 0
    longest: int = 0
    considered: int = 0
    stopped_by: str = "complete"
    seeded: int = 0


def canonical_rotation(schedule: Sequence[int]) -> tuple[int, ...]:
    """The least rotation of ``schedule`` reduced to its least period (one key per periodic schedule)."""
    s = tuple(int(i) for i in schedule)
    L = len(s)
    for p in range(1, L + 1):
        if L % p == 0 and s == s[:p] * (L // p):
            s = s[:p]
            break
    return min(s[k:] + s[:k] for k in range(len(s)))


class SolutionCache:
    """Periodic Riccati solutions by schedule (canonical rotation), shared by the searches of one model.

    ``get(schedule)`` returns the solution of the canonical rotation (phases of that rotation),
    solving it once (:func:`periodic_riccati`, without ``x0``).  The searches of
    :func:`best_round_robin`, :func:`best_periodic` and :func:`rollout` of one network
    overlap (every cyclic order is a Lyndon word of length ``N``; a seed may repeat an
    enumerated word), so each schedule is solved once.
    """

    def __init__(self, A: Sequence[np.ndarray], B: Sequence[np.ndarray], costs: Sequence[QuadraticCost],
                 **options) -> None:
        self.A, self.B, self.costs, self.options = list(A), list(B), list(costs), options
        self._store: dict[tuple[int, ...], PeriodicSolution] = {}
        self.solves = 0
        self._d = mode_data(self.A, self.B, self.costs)
        self._parts = split_modes(self._d)

    def get(self, schedule: Sequence[int]) -> PeriodicSolution:
        key = canonical_rotation(schedule)
        sol = self._store.get(key)
        if sol is None:
            sol = periodic_split(self._d, self._parts, check_schedule(key, self._d.N), None, **self.options)
            self._store[key] = sol
            self.solves += 1
        return sol

    def __len__(self) -> int:
        return len(self._store)


def _rotated(sol: PeriodicSolution, ph: int, cost: float) -> PeriodicSolution:
    s = sol.schedule
    return PeriodicSolution(s[ph:] + s[:ph], OPTIMAL, sol.P[ph:] + sol.P[:ph], sol.K[ph:] + sol.K[:ph], cost,
                            sol.monodromy_radius, sol.residual, sol.cycles, sol.detail)


class _Best:
    """Running best of a search: each candidate solved (through the cache) and evaluated at every phase."""

    def __init__(self, cache: SolutionCache, x0: np.ndarray) -> None:
        self.cache, self.x0 = cache, x0
        self.cost, self.sol = math.inf, None
        self.evaluated: list[tuple[tuple[int, ...], float]] = []
        self.infeasible = 0
        self.seen: set[tuple[int, ...]] = set()

    def add(self, s: tuple[int, ...]) -> float:
        key = canonical_rotation(s)
        if key in self.seen:
            return next(c for w, c in self.evaluated if w == key)
        self.seen.add(key)
        sol = self.cache.get(key)
        if sol.status != OPTIMAL:
            self.infeasible += 1
            self.evaluated.append((key, math.inf))
            return math.inf
        vals = quadratic_form(self.x0, np.array(sol.P))
        ph = int(np.argmin(vals))
        c = float(vals[ph])
        self.evaluated.append((key, c))
        if c < self.cost:
            self.cost, self.sol = c, _rotated(sol, ph, c)
        return c

    def result(self, pruned: int = 0, **kw) -> ScheduleSearch:
        sched = None if self.sol is None else self.sol.schedule
        return ScheduleSearch(sched, self.cost, self.sol, tuple(self.evaluated), pruned, self.infeasible, **kw)


def lyndon_count(length: int, alphabet: int) -> int:
    """Number of Lyndon words of exactly ``length`` over ``alphabet`` symbols (Moebius inversion)."""
    def mobius(n: int) -> int:
        out, k = 1, 2
        while k * k <= n:
            if n % k == 0:
                n //= k
                if n % k == 0:
                    return 0
                out = -out
            k += 1
        return -out if n > 1 else out
    return sum(mobius(d) * alphabet ** (length // d) for d in range(1, length + 1) if length % d == 0) // length


def iter_lyndon_words(length: int, alphabet: int):
    """Lazily, the Lyndon words of exactly ``length`` symbols of ``0..alphabet-1`` (:func:`lyndon_words`).

    Memory ``O(length)`` whatever the count; ``length <= MAX_PERIOD``, ``alphabet <= MAX_MODES``.
    """
    length = check_count(length, "length", MAX_PERIOD)
    alphabet = check_count(alphabet, "alphabet", MAX_MODES)
    w = [-1]
    while w:
        w[-1] += 1
        if len(w) == length:
            yield tuple(w)
        m = len(w)
        while len(w) < length:
            w.append(w[len(w) - m])
        while w and w[-1] == alphabet - 1:
            w.pop()


def lyndon_words(length: int, alphabet: int) -> list[tuple[int, ...]]:
    """Aperiodic necklaces (Lyndon words) of exactly ``length`` symbols of ``0..alphabet-1``.

    Each periodic schedule of least period ``length`` is a rotation of exactly
    one of them (Duval's algorithm, J.-P. Duval, "Génération d'une section des
    classes de conjugaison et arbre des mots de Lyndon de longueur bornée",
    Theoret. Comput. Sci. 60, 1988).  The list is refused (``ArgumentError``
    naming ``length``) when it would hold more than :data:`MAX_LYNDON_LIST` words
    (counted first, :func:`lyndon_count`); :func:`iter_lyndon_words` generates them lazily.
    """
    length = check_count(length, "length", MAX_PERIOD)
    alphabet = check_count(alphabet, "alphabet", MAX_MODES)
    count = lyndon_count(length, alphabet)
    if count > MAX_LYNDON_LIST:
        raise ArgumentError(f"expected at most {MAX_LYNDON_LIST} words (MAX_LYNDON_LIST) but length {length} "
                            f"over {alphabet} symbols has {count}", argument="length")
    return list(iter_lyndon_words(length, alphabet))


def best_round_robin(
    A: Sequence[np.ndarray],
    B: Sequence[np.ndarray],
    costs: Sequence[QuadraticCost],
    x0: np.ndarray,
    *,
    exact_up_to: int = ROUND_ROBIN_EXACT,
    budget: int = ROUND_ROBIN_BUDGET,
    seed: int = ROUND_ROBIN_SEED,
    cache: SolutionCache | None = None,
    **options,
) -> ScheduleSearch:
    """The best round robin: every mode once per cycle, over cyclic orders and start phases.

    Up to ``exact_up_to`` modes, every cyclic order: the ``(N - 1)!`` orders starting
    with mode 0, generated lazily (``itertools.permutations``; 120 at ``N = 6``).  The
    reversed order is solved too: it is a different schedule and in general costs
    differently (the held inputs age in the opposite order).  Each order is solved once
    by :func:`periodic_riccati` and evaluated from each of its ``N`` phases.

    Above ``exact_up_to`` modes the orders are too many (``7! = 5040`` at 8), and a
    local search runs instead, at most ``budget`` orders solved: from the natural order
    ``0, 1, ..., N-1``, first-improvement moves of the 2-opt neighbourhood (reverse a
    segment) and the or-opt one (move one mode elsewhere) until no move improves, then
    restarts from random orders (``numpy.random.default_rng(seed)``) while the budget
    lasts (the classic local search of the travelling-salesman problem, S. Lin,
    B. W. Kernighan, Oper. Res. 21(2), 1973; orders here are costed by periodic
    Riccati).  Every order tried is in ``evaluated``; ``method`` and ``stopped_by``
    say which search ran and why it ended.

    ``options`` go to :func:`periodic_riccati` (or the ``cache``'s, when given).
    """
    d = mode_data(A, B, costs)
    x = check_x0(x0, d.n)
    exact_up_to = check_count(exact_up_to, "exact_up_to", ROUND_ROBIN_EXACT_LIMIT)
    budget = check_count(budget, "budget", MAX_BUDGET)
    cache = SolutionCache(A, B, costs, **options) if cache is None else cache
    best = _Best(cache, x)
    N = d.N
    if N <= exact_up_to:
        for p in itertools.permutations(range(1, N)):
            best.add((0,) + p)
        return best.result(method="exhaustive", considered=len(best.evaluated), stopped_by="complete",
                           longest=N, complete_length=0)
    rng = np.random.default_rng(seed)
    tried = 0

    def cost(order: tuple[int, ...]) -> float:
        nonlocal tried
        if canonical_rotation(order) not in best.seen:
            tried += 1
        return best.add(order)

    def neighbours(o: tuple[int, ...]):
        # positions 1..N-1 move (member o[0] stays first: a cyclic order up to rotation)
        for i in range(1, N - 1):
            for j in range(i + 1, N):
                yield o[:i] + o[i:j + 1][::-1] + o[j + 1:]
        for i in range(1, N):
            rest = o[:i] + o[i + 1:]
            for j in range(1, N):
                if j != i:
                    yield rest[:j] + (o[i],) + rest[j:]

    start = tuple(range(N))
    stopped = "order budget"
    orders = math.factorial(N - 1)
    while tried < budget:
        if len(best.seen) >= orders:
            stopped = "complete"
            break
        cur = start
        c = cost(cur)
        improved = True
        while improved and tried < budget:
            improved = False
            for nb in neighbours(cur):
                if tried >= budget:
                    break
                cn = cost(nb)
                if cn < c * (1 - 1e-12):
                    cur, c, improved = nb, cn, True
                    break
        start = (0,) + tuple(int(v) + 1 for v in rng.permutation(N - 1))
    return best.result(method="local search", considered=len(best.evaluated), stopped_by=stopped, longest=N)


def best_periodic(
    A: Sequence[np.ndarray],
    B: Sequence[np.ndarray],
    costs: Sequence[QuadraticCost],
    x0: np.ndarray,
    *,
    max_length: int | None = None,
    required: Sequence[int] = (),
    budget: int | None = None,
    seconds: float | None = None,
    seeds: Sequence[Sequence[int]] = (),
    cache: SolutionCache | None = None,
    **options,
) -> ScheduleSearch:
    """The best periodic schedule of least period ``<= max_length`` found within a budget.

    Enumerates the schedules up to rotation (Lyndon words, :func:`iter_lyndon_words`,
    lazily) by increasing length, solves each once by :func:`periodic_riccati` and
    evaluates every start phase (the ``L`` phase matrices of one solution).  A schedule
    that omits a mode of ``required`` is skipped unsolved (``pruned``); for a network,
    :func:`required_members` gives the members that cannot be left unserved.  The
    enumeration stops at ``max_length``, after ``budget`` schedules considered (solved or
    pruned: at most :data:`WORDS_PER_SOLVE` per budgeted solve), or after ``seconds``,
    whichever comes first (``stopped_by``, ``complete_length``: every schedule up to that
    period was considered; ``longest``).
    Then each schedule of ``seeds`` (any length up to :data:`MAX_PERIOD`: e.g. the cycle
    of a coordinator's closed-loop sequence) is evaluated as well (``seeded``), beyond the
    budget (each is one solve).

    Parameters
    ----------
    max_length : int, optional
        Longest period enumerated, ``1..MAX_PERIOD`` (default ``2 N``).
    budget : int, optional
        Most schedules solved by the enumeration, ``1..MAX_BUDGET`` (default no limit
        beyond ``max_length``).
    seconds : float, optional
        Wall-time budget of the enumeration (the result then depends on the machine).
    seeds : sequence of schedules
    cache : SolutionCache, optional
        Solutions shared with other searches of the same model.

    Raises
    ------
    ArgumentError
        A ``max_length`` or ``budget`` out of range (checked before anything is
        generated), a bad seed or required mode.
    """
    d = mode_data(A, B, costs)
    x = check_x0(x0, d.n)
    L = 2 * d.N if max_length is None else check_count(max_length, "max_length", MAX_PERIOD)
    if budget is not None:
        budget = check_count(budget, "budget", MAX_BUDGET)
    if seconds is not None and not (isinstance(seconds, (int, float)) and seconds > 0):
        raise ArgumentError(f"expected a positive number of seconds but found {seconds!r}", argument="seconds")
    if d.N > MAX_MODES:
        raise ArgumentError(f"expected at most {MAX_MODES} modes but found {d.N}", argument="A")
    req = set(check_schedule(required, d.N, "required")) if len(required) else set()
    sds = [check_schedule(s, d.N, f"seeds[{k}]") for k, s in enumerate(seeds)]
    for k, s in enumerate(sds):
        if len(s) > MAX_PERIOD:
            raise ArgumentError(f"expected at most {MAX_PERIOD} modes (MAX_PERIOD) but found {len(s)}",
                                argument=f"seeds[{k}]")
    cache = SolutionCache(A, B, costs, **options) if cache is None else cache
    best = _Best(cache, x)
    t0 = time.perf_counter()
    considered = pruned = complete = longest = 0
    words_cap = None if budget is None else WORDS_PER_SOLVE * budget + sum(
        lyndon_count(k, d.N) for k in range(1, min(len(req), L + 1)))
    stopped = "max_length"
    done = False
    for length in range(1, L + 1):
        longest = length
        if length < len(req):
            # no word this short holds every required mode: counted as pruned, none generated
            count = lyndon_count(length, d.N)
            considered += count
            pruned += count
            complete = length
            continue
        for w in iter_lyndon_words(length, d.N):
            if budget is not None and (len(best.evaluated) >= budget or considered >= words_cap):
                stopped, done = "count budget", True
                break
            if seconds is not None and time.perf_counter() - t0 > seconds:
                stopped, done = "time budget", True
                break
            considered += 1
            if not req <= set(w):
                pruned += 1
                continue
            best.add(w)
        if done:
            break
        complete = length
    if not done and complete == L:
        stopped = "max_length"
    seeded = 0
    for s in sds:
        key = canonical_rotation(s)
        if key in best.seen or not req <= set(key):
            continue
        seeded += 1
        best.add(key)
    return best.result(pruned, method="enumeration", complete_length=complete, longest=longest,
                       considered=considered, stopped_by=stopped, seeded=seeded)


def sequence_cycle(modes: Sequence[int], *, max_period: int = MAX_PERIOD, repeats: int = 3) -> tuple[int, ...] | None:
    """The cycle a mode sequence settles into: the shortest ``p <= max_period`` with the last
    ``repeats * p`` entries ``p``-periodic, its last ``p`` entries (``None`` if none)."""
    s = [int(i) for i in modes]
    for p in range(1, max_period + 1):
        span = repeats * p
        if span > len(s):
            break
        tail = s[-span:]
        if all(tail[k] == tail[k + p] for k in range(span - p)):
            return tuple(tail[-p:])
    return None


def required_members(sampled: Sequence[LinearModel], costs: Sequence[QuadraticCost]) -> tuple[int, ...]:
    """Members that every stabilizing schedule of a network must serve.

    Between its slots a member's input is held, and a member never served
    keeps ``v_m`` forever: an eigenvalue 1 of the augmented system that no
    input reaches.  The schedule then has no stabilizing periodic solution as
    soon as that eigenvalue is seen by the cost (the member's sampled cost
    ``Wd_m`` depends on ``v_m``: always, unless ``F_m = 0`` and ``v_m`` does not
    reach the penalized states) or the member's plant ``Ad_m`` is itself not
    Schur.  Those members are returned (the argument ``required`` of
    :func:`best_periodic`).

    Parameters
    ----------
    sampled : sequence of LinearModel
        ``(Ad_m, Bd_m)`` (``NetworkModel.sampled``).
    costs : sequence of QuadraticCost
        ``Wd_m`` (``NetworkModel.member_costs``).
    """
    if len(sampled) != len(costs):
        raise ArgumentError(f"expected one cost per member but found {len(costs)} for {len(sampled)}",
                            argument="costs")
    out = []
    for m, (mod, c) in enumerate(zip(sampled, costs)):
        unstable = np.abs(np.linalg.eigvals(mod.A)).max() >= 1.0
        if unstable or np.abs(c.R).max() > 0.0 or np.abs(c.N).max() > 0.0:
            out.append(m)
    return tuple(out)
