"""A-posteriori check of a Lyapunov-Metzler switched H2 design, in plain numpy.

Given the design model, the outputs, the gains ``K_i`` (``u = -K_i x``), the
Lyapunov matrices ``P_i`` and the Metzler matrix ``Pi``, re-evaluate the
Lyapunov-Metzler inequalities in P-form, independently of the SDP that
produced them:

* discrete time (Theorem 3 after the congruence with ``P_i = S_i^{-1}``)::

      M_i = P_i - A_i' (sum_j pi_ji P_j) A_i - E_i' E_i > 0,
      A_i = A - B K_i,  E_i = E_di - F_di K_i;

* continuous time (eq. (56))::

      M_i = -(He{P_i (A_i + pi_ii / 2 I)} + sum_{j != i} pi_ji P_j + E_i' E_i) > 0.

For each mode the check reports the smallest eigenvalue of ``M_i`` and the
congruence-invariant margin ``lambda_min(M_i, P_i)``, the smallest eigenvalue
of ``L_i^{-1} M_i L_i^{-T}`` with ``P_i = L_i L_i'`` (so ``M_i >= margin P_i``).
The normalized matrix is formed directly, never through ``M_i``:
``I - sum_j pi_ji Z_j'Z_j - V'V`` with ``W = Acl_i L_i^{-T}``, ``Z_j = C_j' W``
(``P_j = C_j C_j'``) and ``V = Ecl_i L_i^{-T}`` in discrete time (a sum of
Gram matrices, no cancellation), and
``-(He{L_i' Acl_i L_i^{-T}} + pi_ii I + sum_{j != i} pi_ji L_i^{-1} P_j L_i^{-T} + V'V)``
in continuous time, so rounding enters relative to ``1`` and not to
``||P_i|| / lambda_min(P_i)`` (the ``P_i`` of IP02 span five decades; random
plants ten).  Non-finite data, or a ``P_i`` that is not positive definite,
give a margin of ``-inf`` (a failing check), never an exception.

A plain eigenvalue of ``M_i`` has no scale (it shrinks with the smallest
eigenvalue of ``P_i``, 7e-4 for IP02), so the pass rule uses the margin.  With
the design's margin ``delta`` given (``margin=``), every mode must reach
``delta * LMI_CHECK / LM_MARGIN`` (a tenth of what the synthesis imposes,
:data:`synth.tolerances`).  ``delta`` is relative to the closed-loop rate of
the single-mode designs (:func:`strict_margin`: ``LM_MARGIN`` times the energy
decay rate of the slowest of them, per step or per second), so that the margin
costs a relative ``O(LM_MARGIN)`` of the guaranteed cost whatever the plant's
time scales.  Without ``margin`` (the rule of designs that do not say theirs):
``LMI_CHECK`` in discrete time, ``LMI_CHECK * max(1, ||A_i||_2)`` in continuous
time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from synth import tolerances
from synth.errors import DimensionError


@dataclass(frozen=True)
class LMICheck:
    """Outcome of :func:`check_lm_h2_lmi`.

    Attributes
    ----------
    discrete : bool
        Theorem 3 (discrete time) or eq. (56) (continuous time).
    lmi_min_eig : tuple of float
        ``lambda_min(M_i)``.
    lmi_margin : tuple of float
        ``lambda_min(M_i, P_i)`` (``-inf`` if ``P_i`` is not positive definite).
    lmi_required : tuple of float
        The margin each mode must reach (``rtol`` times the mode's scale).
    lyapunov_min_eig, lyapunov_max_eig : tuple of float
        ``lambda_min(P_i)`` and ``lambda_max(P_i)``.
    lyapunov_positive : tuple of bool
        ``P_i`` positive definite to ``PSD_RANK`` in its Jacobi-scaled form
        ``D^{-1/2} P_i D^{-1/2}`` (``D = diag P_i``): the smallest eigenvalue there above
        ``PSD_RANK`` times the largest.  The test is invariant to a diagonal scaling of the
        states (a badly scaled plant has ``lambda_min(P_i) / lambda_max(P_i)`` of 1e-11 and less
        with a perfectly definite ``P_i``); a zero or negative diagonal entry fails it.
    lyapunov_scaled_min_eig : tuple of float
        ``lambda_min`` of the Jacobi-scaled ``P_i`` (``-inf`` if undefined).
    metzler_violation : float
        Largest violation of the Metzler class (sign or column sum).
    guaranteed : float or None
        ``min_i x0' P_i x0`` when ``x0`` was given.
    """

    discrete: bool
    lmi_min_eig: tuple[float, ...]
    lmi_margin: tuple[float, ...]
    lmi_required: tuple[float, ...]
    lyapunov_min_eig: tuple[float, ...]
    lyapunov_max_eig: tuple[float, ...]
    lyapunov_positive: tuple[bool, ...]
    metzler_violation: float
    guaranteed: float | None
    lyapunov_scaled_min_eig: tuple[float, ...] = ()

    @property
    def lmi_passed(self) -> tuple[bool, ...]:
        """Per mode: the margin reaches what is required."""
        return tuple(bool(r >= q) for r, q in zip(self.lmi_margin, self.lmi_required))

    @property
    def metzler_passed(self) -> bool:
        """The Metzler matrix is in its class to :data:`synth.tolerances.METZLER_STRUCTURE`."""
        return bool(self.metzler_violation <= tolerances.METZLER_STRUCTURE)

    @property
    def passed(self) -> bool:
        """Every ``P_i > 0``, every inequality with its margin, and the Metzler class."""
        return all(self.lyapunov_positive) and all(self.lmi_passed) and self.metzler_passed


def _per_mode(M, N: int) -> list[np.ndarray]:
    arr = np.asarray(M, dtype=float)
    if arr.ndim == 3:
        if arr.shape[0] != N:
            raise DimensionError(f"expected {N} per-mode matrices, found {arr.shape[0]}", argument="A")
        return list(arr)
    return [arr] * N


def metzler_violation(Pi: np.ndarray, *, discrete: bool) -> float:
    """Largest violation of the class ``M_d`` (eq. (72)) or ``M_c`` (eq. (51))."""
    Pi = np.asarray(Pi, float)
    N = Pi.shape[0]
    off = Pi[~np.eye(N, dtype=bool)]
    neg = max(0.0, -float(Pi.min() if discrete else (off.min() if off.size else 0.0)))
    target = 1.0 if discrete else 0.0
    return max(neg, float(np.abs(Pi.sum(axis=0) - target).max()))


def lm_inequality(
    A: np.ndarray, B: np.ndarray, E: np.ndarray, F: np.ndarray, K: np.ndarray,
    lyapunov: Sequence[np.ndarray], Pi: np.ndarray, i: int, *, discrete: bool,
) -> np.ndarray:
    """``M_i`` of the module docstring (symmetrized), for the mode ``i``."""
    P = [np.asarray(Pj, float) for Pj in lyapunov]
    Acl = A - B @ K
    Ecl = E - F @ K
    if discrete:
        Pbar = sum(Pi[j, i] * P[j] for j in range(len(P)))
        M = P[i] - Acl.T @ Pbar @ Acl - Ecl.T @ Ecl
    else:
        n = A.shape[0]
        X = P[i] @ (Acl + 0.5 * Pi[i, i] * np.eye(n))
        M = -(X + X.T + sum(Pi[j, i] * P[j] for j in range(len(P)) if j != i) + Ecl.T @ Ecl)
    return 0.5 * (M + M.T)


def check_lm_h2_lmi(
    A: np.ndarray | Sequence[np.ndarray],
    B: np.ndarray | Sequence[np.ndarray],
    outputs: Sequence[tuple[np.ndarray, np.ndarray]],
    gains: Sequence[np.ndarray],
    lyapunov: Sequence[np.ndarray],
    metzler: np.ndarray,
    *,
    discrete: bool,
    x0: np.ndarray | None = None,
    rtol: float = tolerances.LMI_CHECK,
    margin: float | None = None,
) -> LMICheck:
    """Re-check the Lyapunov-Metzler inequalities of a switched H2 design.

    Parameters
    ----------
    A, B : array_like or sequence of array_like
        The design model (``Ad, Bd`` for a sampled design), common or one per mode.
    outputs : sequence of (E, F)
        Per mode: the factors ``(E_di, F_di)`` of the sampled cost, or the
        continuous-time ``(E_i, F_i)``.
    gains : sequence of array_like
        ``K_i``, with ``u = -K_i x``.
    lyapunov : sequence of array_like
        ``P_i``.
    metzler : array_like, shape (N, N)
        ``Pi``, ``pi_ji`` in row ``j``, column ``i``.
    discrete : bool
        Theorem 3 (discrete) or eq. (56) (continuous).
    x0 : array_like, optional
        Initial state; then ``guaranteed = min_i x0' P_i x0`` is reported.
    rtol : float
        Required margin without ``margin`` (module docstring); default
        :data:`synth.tolerances.LMI_CHECK`.
    margin : float, optional
        The design's margin ``delta`` (:func:`strict_margin`): every mode must
        then reach ``delta * rtol / LM_MARGIN``.

    Returns
    -------
    LMICheck
        Non-finite entries or a ``P_i`` that is not positive definite give failing
        figures (``-inf`` margins, ``nan`` eigenvalues), not an exception.
    """
    N = len(outputs)
    As, Bs = _per_mode(A, N), _per_mode(B, N)
    Pi = np.asarray(metzler, float)
    Ps = [0.5 * (np.asarray(P, float) + np.asarray(P, float).T) for P in lyapunov]
    Ks = [np.asarray(K, float) for K in gains]
    if not (len(Ps) == len(Ks) == N) or Pi.shape != (N, N):
        raise DimensionError(f"expected {N} gains, {N} Lyapunov matrices and a {N} x {N} Metzler matrix, "
                             f"found {len(Ks)}, {len(Ps)} and {Pi.shape}", argument="metzler")
    min_eig, margins, required, pmin, pmax, ppos, pscaled = [], [], [], [], [], [], []
    with np.errstate(all="ignore"):
        for i in range(N):
            lam = _eigvalsh(Ps[i])
            pmin.append(float(lam.min()))
            pmax.append(float(lam.max()))
            dg = np.diag(Ps[i]) if np.all(np.isfinite(Ps[i])) else np.array([np.nan])
            if np.all(np.isfinite(dg)) and dg.min() > 0:
                r = 1.0 / np.sqrt(dg)
                ls = _eigvalsh(r[:, None] * Ps[i] * r[None, :])
            else:
                ls = np.array([-np.inf])
            pscaled.append(float(ls.min()) if np.all(np.isfinite(ls)) else -np.inf)
            floor = tolerances.PSD_RANK * max(float(np.abs(ls).max()), np.finfo(float).tiny)
            ppos.append(bool(np.all(np.isfinite(ls)) and ls.min() > floor))
        roots = [_psd_root(P) for P in Ps]
        for i in range(N):
            E, F = (np.asarray(M, float) for M in outputs[i])
            M = lm_inequality(As[i], Bs[i], E, F, Ks[i], Ps, Pi, i, discrete=discrete)
            min_eig.append(float(_eigvalsh(M).min()))
            margins.append(_normalized_margin(As[i], Bs[i], E, F, Ks[i], Ps, roots, Pi, i, discrete=discrete))
            if margin is not None:
                required.append(float(margin) * rtol / tolerances.LM_MARGIN)
            else:
                scale = 1.0 if discrete else max(1.0, _norm2(As[i]))
                required.append(rtol * scale)
        viol = metzler_violation(Pi, discrete=discrete)
        if not np.isfinite(viol):
            viol = float("inf")
        guaranteed = None
        if x0 is not None:
            x = np.asarray(x0, float).ravel()
            guaranteed = float(min(x @ P @ x for P in Ps))
    return LMICheck(bool(discrete), tuple(min_eig), tuple(margins), tuple(required), tuple(pmin), tuple(pmax),
                    tuple(ppos), viol, guaranteed, tuple(pscaled))


def _eigvalsh(M: np.ndarray) -> np.ndarray:
    """Eigenvalues of a symmetric matrix; ``nan`` (one) when it has non-finite entries or LAPACK fails."""
    if not np.all(np.isfinite(M)):
        return np.array([np.nan])
    try:
        return np.linalg.eigvalsh(M)
    except np.linalg.LinAlgError:
        return np.array([np.nan])


def _norm2(M: np.ndarray) -> float:
    try:
        v = float(np.linalg.norm(M, 2)) if np.all(np.isfinite(M)) else float("inf")
    except np.linalg.LinAlgError:
        v = float("inf")
    return v


def _psd_root(P: np.ndarray) -> np.ndarray | None:
    """``C`` with ``C C' = P`` for a positive semidefinite ``P`` (eigenvalues clipped at 0), else ``None``."""
    if not np.all(np.isfinite(P)):
        return None
    try:
        lam, V = np.linalg.eigh(P)
    except np.linalg.LinAlgError:
        return None
    top = float(np.abs(lam).max(initial=0.0))
    if lam.min() < -1e-12 * max(top, np.finfo(float).tiny):
        return None
    return V * np.sqrt(np.clip(lam, 0.0, None))


def _normalized_margin(A, B, E, F, K, Ps, roots, Pi, i: int, *, discrete: bool) -> float:
    """``lambda_min(L^{-1} M_i L^{-T})`` formed without ``M_i`` (module docstring); ``-inf`` if undefined."""
    P = Ps[i]
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(K)) and np.all(np.isfinite(Pi))):
        return -np.inf
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return -np.inf
    n = P.shape[0]
    try:
        Li = np.linalg.solve(L, np.eye(n))  # L^{-1}
    except np.linalg.LinAlgError:
        return -np.inf
    Acl = A - B @ K
    V = (E - F @ K) @ Li.T
    if discrete:
        W = Acl @ Li.T
        Nm = np.eye(n) - V.T @ V
        for j in range(len(Ps)):
            if Pi[j, i] == 0:
                continue
            C = roots[j]
            if C is None:  # an indefinite P_j: no Gram form, use the plain product
                Nm = Nm - Pi[j, i] * (W.T @ Ps[j] @ W)
            else:
                Z = C.T @ W
                Nm = Nm - Pi[j, i] * (Z.T @ Z)
    else:
        G = L.T @ Acl @ Li.T
        Nm = -(G + G.T + Pi[i, i] * np.eye(n) + V.T @ V)
        for j in range(len(Ps)):
            if j != i and Pi[j, i] != 0:
                Nm = Nm - Pi[j, i] * (Li @ Ps[j] @ Li.T)
    ev = _eigvalsh(0.5 * (Nm + Nm.T))
    v = float(ev.min())
    return v if np.isfinite(v) else -np.inf


