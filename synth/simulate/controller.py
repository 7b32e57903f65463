"""The controller of a closed loop as the simulator runs it: one system object per kind, chosen by the
type of the controller object (:func:`controller_system`), not by the attributes it happens to have.

* :class:`StaticFeedback`: ``du = c(dx)``, a memoryless map (a seed's nonlinear law, any callable);
  sampled or continuous.
* :class:`LinearFeedback`: ``du = -K_i dx`` with the mode ``i`` of its :class:`SwitchingRule`:
  :class:`SingleMode` (state feedback), :class:`ArgminRule` (``argmin_i dx' P_i dx``, memoryless),
  or :class:`BudgetedRule`, the rule with memory (hysteresis under a budget), which needs samples.
* :class:`MemoryFeedback`: a sampled controller with memory, ``reset(dx0)`` once and ``step(dx)``
  once per sample: a discrete PID, or the coordinator of a network, whose memory is the channel's
  held inputs (the member served gets a fresh input, the others hold theirs).
* :class:`DynamicFeedback`: a continuous controller with states of its own (a dirty-derivative
  filter), integrated with the plant.

Objects of no registered type are matched against the documented protocols
(:class:`SampledController`, :class:`DynamicController`), then taken as a static map if callable.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import singledispatch
from typing import Protocol, runtime_checkable

import numpy as np

from synth.controllers.furuta import FilteredFurutaLaw, FurutaLaw
from synth.controllers.network import NetworkCoordinator
from synth.controllers.reaction_wheel_pid import ReactionWheelPIDController
from synth.controllers.state_feedback import BudgetedSwitchedFeedback, StateFeedback, SwitchedStateFeedback
from synth.errors import ArgumentError

Output = tuple[np.ndarray, int]  # (du, mode)


class ControllerSystem(ABC):
    """What the interconnection asks of a controller; subclasses answer for their kind.

    A sampled loop calls :meth:`reset` once (controllers with :attr:`memory` only) and
    :meth:`sample` once per sample; a continuous loop integrates :attr:`n_states` states of the
    controller from :meth:`initial_state` and calls :meth:`output` inside the vector field.
    """

    #: Whether it keeps a memory between samples (it then runs only sampled, stepped once per sample).
    memory = False
    #: Number of continuous states of its own.
    n_states = 0

    def check(self, period: float | None) -> None:
        """Raise ValueError unless it can run with this sample period (``None``: continuous)."""
        if self.memory and period is None:
            raise ValueError("a controller with reset/step is a sampled controller: give a period")

    def n_inputs(self, n: int) -> int | None:
        """Number of inputs, when the controller tells it (``n`` states)."""
        return None

    def reset(self, dx0: np.ndarray) -> None:
        """Start a run at the measured deviation ``dx0``."""

    @abstractmethod
    def sample(self, dx: np.ndarray) -> Output:
        """``(du, mode)`` at a sample with the measured deviation ``dx``."""

    def initial_state(self, dx0: np.ndarray) -> np.ndarray:
        return np.zeros(0)

    def output(self, t: float, dx: np.ndarray, xc: np.ndarray) -> Output:
        """``(du, mode)`` inside a continuous loop (``xc``: its own states)."""
        return self.sample(dx)

    def derivative(self, t: float, dx: np.ndarray, xc: np.ndarray) -> np.ndarray:
        return np.zeros(0)


class StaticFeedback(ControllerSystem):
    """``du = law(dx)``, memoryless, in mode 0."""

    def __init__(self, law):
        self.law = law

    def n_inputs(self, n: int) -> int:
        return np.asarray(self.law(np.zeros(n)), float).size

    def sample(self, dx: np.ndarray) -> Output:
        return np.asarray(self.law(dx), float).ravel(), 0


class SwitchingRule:
    """The mode of a :class:`LinearFeedback` at each state; one mode unless a subclass says otherwise."""

    memory = False

    def reset(self, dx0: np.ndarray) -> None:
        """Start a run (a rule with memory)."""

    def decide(self, dx: np.ndarray) -> int:
        """The mode at ``dx`` (a rule with memory advances it: once per sample)."""
        return 0

    def argmin_matrices(self) -> np.ndarray | None:
        """``P_i`` stacked, of the argmin rule a fast hold applies (None: a single mode)."""
        return None


class SingleMode(SwitchingRule):
    """Mode 0 always: state feedback ``u = -K x``."""


class ArgminRule(SwitchingRule):
    """``sigma(x) = argmin_i x' P_i x``, ties to the lowest index (seed 002 eqs. (54), (75)).

    Parameters
    ----------
    law : SwitchedStateFeedback
    """

    def __init__(self, law: SwitchedStateFeedback):
        self.law = law

    def decide(self, dx: np.ndarray) -> int:
        return self.law.mode(dx)

    def argmin_matrices(self) -> np.ndarray:
        return np.stack([np.asarray(P) for P in self.law.lyapunov])


class BudgetedRule(SwitchingRule):
    """The rule with memory: hysteresis on the argmin under the guarantee's budget (a sampled rule).

    Parameters
    ----------
    rule : BudgetedSwitchedFeedback
        Stepped once per sample (its budget loses each sample's cost); its ``last_mode`` is the mode.
    """

    memory = True

    def __init__(self, rule: BudgetedSwitchedFeedback):
        self.rule = rule

    def reset(self, dx0: np.ndarray) -> None:
        self.rule.reset(dx0)

    def decide(self, dx: np.ndarray) -> int:
        self.rule.step(dx)
        return int(self.rule.last_mode)

    def argmin_matrices(self) -> np.ndarray:
        """The argmin rule behind it: a fast hold is a continuous loop, where no sample spends a budget."""
        return np.stack([np.asarray(P) for P in self.rule.lyapunov])


class LinearFeedback(ControllerSystem):
    """``du = -K_i dx`` with ``i`` the mode its rule decides.

    Parameters
    ----------
    gains : sequence of ndarray, each (m, n)
    rule : SwitchingRule
    """

    def __init__(self, gains, rule: SwitchingRule):
        self.gains, self.rule = tuple(gains), rule
        self.memory = rule.memory

    def n_inputs(self, n: int) -> int:
        return np.shape(self.gains[0])[0]

    def reset(self, dx0: np.ndarray) -> None:
        self.rule.reset(dx0)

    def sample(self, dx: np.ndarray) -> Output:
        i = self.rule.decide(dx)
        return np.asarray(-self.gains[i] @ np.asarray(dx, float), float).ravel(), i


class MemoryFeedback(ControllerSystem):
    """A sampled controller with memory: ``reset(dx0)`` once, ``step(dx) -> du`` once per sample, mode 0.

    Parameters
    ----------
    controller : SampledController
        E.g. :class:`synth.controllers.reaction_wheel_pid.ReactionWheelPIDController`, or
        :class:`synth.controllers.network.NetworkCoordinator` (its inputs are every member's, the
        served one's fresh and the others' held; it keeps the schedule in ``served``).
    """

    memory = True

    def __init__(self, controller):
        self.controller = controller

    def reset(self, dx0: np.ndarray) -> None:
        self.controller.reset(dx0)

    def sample(self, dx: np.ndarray) -> Output:
        return np.asarray(self.controller.step(dx), float).ravel(), 0


class DynamicFeedback(ControllerSystem):
    """A continuous controller with states of its own, ``xc' = derivative(xc, dx, t)``, ``du = output(xc, dx, t)``.

    Parameters
    ----------
    controller : DynamicController
        E.g. :class:`synth.controllers.furuta.FilteredFurutaLaw` (a law fed by dirty-derivative filters).
    """

    def __init__(self, controller):
        self.controller = controller
        self.n_states = int(controller.n_states)

    def check(self, period: float | None) -> None:
        if period is not None:
            raise ValueError("a continuous dynamic controller cannot be sampled here: give period=None")

    def sample(self, dx: np.ndarray) -> Output:
        raise ValueError("a continuous dynamic controller cannot be sampled here: give period=None")

    def initial_state(self, dx0: np.ndarray) -> np.ndarray:
        return np.asarray(self.controller.initial_state(dx0), float).ravel()

    def output(self, t: float, dx: np.ndarray, xc: np.ndarray) -> Output:
        return np.asarray(self.controller.output(xc, dx, t), float).ravel(), 0

    def derivative(self, t: float, dx: np.ndarray, xc: np.ndarray) -> np.ndarray:
        return self.controller.derivative(xc, dx, t)


@runtime_checkable
class SampledController(Protocol):
    """The protocol of a sampled controller with memory (run by :class:`MemoryFeedback`)."""

    def reset(self, dx0: np.ndarray) -> None: ...

    def step(self, dx: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class DynamicController(Protocol):
    """The protocol of a continuous dynamic controller (run by :class:`DynamicFeedback`)."""

    n_states: int

    def initial_state(self, dx0: np.ndarray) -> np.ndarray: ...

    def output(self, xc: np.ndarray, dy: np.ndarray, t: float) -> np.ndarray: ...

    def derivative(self, xc: np.ndarray, dy: np.ndarray, t: float) -> np.ndarray: ...


@singledispatch
def controller_system(controller) -> ControllerSystem:
    """The system object that runs ``controller``, by its type.

    The controllers of :mod:`synth.controllers` are registered; another object is run by the
    protocol it follows (dynamic, then sampled with memory), else as a static map if callable.
    """
    if isinstance(controller, DynamicController):
        return DynamicFeedback(controller)
    if isinstance(controller, SampledController):
        return MemoryFeedback(controller)
    if callable(controller):
        return StaticFeedback(controller)
    raise ArgumentError(f"expected a controller (a callable du = c(dx), a sampled controller with reset/step, or "
                        f"a dynamic one), found {type(controller).__name__}", argument="controller")


@controller_system.register(ControllerSystem)
def _(controller: ControllerSystem) -> ControllerSystem:
    return controller


@controller_system.register(StateFeedback)
def _(controller: StateFeedback) -> ControllerSystem:
    return LinearFeedback(controller.gains, SingleMode())


@controller_system.register(SwitchedStateFeedback)
def _(controller: SwitchedStateFeedback) -> ControllerSystem:
    return LinearFeedback(controller.gains, ArgminRule(controller))


@controller_system.register(BudgetedSwitchedFeedback)
def _(controller: BudgetedSwitchedFeedback) -> ControllerSystem:
    return LinearFeedback(controller.gains, BudgetedRule(controller))


@controller_system.register(NetworkCoordinator)
@controller_system.register(ReactionWheelPIDController)
def _(controller) -> ControllerSystem:
    return MemoryFeedback(controller)


@controller_system.register(FilteredFurutaLaw)
def _(controller: FilteredFurutaLaw) -> ControllerSystem:
    return DynamicFeedback(controller)


@controller_system.register(FurutaLaw)
def _(controller: FurutaLaw) -> ControllerSystem:
    return StaticFeedback(controller)


__all__ = ["ArgminRule", "BudgetedRule", "ControllerSystem", "DynamicController", "DynamicFeedback",
           "LinearFeedback", "MemoryFeedback", "SampledController", "SingleMode", "StaticFeedback",
           "SwitchingRule", "controller_system"]
