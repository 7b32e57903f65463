"""Checks of switched state-feedback artifacts (``lm-h2``): the Lyapunov-Metzler certificate a
posteriori, and simulations showing the switched loop respects its guaranteed cost (seed 002
chapter 3)."""

from __future__ import annotations

import dataclasses

import numpy as np

from synth import tolerances
from synth.certificates.lyapunov_metzler import (
    LyapunovMetzlerCertificate,
    cyclic_metzler,
    design_margin_rate,
    plant_matrices,
)
from synth.certificates.riccati import single_mode_solutions
from synth.checks.rebuild import Rebuilt
from synth.checks.rows import Check
from synth.checks.simulation import MAX_SIMULATED_SAMPLES, discretization_checks
from synth.controllers.state_feedback import BudgetedSwitchedFeedback
from synth.errors import ArgumentError, SolverError
from synth.linear import SwitchedModel, as_matrix, discounted
from synth.problems import coupled_riccati as crmod
from synth.problems import riccati_blocks
from synth.sampling import QuadraticCost
from synth.simulate import (
    CONVERGED,
    DIVERGED,
    FELL,
    SETTLED,
    default_horizon,
    simulate,
    simulate_discrete,
    simulate_fast_hold,
)

#: Continuous-time switching is simulated as a fast sample-and-hold rule with this many
#: samples per time constant of the fastest closed-loop mode; the bound then holds only up
#: to the hold's discretization error.
CONTINUOUS_HOLD_PER_TAU = 50
#: Longest default simulation horizon [s]: long enough for the slowest mode of a plant whose
#: closed loop decays at about 0.02 1/s (12 time constants), e.g. an aircraft pitch model.
HORIZON_CAP = 600.0
#: Grid points / search evaluations re-derived: all up to this many, else a seeded sample of it
#: (plus the best point).
REDERIVE_ALL = 200
REDERIVE_SAMPLE = 64
#: ... and at most this many unknowns of the coupled equations in all (points times N n(n+1)/2):
#: a point of eight carts is 960 unknowns in its eight blocks (6560 unsplit), so big problems re-derive a seeded sample
#: (at least REDERIVE_MIN points and the best) instead of every evaluation.
REDERIVE_WORK = 10_000
REDERIVE_MIN = 4
#: Gains or Lyapunov matrices with entries beyond this are absurd: nothing is simulated.
ABSURD = 1e150
#: A switched plant's default horizon: the loop from x0 settles below this fraction of its peak
#: (ten times tighter than the convergence row asks, for the random initial states).
SETTLE_TOL = 1e-4
def switched_checks(rb: Rebuilt) -> list[Check]:
    """Certificate and simulation checks of a switched H2 design.

    Absurd content (non-finite or huge gains and Lyapunov matrices) gives failing rows, never an
    exception; a figure that is not finite is reported as text (``"-inf"``), as JSON has no
    infinities.
    """
    return [_finite_figure(c) for c in _switched_checks(rb)]


def _finite_figure(c: Check) -> Check:
    v = c.value
    if isinstance(v, (float, np.floating)) and not np.isfinite(v):
        return dataclasses.replace(c, value=str(float(v)))
    return c


def _discount(rb: Rebuilt) -> float:
    """``design.discount`` of the artifact (1 when absent), checked: a number in (0, 1] on a plant
    given in discrete time."""
    beta = (rb.art.get("design") or {}).get("discount", 1.0)
    if isinstance(beta, bool) or not isinstance(beta, (int, float)) or not 0.0 < beta <= 1.0:
        raise ArgumentError(f"expected a discount factor in (0, 1] but found {beta!r}", argument="design.discount")
    if beta != 1.0 and not rb.time.is_given:
        raise ArgumentError("expected a plant given in discrete time for a discount factor", argument="design.discount")
    return float(beta)


