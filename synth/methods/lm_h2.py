"""``method = "lm-h2"``: Lyapunov-Metzler switched H2 state feedback (seed 002, section 3),
continuous (Theorem 1) or sampled (Theorems 2-3), with the Metzler matrix taken from a grid
(``[design.grid]``) or a search (``[design.search]``; the default for three modes or more).

On one plant (``model = "linear"`` or a built-in) every mode shares ``(A, B)``; on a switched
plant (``model = "switched"``) mode ``i`` is ``[[plant.modes]]`` number ``i`` with its own
``(A_i, B_i)`` and output ``[[design.outputs]]`` number ``i``; without ``B`` the switching rule
alone stabilizes it and the outputs have ``E`` only (Geromel and Colaneri 2006).  On a network
(``model = "network"``) lm-h2 is its own registered method, :mod:`synth.methods.network`, which
uses this module's search, grid and artifact helpers."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from synth import spec_fields as sf
from synth.certificates import LyapunovMetzlerCertificate
from synth.errors import SpecError
from synth.linear import SwitchedModel
from synth.methods.base import Entries, Method, SpecContext, SwitchingPlots, state_feedback_run
from synth.methods.common import (
    DISCOUNT_SCHEMA,
    PER_MODE_SCHEMA,
    cross_check_entry,
    design_x0,
    discount_factor,
    gain_lines,
    mat,
    matrix_str,
    search_lines,
)
from synth.methods.registry import register

#: The formulations of the LMIs (:mod:`synth.problems.lyapunov_metzler`) a spec may ask for.
FORMULATIONS = ("compact", "printed")
#: How Metzler matrices are evaluated (:mod:`synth.synthesis.grid`).
EVALUATORS = ("riccati", "sdp")
#: Keys of ``[design.search]``.
SEARCH_KEYS = {"budget", "starts", "seed", "tol", "batch", "max"}


@dataclass(frozen=True)
class OutputSpec:
    """One ``[[design.outputs]]`` table: ``z_i = E_i x + F_i u`` (``F`` ``None``: not given, which
    only a switched plant without input may do)."""

    E: np.ndarray
    F: np.ndarray | None


@dataclass(frozen=True)
class LMH2Spec:
    """``[design]`` of ``method = "lm-h2"``."""

    method: str
    x0: np.ndarray
    outputs: tuple[OutputSpec, ...]
    grid_step: float | None
    grid_max: float | None = None
    formulation: str = "compact"
    evaluator: str = "riccati"
    #: ``[design.search]`` as given (``None``: a grid), with defaults filled in by the library.
    search: dict[str, Any] | None = None
    #: ``cross_check = true``: also solve the SDP of the objective mode at the chosen point.
    cross_check: bool = False
    #: ``metzler = [[...]]``: the Metzler (transition) matrix given, no grid and no search: the
    #: coupled-Riccati design of a Markov-jump system at that ``Pi``.
    metzler: np.ndarray | None = None
    #: ``switching = "argmin"`` (seed 002) or ``"hysteresis"`` (the budgeted rule with memory of
    #: :class:`synth.controllers.state_feedback.BudgetedSwitchedFeedback`, ``hysteresis = eta``).
    switching: str = "argmin"
    hysteresis: float | None = None
    #: ``discount = beta``: the discounted cost ``sum_k beta^k |z_k|^2`` (a plant given in discrete time).
    discount: float = 1.0


#: ``[design] switching``: the argmin rule of seed 002, or the budgeted rule with hysteresis.
SWITCHING_RULES = ("argmin", "hysteresis")
#: ``[design] hysteresis`` when not given: the current mode is kept while its ``x'P x`` is at most
#: twice the smallest (and within the budget).
DEFAULT_HYSTERESIS = 1.0


#: The ``$defs`` of lm-h2's result entries (:attr:`Method.schema_defs`): the searched grid, the search,
#: a Metzler matrix's status and evaluator.
LM_H2_SCHEMA_DEFS = {
    "grid": {
        "title": "the searched Metzler grid (lm-h2)",
        "type": "object",
        "required": ["step", "max", "cost", "best"],
        "properties": {
            "step": {"description": "the grid step", "type": "number", "exclusiveMinimum": 0},
            "max": {
                "description": "the largest rate in continuous time (null in discrete time)",
                "type": ["number", "null"],
                "exclusiveMinimum": 0,
            },
        },
        "if": {"required": ["modes"]},
        "then": {
            "$comment": "three or more modes: the grid is a list of Metzler matrices",
            "required": ["modes", "points"],
            "properties": {
                "modes": {"description": "the number of modes N (3 or more)", "type": "integer", "minimum": 3},
                "points": {"description": "the Metzler matrices of the grid", "$ref": "#/$defs/matrices"},
                "cost": {
                    "description": "the guaranteed cost at each point (null: none certified)",
                    "type": "array",
                    "items": {"$ref": "#/$defs/cost"},
                },
                "status": {
                    "description": "per point: feasible, infeasible or unresolved",
                    "type": "array",
                    "items": {"$ref": "#/$defs/point_status"},
                },
                "evaluator": {
                    "description": "per point: riccati or sdp",
                    "type": "array",
                    "items": {"$ref": "#/$defs/point_evaluator"},
                },
                "cost_by_mode": {
                    "description": "x0' P_i x0 of every mode at each point (the guarantee is their minimum)",
                    "type": "array",
                    "items": {"type": "array", "items": {"$ref": "#/$defs/cost"}},
                },
                "best": {
                    "description": "the chosen point (null: nothing certified)",
                    "type": ["object", "null"],
                    "required": ["index", "metzler"],
                    "properties": {
                        "index": {"description": "its index (from 0)", "type": "integer", "minimum": 0},
                        "metzler": {"description": "the chosen Metzler matrix", "$ref": "#/$defs/matrix"},
                    },
                },
            },
        },
        "else": {
            "$comment": "two modes: cost[a][b] at p[a], q[b]",
            "required": ["p", "q"],
            "properties": {
                "p": {
                    "description": "the p axis of eq. (77)",
                    "type": "array",
                    "minItems": 1,
                    "items": {"type": "number", "minimum": 0},
                },
                "q": {
                    "description": "the q axis of eq. (77)",
                    "type": "array",
                    "minItems": 1,
                    "items": {"type": "number", "minimum": 0},
                },
                "cost": {
                    "description": "cost[a][b] at p[a], q[b] (null: none certified)",
                    "type": "array",
                    "minItems": 1,
                    "items": {"type": "array", "minItems": 1, "items": {"$ref": "#/$defs/cost"}},
                },
                "cost_by_mode": {
                    "description": "x0' P_i x0 of every mode at each point (the guarantee is their minimum)",
                    "type": "array",
                    "items": {"type": "array", "items": {"type": "array", "items": {"$ref": "#/$defs/cost"}}},
                },
                "status": {
                    "description": "status[a][b]: feasible, infeasible or unresolved",
                    "type": "array",
                    "items": {"type": "array", "items": {"$ref": "#/$defs/point_status"}},
                },
                "evaluator": {
                    "description": "evaluator[a][b]: riccati or sdp",
                    "type": "array",
                    "items": {"type": "array", "items": {"$ref": "#/$defs/point_evaluator"}},
                },
                "best": {
                    "description": "the chosen point (null: nothing certified)",
                    "type": ["object", "null"],
                    "required": ["p", "q"],
                    "properties": {
                        "p": {"description": "p of the chosen point", "type": "number", "minimum": 0},
                        "q": {"description": "q of the chosen point", "type": "number", "minimum": 0},
                    },
                },
            },
        },
    },
    "point_status": {
        "title": "a Metzler matrix: feasible (certified), infeasible (a certificate) or unresolved (neither)",
        "enum": ["feasible", "infeasible", "unresolved"],
    },
    "point_evaluator": {"title": "what decided a Metzler matrix", "enum": ["riccati", "sdp"]},
    "search": {
        "title": "the Metzler search (lm-h2 with [design.search]): every evaluated matrix, in order",
        "type": "object",
        "required": ["evaluations", "solves", "stopped", "budget", "best"],
        "properties": {
            "evaluations": {
                "description": "every evaluated Metzler matrix, in order",
                "type": "array",
                "items": {
                    "type": "object",
                    "required": ["metzler", "cost", "status"],
                    "properties": {
                        "metzler": {"description": "the evaluated Metzler matrix", "$ref": "#/$defs/matrix"},
                        "cost": {"description": "its guaranteed cost (null: none certified)", "$ref": "#/$defs/cost"},
                        "cost_by_mode": {
                            "description": "x0' P_i x0 of every mode",
                            "type": "array",
                            "items": {"$ref": "#/$defs/cost"},
                        },
                        "status": {
                            "description": "feasible, infeasible or unresolved",
                            "$ref": "#/$defs/point_status",
                        },
                        "evaluator": {"description": "riccati or sdp", "$ref": "#/$defs/point_evaluator"},
                        "fallback": {
                            "description": "the Riccati iteration left it undecided and the SDPs were solved",
                            "type": "boolean",
                        },
                        "phase": {"description": "cover, edge or descent", "enum": ["cover", "edge", "descent"]},
                    },
                },
            },
            "solves": {"description": "SDP solves", "type": "integer", "minimum": 0},
            "stopped": {
                "description": "why the search stopped",
                "enum": ["budget", "converged", "no feasible point"],
            },
            "budget": {"description": "the evaluation budget", "type": "integer", "minimum": 1},
            "descents": {"description": "descents run", "type": "integer", "minimum": 0},
            "pruned": {
                "description": "candidates a necessary condition rejected without a solve",
                "type": "array",
                "items": {
                    "type": "object",
                    "required": ["metzler", "reason"],
                    "properties": {
                        "metzler": {"description": "the rejected Metzler matrix", "$ref": "#/$defs/matrix"},
                        "reason": {"description": "the necessary condition that failed", "type": "string"},
                    },
                },
            },
            "best": {
                "description": "the chosen point (null: nothing certified)",
                "type": ["object", "null"],
                "required": ["index", "metzler"],
                "properties": {
                    "index": {"description": "index into evaluations", "type": "integer", "minimum": 0},
                    "metzler": {"description": "the chosen Metzler matrix", "$ref": "#/$defs/matrix"},
                },
            },
            "modes": {"description": "the number of modes N", "type": "integer", "minimum": 2},
            "max": {
                "description": "the largest rate in continuous time (null in discrete time)",
                "type": ["number", "null"],
                "exclusiveMinimum": 0,
            },
            "on_lattice": {
                "description": "whether the chosen matrix lies on the reference grid",
                "type": ["boolean", "null"],
            },
            "reference_step": {"description": "the reference grid's step", "type": "number", "exclusiveMinimum": 0},
        },
    },
}
#: The keys lm-h2's artifacts add to the common objects (:attr:`Method.schema_properties`).
LM_H2_SCHEMA_PROPERTIES = {
    "": {
        "grid": {"description": "the searched Metzler grid (lm-h2)", "$ref": "#/$defs/grid"},
        "search": {"description": "the Metzler search (lm-h2)", "$ref": "#/$defs/search"},
    },
    "design": {
        "metzler": {
            "description": "lm-h2: the Metzler (transition) matrix given in the spec, pi_ji = metzler[j][i]; no "
                           "grid or search",
            "$ref": "#/$defs/matrix",
        },
        "outputs": {
            "description": "lm-h2: one continuous-time output z_i = E x + F u per mode",
            "type": "array",
            "minItems": 2,
            "items": {
                "title": "a continuous-time output {E, F}: z = E x + F u (a plant without input: F has empty rows)",
                "type": "object",
                "required": ["E", "F"],
                "properties": {
                    "E": {"description": "z = E x + F u: on the state", "$ref": "#/$defs/matrix"},
                    "F": {"description": "z = E x + F u: on the input", "$ref": "#/$defs/input_matrix"},
                },
            },
        },
        "grid": {
            "description": "the [design.grid] options as used",
            "type": "object",
            "required": ["step", "max"],
            "properties": {
                "step": {"description": "the Metzler grid step", "type": "number", "exclusiveMinimum": 0},
                "max": {
                    "description": "the largest rate in continuous time (null in discrete time)",
                    "type": ["number", "null"],
                    "exclusiveMinimum": 0,
                },
            },
        },
        "search": {
            "title": "the [design.search] options as used (lm-h2)",
            "type": "object",
            "required": ["budget", "max"],
            "properties": {
                "budget": {"description": "the evaluation budget", "type": "integer", "minimum": 1},
                "starts": {
                    "description": "descents started (null: the default)",
                    "type": ["integer", "null"],
                    "minimum": 0,
                },
                "seed": {"description": "the random seed", "type": "integer", "minimum": 0},
                "tol": {
                    "description": "relative improvement that stops a descent",
                    "type": "number",
                    "exclusiveMinimum": 0,
                    "exclusiveMaximum": 1,
                },
                "batch": {
                    "description": "evaluations solved together (null: the default)",
                    "type": ["integer", "null"],
                    "minimum": 1,
                },
                "max": {
                    "description": "the largest rate in continuous time (null in discrete time)",
                    "type": ["number", "null"],
                    "exclusiveMinimum": 0,
                },
            },
        },
        "formulation": {"description": "compact or printed LMIs", "enum": ["compact", "printed"]},
        "evaluator": {"description": "riccati or sdp: what evaluates a Metzler matrix", "enum": ["riccati", "sdp"]},
        "discount": DISCOUNT_SCHEMA,
    },
    "costs": {"per_mode": PER_MODE_SCHEMA},
    "certificates": LyapunovMetzlerCertificate.JSON_SCHEMA["properties"],
    "extra": {
        "formulation": {"description": "as design.formulation"},
        "evaluator": {"description": "as design.evaluator"},
        "margin": {"description": "as certificates.margin"},
        "margin_rate": {"description": "as certificates.margin_rate"},
        "solver_path": {"description": "how the SDP solves reached the solver: direct, or cvxpy (reason)"},
        **{key: {"description": f"wall time [s] of {what}"} for key, what in (
            ("grid_time_s", "the grid"), ("solver_time_s", "its SDP solves"), ("compile_time_s", "building the SDPs"),
            ("search_time_s", "the search"), ("total_time_s", "the whole design"))},
        "grid_points": {"description": "the grid's points in all"},
        "feasible_points": {"description": "points certified"},
        "inaccurate_points": {"description": "points solved inaccurately"},
        "unresolved_points": {"description": "points (a search: evaluations) neither certified nor refuted"},
        "given_metzler": {"description": "true: a given Metzler matrix (design.metzler)"},
        "evaluations": {"description": "Metzler matrices evaluated (a search)"},
        "solves": {"description": "SDP solves"},
        "sdp_fallbacks": {"description": "Riccati points handed to the SDP"},
        "solver_errors": {"description": "solver failures"},
        "rejected_solutions": {"description": "solutions the a-posteriori check rejected"},
        "refined_solutions": {"description": "solutions refined"},
        "jobs": {"description": "worker processes"},
        "backend": {"description": "the parallel backend (in-process, ...)"},
        "objective_mode": {"description": "as certificates.objective_mode"},
        "best_status": {"description": "the final solve's status"},
        "best_refined": {"description": "whether the final solve was refined"},
    },
}


class LMH2(SwitchingPlots, Method):
    name = "lm-h2"
    schema_defs = LM_H2_SCHEMA_DEFS
    schema_properties = LM_H2_SCHEMA_PROPERTIES
    artifact_schema = {
        "$comment": "the Metzler matrix comes from a grid, from a search, or is given (design.metzler): one of "
                    "the three",
        "if": {"required": ["search"]},
        "then": {"not": {"required": ["grid"]}, "properties": {"design": {"required": ["search"]}}},
        "else": {
            "if": {"properties": {"design": {"required": ["metzler"]}}, "required": ["design"]},
            "then": {"not": {"required": ["grid"]}},
            "else": {"required": ["grid"], "properties": {"design": {"required": ["grid"]}}},
        },
        "properties": {
            "controller": {"$ref": "#/$defs/gain_controller", "required": ["lyapunov", "metzler", "switching"]},
            "costs": {"required": ["per_mode"]},
            "x0": {"$ref": "#/$defs/vector"},
            "design": {"properties": {"method": {"const": "lm-h2"}}},
        },
        "allOf": [
            {
                "$comment": "a network (several plants on one channel) takes its costs from its members: no "
                            "design.outputs; its modes are in discretization.modes",
                "if": {"required": ["network"]},
                "then": {
                    "required": ["discretization"],
                    "properties": {
                        "sampling_period": {"type": "number"},
                        "plant": {"required": ["members"], "properties": {"model": {"const": "network"}}},
                        "discretization": {"required": ["modes"]},
                        "costs": {"required": ["round_robin", "dedicated", "best_periodic", "relaxed_dp"]},
                        "network": {"required": ["members", "round_robin", "dedicated"]},
                    },
                },
                "else": {"properties": {"design": {"required": ["outputs"]}}},
            },
            {
                "if": {"properties": {"sampling_period": {"type": "number"}}, "required": ["sampling_period"],
                       "not": {"required": ["network"]}},
                "then": {"properties": {"discretization": {"required": ["outputs"],
                                                           "properties": {"outputs": {"minItems": 2}}}}},
            },
            {
                "if": {"properties": {"status": {"const": "optimal"}}, "required": ["status"]},
                "then": {"properties": {"costs": {"properties": {"guaranteed": {"type": "number"}}}}},
            },
        ],
    }
    summary = "switched H2 state feedback by the Lyapunov-Metzler inequalities (seed 002)"
    keys = frozenset({"method", "x0", "outputs", "grid", "search", "formulation", "evaluator", "cross_check",
                      "metzler", "switching", "hysteresis", "discount"})
    kinds = ("single", "switched")
    #: re-derived and compared by the rows of :func:`synth.checks.switched.switched_checks` (the grid
    #: costs only up to a sample on big grids, so they stay listed)
    rechecked = frozenset({"costs", "certificates.closed_loop_spectral_radius",
                           "certificates.closed_loop_spectral_abscissa"})

    def parse(self, table: dict[str, Any], ctx: SpecContext) -> LMH2Spec:
        cross = sf.boolean(table.get("cross_check", False), "design.cross_check")
        rule = sf.string(table.get("switching", "argmin"), "design.switching", SWITCHING_RULES)
        eta = None
        if rule == "hysteresis":
            if not ctx.time.discrete:
                raise SpecError("the hysteresis rule acts at sampling instants (its budget loses each sample's "
                                "cost): give [sampling] period, or a plant in discrete time", key="design.switching")
            eta = sf.number(table.get("hysteresis", DEFAULT_HYSTERESIS), "design.hysteresis", nonnegative=True)
        elif "hysteresis" in table:
            raise SpecError('hysteresis applies to switching = "hysteresis"', key="design.hysteresis")
        beta = discount_factor(table)
        if beta != 1.0 and not ctx.time.is_given:
            raise SpecError("a discount factor needs a plant given in discrete time ([plant] discrete = true; "
                            "not a network)", key="design.discount")
        section = self._parse(table, ctx)
        return replace(section, cross_check=cross, switching=rule, hysteresis=eta, discount=beta)

    def _parse(self, table: dict[str, Any], ctx: SpecContext) -> LMH2Spec:
        x0 = sf.vector(sf.required(table, "x0", "design",
                                   'method "lm-h2" needs the initial state x0 (the H of the H2 problem)'),
                       "design.x0")
        outs = sf.tables(sf.required(table, "outputs", "design",
                                     'method "lm-h2" needs one [[design.outputs]] table per mode'),
                         "design.outputs")
        if len(outs) < 2:
            raise SpecError(f"expected at least 2 outputs (one per mode) but found {len(outs)}",
                            key="design.outputs")
        switched = ctx.kind == "switched"
        if switched and len(outs) != ctx.modes:
            raise SpecError(f"expected one [[design.outputs]] table per mode of the switched plant: {ctx.modes} "
                            f"(as [[plant.modes]]) but found {len(outs)}", key="design.outputs")
        outputs = []
        for i, o in enumerate(outs):
            where = f"design.outputs[{i}]"
            sf.check_keys(o, {"E", "F"}, where)
            why = "each output needs E and F (z = E x + F u)"
            E = sf.matrix(sf.required(o, "E", where, why), f"{where}.E")
            # a switched plant without input has outputs z = E x (its solve checks F against B)
            F = None if switched and "F" not in o else sf.matrix(sf.required(o, "F", where, why), f"{where}.F")
            if F is not None and F.shape[0] != E.shape[0]:
                raise SpecError(f"expected {E.shape[0]} rows (as E) but found {F.shape[0]}", key=f"{where}.F")
            outputs.append(OutputSpec(E, F))
        formulation = sf.string(table.get("formulation", "compact"), "design.formulation", FORMULATIONS)
        evaluator = sf.string(table.get("evaluator", "riccati"), "design.evaluator", EVALUATORS)
        if "grid" in table and "search" in table:
            raise SpecError("expected [design.grid] or [design.search], not both", key="design.search")
        if "metzler" in table:
            if "grid" in table or "search" in table:
                raise SpecError("a given Metzler matrix is the design's point: remove [design.grid] / "
                                "[design.search]", key="design.metzler")
            Pi = sf.matrix(table["metzler"], "design.metzler", shape=(len(outputs), len(outputs)))
            return LMH2Spec(method=self.name, x0=x0, outputs=tuple(outputs), grid_step=None,
                            formulation=formulation, evaluator=evaluator, metzler=Pi)
        if "search" in table:
            return LMH2Spec(method=self.name, x0=x0, outputs=tuple(outputs), grid_step=None,
                            formulation=formulation, evaluator=evaluator, search=parse_search(table["search"], ctx))
        if "grid" not in table:
            if len(outputs) >= 3:  # the search is the default for three modes or more
                return LMH2Spec(method=self.name, x0=x0, outputs=tuple(outputs), grid_step=None,
                                formulation=formulation, evaluator=evaluator, search=parse_search({}, ctx))
            raise SpecError("missing table [design.grid] with the Metzler grid step (or [design.search])",
                            key="design.grid")
        g = sf.table(table["grid"], "design.grid")
        sf.check_keys(g, {"step", "max"}, "design.grid")
        step = sf.number(sf.required(g, "step", "design.grid", "the grid step"), "design.grid.step")
        gmax = None
        if not ctx.time.discrete:
            gmax = sf.number(sf.required(g, "max", "design.grid", "a continuous-time Metzler grid needs its "
                                         "maximum rate"), "design.grid.max", positive=True)
            if not (0 < step <= gmax):
                raise SpecError(f"expected 0 < step <= max = {gmax}, found {step}", key="design.grid.step")
        else:
            if "max" in g:
                raise SpecError("a discrete-time Metzler grid spans [0, 1]; max applies only to continuous time",
                                key="design.grid.max")
            if not (0 < step <= 1):
                raise SpecError(f"expected a step in (0, 1], found {step}", key="design.grid.step")
        return LMH2Spec(method=self.name, x0=x0, outputs=tuple(outputs), grid_step=step, grid_max=gmax,
                        formulation=formulation, evaluator=evaluator)

    def solve(self, section: LMH2Spec, plant, *, period):
        from synth.synthesis.lm_h2 import lm_h2
        from synth.synthesis.search import SearchOptions

        model = plant.model
        n, m = model.n, model.m
        switched = isinstance(model, SwitchedModel)
        x0 = design_x0(section.x0, n, nonzero=True)
        outputs = []
        for i, o in enumerate(section.outputs):
            where = f"design.outputs[{i}]"
            E = sf.matrix(o.E, f"{where}.E", shape=(None, n))
            if m == 0 and o.F is not None:
                raise SpecError("the plant has no input (no B in [[plant.modes]]: the switching rule alone "
                                "controls it), so its outputs are z = E x: remove F", key=f"{where}.F")
            if o.F is None and m:
                raise SpecError("missing key: each output needs E and F (z = E x + F u)", key=f"{where}.F")
            F = np.zeros((E.shape[0], 0)) if m == 0 else sf.matrix(o.F, f"{where}.F", shape=(E.shape[0], m))
            outputs.append((E, F))
        plant_keys = {"A": "plant.modes", "B": "plant.modes"} if switched else {"A": "plant.A", "B": "plant.B"}
        keys = {"outputs": "design.outputs", "x0": "design.x0", "step": "design.grid.step",
                "max": "design.search.max" if section.search is not None else "design.grid.max",
                "formulation": "design.formulation", "evaluator": "design.evaluator", "search": "design.search",
                "model": "plant", "period": "sampling.period", "metzler": "design.metzler", "Pi": "design.metzler",
                "discount": "design.discount", **plant_keys}
        search = None
        vmax = section.grid_max
        if section.search is not None:
            opts = {k: v for k, v in section.search.items() if k != "max"}
            search = SearchOptions(**opts)
            vmax = section.search.get("max")
        with sf.spec_keys(keys, default="design"):
            return lm_h2(model, outputs, x0, period=None if model.is_discrete else period, step=section.grid_step,
                         max=vmax, search=search, evaluator=section.evaluator, formulation=section.formulation,
                         cross_check=section.cross_check, metzler=section.metzler,
                         discount=section.discount, hysteresis=section.hysteresis)

    def entries(self, design) -> Entries:
        res = design.grid
        found = design.search
        ctrl = None
        certificates: dict[str, Any] = {}
        extra: dict[str, Any] = {"formulation": design.formulation, "evaluator": design.evaluator,
                                 "margin": design.margin, "margin_rate": design.margin_rate,
                                 "solver_path": design.solver_path}
        if res is None and found is None:
            extra["given_metzler"] = True
        elif res is not None:
            extra.update({
                "grid_time_s": res.wall_time, "solver_time_s": res.solve_time,
                "compile_time_s": res.compile_time, "grid_points": len(res.grid),
                "feasible_points": int(res.feasible.sum()), "inaccurate_points": int(res.inaccurate.sum()),
                "unresolved_points": int(np.sum(res.status == "unresolved")) if res.status is not None else None,
                "sdp_fallbacks": res.fallbacks, "solver_errors": res.solver_errors,
                "rejected_solutions": res.rejected, "refined_solutions": res.refined, "solves": res.solves,
                "jobs": res.jobs, "backend": res.backend})
        else:
            extra.update({"search_time_s": found.wall_time, "evaluations": len(found.evaluations),
                          "unresolved_points": sum(e.status == "unresolved" for e in found.evaluations),
                          "solves": found.solves, "jobs": found.jobs, "backend": found.backend})
        if design.controller is not None:
            # the argmin rule or the budgeted rule with memory (controller.rule), as the controller writes itself
            ctrl = {**design.controller.to_json(), "metzler": mat(design.metzler), "law": "u = u_eq - K (x - x_eq)"}
            # the certificate writes itself; a cross-check not run is said so in the spec's terms
            certificates = {**design.certificate.to_json(), "cross_check": cross_check_entry(design.cross_check)}
            extra.update(objective_mode=design.objective_mode, best_status=design.best_status,
                         best_refined=design.best_refined)
        extra["total_time_s"] = design.total_time
        dsec: dict[str, Any] = {"outputs": [{"E": mat(E), "F": mat(F)} for E, F in design.outputs]}
        if design.given_metzler is not None:
            dsec["metzler"] = mat(design.given_metzler)
        elif res is not None:
            dsec["grid"] = {"step": res.grid.step, "max": res.grid.max}
        else:
            o = found.options
            dsec["search"] = {"budget": found.budget, "starts": o.starts, "seed": o.seed, "tol": o.tol,
                              "batch": o.batch, "max": found.max}
        dsec["formulation"] = design.formulation
        dsec["evaluator"] = design.evaluator
        if design.discount != 1.0:
            dsec["discount"] = design.discount
        return Entries(
            controller=ctrl,
            costs={"guaranteed": design.guaranteed, "per_mode": [None if v is None else float(v)
                                                                 for v in design.per_mode]},
            design=dsec,
            certificates=certificates,
            # a sampled design's factors of the sampled costs; a plant given in discrete time: its own outputs
            outputs=[{"Ed": mat(E), "Fd": mat(F)} for E, F in design.factors] if design.time.discrete else None,
            grid=None if res is None else grid_entry(res),
            search=None if found is None else search_entry(found),
            extra=extra,
        )

    def verify(self, rb):
        from synth.checks.switched import switched_checks

        return switched_checks(rb)

    def summary_lines(self, art: dict[str, Any]) -> list[str]:
        ctrl = art.get("controller")
        lines = []
        if ctrl and all(K == [] for K in ctrl["gains"]):
            lines.append(f"no input: the switching rule alone acts ({len(ctrl['gains'])} modes, no gains)")
        elif ctrl:
            lines = gain_lines(ctrl)
        if ctrl:
            lines.append(f"Pi = {matrix_str(ctrl['metzler'])}")
        costs = art.get("costs") or {}
        if costs.get("guaranteed") is not None:
            beta = (art.get("design") or {}).get("discount")
            lines.append(f"guaranteed cost = {costs['guaranteed']:.8g}"  # enough digits to compare runs
                         + (f"   (discounted: sum_k {beta:g}^k |z_k|^2)" if beta is not None else ""))
        if costs.get("per_mode"):
            lines.append("single-mode costs = " + ", ".join(
                "none (no stabilizing solution)" if c is None else f"{c:.8g}" for c in costs["per_mode"]))
        lines += closed_loop_lines(art.get("certificates") or {})
        return lines + search_lines(art)

    def run(self, rb, *, x0, t_final, saturation, linear):
        if not isinstance(rb.model, SwitchedModel):
            return super().run(rb, x0=x0, t_final=t_final, saturation=saturation, linear=linear)
        from synth.checks.switched import switched_plant_run

        # each mode with its own plant, as synth verify runs it (t_final None: until it has settled)
        tr, _ = switched_plant_run(rb, x0 - rb.x_eq, t_final=t_final, saturation=saturation)
        return state_feedback_run(rb, tr, "discrete-time switched model" if rb.time.is_given
                                  else "switched linear model")

    def plot_trajectories(self, rb, path, *, t_final, nonlinear, window, name):
        """The switched design against each mode's single-mode design (seed 002, Figure 9)."""
        from synth.checks.switched import switched_vs_single_of
        from synth.plot import axis_labels, plot_switched_vs_single

        t_final = t_final or (rb.art.get("simulation") or {}).get("t_final") or 10.0
        nonlinear = nonlinear and rb.plant is not None
        trs = switched_vs_single_of(rb, t_final=t_final, nonlinear=nonlinear, period=1e-3)
        where = f"nonlinear {rb.art['plant']['model']}" if nonlinear else "linear model"
        states, inputs = axis_labels(rb.model, rb.plant)
        plot_switched_vs_single(trs, states, path, input_names=inputs, window=window,
                                title=f"{name}: switched vs single-mode H2 ({where})")
        return [f"  {label}: cost {tr.cost:.6g}, {tr.status}" for label, tr in trs.items()]



