"""Certificates that the coupled Riccati equations have no stabilizing solution at a Metzler matrix.

``"infeasible"`` is returned only with a certificate that no gains give
``rho(L_K) < 1`` (``alpha(Lambda_K) < 0``), i.e. that the strict inequalities
have no solution with the margin ``delta``.  When no mode has an input the
operator is fixed and its spectral radius (abscissa) decides exactly; else:

1. *Uncontrollable eigenvalues* (exact, closed form).  If ``w`` is a left
   eigenvector of ``A_i`` (eigenvalue ``lambda``) with ``w* B_i = 0`` then
   ``w* Acl_i = lambda w*`` for every ``K_i``.  For a set ``G`` of modes sharing
   the same ``(A, B)``, ``Z_i = c_i Re(w w*)`` (``i`` in ``G``, 0 elsewhere)
   gives ``L_K(Z)_i >= (M c)_i Re(w w*)`` for every ``K`` with the nonnegative
   matrix ``M = |lambda|^2 / (1 - delta) Pi_GG'``; its Perron root
   ``r >= 1`` with Perron vector ``c >= 0`` proves ``rho(L_K) >= 1`` for all
   ``K``.  A single mode gives the necessary condition
   ``pi_ii |lambda|^2 < 1 - delta``; continuous time likewise with the Metzler
   matrix ``(2 Re lambda + delta) I + Pi_GG'`` and its spectral abscissa
   (``Re lambda + (pi_ii + delta)/2 < 0`` for one mode).
2. *A cone eigenvector of the cost-free Riccati map* (discrete time).
   ``R0_i(X) = min_K Acl_i' X Acl_i`` is monotone and positively homogeneous;
   if ``Z >= 0``, ``Z != 0`` has ``R0(Z) >= c Z`` with ``c > 1`` then
   ``L_K(Z) >= R0(Z) >= c Z`` for every ``K``, so ``rho(L_K) >= c > 1``.  ``Z``
   is found by the damped power iteration ``Z <- Z / ||Z|| + R0(Z) / ||R0(Z)||``
   (the plain one cycles when ``Pi`` is a permutation), started from the
   diverging value iterate.  ``R0`` is evaluated from below without any
   inverse: with ``X = L L'``, ``R0(X) >= C1' (I - U U') C1`` for
   ``C1 = L'A`` and ``U`` the left singular vectors of ``C2 = L'B`` with a
   nonzero singular value (``range U`` contains ``range C2``), so a
   certificate never rests on a pseudo-inverse truncation.
3. *Continuous time, by duality.*  The strict LMI in ``(W, Y = K W)`` of
   ``alpha(Lambda_K^*) < 0`` is infeasible iff (theorem of alternatives)
   some ``Z >= 0``, ``Z != 0`` has ``B_i' Z_i = 0`` and
   ``He{Z_i A_i} + sum_j pi_ji Z_j + delta Z_i >= 0``.  The diverging
   Gauss-Seidel iterate, projected on ``ker B_i'``, is tested as such a ``Z``
   (then ``Lambda_K(Z) = Lambda_0(Z) >= 0`` for every ``K``, so
   ``alpha(Lambda_K) >= 0``; a trace clearly above rounding keeps an exact
   boundary case out).  This test is sufficient only: a ``Z`` that exists but
   is not near the iterate is missed, and the point is then "unresolved".

Positive semidefiniteness in 2 and 3 is tested in floating point: an
eigenvalue above ``-CERTIFICATE_EIGENVALUE`` (:mod:`synth.tolerances`) times the scale counts as
nonnegative, and the controllability rank in 1 is decided with ``CONTROLLABILITY_RANK``; in that
sense the certificates are numerical, like every a-posteriori check.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from synth import tolerances
from synth.linear import frozen_array, sym
from synth.problems.stein import couple

if TYPE_CHECKING:
    from synth.problems.coupled_riccati.problem import CoupledRiccatiProblem


#: Power iterations of the certificate search.
CERTIFICATE_ITER = 100


def uncontrollable(A: np.ndarray, B: np.ndarray) -> tuple[tuple[complex, np.ndarray], ...]:
    """Eigenvalues of ``A`` on the uncontrollable part of ``(A, B)`` with left eigenvectors ``w``.

    The controllable subspace is the span of the orthonormalized Krylov blocks
    ``B, AB, ...`` (rank by singular values, :data:`synth.tolerances.CONTROLLABILITY_RANK`); its
    orthogonal complement ``U2`` is ``A'``-invariant, and ``w = U2 v`` for a
    left eigenvector ``v`` of ``U2' A U2`` has ``w* A = lambda w*``, ``w* B = 0``.
    """
    n = A.shape[0]
    scale = max(float(np.linalg.norm(A, 2)), float(np.linalg.norm(B, 2)) if B.size else 0.0, 1e-300)
    basis = np.zeros((n, 0))
    block = _orth(B, tolerances.CONTROLLABILITY_RANK * scale) if B.size else np.zeros((n, 0))
    while block.shape[1]:
        basis = np.hstack([basis, block])
        if basis.shape[1] >= n:
            break
        W = A @ block
        for _ in range(2):
            W = W - basis @ (basis.T @ W)
        block = _orth(W, tolerances.CONTROLLABILITY_RANK * scale)
    if basis.shape[1] >= n:
        return ()
    U2 = scipy.linalg.null_space(basis.T) if basis.shape[1] else np.eye(n)
    A22 = U2.T @ A @ U2
    lam, V = np.linalg.eig(A22.T)
    out = []
    for k in range(len(lam)):
        w = U2 @ V[:, k]
        out.append((complex(lam[k]), w / np.linalg.norm(w)))
    return tuple(out)


def _orth(M: np.ndarray, atol: float) -> np.ndarray:
    if M.size == 0:
        return np.zeros((M.shape[0], 0))
    U, s, _ = np.linalg.svd(M, full_matrices=False)
    return U[:, s > atol]


def eigen_certificate(prob: CoupledRiccatiProblem, Pi: np.ndarray) -> str | None:
    """Certificate 1 of the module docstring: uncontrollable eigenvalues, per group of equal modes."""
    delta = prob.margin
    for group in prob._groups:
        i0 = group[0]
        for lam, _w in prob._uncontrollable[i0]:
            # All modes of the group share lam and w; the Perron root / spectral abscissa of the
            # group's matrix is at least that of any single mode, so try single modes first
            # (their wording is the plain necessary condition).
            for i in group:
                if prob.discrete:
                    value = Pi[i, i] * abs(lam) ** 2  # working data: |lam|^2 already / (1 - delta)
                    if value >= 1.0:
                        return (f"necessary condition fails: mode {i + 1} has an uncontrollable eigenvalue "
                                f"lambda = {_fmt(lam * math.sqrt(1 - delta))} with pi_{i + 1}{i + 1} "
                                f"|lambda|^2 = {value * (1 - delta):.6g} >= 1 - margin = {1 - delta:.6g}")
                else:
                    value = lam.real + 0.5 * (Pi[i, i] + delta)
                    if value >= 0.0:
                        return (f"necessary condition fails: mode {i + 1} has an uncontrollable eigenvalue "
                                f"lambda = {_fmt(lam)} with Re(lambda) + (pi_{i + 1}{i + 1} + margin)/2 = "
                                f"{value:.6g} >= 0")
            if len(group) > 1:
                sub = Pi[np.ix_(group, group)].T
                if prob.discrete:
                    r = float(np.abs(np.linalg.eigvals(abs(lam) ** 2 * sub)).max())
                    if r >= 1.0:
                        return (f"infeasible: modes {_modes(group)} share the uncontrollable eigenvalue "
                                f"lambda = {_fmt(lam * math.sqrt(1 - delta))}; the Perron root of "
                                f"|lambda|^2 Pi_GG' / (1 - margin) is {r:.6g} >= 1")
                else:
                    M = (2 * lam.real + delta) * np.eye(len(group)) + sub
                    a = float(np.linalg.eigvals(M).real.max())
                    if a >= 0.0:
                        return (f"infeasible: modes {_modes(group)} share the uncontrollable eigenvalue "
                                f"lambda = {_fmt(lam)}; the spectral abscissa of (2 Re lambda + margin) "
                                f"I + Pi_GG' is {a:.6g} >= 0")
    return None


def _r0_lower(prob: CoupledRiccatiProblem, Pi: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """A lower bound of ``R0_i(X_i) = min_K Acl_i' X_i Acl_i`` without inverses (module docstring, 2)."""
    X = couple(Pi, Z)
    lam, V = np.linalg.eigh(sym(X))
    L = V * np.sqrt(np.clip(lam, 0.0, None))[:, None, :]
    out = np.empty_like(X)
    for i in range(prob.modes):
        C1 = L[i].T @ prob._A[i]
        mi = prob.inputs[i]
        if mi:
            # Every direction with a nonzero singular value is kept: range(U) contains range(C2).
            U, sv, _ = np.linalg.svd(L[i].T @ prob._B[i, :, :mi], full_matrices=False)
            U = U[:, sv > 0]
            C1 = C1 - U @ (U.T @ C1)
        out[i] = sym(C1.T @ C1)
    return out


