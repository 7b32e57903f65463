"""``method = "pid"``: the two-loop discrete PID of seed 003 for the reaction-wheel pendulum.

Its gains are given; the design certifies the sampled linear closed loop, and ``synth verify``
re-runs the seed's pulse and offset experiments on the nonlinear plant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from synth import spec_fields as sf
from synth.methods.base import Entries, Method, SpecContext
from synth.methods.common import CLOSED_LOOP_EIGENVALUES_SCHEMA, FILTER_TIME_SCHEMA, cplx, design_x0, eigenvalue_line
from synth.methods.registry import register

_LOOP_KEYS = {"Kp", "Ki", "Kd"}


@dataclass(frozen=True)
class PIDSpec:
    """``[design]`` of ``method = "pid"``: the two loops' gains and the law's settings."""

    method: str
    pendulum: tuple[float, float, float]
    wheel: tuple[float, float, float]
    filter_time: float | None = None
    antiwindup: float | None = None
    saturation: float | None = None
    x0: np.ndarray | None = None


class PID(Method):
    name = "pid"
    schema_properties = {
        "design": {
            "filter_time": FILTER_TIME_SCHEMA,
            **{loop: {"description": f"the {what} loop's PID gains",
                      "properties": {"Kp": {"description": "proportional gain"}, "Ki": {"description": "integral gain"},
                                     "Kd": {"description": "derivative gain"}}}
               for loop, what in (("pendulum", "pendulum-angle"), ("wheel", "wheel-speed"))},
            "antiwindup": {"description": "the anti-windup gain"},
            "saturation": {"description": "the input limit [V] (null: none)"},
        },
        "certificates": {
            "closed_loop_eigenvalues": CLOSED_LOOP_EIGENVALUES_SCHEMA,
            "max_abs_eigenvalue": {"description": "pid: the sampled closed loop's spectral radius", "type": "number",
                                   "minimum": 0},
            "wheel_angle_eigenvalue_removed": {
                "description": "pid: the wheel angle's eigenvalue at z = 1 is left out of max_abs_eigenvalue",
                "type": "boolean"},
        },
    }
    artifact_schema = {
        "properties": {
            "sampling_period": {"type": "number"},
            "controller": {"required": ["type", "structure"],
                           "properties": {"type": {"const": "pid"},
                                          "structure": {"description": "the law in words, with its equation numbers",
                                                        "type": "string"}}},
            "design": {"properties": {"method": {"const": "pid"}}},
            "certificates": {"required": ["closed_loop_eigenvalues"]},
        },
    }
    summary = "the two-loop discrete PID of seed 003 (reaction-wheel pendulum)"
    keys = frozenset({"method", "x0", "filter_time", "antiwindup", "saturation", "pendulum", "wheel"})
    sampling = "required"
    sampling_hint = "T_s = 0.01 s in seed 003"
    plants = ("reaction_wheel",)
    rechecked = frozenset({"costs", "certificates"})

    def parse(self, table: dict[str, Any], ctx: SpecContext) -> PIDSpec:
        loops = {}
        for loop in ("pendulum", "wheel"):
            g = sf.table(sf.required(table, loop, "design", "the PID gains Kp, Ki, Kd of this loop"), f"design.{loop}")
            sf.check_keys(g, _LOOP_KEYS, f"design.{loop}")
            loops[loop] = tuple(sf.number(sf.required(g, k, f"design.{loop}", "missing gain"), f"design.{loop}.{k}")
                                for k in ("Kp", "Ki", "Kd"))
        opt = {k: sf.number(table[k], f"design.{k}") for k in ("filter_time", "antiwindup", "saturation")
               if k in table}
        return PIDSpec(method=self.name, x0=sf.vector(table["x0"], "design.x0") if "x0" in table else None,
                       **loops, **opt)

    def solve(self, section: PIDSpec, plant, *, period):
        from synth.controllers.reaction_wheel_pid import PIDGains, ReactionWheelPID
        from synth.synthesis.pid import pid

        model = plant.model
        x0 = design_x0(section.x0, model.n)
        keys = {"period": "sampling.period", "filter_time": "design.filter_time",
                "antiwindup": "design.antiwindup", "saturation": "design.saturation", "model": "plant"}
        with sf.spec_keys(keys, default="design"):
            law = ReactionWheelPID(PIDGains(*section.pendulum), PIDGains(*section.wheel), period=period,
                                   **{k: v for k in ("filter_time", "antiwindup", "saturation")
                                      if (v := getattr(section, k)) is not None})
            return pid(model, law, x0=x0)

    def entries(self, design) -> Entries:
        law = {**design.pid.to_json(),
               "structure": "V = C1(e1) + C2(e2), e1 = Theta, e2 = dTheta_r from the wheel angle by (33)-(34)"}
        # the law's inputs with the defaults filled in (a saturation only when there is one)
        design_entry = {k: v for k, v in design.pid.as_dict().items() if k != "period" and v is not None}
        return Entries(
            controller=law,
            costs={"guaranteed": None},
            design=design_entry,
            certificates={"closed_loop_eigenvalues": cplx(design.closed_loop_eigenvalues),
                          "max_abs_eigenvalue": design.max_abs_eigenvalue, "wheel_angle_eigenvalue_removed": True},
        )

    def verify(self, rb):
        from synth.analysis.reaction_wheel import offset_test, pulse_test
        from synth.checks.rows import Check, stored_matches
        from synth.controllers.reaction_wheel_pid import ReactionWheelPID
        from synth.synthesis.pid import linear_closed_loop
        from synth.tolerances import STABILITY_MARGIN

        art = rb.art
        law = art["controller"]
        ctrl = ReactionWheelPID.from_json(law, period=rb.time.period)
        ev = linear_closed_loop(rb.model, ctrl, include_wheel_angle=False)
        zmax = float(np.max(np.abs(ev)))
        rows = []
        if art["status"] != "optimal":
            rows.append(Check("design status", art["status"], "optimal", False,
                              "the given gains do not stabilize the linear closed loop"))
        rows.append(Check("sampled linear closed loop: max |z|", zmax, "< 1", zmax < 1 - STABILITY_MARGIN,
                          "plant ZOH at T_s with the PID's integrators, filters and delays; the structural "
                          "z = 1 of the unregulated wheel angle removed"))
        stored = np.array([complex(*z) for z in art["certificates"]["closed_loop_eigenvalues"]])
        diff = (float(np.max(np.abs(np.sort_complex(stored) - np.sort_complex(ev)))) if stored.size == ev.size
                else np.inf)
        rows.append(Check("stored eigenvalues = recomputed", diff, "<= 1e-9", diff <= 1e-9))
        rows.append(stored_matches("stored max |z| = recomputed", art["certificates"].get("max_abs_eigenvalue"), zmax,
                                   rtol=1e-12))
        if rb.plant is None:
            return rows
        sat = ctrl.saturation
        pulse = pulse_test(rb.plant, ctrl, saturation=sat)
        rows.append(Check("nonlinear: 10 V, 0.1 s pulse, stays up", pulse.first_peak, "no fall in 10 s",
                          not pulse.fell, _detail(pulse)))
        theta0 = float(rb.x0[0])
        if theta0:
            off = offset_test(rb.plant, ctrl, theta0=theta0, saturation=sat)
            rows.append(Check(f"nonlinear: start {theta0:g} rad away, stays up", off.final_error,
                              "no fall in 10 s", not off.fell, _detail(off)))
        return rows

    def summary_lines(self, art: dict[str, Any]) -> list[str]:
        law = art["controller"]
        lines = [f"{loop} loop: Kp = {law[loop]['Kp']:.6g}, Ki = {law[loop]['Ki']:.6g}, Kd = {law[loop]['Kd']:.6g}"
                 for loop in ("pendulum", "wheel")]
        lines.append(f"T_s = {law['period']:g} s, T_f = {law['filter_time']:g} s, k_b = {law['antiwindup']:g}, "
                     "saturation = " + ("none" if law["saturation"] is None else f"{law['saturation']:g} V"))
        return lines + eigenvalue_line(art.get("certificates") or {})


def _detail(r) -> str:
    if r.fell:
        return f"fell at {r.t_end:.3g} s (max |V| {r.max_voltage:.3g} V, wheel speed {r.wheel_speed_end:.3g} rad/s)"
    settle = "not within 5 s" if r.settling_time is None else f"{r.settling_time:.3g} s"
    return (f"first peak {r.first_peak:.4g} rad, settles (+-3e-4 rad) in {settle}, "
            f"error at 5 s {r.final_error:.2g} rad, max |V| {r.max_voltage:.3g} V")


METHOD = PID()
register(METHOD)
