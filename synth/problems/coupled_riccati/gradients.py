"""The gradient of a feasible result's cost with respect to the Metzler matrix.

:func:`~synth.problems.coupled_riccati.outcome.coupled_riccati_gradient` (and the result's
``gradient``) differentiates ``x0' P_k x0`` with respect to
every ``pi_ji`` by the adjoint (coupled Lyapunov) equation of the same fixed
point.  The gains are stationary at the optimum (envelope theorem), so only
the explicit dependence on ``Pi`` counts: discrete
``d/dpi_ab = tr(W_b Acl_b' P_a Acl_b) / (1 - delta)``, continuous
``d/dpi_ab = tr(W_b P_a)``, with ``W`` the solution of the adjoint equation
``T*(W) = C``, ``C = x0 x0'`` in block ``k`` (one solve of the adjoint operator
of :mod:`synth.problems.stein` for all ``N^2`` partials).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from synth.errors import SolverError
from synth.problems.coupled_riccati.operators import closed_loop_operator

if TYPE_CHECKING:
    from synth.problems.coupled_riccati.outcome import CoupledRiccati


@dataclass(frozen=True, eq=False)
class CostGradient:
    """Outcome of :func:`~synth.problems.coupled_riccati.outcome.coupled_riccati_gradient`.

    Attributes
    ----------
    gradient : ndarray, shape (N, N)
        ``gradient[j, i] = d(x0' P_k x0) / d pi_ji`` (the layout of ``Pi``),
        each entry varied alone (a direction inside the Metzler class is
        ``sum_ji gradient[j, i] dPi[j, i]`` with ``dPi`` keeping the column
        sums).
    cost : float
        ``x0' P_k x0``.
    mode : int
        ``k``.
    """

    gradient: np.ndarray
    cost: float
    mode: int

    def directional(self, direction: np.ndarray) -> float:
        """``sum_ji gradient[j, i] direction[j, i]``."""
        return float(np.sum(self.gradient * np.asarray(direction, float)))


def adjoint_gradients(result: CoupledRiccati, x: np.ndarray, modes: tuple[int, ...]) -> np.ndarray:
    """``d(x' P_k x)/d pi_ji`` for each ``k`` of ``modes``, stacked ``(len(modes), N, N)``."""
    prob = result.problem
    N, n = prob.modes, prob.n
    Pi = result.Pi
    K = np.zeros((N, prob._B.shape[2], n))
    for i in range(N):
        K[i, :prob.inputs[i]] = result.K[i]
    K = prob._K_in(K)
    Pst = prob._P_in(np.stack(result.P))
    if prob._Ti is not None:
        x = prob._Ti @ x
    Acl = prob._A - prob._B @ K
    # J = <C, P> with C = x0 x0' in block k; the adjoint solution W of T*(W) = C gives
    # dJ/dpi_ab = <W_b, dT/dpi_ab applied to P> (module docstring).
    C = np.zeros((len(modes), N, n, n))
    for a, k in enumerate(modes):
        C[a, k] = np.outer(x, x)
    with np.errstate(all="ignore"):
        W = closed_loop_operator(prob, Pi, Acl).solve(C, adjoint=True)
        if W is None:
            raise SolverError("the adjoint equation of the coupled Riccati fixed point is singular or "
                              "its iterative solve failed")
        # discrete: tr(W_b Acl_b' P_a Acl_b) = tr(Acl_b W_b Acl_b' P_a); continuous: tr(W_b P_a)
        Wb = Acl @ W @ np.swapaxes(Acl, 1, 2) if prob.discrete else W
        grad = np.einsum("aij,kbij->kab", Pst, Wb, optimize=True)
    if not np.all(np.isfinite(grad)):
        raise SolverError("the adjoint equation of the coupled Riccati fixed point is singular")
    return grad