def _switched_checks(rb: Rebuilt) -> list[Check]:
    art = rb.art
    n = rb.model.n
    cont = [QuadraticCost.from_output(o["E"], o["F"]) for o in art["design"]["outputs"]]
    beta, own = _discount(rb), rb
    if beta != 1.0:
        # every certificate and the simulated cost are the scaled modes' (sqrt(beta) A_i, sqrt(beta) B_i):
        # their undiscounted cost is the plant's discounted one, under the same rule and gains
        rb = dataclasses.replace(rb, model=discounted(rb.model, beta), design_model=discounted(rb.design_model, beta))
    rows = discretization_checks(rb, cont)
    ctrl = rb.controller
    if rb.time.discrete:
        factors = [(np.asarray(o["Ed"], float), np.asarray(o["Fd"], float))
                   for o in art["discretization"]["outputs"]]
    else:
        factors = [(np.asarray(o["E"], float), np.asarray(o["F"], float)) for o in art["design"]["outputs"]]
    discrete = rb.time.discrete
    design_costs = list(rb.sampled_costs) if discrete else cont
    singles = single_mode_solutions(rb.design_model, design_costs)
    margin = _margin(rb.design_model, singles)
    # the certificate re-checks itself: its inequalities on the (scaled) design model, its loops on the own
    rows += certificate_of(own).recheck(rb.design_model, factors, margin=margin, loop_model=own.design_model)

    x0 = rb.x0 - rb.x_eq
    with np.errstate(all="ignore"):
        guaranteed = float(np.min(ctrl.values(x0)))
    stored = (art.get("costs") or {}).get("guaranteed")
    per_mode = (art.get("costs") or {}).get("per_mode") or []
    design_x0 = None if art.get("x0") is None else np.asarray(art["x0"], float) - rb.x_eq
    if stored is not None and art.get("x0") is not None and np.allclose(art["x0"], rb.x0):
        rel = abs(stored - guaranteed) / max(abs(guaranteed), 1e-300) if np.isfinite(guaranteed) else np.inf
        rows.append(Check("guaranteed cost is min_i x0' P_i x0 at the design's x0", rel, "<= 1e-09", bool(rel <= 1e-9),
                          f"stored {stored:.6g}, recomputed {guaranteed:.6g}"))
    if design_x0 is not None and per_mode:
        rows.append(_per_mode_row(per_mode, singles, design_x0))
    finite = [c for c in per_mode if c is not None]
    given = (art.get("design") or {}).get("metzler")
    if given is not None:
        # a Markov-jump design at the spec's transition matrix: the chosen Pi is that one, and the
        # guarantee need not beat a single mode (Pi is not optimized)
        same = np.shape(given) == np.shape(art["controller"]["metzler"]) and bool(
            np.allclose(given, art["controller"]["metzler"], rtol=0, atol=1e-12))
        rows.append(Check("controller.metzler is the given design.metzler", 0.0 if same else 1.0, "equal", same,
                          "no grid, no search: the coupled-Riccati design at the given Pi"))
    elif finite and stored is not None:
        best = min(finite)
        rows.append(Check("switched guarantee <= best single mode", stored / best,
                          f"<= 1 + {tolerances.SDP_COST:g}",
                          stored <= best * (1 + tolerances.SDP_COST),
                          f"guaranteed {stored:.6g}, single-mode costs "
                          + ", ".join("none" if c is None else f"{c:.6g}" for c in per_mode)
                          + f"; margin {margin:.3g}"))
    if design_x0 is not None:
        rows += evaluation_rows(rb, factors, margin, design_x0)
    # what the rows do not compare is listed once, by synth.verify.not_rechecked

    absurd = _absurd(ctrl)
    if absurd:
        rows.append(Check("closed loop simulated", "not simulated", "finite gains and Lyapunov matrices", False,
                          absurd))
        return rows

    sim = art.get("simulation") or {}
    sat, noise, seed = sim.get("saturation"), sim.get("noise_std"), int(sim.get("seed") or 0)
    period, slack = _hold(rb)
    k = int(sim.get("random_initial_states", 20) or 0)
    xs = _random_states(k, n, x0, seed)
    t_final = _horizon(rb, xs)
    T = rb.time.period
    if rb.time.is_sampled and t_final / T > MAX_SIMULATED_SAMPLES:
        # as for one plant: a period far below the loop's time scale would take minutes of stepping
        rows.append(Check("closed loop simulated", "skipped", f"<= {MAX_SIMULATED_SAMPLES} samples", True,
                          f"{t_final / T:.3g} samples of {T:g} s over {t_final:g} s are too many "
                          "to simulate; the certificates above stand on their own"))
        return rows
    # a plant given in discrete time is stepped; its costs are the given per-step ones
    sampled = list(rb.sampled_costs) if rb.time.is_sampled else None
    steps = rb.time.steps(t_final) if rb.time.is_given else 0

    def linear(x_init, with_sampled=False, noisy=False, law=None):
        # the certificates speak of the noise-free loop; the spec's noise is a row of its own below
        law = ctrl if law is None else law
        if rb.time.is_given:
            return simulate_discrete(rb.model, law, x_init, steps=steps, cost=cont, saturation=sat,
                                     noise_std=noise if noisy else None, seed=seed)
        if not rb.time.discrete and sat is None and not noisy:
            return simulate_fast_hold(rb.model, law, x_init, t_final=t_final, hold=period, cost=cont)
        return simulate(rb.model, law, x_init, t_final=t_final, period=period, cost=cont,
                        sampled_cost=sampled if with_sampled else None, saturation=sat,
                        noise_std=noise if noisy else None, seed=seed)

    batched = None
    if not rb.time.discrete and sat is None and k:
        # x0 and the random starts through one fast-hold run (each step is a Python loop over the batch)
        runs = simulate_fast_hold(rb.model, ctrl, np.vstack([x0, xs]), t_final=t_final, hold=period, cost=cont)
        lin, batched = runs[0], runs[1:]
    else:
        lin = linear(x0, with_sampled=True)
    hold = "" if rb.time.discrete else f"; continuous rule as a {period:.3g} s hold"
    span = rb.time.span(t_final)
    above = lin.switches_above()
    rows.append(Check("linear plant: state converges", lin.final_deviation, "<= 1e-3 peak",
                      lin.status == CONVERGED,
                      f"{lin.status}; {lin.switches} switches in {span}{hold}, {above} of them while "
                      f"|x - x_eq| > {tolerances.MODE_FLOOR:g} |x0 - x_eq| (the others are rounding)",
                      {"status": lin.status, "switches": int(lin.switches), "switches_above_floor": above,
                       "t_final": float(t_final)}))
    rows.append(Check("linear plant: simulated cost <= guarantee", lin.cost / guaranteed, "<= 1",
                      lin.cost <= guaranteed * (1 + slack),
                      f"simulated {lin.cost:.6g}, guaranteed {guaranteed:.6g}"
                      + (f" (sum_k beta^k |z_k|^2, beta = {beta:g}: the run of sqrt(beta) A_i, sqrt(beta) B_i)"
                         if beta != 1.0 else ""),
                      {"simulated_cost": float(lin.cost), "guaranteed": float(guaranteed)}))
    if beta != 1.0:
        mine = simulate_discrete(own.model, ctrl, x0, steps=steps, cost=cont, saturation=sat, seed=seed)
        rows.append(Check("plant's own loop (undiscounted), reported", mine.final_deviation, "reported", True,
                          f"{mine.status}; {mine.switches} switches in {steps} steps; the guarantee bounds the "
                          f"discounted cost only, so the loop need not converge (a constant state stays)"))
    if isinstance(ctrl, BudgetedSwitchedFeedback):
        ref = linear(x0, law=ctrl.law)
        rows.append(Check(f"switching rule with memory (hysteresis {ctrl.hysteresis:g}) against the argmin rule",
                          lin.switches_above(), "reported", True,
                          f"{lin.switches_above()} switches above the floor ({lin.switches} in all), cost "
                          f"{lin.cost:.6g}; argmin rule: {ref.switches_above()} ({ref.switches}), cost {ref.cost:.6g}; "
                          f"both under the guarantee {guaranteed:.6g}",
                          {"switches_above_floor": lin.switches_above(), "argmin_switches_above_floor":
                           ref.switches_above(), "argmin_cost": float(ref.cost)}))
    if noise is not None:
        ln = linear(x0, noisy=True)
        rows.append(Check(f"linear plant with noise (std {noise}, seed {seed}): stays bounded", ln.final_deviation,
                          "not diverged", ln.status not in (DIVERGED, FELL),
                          f"{ln.status}; final |x| / peak {ln.final_deviation:.3g}; cost {ln.cost:.6g} (the "
                          f"guarantee {guaranteed:.6g} is the noise-free loop's)"))
    if sampled is not None:
        rel = abs(lin.cost - lin.sampled_cost) / max(lin.sampled_cost, 1e-300)
        rows.append(Check("integral of z'z equals the discrete sum [seed 002 Theorem 2]", rel,
                          f"<= {tolerances.SAMPLED_COST:.3g}", rel <= tolerances.SAMPLED_COST,
                          f"integral {lin.cost:.8g}, sum {lin.sampled_cost:.8g}"))

    if k:
        if batched is not None:
            trs = batched
        elif sat is None and not rb.time.is_given:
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
        nl = simulate(rb.plant.dynamics, ctrl, rb.x0, t_final=t_final, period=rb.time.step, x_eq=rb.x_eq,
                      u_eq=rb.u_eq, cost=cont, saturation=sat, seed=seed, angle_limits=limits,
                      converge_tol=1e-2)  # noise-free: compared with the guarantee, as the linear run
        rows.append(Check(f"nonlinear {art['plant']['model']}: comes to rest upright", nl.final_deviation,
                          "converged or settled", nl.status in (CONVERGED, SETTLED),
                          f"{nl.status}; {nl.switches} switches",
                          {"status": nl.status, "switches": int(nl.switches), "t_final": float(t_final)}))
        rows.append(Check(f"nonlinear {art['plant']['model']}: cost <= guarantee", nl.cost / guaranteed, "<= 1",
                          nl.cost <= guaranteed * (1 + slack),
                          f"simulated {nl.cost:.6g} (linear {lin.cost:.6g}), guaranteed {guaranteed:.6g}",
                          {"simulated_cost": float(nl.cost), "guaranteed": float(guaranteed)}))
    return rows