def cone_certificate(prob: CoupledRiccatiProblem, Pi: np.ndarray, Z0: np.ndarray):
    """Certificates 2 (discrete) and 3 (continuous) of the module docstring, from a start ``Z0``.

    Returns ``(reason, Z)`` or ``None``.
    """
    if prob.discrete:
        Z = sym(Z0)
        for t in range(CERTIFICATE_ITER):
            RZ = _r0_lower(prob, Pi, Z)
            top = float(np.abs(RZ).max())
            if not np.isfinite(top) or top <= 0:
                return None
            zt = float(np.abs(Z).max())
            growth = top / zt
            if t % 10 == 9 or t == 0:
                c = 0.5 * (1.0 + growth)
                if growth > 1.0 + 1e-6 and _psd_stack(RZ - c * Z, tolerances.CERTIFICATE_EIGENVALUE * top):
                    reason = (f"infeasible: a cone certificate Z >= 0 has min_K L_K(Z) >= {c:.6g} Z, so "
                              f"the closed-loop spectral radius is >= {c * (1 - prob.margin):.6g} "
                              "(> 1 - margin) for every gain")
                    return reason, tuple(frozen_array(z) for z in Z)
            # The damped step Z <- Z + R0(Z) / growth (normalized) has the same eigenvectors and
            # converges where the plain one cycles: a Metzler matrix that is a permutation (a
            # round robin, a cyclic network schedule) makes R0 periodic, and the plain iterate then
            # rotates among the modes with the right growth but never becomes an eigenvector.
            Z = Z / zt + RZ / top
            Z = Z / float(np.abs(Z).max())
        return None
    # Continuous time: project on ker B_i' and test the dual inequality with a positive rate.
    Z = sym(Z0).copy()
    for i in range(prob.modes):
        mi = prob.inputs[i]
        if mi:
            U = _orth(prob._B[i, :, :mi],
                      tolerances.CONTROLLABILITY_RANK * max(float(np.abs(prob._B[i]).max()), 1e-300))
            Pr = np.eye(prob.n) - U @ U.T
            Z[i] = sym(Pr @ Z[i] @ Pr)
    top = float(np.abs(Z).max())
    if not np.isfinite(top) or top <= 0 or not _psd_stack(Z, tolerances.CERTIFICATE_EIGENVALUE * top):
        return None
    Z = Z / top
    ZA = Z @ prob._A
    LZ = ZA + np.swapaxes(ZA, 1, 2) + couple(Pi, Z) + prob.margin * Z
    scale = max(float(np.abs(LZ).max()), float(np.abs(prob._A).max()), 1e-300)
    # Lambda_0(Z) >= 0 with Z >= 0, Z != 0 gives alpha(Lambda_K) >= 0 for every K; a clearly
    # positive trace keeps an exact boundary case (Lambda_0(Z) = 0 up to rounding) out.
    if (_psd_stack(LZ, tolerances.CERTIFICATE_EIGENVALUE * scale)
            and np.trace(LZ, axis1=1, axis2=2).sum() > 1e-8 * scale):
        return (("infeasible: a cone certificate Z >= 0 with B_i'Z_i = 0 has Lambda(Z) >= 0 (the dual "
                 "inequality of Theorem 1), so the closed-loop spectral abscissa is >= 0 for every gain"),
                tuple(frozen_array(z) for z in Z))
    return None


def _psd_stack(M: np.ndarray, atol: float) -> bool:
    lam = np.linalg.eigvalsh(sym(M))
    return bool(np.all(np.isfinite(lam)) and lam.min() >= -atol)


def _fmt(z: complex) -> str:
    z = complex(z)
    if abs(z.imag) <= 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


def _modes(group: Sequence[int]) -> str:
    return ", ".join(str(i + 1) for i in group)
