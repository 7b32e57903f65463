"""Lyapunov-Metzler switched H2 state feedback (seed 002, section 3).

Reference values are those of seed 002 ([002] of docs/references.md),
section 3.3, as checked in ``docs/references.md``: the IP02 model of
eq. (47), sampled with T = 0.1 s (eq. (67)), the outputs (65)-(66) recovered
from (68)-(69), H = x0 = [0, 4 pi/180, 0, 0], the grid step 0.1 of Figure 8.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import pytest
from conftest import IP02_A as A47
from conftest import IP02_B as B47
from conftest import IP02_E1 as E1
from conftest import IP02_E2 as E2
from conftest import IP02_F1 as F1
from conftest import IP02_F2 as F2
from conftest import IP02_X0 as X0
from conftest import PLANTS_DIR
from hypothesis import given, settings
from hypothesis import strategies as st

from synth import parallel
from synth.errors import ArgumentError, DimensionError
from synth.linear import DISCRETE_STEP, LinearModel, SwitchedModel
from synth.parallel import Execution
from synth.problems import lyapunov_metzler as lmp
from synth.problems.lmi_check import check_lm_h2_lmi
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.synthesis import grid as gridmod
from synth.synthesis.lm_h2 import lm_h2
from synth.synthesis.metzler import MetzlerGrid, grid_size, metzler_grid

#: Printed figures have 4 decimals: accept half a unit of the last one.
COST_ATOL = 5e-5
#: Eq. (81) against our S_2^{-1}: "to 3 digits" (docs/references.md), relative to its largest entry.
P81_RTOL = 1e-3
#: Eq. (83): gains are not pinned by the cost (docs/references.md); ours agree to about 0.1 %.
K83_RTOL = 1e-2
#: Two SDP formulations of one feasible set, solved by an interior-point method.
FORMULATION_RTOL = 1e-4
#: Guaranteed cost vs best single-mode (Riccati) cost: the SDP margin and solver accuracy.
SINGLE_MODE_RTOL = 1e-3
#: Same data, same solver, different processes: identical up to rounding.
PARALLEL_RTOL = 1e-9

T_SAMPLE = 0.1
P81 = np.array([
    [31.5147, -18.8330, 4.4922, -2.0584],
    [-18.8330, 12.7061, -3.5005, 1.5996],
    [4.4922, -3.5005, 1.3164, -0.5859],
    [-2.0584, 1.5996, -0.5859, 0.2655],
])
K83 = np.array([[63.5859, -106.8128, 32.7673, -20.5192]])


def ip02(**kw):
    opts = {"period": T_SAMPLE, "step": 0.1, "execution": Execution(jobs=1)}
    opts.update(kw)
    return lm_h2(LinearModel(A47, B47), [(E1, F1), (E2, F2)], X0, **opts)


@pytest.fixture(scope="module")
def ip02_compact():
    return ip02(formulation="compact", cross_check=True)


#: The SDP grids of the fast tier take every other point of the shipped step-0.1 grid (36 of 121
#: points, 2 SDPs each; the optimum (0, 0) is among them); the whole grid by the SDPs is table 1 of
#: benchmarks/performance.py (the benchmarks smoke run of the slow tier).
SDP_STEP = 0.2


def every_other(res) -> np.ndarray:
    """A step-0.1 grid's per-point values at the points of the step-0.2 grid, as (points, ...)."""
    side = len(res.grid.p)
    costs = np.asarray(res.mode_costs).reshape(side, side, -1)[::2, ::2]
    return costs.reshape(-1, costs.shape[-1])


@pytest.fixture(scope="module")
def ip02_printed():
    return ip02(formulation="printed", evaluator="sdp", step=SDP_STEP)


@pytest.fixture(scope="module")
def ip02_sdp():
    """The seed's route: every grid point by the two SDPs (compact)."""
    return ip02(evaluator="sdp", step=SDP_STEP)


def simulate_discrete(design, steps: int = 400) -> float:
    """Sum of the sampled stage costs along the switched closed loop from x0."""
    Ad, Bd = design.design_model.A, design.design_model.B
    ctrl = design.controller
    x = design.x0.copy()
    total = 0.0
    for _ in range(steps):
        i = ctrl.mode(x)
        u = ctrl(x)
        total += design.costs[i].stage(x, u)
        x = Ad @ x + Bd @ u
    return total


# --- IP02, seed 002 section 3.3 -------------------------------------------------------------


def test_ip02_single_mode_costs(ip02_compact):
    """Seed 002 (78)-(79): single-mode H2 costs 0.1074 (mode 1) and 0.0802 (mode 2).

    The text swaps the two figures; docs/references.md: mode 1 is 0.1074, mode 2 0.0802.
    """
    assert ip02_compact.per_mode == pytest.approx((0.1074, 0.0802), abs=COST_ATOL)


