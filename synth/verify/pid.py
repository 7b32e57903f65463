"""Checks of ``pid`` artifacts (seed 003): the sampled linear closed loop re-certified, and the
seed's disturbance test and an initial-offset test simulated on the nonlinear plant."""

from __future__ import annotations

import numpy as np

from synth.tolerances import STABILITY_MARGIN
from synth.verify.checks import Check
from synth.verify.rebuild import Rebuilt


def pid_checks(rb: Rebuilt) -> list[Check]:
    """Rows: linear stability (recomputed), the 10 V / 0.1 s pulse, the start from ``x0``."""
    from synth.controllers.pid import ReactionWheelPID, linear_closed_loop, offset_test, pulse_test

    art = rb.art
    law = art["controller"]
    params = {k: law[k] for k in ("pendulum", "wheel", "filter_time", "antiwindup", "saturation")}
    ctrl = ReactionWheelPID.from_spec(params, period=rb.period)
    ev = linear_closed_loop(rb.model, ctrl, include_wheel_angle=False)
    zmax = float(np.max(np.abs(ev)))
    rows = [Check("sampled linear closed loop: max |z|", zmax, "< 1", zmax < 1 - STABILITY_MARGIN,
                  "plant ZOH at T_s with the PID's integrators, filters and delays; the structural "
                  "z = 1 of the unregulated wheel angle removed")]
    stored = np.array([complex(*z) for z in art["certificates"]["closed_loop_eigenvalues"]])
    diff = float(np.max(np.abs(np.sort_complex(stored) - np.sort_complex(ev)))) if stored.size == ev.size else np.inf
    rows.append(Check("stored eigenvalues = recomputed", diff, "<= 1e-9", diff <= 1e-9))
    if rb.plant is None:
        return rows
    sat = ctrl.saturation
    pulse = pulse_test(rb.plant, ctrl, saturation=sat)
    rows.append(Check("nonlinear: 10 V, 0.1 s pulse, stays up", pulse.first_peak, "no fall in 10 s",
                      not pulse.fell, _detail(pulse)))
    theta0 = float(rb.x0[0])
    if theta0:
        off = offset_test(rb.plant, ctrl, theta0=theta0, saturation=sat)
        rows.append(Check(f"nonlinear: start {theta0:g} rad away, stays up", off.final_error, "no fall in 10 s",
                          not off.fell, _detail(off)))
    return rows


def _detail(r) -> str:
    if r.fell:
        return f"fell at {r.t_end:.3g} s (max |V| {r.max_voltage:.3g} V, wheel speed {r.wheel_speed_end:.3g} rad/s)"
    settle = "not within 5 s" if r.settling_time is None else f"{r.settling_time:.3g} s"
    return (f"first peak {r.first_peak:.4g} rad, settles (+-3e-4 rad) in {settle}, "
            f"error at 5 s {r.final_error:.2g} rad, max |V| {r.max_voltage:.3g} V")
