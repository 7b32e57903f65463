"""What a solve of the coupled Riccati equations at one Metzler matrix returns.

The statuses, the attributes every outcome has (:class:`RiccatiOutcome`, shared with
:class:`synth.problems.riccati_blocks.BlockRiccati`), the outcome of one problem
(:class:`CoupledRiccati`, with its spectral radius, gradients and strictly feasible Lyapunov
matrices), and the gradient functions of a feasible result
(:mod:`synth.problems.coupled_riccati.gradients`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from synth.errors import ArgumentError, SolverError
from synth.linear import frozen_array, sym
from synth.problems.coupled_riccati import operators as ops
from synth.problems.coupled_riccati.arguments import objective_index, vector
from synth.problems.coupled_riccati.gradients import CostGradient, adjoint_gradients

#: Result statuses.
FEASIBLE = "feasible"
INFEASIBLE = "infeasible"
UNRESOLVED = "unresolved"
#: Marks a spectral radius computed on first access (the solve stores it, :class:`CoupledRiccati` computes it).
LAZY = object()


@dataclass(frozen=True, eq=False)
class RiccatiOutcome:
    """The attributes every outcome of the coupled Riccati equations at one ``Pi`` has (documented on
    :class:`CoupledRiccati`; :class:`synth.problems.riccati_blocks.BlockRiccati` has them too)."""

    status: str
    P: tuple[np.ndarray, ...]
    K: tuple[np.ndarray, ...]
    costs: tuple[float, ...] | None
    guaranteed: float | None
    objective_mode: int | None
    iterations: int
    newton_iterations: int
    residual: float
    reason: str
    seconds: float
    discrete: bool
    margin: float
    Pi: np.ndarray = field(repr=False)
    certificate: tuple[np.ndarray, ...] = field(default=(), repr=False)
    problem: Any = field(default=None, repr=False)

    @property
    def feasible(self) -> bool:
        return self.status == FEASIBLE


@dataclass(frozen=True, eq=False)
class CoupledRiccati(RiccatiOutcome):
    """Outcome of :func:`~synth.problems.coupled_riccati.coupled_riccati` at one Metzler matrix.

    Attributes
    ----------
    status : {"feasible", "infeasible", "unresolved"}
        ``"feasible"``: ``P`` is the stabilizing solution (verified
        ``rho(L_K) < 1 - margin`` / ``alpha < -margin`` at ``K``), the infimum
        of the SDP.  ``"infeasible"``: a certificate proves that no gains
        satisfy the strict inequalities (``reason`` says which).
        ``"unresolved"``: neither; fall back to the SDP.
    P : tuple of ndarray
        ``P_i`` (``n x n``), when feasible (else empty).
    K : tuple of ndarray
        ``K_i`` (``m_i x n``, ``u = -K_i x``), when feasible (else empty).
    costs : tuple of float or None
        ``x0' P_i x0`` per mode when feasible and ``x0`` was given.
    guaranteed : float or None
        ``min_i x0' P_i x0``.
    objective_mode : int or None
        The mode attaining ``guaranteed``.
    iterations : int
        Value iterations plus Newton steps.
    newton_iterations : int
        Newton steps.
    residual : float
        Relative residual of the fixed-point equations at ``P`` (``nan`` when
        not feasible).
    spectral_radius : float or None
        Discrete: ``rho`` of ``L(P)_i = Acl_i'(sum_j pi_ji P_j) Acl_i`` (the
        data as given, no margin) at ``K``; continuous: the spectral abscissa
        of ``Lambda(P)_i = He{P_i Acl_i} + sum_j pi_ji P_j``.  ``None`` when
        not feasible.  Computed on first access: the verified certificate ``Y`` of the final
        gains already proves the bound, and the radius is an eigenvalue problem of its own
        (dense up to :data:`synth.problems.stein.DENSE_UNKNOWNS` unknowns, ARPACK beyond).
    reason : str
        Plain words: ``"converged"``, the certificate, or why unresolved.
    seconds : float
        Wall time of the solve.
    discrete : bool
    margin : float
    Pi : ndarray
        The Metzler matrix solved at.
    certificate : tuple of ndarray
        For a cone certificate (2, 3 of :mod:`synth.problems.coupled_riccati.certificates`): the ``Z_i``.
    problem : synth.problems.coupled_riccati.problem.CoupledRiccatiProblem
        The data (for :func:`coupled_riccati_gradient`).
    """

    # The radius, or LAZY: computed on first access (a feasible result, whose stability is
    # certified by Y and whose radius is an eigenvalue problem of its own).
    _radius_value: Any = field(default=None, repr=False)

    @property
    def spectral_radius(self) -> float | None:
        """See the class docstring (computed on first access for a Krylov-route result)."""
        if self._radius_value is LAZY:
            prob = self.problem
            K = np.zeros((prob.modes, prob._B.shape[2], prob.n))
            for i in range(prob.modes):
                K[i, :prob.inputs[i]] = self.K[i]
            with np.errstate(all="ignore"):
                r = ops.radius(prob, self.Pi, prob._K_in(K))
            object.__setattr__(self, "_radius_value", r)
        return self._radius_value

    def gradient(self, x0: np.ndarray, *, mode: int | None = None) -> CostGradient:
        """:func:`coupled_riccati_gradient` of this result."""
        return coupled_riccati_gradient(self, x0, mode=mode)

    def gradients(self, x0: np.ndarray) -> np.ndarray:
        """:func:`coupled_riccati_gradients` of this result: every mode's gradient, ``(N, N, N)``."""
        return coupled_riccati_gradients(self, x0)

    def strict_lyapunov(self, eps: float = 1e-9) -> tuple[np.ndarray, ...]:
        """Lyapunov matrices that satisfy the margin inequalities *strictly* at the gains ``K``.

        ``P`` meets ``M_i >= delta P_i`` with equality and may be singular
        (a mode whose cost the gains drive to 0: the SDP's infimum is then only
        approached).  ``P_i + eps ||P|| Y_i``, with ``Y = (I - L_K)^{-1}(I)``
        (discrete; continuous ``-Lambda_K^{-1}(I)``), adds ``eps ||P|| I`` of
        slack to every inequality and is positive definite (``Y >= I``); each
        cost grows by ``eps ||P|| x0' Y_i x0``.

        Raises
        ------
        ArgumentError
            The result is not feasible, or ``eps`` is not positive.
        """
        if self.status != FEASIBLE or self.problem is None:
            raise ArgumentError(f"expected a feasible result but found status {self.status!r}",
                                argument="result")
        if not (isinstance(eps, (int, float)) and math.isfinite(eps) and eps > 0):
            raise ArgumentError(f"expected a positive number but found {eps!r}", argument="eps")
        prob = self.problem
        K = np.zeros((prob.modes, prob._B.shape[2], prob.n))
        for i in range(prob.modes):
            K[i, :prob.inputs[i]] = self.K[i]
        K = prob._K_in(K)
        with np.errstate(all="ignore"):
            sol = ops.stabilizing_solve(prob, self.Pi, K, identity_too=True)
        if sol is None:
            raise SolverError("the closed loop of a feasible result is not stabilizing any more")
        Y = sol[1]
        Pw = prob._P_in(np.stack(self.P))
        top = max(float(np.abs(Pw).max()), 1e-300)
        # The working data of discrete time are scaled by 1/sqrt(1 - delta); Y solves the scaled
        # equation, whose slack is (1 - delta) I in the data as given: still strictly positive.
        return tuple(frozen_array(sym(prob._P_out(P + eps * top * Y[i]))) for i, P in enumerate(Pw))