def test_ip02_guaranteed_cost(ip02_compact):
    """Seed 002 section 3.3: guaranteed cost 0.0619 at (p, q) = (0, 0) for step 0.1."""
    d = ip02_compact
    assert d.status == "optimal"
    assert d.guaranteed == pytest.approx(0.0619, abs=COST_ATOL)
    assert d.grid.best_pq == (0.0, 0.0)
    np.testing.assert_allclose(d.metzler, [[0.0, 1.0], [1.0, 0.0]])
    assert d.grid.cost_table()[0][0] == pytest.approx(d.guaranteed, rel=1e-6)
    assert len(d.grid.grid.p) == len(d.grid.grid.q) == 11
    assert all(c is not None for row in d.grid.cost_table() for c in row)
    assert d.method == "lm-h2" and d.evaluator == "riccati" and d.solver.startswith("coupled Riccati")
    assert d.design_model.period == T_SAMPLE


def test_ip02_lyapunov_matches_eq81(ip02_compact):
    """Seed 002 eq. (81): S_2^{-1} of the minimizing mode, to 3 digits (docs/references.md)."""
    d = ip02_compact
    k = d.objective_mode
    assert k == 1
    P = d.controller.lyapunov[k]
    assert np.abs(P - P81).max() <= P81_RTOL * np.abs(P81).max()


def test_ip02_gain_matches_eq83(ip02_compact):
    """Seed 002 eq. (83), K_2 = Y_2 S_2^{-1} with u = K x; ours follow u = -K x."""
    K = ip02_compact.controller.gains[1]
    np.testing.assert_allclose(-K, K83, rtol=K83_RTOL)


def test_ip02_a_posteriori_certificates(ip02_compact):
    """Theorem 3 in P-form re-checked in numpy: margins > 0, P_i > 0, and the bound holds."""
    d = ip02_compact
    factors = [c.factor() for c in d.costs]
    chk = check_lm_h2_lmi(d.design_model.A, d.design_model.B, factors, d.controller.gains,
                          d.controller.lyapunov, d.metzler, discrete=True, x0=d.x0)
    assert chk.passed, [c for c in chk.checks if not c.passed]
    assert min(chk.lmi_margin) > 0 and min(chk.lyapunov_min_eig) > 0
    assert chk.guaranteed == pytest.approx(d.guaranteed)
    assert d.check.passed
    assert d.guaranteed <= min(d.per_mode)
    # The switched loop's cost is bounded by the guarantee (docs/references.md: 0.0563 for the
    # printed design).
    assert simulate_discrete(d) <= d.guaranteed * (1 + 1e-9)


def test_ip02_printed_and_compact_agree(ip02_sdp, ip02_printed):
    """The printed Theorem 3 (slacks J_i, T_ij) and the compact form: same grid, same optimum."""
    a = np.array(ip02_sdp.grid.cost_table(), dtype=float)
    b = np.array(ip02_printed.grid.cost_table(), dtype=float)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(a, b, rtol=FORMULATION_RTOL)
    assert ip02_printed.guaranteed == pytest.approx(0.0619, abs=COST_ATOL)


def test_ip02_text_variant_gives_no_gain():
    """docs/references.md: with S_i in the second LMI, as printed, the grid gives 0.0802 (no gain)."""
    d = ip02(formulation="text", step=0.5)  # an SDP formulation: the SDP evaluator
    costs = np.array(d.grid.cost_table(), dtype=float)
    assert np.nanmin(costs) == pytest.approx(0.0802, abs=COST_ATOL)


def test_ip02_bad_lmi_fails_the_check(ip02_compact):
    """The verifier is not vacuous: the right matrices with the wrong Pi fail."""
    d = ip02_compact
    factors = [c.factor() for c in d.costs]
    chk = check_lm_h2_lmi(d.design_model.A, d.design_model.B, factors, d.controller.gains,
                          d.controller.lyapunov, np.eye(2), discrete=True)
    assert not chk.passed
    zero = [np.zeros_like(K) for K in d.controller.gains]
    chk = check_lm_h2_lmi(d.design_model.A, d.design_model.B, factors, zero,
                          d.controller.lyapunov, d.metzler, discrete=True)
    assert not chk.passed


# --- random plants: the switched cost is never above the best single mode -----------------


def random_case(rng, *, n: int, m: int, modes: int, discrete: bool):
    A = rng.standard_normal((n, n))
    if discrete:
        A *= 1.1 / max(abs(np.linalg.eigvals(A)))  # mildly unstable
    B = rng.standard_normal((n, m))
    outputs = []
    for _ in range(modes):
        p = rng.integers(1, n + 1)
        E = rng.standard_normal((p, n))
        F = np.vstack([rng.standard_normal((p, m)) * 0.1, np.eye(m) * rng.uniform(0.2, 1.0)])
        outputs.append((np.vstack([E, np.zeros((m, n))]), F))
    x0 = rng.standard_normal(n)
    model = LinearModel(A, B, period=1.0 if discrete else None)
    return model, outputs, x0


