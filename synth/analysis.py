"""Comparisons built from an artifact: the switched design against each single-mode design."""

from __future__ import annotations

import numpy as np

from synth.sampling import QuadraticCost
from synth.simulate import Trajectory, simulate
from synth.synthesis.lqr import lqr
from synth.verify.rebuild import Rebuilt


def single_mode_designs(rb: Rebuilt) -> list:
    """The H2-optimal (LQR) state feedback of each mode alone, on the artifact's time base."""
    outs = rb.art["design"]["outputs"]
    designs = []
    for i, o in enumerate(outs):
        if rb.period is not None:
            cost = rb.sampled_costs[i]
        else:
            cost = QuadraticCost.from_output(o["E"], o["F"])
        designs.append(lqr(rb.design_model, cost))
    return designs


def switched_vs_single(rb: Rebuilt, *, t_final: float, nonlinear: bool = False,
                       period: float | None = None) -> dict[str, Trajectory]:
    """Simulate the switched loop and every single-mode H2 loop from the artifact's x0.

    Each trajectory's ``cost`` is the cost its design minimizes: the switched output
    ``z_sigma`` for the switched loop, ``z_i`` for mode i's own design.
    """
    cont = [QuadraticCost.from_output(o["E"], o["F"]) for o in rb.art["design"]["outputs"]]
    T = rb.period if rb.period is not None else period
    x0 = rb.x0
    if nonlinear and rb.plant is not None:
        def run(ctrl, cost):
            return simulate(rb.plant.dynamics, ctrl, x0, t_final=t_final, period=T, x_eq=rb.x_eq, u_eq=rb.u_eq,
                            cost=cost, angle_limits={type(rb.plant).ANGLE_STATES[0]: np.pi / 2})
    else:
        def run(ctrl, cost):
            return simulate(rb.model, ctrl, x0 - rb.x_eq, t_final=t_final, period=T, cost=cost)
    out = {"switched": run(rb.controller, cont)}
    for i, d in enumerate(single_mode_designs(rb)):
        out[f"mode {i + 1} alone"] = run(d.controller, cont[i])
    return out
