"""Optimal control of a fixed periodic schedule: the periodic Riccati equation.

:func:`periodic_riccati` (the lifted DARE, else value iteration, then policy iteration; block by
block when the data split into independent blocks of states) and :func:`schedule_cost` (a finite
prefix, then a periodic schedule).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from synth import tolerances
from synth.linear import sym
from synth.problems.riccati_blocks import reaching, weight_blocks
from synth.sampling import QuadraticCost
from synth.synthesis.schedules.modes import (
    INFEASIBLE,
    OPTIMAL,
    ModeData,
    check_schedule,
    check_x0,
    mode_data,
    modes_plant,
    riccati_pair,
    stage_weight,
)

#: A cost-to-go this many times larger than after the first cycle: the schedule does not stabilize.
DIVERGENCE = 1e12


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


def _closed(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> np.ndarray:
    return A - B @ K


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


def monodromy_radius(Acl: list[np.ndarray]) -> float:
    """Spectral radius of ``Acl[-1] ... Acl[0]``."""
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
    d = mode_data(A, B, costs)
    s = check_schedule(schedule, d.N)
    x = None if x0 is None else check_x0(x0, d.n)
    return periodic_split(d, split_modes(d), s, x, max_cycles, tol, policy_steps)


def periodic_split(d: ModeData, parts: list[tuple[tuple[int, ...], ModeData]], s: tuple[int, ...],
                   x: np.ndarray | None, max_cycles: int = 20000, tol: float = tolerances.PERIODIC_RICCATI,
                   policy_steps: int = 8) -> PeriodicSolution:
    """:func:`periodic_riccati` of validated data split by :func:`split_modes`."""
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


def split_modes(d: ModeData) -> list[tuple[tuple[int, ...], ModeData]]:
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
        out.append((tuple(int(k) for k in idx), ModeData(modes_plant(As, Bs, d.plant.period), tuple(Ws))))
    return out


def _periodic_riccati(d: ModeData, s: tuple[int, ...], x: np.ndarray | None, max_cycles: int, tol: float,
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
            X, K = riccati_pair(d.A[s[ph]], d.B[s[ph]], d.W[s[ph]], X)
            Ps[ph], Ks[ph] = X, K
        if monodromy_radius([_closed(d.A[s[ph]], d.B[s[ph]], Ks[ph]) for ph in range(L)]) < 1.0:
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
            X, K = riccati_pair(d.A[s[ph]], d.B[s[ph]], d.W[s[ph]], X)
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
    rad = monodromy_radius(Acl)
    if rad >= 1.0:
        what = "does not converge" if not converged else "converges to a non-stabilizing solution"
        return _infeasible(s, cycles, f"the value iteration {what} (monodromy radius {rad:.6g})")
    steps = 0
    dK_prev = math.inf
    for steps in range(1, policy_steps + 1):
        S = [stage_weight(d.W[s[ph]], Ks[ph]) for ph in range(L)]
        Pe = _periodic_lyapunov(Acl, S)
        if Pe is None:
            break
        newK = [riccati_pair(d.A[s[ph]], d.B[s[ph]], d.W[s[ph]], Pe[(ph + 1) % L])[1] for ph in range(L)]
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
        X, K = riccati_pair(d.A[s[ph]], d.B[s[ph]], d.W[s[ph]], X)
        Ps[ph], Ks[ph] = X, K
    Acl = [_closed(d.A[s[ph]], d.B[s[ph]], Ks[ph]) for ph in range(L)]
    rad = monodromy_radius(Acl)
    big = max(1.0, max(float(np.linalg.norm(P, 2)) for P in Ps))
    res = max(float(np.linalg.norm(Ps[ph] - riccati_pair(d.A[s[ph]], d.B[s[ph]], d.W[s[ph]], Ps[(ph + 1) % L])[0], 2))
              for ph in range(L)) / big
    if rad >= 1.0:
        return _infeasible(s, cycles + steps, f"the periodic solution does not stabilize (monodromy radius "
                                                 f"{rad:.6g})")
    cost = None if x is None else float(x @ Ps[0] @ x)
    return PeriodicSolution(s, OPTIMAL, tuple(Ps), tuple(Ks), cost, rad, res, cycles + steps,
                            "converged" if converged else "polished after the cycle limit")


def _lifted_solution(d: ModeData, s: tuple[int, ...]) -> np.ndarray | None:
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
    d = mode_data(A, B, costs)
    pre = () if len(prefix) == 0 else check_schedule(prefix, d.N, "prefix")
    per = periodic_riccati(A, B, costs, cycle)
    x = np.asarray(x0, float).ravel()
    if per.status != OPTIMAL:
        return ScheduleCost(pre, per.schedule, INFEASIBLE, math.inf, None, (), per)
    X = per.P[phase % len(per.P)]
    gains: list[np.ndarray] = []
    for i in reversed(pre):
        X, K = riccati_pair(d.A[i], d.B[i], d.W[i], X)
        gains.append(K)
    return ScheduleCost(pre, per.schedule, OPTIMAL, float(x @ X @ x), X, tuple(reversed(gains)), per)
