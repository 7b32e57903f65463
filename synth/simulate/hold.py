"""The zero-order hold of a sampled loop, and the propagation of one held period without ``solve_ivp``.

Sample and hold without a disturbance is not integrated by ``solve_ivp`` period by period (a
millisecond of overhead each, minutes for a horizon of 1e5 short periods) where a cheaper path is
as accurate: a linear plant is stepped by its exact discretization (:class:`ExactHold`), a
nonlinear one by RK4 steps whose step-doubling estimate meets the ODE tolerances
(:class:`CheckedRK4`).  Each gives the recorded points of the period and its cost, or ``None``
where it cannot (then the interconnection integrates the period with ``solve_ivp``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from synth.errors import ArgumentError
from synth.linear import LinearModel
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.simulate.cost import StageCost

#: Most periods a sample-and-hold run of a nonlinear plant waits before trying fixed RK4 steps
#: again after their error estimate failed (the wait doubles on each failure, from one period).
RK4_MAX_SKIP = 8

#: ``(X, cost)``: the recorded points ``x(t_k + j T / points)``, j = 0..points, and the period's cost.
Step = tuple[np.ndarray, float]


@dataclass(frozen=True)
class ZeroOrderHold:
    """The sampler and the hold: the input is computed at ``t_k = k T`` and held until ``t_{k+1}``.

    Parameters
    ----------
    period : float
        ``T`` [s].
    points : int
        Recorded points per period (``x(t_k + j T / points)``, j = 0..points-1, and the next sample).
    """

    period: float
    points: int = 4

    def steps(self, t_final: float) -> int:
        """Samples in ``[0, t_final)`` (at least one)."""
        return max(int(round(t_final / self.period)), 1)

    @cached_property
    def offsets(self) -> np.ndarray:
        """``j T / points``, j = 0..points."""
        return np.linspace(0.0, self.period, self.points + 1)

    def times(self, tk: float) -> np.ndarray:
        """The recorded times of the period from ``tk``, both ends included."""
        return np.linspace(tk, tk + self.period, self.points + 1)


class ExactHold:
    """Exact propagation of a continuous linear plant over one held period.

    With ``dx = x - x_eq`` and ``du = u - u_eq`` the plant is ``dx' = A dx + B du + c``,
    ``c = A x_eq + B u_eq`` (zero at an equilibrium); the constant is held like an extra input,
    so ``expm`` of the augmented matrix of :func:`synth.sampling.discretize` with period
    ``h = T / points`` gives the recorded points, and the exact sampled cost
    (:func:`synth.sampling.discretize_cost`) of period ``T`` the integral of ``z'z`` over the
    period.  The matrices are computed once per plant mode (and cost), on first use.

    Parameters
    ----------
    A, B : list of ndarray
        The plant's matrices, one per mode (one of each for a single plant).
    hold : ZeroOrderHold
    cost : StageCost or None
        The running cost (on its unit scale).
    x_eq, u_eq : ndarray
    switched : bool
        Whether the plant's mode is the controller's (else mode 0 always).
    """

    def __init__(self, A: list[np.ndarray], B: list[np.ndarray], hold: ZeroOrderHold, cost: StageCost | None,
                 x_eq: np.ndarray, u_eq: np.ndarray, *, switched: bool):
        self.A, self.B, self.switched = A, B, switched
        self.period, self.points = float(hold.period), int(hold.points)
        self.cost, self.x_eq, self.u_eq = cost, x_eq, u_eq
        self.n = x_eq.size
        self.maps: dict[int, np.ndarray | None] = {}
        self.costs: dict[tuple[int, int], np.ndarray | None] = {}

    def _model(self, i: int) -> LinearModel:
        A, B = self.A[i], self.B[i]
        c = A @ self.x_eq + (B @ self.u_eq if B.shape[1] else 0.0)
        return LinearModel(A, np.hstack([B, c[:, None]]))

    def _map(self, i: int) -> np.ndarray | None:
        """``S`` with ``S[j] @ [dx; du; 1] = dx(j h)``, j = 0..points, or None if ``expm`` overflows."""
        if i not in self.maps:
            try:
                d = discretize(self._model(i), self.period / self.points)
            except ArgumentError:
                self.maps[i] = None
                return None
            n, k = self.n, d.B.shape[1]
            Phi = np.eye(n + k)
            Phi[:n, :n], Phi[:n, n:] = d.A, d.B
            S = np.empty((self.points + 1, n, n + k))
            P = np.eye(n + k)
            for j in range(self.points + 1):
                S[j] = P[:n]
                P = Phi @ P
            self.maps[i] = S.reshape((self.points + 1) * n, n + k)
        return self.maps[i]

    def _cost(self, i: int, w: int) -> np.ndarray | None:
        """The exact sampled cost of the period on ``[dx; du; 1]``."""
        if (i, w) not in self.costs:
            M = np.asarray(self.cost.weights[w])
            pad = np.zeros((M.shape[0] + 1, M.shape[0] + 1))
            pad[:-1, :-1] = M
            try:
                Wd = discretize_cost(self._model(i), QuadraticCost(pad, self.n), self.period).W
            except ArgumentError:
                Wd = None
            self.costs[(i, w)] = None if Wd is None else np.asarray(Wd)
        return self.costs[(i, w)]

    def step(self, x: np.ndarray, u: np.ndarray, mode: int) -> Step | None:
        """The period from ``x`` under the held ``u`` and ``mode``; None if ``expm`` overflows."""
        i = mode if self.switched else 0
        w = None if self.cost is None else self.cost.index(mode)
        S = self._map(i)
        Wd = None if w is None else self._cost(i, w)
        if S is None or (w is not None and Wd is None):
            return None
        v = np.concatenate([x - self.x_eq, u - self.u_eq, [1.0]])
        X = (S @ v).reshape(self.points + 1, self.n) + self.x_eq
        return X, (0.0 if w is None else float(v @ Wd @ v))


class RK4Hold:
    """One held period of a nonlinear plant ``x' = F(x)`` by classical RK4, or ``None``.

    Two steps of ``T/2`` give the end point; one step of ``T`` from the same start is compared
    with them (step doubling), and the period is accepted only if the estimated error of the two
    half steps, ``|y_half - y_full| / 15``, is within ``atol + rtol |x|`` in every state and in
    the cost.  The recorded points between the samples come from the
    quintic Hermite interpolant of the three nodes (states and slopes at ``0, T/2, T``), accepted
    only if it agrees to the same tolerance with the quartic one that leaves out the slope at
    ``T/2`` (an estimate of the error of the quartic).  The running
    cost ``[dx; du]' W [dx; du]`` is integrated with the stages of the same steps.  Twelve
    evaluations of ``F`` per period; ``solve_ivp`` (DOP853 with dense output) takes about as many
    and a millisecond of overhead.

    Parameters
    ----------
    period : float
    points : int
        Recorded points per period (``x(t_k + j T / points)``, j = 0..points).
    rtol, atol : float
        The tolerances of the adaptive path.
    """

    def __init__(self, period: float, points: int, rtol: float, atol: float):
        self.T, self.points, self.rtol, self.atol = float(period), int(points), rtol, atol
        s = np.arange(1, self.points) / self.points         # interior points, in units of T
        nodes = np.array([0.0, 0.5, 1.0])
        # value of an interpolant = Wy @ [y0, y1, y2] + Wf @ [f0, f1, f2] (slopes times T)
        self.Wy5, self.Wf5 = self._hermite(nodes, nodes, s)
        self.Wy4, self.Wf4 = self._hermite(nodes, nodes[[0, 2]], s)
        self.Wf4 = np.insert(self.Wf4, 1, 0.0, axis=1)
        self.W5 = np.hstack([self.Wy5, self.T * self.Wf5])   # on the rows [y0, y1, y2, f0, f1, f2]
        self.W4 = np.hstack([self.Wy4, self.T * self.Wf4])
        # per-step cost weights of the stages: rows (half step 1, half step 2, whole step)
        self.WEIGHTS = np.kron(np.eye(3), np.array([[1.0], [2.0], [2.0], [1.0]]) / 6.0)

    @staticmethod
    def _hermite(values: np.ndarray, slopes: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weights of the values at ``values`` and the slopes at ``slopes`` in the polynomial
        interpolant of them all, evaluated at ``s``."""
        k = values.size + slopes.size
        p = np.arange(k)
        V = np.vstack([values[:, None] ** p, p * slopes[:, None] ** np.maximum(p - 1, 0)])
        Wt = np.linalg.solve(V.T, (s[:, None] ** p).T).T    # (s ** p) @ inv(V)
        return Wt[:, : values.size], Wt[:, values.size:]

    def step(self, F, x: np.ndarray, du: np.ndarray, x_eq: np.ndarray, W: np.ndarray | None) -> Step | None:
        """``(X, cost)``: the points ``x(t_k + j T / points)``, j = 0..points, and the cost; or None."""
        T, H = self.T, 0.5 * self.T
        n = x.size
        # rows: the stages of the two half steps and of the whole one (for the cost), then the
        # nodes x, y1, y2 and their slopes (for the interpolants)
        S = np.empty((12, n))
        N = np.empty((6, n))
        with np.errstate(all="ignore"):
            f0 = F(x)
            y1 = self._rk4(F, x, H, f0, S[0:4])
            f1 = F(y1)
            y2 = self._rk4(F, y1, H, f1, S[4:8])
            f2 = F(y2)
            yc = self._rk4(F, x, T, f0, S[8:12])
            N[0], N[1], N[2], N[3], N[4], N[5] = x, y1, y2, f0, f1, f2
            X5 = self.W5 @ N
            if W is None:
                cost = cost_c = 0.0
            else:
                Z = np.empty((12, n + du.size))
                Z[:, :n] = S - x_eq
                Z[:, n:] = du
                g = np.einsum("ki,ij,kj->k", Z, W, Z) @ self.WEIGHTS  # (half, half, whole)
                cost, cost_c = float(H * (g[0] + g[1])), float(T * g[2])
            # step doubling: the error of the two half steps is about (y2 - yc) / (2^4 - 1)
            tol = 15.0 * (self.atol + self.rtol * np.maximum(np.abs(x), np.abs(y2)))
            if not (np.all(np.abs(y2 - yc) <= tol) and abs(cost - cost_c) <= 15.0 * (self.atol + self.rtol * abs(cost))
                    and np.all(np.abs(X5 - self.W4 @ N) <= self.atol + self.rtol * np.abs(X5))
                    and np.isfinite(cost) and np.all(np.isfinite(y2))):
                return None  # (NaN fails the comparisons; infinity the last two tests)
        X = np.empty((self.points + 1, n))
        X[0], X[1:-1], X[-1] = x, X5, y2
        return X, cost

    @staticmethod
    def _rk4(F, x0, H, k1, stages):
        """One RK4 step of ``H`` from ``x0`` (slope ``k1`` there); the stage states go to ``stages``."""
        stages[0] = x0
        stages[1] = s = x0 + (0.5 * H) * k1
        k2 = F(s)
        stages[2] = s = x0 + (0.5 * H) * k2
        k3 = F(s)
        stages[3] = s = x0 + H * k3
        k4 = F(s)
        return x0 + (H / 6.0) * (k1 + k4 + 2.0 * (k2 + k3))


