"""Reference costs of a discrete-time switched linear system by Riccati recursions, no LMI.

The system is ``x_{k+1} = A_i x_k + B_i u_k`` with ``N`` modes ``i`` and the
stage cost ``[x; u]' W_i [x; u]`` of the mode used (a
:class:`~synth.sampling.QuadraticCost` per mode, its factor ``(E_i, F_i)``
with ``[E_i F_i]'[E_i F_i] = W_i``); gains follow ``u = -K x``.  Everything
works on these per-mode data, so it applies to any switched system; the
networked model of :mod:`synth.network` is the case at hand (``net.A``,
``net.B``, ``net.costs``, ``net.x0``).

* :func:`periodic_riccati`: the optimal gains and cost of a fixed periodic
  schedule (periodic Riccati equation);
* :func:`schedule_cost`: a finite prefix followed by a periodic schedule;
* :func:`best_round_robin`, :func:`best_periodic`: searches over schedules;
* :func:`dedicated_channels`: every member on its own channel, a lower bound;
* :func:`relaxed_dp`: the value function of the optimal switching sequence as a
  minimum of quadratic forms (relaxed dynamic programming), its state-feedback
  coordinator and a Lyapunov-Metzler certificate of its cost;
* :func:`certify_switching`, :func:`lift_certificate`: the certificate itself.

The Riccati step of mode ``i`` (cost-to-go ``P`` after the step)::

    rho_i(P) = Q_i + A_i'PA_i - (A_i'PB_i + N_i)(R_i + B_i'PB_i)^{-1}(B_i'PA_i + N_i'),
    K_i(P)   = (R_i + B_i'PB_i)^{-1}(B_i'PA_i + N_i'),
    rho_i(P) = (A_i - B_i K)' P (A_i - B_i K) + (E_i - F_i K)'(E_i - F_i K)  at K = K_i(P).

Every function needs ``R_i + B_i'PB_i > 0``, guaranteed by ``R_i > 0``.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from synth import tolerances
from synth.errors import ArgumentError
from synth.linear import LinearModel, sym
from synth.problems.riccati_blocks import reaching, weight_blocks
from synth.sampling import QuadraticCost

__all__ = [
    "Certificate",
    "Decision",
    "DedicatedChannels",
    "LiftedCertificate",
    "PeriodicSolution",
    "RelaxedDP",
    "RiccatiStep",
    "Rollout",
    "RolloutRuns",
    "ScheduleCost",
    "ScheduleSearch",
    "SimulatedCoordinator",
    "SolutionCache",
    "best_periodic",
    "best_round_robin",
    "canonical_rotation",
    "certify_switching",
    "dedicated_channels",
    "iter_lyndon_words",
    "lift_certificate",
    "lyndon_count",
    "lyndon_words",
    "periodic_riccati",
    "relaxed_dp",
    "required_members",
    "riccati_step",
    "rollout",
    "schedule_cost",
    "sequence_cycle",
    "simulate_coordinator",
    "simulate_rollout",
]

#: Statuses, after :mod:`synth.synthesis.result`.
OPTIMAL = "optimal"
INFEASIBLE = "infeasible"
#: A cost-to-go this many times larger than after the first cycle: the schedule does not stabilize.
DIVERGENCE = 1e12
#: Most quadratic forms the relaxed-DP value function may hold (:func:`relaxed_dp`'s ``max_set``): past
#: it the iteration stops, uncertified, and says so (``stopped_by="max_set"``).
MAX_QUADRATICS = 2000
#: Most work of one relaxed-DP run, counted as ``n^2`` times the candidate quadratics, the states of
#: the relevance test and the pairs the dominance pruning compares, summed over the iterations: past it
#: the iteration stops, uncertified, and says so (``stopped_by="work budget"``).  The IP02 pair, the
#: IP02 beside the wheel and the trio (T = 0.1 s) need 9.6e6, 1.2e7 and 5.2e7 (0.3 s), three carts at
#: T = 0.02 s about 4e8 (1.6 s, and its sequence seeds a better periodic schedule); a random pair of
#: 2-state members (benchmarks/network_scaling.py) ran 3000 iterations, 1.5e9 and 16 s, mostly pruning
#: pairs, without converging (stopped at 5e8 in about 4 s); 4 carts at T = 0.02 s stop on the
#: per-iteration budget below: the rollout is their coordinator beyond the periodic schedules.
MAX_DP_WORK = 5e8
#: ... and per iteration (4 carts: 2.2e5; 8 carts, n = 40: 3.8e6 after a few iterations).
MAX_DP_STEP_WORK = 1e6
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


# --------------------------------------------------------------------------------------------
# Data and the Riccati step
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class _Modes:
    A: tuple[np.ndarray, ...]
    B: tuple[np.ndarray, ...]
    W: tuple[QuadraticCost, ...]

    @property
    def N(self) -> int:
        return len(self.A)

    @property
    def n(self) -> int:
        return self.A[0].shape[0]

    @property
    def m(self) -> int:
        return self.B[0].shape[1]


def _modes(A: Sequence[np.ndarray], B: Sequence[np.ndarray], costs: Sequence[QuadraticCost]) -> _Modes:
    A, B, costs = list(A), list(B), list(costs)
    if not A:
        raise ArgumentError("expected at least one mode but found none", argument="A")
    if not len(A) == len(B) == len(costs):
        raise ArgumentError(f"expected one A, B and cost per mode but found {len(A)}, {len(B)} and "
                            f"{len(costs)}", argument="costs")
    As, Bs = [], []
    for i, (a, b, c) in enumerate(zip(A, B, costs)):
        a = np.asarray(a, float)
        b = np.asarray(b, float)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise ArgumentError(f"expected a square matrix but found shape {a.shape}", argument=f"A[{i}]")
        if a.shape != np.shape(As[0] if As else a):
            raise ArgumentError(f"expected shape {As[0].shape} (as A[0]) but found {a.shape}",
                                argument=f"A[{i}]")
        if b.ndim != 2 or b.shape[0] != a.shape[0] or (Bs and b.shape != Bs[0].shape):
            want = (a.shape[0], Bs[0].shape[1] if Bs else "m")
            raise ArgumentError(f"expected shape {want} but found {b.shape}", argument=f"B[{i}]")
        if not isinstance(c, QuadraticCost):
            raise ArgumentError(f"expected a QuadraticCost but found {type(c).__name__}",
                                argument=f"costs[{i}]")
        if c.n != a.shape[0] or c.m != b.shape[1]:
            raise ArgumentError(f"expected a cost on n={a.shape[0]}, m={b.shape[1]} but found "
                                f"n={c.n}, m={c.m}", argument=f"costs[{i}]")
        ev = np.linalg.eigvalsh(c.R)
        if ev.min() <= 1e-12 * max(1.0, float(np.abs(ev).max())):
            raise ArgumentError(f"expected an input weight R_{i} > 0 but found smallest eigenvalue "
                                f"{ev.min():.3g}", argument=f"costs[{i}]")
        As.append(a)
        Bs.append(b)
    return _Modes(tuple(As), tuple(Bs), tuple(costs))


def _forms(X: np.ndarray, Ps: np.ndarray) -> np.ndarray:
    """``x_s' P_h x_s`` for states ``X`` (``(S, n)``) and matrices ``Ps`` (``(H, n, n)``): shape ``(S, H)``.

    One matrix product of the states' outer products ``x_s x_s'`` (flattened) with the flattened
    ``P_h`` (``np.einsum`` without a contraction path loops in C over all four indices: relaxed DP
    spent half its time there; a batched ``X @ P_h`` is three times slower than this product).
    """
    S = X.shape[0]
    XX = (X[:, :, None] * X[:, None, :]).reshape(S, -1)
    return XX @ Ps.reshape(Ps.shape[0], -1).T


def _form(x: np.ndarray, Ps: np.ndarray) -> np.ndarray:
    """``x' P_h x`` for one state ``x`` and a stack ``Ps`` (``(H, n, n)``): shape ``(H,)``."""
    return (Ps @ x) @ x


@dataclass(frozen=True, eq=False)
class RiccatiStep:
    """``rho(P)`` and its gain ``K(P)`` (:func:`riccati_step`)."""

    P: np.ndarray
    K: np.ndarray


def riccati_step(A: np.ndarray, B: np.ndarray, cost: QuadraticCost, P: np.ndarray) -> RiccatiStep:
    """One step of the discrete Riccati recursion, ``rho(P)`` and ``K(P)`` (module docstring).

    The cost-to-go of one step of ``(A, B)`` with stage cost ``cost`` followed
    by ``x'Px``, minimized over the input, and its minimizing gain
    (``u = -K x``): the dynamic-programming step of LQR.
    """
    Pn, K = _step(np.asarray(A, float), np.asarray(B, float), cost, np.asarray(P, float))
    return RiccatiStep(Pn, K)


