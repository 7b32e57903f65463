"""Checks of ``pfl`` and ``sida-pbc`` artifacts (seed 000): the passivity identity of SIDA-PBC,
its conditions at upright, and the nonlinear closed loop re-simulated as on the rig."""

from __future__ import annotations

import math

import numpy as np

from synth.simulate import CONVERGED, SETTLED, simulate
from synth.verify.checks import Check
from synth.verify.rebuild import Rebuilt

#: (5.32) re-derived: dH_d/dt + K_p z^2 on the reduced dynamics, relative to K_p z^2.
PASSIVITY_MATCH = 1e-8


def furuta_law_checks(rb: Rebuilt) -> list[Check]:
    """Rows for a Furuta law: certificate identities, then the simulation from ``x0``."""
    from synth.controllers.furuta import (
        SidaGains,
        controller_from_design,
        passive_output,
        sida_conditions,
    )
    from synth.roa import hamiltonian_rate

    art = rb.art
    law = art["controller"]
    params = dict(art["design"])
    cutoff = law.get("cutoff")
    ctrl = controller_from_design(rb.plant, params, cutoff=cutoff)
    rows: list[Check] = []
    if law["type"] == "sida-pbc":
        g = SidaGains.from_mapping(params)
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
    if law["type"] == "pfl":
        # what PFL promises: the linearized coordinate follows its PD to rest
        idx = 0 if law.get("collocated", True) else 2
        name = "theta_a" if idx == 0 else "theta_u"
        final = float(abs(tr.x[-1, idx] - rb.x_eq[idx]))
        peak = float(np.max(np.abs(tr.x[:, idx] - rb.x_eq[idx])))
        ok = final <= 1e-2 * max(peak, 1e-12)
        other = 2 if idx == 0 else 0
        rows.append(Check(f"nonlinear furuta: linearized coordinate {name} -> 0", final / max(peak, 1e-300),
                          "<= 1e-2 peak", ok,
                          f"{tr.status} at {tr.t_end:.3g} s; the internal dynamics are not controlled by PFL "
                          f"(seed 000 sections 4.1-4.2): final {rb.model.state_names[other]} = "
                          f"{tr.x[-1, other]:.3g}; {where}"))
        return rows
    rows.append(Check("nonlinear furuta: comes to rest upright", tr.final_deviation, "converged or settled",
                      tr.status in (CONVERGED, SETTLED), f"{tr.status}; max |u| {np.abs(tr.u).max():.3g} V; {where}"))
    roa = (art.get("analysis") or {}).get("region_of_attraction")
    if roa:
        start = abs(math.degrees(rb.x0[2]))
        rows.append(Check("region of attraction contains the start", roa["theta_u_deg"], f">= {start:.3g} deg",
                          roa["theta_u_deg"] >= start - 1e-9,
                          f"swept |theta_u(0)| <= {max(abs(v) for v in roa['grid_deg']):g} deg from rest"))
    return rows