def _margin(model, singles) -> float:
    """The design's margin ``delta``, from the single-mode designs of the artifact's own model and costs
    (:func:`synth.certificates.lyapunov_metzler.design_margin_rate`)."""
    return tolerances.LM_MARGIN * design_margin_rate(model, singles)


def certificate_of(rb: Rebuilt) -> LyapunovMetzlerCertificate:
    """The artifact's Lyapunov-Metzler certificate: its ``certificates`` entry read back with the
    controller's gains, Lyapunov matrices and ``controller.metzler``.

    Raises
    ------
    ArgumentError
        Naming the artifact's key (``controller.metzler``, ``certificates.stable_alone``) on bad content
        (``synth verify`` reports it as a failing row).
    """
    ctrl = rb.controller
    Pi = as_matrix(rb.art["controller"]["metzler"], "controller.metzler", shape=(ctrl.n_modes, ctrl.n_modes))
    try:
        return LyapunovMetzlerCertificate.from_json(rb.art.get("certificates") or {}, gains=ctrl.gains,
                                                    lyapunov=ctrl.lyapunov, metzler=Pi,
                                                    discrete=rb.time.discrete)
    except ArgumentError as exc:
        raise ArgumentError(exc.detail, argument=f"certificates.{exc.argument}") from None


def closed_loop_rows(rb: Rebuilt) -> list[Check]:
    """Each mode's gain alone on its own plant: the stored spectral radius (discrete) or abscissa
    (continuous) and ``stable_alone`` against the eigenvalues of ``A_i - B_i K_i`` again
    (:meth:`~synth.certificates.lyapunov_metzler.LyapunovMetzlerCertificate.closed_loop_rows`).
    Artifacts written before these certificates have no row."""
    return certificate_of(rb).closed_loop_rows(rb.design_model)


