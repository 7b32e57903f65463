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
A plain eigenvalue of ``M_i`` has no scale (it shrinks with the smallest
eigenvalue of ``P_i``, 7e-4 for IP02), so the pass rule uses the margin:
``margin >= LMI_CHECK`` in discrete time (a fraction of ``x' P_i x`` per step),
``margin >= LMI_CHECK * max(1, ||A_i||_2)`` in continuous time (a decay rate).
The synthesis imposes ten times that
(:data:`synth.problems.lyapunov_metzler.MARGIN`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from synth import tolerances
from synth.errors import DimensionError

#: Tolerance on the structure of the Metzler matrix (signs, column sums).
METZLER_TOL = 1e-9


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
        ``lambda_min(P_i) > PSD_RANK * |lambda_max(P_i)|``.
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

    @property
    def lmi_passed(self) -> tuple[bool, ...]:
        """Per mode: the margin reaches what is required."""
        return tuple(bool(r >= q) for r, q in zip(self.lmi_margin, self.lmi_required))

    @property
    def metzler_passed(self) -> bool:
        """The Metzler matrix is in its class to :data:`METZLER_TOL`."""
        return bool(self.metzler_violation <= METZLER_TOL)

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
        Required margin (module docstring); default
        :data:`synth.tolerances.LMI_CHECK`.

    Returns
    -------
    LMICheck
    """
    N = len(outputs)
    As, Bs = _per_mode(A, N), _per_mode(B, N)
    Pi = np.asarray(metzler, float)
    Ps = [0.5 * (np.asarray(P, float) + np.asarray(P, float).T) for P in lyapunov]
    Ks = [np.asarray(K, float) for K in gains]
    if not (len(Ps) == len(Ks) == N) or Pi.shape != (N, N):
        raise DimensionError(f"expected {N} gains, {N} Lyapunov matrices and a {N} x {N} Metzler matrix, "
                             f"found {len(Ks)}, {len(Ps)} and {Pi.shape}", argument="metzler")
    min_eig, margins, required, pmin, pmax, ppos = [], [], [], [], [], []
    for i in range(N):
        lam = np.linalg.eigvalsh(Ps[i])
        pmin.append(float(lam.min()))
        pmax.append(float(lam.max()))
        floor = tolerances.PSD_RANK * max(float(np.abs(lam).max()), np.finfo(float).tiny)
        ppos.append(bool(lam.min() > floor))
    for i in range(N):
        E, F = (np.asarray(M, float) for M in outputs[i])
        M = lm_inequality(As[i], Bs[i], E, F, Ks[i], Ps, Pi, i, discrete=discrete)
        ev = float(np.linalg.eigvalsh(M).min())
        min_eig.append(ev)
        try:
            L = np.linalg.cholesky(Ps[i])
            Li = np.linalg.inv(L)
            rel = float(np.linalg.eigvalsh(0.5 * (Li @ M @ Li.T + (Li @ M @ Li.T).T)).min())
        except np.linalg.LinAlgError:
            rel = -np.inf
        margins.append(rel)
        scale = 1.0 if discrete else max(1.0, float(np.linalg.norm(As[i], 2)))
        required.append(rtol * scale)
    viol = metzler_violation(Pi, discrete=discrete)
    guaranteed = None
    if x0 is not None:
        x = np.asarray(x0, float).ravel()
        guaranteed = float(min(x @ P @ x for P in Ps))
    return LMICheck(bool(discrete), tuple(min_eig), tuple(margins), tuple(required), tuple(pmin), tuple(pmax),
                    tuple(ppos), viol, guaranteed)
