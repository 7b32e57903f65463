"""``method = "lm-h2"`` on a network (``[plant] model = "network"``): several plants on one
channel, the switching rule as the coordinator (seed 002 section 4).

The spec side of :mod:`synth.synthesis.network_h2`, registered as its own method: the name
``lm-h2`` for the plant kind ``network``, the artifact's ``method_tag`` ``lm-h2/network``
(an artifact written before that tag is known by its ``network`` entry).  The members give
the costs and the initial state (``E``, ``F``, ``x0`` in each ``[[plant.members]]`` table), so
``[design]`` has neither ``x0`` nor ``[[design.outputs]]``; it has the Metzler grid (two members)
or search (the default for three or more), ``formulation`` and ``evaluator`` as for one plant.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from synth import spec_fields as sf
from synth import tolerances
from synth.certificates.network import NetworkCertificate
from synth.errors import SpecError
from synth.methods.base import Entries, Method, Run, SpecContext, SwitchingPlots
from synth.methods.common import cross_check_entry, discount_factor, mat, matrix_str, search_lines
from synth.methods.lm_h2 import (
    LM_H2_SCHEMA_DEFS,
    LM_H2_SCHEMA_PROPERTIES,
    LMH2,
    SWITCHING_RULES,
    grid_entry,
    parse_search,
    search_entry,
)
from synth.methods.registry import register

#: The formulations and evaluators a network spec may ask for (as for one plant).
FORMULATIONS = ("compact", "printed")
EVALUATORS = ("riccati", "sdp")
#: How many served members of the simulated coordinator the artifact lists (the schedule's head).
SCHEDULE_HEAD = 60


@dataclass(frozen=True)
class NetworkSection:
    """``[design]`` of ``method = "lm-h2"`` on a network (``x0``: none, it follows from the members)."""

    method: str
    grid_step: float | None
    search: dict[str, Any] | None
    formulation: str = "compact"
    evaluator: str = "riccati"
    x0: None = None
    #: ``cross_check = true``: also solve the SDP of the objective mode at the chosen point.
    cross_check: bool = False


def parse(name: str, table: dict[str, Any], ctx: SpecContext) -> NetworkSection:
    """The ``[design]`` table of lm-h2 on a network, but for ``cross_check`` (``[design.search]`` as
    :func:`synth.methods.lm_h2.parse_search` reads it)."""
    why = {"x0": "the initial state follows from the members (x0 in each [[plant.members]] table)",
           "outputs": "the costs follow from the members (E and F in each [[plant.members]] table)",
           "metzler": "a network's Metzler matrix is searched (a given one is for a single plant's modes)",
           "hysteresis": "a network's coordinator switches by the argmin rule (seed 002 section 4)"}
    for key, text in why.items():
        if key in table:
            raise SpecError(f"a network's [design] takes no {key}: {text}", key=f"design.{key}")
    formulation = sf.string(table.get("formulation", "compact"), "design.formulation", FORMULATIONS)
    evaluator = sf.string(table.get("evaluator", "riccati"), "design.evaluator", EVALUATORS)
    if "grid" in table and "search" in table:
        raise SpecError("expected [design.grid] or [design.search], not both", key="design.search")
    if "search" in table or ("grid" not in table and (ctx.modes or 0) >= 3):
        search = parse_search(table.get("search", {}), ctx)
        return NetworkSection(name, None, search, formulation, evaluator)
    if "grid" not in table:
        raise SpecError("missing table [design.grid] with the Metzler grid step (or [design.search]); two members "
                        "have no default", key="design.grid")
    g = sf.table(table["grid"], "design.grid")
    sf.check_keys(g, {"step", "max"}, "design.grid")
    if "max" in g:
        raise SpecError("a network is sampled: its Metzler grid spans [0, 1] and max applies only to continuous "
                        "time", key="design.grid.max")
    step = sf.number(sf.required(g, "step", "design.grid", "the grid step"), "design.grid.step")
    if not 0 < step <= 1:
        raise SpecError(f"expected a step in (0, 1], found {step}", key="design.grid.step")
    return NetworkSection(name, step, None, formulation, evaluator)


def solve(section: NetworkSection, plant, *, period: float | None):
    """The members (:class:`~synth.network.Member`, built with the plant), their network, the design."""
    from synth.network import network_model
    from synth.synthesis.network_h2 import network_h2
    from synth.synthesis.search import SearchOptions

    with sf.spec_keys({"members": "plant.members", "period": "sampling.period"}, default="plant"):
        net = network_model(plant.members, period)
    search = None if section.search is None else SearchOptions(**section.search)
    keys = {"step": "design.grid.step", "search": "design.search", "evaluator": "design.evaluator",
            "formulation": "design.formulation", "sampled": "plant.members", "x0": "plant.members",
            "period": "sampling.period", "costs": "plant.members", "network": "plant"}
    with sf.spec_keys(keys, default="design"):
        return network_h2(net, step=section.grid_step, search=search, evaluator=section.evaluator,
                          formulation=section.formulation, cross_check=section.cross_check)


def _num(v) -> float | None:
    return None if v is None or not np.isfinite(v) else float(v)


def _rollout_entry(refs) -> dict[str, Any] | None:
    """``costs.rollout``: the rollout coordinator on the best periodic schedule (``None`` without one)."""
    ro = refs.rollout
    if ro is None:
        return None
    st = refs.rollout_starts
    sim = refs.rollout_simulated
    return {"bound": _num(ro.bound), "simulated": None if sim is None else float(sim.cost), "steps": refs.steps,
            "base_schedule": list(ro.base.schedule), "base_cost": _num(ro.base_cost),
            "base_period": len(ro.base.schedule), "virtual_modes": len(ro.modes),
            "random_starts": None if st is None else {
                "count": st.count, "seed": st.seed, "worst_vs_base": st.worst_vs_base,
                "median_vs_base": st.median_vs_base, "below_base": st.below_base,
                "worst_vs_bound": st.worst_vs_bound, "max_tail": st.max_tail}}


def entries(design) -> Entries:
    """The artifact entries of a network design."""
    net = design.network
    refs = design.references
    rr, bp, dp = refs.round_robin, refs.best_periodic, refs.relaxed_dp
    dp_sim = refs.relaxed_dp_simulated
    costs = {
        "guaranteed": design.guaranteed,
        "per_mode": [_num(v) for v in design.per_mode],
        "round_robin": _num(rr.cost),
        "dedicated": float(refs.dedicated.total),
        "best_periodic": {"cost": _num(bp.cost), "schedule": None if bp.schedule is None else list(bp.schedule),
                          "max_length": refs.max_length, "budget": refs.budget,
                          "period": None if bp.schedule is None else len(bp.schedule),
                          "complete_length": bp.complete_length, "longest": bp.longest,
                          "considered": bp.considered, "solved": len(bp.evaluated) - bp.seeded,
                          "seeded": bp.seeded, "seed_source": refs.seed_source, "stopped_by": bp.stopped_by},
        "relaxed_dp": {"bound": _num(dp.bound), "simulated": None if dp_sim is None else float(dp_sim.cost),
                       "value": _num(dp.value), "status": dp.status, "virtual_modes": len(dp.modes),
                       "iterations": dp.iterations, "steps": refs.steps, "stopped_by": dp.stopped_by,
                       "max_set": dp.max_set},
        "rollout": _rollout_entry(refs),
    }
    members = [{"name": mem.name, "states": list(net.states[m]), "inputs": list(net.inputs[m]),
                "E": mat(mem.E), "F": mat(mem.F), "x0": mat(mem.x0)} for m, mem in enumerate(net.members)]
    network: dict[str, Any] = {
        "members": members,
        "round_robin": {"schedule": None if rr.schedule is None else list(rr.schedule),
                        "monodromy_radius": None if rr.solution is None else float(rr.solution.monodromy_radius),
                        "search": rr.method, "orders_tried": len(rr.evaluated), "stopped_by": rr.stopped_by},
        "dedicated": {"per_member": [float(c) for c in refs.dedicated.costs]},
        "state": "xi = [x_1 - x_eq_1; ...; x_M - x_eq_M; v_1(k-1); ...; v_M(k-1)]",
    }
    ctrl = None
    certificates: dict[str, Any] = {}
    if design.controller is not None:
        # the law acts on the augmented state: controller.switching is argmin_i xi' P_i xi
        ctrl = {**design.controller.to_json(), "metzler": mat(design.metzler),
                "law": "member i = argmin_i xi' P_i xi receives u_i = u_eq_i + w, w = -K_i xi; the others hold theirs"}
        # the certificate writes itself; a cross-check not run is said so in the spec's terms
        certificates = {**design.certificate.to_json(), "cross_check": cross_check_entry(design.cross_check)}
        network["modes"] = [{"member": net.members[i].name, "spectral_radius": float(r),
                             "stable_alone": "yes" if r < 1 else "no"} for i, r in enumerate(design.mode_radius)]
        sim = design.simulated
        served = np.bincount(np.asarray(sim.modes, int), minlength=net.modes)
        network["simulated"] = {"cost": float(sim.cost), "steps": len(sim.modes), "served": [int(v) for v in served],
                                "share": [float(v) / max(1, len(sim.modes)) for v in served],
                                "schedule_head": [int(i) for i in sim.modes[:SCHEDULE_HEAD]]}
    modes = [{"A": mat(net.A[i]), "B": mat(net.B[i]), "E": mat(net.factors[i][0]), "F": mat(net.factors[i][1])}
             for i in range(net.modes)]
    dsec: dict[str, Any] = {}
    if design.grid is not None:
        dsec["grid"] = {"step": design.grid.grid.step, "max": None}
    else:
        o = design.search.options
        dsec["search"] = {"budget": design.search.budget, "starts": o.starts, "seed": o.seed, "tol": o.tol,
                          "batch": o.batch, "max": None}
    dsec.update(formulation=design.formulation, evaluator=design.evaluator, periodic_max_length=refs.max_length,
                periodic_budget=refs.budget)
    extra: dict[str, Any] = {"formulation": design.formulation, "evaluator": design.evaluator, "margin": design.margin,
                             "margin_rate": design.margin_rate, "solver_path": design.solver_path,
                             "references_time_s": refs.seconds, "total_time_s": design.total_time,
                             "references_parts_s": dict(refs.timings or {}), "chosen": design.chosen,
                             "order_guaranteed": _num(design.order_guaranteed)}
    if design.grid is not None:
        res = design.grid
        extra.update(grid_time_s=res.wall_time, grid_points=len(res.grid), feasible_points=int(res.feasible.sum()),
                     unresolved_points=None if res.status is None else int(np.sum(res.status == "unresolved")),
                     sdp_fallbacks=res.fallbacks, solves=res.solves, jobs=res.jobs, backend=res.backend)
    else:
        found = design.search
        extra.update(search_time_s=found.wall_time, evaluations=len(found.evaluations), solves=found.solves,
                     unresolved_points=sum(e.status == "unresolved" for e in found.evaluations),
                     jobs=found.jobs, backend=found.backend)
    return Entries(controller=ctrl, costs=costs, design=dsec, certificates=certificates, extra=extra,
                   network=network, discretization={"modes": modes},
                   grid=None if design.grid is None else grid_entry(design.grid),
                   search=None if design.search is None else search_entry(design.search))


#: Costs the summary compares are printed to this many significant digits.
COMPARE_DIGITS = 8


def _num_str(v: float, scale: float) -> str:
    """``v`` to six digits, ``0`` when it is rounding noise against ``scale``."""
    return "0" if abs(v) <= tolerances.ZERO_PRINT * scale else f"{v:.6g}"


def gain_block_lines(ctrl: dict[str, Any], members: list[dict[str, Any]]) -> list[str]:
    """One line per mode: the served member's gain on its own states and its own held input; the
    columns of the other members, which vanish for decoupled members, as their largest entry."""
    lines = []
    for i, K in enumerate(ctrl.get("gains", [])):
        K = np.atleast_2d(np.asarray(K, float))
        scale = float(np.abs(K).max()) if K.size else 0.0
        mem = members[i] if i < len(members) else None
        if mem is None or "states" not in mem:
            lines.append(f"K_{i + 1} = {matrix_str(K)}")
            continue
        (a, b), (c, d) = mem["states"], mem["inputs"]
        own = np.zeros(K.shape[1], bool)
        own[a:b] = own[c:d] = True

        def block(cols, K=K, scale=scale):
            return "[" + "; ".join(", ".join(_num_str(v, scale) for v in row) for row in K[:, cols]) + "]"

        rest = float(np.abs(K[:, ~own]).max()) if (~own).any() else 0.0
        others = "0" if rest <= tolerances.ZERO_PRINT * scale else f"up to {rest:.3g} in absolute value"
        lines.append(f"K_{i + 1} ({mem['name']!r} served): own states {block(slice(a, b))}, own held input "
                     f"{block(slice(c, d))}; other members' columns {others}")
    return lines


def comparison_line(c: dict[str, Any], names: list[str]) -> list[str]:
    """The guarantee next to the references, to :data:`COMPARE_DIGITS` digits, and what a tie means."""

    def f(v):
        return "none" if v is None else f"{v:.{COMPARE_DIGITS}g}"

    bp = c.get("best_periodic") or {}
    dp = c.get("relaxed_dp") or {}
    sched = bp.get("schedule")
    g, rr = c.get("guaranteed"), c.get("round_robin")
    lines = [f"guaranteed cost = {f(g)}; round robin {f(rr)}, best periodic {f(bp.get('cost'))}"
             + ("" if sched is None else f" ({_schedule(sched, names)})")
             + f", relaxed DP {f(dp.get('bound'))}, dedicated channels (lower bound) {f(c.get('dedicated'))}"]
    if g is not None and rr is not None and rr > 0:
        rel = g / rr - 1.0
        if rel > 0 and rel <= tolerances.SDP_COST:
            lines.append(f"guarantee = round robin up to the design margin (+{100 * rel:.2g} %, within the "
                         f"{tolerances.SDP_COST:g} relative tolerance of verify's row)")
        elif rel > 0:
            lines.append(f"guarantee above the round robin by {100 * rel:.3g} %")
    if bp.get("stopped_by"):
        done, longest = bp.get("complete_length"), bp.get("longest")
        scope = (f"every period <= {done} enumerated" if done == longest else
                 f"every period <= {done} enumerated, period {longest} in part")
        lines.append(f"best periodic search: period {bp.get('period')} found; {scope} ({bp.get('solved')} solved of "
                     f"budget {bp.get('budget')}; stopped by {bp['stopped_by']}), then {bp.get('seeded')} seeds "
                     f"from the {bp.get('seed_source')} sequence")
    ro = c.get("rollout")
    if ro:
        rs = ro.get("random_starts") or {}
        lines.append(f"rollout on the best periodic schedule (period {ro['base_period']}): certified {f(ro['bound'])}, "
                     f"simulated {f(ro['simulated'])}" + (f"; from {rs['count']} random starts at most "
                     f"{rs['worst_vs_base']:.6g} of the base schedule's cost (median {rs['median_vs_base']:.4g})"
                     if rs else ""))
    if dp.get("stopped_by") == "max_set":
        lines.append(f"relaxed DP stopped at {dp.get('max_set')} quadratics (no certificate)")
    elif dp.get("stopped_by") == "work budget":
        lines.append("relaxed DP stopped by its work budget (no certificate): the rollout is the coordinator "
                     "beyond the periodic schedules here")
    return lines


#: Slots of a long periodic schedule the summary names (the artifact holds all of them).
SCHEDULE_SHOWN = 12


def _schedule(sched: list[int], names: list[str]) -> str:
    shown = ", ".join(names[i] for i in sched[:SCHEDULE_SHOWN])
    return shown if len(sched) <= SCHEDULE_SHOWN else f"{shown}, ... ({len(sched)} slots in all)"


def summary_lines(art: dict[str, Any]) -> list[str]:
    """Per-member gain blocks, Pi, the guarantee and the references, the coordinator's shares."""
    ctrl = art.get("controller") or {}
    net = art.get("network") or {}
    members = net.get("members", [])
    names = [m["name"] for m in members]
    lines = gain_block_lines(ctrl, members)
    if ctrl:
        lines.append(f"Pi = {matrix_str(ctrl['metzler'])}")
    lines += comparison_line(art.get("costs") or {}, names)
    sim = net.get("simulated")
    if sim:
        per = art.get("sampling_period")
        span = f" of {per:g} s, {sim['steps'] * per:.4g} s" if per else ""
        lines.append(f"coordinator simulated from x0 ({sim['steps']} steps{span}): "
                     f"cost {sim['cost']:.{COMPARE_DIGITS}g}; "
                     "channel share " + ", ".join(f"{n} {100 * s:.1f} %" for n, s in zip(names, sim["share"])))
    return lines + search_lines(art)


