"""The Lyapunov-Metzler conditions at a fixed Metzler matrix as coupled Riccati equations.

Pure numpy/scipy: no cvxpy, no spec.  At a fixed ``Pi`` (``pi_ji`` in row
``j``, column ``i``) the conditions of seed 002 are those of a Markov-jump
linear system with transition probabilities ``pi_ji`` (discrete time) or
rates (continuous time), and the smallest Lyapunov matrices are the
stabilizing solution of coupled Riccati equations.  One fixed-point problem
gives the infimum of ``x0' P_k x0`` for *every* objective mode ``k`` at once
(the ``N`` SDPs of a grid point of :mod:`synth.problems.lyapunov_metzler`).

Discrete time (seed 002 Theorem 3 in P-form, :mod:`synth.verify.lm_h2_lmi`)
----------------------------------------------------------------------------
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

Algorithm: Newton's method (Hewer 1971 discrete, Kleinman 1968 continuous, for
the coupled equations Damm & Hinrichsen, "Newton's method for a rational
matrix equation occurring in stochastic control", Linear Algebra Appl. 332-334
(2001) 81-109): from stabilizing gains, solve the coupled Stein / Lyapunov
equations ``P = L_K(P) + Q_K`` (``Lambda_K(P) + Q_K = 0``) and update the
gains; the iterates decrease monotonically and converge quadratically to
``P+``.  The linear solves are those of :mod:`synth.problems.stein` (see "Cost"
below).  Stabilizing gains come from ``start`` (e.g. a neighbouring grid
point's) and ``starts`` (any other gains at hand, e.g. an SDP's), tried in
turn.

*Cold start for a common plant.*  When every mode has the same ``(A, B)``
(the Lyapunov-Metzler design of one plant), one gain ``K`` for all modes gives
``Acl_i = Acl`` and the operator ``Pi' (x) (Acl' (x) Acl')`` of spectral radius
``rho(Pi) rho(Acl)^2 = rho(Acl)^2`` (discrete; columns of ``Pi`` sum to 1) or
``I (x) (Acl (+) Acl)' + Pi' (x) I`` of abscissa ``2 alpha(Acl)`` (continuous;
``alpha(Pi) = 0``).  A gain that stabilizes the scaled (shifted) plant therefore
stabilizes the coupled loop at *every* Metzler matrix of the class: the
problem builds one such gain per mode (that mode's single-mode Riccati gain,
weights regularized by :data:`REGULARIZATION`) and Newton starts from it
after the given starts; so a common stabilizable plant is feasible at every
``Pi`` and no value iteration is needed.  Otherwise the gains come from the
monotone value iteration ``P <- R(X(P))`` from
``P = 0`` (discrete; Gauss-Seidel over single-mode CAREs with the coupling in
the state weight in continuous time), whose gains are tested for stability
along the way.  If the value iteration converges to a solution that is not
stabilizing, it is run once more with the state weights raised by ``eps I``
(:data:`REGULARIZATION`): that changes ``Q_K`` only, not ``L_K``, and with
``Q_K >= eps I`` a fixed point is stabilizing, so its gains are a valid start
for Newton on the original equations.  The returned ``P`` is the closed-loop
solution at the final gains, solved once more in coordinates common to the
modes where their mean is ``I`` (the certificate must be accurate relative to
each ``delta lambda_min(P_i)``, and the ``P_i`` of IP02 span five decades).

A gain ``K_i = G_i^+ H_i`` with a pseudo-inverse (eigenvalues of ``G_i`` below
:data:`synth.tolerances.GAIN_RCOND` times its scale ``||B_i||^2 ||X_i|| + ||F_i'F_i||`` dropped:
they are rounding noise of the sum) is the minimum-norm minimizer
when ``G_i`` is singular (``range H_i`` lies in ``range G_i`` because
``[A B]'X[A B] + [E F]'[E F] >= 0``).  Its value ``A'XA + E'E - H'G^+H`` is
the cost of that very gain, so a truncation can only overstate the cost,
never produce an unachievable one.  A mode without input (``B_i`` with no
columns) has no gain: its recursion is a Stein / Lyapunov one.

Infeasibility certificates (what is proven)
-------------------------------------------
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

Everything else is ``"unresolved"``: the value iteration hit ``max_iter``,
diverged without a certificate, converged too slowly (the contraction factor
predicts far more iterations than are left: the point is near the feasibility
boundary, where ``rho(L_K+) -> 1`` and the Newton systems become singular), or
its increments stopped shrinking without geometric growth (at the boundary).
These decisions are heuristics about *when to stop*, never about the answer:
``"feasible"`` needs the verified ``rho(L_K) < 1`` and a small residual,
``"infeasible"`` a certificate.  The caller then falls back to the SDP at that
point.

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

Gradients
---------
:func:`coupled_riccati_gradient` differentiates ``x0' P_k x0`` with respect to
every ``pi_ji`` by the adjoint (coupled Lyapunov) equation of the same fixed
point.  The gains are stationary at the optimum (envelope theorem), so only
the explicit dependence on ``Pi`` counts: discrete
``d/dpi_ab = tr(W_b Acl_b' P_a Acl_b) / (1 - delta)``, continuous
``d/dpi_ab = tr(W_b P_a)``, with ``W`` the solution of the adjoint equation
``T*(W) = C``, ``C = x0 x0'`` in block ``k`` (one solve of the adjoint operator
of :mod:`synth.problems.stein` for all ``N^2`` partials).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from synth import tolerances
from synth.errors import ArgumentError, SolverError
from synth.linear import sym
from synth.problems.stein import CoupledOperator, Vech, couple, coupled_radius

#: Result statuses.
FEASIBLE = "feasible"
INFEASIBLE = "infeasible"
UNRESOLVED = "unresolved"
#: ``eps`` of the regularized restart, relative to the largest state weight.
REGULARIZATION = 1e-6
#: Size of the value iterate (relative to the state weights) beyond which it is treated as diverging.
DIVERGENCE_NORM = 1e12
#: Power iterations of the certificate search.
CERTIFICATE_ITER = 100
#: Steps over which the value iteration's increments must grow, on average by more than
#: ``GROWTH_RATE`` per step, before a certificate of infeasibility is looked for.
GROWTH_WINDOW = 10
GROWTH_RATE = 1e-4
# Marks a spectral radius computed on first access.
_LAZY = object()


@dataclass(frozen=True, eq=False)
class CoupledRiccatiProblem:
    """Validated data of the coupled Riccati equations (build with :func:`coupled_riccati_problem`).

    The working matrices are stacked over modes and padded to a common input
    count ``m = max_i m_i`` with zero columns (a padded column gets a zero
    gain: ``G_i`` is singular there and ``H_i`` vanishes).  In discrete time
    they are already divided by ``sqrt(1 - margin)``.

    Attributes
    ----------
    A, B, E, F : tuple of ndarray
        The data as given, one per mode (``B_i`` and ``F_i`` with ``m_i``
        columns, possibly 0).
    discrete : bool
        Theorem 3 (discrete time) or Theorem 1 (continuous time).
    margin : float
        ``delta`` of ``M_i >= delta P_i``.
    n, modes : int
        States and modes ``N``.
    inputs : tuple of int
        ``m_i`` per mode.
    dense_unknowns : int or None
        Route threshold of the closed-loop linear solves (:data:`synth.problems.stein.DENSE_UNKNOWNS`
        when ``None``): dense Kronecker systems up to ``N n(n+1)/2 <= dense_unknowns`` unknowns,
        Krylov beyond.
    """

    A: tuple[np.ndarray, ...]
    B: tuple[np.ndarray, ...]
    E: tuple[np.ndarray, ...]
    F: tuple[np.ndarray, ...]
    discrete: bool
    margin: float
    n: int
    modes: int
    inputs: tuple[int, ...]
    # Working data, stacked (N, ...): scaled in discrete time, unshifted in continuous time.
    _A: np.ndarray = field(repr=False)
    _B: np.ndarray = field(repr=False)
    _Q: np.ndarray = field(repr=False)
    _S: np.ndarray = field(repr=False)
    _R: np.ndarray = field(repr=False)
    # ||B_i||_2^2 per mode (the scale of B_i'X B_i), for the pseudo-inverse floor.
    _bnorm: np.ndarray = field(repr=False)
    # Per mode: (eigenvalue, left eigenvector w with w* B_i = 0), of the working (A_i, B_i).
    _uncontrollable: tuple[tuple[tuple[complex, np.ndarray], ...], ...] = field(repr=False)
    # Modes with identical working (A_i, B_i), as index tuples.
    _groups: tuple[tuple[int, ...], ...] = field(repr=False)
    _vech: Vech = field(repr=False)
    # Common plant: gains (stacked (N, m, n), one gain for every mode) that stabilize the coupled
    # loop at every Pi of the class (module docstring, "Cold start"); empty otherwise.
    _common: tuple[np.ndarray, ...] = field(default=(), repr=False)
    # A common change of coordinates x = T x~ of the working data (None: none), and T^{-1}.
    _T: np.ndarray | None = field(default=None, repr=False)
    _Ti: np.ndarray | None = field(default=None, repr=False)
    dense_unknowns: int | None = field(default=None, repr=False)

    def _P_out(self, P: np.ndarray) -> np.ndarray:
        """Working ``P~`` (stacked or one) to the given coordinates: ``T^{-T} P~ T^{-1}``."""
        return P if self._Ti is None else np.swapaxes(self._Ti, -1, -2) @ P @ self._Ti

    def _P_in(self, P: np.ndarray) -> np.ndarray:
        return P if self._T is None else np.swapaxes(self._T, -1, -2) @ P @ self._T

    def _K_out(self, K: np.ndarray) -> np.ndarray:
        return K if self._Ti is None else K @ self._Ti

    def _K_in(self, K: np.ndarray) -> np.ndarray:
        return K if self._T is None else K @ self._T

    @property
    def transformed(self) -> bool:
        """Whether the equations are solved in other coordinates (``coordinates`` was given)."""
        return self._T is not None

    @property
    def common_plant(self) -> bool:
        """Every mode has the same ``(A_i, B_i)`` (the Lyapunov-Metzler design of one plant)."""
        return len(self._groups) == 1

    @property
    def unknowns(self) -> int:
        """Unknowns ``N n(n+1)/2`` of one closed-loop coupled Stein / Lyapunov solve (its work)."""
        return self.modes * self._vech.s

    def solve(
        self,
        Pi: np.ndarray,
        *,
        x0: np.ndarray | None = None,
        start: Sequence[np.ndarray] | None = None,
        starts: Sequence[Sequence[np.ndarray]] = (),
        tol: float = 1e-12,
        max_iter: int = 500,
        max_newton: int = 50,
    ) -> CoupledRiccati:
        """Solve at one Metzler matrix; see :func:`coupled_riccati` for the parameters."""
        return _solve(self, Pi, x0=x0, start=start, starts=starts, tol=tol, max_iter=max_iter,
                      max_newton=max_newton)

    def necessary_condition(self, Pi: np.ndarray) -> str | None:
        """The reason ``Pi`` is infeasible by a test that needs no iteration, or ``None``.

        Certificate 1 of the module docstring (an uncontrollable eigenvalue with
        ``pi_ii |lambda|^2 >= 1 - margin``, or its group form) and, when no mode has
        an input, the spectral radius (abscissa) of the fixed coupled operator.
        ``None`` says nothing (the point may still be infeasible).  Cheap: a search
        screens candidates with it before solving.
        """
        P = _check_metzler(Pi, self.modes, discrete=self.discrete)
        with np.errstate(all="ignore"):
            why = _eigen_certificate(self, P)
            if why is None and max(self.inputs) == 0:
                radius = _radius(self, P, np.zeros((self.modes, self._B.shape[2], self.n)))
                limit = 1.0 - self.margin if self.discrete else -self.margin
                if radius is not None and radius >= limit:
                    what = "spectral radius" if self.discrete else "spectral abscissa"
                    why = (f"infeasible: no mode has an input and the coupled Lyapunov operator has {what} "
                           f"{radius:.6g} >= {limit:.6g}")
        return why

    def sweep(
        self,
        points: Sequence[np.ndarray] | np.ndarray,
        *,
        x0: np.ndarray | None = None,
        warm_start: bool = True,
        tol: float = 1e-12,
        max_iter: int = 500,
        max_newton: int = 50,
    ) -> tuple[CoupledRiccati, ...]:
        """Solve at every Metzler matrix of ``points``, in order.

        With ``warm_start`` the gains of the last feasible point are the
        ``start`` of the next (Newton converges in a few steps from a
        neighbour's gains; a start that does not stabilize is ignored).
        """
        out = []
        gains: tuple[np.ndarray, ...] | None = None
        for Pi in points:
            res = self.solve(Pi, x0=x0, start=gains if warm_start else None, tol=tol,
                             max_iter=max_iter, max_newton=max_newton)
            if res.status == FEASIBLE:
                gains = res.K
            out.append(res)
        return tuple(out)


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
    """Outcome of :func:`coupled_riccati` at one Metzler matrix.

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
        For a cone certificate (2, 3 of the module docstring): the ``Z_i``.
    problem : CoupledRiccatiProblem
        The data (for :func:`coupled_riccati_gradient`).
    """

    # The radius, or _LAZY: computed on first access (a feasible result, whose stability is
    # certified by Y and whose radius is an eigenvalue problem of its own).
    _radius_value: Any = field(default=None, repr=False)

    @property
    def spectral_radius(self) -> float | None:
        """See the class docstring (computed on first access for a Krylov-route result)."""
        if self._radius_value is _LAZY:
            prob = self.problem
            K = np.zeros((prob.modes, prob._B.shape[2], prob.n))
            for i in range(prob.modes):
                K[i, :prob.inputs[i]] = self.K[i]
            with np.errstate(all="ignore"):
                r = _radius(prob, self.Pi, prob._K_in(K))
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
            sol = _stabilizing_solve(prob, self.Pi, K, identity_too=True)
        if sol is None:
            raise SolverError("the closed loop of a feasible result is not stabilizing any more")
        Y = sol[1]
        Pw = prob._P_in(np.stack(self.P))
        top = max(float(np.abs(Pw).max()), 1e-300)
        # The working data of discrete time are scaled by 1/sqrt(1 - delta); Y solves the scaled
        # equation, whose slack is (1 - delta) I in the data as given: still strictly positive.
        return tuple(_frozen(sym(prob._P_out(P + eps * top * Y[i]))) for i, P in enumerate(Pw))


@dataclass(frozen=True, eq=False)
class CostGradient:
    """Outcome of :func:`coupled_riccati_gradient`.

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


# --- building the problem ---------------------------------------------------------------------


def coupled_riccati_problem(
    A: np.ndarray | Sequence[np.ndarray],
    B: np.ndarray | Sequence[np.ndarray | None] | None,
    E: np.ndarray | Sequence[np.ndarray],
    F: np.ndarray | Sequence[np.ndarray | None] | None,
    *,
    modes: int | None = None,
    discrete: bool,
    margin: float = 0.0,
    coordinates: np.ndarray | None = None,
    dense_unknowns: int | None = None,
) -> CoupledRiccatiProblem:
    """Validate the data of the coupled Riccati equations once, for many Metzler matrices.

    Parameters
    ----------
    A : array_like or sequence of array_like
        One ``n x n`` matrix common to all modes, or ``N`` of them.
    B : array_like, sequence, or None
        Common or per mode, ``n x m_i``; ``None`` or 0 columns: a mode without
        input.
    E : array_like or sequence of array_like
        Outputs ``z_i = E_i x + F_i u``: common or per mode, ``p_i x n``.  In
        discrete time the factors of the sampled costs.
    F : array_like, sequence, or None
        Common or per mode, ``p_i x m_i`` (``None``: zero).
    modes : int, optional
        ``N``; needed only when every matrix is common.
    discrete : bool
        Theorem 3 (discrete) or Theorem 1 (continuous).
    margin : float
        ``delta >= 0`` of ``M_i >= delta P_i`` (discrete: ``delta < 1``).  The
        SDP path uses :data:`synth.problems.lyapunov_metzler.MARGIN` in
        discrete time and ``MARGIN * max(1, max_i ||A_i||_2)`` in continuous
        time.
    coordinates : array_like, shape (n, n), optional
        An invertible ``T``: the equations are solved for ``P~ = T' P T`` with the
        data ``T^{-1} A_i T``, ``T^{-1} B_i``, ``E_i T`` (a congruence common to the
        modes, which keeps their structure).  Results, starts and certificates are
        in the given coordinates; only the conditioning of the Newton systems
        changes.  Choose ``T' Pbar T = I`` for ``Pbar`` of the scale of the expected
        ``P_i`` (e.g. the mean of the single-mode Riccati solutions): on a plant in
        coordinates spanning six decades (``P_i`` of condition number 1e14) Newton
        converges there and not in the given coordinates.
    dense_unknowns : int, optional
        Solve the closed-loop coupled Stein / Lyapunov equations densely up to this many
        unknowns ``N n(n+1)/2`` and by a Krylov method beyond (default
        :data:`synth.problems.stein.DENSE_UNKNOWNS`; 0: always Krylov).  Both routes certify
        the same way; the answers agree to the conditioning of the equations.

    Raises
    ------
    ArgumentError
        On sizes that do not fit, non-finite entries, a margin out of range,
        a singular ``coordinates``, or (continuous time) a singular ``F_i'F_i`` for
        a mode with input.
    """
    N = _count_modes(modes, A=A, B=B, E=E, F=F)
    As = _per_mode(A, N, "A")
    n = As[0].shape[0]
    for i, Ai in enumerate(As):
        if Ai.shape != (n, n):
            raise ArgumentError(f"expected a square {n} x {n} matrix for mode {i + 1} but found shape "
                                f"{Ai.shape}", argument="A")
    Bs = _per_mode(B, N, "B", rows=n, allow_none=True)
    for i, Bi in enumerate(Bs):
        if Bi.shape[0] != n:
            raise ArgumentError(f"expected {n} rows for mode {i + 1} but found shape {Bi.shape}",
                                argument="B")
    Es = _per_mode(E, N, "E")
    for i, Ei in enumerate(Es):
        if Ei.shape[1] != n:
            raise ArgumentError(f"expected {n} columns for mode {i + 1} but found shape {Ei.shape}",
                                argument="E")
    Fs = []
    Fraw = _per_mode(F, N, "F", rows=None, allow_none=True) if F is not None else [None] * N
    for i in range(N):
        Fi = Fraw[i]
        m_i = Bs[i].shape[1]
        if Fi is None or Fi.size == 0 and Fi.shape[1] == 0:
            Fi = np.zeros((Es[i].shape[0], m_i))
        if Fi.shape != (Es[i].shape[0], m_i):
            raise ArgumentError(f"expected shape {(Es[i].shape[0], m_i)} for mode {i + 1} (rows of E, "
                                f"columns of B) but found {Fi.shape}", argument="F")
        Fs.append(Fi)
    if dense_unknowns is not None and (isinstance(dense_unknowns, bool)
                                       or not isinstance(dense_unknowns, (int, np.integer)) or dense_unknowns < 0):
        raise ArgumentError(f"expected an integer >= 0 but found {dense_unknowns!r}", argument="dense_unknowns")
    try:
        delta = float(margin)
    except (TypeError, ValueError):
        raise ArgumentError(f"expected a number but found {margin!r}", argument="margin") from None
    if not math.isfinite(delta) or delta < 0 or (discrete and delta >= 1):
        raise ArgumentError(f"expected a margin in [0, {'1)' if discrete else 'inf)'} but found {margin!r}",
                            argument="margin")
    inputs = tuple(Bi.shape[1] for Bi in Bs)
    m = max(inputs)
    if not discrete:
        for i in range(N):
            if inputs[i] == 0:
                continue
            lam = np.linalg.eigvalsh(Fs[i].T @ Fs[i]) if Fs[i].size else np.zeros(inputs[i])
            if lam.min() <= tolerances.CHEAP_CONTROL * max(1.0, float(np.abs(lam).max())):
                raise ArgumentError(f"expected F_{i + 1}'F_{i + 1} positive definite for a mode with input "
                                    f"in continuous time (cheap control has no attained optimum) but found "
                                    f"smallest eigenvalue {lam.min():.3g}", argument="F")
    T = Ti = None
    if coordinates is not None:
        try:
            T = np.array(coordinates, dtype=float)
        except (TypeError, ValueError):
            raise ArgumentError("expected an n x n matrix of numbers", argument="coordinates") from None
        if T.shape != (n, n) or not np.all(np.isfinite(T)):
            raise ArgumentError(f"expected a finite {n} x {n} matrix but found shape {T.shape}",
                                argument="coordinates")
        try:
            Ti = np.linalg.inv(T)
        except np.linalg.LinAlgError:
            raise ArgumentError("expected an invertible matrix", argument="coordinates") from None
        if not np.all(np.isfinite(Ti)) or np.linalg.cond(T) > 1e14:
            raise ArgumentError("expected a well-conditioned invertible matrix", argument="coordinates")
    As_w = As if T is None else [Ti @ Ai @ T for Ai in As]
    Bs_w = Bs if T is None else [Ti @ Bi for Bi in Bs]
    Es_w = Es if T is None else [Ei @ T for Ei in Es]
    s = 1.0 / math.sqrt(1.0 - delta) if discrete else 1.0
    Aw = np.stack([s * Ai for Ai in As_w])
    Bw = np.zeros((N, n, m))
    Qw = np.zeros((N, n, n))
    Sw = np.zeros((N, n, m))
    Rw = np.zeros((N, m, m))
    for i in range(N):
        mi = inputs[i]
        Bw[i, :, :mi] = s * Bs_w[i]
        Ei, Fi = s * Es_w[i], s * Fs[i]
        Qw[i] = sym(Ei.T @ Ei)
        Sw[i, :, :mi] = Ei.T @ Fi
        Rw[i, :mi, :mi] = sym(Fi.T @ Fi)
    unc = []
    for i in range(N):
        unc.append(_uncontrollable(Aw[i], Bw[i, :, :inputs[i]]))
    groups: list[list[int]] = []
    for i in range(N):
        for g in groups:
            j = g[0]
            if inputs[j] == inputs[i] and np.array_equal(Aw[j], Aw[i]) and np.array_equal(Bw[j], Bw[i]):
                g.append(i)
                break
        else:
            groups.append([i])
    bnorm = np.array([float(np.linalg.norm(Bw[i], 2)) ** 2 if inputs[i] else 0.0 for i in range(N)])
    common = _common_gains(Aw, Bw, Qw, Sw, Rw, inputs, delta, bool(discrete)) if len(groups) == 1 else ()
    for arr in (Aw, Bw, Qw, Sw, Rw, bnorm, *common, *((T, Ti) if T is not None else ())):
        arr.setflags(write=False)
    return CoupledRiccatiProblem(
        A=tuple(_frozen(a) for a in As), B=tuple(_frozen(b) for b in Bs), E=tuple(_frozen(e) for e in Es),
        F=tuple(_frozen(f) for f in Fs), discrete=bool(discrete), margin=delta, n=n, modes=N, inputs=inputs,
        _A=Aw, _B=Bw, _Q=Qw, _S=Sw, _R=Rw, _bnorm=bnorm, _uncontrollable=tuple(unc),
        _groups=tuple(tuple(g) for g in groups), _vech=Vech.of(n), _common=common, _T=T, _Ti=Ti,
        dense_unknowns=dense_unknowns,
    )


def _common_gains(A: np.ndarray, B: np.ndarray, Q: np.ndarray, S: np.ndarray, R: np.ndarray,
                  inputs: tuple[int, ...], delta: float, discrete: bool) -> tuple[np.ndarray, ...]:
    """Cold starts of a common plant: for each mode ``k``, its single-mode Riccati gain for every mode.

    One gain ``K`` for all modes gives ``Acl_i = Acl`` and the coupled operator
    ``Pi' (x) (Acl' (x) Acl')`` (discrete; ``rho = rho(Pi) rho(Acl)^2 = rho(Acl)^2``) or
    ``I (x) (Acl (+) Acl)' + Pi' (x) I`` (continuous; abscissa ``2 alpha(Acl) + alpha(Pi)``
    with ``alpha(Pi) = 0``): a gain that stabilizes the (scaled, shifted) plant stabilizes
    the coupled loop at every Metzler matrix of the class.  The weights are regularized
    (``REGULARIZATION`` relative) so that each Riccati equation has a stabilizing
    solution whenever the plant is stabilizable; a start needs only to stabilize.
    """
    N, n = A.shape[0], A.shape[1]
    m = inputs[0]
    if m == 0:
        return ()
    out = []
    A0, B0 = A[0], B[0, :, :m]
    shift = A0 if discrete else A0 + 0.5 * delta * np.eye(n)
    for k in range(N):
        Qk, Sk, Rk = Q[k], S[k, :, :m], R[k, :m, :m]
        scale = max(float(np.abs(Qk).max()), float(np.abs(Rk).max(initial=0.0)), 1e-300)
        eps = REGULARIZATION * scale
        try:
            with np.errstate(all="ignore"):
                if discrete:
                    X = scipy.linalg.solve_discrete_are(shift, B0, Qk + eps * np.eye(n), Rk + eps * np.eye(m),
                                                        s=Sk)
                    G = B0.T @ X @ B0 + Rk + eps * np.eye(m)
                    K = np.linalg.solve(G, B0.T @ X @ shift + Sk.T)
                else:
                    X = _care(shift, B0, Qk + eps * np.eye(n), Rk + eps * np.eye(m), Sk)
                    if X is None:
                        continue
                    K = np.linalg.solve(Rk + eps * np.eye(m), B0.T @ X + Sk.T)
        except (np.linalg.LinAlgError, ValueError):
            continue
        if not np.all(np.isfinite(K)):
            continue
        stack = np.zeros((N, B.shape[2], n))
        stack[:, :m] = K
        if any(np.array_equal(stack, c) for c in out):
            continue
        out.append(stack)
    return tuple(out)


def coupled_riccati(
    A: np.ndarray | Sequence[np.ndarray],
    B: np.ndarray | Sequence[np.ndarray | None] | None,
    E: np.ndarray | Sequence[np.ndarray],
    F: np.ndarray | Sequence[np.ndarray | None] | None,
    Pi: np.ndarray,
    *,
    discrete: bool,
    margin: float = 0.0,
    x0: np.ndarray | None = None,
    start: Sequence[np.ndarray] | None = None,
    tol: float = 1e-12,
    max_iter: int = 500,
    max_newton: int = 50,
) -> CoupledRiccati:
    """Smallest Lyapunov matrices of the Lyapunov-Metzler conditions at a fixed ``Pi``.

    Implements seed 002 Theorem 3 (discrete) / Theorem 1 (continuous) at a
    fixed Metzler matrix as coupled Riccati equations (module docstring):
    the stabilizing solution ``P+``, whose ``x0' P+_k x0`` is the optimal
    value of the SDP minimizing ``q_k`` for every ``k``, with the margin
    ``delta`` imposed exactly as the SDP imposes it.

    Parameters
    ----------
    A, B, E, F
        See :func:`coupled_riccati_problem` (validate once with it and call
        :meth:`CoupledRiccatiProblem.solve` when solving many ``Pi``).
    Pi : array_like, shape (N, N)
        ``pi_ji`` in row ``j``, column ``i``: discrete time entries ``>= 0``
        and columns summing to 1; continuous time off-diagonal ``>= 0`` and
        columns summing to 0 (to :data:`synth.tolerances.METZLER_STRUCTURE`).
    discrete : bool
    margin : float
        ``delta`` of ``M_i >= delta P_i``; a plain argument (the SDP's
        convention is in :mod:`synth.problems.lyapunov_metzler`).
    x0 : array_like, shape (n,), optional
        Initial state: then ``costs`` and ``guaranteed`` are reported.
    start : sequence of array_like, optional
        Gains ``K_i`` (``m_i x n``) to start Newton from; used only if they
        stabilize the coupled closed loop (else the cold start runs).
    starts : sequence of sequences of array_like, optional
        Further gains to try in turn (via :meth:`CoupledRiccatiProblem.solve`),
        before the common-gain starts and the value iteration.
    tol : float
        Newton stops when the relative change of ``P`` is below ``tol``.
    max_iter : int
        Budget of value iterations (Gauss-Seidel sweeps in continuous time).
    max_newton : int
        Budget of Newton steps.

    Returns
    -------
    CoupledRiccati

    Raises
    ------
    ArgumentError
        Bad sizes, a matrix ``Pi`` outside the Metzler class, bad ``x0`` or
        ``start``, bad options.
    """
    # The number of modes comes from the per-mode data; Pi decides it only when every matrix is
    # common (a Pi of the wrong size is then reported against Pi, not against the data).
    given = _mode_counts(A=A, B=B, E=E, F=F)
    N = None if given or np.ndim(Pi) != 2 else int(np.shape(Pi)[0])
    prob = coupled_riccati_problem(A, B, E, F, modes=N, discrete=discrete, margin=margin)
    return prob.solve(Pi, x0=x0, start=start, tol=tol, max_iter=max_iter, max_newton=max_newton)


def coupled_riccati_gradient(
    result: CoupledRiccati, x0: np.ndarray, *, mode: int | None = None
) -> CostGradient:
    """Gradient of ``x0' P_k x0`` with respect to the entries ``pi_ji`` of the Metzler matrix.

    Implements the adjoint sensitivity of the coupled Riccati fixed point
    (module docstring, "Gradients"): the gains are stationary at the optimum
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
    _require_feasible(result, CoupledRiccati)
    x = _vector(x0, result.problem.n, "x0")
    costs = [float(x @ P @ x) for P in result.P]
    k = objective_index(mode, costs)
    return CostGradient(_adjoint_gradients(result, x, (k,))[0], costs[k], k)


def _require_feasible(result: Any, kind: type) -> None:
    """``ArgumentError`` unless ``result`` is a feasible ``kind`` with its problem."""
    if not isinstance(result, kind) or result.problem is None:
        raise ArgumentError(f"expected a {kind.__name__} result but found {type(result).__name__}",
                            argument="result")
    if result.status != FEASIBLE:
        raise ArgumentError(f"expected a feasible result but found status {result.status!r}",
                            argument="result")


def objective_index(mode: Any, costs: Sequence[float]) -> int:
    """The objective mode: ``mode`` checked against the ``N = len(costs)`` modes, or the cheapest."""
    N = len(costs)
    if mode is None:
        return int(np.argmin(costs))
    if isinstance(mode, bool) or not isinstance(mode, (int, np.integer)) or not 0 <= mode < N:
        raise ArgumentError(f"expected a mode in 0..{N - 1} but found {mode!r}", argument="mode")
    return int(mode)


def coupled_riccati_gradients(result: CoupledRiccati, x0: np.ndarray) -> np.ndarray:
    """The gradients of every mode's cost at once: ``out[k]`` is
    ``coupled_riccati_gradient(result, x0, mode=k).gradient`` (one adjoint operator, ``N`` right
    sides).

    Raises
    ------
    ArgumentError
        ``result`` not feasible, ``x0`` out of range.
    """
    _require_feasible(result, CoupledRiccati)
    x = _vector(x0, result.problem.n, "x0")
    return _adjoint_gradients(result, x, tuple(range(result.problem.modes)))


def _adjoint_gradients(result: CoupledRiccati, x: np.ndarray, modes: tuple[int, ...]) -> np.ndarray:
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
    # dJ/dpi_ab = <W_b, dT/dpi_ab applied to P> (module docstring, "Gradients").
    C = np.zeros((len(modes), N, n, n))
    for a, k in enumerate(modes):
        C[a, k] = np.outer(x, x)
    with np.errstate(all="ignore"):
        W = _operator(prob, Pi, Acl).solve(C, adjoint=True)
        if W is None:
            raise SolverError("the adjoint equation of the coupled Riccati fixed point is singular or "
                              "its iterative solve failed")
        # discrete: tr(W_b Acl_b' P_a Acl_b) = tr(Acl_b W_b Acl_b' P_a); continuous: tr(W_b P_a)
        Wb = Acl @ W @ np.swapaxes(Acl, 1, 2) if prob.discrete else W
        grad = np.einsum("aij,kbij->kab", Pst, Wb, optimize=True)
    if not np.all(np.isfinite(grad)):
        raise SolverError("the adjoint equation of the coupled Riccati fixed point is singular")
    return grad


# --- the solve ------------------------------------------------------------------------------


@dataclass
class _State:
    """Mutable bookkeeping of one solve."""

    value_steps: int = 0
    newton_steps: int = 0
    notes: list[str] = field(default_factory=list)
    # Linear solves that failed without a verdict (an iterative solve beyond the dense fallback).
    failures: list[str] = field(default_factory=list)


def _solve(prob: CoupledRiccatiProblem, Pi_in: Any, *, x0: Any, start: Any, tol: float, max_iter: int,
           max_newton: int, starts: Any = ()) -> CoupledRiccati:
    t0 = time.perf_counter()
    Pi = _check_metzler(Pi_in, prob.modes, discrete=prob.discrete)
    x = None if x0 is None else _vector(x0, prob.n, "x0")
    if not (isinstance(tol, (int, float)) and 0 < tol < 1):
        raise ArgumentError(f"expected a tolerance in (0, 1) but found {tol!r}", argument="tol")
    for name, v in (("max_iter", max_iter), ("max_newton", max_newton)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ArgumentError(f"expected an integer >= 1 but found {v!r}", argument=name)
    K0 = [] if start is None else [_check_start(prob, start)]
    if not isinstance(starts, (list, tuple)):
        raise ArgumentError(f"expected a sequence of gain sequences but found {starts!r:.60}", argument="starts")
    K0 += [_check_start(prob, s) for s in starts if s is not None]
    K0 += list(prob._common)
    st = _State()

    def done(status: str, reason: str, P=None, K=None, residual=math.nan, radius=None,
             cert=()) -> CoupledRiccati:
        costs = guaranteed = mode = None
        Pt: tuple[np.ndarray, ...] = ()
        Kt: tuple[np.ndarray, ...] = ()
        if status == FEASIBLE:
            Pt = tuple(_frozen(sym(prob._P_out(Pk))) for Pk in P)
            Ko = prob._K_out(K)
            Kt = tuple(_frozen(Ko[i, :prob.inputs[i]]) for i in range(prob.modes))
            if x is not None:
                costs = tuple(float(x @ Pk @ x) for Pk in Pt)
                mode = int(np.argmin(costs))
                guaranteed = costs[mode]
        cert = tuple(_frozen(sym(prob._P_out(np.asarray(Z)))) for Z in cert)
        return CoupledRiccati(status, Pt, Kt, costs, guaranteed, mode, st.value_steps + st.newton_steps,
                              st.newton_steps, float(residual), reason, time.perf_counter() - t0,
                              prob.discrete, prob.margin, _frozen(Pi), cert, prob, _radius_value=radius)

    with np.errstate(all="ignore"):
        cert = _eigen_certificate(prob, Pi)
        if cert is not None:
            return done(INFEASIBLE, cert)
        if max(prob.inputs) == 0:
            # No gain anywhere: the closed loop is the open loop, and its spectral radius
            # (abscissa) decides feasibility exactly.
            Kz = np.zeros((prob.modes, prob._B.shape[2], prob.n))
            K0 = [Kz]
            radius = _radius(prob, Pi, Kz)
            limit = 1.0 - prob.margin if prob.discrete else -prob.margin
            if radius is not None and radius >= limit:
                what = "spectral radius" if prob.discrete else "spectral abscissa"
                return done(INFEASIBLE, f"infeasible: no mode has an input and the coupled Lyapunov "
                            f"operator has {what} {radius:.6g} >= {limit:.6g}")
        out = _run(prob, Pi, K0, st, tol=tol, max_iter=max_iter, max_newton=max_newton)
        if out[0] == FEASIBLE:
            _, P, K = out
            residual = _residual(prob, Pi, P)
            # The final gains passed the certificate of _stabilizing_solve (both routes), which proves
            # the bound on the radius; the radius itself is an eigenvalue problem of its own (a dense
            # one of N n(n+1)/2 unknowns, or ARPACK), computed when asked for.
            radius = _LAZY
            ok = (np.all(np.isfinite(P)) and np.isfinite(residual) and residual <= tolerances.RICCATI_RESIDUAL
                  and (radius is _LAZY or radius is not None and np.isfinite(radius)
                       and (radius < 1.0 - prob.margin if prob.discrete else radius < -prob.margin))
                  and all(np.linalg.eigvalsh(Pk).min() >= -1e-9 * max(1.0, np.abs(Pk).max()) for Pk in P))
            if ok:
                reason = "converged" + (f" ({'; '.join(st.notes)})" if st.notes else "")
                return done(FEASIBLE, reason, P, K, residual, radius)
            return done(UNRESOLVED, f"not certified at the end: residual {residual:.3g}, "
                        f"{'spectral radius' if prob.discrete else 'spectral abscissa'} "
                        f"{'not computed' if radius is _LAZY else radius}")
        status, reason, cert_Z = out
        if status == UNRESOLVED and st.failures:
            reason += f" (a linear solve failed: {st.failures[-1]})"
        return done(status, reason, cert=cert_Z)


def _run(prob: CoupledRiccatiProblem, Pi: np.ndarray, K0: list[np.ndarray], st: _State, *, tol: float,
         max_iter: int, max_newton: int):
    """Newton from the first stabilizing start, else value iteration then Newton (module docstring)."""
    given = len(K0) - len(prob._common)
    for a, Ka in enumerate(K0):
        what = "start" if a < given else "common-gain start"
        sol = _stabilizing_solve(prob, Pi, Ka, failures=st.failures)
        if sol is not None:
            out = _newton(prob, Pi, Ka, sol, st, tol=tol, max_newton=max_newton)
            if out is not None:
                if a:
                    st.notes.append(f"from {what} {a + 1 - (0 if a < given else given)}")
                return (FEASIBLE, *out)
            st.notes.append(f"Newton from {what} failed")
        elif a < given:
            st.notes.append("start not stabilizing")
    for eps in (0.0, REGULARIZATION):
        vi = _value_iteration(prob, Pi, st, eps=eps, max_iter=max_iter - st.value_steps)
        if vi[0] == "stabilizing":
            _, K, sol = vi
            if eps:
                st.notes.append("regularized start")
            out = _newton(prob, Pi, K, sol, st, tol=tol, max_newton=max_newton)
            if out is not None:
                return (FEASIBLE, *out)
            return (UNRESOLVED, ("Newton from stabilizing gains did not converge (ill-conditioned near "
                                 "the feasibility boundary)"), ())
        if vi[0] == "converged-unstable":
            continue  # minimal solution not stabilizing: the regularized pass decides
        if vi[0] == "diverged":
            _, Z, growth = vi
            cert = _cone_certificate(prob, Pi, Z)
            if cert is not None:
                what = "value iteration" if prob.discrete else "Gauss-Seidel CARE iteration"
                reason = f"diverged: the {what} grows by a factor {growth:.6g} per step; {cert[0]}"
                return (INFEASIBLE, reason, cert[1])
            return (UNRESOLVED, (f"diverged: the value iteration grows (factor {growth:.6g} per step) "
                                 "but no certificate of infeasibility was found"), ())
        return (UNRESOLVED, vi[1], ())
    # The regularized pass converged to a fixed point whose gains do not stabilize: cannot happen in
    # exact arithmetic (Q_K >= eps I); treat as numerical trouble.
    return (UNRESOLVED, "value iteration converged to a non-stabilizing solution", ())


# --- value iteration --------------------------------------------------------------------------


def _value_iteration(prob: CoupledRiccatiProblem, Pi: np.ndarray, st: _State, *, eps: float, max_iter: int):
    """Monotone value iteration from ``P = 0`` (discrete) / Gauss-Seidel CARE sweeps (continuous).

    Returns one of ``("stabilizing", K, stein_solution)``, ``("converged-unstable",)``,
    ``("diverged", Z, growth)``, ``("stalled", reason)``.  The stability tests along the way
    do not fall back to a dense solve when a Krylov solve fails (a failure there only means
    "not yet"); before the iteration returns anything else, the last gains are tested again
    with the fallback if their test failed that way.
    """
    last: dict[str, Any] = {}
    out = _value_steps(prob, Pi, st, eps=eps, max_iter=max_iter, last=last)
    if out[0] != "stabilizing" and last.get("failed"):
        sol = _stabilizing_solve(prob, Pi, last["K"], failures=st.failures)
        if sol is not None:
            return ("stabilizing", last["K"], sol)
    return out


def _value_steps(prob: CoupledRiccatiProblem, Pi: np.ndarray, st: _State, *, eps: float, max_iter: int,
                 last: dict[str, Any]):
    """The loop of :func:`_value_iteration`; ``last`` gets the last tested gains and whether their
    Krylov solve failed."""
    N, n = prob.modes, prob.n
    Q = prob._Q
    if eps:
        scale = max(float(np.abs(Q).max()), float(np.abs(prob._R).max()), 1e-300)
        Q = Q + eps * scale * np.eye(n)
    qscale = max(float(np.abs(Q).max()), 1e-300)
    P = np.zeros((N, n, n))
    prev_inc = math.inf
    contraction = math.nan
    next_check = 1
    next_certificate = 20
    growth: list[float] = []
    inc_ratio: list[float] = []
    incs: list[float] = []
    norm = 0.0
    for t in range(max(max_iter, 0)):
        st.value_steps += 1
        if prob.discrete:
            Pn, K = _riccati_step(prob, Pi, P, Q)
        else:
            step = _care_sweep(prob, Pi, P, Q)
            if step is None:
                if norm > 0 and inc_ratio and inc_ratio[-1] > 1.0:
                    return ("diverged", P / norm, growth[-1])
                return ("stalled", ("a single-mode CARE of the Gauss-Seidel sweep has no stabilizing "
                                    "solution"))
            Pn, K = step
        if not np.all(np.isfinite(Pn)):
            return ("stalled", "value iteration produced non-finite values")
        new_norm = float(np.abs(Pn).max())
        inc = float(np.abs(Pn - P).max())
        if norm > 0:
            growth.append(new_norm / norm)
        if prev_inc > 0 and math.isfinite(prev_inc):
            contraction = inc / prev_inc
            inc_ratio.append(contraction)
        P, norm, prev_inc = Pn, new_norm, inc
        rel = inc / max(norm, 1e-300)
        # Stability of the current gains (one Stein solve): at steps 1, 2, 3, 4, 6, 8, 11, 15, 20,
        # then every 5th, and at every step once the iteration has nearly converged.  The gains
        # usually stabilize long before the iterates converge.
        if t + 1 >= next_check or rel < 1e-6:
            next_check = t + 1 + min(5, max(1, (t + 1) // 3))
            failed: list[str] = []
            sol = _stabilizing_solve(prob, Pi, K, failures=failed, fallback=False)
            if sol is not None:
                return ("stabilizing", K, sol)
            last["K"], last["failed"] = K, bool(failed)
        if rel <= 1e-14:
            return ("converged-unstable",)
        if norm > DIVERGENCE_NORM * qscale:
            return ("diverged", P / norm, growth[-1] if growth else math.inf)
        # Increments growing geometrically (not a convergence from below, whose increments
        # shrink): look for a certificate now and then (each attempt is a power iteration).
        incs.append(inc)
        diverging = len(inc_ratio) >= 10 and min(inc_ratio[-10:]) > 1.0 + 1e-4
        if diverging and t + 1 >= next_certificate:
            next_certificate = 2 * (t + 1)
            if _cone_certificate(prob, Pi, P / norm) is not None:
                return ("diverged", P / norm, growth[-1])
        if t >= 100 and math.isfinite(contraction) and not diverging:
            left = max_iter - t - 1
            if contraction >= 1.0 - 1e-9:
                return ("stalled", (f"no convergence: the increments do not shrink after {t + 1} steps "
                                    "(at the feasibility boundary)"))
            if contraction > 0.0 and inc > 0:
                need = math.log(1e-8 * norm / inc) / math.log(contraction)
                if need > 10 * left:
                    return ("stalled", (f"slow convergence near the feasibility boundary (contraction "
                                        f"factor {contraction:.6f} per step after {t + 1} steps)"))
    # Out of iterations with increments that grew on average over the last GROWTH_WINDOW steps (a
    # near-permutation Pi makes them oscillate with the period of its cycle, so no single ratio
    # need exceed 1): one last look for a certificate.
    if norm > 0 and _growing(incs) and _cone_certificate(prob, Pi, P / norm) is not None:
        return ("diverged", P / norm, growth[-1])
    return ("stalled", f"no stabilizing gains within {st.value_steps} value iterations"
            + (f" (contraction factor {contraction:.6f})" if math.isfinite(contraction) else ""))


def _growing(incs: list[float]) -> bool:
    """Whether the value iteration's increments grew by more than ``1 + GROWTH_RATE`` per step on
    average over the last :data:`GROWTH_WINDOW` steps."""
    w = GROWTH_WINDOW
    return (len(incs) > w and incs[-1 - w] > 0
            and incs[-1] / incs[-1 - w] > (1.0 + GROWTH_RATE) ** w)


def _riccati_step(prob: CoupledRiccatiProblem, Pi: np.ndarray, P: np.ndarray, Q: np.ndarray):
    """``R_i(sum_j pi_ji P_j)`` for all modes, and the minimizing gains (module docstring)."""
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


def _care_sweep(prob: CoupledRiccatiProblem, Pi: np.ndarray, P: np.ndarray, Q: np.ndarray):
    """One Gauss-Seidel sweep of single-mode CAREs with the coupling in the state weight."""
    N, n = prob.modes, prob.n
    P = P.copy()
    m = prob._B.shape[2]
    K = np.zeros((N, m, n))
    eye = np.eye(n)
    for i in range(N):
        Ah = prob._A[i] + 0.5 * (Pi[i, i] + prob.margin) * eye
        W = Q[i] + sum(Pi[j, i] * P[j] for j in range(N) if j != i)
        mi = prob.inputs[i]
        try:
            if mi == 0:
                Pi_new = scipy.linalg.solve_continuous_lyapunov(Ah.T, -W)
            else:
                Bi, Ri, Si = prob._B[i, :, :mi], prob._R[i, :mi, :mi], prob._S[i, :, :mi]
                Pi_new = _care(Ah, Bi, W, Ri, Si)
                if Pi_new is None:
                    return None
                K[i, :mi] = np.linalg.solve(Ri, Bi.T @ Pi_new + Si.T)
        except (np.linalg.LinAlgError, ValueError):
            return None
        P[i] = sym(Pi_new)
    return P, K


def _care(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, S: np.ndarray) -> np.ndarray | None:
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


# --- Newton ---------------------------------------------------------------------------------


def _closed_loop(prob: CoupledRiccatiProblem, K: np.ndarray):
    Acl = prob._A - prob._B @ K
    KT = np.swapaxes(K, 1, 2)
    SK = prob._S @ K
    QK = prob._Q - SK - np.swapaxes(SK, 1, 2) + KT @ prob._R @ K
    return Acl, sym(QK)


def _operator(prob: CoupledRiccatiProblem, Pi: np.ndarray, Acl: np.ndarray) -> CoupledOperator:
    """The closed-loop coupled Stein / Lyapunov operator ``T`` at ``Acl`` (:mod:`synth.problems.stein`)."""
    return CoupledOperator(Acl, Pi, discrete=prob.discrete, margin=prob.margin,
                           dense_unknowns=prob.dense_unknowns, vech=prob._vech)


def _stabilizing_solve(prob: CoupledRiccatiProblem, Pi: np.ndarray, K: np.ndarray, *,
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
    Acl, QK = _closed_loop(prob, K)
    op = _operator(prob, Pi, Acl)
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


def _newton(prob: CoupledRiccatiProblem, Pi: np.ndarray, K: np.ndarray, P: np.ndarray, st: _State, *,
            tol: float, max_newton: int):
    """Newton (Hewer / Kleinman) steps from stabilizing ``K`` with its closed-loop solution ``P``."""
    prev = math.inf
    Y = None
    for _ in range(max_newton):
        Kn = _gain_of(prob, Pi, P)
        st.newton_steps += 1
        sol = _stabilizing_solve(prob, Pi, Kn, identity_too=True, x0=P, y0=Y, failures=st.failures)
        if sol is None:
            return None
        Pn, Y = sol
        change = float(np.abs(Pn - P).max()) / max(float(np.abs(Pn).max()), 1e-300)
        P, K = Pn, Kn
        # Quadratic convergence ends at the rounding level of the linear solve, which can sit
        # above ``tol`` for ill-conditioned P: a small change that no longer shrinks is converged.
        if change <= tol or (change <= 1e-6 and change > 0.25 * prev):
            return _polished(prob, Pi, K, P, st)
        prev = change
    # Quadratic convergence stalls at rounding level: accept if the residual says so.
    if _residual(prob, Pi, P) <= tolerances.RICCATI_RESIDUAL:
        return _polished(prob, Pi, K, P, st)
    return None


def _polished(prob: CoupledRiccatiProblem, Pi: np.ndarray, K: np.ndarray, P: np.ndarray, st: _State):
    """The closed-loop solution at the final ``K``, solved once more in balanced coordinates.

    This is the certificate that is returned, so its accuracy relative to the smallest
    eigenvalue of each ``P_i`` matters (the margin ``delta P_i``).  A congruence common to all
    modes, ``T' Pbar T = I`` with ``Pbar`` the mean of the ``P_i``, keeps the structure of the
    equations (``Acl_i -> T^{-1} Acl_i T``, ``Q_i -> T' Q_i T``) and removes the spread of
    eigenvalues the modes share (IP02: five decades; random plants up to 1e8), which the
    linear solve would otherwise turn into errors far above ``delta lambda_min(P_i)``.  A solve
    that fails leaves ``P`` as it is (its certificate was checked already).
    """
    lam, V = np.linalg.eigh(sym(P.mean(axis=0)))
    top = float(lam.max())
    if not (np.isfinite(top) and top > 0):
        return P, K
    root = np.sqrt(np.maximum(lam, 1e-12 * top))
    T, Ti = V / root, (V * root).T  # T' Pbar T = I, Ti = T^{-1}
    Acl, QK = _closed_loop(prob, K)
    Ah = Ti @ Acl @ T
    Qh = np.swapaxes(T, 0, 1) @ QK @ T
    op = _operator(prob, Pi, Ah)
    ph = op.solve(sym(Qh), x0=T.T @ P @ T)
    if ph is None:
        if op.failure:
            st.failures.append(op.failure)
        return P, K
    Pn = Ti.T @ ph @ Ti
    if not np.all(np.isfinite(Pn)):
        return P, K
    return sym(Pn), K


def _gain_of(prob: CoupledRiccatiProblem, Pi: np.ndarray, P: np.ndarray) -> np.ndarray:
    if prob.discrete:
        return _riccati_step(prob, Pi, P, prob._Q)[1]
    # K_i = R_i^+ (B_i'P_i + S_i'); padded columns have zero B and S, hence zero gain.
    H = np.swapaxes(prob._B, 1, 2) @ P + np.swapaxes(prob._S, 1, 2)
    return _gains(prob._R, H, np.abs(prob._R).max(axis=(1, 2), initial=0.0))


def _residual(prob: CoupledRiccatiProblem, Pi: np.ndarray, P: np.ndarray) -> float:
    """Relative residual of the fixed-point equations at ``P`` (max over modes)."""
    if prob.discrete:
        Rn, _ = _riccati_step(prob, Pi, P, prob._Q)
        res = Rn - P
        scale = max(float(np.abs(P).max()), float(np.abs(prob._Q).max()), 1e-300)
    else:
        K = _gain_of(prob, Pi, P)
        Acl, QK = _closed_loop(prob, K)
        X = couple(Pi, P) + prob.margin * P
        PA = P @ Acl
        res = PA + np.swapaxes(PA, 1, 2) + X + QK
        scale = max(float(np.abs(PA).max()), float(np.abs(prob._Q).max()), float(np.abs(X).max()), 1e-300)
    return float(np.abs(res).max()) / scale


def _radius(prob: CoupledRiccatiProblem, Pi: np.ndarray, K: np.ndarray) -> float | None:
    """Spectral radius (discrete) / abscissa (continuous) of the closed loop, data as given (no margin)."""
    Acl = prob._A - prob._B @ K
    r = coupled_radius(Acl, Pi, discrete=prob.discrete, dense_unknowns=prob.dense_unknowns, vech=prob._vech)
    if r is None or not prob.discrete:
        return r
    # The working data are scaled by 1/sqrt(1 - delta): undo it.
    return r * (1.0 - prob.margin)


# --- certificates -----------------------------------------------------------------------------


def _uncontrollable(A: np.ndarray, B: np.ndarray) -> tuple[tuple[complex, np.ndarray], ...]:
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


def _eigen_certificate(prob: CoupledRiccatiProblem, Pi: np.ndarray) -> str | None:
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


def _cone_certificate(prob: CoupledRiccatiProblem, Pi: np.ndarray, Z0: np.ndarray):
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
                    return reason, tuple(_frozen(z) for z in Z)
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
                tuple(_frozen(z) for z in Z))
    return None


def _psd_stack(M: np.ndarray, atol: float) -> bool:
    lam = np.linalg.eigvalsh(sym(M))
    return bool(np.all(np.isfinite(lam)) and lam.min() >= -atol)


# --- validation helpers -----------------------------------------------------------------------


def _mode_counts(**mats: Any) -> set[int]:
    """Lengths of the arguments given per mode (a sequence of matrices or a 3-D array)."""
    counts = set()
    for M in mats.values():
        if M is None:
            continue
        if isinstance(M, np.ndarray):
            if M.ndim == 3:
                counts.add(M.shape[0])
        elif isinstance(M, (list, tuple)) and len(M) and (M[0] is None or np.ndim(M[0]) == 2):
            counts.add(len(M))
    return counts


def _count_modes(modes: int | None, **mats: Any) -> int:
    counts = _mode_counts(**mats)
    if modes is not None:
        counts.add(int(modes))
    if len(counts) > 1:
        raise ArgumentError(f"expected one number of modes but found {sorted(counts)} among A, B, E, F "
                            "and modes", argument="E")
    if not counts:
        raise ArgumentError("expected per-mode matrices (a sequence) or the number of modes but found only "
                            "common matrices", argument="modes")
    N = counts.pop()
    if N < 1:
        raise ArgumentError(f"expected at least 1 mode but found {N}", argument="E")
    return N


def _per_mode(M: Any, N: int, name: str, *, rows: int | None = None, allow_none: bool = False) -> list:
    def one(v: Any, label: str) -> np.ndarray:
        if v is None:
            if not allow_none:
                raise ArgumentError("expected a matrix but found None", argument=label)
            return np.zeros((rows if rows is not None else 0, 0))
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise ArgumentError(f"expected a matrix of numbers but found {v!r:.60}",
                                argument=label) from None
        if a.ndim != 2:
            raise ArgumentError(f"expected a 2-D matrix but found {a.ndim} dimensions", argument=label)
        if a.size and not np.all(np.isfinite(a)):
            raise ArgumentError("expected finite entries but found inf or nan", argument=label)
        return a

    if M is None:
        return [one(None, name) for _ in range(N)]
    if isinstance(M, np.ndarray) and M.ndim == 3 or isinstance(M, (list, tuple)) and len(M) and (
            M[0] is None or np.ndim(M[0]) == 2):
        if len(M) != N:
            raise ArgumentError(f"expected {N} matrices (one per mode) but found {len(M)}", argument=name)
        return [one(v, f"{name}[{i}]") for i, v in enumerate(M)]
    a = one(M, name)
    return [a] * N


def _check_metzler(Pi: Any, N: int, *, discrete: bool) -> np.ndarray:
    try:
        P = np.array(Pi, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(f"expected a {N} x {N} matrix of numbers but found {Pi!r:.60}",
                            argument="Pi") from None
    if P.shape != (N, N):
        raise ArgumentError(f"expected a {N} x {N} Metzler matrix but found shape {P.shape}", argument="Pi")
    if not np.all(np.isfinite(P)):
        raise ArgumentError("expected finite entries but found inf or nan", argument="Pi")
    off = P[~np.eye(N, dtype=bool)]
    low = float(P.min()) if discrete else (float(off.min()) if off.size else 0.0)
    if low < -tolerances.METZLER_STRUCTURE:
        raise ArgumentError(f"expected nonnegative {'entries' if discrete else 'off-diagonal entries'} but "
                            f"found {low:.6g}", argument="Pi")
    target = 1.0 if discrete else 0.0
    dev = float(np.abs(P.sum(axis=0) - target).max())
    if dev > tolerances.METZLER_STRUCTURE:
        raise ArgumentError(f"expected columns summing to {target:g} but found a deviation of {dev:.3g}",
                            argument="Pi")
    if discrete:
        P = np.clip(P, 0.0, None)
    else:
        P = np.where(np.eye(N, dtype=bool), P, np.clip(P, 0.0, None))
    return P + 0.0


def _check_start(prob: CoupledRiccatiProblem, start: Any) -> np.ndarray:
    if not isinstance(start, (list, tuple)) or len(start) != prob.modes:
        raise ArgumentError(f"expected {prob.modes} gains (one per mode) but found {start!r:.60}",
                            argument="start")
    K = np.zeros((prob.modes, prob._B.shape[2], prob.n))
    for i, Ki in enumerate(start):
        mi = prob.inputs[i]
        a = np.zeros((0, prob.n)) if Ki is None else np.array(Ki, dtype=float)
        if a.size == 0 and mi == 0:
            continue
        if a.shape != (mi, prob.n) or not np.all(np.isfinite(a)):
            raise ArgumentError(f"expected a finite {mi} x {prob.n} gain for mode {i + 1} but found shape "
                                f"{a.shape}", argument="start")
        K[i, :mi] = a
    return prob._K_in(K)


def _vector(x: Any, n: int, name: str) -> np.ndarray:
    try:
        v = np.array(x, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ArgumentError(f"expected {n} numbers but found {x!r:.60}", argument=name) from None
    if v.size != n or not np.all(np.isfinite(v)):
        raise ArgumentError(f"expected {n} finite numbers but found {v.size}", argument=name)
    return v


def _frozen(M: np.ndarray) -> np.ndarray:
    a = np.array(M, dtype=float)
    a.setflags(write=False)
    return a


def _fmt(z: complex) -> str:
    z = complex(z)
    if abs(z.imag) <= 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


def _modes(group: Sequence[int]) -> str:
    return ", ".join(str(i + 1) for i in group)
