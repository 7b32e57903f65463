"""Rebuild what an artifact describes: models, plant, controller, initial state.

Everything here reads the artifact only (never the spec file), so an
artifact can be verified on another machine.  Malformed content raises
:class:`synth.errors.ArtifactError` naming the key (its JSON path).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from synth.controllers import codec
from synth.controllers.network import NetworkCoordinator
from synth.controllers.state_feedback import (
    BudgetedSwitchedFeedback,
    StateFeedback,
    SwitchedStateFeedback,
)
from synth.errors import ArgumentError, ArtifactError
from synth.linear import LinearModel, SwitchedModel, TimeBase, as_matrix, as_vector
from synth.plants import PLANTS, Plant, build_plant
from synth.sampling import QuadraticCost, discretize


@dataclass(frozen=True, eq=False)
class Rebuilt:
    """An artifact turned back into objects."""

    art: dict[str, Any]
    #: The plant (continuous, or given in discrete time): one model, or a switched one (``model.modes``).
    model: LinearModel | SwitchedModel
    #: What the design ran on: ``model``, or its exact discretization (mode by mode when switched).
    design_model: LinearModel | SwitchedModel
    plant: Plant | None
    x_eq: np.ndarray
    u_eq: np.ndarray
    controller: StateFeedback | SwitchedStateFeedback | None
    x0: np.ndarray
    sampled_costs: tuple[QuadraticCost, ...]

    @property
    def time(self) -> TimeBase:
        """Continuous, sampled with ``sampling_period`` (``time.period``), or given in discrete time
        (``model.discrete``: nothing was sampled, ``time.step`` is :data:`~synth.linear.DISCRETE_STEP`)."""
        return TimeBase.of(self.model, self.design_model)


def _get(d: dict, key: str, where: str):
    if not isinstance(d, dict) or key not in d:
        raise ArtifactError("missing key in the artifact", key=f"{where}.{key}" if where else key)
    return d[key]


def rebuild(art: dict[str, Any]) -> Rebuilt:
    """Turn a loaded artifact into models, plant and controller.

    The controller is rebuilt by its type (``controller.type``, inferred from the keys in an
    artifact without it: :mod:`synth.controllers.codec`), by the code that wrote it; a law
    given by its gains (pid, pfl, sida-pbc) is left to its method (``controller`` is then
    ``None``).

    Raises
    ------
    ArtifactError
        Naming the key of malformed content.
    """
    try:
        return _rebuild(art)
    except ArgumentError as exc:
        raise ArtifactError(exc.detail, key=exc.argument) from None


def _rebuild(art: dict[str, Any]) -> Rebuilt:
    for key in ("method", "status", "model", "controller", "sampling_period", "plant"):
        _get(art, key, "")
    if "network" in art:
        raise ArtifactError("a network of plants on one channel: its gains act on the augmented state; rebuild it "
                            "with synth.checks.network.rebuild_network", key="network")
    mdl = art["model"]
    A = as_matrix(_get(mdl, "A", "model"), "model.A")
    B = as_matrix(_get(mdl, "B", "model"), "model.B", shape=(A.shape[0], None))
    names = {}
    if isinstance(mdl.get("state_names"), list) and len(mdl["state_names"]) == A.shape[0]:
        names["state_names"] = tuple(mdl["state_names"])
    if isinstance(mdl.get("input_names"), list) and len(mdl["input_names"]) == B.shape[1]:
        names["input_names"] = tuple(mdl["input_names"])
    discrete = mdl.get("discrete", False) is True
    step = TimeBase.given().step if discrete else None
    if "modes" in mdl:
        model = _switched_model(mdl, A, B, step, names)
    else:
        model = LinearModel(A, B, step, **names)
    T = art["sampling_period"]
    if T is not None:
        if isinstance(T, bool) or not isinstance(T, (int, float)) or T <= 0:
            raise ArtifactError(f"expected a period > 0 or null, found {T!r}", key="sampling_period")
        if discrete:
            raise ArtifactError("a plant given in discrete time (model.discrete) has no sampling period",
                                key="sampling_period")
        dmodel = discretize(model, T)
    else:
        dmodel = model
    sampled: tuple[QuadraticCost, ...] = ()
    if (T is not None or discrete) and "outputs" in (art.get("discretization") or {"outputs": None}):
        disc = _get(art, "discretization", "")
        outs = _get(disc, "outputs", "discretization")
        costs = []
        for i, o in enumerate(outs):
            Ed = as_matrix(_get(o, "Ed", f"discretization.outputs[{i}]"), f"discretization.outputs[{i}].Ed",
                           shape=(None, model.n))
            Fd = as_matrix(_get(o, "Fd", f"discretization.outputs[{i}]"), f"discretization.outputs[{i}].Fd",
                           shape=(Ed.shape[0], model.m))
            costs.append(QuadraticCost.from_output(Ed, Fd))
        sampled = tuple(costs)
    pl = art["plant"]
    plant = None
    x_eq = np.zeros(model.n)
    u_eq = np.zeros(model.m)
    if isinstance(pl, dict) and pl.get("model") in PLANTS:
        plant = build_plant(pl["model"], pl.get("param_set"), pl.get("params") or {})
        op = pl.get("operating_point") or {}
        if "x" in op:
            x_eq = as_vector(op["x"], "plant.operating_point.x", length=model.n)
        if "u" in op:
            u_eq = as_vector(op["u"], "plant.operating_point.u", length=model.m)
    x0 = _initial_state(art, model.n, plant)
    return Rebuilt(art, model, dmodel, plant, x_eq, u_eq, _controller(art, model, sampled), x0, sampled)


def _controller(art: dict[str, Any], model, sampled) -> StateFeedback | SwitchedStateFeedback | None:
    """``controller`` by its type (:func:`synth.controllers.codec.controller_type`): the state-feedback
    laws are rebuilt here, a law given by its gains (no ``gains``: pid, pfl, sida-pbc) by its method."""
    c = art["controller"]
    if c is None:
        return None
    if not isinstance(c, dict):
        raise ArtifactError(f"expected an object, found {c!r:.60}", key="controller")
    try:
        kind = codec.controller_type(c)
        if kind not in codec.GAIN_TYPES:
            return None
        if kind == NetworkCoordinator.TAG:
            raise ArtifactError("a network coordinator acts on the augmented state of a network (the artifact has "
                                "no network entry)", key="controller.type")
        context: dict[str, Any] = {"n": model.n, "m": model.m}
        if kind == BudgetedSwitchedFeedback.TAG:
            context["outputs"] = _rule_outputs(art, sampled, model)
            gains = c.get("gains")
            if isinstance(gains, list) and len(gains) != len(context["outputs"]):
                raise ArtifactError(f"expected one output per mode ({len(gains)}), found {len(context['outputs'])}",
                                    key="controller.rule")
        return codec.from_json(c, **context)
    except ArgumentError as exc:
        raise ArtifactError(exc.detail, key=f"controller.{exc.argument}") from None


def _rule_outputs(art: dict[str, Any], sampled, model) -> list[tuple[np.ndarray, np.ndarray]]:
    """The per-sample costs ``(E_i, F_i)`` the budgeted rule spends: the sampled costs' factors (a plant
    given in discrete time: its outputs as given)."""
    if sampled:
        return [c.factor() for c in sampled]
    return [(as_matrix(o["E"], f"design.outputs[{i}].E", shape=(None, model.n)),
             as_matrix(o["F"], f"design.outputs[{i}].F", shape=(None, model.m)))
            for i, o in enumerate(_get(_get(art, "design", ""), "outputs", "design"))]


def _switched_model(mdl: dict, A: np.ndarray, B: np.ndarray, step: float | None, names: dict) -> SwitchedModel:
    """``model.modes`` as a :class:`SwitchedModel`; ``model.A``, ``model.B`` must be its mode 1."""
    modes = mdl["modes"]
    if not isinstance(modes, list):
        raise ArtifactError("expected a list of modes {A, B}", key="model.modes")
    As, Bs = [], []
    for i, md in enumerate(modes):
        As.append(as_matrix(_get(md, "A", f"model.modes[{i}]"), f"model.modes[{i}].A", shape=A.shape))
        Bs.append(as_matrix(_get(md, "B", f"model.modes[{i}]"), f"model.modes[{i}].B", shape=B.shape))
    if As and not (np.array_equal(As[0], A) and np.array_equal(Bs[0], B)):
        raise ArtifactError("expected model.A, model.B to be mode 1 of model.modes", key="model.A")
    try:
        return SwitchedModel(tuple(As), tuple(Bs) if B.shape[1] else None, step, **names)
    except ArgumentError as exc:
        raise ArtifactError(exc.detail, key="model.modes") from None


def _initial_state(art: dict, n: int, plant: Plant | None) -> np.ndarray:
    sim = art.get("simulation") or {}
    if sim.get("x0") is not None:
        return as_vector(sim["x0"], "simulation.x0", length=n)
    if art.get("x0") is not None:
        return as_vector(art["x0"], "x0", length=n)
    return default_initial_state(n, plant)


def default_initial_state(n: int, plant: Plant | None) -> np.ndarray:
    """0.05 rad on the pendulum angle of a built-in plant; 0.1 on every state otherwise."""
    x0 = np.zeros(n)
    if plant is not None and type(plant).ANGLE_STATES:
        x0[type(plant).ANGLE_STATES[0]] = 0.05
    else:
        x0[:] = 0.1
    return x0