def channel_share(run, rb) -> str:
    """Who held the channel, over how many samples: a share depends on the horizon (solve's
    summary counts its own run from x0, verify's rows theirs)."""
    shares = ", ".join(f"{mb.name} {100 * s:.1f} %" for mb, s in zip(rb.members, run.shares(len(rb.members))))
    return f"channel share over {len(run.served)} samples of {rb.network.period:g} s: {shares}"


#: The ``$defs`` of a network's entries (:attr:`Method.schema_defs`): the network, a member's plant, a
#: member's block of the network's state or input.
NETWORK_SCHEMA_DEFS = {
    "network": {
        "title": "several plants on one channel (lm-h2 on [plant] model = \"network\"): the members in the "
                 "augmented state xi = [x_1 - x_eq_1; ...; x_M - x_eq_M; v_1(k-1); ...; v_M(k-1)], the references' "
                 "schedules, each mode's closed loop alone and the coordinator simulated from x0",
        "type": "object",
        "required": ["members"],
        "properties": {
            "members": {
                "description": "the members of the network",
                "type": "array",
                "minItems": 2,
                "items": {
                    "title": "a member: its name, its blocks [first, last + 1) in xi (states, held input), its "
                             "continuous cost output z = E x + F u and its initial state x0 (absolute)",
                    "type": "object",
                    "required": ["name", "states", "inputs", "E", "F", "x0"],
                    "properties": {
                        "name": {"description": "the member's name", "type": "string"},
                        "states": {
                            "description": "[first, last + 1) of its state block in xi",
                            "$ref": "#/$defs/block",
                        },
                        "inputs": {
                            "description": "[first, last + 1) of its held input in xi",
                            "$ref": "#/$defs/block",
                        },
                        "E": {
                            "description": "the member's continuous cost output, on its state",
                            "$ref": "#/$defs/matrix",
                        },
                        "F": {
                            "description": "the member's continuous cost output, on its input",
                            "$ref": "#/$defs/matrix",
                        },
                        "x0": {"description": "the member's initial state (absolute)", "$ref": "#/$defs/vector"},
                    },
                },
            },
            "round_robin": {
                "title": "the best round robin's schedule (member indices from 0, best start first) and its "
                         "monodromy spectral radius",
                "type": "object",
                "required": ["schedule"],
                "properties": {
                    "schedule": {
                        "description": "member indices from 0, best start first",
                        "type": ["array", "null"],
                        "items": {"type": "integer", "minimum": 0},
                    },
                    "monodromy_radius": {
                        "description": "spectral radius of the best round robin's monodromy matrix",
                        "type": ["number", "null"],
                        "minimum": 0,
                    },
                    "search": {
                        "description": "exhaustive (every cyclic order, up to 6 members) or local search (2-opt and "
                                       "or-opt moves, seeded restarts)",
                        "enum": ["exhaustive", "local search"],
                    },
                    "orders_tried": {"description": "cyclic orders solved", "type": "integer", "minimum": 0},
                    "stopped_by": {"description": "complete, or order budget (the local search)", "type": "string"},
                },
            },
            "dedicated": {
                "description": "the members on channels of their own",
                "type": "object",
                "required": ["per_member"],
                "properties": {
                    "per_member": {"description": "each member's cost on its own channel", "$ref": "#/$defs/vector"},
                },
            },
            "modes": {
                "title": "per mode (member i served for ever): the closed-loop spectral radius of A_i - B_i K_i and "
                         "whether it is below 1",
                "type": "array",
                "items": {
                    "type": "object",
                    "required": ["spectral_radius", "stable_alone"],
                    "properties": {
                        "member": {"description": "the member served", "type": "string"},
                        "spectral_radius": {
                            "description": "spectral radius of A_i - B_i K_i (member i served for ever)",
                            "type": "number",
                            "minimum": 0,
                        },
                        "stable_alone": {"description": "yes or no: below 1", "enum": ["yes", "no"]},
                    },
                },
            },
            "simulated": {
                "title": "the coordinator's closed loop from x0 on the sampled model (exact sum of the costs): "
                         "cost, steps, samples served per member and their share, the first members served",
                "type": "object",
                "required": ["cost", "steps", "served", "share"],
                "properties": {
                    "cost": {"description": "the coordinator's cost (exact sums)", "type": "number", "minimum": 0},
                    "steps": {"description": "steps simulated", "type": "integer", "minimum": 1},
                    "served": {
                        "description": "samples served per member",
                        "type": "array",
                        "items": {"type": "integer", "minimum": 0},
                    },
                    "share": {
                        "description": "each member's share of the channel",
                        "type": "array",
                        "items": {"type": "number", "minimum": 0, "maximum": 1},
                    },
                    "schedule_head": {
                        "description": "the first members served",
                        "type": "array",
                        "items": {"type": "integer", "minimum": 0},
                    },
                },
            },
            "state": {"description": "the order of xi, in words", "type": "string"},
        },
    },
    "member_plant": {
        "title": "one plant of a network: its model as in [[plant.members]] (built-in: param_set, the resolved "
                 "params, linearization; linear: A, B), its operating point and its names",
        "type": "object",
        "required": ["name", "model", "operating_point"],
        "properties": {
            "name": {"description": "the member's name", "type": "string"},
            "model": {"description": "the member's model: linear or a built-in", "type": "string", "minLength": 1},
            "param_set": {"description": "the built-in plant's parameter set", "type": "string"},
            "params": {
                "description": "the resolved physical parameters by name (SI)",
                "type": "object",
                "additionalProperties": {"type": "number"},
            },
            "linearization": {"description": "derived or printed linear model", "enum": ["derived", "printed"]},
            "A": {"description": "a linear member's state matrix", "$ref": "#/$defs/matrix"},
            "B": {"description": "a linear member's input matrix", "$ref": "#/$defs/matrix"},
            "state_names": {"description": "the states' names (n)", "$ref": "#/$defs/names"},
            "input_names": {"description": "the inputs' names (m)", "$ref": "#/$defs/names"},
            "operating_point": {"description": "the equilibrium the laws act around",
                                "$ref": "#/$defs/operating_point"},
        },
        "if": {"properties": {"model": {"const": "linear"}}, "required": ["model"]},
        "then": {"required": ["A", "B"]},
        "else": {"required": ["param_set", "params", "linearization"]},
    },
    "block": {
        "title": "[first, last + 1) of a block of the augmented state",
        "type": "array",
        "minItems": 2,
        "maxItems": 2,
        "items": {"type": "integer", "minimum": 0},
    },
}
#: The keys a network's artifacts add to the common objects (:attr:`Method.schema_properties`), beside lm-h2's.
NETWORK_SCHEMA_PROPERTIES = {
    "": {"network": {"description": "several plants on one channel", "$ref": "#/$defs/network"}},
    "extra": {
        "references_time_s": {"description": "wall time [s] of the reference costs"},
        "references_parts_s": {
            "description": "wall time [s] per reference",
            "properties": {key: {"description": f"wall time [s] of costs.{key}"}
                           for key in ("round_robin", "best_periodic", "relaxed_dp", "rollout")},
        },
        "chosen": {"description": "where the chosen Metzler matrix came from: grid, search or round robin order"},
        "order_guaranteed": {"description": "the guarantee at the best cyclic order's permutation"},
    },
    "design": {
        "periodic_max_length": {"description": "the longest schedule period of costs.best_periodic"},
        "periodic_budget": {"description": "the count budget (schedules solved) of the best-periodic enumeration"},
    },
    "plant": {
        "members": {
            "title": "a network (model \"network\"): each member's plant, enough to rebuild it (and its nonlinear "
                     "model) from the artifact alone",
            "type": "array",
            "minItems": 2,
            "items": {"$ref": "#/$defs/member_plant"},
        },
    },
    "costs": {
        "round_robin": {
            "description": "a network: the best cyclic schedule's cost (periodic Riccati, best start)",
            "$ref": "#/$defs/cost",
        },
        "dedicated": {
            "description": "a network: the members' sampled LQR costs on channels of their own, summed (a lower "
                           "bound of every shared-channel cost)",
            "$ref": "#/$defs/cost",
        },
        "best_periodic": {
            "description": "a network: the best periodic schedule of least period <= max_length (periodic Riccati, "
                           "best start); schedule lists member indices from 0, starting at the best phase",
            "type": "object",
            "required": ["cost", "schedule", "max_length"],
            "properties": {
                "cost": {"description": "the best periodic schedule's cost", "$ref": "#/$defs/cost"},
                "schedule": {
                    "description": "member indices from 0, starting at the best phase",
                    "type": ["array", "null"],
                    "items": {"type": "integer", "minimum": 0},
                },
                "max_length": {
                    "description": "the longest schedule period the enumeration may reach",
                    "type": "integer",
                    "minimum": 1,
                },
                "budget": {
                    "description": "the enumeration's count budget: most schedules solved",
                    "type": "integer",
                    "minimum": 1,
                },
                "period": {
                    "description": "the best schedule's least period",
                    "type": ["integer", "null"],
                    "minimum": 1,
                },
                "complete_length": {
                    "description": "every schedule of least period <= this was considered",
                    "type": "integer",
                    "minimum": 0,
                },
                "longest": {
                    "description": "the longest period the enumeration reached (partially when a budget stopped it)",
                    "type": "integer",
                    "minimum": 0,
                },
                "considered": {
                    "description": "words the enumeration considered (solved or pruned unsolved)",
                    "type": "integer",
                    "minimum": 0,
                },
                "solved": {"description": "schedules the enumeration solved", "type": "integer", "minimum": 0},
                "seeded": {
                    "description": "schedules solved beyond the enumeration: prefixes of the relaxed-DP "
                                   "coordinator's sequence, repeated",
                    "type": "integer",
                    "minimum": 0,
                },
                "seed_source": {
                    "description": "whose closed-loop sequence from x0 gave the seeds: relaxed DP, rollout (the "
                                   "relaxed DP stopped at a cap) or none",
                    "type": "string",
                },
                "stopped_by": {
                    "description": "why the enumeration ended",
                    "enum": ["complete", "max_length", "count budget", "time budget"],
                },
            },
        },
        "rollout": {
            "description": "a network: the rollout coordinator on the best periodic schedule (Antunes, Heemels "
                           "2014), certified by the base schedule's value function; null without a stabilizing "
                           "schedule",
            "type": ["object", "null"],
            "required": ["bound", "simulated", "base_schedule"],
            "properties": {
                "bound": {
                    "description": "its certified cost from x0: min over (member, base phase) of x0' "
                                   "rho_member(P_phase) x0",
                    "$ref": "#/$defs/cost",
                },
                "simulated": {
                    "description": "its cost simulated from x0 on the sampled model (steps steps, exact sum)",
                    "$ref": "#/$defs/cost",
                },
                "steps": {"description": "steps of that run", "type": "integer", "minimum": 1},
                "base_schedule": {
                    "description": "the base periodic schedule, member indices from 0, best phase first",
                    "type": "array",
                    "items": {"type": "integer", "minimum": 0},
                },
                "base_cost": {"description": "the base schedule's cost from x0 (best phase)", "$ref": "#/$defs/cost"},
                "base_period": {"description": "the base schedule's period", "type": "integer", "minimum": 1},
                "virtual_modes": {
                    "description": "(member, base phase) pairs the rollout chooses among",
                    "type": "integer",
                    "minimum": 1,
                },
                "random_starts": {
                    "description": "the rollout from seeded random member states (nothing held, |xi| = |xi0|), "
                                   "against the base schedule from each",
                    "type": ["object", "null"],
                    "properties": {
                        "count": {"description": "random starts", "type": "integer", "minimum": 1},
                        "seed": {"description": "numpy default_rng seed", "type": "integer"},
                        "worst_vs_base": {
                            "description": "largest rollout cost / base schedule's cost (<= 1)",
                            "type": "number",
                        },
                        "median_vs_base": {"description": "median of that ratio", "type": "number"},
                        "below_base": {
                            "description": "starts where the rollout is strictly cheaper",
                            "type": "integer",
                            "minimum": 0,
                        },
                        "worst_vs_bound": {
                            "description": "largest rollout cost / its certified bound (<= 1)",
                            "type": "number",
                        },
                        "max_tail": {
                            "description": "largest certified remainder of a run relative to its cost",
                            "type": "number",
                            "minimum": 0,
                        },
                    },
                },
            },
        },
        "relaxed_dp": {
            "description": "a network: the relaxed-DP coordinator (Zhang, Hu, Abate 2009): its certified bound, its "
                           "cost simulated from x0 on the sampled model, the DP value",
            "type": "object",
            "required": ["bound", "simulated"],
            "properties": {
                "bound": {"description": "the relaxed-DP coordinator's certified bound", "$ref": "#/$defs/cost"},
                "simulated": {
                    "description": "its cost simulated from x0 on the sampled model",
                    "$ref": "#/$defs/cost",
                },
                "value": {"description": "the DP value estimate", "$ref": "#/$defs/cost"},
                "status": {"description": "the relaxed DP's status: optimal (a certified bound) or infeasible"},
                "virtual_modes": {"description": "virtual modes of the relaxed DP", "type": "integer", "minimum": 0},
                "iterations": {"description": "relaxed-DP iterations", "type": "integer", "minimum": 0},
                "steps": {"description": "steps of the simulated closed loop", "type": "integer", "minimum": 1},
                "stopped_by": {
                    "description": "why the value iteration ended: converged, max_set (the cap on quadratics: no "
                                   "certificate), work budget (likewise), max_iterations, diverged",
                    "type": "string",
                },
                "max_set": {
                    "description": "the cap on the number of quadratics of the value function",
                    "type": "integer",
                    "minimum": 1,
                },
            },
        },
    },
    "certificates": NetworkCertificate.JSON_SCHEMA["properties"],
}


