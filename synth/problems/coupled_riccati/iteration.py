"""Solving the coupled Riccati equations at one Metzler matrix: Newton, value iteration, polish.

Algorithm: Newton's method (Hewer 1971 discrete, Kleinman 1968 continuous, for
the coupled equations Damm & Hinrichsen, "Newton's method for a rational
matrix equation occurring in stochastic control", Linear Algebra Appl. 332-334
(2001) 81-109): from stabilizing gains, solve the coupled Stein / Lyapunov
equations ``P = L_K(P) + Q_K`` (``Lambda_K(P) + Q_K = 0``) and update the
gains; the iterates decrease monotonically and converge quadratically to
``P+``.  The linear solves are those of :mod:`synth.problems.stein` (see "Cost"
in :mod:`synth.problems.coupled_riccati.operators`).  Stabilizing gains come from
``start`` (e.g. a neighbouring grid point's) and ``starts`` (any other gains at
hand, e.g. an SDP's), tried in turn.

*Cold start for a common plant.*  When every mode has the same ``(A, B)``
(the Lyapunov-Metzler design of one plant), one gain ``K`` for all modes gives
``Acl_i = Acl`` and the operator ``Pi' (x) (Acl' (x) Acl')`` of spectral radius
``rho(Pi) rho(Acl)^2 = rho(Acl)^2`` (discrete; columns of ``Pi`` sum to 1) or
``I (x) (Acl (+) Acl)' + Pi' (x) I`` of abscissa ``2 alpha(Acl)`` (continuous;
``alpha(Pi) = 0``).  A gain that stabilizes the scaled (shifted) plant therefore
stabilizes the coupled loop at *every* Metzler matrix of the class: the
problem builds one such gain per mode (that mode's single-mode Riccati gain,
weights regularized by :data:`REGULARIZATION`;
:func:`~synth.problems.coupled_riccati.problem.coupled_riccati_problem`) and Newton starts from it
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

When it stops
-------------
A point is ``"feasible"`` when Newton converged from stabilizing gains, and
``"infeasible"`` with a certificate (:mod:`synth.problems.coupled_riccati.certificates`).
Everything else is ``"unresolved"``: the value iteration hit ``max_iter``,
diverged without a certificate, converged too slowly (the contraction factor
predicts far more iterations than are left: the point is near the feasibility
boundary, where ``rho(L_K+) -> 1`` and the Newton systems become singular), or
its increments stopped shrinking without geometric growth (at the boundary).
These decisions are heuristics about *when to stop*, never about the answer:
``"feasible"`` needs the verified ``rho(L_K) < 1`` and a small residual,
``"infeasible"`` a certificate.  The caller then falls back to the SDP at that
point.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg

from synth import tolerances
from synth.errors import ArgumentError
from synth.linear import frozen_array, sym
from synth.problems.coupled_riccati import operators as ops
from synth.problems.coupled_riccati.arguments import check_metzler, check_start, vector
from synth.problems.coupled_riccati.certificates import cone_certificate, eigen_certificate
from synth.problems.coupled_riccati.outcome import FEASIBLE, INFEASIBLE, LAZY, UNRESOLVED, CoupledRiccati

if TYPE_CHECKING:
    from synth.problems.coupled_riccati.problem import CoupledRiccatiProblem


#: ``eps`` of the regularized restart, relative to the largest state weight.
REGULARIZATION = 1e-6
#: Size of the value iterate (relative to the state weights) beyond which it is treated as diverging.
DIVERGENCE_NORM = 1e12
#: Steps over which the value iteration's increments must grow, on average by more than
#: ``GROWTH_RATE`` per step, before a certificate of infeasibility is looked for.
GROWTH_WINDOW = 10
GROWTH_RATE = 1e-4


@dataclass
class _State:
    """Mutable bookkeeping of one solve."""

    value_steps: int = 0
    newton_steps: int = 0
    notes: list[str] = field(default_factory=list)
    # Linear solves that failed without a verdict (an iterative solve beyond the dense fallback).
    failures: list[str] = field(default_factory=list)


def solve(prob: CoupledRiccatiProblem, Pi_in: Any, *, x0: Any, start: Any, tol: float, max_iter: int,
          max_newton: int, starts: Any = ()) -> CoupledRiccati:
    t0 = time.perf_counter()
    Pi = check_metzler(Pi_in, prob.modes, discrete=prob.discrete)
    x = None if x0 is None else vector(x0, prob.n, "x0")
    if not (isinstance(tol, (int, float)) and 0 < tol < 1):
        raise ArgumentError(f"expected a tolerance in (0, 1) but found {tol!r}", argument="tol")
    for name, v in (("max_iter", max_iter), ("max_newton", max_newton)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ArgumentError(f"expected an integer >= 1 but found {v!r}", argument=name)
    K0 = [] if start is None else [check_start(prob, start)]
    if not isinstance(starts, (list, tuple)):
        raise ArgumentError(f"expected a sequence of gain sequences but found {starts!r:.60}", argument="starts")
    K0 += [check_start(prob, s) for s in starts if s is not None]
    K0 += list(prob._common)
    st = _State()

    def done(status: str, reason: str, P=None, K=None, residual=math.nan, radius=None,
             cert=()) -> CoupledRiccati:
        costs = guaranteed = mode = None
        Pt: tuple[np.ndarray, ...] = ()
        Kt: tuple[np.ndarray, ...] = ()
        if status == FEASIBLE:
            Pt = tuple(frozen_array(sym(prob._P_out(Pk))) for Pk in P)
            Ko = prob._K_out(K)
            Kt = tuple(frozen_array(Ko[i, :prob.inputs[i]]) for i in range(prob.modes))
            if x is not None:
                costs = tuple(float(x @ Pk @ x) for Pk in Pt)
                mode = int(np.argmin(costs))
                guaranteed = costs[mode]
        cert = tuple(frozen_array(sym(prob._P_out(np.asarray(Z)))) for Z in cert)
        return CoupledRiccati(status, Pt, Kt, costs, guaranteed, mode, st.value_steps + st.newton_steps,
                              st.newton_steps, float(residual), reason, time.perf_counter() - t0,
                              prob.discrete, prob.margin, frozen_array(Pi), cert, prob, _radius_value=radius)

    with np.errstate(all="ignore"):
        cert = eigen_certificate(prob, Pi)
        if cert is not None:
            return done(INFEASIBLE, cert)
        if max(prob.inputs) == 0:
            # No gain anywhere: the closed loop is the open loop, and its spectral radius
            # (abscissa) decides feasibility exactly.
            Kz = np.zeros((prob.modes, prob._B.shape[2], prob.n))
            K0 = [Kz]
            radius = ops.radius(prob, Pi, Kz)
            limit = 1.0 - prob.margin if prob.discrete else -prob.margin
            if radius is not None and radius >= limit:
                what = "spectral radius" if prob.discrete else "spectral abscissa"
                return done(INFEASIBLE, f"infeasible: no mode has an input and the coupled Lyapunov "
                            f"operator has {what} {radius:.6g} >= {limit:.6g}")
        out = _run(prob, Pi, K0, st, tol=tol, max_iter=max_iter, max_newton=max_newton)
        if out[0] == FEASIBLE:
            _, P, K = out
            residual = ops.residual(prob, Pi, P)
            # The final gains passed the certificate of ops.stabilizing_solve (both routes), which proves
            # the bound on the radius; the radius itself is an eigenvalue problem of its own (a dense
            # one of N n(n+1)/2 unknowns, or ARPACK), computed when asked for.
            radius = LAZY
            ok = (np.all(np.isfinite(P)) and np.isfinite(residual) and residual <= tolerances.RICCATI_RESIDUAL
                  and (radius is LAZY or radius is not None and np.isfinite(radius)
                       and (radius < 1.0 - prob.margin if prob.discrete else radius < -prob.margin))
                  and all(np.linalg.eigvalsh(Pk).min() >= -1e-9 * max(1.0, np.abs(Pk).max()) for Pk in P))
            if ok:
                reason = "converged" + (f" ({'; '.join(st.notes)})" if st.notes else "")
                return done(FEASIBLE, reason, P, K, residual, radius)
            return done(UNRESOLVED, f"not certified at the end: residual {residual:.3g}, "
                        f"{'spectral radius' if prob.discrete else 'spectral abscissa'} "
                        f"{'not computed' if radius is LAZY else radius}")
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
        sol = ops.stabilizing_solve(prob, Pi, Ka, failures=st.failures)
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
            cert = cone_certificate(prob, Pi, Z)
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
        sol = ops.stabilizing_solve(prob, Pi, last["K"], failures=st.failures)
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
            Pn, K = ops.riccati_step(prob, Pi, P, Q)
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
            sol = ops.stabilizing_solve(prob, Pi, K, failures=failed, fallback=False)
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
            if cone_certificate(prob, Pi, P / norm) is not None:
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
    if norm > 0 and _growing(incs) and cone_certificate(prob, Pi, P / norm) is not None:
        return ("diverged", P / norm, growth[-1])
    return ("stalled", f"no stabilizing gains within {st.value_steps} value iterations"
            + (f" (contraction factor {contraction:.6f})" if math.isfinite(contraction) else ""))


def _growing(incs: list[float]) -> bool:
    """Whether the value iteration's increments grew by more than ``1 + GROWTH_RATE`` per step on
    average over the last :data:`GROWTH_WINDOW` steps."""
    w = GROWTH_WINDOW
    return (len(incs) > w and incs[-1 - w] > 0
            and incs[-1] / incs[-1 - w] > (1.0 + GROWTH_RATE) ** w)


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
                Pi_new = ops.care(Ah, Bi, W, Ri, Si)
                if Pi_new is None:
                    return None
                K[i, :mi] = np.linalg.solve(Ri, Bi.T @ Pi_new + Si.T)
        except (np.linalg.LinAlgError, ValueError):
            return None
        P[i] = sym(Pi_new)
    return P, K


def _newton(prob: CoupledRiccatiProblem, Pi: np.ndarray, K: np.ndarray, P: np.ndarray, st: _State, *,
            tol: float, max_newton: int):
    """Newton (Hewer / Kleinman) steps from stabilizing ``K`` with its closed-loop solution ``P``."""
    prev = math.inf
    Y = None
    for _ in range(max_newton):
        Kn = ops.gain_of(prob, Pi, P)
        st.newton_steps += 1
        sol = ops.stabilizing_solve(prob, Pi, Kn, identity_too=True, x0=P, y0=Y, failures=st.failures)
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
    if ops.residual(prob, Pi, P) <= tolerances.RICCATI_RESIDUAL:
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
    Acl, QK = ops.closed_loop(prob, K)
    Ah = Ti @ Acl @ T
    Qh = np.swapaxes(T, 0, 1) @ QK @ T
    op = ops.closed_loop_operator(prob, Pi, Ah)
    ph = op.solve(sym(Qh), x0=T.T @ P @ T)
    if ph is None:
        if op.failure:
            st.failures.append(op.failure)
        return P, K
    Pn = Ti.T @ ph @ Ti
    if not np.all(np.isfinite(Pn)):
        return P, K
    return sym(Pn), K