class CheckedRK4:
    """A held period of a nonlinear plant by :class:`RK4Hold`, backing off where its estimate fails.

    After a failure the next periods go to ``solve_ivp`` (the period is too long for fixed steps
    there): one, then twice as many after each further failure, up to :data:`RK4_MAX_SKIP`.

    Parameters
    ----------
    derivative : callable
        ``derivative(x, u, mode) -> x'`` of the plant.
    hold : ZeroOrderHold
    cost : StageCost or None
        The running cost (on its unit scale).
    x_eq, u_eq : ndarray
    rtol, atol : float
        The tolerances of the adaptive path.
    """

    def __init__(self, derivative: Callable[[np.ndarray, np.ndarray, int], np.ndarray], hold: ZeroOrderHold,
                 cost: StageCost | None, x_eq: np.ndarray, u_eq: np.ndarray, *, rtol: float, atol: float):
        self.derivative, self.cost, self.x_eq, self.u_eq = derivative, cost, x_eq, u_eq
        self.rk4 = RK4Hold(hold.period, hold.points, rtol, atol)
        self.wait, self.skip = 0, 0

    def step(self, x: np.ndarray, u: np.ndarray, mode: int) -> Step | None:
        """The period from ``x`` under the held ``u`` and ``mode``; None while backing off or on failure."""
        if self.wait > 0:
            self.wait -= 1
            return None
        W = None if self.cost is None else self.cost.weight(mode)
        step = self.rk4.step(lambda xx: np.asarray(self.derivative(xx, u, mode), float), x, u - self.u_eq,
                             self.x_eq, W)
        if step is None:
            self.skip = min(2 * self.skip + 1, RK4_MAX_SKIP)
            self.wait = self.skip
        else:
            self.skip = 0
        return step


__all__ = ["RK4_MAX_SKIP", "CheckedRK4", "ExactHold", "RK4Hold", "ZeroOrderHold"]
