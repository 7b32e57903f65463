"""The rollout coordinator of a periodic schedule, certified by the schedule's value function.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from synth import tolerances
from synth.errors import ArgumentError
from synth.sampling import QuadraticCost
from synth.synthesis.schedules.modes import (
    OPTIMAL,
    check_count,
    check_x0,
    mode_data,
    quadratic_form,
    quadratic_forms,
    riccati_batch,
    stage_weight,
)
from synth.synthesis.schedules.periodic import PeriodicSolution, periodic_riccati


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
        return float(quadratic_form(np.asarray(x, float).ravel(), np.array(self.lyapunov)).min())

    def base_value(self, x: np.ndarray) -> float:
        """``V_base(x) = min_l x' P^base_l x``: the base schedule's cost from ``x`` at its best phase."""
        return float(quadratic_form(np.asarray(x, float).ravel(), np.array(self.base.P)).min())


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
    d = mode_data(A, B, costs)
    sol = base if isinstance(base, PeriodicSolution) else periodic_riccati(A, B, costs, base)
    if sol.status != OPTIMAL:
        raise ArgumentError(f"expected a stabilizing base schedule but found {sol.schedule} ({sol.detail})",
                            argument="base")
    L = len(sol.P)
    Pl = np.array(sol.P)
    Ps, Ks, modes, phases = [], [], [], []
    for i in range(d.N):
        P, K = riccati_batch(d.A[i], d.B[i], d.W[i], Pl)
        for ph in range(L):
            Ps.append(P[ph])
            Ks.append(K[ph])
            modes.append(i)
            phases.append(ph)
    bound = base_cost = None
    if x0 is not None:
        x = check_x0(x0, d.n)
        bound = float(quadratic_form(x, np.array(Ps)).min())
        base_cost = float(quadratic_form(x, Pl).min())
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
    d = mode_data(A, B, costs)
    X = np.array(np.atleast_2d(np.asarray(x0, float)))
    if X.shape[1] != d.n or not np.all(np.isfinite(X)):
        raise ArgumentError(f"expected states of {d.n} finite entries", argument="x0")
    max_steps = check_count(max_steps, "max_steps", 10**7)
    S = X.shape[0]
    Ps = np.array(ro.lyapunov)
    Ks = np.array(ro.gains)  # (H, m, n)
    modes = np.array(ro.modes)
    Acl = np.array([d.A[i] - d.B[i] @ Ks[h] for h, i in enumerate(modes)])  # (H, n, n)
    Stage = np.array([stage_weight(d.W[i], Ks[h]) for h, i in enumerate(modes)])
    vals = quadratic_forms(X, Ps)
    bounds = vals.min(axis=1)
    base = quadratic_forms(X, np.array(ro.base.P)).min(axis=1)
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
        v = quadratic_forms(Xa, Ps)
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
        tails[active] = quadratic_forms(X[active], Ps).min(axis=1)
    return RolloutRuns(J, steps, tails, bounds, base, tuple(first))