RANDOM_CASES = [
    # (seed, n, m, modes, discrete, step, max)
    (1, 2, 1, 2, True, 0.5, None),
    (2, 3, 1, 2, True, 0.5, None),
    (3, 3, 2, 2, True, 0.5, None),
    (4, 2, 1, 3, True, 1.0, None),
    (5, 2, 1, 2, False, 1.0, 2.0),
    (6, 3, 1, 2, False, 1.0, 2.0),
    (7, 2, 1, 3, False, 2.0, 2.0),
]


@pytest.mark.parametrize("seed,n,m,modes,discrete,step,vmax", RANDOM_CASES)
def test_random_plants_never_worse_than_single_mode(seed, n, m, modes, discrete, step, vmax):
    """Pi = I (discrete) / Pi = 0 (continuous) decouple the conditions into single-mode H2
    problems (seed 002, remark after Theorem 1), so guaranteed <= min per_mode."""
    rng = np.random.default_rng(seed)
    model, outputs, x0 = random_case(rng, n=n, m=m, modes=modes, discrete=discrete)
    d = lm_h2(model, outputs, x0, period=None, step=step, max=vmax, execution=Execution(jobs=1))
    assert d.status == "optimal"
    assert d.guaranteed <= min(d.per_mode) * (1 + SINGLE_MODE_RTOL)
    assert d.check.passed, d.check
    assert len(d.controller.gains) == modes
    if discrete:
        assert simulate_discrete(d) <= d.guaranteed * (1 + 1e-9)


def test_random_continuous_formulations_agree():
    """Theorem 1 printed (slacks T_ij) and compact: same costs on a small grid."""
    rng = np.random.default_rng(11)
    model, outputs, x0 = random_case(rng, n=2, m=1, modes=2, discrete=False)
    a = lm_h2(model, outputs, x0, period=None, step=1.0, max=2.0,
              execution=Execution(jobs=1), formulation="compact", evaluator="sdp")
    b = lm_h2(model, outputs, x0, period=None, step=1.0, max=2.0,
              execution=Execution(jobs=1), formulation="printed", evaluator="sdp")
    np.testing.assert_allclose(np.array(a.grid.cost_table(), float), np.array(b.grid.cost_table(), float),
                               rtol=10 * FORMULATION_RTOL)


def test_sampled_random_plant():
    """A continuous random plant with period: the design model is its exact discretization."""
    rng = np.random.default_rng(21)
    model, outputs, x0 = random_case(rng, n=2, m=1, modes=2, discrete=False)
    d = lm_h2(model, outputs, x0, period=0.2, step=0.5, execution=Execution(jobs=1))
    assert d.design_model.period == 0.2 and d.model is model
    assert d.guaranteed <= min(d.per_mode) * (1 + SINGLE_MODE_RTOL)
    assert d.check.passed


def test_infeasible_plant():
    """An unstable mode no input reaches: every grid point infeasible, status 'infeasible'."""
    model = LinearModel(np.diag([1.5, 0.5]), np.array([[0.0], [1.0]]), period=1.0)
    outs = [(np.eye(2), np.zeros((2, 1))), (np.array([[1.0, 1.0]]), np.array([[1.0]]))]
    d = lm_h2(model, outs, np.array([1.0, 1.0]), period=None, step=0.5, execution=Execution(jobs=1))
    assert d.status == "infeasible"
    assert d.controller is None and d.guaranteed is None and d.metzler is None
    assert all(c is None for row in d.grid.cost_table() for c in row)
    assert d.grid.best is None and d.grid.best_pq is None
    assert d.per_mode == (None, None)


def test_solver_error_is_an_infeasible_point(monkeypatch):
    """Clarabel raising SolverError at a point (cvxpy path) records the point as infeasible, no fallback."""
    rng = np.random.default_rng(1)
    model, outputs, x0 = random_case(rng, n=2, m=1, modes=2, discrete=True)
    data = lmp.lm_data(model.A, model.B, outputs, x0, discrete=True)
    pr = lmp.build(data, objective_mode=0)

    def broken(*args, **kwargs):
        raise cp.error.SolverError("Solver 'CLARABEL' failed.")

    monkeypatch.setattr(pr.problem, "solve", broken)
    sol = pr.solve(np.eye(2), path="cvxpy")
    assert sol.status == "unresolved" and sol.cost is None and sol.detail.startswith("SolverError")


