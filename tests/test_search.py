"""The Metzler search of the Lyapunov-Metzler H2 design (synth.synthesis.search).

Reference values: seed 002 section 3.3 (IP02 sampled at T = 0.1 s): guaranteed cost 0.0619
printed, at the corner (p, q) = (0, 0) of the step-0.1 grid (0.0619131 from this project's
Riccati grid); ``plants/ip02-continuous-h2.toml``: the step-1 grid's best 0.0670249 at
Pi = [[0, 10], [0, -10]] (this project's grid).  Elsewhere: properties on seeded random
plants (the search never ends above the best single mode or above any point it evaluated, it
respects its budget, it is deterministic, every evaluation is certified).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import IP02_A, IP02_B, IP02_E1, IP02_E2, IP02_F1, IP02_F2, IP02_X0

from synth.cli import main
from synth.errors import ArgumentError
from synth.linear import LinearModel
from synth.parallel import Execution
from synth.problems import lyapunov_metzler as lmp
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.synthesis import grid as gridmod
from synth.synthesis import search as sm
from synth.synthesis.lm_h2 import lm_h2, single_mode_riccati
from synth.synthesis.metzler import metzler_grid

#: Printed figures with 4 decimals.
COST_ATOL = 5e-5
#: A search point against the grid point it coincides with (same Riccati solve, other warm start).
SAME_POINT_RTOL = 1e-8
T = 0.1
IP02C_E2 = np.array([[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
IP02C_F2 = np.array([[0.0], [0.0], [0.02]])
MODE3 = (np.array([[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]), np.array([[0.0], [0.05]]))


def data_of(model: LinearModel, outputs, x0, period: float | None) -> lmp.LMData:
    """The problem data lm_h2 builds (sampled costs, balanced coordinates)."""
    if period is not None:
        dm = discretize(model, period)
        costs = [discretize_cost(model, QuadraticCost.from_output(E, F), period) for E, F in outputs]
        factors = [c.factor() for c in costs]
    else:
        dm, costs, factors = model, [QuadraticCost.from_output(E, F) for E, F in outputs], outputs
    ric = [single_mode_riccati(dm, c) for c in costs]
    return lmp.lm_data(dm.A, dm.B, factors, x0, discrete=period is not None,
                       balance=ric if any(P is not None for P in ric) else None)


@pytest.fixture(scope="module")
def ip02d():
    return data_of(LinearModel(IP02_A, IP02_B), [(IP02_E1, IP02_F1), (IP02_E2, IP02_F2)], IP02_X0, T)


def random_plant(seed: int, n: int, modes: int, *, period: float | None):
    """An unstable plant with conflicting outputs, in coordinates scaled over up to three decades."""
    rng = np.random.default_rng([20261213, seed, n, modes])
    A = rng.standard_normal((n, n))
    A -= (np.linalg.eigvals(A).real.max() - rng.uniform(0.1, 1.0)) * np.eye(n)
    B = rng.standard_normal((n, 1))
    d = 10 ** rng.uniform(-1.5, 1.5, n)
    outs = []
    for _ in range(modes):
        E = np.vstack([np.diag(10 ** rng.uniform(-1, 1, n)), np.zeros((1, n))]) / d
        F = np.vstack([np.zeros((n, 1)), [[10 ** rng.uniform(-1.5, 1)]]])
        outs.append((E, F))
    x0 = d * rng.standard_normal(n)
    return LinearModel(d[:, None] * A / d, d[:, None] * B), outs, x0


def test_ip02_search_finds_the_seed_corner(ip02d):
    """Seed 002 section 3.3: 0.0619 at (p, q) = (0, 0), found within the default budget of 12."""
    res = sm.search_metzler(ip02d)
    assert res.budget == sm.DEFAULT_BUDGET_TWO == 12
    assert len(res.evaluations) <= 12 and len(res.phases) == len(res.evaluations)
    assert res.best_cost == pytest.approx(0.0619, abs=COST_ATOL)
    np.testing.assert_allclose(res.best_metzler, [[0.0, 1.0], [1.0, 0.0]], atol=1e-12)
    assert res.on_lattice() is True
    assert res.stopped in (sm.STOP_CONVERGED, sm.STOP_BUDGET) and res.solves == 0
    assert res.phases[:4] == ("cover",) * 4
    # The decoupled point comes first: the single-mode costs 0.1074 and 0.0802 (seed 002 (78)-(79)).
    np.testing.assert_allclose(res.evaluations[0].metzler, np.eye(2))
    np.testing.assert_allclose(res.evaluations[0].mode_costs, [0.1074, 0.0802], atol=COST_ATOL)
    assert all(e.status == "feasible" and e.evaluator == "riccati" for e in res.evaluations)
    # Deterministic: the same options give the same evaluations.
    again = sm.search_metzler(ip02d)
    assert [e.metzler.tolist() for e in again.evaluations] == [e.metzler.tolist() for e in res.evaluations]


def test_ip02_continuous_search_reaches_the_grid_best():
    """plants/ip02-continuous-h2.toml: the step-1 grid's best 0.0670249 (this project's grid), or lower."""
    model = LinearModel(IP02_A, IP02_B)
    outs = [(IP02_E1, IP02_F1), (IP02C_E2, IP02C_F2)]
    grid = lm_h2(model, outs, IP02_X0, period=None, step=1.0, max=10.0, execution=Execution(jobs=1))
    found = lm_h2(model, outs, IP02_X0, period=None, max=10.0, search=sm.SearchOptions(), execution=Execution(jobs=1))
    assert grid.guaranteed == pytest.approx(0.0670249, rel=1e-6)
    assert found.guaranteed <= grid.guaranteed * (1 + 1e-6)
    assert found.grid is None and len(found.search.evaluations) <= 12
    assert found.check.passed


def test_three_modes_default_to_a_search():
    """N = 3 without [design.grid]: searched (default budget 100); never above the two-mode design
    (mode 3 need not be used: 0.0619 of seed 002 is reachable)."""
    model = LinearModel(IP02_A, IP02_B)
    outs = [(IP02_E1, IP02_F1), (IP02_E2, IP02_F2), MODE3]
    d = lm_h2(model, outs, IP02_X0, period=T, execution=Execution(jobs=1), cross_check=True)
    assert d.search is not None and d.grid is None
    assert d.search.budget == sm.DEFAULT_BUDGET == 100
    assert len(d.search.evaluations) <= 100 and d.search.phases[:3] == ("cover",) * 3
    assert d.guaranteed <= 0.0619131 * (1 + 1e-6)
    assert d.check.passed and d.best_evaluator == "riccati"
    assert d.cross_check["status"] == "optimal" and abs(d.cross_check["relative_difference"]) < 1e-4


@pytest.mark.parametrize("seed, n, modes, period", [
    (1, 2, 2, 0.1), (2, 3, 2, 0.1), (3, 4, 2, None), (4, 3, 3, 0.1), (5, 2, 3, None), (6, 5, 2, 0.1),
])
def test_random_plants_properties(seed, n, modes, period):
    """On seeded random plants: the search ends at or below the best single mode and below every
    point it evaluated, within its budget; every evaluation is certified by the Riccati
    equations; a point it shares with the step-1 grid has the grid's cost."""
    model, outs, x0 = random_plant(seed, n, modes, period=period)
    data = data_of(model, outs, x0, period)
    vmax = None if period else 4.0
    res = sm.search_metzler(data, max=vmax, options=sm.SearchOptions(budget=30))
    assert 1 <= len(res.evaluations) <= 30
    costs = res.costs
    assert res.best_cost == np.nanmin(costs)
    decoupled = res.evaluations[0]
    assert np.allclose(decoupled.metzler, np.eye(modes) if period else np.zeros((modes, modes)))
    assert res.best_cost <= decoupled.cost
    grid = gridmod.solve_grid(data, metzler_grid(modes, discrete=period is not None, step=vmax or 1.0,
                                                 max=vmax), evaluator="riccati", execution=Execution(jobs=1))
    assert np.all(grid.status == "feasible")  # a common plant: feasible at every Pi (module docstring)
    for e in res.evaluations:
        assert e.status == "feasible" and np.all(np.isfinite(e.mode_costs)), e.detail
        hit = np.flatnonzero([np.abs(P - e.metzler).max() < 1e-12 for P in grid.grid.points])
        if hit.size:
            assert e.cost == pytest.approx(grid.costs[hit[0]], rel=SAME_POINT_RTOL)
    assert res.best_cost <= grid.costs[np.all(np.abs(grid.grid.points - res.evaluations[0].metzler) < 1e-12,
                                              axis=(1, 2))][0]


