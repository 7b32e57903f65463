"""Exact sampled-data discretization of a plant and of its quadratic cost.

Seed 002, Theorem 2 (eqs. (59)-(64)): with the input held over each period,
``u(t) = u_k`` on ``[kT, (k+1)T)``, the augmented matrix

    calA = [[A, B], [0, 0]]                               (59)

gives ``expm(calA T) = [[Ad, Bd], [0, I]]`` (61), and a continuous cost
``integral z'z dt`` with ``z = E x + F u`` equals the discrete sum
``sum_k [x_k; u_k]' W_d [x_k; u_k]`` where

    W_d = integral_0^T expm(calA' t) [E F]'[E F] expm(calA t) dt   (62)

computed here with Van Loan's block exponential (no quadrature).  ``W_d`` is
factored as ``[Ed Fd]' [Ed Fd]`` by a symmetric eigendecomposition, trimmed
to its numerical rank (eq. (70)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from synth import tolerances
from synth.errors import ArgumentError, DimensionError
from synth.linear import LinearModel, SwitchedModel, as_matrix, as_model, frozen_array


@dataclass(frozen=True, eq=False)
class QuadraticCost:
    """A quadratic stage cost ``[x; u]' W [x; u]`` with ``W = [[Q, N], [N', R]] >= 0``.

    Build it from weights with :meth:`from_weights` or from an output
    ``z = E x + F u`` with :meth:`from_output` (then ``W = [E F]'[E F]``).

    Parameters
    ----------
    W : array_like, shape (n + m, n + m)
        Symmetric positive semidefinite.
    n : int
        Number of states (the split between the x and u blocks); ``m = 0`` (``W = Q``) is
        the cost of a plant without input, switched by its rule alone.
    """

    W: np.ndarray
    n: int

    def __post_init__(self) -> None:
        W = as_matrix(self.W, "W")
        if W.shape[0] != W.shape[1] or W.shape[0] < self.n:
            raise DimensionError(f"expected a square cost matrix of size at least n={self.n} (n + m: "
                                 f"m = 0 for a plant without input), found {W.shape}", argument="W")
        object.__setattr__(self, "W", frozen_array(0.5 * (W + W.T)))

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.W.shape[0] - self.n

    @property
    def Q(self) -> np.ndarray:
        return self.W[: self.n, : self.n]

    @property
    def R(self) -> np.ndarray:
        return self.W[self.n :, self.n :]

    @property
    def N(self) -> np.ndarray:
        return self.W[: self.n, self.n :]

    @classmethod
    def from_weights(cls, Q, R, N=None, *, n: int, m: int, check: bool = True) -> QuadraticCost:
        """Cost ``x'Qx + u'Ru + 2 x'N u``.

        Raises
        ------
        DimensionError
            On a size that does not match ``n`` states and ``m`` inputs.
        ArgumentError
            If ``Q`` is not symmetric positive semidefinite, ``R`` not
            positive definite, or the whole ``W`` indefinite (``check=True``).
        """
        Q = as_matrix(Q, "Q", shape=(n, n))
        R = as_matrix(R, "R", shape=(m, m))
        N = np.zeros((n, m)) if N is None else as_matrix(N, "N", shape=(n, m))
        if check:
            _require_symmetric(Q, "Q")
            _require_symmetric(R, "R")
            _require_psd(Q, "Q")
            W = np.block([[Q, N], [N.T, R]])
            peak = {name: float(np.abs(M).max()) if M.size else 0.0 for name, M in (("Q", Q), ("N", N), ("R", R))}
            require_input_weight(R, W, "R", largest=max(peak, key=peak.get))
            _require_psd(W, "[[Q, N], [N', R]]", hint="the cross term N is too large for Q and R")
        return cls(np.block([[Q, N], [N.T, R]]), n)

    @classmethod
    def from_output(cls, E, F) -> QuadraticCost:
        """Cost ``z'z`` of the output ``z = E x + F u``."""
        E = as_matrix(E, "E")
        F = as_matrix(F, "F", shape=(E.shape[0], None))
        EF = np.hstack([E, F])
        with np.errstate(over="ignore", invalid="ignore"):
            W = EF.T @ EF
        if not np.all(np.isfinite(W)):
            peak = float(np.abs(EF).max())
            which = "E" if np.abs(E).max(initial=0.0) >= np.abs(F).max(initial=0.0) else "F"
            raise ArgumentError(f"the cost z'z of this output overflows floating point (entries up to {peak:.3g}, "
                                f"squared beyond 1e308); rescale the output", argument=which)
        return cls(W, E.shape[1])

    def factor(self, *, rtol: float = tolerances.PSD_RANK) -> tuple[np.ndarray, np.ndarray]:
        """A rank-trimmed factor ``(E, F)`` with ``[E F]'[E F] = W``.

        Uses the symmetric eigendecomposition ``W = V X V'`` (seed 002 eq. (70))
        and keeps the eigenvalues above ``rtol * max eigenvalue``, so ``E`` has
        as many rows as the numerical rank of ``W`` (at least one).
        """
        lam, V = np.linalg.eigh(self.W)
        order = np.argsort(lam)[::-1]
        lam, V = lam[order], V[:, order]
        top = max(lam[0], 0.0)
        keep = lam > rtol * top if top > 0 else np.zeros_like(lam, bool)
        if not keep.any():
            keep[0] = True
        L = np.sqrt(np.clip(lam[keep], 0.0, None))[:, None] * V[:, keep].T
        return L[:, : self.n], L[:, self.n :]

    def stage(self, x: np.ndarray, u: np.ndarray) -> float:
        """``[x; u]' W [x; u]``."""
        xu = np.concatenate([np.ravel(x), np.ravel(u)])
        return float(xu @ self.W @ xu)


def scaled_eigvalsh(M: np.ndarray) -> tuple[np.ndarray, float]:
    """Eigenvalues of the symmetric part of ``M`` divided by ``s = max |M_ij|``, and ``s``.

    The scaling keeps the decomposition finite for entries near the floating-point range
    (``1e308``); the signs of the eigenvalues, and their ratios, are those of ``M``.
    """
    M = np.asarray(M, float)
    s = float(np.abs(M).max()) if M.size else 0.0
    if s == 0.0 or not np.isfinite(s):
        return np.zeros(M.shape[0]), s
    S = M / s
    return np.linalg.eigvalsh(0.5 * (S + S.T)), s


def require_input_weight(R: np.ndarray, W: np.ndarray, name: str, *, largest: str = "the cost") -> None:
    """``R`` positive definite relative to the whole cost ``W`` (not to an absolute floor).

    Raises
    ------
    ArgumentError
        If the smallest eigenvalue of ``R`` is below :data:`synth.tolerances.DEFINITENESS` times
        the largest weight: the LQR gain would grow like its inverse (cheap control).
    """
    ev, s = scaled_eigvalsh(R)
    scale = float(np.abs(np.asarray(W, float)).max())
    low = ev.min() * s
    if not low > tolerances.DEFINITENESS * scale:
        what = "must be positive definite" if low <= 0 else (
            f"is numerically singular next to the largest weight ({largest}, {scale:.4g}): ratio "
            f"{low / scale:.2g}, below {tolerances.DEFINITENESS:g}; the gains would grow like its inverse "
            "(cheap control): rescale the weights")
        raise ArgumentError(f"{what}, found smallest eigenvalue {low:.4g}", argument=name)


def _require_symmetric(M: np.ndarray, name: str) -> None:
    scale = max(1.0, np.abs(M).max())
    asym = np.abs(M - M.T).max()
    if asym > tolerances.SYMMETRY * scale:
        raise ArgumentError(f"must be symmetric, found max |{name} - {name}'| = {asym:.3g}", argument=name)


def _require_psd(M: np.ndarray, name: str, hint: str = "") -> None:
    ev, s = scaled_eigvalsh(M)
    if ev.size and ev.min() < -tolerances.PSD_RANK * abs(ev).max() - tolerances.DEFINITENESS / max(s, 1e-300):
        extra = f" ({hint})" if hint else ""
        raise ArgumentError(
            f"must be positive semidefinite, found eigenvalue {ev.min() * s:.4g}{extra}", argument=name
        )


def discretize(model: LinearModel | SwitchedModel, period: float) -> LinearModel | SwitchedModel:
    """Zero-order-hold discretization, seed 002 eq. (61).

    Parameters
    ----------
    model : LinearModel or SwitchedModel
        Continuous-time model.  A switched model is discretized mode by mode, each with its own
        ``(A_i, B_i)`` (a plant without input, ``m = 0``: ``Ad_i = expm(A_i T)``).
    period : float
        Sampling period ``T > 0`` in seconds.

    A :class:`control.StateSpace` is accepted for ``model`` (:func:`synth.linear.as_model`).
    """
    model = as_model(model, switched=True)
    if model.is_discrete:
        raise ArgumentError("expected a continuous-time model, found a discrete-time one (period "
                            f"{model.period:g} s); discretize its continuous model", argument="model")
    T = _check_period(period)
    if isinstance(model, SwitchedModel):
        pairs = [_zoh(model, A, B, T) for A, B in zip(model.A, model.B)]
        return SwitchedModel(tuple(Ad for Ad, _ in pairs), tuple(Bd for _, Bd in pairs) if model.m else None, T,
                             model.state_names, model.input_names)
    Ad, Bd = _zoh(model, model.A, model.B, T)
    return LinearModel(Ad, Bd, T, model.state_names, model.input_names)


def _zoh(model, A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Ad, Bd)`` of one ``(A, B)`` held over ``T`` (eq. (61))."""
    n, m = A.shape[0], B.shape[1]
    calA = np.zeros((n + m, n + m))
    calA[:n, :n] = A
    calA[:n, n:] = B
    with np.errstate(all="ignore"):
        Phi = expm(calA * T)
    if not np.all(np.isfinite(Phi)):
        raise ArgumentError(_overflow(model, T, A), argument="period")
    return Phi[:n, :n], Phi[:n, n:]


def _overflow(model, T: float, A: np.ndarray | None = None) -> str:
    """Why ``exp(A T)`` leaves the floating-point range: the plant's fastest growth over one period."""
    A = model.A if A is None else A
    with np.errstate(all="ignore"):
        ev = np.linalg.eigvals(A) if np.all(np.isfinite(A)) else np.array([np.inf])
    rate = float(np.max(np.abs(ev))) if np.all(np.isfinite(ev)) else float("inf")
    return (f"exp(A T) overflows at T = {T:g} s: the plant's fastest mode (|lambda| = {rate:.3g} 1/s) changes by "
            f"a factor up to e^{rate * T:.3g} over one period, beyond floating point (e^709); use a shorter "
            "period, or check the plant's A")


def discretize_cost(model: LinearModel | SwitchedModel, cost: QuadraticCost, period: float, *,
                    mode: int | None = None) -> QuadraticCost:
    """Exact sampled cost ``W_d`` of seed 002 eq. (62), by Van Loan's method.

    With ``M = [[-calA', W], [0, calA]] T``, ``expm(M) = [[., G], [0, Phi]]``
    and ``W_d = Phi' G`` (C. F. Van Loan, "Computing integrals involving the
    matrix exponential", IEEE TAC 23(3), 1978).

    Parameters
    ----------
    model : LinearModel or SwitchedModel
        Continuous-time; for a switched model ``mode`` says whose ``(A_i, B_i)`` carries the
        state between the samples.
    cost : QuadraticCost
    period : float
    mode : int, optional
        Required for (and only for) a switched model, ``0 <= mode < N``.
    """
    model = as_model(model, switched=True)
    if model.is_discrete:
        raise ArgumentError("expected a continuous-time model: the cost of a discrete-time model cannot be "
                            "sampled again", argument="model")
    if isinstance(model, SwitchedModel):
        if mode is None or isinstance(mode, bool) or not isinstance(mode, (int, np.integer)) \
                or not 0 <= mode < model.modes:
            raise ArgumentError(f"expected the mode (0..{model.modes - 1}) whose plant the cost is sampled on, "
                                f"found {mode!r}", argument="mode")
        A, B = model.A[mode], model.B[mode]
    else:
        if mode is not None:
            raise ArgumentError("a single plant has no modes: give mode only with a SwitchedModel",
                                argument="mode")
        A, B = model.A, model.B
    if cost.n != model.n or cost.m != model.m:
        raise DimensionError(
            f"expected a cost for n={model.n}, m={model.m} but found n={cost.n}, m={cost.m}", argument="cost"
        )
    T = _check_period(period)
    n, m = model.n, model.m
    k = n + m
    calA = np.zeros((k, k))
    calA[:n, :n] = A
    calA[:n, n:] = B
    M = np.zeros((2 * k, 2 * k))
    M[:k, :k] = -calA.T
    M[:k, k:] = cost.W
    M[k:, k:] = calA
    with np.errstate(all="ignore"):
        E = expm(M * T)
        Phi = E[k:, k:]
        Wd = Phi.T @ E[:k, k:]
    if not np.all(np.isfinite(Wd)):
        if not np.all(np.isfinite(Phi)):
            raise ArgumentError(_overflow(model, T, A), argument="period")
        raise ArgumentError(f"the sampled cost overflows at T = {T:g} s: the weights (largest "
                            f"{np.abs(cost.W).max():.3g}) times the plant's growth over one period leave the "
                            "floating-point range; use a shorter period or smaller weights", argument="period")
    return QuadraticCost(0.5 * (Wd + Wd.T), n)


def _check_period(period: float) -> float:
    try:
        T = float(period)
    except (TypeError, ValueError):
        raise ArgumentError(f"expected a number of seconds, found {period!r}", argument="period") from None
    if not np.isfinite(T) or T <= 0:
        raise ArgumentError(f"expected a sampling period > 0 seconds, found {period}", argument="period")
    return T


@dataclass(frozen=True, eq=False)
class SampledProblem:
    """A continuous plant, its exact discretization, and the sampled costs."""

    continuous: LinearModel
    discrete: LinearModel
    costs: tuple[QuadraticCost, ...]
    continuous_costs: tuple[QuadraticCost, ...]


def sample(model: LinearModel, period: float,
           costs: list[QuadraticCost] | tuple[QuadraticCost, ...] = ()) -> SampledProblem:
    """Discretize ``model`` and every cost in ``costs`` for the period ``period``."""
    d = discretize(model, period)
    return SampledProblem(model, d, tuple(discretize_cost(model, c, period) for c in costs), tuple(costs))
