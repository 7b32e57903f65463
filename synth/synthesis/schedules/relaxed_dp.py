"""The value function of the optimal switching sequence by relaxed dynamic programming.

:func:`relaxed_dp` keeps it as a minimum of quadratic forms, with its state-feedback
coordinator and a Lyapunov-Metzler certificate of the coordinator's cost
(:mod:`synth.synthesis.schedules.certificate`); :func:`simulate_coordinator` runs a
min-switching coordinator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from synth import tolerances
from synth.errors import ArgumentError
from synth.sampling import QuadraticCost
from synth.synthesis.schedules.certificate import Certificate, certify_switching
from synth.synthesis.schedules.modes import (
    INFEASIBLE,
    OPTIMAL,
    ModeData,
    check_count,
    check_schedule,
    check_x0,
    mode_data,
    quadratic_form,
    quadratic_forms,
    riccati_batch,
)
from synth.synthesis.schedules.periodic import monodromy_radius, periodic_riccati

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
        xv = check_x0(x, self.certificate.A[0].shape[0])
        h = int(np.argmin([xv @ P @ xv for P in self.certificate.lyapunov]))
        return Decision(h, self.modes[h], -(self.gains[h] @ xv))


@dataclass(frozen=True, eq=False)
class Decision:
    """One decision of the coordinator (:meth:`RelaxedDP.coordinator`)."""

    virtual: int
    mode: int
    input: np.ndarray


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


def _relevant_states(Ps: np.ndarray, modes: Sequence[int], gains: Sequence[np.ndarray], d: ModeData,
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
    vals = quadratic_forms(X, Ps)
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
    d = mode_data(A, B, costs)
    x = check_x0(x0, d.n)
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
    gs = [check_schedule(g, d.N, f"guides[{k}]") for k, g in enumerate(guides)]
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
    max_set = check_count(max_set, "max_set", 10**6)
    if not (isinstance(max_work, (int, float)) and not isinstance(max_work, bool) and max_work > 0):
        raise ArgumentError(f"expected a positive work budget but found {max_work!r}", argument="max_work")
    work = 0
    it = 0
    for it in range(1, max_iterations + 1):
        cP, cK, cmode, cpar = [], [], [], []
        for i in range(d.N):
            P, K = riccati_batch(d.A[i], d.B[i], d.W[i], Hs)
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
        vals = quadratic_forms(S, allP)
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
        v = float(quadratic_form(x, Hs).min())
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


def _stable_chains(d: ModeData, modes: Sequence[int], gains: Sequence[np.ndarray], parents: Sequence[int],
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
            rad = monodromy_radius([d.A[modes[g]] - d.B[modes[g]] @ gains[g] for g in cyc])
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
    d = mode_data(A, B, costs)
    x = check_x0(x0, d.n)
    ms = check_schedule(modes, d.N, "modes")
    Ps = np.array([np.asarray(P, float) for P in lyapunov])
    Ks = [np.asarray(K, float) for K in gains]
    xs = [x.copy()]
    J = 0.0
    sig, hs = [], []
    for _ in range(steps):
        h = int(np.argmin(quadratic_form(x, Ps)))
        i = ms[h]
        u = -(Ks[h] @ x)
        J += d.W[i].stage(x, u)
        x = d.A[i] @ x + d.B[i] @ u
        xs.append(x.copy())
        sig.append(i)
        hs.append(h)
    return SimulatedCoordinator(float(J), tuple(sig), tuple(hs), np.array(xs))