def test_unreachable_eigenvalue_prunes_every_candidate():
    """An unstable eigenvalue (1.5) no input reaches: the necessary condition prunes every candidate
    without a solve; nothing is evaluated and the design is infeasible."""
    model = LinearModel(np.diag([1.5, 0.5]), np.array([[0.0], [1.0]]), period=1.0)
    outs = [(np.eye(2), np.zeros((2, 1))), (np.array([[1.0, 1.0]]), np.array([[1.0]]))]
    d = lm_h2(model, outs, np.array([1.0, 1.0]), period=None, search=sm.SearchOptions(budget=8),
              execution=Execution(jobs=1))
    assert d.status == "infeasible" and d.controller is None
    assert d.search.evaluations == () and d.search.stopped == sm.STOP_NO_FEASIBLE
    # the cover of a discrete-time plant: the 2^2 column-state combinations
    assert len(d.search.pruned) == 4 and all("uncontrollable eigenvalue" in why for _, why in d.search.pruned)


def test_sdp_evaluator_searches_the_cover(ip02d):
    """With the SDP evaluator there are no gradients: the cover only (discrete time: the 4 combinations),
    its best the seed's corner."""
    res = sm.search_metzler(ip02d, evaluator="sdp")
    assert res.phases == ("cover",) * 4 and res.solves >= 8
    assert res.best_cost == pytest.approx(0.0619, abs=COST_ATOL)