def closed_loop_rate(
    A: np.ndarray, B: np.ndarray, gains: Sequence[np.ndarray | None], *, discrete: bool
) -> float | None:
    """Energy decay rate of the slowest of the closed loops ``A - B K_i`` (``None`` gains skipped).

    Discrete time ``1 - rho(A - B K_i)^2`` (per step), continuous time
    ``-2 max Re lambda(A - B K_i)`` (per second): ``x' P x`` decays at least
    that fast along the loop.  ``None`` when no gain is given or none stabilizes.
    """
    rates = []
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    for K in gains:
        if K is None:
            continue
        with np.errstate(all="ignore"):
            Acl = A - B @ np.asarray(K, float)
            if not np.all(np.isfinite(Acl)):
                continue
            try:
                ev = np.linalg.eigvals(Acl)
            except np.linalg.LinAlgError:
                continue
        r = 1.0 - float(np.abs(ev).max()) ** 2 if discrete else -2.0 * float(ev.real.max())
        if r > 0:
            rates.append(r)
    return min(rates) if rates else None


def margin_rate(A: np.ndarray, B: np.ndarray, gains: Sequence[np.ndarray | None], *, discrete: bool) -> float:
    """The rate the Lyapunov-Metzler margin is relative to (module docstring).

    :func:`closed_loop_rate` of the single-mode designs, floored at
    ``LM_RATE_FLOOR * scale`` with ``scale = 1`` (discrete, per step) or, in
    continuous time, the largest eigenvalue modulus of ``A`` and of the closed
    loops ``A - B K_i`` (at least 1; an eigenvalue modulus, not ``||A||``, so that
    the rate does not depend on the coordinates of the states).  ``scale`` when no
    single-mode design stabilizes.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    scale = 1.0
    if not discrete:
        mats = [A] + [A - B @ np.asarray(K, float) for K in gains if K is not None]
        for M in mats:
            with np.errstate(all="ignore"):
                if np.all(np.isfinite(M)):
                    try:
                        scale = max(scale, float(np.abs(np.linalg.eigvals(M)).max()))
                    except np.linalg.LinAlgError:
                        pass
    r = closed_loop_rate(A, B, gains, discrete=discrete)
    if r is None:
        return scale
    return float(max(r, tolerances.LM_RATE_FLOOR * scale))


def strict_margin(A: np.ndarray, B: np.ndarray, gains: Sequence[np.ndarray | None], *, discrete: bool) -> float:
    """``delta = LM_MARGIN * margin_rate(...)``: the margin of ``M_i >= delta P_i`` (module docstring)."""
    return tolerances.LM_MARGIN * margin_rate(A, B, gains, discrete=discrete)
