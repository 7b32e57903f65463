"""Spec to design in one call: the pipeline the command line runs.

``spec -> plant -> linear model -> sampled model and costs -> synthesis``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from synth.errors import DimensionError, SpecError
from synth.linear import LinearModel, as_matrix, as_vector
from synth.plants import Plant, build_plant
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.spec import Spec
from synth.synthesis.result import Design


@dataclass(frozen=True, eq=False)
class PlantModel:
    """The plant a spec describes: its nonlinear model (if built in) and its design model.

    Attributes
    ----------
    plant : Plant or None
        Built-in nonlinear plant, ``None`` for ``model = "linear"``.
    model : LinearModel
        Continuous-time linear model the design uses (the linearization, the
        seed's printed model, or the spec's ``(A, B)``).
    x_eq, u_eq : ndarray
        Operating point (zeros for a linear plant).
    """

    plant: Plant | None
    model: LinearModel
    x_eq: np.ndarray
    u_eq: np.ndarray


def build_model(spec: Spec) -> PlantModel:
    """Build the plant and its continuous-time design model from ``spec.plant``."""
    p = spec.plant
    if p.model == "linear":
        A = p.A
        if A.shape[0] != A.shape[1]:
            raise DimensionError(f"expected a square matrix but found shape {A.shape}", key="plant.A")
        if p.B.shape[0] != A.shape[0]:
            raise DimensionError(f"expected shape ({A.shape[0]}, m) but found {p.B.shape}", key="plant.B")
        model = LinearModel(A, p.B, None, p.state_names, p.input_names)
        return PlantModel(None, model, np.zeros(model.n), np.zeros(model.m))
    plant = build_plant(p.model, p.param_set, p.params)
    if p.linearization == "printed":
        model = plant.printed_model()
        if model is None:
            raise SpecError(f"model {p.model!r} has no printed linear model in its seed; use "
                            "linearization = \"derived\"", key="plant.linearization")
    else:
        model = plant.linearize()
    x_eq, u_eq = plant.equilibrium()
    if p.state_names or p.input_names:
        model = LinearModel(model.A, model.B, None, p.state_names or model.state_names,
                            p.input_names or model.input_names)
    return PlantModel(plant, model, np.asarray(x_eq, float), np.atleast_1d(np.asarray(u_eq, float)))


def _x0(spec: Spec, n: int) -> np.ndarray | None:
    if spec.design.x0 is None:
        return None
    x0 = as_vector(spec.design.x0, "design.x0", length=n)
    return x0


def solve_spec(spec: Spec, *, jobs: int | None = None, progress: bool | None = None) -> tuple[PlantModel, Design]:
    """Run the design a spec asks for, then its ``[analysis]`` if any (see :func:`_solve`)."""
    pm, design = _solve(spec, jobs=jobs, progress=progress)
    if spec.analysis is not None and design.status == "optimal":
        from synth.analysis import region_of_attraction

        design = replace(design, analysis=region_of_attraction(spec, pm, design, jobs=jobs, progress=progress))
    return pm, design


def _solve(spec: Spec, *, jobs: int | None = None, progress: bool | None = None) -> tuple[PlantModel, Design]:
    """Run the whole design a spec asks for.

    Parameters
    ----------
    spec : Spec
    jobs : int, optional
        Parallel workers of grid searches (default: all cores).
    progress : bool, optional
        Show a progress bar on stderr for long grids (default: when stderr
        is a terminal).

    Returns
    -------
    (PlantModel, Design)
    """
    pm = build_model(spec)
    model = pm.model
    n, m = model.n, model.m
    d = spec.design
    x0 = _x0(spec, n)
    T = spec.period
    if d.method == "lqr":
        _named_sizes(d, n, m)
        try:
            cost = QuadraticCost.from_weights(d.Q, d.R, d.N, n=n, m=m)
        except SpecError as exc:
            key = exc.key if exc.key in ("Q", "R", "N") else "Q, R, N"
            raise type(exc)(exc.detail, key=f"design.{key}") from None
        from synth.synthesis.lqr import lqr

        if T is None:
            return pm, lqr(model, cost, x0=x0)
        dm = discretize(model, T)
        dcost = discretize_cost(model, cost, T)
        return pm, lqr(dm, dcost, x0=x0, continuous_model=model, continuous_cost=cost)
    if d.method == "place":
        from synth.synthesis.place import place

        dm = model if T is None else discretize(model, T)
        return pm, place(dm, d.poles, continuous_model=model, x0=x0)
    if d.method == "lm-h2":
        from synth.synthesis.lm_h2 import lm_h2

        if not np.any(x0):
            raise SpecError("x0 must not be all zero: the H2 cost from the origin is zero for every design",
                            key="design.x0")
        outputs = []
        for i, o in enumerate(d.outputs):
            E = as_matrix(o.E, f"design.outputs[{i}].E", shape=(None, n))
            F = as_matrix(o.F, f"design.outputs[{i}].F", shape=(E.shape[0], m))
            outputs.append((E, F))
        design = lm_h2(model, outputs, x0, period=T, step=d.grid_step, max=d.grid_max,
                       formulation=d.formulation, jobs=jobs, progress=progress)
        return pm, design
    if d.method == "pid":
        from synth.synthesis.pid import pid

        return pm, pid(model, d.params, period=T, x0=x0)
    if d.method in ("pfl", "sida-pbc"):
        from synth.synthesis.furuta_laws import default_cutoff, furuta_law

        return pm, furuta_law(pm.plant, model, d.params, cutoff=default_cutoff(spec), x0=x0)
    raise SpecError(f"unknown method {d.method!r}", key="design.method")  # pragma: no cover - spec checks


def _named_sizes(d, n: int, m: int) -> None:
    """Re-check weight sizes with spec key names (QuadraticCost names them Q, R, N)."""
    for name, M, shape in (("Q", d.Q, (n, n)), ("R", d.R, (m, m)), ("N", d.N, (n, m))):
        if M is not None and M.shape != shape:
            raise DimensionError(f"expected shape {shape} but found {M.shape}", key=f"design.{name}")
