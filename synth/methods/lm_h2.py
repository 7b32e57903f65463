"""``method = "lm-h2"``: Lyapunov-Metzler switched H2 state feedback (seed 002, section 3),
continuous (Theorem 1) or sampled (Theorems 2-3), with the Metzler matrix searched on a grid."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from synth import spec_fields as sf
from synth.errors import SpecError
from synth.methods.base import Entries, Method, SpecContext
from synth.methods.common import design_x0, gain_lines, mat, matrix_str, sampled_outputs

#: The formulations of the LMIs (:mod:`synth.problems.lyapunov_metzler`) a spec may ask for.
FORMULATIONS = ("compact", "printed")


@dataclass(frozen=True)
class OutputSpec:
    """One ``[[design.outputs]]`` table: ``z_i = E_i x + F_i u``."""

    E: np.ndarray
    F: np.ndarray


@dataclass(frozen=True)
class LMH2Spec:
    """``[design]`` of ``method = "lm-h2"``."""

    method: str
    x0: np.ndarray
    outputs: tuple[OutputSpec, ...]
    grid_step: float
    grid_max: float | None = None
    formulation: str = "compact"


class LMH2(Method):
    name = "lm-h2"
    summary = "switched H2 state feedback by the Lyapunov-Metzler inequalities (seed 002)"
    keys = frozenset({"method", "x0", "outputs", "grid", "formulation"})

    def parse(self, table: dict[str, Any], ctx: SpecContext) -> LMH2Spec:
        x0 = sf.vector(sf.required(table, "x0", "design",
                                   'method "lm-h2" needs the initial state x0 (the H of the H2 problem)'),
                       "design.x0")
        outs = sf.tables(sf.required(table, "outputs", "design",
                                     'method "lm-h2" needs one [[design.outputs]] table per mode'),
                         "design.outputs")
        if len(outs) < 2:
            raise SpecError(f"expected at least 2 outputs (one per mode) but found {len(outs)}",
                            key="design.outputs")
        outputs = []
        for i, o in enumerate(outs):
            where = f"design.outputs[{i}]"
            sf.check_keys(o, {"E", "F"}, where)
            why = "each output needs E and F (z = E x + F u)"
            E = sf.matrix(sf.required(o, "E", where, why), f"{where}.E")
            F = sf.matrix(sf.required(o, "F", where, why), f"{where}.F")
            if F.shape[0] != E.shape[0]:
                raise SpecError(f"expected {E.shape[0]} rows (as E) but found {F.shape[0]}", key=f"{where}.F")
            outputs.append(OutputSpec(E, F))
        if "grid" not in table:
            raise SpecError("missing table [design.grid] with the Metzler grid step", key="design.grid")
        g = sf.table(table["grid"], "design.grid")
        sf.check_keys(g, {"step", "max"}, "design.grid")
        step = sf.number(sf.required(g, "step", "design.grid", "the grid step"), "design.grid.step")
        gmax = None
        if not ctx.sampled:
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
        formulation = sf.string(table.get("formulation", "compact"), "design.formulation", FORMULATIONS)
        return LMH2Spec(method=self.name, x0=x0, outputs=tuple(outputs), grid_step=step, grid_max=gmax,
                        formulation=formulation)

    def solve(self, section: LMH2Spec, plant, *, period, jobs, progress):
        from synth.synthesis.lm_h2 import lm_h2

        model = plant.model
        n, m = model.n, model.m
        x0 = design_x0(section.x0, n, nonzero=True)
        outputs = []
        for i, o in enumerate(section.outputs):
            E = sf.matrix(o.E, f"design.outputs[{i}].E", shape=(None, n))
            F = sf.matrix(o.F, f"design.outputs[{i}].F", shape=(E.shape[0], m))
            outputs.append((E, F))
        keys = {"outputs": "design.outputs", "x0": "design.x0", "step": "design.grid.step",
                "max": "design.grid.max", "formulation": "design.formulation", "model": "plant", "A": "plant.A",
                "B": "plant.B", "period": "sampling.period"}
        with sf.spec_keys(keys, default="design"):
            return lm_h2(model, outputs, x0, period=None if model.is_discrete else period, step=section.grid_step,
                         max=section.grid_max, formulation=section.formulation, jobs=jobs, progress=progress)

    def entries(self, section: LMH2Spec, design) -> Entries:
        res = design.grid
        ctrl = None
        certificates: dict[str, Any] = {}
        extra: dict[str, Any] = {
            "formulation": design.formulation, "grid_time_s": res.wall_time, "solver_time_s": res.solve_time,
            "compile_time_s": res.compile_time, "grid_points": len(res.grid),
            "feasible_points": int(res.feasible.sum()), "inaccurate_points": int(res.inaccurate.sum()),
            "solver_errors": res.solver_errors, "rejected_solutions": res.rejected,
            "refined_solutions": res.refined, "solves": res.solves, "jobs": res.jobs, "backend": res.backend,
            "margin": design.margin, "solver_path": design.solver_path,
        }
        if design.controller is not None:
            c = design.controller
            ctrl = {"gains": [mat(K) for K in c.gains], "lyapunov": [mat(P) for P in c.lyapunov],
                    "metzler": mat(design.metzler), "switching": "argmin_i x' P_i x",
                    "law": "u = u_eq - K (x - x_eq)"}
            chk = design.check
            certificates = {
                "lmi_min_eig": list(chk.lmi_min_eig), "lmi_margin": list(chk.lmi_margin),
                "lyapunov_min_eig": list(chk.lyapunov_min_eig), "passed": bool(chk.passed),
                "objective_mode": design.objective_mode, "objective_value": design.objective_value,
                "S": [mat(S) for S in design.S], "Y": [mat(Y) for Y in design.Y],
            }
            extra.update(objective_mode=design.objective_mode, best_status=design.best_status,
                         best_refined=design.best_refined)
        extra["total_time_s"] = design.total_time
        return Entries(
            controller=ctrl,
            costs={"guaranteed": design.guaranteed, "per_mode": [None if v is None else float(v)
                                                                 for v in design.per_mode]},
            design={"outputs": [{"E": mat(o.E), "F": mat(o.F)} for o in section.outputs],
                    "grid": {"step": section.grid_step, "max": section.grid_max},
                    "formulation": section.formulation},
            certificates=certificates,
            outputs=sampled_outputs(design.costs) if design.sampled and not design.model.is_discrete else None,
            grid=grid_entry(res),
            extra=extra,
        )

    def verify(self, rb, *, jobs):
        from synth.checks.switched import switched_checks

        return switched_checks(rb)

    def summary_lines(self, art: dict[str, Any]) -> list[str]:
        ctrl = art.get("controller")
        lines = gain_lines(ctrl) if ctrl else []
        if ctrl:
            lines.append(f"Pi = {matrix_str(ctrl['metzler'])}")
        costs = art.get("costs") or {}
        if costs.get("guaranteed") is not None:
            lines.append(f"guaranteed cost = {costs['guaranteed']:.6g}")
        if costs.get("per_mode"):
            lines.append("single-mode costs = " + ", ".join(
                "none (no stabilizing solution)" if c is None else f"{c:.6g}" for c in costs["per_mode"]))
        return lines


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
    out: dict[str, Any] = {"step": g.step, "max": g.max}
    if g.modes == 2:
        nq = len(g.q)
        out.update({
            "p": [float(v) for v in g.p],
            "q": [float(v) for v in g.q],
            "cost": res.cost_table(),
            "cost_by_mode": [by_mode[a * nq:(a + 1) * nq] for a in range(len(g.p))],
            "best": None if res.best is None else dict(zip(("p", "q"), res.best_pq)),
        })
    else:
        out.update({
            "modes": g.modes,
            "points": [Pi.tolist() for Pi in g.points],
            "cost": [num(c) for c in res.costs],
            "cost_by_mode": by_mode,
            "best": None if res.best is None else {"index": res.best, "metzler": g.points[res.best].tolist()},
        })
    return out


METHOD = LMH2()
