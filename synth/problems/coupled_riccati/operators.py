"""The maps the iterations of the coupled Riccati equations are made of.

The Riccati step ``R_i(X)`` and its gains (:mod:`synth.problems.coupled_riccati`), the
single-mode CARE (Laub's Schur method), the closed-loop coupled Stein / Lyapunov operator of
:mod:`synth.problems.stein` and its certified solve, the residual of the fixed-point equations
and the closed loop's spectral radius (abscissa).

A gain ``K_i = G_i^+ H_i`` with a pseudo-inverse (eigenvalues of ``G_i`` below
:data:`synth.tolerances.GAIN_RCOND` times its scale ``||B_i||^2 ||X_i|| + ||F_i'F_i||``
dropped: they are rounding noise of the sum) is the minimum-norm minimizer when ``G_i`` is
singular (``range H_i`` lies in ``range G_i`` because
``[A B]'X[A B] + [E F]'[E F] >= 0``).  Its value ``A'XA + E'E - H'G^+H`` is
the cost of that very gain, so a truncation can only overstate the cost,
never produce an unachievable one.  A mode without input (``B_i`` with no
columns) has no gain: its recursion is a Stein / Lyapunov one.

Cost
----
Each Newton step, each stability test of the value iteration's gains and the
final polish is one closed-loop linear solve (two right sides: ``Q_K`` and the
certificate's ``I``), by :class:`synth.problems.stein.CoupledOperator`:

* up to :data:`synth.problems.stein.DENSE_UNKNOWNS` unknowns ``N n(n+1)/2``
  (every shipped spec), a dense LU of the Kronecker system on the symmetric
  parts, ``O(N^3 n^6)``, cheaper than anything iterative at these sizes;
* beyond, BiCGSTAB on the matrix-free operator, each product
  ``O(N n^3 + N^2 n^2)`` (batched ``@``; continuous time preconditioned by the
  per-mode Lyapunov part, solved by Bartels-Stewart on Schur forms computed
  once per operator), times an iteration count that grows like
  ``1/(1 - rho(L_K))``: tens to a few hundred on the IP02 networks.

The stability proof does not depend on the route: ``Y`` is accepted only with
``Y > 0`` and ``||I - (Y - L_K(Y))_i||_2 <= 1/2`` computed from ``Y`` itself
(:meth:`~synth.problems.stein.CoupledOperator.certifies`), so that
``Y - L_K(Y) >= I/2 > 0`` (continuous: ``-Lambda_K(Y) >= I/2``), which proves
``rho(L_K) < 1`` (``alpha(Lambda_K) < 0``) whatever the solver's accuracy.  A
Krylov solution is accepted only with a true relative residual below
:data:`synth.tolerances.KRYLOV_ACCEPT`.  A Krylov solve that does not get
there is not a verdict: it is repeated densely up to
:data:`synth.problems.stein.FALLBACK_UNKNOWNS` unknowns; beyond, the gains are
not used, and a point that ends without a verdict is ``"unresolved"`` with the
solver's failure in its reason.  The value iteration's stability tests (most of
whose gains do not stabilize) use a small iteration budget and no fallback; the
last tested gains are retried with both before the iteration gives up.  The
spectral radius of a Krylov-route result is computed on first access (ARPACK
on ``(I - L_K)^{-1}``; the certificate has already proven the bound).  Run with
one BLAS thread per process (a multithreaded BLAS is many times slower on these
sizes).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from synth import tolerances
from synth.linear import sym
from synth.problems.stein import CoupledOperator, couple, coupled_radius

if TYPE_CHECKING:
    from synth.problems.coupled_riccati.problem import CoupledRiccatiProblem


def riccati_step(prob: CoupledRiccatiProblem, Pi: np.ndarray, P: np.ndarray, Q: np.ndarray):
    """``R_i(sum_j pi_ji P_j)`` for all modes, and the minimizing gains (:mod:`synth.problems.coupled_riccati`)."""
    A, B = prob._A, prob._B
    X = couple(Pi, P)
    XB = X @ B
    G = np.swapaxes(B, 1, 2) @ XB + prob._R
    H = np.swapaxes(XB, 1, 2) @ A + np.swapaxes(prob._S, 1, 2)
    scale = prob._bnorm * np.abs(X).max(axis=(1, 2)) + np.abs(prob._R).max(axis=(1, 2), initial=0.0)
    K = _gains(G, H, scale)
    Pn = np.swapaxes(A, 1, 2) @ X @ A + Q - np.swapaxes(H, 1, 2) @ K
    return sym(Pn), K


def _gains(G: np.ndarray, H: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``K_i = G_i^+ H_i``, eigenvalues of ``G_i`` below ``GAIN_RCOND * scale_i`` dropped (:mod:`synth.tolerances`)."""
    N, m, n = H.shape
    if m == 0:
        return np.zeros((N, 0, n))
    floor = tolerances.GAIN_RCOND * np.maximum(scale, 1e-300)
    if m == 1:
        g = G[:, 0, 0]
        keep = g > floor
        return np.where(keep[:, None, None], H / np.where(keep, g, 1.0)[:, None, None], 0.0)
    lam, V = np.linalg.eigh(G)
    keep = lam > floor[:, None]
    inv = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
    return V @ (inv[:, :, None] * (np.swapaxes(V, 1, 2) @ H))


