"""Closed-loop coupled Stein (discrete) and Lyapunov (continuous) equations of a Markov-jump loop.

Pure numpy/scipy.  At fixed closed-loop matrices ``Acl_i`` and a Metzler matrix ``Pi``
(``pi_ji`` in row ``j``, column ``i``) the linear operator ``T`` on ``N``-tuples of
symmetric ``n x n`` matrices is::

    discrete:    T(P)_i = P_i - Acl_i' X_i Acl_i,                         X_i = sum_j pi_ji P_j
    continuous:  T(P)_i = -(P_i Acl_i + Acl_i' P_i + X_i + delta P_i)

(``I - L_K`` and ``-Lambda_K`` of :mod:`synth.problems.coupled_riccati`), with the adjoint
for the trace inner product::

    discrete:    T*(W)_j = W_j - sum_i pi_ji Acl_i W_i Acl_i'
    continuous:  T*(W)_j = -(Acl_j W_j + W_j Acl_j' + sum_i pi_ji W_i + delta W_j).

:class:`CoupledOperator` solves ``T(P) = Q`` (or ``T*(W) = C``) by one of two routes, chosen by
the number of unknowns ``N n(n+1)/2`` against :data:`DENSE_UNKNOWNS`:

* *Dense*: the Kronecker matrix of ``T`` on the half-vectorized parts, LU-factored once per
  operator (``O(N^3 n^6)`` work, ``O(N^2 n^4)`` memory).  Cheaper for small systems, and
  exact to rounding.
* *Krylov*: BiCGSTAB (``scipy.sparse.linalg.bicgstab``) on the full ``N n^2`` space with the
  matrix-free product ``T(P)``: ``X = Pi' P`` (one ``N x N`` by ``N x n^2`` product) and the
  congruences as batched ``@`` products, ``O(N n^3 + N^2 n^2)`` work per product.  In continuous
  time it is preconditioned by the per-mode Lyapunov part ``-(P_i Ah_i + Ah_i' P_i)``,
  ``Ah_i = Acl_i + (pi_ii + delta)/2 I``, solved by Bartels-Stewart on real Schur forms computed
  once per operator (``scipy.linalg.schur`` and LAPACK ``dtrsyl``); the discrete Stein operator
  has its spectrum in the disk of radius ``rho(L_K) < 1`` around 1 and needs none.  The true
  residual is computed afterwards (BiCGSTAB is restarted from its best iterate while that
  residual keeps halving, :data:`KRYLOV_RESTARTS`), and a solve is accepted only when it is
  below :data:`synth.tolerances.KRYLOV_ACCEPT` relative to the right side.  A solve that does not get there is
  not a verdict: it is repeated on the dense route when that has at most
  :data:`FALLBACK_UNKNOWNS` unknowns, else ``None`` is returned with
  :attr:`CoupledOperator.failure` saying why.  A caller for whom a failure means only "not
  yet" (``fallback=False``) gets one run of at most :data:`KRYLOV_TEST_MAXITER` iterations,
  aborted when the true residual does not halve in :data:`KRYLOV_TEST_WINDOW`, and no fallback.

:meth:`CoupledOperator.certifies` is the a-posteriori stability test of a solution ``Y`` of
``T(Y) = I``: ``Y > 0`` (Cholesky) and ``||I - T(Y)_i||_2 <= CERTIFICATE_SLACK < 1`` for every
mode, computed from ``Y`` itself (not from the solver's estimate).  Then
``T(Y) >= (1 - CERTIFICATE_SLACK) I > 0`` with ``Y > 0``, which proves ``rho(L_K) < 1``
(discrete) / ``alpha(Lambda_K) < 0`` (continuous) for the positive (resolvent-positive)
operator, whatever route produced ``Y``.

:func:`coupled_radius` is the spectral radius of ``L_K`` (abscissa of ``Lambda_K``) on the
symmetric parts: dense eigenvalues up to :data:`DENSE_UNKNOWNS`, else ARPACK
(``scipy.sparse.linalg.eigs``) on ``T^{-1}`` (Krylov solves) when the loop is certified stable,
with the same dense fallback otherwise.
"""

