"""Checks of switched state-feedback artifacts (``lm-h2``): the Lyapunov-Metzler certificate a
posteriori, and simulations showing the switched loop respects its guaranteed cost (seed 002
chapter 3)."""

from __future__ import annotations

import numpy as np

from synth import tolerances
from synth.checks.lmi import lmi_rows
from synth.checks.rebuild import Rebuilt
from synth.checks.rows import Check
from synth.checks.simulation import SAMPLED_COST_MATCH, discretization_checks
from synth.linear import as_matrix
from synth.problems.lmi_check import check_lm_h2_lmi
from synth.sampling import QuadraticCost
from synth.simulate import CONVERGED, SETTLED, default_horizon, simulate, simulate_fast_hold

#: Continuous-time switching is simulated as a fast sample-and-hold rule with this many
#: samples per time constant of the fastest closed-loop mode; the bound then holds only up
#: to the hold's discretization error.
CONTINUOUS_HOLD_PER_TAU = 50
#: Relative slack of the cost bound for a continuous-time rule simulated with a fast hold.
CONTINUOUS_BOUND_SLACK = 2e-2


def switched_checks(rb: Rebuilt) -> list[Check]:
    """Certificate and simulation checks of a switched H2 design."""
    art = rb.art
    n = rb.model.n
    cont = [QuadraticCost.from_output(o["E"], o["F"]) for o in art["design"]["outputs"]]
    rows = discretization_checks(rb, cont)
    ctrl = rb.controller
    Pi = as_matrix(art["controller"]["metzler"], "controller.metzler", shape=(ctrl.n_modes, ctrl.n_modes))
    if rb.period is not None:
        factors = [(np.asarray(o["Ed"], float), np.asarray(o["Fd"], float))
                   for o in art["discretization"]["outputs"]]
    else:
        factors = [(np.asarray(o["E"], float), np.asarray(o["F"], float)) for o in art["design"]["outputs"]]
    lmi = check_lm_h2_lmi(rb.design_model.A, rb.design_model.B, factors, ctrl.gains, ctrl.lyapunov, Pi,
                          discrete=rb.period is not None)
    rows += lmi_rows(lmi)

    x0 = rb.x0 - rb.x_eq
    guaranteed = float(np.min(ctrl.values(x0)))
    stored = (art.get("costs") or {}).get("guaranteed")
    per_mode = (art.get("costs") or {}).get("per_mode") or []
    if stored is not None and art.get("x0") is not None and np.allclose(art["x0"], rb.x0):
        rel = abs(stored - guaranteed) / max(abs(guaranteed), 1e-300)
        rows.append(Check("guaranteed cost = min_i x0'P_i x0", rel, "<= 1e-09", rel <= 1e-9,
                          f"stored {stored:.6g}, recomputed {guaranteed:.6g}"))
    finite = [c for c in per_mode if c is not None]
    if finite and stored is not None:
        best = min(finite)
        rows.append(Check("switched guarantee <= best single mode", stored / best,
                          f"<= 1 + {tolerances.SDP_COST:g}",
                          stored <= best * (1 + tolerances.SDP_COST),
                          f"guaranteed {stored:.6g}, single-mode costs "
                          + ", ".join("none" if c is None else f"{c:.6g}" for c in per_mode)))

    sim = art.get("simulation") or {}
    sat, noise, seed = sim.get("saturation"), sim.get("noise_std"), int(sim.get("seed") or 0)
    period, slack = _hold(rb)
    t_final = _horizon(rb)
    sampled = list(rb.sampled_costs) if rb.period is not None else None
    def linear(x_init, with_sampled=False):
        if rb.period is None and sat is None and noise is None:
            return simulate_fast_hold(rb.model, ctrl, x_init, t_final=t_final, hold=period, cost=cont)
        return simulate(rb.model, ctrl, x_init, t_final=t_final, period=period, cost=cont,
                        sampled_cost=sampled if with_sampled else None, saturation=sat,
                        noise_std=noise if with_sampled else None, seed=seed)

    lin = linear(x0, with_sampled=True)
    hold = "" if rb.period is not None else f"; continuous rule as a {period:.3g} s hold"
    rows.append(Check("linear plant: state converges", lin.final_deviation, "<= 1e-3 peak",
                      lin.status == CONVERGED, f"{lin.status}; {lin.switches} switches in {t_final:g} s{hold}",
                      {"status": lin.status, "switches": int(lin.switches), "t_final": float(t_final)}))
    rows.append(Check("linear plant: simulated cost <= guarantee", lin.cost / guaranteed, "<= 1",
                      lin.cost <= guaranteed * (1 + slack),
                      f"simulated {lin.cost:.6g}, guaranteed {guaranteed:.6g}",
                      {"simulated_cost": float(lin.cost), "guaranteed": float(guaranteed)}))
    if sampled is not None and noise is None:
        rel = abs(lin.cost - lin.sampled_cost) / max(lin.sampled_cost, 1e-300)
        rows.append(Check("integral z'z = discrete sum (Theorem 2)", rel, f"<= {SAMPLED_COST_MATCH:.3g}",
                          rel <= SAMPLED_COST_MATCH,
                          f"integral {lin.cost:.8g}, sum {lin.sampled_cost:.8g}"))

    k = int(sim.get("random_initial_states", 20) or 0)
    if k:
        rng = np.random.default_rng(seed)
        scale = np.linalg.norm(x0) if np.linalg.norm(x0) > 0 else 1.0
        xs = rng.standard_normal((k, n))
        xs *= scale / np.linalg.norm(xs, axis=1, keepdims=True)
        if sat is None:
            # exact propagation over each hold (for a sampled design: the sampled loop itself;
            # the ODE integral was already compared with the exact sum from x0 above)
            trs = simulate_fast_hold(rb.model, ctrl, xs, t_final=t_final, hold=period, cost=cont)
        else:
            trs = [linear(xr) for xr in xs]
        ratios = np.array([tr.cost / float(np.min(ctrl.values(xr))) for tr, xr in zip(trs, xs)])
        diverged = sum(tr.status != CONVERGED for tr in trs)
        j = int(np.argmax(ratios))
        rows.append(Check(f"{k} random x0: max simulated / guaranteed", float(ratios[j]), "<= 1",
                          bool(ratios[j] <= 1 + slack) and diverged == 0,
                          f"{k - diverged}/{k} converged; worst at x0 = "
                          f"{np.array2string(xs[j], precision=3, separator=', ')}"))

    if rb.plant is not None and sim.get("nonlinear", True):
        limits = {i: np.pi / 2 for i in type(rb.plant).ANGLE_STATES[:1]}
        # a continuous rule acts inside the vector field here (the adaptive solver resolves its switches)
        nl = simulate(rb.plant.dynamics, ctrl, rb.x0, t_final=t_final, period=rb.period, x_eq=rb.x_eq,
                      u_eq=rb.u_eq, cost=cont, saturation=sat, noise_std=noise, seed=seed, angle_limits=limits,
                      converge_tol=1e-2)
        rows.append(Check(f"nonlinear {art['plant']['model']}: comes to rest upright", nl.final_deviation,
                          "converged or settled", nl.status in (CONVERGED, SETTLED),
                          f"{nl.status}; {nl.switches} switches",
                          {"status": nl.status, "switches": int(nl.switches), "t_final": float(t_final)}))
        rows.append(Check(f"nonlinear {art['plant']['model']}: cost <= guarantee", nl.cost / guaranteed, "<= 1",
                          nl.cost <= guaranteed * (1 + slack),
                          f"simulated {nl.cost:.6g} (linear {lin.cost:.6g}), guaranteed {guaranteed:.6g}",
                          {"simulated_cost": float(nl.cost), "guaranteed": float(guaranteed)}))
    return rows


