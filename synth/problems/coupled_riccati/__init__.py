"""The Lyapunov-Metzler conditions at a fixed Metzler matrix as coupled Riccati equations.

Pure numpy/scipy: no cvxpy, no spec.  At a fixed ``Pi`` (``pi_ji`` in row
``j``, column ``i``) the conditions of seed 002 are those of a Markov-jump
linear system with transition probabilities ``pi_ji`` (discrete time) or
rates (continuous time), and the smallest Lyapunov matrices are the
stabilizing solution of coupled Riccati equations.  One fixed-point problem
gives the infimum of ``x0' P_k x0`` for *every* objective mode ``k`` at once
(the ``N`` SDPs of a grid point of :mod:`synth.problems.lyapunov_metzler`).

Discrete time (seed 002 Theorem 3 in P-form, :mod:`synth.problems.lmi_check`)
-----------------------------------------------------------------------------
With ``X_i = sum_j pi_ji P_j``, ``Acl_i = A_i - B_i K_i``, ``Ecl_i = E_i - F_i K_i``
and the margin ``delta`` imposed as the SDP imposes it (``M_i >= delta P_i``)::

    (1 - delta) P_i >= Acl_i' X_i Acl_i + Ecl_i' Ecl_i.

Dividing ``A_i, B_i, E_i, F_i`` by ``sqrt(1 - delta)`` turns this into the
margin-free inequality ``P_i >= R_i(X_i)`` at the gain minimizing its right
side, with the Riccati operator::

    R_i(X) = A_i'X A_i + E_i'E_i - H_i' G_i^+ H_i,
    G_i = B_i'X B_i + F_i'F_i,   H_i = B_i'X A_i + F_i'E_i,   K_i = G_i^+ H_i.

Continuous time (seed 002 Theorem 1, eq. (56))
----------------------------------------------
``-(He{P_i (Acl_i + pi_ii/2 I)} + sum_{j != i} pi_ji P_j + Ecl_i'Ecl_i) >= delta P_i``,
i.e. with ``A_i`` shifted by ``(pi_ii + delta)/2 I`` the coupled CAREs::

    P_i Ah_i + Ah_i' P_i - (P_i B_i + E_i'F_i)(F_i'F_i)^{-1}(B_i'P_i + F_i'E_i)
        + E_i'E_i + sum_{j != i} pi_ji P_j = 0,     Ah_i = A_i + (pi_ii + delta)/2 I.

What is computed, and why it is the SDP's optimum
-------------------------------------------------
For gains ``K`` let ``L_K`` be the closed-loop coupled Lyapunov operator of the
scaled data, ``L_K(P)_i = Acl_i' X_i Acl_i`` (discrete; spectral radius
``rho``) or ``Lambda_K(P)_i = He{P_i Acl_i} + sum_j pi_ji P_j + delta P_i``
(continuous; spectral abscissa ``alpha``).  Both are positive (resolvent
positive) operators on the cone of symmetric positive semidefinite ``N``-tuples.

* *Strict* feasibility of the inequalities at ``Pi`` (the theorems' ``> 0``,
  with the margin ``delta``) is equivalent to the existence of gains with
  ``rho(L_K) < 1`` (``alpha(Lambda_K) < 0``): given such ``K``,
  ``P = (I - L_K)^{-1}(Q_K + I)`` is strictly feasible; conversely a strictly
  feasible ``P > 0`` has ``P - L_K(P) > 0``.
* Every feasible ``P`` dominates the *stabilizing* solution ``P+`` of the
  coupled equations (the one whose gains give ``rho < 1``): with ``K_P`` the
  gain of ``P``, ``P - P+ >= L_{K_P}(P - P+)`` and ``rho(L_{K_P}) < 1``, so
  ``P - P+ = sum_t L^t(...) >= 0``.  ``P+`` itself satisfies the margin
  inequalities with equality, so the infimum of ``x0' P_k x0`` over the SDP's
  feasible set is ``x0' P+_k x0`` for every ``k``.  The stabilizing solution
  is unique, hence it is reported only after ``rho(L_K) < 1`` was verified at
  the returned gains (a solution that is merely minimal is not enough: an
  unstable mode that the cost does not see makes the minimal solution
  non-stabilizing, and the SDP's infimum is then larger).

The modules
-----------
* :mod:`~synth.problems.coupled_riccati.problem`: the validated data, :func:`coupled_riccati_problem`
  and :func:`coupled_riccati`;
* :mod:`~synth.problems.coupled_riccati.outcome`: the statuses and the outcome types;
* :mod:`~synth.problems.coupled_riccati.iteration`: Newton, the value iteration and the polish (the
  algorithm, and when it stops);
* :mod:`~synth.problems.coupled_riccati.operators`: the Riccati step, the CARE, the closed-loop operator
  and its certified solve (the cost of a solve);
* :mod:`~synth.problems.coupled_riccati.certificates`: the certificates of infeasibility (what is proven);
* :mod:`~synth.problems.coupled_riccati.gradients`: the gradient with respect to ``Pi``;
* :mod:`~synth.problems.coupled_riccati.arguments`: argument checking.

The public names are importable from this package.
"""

from synth.problems.coupled_riccati.arguments import objective_index
from synth.problems.coupled_riccati.certificates import CERTIFICATE_ITER
from synth.problems.coupled_riccati.gradients import CostGradient
from synth.problems.coupled_riccati.iteration import DIVERGENCE_NORM, GROWTH_RATE, GROWTH_WINDOW, REGULARIZATION
from synth.problems.coupled_riccati.outcome import (
    FEASIBLE,
    INFEASIBLE,
    UNRESOLVED,
    CoupledRiccati,
    RiccatiOutcome,
    coupled_riccati_gradient,
    coupled_riccati_gradients,
)
from synth.problems.coupled_riccati.problem import CoupledRiccatiProblem, coupled_riccati, coupled_riccati_problem

__all__ = [
    "CERTIFICATE_ITER",
    "DIVERGENCE_NORM",
    "FEASIBLE",
    "GROWTH_RATE",
    "GROWTH_WINDOW",
    "INFEASIBLE",
    "REGULARIZATION",
    "UNRESOLVED",
    "CostGradient",
    "CoupledRiccati",
    "CoupledRiccatiProblem",
    "RiccatiOutcome",
    "coupled_riccati",
    "coupled_riccati_gradient",
    "coupled_riccati_gradients",
    "coupled_riccati_problem",
    "objective_index",
]
