"""Checks of single-gain designs (``lqr``, ``place``) and the simulations all designs share."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from synth import tolerances
from synth.linear import as_matrix
from synth.sampling import QuadraticCost, discretize_cost
from synth.simulate import CONVERGED, SETTLED, default_horizon, simulate
from synth.synthesis.lqr import lqr_gain, riccati_residual
from synth.verify.checks import Check
from synth.verify.rebuild import Rebuilt

#: Simulated cost of an unsaturated linear LQR loop must equal x0' P x0 to this relative error.
SIM_COST_MATCH = 1e-6
#: Integral of z'z along the continuous plant versus the discrete sum (ODE accuracy bound).
SAMPLED_COST_MATCH = 1e-7


def _fmt(v: float) -> str:
    return f"{v:.3g}"


def discretization_checks(rb: Rebuilt, continuous_costs: list[QuadraticCost] | None) -> list[Check]:
    """The stored ``Ad, Bd`` and sampled costs equal a fresh exact discretization."""
    art = rb.art
    if rb.period is None:
        return []
    disc = art["discretization"]
    Ad = as_matrix(disc["Ad"], "discretization.Ad", shape=(rb.model.n, rb.model.n))
    Bd = as_matrix(disc["Bd"], "discretization.Bd", shape=(rb.model.n, rb.model.m))
    err = max(np.abs(Ad - rb.design_model.A).max(), np.abs(Bd - rb.design_model.B).max())
    scale = max(1.0, np.abs(rb.design_model.A).max())
    rows = [Check("Ad, Bd = expm of (59)", err, f"<= {_fmt(1e-10 * scale)}", err <= 1e-10 * scale,
                  f"T = {rb.period:g} s, re-discretized from model.A, model.B")]
    if continuous_costs:
        for i, (c, s) in enumerate(zip(continuous_costs, rb.sampled_costs)):
            Wd = discretize_cost(rb.model, c, rb.period).W
            rel = np.linalg.norm(s.W - Wd) / max(np.linalg.norm(Wd), 1e-300)
            rows.append(Check(f"[Ed Fd]'[Ed Fd] = sampled cost (62), output {i}", rel, "<= 1e-09",
                              rel <= 1e-9, "Van Loan integral recomputed"))
    return rows


def lqr_checks(rb: Rebuilt) -> list[Check]:
    """Riccati certificate of an ``lqr`` artifact."""
    art = rb.art
    d = art["design"]
    n, m = rb.model.n, rb.model.m
    cont = QuadraticCost.from_weights(d["Q"], d["R"], d["N"], n=n, m=m, check=False)
    rows = discretization_checks(rb, [cont])
    cost = rb.sampled_costs[0] if rb.period is not None else cont
    P = as_matrix(art["controller"]["lyapunov"][0], "controller.lyapunov[0]", shape=(n, n))
    K = rb.controller.K
    res = riccati_residual(rb.design_model, cost, P)
    rows.append(Check("Riccati residual", res, f"<= {_fmt(tolerances.RICCATI_RESIDUAL)}",
                      res <= tolerances.RICCATI_RESIDUAL,
                      "discrete ARE" if rb.period is not None else "continuous ARE (C.4)"))
    lam = np.linalg.eigvalsh(0.5 * (P + P.T))
    rows.append(Check("P > 0 (min eigenvalue)", float(lam.min()), "> 0", lam.min() > 0))
    Kopt = lqr_gain(rb.design_model, cost, P)
    rel = np.linalg.norm(K - Kopt) / max(np.linalg.norm(Kopt), 1e-300)
    rows.append(Check("K = optimal gain of P", rel, "<= 1e-08", rel <= 1e-8,
                      "K = (R + B'PB)^-1 (B'PA + N')" if rb.period is not None else "K = R^-1 (B'P + N')"))
    return rows


def place_checks(rb: Rebuilt) -> list[Check]:
    """The closed-loop eigenvalues are the requested poles."""
    req = np.array([complex(a, b) for a, b in rb.art["design"]["poles"]])
    target = np.exp(req * rb.period) if rb.period is not None else req
    cl = np.linalg.eigvals(rb.design_model.A - rb.design_model.B @ rb.controller.K)
    cost = np.abs(target[:, None] - cl[None, :])
    r, c = linear_sum_assignment(cost)
    dist = float(np.max(cost[r, c] / np.maximum(1.0, np.abs(target[r]))))
    rows = discretization_checks(rb, None)
    rows.append(Check("closed-loop poles = requested", dist, f"<= {_fmt(tolerances.POLE_MATCH)}",
                      dist <= tolerances.POLE_MATCH,
                      "z = exp(sT)" if rb.period is not None else "s-plane"))
    return rows


def stability_check(rb: Rebuilt) -> Check:
    """Every closed-loop eigenvalue of a single-gain design is inside the stability region."""
    cl = np.linalg.eigvals(rb.design_model.A - rb.design_model.B @ rb.controller.K)
    if rb.period is not None:
        v = float(np.max(np.abs(cl)))
        return Check("closed loop stable: max |z|", v, "< 1", v < 1.0)
    v = float(np.max(cl.real))
    return Check("closed loop stable: max Re(s)", v, "< 0", v < 0.0)


def horizon(rb: Rebuilt) -> float:
    """Simulation horizon: the spec's ``t_final`` or one from the slowest closed-loop mode."""
    sim = rb.art.get("simulation") or {}
    if sim.get("t_final"):
        return float(sim["t_final"])
    ev = []
    for K in rb.controller.gains:
        ev.extend(np.linalg.eigvals(rb.design_model.A - rb.design_model.B @ K))
    ev = np.array(ev)
    if rb.controller.n_modes > 1:
        stable = [e for e in ev if (abs(e) < 1 if rb.period else e.real < 0)]
        ev = np.array(stable) if stable else ev
    return default_horizon(ev, rb.period)


