"""``method = "place"``: pole placement, continuous or sampled (s-plane poles mapped by exp(sT))."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from synth import spec_fields as sf
from synth.methods.base import Entries, Method, SpecContext
from synth.methods.common import cplx, design_x0, eigenvalue_line, gain_lines, mat


@dataclass(frozen=True)
class PlaceSpec:
    """``[design]`` of ``method = "place"``: the closed-loop poles, s-plane."""

    method: str
    poles: np.ndarray
    x0: np.ndarray | None = None


class Place(Method):
    name = "place"
    summary = "pole placement u = -K x (s-plane poles; sampled: z = exp(s T))"
    keys = frozenset({"method", "poles", "x0"})

    def parse(self, table: dict[str, Any], ctx: SpecContext) -> PlaceSpec:
        poles = sf.required(table, "poles", "design", 'method "place" needs poles = [[re, im], ...]')
        return PlaceSpec(method=self.name, poles=sf.poles(poles, "design.poles"),
                         x0=sf.vector(table["x0"], "design.x0") if "x0" in table else None)

    def solve(self, section: PlaceSpec, plant, *, period, jobs, progress):
        from synth.sampling import discretize
        from synth.synthesis.place import place

        model = plant.model
        x0 = design_x0(section.x0, model.n)
        with sf.spec_keys({"poles": "design.poles", "model": "plant", "period": "sampling.period"},
                          default="design"):
            dm = model if period is None or model.is_discrete else discretize(model, period)
            return place(dm, section.poles, continuous_model=model, x0=x0)

    def entries(self, section: PlaceSpec, design) -> Entries:
        return Entries(
            controller={"gains": [mat(design.controller.K)], "law": "u = u_eq - K (x - x_eq)"},
            costs={"guaranteed": None},
            design={"poles": cplx(section.poles)},
            certificates={"requested_poles": cplx(design.requested_poles),
                          "requested_s_poles": cplx(design.requested_s_poles),
                          "closed_loop_eigenvalues": cplx(design.closed_loop_eigenvalues),
                          "robustness_iteration_converged": bool(design.robustness_converged)},
        )

    def verify(self, rb, *, jobs):
        from scipy.optimize import linear_sum_assignment

        from synth import tolerances
        from synth.checks.rows import Check
        from synth.checks.simulation import (
            discretization_checks,
            simulation_checks,
            stability_check,
        )

        req = np.array([complex(a, b) for a, b in rb.art["design"]["poles"]])
        target = np.exp(req * rb.period) if rb.period is not None else req
        cl = np.linalg.eigvals(rb.design_model.A - rb.design_model.B @ rb.controller.K)
        dist_m = np.abs(target[:, None] - cl[None, :])
        r, c = linear_sum_assignment(dist_m)
        dist = float(np.max(dist_m[r, c] / np.maximum(1.0, np.abs(target[r]))))
        rows = discretization_checks(rb, None)
        rows.append(Check("closed-loop poles = requested", dist, f"<= {tolerances.POLE_MATCH:.3g}",
                          dist <= tolerances.POLE_MATCH, "z = exp(sT)" if rb.period is not None else "s-plane"))
        rows.append(stability_check(rb))
        rows += simulation_checks(rb, guaranteed=None)
        return rows

    def summary_lines(self, art: dict[str, Any]) -> list[str]:
        lines = gain_lines(art["controller"]) if art.get("controller") else []
        return lines + eigenvalue_line(art.get("certificates") or {})


METHOD = Place()
