"""Spec to design in one call: the pipeline ``synth solve`` runs.

``spec -> plant -> linear model -> (sampled model and costs) -> the method's synthesis``,
then the spec's ``[analysis]`` if any.  The method is found in the registry
(:mod:`synth.methods`); this module knows none by name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from synth import methods, parallel
from synth import spec_fields as sf
from synth.errors import SpecError
from synth.plants import PlantModel
from synth.spec import Spec, plant_model, sweep_settings
from synth.synthesis.result import OPTIMAL, Design


@dataclass(frozen=True, eq=False)
class Solved:
    """A spec through the pipeline.

    Attributes
    ----------
    spec : Spec
    plant : PlantModel
        The plant and its design model.
    design : Design
        The method's result (a subclass of :class:`~synth.synthesis.result.Design`).
    analysis : dict or None
        The ``[analysis]`` results, JSON-ready: ``region_of_attraction``, ``basin_slice``,
        ``sublevel_certificate``.
    """

    spec: Spec
    plant: PlantModel
    design: Design
    analysis: dict[str, Any] | None = None

    @property
    def method(self) -> methods.Method:
        """The method that made the design (the spec's, :attr:`synth.spec.Spec.method`)."""
        return self.spec.method


def build_model(spec: Spec) -> PlantModel:
    """Build the plant and its design model from ``spec.plant``: continuous-time unless the
    plant is given in discrete time; for a network, each member's (:func:`synth.spec.plant_model`)."""
    return plant_model(spec.plant)


def solve_spec(spec: Spec, *, execution: parallel.Execution | None = None) -> Solved:
    """Run the design a spec asks for, then its ``[analysis]`` if any.

    Parameters
    ----------
    spec : Spec
    execution : synth.parallel.Execution, optional
        How the grids, searches and sweeps run (workers, backend, progress); ``None``:
        :func:`synth.parallel.current`.  The method runs inside a
        :func:`synth.parallel.execution` block of these options.

    Returns
    -------
    Solved

    Raises
    ------
    SpecError
        Bad input, naming the spec key.
    ArgumentError
        ``execution`` is not an :class:`~synth.parallel.Execution`.
    """
    ex = parallel.current(execution)
    pm = build_model(spec)
    method = spec.method
    analysis = None
    with parallel.execution(ex):
        design = method.solve(spec.design, pm, period=spec.period)
        if spec.analysis is not None and design.status == OPTIMAL:
            analysis = region_of_attraction(spec, pm, design, method, execution=ex)
    return Solved(spec, pm, design, analysis)


def region_of_attraction(spec: Spec, pm: PlantModel, design: Design, method: methods.Method, *,
                         execution: parallel.Execution | None = None) -> dict[str, Any]:
    """The spec's ``[analysis]`` sweep of ``theta_u(0)`` from rest on the nonlinear Furuta pendulum.

    The controller is the design's (its method's
    :meth:`~synth.methods.base.RegionSweep.sweep_controller`: a method without that capability
    refuses the sweep); ``[analysis] filter_time`` (default:
    the design's own, else exact velocities) feeds it velocities from the dirty derivative
    ``s / (T s + 1)``, as on the rig.  Returns ``{"region_of_attraction": ..., "basin_slice":
    ..., "sublevel_certificate": ...}`` (the slice only when the table asks for one; the
    certificate for SIDA-PBC and for an LQR gain).
    """
    from synth.analysis import furuta_roa

    with sf.spec_keys({}, default="analysis"):
        furuta_roa.require_furuta(pm.plant)
    if design.time.discrete:
        raise SpecError("the region-of-attraction sweep needs a continuous-time controller", key="analysis")
    cutoff = spec.simulation.cutoff if spec.simulation.cutoff is not None else math.pi / 4
    sat = spec.simulation.saturation
    a = sweep_settings(spec.analysis)
    if not isinstance(method, methods.RegionSweep):
        raise SpecError(f"no region-of-attraction sweep for method {method.name!r}", key="analysis")
    ctrl = method.sweep_controller(design, filter_time=a.get("filter_time"))
    t_final = float(a["t_final"])
    roa = furuta_roa.sweep_theta_u(pm.plant, ctrl, label=spec.name, theta_u_max_deg=float(a["theta_u_max_deg"]),
                                   step_deg=float(a["theta_u_step_deg"]), t_final=t_final,
                                   saturation=sat, cutoff=cutoff, execution=execution)
    out: dict[str, Any] = {"region_of_attraction": roa.as_dict()}
    # what a re-check needs to rebuild the swept controller
    out["region_of_attraction"]["settings"]["filter_time"] = a.get("filter_time")
    if "slice_dtheta_u_max" in a:
        th_max, th_step = float(a["slice_theta_u_max_deg"]), float(a["slice_theta_u_step_deg"])
        om_max, om_step = float(a["slice_dtheta_u_max"]), float(a["slice_dtheta_u_step"])
        nt, no = int(round(th_max / th_step)), int(round(om_max / om_step))
        basin = furuta_roa.sweep_slice(pm.plant, ctrl, label=spec.name, theta_u_deg=th_step * np.arange(-nt, nt + 1),
                                       dtheta_u=om_step * np.arange(-no, no + 1), t_final=t_final,
                                       saturation=sat, cutoff=cutoff, execution=execution)
        out["basin_slice"] = basin.as_dict()
    cert = method.region_certificate(design, pm.plant, saturation=sat)
    if cert is not None:
        out["sublevel_certificate"] = cert.as_dict()
    return out
