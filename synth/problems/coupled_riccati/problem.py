"""The data of the coupled Riccati equations, validated once for many Metzler matrices.

:func:`coupled_riccati_problem` builds a :class:`CoupledRiccatiProblem`: the working data
stacked over modes (scaled by ``1/sqrt(1 - margin)`` in discrete time, in optional coordinates
common to the modes) with the cold-start gains of a common plant
(:mod:`synth.problems.coupled_riccati.iteration`); :meth:`CoupledRiccatiProblem.solve` solves at
one ``Pi``, and :func:`coupled_riccati` validates and solves in one call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from synth import tolerances
from synth.errors import ArgumentError
from synth.linear import frozen_array, sym
from synth.problems.coupled_riccati import iteration
from synth.problems.coupled_riccati import operators as ops
from synth.problems.coupled_riccati.arguments import check_metzler, count_modes, mode_counts, per_mode
from synth.problems.coupled_riccati.certificates import eigen_certificate, uncontrollable
from synth.problems.coupled_riccati.outcome import FEASIBLE, CoupledRiccati
from synth.problems.stein import Vech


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
    # loop at every Pi of the class (synth.problems.coupled_riccati.iteration, "Cold start"); empty otherwise.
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
        return iteration.solve(self, Pi, x0=x0, start=start, starts=starts, tol=tol, max_iter=max_iter,
                               max_newton=max_newton)

    def necessary_condition(self, Pi: np.ndarray) -> str | None:
        """The reason ``Pi`` is infeasible by a test that needs no iteration, or ``None``.

        Certificate 1 of :mod:`synth.problems.coupled_riccati.certificates` (an
        uncontrollable eigenvalue with ``pi_ii |lambda|^2 >= 1 - margin``, or its group
        form) and, when no mode has an input, the spectral radius (abscissa) of the fixed
        coupled operator.
        ``None`` says nothing (the point may still be infeasible).  Cheap: a search
        screens candidates with it before solving.
        """
        P = check_metzler(Pi, self.modes, discrete=self.discrete)
        with np.errstate(all="ignore"):
            why = eigen_certificate(self, P)
            if why is None and max(self.inputs) == 0:
                radius = ops.radius(self, P, np.zeros((self.modes, self._B.shape[2], self.n)))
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
    N = count_modes(modes, A=A, B=B, E=E, F=F)
    As = per_mode(A, N, "A")
    n = As[0].shape[0]
    for i, Ai in enumerate(As):
        if Ai.shape != (n, n):
            raise ArgumentError(f"expected a square {n} x {n} matrix for mode {i + 1} but found shape "
                                f"{Ai.shape}", argument="A")
    Bs = per_mode(B, N, "B", rows=n, allow_none=True)
    for i, Bi in enumerate(Bs):
        if Bi.shape[0] != n:
            raise ArgumentError(f"expected {n} rows for mode {i + 1} but found shape {Bi.shape}",
                                argument="B")
    Es = per_mode(E, N, "E")
    for i, Ei in enumerate(Es):
        if Ei.shape[1] != n:
            raise ArgumentError(f"expected {n} columns for mode {i + 1} but found shape {Ei.shape}",
                                argument="E")
    Fs = []
    Fraw = per_mode(F, N, "F", rows=None, allow_none=True) if F is not None else [None] * N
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
        unc.append(uncontrollable(Aw[i], Bw[i, :, :inputs[i]]))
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
        A=tuple(frozen_array(a) for a in As), B=tuple(frozen_array(b) for b in Bs),
        E=tuple(frozen_array(e) for e in Es), F=tuple(frozen_array(f) for f in Fs), discrete=bool(discrete),
        margin=delta, n=n, modes=N, inputs=inputs,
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
    (:data:`~synth.problems.coupled_riccati.iteration.REGULARIZATION` relative) so that each
    Riccati equation has a stabilizing solution whenever the plant is stabilizable; a start
    needs only to stabilize.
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
        eps = iteration.REGULARIZATION * scale
        try:
            with np.errstate(all="ignore"):
                if discrete:
                    X = scipy.linalg.solve_discrete_are(shift, B0, Qk + eps * np.eye(n), Rk + eps * np.eye(m),
                                                        s=Sk)
                    G = B0.T @ X @ B0 + Rk + eps * np.eye(m)
                    K = np.linalg.solve(G, B0.T @ X @ shift + Sk.T)
                else:
                    X = ops.care(shift, B0, Qk + eps * np.eye(n), Rk + eps * np.eye(m), Sk)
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
    fixed Metzler matrix as coupled Riccati equations (:mod:`synth.problems.coupled_riccati`):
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
    given = mode_counts(A=A, B=B, E=E, F=F)
    N = None if given or np.ndim(Pi) != 2 else int(np.shape(Pi)[0])
    prob = coupled_riccati_problem(A, B, E, F, modes=N, discrete=discrete, margin=margin)
    return prob.solve(Pi, x0=x0, start=start, tol=tol, max_iter=max_iter, max_newton=max_newton)
