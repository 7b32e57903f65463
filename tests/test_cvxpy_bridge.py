"""The cvxpy bridge (synth/problems/cvxpy_bridge.py): the one place below cvxpy's modelling API.

Pins the private API it reads (``ParamConeProg.apply_parameters(id_to_param_value,
keep_zeros=True)`` of ``get_problem_data``'s ``param_prob``), checks that the direct path gives
cvxpy's own results, statuses and options, and that the fallback is visible (a warning, the
path and its reason on the problem, in the grid result and in the artifact).  CI runs this file
on the oldest and the newest cvxpy that pyproject.toml allows (.ci/run).
"""

from __future__ import annotations

import inspect
import warnings

import cvxpy as cp
import numpy as np
import pytest
from conftest import random_plant

from synth.parallel import Execution
from synth.problems import cvxpy_bridge as bridge
from synth.problems import lyapunov_metzler as lmp
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.synthesis import grid as gridmod
from synth.synthesis.metzler import metzler_grid

A0 = np.array([[2.0, 1.0], [1.0, 3.0]])


def _tiny_sdp():
    """A DPP SDP with an objective offset: min trace(X) + 3 c s.t. X >= c A0 + a, X >= I."""
    X = cp.Variable((2, 2), symmetric=True)
    a = cp.Parameter((2, 2), name="a")
    c = cp.Parameter(nonneg=True, name="c")
    prob = cp.Problem(cp.Minimize(cp.trace(X) + 3 * c), [X - c * A0 - 0.5 * (a + a.T) >> 0, X >> np.eye(2)])
    return prob, {"a": a, "c": c}, X


def test_private_api_is_as_the_bridge_reads_it():
    """The only private cvxpy API the bridge uses: pinned so a cvxpy upgrade that changes it fails here."""
    from cvxpy.reductions.dcp2cone.cone_matrix_stuffing import ParamConeProg

    params = inspect.signature(ParamConeProg.apply_parameters).parameters
    assert "id_to_param_value" in params and "keep_zeros" in params
    prob, par, _ = _tiny_sdp()
    par["a"].value, par["c"].value = np.eye(2), 1.0
    assert prob.is_dcp(dpp=True)
    data, chain, inverse = prob.get_problem_data(bridge.SOLVER)
    assert isinstance(data["param_prob"], ParamConeProg)
    assert hasattr(chain, "solve_via_data") and hasattr(chain, "invert")


