"""Analyses built on a design: the switched design against each single-mode design, and the
region of attraction of a controller on a nonlinear pendulum."""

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


def region_of_attraction(spec, pm, design, *, jobs: int | None = None, progress: bool | None = None) -> dict:
    """The spec's ``[analysis]`` sweep of ``theta_u(0)`` from rest on the nonlinear Furuta pendulum.

    The controller is the design's (an LQR gain or a seed-000 law); ``[analysis] filter_time``
    (default: the design's own, else exact velocities) feeds it velocities from the dirty
    derivative ``s / (T s + 1)``, as on the rig.  Returns ``{"region_of_attraction": ...,
    "basin_slice": ...}`` (the slice only when the table asks for one): the dicts of
    :class:`synth.roa.RegionOfAttraction` (``theta_u_deg``: the largest ``|theta_u(0)|`` from rest
    that converges upright) and :class:`synth.roa.BasinSlice`.  ``progress=False`` silences the
    line announcing the sweep on stderr (printed otherwise: a sweep takes seconds to minutes).
    """
    import math

    from synth.controller import StateFeedback
    from synth.controllers.furuta import controller_from_design, filtered
    from synth.errors import SpecError
    from synth.plants import Furuta
    from synth.roa import analysis_from_spec, slice_from_spec
    from synth.synthesis.furuta_laws import default_cutoff

    if not isinstance(pm.plant, Furuta):
        raise SpecError("the region-of-attraction sweep is defined for the Furuta pendulum (theta_u)",
                        key="analysis")
    if design.period is not None:
        raise SpecError("the region-of-attraction sweep needs a continuous-time controller", key="analysis")
    cutoff = default_cutoff(spec)
    cutoff = math.pi / 4 if cutoff is None else cutoff
    sat = spec.simulation.saturation
    a = spec.analysis
    if design.law is not None:
        params = dict(spec.design.params)
        if "filter_time" in a:
            params["filter_time"] = a["filter_time"]
        ctrl = controller_from_design(pm.plant, params, cutoff=cutoff)
    elif isinstance(design.controller, StateFeedback):
        ctrl = design.controller
        if a.get("filter_time", 0.0) > 0:
            ctrl = filtered(ctrl, a["filter_time"])
    else:
        raise SpecError(f"no region-of-attraction sweep for method {design.method!r}", key="analysis")
    import sys

    n1 = 2 * int(round(a.get("theta_u_max_deg", 44.0) / a.get("theta_u_step_deg", 1.0))) + 1
    if progress is not False:  # a sweep takes seconds to minutes: say so unless told not to
        print(f"{spec.name}: region of attraction, {n1} runs from rest"
              + (" and a 2-D slice" if "slice_dtheta_u_max" in a else "") + f" on {jobs or 'all'} worker(s)...",
              file=sys.stderr, flush=True)
    roa = analysis_from_spec(pm.plant, ctrl, a, label=spec.name, saturation=sat, cutoff=cutoff, jobs=jobs)
    out = {"region_of_attraction": roa.as_dict()}
    basin = slice_from_spec(pm.plant, ctrl, a, label=spec.name, saturation=sat, cutoff=cutoff, jobs=jobs)
    if basin is not None:
        out["basin_slice"] = basin.as_dict()
    cert = _sublevel_certificate(pm.plant, design, spec, sat)
    if cert is not None:
        out["sublevel_certificate"] = cert
    return out


def _sublevel_certificate(plant, design, spec, saturation) -> dict | None:
    """The largest sublevel set of the design's Lyapunov function on whose fine sample the
    derivative along the nonlinear closed loop (exact velocities) is negative: H_d of (5.26)
    on the reduced dynamics (5.15) for SIDA-PBC; x'Px for the appendix-C LQR, P from the
    Lyapunov equation of its gain on the derived linearization (its Riccati P on the printed
    model is no Lyapunov function of the derived one)."""
    import numpy as np

    from synth.controllers.furuta import SidaGains
    from synth.roa import APPENDIX_C_K, lqr_certificate, sida_certificate

    if design.method == "sida-pbc":
        return sida_certificate(plant, SidaGains.from_mapping(spec.design.params), model="reduced",
                                saturation=saturation).as_dict()
    if design.method == "lqr" and np.allclose(design.controller.K.ravel(), np.ravel(APPENDIX_C_K), atol=1e-3):
        return lqr_certificate(plant, on="derived", saturation=saturation).as_dict()
    return None
