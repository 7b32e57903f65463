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
import scipy.linalg

from synth import methods, parallel
from synth import spec_fields as sf
from synth.errors import SpecError
from synth.linear import DISCRETE_STEP, LinearModel, SwitchedModel
from synth.plants import MemberModel, PlantModel, build_plant
from synth.spec import PlantSpec, Spec, sweep_settings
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
    plant is given in discrete time; for a network, each member's."""
    return plant_model(spec.plant)


def plant_model(p: PlantSpec, where: str = "plant") -> PlantModel:
    """The :class:`PlantModel` of a ``[plant]`` (or ``[[plant.members]]``) table."""
    step = DISCRETE_STEP if p.discrete else None
    names = {"state_names": f"{where}.state_names", "input_names": f"{where}.input_names"}
    if p.model == "network":
        members = []
        for i, ms in enumerate(p.members):
            at = f"{where}.members[{i}]"
            pm = plant_model(ms.plant, at)
            n, m = pm.model.n, pm.model.m
            E = sf.matrix(ms.E, f"{at}.E", shape=(None, n))
            F = sf.matrix(ms.F, f"{at}.F", shape=(E.shape[0], m))
            x0 = sf.vector(ms.x0, f"{at}.x0", length=n)
            members.append(MemberModel(ms.name, pm, E, F, x0))
        blocks = [mm.plant.model for mm in members]
        model = LinearModel(scipy.linalg.block_diag(*[b.A for b in blocks]),
                            scipy.linalg.block_diag(*[b.B for b in blocks]), None,
                            tuple(f"{mm.name}: {s}" for mm in members for s in mm.plant.model.state_names),
                            tuple(f"{mm.name}: {s}" for mm in members for s in mm.plant.model.input_names))
        return PlantModel(None, model, np.zeros(model.n), np.zeros(model.m), tuple(members))
    if p.model == "switched":
        with sf.spec_keys({**names, "A": f"{where}.modes", "B": f"{where}.modes"}, default=where):
            model = SwitchedModel(tuple(md.A for md in p.modes),
                                  None if p.modes[0].B is None else tuple(md.B for md in p.modes),
                                  step, p.state_names, p.input_names)
        return PlantModel(None, model, np.zeros(model.n), np.zeros(model.m))
    if p.model == "linear":
        A = p.A
        if A.shape[0] != A.shape[1]:
            raise SpecError(f"expected a square matrix but found shape {A.shape}", key=f"{where}.A")
        if p.B.shape[0] != A.shape[0]:
            raise SpecError(f"expected shape ({A.shape[0]}, m) but found {p.B.shape}", key=f"{where}.B")
        with sf.spec_keys({**names, "A": f"{where}.A", "B": f"{where}.B"}, default=where):
            model = LinearModel(A, p.B, step, p.state_names, p.input_names)
        return PlantModel(None, model, np.zeros(model.n), np.zeros(model.m))
    with sf.spec_keys({"model": f"{where}.model", "param_set": f"{where}.param_set", "params": f"{where}.params"},
                      default=where):
        plant = build_plant(p.model, p.param_set, p.params)
    if p.linearization == "printed":
        model = plant.printed_model()
        if model is None:
            raise SpecError(f"model {p.model!r} has no printed linear model in its seed; use "
                            "linearization = \"derived\"", key=f"{where}.linearization")
    else:
        model = plant.linearize()
    x_eq, u_eq = plant.equilibrium()
    if p.state_names or p.input_names:
        with sf.spec_keys(names, default=where):
            model = LinearModel(model.A, model.B, None, p.state_names or model.state_names,
                                p.input_names or model.input_names)
    return PlantModel(plant, model, np.asarray(x_eq, float), np.atleast_1d(np.asarray(u_eq, float)))


def solve_spec(spec: Spec, *, jobs: int | None = None, progress: bool | None = None) -> Solved:
    """Run the design a spec asks for, then its ``[analysis]`` if any.

    Parameters
    ----------
    spec : Spec
    jobs : int, optional
        Parallel workers of grids and sweeps (:mod:`synth.parallel`: ``None`` automatic,
        ``-1`` every core).
    progress : bool, optional
        Progress on stderr for long runs (default: when the run is long).

    Returns
    -------
    Solved

    Raises
    ------
    SpecError
        Bad input, naming the spec key.
    ArgumentError
        A bad ``jobs``.
    """
    jobs = parallel.check_jobs(jobs)
    pm = build_model(spec)
    method = spec.method
    design = method.solve(spec.design, pm, period=spec.period, jobs=jobs, progress=progress)
    analysis = None
    if spec.analysis is not None and design.status == OPTIMAL:
        analysis = region_of_attraction(spec, pm, design, method, jobs=jobs, progress=progress)
    return Solved(spec, pm, design, analysis)


def region_of_attraction(spec: Spec, pm: PlantModel, design: Design, method: methods.Method, *,
                         jobs: int | None = None, progress: bool | None = None) -> dict[str, Any]:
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
    if design.period is not None:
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
                                   saturation=sat, cutoff=cutoff, jobs=jobs, progress=progress)
    out: dict[str, Any] = {"region_of_attraction": roa.as_dict()}
    # what a re-check needs to rebuild the swept controller
    out["region_of_attraction"]["settings"]["filter_time"] = a.get("filter_time")
    if "slice_dtheta_u_max" in a:
        th_max, th_step = float(a["slice_theta_u_max_deg"]), float(a["slice_theta_u_step_deg"])
        om_max, om_step = float(a["slice_dtheta_u_max"]), float(a["slice_dtheta_u_step"])
        nt, no = int(round(th_max / th_step)), int(round(om_max / om_step))
        basin = furuta_roa.sweep_slice(pm.plant, ctrl, label=spec.name, theta_u_deg=th_step * np.arange(-nt, nt + 1),
                                       dtheta_u=om_step * np.arange(-no, no + 1), t_final=t_final,
                                       saturation=sat, cutoff=cutoff, jobs=jobs, progress=progress)
        out["basin_slice"] = basin.as_dict()
    cert = method.region_certificate(design, pm.plant, saturation=sat)
    if cert is not None:
        out["sublevel_certificate"] = cert.as_dict()
    return out