def closed_loop_lines(certificates: dict[str, Any]) -> list[str]:
    """``mode 2: unstable alone (spectral radius 1.31)``, one line per mode."""
    for key, what in (("closed_loop_spectral_radius", "spectral radius"),
                      ("closed_loop_spectral_abscissa", "spectral abscissa")):
        values = certificates.get(key)
        if values:
            alone = certificates.get("stable_alone") or [None] * len(values)
            return [f"mode {i + 1}: {'stable' if ok else 'unstable'} alone ({what} {v:.3g})"
                    for i, (v, ok) in enumerate(zip(values, alone))]
    return []


def grid_entry(res) -> dict[str, Any]:
    """The ``grid`` entry of a searched grid (:class:`synth.synthesis.grid.GridResult`)::

        N = 2:  {"p": [...], "q": [...], "cost": [[...]],        # cost[a][b] at p[a], q[b]
                 "cost_by_mode": [[[...]]], "best": {"p", "q"}, "step", "max"}
        N > 2:  {"points": [Pi, ...], "cost": [...], "cost_by_mode": [[...]],
                 "best": {"index", "metzler"}, "step", "max", "modes"}

    with ``None`` at infeasible points.
    """
    g = res.grid

    def num(c):
        return None if not np.isfinite(c) else float(c)

    by_mode = [[num(c) for c in row] for row in res.mode_costs]
    P = len(g)
    status = [str(v) for v in res.status] if res.status is not None else ["feasible" if np.isfinite(c) else
                                                                           "unresolved" for c in res.costs]
    by = [str(v) for v in res.evaluated_by] if res.evaluated_by is not None else [res.evaluator] * P
    out: dict[str, Any] = {"step": g.step, "max": g.max, "evaluator": by}
    if g.modes == 2:
        nq = len(g.q)
        rows = range(len(g.p))
        out.update({
            "p": [float(v) for v in g.p],
            "q": [float(v) for v in g.q],
            "cost": res.cost_table(),
            "cost_by_mode": [by_mode[a * nq:(a + 1) * nq] for a in rows],
            "status": [status[a * nq:(a + 1) * nq] for a in rows],
            "evaluator": [by[a * nq:(a + 1) * nq] for a in rows],
            "best": None if res.best is None else dict(zip(("p", "q"), res.best_pq)),
        })
    else:
        out.update({
            "modes": g.modes,
            "points": [Pi.tolist() for Pi in g.points],
            "cost": [num(c) for c in res.costs],
            "cost_by_mode": by_mode,
            "status": status,
            "best": None if res.best is None else {"index": res.best, "metzler": g.points[res.best].tolist()},
        })
    return out


