"""``method = "place"``: pole placement, continuous or sampled (s-plane poles mapped by exp(sT))."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from synth import spec_fields as sf
from synth import tolerances
from synth.methods.base import Entries, Method, SpecContext
from synth.methods.common import CLOSED_LOOP_EIGENVALUES_SCHEMA, cplx, design_x0, eigenvalue_line, gain_lines
from synth.methods.registry import register


@dataclass(frozen=True)
class PlaceSpec:
    """``[design]`` of ``method = "place"``: the closed-loop poles, s-plane (z-plane for a plant
    given in discrete time)."""

    method: str
    poles: np.ndarray
    x0: np.ndarray | None = None
    plane: str = "s"


class Place(Method):
    name = "place"
    schema_properties = {
        "design": {"poles": {"description": "the requested poles [re, im]", "$ref": "#/$defs/complex_list"},
                   "plane": {"description": "the plane the poles are given in: s, or z for a plant given in discrete "
                                            "time"}},
        "certificates": {
            "closed_loop_eigenvalues": CLOSED_LOOP_EIGENVALUES_SCHEMA,
            "requested_poles": {"description": "the poles asked for, in the design's plane",
                                "$ref": "#/$defs/complex_list"},
            "requested_s_poles": {"description": "sampled place: the s-plane poles mapped by z = exp(s T)",
                                  "$ref": "#/$defs/complex_list"},
            "robustness_iteration_converged": {"description": "the robust placement's iteration converged",
                                               "type": "boolean"},
        },
    }
    artifact_schema = {
        "properties": {
            "controller": {"$ref": "#/$defs/gain_controller", "properties": {"gains": {"maxItems": 1}}},
            "design": {"required": ["poles"], "properties": {"method": {"const": "place"}}},
            "certificates": {"required": ["requested_poles", "closed_loop_eigenvalues"]},
        },
    }
    summary = "pole placement u = -K x (s-plane poles; sampled: z = exp(s T))"
    keys = frozenset({"method", "poles", "x0"})
    rechecked = frozenset({"costs", "certificates.requested_poles", "certificates.requested_s_poles",
                           "certificates.closed_loop_eigenvalues", "certificates.controllability_condition"})

    def parse(self, table: dict[str, Any], ctx: SpecContext) -> PlaceSpec:
        poles = sf.required(table, "poles", "design", 'method "place" needs poles = [[re, im], ...]')
        return PlaceSpec(method=self.name, poles=sf.poles(poles, "design.poles"),
                         x0=sf.vector(table["x0"], "design.x0") if "x0" in table else None,
                         plane="z" if ctx.time.is_given else "s")

    def solve(self, section: PlaceSpec, plant, *, period):
        from synth.sampling import discretize
        from synth.synthesis.place import place

        model = plant.model
        x0 = design_x0(section.x0, model.n)
        with sf.spec_keys({"poles": "design.poles", "model": "plant", "period": "sampling.period"},
                          default="design"):
            dm = model if period is None or model.is_discrete else discretize(model, period)
            return place(dm, section.poles, continuous_model=model, x0=x0, plane=section.plane)

    def entries(self, design) -> Entries:
        # a plant given in discrete time has its poles in the z-plane (its step is no period to map s-plane
        # poles with); a continuous or sampled design keeps them as asked, in the s-plane
        z_plane = design.model.is_discrete or design.requested_s_poles is None
        return Entries(
            controller={**design.controller.to_json(), "law": "u = u_eq - K (x - x_eq)"},
            costs={"guaranteed": None},
            design={"poles": cplx(design.requested_poles if z_plane else design.requested_s_poles),
                    "plane": "z" if z_plane else "s"},
            certificates={"requested_poles": cplx(design.requested_poles),
                          **({} if design.requested_s_poles is None else
                             {"requested_s_poles": cplx(design.requested_s_poles)}),
                          "closed_loop_eigenvalues": cplx(design.closed_loop_eigenvalues),
                          "robustness_iteration_converged": bool(design.robustness_converged),
                          **({} if design.controllability_condition is None else
                             {"controllability_condition": design.controllability_condition})},
        )

    def verify(self, rb):
        from scipy.optimize import linear_sum_assignment

        from synth import tolerances
        from synth.checks.rows import Check, stored_matches
        from synth.checks.simulation import (
            discretization_checks,
            response_rows,
            simulation_checks,
            stability_check,
        )

        req = np.array([complex(a, b) for a, b in rb.art["design"]["poles"]])
        z_plane = rb.art["design"].get("plane") == "z"
        target = np.exp(req * rb.time.step) if rb.time.discrete and not z_plane else req
        Acl = rb.design_model.A - rb.design_model.B @ rb.controller.K
        cl = np.linalg.eigvals(Acl)
        rows = discretization_checks(rb, None)
        where = "z-plane" if z_plane else "z = exp(sT)" if rb.time.discrete else "s-plane"
        repeated = any(np.sum(np.abs(target - p) <= 1e-9 * max(1.0, abs(p))) > 1 for p in target)
        if repeated:
            # a repeated pole moves like eps^(1/k): compare the characteristic polynomials instead
            want, got = np.real(np.poly(target)), np.real(np.poly(Acl))
            dist = float(np.max(np.abs(got - want) / np.maximum(1.0, np.abs(want))))
            rows.append(Check("closed-loop characteristic polynomial = requested", dist,
                              f"<= {tolerances.POLE_MATCH:.3g}", dist <= tolerances.POLE_MATCH,
                              f"{where}; repeated poles, coefficients compared"))
        else:
            dist_m = np.abs(target[:, None] - cl[None, :])
            r, c = linear_sum_assignment(dist_m)
            dist = float(np.max(dist_m[r, c] / np.maximum(1.0, np.abs(target[r]))))
            rows.append(Check("closed-loop poles = requested", dist, f"<= {tolerances.POLE_MATCH:.3g}",
                              dist <= tolerances.POLE_MATCH, where))
        rows.append(stability_check(rb))
        cert = rb.art.get("certificates") or {}
        rows.append(stored_matches("stored requested poles = design poles", cert.get("requested_poles"), target,
                                   rtol=1e-12, detail=where))
        rows.append(stored_matches("stored closed-loop eigenvalues = recomputed", cert.get("closed_loop_eigenvalues"),
                                   cl, rtol=1e-6 if repeated else 1e-8))
        if cert.get("controllability_condition") is not None:
            A, B = rb.design_model.A, rb.design_model.B
            C = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(rb.model.n)])
            rows.append(stored_matches("stored cond([B, AB, ...]) = recomputed", cert["controllability_condition"],
                                       np.linalg.cond(C), rtol=1e-6))
        rows += response_rows(rb, type(rb.plant).INPUT_UNITS if rb.plant is not None else ())
        rows += simulation_checks(rb, guaranteed=None)
        return rows

    def summary_lines(self, art: dict[str, Any]) -> list[str]:
        lines = gain_lines(art["controller"]) if art.get("controller") else []
        cond = (art.get("certificates") or {}).get("controllability_condition")
        if cond is not None and cond > tolerances.ILL_CONDITIONED:
            lines.append(f"warning: Ackermann's formula with cond([B, AB, ...]) = {cond:.3g}: the gain is "
                         "sensitive to the plant's data")
        return lines + eigenvalue_line(art.get("certificates") or {})


METHOD = Place()
register(METHOD)