from __future__ import annotations

import inspect
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse.linalg as spla

from synth import tolerances
from synth.linear import sym

#: The relative tolerance keyword of ``scipy.sparse.linalg.bicgstab``: ``rtol`` since scipy 1.12, ``tol``
#: before (pyproject.toml allows scipy 1.11; tests/test_stein.py pins which one is used).
_BICGSTAB_RTOL = "rtol" if "rtol" in inspect.signature(spla.bicgstab).parameters else "tol"
#: Unknowns ``N n(n+1)/2`` up to which the dense Kronecker route is used (the cheaper one there).
#: Measured (one process, one BLAS thread, shared machine; both right sides of a converged IP02
#: network loop): 2 carts (110 unknowns) dense 0.4 ms, Krylov 12 ms; 3 carts (360) 14 ms each;
#: 4 carts (840) dense 108 ms, Krylov 12 ms.  Every shipped spec is at or below 360.
DENSE_UNKNOWNS = 400
#: Unknowns up to which a Krylov solve or eigenvalue search that fails falls back to dense
#: (an LU of 3000 unknowns takes about a second; beyond it the failure is reported instead).
FALLBACK_UNKNOWNS = 3000
#: Budget of BiCGSTAB iterations per run (two products each).
KRYLOV_MAXITER = 2000
#: Budget of BiCGSTAB iterations of a solve without fallback (``fallback=False``: a test of gains
#: that usually do not stabilize, where BiCGSTAB would spend the whole budget; stabilizing IP02
#: networks of 4 and 8 carts converge in 50-180).
KRYLOV_TEST_MAXITER = 300
#: A test is aborted when its true residual does not halve in this many iterations.
KRYLOV_TEST_WINDOW = 25
#: Runs of BiCGSTAB per solve, each restarted from the last iterate while the true residual
#: keeps falling (at least halving) and is above :data:`synth.tolerances.KRYLOV_RTOL`.
KRYLOV_RESTARTS = 4
#: Largest ``||I - T(Y)_i||_2`` at which ``Y > 0`` certifies stability (``T(Y) >= (1 - slack) I``).
CERTIFICATE_SLACK = 0.5
#: Budget of ARPACK restarts.
ARPACK_MAXITER = 5000


@dataclass(frozen=True, eq=False)
class Vech:
    """Half-vectorization of symmetric ``n x n`` matrices (upper triangle, row-major)."""

    n: int
    s: int
    iu: tuple[np.ndarray, np.ndarray]
    rows: np.ndarray
    dup: np.ndarray
    eye: np.ndarray
    weights: np.ndarray

    @classmethod
    def of(cls, n: int) -> Vech:
        iu = np.triu_indices(n)
        rows = iu[0] * n + iu[1]
        s = len(rows)
        dup = np.zeros((n * n, s))
        dup[iu[0] * n + iu[1], np.arange(s)] = 1.0
        dup[iu[1] * n + iu[0], np.arange(s)] = 1.0
        eye = (iu[0] == iu[1]).astype(float)
        weights = np.where(iu[0] == iu[1], 1.0, 2.0)
        return cls(n, s, iu, rows, dup, eye, weights)

    def vech(self, M: np.ndarray) -> np.ndarray:
        return M[..., self.iu[0], self.iu[1]]

    def unvech(self, v: np.ndarray) -> np.ndarray:
        out = np.zeros((*v.shape[:-1], self.n, self.n))
        out[..., self.iu[0], self.iu[1]] = v
        out[..., self.iu[1], self.iu[0]] = v
        return out

    def congruence(self, AT: np.ndarray) -> np.ndarray:
        """The matrices of ``X -> AT_i X AT_i'`` (``AT`` stacked ``(N, n, n)``) as ``vech -> vech`` maps.

        Row ``(a, b)`` of ``kron(AT_i, AT_i)`` (only the upper-triangle rows are formed) times the
        duplication matrix.
        """
        N, n, _ = AT.shape
        a, b = self.iu
        rows = (AT[:, a, :, None] * AT[:, b, None, :]).reshape(N, self.s, n * n)
        return rows @ self.dup

    def sum_congruence(self, AT: np.ndarray) -> np.ndarray:
        """The matrices of ``X -> AT_i X + X AT_i'`` as ``vech -> vech`` maps."""
        N, n, _ = AT.shape
        a, b = self.iu
        eye = np.eye(n)
        rows = (AT[:, a, :, None] * eye[b][None, :, None, :]
                + eye[a][None, :, :, None] * AT[:, b, None, :]).reshape(N, self.s, n * n)
        return rows @ self.dup