def simulation_checks(rb: Rebuilt, *, guaranteed: float | None, cost_index: int | None = 0,
                      exact_cost: bool = True) -> list[Check]:
    """Simulate from ``x0`` on the linear model and, for built-in plants, the nonlinear one."""
    art = rb.art
    sim = art.get("simulation") or {}
    sat = sim.get("saturation")
    noise = sim.get("noise_std")
    seed = int(sim.get("seed") or 0)
    t_final = horizon(rb)
    cont_costs = _continuous_costs(rb)
    W = cont_costs[cost_index] if (cont_costs and cost_index is not None) else None
    Wd = rb.sampled_costs[cost_index] if (rb.sampled_costs and cost_index is not None) else None
    rows: list[Check] = []
    x0 = rb.x0
    lin = simulate(rb.model, rb.controller, x0, t_final=t_final, period=rb.period, cost=W, sampled_cost=Wd,
                   saturation=sat, noise_std=noise, seed=seed)
    where = f"x0 = {np.array2string(x0, precision=4, separator=', ')}, {t_final:g} s"
    rows.append(Check("linear plant: state converges", lin.final_deviation, "<= 1e-3 peak",
                      lin.status == CONVERGED, f"{lin.status}; {where}"))
    if W is not None and guaranteed is not None:
        if exact_cost and not lin.saturated and noise is None:
            rel = abs(lin.cost - guaranteed) / max(abs(guaranteed), 1e-300)
            rows.append(Check("linear plant: simulated cost = x0'Px0", rel, f"<= {_fmt(SIM_COST_MATCH)}",
                              rel <= SIM_COST_MATCH, f"simulated {lin.cost:.6g}, guaranteed {guaranteed:.6g}"))
        else:
            ok = lin.cost <= guaranteed * (1 + tolerances.COST_BOUND)
            rows.append(Check("linear plant: simulated cost <= guarantee", lin.cost, f"<= {guaranteed:.6g}", ok))
    if Wd is not None and lin.sampled_cost is not None and noise is None and lin.status != "diverged":
        rel = abs(lin.cost - lin.sampled_cost) / max(abs(lin.sampled_cost), 1e-300)
        rows.append(Check("integral z'z = discrete sum (Theorem 2)", rel, f"<= {_fmt(SAMPLED_COST_MATCH)}",
                          rel <= SAMPLED_COST_MATCH,
                          f"integral {lin.cost:.8g}, sum {lin.sampled_cost:.8g}"))
    if rb.plant is not None and sim.get("nonlinear", True):
        limits = {i: np.pi / 2 for i in type(rb.plant).ANGLE_STATES[:1]}
        nl = simulate(rb.plant.dynamics, rb.controller, rb.x_eq + (x0 - rb.x_eq), t_final=t_final,
                      period=rb.period, x_eq=rb.x_eq, u_eq=rb.u_eq, cost=W, saturation=sat,
                      noise_std=noise, seed=seed, angle_limits=limits, converge_tol=1e-2)
        ang = type(rb.plant).ANGLE_STATES[0]
        detail = (f"{nl.status}; final {rb.model.state_names[ang]} = {nl.x[-1, ang] - rb.x_eq[ang]:.3g}"
                  + (f", cost {nl.cost:.6g}" if W is not None else "")
                  + (f", {nl.switches} switches" if rb.controller.n_modes > 1 else ""))
        rows.append(Check(f"nonlinear {art['plant']['model']}: comes to rest upright", nl.final_deviation,
                          "converged or settled", nl.status in (CONVERGED, SETTLED), detail))
    return rows


def _continuous_costs(rb: Rebuilt) -> list[QuadraticCost]:
    d = rb.art.get("design") or {}
    n, m = rb.model.n, rb.model.m
    if d.get("method") == "lqr":
        return [QuadraticCost.from_weights(d["Q"], d["R"], d["N"], n=n, m=m, check=False)]
    if d.get("method") == "lm-h2":
        return [QuadraticCost.from_output(o["E"], o["F"]) for o in d["outputs"]]
    return []