def require_feasible(result: Any, kind: type) -> None:
    """``ArgumentError`` unless ``result`` is a feasible ``kind`` with its problem."""
    if not isinstance(result, kind) or result.problem is None:
        raise ArgumentError(f"expected a {kind.__name__} result but found {type(result).__name__}",
                            argument="result")
    if result.status != FEASIBLE:
        raise ArgumentError(f"expected a feasible result but found status {result.status!r}",
                            argument="result")


def coupled_riccati_gradient(
    result: CoupledRiccati, x0: np.ndarray, *, mode: int | None = None
) -> CostGradient:
    """Gradient of ``x0' P_k x0`` with respect to the entries ``pi_ji`` of the Metzler matrix.

    Implements the adjoint sensitivity of the coupled Riccati fixed point
    (:mod:`synth.problems.coupled_riccati.gradients`): the gains are stationary at the optimum
    (envelope theorem), so ``dP`` solves the closed-loop coupled Stein
    (discrete) / Lyapunov (continuous) equation with the explicit derivative
    of the coupling as right side, and one adjoint solve gives every partial.

    Parameters
    ----------
    result : CoupledRiccati
        A feasible result.
    x0 : array_like, shape (n,)
    mode : int, optional
        ``k`` (0-based); default the result's objective mode for this ``x0``.

    Raises
    ------
    ArgumentError
        ``result`` not feasible, ``x0`` or ``mode`` out of range.
    """
    require_feasible(result, CoupledRiccati)
    x = vector(x0, result.problem.n, "x0")
    costs = [float(x @ P @ x) for P in result.P]
    k = objective_index(mode, costs)
    return CostGradient(adjoint_gradients(result, x, (k,))[0], costs[k], k)


def coupled_riccati_gradients(result: CoupledRiccati, x0: np.ndarray) -> np.ndarray:
    """The gradients of every mode's cost at once: ``out[k]`` is
    ``coupled_riccati_gradient(result, x0, mode=k).gradient`` (one adjoint operator, ``N`` right
    sides).

    Raises
    ------
    ArgumentError
        ``result`` not feasible, ``x0`` out of range.
    """
    require_feasible(result, CoupledRiccati)
    x = vector(x0, result.problem.n, "x0")
    return adjoint_gradients(result, x, tuple(range(result.problem.modes)))
