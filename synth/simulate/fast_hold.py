"""A continuous-time state feedback on a linear plant through a fast hold, propagated exactly, for a
batch of initial states at once.

This is how a continuous switching rule ``argmin_i x' P_i x`` is simulated: the rule chatters
(sliding modes), which an adaptive ODE solver resolves only with very small steps.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from synth.errors import ArgumentError
from synth.linear import LinearModel, SwitchedModel
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.simulate.controller import LinearFeedback, controller_system
from synth.simulate.events import DIVERGENCE_BOUND
from synth.simulate.trajectory import CONVERGED, DIVERGED, RUNNING, Trajectory

#: Largest run :func:`simulate_fast_hold` stores (steps x batch x states, about 400 MB).
FAST_HOLD_MAX_VALUES = 50_000_000


class FastHold:
    """The closed loop over one hold interval, mode by mode: ``x+ = Phi_i x`` and the interval's cost
    ``x' M_i x`` (zero-order-hold matrices and the exact interval cost of :mod:`synth.sampling`).

    Parameters
    ----------
    model : LinearModel or SwitchedModel
        Continuous-time; mode ``i`` of the rule drives a switched plant with ``(A_i, B_i)``.
    law : LinearFeedback
        The gains and the rule (a rule with memory is replaced by the argmin rule behind it).
    hold : float
    cost : QuadraticCost or sequence of QuadraticCost, optional
        One per mode, or one.
    """

    def __init__(self, model: LinearModel | SwitchedModel, law: LinearFeedback, hold: float,
                 cost: QuadraticCost | Sequence[QuadraticCost] | None):
        d = discretize(model, hold)
        self.K = np.stack([np.asarray(K) for K in law.gains])          # (N, m, n)
        N = self.K.shape[0]
        switched = isinstance(model, SwitchedModel)
        if switched:
            if model.modes != N:
                raise ArgumentError(f"expected a controller with one gain per mode ({model.modes}), found {N}",
                                    argument="controller")
            self.Phi = np.stack(d.A) - np.einsum("kij,kjl->kil", np.stack(d.B), self.K)  # mode k's own plant
        else:
            self.Phi = np.asarray(d.A)[None] - np.einsum("ij,kjl->kil", np.asarray(d.B), self.K)
        self.P = law.rule.argmin_matrices()
        self.M = None if cost is None else self._costs(model, cost, hold, switched)

    def _costs(self, model, cost, hold: float, switched: bool) -> np.ndarray:
        """``M_i = [I; -K_i]' W_i [I; -K_i]``, ``W_i`` the exact cost of an interval in mode ``i``."""
        costs = [cost] if isinstance(cost, QuadraticCost) else list(cost)
        n = self.K.shape[2]
        Ms = []
        for i in range(self.K.shape[0]):
            W = np.asarray(discretize_cost(model, costs[i if len(costs) > 1 else 0], hold,
                                           mode=i if switched else None).W)
            L = np.vstack([np.eye(n), -self.K[i]])
            Ms.append(L.T @ W @ L)
        return np.stack(Ms)

    def run(self, X0: np.ndarray, steps: int):
        """``(X, modes, costs, last, alive)`` of the batch: states (steps+1, b, n), modes (steps+1, b),
        costs (b,), the last step of each run, and which runs stayed within the divergence bound."""
        b, n = X0.shape
        X = np.zeros((steps + 1, b, n))
        modes = np.zeros((steps + 1, b), int)
        totals = np.zeros(b)
        x = X0.copy()
        # a run stops where its state leaves this bound (as simulate's "diverged"); the others go on
        bound2 = (DIVERGENCE_BOUND * np.maximum(1.0, np.linalg.norm(X0, axis=1)))**2
        last = np.full(b, steps)
        alive = np.ones(b, bool)
        zero = np.zeros(b, int)
        everyone = True  # no run has stopped yet (the common case: plain updates, no masking)
        # One Python iteration per hold interval: the loop body is kept to a few numpy calls (the
        # error state is set once, the bound is tested on |x|^2, which is False for NaN and inf).
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(steps + 1):
                md = np.argmin(np.einsum("bi,kij,bj->bk", x, self.P, x), axis=1) if self.P is not None else zero
                X[k], modes[k] = x, md
                if k == steps:
                    break
                if self.M is not None:
                    inc = np.einsum("bi,bij,bj->b", x, self.M[md], x)
                    totals += inc if everyone else np.where(alive, inc, 0.0)
                nxt = np.einsum("bij,bj->bi", self.Phi[md], x)
                blown = ~(np.einsum("bi,bi->b", nxt, nxt) <= bound2)
                if everyone and not blown.any():
                    x = nxt
                    continue
                blown &= alive
                last[blown] = k
                alive &= ~blown
                everyone = False
                x = np.where(alive[:, None], nxt, x)
                if not alive.any():
                    break
        return X, modes, totals, last, alive


def simulate_fast_hold(model: LinearModel | SwitchedModel, controller, x0: np.ndarray, *, t_final: float,
                       hold: float, cost: QuadraticCost | Sequence[QuadraticCost] | None = None,
                       converge_tol: float = 1e-3) -> Trajectory | list[Trajectory]:
    """A continuous-time state feedback on a linear plant, applied through a fast hold.

    The plant is propagated exactly over each hold interval (:class:`FastHold`), so the only
    approximation is the hold itself, of order ``hold``.

    Parameters
    ----------
    model : LinearModel or SwitchedModel
        Continuous-time; a switched plant follows the controller's mode (mode ``i`` of the
        rule drives the plant with ``(A_i, B_i)`` over the interval).
    controller : StateFeedback or SwitchedStateFeedback
    x0 : ndarray, shape (n,) or (b, n)
        One initial state, or a batch of ``b`` simulated together (then a
        list of trajectories is returned).
    """
    law = controller_system(controller)
    if not isinstance(law, LinearFeedback):
        raise ArgumentError(f"expected a state feedback (switched or not), found {type(controller).__name__}",
                            argument="controller")
    X0 = np.atleast_2d(np.asarray(x0, float))
    b, n = X0.shape
    loop = FastHold(model, law, hold, cost)
    steps = max(int(round(t_final / hold)), 1)
    if steps * b * n > FAST_HOLD_MAX_VALUES:
        raise ArgumentError(f"expected a hold that keeps the run below {FAST_HOLD_MAX_VALUES:.0e} values, found "
                            f"{steps} steps of {hold:.3g} s for t_final = {t_final:g} s", argument="hold")
    X, modes, totals, last, alive = loop.run(X0, steps)
    U = -np.einsum("tbij,tbj->tbi", loop.K[modes], X)
    t = hold * np.arange(steps + 1)
    out = []
    for j in range(b):
        e = last[j] + 1
        dev = np.linalg.norm(X[:e, j], axis=1)
        if not alive[j]:
            status = DIVERGED
        elif dev.max() == 0 or dev[-1] <= converge_tol * dev.max():
            status = CONVERGED
        else:
            status = RUNNING
        out.append(Trajectory(t=t[:e], x=X[:e, j], u=U[:e, j], mode=modes[:e, j], cost=float(totals[j]),
                              sampled_cost=None, switches=int(np.count_nonzero(np.diff(modes[:e, j]))),
                              status=status, t_end=float(t[e - 1]), x_eq=np.zeros(n)))
    return out if np.ndim(x0) == 2 else out[0]