def _step(A: np.ndarray, B: np.ndarray, cost: QuadraticCost, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    PB = P @ B
    G = cost.R + B.T @ PB
    H = A.T @ PB + cost.N
    K = np.linalg.solve(G, H.T)
    return sym(cost.Q + A.T @ P @ A - H @ K), K


def _closed(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> np.ndarray:
    return A - B @ K


def _stage(cost: QuadraticCost, K: np.ndarray) -> np.ndarray:
    """``[I; -K]' W [I; -K]``: the stage cost of ``u = -K x`` as a form in ``x``."""
    T = np.vstack([np.eye(cost.n), -K])
    return sym(T.T @ cost.W @ T)


# --------------------------------------------------------------------------------------------
# Periodic schedules
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class PeriodicSolution:
    """Optimal control of the periodic schedule ``s`` repeated forever (:func:`periodic_riccati`).

    Attributes
    ----------
    schedule : tuple of int
        ``(s_0, ..., s_{L-1})``: mode ``s_{k mod L}`` at step ``k``.
    status : {"optimal", "infeasible"}
        ``"infeasible"``: no stabilizing periodic solution (the schedule cannot
        stabilize the system, or the cost does not detect an unstable mode).
    P : tuple of ndarray
        Cost-to-go ``P_l`` at phase ``l`` (before the step in mode ``s_l``).
    K : tuple of ndarray
        Optimal gain ``K_l`` of phase ``l``.
    cost : float or None
        ``x0' P_0 x0`` when ``x0`` was given and the schedule is stabilizing.
    monodromy_radius : float
        Spectral radius of ``Acl_{L-1} ... Acl_0`` (``< 1``: stabilizing).
    residual : float
        ``max_l ||P_l - rho_{s_l}(P_{l+1})|| / max(1, ||P||)``.
    cycles : int
        Value-iteration cycles plus policy-iteration steps spent.
    detail : str
    """

    schedule: tuple[int, ...]
    status: str
    P: tuple[np.ndarray, ...]
    K: tuple[np.ndarray, ...]
    cost: float | None
    monodromy_radius: float
    residual: float
    cycles: int
    detail: str = ""

    def cost_from(self, x0: np.ndarray, phase: int = 0) -> float:
        """``x0' P_phase x0``: the cost of the schedule started at ``phase`` (``inf`` if infeasible)."""
        if self.status != OPTIMAL:
            return math.inf
        x = np.asarray(x0, float).ravel()
        return float(x @ self.P[phase % len(self.P)] @ x)


def _check_schedule(schedule: Sequence[int], N: int, argument: str = "schedule") -> tuple[int, ...]:
    s = tuple(schedule)
    if not s:
        raise ArgumentError("expected at least one mode but found an empty schedule", argument=argument)
    for k, i in enumerate(s):
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < N:
            raise ArgumentError(f"expected mode indices in 0..{N - 1} but found {i!r} at position {k}",
                                argument=argument)
    return tuple(int(i) for i in s)


def _periodic_lyapunov(Acl: list[np.ndarray], S: list[np.ndarray]) -> list[np.ndarray] | None:
    """``P_l = Acl_l' P_{l+1} Acl_l + S_l`` around the cycle (``P_L = P_0``), or ``None`` if unstable."""
    L = len(Acl)
    n = Acl[0].shape[0]
    Phi = np.eye(n)
    Sig = np.zeros((n, n))
    for ph in range(L):
        Sig = Sig + Phi.T @ S[ph] @ Phi
        Phi = Acl[ph] @ Phi
    if np.abs(np.linalg.eigvals(Phi)).max() >= 1.0:
        return None
    P0 = sym(scipy.linalg.solve_discrete_lyapunov(Phi.T, Sig))
    P = [P0] * (L + 1)
    for ph in range(L - 1, 0, -1):
        P[ph] = sym(Acl[ph].T @ P[ph + 1] @ Acl[ph] + S[ph])
    return P[:L]


def _radius(Acl: list[np.ndarray]) -> float:
    Phi = np.eye(Acl[0].shape[0])
    for A in Acl:
        Phi = A @ Phi
    return float(np.abs(np.linalg.eigvals(Phi)).max())


def periodic_riccati(
    A: Sequence[np.ndarray],
    B: Sequence[np.ndarray],
    costs: Sequence[QuadraticCost],
    schedule: Sequence[int],
    *,
    x0: np.ndarray | None = None,
    max_cycles: int = 20000,
    tol: float = tolerances.PERIODIC_RICCATI,
    policy_steps: int = 8,
) -> PeriodicSolution:
    """Optimal gains and cost of a periodic schedule by the periodic Riccati equation.

    Implements the discrete periodic Riccati equation (S. Bittanti, P. Colaneri,
    G. De Nicolao, "The periodic Riccati equation", in *The Riccati Equation*,
    Springer 1991): ``P_l = rho_{s_l}(P_{l+1 mod L})``.  Value iteration from
    ``P = 0`` backwards around the cycle until the cost-to-go stops changing
    (relative ``tol`` per cycle), then policy iteration (Hewer's algorithm,
    periodic version: evaluate the gains by the periodic Lyapunov equation of
    the monodromy, improve them by one Riccati step) to polish the solution to
    rounding.  The value iteration increases monotonically to the minimal
    solution, which is the stabilizing one when the schedule is stabilizable
    and detectable.

    Parameters
    ----------
    A, B, costs : sequences, one per mode
    schedule : sequence of int
        ``(s_0, ..., s_{L-1})``, mode indices.
    x0 : array_like, optional
        Initial state at phase 0; then ``cost = x0' P_0 x0``.
    max_cycles : int
        Cycles of value iteration before giving up.
    tol : float
    policy_steps : int
        Most policy-iteration steps after the value iteration.

    Returns
    -------
    PeriodicSolution
        ``status="infeasible"`` when the value iteration diverges or does not
        converge in ``max_cycles`` cycles, or its gains do not stabilize the
        monodromy.
    """
    d = _modes(A, B, costs)
    s = _check_schedule(schedule, d.N)
    x = None if x0 is None else _x0(x0, d.n)
    return _periodic_split(d, _split_modes(d), s, x, max_cycles, tol, policy_steps)


def _periodic_split(d: _Modes, parts: list[tuple[tuple[int, ...], _Modes]], s: tuple[int, ...],
                    x: np.ndarray | None, max_cycles: int = 20000, tol: float = tolerances.PERIODIC_RICCATI,
                    policy_steps: int = 8) -> PeriodicSolution:
    """:func:`periodic_riccati` of validated data split by :func:`_split_modes`."""
    if len(parts) == 1:
        return _periodic_riccati(d, s, x, max_cycles, tol, policy_steps)
    # The whole when its lifted DARE gives stabilizing gains (one solve, no value iteration: the common
    # case, cheaper than a solve per block); else block by block, where the lifted DAREs are of the
    # blocks' size and far better conditioned (8 IP02 carts at T = 0.1 s: the whole fell back to value
    # iteration, 170 s for the references, 6 s by blocks).
    whole = _periodic_riccati(d, s, x, max_cycles, tol, policy_steps, value_iteration=False)
    if whole is not None and whole.status == OPTIMAL:
        return whole
    sols = []
    for idx, dc in parts:
        sol = _periodic_riccati(dc, s, None if x is None else x[list(idx)], max_cycles, tol, policy_steps)
        if sol.status != OPTIMAL:
            return _infeasible(s, sol.cycles, f"states {idx[0] + 1}-{idx[-1] + 1} (one of {len(parts)} independent "
                                              f"blocks): {sol.detail}")
        sols.append(sol)
    L, n = len(s), d.n
    Ps = [np.zeros((n, n)) for _ in range(L)]
    Ks = [np.zeros((d.m, n)) for _ in range(L)]
    for (idx, _), sol in zip(parts, sols):
        for ph in range(L):
            Ps[ph][np.ix_(idx, idx)] = sol.P[ph]
            Ks[ph][:, list(idx)] = sol.K[ph]
    cost = None if x is None else float(sum(sol.cost for sol in sols))
    details = sorted({sol.detail for sol in sols})
    return PeriodicSolution(s, OPTIMAL, tuple(Ps), tuple(Ks), cost, max(sol.monodromy_radius for sol in sols),
                            max(sol.residual for sol in sols), max(sol.cycles for sol in sols),
                            f"{'; '.join(details)} ({len(parts)} independent blocks of states)")


def _split_modes(d: _Modes) -> list[tuple[tuple[int, ...], _Modes]]:
    """The modes' data per independent block of states (:mod:`synth.problems.riccati_blocks`: a
    network's members), each with all ``m`` input columns (those that do not reach the block have
    zero ``B`` and cross weight and a unit weight: their optimal value there is 0); one entry
    ``(all states, d)`` when the data do not split.

    The periodic Riccati equation of a schedule then splits exactly like the coupled one: the
    Riccati step keeps block-diagonal ``P``, the cost-to-go of each block is its own periodic
    Riccati solution, and the monodromy is block diagonal.
    """
    n, m = d.n, d.m
    Qs = [c.Q for c in d.W]
    Ss = [c.N for c in d.W]
    Rs = [c.R for c in d.W]
    blocks = weight_blocks(d.A, d.B, Qs, Ss, Rs)
    if len(blocks) == 1:
        return [(tuple(range(n)), d)]
    out = []
    for idx in blocks:
        ix = np.asarray(idx)
        As, Bs, Ws = [], [], []
        for i in range(d.N):
            cols = list(reaching(d.B[i], Ss[i], idx))
            Bc = np.zeros((len(idx), m))
            Bc[:, cols] = d.B[i][np.ix_(ix, cols)]
            Nc = np.zeros((len(idx), m))
            Nc[:, cols] = Ss[i][np.ix_(ix, cols)]
            Rc = np.eye(m)
            Rc[np.ix_(cols, cols)] = Rs[i][np.ix_(cols, cols)]
            W = np.block([[Qs[i][np.ix_(ix, ix)], Nc], [Nc.T, Rc]])
            As.append(d.A[i][np.ix_(ix, ix)])
            Bs.append(Bc)
            Ws.append(QuadraticCost(W, len(idx)))
        out.append((tuple(int(k) for k in idx), _Modes(tuple(As), tuple(Bs), tuple(Ws))))
    return out


def _periodic_riccati(d: _Modes, s: tuple[int, ...], x: np.ndarray | None, max_cycles: int, tol: float,
                      policy_steps: int, *, value_iteration: bool = True) -> PeriodicSolution | None:
    """:func:`periodic_riccati` of validated data, one block; ``None`` when ``value_iteration`` is
    false and the lifted DARE gives no stabilizing start."""
    L = len(s)
    Ps: list[np.ndarray] = []
    Ks: list[np.ndarray] = []
    converged = False
    cycles = 0
    start = _lifted_solution(d, s)
    if start is not None:
        # One backward sweep from the lifted P_0 gives every phase and its gain; the policy iteration
        # below polishes them (and the final sweep makes them exact Riccati images).
        Ps, Ks = [None] * L, [None] * L  # type: ignore[list-item]
        X = start
        for ph in range(L - 1, -1, -1):
            X, K = _step(d.A[s[ph]], d.B[s[ph]], d.W[s[ph]], X)
            Ps[ph], Ks[ph] = X, K
        if _radius([_closed(d.A[s[ph]], d.B[s[ph]], Ks[ph]) for ph in range(L)]) < 1.0:
            converged = True
            max_cycles = 0
            # The sweep closes the cycle to rounding: the DARE solution needs no polish.
            closure = tolerances.LIFTED_CLOSURE * max(float(np.abs(start).max()), 1e-300)
            if float(np.abs(Ps[0] - start).max()) <= closure:
                policy_steps = 0
        else:
            Ps, Ks = [], []
    if not converged and not value_iteration:
        return None
    P0 = np.zeros((d.n, d.n))
    scale0 = None
    for cycles in range(1, max_cycles + 1):
        X = P0
        Ps, Ks = [None] * L, [None] * L  # type: ignore[list-item]
        for ph in range(L - 1, -1, -1):
            X, K = _step(d.A[s[ph]], d.B[s[ph]], d.W[s[ph]], X)
            Ps[ph], Ks[ph] = X, K
        nrm = float(np.linalg.norm(X, 2))
        if scale0 is None:
            scale0 = max(nrm, 1e-300)
        if not np.isfinite(nrm) or nrm > DIVERGENCE * scale0:
            return _infeasible(s, cycles, f"the cost-to-go diverges (grew {nrm / scale0:.3g} times in "
                                             f"{cycles} cycles): the schedule does not stabilize")
        change = float(np.linalg.norm(X - P0, 2)) / max(nrm, 1e-300)
        P0 = X
        if change <= tol:
            converged = True
            break
    Acl = [_closed(d.A[s[ph]], d.B[s[ph]], Ks[ph]) for ph in range(L)]
    rad = _radius(Acl)
    if rad >= 1.0:
        what = "does not converge" if not converged else "converges to a non-stabilizing solution"
        return _infeasible(s, cycles, f"the value iteration {what} (monodromy radius {rad:.6g})")
    steps = 0
    dK_prev = math.inf
    for steps in range(1, policy_steps + 1):
        S = [_stage(d.W[s[ph]], Ks[ph]) for ph in range(L)]
        Pe = _periodic_lyapunov(Acl, S)
        if Pe is None:
            break
        newK = [_step(d.A[s[ph]], d.B[s[ph]], d.W[s[ph]], Pe[(ph + 1) % L])[1] for ph in range(L)]
        dK = max(float(np.abs(k1 - k0).max()) / max(1.0, float(np.abs(k0).max())) for k0, k1 in zip(Ks, newK))
        Ps, Ks = Pe, newK
        Acl = [_closed(d.A[s[ph]], d.B[s[ph]], Ks[ph]) for ph in range(L)]
        # Newton's method: the change falls quadratically until it reaches rounding, then wanders.
        if dK <= tolerances.POLICY_ITERATION or dK >= dK_prev:
            break
        dK_prev = dK
    # The reported P_l are one Riccati sweep of the polished P: exact Riccati images, K their gains.
    X = Ps[0]
    for ph in range(L - 1, -1, -1):
        X, K = _step(d.A[s[ph]], d.B[s[ph]], d.W[s[ph]], X)
        Ps[ph], Ks[ph] = X, K
    Acl = [_closed(d.A[s[ph]], d.B[s[ph]], Ks[ph]) for ph in range(L)]
    rad = _radius(Acl)
    big = max(1.0, max(float(np.linalg.norm(P, 2)) for P in Ps))
    res = max(float(np.linalg.norm(Ps[ph] - _step(d.A[s[ph]], d.B[s[ph]], d.W[s[ph]], Ps[(ph + 1) % L])[0], 2))
              for ph in range(L)) / big
    if rad >= 1.0:
        return _infeasible(s, cycles + steps, f"the periodic solution does not stabilize (monodromy radius "
                                                 f"{rad:.6g})")
    cost = None if x is None else float(x @ Ps[0] @ x)
    return PeriodicSolution(s, OPTIMAL, tuple(Ps), tuple(Ks), cost, rad, res, cycles + steps,
                            "converged" if converged else "polished after the cycle limit")


def _lifted_solution(d: _Modes, s: tuple[int, ...]) -> np.ndarray | None:
    """``P_0`` of the periodic Riccati equation as the stabilizing solution of the lifted DARE, or ``None``.

    Over one cycle ``x_L = Phi x_0 + Gamma U`` with ``U = [u_0; ...; u_{L-1}]`` and the cycle's
    cost ``[x_0; U]' W_L [x_0; U]`` (the stage costs along the cycle): a time-invariant LQR
    problem whose value function is ``x_0' P_0 x_0`` (the lifting of periodic systems,
    Bittanti and Colaneri, *Periodic Systems*, Springer 2009, ch. 6), solved by
    ``scipy.linalg.solve_discrete_are`` (``R_L >= blockdiag(R_{s_l}) > 0``).  ``None`` when the
    solver fails or the result is not finite (the caller falls back to value iteration).
    """
    L, n, m = len(s), d.n, d.m
    big = n + L * m
    T = np.zeros((n + m, big))  # [x_l; u_l] = T [x_0; U]
    X = np.zeros((n, big))
    X[:, :n] = np.eye(n)
    W = np.zeros((big, big))
    for ph, i in enumerate(s):
        T[:n] = X
        T[n:] = 0.0
        T[n:, n + ph * m:n + (ph + 1) * m] = np.eye(m)
        W += T.T @ d.W[i].W @ T
        X = d.A[i] @ X
        X[:, n + ph * m:n + (ph + 1) * m] += d.B[i]
    W = sym(W)
    try:
        with np.errstate(all="ignore"):
            P = scipy.linalg.solve_discrete_are(X[:, :n], X[:, n:], W[:n, :n], W[n:, n:], s=W[:n, n:])
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(P)):
        return None
    return sym(P)


def _infeasible(s: tuple[int, ...], cycles: int, detail: str) -> PeriodicSolution:
    return PeriodicSolution(s, INFEASIBLE, (), (), None, math.inf, math.inf, cycles, detail)


@dataclass(frozen=True, eq=False)
class ScheduleCost:
    """Cost of a finite prefix followed by a periodic schedule (:func:`schedule_cost`).

    Attributes
    ----------
    prefix, cycle : tuple of int
    status : {"optimal", "infeasible"}
    cost : float
        ``x0' P x0`` (``inf`` when the cycle does not stabilize).
    P : ndarray or None
        Cost-to-go at step 0.
    gains : tuple of ndarray
        Optimal gains of the prefix steps.
    periodic : PeriodicSolution
    """

    prefix: tuple[int, ...]
    cycle: tuple[int, ...]
    status: str
    cost: float
    P: np.ndarray | None
    gains: tuple[np.ndarray, ...]
    periodic: PeriodicSolution


def schedule_cost(
    A: Sequence[np.ndarray],
    B: Sequence[np.ndarray],
    costs: Sequence[QuadraticCost],
    prefix: Sequence[int],
    cycle: Sequence[int],
    x0: np.ndarray,
    *,
    phase: int = 0,
) -> ScheduleCost:
    """Optimal cost of the schedule ``prefix`` then ``cycle`` repeated from ``phase``.

    Backward Riccati steps through ``prefix`` from the periodic solution
    ``P_phase`` of ``cycle`` (:func:`periodic_riccati`).
    """
    d = _modes(A, B, costs)
    pre = () if len(prefix) == 0 else _check_schedule(prefix, d.N, "prefix")
    per = periodic_riccati(A, B, costs, cycle)
    x = np.asarray(x0, float).ravel()
    if per.status != OPTIMAL:
        return ScheduleCost(pre, per.schedule, INFEASIBLE, math.inf, None, (), per)
    X = per.P[phase % len(per.P)]
    gains: list[np.ndarray] = []
    for i in reversed(pre):
        X, K = _step(d.A[i], d.B[i], d.W[i], X)
        gains.append(K)
    return ScheduleCost(pre, per.schedule, OPTIMAL, float(x @ X @ x), X, tuple(reversed(gains)), per)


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
        self._d = _modes(self.A, self.B, self.costs)
        self._parts = _split_modes(self._d)

    def get(self, schedule: Sequence[int]) -> PeriodicSolution:
        key = canonical_rotation(schedule)
        sol = self._store.get(key)
        if sol is None:
            sol = _periodic_split(self._d, self._parts, _check_schedule(key, self._d.N), None, **self.options)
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
        vals = _form(self.x0, np.array(sol.P))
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


def _check_count(value, argument: str, limit: int, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= limit:
        raise ArgumentError(f"expected an integer in {low}..{limit} but found {value!r}", argument=argument)
    return int(value)


def iter_lyndon_words(length: int, alphabet: int):
    """Lazily, the Lyndon words of exactly ``length`` symbols of ``0..alphabet-1`` (:func:`lyndon_words`).

    Memory ``O(length)`` whatever the count; ``length <= MAX_PERIOD``, ``alphabet <= MAX_MODES``.
    """
    length = _check_count(length, "length", MAX_PERIOD)
    alphabet = _check_count(alphabet, "alphabet", MAX_MODES)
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
    length = _check_count(length, "length", MAX_PERIOD)
    alphabet = _check_count(alphabet, "alphabet", MAX_MODES)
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
    d = _modes(A, B, costs)
    x = _x0(x0, d.n)
    exact_up_to = _check_count(exact_up_to, "exact_up_to", ROUND_ROBIN_EXACT_LIMIT)
    budget = _check_count(budget, "budget", MAX_BUDGET)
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
    d = _modes(A, B, costs)
    x = _x0(x0, d.n)
    L = 2 * d.N if max_length is None else _check_count(max_length, "max_length", MAX_PERIOD)
    if budget is not None:
        budget = _check_count(budget, "budget", MAX_BUDGET)
    if seconds is not None and not (isinstance(seconds, (int, float)) and seconds > 0):
        raise ArgumentError(f"expected a positive number of seconds but found {seconds!r}", argument="seconds")
    if d.N > MAX_MODES:
        raise ArgumentError(f"expected at most {MAX_MODES} modes but found {d.N}", argument="A")
    req = set(_check_schedule(required, d.N, "required")) if len(required) else set()
    sds = [_check_schedule(s, d.N, f"seeds[{k}]") for k, s in enumerate(seeds)]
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


def _x0(x0: np.ndarray, n: int) -> np.ndarray:
    x = np.asarray(x0, float).ravel()
    if x.size != n or not np.all(np.isfinite(x)):
        raise ArgumentError(f"expected {n} finite entries but found {x.size}", argument="x0")
    return x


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


# --------------------------------------------------------------------------------------------
# Dedicated channels
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class DedicatedChannels:
    """Every member on its own channel (:func:`dedicated_channels`).

    Attributes
    ----------
    P, K : tuple of ndarray
        Sampled LQR solution and gain per member.
    costs : tuple of float
        ``x0_m' P_m x0_m``.
    total : float
        Their sum: a lower bound of the cost of any shared-channel policy.
    """

    P: tuple[np.ndarray, ...]
    K: tuple[np.ndarray, ...]
    costs: tuple[float, ...]
    total: float


def dedicated_channels(
    sampled: Sequence[LinearModel],
    costs: Sequence[QuadraticCost],
    x0: Sequence[np.ndarray],
) -> DedicatedChannels:
    """Sum of the members' sampled LQR costs: the cost with one channel per member.

    Member ``m`` alone, its input held over each period: the discrete LQR of
    ``(Ad_m, Bd_m)`` with the exact sampled cost ``Wd_m`` (seed 002 Theorem 2),
    ``scipy.linalg.solve_discrete_are`` with the cross term.

    Why it is a lower bound: on the shared channel, member ``m`` still applies a
    piecewise-constant input ``v_m(k)`` on the sampling grid (refreshed only in
    its slots, held otherwise), and its cost ``sum_k [x_m; v_m]' Wd_m [x_m; v_m]``
    depends on its own input sequence only.  Whatever the coordinator and the
    inputs, this sequence is one of the sequences the dedicated LQR minimizes
    over (all sequences on the grid, the held ones included), so member ``m``'s
    cost is at least ``x0_m' P_m x0_m``; the network cost is the sum over the
    members.  Equality needs every member to receive its LQR input at every
    step, which one channel cannot do unless ``M = 1``.

    Parameters
    ----------
    sampled : sequence of LinearModel
        ``(Ad_m, Bd_m)`` (``NetworkModel.sampled``).
    costs : sequence of QuadraticCost
        ``Wd_m`` (``NetworkModel.member_costs``).
    x0 : sequence of array_like
        ``x0_m``.

    Raises
    ------
    ArgumentError
        Mismatched lengths or sizes, or a member without a stabilizing solution.
    """
    if not len(sampled) == len(costs) == len(x0):
        raise ArgumentError(f"expected one model, cost and x0 per member but found {len(sampled)}, "
                            f"{len(costs)} and {len(x0)}", argument="x0")
    Ps, Ks, cs = [], [], []
    for m, (mod, c, x) in enumerate(zip(sampled, costs, x0)):
        if c.n != mod.n or c.m != mod.m:
            raise ArgumentError(f"expected a cost on n={mod.n}, m={mod.m} but found n={c.n}, m={c.m}",
                                argument=f"costs[{m}]")
        xv = np.asarray(x, float).ravel()
        if xv.size != mod.n:
            raise ArgumentError(f"expected {mod.n} entries but found {xv.size}", argument=f"x0[{m}]")
        try:
            P = scipy.linalg.solve_discrete_are(mod.A, mod.B, c.Q, c.R, s=c.N)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ArgumentError(f"expected a stabilizable, detectable member but the Riccati equation has "
                                f"no stabilizing solution ({exc})", argument=f"sampled[{m}]") from None
        P = sym(P)
        K = np.linalg.solve(c.R + mod.B.T @ P @ mod.B, mod.B.T @ P @ mod.A + c.N.T)
        Ps.append(P)
        Ks.append(K)
        cs.append(float(xv @ P @ xv))
    return DedicatedChannels(tuple(Ps), tuple(Ks), tuple(cs), float(sum(cs)))




# --------------------------------------------------------------------------------------------
# Lyapunov-Metzler certificates over virtual modes
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class LiftedCertificate:
    """Outcome of :func:`lift_certificate`.

    Attributes
    ----------
    lyapunov : tuple of ndarray
        The lifted ``P_h(eps)``, positive definite.
    eps : float
        The lift.
    method : {"projector", "lyapunov"}
        Which lift was used.
    kernels : tuple of ndarray
        ``V_h``, orthonormal bases of the directions the modes ignore.
    margin_before : float
        ``delta``: the smallest ``lambda_min(M_h, P_h)`` on the complement of the kernels.
    margins : tuple of float
        ``lambda_min(M_h(eps), P_h(eps))`` after the lift (the figure ``check_lm_h2_lmi`` tests).
    min_eig : tuple of float
        ``lambda_min(P_h(eps)) / lambda_max(P_h(eps))`` (the check wants ``> 1e-10``).
    bound_increase : float or None
        ``min_h x0' P_h(eps) x0 - min_h x0' P_h x0`` when ``x0`` was given.
    passed : bool
        Every margin ``>= target`` and every ``P_h(eps)`` above the check's definiteness floor.
    """

    lyapunov: tuple[np.ndarray, ...]
    eps: float
    method: str
    kernels: tuple[np.ndarray, ...]
    margin_before: float
    margins: tuple[float, ...]
    min_eig: tuple[float, ...]
    bound_increase: float | None
    passed: bool


def _per(X, H: int) -> list[np.ndarray]:
    arr = np.asarray(X, float)
    if arr.ndim == 3:
        return list(arr)
    return [arr] * H


def _lm_residual(Acl: np.ndarray, Ecl: np.ndarray, P: list[np.ndarray], Pi: np.ndarray, h: int) -> np.ndarray:
    Pbar = sum(Pi[g, h] * P[g] for g in range(len(P)) if Pi[g, h] != 0.0)
    return sym(P[h] - Acl.T @ Pbar @ Acl - Ecl.T @ Ecl)


def _relative_margin(M: np.ndarray, P: np.ndarray) -> float:
    """``lambda_min(M, P)`` as :mod:`synth.problems.lmi_check` computes it (``-inf`` unless ``P > 0``)."""
    try:
        L = np.linalg.cholesky(sym(P))
    except np.linalg.LinAlgError:
        return -math.inf
    Li = np.linalg.inv(L)
    return float(np.linalg.eigvalsh(sym(Li @ M @ Li.T)).min())


def _null_basis(M: np.ndarray, rtol: float = 1e-12) -> np.ndarray:
    _, s, Vt = np.linalg.svd(M)
    top = s[0] if s.size else 0.0
    rank = int((s > rtol * max(top, 1e-300)).sum())
    return Vt[rank:].T.copy()


def _chain_lyapunov(Acl: np.ndarray, S: np.ndarray, succ: Sequence[int], s: float) -> np.ndarray | None:
    """``X_h = s (Acl_h' X_{succ(h)} Acl_h + S_h)`` exactly, for a 0/1 ``Pi`` (``succ(h)``: its one 1).

    Every chain ``h -> succ(h) -> ...`` ends in a cycle ``g_0 -> ... -> g_{L-1} -> g_0``; on
    it ``X_{g_0} = s^L Phi' X_{g_0} Phi + Sigma`` with ``Phi = Acl_{g_{L-1}} ... Acl_{g_0}``
    (a Stein equation, ``scipy.linalg.solve_discrete_lyapunov``), then one backward
    step per element.  ``None`` if a cycle has ``s^L rho(Phi)^2 >= 1``.
    """
    H = S.shape[0]
    X: list[np.ndarray | None] = [None] * H
    for h0 in range(H):
        path, h = [], h0
        while X[h] is None and h not in path:
            path.append(h)
            h = succ[h]
        if X[h] is None:
            cyc = path[path.index(h):]
            n = S.shape[1]
            Phi, Sig, w = np.eye(n), np.zeros((n, n)), 1.0
            for g in cyc:
                w *= s
                Sig = Sig + w * (Phi.T @ S[g] @ Phi)
                Phi = Acl[g] @ Phi
            F = math.sqrt(w) * Phi
            if np.abs(np.linalg.eigvals(F)).max() ** 2 >= 1.0:
                return None
            X[cyc[0]] = sym(scipy.linalg.solve_discrete_lyapunov(F.T, Sig))
            for g in reversed(cyc[1:]):
                X[g] = sym(s * (Acl[g].T @ X[succ[g]] @ Acl[g] + S[g]))
            path = path[:path.index(h)]
        for g in reversed(path):
            X[g] = sym(s * (Acl[g].T @ X[succ[g]] @ Acl[g] + S[g]))
    return np.array(X)


def _coupled_lyapunov(Acl: np.ndarray, S: np.ndarray, Pi: np.ndarray, s: float, *,
                      start: np.ndarray | None = None, tol: float = 1e-14,
                      max_iterations: int = 200000) -> tuple[np.ndarray | None, int]:
    """``X_h = s (Acl_h' (sum_g pi_gh X_g) Acl_h + S_h)``.

    Exactly by :func:`_chain_lyapunov` when ``Pi`` has 0/1 columns, by
    fixed-point iteration otherwise (it converges iff the operator
    ``X -> s Acl_h' (sum_g pi_gh X_g) Acl_h`` has spectral radius < 1).  Returns
    the solution (``None`` if there is none, or the iteration stalls) and the
    iterations spent (0 for the exact path).
    """
    if np.all((Pi == 0.0) | (Pi == 1.0)):
        return _chain_lyapunov(Acl, S, [int(np.argmax(Pi[:, h])) for h in range(Pi.shape[1])], s), 0
    X = np.zeros_like(S) if start is None else np.array(start, float)
    AclT = np.transpose(Acl, (0, 2, 1))
    first = None
    for it in range(1, max_iterations + 1):
        Y = np.einsum("gh,gab->hab", Pi, X)
        Xn = s * (AclT @ Y @ Acl + S)
        Xn = sym(Xn)
        nrm = float(np.abs(Xn).max())
        if first is None:
            first = max(nrm, 1e-300)
        if not np.isfinite(nrm) or nrm > DIVERGENCE * first:
            return None, it
        change = float(np.abs(Xn - X).max()) / max(nrm, 1e-300)
        X = Xn
        if change <= tol:
            return X, it
    return None, max_iterations


def lift_certificate(
    A: np.ndarray | Sequence[np.ndarray],
    B: np.ndarray | Sequence[np.ndarray],
    outputs: Sequence[tuple[np.ndarray, np.ndarray]],
    gains: Sequence[np.ndarray],
    lyapunov: Sequence[np.ndarray],
    metzler: np.ndarray,
    *,
    kernels: Sequence[np.ndarray] | None = None,
    method: str = "auto",
    target: float = tolerances.LIFT_TARGET,
    floor: float = tolerances.LIFT_FLOOR,
    x0: np.ndarray | None = None,
) -> LiftedCertificate:
    """Positive definite Lyapunov matrices from a certificate that is singular where modes forget.

    In a mode ``h`` whose dynamics and cost ignore a subspace ``V_h``
    (``A_h V_h = 0``, ``E_h V_h = 0``: for a network, the held input that
    mode ``h`` overwrites), a tight cost-to-go ``P_h`` vanishes on ``V_h``, and
    the check ``P_h > 0`` of a Lyapunov-Metzler certificate fails although every
    inequality holds.  This returns ``P_h(eps) > 0`` satisfying the discrete
    Lyapunov-Metzler inequalities of seed 002 Theorem 3 in P-form, as
    :func:`synth.problems.lmi_check.check_lm_h2_lmi` tests them::

        M_h = P_h - Acl_h' (sum_g pi_gh P_g) Acl_h - Ecl_h'Ecl_h >= delta' P_h,  P_h > 0,

    given ``P_h`` with ``M_h >= delta P_h``, ``delta > target``, and ``P_h > 0``
    on ``V_h^perp``.  Here ``delta' = max(delta / 2, target)``, ``Pi_h = V_h V_h'``.

    ``method="projector"``: ``P_h(eps) = P_h + eps Pi_h``.  Then
    ``M_h(eps) - delta' P_h(eps) = X_h + eps Y_h`` with
    ``X_h = M_h - delta' P_h >= (delta - delta') P_h`` and
    ``Y_h = (1 - delta') Pi_h - Acl_h' (sum_g pi_gh Pi_g) Acl_h``.  When
    ``P_h V_h = 0``, ``Acl_h V_h = 0``, ``Ecl_h V_h = 0`` (true for every Riccati
    cost-to-go and gain of such a mode: ``K V = G^{-1}(B'P A + N')V = 0``), both
    are block diagonal in ``(V_h^perp, V_h)``: ``X_h = diag(X_C, 0)`` with
    ``X_C > 0`` and ``Y_h = diag(Y_C, (1 - delta') I)``.  So ``X_h + eps Y_h >= 0``
    iff ``eps <= eps_h = 1 / lambda_max(-Y_C, X_C)``, and ``eps = min_h eps_h / 2``
    gives ``M_h(eps) >= delta' P_h(eps)`` and ``P_h(eps) > 0``, with
    ``x0' P_h(eps) x0`` unchanged for ``x0`` orthogonal to every ``V_h`` (zero
    held inputs).  But ``eps`` is small: a held input survives the modes that
    do not overwrite it, so ``eps Pi_g`` reappears in their inequalities, where
    only ``(delta - delta') P`` absorbs it (IP02 pair, round robin at
    ``delta = 1e-6``: ``eps = 2.5e-10``, below the check's ``P > 0`` floor
    ``1e-10 ||P|| = 1.1e-8``).

    ``method="lyapunov"``: ``P_h(eps) = P_h + eps Z_h`` with ``Z`` the solution of
    the coupled Lyapunov equation
    ``(1 - delta') Z_h = Acl_h' (sum_g pi_gh Z_g) Acl_h + w_h D_h D_h'``, with
    ``w_h = ||P_h||`` and ``D_h`` the orthonormal eigenvectors of ``P_h`` whose
    eigenvalues are at most ``tau ||P_h||``, ``tau = 10 floor`` (``V_h`` among
    them, and any direction where ``P_h`` is merely tiny: the check's floor is
    relative, ``lambda_min(P) > 1e-10 lambda_max(P)``, and an unpenalized,
    weakly coupled state such as a reaction wheel's speed spreads ``P_h`` over
    ``1e14``).  Then ``Z_h - Acl_h' Zbar_h Acl_h - delta' Z_h = w_h D_h D_h' >= 0``,
    so ``M_h(eps) - delta' P_h(eps) = X_h + eps w_h D_h D_h' >= 0`` for *every*
    ``eps > 0`` (``X_h >= 0`` needs no structure of the gains), and
    ``P_h(eps) >= tau w_h (I - D_h D_h') + eps w_h D_h D_h' / (1 - delta')
    >= min(tau, eps) ||P_h|| I``.  The price is ``eps x0' Z_h x0`` on the
    guarantee (``Z`` is the discounted energy of the closed-loop state in the
    deficient directions), so ``eps = floor``.

    ``method="auto"`` (default): the projector lift when its ``eps`` clears
    ``floor``, the Lyapunov lift otherwise.  (A reduced coordinate set, mode
    ``h`` written without ``V_h``, is the other way out; the lifts keep
    matrices of one size, which the existing check needs.)

    Parameters
    ----------
    A, B : array_like or sequence of array_like
        The plant of each (virtual) mode, as for ``check_lm_h2_lmi``.
    outputs : sequence of (E_h, F_h)
    gains : sequence of ndarray
        ``K_h`` (``u = -K_h x``).
    lyapunov : sequence of ndarray
        ``P_h`` (possibly singular on ``V_h``).
    metzler : ndarray, shape (H, H)
        Column-stochastic ``Pi``.
    kernels : sequence of ndarray, optional
        ``V_h`` (``(n, r_h)``, ``r_h`` may be 0); default the null space of
        ``[A_h; E_h]`` (the directions mode ``h`` ignores).
    method : {"auto", "projector", "lyapunov"}
    target : float
        Margin required after the lift (default twice ``synth.tolerances.LMI_CHECK``).
    floor : float
        Smallest eigenvalue of ``P_h(eps)`` sought, relative to ``||P_h||``
        (default three times the check's ``synth.tolerances.PSD_RANK``).
    x0 : array_like, optional
        Then ``bound_increase`` is reported.

    Raises
    ------
    ArgumentError
        Mismatched sizes, an unknown method, inequalities whose margin is not
        above ``target`` (nothing to lift then), or a Lyapunov lift whose
        equation has no solution.
    """
    if method not in ("auto", "projector", "lyapunov"):
        raise ArgumentError(f"expected 'auto', 'projector' or 'lyapunov' but found {method!r}", argument="method")
    H = len(outputs)
    As, Bs = _per(A, H), _per(B, H)
    Ps = [sym(np.asarray(P, float)) for P in lyapunov]
    Ks = [np.asarray(K, float) for K in gains]
    Pi = np.asarray(metzler, float)
    if not (len(Ps) == len(Ks) == len(As) == H) or Pi.shape != (H, H):
        raise ArgumentError(f"expected {H} plants, gains and Lyapunov matrices and an {H} x {H} Pi but found "
                            f"{len(As)}, {len(Ks)}, {len(Ps)} and {Pi.shape}", argument="metzler")
    n = Ps[0].shape[0]
    Es = [np.asarray(E, float) for E, _ in outputs]
    Fs = [np.asarray(F, float) for _, F in outputs]
    if kernels is None:
        Vs = [_null_basis(np.vstack([As[h], Es[h]])) for h in range(H)]
    else:
        if len(kernels) != H:
            raise ArgumentError(f"expected {H} kernel bases but found {len(kernels)}", argument="kernels")
        Vs = []
        for V in kernels:
            V = np.asarray(V, float).reshape(n, -1)
            Vs.append(np.linalg.qr(V)[0] if V.shape[1] else V)
    Acl = [As[h] - Bs[h] @ Ks[h] for h in range(H)]
    Ecl = [Es[h] - Fs[h] @ Ks[h] for h in range(H)]
    Cs = [scipy.linalg.null_space(V.T) if V.shape[1] else np.eye(n) for V in Vs]
    Ms = [_lm_residual(Acl[h], Ecl[h], Ps, Pi, h) for h in range(H)]
    delta = min(_relative_margin(sym(Cs[h].T @ Ms[h] @ Cs[h]), sym(Cs[h].T @ Ps[h] @ Cs[h]))
                for h in range(H))
    if not delta > target:
        raise ArgumentError(f"expected Lyapunov-Metzler inequalities with a margin above {target:g} on the "
                            f"complement of the kernels but found {delta:.3g}", argument="lyapunov")
    dp = max(0.5 * delta, target)
    Proj = [V @ V.T for V in Vs]
    norms = [max(float(np.linalg.norm(P, 2)), 1e-300) for P in Ps]
    x = None if x0 is None else _x0(x0, n)

    def finish(lifted: list[np.ndarray], eps: float, used: str) -> LiftedCertificate:
        margins = tuple(_relative_margin(_lm_residual(Acl[h], Ecl[h], lifted, Pi, h), lifted[h])
                        for h in range(H))
        pmin = tuple(float(lam[0]) / max(float(lam[-1]), 1e-300)
                     for lam in (np.linalg.eigvalsh(P) for P in lifted))
        inc = None if x is None else float(min(x @ P @ x for P in lifted) - min(x @ P @ x for P in Ps))
        ok = min(margins) >= target and min(pmin) > tolerances.PSD_RANK
        return LiftedCertificate(tuple(lifted), float(eps), used, tuple(Vs), float(delta), margins, pmin,
                                 inc, bool(ok))

    if method in ("auto", "projector"):
        eps_h = []
        for h in range(H):
            C = Cs[h]
            X = sym(C.T @ (Ms[h] - dp * Ps[h]) @ C)
            Pibar = sum(Pi[g, h] * Proj[g] for g in range(H) if Pi[g, h] != 0.0)
            Y = sym(C.T @ ((1.0 - dp) * Proj[h] - Acl[h].T @ Pibar @ Acl[h]) @ C)
            Li = np.linalg.inv(np.linalg.cholesky(X))
            top = float(np.linalg.eigvalsh(sym(Li @ (-Y) @ Li.T)).max())
            eps_h.append(math.inf if top <= 0 else 1.0 / top)
        eps = min(0.5 * min(eps_h), max(norms))
        out = finish([sym(Ps[h] + eps * Proj[h]) for h in range(H)], eps, "projector")
        if method == "projector" or min(out.min_eig) >= floor:
            return out
    # Stage ||P_h|| D_h D_h' on the deficient eigenvectors D_h of P_h (lambda <= 10 floor ||P_h||, V_h among
    # them): then P_h(eps) >= min(10 floor, eps) ||P_h|| I, and one eps = floor fits every mode.
    stages = []
    for P, w in zip(Ps, norms):
        lam, U = np.linalg.eigh(P)
        D = U[:, lam <= 10.0 * floor * w]
        stages.append(w * (D @ D.T))
    if not any(np.any(S) for S in stages):
        return finish(list(Ps), 0.0, "lyapunov")
    Z, _ = _coupled_lyapunov(np.array(Acl), np.array(stages), Pi, 1.0 / (1.0 - dp))
    if Z is None:
        raise ArgumentError("expected gains under which the coupled Lyapunov equation of the lift has a "
                            "solution but found the iteration diverging", argument="gains")
    eps = floor
    return finish([sym(Ps[h] + eps * Z[h]) for h in range(H)], eps, "lyapunov")


@dataclass(frozen=True, eq=False)
class Certificate:
    """A Lyapunov-Metzler certificate over virtual modes (:func:`certify_switching`).

    Virtual mode ``h`` applies plant mode ``modes[h]`` with the gain
    ``gains[h]``.  ``check_lm_h2_lmi(np.array(c.A), np.array(c.B), c.outputs,
    c.gains, c.lyapunov, c.metzler, discrete=True)`` re-checks it.

    Attributes
    ----------
    status : {"optimal", "infeasible"}
    modes : tuple of int
    A, B : tuple of ndarray
        ``A_{i_h}``, ``B_{i_h}``.
    outputs : tuple of (ndarray, ndarray)
        ``(E_{i_h}, F_{i_h})``, the factors of the mode costs.
    gains : tuple of ndarray
    lyapunov : tuple of ndarray
        Lifted ``P_h > 0``: the coordinator is ``h(x) = argmin_h x' P_h x``.
    unlifted : tuple of ndarray
        The solution of the scaled coupled Lyapunov equation, before the lift.
    metzler : ndarray
    scale : float
        ``d``: ``P_h = (1 + d)(Acl_h' (sum_g pi_gh P_g) Acl_h + Ecl_h'Ecl_h)``, a
        relative margin ``d / (1 + d)``.
    lift : LiftedCertificate or None
    bound : float or None
        ``min_h x0' P_h x0`` (lifted ``P_h``): re-checkable by ``check_lm_h2_lmi``.
    unlifted_bound : float or None
        ``min_h x0' P_h x0`` of the unlifted ``P_h``: the guaranteed cost of the rule
        that switches on them, by the direct argument ``V(x_k) >= (1 + d)(stage_k + V(x_{k+1}))``
        with ``V = min_h x'P_h x >= 0`` (so the stage costs sum to at most ``V(x0)``), but
        not re-checkable by ``check_lm_h2_lmi`` (``P_h`` is singular).
    iterations : int
        Fixed-point iterations of the coupled Lyapunov equation (0: solved exactly).
    detail : str
    """

    status: str
    modes: tuple[int, ...]
    A: tuple[np.ndarray, ...]
    B: tuple[np.ndarray, ...]
    outputs: tuple[tuple[np.ndarray, np.ndarray], ...]
    gains: tuple[np.ndarray, ...]
    lyapunov: tuple[np.ndarray, ...]
    unlifted: tuple[np.ndarray, ...]
    metzler: np.ndarray
    scale: float
    lift: LiftedCertificate | None
    bound: float | None
    unlifted_bound: float | None
    iterations: int
    detail: str = ""


def certify_switching(
    A: Sequence[np.ndarray],
    B: Sequence[np.ndarray],
    costs: Sequence[QuadraticCost],
    modes: Sequence[int],
    gains: Sequence[np.ndarray],
    metzler: np.ndarray,
    *,
    x0: np.ndarray | None = None,
    scale: float = 1e-6,
    start: Sequence[np.ndarray] | None = None,
    lift: str = "auto",
) -> Certificate:
    """Certify min-switching among virtual modes with given gains and a given ``Pi``.

    Solves the scaled coupled Lyapunov equation (a Lyapunov-Metzler equality)::

        P_h = (1 + d) (Acl_h' (sum_g pi_gh P_g) Acl_h + Ecl_h'Ecl_h),
        Acl_h = A_{i_h} - B_{i_h} K_h,  Ecl_h = E_{i_h} - F_{i_h} K_h,

    exactly for a 0/1 ``Pi`` (each chain of virtual modes ends in a cycle:
    a Stein equation on its monodromy, then backward steps), by fixed-point
    iteration otherwise (it converges iff
    ``X -> (1 + d) Acl_h' (sum_g pi_gh X_g) Acl_h`` has spectral radius < 1).
    Then ``M_h = P_h - Acl_h'(sum_g pi_gh P_g)Acl_h - Ecl_h'Ecl_h = d/(1 + d) P_h``:
    the inequalities of seed 002 Theorem 3 (P-form) hold with the relative
    margin ``d/(1 + d)``, except that ``P_h`` may be singular where mode
    ``i_h`` forgets, which :func:`lift_certificate` fixes.  By Theorem 3 with
    the virtual modes as modes, the rule ``h(x) = argmin_h x' P_h x``,
    ``u = -K_h x`` on plant mode ``i_h``, is stabilizing and its cost from
    ``x0`` is at most ``min_h x0' P_h x0``.

    Parameters
    ----------
    A, B, costs : per plant mode
    modes : sequence of int
        ``i_h`` of each virtual mode.
    gains : sequence of ndarray
        ``K_h``.
    metzler : ndarray, shape (H, H)
        Column-stochastic ``Pi`` (``pi_gh``: row ``g``, column ``h``).
    x0 : array_like, optional
    scale : float
        ``d > 0``.
    start : sequence of ndarray, optional
        Initial guess of the iteration (default zero).
    lift : {"auto", "projector", "lyapunov"}
        See :func:`lift_certificate`.
    """
    d = _modes(A, B, costs)
    ms = _check_schedule(modes, d.N, "modes")
    H = len(ms)
    Ks = [np.asarray(K, float) for K in gains]
    if len(Ks) != H:
        raise ArgumentError(f"expected {H} gains but found {len(Ks)}", argument="gains")
    for h, K in enumerate(Ks):
        if K.shape != (d.m, d.n):
            raise ArgumentError(f"expected shape {(d.m, d.n)} but found {K.shape}", argument=f"gains[{h}]")
    Pi = np.asarray(metzler, float)
    if Pi.shape != (H, H):
        raise ArgumentError(f"expected shape {(H, H)} but found {Pi.shape}", argument="metzler")
    dev = float(np.abs(Pi.sum(axis=0) - 1.0).max())
    if Pi.min() < -1e-12 or dev > 1e-9:
        raise ArgumentError(f"expected nonnegative entries and columns summing to 1 but found smallest entry "
                            f"{Pi.min():.3g} and column sums off by {dev:.3g}", argument="metzler")
    if not scale > 0:
        raise ArgumentError(f"expected a scale d > 0 but found {scale}", argument="scale")
    x = None if x0 is None else _x0(x0, d.n)
    factors = [c.factor() for c in d.W]
    Acl = np.array([d.A[ms[h]] - d.B[ms[h]] @ Ks[h] for h in range(H)])
    S = np.array([_stage(d.W[ms[h]], Ks[h]) for h in range(H)])
    X0 = None if start is None else np.array([sym(np.asarray(P, float)) for P in start])
    X, it = _coupled_lyapunov(Acl, S, Pi, 1.0 + scale, start=X0)
    base = {"modes": ms, "A": tuple(d.A[i] for i in ms), "B": tuple(d.B[i] for i in ms),
            "outputs": tuple(factors[i] for i in ms), "gains": tuple(Ks), "metzler": Pi.copy(),
            "scale": float(scale), "iterations": it}
    if X is None:
        return Certificate(INFEASIBLE, lyapunov=(), unlifted=(), lift=None, bound=None, unlifted_bound=None,
                           detail="the scaled coupled Lyapunov equation has no solution (the iteration "
                                  "diverges or stalls): these gains with this Pi are not certified", **base)
    unlifted = tuple(X[h] for h in range(H))
    ub = None if x is None else float(min(x @ P @ x for P in unlifted))
    try:
        lifted = lift_certificate(np.array(base["A"]), np.array(base["B"]), base["outputs"], Ks, unlifted, Pi,
                                  method=lift, x0=x)
    except ArgumentError as exc:
        return Certificate(INFEASIBLE, lyapunov=(), unlifted=unlifted, lift=None, bound=None, unlifted_bound=ub,
                           detail=f"lift failed: {exc}", **base)
    bound = None if x is None else float(min(x @ P @ x for P in lifted.lyapunov))
    status = OPTIMAL if lifted.passed else INFEASIBLE
    return Certificate(status, lyapunov=lifted.lyapunov, unlifted=unlifted, lift=lifted, bound=bound,
                       unlifted_bound=ub,
                       detail="certified" if lifted.passed else "margins below target after the lift", **base)


# --------------------------------------------------------------------------------------------
# Relaxed dynamic programming
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class RelaxedDP:
    """The relaxed-DP value function, its coordinator and its certificate (:func:`relaxed_dp`).

    Attributes
    ----------
    status : {"optimal", "infeasible"}
        ``"optimal"``: the set converged and its coordinator is certified.
    value_P : tuple of ndarray
        The final set ``H`` of the value iteration: ``V(x) ~ min_h x' value_P[h] x``.
    modes : tuple of int
        ``i_h``: the plant mode of the Riccati step that produced ``P_h``.
    gains : tuple of ndarray
        ``K_h``, its gain.
    parents : tuple of int
        Index in ``H`` of the element standing for ``P_h``'s parent (the
        matrix the Riccati step was applied to).
    metzler : ndarray
        ``Pi`` of the certificate (column-stochastic, ``H x H``).
    certificate : Certificate
        Lyapunov-Metzler certificate over the virtual modes ``h``; its
        ``lyapunov`` matrices define the coordinator.
    bound : float or None
        Guaranteed cost of the coordinator from ``x0`` (``certificate.bound``).
    value : float
        ``min_h x0' value_P[h] x0``: the DP estimate of the optimal cost over all
        switching sequences (not itself a guarantee).
    iterations : int
    converged : bool
    set_sizes : tuple of int
        ``|H|`` after each iteration.
    pruned_dominated, pruned_irrelevant : int
        Candidates dropped by the dominance test and by the relevance test, in total.
    detail : str
    stopped_by : {"converged", "max_set", "work budget", "max_iterations", "diverged"}
        Why the value iteration ended: ``"max_set"`` when the pruned set of quadratics grew past
        ``max_set`` (default :data:`MAX_QUADRATICS`; there is then no certificate).
    max_set : int
        The cap on the number of quadratics that applied.
    """

    status: str
    value_P: tuple[np.ndarray, ...]
    modes: tuple[int, ...]
    gains: tuple[np.ndarray, ...]
    parents: tuple[int, ...]
    metzler: np.ndarray
    certificate: Certificate | None
    bound: float | None
    value: float
    iterations: int
    converged: bool
    set_sizes: tuple[int, ...]
    pruned_dominated: int
    pruned_irrelevant: int
    detail: str = ""
    stopped_by: str = "converged"
    max_set: int = 0

    @property
    def size(self) -> int:
        """``|H|``."""
        return len(self.value_P)

    def coordinator(self, x: np.ndarray) -> Decision:
        """The coordinator at ``x``: virtual mode ``h = argmin_h x' P_h x``, plant mode ``i_h``, ``u = -K_h x``."""
        if self.certificate is None or not self.certificate.lyapunov:
            raise ArgumentError("expected a certified result but found none (status "
                                f"{self.status!r})", argument="self")
        xv = _x0(x, self.certificate.A[0].shape[0])
        h = int(np.argmin([xv @ P @ xv for P in self.certificate.lyapunov]))
        return Decision(h, self.modes[h], -(self.gains[h] @ xv))


@dataclass(frozen=True, eq=False)
class Decision:
    """One decision of the coordinator (:meth:`RelaxedDP.coordinator`)."""

    virtual: int
    mode: int
    input: np.ndarray


def _riccati_batch(A: np.ndarray, B: np.ndarray, cost: QuadraticCost, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`riccati_step` on a stack of matrices ``P`` (shape ``(H, n, n)``)."""
    PB = P @ B
    G = cost.R[None] + B.T[None] @ PB
    Hm = A.T[None] @ PB + cost.N[None]
    K = np.linalg.solve(G, np.transpose(Hm, (0, 2, 1)))
    Pn = cost.Q[None] + A.T[None] @ P @ A[None] - Hm @ K
    return sym(Pn), K


def _undominated(Ps: np.ndarray, relax: float) -> tuple[np.ndarray, int]:
    """Indices of a subset ``U`` of ``Ps`` such that every dropped ``c`` has a ``P`` in ``U``, ``P <= (1 + relax) c``,
    and the number of pairs compared (the work: each a diagonal screen, some an eigenvalue test).

    Candidates in order of increasing trace (a dominating matrix has the
    smaller trace, up to ``relax``); the necessary diagonal test
    ``diag P <= (1 + relax) diag c`` screens before the eigenvalue test.
    """
    order = np.argsort(np.einsum("hii->h", Ps))
    kept: list[int] = []
    diag = np.einsum("hii->hi", Ps)
    pairs = 0
    for a in order:
        c = Ps[a]
        if kept:
            k = np.array(kept)
            pairs += k.size
            scale = max(float(np.abs(c).max()), 1e-300)
            near = k[(diag[k] <= (1.0 + relax) * diag[a][None] + tolerances.DOMINANCE * scale).all(axis=1)]
            if near.size:
                lam = np.linalg.eigvalsh((1.0 + relax) * c[None] - Ps[near])[:, 0]
                if (lam >= -tolerances.DOMINANCE * scale).any():
                    continue
        kept.append(int(a))
    return np.array(sorted(kept), dtype=int), pairs


def _relevant_states(Ps: np.ndarray, modes: Sequence[int], gains: Sequence[np.ndarray], d: _Modes,
                     x0: np.ndarray, horizon: int) -> np.ndarray:
    """Unit states along the min-switching closed loop of ``Ps`` from ``x0``, and their one-step branches.

    At each state ``x_t`` of the trajectory, also the successor of every mode
    under that mode's best element at ``x_t`` (the alternatives the coordinator
    weighs there).  Quadratic forms are homogeneous, so the states are normalized.
    The trajectory is sequential (one matrix-vector product with the flattened ``Ps`` per
    step); the branches are computed afterwards for all its states at once.
    """
    H = Ps.shape[0]
    flat = Ps.reshape(H, -1)
    Ks = np.asarray(gains)
    modes = np.asarray(modes)
    traj = []
    x = x0 / np.linalg.norm(x0)
    for _ in range(horizon):
        traj.append(x)
        h = int(np.argmin(flat @ np.outer(x, x).ravel()))
        i = modes[h]
        x = d.A[i] @ x - d.B[i] @ (Ks[h] @ x)
        nx = np.linalg.norm(x)
        if not np.isfinite(nx) or nx == 0:
            break
        x = x / nx
    X = np.array(traj)
    vals = _forms(X, Ps)
    out = [X]
    for i in range(d.N):
        idx = np.flatnonzero(modes == i)
        if not idx.size:
            continue
        hb = idx[np.argmin(vals[:, idx], axis=1)]
        Y = X @ d.A[i].T - (Ks[hb] @ X[:, :, None])[:, :, 0] @ d.B[i].T
        ny = np.linalg.norm(Y, axis=1)
        ok = ny > 0
        out.append(Y[ok] / ny[ok, None])
    return np.vstack(out)


def relaxed_dp(
    A: Sequence[np.ndarray],
    B: Sequence[np.ndarray],
    costs: Sequence[QuadraticCost],
    x0: np.ndarray,
    *,
    relax: float = 1e-6,
    relevance: float = 1e-6,
    states: np.ndarray | None = None,
    guides: Sequence[Sequence[int]] = (),
    horizon: int = 50,
    tol: float = 1e-12,
    patience: int = 5,
    max_iterations: int = 3000,
    max_set: int = MAX_QUADRATICS,
    max_work: float = MAX_DP_WORK,
    scale: float = 1e-6,
) -> RelaxedDP:
    """Value function of the optimal switching sequence by relaxed dynamic programming.

    Implements the switched-LQR value iteration of B. Zhang, J. Hu, A. Abate,
    "On the value functions of the discrete-time switched LQR problem", IEEE
    TAC 54(11), 2009 (also D. Görges, M. Izák, S. Liu, "Optimal control and
    scheduling of switched systems", IEEE TAC 56(1), 2011): the optimal
    ``k``-step cost is ``V_k(x) = min_{P in H_k} x'Px`` with ``H_0 = {0}`` and
    ``H_{k+1} = {rho_i(P): P in H_k, i = modes}`` (Riccati steps), pruned in two
    stages:

    * dominance (exact, sufficient): a candidate ``c`` is dropped when a kept
      ``P <= (1 + relax) c`` on the whole space (then
      ``min_{kept} x'Px <= (1 + relax) x'cx`` for every ``x``);
    * relevance (heuristic): ``c`` is kept only if it is within ``(1 + relevance)``
      of the minimum at some state of the relevant cone: the rays through the
      states of the current coordinator's closed loop from ``x0`` (``horizon``
      steps), their one-step alternatives under every mode, and ``states``.

    Dominance alone does not keep the set finite here: on the networked
    models of :mod:`synth.network` no candidate of the first iterations
    dominates another (the set doubles at every step, 512 matrices after 9
    steps for the IP02 pair), because every held-input direction favours a
    different sequence.  Relevance keeps what the coordinator started at
    ``x0`` can use.  The iteration stops when the value at ``x0`` has changed by
    at most ``tol`` (relative) for ``patience`` iterations in a row.  The set itself need not be fixed: near ties on the
    relevant cone swap members from one iteration to the next.

    The coordinator is ``sigma(x) = i_h``, ``u = -K_h x`` with
    ``h = argmin_h x' P_h x``.  Its guarantee does not rest on the pruning: each
    ``P_h = rho_{i_h}(P_parent) = Acl_h' P_parent Acl_h + Ecl_h'Ecl_h``, so with
    ``Pi`` the parent selection (``pi_gh = 1`` for ``g`` the element of the
    final set nearest the parent of ``h``) the set satisfies the
    Lyapunov-Metzler inequalities over the virtual modes ``h`` up to the
    convergence residual.  :func:`certify_switching` solves them exactly, with
    the margin ``scale``, for these ``(i_h, K_h, Pi)`` and lifts the singular
    directions; ``bound = min_h x0' P_h x0`` of the certified ``P_h`` is a
    guaranteed cost of the coordinator built on them (seed 002 Theorem 3 with
    the virtual modes as modes), re-checkable by
    ``synth.problems.lmi_check.check_lm_h2_lmi``.  With a 0/1 ``Pi`` each
    certified ``P_h`` is the cost of following the chain ``h, g(h), ...`` (an
    eventually periodic schedule with fixed gains), so the bound is at least
    the best such schedule's cost; the coordinator re-chooses at every step
    and its actual cost can only be lower.

    Parameters
    ----------
    A, B, costs : per plant mode
    x0 : array_like
        Initial state: of the relevant cone, of ``bound`` and of ``value``.
    relax : float
        Relative relaxation of the dominance test (``>= 0``).
    relevance : float
        Relative band of the relevance test (``>= 0``).
    states : ndarray, shape (S, n), optional
        More states where the value function should be accurate.
    guides : sequence of schedules
        Stabilizing periodic schedules whose chains are never pruned: the
        ``k``-step cost of each of them from each phase stays in the set, so
        ``value`` cannot end above their costs (the relevance test alone can
        settle on a worse sequence: IP02 next to a first-order lag, 7.92112
        against 7.92055 for the best periodic schedule of length 6).
    horizon : int
        Steps of the closed loop whose states make the relevant cone.
    tol : float
        Relative change of the value at ``x0`` per iteration counted as converged.
    patience : int
        Iterations in a row below ``tol``.
    max_iterations : int
    max_set : int
        Stop (status ``"infeasible"``, ``stopped_by="max_set"``, ``detail`` says why) if the pruned
        set grows past this (default :data:`MAX_QUADRATICS`).
    max_work : float
        Stop likewise (``stopped_by="work budget"``) when ``n^2`` times the candidates, the states
        of the relevance test and the pairs the dominance pruning compares, summed over the
        iterations, pass this (default :data:`MAX_DP_WORK`): the relaxed DP is kept where it stays
        small.
    scale : float
        Margin ``d`` of the certificate (:func:`certify_switching`).
    """
    d = _modes(A, B, costs)
    x = _x0(x0, d.n)
    if not np.any(x):
        raise ArgumentError("expected a nonzero initial state but found all zeros", argument="x0")
    if relax < 0 or relevance < 0:
        raise ArgumentError(f"expected relax, relevance >= 0 but found {relax}, {relevance}", argument="relax")
    extra = None
    if states is not None:
        extra = np.atleast_2d(np.asarray(states, float))
        if extra.shape[1] != d.n:
            raise ArgumentError(f"expected states of {d.n} entries but found {extra.shape[1]}", argument="states")
        extra = extra / np.maximum(np.linalg.norm(extra, axis=1, keepdims=True), 1e-300)
    gs = [_check_schedule(g, d.N, f"guides[{k}]") for k, g in enumerate(guides)]
    for k, g in enumerate(gs):
        if periodic_riccati(A, B, costs, g).status != OPTIMAL:
            raise ArgumentError(f"expected stabilizing periodic schedules but found {g} does not stabilize",
                                argument=f"guides[{k}]")
    Hs = np.zeros((1, d.n, d.n))
    info: list[tuple[int, np.ndarray | None, int]] = [(-1, None, -1)]
    tags: list[frozenset[tuple[int, int]]] = [frozenset((k, ph) for k, g in enumerate(gs) for ph in range(len(g)))]
    prevH = Hs
    sizes: list[int] = []
    n_dom = n_irr = calm = 0
    v_prev = math.inf
    converged = False
    detail = ""
    stopped = "max_iterations"
    max_set = _check_count(max_set, "max_set", 10**6)
    if not (isinstance(max_work, (int, float)) and not isinstance(max_work, bool) and max_work > 0):
        raise ArgumentError(f"expected a positive work budget but found {max_work!r}", argument="max_work")
    work = 0
    it = 0
    for it in range(1, max_iterations + 1):
        cP, cK, cmode, cpar = [], [], [], []
        for i in range(d.N):
            P, K = _riccati_batch(d.A[i], d.B[i], d.W[i], Hs)
            cP.append(P)
            cK.append(K)
            cmode += [i] * Hs.shape[0]
            cpar += list(range(Hs.shape[0]))
        allP, allK = np.concatenate(cP), np.concatenate(cK)
        work += allP.shape[0] * d.n ** 2
        if work > max_work or allP.shape[0] * d.n ** 2 > MAX_DP_STEP_WORK:
            detail = (f"the work budget ran out at iteration {it}: n^2 x (candidates, states, pruning pairs) "
                      f"{work:.3g} in all (max_work "
                      f"{max_work:.3g}), {allP.shape[0] * d.n ** 2:.3g} in this iteration (MAX_DP_STEP_WORK "
                      f"{MAX_DP_STEP_WORK:.3g}); {Hs.shape[0]} matrices in the set")
            stopped = "work budget"
            break
        S = _relevant_states(allP, cmode, allK, d, x, horizon)
        if extra is not None:
            S = np.vstack([S, extra])
        vals = _forms(S, allP)
        best = vals.min(axis=1, keepdims=True)
        relevant = np.flatnonzero((vals <= (1.0 + relevance) * best + tolerances.DOMINANCE * np.abs(best)).any(axis=0))
        n_irr += allP.shape[0] - relevant.size
        keep, pairs = _undominated(allP[relevant], relax)
        # the pruning's own cost: the forms at the states, and the pairs the dominance test compared
        work += (S.shape[0] + pairs) * d.n ** 2
        n_dom += relevant.size - keep.size
        keep = relevant[keep]
        # Candidate a continues guide k at phase ph if its parent was at phase ph + 1 and a used mode g_k[ph].
        ctags = [frozenset((k, ph) for k, ph1 in tags[cpar[a]] for ph in [(ph1 - 1) % len(gs[k])]
                           if gs[k][ph] == cmode[a]) for a in range(allP.shape[0])]
        guided = [a for a in range(allP.shape[0]) if ctags[a]]
        keep = np.union1d(keep, np.array(guided, dtype=int)).astype(int)
        prevH = Hs
        Hs = allP[keep]
        info = [(cmode[a], allK[a], cpar[a]) for a in keep]
        tags = [ctags[a] for a in keep]
        sizes.append(Hs.shape[0])
        if Hs.shape[0] > max_set:
            detail = f"the pruned set grew past max_set={max_set} ({Hs.shape[0]} matrices) at iteration {it}"
            stopped = "max_set"
            break
        if not np.isfinite(Hs).all():
            detail = "the value iteration diverges"
            stopped = "diverged"
            break
        v = float(_form(x, Hs).min())
        calm = calm + 1 if it > 1 and abs(v - v_prev) <= tol * abs(v) else 0
        v_prev = v
        if calm >= patience:
            converged = True
            break
    value = float(min(x @ P @ x for P in Hs))
    modes = tuple(int(i) for i, _, _ in info)
    gains = tuple(K for _, K, _ in info)
    Hn = Hs.shape[0]
    if not converged:
        return RelaxedDP(INFEASIBLE, tuple(Hs), modes, gains, (), np.zeros((Hn, Hn)), None, None, value, it,
                         False, tuple(sizes), n_dom, n_irr,
                         detail or f"the set did not converge in {max_iterations} iterations", stopped, max_set)
    # The parent of h lives in the previous set; the nearest element of the final set stands for it.
    parents = []
    for _, _, p in info:
        diff = np.linalg.norm((Hs - prevH[p][None]).reshape(Hn, -1), axis=1)
        parents.append(int(np.argmin(diff)))
    alive = _stable_chains(d, modes, gains, parents, 1.0 + scale)
    dropped = Hn - len(alive)
    if not alive:
        return RelaxedDP(INFEASIBLE, tuple(Hs), modes, gains, tuple(parents), np.zeros((Hn, Hn)), None, None,
                         value, it, True, tuple(sizes), n_dom, n_irr,
                         "every parent chain of the set ends in a cycle that does not stabilize", "converged", max_set)
    index = {h: a for a, h in enumerate(alive)}
    Hs = Hs[alive]
    modes = tuple(modes[h] for h in alive)
    gains = tuple(gains[h] for h in alive)
    parents = [index[parents[h]] for h in alive]
    Hn = len(alive)
    Pi = np.zeros((Hn, Hn))
    for h, g in enumerate(parents):
        Pi[g, h] = 1.0
    cert = certify_switching(A, B, costs, modes, gains, Pi, x0=x, scale=scale, start=Hs)
    status = OPTIMAL if cert.status == OPTIMAL else INFEASIBLE
    detail = cert.detail + (f"; {dropped} element(s) whose parent chain ends in a non-stabilizing cycle "
                            "left out of the coordinator" if dropped else "")
    return RelaxedDP(status, tuple(Hs), modes, gains, tuple(parents), Pi, cert, cert.bound, value, it, True,
                     tuple(sizes), n_dom, n_irr, detail, "converged", max_set)


def _stable_chains(d: _Modes, modes: Sequence[int], gains: Sequence[np.ndarray], parents: Sequence[int],
                   s: float) -> list[int]:
    """Elements whose chain ``h -> parents[h] -> ...`` ends in a cycle with ``s^L rho(monodromy)^2 < 1``."""
    H = len(parents)
    verdict: dict[int, bool] = {}
    for h0 in range(H):
        path, h = [], h0
        while h not in verdict and h not in path:
            path.append(h)
            h = parents[h]
        if h in verdict:
            ok = verdict[h]
        else:
            cyc = path[path.index(h):]
            # Along the chain the state moves h -> parents[h]: the cycle's monodromy multiplies in that order.
            rad = _radius([d.A[modes[g]] - d.B[modes[g]] @ gains[g] for g in cyc])
            ok = s ** len(cyc) * rad ** 2 < 1.0
            for g in cyc:
                verdict[g] = ok
        for g in path:
            verdict.setdefault(g, ok)
    return [h for h in range(H) if verdict[h]]


@dataclass(frozen=True, eq=False)
class SimulatedCoordinator:
    """A closed-loop run of a min-switching coordinator (:func:`simulate_coordinator`).

    Attributes
    ----------
    cost : float
        ``sum_k [x_k; u_k]' W_{sigma_k} [x_k; u_k]``.
    modes : tuple of int
        ``sigma_k`` (plant modes).
    virtual : tuple of int
        ``h_k``.
    states : ndarray, shape (steps + 1, n)
    """

    cost: float
    modes: tuple[int, ...]
    virtual: tuple[int, ...]
    states: np.ndarray


def simulate_coordinator(
    A: Sequence[np.ndarray],
    B: Sequence[np.ndarray],
    costs: Sequence[QuadraticCost],
    lyapunov: Sequence[np.ndarray],
    modes: Sequence[int],
    gains: Sequence[np.ndarray],
    x0: np.ndarray,
    *,
    steps: int = 1000,
) -> SimulatedCoordinator:
    """Run ``h_k = argmin_h x_k' P_h x_k``, ``u_k = -K_h x_k`` on plant mode ``i_h`` for ``steps`` steps."""
    d = _modes(A, B, costs)
    x = _x0(x0, d.n)
    ms = _check_schedule(modes, d.N, "modes")
    Ps = np.array([np.asarray(P, float) for P in lyapunov])
    Ks = [np.asarray(K, float) for K in gains]
    xs = [x.copy()]
    J = 0.0
    sig, hs = [], []
    for _ in range(steps):
        h = int(np.argmin(_form(x, Ps)))
        i = ms[h]
        u = -(Ks[h] @ x)
        J += d.W[i].stage(x, u)
        x = d.A[i] @ x + d.B[i] @ u
        xs.append(x.copy())
        sig.append(i)
        hs.append(h)
    return SimulatedCoordinator(float(J), tuple(sig), tuple(hs), np.array(xs))


# --------------------------------------------------------------------------------------------
# Rollout on a periodic schedule
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Rollout:
    """The rollout coordinator of a base periodic schedule (:func:`rollout`).

    Virtual mode ``h = (i_h, l_h)``: serve plant mode ``i_h`` with the gain ``K_h`` that is
    optimal for one step followed by the base schedule from its phase ``l_h``; its value
    ``x' P_h x`` with ``P_h = rho_{i_h}(P^base_{l_h})``.

    Attributes
    ----------
    base : PeriodicSolution
        The base schedule (phase 0 = its best start from ``x0``).
    lyapunov : tuple of ndarray
        ``P_h``.
    modes : tuple of int
        ``i_h``.
    phases : tuple of int
        ``l_h``: the base phase the step hands over to.
    gains : tuple of ndarray
        ``K_h`` (``u = -K_h x``).
    bound : float or None
        ``min_h x0' P_h x0``: the certified cost of the rollout from ``x0`` (docstring of
        :func:`rollout`).
    base_cost : float or None
        ``min_l x0' P^base_l x0``: the base schedule's cost from ``x0`` at its best phase.
    """

    base: PeriodicSolution
    lyapunov: tuple[np.ndarray, ...]
    modes: tuple[int, ...]
    phases: tuple[int, ...]
    gains: tuple[np.ndarray, ...]
    bound: float | None
    base_cost: float | None

    def value(self, x: np.ndarray) -> float:
        """``min_h x' P_h x``: the rollout's certified cost from ``x``."""
        return float(_form(np.asarray(x, float).ravel(), np.array(self.lyapunov)).min())

    def base_value(self, x: np.ndarray) -> float:
        """``V_base(x) = min_l x' P^base_l x``: the base schedule's cost from ``x`` at its best phase."""
        return float(_form(np.asarray(x, float).ravel(), np.array(self.base.P)).min())


def rollout(
    A: Sequence[np.ndarray],
    B: Sequence[np.ndarray],
    costs: Sequence[QuadraticCost],
    base: PeriodicSolution | Sequence[int],
    x0: np.ndarray | None = None,
) -> Rollout:
    """The rollout coordinator of a periodic schedule, certified by the schedule's value function.

    Implements rollout on a periodic base policy (D. Antunes, W. P. M. H. Heemels,
    "Rollout event-triggered control: beyond periodic control performance", IEEE TAC
    59(12), 2014; D. P. Bertsekas, *Dynamic Programming and Optimal Control*, vol. I,
    ch. 6): at each step, serve the mode ``i`` and take the input that minimize the
    stage cost plus the base schedule's cost-to-go from the next state, the base entered
    at any of its phases ``l``::

        sigma(x), u(x) = argmin_{i, l, u} [x; u]' W_i [x; u] + (A_i x + B_i u)' P_l (A_i x + B_i u)
                       = argmin_{h = (i, l)} x' rho_i(P_l) x,   u = -K_i(P_l) x,

    with ``P_l`` the base's periodic Riccati solution (:func:`periodic_riccati`).

    Why its cost never exceeds the base's, from any state: let
    ``V_base(x) = min_l x' P_l x`` (the base schedule from ``x`` at its best phase) and
    ``Q(x) = min_h x' P_h x``, ``P_h = rho_{i_h}(P_{l_h})``.  Since
    ``P_l = rho_{s_l}(P_{l+1})`` is one of the ``P_h``,
    ``V_base(x) >= Q(x) = stage(x, sigma(x)) + V_base(f(x))``, the minimum over the
    successors' phases.  Along the rollout's closed loop, therefore,
    ``stage_k <= V_base(x_k) - V_base(x_{k+1})`` for ``k >= 1`` and
    ``stage_0 + V_base(x_1) = Q(x_0)``; summing, the cost from ``x_0`` is at most
    ``Q(x_0) <= V_base(x_0)``: ``V_base`` is a Lyapunov function of the rollout and
    ``bound = Q(x0)`` its certified cost (and ``Q(x_k)`` that of the rest of the run, as
    ``Q <= V_base``).  In Lyapunov-Metzler terms: the virtual modes ``h`` with the 0/1
    ``Pi`` that maps ``h`` to the virtual mode ``(s_{l_h}, l_h + 1)`` satisfy the
    inequalities of seed 002 Theorem 3 with equality (no margin), as the relaxed-DP
    chains do.

    Parameters
    ----------
    A, B, costs : per plant mode
    base : PeriodicSolution or sequence of int
        A stabilizing periodic schedule (solved here when a schedule is given).
    x0 : array_like, optional
        Then ``bound`` and ``base_cost``.

    Raises
    ------
    ArgumentError
        A base schedule that does not stabilize.
    """
    d = _modes(A, B, costs)
    sol = base if isinstance(base, PeriodicSolution) else periodic_riccati(A, B, costs, base)
    if sol.status != OPTIMAL:
        raise ArgumentError(f"expected a stabilizing base schedule but found {sol.schedule} ({sol.detail})",
                            argument="base")
    L = len(sol.P)
    Pl = np.array(sol.P)
    Ps, Ks, modes, phases = [], [], [], []
    for i in range(d.N):
        P, K = _riccati_batch(d.A[i], d.B[i], d.W[i], Pl)
        for ph in range(L):
            Ps.append(P[ph])
            Ks.append(K[ph])
            modes.append(i)
            phases.append(ph)
    bound = base_cost = None
    if x0 is not None:
        x = _x0(x0, d.n)
        bound = float(_form(x, np.array(Ps)).min())
        base_cost = float(_form(x, Pl).min())
    return Rollout(sol, tuple(Ps), tuple(modes), tuple(phases), tuple(Ks), bound, base_cost)


@dataclass(frozen=True, eq=False)
class RolloutRuns:
    """The rollout's closed loop from many initial states at once (:func:`simulate_rollout`).

    Attributes
    ----------
    costs : ndarray
        Per start, the summed stage costs.
    steps : ndarray of int
        Per start, the steps run.
    tails : ndarray
        Per start, ``Q(x_end)``: a certified bound on the cost of the rest of the run.
    bounds, base : ndarray
        Per start, ``Q(x_0)`` (the rollout's certified cost) and ``V_base(x_0)``.
    modes : tuple of int
        The served modes of the first start.
    """

    costs: np.ndarray
    steps: np.ndarray
    tails: np.ndarray
    bounds: np.ndarray
    base: np.ndarray
    modes: tuple[int, ...]


def simulate_rollout(
    A: Sequence[np.ndarray],
    B: Sequence[np.ndarray],
    costs: Sequence[QuadraticCost],
    ro: Rollout,
    x0: np.ndarray,
    *,
    max_steps: int = 20000,
    rtol: float = tolerances.ROLLOUT_TAIL,
) -> RolloutRuns:
    """Run the rollout coordinator from each row of ``x0`` (``(S, n)`` or one state), vectorized over starts.

    A start stops when ``Q(x_k)`` (the certified cost of the rest, :func:`rollout`) falls
    below ``rtol`` times its summed stage costs, or after ``max_steps``; ``tails`` reports
    ``Q`` there, so ``costs <= true cost <= costs + tails``.
    """
    d = _modes(A, B, costs)
    X = np.array(np.atleast_2d(np.asarray(x0, float)))
    if X.shape[1] != d.n or not np.all(np.isfinite(X)):
        raise ArgumentError(f"expected states of {d.n} finite entries", argument="x0")
    max_steps = _check_count(max_steps, "max_steps", 10**7)
    S = X.shape[0]
    Ps = np.array(ro.lyapunov)
    Ks = np.array(ro.gains)  # (H, m, n)
    modes = np.array(ro.modes)
    Acl = np.array([d.A[i] - d.B[i] @ Ks[h] for h, i in enumerate(modes)])  # (H, n, n)
    Stage = np.array([_stage(d.W[i], Ks[h]) for h, i in enumerate(modes)])
    vals = _forms(X, Ps)
    bounds = vals.min(axis=1)
    base = _forms(X, np.array(ro.base.P)).min(axis=1)
    J = np.zeros(S)
    steps = np.zeros(S, int)
    tails = bounds.copy()
    active = np.ones(S, bool)
    first: list[int] = []
    for _ in range(max_steps):
        idx = np.flatnonzero(active)
        if not idx.size:
            break
        Xa = X[idx]
        v = _forms(Xa, Ps)
        h = np.argmin(v, axis=1)
        tails[idx] = v[np.arange(idx.size), h]
        stop = tails[idx] <= rtol * J[idx]
        if stop.any():
            active[idx[stop]] = False
            idx, Xa, h = idx[~stop], Xa[~stop], h[~stop]
            if not idx.size:
                break
        if active[0] and idx[0] == 0:
            first.append(int(modes[h[0]]))
        J[idx] += np.sum((Stage[h] @ Xa[:, :, None])[:, :, 0] * Xa, axis=1)
        X[idx] = (Acl[h] @ Xa[:, :, None])[:, :, 0]
        steps[idx] += 1
    if active.any():
        tails[active] = _forms(X[active], Ps).min(axis=1)
    return RolloutRuns(J, steps, tails, bounds, base, tuple(first))