def care(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, S: np.ndarray) -> np.ndarray | None:
    """Stabilizing solution of ``A'P + PA - (PB + S) R^{-1} (B'P + S') + Q = 0``, or ``None``.

    Laub's Schur method (A. J. Laub, "A Schur method for solving algebraic
    Riccati equations", IEEE Trans. Autom. Control 24(6), 1979): the stable
    invariant subspace ``[U1; U2]`` of the Hamiltonian gives ``P = U2 U1^{-1}``.
    ``scipy.linalg.solve_continuous_are`` computes the same with balancing and
    a generalized eigenproblem, about fifty times slower on these sizes.
    """
    n = A.shape[0]
    RiS = np.linalg.solve(R, S.T)
    RiB = np.linalg.solve(R, B.T)
    Ah = A - B @ RiS
    H = np.block([[Ah, -B @ RiB], [-(Q - S @ RiS), -Ah.T]])
    T, U, k = scipy.linalg.schur(H, sort="lhp")
    if k != n or np.abs(np.diag(T)[:n].real).min() <= 1e-12 * max(1.0, float(np.abs(T).max())):
        return None
    try:
        P = np.linalg.solve(U[:n, :n].T, U[n:, :n].T).T
    except np.linalg.LinAlgError:
        return None
    return sym(P) if np.all(np.isfinite(P)) else None


def closed_loop(prob: CoupledRiccatiProblem, K: np.ndarray):
    """``Acl_i = A_i - B_i K_i`` and the closed-loop stage weight ``Q_K`` of the working data, stacked."""
    Acl = prob._A - prob._B @ K
    KT = np.swapaxes(K, 1, 2)
    SK = prob._S @ K
    QK = prob._Q - SK - np.swapaxes(SK, 1, 2) + KT @ prob._R @ K
    return Acl, sym(QK)


def closed_loop_operator(prob: CoupledRiccatiProblem, Pi: np.ndarray, Acl: np.ndarray) -> CoupledOperator:
    """The closed-loop coupled Stein / Lyapunov operator ``T`` at ``Acl`` (:mod:`synth.problems.stein`)."""
    return CoupledOperator(Acl, Pi, discrete=prob.discrete, margin=prob.margin,
                           dense_unknowns=prob.dense_unknowns, vech=prob._vech)


