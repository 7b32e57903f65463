"""Tables 7-10 of ``python -m benchmarks --only performance``: the Metzler evaluators, the search
against the grid, unresolved points, and the margin.

7. **Riccati against SDP per point**: the shipped specs' grids (``plants/ip02-networked-h2.toml``,
   ``plants/ip02-continuous-h2.toml``) and seeded random families, each grid evaluated by both
   routes of :func:`synth.synthesis.grid.solve_grid` in this process (one BLAS thread): per-point
   time, the largest relative difference where both certify, the points only one certifies.
8. **Search against grid**: four families of seeded random plants (n = 2..6, N = 2 and 3,
   sampled at 0.1 s and continuous with rates up to 4), and two N = 2 families with the
   conflicting outputs of table 4 (:func:`conflicting_plant`), 20 plants each; the grid
   (N = 2: step 0.1, i.e. 121 points; N = 3: step 1/4, 3375 points sampled and 5^6 = 15625
   continuous) evaluated by the Riccati evaluator, the search
   (:func:`synth.synthesis.search.search_metzler`, default budget 12 / 100) on the same data:
   evaluations over grid points and search cost over grid cost, median and worst.
9. **Unresolved shares**: grids (step 0.1, 121 points) of three-state unstable plants with the
   conflicting outputs of table 4 (:func:`conflicting_plant`), of the family above over two
   decades, and of the IP02 in badly scaled coordinates, by the SDPs alone (``evaluator = "sdp"``) and by Riccati
   with the per-point SDP fallback; with the seed's margin rule (``1e-6``, ``1e-6 ||A||``) and the
   closed-loop one; whether ``Pi = I`` / ``Pi = 0`` reproduces the best single-mode cost to 1e-4.
10. **The margin**: the aircraft pitch model of issue 10 (continuous, and sampled at 0.05 s) and the
   shipped IP02 specs, the guarantee over the best single mode with each margin rule.

The plant family: ``A`` standard normal shifted so that its rightmost eigenvalue is in
``[0.1, 1]`` (unstable), one input, two or three outputs alternating an expensive and a cheap
input (``z = [diag(w) x; r u]``, ``w`` log-uniform in ``[0.1, 10]``), the whole in coordinates
``D x`` with ``D`` log-uniform over ``0, 1 or 2`` decades each way (so the Lyapunov matrices span
up to eight more decades), ``x0`` random.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

import numpy as np

from synth.linear import LinearModel
from synth.parallel import Execution
from synth.problems import lyapunov_metzler as lmp
from synth.synthesis import grid as gridmod
from synth.synthesis import search as sm
from synth.synthesis.lm_h2 import lm_h2, problem_data
from synth.synthesis.metzler import metzler_grid

#: Seed of every random plant of these tables.
FAMILY_SEED = 20261214
#: Sampling period of the sampled families [s].
PERIOD = 0.1
#: Largest rate of the continuous families and their grid.
VMAX = 4.0
#: State dimensions, cycled over the plants of a family.
DIMS = (2, 3, 4, 5, 6)
#: Decades of the coordinate scaling, cycled every len(DIMS) plants.
DECADES = (0.0, 1.0, 2.0)
#: (label, modes, sampled) of the search families.
FAMILIES = (("N = 2, sampled 0.1 s", 2, True), ("N = 2, continuous", 2, False),
            ("N = 3, sampled 0.1 s", 3, True), ("N = 3, continuous", 3, False))
#: Two more N = 2 families: the conflicting outputs of table 4 (:func:`conflicting_plant`).
CONFLICTING = (("N = 2, table-4 outputs, sampled 0.1 s", 2, True), ("N = 2, table-4 outputs, continuous", 2, False))
#: The search's targets (issue 11 section 2): evaluations over grid points, and the relative gap.
TARGET_SHARE = {2: 0.10, 3: 0.03}
TARGET_GAP = 1e-3
#: Plants per search family (full and quick runs).
PLANTS, PLANTS_QUICK = 20, 3
#: The aircraft pitch model (issue 10 section 6; tests/test_lm_h2.py).
AIRCRAFT_A = np.array([[-0.313, 56.7, 0.0], [-0.0139, -0.426, 0.0], [0.0, 56.7, 0.0]])
AIRCRAFT_B = np.array([[0.232], [0.0203], [0.0]])
AIRCRAFT_OUTPUTS = [(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]), np.array([[0.0], [3.0]])),
                    (np.array([[0.3, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]),
                     np.array([[0.0], [0.0], [1.0]]))]
AIRCRAFT_X0 = np.array([0.2, 0.0, 0.0])


def family_plant(seed: int, n: int, modes: int, decades: float):
    """One plant of the family (module docstring): ``(model, outputs, x0)``."""
    rng = np.random.default_rng([FAMILY_SEED, seed, n, modes])
    A = rng.standard_normal((n, n))
    A -= (np.linalg.eigvals(A).real.max() - rng.uniform(0.1, 1.0)) * np.eye(n)
    B = rng.standard_normal((n, 1))
    d = 10 ** rng.uniform(-decades, decades, n)
    outs = []
    for k in range(modes):
        r = 10 ** rng.uniform(0.0, 1.0) if k % 2 == 0 else 10 ** rng.uniform(-1.5, -0.5)
        E = np.vstack([np.diag(10 ** rng.uniform(-1, 1, n)), np.zeros((1, n))]) / d
        outs.append((E, np.vstack([np.zeros((n, 1)), [[r]]])))
    return LinearModel(d[:, None] * A / d, d[:, None] * B), outs, d * rng.standard_normal(n)


def conflicting_plant(seed: int, n: int = 3):
    """The plants of table 4 (``benchmarks.performance.random_data``: ``z_1 = [0.1 x; 10 u]``,
    ``z_2 = [x; 0.1 u]``) with one input and ``A`` scaled to a spectral radius in ``[1.5, 6]``
    (unstable): the family on which the SDPs fail (issue 11 section 3)."""
    m = 1
    rng = np.random.default_rng([20261213, seed, n, m])
    A = rng.standard_normal((n, n))
    A = A / max(1.0, np.abs(np.linalg.eigvals(A)).max()) * rng.uniform(0.5, 2.0) * 3
    B = rng.standard_normal((n, m))
    x0 = rng.standard_normal(n)
    x0 /= np.linalg.norm(x0)
    Z = np.zeros
    outs = [(np.vstack([0.1 * np.eye(n), Z((m, n))]), np.vstack([Z((n, m)), 10 * np.eye(m)])),
            (np.vstack([np.eye(n), Z((m, n))]), np.vstack([Z((n, m)), 0.1 * np.eye(m)]))]
    return LinearModel(A, B), outs, x0


def case(k: int, modes: int, sampled: bool, *, decades: float | None = None):
    """Plant ``k`` of a family: ``(label, ProblemData)``."""
    n = DIMS[k % len(DIMS)]
    dec = DECADES[(k // len(DIMS)) % len(DECADES)] if decades is None else decades
    model, outs, x0 = family_plant(k, n, modes, dec)
    pd = problem_data(model, outs, x0, period=PERIOD if sampled else None)
    return f"n={n}, {dec:g} decades", pd


def family_grid(modes: int, sampled: bool, *, quick: bool):
    """The reference grid of a family (module docstring); quick: N = 3 at step 1/2 (sampled) or max/2."""
    if modes == 2:
        return metzler_grid(2, discrete=sampled, step=0.1 if sampled else VMAX / 10, max=None if sampled else VMAX)
    k = 2 if quick else 4
    return metzler_grid(modes, discrete=sampled, step=1 / k if sampled else VMAX / k, max=None if sampled else VMAX)


def _best(res) -> float:
    return float(np.nanmin(res.costs)) if np.isfinite(res.costs).any() else math.nan


# -- table 7 ---------------------------------------------------------------------------------------
def evaluator_rows(*, quick: bool) -> list[dict[str, Any]]:
    """Per-point time and agreement of the two evaluators (table 7)."""
    from benchmarks import bench_lm_h2 as lmb

    cases: list[tuple[str, lmp.LMData, Any]] = []
    model = LinearModel(lmb.A47, lmb.B47)
    outs = list(lmb.OUTPUTS)
    cases.append(("IP02 sampled, plants/ip02-networked-h2.toml (121 points)",
                  problem_data(model, outs, lmb.X0, period=0.1).data, metzler_grid(2, discrete=True, step=0.1)))
    outs_c = [lmb.OUTPUTS[0], (np.array([[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0]]),
                               np.array([[0.0], [0.0], [0.02]]))]
    cases.append(("IP02 continuous, plants/ip02-continuous-h2.toml (121 points)",
                  problem_data(model, outs_c, lmb.X0, period=None).data,
                  metzler_grid(2, discrete=False, step=1.0, max=10.0)))
    ks = (1,) if quick else (1, 3, 4, 6)  # n = 3 (quick); n = 3, 5, 6, 2 (the last over 1 decade)
    for label, modes, sampled in FAMILIES[:2]:
        for k in ks:
            name, pd = case(k, modes, sampled)
            cases.append((f"random {label}, {name}", pd.data, family_grid(modes, sampled, quick=quick)))
    rows = []
    for name, data, grid in cases:
        gridmod.compiled_problems(data, "compact")  # compile outside the timings
        gridmod.riccati_problem(data).solve(grid.points[0], x0=data.x0)
        ric = gridmod.solve_grid(data, grid, evaluator="riccati", execution=Execution(jobs=1, progress=False))
        sdp = gridmod.solve_grid(data, grid, evaluator="sdp", execution=Execution(jobs=1, progress=False))
        both = np.isfinite(ric.mode_costs) & np.isfinite(sdp.mode_costs)
        rel = sdp.mode_costs[both] / ric.mode_costs[both] - 1.0
        lost = np.isfinite(sdp.costs) & np.any(np.isfinite(ric.mode_costs) & ~np.isfinite(sdp.mode_costs), axis=1)
        rows.append({
            "case": name, "points": len(grid), "ric_ms": 1e3 * ric.wall_time / len(grid),
            "sdp_ms": 1e3 * sdp.wall_time / len(grid), "speedup": sdp.wall_time / ric.wall_time,
            "agree": float(np.abs(rel).max()) if rel.size else None,
            "below": float(rel.min()) if rel.size else None,
            "lost": int(lost.sum()),
            "only_ric": int(np.sum(np.isfinite(ric.costs) & ~np.isfinite(sdp.costs))),
            "only_sdp": int(np.sum(~np.isfinite(ric.costs) & np.isfinite(sdp.costs))),
            "fallbacks": ric.fallbacks, "ric_best": _best(ric), "sdp_best": _best(sdp), "runs": 1})
    return rows


# -- table 8 ---------------------------------------------------------------------------------------
def search_rows(*, jobs: int, quick: bool) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Search against grid per family (table 8), and the per-plant figures."""
    plants = PLANTS_QUICK if quick else PLANTS
    rows, per_plant = [], {}
    for label, modes, sampled in FAMILIES + (() if quick else CONFLICTING):
        grid = family_grid(modes, sampled, quick=quick)
        budget = sm.default_budget(modes)
        ev_ratio, cost_ratio, evals, t_search, t_grid, solves, stops = [], [], [], [], [], [], []
        names = []
        for k in range(plants):
            if "table-4" in label:
                n = DIMS[k % len(DIMS)]
                model, outs, x0 = conflicting_plant(k, n)
                name, pd = f"n={n}", problem_data(model, outs, x0, period=PERIOD if sampled else None)
            else:
                name, pd = case(k, modes, sampled)
            data = pd.data
            t0 = time.perf_counter()
            g = gridmod.solve_grid(data, grid, evaluator="riccati", execution=Execution(jobs=jobs, progress=False))
            t_grid.append(time.perf_counter() - t0)
            found = sm.search_metzler(data, max=None if sampled else VMAX, execution=Execution(jobs=1))
            t_search.append(found.wall_time)
            gb = _best(g)
            cost_ratio.append(found.best_cost / gb)
            evals.append(len(found.evaluations))
            ev_ratio.append(len(found.evaluations) / len(grid))
            solves.append(found.solves)
            stops.append(found.stopped)
            names.append(name)
        cr, er = np.array(cost_ratio), np.array(ev_ratio)
        target = TARGET_SHARE[modes]
        quick_note = " (quick grid)" if quick and modes == 3 else ""
        rows.append({
            "family": label + quick_note, "plants": plants, "grid_points": len(grid), "budget": budget,
            "evals_median": float(np.median(evals)), "evals_worst": int(np.max(evals)),
            "share_median": float(np.median(er)), "share_worst": float(np.max(er)),
            "ratio_median": float(np.median(cr)), "ratio_worst": float(np.max(cr)),
            "within": float(np.mean(cr <= 1 + TARGET_GAP)), "below": float(np.mean(cr < 1 - 1e-6)),
            "met": bool(np.max(er) <= target + 1e-12 and np.max(cr) <= 1 + TARGET_GAP),
            "search_ms": 1e3 * float(np.median(t_search)), "grid_s": float(np.median(t_grid)),
            "sdp_solves": int(np.sum(solves)), "target_share": target,
            "stopped": {s: stops.count(s) for s in sorted(set(stops))}, "runs": 1})
        per_plant[label] = [{"plant": nm, "cost_ratio": c, "evaluations": e} for nm, c, e in
                            zip(names, cost_ratio, evals)]
    return rows, per_plant


