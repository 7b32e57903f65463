"""The result object every synthesis method returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from synth.controller import StateFeedback, SwitchedStateFeedback
from synth.linear import LinearModel
from synth.sampling import QuadraticCost

#: Status vocabulary, after cvxpy's; "unstable": a controller given by its gains (a PID) whose
#: linear closed loop is not asymptotically stable.
OPTIMAL = "optimal"
INFEASIBLE = "infeasible"
UNSTABLE = "unstable"
STATUSES = (OPTIMAL, INFEASIBLE, UNSTABLE)


@dataclass(frozen=True, eq=False)
class Design:
    """A designed controller with what it was designed for and its certificates.

    Attributes
    ----------
    method : str
        ``"lqr"``, ``"place"``, ``"lm-h2"``, ...
    status : str
        ``"optimal"`` or ``"infeasible"``.
    model : LinearModel
        The continuous-time design model ``(A, B)``.
    design_model : LinearModel
        The model the synthesis ran on: ``model`` itself, or its exact
        discretization when the design is sampled.
    controller : StateFeedback or SwitchedStateFeedback or None
        ``None`` when infeasible.
    costs : tuple of QuadraticCost
        The stage costs the design minimizes, on ``design_model``'s time base
        (the sampled costs for a sampled design).
    continuous_costs : tuple of QuadraticCost
        The same costs in continuous time (before sampling).
    guaranteed : float or None
        Guaranteed cost from ``x0`` (``x0' P x0``), when ``x0`` is known.
    per_mode : tuple of float
        Single-mode optimal costs (``lm-h2``).
    solver : str
        What computed the result (``"scipy.linalg.solve_continuous_are"``,
        ``"cvxpy/CLARABEL"``, ...).
    certificates : dict
        Figures a verifier re-checks (Riccati residual, placed poles, ...).
    metzler : ndarray or None
        Chosen Metzler matrix (``lm-h2``).
    grid : dict or None
        The searched grid, JSON-ready (``lm-h2``).
    x0 : ndarray or None
        Initial state of the cost, if given.
    law : dict or None
        JSON description of a controller that is not a set of gains (``pid``,
        ``pfl``, ``sida-pbc``): the artifact's ``controller`` entry.
    extra : dict
        Method-specific JSON-ready data copied into the artifact.
    """

    method: str
    status: str
    model: LinearModel
    design_model: LinearModel
    controller: StateFeedback | SwitchedStateFeedback | None
    costs: tuple[QuadraticCost, ...] = ()
    continuous_costs: tuple[QuadraticCost, ...] = ()
    guaranteed: float | None = None
    per_mode: tuple[float, ...] = ()
    solver: str = ""
    certificates: dict[str, Any] = field(default_factory=dict)
    metzler: np.ndarray | None = None
    grid: dict[str, Any] | None = None
    x0: np.ndarray | None = None
    law: dict[str, Any] | None = None
    analysis: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def sampled(self) -> bool:
        return self.design_model.is_discrete

    @property
    def period(self) -> float | None:
        return self.design_model.period
