"""``method = "pfl"`` and ``"sida-pbc"``: the Furuta pendulum's nonlinear laws of seed 000
(partial feedback linearization, chapter 4; SIDA-PBC, chapter 5), two methods on a small shared
base (:class:`FurutaLaw`).  Their gains are given; the design validates the conditions they
claim, ``synth verify`` re-checks the passivity identity (SIDA-PBC) and re-simulates the
nonlinear closed loop."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from synth import spec_fields as sf
from synth import tolerances
from synth.methods.base import Entries, Method, RegionSweep, SpecContext
from synth.methods.common import FILTER_TIME_SCHEMA, design_x0
from synth.methods.registry import register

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


def _law_schema(method: str, title: str, gains: dict[str, str]) -> dict[str, Any]:
    """A Furuta law's block of the artifact schema (:attr:`Method.artifact_schema`): its controller entry
    (``type`` the method, the law in words, its gains), on the Furuta pendulum."""
    number = {"type": ["number", "null"], "exclusiveMinimum": 0}
    law = {
        "title": title,
        "type": ["object", "null"],
        "required": ["type", "structure", "filter_time", *gains, "cutoff"],
        "properties": {
            "type": {"description": "the method", "const": method},
            "structure": {"description": "the law in words, with its equation numbers", "type": "string"},
            "filter_time": {"description": "the velocity filter's time constant [s] (0: exact velocities)",
                            "type": "number", "minimum": 0},
            **{k: ({"description": d, "type": "boolean"} if k == "collocated" else {"description": d, "type": "number"})
               for k, d in gains.items()},
            "cutoff": {"description": "angle [rad] past which a run stops (null: none)", **number},
        },
    }
    return {"properties": {"controller": law, "plant": {"properties": {"model": {"const": "furuta"}}},
                           "design": {"properties": {"method": {"const": method}}}}}


def _design_keys(gains: dict[str, str]) -> dict[str, Any]:
    """A Furuta law's keys of ``design`` (:attr:`Method.schema_properties`): its gains (described, as in
    ``controller``) and the filter's time constant."""
    return {"design": {"filter_time": FILTER_TIME_SCHEMA, **{k: {"description": d} for k, d in gains.items()}}}


#: The gains of the two laws by key, in words (their schema's descriptions).
PFL_GAINS = {"collocated": "collocated (true) or non-collocated linearization", "Kp": "proportional gain",
             "Kd": "derivative gain"}
SIDA_GAINS = {"k_e": "SIDA-PBC gain k_e of (5.31)", "k_a": "SIDA-PBC gain k_a", "K_k": "SIDA-PBC gain K_k",
              "k_u": "SIDA-PBC gain k_u", "K_p": "the PI's proportional gain on the passive output",
              "K_I": "the PI's integral gain on the passive output"}