def test_direct_bad_setting_and_via():
    rng = np.random.default_rng(1)
    model, outputs, x0 = random_case(rng, n=2, m=1, modes=2, discrete=True)
    pr = lmp.build(lmp.lm_data(model.A, model.B, outputs, x0, discrete=True), objective_mode=0)
    with pytest.raises(TypeError, match="unrecognized solver setting"):
        pr.solve(np.eye(2), no_such_setting=1)
    with pytest.raises(ArgumentError):
        pr.solve(np.eye(2), path="scs")


# --- grid and parallel execution ---------------------------------------------------------------


def test_grid_two_modes():
    """Eq. (77): p-major order, endpoints included (Pi = I at p = q = 1)."""
    g = metzler_grid(2, discrete=True, step=0.3)
    np.testing.assert_allclose(g.p, [0, 0.3, 0.6, 0.9, 1.0])
    assert len(g) == 25
    np.testing.assert_allclose(g.points[1], [[0.0, 0.7], [1.0, 0.3]])
    np.testing.assert_allclose(g.points[-1], np.eye(2))
    gc = metzler_grid(2, discrete=False, step=0.4, max=1.0)
    np.testing.assert_allclose(gc.p, [0, 0.4, 0.8, 1.0])
    np.testing.assert_allclose(gc.points[0], np.zeros((2, 2)))


@pytest.mark.parametrize("modes,discrete,step,vmax,size", [
    (3, True, 0.5, None, math.comb(2 + 2, 2) ** 3),
    (3, True, 1 / 3, None, math.comb(3 + 2, 2) ** 3),
    (4, True, 1.0, None, 4 ** 4),
    (3, False, 1.0, 1.0, 2 ** 6),
])
def test_grid_many_modes(modes, discrete, step, vmax, size):
    """Each column on its simplex (discrete, C(1/h + N - 1, N - 1) columns) or its rates
    on {0, h, .., max} (continuous): C^N points, all in M_d / M_c, with I / 0 among them."""
    g = metzler_grid(modes, discrete=discrete, step=step, max=vmax)
    assert len(g) == size == grid_size(modes, discrete=discrete, step=step, max=vmax)
    for Pi in g.points:
        lmp.check_metzler(Pi, discrete=discrete)
    target = np.eye(modes) if discrete else np.zeros((modes, modes))
    assert any(np.allclose(Pi, target) for Pi in g.points)


@pytest.fixture(scope="module")
def small_discrete():
    rng = np.random.default_rng(3)
    model, outputs, x0 = random_case(rng, n=3, m=1, modes=2, discrete=True)
    data = lmp.lm_data(model.A, model.B, outputs, x0, discrete=True)
    grid = metzler_grid(2, discrete=True, step=0.25)
    return data, grid, gridmod.solve_grid(data, grid, execution=Execution(jobs=1))


@pytest.mark.slow  # starts loky workers; the Riccati grid's jobs test keeps the fast tier's
def test_two_jobs_same_grid(small_discrete):
    """joblib with 2 loky workers, chunked, each compiling once: the same grid as in-process."""
    data, grid, ref = small_discrete
    par = gridmod.solve_grid(data, grid, execution=Execution(jobs=2))
    assert par.jobs == 2 and par.backend == "loky"
    np.testing.assert_allclose(par.mode_costs, ref.mode_costs, rtol=PARALLEL_RTOL)
    assert par.best == ref.best


def test_riccati_grid_is_the_same_for_every_number_of_workers():
    """Issue 16 section 7: artifacts are identical across --jobs except timing fields.  Newton's warm
    starts follow fixed chains of points, so 1 and 2 workers give bit-identical costs and statuses
    (one chunk per worker gave other starts: other last bits, and once an SDP fallback more)."""
    rng = np.random.default_rng(3)
    model, outputs, x0 = random_case(rng, n=3, m=1, modes=2, discrete=True)
    data = lmp.lm_data(model.A, model.B, outputs, x0, discrete=True)
    grid = metzler_grid(2, discrete=True, step=0.1)  # 121 points: 4 chains of at most 32
    # the options of the enclosing block, and those of the call, which replace the block's
    with parallel.execution(Execution(jobs=1)):
        one = gridmod.solve_grid(data, grid, evaluator="riccati")
        two = gridmod.solve_grid(data, grid, evaluator="riccati", execution=Execution(jobs=2))
    assert (two.backend, two.jobs) == ("loky", 2) and (one.backend, one.jobs) == ("in-process", 1)
    np.testing.assert_array_equal(one.mode_costs, two.mode_costs)
    assert list(one.status) == list(two.status) and one.fallbacks == two.fallbacks