# -- table 9 ---------------------------------------------------------------------------------------
def unresolved_rows(*, quick: bool) -> list[dict[str, Any]]:
    """Unresolved shares of the SDP-only and the Riccati-with-fallback grids (table 9)."""
    from benchmarks import bench_lm_h2 as lmb

    fams: list[tuple[str, list]] = []
    count = 1 if quick else 12
    three = []
    for k in (7,) if quick else range(count):
        model, outs, x0 = conflicting_plant(k)
        three.append(problem_data(model, outs, x0, period=PERIOD))
    fams.append(("3 states, unstable, z = [0.1 x; 10 u] / [x; 0.1 u], sampled 0.1 s, step 0.1", three))
    if not quick:  # n = 2, 3, 4 (an SDP point of n = 6 takes 0.3 s)
        ks = (0, 1, 2, 5, 6, 7)
        fams.append(("n = 2..4 over 2 decades, sampled 0.1 s, N = 2, step 0.1",
                     [case(k, 2, True, decades=2.0)[1] for k in ks]))
        fams.append(("n = 2..4 over 2 decades, continuous, N = 2, max 4, step 0.4",
                     [case(k, 2, False, decades=2.0)[1] for k in ks]))
    D = np.diag([1e-3, 1e-3, 1.0, 1.0])
    Di = np.linalg.inv(D)
    scaled = problem_data(LinearModel(D @ lmb.A47 @ Di, D @ lmb.B47), [(E @ Di, F) for E, F in lmb.OUTPUTS],
                          D @ lmb.X0, period=0.1)
    fams.append(("IP02 in coordinates diag(1e-3, 1e-3, 1, 1) (Riccati solutions ~3e7)", [scaled]))
    rows = []
    for label, pds in fams:
        acc: dict[str, list[float]] = {k: [] for k in ("old_unres", "sdp_unres", "sdp_err", "ric_unres",
                                                       "fallback", "old_dec", "sdp_dec", "ric_dec")}
        points = 0
        for pd in pds:
            data = pd.data
            sampled = data.discrete
            grid = metzler_grid(2, discrete=sampled, step=0.1 if sampled else VMAX / 10,
                                max=None if sampled else VMAX)
            points = len(grid)
            old = lmp.lm_data(list(data.A), list(data.B), list(zip(data.E, data.F)), data.x0, discrete=sampled,
                              balance=[None if s is None else s[0] for s in pd.singles])
            dec = int(np.argmin([np.abs(P - (np.eye(2) if sampled else np.zeros((2, 2)))).max()
                                 for P in grid.points]))
            best = min(c for c in pd.per_mode if c is not None)
            for key, d, ev in (("old", old, "sdp"), ("sdp", data, "sdp"), ("ric", data, "riccati")):
                res = gridmod.solve_grid(d, grid, evaluator=ev, execution=Execution(jobs=1, progress=False))
                acc[f"{key}_unres"].append(float(np.mean(res.status == "unresolved")))
                c = res.costs[dec]
                acc[f"{key}_dec"].append(float(np.isfinite(c) and best <= c * (1 + 1e-9)
                                               and c <= best * (1 + 1e-4)))
                if key == "sdp":
                    acc["sdp_err"].append(res.solver_errors / max(res.solves, 1))
                if key == "ric":
                    acc["fallback"].append(res.fallbacks / len(grid))
        rows.append({"family": label, "plants": len(pds), "points": points,
                     "old_unres_mean": float(np.mean(acc["old_unres"])),
                     "old_unres_max": float(np.max(acc["old_unres"])),
                     "sdp_unres_mean": float(np.mean(acc["sdp_unres"])),
                     "sdp_unres_max": float(np.max(acc["sdp_unres"])),
                     "sdp_err_max": float(np.max(acc["sdp_err"])),
                     "ric_unres_mean": float(np.mean(acc["ric_unres"])),
                     "ric_unres_max": float(np.max(acc["ric_unres"])),
                     "fallback_max": float(np.max(acc["fallback"])),
                     "old_dec": int(np.sum(acc["old_dec"])), "sdp_dec": int(np.sum(acc["sdp_dec"])),
                     "ric_dec": int(np.sum(acc["ric_dec"])), "runs": 1})
    return rows