def _per_mode_row(per_mode: list, singles: list, x0: np.ndarray) -> Check:
    """``costs.per_mode`` against the single-mode Riccati equations solved again."""
    worst = 0.0
    parts = []
    ok = len(per_mode) == len(singles)
    for i, (c, s) in enumerate(zip(per_mode, singles)):
        again = None if s is None else float(x0 @ s[0] @ x0)
        parts.append(f"mode {i + 1}: stored {'none' if c is None else f'{c:.8g}'}, "
                     f"recomputed {'none' if again is None else f'{again:.8g}'}")
        if (c is None) != (again is None):
            ok = False
            worst = np.inf
            continue
        if c is not None:
            rel = abs(c - again) / max(abs(again), 1e-300)
            worst = max(worst, rel)
    ok = ok and worst <= tolerances.REDERIVED_COST
    return Check("single-mode costs are the Riccati optima [seed 002 eqs. (78)-(79)]", worst,
                 f"<= {tolerances.REDERIVED_COST:g}", bool(ok), "; ".join(parts))


def _stored_points(art: dict) -> tuple[str, list[tuple[np.ndarray, float | None, str | None, str | None]]] | None:
    """``(what, [(Pi, cost, status, evaluator), ...])`` of the grid or the search, or ``None``."""
    grid = art.get("grid")
    search = art.get("search")
    # sampled, or a plant given in discrete time: the discrete class M_d
    discrete = art.get("sampling_period") is not None or (art.get("model") or {}).get("discrete") is True
    out = []
    if isinstance(search, dict) and isinstance(search.get("evaluations"), list):
        for e in search["evaluations"]:
            out.append((np.asarray(e["metzler"], float), e.get("cost"), e.get("status"), e.get("evaluator", "sdp")))
        return "search evaluations", out
    if isinstance(grid, dict) and "cost" in grid:
        status, by = grid.get("status"), grid.get("evaluator")
        if "points" in grid:
            for k, (Pi, c) in enumerate(zip(grid["points"], grid["cost"])):
                out.append((np.asarray(Pi, float), c, status[k] if status else None, by[k] if by else "sdp"))
        else:
            for a, p in enumerate(grid["p"]):
                for b, q in enumerate(grid["q"]):
                    Pi = (np.array([[p, 1.0 - q], [1.0 - p, q]]) if discrete else np.array([[-p, q], [p, -q]]))
                    out.append((Pi + 0.0, grid["cost"][a][b], status[a][b] if status else None,
                                by[a][b] if by else "sdp"))  # artifacts before the Riccati route: SDP
        return "grid points", out
    return None