def stein_matrix(Acl: np.ndarray, Pi: np.ndarray, vh: Vech, *, identity: bool = True) -> np.ndarray:
    """``I - L_K`` (or ``L_K``) on ``[vech P_1; ...; vech P_N]``.

    Block ``(i, j)`` is ``pi_ji`` times the matrix of ``X -> Acl_i' X Acl_i`` on the symmetric parts.
    """
    N = Acl.shape[0]
    Mi = vh.congruence(np.swapaxes(Acl, 1, 2))  # (N, s, s)
    L = (Pi.T[:, :, None, None] * Mi[:, None, :, :]).transpose(0, 2, 1, 3).reshape(N * vh.s, N * vh.s)
    return np.eye(N * vh.s) - L if identity else L


def lyapunov_matrix(Acl: np.ndarray, Pi: np.ndarray, delta: float, vh: Vech) -> np.ndarray:
    """``Lambda_K`` on ``[vech P_1; ...]``: ``He{P_i Acl_i} + sum_j pi_ji P_j + delta P_i``."""
    N = Acl.shape[0]
    Mi = vh.sum_congruence(np.swapaxes(Acl, 1, 2))
    L = np.kron(Pi.T, np.eye(vh.s))
    for i in range(N):
        sl = slice(i * vh.s, (i + 1) * vh.s)
        L[sl, sl] += Mi[i] + delta * np.eye(vh.s)
    return L


def dense_route(unknowns: int, dense_unknowns: int | None = None) -> bool:
    """Whether a system of ``unknowns`` unknowns is solved densely (threshold ``dense_unknowns``,
    default :data:`DENSE_UNKNOWNS`)."""
    return unknowns <= (DENSE_UNKNOWNS if dense_unknowns is None else dense_unknowns)


