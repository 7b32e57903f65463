"""``method = "lqr"``: the linear-quadratic regulator, continuous or sampled (exact cost)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from synth import spec_fields as sf
from synth.certificates import RiccatiCertificate
from synth.errors import ArgumentError, SpecError
from synth.methods.base import Entries, Method, RegionSweep, SpecContext
from synth.methods.common import (
    DISCOUNT_SCHEMA,
    PER_MODE_SCHEMA,
    design_x0,
    discount_factor,
    eigenvalue_line,
    gain_lines,
    mat,
    sampled_outputs,
)
from synth.methods.registry import register

#: Library arguments of the LQR call, by the spec key they come from.
_KEYS = {"Q": "design.Q", "R": "design.R", "N": "design.N", "cost.Q": "design.Q", "cost.R": "design.R",
         "cost": "design", "model": "plant", "period": "sampling.period", "discount": "design.discount"}


@dataclass(frozen=True)
class LQRSpec:
    """``[design]`` of ``method = "lqr"``: cost ``x'Qx + u'Ru + 2x'Nu``."""

    method: str
    Q: np.ndarray
    R: np.ndarray
    N: np.ndarray | None = None
    x0: np.ndarray | None = None
    discount: float = 1.0


class LQR(RegionSweep, Method):
    name = "lqr"
    schema_properties = {
        "design": {
            "Q": {"description": "state weight (n x n) of x'Qx + u'Ru + 2x'Nu", "$ref": "#/$defs/matrix"},
            "R": {"description": "input weight (m x m)", "$ref": "#/$defs/matrix"},
            "N": {"description": "cross weight (n x m)", "$ref": "#/$defs/matrix"},
            "discount": DISCOUNT_SCHEMA,
        },
        "costs": {"per_mode": PER_MODE_SCHEMA},
        "certificates": RiccatiCertificate.JSON_SCHEMA["properties"],
    }
    artifact_schema = {
        "properties": {
            "controller": {"$ref": "#/$defs/gain_controller", "required": ["lyapunov"],
                           "properties": {"gains": {"maxItems": 1}, "lyapunov": {"maxItems": 1}}},
            "costs": {"properties": {"per_mode": {"maxItems": 1}}},
            "design": {"required": ["Q", "R", "N"], "properties": {"method": {"const": "lqr"}}},
            "certificates": {"required": ["riccati_residual", "closed_loop_eigenvalues"]},
        },
    }
    summary = "linear-quadratic regulator u = -K x (continuous, or sampled with the exact sampled cost)"
    keys = frozenset({"method", "Q", "R", "N", "x0", "discount"})
    rechecked = frozenset({"costs", "certificates", "analysis.region_of_attraction.theta_u_deg",
                           "analysis.sublevel_certificate.theta_u_deg"})

    def parse(self, table: dict[str, Any], ctx: SpecContext) -> LQRSpec:
        why = 'method "lqr" needs the weights Q and R (N is optional)'
        return LQRSpec(
            method=self.name,
            Q=sf.matrix(sf.required(table, "Q", "design", why), "design.Q"),
            R=sf.matrix(sf.required(table, "R", "design", why), "design.R"),
            N=sf.matrix(table["N"], "design.N") if "N" in table else None,
            x0=sf.vector(table["x0"], "design.x0") if "x0" in table else None,
            discount=discount_factor(table),
        )

    def solve(self, section: LQRSpec, plant, *, period):
        from synth.sampling import QuadraticCost, discretize, discretize_cost
        from synth.synthesis.lqr import lqr

        model = plant.model
        n, m = model.n, model.m
        for name, M, shape in (("Q", section.Q, (n, n)), ("R", section.R, (m, m)), ("N", section.N, (n, m))):
            if M is not None and M.shape != shape:
                raise SpecError(f"expected shape {shape} but found {M.shape}", key=f"design.{name}")
        x0 = design_x0(section.x0, n)
        with sf.spec_keys(_KEYS, default="design"):
            cost = QuadraticCost.from_weights(section.Q, section.R, section.N, n=n, m=m)
            if period is None or model.is_discrete:
                return lqr(model, cost, x0=x0, discount=section.discount)
            dm, dcost = discretize(model, period), discretize_cost(model, cost, period)
        try:
            return lqr(dm, dcost, x0=x0, continuous_model=model, continuous_cost=cost, discount=section.discount)
        except ArgumentError as exc:
            # well posed in continuous time but not at this period: the period is the cause
            with sf.spec_keys(_KEYS, default="design"):
                lqr(model, cost)
            raise SpecError(f"the design is well posed in continuous time but not sampled at T = {period:g} s: "
                            f"{exc.detail} (on the sampled plant; the period is far from the plant's time "
                            "scales)", key="sampling.period") from None

    def entries(self, design) -> Entries:
        c = design.continuous_cost
        g = design.guaranteed
        return Entries(
            controller={**design.controller.to_json(), "lyapunov": [mat(design.P)],
                        "law": "u = u_eq - K (x - x_eq)"},
            costs={"guaranteed": g, **({"per_mode": [g]} if g is not None else {})},
            design={"Q": mat(c.Q), "R": mat(c.R), "N": mat(c.N),
                    **({"discount": design.discount} if design.discount != 1.0 else {})},
            certificates=design.certificate.to_json(),
            outputs=sampled_outputs([design.cost]) if design.time.discrete else None,
        )

    def verify(self, rb):
        from synth.certificates.riccati import RiccatiCertificate
        from synth.checks.rows import Check, stored_matches
        from synth.checks.simulation import (
            discretization_checks,
            response_rows,
            simulation_checks,
        )
        from synth.linear import as_matrix
        from synth.sampling import QuadraticCost

        art = rb.art
        d = art["design"]
        n, m = rb.model.n, rb.model.m
        cont = QuadraticCost.from_weights(d["Q"], d["R"], d["N"], n=n, m=m, check=False)
        rows = discretization_checks(rb, [cont])
        cost = rb.sampled_costs[0] if rb.time.discrete else cont
        P = as_matrix(art["controller"]["lyapunov"][0], "controller.lyapunov[0]", shape=(n, n))
        K = rb.controller.K
        beta = d.get("discount", 1.0)
        if not (isinstance(beta, (int, float)) and not isinstance(beta, bool) and 0.0 < beta <= 1.0):
            raise SpecError(f"expected a discount factor in (0, 1] but found {beta!r}", key="design.discount")
        if beta != 1.0 and not rb.time.discrete:
            raise SpecError("expected a discrete-time design for a discount factor but found a continuous one",
                            key="design.discount")
        try:
            cert = RiccatiCertificate.from_json(art["certificates"], P=P, K=K, discrete=rb.time.discrete,
                                                discount=beta)
        except ArgumentError as exc:
            # named as the artifact's key; synth verify reports it as a failing row
            raise ArgumentError(exc.detail, argument=f"certificates.{exc.argument}") from None
        # the certificate's rows: Riccati residual, P >= 0, K optimal, the closed loop stable, its eigenvalues
        rows += cert.recheck(rb.design_model, cost)
        costs = art.get("costs") or {}
        if art.get("x0") is not None:
            x0 = np.asarray(art["x0"], float) - rb.x_eq
            g = float(x0 @ P @ x0)
            rows.append(stored_matches("guaranteed cost is x0' P x0 at the design's x0", costs.get("guaranteed"), g,
                                       rtol=1e-9, detail=f"x0 = {np.array2string(x0, precision=4, separator=', ')}"))
            rows.append(stored_matches("single-mode cost = guaranteed cost", (costs.get("per_mode") or [None])[0],
                                       g, rtol=1e-9))
        elif costs.get("guaranteed") is not None:
            rows.append(Check("guaranteed cost without an x0", costs["guaranteed"], "null", False,
                              "the artifact states a guaranteed cost but no x0 it holds from"))
        dx = rb.x0 - rb.x_eq
        rows += response_rows(rb, type(rb.plant).INPUT_UNITS if rb.plant is not None else ())
        if beta != 1.0:
            rows.append(_discounted_cost_row(rb, cost, K, P, beta, dx))
        # a discounted guarantee bounds the discounted sum, not the plain cost the simulation integrates
        rows += simulation_checks(rb, guaranteed=float(dx @ P @ dx) if beta == 1.0 else None, cost=cont,
                                  sampled_cost=rb.sampled_costs[0] if rb.sampled_costs else None)
        if art.get("analysis"):
            from synth.analysis.furuta_roa import gain_certificate
            from synth.checks.furuta import analysis_rows
            from synth.controllers.furuta import filtered

            sat = (art.get("analysis", {}).get("sublevel_certificate") or {}).get("details", {}).get("saturation")
            rows += analysis_rows(rb, lambda T: filtered(rb.controller, T) if T else rb.controller,
                                  lambda: gain_certificate(rb.plant, K, cont.Q, cont.R, cont.N, saturation=sat))
        return rows

    def region_certificate(self, design, plant, *, saturation):
        from synth.analysis.furuta_roa import gain_certificate

        c = design.continuous_cost
        return gain_certificate(plant, design.controller.K, c.Q, c.R, c.N, saturation=saturation)

    def sweep_controller(self, design, *, filter_time: float | None):
        if not filter_time:
            return design.controller
        from synth.controllers.furuta import filtered

        return filtered(design.controller, filter_time)

    def summary_lines(self, art: dict[str, Any]) -> list[str]:
        lines = gain_lines(art["controller"]) if art.get("controller") else []
        g = (art.get("costs") or {}).get("guaranteed")
        if g is not None:
            lines.append(f"guaranteed cost = {g:.6g}")
        return lines + eigenvalue_line(art.get("certificates") or {})


