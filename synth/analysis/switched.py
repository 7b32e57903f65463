"""A switched design against each of its modes alone (seed 002, Figure 9): the same initial
state, the switched loop and every single-mode H2 (LQR) loop simulated side by side."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from synth.errors import ArgumentError, SolverError
from synth.linear import LinearModel, SwitchedModel
from synth.sampling import QuadraticCost
from synth.simulate import Trajectory, simulate, simulate_discrete
from synth.synthesis.lqr import LQRDesign, lqr


def single_mode_designs(design_model: LinearModel | SwitchedModel,
                        costs: Sequence[QuadraticCost]) -> list[LQRDesign | None]:
    """The H2-optimal (LQR) state feedback of each mode alone, on ``design_model``'s time base.

    Parameters
    ----------
    design_model : LinearModel or SwitchedModel
        The model the switched design ran on (sampled or continuous).  A switched plant: mode
        ``i`` on its own plant, ``None`` for a mode that has no design alone (no input, or not
        stabilizable).
    costs : sequence of QuadraticCost
        Each mode's stage cost on that time base (the exact sampled costs when sampled).
    """
    if isinstance(design_model, LinearModel):
        return [lqr(design_model, c) for c in costs]
    out: list[LQRDesign | None] = []
    for i, c in enumerate(costs):
        try:
            out.append(lqr(design_model.mode(i), c) if design_model.m else None)
        except (ArgumentError, SolverError):
            out.append(None)
    return out


def switched_vs_single(
    model: LinearModel,
    controller,
    costs: Sequence[QuadraticCost],
    x0: np.ndarray,
    *,
    design_model: LinearModel,
    design_costs: Sequence[QuadraticCost],
    t_final: float,
    period: float | None = None,
    dynamics: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    x_eq: np.ndarray | None = None,
    u_eq: np.ndarray | None = None,
    angle_index: int | None = None,
) -> dict[str, Trajectory]:
    """Simulate the switched loop and every single-mode H2 loop from ``x0``.

    Each trajectory's ``cost`` is the cost its design minimizes: the switched output
    ``z_sigma`` for the switched loop, ``z_i`` for mode i's own design.

    Parameters
    ----------
    model : LinearModel or SwitchedModel
        Continuous-time linear plant (or one given in discrete time); a switched plant runs mode
        ``i``'s design on mode ``i``'s own plant, and leaves out the modes without one.
    controller : SwitchedStateFeedback
    costs : sequence of QuadraticCost
        The continuous-time costs ``z_i'z_i`` of the modes.
    x0 : ndarray
        Initial state (absolute).
    design_model, design_costs
        The model and costs the single-mode designs are made on (:func:`single_mode_designs`).
    t_final : float
    period : float, optional
        Sample-and-hold period of the simulation (the design's, or a fast hold for a
        continuous rule); ``None``: continuous feedback.
    dynamics : callable, optional
        A nonlinear vector field ``f(x, u)`` to simulate instead of ``model`` (then
        ``x_eq``, ``u_eq`` are its operating point, ``angle_index`` the angle that stops a
        run when it passes pi/2).
    """
    x0 = np.asarray(x0, float)
    x_eq = np.zeros(model.n) if x_eq is None else np.asarray(x_eq, float)

    if dynamics is not None:
        limits = None if angle_index is None else {angle_index: np.pi / 2}

        def run(ctrl, cost):
            return simulate(dynamics, ctrl, x0, t_final=t_final, period=period, x_eq=x_eq, u_eq=u_eq,
                            cost=cost, angle_limits=limits)
    elif model.is_discrete:  # a plant given in discrete time: stepped as given
        def run(ctrl, cost, plant=model):
            return simulate_discrete(plant, ctrl, x0 - x_eq, steps=max(1, round(t_final / model.period)), cost=cost)
    else:
        def run(ctrl, cost, plant=model):
            return simulate(plant, ctrl, x0 - x_eq, t_final=t_final, period=period, cost=cost)

    out = {"switched": run(controller, list(costs))}
    for i, d in enumerate(single_mode_designs(design_model, design_costs)):
        if d is None:  # a mode of a switched plant without a design of its own
            continue
        if isinstance(model, SwitchedModel):
            out[f"mode {i + 1} own LQR"] = run(d.controller, costs[i], plant=model.mode(i))
        else:
            out[f"mode {i + 1} own LQR"] = run(d.controller, costs[i])
    return out