class NetworkLMH2(SwitchingPlots, Method):
    """lm-h2 on several plants sharing one channel: the coordinator serves one member a sample."""

    name = "lm-h2"
    variant = "network"
    schema_defs = {**LM_H2_SCHEMA_DEFS, **NETWORK_SCHEMA_DEFS}
    schema_properties = {path: {**LM_H2_SCHEMA_PROPERTIES.get(path, {}), **NETWORK_SCHEMA_PROPERTIES.get(path, {})}
                         for path in (*LM_H2_SCHEMA_PROPERTIES, *NETWORK_SCHEMA_PROPERTIES)}
    artifact_schema = {"$comment": "docs/artifact.md: the tag of lm-h2 on a network names the variant that writes the "
                                   "network entry", "required": ["network"]}
    legacy_key = "network"
    summary = "switched H2 coordinator of several plants on one channel (seed 002 section 4)"
    #: the single-plant keys too, so that x0, outputs, metzler, hysteresis are refused by name
    keys = LMH2.keys
    kinds = ("network",)
    state_note = " (the members' states side by side)"
    #: re-derived and compared by the rows of :func:`synth.checks.network.network_checks`
    #: compared by synth.checks.network (the members' E, F, x0 are the design's data, rebuilt into the
    #: network model; network.state is a description)
    rechecked = frozenset({"costs", "network.members", "network.round_robin", "network.dedicated", "network.modes",
                           "network.simulated"})

    def parse(self, table: dict[str, Any], ctx: SpecContext) -> NetworkSection:
        cross = sf.boolean(table.get("cross_check", False), "design.cross_check")
        rule = sf.string(table.get("switching", "argmin"), "design.switching", SWITCHING_RULES)
        if rule == "hysteresis":
            raise SpecError("a network's coordinator switches by the argmin rule (seed 002 section 4)",
                            key="design.switching")
        if "hysteresis" in table:
            raise SpecError('hysteresis applies to switching = "hysteresis"', key="design.hysteresis")
        if discount_factor(table) != 1.0:
            raise SpecError("a discount factor needs a plant given in discrete time ([plant] discrete = true; "
                            "not a network)", key="design.discount")
        return replace(parse(self.name, table, ctx), cross_check=cross)

    def solve(self, section: NetworkSection, plant, *, period):
        return solve(section, plant, period=period)

    @classmethod
    def made(cls, design) -> bool:
        from synth.synthesis.network_h2 import NetworkH2Design

        return isinstance(design, NetworkH2Design)

    def entries(self, design) -> Entries:
        return entries(design)

    def rebuild(self, art: dict[str, Any]):
        """Members, network and coordinator (:func:`synth.checks.network.rebuild_network`): the gains
        act on the augmented state of every member and held input."""
        from synth.checks.network import rebuild_network

        return rebuild_network(art)

    def verify(self, rb):
        from synth.checks.network import network_checks

        return network_checks(rb)

    def summary_lines(self, art: dict[str, Any]) -> list[str]:
        return summary_lines(art)

    def run(self, rb, *, x0, t_final, saturation, linear):
        """The members' plants (nonlinear where built in, unless ``linear``) under the coordinator."""
        from synth.checks.network import horizon, simulate_network

        t_final = t_final or horizon(rb)
        nonlinear = any(mb.plant is not None for mb in rb.members) and not linear
        net_run = simulate_network(rb, t_final=t_final, nonlinear=nonlinear, saturation=saturation, x0=x0)
        tr = net_run.trajectory
        label = "members' nonlinear plants" if nonlinear else "members' linear models"
        line = (f"simulated on the {label} for {tr.t_end:g} s: {tr.status}, cost {tr.cost:.6g}, "
                f"max |u| = {np.abs(tr.u).max():.4g}; {channel_share(net_run, rb)}")

        def draw(path, name: str, window: str | None):
            from synth.plot import plot_network

            return plot_network(tr, rb, path, title=f"{name} ({label})", window=window)

        return Run(tr, line, "served", draw)

    def plot_trajectories(self, rb, path, *, t_final, nonlinear, window, name):
        """Each member's states and held input, and the schedule of the coordinator."""
        from synth.checks.network import horizon, simulate_network
        from synth.plot import plot_network

        t_final = t_final or horizon(rb)
        nonlinear = nonlinear and any(mb.plant is not None for mb in rb.members)
        sat = (rb.art.get("simulation") or {}).get("saturation")
        net_run = simulate_network(rb, t_final=t_final, nonlinear=nonlinear, saturation=sat)
        where = "nonlinear members" if nonlinear else "linear members"
        if sat is not None:
            # the spec's saturation applies here, as in verify's own-plant row: say so next to the guarantee
            where += f", inputs saturated at {sat:g}"
        plot_network(net_run.trajectory, rb, path, title=f"{name}: the coordinator on one channel ({where})",
                     window=window)
        g = (rb.art.get("costs") or {}).get("guaranteed")
        against = f" (guarantee {g:.6g}, for the unsaturated linear members)" if g is not None else ""
        return [f"  coordinator ({where}): cost {net_run.trajectory.cost:.6g}{against}, "
                f"{net_run.trajectory.status}; {channel_share(net_run, rb)}"]


METHOD = NetworkLMH2()
register(METHOD)

__all__ = ["METHOD", "NetworkLMH2", "NetworkSection", "channel_share", "entries", "parse", "solve", "summary_lines"]
