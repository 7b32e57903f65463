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
is as accurate.  :func:`simulate`, :func:`simulate_discrete` and :func:`simulate_fast_hold` build
the interconnection from plain arguments.  The simulator knows nothing of how the controller was
designed.
"""

import sys
import types
from typing import Any

from synth.simulate.discrete import simulate_discrete
from synth.simulate.events import DIVERGENCE_BOUND
from synth.simulate.fast_hold import FAST_HOLD_MAX_VALUES, simulate_fast_hold
from synth.simulate.hold import RK4_MAX_SKIP
from synth.simulate.horizon import HORIZON_MAX_STEPS, default_horizon
from synth.simulate.interconnect import DISTURBANCE_MAX_STEP, simulate
from synth.simulate.trajectory import (
    CONVERGED,
    DIVERGED,
    FELL,
    RUNNING,
    SETTLED,
    TIMEOUT,
    Trajectory,
)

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
    "TIMEOUT",
    "Trajectory",
    "default_horizon",
    "simulate",
    "simulate_discrete",
    "simulate_fast_hold",
]


class _CallableModule(types.ModuleType):
    """This package calls as its function :func:`simulate` does.  ``synth.simulate`` is the function
    (``synth.__getattr__``), but Python makes a package's attribute its subpackage once that is
    imported (by ``synth.verify``, say): ``synth.simulate(...)`` then still runs :func:`simulate`,
    as ``synth.verify(...)`` does (:mod:`synth.verify`)."""

    def __call__(self, *args: Any, **kwargs: Any) -> Trajectory:
        return simulate(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
