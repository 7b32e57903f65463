"""The result every synthesis function returns: a small common core, extended per method.

:class:`Design` holds what every design has (what was solved, its status, the controller the
simulator runs, the initial state of its cost).  Each method's module defines its own frozen
subclass with typed fields for what only it produces (the Riccati solution of an LQR, the
Metzler matrix and the searched grid of a switched H2 design, ...); the artifact layer turns
them into JSON through the method's own module of :mod:`synth.methods`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from synth.linear import LinearModel, TimeBase

if TYPE_CHECKING:
    from synth.plants import Plant

#: Status vocabulary, after cvxpy's; "unstable": a controller given by its gains (a PID), or placed at poles
#: asked for outside the stability region, whose linear closed loop is not asymptotically stable.
OPTIMAL = "optimal"
INFEASIBLE = "infeasible"
UNSTABLE = "unstable"
STATUSES = (OPTIMAL, INFEASIBLE, UNSTABLE)


@dataclass(frozen=True, eq=False, kw_only=True)
class Design:
    """A designed controller and what it was designed for.

    Attributes
    ----------
    method : str
        ``"lqr"``, ``"place"``, ``"lm-h2"``, ...
    status : str
        One of :data:`STATUSES`.
    model : LinearModel
        The continuous-time design model ``(A, B)`` (the design model itself when the plant
        is given in discrete time).
    design_model : LinearModel
        The model the synthesis ran on: ``model`` itself, or its exact
        discretization when the design is sampled.
    controller : object or None
        What the simulator runs (:mod:`synth.simulate`): a
        :class:`~synth.controllers.state_feedback.StateFeedback`, a switched one, or a
        nonlinear or dynamic law; ``None`` when infeasible.
    x0 : ndarray or None
        Initial state of the cost, if given.
    guaranteed : float or None
        The cost the design guarantees from ``x0`` (``x0' P x0``, ``min_i x0' P_i x0``).
    solver : str
        What computed the result (``"scipy.linalg.solve_continuous_are"``, ...).
    plant : Plant or None
        The built-in nonlinear plant the design is for, when the synthesis was given it (a Furuta
        law); the artifact then describes it (:func:`synth.artifact.to_artifact`).
    """

    method: str
    status: str
    model: LinearModel
    design_model: LinearModel
    controller: Any
    x0: np.ndarray | None = None
    guaranteed: float | None = None
    solver: str = ""
    plant: Plant | None = None

    @property
    def time(self) -> TimeBase:
        """Continuous, sampled (``time.period``: the design model is ``model`` discretized), or given in
        discrete time (``model`` itself is discrete): :class:`~synth.linear.TimeBase`."""
        return TimeBase.of(self.model, self.design_model)