def _discounted_cost_row(rb, cost, K: np.ndarray, P: np.ndarray, beta: float, dx: np.ndarray):
    """The discounted cost of the design loop from x0, ``sum_k beta^k [x_k; u_k]' W [x_k; u_k]`` along
    ``x_{k+1} = (A - B K) x_k``: ``x0' X x0`` with ``X = beta Acl' X Acl + [I; -K]' W [I; -K]`` (a Stein
    equation solved on its own), against the guarantee ``x0' P x0``."""
    import scipy.linalg

    from synth.checks.rows import Check

    A, B = rb.design_model.A, rb.design_model.B
    Acl = A - B @ K
    T = np.vstack([np.eye(A.shape[0]), -K])
    S = T.T @ cost.W @ T
    r = float(np.sqrt(beta))
    radius = float(np.abs(np.linalg.eigvals(r * Acl)).max())
    if radius >= 1.0:
        return Check("discounted closed-loop cost = x0'Px0 (Stein equation)", radius, "< 1 (sqrt(beta) rho(A - BK))",
                     False, f"the discounted loop diverges: sqrt(beta) rho(A - BK) = {radius:.6g}")
    X = scipy.linalg.solve_discrete_lyapunov(r * Acl.T, 0.5 * (S + S.T))
    got, want = float(dx @ X @ dx), float(dx @ P @ dx)
    rel = abs(got - want) / max(abs(want), 1e-300)
    return Check("discounted closed-loop cost = x0'Px0 (Stein equation)", rel, "<= 1e-08", rel <= 1e-8,
                 f"sum_k beta^k stage_k = {got:.8g} (beta = {beta:g}, sqrt(beta) rho(A - BK) = {radius:.4g}); "
                 f"guaranteed {want:.8g}")


METHOD = LQR()
register(METHOD)