def stabilizing_solve(prob: CoupledRiccatiProblem, Pi: np.ndarray, K: np.ndarray, *,
                      identity_too: bool = False, x0: np.ndarray | None = None,
                      y0: np.ndarray | None = None, failures: list[str] | None = None,
                      fallback: bool = True):
    """Solve the closed-loop coupled Stein / Lyapunov equation at ``K`` if ``K`` stabilizes.

    Also solves it with right side ``I``: a solution ``Y > 0`` of ``Y - L_K(Y) = I``
    (``Lambda_K(Y) = -I``) proves ``rho(L_K) < 1`` (``alpha(Lambda_K) < 0``).  The proof is
    checked a posteriori on ``Y`` itself, whichever route solved it
    (:meth:`~synth.problems.stein.CoupledOperator.certifies`: ``Y > 0`` and
    ``||I - T(Y)_i||_2 <= 1/2``, so ``Y - L_K(Y) >= I/2 > 0``).  ``x0`` and ``y0`` (stacked) are
    Krylov starts for ``P`` and ``Y`` (the previous Newton step's).  Returns ``P`` (stacked), or ``(P, Y)`` with
    ``identity_too``, or ``None``; when ``None`` comes from a solve that failed rather than from
    gains that do not stabilize, the reason is appended to ``failures``.
    """
    N, n = prob.modes, prob.n
    Acl, QK = closed_loop(prob, K)
    op = closed_loop_operator(prob, Pi, Acl)
    eyes = np.broadcast_to(np.eye(n), (N, n, n))
    if op.dense:
        sol = op.solve(np.stack([QK, eyes]))
        if sol is None:
            return None
        P, Y = sol
        if not op.certifies(Y):
            return None
    else:
        # The certificate first: most gains tried by the value iteration do not stabilize (and
        # some of them are proven unstable by their diagonal blocks alone).
        with np.errstate(all="ignore"):
            bound = op.diagonal_bound()
            if not bound < (1.0 if prob.discrete else 0.0):
                return None
        def solved(rhs, start):
            out = op.solve(rhs, x0=start, fallback=fallback)
            if out is None and failures is not None and op.failure:
                failures.append(op.failure)
            return out

        Y = solved(eyes, y0)
        if Y is None or not op.certifies(Y):
            return None
        P = solved(QK, x0)
        if P is None:
            return None
    return (P, Y) if identity_too else P


def gain_of(prob: CoupledRiccatiProblem, Pi: np.ndarray, P: np.ndarray) -> np.ndarray:
    """The gains of ``P``: those of the Riccati step (discrete), ``R_i^+ (B_i'P_i + S_i')`` (continuous)."""
    if prob.discrete:
        return riccati_step(prob, Pi, P, prob._Q)[1]
    # K_i = R_i^+ (B_i'P_i + S_i'); padded columns have zero B and S, hence zero gain.
    H = np.swapaxes(prob._B, 1, 2) @ P + np.swapaxes(prob._S, 1, 2)
    return _gains(prob._R, H, np.abs(prob._R).max(axis=(1, 2), initial=0.0))


def residual(prob: CoupledRiccatiProblem, Pi: np.ndarray, P: np.ndarray) -> float:
    """Relative residual of the fixed-point equations at ``P`` (max over modes)."""
    if prob.discrete:
        Rn, _ = riccati_step(prob, Pi, P, prob._Q)
        res = Rn - P
        scale = max(float(np.abs(P).max()), float(np.abs(prob._Q).max()), 1e-300)
    else:
        K = gain_of(prob, Pi, P)
        Acl, QK = closed_loop(prob, K)
        X = couple(Pi, P) + prob.margin * P
        PA = P @ Acl
        res = PA + np.swapaxes(PA, 1, 2) + X + QK
        scale = max(float(np.abs(PA).max()), float(np.abs(prob._Q).max()), float(np.abs(X).max()), 1e-300)
    return float(np.abs(res).max()) / scale


def radius(prob: CoupledRiccatiProblem, Pi: np.ndarray, K: np.ndarray) -> float | None:
    """Spectral radius (discrete) / abscissa (continuous) of the closed loop, data as given (no margin)."""
    Acl = prob._A - prob._B @ K
    r = coupled_radius(Acl, Pi, discrete=prob.discrete, dense_unknowns=prob.dense_unknowns, vech=prob._vech)
    if r is None or not prob.discrete:
        return r
    # The working data are scaled by 1/sqrt(1 - delta): undo it.
    return r * (1.0 - prob.margin)