def _closed_loop_eigs(rb: Rebuilt) -> np.ndarray:
    ev = []
    for K in rb.controller.gains:
        ev.extend(np.linalg.eigvals(rb.design_model.A - rb.design_model.B @ K))
    return np.array(ev)


def _hold(rb: Rebuilt) -> tuple[float, float]:
    """The simulation's hold period and the cost-bound slack it warrants."""
    if rb.period is not None:
        return rb.period, tolerances.COST_BOUND
    fastest = max(np.abs(_closed_loop_eigs(rb)).max(), 1e-3)
    return 1.0 / (CONTINUOUS_HOLD_PER_TAU * fastest), CONTINUOUS_BOUND_SLACK


def _horizon(rb: Rebuilt) -> float:
    sim = rb.art.get("simulation") or {}
    if sim.get("t_final"):
        return float(sim["t_final"])
    ev = _closed_loop_eigs(rb)
    stable = [e for e in ev if (abs(e) < 1 if rb.period is not None else e.real < 0)]
    # a switched loop can be stable with every mode unstable: fall back to a fixed horizon
    if not stable:
        return 30.0
    return default_horizon(np.array(stable), rb.period, hi=60.0)


def artifact_costs(rb: Rebuilt) -> tuple[list[QuadraticCost], list[QuadraticCost]]:
    """The continuous-time costs ``z_i'z_i`` of a switched artifact's modes, and the costs on its
    design time base (the stored sampled costs when sampled)."""
    cont = [QuadraticCost.from_output(o["E"], o["F"]) for o in rb.art["design"]["outputs"]]
    return cont, (list(rb.sampled_costs) if rb.period is not None else cont)


def single_mode_designs_of(rb: Rebuilt) -> list:
    """The H2-optimal (LQR) design of each mode alone (:func:`synth.analysis.switched.single_mode_designs`)."""
    from synth.analysis.switched import single_mode_designs

    return single_mode_designs(rb.design_model, artifact_costs(rb)[1])


def switched_vs_single_of(rb: Rebuilt, *, t_final: float, nonlinear: bool = False,
                          period: float | None = None) -> dict:
    """:func:`synth.analysis.switched.switched_vs_single` for a switched artifact: its sampling
    period (or ``period``, a fast hold for a continuous rule), the nonlinear plant if asked and
    built in."""
    from synth.analysis.switched import switched_vs_single

    cont, design_costs = artifact_costs(rb)
    hold = rb.period if rb.period is not None else period
    nl = nonlinear and rb.plant is not None
    return switched_vs_single(rb.model, rb.controller, cont, rb.x0, design_model=rb.design_model,
                              design_costs=design_costs, t_final=t_final, period=hold,
                              dynamics=rb.plant.dynamics if nl else None, x_eq=rb.x_eq, u_eq=rb.u_eq,
                              angle_index=type(rb.plant).ANGLE_STATES[0] if nl else None)