def evaluation_rows(rb: Rebuilt, factors, margin: float, x0: np.ndarray) -> list[Check]:
    """The stored costs of the grid points / search evaluations against the coupled Riccati equations.

    All points up to :data:`REDERIVE_ALL`, else a seeded sample of :data:`REDERIVE_SAMPLE` and
    the stored best.  A point evaluated by the Riccati equations must agree to
    :data:`synth.tolerances.REDERIVED_COST`; one evaluated by the SDPs (or stored without saying, as before the
    Riccati route) is a certified upper bound: it may not lie below the infimum of the
    inequalities with the check's margin (``delta / 10``: an SDP solution passes the check with
    that margin, not necessarily with ``delta``); a point stored as certified infeasible may not
    be feasible.  Also: ``controller.metzler`` is the stored best point and ``costs.guaranteed``
    its cost.
    """
    art = rb.art
    found = _stored_points(art)
    if found is None:
        return []
    what, pts = found
    rows: list[Check] = []
    discrete = rb.time.discrete
    A, B = plant_matrices(rb.design_model)
    try:
        prob = riccati_blocks.riccati_problem(A, B, [f[0] for f in factors],
                                             [f[1] for f in factors], modes=len(factors), discrete=discrete,
                                             margin=margin)
    except ArgumentError as exc:
        return [Check(f"{what} re-derived by coupled Riccati", "not re-derived", "a valid problem", False,
                      str(exc))]
    low = None
    if any(by == "sdp" for _, _, _, by in pts):
        low = riccati_blocks.riccati_problem(A, B, [f[0] for f in factors],
                                            [f[1] for f in factors], modes=len(factors), discrete=discrete,
                                            margin=margin * tolerances.LMI_CHECK / tolerances.LM_MARGIN)
    costs = np.array([np.nan if c is None else float(c) for _, c, _, _ in pts])
    best = int(np.nanargmin(costs)) if np.isfinite(costs).any() else None
    unknowns = prob.unknowns
    cap = max(REDERIVE_MIN, min(REDERIVE_ALL, REDERIVE_WORK // max(unknowns, 1)))
    if len(pts) <= cap:
        idx = list(range(len(pts)))
    else:
        k = min(REDERIVE_SAMPLE, cap)
        idx = sorted(set(np.random.default_rng(0).choice(len(pts), k, replace=False).tolist())
                     | ({best} if best is not None else set()))
    worst_match = worst_below = 0.0
    bad: list[str] = []
    unresolved = 0
    gains = None
    for k in idx:
        Pi, c, status, by = pts[k]
        try:
            with np.errstate(all="ignore"):
                r = prob.solve(Pi, x0=x0, start=gains)
        except (ArgumentError, SolverError) as exc:
            bad.append(f"point {k + 1}: {exc}")
            continue
        if r.feasible:
            gains = r.K
        if c is None:
            if status == "infeasible" and r.feasible:
                bad.append(f"point {k + 1} stored infeasible, Riccati feasible (cost {r.guaranteed:.6g})")
            continue
        if not r.feasible:
            if r.status == crmod.INFEASIBLE:
                bad.append(f"point {k + 1} stored cost {c:.6g}, Riccati certifies it infeasible")
            else:
                unresolved += 1
            continue
        rel = c / r.guaranteed - 1.0
        if by == "sdp":
            with np.errstate(all="ignore"):
                r_low = low.solve(Pi, x0=x0, start=r.K)
            floor = r_low.guaranteed if r_low.feasible else r.guaranteed
            below = c / floor - 1.0
            worst_below = min(worst_below, below)
            if below < -tolerances.REDERIVED_COST:
                bad.append(f"point {k + 1}: SDP cost {c:.8g} below the Riccati infimum {floor:.8g} (margin / 10)")
        else:
            worst_match = max(worst_match, abs(rel))
            if abs(rel) > tolerances.REDERIVED_COST:
                bad.append(f"point {k + 1}: stored {c:.8g}, Riccati {r.guaranteed:.8g}")
    value = max(worst_match, -worst_below)
    stored_unresolved = sum(status == "unresolved" for _, _, status, _ in pts)
    detail = (f"{len(idx)} of {len(pts)} re-derived ({'all' if len(idx) == len(pts) else 'seeded sample and the best'})"
              f"; {stored_unresolved} stored as unresolved by the design (neither certified nor refuted; "
              f"the guarantee does not rest on them); {unresolved} left unresolved by this re-derivation")
    if bad:
        detail += "; " + "; ".join(bad[:3]) + (f"; and {len(bad) - 3} more" if len(bad) > 3 else "")
    rows.append(Check(f"{what} re-derived by coupled Riccati", value, f"<= {tolerances.REDERIVED_COST:g}", not bad,
                      detail))
    if best is not None:
        chosen = np.asarray(art["controller"]["metzler"], float)
        Pi_best, c_best = pts[best][0], costs[best]
        stored = (art.get("costs") or {}).get("guaranteed")
        order = _round_robin_order(art)
        if order is not None:
            # A network design keeps the best cyclic order's point when it beats the evaluations
            # (extra.chosen): controller.metzler is that order's cyclic permutation, and the guarantee
            # is at most the best evaluation's cost (up to the margin's share).
            same = chosen.shape == order.shape and bool(np.array_equal(chosen, order))
            rel = np.inf if stored is None else stored / c_best - 1.0
            ok = same and rel <= tolerances.SDP_COST
            rows.append(Check(f"controller.metzler: the best round robin's order, below the best of the {what}",
                              rel, f"<= {tolerances.SDP_COST:g}", ok,
                              f"guaranteed {stored:.8g} at the cyclic permutation of the round robin's order; best "
                              f"of the {what} {c_best:.8g} (evaluation {best + 1} of {len(pts)})"
                              + ("" if same else "; controller.metzler is not that permutation")))
            return rows
        same = chosen.shape == Pi_best.shape and bool(np.allclose(chosen, Pi_best, atol=1e-12))
        rel = np.inf if stored is None else abs(stored / c_best - 1.0)
        ok = same and rel <= tolerances.SDP_COST
        rows.append(Check(f"controller.metzler is the best of the {what}", rel, f"<= {tolerances.SDP_COST:g}", ok,
                          f"best stored cost {c_best:.6g} at evaluation {best + 1} of {len(pts)}; guaranteed {stored}"
                          + ("" if same else "; controller.metzler differs from that point")))
    return rows


def _round_robin_order(art: dict) -> np.ndarray | None:
    """The cyclic permutation of a network artifact's round robin order when the design chose it
    (``extra.chosen``), else ``None``."""
    if (art.get("extra") or {}).get("chosen") != "round robin order":
        return None
    sched = ((art.get("network") or {}).get("round_robin") or {}).get("schedule")
    N = len(np.asarray(art["controller"]["metzler"]))
    if not sched or sorted(sched) != list(range(N)):  # 0-based member indices, one slot each
        return None
    return cyclic_metzler(sched, N)


def _absurd(ctrl) -> str:
    """Why the controller's matrices are too absurd to simulate, or ``""``."""
    for name, mats in (("gain", ctrl.gains), ("Lyapunov matrix", ctrl.lyapunov)):
        for i, M in enumerate(mats):
            M = np.asarray(M, float)
            if not np.all(np.isfinite(M)):
                return f"{name} {i + 1} has non-finite entries"
            if M.size and np.abs(M).max() > ABSURD:
                return f"{name} {i + 1} has entries of magnitude {np.abs(M).max():.3g} (> {ABSURD:g})"
    return ""


def _closed_loop_eigs(rb: Rebuilt) -> np.ndarray:
    """Eigenvalues of every mode's closed loop ``A_i - B_i K_i`` (each on its own plant when switched)."""
    A, B = plant_matrices(rb.design_model)
    N = len(rb.controller.gains)
    As = A if isinstance(A, list) else [A] * N
    Bs = B if isinstance(B, list) else [B] * N
    ev = []
    for Ai, Bi, K in zip(As, Bs, rb.controller.gains):
        ev.extend(np.linalg.eigvals(Ai - Bi @ K))
    return np.array(ev)


def _hold(rb: Rebuilt) -> tuple[float, float]:
    """The simulation's hold period and the cost-bound slack it warrants."""
    if rb.time.discrete:
        return rb.time.step, tolerances.COST_BOUND
    fastest = max(np.abs(_closed_loop_eigs(rb)).max(), 1e-3)
    return 1.0 / (CONTINUOUS_HOLD_PER_TAU * fastest), tolerances.CONTINUOUS_BOUND


def _random_states(k: int, n: int, x0: np.ndarray, seed: int) -> np.ndarray:
    """``k`` seeded random initial states of the norm of ``x0`` (the simulations' and the horizon's)."""
    rng = np.random.default_rng(seed)
    scale = np.linalg.norm(x0) if np.linalg.norm(x0) > 0 else 1.0
    xs = rng.standard_normal((k, n))
    if k:
        xs *= scale / np.linalg.norm(xs, axis=1, keepdims=True)
    return xs


def _horizon(rb: Rebuilt, starts: np.ndarray | None = None) -> float:
    sim = rb.art.get("simulation") or {}
    if sim.get("t_final"):
        return float(sim["t_final"])
    if isinstance(rb.model, SwitchedModel):
        return _switched_horizon(rb, starts)
    ev = _closed_loop_eigs(rb)
    stable = [e for e in ev if (abs(e) < 1 if rb.time.discrete else e.real < 0)]
    # a switched loop can be stable with every mode unstable: fall back to a fixed horizon
    if not stable:
        return 30.0
    return default_horizon(np.array(stable), rb.time.step, hi=HORIZON_CAP)


def _switched_horizon(rb: Rebuilt, starts: np.ndarray | None = None) -> float:
    """The default horizon of a switched plant, whose modes may all be unstable alone (so their
    eigenvalues say nothing about how fast the switched loop settles): the loop itself propagated
    exactly from ``x0`` and from ``starts`` (the random initial states; the sampled or discrete loop
    step by step, a continuous rule through its fast hold) over 2, 4, 8, ... seconds (steps), until
    every run is below :data:`SETTLE_TOL` of its peak; :data:`HORIZON_CAP` if one never is (its
    convergence row then fails)."""
    ctrl = rb.controller
    x0 = rb.x0 - rb.x_eq
    X0 = np.vstack([x0[None], np.zeros((0, x0.size)) if starts is None else np.asarray(starts, float)])
    hold = _hold(rb)[0]
    T = 2.0
    while True:
        if rb.time.is_given and isinstance(ctrl, BudgetedSwitchedFeedback):
            # the rule with memory keeps a mode longer than the argmin rule would: its own runs
            runs = [simulate_discrete(rb.model, ctrl, x, steps=rb.time.steps(T)) for x in X0]
            devs = [np.linalg.norm(tr.x, axis=1) for tr in runs]
            diverged = any(tr.status == DIVERGED for tr in runs)
        elif rb.time.is_given:
            devs, diverged = _stepped_norms(rb, X0, rb.time.steps(T))
        else:
            runs = simulate_fast_hold(rb.model, ctrl, X0, t_final=T, hold=hold)
            devs = [np.linalg.norm(tr.x, axis=1) for tr in runs]
            diverged = any(tr.status == "diverged" for tr in runs)
        settled = all(bool(dev.max() == 0 or dev[-1] <= SETTLE_TOL * dev.max()) for dev in devs)
        if diverged:
            return T
        if settled or T >= HORIZON_CAP:
            return T
        T = min(2.0 * T, HORIZON_CAP)


def _stepped_norms(rb: Rebuilt, X0: np.ndarray, steps: int) -> tuple[list[np.ndarray], bool]:
    """``||x[k]||`` of the discrete switched loop ``x[k+1] = (A_s - B_s K_s) x[k]``, ``s = argmin_i
    x[k]'P_i x[k]``, from every row of ``X0`` at once, and whether one left the divergence bound."""
    ctrl = rb.controller
    A, B = plant_matrices(rb.design_model)
    N = ctrl.n_modes
    As = np.stack(A if isinstance(A, list) else [A] * N)
    Bs = np.stack(B if isinstance(B, list) else [B] * N)
    Phi = As - np.einsum("kij,kjl->kil", Bs, np.stack(ctrl.gains))
    Ps = np.stack(ctrl.lyapunov)
    x = np.array(X0, float)
    bound = 1e12 * np.maximum(1.0, np.linalg.norm(x, axis=1))
    norms = [np.linalg.norm(x, axis=1)]
    with np.errstate(all="ignore"):
        for _ in range(steps):
            md = np.argmin(np.einsum("bi,kij,bj->bk", x, Ps, x), axis=1)
            x = np.einsum("bij,bj->bi", Phi[md], x)
            norms.append(np.linalg.norm(x, axis=1))
            if not (np.all(np.isfinite(norms[-1])) and np.all(norms[-1] <= bound)):
                return [np.array(norms).T[j] for j in range(len(x))], True
    return [np.array(norms).T[j] for j in range(len(x))], False


def switched_plant_run(rb: Rebuilt, x0: np.ndarray, *, t_final: float | None = None,
                       saturation: float | None = None):
    """The linear loop of a switched-plant artifact from ``x0`` (deviation), as ``synth verify`` runs
    it: a plant given in discrete time stepped as given, a continuous rule through its fast hold
    (the rule chatters on sliding surfaces, which an adaptive solver resolves only with tiny
    steps; with a saturation, :func:`synth.simulate.simulate` with the switched plant), a sampled
    design sample by sample; ``t_final`` defaults to where the loop from ``x0`` has settled.
    Returns the :class:`~synth.simulate.Trajectory` and the horizon."""
    T = _horizon(rb) if t_final is None else float(t_final)
    if rb.time.is_given:
        return simulate_discrete(rb.model, rb.controller, x0, steps=rb.time.steps(T),
                                 saturation=saturation), T
    if not rb.time.discrete and saturation is None:
        return simulate_fast_hold(rb.model, rb.controller, x0, t_final=T, hold=_hold(rb)[0]), T
    return simulate(rb.model, rb.controller, x0, t_final=T, period=rb.time.step if rb.time.discrete
                    else _hold(rb)[0], saturation=saturation), T


def artifact_costs(rb: Rebuilt) -> tuple[list[QuadraticCost], list[QuadraticCost]]:
    """The continuous-time costs ``z_i'z_i`` of a switched artifact's modes, and the costs on its
    design time base (the stored sampled costs when sampled)."""
    cont = [QuadraticCost.from_output(o["E"], o["F"]) for o in rb.art["design"]["outputs"]]
    return cont, (list(rb.sampled_costs) if rb.time.discrete else cont)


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
    hold = rb.time.step if rb.time.discrete else period
    nl = nonlinear and rb.plant is not None
    return switched_vs_single(rb.model, rb.controller, cont, rb.x0, design_model=rb.design_model,
                              design_costs=design_costs, t_final=t_final, period=hold,
                              dynamics=rb.plant.dynamics if nl else None, x_eq=rb.x_eq, u_eq=rb.u_eq,
                              angle_index=type(rb.plant).ANGLE_STATES[0] if nl else None)