class FurutaLaw(RegionSweep, Method):
    """What the two laws share: the spec section of gains by name, the solve, the sweep's
    controller, the summary lines and the nonlinear run of ``synth verify``.  A law sets
    :attr:`gain_keys`, :meth:`gains` (its gains object), :meth:`law` (the library call), its
    artifact ``controller`` entries (:meth:`law_entries`) and its rows (:meth:`law_rows`)."""

    schema_properties = {"design": {"filter_time": FILTER_TIME_SCHEMA}}
    sampling = "forbidden"
    sampling_hint = "seed 000"
    plants = ("furuta",)
    rechecked = frozenset({"costs", "certificates", "analysis.region_of_attraction.theta_u_deg",
                           "analysis.sublevel_certificate.theta_u_deg"})
    #: The law's gains, by their ``[design]`` keys (``keys`` adds ``method``, ``x0``, ``filter_time``).
    gain_keys: tuple[str, ...] = ()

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

    def gains(self, params: dict[str, Any]):
        """The law's gains object from the section's (or the artifact's) parameters."""
        raise NotImplementedError

    def law(self, plant, model, gains, *, filter_time: float, cutoff: float | None, x0=None):
        """The library call (:mod:`synth.synthesis.furuta_laws`): the validated law as a design."""
        raise NotImplementedError

    def solve(self, section: FurutaLawSpec, plant, *, period):
        x0 = design_x0(section.x0, plant.model.n)
        keys = {k: f"design.{k}" for k in (*self.gain_keys, "filter_time")} | {"plant": "plant.model"}
        with sf.spec_keys(keys, default="design"):
            return self.law(plant.plant, plant.model, self.gains(section.params), filter_time=section.filter_time,
                            cutoff=section.cutoff, x0=x0)

    def law_entries(self, design) -> tuple[dict[str, Any], dict[str, Any]]:
        """The law's gains and structure in ``controller``, and its ``certificates``."""
        raise NotImplementedError

    def entries(self, design) -> Entries:
        g = design.gains
        law: dict[str, Any] = {"type": self.name, "filter_time": design.filter_time}
        gains, certificates = self.law_entries(design)
        law.update(gains)
        law["cutoff"] = design.cutoff
        # the gains with the defaults filled in: what verify builds the law from
        inputs = {**dataclasses.asdict(g), "filter_time": design.filter_time}
        return Entries(controller=law, costs={"guaranteed": None}, design={"method": self.name, **inputs},
                       certificates=certificates)

    def sweep_controller(self, design, *, filter_time: float | None):
        if filter_time is None or filter_time == design.filter_time:
            return design.controller
        return self.law(design.plant, design.model, design.gains, filter_time=filter_time,
                        cutoff=design.cutoff).controller

    def law_rows(self, rb, g, law: dict[str, Any], tr, where: str, controller_for) -> list:
        """The law's rows after the identity checks: what its nonlinear run ``tr`` must show."""
        raise NotImplementedError

    def identity_rows(self, rb, g) -> list:
        """Rows the law's identities give before any simulation (none by default)."""
        return []

    def verify(self, rb):
        from synth.simulate import simulate

        art = rb.art
        law = art["controller"]
        params = {k: v for k, v in art["design"].items() if k != "method"}
        cutoff = law.get("cutoff")
        g = self.gains(params)

        def controller_for(filter_time):
            T = float(params.get("filter_time", 0.05)) if filter_time is None else float(filter_time)
            return self.law(rb.plant, rb.model, g, filter_time=T, cutoff=cutoff).controller

        ctrl = controller_for(None)
        rows = self.identity_rows(rb, g)
        sim = art.get("simulation") or {}
        sat = sim.get("saturation")
        t_final = float(sim.get("t_final") or 10.0)
        limits = {2: cutoff if cutoff else math.pi / 2}
        tr = simulate(rb.plant.dynamics, ctrl, rb.x0, t_final=t_final, x_eq=rb.x_eq, u_eq=rb.u_eq, saturation=sat,
                      angle_limits=limits, converge_tol=1e-2, n_inputs=1)
        where = (f"x0 = {np.array2string(rb.x0, precision=3, separator=', ')}, {t_final:g} s, "
                 f"saturation {sat}, cut-off {cutoff:.3g} rad" if cutoff else "")
        return rows + self.law_rows(rb, g, law, tr, where, controller_for)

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


class PFL(FurutaLaw):
    """Partial feedback linearization (seed 000, chapter 4): collocated or not."""

    name = "pfl"
    schema_properties = _design_keys(PFL_GAINS)
    artifact_schema = _law_schema("pfl", "partial feedback linearization with a PD (seed 000 chapter 4)", PFL_GAINS)
    summary = "partial feedback linearization of the Furuta pendulum (seed 000, ch. 4)"
    gain_keys = ("collocated", "Kp", "Kd")
    keys = frozenset({"method", "x0", "filter_time", *gain_keys})

    def gains(self, params):
        from synth.controllers.furuta import PFLGains

        return PFLGains(**{k: params[k] for k in self.gain_keys if k in params})

    def law(self, plant, model, gains, *, filter_time, cutoff, x0=None):
        from synth.synthesis.furuta_laws import pfl_law

        return pfl_law(plant, model, gains, filter_time=filter_time, cutoff=cutoff, x0=x0)

    def law_entries(self, design):
        g = design.gains
        return ({"collocated": g.collocated, "Kp": g.Kp, "Kd": g.Kd,
                 "structure": "collocated (4.7)-(4.12): theta_a'' = v" if g.collocated
                 else "non-collocated (4.13)-(4.18): theta_u'' = w"}, {})

    def law_rows(self, rb, g, law, tr, where, controller_for):
        from synth.checks.rows import Check

        # what PFL promises: the linearized coordinate follows its PD to rest
        idx = 0 if law.get("collocated", True) else 2
        name = "theta_a" if idx == 0 else "theta_u"
        final = float(abs(tr.x[-1, idx] - rb.x_eq[idx]))
        peak = float(np.max(np.abs(tr.x[:, idx] - rb.x_eq[idx])))
        other = 2 if idx == 0 else 0
        return [Check(f"nonlinear furuta: linearized coordinate {name} -> 0", final / max(peak, 1e-300),
                      "<= 1e-2 peak", final <= 1e-2 * max(peak, 1e-12),
                      f"{tr.status} at {tr.t_end:.3g} s; the internal dynamics are not controlled by PFL "
                      f"(seed 000 sections 4.1-4.2): final {rb.model.state_names[other]} = "
                      f"{tr.x[-1, other]:.3g}; {where}")]


