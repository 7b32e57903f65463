"""A plant given in discrete time, stepped under its controller (no continuous model behind it)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from synth.linear import LinearModel, SwitchedModel
from synth.sampling import QuadraticCost
from synth.simulate.controller import ControllerSystem, controller_system
from synth.simulate.cost import StageCost
from synth.simulate.events import Termination, final_status
from synth.simulate.plant import DiscretePlant
from synth.simulate.signals import MeasurementNoise, Saturation
from synth.simulate.trajectory import DIVERGED, RUNNING, TIMEOUT, Trajectory


@dataclass(eq=False)
class DiscreteLoop:
    """``x[k+1] = A_i x[k] + B_i u[k]`` with ``u[k]`` the (saturated) controller output at the measured
    ``x[k]``, and ``i`` its mode; the cost is summed over the steps."""

    plant: DiscretePlant
    controller: ControllerSystem
    saturation: Saturation
    noise: MeasurementNoise
    cost: StageCost | None
    stop: Termination
    converge_tol: float

    def run(self, x: np.ndarray, steps: int) -> Trajectory:
        """``steps`` steps from ``x``, stopping early when the state diverges or the time budget is spent."""
        if self.controller.memory:
            self.controller.reset(x)
        self.stop.start()
        xs, us, modes = [], [], []
        total, status = 0.0, RUNNING
        for _ in range(int(steps)):
            if self.stop.timed_out():
                status = TIMEOUT
                break
            du, i = self.controller.sample(self.noise.measure(x))
            u = self.saturation(du)
            if self.cost is not None:
                total += self.cost(x, u, i)
            xs.append(x)
            us.append(u)
            modes.append(i)
            x = self.plant.step(x, u, i)
            if self.stop.escaped(x):
                status = DIVERGED
                break
        xs.append(x if np.all(np.isfinite(x)) else xs[-1])
        us.append(us[-1] if us else np.zeros(self.plant.m))
        modes.append(modes[-1] if modes else 0)
        return self.trajectory(np.array(xs), us, np.array(modes, int), total, status)

    def trajectory(self, X: np.ndarray, us: list, mode: np.ndarray, total: float, status: str) -> Trajectory:
        n, m, dt = self.plant.n, self.plant.m, self.plant.period
        if status == RUNNING:
            status = final_status(X, None, mode, np.zeros(n), self.converge_tol)
        return Trajectory(t=dt * np.arange(len(X)), x=X, u=np.array(us).reshape(len(us), m), mode=mode, cost=total,
                          sampled_cost=total if self.cost is not None else None,
                          switches=int(np.count_nonzero(np.diff(mode[:-1]))) if len(mode) > 2 else 0,
                          status=status, t_end=dt * (len(X) - 1), x_eq=np.zeros(n), saturated=self.saturation.clipped)


def simulate_discrete(model: LinearModel | SwitchedModel, controller, x0: np.ndarray, *, steps: int,
                      cost: QuadraticCost | Sequence[QuadraticCost] | None = None, saturation: float | None = None,
                      noise_std: np.ndarray | float | None = None, seed: int = 0, converge_tol: float = 1e-3,
                      time_budget: float | None = None) -> Trajectory:
    """Step a discrete-time plant ``x[k+1] = A_i x[k] + B_i u[k]`` under state feedback.

    For a plant given in discrete time (no continuous model behind it).  The mode ``i`` of
    a switched model is the controller's mode at ``x[k]`` (0 for one plant); ``cost`` (one per
    mode, or one) is summed over the steps, so ``Trajectory.cost`` and
    ``Trajectory.sampled_cost`` are that sum.  Times are ``k`` times the model's step.

    Parameters
    ----------
    model : LinearModel or SwitchedModel
        Discrete-time.
    controller : controller object
        ``controller(x) -> u`` (state feedback, switched or not), or one with memory: ``reset(x0)``
        once, ``step(x) -> u`` per step (:mod:`synth.simulate.controller`).
    steps : int
        Number of steps.
    saturation, noise_std, seed, converge_tol, time_budget
        As :func:`synth.simulate.simulate`.
    """
    plant = DiscretePlant(model)
    ctrl = controller_system(controller)
    ctrl.check(plant.period)
    x = np.asarray(x0, float).copy()
    zeros = np.zeros(plant.n), np.zeros(plant.m)
    loop = DiscreteLoop(plant, ctrl, Saturation(saturation), MeasurementNoise(noise_std, plant.n, seed),
                        StageCost.sampled(cost, *zeros), Termination(x, zeros[0], None, time_budget), converge_tol)
    return loop.run(x, steps)


__all__ = ["DiscreteLoop", "simulate_discrete"]