def couple(Pi: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``X_i = sum_j pi_ji P_j`` for stacked ``P`` (``(N, n, n)``): one matrix product."""
    N = P.shape[0]
    return (Pi.T @ P.reshape(N, -1)).reshape(P.shape)


class _Stalled(ArithmeticError):
    """A test solve whose true residual stopped falling (aborted: no verdict)."""


class CoupledOperator:
    """``T`` (module docstring) at fixed ``Acl`` and ``Pi``, with its solves.

    Parameters
    ----------
    Acl : ndarray, shape (N, n, n)
        Closed-loop matrices (working data).
    Pi : ndarray, shape (N, N)
        The Metzler matrix.
    discrete : bool
    margin : float
        ``delta`` of the continuous-time operator (ignored in discrete time, where the working
        data carry it).
    dense_unknowns : int, optional
        The route threshold (default :data:`DENSE_UNKNOWNS`): dense when
        ``N n(n+1)/2 <= dense_unknowns``.
    vech : Vech, optional
        The half-vectorization of size ``n`` (built when not given).

    Attributes
    ----------
    dense : bool
        The route of the solves.
    unknowns : int
        ``N n(n+1)/2``.
    failure : str
        Why the last solve returned ``None`` (empty after a success).
    """

    def __init__(self, Acl: np.ndarray, Pi: np.ndarray, *, discrete: bool, margin: float = 0.0,
                 dense_unknowns: int | None = None, vech: Vech | None = None) -> None:
        self.Acl = np.ascontiguousarray(Acl, dtype=float)
        self.AT = np.ascontiguousarray(np.swapaxes(self.Acl, 1, 2))
        self.Pi = np.asarray(Pi, dtype=float)
        self.discrete = bool(discrete)
        self.margin = float(margin)
        self.N, self.n = self.Acl.shape[0], self.Acl.shape[1]
        self.vh = vech if vech is not None else Vech.of(self.n)
        self.unknowns = self.N * self.vh.s
        self.dense = dense_route(self.unknowns, dense_unknowns)
        self.failure = ""
        self._lu: dict[bool, tuple | None] = {}
        self._schur: tuple[np.ndarray, np.ndarray] | None = None

    # --- the operator ---------------------------------------------------------------------

    def apply(self, P: np.ndarray, *, adjoint: bool = False) -> np.ndarray:
        """``T(P)`` (``T*(P)`` with ``adjoint``) of stacked ``P`` (``(N, n, n)``)."""
        if self.discrete:
            if adjoint:
                return P - couple(self.Pi.T, self.Acl @ P @ self.AT)
            return P - self.AT @ couple(self.Pi, P) @ self.Acl
        if adjoint:
            AW = self.Acl @ P
            return -(AW + np.swapaxes(AW, 1, 2) + couple(self.Pi.T, P) + self.margin * P)
        PA = P @ self.Acl
        return -(PA + np.swapaxes(PA, 1, 2) + couple(self.Pi, P) + self.margin * P)

    def matrix(self) -> np.ndarray:
        """The dense matrix of ``T`` on the half-vectorized parts."""
        if self.discrete:
            return stein_matrix(self.Acl, self.Pi, self.vh)
        return -lyapunov_matrix(self.Acl, self.Pi, self.margin, self.vh)

    # --- solves ---------------------------------------------------------------------------

    def solve(self, Q: np.ndarray, *, adjoint: bool = False, x0: np.ndarray | None = None,
              fallback: bool = True) -> np.ndarray | None:
        """``P`` with ``T(P) = Q`` (``T*(P) = Q``), stacked and symmetric, or ``None``.

        ``Q`` is stacked ``(N, n, n)`` symmetric, or ``(k, N, n, n)`` for several right sides
        (then the solutions are stacked alike).  ``x0`` (same shape) is a Krylov start.  ``None``:
        the dense matrix is singular, the solution is not finite, or the Krylov solve did not
        reach :data:`synth.tolerances.KRYLOV_ACCEPT` and the dense fallback is not affordable or not wanted
        (``fallback=False``: a caller for whom a failure is no verdict, e.g. a stability test of
        gains that usually do not stabilize) (:attr:`failure`).
        """
        self.failure = ""
        Q = np.asarray(Q, dtype=float)
        many = Q.ndim == 4
        Qs = Q if many else Q[None]
        if self.dense:
            out = self._dense_solve(Qs, adjoint)
        else:
            x0s = None if x0 is None else (np.asarray(x0, float) if many else np.asarray(x0, float)[None])
            out = []
            for k in range(Qs.shape[0]):
                X = self._krylov_solve(Qs[k], adjoint, None if x0s is None else x0s[k],
                                       *((KRYLOV_MAXITER, KRYLOV_RESTARTS) if fallback else (KRYLOV_TEST_MAXITER, 1)))
                if X is None:
                    if not fallback or self.unknowns > FALLBACK_UNKNOWNS:
                        return None
                    why = self.failure
                    X = self._dense_solve(Qs[k:k + 1], adjoint)
                    if X is None:
                        self.failure = f"{why}; the dense fallback failed too"
                        return None
                    X = X[0]
                out.append(X)
            out = np.stack(out)
        if out is None:
            return None
        return out if many else out[0]

    def _dense_solve(self, Qs: np.ndarray, adjoint: bool) -> np.ndarray | None:
        vh, N = self.vh, self.N
        if adjoint not in self._lu:
            M = self.matrix()
            try:
                # A singular matrix is reported as None below, not as a warning.
                with np.errstate(all="ignore"), warnings.catch_warnings():
                    warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
                    lu = scipy.linalg.lu_factor(M.T if adjoint else M, check_finite=False)
                ok = np.all(np.isfinite(lu[0])) and np.abs(np.diag(lu[0])).min() > 0
            except (np.linalg.LinAlgError, ValueError):
                ok = False
            self._lu[adjoint] = lu if ok else None
        lu = self._lu[adjoint]
        if lu is None:
            self.failure = "the dense system is singular"
            return None
        if adjoint:
            # T* on vech coordinates: the transpose of T in the weighted (trace) inner product.
            rhs = (vh.weights * vh.vech(Qs)).reshape(Qs.shape[0], N * vh.s).T
            sol = scipy.linalg.lu_solve(lu, rhs, check_finite=False).T.reshape(Qs.shape[0], N, vh.s)
            sol = sol / vh.weights
        else:
            rhs = vh.vech(Qs).reshape(Qs.shape[0], N * vh.s).T
            sol = scipy.linalg.lu_solve(lu, rhs, check_finite=False).T.reshape(Qs.shape[0], N, vh.s)
        if not np.all(np.isfinite(sol)):
            self.failure = "the dense solution is not finite"
            return None
        return vh.unvech(sol)

    def _preconditioner(self, adjoint: bool) -> spla.LinearOperator | None:
        """Continuous time: the inverse of the per-mode Lyapunov part (module docstring)."""
        if self.discrete:
            return None
        N, n = self.N, self.n
        if self._schur is None:
            Ah = self.Acl + 0.5 * (np.diag(self.Pi) + self.margin)[:, None, None] * np.eye(n)
            Ts, Us = [], []
            for i in range(N):
                T, U = scipy.linalg.schur(Ah[i], output="real")
                Ts.append(T)
                Us.append(U)
            self._schur = (np.stack(Ts), np.stack(Us))
        Ts, Us = self._schur
        trsyl = scipy.linalg.lapack.dtrsyl

        def apply(r: np.ndarray) -> np.ndarray:
            R = r.reshape(N, n, n)
            out = np.empty_like(R)
            for i in range(N):
                T, U = Ts[i], Us[i]
                # not adjoint: Ah' X + X Ah = -R; adjoint: Ah X + X Ah' = -R.  With Ah = U T U'.
                C = -(U.T @ R[i] @ U)
                if adjoint:
                    Y, scale, info = trsyl(T, T, C, trana="N", tranb="T", isgn=1)
                else:
                    Y, scale, info = trsyl(T, T, C, trana="T", tranb="N", isgn=1)
                if info < 0:
                    raise np.linalg.LinAlgError("dtrsyl failed")
                out[i] = U @ (Y / scale) @ U.T
            return out.ravel()

        size = N * n * n
        return spla.LinearOperator((size, size), matvec=apply, dtype=float)

    def _krylov_solve(self, Q: np.ndarray, adjoint: bool, x0: np.ndarray | None,
                      maxiter: int = KRYLOV_MAXITER, restarts: int = KRYLOV_RESTARTS) -> np.ndarray | None:
        N, n = self.N, self.n
        size = N * n * n
        shape = (N, n, n)
        op = spla.LinearOperator((size, size), matvec=lambda v: self.apply(v.reshape(shape), adjoint=adjoint).ravel(),
                                 dtype=float)
        b = Q.ravel()
        bnorm = float(np.linalg.norm(b))
        if bnorm == 0.0:
            return np.zeros(shape)
        try:
            M = self._preconditioner(adjoint)
        except (np.linalg.LinAlgError, ValueError) as exc:
            self.failure = f"no preconditioner ({exc})"
            return None
        x = None if x0 is None else np.asarray(x0, float).ravel()
        best, res, info = None, np.inf, 0
        # Restarts from the best iterate with its true residual (BiCGSTAB's recursive residual
        # drifts from it and can stall above the target on ill-conditioned systems); a restart
        # that makes things worse (a breakdown from a nearly converged start) is discarded.
        callback = None
        if restarts == 1 and maxiter == KRYLOV_TEST_MAXITER:
            # A test (no fallback): abort when the true residual does not halve in
            # KRYLOV_TEST_WINDOW iterations (a converging solve falls by orders of magnitude there).
            seen = {"k": 0, "res": np.inf}

            def callback(xk: np.ndarray) -> None:
                seen["k"] += 1
                if seen["k"] % KRYLOV_TEST_WINDOW:
                    return
                r = float(np.linalg.norm(b - op.matvec(xk))) / bnorm
                if not r < 0.5 * seen["res"]:
                    raise _Stalled(f"residual {r:.3g} after {seen['k']} iterations")
                seen["res"] = r
        for _ in range(restarts):
            try:
                with np.errstate(all="ignore"):
                    x, info = spla.bicgstab(op, b, x0=x, **{_BICGSTAB_RTOL: tolerances.KRYLOV_RTOL}, atol=0.0,
                                            maxiter=maxiter, M=M, callback=callback)
            except _Stalled as exc:
                self.failure = f"BiCGSTAB stalled ({exc})"
                return None
            except (np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
                self.failure = f"BiCGSTAB failed ({exc})"
                break
            if not np.all(np.isfinite(x)):
                break
            X = sym(x.reshape(shape))
            r = float(np.linalg.norm(Q - self.apply(X, adjoint=adjoint))) / bnorm
            if not r < 0.5 * res:
                break  # no longer improving
            best, res = X, r
            if res <= tolerances.KRYLOV_RTOL:
                break
            x = X.ravel()
        if best is None or not res <= tolerances.KRYLOV_ACCEPT:
            self.failure = (f"BiCGSTAB did not converge (relative residual {res:.3g} > {tolerances.KRYLOV_ACCEPT:g}"
                            f"{', breakdown' if info < 0 else ''}{', iteration budget spent' if info > 0 else ''}"
                            f"{', non-finite values' if x is not None and not np.all(np.isfinite(x)) else ''})")
            return None
        return best

    # --- the certificate ------------------------------------------------------------------

    def diagonal_bound(self) -> float:
        """A lower bound of ``rho(L_K)`` (discrete) / ``alpha(Lambda_K)`` (continuous) from the
        diagonal blocks alone: ``max_i pi_ii rho(Acl_i)^2`` / ``max_i 2 alpha(Acl_i) + pi_ii + delta``.

        ``L_K`` dominates its diagonal part in the cone order (both are positive), so its
        spectral radius is at least the diagonal part's; likewise for the resolvent-positive
        ``Lambda_K``.  A bound ``>= 1`` (``>= 0``) proves the loop unstable without a solve.
        """
        ev = np.linalg.eigvals(self.Acl)
        d = np.diag(self.Pi)
        if self.discrete:
            return float(np.max(d * np.abs(ev).max(axis=1) ** 2))
        return float(np.max(2.0 * ev.real.max(axis=1) + d + self.margin))


    def certifies(self, Y: np.ndarray) -> bool:
        """Whether ``Y`` (stacked) proves stability: ``Y > 0`` and ``||I - T(Y)_i||_2 <= CERTIFICATE_SLACK``.

        Then ``T(Y) >= (1 - CERTIFICATE_SLACK) I > 0`` with ``Y > 0``: ``rho(L_K) < 1``
        (discrete), ``alpha(Lambda_K) < 0`` (continuous).  The residual is that of ``Y`` itself.
        """
        if not np.all(np.isfinite(Y)):
            return False
        try:
            np.linalg.cholesky(Y)
        except np.linalg.LinAlgError:
            return False
        R = np.eye(self.n) - sym(self.apply(Y))
        if not np.all(np.isfinite(R)):
            return False
        return float(np.abs(np.linalg.eigvalsh(R)).max()) <= CERTIFICATE_SLACK


class _SolveFailed(ArithmeticError):
    """A Krylov solve inside an eigenvalue search failed."""


def coupled_radius(Acl: np.ndarray, Pi: np.ndarray, *, discrete: bool, dense_unknowns: int | None = None,
                   vech: Vech | None = None) -> float | None:
    """Spectral radius of ``L_K`` (discrete) / spectral abscissa of ``Lambda_K`` with no margin (continuous).

    On the symmetric parts, of the working data ``Acl``.  Dense eigenvalues up to
    ``dense_unknowns`` (default :data:`DENSE_UNKNOWNS`) unknowns.  Beyond, when ``T(Y) = I``
    has a certified solution (the loop is stable), ARPACK (``scipy.sparse.linalg.eigs``) finds
    the Perron root ``lambda`` of the positive operator ``T^{-1}`` (each product a Krylov
    solve): ``1/(1 - rho)`` (discrete), ``-1/alpha`` (continuous), strictly dominant in modulus
    (every other eigenvalue ``mu`` of ``L_K`` has ``|1 - mu| > 1 - rho``; of ``Lambda_K``
    ``|mu| > |alpha|``), so it converges in a few dozen products even when ``Pi`` is a
    permutation (``N`` eigenvalues of ``L_K`` of modulus ``rho``).  Otherwise (not certified
    stable): dense up to :data:`FALLBACK_UNKNOWNS`, else in discrete time ARPACK on ``L_K``
    itself (largest modulus) and in continuous time ``None``.  ``None`` also when the
    eigenvalues are not finite or a search fails.
    """
    Acl = np.asarray(Acl, dtype=float)
    N, n = Acl.shape[0], Acl.shape[1]
    vh = vech if vech is not None else Vech.of(n)
    unknowns = N * vh.s

    def dense() -> float | None:
        if discrete:
            ev = np.linalg.eigvals(stein_matrix(Acl, Pi, vh, identity=False))
            return float(np.abs(ev).max()) if np.all(np.isfinite(ev)) else None
        ev = np.linalg.eigvals(lyapunov_matrix(Acl, Pi, 0.0, vh))
        return float(ev.real.max()) if np.all(np.isfinite(ev)) else None

    if dense_route(unknowns, dense_unknowns):
        return dense()
    op = CoupledOperator(Acl, Pi, discrete=discrete, margin=0.0, dense_unknowns=0, vech=vh)
    shape = (N, n, n)
    size = N * n * n
    eye = np.broadcast_to(np.eye(n), shape)
    with np.errstate(all="ignore"):
        Y = op.solve(eye, fallback=False)
        stable = Y is not None and op.certifies(Y)
    if stable:
        def inverse(v: np.ndarray) -> np.ndarray:
            X = op.solve(sym(v.reshape(shape)), fallback=False)  # the skew part maps to 0
            if X is None:
                raise _SolveFailed(op.failure)
            return X.ravel()

        lam = _arpack(spla.LinearOperator((size, size), matvec=inverse, dtype=float), 1, Y.ravel())
        if lam is not None and lam > 0:
            return 1.0 - 1.0 / lam if discrete else -1.0 / lam
    if unknowns <= FALLBACK_UNKNOWNS:
        return dense()
    if not discrete:
        return None

    def forward(v: np.ndarray) -> np.ndarray:
        P = sym(v.reshape(shape))
        return (P - op.apply(P)).ravel()  # L(sym P)

    # k = N: a cyclic Pi has N eigenvalues of modulus rho, among which one alone does not converge.
    lam = _arpack(spla.LinearOperator((size, size), matvec=forward, dtype=float), min(N, size - 2),
                  np.tile(np.eye(n), (N, 1, 1)).ravel(), modulus=True)
    return lam


def _arpack(lin: spla.LinearOperator, k: int, v0: np.ndarray, *, modulus: bool = False) -> float | None:
    """The eigenvalue of largest modulus of ``lin`` (its modulus, or its real part), or ``None``."""
    size = lin.shape[0]
    try:
        with np.errstate(all="ignore"):
            ev = spla.eigs(lin, k=k, which="LM", tol=tolerances.ARPACK, maxiter=ARPACK_MAXITER,
                           ncv=min(size, max(2 * k + 1, 20)), v0=v0, return_eigenvectors=False)
    except (spla.ArpackNoConvergence, spla.ArpackError, ValueError, _SolveFailed):
        return None
    if not np.all(np.isfinite(ev)):
        return None
    top = ev[np.argmax(np.abs(ev))]
    return float(abs(top)) if modulus else float(top.real)
