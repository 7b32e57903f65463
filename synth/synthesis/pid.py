"""The two-loop discrete PID of seed 003 as a design: its gains are given, so "synthesis" is
building the controller and certifying the sampled linear closed loop (eqs. (30)-(36))."""

from __future__ import annotations

from typing import Any

import numpy as np

from synth.errors import SpecError
from synth.linear import LinearModel
from synth.sampling import discretize
from synth.synthesis.result import OPTIMAL, UNSTABLE, Design
from synth.tolerances import STABILITY_MARGIN


def pid(model: LinearModel, params: dict[str, Any], *, period: float, x0: np.ndarray | None = None) -> Design:
    """Certify a reaction-wheel PID (:class:`synth.controllers.pid.ReactionWheelPID`).

    Parameters
    ----------
    model : LinearModel
        Continuous-time linearization, state ``[Theta, dTheta, Theta_r, dTheta_r]``.
    params : dict
        The spec's ``[design]`` settings: ``pendulum`` and ``wheel`` gain tables,
        ``filter_time``, ``antiwindup``, ``saturation``.
    period : float
        ``T_s``.

    Returns
    -------
    Design
        ``status`` ``"optimal"`` when every eigenvalue of the sampled linear
        closed loop (plant, PID integrators, filters, delays; the structural
        ``z = 1`` of the unregulated wheel angle removed) has ``|z| < 1``,
        else ``"unstable"``; the controller is described in ``law``.
    """
    from synth.controllers.pid import ReactionWheelPID, linear_closed_loop

    if model.n != 4 or model.m != 1:
        raise SpecError("the two-loop PID of seed 003 needs the reaction-wheel state "
                        f"[Theta, dTheta, Theta_r, dTheta_r] and one input, found n={model.n}, m={model.m}",
                        key="plant")
    ctrl = ReactionWheelPID.from_spec(params, period=period)
    # the controller sees only differences of the wheel angle, so z = 1 along a shift of it is
    # structural (the seed regulates the wheel speed, not its angle); stability is decided on the rest
    ev = np.asarray(linear_closed_loop(model, ctrl, include_wheel_angle=False), complex)
    stable = bool(np.max(np.abs(ev)) < 1.0 - STABILITY_MARGIN)
    law = {
        "type": "pid",
        "structure": "V = C1(e1) + C2(e2), e1 = Theta, e2 = dTheta_r from the wheel angle by (33)-(34)",
        "pendulum": {"Kp": ctrl.pendulum.Kp, "Ki": ctrl.pendulum.Ki, "Kd": ctrl.pendulum.Kd},
        "wheel": {"Kp": ctrl.wheel.Kp, "Ki": ctrl.wheel.Ki, "Kd": ctrl.wheel.Kd},
        "period": ctrl.period,
        "filter_time": ctrl.filter_time,
        "antiwindup": ctrl.antiwindup,
        "saturation": ctrl.saturation,
    }
    return Design(
        method="pid", status=OPTIMAL if stable else UNSTABLE, model=model,
        design_model=discretize(model, period), controller=None, solver="given gains",
        certificates={"closed_loop_eigenvalues": ev, "max_abs_eigenvalue": float(np.max(np.abs(ev))),
                      "wheel_angle_eigenvalue_removed": True},
        x0=x0, law=law,
    )
