"""Closed-loop simulation of a plant, continuous (linear or nonlinear) or discrete, as system objects
wired into an interconnection, in the manner of python-control's ``interconnect``.

The blocks, each in its module:

* the plant (:mod:`~synth.simulate.plant`): a linear or switched model, or a nonlinear vector
  field ``f(x, u)``; a plant given in discrete time;
* the sampler and zero-order hold (:mod:`~synth.simulate.hold`), with the exact propagation of a
  held period of a linear plant and the checked RK4 steps of a nonlinear one;
* the controller (:mod:`~synth.simulate.controller`): static feedback, linear feedback with its
  switching rule (argmin, or the rule with memory), a sampled controller with memory (a PID; a
  network's coordinator with the channel's held inputs), a continuous dynamic controller; chosen
  by the controller object's type;
* the saturation, measurement noise and input disturbance (:mod:`~synth.simulate.signals`);
* the cost (:mod:`~synth.simulate.cost`): ``z'z`` integrated along the plant and the exact sum
  over the samples;
* the events that end a run and its final status (:mod:`~synth.simulate.events`).

:mod:`~synth.simulate.interconnect` wires them and runs the loop: ``solve_ivp`` between samples
(or through them, for a continuous controller), the cheaper propagation of a held period where it
is as accurate.  :func:`simulate` and :func:`simulate_discrete` build the interconnection from plain arguments.
The simulator knows nothing of how the controller was designed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from synth.errors import ArgumentError
from synth.linear import LinearModel, SwitchedModel
from synth.sampling import QuadraticCost
from synth.simulate.discrete import simulate_discrete
from synth.simulate.events import DIVERGENCE_BOUND
from synth.simulate.hold import RK4_MAX_SKIP
from synth.simulate.horizon import HORIZON_MAX_STEPS, default_horizon
from synth.simulate.interconnect import DISTURBANCE_MAX_STEP, simulate
from synth.simulate.trajectory import (
    CONVERGED,
    DIVERGED,
    FELL,
    RUNNING,
    SETTLED,
    SWITCH_FLOOR,
    TIMEOUT,
    Trajectory,
)

#: Largest run :func:`simulate_fast_hold` stores (steps x batch x states, about 400 MB).
FAST_HOLD_MAX_VALUES = 50_000_000


def simulate_fast_hold(
    model: LinearModel | SwitchedModel,
    controller,
    x0: np.ndarray,
    *,
    t_final: float,
    hold: float,
    cost: QuadraticCost | Sequence[QuadraticCost] | None = None,
    converge_tol: float = 1e-3,
) -> Trajectory | list[Trajectory]:
    """A continuous-time state feedback on a linear plant, applied through a fast hold.

    The plant is propagated exactly over each hold interval (zero-order-hold
    matrices and the exact interval cost of :mod:`synth.sampling`), so the only
    approximation is the hold itself, of order ``hold``.  This is how a
    continuous switching rule ``argmin_i x' P_i x`` is simulated: the rule
    chatters (sliding modes), which an adaptive ODE solver resolves only with
    very small steps.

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
    from synth.sampling import discretize, discretize_cost

    X0 = np.atleast_2d(np.asarray(x0, float))
    b, n = X0.shape
    d = discretize(model, hold)
    Ks = np.stack([np.asarray(K) for K in controller.gains])          # (N, m, n)
    N = Ks.shape[0]
    switched = isinstance(model, SwitchedModel)
    if switched:
        if model.modes != N:
            raise ArgumentError(f"expected a controller with one gain per mode ({model.modes}), found {N}",
                                argument="controller")
        Phi = np.stack(d.A) - np.einsum("kij,kjl->kil", np.stack(d.B), Ks)  # (N, n, n), mode k's own plant
    else:
        Phi = np.asarray(d.A)[None] - np.einsum("ij,kjl->kil", np.asarray(d.B), Ks)  # (N, n, n)
    Ps = (np.stack([np.asarray(P) for P in controller.lyapunov])
          if getattr(controller, "lyapunov", None) is not None else None)
    Ms = None
    if cost is not None:
        costs = [cost] if isinstance(cost, QuadraticCost) else list(cost)
        Ms = []
        for i in range(N):
            W = np.asarray(discretize_cost(model, costs[i if len(costs) > 1 else 0], hold,
                                           mode=i if switched else None).W)
            L = np.vstack([np.eye(n), -Ks[i]])
            Ms.append(L.T @ W @ L)
        Ms = np.stack(Ms)
    steps = max(int(round(t_final / hold)), 1)
    if steps * b * n > FAST_HOLD_MAX_VALUES:
        raise ArgumentError(f"expected a hold that keeps the run below {FAST_HOLD_MAX_VALUES:.0e} values, found "
                            f"{steps} steps of {hold:.3g} s for t_final = {t_final:g} s", argument="hold")
    X = np.zeros((steps + 1, b, n))
    modes = np.zeros((steps + 1, b), int)
    totals = np.zeros(b)
    x = X0.copy()
    # a run stops where its state leaves this bound (as simulate's "diverged"); the others go on
    bound = DIVERGENCE_BOUND * np.maximum(1.0, np.linalg.norm(X0, axis=1))
    last = np.full(b, steps)
    alive = np.ones(b, bool)
    bound2 = bound**2
    zero = np.zeros(b, int)
    everyone = True  # no run has stopped yet (the common case: plain updates, no masking)
    # One Python iteration per hold interval: the loop body is kept to a few numpy calls (the
    # error state is set once, the bound is tested on |x|^2, which is False for NaN and inf).
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps + 1):
            md = np.argmin(np.einsum("bi,kij,bj->bk", x, Ps, x), axis=1) if Ps is not None else zero
            X[k], modes[k] = x, md
            if k == steps:
                break
            if Ms is not None:
                inc = np.einsum("bi,bij,bj->b", x, Ms[md], x)
                totals += inc if everyone else np.where(alive, inc, 0.0)
            nxt = np.einsum("bij,bj->bi", Phi[md], x)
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
    U = -np.einsum("tbij,tbj->tbi", Ks[modes], X)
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


__all__ = [
    "CONVERGED",
    "DISTURBANCE_MAX_STEP",
    "DIVERGED",
    "DIVERGENCE_BOUND",
    "FAST_HOLD_MAX_VALUES",
    "FELL",
    "HORIZON_MAX_STEPS",
    "RK4_MAX_SKIP",
    "RUNNING",
    "SETTLED",
    "SWITCH_FLOOR",
    "TIMEOUT",
    "Trajectory",
    "default_horizon",
    "simulate",
    "simulate_discrete",
    "simulate_fast_hold",
]