@pytest.mark.slow
def test_dask_local_cluster_same_grid(small_discrete):
    """Execution(backend='dask') with a temporary local cluster (2 workers): the same grid."""
    pytest.importorskip("dask.distributed")
    data, grid, ref = small_discrete
    sub = MetzlerGrid(grid.discrete, grid.modes, grid.step, grid.max, grid.points[::3])
    res = gridmod.solve_grid(data, sub, execution=Execution(jobs=2, backend="dask"))
    assert res.backend == "dask"
    np.testing.assert_allclose(res.mode_costs, ref.mode_costs[::3], rtol=PARALLEL_RTOL)


@pytest.mark.slow
def test_dask_scheduler_address_same_grid(small_discrete):
    """Execution(scheduler='tcp://...') (backend 'dask'): an already running cluster is used."""
    distributed = pytest.importorskip("dask.distributed")
    data, grid, ref = small_discrete
    sub = MetzlerGrid(grid.discrete, grid.modes, grid.step, grid.max, grid.points[1::4])
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        res = gridmod.solve_grid(data, sub,
                                 execution=Execution(jobs=2, backend="dask", scheduler=cluster.scheduler_address))
    np.testing.assert_allclose(res.mode_costs, ref.mode_costs[1::4], rtol=PARALLEL_RTOL)


def test_progress_line(small_discrete, capsys, monkeypatch):
    """Execution(progress=True) reports on stderr (a log gets a line per interval); stdout stays clean."""
    from synth import parallel

    data, grid, _ = small_discrete
    sub = MetzlerGrid(grid.discrete, grid.modes, grid.step, grid.max, grid.points[:3])
    monkeypatch.setattr(parallel, "LOG_INTERVAL", 0.0)
    gridmod.solve_grid(data, sub, execution=Execution(jobs=1, progress=True))
    out, err = capsys.readouterr()
    assert out == "" and "lm-h2 grid: 3/3 points (100%)" in err and "\r" not in err


def test_progress_on_a_terminal_redraws_one_line():
    import io

    from synth import parallel

    class Tty(io.StringIO):
        def isatty(self):
            return True

    stream = Tty()
    bar = parallel.Progress(3, True, label="x", unit="runs", stream=stream, interval=0.0)
    for _ in range(3):
        bar.advance()
    bar.close()
    text = stream.getvalue()
    assert text.count("\r") == 3 and text.endswith("\n") and "3/3 runs (100%)" in text
    quiet = Tty()
    bar = parallel.Progress(3, False, stream=quiet)
    bar.advance(3)
    bar.close()
    assert quiet.getvalue() == ""


# --- bad input: one ArgumentError each, naming the argument ------------------------------------


def _raises(argument: str, match: str | None = None, **kw):
    args = {"model": LinearModel(A47, B47), "outputs": [(E1, F1), (E2, F2)], "x0": X0,
            "period": T_SAMPLE, "step": 0.5, "execution": Execution(jobs=1)}
    args.update(kw)
    model, outputs, x0 = args.pop("model"), args.pop("outputs"), args.pop("x0")
    with pytest.raises(ArgumentError, match=match) as exc:
        lm_h2(model, outputs, x0, **args)
    assert exc.value.argument == argument
    return exc.value


def test_bad_one_output():
    _raises("outputs", "at least 2", outputs=[(E1, F1)])


def test_bad_E_columns():
    err = _raises("outputs[1].E", outputs=[(E1, F1), (E2[:, :3], F2)])
    assert isinstance(err, DimensionError)


def test_bad_F_shape():
    _raises("outputs[1].F", outputs=[(E1, F1), (E2, np.zeros((3, 1)))])


def test_bad_x0_length():
    _raises("x0", "length 4", x0=X0[:3])


def test_bad_x0_zero():
    _raises("x0", "all zero", x0=np.zeros(4))


def test_bad_cheap_control_continuous():
    """Theorem 1 needs F_i'F_i > 0: F_2 = 0 of IP02 is a cheap-control problem in continuous time."""
    _raises("outputs[1].F", "F_2'F_2 is singular, a cheap-control problem",
            period=None, step=1.0, max=2.0)


