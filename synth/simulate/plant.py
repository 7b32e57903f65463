"""The plant of a closed loop: continuous in time (a linear or switched model, or a nonlinear vector
field) or discrete (stepped as given).

A continuous plant gives its vector field mode by mode, its rate ``|x'|`` at recorded points (for
the "settled" status), and how a held period is propagated without ``solve_ivp``
(:meth:`ContinuousPlant.held`): exactly for a linear plant, by checked RK4 steps for a nonlinear one.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from functools import singledispatch

import numpy as np

from synth.errors import ArgumentError
from synth.linear import LinearModel, SwitchedModel
from synth.simulate.cost import StageCost
from synth.simulate.hold import CheckedRK4, ExactHold, ZeroOrderHold


class ContinuousPlant(ABC):
    """``x' = f(x, u)`` in continuous time; ``mode`` selects the dynamics of a switched plant."""

    #: Number of inputs, when the plant tells it.
    n_inputs: int | None = None

    @abstractmethod
    def derivative(self, x: np.ndarray, u: np.ndarray, mode: int) -> np.ndarray:
        """``x'`` at the state ``x`` under the input ``u`` (absolute values)."""

    @abstractmethod
    def rates(self, x: np.ndarray, u: np.ndarray, modes: np.ndarray) -> np.ndarray:
        """``|x'|`` at recorded points, shapes (K, n), (K, m), (K,) -> (K,)."""

    @abstractmethod
    def held(self, hold: ZeroOrderHold, cost: StageCost | None, x_eq: np.ndarray, u_eq: np.ndarray, *,
             rtol: float, atol: float) -> ExactHold | CheckedRK4:
        """The propagation of a held period without ``solve_ivp``."""


class LinearPlant(ContinuousPlant):
    """``x' = A_i x + B_i u``: a :class:`~synth.linear.LinearModel`, or a
    :class:`~synth.linear.SwitchedModel` whose mode ``i`` is the controller's.

    Raises
    ------
    ValueError
        If the model is in discrete time (:func:`synth.simulate.simulate_discrete` steps those).
    """

    def __init__(self, model: LinearModel | SwitchedModel):
        self.switched = isinstance(model, SwitchedModel)
        if model.is_discrete:
            raise ValueError("a discrete-time model is stepped by simulate_discrete" if self.switched else
                             "simulate the continuous-time plant; the discrete model is for design only")
        # the arrays the vector field multiplies by (a single model's own, a switched model's stacked)
        self.A = np.stack(model.A) if self.switched else np.asarray(model.A)
        self.B = np.stack(model.B) if self.switched else np.asarray(model.B)
        self.n_inputs = model.m
        self.model = model

    def derivative(self, x: np.ndarray, u: np.ndarray, mode: int) -> np.ndarray:
        if self.switched:
            return self.A[mode] @ x + self.B[mode] @ u
        return self.A @ x + self.B @ u

    def modes(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """``([A_i], [B_i])`` mode by mode (one of each for a single model)."""
        m = self.model
        if self.switched:
            return [np.asarray(A) for A in m.A], [np.asarray(B) for B in m.B]
        return [np.asarray(m.A)], [np.asarray(m.B)]

    def rates(self, x: np.ndarray, u: np.ndarray, modes: np.ndarray) -> np.ndarray:
        As = self.A if self.switched else self.A[None]
        Bs = self.B if self.switched else self.B[None]
        which = modes if len(As) > 1 else np.zeros(len(x), int)
        rate = np.empty(len(x))
        for i in np.unique(which):
            on = which == i
            rate[on] = np.linalg.norm(x[on] @ As[i].T + u[on] @ Bs[i].T, axis=1)
        return rate

    def held(self, hold, cost, x_eq, u_eq, *, rtol, atol) -> ExactHold:
        A, B = self.modes()
        return ExactHold(A, B, hold, cost, x_eq, u_eq, switched=self.switched)


class NonlinearPlant(ContinuousPlant):
    """``x' = f(x, u)``, a nonlinear vector field of the absolute state and input (a mode is ignored).

    Parameters
    ----------
    f : callable
        ``f(x, u) -> x'``, e.g. :meth:`synth.plants.Furuta.dynamics`.
    """

    def __init__(self, f: Callable[[np.ndarray, np.ndarray], np.ndarray]):
        self.f = f

    def derivative(self, x: np.ndarray, u: np.ndarray, mode: int) -> np.ndarray:
        return self.f(x, u)

    def rates(self, x: np.ndarray, u: np.ndarray, modes: np.ndarray) -> np.ndarray:
        return np.array([np.linalg.norm(self.f(x[k], u[k])) for k in range(len(x))])

    def held(self, hold, cost, x_eq, u_eq, *, rtol, atol) -> CheckedRK4:
        return CheckedRK4(self.derivative, hold, cost, x_eq, u_eq, rtol=rtol, atol=atol)


@singledispatch
def continuous_plant(plant) -> ContinuousPlant:
    """The plant object of ``plant``, by its type: a model is linear, a callable ``f(x, u)`` nonlinear."""
    if callable(plant):
        return NonlinearPlant(plant)
    raise ArgumentError(f"expected a LinearModel, a SwitchedModel or a vector field f(x, u), found "
                        f"{type(plant).__name__}", argument="plant")


@continuous_plant.register(ContinuousPlant)
def _(plant: ContinuousPlant) -> ContinuousPlant:
    return plant


@continuous_plant.register(LinearModel)
@continuous_plant.register(SwitchedModel)
def _(plant: LinearModel | SwitchedModel) -> ContinuousPlant:
    return LinearPlant(plant)


class DiscretePlant:
    """``x[k+1] = A_i x[k] + B_i u[k]``, a plant given in discrete time (mode ``i``: the controller's).

    Raises
    ------
    ArgumentError
        If the model is in continuous time.
    """

    def __init__(self, model: LinearModel | SwitchedModel):
        if not model.is_discrete:
            raise ArgumentError("expected a discrete-time model (simulate a continuous one with simulate)",
                                argument="model")
        if isinstance(model, SwitchedModel):
            self.A, self.B = np.stack(model.A), np.stack(model.B)
        else:
            self.A, self.B = np.asarray(model.A)[None], np.asarray(model.B)[None]
        self.n, self.m = self.A.shape[1], self.B.shape[2]
        self.period = model.period

    def step(self, x: np.ndarray, u: np.ndarray, mode: int) -> np.ndarray:
        """The next state."""
        return self.A[mode if len(self.A) > 1 else 0] @ x + self.B[mode if len(self.B) > 1 else 0] @ u


__all__ = ["ContinuousPlant", "DiscretePlant", "LinearPlant", "NonlinearPlant", "continuous_plant"]
