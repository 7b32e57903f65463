"""``method = "pfl"`` and ``"sida-pbc"``: the Furuta pendulum's nonlinear laws of seed 000
(partial feedback linearization, chapter 4; SIDA-PBC, chapter 5).  Their gains are given; the
design validates the conditions they claim, ``synth verify`` re-checks the passivity identity
and re-simulates the nonlinear closed loop."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from synth import spec_fields as sf
from synth.methods.base import Entries, Method, SpecContext
from synth.methods.common import design_x0

#: (5.32) re-derived: dH_d/dt + K_p z^2 on the reduced dynamics, relative to K_p z^2.
PASSIVITY_MATCH = 1e-8
#: The rig's safety cut-off |theta_u| > pi/4 (seed 000, appendix B), when the spec gives none.
DEFAULT_CUTOFF = math.pi / 4


@dataclass(frozen=True)
class FurutaLawSpec:
    """``[design]`` of ``method = "pfl"`` or ``"sida-pbc"``: the law's gains by name."""

    method: str
    params: dict[str, Any] = field(default_factory=dict)
    x0: np.ndarray | None = None
    cutoff: float | None = DEFAULT_CUTOFF

    @property
    def filter_time(self) -> float:
        return float(self.params.get("filter_time", 0.05))


class FurutaLaw(Method):
    """One of the two laws (the instance's ``name`` says which)."""

    sampling = "forbidden"
    sampling_hint = "seed 000"
    plants = ("furuta",)
    rechecked = frozenset({"costs", "certificates", "analysis.region_of_attraction.theta_u_deg",
                           "analysis.sublevel_certificate.theta_u_deg"})

    def __init__(self, name: str, summary: str, gains: tuple[str, ...]):
        self.name = name
        self.summary = summary
        self.gain_keys = gains
        self.keys = frozenset({"method", "x0", "filter_time", *gains})

    def parse(self, table: dict[str, Any], ctx: SpecContext) -> FurutaLawSpec:
        params: dict[str, Any] = {}
        for key, val in table.items():
            if key in ("method", "x0"):
                continue
            if key == "collocated":
                params[key] = sf.boolean(val, "design.collocated")
            else:
                params[key] = sf.number(val, f"design.{key}", nonnegative=key == "filter_time")
        return FurutaLawSpec(method=self.name, params=params,
                             x0=sf.vector(table["x0"], "design.x0") if "x0" in table else None,
                             cutoff=DEFAULT_CUTOFF if ctx.cutoff is None else ctx.cutoff)

    def _gains(self, params: dict[str, Any]):
        from synth.controllers.furuta import PFLGains, SidaGains

        cls = PFLGains if self.name == "pfl" else SidaGains
        return cls(**{k: params[k] for k in self.gain_keys if k in params})

    def solve(self, section: FurutaLawSpec, plant, *, period, jobs, progress):
        from synth.synthesis.furuta_laws import furuta_law

        x0 = design_x0(section.x0, plant.model.n)
        keys = {k: f"design.{k}" for k in (*self.gain_keys, "filter_time")} | {"plant": "plant.model"}
        with sf.spec_keys(keys, default="design"):
            return furuta_law(plant.plant, plant.model, self.name, self._gains(section.params),
                              filter_time=section.filter_time, cutoff=section.cutoff, x0=x0)

    def entries(self, design) -> Entries:
        g = design.gains
        law: dict[str, Any] = {"type": self.name, "filter_time": design.filter_time}
        certificates: dict[str, Any] = {}
        if self.name == "pfl":
            law.update(collocated=g.collocated, Kp=g.Kp, Kd=g.Kd,
                       structure="collocated (4.7)-(4.12): theta_a'' = v" if g.collocated
                       else "non-collocated (4.13)-(4.18): theta_u'' = w")
        else:
            law.update(k_e=g.k_e, k_a=g.k_a, K_k=g.K_k, k_u=g.k_u, K_p=g.K_p, K_I=g.K_I,
                       structure="collocated linearization (4.9) + outer law (5.31) with a PI on the passive output")
            certificates["sida_conditions"] = design.conditions.as_dict()
        law["cutoff"] = design.cutoff
        # the gains with the defaults filled in: what verify builds the law from
        inputs = {**dataclasses.asdict(g), "filter_time": design.filter_time}
        return Entries(controller=law, costs={"guaranteed": None}, design={"method": self.name, **inputs},
                       certificates=certificates)

    def region_certificate(self, design, plant, *, saturation):
        if self.name != "sida-pbc":
            return None
        from synth.analysis.furuta_roa import sida_certificate

        return sida_certificate(plant, design.gains, model="reduced", saturation=saturation)

    def sweep_controller(self, design, *, filter_time: float | None):
        if filter_time is None or filter_time == design.filter_time:
            return design.controller
        from synth.synthesis.furuta_laws import furuta_law

        return furuta_law(design.plant, design.model, self.name, design.gains, filter_time=filter_time,
                          cutoff=design.cutoff).controller

    def verify(self, rb, *, jobs):
        from synth.analysis.furuta_roa import hamiltonian_rate
        from synth.checks.rows import Check
        from synth.controllers.furuta import passive_output, sida_conditions
        from synth.simulate import CONVERGED, SETTLED, simulate
        from synth.synthesis.furuta_laws import furuta_law

        art = rb.art
        law = art["controller"]
        params = {k: v for k, v in art["design"].items() if k != "method"}
        cutoff = law.get("cutoff")
        g = self._gains(params)
        ctrl = furuta_law(rb.plant, rb.model, self.name, g, filter_time=float(params.get("filter_time", 0.05)),
                          cutoff=cutoff).controller
        rows: list[Check] = []
        if self.name == "sida-pbc":
            rng = np.random.default_rng(0)
            X = rng.uniform(-1, 1, (4, 200)) * np.array([[1.0], [3.0], [0.15], [2.0]])
            z = passive_output(rb.plant, g, X)
            rate = hamiltonian_rate(rb.plant, g, X, model="reduced")
            err = float(np.max(np.abs(rate + g.K_p * z**2)) / max(np.max(g.K_p * z**2), 1e-300))
            rows.append(Check("dH_d/dt = -K_p z^2 on the reduced dynamics (5.32)", err,
                              f"<= {PASSIVITY_MATCH:g}", err <= PASSIVITY_MATCH,
                              "200 random states, |theta_u| <= 0.15 rad; (5.27) re-derived"))
            cond = sida_conditions(rb.plant, g)
            K0 = cond.as_dict()["K_at_0"]
            rows.append(Check("K(0) < 0, so M_d > 0 at upright (5.28)-(5.29)", K0, "< 0", K0 < 0,
                              f"M_d > 0 for |theta_u| < {cond.md_positive_deg:.4g} deg, where K changes sign"))
        sim = art.get("simulation") or {}
        sat = sim.get("saturation")
        t_final = float(sim.get("t_final") or 10.0)
        limits = {2: cutoff if cutoff else math.pi / 2}
        tr = simulate(rb.plant.dynamics, ctrl, rb.x0, t_final=t_final, x_eq=rb.x_eq, u_eq=rb.u_eq, saturation=sat,
                      angle_limits=limits, converge_tol=1e-2, n_inputs=1)
        where = (f"x0 = {np.array2string(rb.x0, precision=3, separator=', ')}, {t_final:g} s, "
                 f"saturation {sat}, cut-off {cutoff:.3g} rad" if cutoff else "")
        if self.name == "pfl":
            # what PFL promises: the linearized coordinate follows its PD to rest
            idx = 0 if law.get("collocated", True) else 2
            name = "theta_a" if idx == 0 else "theta_u"
            final = float(abs(tr.x[-1, idx] - rb.x_eq[idx]))
            peak = float(np.max(np.abs(tr.x[:, idx] - rb.x_eq[idx])))
            other = 2 if idx == 0 else 0
            rows.append(Check(f"nonlinear furuta: linearized coordinate {name} -> 0", final / max(peak, 1e-300),
                              "<= 1e-2 peak", final <= 1e-2 * max(peak, 1e-12),
                              f"{tr.status} at {tr.t_end:.3g} s; the internal dynamics are not controlled by PFL "
                              f"(seed 000 sections 4.1-4.2): final {rb.model.state_names[other]} = "
                              f"{tr.x[-1, other]:.3g}; {where}"))
            return rows
        rows.append(Check("nonlinear furuta: comes to rest upright", tr.final_deviation, "converged or settled",
                          tr.status in (CONVERGED, SETTLED),
                          f"{tr.status}; max |u| {np.abs(tr.u).max():.3g} V; {where}"))
        roa = (art.get("analysis") or {}).get("region_of_attraction")
        if roa:
            start = abs(math.degrees(rb.x0[2]))
            rows.append(Check("region of attraction contains the start", roa["theta_u_deg"], f">= {start:.3g} deg",
                              roa["theta_u_deg"] >= start - 1e-9,
                              f"swept |theta_u(0)| <= {max(abs(v) for v in roa['grid_deg']):g} deg from rest"))
        from synth.analysis.furuta_roa import sida_certificate
        from synth.checks.furuta import analysis_rows

        def controller_for(filter_time):
            T = float(params.get("filter_time", 0.05)) if filter_time is None else float(filter_time)
            return furuta_law(rb.plant, rb.model, self.name, g, filter_time=T, cutoff=cutoff).controller

        sat_cert = ((art.get("analysis") or {}).get("sublevel_certificate") or {}).get("details", {})
        rows += analysis_rows(rb, controller_for,
                              (lambda: sida_certificate(rb.plant, g, model="reduced", saturation=sat))
                              if self.name == "sida-pbc" and sat_cert is not None else None)
        return rows

    def summary_lines(self, art: dict[str, Any]) -> list[str]:
        law = art["controller"]
        gains = {k: v for k, v in law.items() if k not in ("type", "structure", "cutoff", "filter_time")}
        ft = law.get("filter_time")
        return [
            f"{law.get('structure', law['type'])}",
            ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in gains.items()),
            f"velocities: {'exact' if not ft else f'dirty derivative s/({ft:g} s + 1)'}"
            + (f", cut-off |theta_u| > {law['cutoff']:.4g} rad" if law.get("cutoff") else ""),
        ]


PFL = FurutaLaw("pfl", "partial feedback linearization of the Furuta pendulum (seed 000, ch. 4)",
                ("collocated", "Kp", "Kd"))
SIDA_PBC = FurutaLaw("sida-pbc", "SIDA-PBC, passivity-based control of the Furuta pendulum (seed 000, ch. 5)",
                     ("k_e", "k_a", "K_k", "k_u", "K_p", "K_I"))