def test_problem_data_hold_their_modes_as_one_switched_model():
    """LMData holds the plant as a SwitchedModel: A, B and discrete read it; a model gives the time
    base, matrices need discrete=, and a model's time base or number of modes that disagree are refused."""
    Ad = discretize(LinearModel(A47, B47), 0.1)
    outs = [(E1, F1), (E2, F2)]
    from_model = lmp.lm_data(Ad, None, outs, X0)
    from_arrays = lmp.lm_data(Ad.A, Ad.B, outs, X0, discrete=True)
    for data in (from_model, from_arrays):
        assert isinstance(data.plant, SwitchedModel) and data.plant.modes == 2
        assert data.discrete and (data.modes, data.n, data.m) == (2, 4, 1)
        assert data.A is data.plant.A
        assert [E.shape for E, _ in data.plant.outputs] == [E1.shape, E2.shape]
        np.testing.assert_array_equal(data.F[1], F2)
        np.testing.assert_array_equal(data.E[0], E1)
        np.testing.assert_array_equal(data.A[1], Ad.A)
        np.testing.assert_array_equal(data.B[0], Ad.B)
    assert from_model.plant.period == 0.1 and from_arrays.plant.period == DISCRETE_STEP
    assert from_model.key() == from_arrays.key()  # the inequalities do not depend on the step
    sw = SwitchedModel((A47, 0.5 * A47), (B47, B47))
    cont = lmp.lm_data(sw, None, [(E1, F1), (E2, np.array([[0.0], [0.05]]))], X0)
    assert not cont.discrete and cont.plant is not sw
    np.testing.assert_array_equal(cont.A[1], 0.5 * A47)
    with pytest.raises(ArgumentError, match="discrete: expected discrete=True"):
        lmp.lm_data(Ad, None, outs, X0, discrete=False)
    with pytest.raises(ArgumentError, match="B: expected B=None"):
        lmp.lm_data(Ad, Ad.B, outs, X0)
    with pytest.raises(ArgumentError, match="discrete: expected the time base"):
        lmp.lm_data(Ad.A, Ad.B, outs, X0)
    with pytest.raises(DimensionError, match="A: expected one mode per output"):
        lmp.lm_data(sw, None, [*outs, (E1, F1)], X0)


def test_bad_step():
    _raises("step", r"\(0, 1\]", step=1.5)
    _raises("step", "> 0", step=0.0)


def test_bad_continuous_needs_max():
    outs = [(E1, F1), (E2, np.array([[0.0], [0.05]]))]
    _raises("max", "needs max", outputs=outs, period=None, step=1.0)


def test_bad_simplex_step():
    outs = [(E1, F1), (E2, F2), (E2, F1)]
    _raises("step", "1/k", outputs=outs, step=0.3)


def test_bad_options():
    _raises("formulation", formulation="sparse")
    _raises("execution", execution=2)               # the options are an Execution (its own tests: test_parallel)
    _raises("execution", execution={"jobs": 1})


# --- the Riccati evaluator against the SDPs; the decoupled point; the margin ----------------------

#: Riccati (the exact infimum) against the SDP optimum of the same conditions: interior-point accuracy.
EVALUATOR_RTOL = 1e-4
#: The SDP's optimum is never below the infimum (beyond its own accuracy).
BELOW_RTOL = 1e-6
#: Pi = I / Pi = 0 against the best single-mode Riccati cost (issue 11 section 3): the margin costs
#: about LM_MARGIN relative.
DECOUPLED_RTOL = 1e-4


def test_ip02_riccati_and_sdp_grids_agree(ip02_compact, ip02_sdp):
    """plants/ip02-networked-h2.toml's grid both ways: the same feasible points, the same costs to
    interior-point accuracy, the SDP never below the Riccati infimum; both give 0.0619 at (0, 0)."""
    ric, sdp = ip02_compact.grid, ip02_sdp.grid
    assert ric.evaluator == "riccati" and sdp.evaluator == "sdp"
    assert set(ric.status) == {"feasible"} and set(ric.evaluated_by) == {"riccati"} and ric.fallbacks == 0
    ric_modes = every_other(ric)
    np.testing.assert_allclose(np.asarray(sdp.grid.p), np.asarray(ric.grid.p)[::2], atol=1e-12)
    assert np.array_equal(np.isfinite(ric_modes.min(axis=1)), np.isfinite(sdp.costs))
    np.testing.assert_allclose(sdp.costs, ric_modes.min(axis=1), rtol=EVALUATOR_RTOL)
    assert np.all(sdp.mode_costs >= ric_modes * (1 - BELOW_RTOL))
    assert ric.best == sdp.best == 0 and ric.solves == 0
    assert ip02_sdp.guaranteed == pytest.approx(ip02_compact.guaranteed, rel=EVALUATOR_RTOL)
    # The chosen design is the Riccati one, cross-checked by the SDP of its objective mode.
    cc = ip02_compact.cross_check
    assert ip02_compact.best_evaluator == "riccati" and cc["status"] == "optimal"
    assert 0 <= cc["relative_difference"] < EVALUATOR_RTOL