def test_hermite_minimum_is_exact_on_a_cubic():
    c = np.polynomial.Polynomial([1.0, -3.0, 0.5, 2.0])  # 1 - 3t + 0.5 t^2 + 2 t^3
    d = c.deriv()
    t, v = sm.hermite_minimum(c(0), d(0), c(1), d(1))
    roots = [r.real for r in d.roots() if abs(r.imag) < 1e-12 and 0 < r.real < 1]
    assert t == pytest.approx(roots[0], rel=1e-12) and v == pytest.approx(c(roots[0]), rel=1e-12)
    assert sm.hermite_minimum(0.0, 1.0, 1.0, 1.0)[0] == 0.0  # increasing: the left end


@pytest.mark.parametrize("options, argument", [
    (sm.SearchOptions(budget=0), "search.budget"), (sm.SearchOptions(tol=1.5), "search.tol"),
    (sm.SearchOptions(seed=-1), "search.seed"), (sm.SearchOptions(batch=0), "search.batch"),
])
def test_bad_options(ip02d, options, argument):
    with pytest.raises(ArgumentError) as info:
        sm.search_metzler(ip02d, options=options)
    assert info.value.argument == argument


def test_bad_arguments(ip02d):
    with pytest.raises(ArgumentError, match="max applies to continuous-time") as info:
        sm.search_metzler(ip02d, max=1.0)
    assert info.value.argument == "max"
    model = LinearModel(IP02_A, IP02_B)
    with pytest.raises(ArgumentError, match="not both") as info:
        lm_h2(model, [(IP02_E1, IP02_F1), (IP02_E2, IP02_F2)], IP02_X0, period=T, step=0.5,
              search=sm.SearchOptions())
    assert info.value.argument == "search"
    with pytest.raises(ArgumentError, match="two modes have no default") as info:
        lm_h2(model, [(IP02_E1, IP02_F1), (IP02_E2, IP02_F2)], IP02_X0, period=T)
    assert info.value.argument == "step"


SPEC = '''[plant]
model = "linear"
A = [[0.0, 1.0], [2.0, -1.0]]
B = [[0.0], [1.0]]
{sampling}
[design]
method = "lm-h2"
x0 = [1.0, 0.0]
[[design.outputs]]
E = [[1.0, 0.0], [0.0, 0.0]]
F = [[0.0], [3.0]]
[[design.outputs]]
E = [[0.0, 3.0], [0.0, 0.0]]
F = [[0.0], [0.3]]
{table}
'''


