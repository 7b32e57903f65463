"""Verification rows every method shares: the stored discretization against a fresh one, the
stability of a single-gain loop, and the closed loop re-simulated from ``x0`` on the linear
model and, for built-in plants, on the nonlinear one."""

from __future__ import annotations

import numpy as np

from synth import tolerances
from synth.certificates.riccati import stability_row
from synth.checks.rebuild import Rebuilt
from synth.checks.rows import Check
from synth.linear import SwitchedModel, as_matrix
from synth.sampling import QuadraticCost, discretize_cost
from synth.simulate import (
    CONVERGED,
    DIVERGED,
    FELL,
    SETTLED,
    default_horizon,
    simulate,
    simulate_discrete,
)

#: Seconds of computation a verification simulation may take before it stops as "timeout".
SIMULATION_BUDGET = 60.0
#: A sampled loop with more samples than this over the horizon is not simulated (the
#: certificates stand; the row says so).
MAX_SIMULATED_SAMPLES = 200_000
#: A continuous closed loop whose fastest mode times the horizon exceeds this is not simulated:
#: an explicit integrator would need about that many steps.
STIFFNESS_LIMIT = 1e8


def stiffness_check(rb: Rebuilt, t_final: float) -> Check | None:
    """A failing row when the continuous closed loop is too stiff to simulate over ``t_final``
    (absurd gains), ``None`` otherwise; sampled loops are stepped exactly and never stiff."""
    if rb.time.discrete or rb.controller is None:
        return None
    with np.errstate(all="ignore"):
        fastest = max(float(np.max(np.abs(np.linalg.eigvals(rb.design_model.A - rb.design_model.B @ K))))
                      if np.all(np.isfinite(K)) else np.inf for K in rb.controller.gains)
    if fastest * t_final <= STIFFNESS_LIMIT:
        return None
    return Check("closed loop can be simulated", fastest, f"|lambda| t_final <= {STIFFNESS_LIMIT:g}", False,
                 f"the fastest closed-loop mode ({fastest:.3g} 1/s) would take about {fastest * t_final:.2g} "
                 f"integration steps over {t_final:g} s: the gains are absurd for this plant")


def _fmt(v: float) -> str:
    return f"{v:.3g}"


def discretization_checks(rb: Rebuilt, continuous_costs: list[QuadraticCost] | None) -> list[Check]:
    """The stored ``Ad, Bd`` and sampled costs equal a fresh exact discretization."""
    art = rb.art
    if not rb.time.discrete:
        return []
    if rb.time.is_given:
        # nothing was sampled: the stored outputs must be the given discrete-time costs
        rows = []
        for i, (c, s) in enumerate(zip(continuous_costs or [], rb.sampled_costs)):
            rel = np.linalg.norm(s.W - c.W) / max(np.linalg.norm(c.W), 1e-300)
            rows.append(Check(f"cost factor reproduces the given cost, output {i + 1}", rel, "<= 1e-09", rel <= 1e-9,
                              "plant given in discrete time: nothing sampled"))
        return rows
    disc = art["discretization"]
    n, m = rb.model.n, rb.model.m
    switched = isinstance(rb.model, SwitchedModel)
    if switched:
        # mode 1 in Ad, Bd, every mode in modes: each against its own fresh discretization
        stored = [(disc["Ad"], disc["Bd"], "discretization")]
        stored += [(md["Ad"], md["Bd"], f"discretization.modes[{i}]") for i, md in enumerate(disc.get("modes") or [])]
        fresh = [(rb.design_model.A[0], rb.design_model.B[0])] + list(zip(rb.design_model.A, rb.design_model.B))
        if len(stored) != rb.model.modes + 1:
            return [Check("sampled model is the exact discretization [seed 002 eq. (59)]", "missing modes",
                          f"{rb.model.modes} modes", False,
                          f"discretization.modes holds {len(stored) - 1} modes, the plant {rb.model.modes}")]
    else:
        stored = [(disc["Ad"], disc["Bd"], "discretization")]
        fresh = [(rb.design_model.A, rb.design_model.B)]
    err = 0.0
    for (Ad, Bd, key), (Af, Bf) in zip(stored, fresh):
        Ad = as_matrix(Ad, f"{key}.Ad", shape=(n, n))
        Bd = as_matrix(Bd, f"{key}.Bd", shape=(n, m))
        err = max(err, np.abs(Ad - Af).max(), np.abs(Bd - Bf).max() if Bd.size else 0.0)
    scale = max(1.0, max(np.abs(Af).max() for Af, _ in fresh))
    what = f"each of the {rb.model.modes} modes" if switched else "model.A, model.B"
    rows = [Check("sampled model is the exact discretization [seed 002 eq. (59)]", err, f"<= {_fmt(1e-10 * scale)}",
                  err <= 1e-10 * scale, f"T = {rb.time.period:g} s, re-discretized from {what}")]
    if continuous_costs:
        for i, (c, s) in enumerate(zip(continuous_costs, rb.sampled_costs)):
            Wd = discretize_cost(rb.model, c, rb.time.period, mode=i if switched else None).W
            rel = np.linalg.norm(s.W - Wd) / max(np.linalg.norm(Wd), 1e-300)
            rows.append(Check("sampled cost factor reproduces the exact sampled cost, "
                              f"output {i + 1} [seed 002 eq. (62)]", rel, "<= 1e-09", rel <= 1e-9,
                              "Van Loan integral recomputed"))
    return rows


