"""Lyapunov-Metzler certificates of min-switching among virtual modes, and their lift to ``P > 0``.

:func:`certify_switching` solves the scaled coupled Lyapunov equation of given gains and a given
``Pi``; :func:`lift_certificate` makes its Lyapunov matrices positive definite where the modes
forget (a network's overwritten held inputs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from synth import tolerances
from synth.errors import ArgumentError
from synth.linear import sym
from synth.sampling import QuadraticCost
from synth.synthesis.schedules.modes import INFEASIBLE, OPTIMAL, check_schedule, check_x0, mode_data, stage_weight
from synth.synthesis.schedules.periodic import DIVERGENCE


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
    x = None if x0 is None else check_x0(x0, n)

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
    d = mode_data(A, B, costs)
    ms = check_schedule(modes, d.N, "modes")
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
    x = None if x0 is None else check_x0(x0, d.n)
    factors = [c.factor() for c in d.W]
    Acl = np.array([d.A[ms[h]] - d.B[ms[h]] @ Ks[h] for h in range(H)])
    S = np.array([stage_weight(d.W[ms[h]], Ks[h]) for h in range(H)])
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