def test_direct_path_equals_problem_solve_with_an_offset():
    prob, par, X = _tiny_sdp()
    cpb = bridge.CompiledProblem(prob, par, [X])
    rng = np.random.default_rng(3)
    for _ in range(4):
        M = rng.standard_normal((2, 2))
        values = {"a": M @ M.T, "c": float(rng.uniform(0.1, 2.0))}
        a = cpb.solve(values, extract=True)
        b = cpb.solve(values, extract=True, path="cvxpy")
        assert a.path == "direct" and b.path == "cvxpy"
        assert a.status == b.status == cp.OPTIMAL
        assert a.value == pytest.approx(b.value, rel=1e-10)
        np.testing.assert_allclose(a.variables[0], b.variables[0], rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("discrete,formulation", [(True, "compact"), (True, "printed"), (False, "compact"),
                                                  (False, "printed")])
def test_direct_path_matches_cvxpy_on_lyapunov_metzler(discrete, formulation):
    """The direct path hands Clarabel cvxpy's very data (to the roundoff of the affine map), so the
    same statuses and costs; S_i, Y_i agree where the cost pins them."""
    import scipy.sparse as sp

    rng = np.random.default_rng(7)
    A, B = random_plant(rng, 3, 1)
    outputs = [(np.eye(3)[:2], np.array([[0.0], [1.0]])), (np.eye(3), np.ones((3, 1)))]
    x0 = np.ones(3)
    if discrete:
        from synth.linear import LinearModel

        m = LinearModel(A, B)
        d = discretize(m, 0.1)
        outputs = [discretize_cost(m, QuadraticCost.from_output(E, F), 0.1).factor() for E, F in outputs]
        A, B = d.A, d.B
    data = lmp.lm_data(A, B, outputs, x0, discrete=discrete)
    grid = metzler_grid(2, discrete=discrete, step=0.5, max=None if discrete else 2.0)
    for pr in lmp.build_all(data, formulation=formulation):
        # the tabulation fixes cvxpy's sparsity pattern with explicit zeros (keep_zeros), which
        # decides Clarabel's chordal decomposition; from then on problem.solve passes the same data
        pr.prepare()
        aff = pr.compiled._direct
        for Pi in grid.points:
            vals = pr.parameter_values(Pi)
            for name, v in vals.items():
                pr.parameters[name].value = v
            ref, _, _ = pr.problem.get_problem_data(bridge.SOLVER)
            theta = np.concatenate([np.ravel(vals[name], order="F") for name in aff.names])
            A_direct = sp.csc_array((aff.a0 + aff.a1 @ theta, aff.indices, aff.indptr), shape=aff.shape)
            A_ref = sp.csc_array(ref[cp.settings.A])
            assert A_direct.nnz == A_ref.nnz
            assert abs(A_direct - A_ref).max() <= 1e-15 * abs(A_ref).max()
            np.testing.assert_allclose(aff.b0 + aff.b1 @ theta, ref[cp.settings.B], rtol=0, atol=1e-15)
            np.testing.assert_allclose(aff.c0 + aff.c1 @ theta, ref[cp.settings.C], rtol=0, atol=1e-15)
            a = pr.solve(Pi, extract=True, path="cvxpy", **gridmod.GRID_SOLVER_OPTIONS)
            b = pr.solve(Pi, extract=True, **gridmod.GRID_SOLVER_OPTIONS)
            assert b.path == "direct" and a.status == b.status
            if a.feasible:
                # an interior-point solve can amplify the roundoff to ~1e-9 of the optimum
                assert b.cost == pytest.approx(a.cost, rel=1e-8, abs=0)
                if discrete:
                    for Ma, Mb in zip(a.S + a.Y, b.S + b.Y):
                        np.testing.assert_allclose(Mb, Ma, rtol=1e-6, atol=1e-9 * np.abs(Ma).max())


def test_options_go_through_cvxpys_own_parser_and_status_map():
    """Clarabel settings, cvxpy's accept_unknown (which the old copied path refused, on the cvxpy
    versions that have it) and a solver that stops early: the same outcome as problem.solve, as a
    status, not an exception."""
    from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL

    prob, par, X = _tiny_sdp()
    cpb = bridge.CompiledProblem(prob, par, [X])
    values = {"a": np.array([[2.0, 1.0], [1.0, 2.0]]), "c": 1.0}
    opts = {"tol_gap_rel": 1e-9, **({"accept_unknown": True} if hasattr(CLARABEL, "ACCEPT_UNKNOWN") else {})}
    a = cpb.solve(values, options=opts)
    b = cpb.solve(values, options=opts, path="cvxpy")
    assert a.status == b.status == cp.OPTIMAL and a.value == pytest.approx(b.value, rel=1e-9)
    stopped = cpb.solve(values, options={"max_iter": 1})
    assert stopped.status == cp.USER_LIMIT and stopped.value is None and stopped.detail == "MaxIterations"
    assert cpb.solve(values, options={"max_iter": 1}, path="cvxpy").status == cp.USER_LIMIT
    with pytest.raises(TypeError, match="unrecognized solver setting"):
        cpb.solve(values, options={"no_such_setting": 1})


def test_a_failed_solve_is_an_unresolved_point():
    """An iteration limit certifies nothing: the point is "unresolved", not "infeasible"."""
    rng = np.random.default_rng(1)
    A, B = random_plant(rng, 2, 1)
    data = lmp.lm_data(A, B, [(np.eye(2), np.ones((2, 1))), (np.eye(2), np.zeros((2, 1)))], np.ones(2),
                       discrete=True)
    pr = lmp.build(data, objective_mode=0)
    sol = pr.solve(np.eye(2), extract=True, max_iter=1)
    assert sol.status == lmp.UNRESOLVED and sol.cost is None and "MaxIterations" in sol.detail
    out = gridmod.solve_point(data, "compact", pr, np.eye(2), {"max_iter": 1})
    assert not out.accepted and out.solves == 1


def test_fallback_is_visible(monkeypatch):
    """A compiled layout the direct path does not know: problem.solve, with a warning once, the reason
    on the problem, in the grid result and in the artifact's extra entry."""
    def broken(cpb):
        raise bridge.LayoutError("layout")

    monkeypatch.setattr(bridge._AffineData, "of", classmethod(lambda cls, cpb: broken(cpb)))
    monkeypatch.setattr(bridge, "_ANNOUNCED", set())
    rng = np.random.default_rng(2)
    A, B = random_plant(rng, 2, 1)
    data = lmp.lm_data(A, B, [(np.eye(2), np.ones((2, 1))), (np.eye(2), 0.5 * np.ones((2, 1)))], np.ones(2),
                       discrete=True)
    pr = lmp.build(data, objective_mode=0)
    with pytest.warns(bridge.BridgeFallbackWarning, match="LayoutError: layout"):
        pr.prepare()
    assert pr.path == "cvxpy" and pr.fallback_reason == "LayoutError: layout"
    a = pr.solve(np.eye(2))
    b = lmp.build(data, objective_mode=0).solve(np.eye(2), path="cvxpy")
    assert a.path == "cvxpy" and a.status == b.status and a.cost == pytest.approx(b.cost, rel=1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("error", bridge.BridgeFallbackWarning)  # announced once per process
        gridmod._PROBLEMS.clear()
        res = gridmod.solve_grid(data, metzler_grid(2, discrete=True, step=1.0), execution=Execution(jobs=1))
    assert res.solver_path == "cvxpy (LayoutError: layout)"


def test_direct_path_is_taken_and_recorded():
    rng = np.random.default_rng(2)
    A, B = random_plant(rng, 2, 1)
    data = lmp.lm_data(A, B, [(np.eye(2), np.ones((2, 1))), (np.eye(2), 0.5 * np.ones((2, 1)))], np.ones(2),
                       discrete=True)
    gridmod._PROBLEMS.clear()
    res = gridmod.solve_grid(data, metzler_grid(2, discrete=True, step=1.0), execution=Execution(jobs=1))
    assert res.solver_path == "direct"


def test_the_problems_layer_names_the_same_solve_paths_as_the_bridge():
    """lyapunov_metzler keeps its own copy of PATHS so that importing it does not import cvxpy."""
    from synth.problems import cvxpy_bridge, lyapunov_metzler

    assert lyapunov_metzler.PATHS == cvxpy_bridge.PATHS