def search_entry(found) -> dict[str, Any]:
    """The ``search`` entry of a Metzler search (:class:`synth.synthesis.search.SearchResult`)::

        {"evaluations": [{"metzler", "cost", "cost_by_mode", "status", "evaluator", "fallback",
                          "phase"}, ...],
         "solves", "stopped", "budget", "descents", "pruned": [{"metzler", "reason"}],
         "best": {"index", "metzler"} or null, "modes", "max", "on_lattice", "reference_step"}

    ``cost`` is ``None`` where nothing was certified.
    """
    from synth.synthesis import search as searchmod

    def num(c):
        return None if not np.isfinite(c) else float(c)

    evs = []
    for e, phase in zip(found.evaluations, found.phases):
        evs.append({"metzler": np.asarray(e.metzler, float).tolist(), "cost": num(e.cost),
                    "cost_by_mode": [num(c) for c in e.mode_costs], "status": e.status, "evaluator": e.evaluator,
                    "fallback": bool(e.fallback), "phase": phase})
    best = None
    if found.best is not None:
        best = {"index": found.best, "metzler": np.asarray(found.best_metzler, float).tolist()}
    step = searchmod.REFERENCE_STEP_TWO if found.modes == 2 else searchmod.REFERENCE_STEP
    step = step if found.discrete else step * float(found.max)
    return {"evaluations": evs, "solves": found.solves, "stopped": found.stopped, "budget": found.budget,
            "descents": found.descents,
            "pruned": [{"metzler": np.asarray(Pi, float).tolist(), "reason": why} for Pi, why in found.pruned],
            "best": best, "modes": found.modes, "max": found.max, "on_lattice": found.on_lattice(step),
            "reference_step": step}


def parse_search(value: Any, ctx: SpecContext) -> dict[str, Any]:
    """``[design.search]``: its keys checked (the library checks their ranges)."""
    t = sf.table(value, "design.search")
    sf.check_keys(t, SEARCH_KEYS, "design.search")
    out: dict[str, Any] = {}
    for k in ("budget", "starts", "batch"):
        if k in t:
            out[k] = sf.integer(t[k], f"design.search.{k}", minimum=0 if k == "starts" else 1)
    if "seed" in t:
        out["seed"] = sf.integer(t["seed"], "design.search.seed", minimum=0)
    if "tol" in t:
        tol = sf.number(t["tol"], "design.search.tol", positive=True)
        if tol >= 1:
            raise SpecError(f"expected a number in (0, 1), found {tol}", key="design.search.tol")
        out["tol"] = tol
    if ctx.time.discrete:
        if "max" in t:
            raise SpecError("a discrete-time search spans the simplices; max applies only to continuous time",
                            key="design.search.max")
    else:
        out["max"] = sf.number(sf.required(t, "max", "design.search", "a continuous-time search needs the "
                                           "largest rate"), "design.search.max", positive=True)
    return out


METHOD = LMH2()
register(METHOD)