def test_spec_search_artifact_verifies(write_spec, tmp_path, capsys):
    """[design.search] end to end: the artifact has search (evaluations, solves, stopped), no grid,
    validates, and synth verify re-derives every evaluation."""
    spec = write_spec(SPEC.format(sampling="[sampling]\nperiod = 0.1", table="[design.search]\nbudget = 10\n"))
    out = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(out), "--jobs", "1"]) == 0
    assert "Metzler matrices evaluated (budget 10)" in capsys.readouterr().out
    art = json.loads(out.read_text())
    assert "grid" not in art and art["design"]["search"]["budget"] == 10
    s = art["search"]
    assert 1 <= len(s["evaluations"]) <= 10 and s["solves"] == 0 and s["stopped"] in ("budget", "converged")
    assert all(set(e) >= {"metzler", "cost", "status", "evaluator", "phase"} for e in s["evaluations"])
    best = s["evaluations"][s["best"]["index"]]
    assert art["controller"]["metzler"] == best["metzler"]
    assert art["costs"]["guaranteed"] == pytest.approx(best["cost"], rel=1e-9)
    assert main(["verify", str(out)]) == 0
    text = capsys.readouterr().out
    assert "search evaluations re-derived by coupled Riccati" in text
    # A tampered evaluation fails its row.
    s["evaluations"][0]["cost"] *= 1.01
    out.write_text(json.dumps(art))
    assert main(["verify", str(out)]) == 1
    assert "FAIL" in capsys.readouterr().out


@pytest.mark.parametrize("table, key", [
    ("[design.search]\nbudget = 0\n", "design.search.budget"),
    ("[design.search]\nbudget = 4\nmax = 2.0\n", "design.search.max"),
    ("[design.search]\nfoo = 1\n", "design.search"),
    ("[design.search]\n[design.grid]\nstep = 0.5\n", "design.search"),
])
def test_spec_search_errors(write_spec, tmp_path, capsys, table, key):
    spec = write_spec(SPEC.format(sampling="[sampling]\nperiod = 0.1", table=table))
    assert main(["solve", str(spec), "--out", str(tmp_path / "a.json")]) == 2
    assert key in capsys.readouterr().err


def test_continuous_search_needs_max(write_spec, tmp_path, capsys):
    spec = write_spec(SPEC.format(sampling="", table="[design.search]\nbudget = 4\n"))
    assert main(["solve", str(spec), "--out", str(tmp_path / "a.json")]) == 2
    assert "design.search.max" in capsys.readouterr().err


@pytest.mark.slow
def test_search_on_a_local_dask_cluster(ip02d):
    """Batches of candidates through synth.parallel.run_tasks on a local dask.distributed cluster:
    the same costs as in-process (a batch of 2 changes the order, not the cover)."""
    local = sm.search_metzler(ip02d, options=sm.SearchOptions(batch=2), execution=Execution(jobs=1))
    dask = sm.search_metzler(ip02d, options=sm.SearchOptions(batch=2), execution=Execution(jobs=2, backend="dask"))
    assert dask.backend == "dask" and dask.jobs == 2
    assert [e.metzler.tolist() for e in dask.evaluations] == [e.metzler.tolist() for e in local.evaluations]
    np.testing.assert_allclose(dask.costs, local.costs, rtol=1e-10)
    assert dask.best_cost == pytest.approx(0.0619, abs=COST_ATOL)


def test_a_valley_next_to_the_decoupled_point_is_found():
    """Plant 1 (n = 3) of the table-4 family of benchmarks/search.py, continuous time, rates up to 4:
    the step-0.4 grid's best is (p, q) = (0, 0.8), guaranteed 8.1608, in a valley beside Pi = 0
    (13.7223 there, 12.6493 at (0, 4)); from the corners alone the search ended at 8.2733 (1.4 %
    above), the cover's probes out of Pi = 0 find the valley."""
    from benchmarks.search import conflicting_plant
    from synth.synthesis.lm_h2 import problem_data

    model, outs, x0 = conflicting_plant(1, 3)
    data = problem_data(model, outs, x0, period=None).data
    grid = gridmod.solve_grid(data, metzler_grid(2, discrete=False, step=0.4, max=4.0), evaluator="riccati",
                              execution=Execution(jobs=1, progress=False))
    best = float(np.nanmin(grid.costs))
    assert best == pytest.approx(8.1608, abs=1e-4)
    found = sm.search_metzler(data, max=4.0, execution=Execution(jobs=1))
    assert found.best_cost <= best * (1 + 1e-3) and len(found.evaluations) <= 12