def test_ip02_continuous_riccati_and_sdp_agree():
    """plants/ip02-continuous-h2.toml (max 10, step 1): the Riccati grid against the SDP grid at
    every other point (36 of 121, step 2)."""
    from synth.pipeline import solve_spec
    from synth.spec import load_spec

    spec = load_spec(PLANTS_DIR / "ip02-continuous-h2.toml")
    ric = solve_spec(spec, execution=Execution(jobs=1, progress=False)).design
    sdp = lm_h2(ric.model, list(ric.factors), ric.x0, period=None, step=2.0, max=10.0, evaluator="sdp",
                execution=Execution(jobs=1))
    ric_modes = every_other(ric.grid)
    np.testing.assert_allclose(np.asarray(sdp.grid.grid.p), np.asarray(ric.grid.grid.p)[::2], atol=1e-12)
    np.testing.assert_allclose(sdp.grid.costs, ric_modes.min(axis=1), rtol=EVALUATOR_RTOL)
    assert np.all(sdp.grid.mode_costs >= ric_modes * (1 - BELOW_RTOL))
    assert ric.guaranteed == pytest.approx(0.0670249, rel=1e-6)  # this project's grid value


@pytest.mark.parametrize("seed,n,m,modes,discrete,step,vmax", RANDOM_CASES[:4] + RANDOM_CASES[4:6])
def test_random_plants_riccati_and_sdp_agree(seed, n, m, modes, discrete, step, vmax):
    """Seeded random plants: where both certify a point their costs agree, and the SDP's are never
    below the Riccati infimum; the Riccati route certifies at least every point the SDPs certify."""
    rng = np.random.default_rng(seed)
    model, outputs, x0 = random_case(rng, n=n, m=m, modes=modes, discrete=discrete)
    ric = lm_h2(model, outputs, x0, period=None, step=step, max=vmax, execution=Execution(jobs=1))
    sdp = lm_h2(model, outputs, x0, period=None, step=step, max=vmax, execution=Execution(jobs=1), evaluator="sdp")
    a, b = ric.grid.costs, sdp.grid.costs
    assert np.all(np.isfinite(a) | ~np.isfinite(b))
    both = np.isfinite(a) & np.isfinite(b)
    np.testing.assert_allclose(b[both], a[both], rtol=EVALUATOR_RTOL)
    assert np.all(b[both] >= a[both] * (1 - BELOW_RTOL))
    assert ric.check.passed and ric.guaranteed <= sdp.guaranteed * (1 + BELOW_RTOL)


def family_plant(rng, n: int, *, decades: float):
    """An unstable plant with two conflicting outputs, in coordinates scaled over ``2 decades``."""
    A = rng.standard_normal((n, n))
    A -= (np.linalg.eigvals(A).real.max() - rng.uniform(0.1, 1.0)) * np.eye(n)
    B = rng.standard_normal((n, 1))
    d = 10 ** rng.uniform(-decades, decades, n)
    outs = []
    for r in (10 ** rng.uniform(0, 1), 10 ** rng.uniform(-1.5, -0.5)):  # expensive / cheap input
        E = np.vstack([np.diag(10 ** rng.uniform(-1, 1, n)), np.zeros((1, n))]) / d
        outs.append((E, np.vstack([np.zeros((n, 1)), [[r]]])))
    return LinearModel(d[:, None] * A / d, d[:, None] * B), outs, d * rng.standard_normal(n)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 6), modes=st.sampled_from([2, 3]),
       sampled=st.booleans(), decades=st.sampled_from([0.0, 1.0, 2.0, 3.0]))
def test_decoupled_point_reproduces_the_best_single_mode(seed, n, modes, sampled, decades):
    """Issue 11 section 3: Pi = I (discrete) / Pi = 0 (continuous) decouples the conditions into the
    single-mode H2 problems, so it must reproduce the best single-mode Riccati cost within 1e-4, on
    plants whose coordinates span up to six decades; the point is certified ("feasible")."""
    from synth.problems.lmi_check import margin_rate
    from synth.synthesis.lm_h2 import cost_factor, single_mode_solution

    rng = np.random.default_rng(seed)
    model, outs, x0 = family_plant(rng, n, decades=decades)
    outs = (outs * 2)[:modes]
    if sampled:
        dm = discretize(model, 0.1)
        costs = [discretize_cost(model, QuadraticCost.from_output(E, F), 0.1) for E, F in outs]
        factors = [cost_factor(c) for c in costs]
    else:
        dm, costs, factors = model, [QuadraticCost.from_output(E, F) for E, F in outs], outs
    singles = [single_mode_solution(dm, c) for c in costs]
    assert all(s is not None for s in singles)  # stabilizable, every state weighed
    best = min(float(x0 @ s[0] @ x0) for s in singles if s is not None)
    rate = margin_rate(dm.A, dm.B, [s[1] for s in singles if s is not None], discrete=sampled)
    data = lmp.lm_data(dm.A, dm.B, factors, x0, discrete=sampled, balance=[s[0] for s in singles], rate=rate)
    Pi = np.eye(modes) if sampled else np.zeros((modes, modes))
    ev = gridmod.evaluate_point(data, "compact", "riccati", Pi)
    assert ev.status == "feasible", ev.detail
    assert best <= ev.cost <= best * (1 + DECOUPLED_RTOL)