class SidaPBC(FurutaLaw):
    """SIDA-PBC (seed 000, chapter 5): the collocated linearization, an outer passivity-based law
    with a PI on the passive output; its Hamiltonian gives a sublevel-set certificate."""

    name = "sida-pbc"
    schema_properties = {
        **_design_keys(SIDA_GAINS),
        "certificates": {"sida_conditions": {"description": "sida-pbc: where the conditions (5.33)-(5.38) hold",
                                             "type": "object"}},
    }
    artifact_schema = _law_schema("sida-pbc", "SIDA-PBC (seed 000 chapter 5)", SIDA_GAINS)
    summary = "SIDA-PBC, passivity-based control of the Furuta pendulum (seed 000, ch. 5)"
    gain_keys = ("k_e", "k_a", "K_k", "k_u", "K_p", "K_I")
    keys = frozenset({"method", "x0", "filter_time", *gain_keys})

    def gains(self, params):
        from synth.controllers.furuta import SidaGains

        return SidaGains(**{k: params[k] for k in self.gain_keys if k in params})

    def law(self, plant, model, gains, *, filter_time, cutoff, x0=None):
        from synth.synthesis.furuta_laws import sida_pbc_law

        return sida_pbc_law(plant, model, gains, filter_time=filter_time, cutoff=cutoff, x0=x0)

    def law_entries(self, design):
        g = design.gains
        return ({"k_e": g.k_e, "k_a": g.k_a, "K_k": g.K_k, "k_u": g.k_u, "K_p": g.K_p, "K_I": g.K_I,
                 "structure": "collocated linearization (4.9) + outer law (5.31) with a PI on the passive output"},
                {"sida_conditions": design.conditions.as_dict()})

    def region_certificate(self, design, plant, *, saturation):
        from synth.analysis.furuta_roa import sida_certificate

        return sida_certificate(plant, design.gains, model="reduced", saturation=saturation)

    def identity_rows(self, rb, g):
        from synth.analysis.furuta_roa import hamiltonian_rate
        from synth.checks.rows import Check
        from synth.controllers.furuta import passive_output, sida_conditions

        rng = np.random.default_rng(0)
        X = rng.uniform(-1, 1, (4, 200)) * np.array([[1.0], [3.0], [0.15], [2.0]])
        z = passive_output(rb.plant, g, X)
        rate = hamiltonian_rate(rb.plant, g, X, model="reduced")
        err = float(np.max(np.abs(rate + g.K_p * z**2)) / max(np.max(g.K_p * z**2), 1e-300))
        cond = sida_conditions(rb.plant, g)
        K0 = cond.as_dict()["K_at_0"]
        return [Check("dH_d/dt = -K_p z^2 on the reduced dynamics (5.32)", err, f"<= {tolerances.PASSIVITY:g}",
                      err <= tolerances.PASSIVITY, "200 random states, |theta_u| <= 0.15 rad; (5.27) re-derived"),
                Check("K(0) < 0, so M_d > 0 at upright (5.28)-(5.29)", K0, "< 0", K0 < 0,
                      f"M_d > 0 for |theta_u| < {cond.md_positive_deg:.4g} deg, where K changes sign")]

    def law_rows(self, rb, g, law, tr, where, controller_for):
        from synth.analysis.furuta_roa import sida_certificate
        from synth.checks.furuta import analysis_rows
        from synth.checks.rows import Check
        from synth.simulate import CONVERGED, SETTLED

        art = rb.art
        sat = (art.get("simulation") or {}).get("saturation")
        rows = [Check("nonlinear furuta: comes to rest upright", tr.final_deviation, "converged or settled",
                      tr.status in (CONVERGED, SETTLED), f"{tr.status}; max |u| {np.abs(tr.u).max():.3g} V; {where}")]
        roa = (art.get("analysis") or {}).get("region_of_attraction")
        if roa:
            start = abs(math.degrees(rb.x0[2]))
            rows.append(Check("region of attraction contains the start", roa["theta_u_deg"], f">= {start:.3g} deg",
                              roa["theta_u_deg"] >= start - 1e-9,
                              f"swept |theta_u(0)| <= {max(abs(v) for v in roa['grid_deg']):g} deg from rest"))
        sat_cert = ((art.get("analysis") or {}).get("sublevel_certificate") or {}).get("details", {})
        rows += analysis_rows(rb, controller_for,
                              (lambda: sida_certificate(rb.plant, g, model="reduced", saturation=sat))
                              if sat_cert is not None else None)
        return rows


PFL_METHOD = PFL()
SIDA_PBC_METHOD = SidaPBC()
register(PFL_METHOD)
register(SIDA_PBC_METHOD)