# -- table 10 --------------------------------------------------------------------------------------
def margin_rows() -> list[dict[str, Any]]:
    """The guarantee over the best single mode with the seed's margin rule and the closed-loop one."""
    from benchmarks import bench_lm_h2 as lmb

    model = LinearModel(AIRCRAFT_A, AIRCRAFT_B)
    ip02 = LinearModel(lmb.A47, lmb.B47)
    outs_c = [lmb.OUTPUTS[0], (np.array([[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0]]),
                               np.array([[0.0], [0.0], [0.02]]))]
    cases = [("aircraft pitch, continuous (grid max 4, step 1)", model, AIRCRAFT_OUTPUTS, AIRCRAFT_X0, None, 1.0, 4.0),
             ("aircraft pitch, sampled 0.05 s (grid step 0.5)", model, AIRCRAFT_OUTPUTS, AIRCRAFT_X0, 0.05, 0.5, None),
             ("IP02, plants/ip02-continuous-h2.toml", ip02, outs_c, lmb.X0, None, 1.0, 10.0),
             ("IP02, plants/ip02-networked-h2.toml", ip02, list(lmb.OUTPUTS), lmb.X0, 0.1, 0.1, None)]
    rows = []
    for name, mdl, outs, x0, period, step, vmax in cases:
        pd = problem_data(mdl, outs, x0, period=period)
        data = pd.data
        best = min(c for c in pd.per_mode if c is not None)
        old = lmp.lm_data(list(data.A), list(data.B), list(zip(data.E, data.F)), data.x0, discrete=data.discrete,
                          balance=[None if s is None else s[0] for s in pd.singles])
        grid = metzler_grid(2, discrete=data.discrete, step=step, max=vmax)
        old_res = gridmod.solve_grid(old, grid, evaluator="sdp", execution=Execution(jobs=1, progress=False))
        new = lm_h2(mdl, outs, x0, period=period, step=step, max=vmax, execution=Execution(jobs=1))
        slowest = min(-np.linalg.eigvals(pd.design_model.A - pd.design_model.B @ s[1]).real.max()
                      if period is None
                      else 1 - np.abs(np.linalg.eigvals(pd.design_model.A - pd.design_model.B @ s[1])).max()
                      for s in pd.singles if s is not None)
        rows.append({"case": name, "norm_A": float(np.linalg.norm(pd.design_model.A, 2)), "slowest": float(slowest),
                     "old_margin": old.margin, "new_margin": new.margin,
                     "old_ratio": _best(old_res) / best, "new_ratio": new.guaranteed / best,
                     "old_pass": bool(_best(old_res) <= best * (1 + 1e-4)),
                     "new_pass": bool(new.guaranteed <= best * (1 + 1e-4)), "runs": 1})
    return rows


def blas_threads() -> str:
    """The BLAS thread setting these figures were measured with."""
    return os.environ.get("OPENBLAS_NUM_THREADS", "unset")