def stability_check(rb: Rebuilt) -> Check:
    """Every closed-loop eigenvalue of a single-gain design is inside the stability region
    (:func:`synth.certificates.riccati.stability_row` on the design model)."""
    return stability_row(rb.design_model, rb.controller.K)


def response_rows(rb: Rebuilt, input_units: tuple[str, ...] = ()) -> list[Check]:
    """Step-response figures of merit of a single-gain loop from the artifact's ``x0`` (rows that
    report, one per displaced state): :func:`synth.analysis.response.initial_response_info` on the
    design model (at the samples of a sampled design), ``control.step_info`` on ``1 - x_i / x_i(0)``."""
    from synth.analysis.response import SETTLING_THRESHOLD, initial_response_info

    if rb.art.get("x0") is None or rb.x0 is None or rb.controller is None or getattr(rb.controller, "n_modes", 1) != 1:
        return []
    dm = rb.design_model
    dt = rb.time.step
    with np.errstate(all="ignore"):
        if not (np.all(np.isfinite(dm.A)) and np.all(np.isfinite(rb.controller.K))):
            return []
        try:
            infos = initial_response_info(dm.A, dm.B, rb.controller.K, rb.x0 - rb.x_eq, dt=dt)
        except (np.linalg.LinAlgError, ValueError):
            return []
    names = rb.model.state_names
    unit = f" {input_units[0]}" if input_units and input_units[0] else ""
    where = "linear model, at the samples" if dt else "linear model"
    # a plant given in discrete time has no period: its time is counted in steps
    tag = rb.time.unit
    tu = f" {tag}"
    rows = []
    for r in infos:
        name = names[r.state] if r.state < len(names) else f"x{r.state + 1}"
        detail = (f"from {name}(0) = {r.x0:.4g}: settling {r.settling_time:.3g}{tu} "
                  f"({100 * SETTLING_THRESHOLD:g} % band), "
                  f"rise {r.rise_time:.3g}{tu}, overshoot past 0 {r.overshoot:.3g} % of x0, peak |u| {r.peak_input:.4g}"
                  f"{unit} at {r.peak_input_time:.3g}{tu} ({where}; control.step_info of 1 - x/x(0) over "
                  f"{r.t_final:.3g}{tu})")
        rows.append(Check(f"step-response figures from x0: {name} settling time [{tag}]", r.settling_time, "reported",
                          True, detail, {"state": name, "x0": r.x0, "settling_time": r.settling_time,
                                   "rise_time": r.rise_time, "overshoot_percent": r.overshoot,
                                   "peak_input": r.peak_input, "peak_input_time": r.peak_input_time,
                                   "t_final": r.t_final}))
    return rows


def horizon(rb: Rebuilt) -> float:
    """Simulation horizon: the spec's ``t_final`` or one from the slowest closed-loop mode."""
    sim = rb.art.get("simulation") or {}
    if sim.get("t_final"):
        return float(sim["t_final"])
    ev = []
    dm = rb.design_model
    gains = rb.controller.gains
    # a switched plant: each gain on its own mode's plant
    pairs = zip(dm.A, dm.B) if isinstance(dm, SwitchedModel) else [(dm.A, dm.B)] * len(gains)
    with np.errstate(all="ignore"):
        for (A, B), K in zip(pairs, gains):
            M = A - B @ K
            ev.extend(np.linalg.eigvals(M) if np.all(np.isfinite(M)) else [np.inf])
    ev = np.array(ev)
    if rb.controller.n_modes > 1:
        stable = [e for e in ev if (abs(e) < 1 if rb.time.discrete else e.real < 0)]
        ev = np.array(stable) if stable else ev
    return default_horizon(ev, rb.time.step)