#: The classic aircraft pitch model (state: angle of attack, pitch rate, pitch angle; input: elevator),
#: ||A|| = 80 and a slowest single-mode closed-loop pole near -0.12 (issue 10 section 6).
AIRCRAFT_A = np.array([[-0.313, 56.7, 0.0], [-0.0139, -0.426, 0.0], [0.0, 56.7, 0.0]])
AIRCRAFT_B = np.array([[0.232], [0.0203], [0.0]])
AIRCRAFT_OUTPUTS = [(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]), np.array([[0.0], [3.0]])),
                    (np.array([[0.3, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]), np.array([[0.0], [0.0], [1.0]]))]
AIRCRAFT_X0 = np.array([0.2, 0.0, 0.0])


def test_aircraft_margin_is_scale_free():
    """Issue 10 section 6: with the margin 1e-6 ||A|| (a decay rate of 8e-5, comparable to the slowest
    pole) the decoupled point costs 3.5e-4 more than the best single mode, above verify's 1e-4;
    with the margin relative to the single-mode closed-loop rate it costs about 1e-6."""
    from synth.problems import coupled_riccati as cr

    model = LinearModel(AIRCRAFT_A, AIRCRAFT_B)
    d = lm_h2(model, AIRCRAFT_OUTPUTS, AIRCRAFT_X0, period=None, step=1.0, max=4.0, execution=Execution(jobs=1))
    best = min(d.per_mode)
    assert d.guaranteed <= best * (1 + 1e-5)
    assert d.check.passed
    slowest = min(-np.linalg.eigvals(model.A - model.B @ K).real.max() for K in d.controller.gains)
    assert float(np.linalg.norm(AIRCRAFT_A, 2)) > 50 * slowest
    E, F = [o[0] for o in AIRCRAFT_OUTPUTS], [o[1] for o in AIRCRAFT_OUTPUTS]
    old = cr.coupled_riccati(AIRCRAFT_A, AIRCRAFT_B, E, F, np.zeros((2, 2)), discrete=False,
                             margin=lmp.MARGIN * np.linalg.norm(AIRCRAFT_A, 2), x0=AIRCRAFT_X0)
    assert old.guaranteed > best * (1 + 3e-4)
    assert d.margin < 1e-6 * np.linalg.norm(AIRCRAFT_A, 2) / 100


def test_badly_scaled_plant_decoupled_point_is_certified():
    """The IP02 in coordinates scaled by [1e-3, 1e-3, 1, 1] (single-mode Riccati solutions about 3e7,
    Lyapunov matrices of condition number 1e10): every grid point is certified, Pi = I reproduces
    the single-mode costs (0.1074 and 0.0802, seed 002 (78)-(79), coordinate-free), and the design
    is 0.0619 as in the seed (the sampled costs are factored without dropping what they weigh, and
    P_i > 0 is tested in its Jacobi-scaled form)."""
    D = np.diag([1e-3, 1e-3, 1.0, 1.0])
    Di = np.linalg.inv(D)
    model = LinearModel(D @ A47 @ Di, D @ B47)
    outs = [(E1 @ Di, F1), (E2 @ Di, F2)]
    d = lm_h2(model, outs, D @ X0, period=T_SAMPLE, step=0.5, execution=Execution(jobs=1))
    assert max(np.abs(P).max() for P in d.controller.lyapunov) > 1e7
    assert d.per_mode == pytest.approx((0.1074, 0.0802), abs=COST_ATOL)
    assert set(d.grid.status) == {"feasible"}
    decoupled = d.grid.mode_costs[len(d.grid.grid.q) * 2 + 2]  # (p, q) = (1, 1)
    np.testing.assert_allclose(decoupled, d.per_mode, rtol=DECOUPLED_RTOL)
    assert d.guaranteed == pytest.approx(0.0619, abs=COST_ATOL) and d.check.passed


def test_grid_axis_is_snapped_to_the_step_s_decimals():
    """step = 0.3 gave the axis 0, 0.3, 0.6, 0.8999999999999999, 1 (issue 19)."""
    from synth.synthesis.metzler import metzler_grid

    assert metzler_grid(2, discrete=True, step=0.3).p.tolist() == [0.0, 0.3, 0.6, 0.9, 1.0]
    assert metzler_grid(2, discrete=True, step=0.1).p.tolist()[3] == 0.3  # 3 * 0.1 = 0.30000000000000004
    assert metzler_grid(2, discrete=False, step=0.7, max=5.0).q.tolist() == [0.0, 0.7, 1.4, 2.1, 2.8, 3.5, 4.2,
                                                                            4.9, 5.0]