def simulation_checks(rb: Rebuilt, *, guaranteed: float | None, cost: QuadraticCost | None = None,
                      sampled_cost: QuadraticCost | None = None, exact_cost: bool = True) -> list[Check]:
    """Simulate from ``x0`` on the linear model and, for built-in plants, the nonlinear one.

    Parameters
    ----------
    guaranteed : float or None
        The cost the design promises from the simulation's ``x0`` (compared with the
        simulated cost when ``cost`` is given).
    cost, sampled_cost : QuadraticCost, optional
        The continuous running cost integrated along the run, and its exact sampled
        counterpart summed over the samples (Theorem 2).
    exact_cost : bool
        The simulated cost must equal ``guaranteed`` (an unsaturated, noiseless LQR loop)
        rather than stay below it.
    """
    art = rb.art
    sim = art.get("simulation") or {}
    sat = sim.get("saturation")
    noise = sim.get("noise_std")
    seed = int(sim.get("seed") or 0)
    t_final = horizon(rb)
    W, Wd = cost, sampled_cost
    stiff = stiffness_check(rb, t_final)
    if stiff is not None:
        return [stiff]
    step = rb.time.step
    if step is not None and t_final / step > MAX_SIMULATED_SAMPLES:
        return [Check("closed loop simulated", "skipped", f"<= {MAX_SIMULATED_SAMPLES} samples", True,
                      f"{t_final / step:.3g} samples of {step:g} s over {t_final:g} s are too many to "
                      "simulate; the certificates above stand on their own")]
    rows: list[Check] = []
    x0 = rb.x0
    if rb.time.is_given:
        # the plant is the discrete model: step it (its cost is the given discrete one)
        W = W if W is not None else Wd
        Wd = None

    def linear(noise_std):
        if rb.time.is_given:
            return simulate_discrete(rb.model, rb.controller, x0, steps=rb.time.steps(t_final), cost=W,
                                     saturation=sat, noise_std=noise_std, seed=seed, time_budget=SIMULATION_BUDGET)
        return simulate(rb.model, rb.controller, x0, t_final=t_final, period=rb.time.period, cost=W, sampled_cost=Wd,
                        saturation=sat, noise_std=noise_std, seed=seed, time_budget=SIMULATION_BUDGET)

    # The certificates speak of the noise-free loop: it is simulated first, and the noisy one (the
    # spec's noise_std) is reported next to it, judged only on staying bounded.
    lin = linear(None)
    span = rb.time.span(t_final)
    where = f"x0 = {np.array2string(x0, precision=4, separator=', ')}, {span}"
    rows.append(Check("linear plant: state converges", lin.final_deviation, "<= 1e-3 peak",
                      lin.status == CONVERGED, f"{lin.status}; {where}"))
    if W is not None and guaranteed is not None:
        if exact_cost and not lin.saturated:
            rel = abs(lin.cost - guaranteed) / max(abs(guaranteed), 1e-300)
            rows.append(Check("linear plant: simulated cost = x0'Px0", rel, f"<= {_fmt(tolerances.SIMULATED_COST)}",
                              rel <= tolerances.SIMULATED_COST,
                              f"simulated {lin.cost:.6g}, guaranteed {guaranteed:.6g}"))
        else:
            ok = lin.cost <= guaranteed * (1 + tolerances.COST_BOUND)
            rows.append(Check("linear plant: simulated cost <= guarantee", lin.cost, f"<= {guaranteed:.6g}", ok))
    if Wd is not None and lin.sampled_cost is not None and lin.status != "diverged":
        rel = abs(lin.cost - lin.sampled_cost) / max(abs(lin.sampled_cost), 1e-300)
        rows.append(Check("integral of z'z equals the discrete sum [seed 002 Theorem 2]", rel,
                          f"<= {_fmt(tolerances.SAMPLED_COST)}", rel <= tolerances.SAMPLED_COST,
                          f"integral {lin.cost:.8g}, sum {lin.sampled_cost:.8g}"))
    if noise is not None:
        ln = linear(noise)
        cost = f"; cost {ln.cost:.6g} (the guarantee {guaranteed:.6g} is the noise-free loop's)" if (
            W is not None and guaranteed is not None) else ""
        rows.append(Check(f"linear plant with noise (std {noise}, seed {seed}): stays bounded", ln.final_deviation,
                          "not diverged", ln.status not in (DIVERGED, FELL),
                          f"{ln.status}; final |x| / peak {ln.final_deviation:.3g}{cost}"))
    if rb.plant is not None and sim.get("nonlinear", True):
        limits = {i: np.pi / 2 for i in type(rb.plant).ANGLE_STATES[:1]}
        nl = simulate(rb.plant.dynamics, rb.controller, rb.x_eq + (x0 - rb.x_eq), t_final=t_final,
                      period=rb.time.period, x_eq=rb.x_eq, u_eq=rb.u_eq, cost=W, saturation=sat,
                      noise_std=noise, seed=seed, angle_limits=limits, converge_tol=1e-2,
                      time_budget=SIMULATION_BUDGET)
        ang = type(rb.plant).ANGLE_STATES[0]
        detail = (f"{nl.status}; final {rb.model.state_names[ang]} = {nl.x[-1, ang] - rb.x_eq[ang]:.3g}"
                  + (f", cost {nl.cost:.6g}" if W is not None else "")
                  + (f", {nl.switches} switches" if rb.controller.n_modes > 1 else ""))
        if noise is None:
            rows.append(Check(f"nonlinear {art['plant']['model']}: comes to rest upright", nl.final_deviation,
                              "converged or settled", nl.status in (CONVERGED, SETTLED), detail))
        else:
            rows.append(Check(f"nonlinear {art['plant']['model']} with noise: stays up", nl.final_deviation,
                              "neither fell nor diverged", nl.status not in (DIVERGED, FELL), detail))
    return rows
