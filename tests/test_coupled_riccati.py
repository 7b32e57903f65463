"""Coupled Riccati equations of the Lyapunov-Metzler conditions (synth.problems.coupled_riccati).

Reference values:

* IP02 discrete (seed 002 section 3.3, T = 0.1 s, step 0.1): guaranteed cost
  0.0619 printed; 0.0619132 from this project's SDP grid; 0.061913 from the
  coupled Riccati equations at (p, q) = (0, 0).
* IP02 continuous (``plants/ip02-continuous-h2.toml``): values measured in
  this project's issue on the Riccati route: 0.071788 at (p, q) = (3, 0), where
  mode 2 is decoupled and its optimum is its own single-mode CARE cost (computed
  here with scipy as well), and 0.068340 at (10, 10).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import scipy.linalg
from conftest import IP02_A, IP02_B, IP02_E1, IP02_E2, IP02_F1, IP02_F2, IP02_X0
from hypothesis import given, settings
from hypothesis import strategies as st

from synth import tolerances
from synth.errors import ArgumentError
from synth.linear import LinearModel
from synth.problems import coupled_riccati as cr
from synth.problems import lyapunov_metzler as lmp
from synth.problems.lmi_check import check_lm_h2_lmi
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.synthesis import grid as gridmod
from synth.synthesis import metzler

#: Riccati against the SDP of the same conditions (same margin): interior-point accuracy.
SDP_RTOL = 1e-4
#: Riccati against a closed-form single-mode Riccati solution: both exact.
CLOSED_FORM_RTOL = 1e-9
#: Printed reference values with 5-6 significant digits.
REF_RTOL = 1e-5
T_SAMPLE = 0.1
#: Mode 2 of plants/ip02-continuous-h2.toml (well posed in continuous time: F'F > 0).
IP02C_E2 = np.array([[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
IP02C_F2 = np.array([[0.0], [0.0], [0.02]])


def continuous_margin(A) -> float:
    """The SDP's continuous-time margin convention (synth.problems.lyapunov_metzler.LMData.margin)."""
    As = A if isinstance(A, (list, tuple)) else [A]
    return lmp.MARGIN * max(1.0, max(float(np.linalg.norm(a, 2)) for a in As))


@pytest.fixture(scope="module")
def ip02d():
    """IP02 sampled at T = 0.1 s with the factors of the two sampled costs."""
    model = LinearModel(IP02_A, IP02_B)
    dm = discretize(model, T_SAMPLE)
    costs = [discretize_cost(model, QuadraticCost.from_output(E, F), T_SAMPLE) for E, F in
             ((IP02_E1, IP02_F1), (IP02_E2, IP02_F2))]
    factors = [c.factor() for c in costs]
    prob = cr.coupled_riccati_problem(dm.A, dm.B, [f[0] for f in factors], [f[1] for f in factors], modes=2,
                                      discrete=True, margin=lmp.MARGIN)
    return dm, costs, factors, prob


@pytest.fixture(scope="module")
def ip02c():
    outputs = [(IP02_E1, IP02_F1), (IP02C_E2, IP02C_F2)]
    prob = cr.coupled_riccati_problem(IP02_A, IP02_B, [o[0] for o in outputs], [o[1] for o in outputs],
                                      modes=2, discrete=False, margin=continuous_margin(IP02_A))
    return outputs, prob


def single_mode_are(A, B, E, F, *, discrete: bool):
    Q, R, S = E.T @ E, F.T @ F, E.T @ F
    try:
        if discrete:
            return scipy.linalg.solve_discrete_are(A, B, Q, R, s=S)
        return scipy.linalg.solve_continuous_are(A, B, Q, R, s=S)
    except (np.linalg.LinAlgError, ValueError):
        return None


def sdp_mode_costs(A, B, outputs, x0, points, *, discrete: bool):
    """The SDP path at each Pi: per-mode optimal values (nan where not certified) and the margin.

    Each mode solved in the coordinates of its single-mode Riccati solution, as
    :func:`synth.synthesis.lm_h2.lm_h2` does.
    """
    As = A if isinstance(A, list) else [A] * len(outputs)
    Bs = B if isinstance(B, list) else [B] * len(outputs)
    bal = [single_mode_are(a, b, E, F, discrete=discrete) for a, b, (E, F) in zip(As, Bs, outputs)]
    # Balancing needs positive definite references; a singular one is left to the others' mean.
    bal = [b if b is not None and np.linalg.eigvalsh(b).min() > 1e-9 * np.abs(b).max() else None
           for b in bal]
    bal = bal if any(b is not None for b in bal) else None
    data = lmp.lm_data(np.array(As), np.array(Bs), outputs, x0, discrete=discrete, balance=bal)
    probs, _ = gridmod.compiled_problems(data, "compact")
    out = []
    for Pi in points:
        row = []
        for pr in probs:
            res = gridmod.solve_point(data, "compact", pr, np.asarray(Pi, float))
            row.append(res.solution.cost if res.accepted else math.nan)
        out.append(row)
    return np.array(out), data.margin


# --- IP02, discrete (seed 002 section 3.3) --------------------------------------------------


def test_ip02_discrete_best_point(ip02d):
    """(p, q) = (0, 0): guaranteed cost 0.061913 (the SDP grid: 0.0619132; printed 0.0619)."""
    _, _, _, prob = ip02d
    r = prob.solve(metzler.pi_matrix(0.0, 0.0, discrete=True), x0=IP02_X0)
    assert r.status == "feasible" and r.reason == "converged"
    assert r.guaranteed == pytest.approx(0.061913, rel=REF_RTOL)
    assert r.objective_mode == 1
    assert r.residual < 1e-12
    assert 0 < r.spectral_radius < 1 - lmp.MARGIN
    assert len(r.K) == 2 and r.K[0].shape == (1, 4)
    assert r.guaranteed == pytest.approx(min(r.costs)) and np.all(np.isfinite(r.costs))


def test_ip02_discrete_grid(ip02d):
    """All 121 points of the 11 x 11 grid are feasible (as on the SDP grid); the best is (0, 0)."""
    _, _, _, prob = ip02d
    grid = metzler.metzler_grid(2, discrete=True, step=0.1)
    cold = prob.sweep(grid.points, x0=IP02_X0, warm_start=False)
    warm = prob.sweep(grid.points, x0=IP02_X0)
    assert all(r.status == "feasible" for r in cold + warm)
    g_cold = np.array([r.guaranteed for r in cold])
    g_warm = np.array([r.guaranteed for r in warm])
    np.testing.assert_allclose(g_warm, g_cold, rtol=1e-10)
    assert int(np.argmin(g_cold)) == 0
    assert sum(r.iterations for r in warm) < sum(r.iterations for r in cold)


def test_ip02_discrete_agrees_with_sdp(ip02d):
    """Both objective modes at a handful of grid points: the SDP's optimum to 1e-4 (same margin)."""
    dm, _, factors, prob = ip02d
    pq = [(0.0, 0.0), (0.3, 0.6), (0.6, 0.0), (1.0, 1.0), (0.9, 0.2)]
    points = [metzler.pi_matrix(p, q, discrete=True) for p, q in pq]
    sdp, margin = sdp_mode_costs(dm.A, dm.B, factors, IP02_X0, points, discrete=True)
    assert margin == prob.margin
    ric = np.array([prob.solve(Pi, x0=IP02_X0).costs for Pi in points])
    assert np.all(np.isfinite(sdp))  # feasible sets coincide: every point feasible both ways
    np.testing.assert_allclose(ric, sdp, rtol=SDP_RTOL)
    # The Riccati value is the infimum: the SDP never goes below it beyond its tolerance.
    assert np.all(sdp >= ric * (1 - 1e-6))


def test_ip02_discrete_certificate_passes_the_check(ip02d):
    """With delta = MARGIN the returned (K_i, P_i) pass the P-form check, with margin ~ delta."""
    dm, _, factors, prob = ip02d
    for p, q in ((0.0, 0.0), (0.5, 0.5), (1.0, 0.0)):
        Pi = metzler.pi_matrix(p, q, discrete=True)
        r = prob.solve(Pi, x0=IP02_X0)
        chk = check_lm_h2_lmi(dm.A, dm.B, factors, r.K, r.P, Pi, discrete=True, x0=IP02_X0)
        assert chk.passed, chk.checks
        np.testing.assert_allclose(chk.lmi_margin, lmp.MARGIN, rtol=1e-3)
        assert min(chk.lyapunov_min_eig) > 0
        assert chk.guaranteed == pytest.approx(r.guaranteed, rel=1e-12)
    # Without the margin the inequalities hold with equality: the check's margin is ~0.
    r0 = cr.coupled_riccati(dm.A, dm.B, [f[0] for f in factors], [f[1] for f in factors], Pi, discrete=True,
                            x0=IP02_X0)
    chk0 = check_lm_h2_lmi(dm.A, dm.B, factors, r0.K, r0.P, Pi, discrete=True)
    assert max(abs(v) for v in chk0.lmi_margin) < 1e-9
    assert r0.guaranteed < r.guaranteed


def test_ip02_decoupled_is_single_mode_riccati(ip02d):
    """Pi = I decouples the modes: each cost is its own DARE value (seed 002 (78)-(79): 0.1074, 0.0802)."""
    dm, _, factors, _ = ip02d
    E, F = [f[0] for f in factors], [f[1] for f in factors]
    r = cr.coupled_riccati(dm.A, dm.B, E, F, np.eye(2), discrete=True, x0=IP02_X0)
    for i in range(2):
        P = single_mode_are(dm.A, dm.B, E[i], F[i], discrete=True)
        np.testing.assert_allclose(r.P[i], P, rtol=0, atol=CLOSED_FORM_RTOL * np.abs(P).max())
    assert r.costs == pytest.approx((0.1074, 0.0802), abs=5e-5)


# --- IP02, continuous (plants/ip02-continuous-h2.toml) ----------------------------------------


def test_ip02_continuous_reference_values(ip02c):
    """(3, 0): mode 2 decoupled, its single-mode CARE cost 0.071788; (10, 10): coupled 0.068340."""
    outputs, _ = ip02c
    E, F = [o[0] for o in outputs], [o[1] for o in outputs]
    r30 = cr.coupled_riccati(IP02_A, IP02_B, E, F, metzler.pi_matrix(3, 0, discrete=False), discrete=False,
                             x0=IP02_X0)
    P2 = single_mode_are(IP02_A, IP02_B, E[1], F[1], discrete=False)
    assert r30.costs[1] == pytest.approx(float(IP02_X0 @ P2 @ IP02_X0), rel=CLOSED_FORM_RTOL)
    assert r30.costs[1] == pytest.approx(0.071788, rel=REF_RTOL)
    r10 = cr.coupled_riccati(IP02_A, IP02_B, E, F, metzler.pi_matrix(10, 10, discrete=False),
                             discrete=False, x0=IP02_X0)
    assert r10.status == "feasible"
    assert r10.guaranteed == pytest.approx(0.068340, rel=REF_RTOL)
    assert r10.spectral_radius < 0


def test_ip02_continuous_agrees_with_sdp_and_check(ip02c):
    """Same margin as the SDP (MARGIN * max(1, ||A||)): equal optima, and the design passes the check."""
    outputs, prob = ip02c
    points = [metzler.pi_matrix(p, q, discrete=False) for p, q in ((3, 0), (10, 10), (0, 0), (4, 7))]
    sdp, margin = sdp_mode_costs(IP02_A, IP02_B, outputs, IP02_X0, points, discrete=False)
    assert margin == pytest.approx(prob.margin, rel=1e-15)
    for Pi, row in zip(points, sdp):
        r = prob.solve(Pi, x0=IP02_X0)
        np.testing.assert_allclose(r.costs, row, rtol=SDP_RTOL)
        assert np.all(row >= np.array(r.costs) * (1 - 1e-6))
        chk = check_lm_h2_lmi(IP02_A, IP02_B, outputs, r.K, r.P, Pi, discrete=False, x0=IP02_X0)
        assert chk.passed, chk.checks
        np.testing.assert_allclose(chk.lmi_margin, prob.margin, rtol=1e-3)


def test_ip02_continuous_grid(ip02c):
    """The continuous grid (max 10, step 1): every point feasible, warm and cold starts agree."""
    _, prob = ip02c
    grid = metzler.metzler_grid(2, discrete=False, step=1.0, max=10.0)
    warm = prob.sweep(grid.points, x0=IP02_X0)
    cold = prob.sweep(grid.points[::7], x0=IP02_X0, warm_start=False)
    assert all(r.status == "feasible" for r in warm + cold)
    np.testing.assert_allclose([r.guaranteed for r in warm[::7]], [r.guaranteed for r in cold], rtol=1e-9)


# --- decoupled cases: closed forms ------------------------------------------------------------


def random_outputs(rng, n: int, m: int, modes: int):
    outs = []
    for _ in range(modes):
        p = int(rng.integers(1, n + 1))
        E = rng.standard_normal((p, n))
        F = np.vstack([rng.standard_normal((p, m)) * 0.1, np.eye(m) * rng.uniform(0.2, 1.0)])
        outs.append((np.vstack([E, np.zeros((m, n))]), F))
    return outs


def random_plant(rng, n: int, m: int, *, discrete: bool):
    A = rng.standard_normal((n, n))
    if discrete:
        A *= 1.1 / max(abs(np.linalg.eigvals(A)))  # mildly unstable
    return A, rng.standard_normal((n, m))


@pytest.mark.parametrize("discrete", [True, False])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_decoupled_equals_single_mode_are(seed, discrete):
    """Pi = I (discrete) / Pi = 0 (continuous): P_i is the single-mode ARE solution (cross term s = N)."""
    rng = np.random.default_rng(seed)
    n, m, N = 2 + seed, 1 + seed % 2, 2 + seed % 2
    As = [random_plant(rng, n, m, discrete=discrete) for _ in range(N)]
    outs = random_outputs(rng, n, m, N)
    Pi = np.eye(N) if discrete else np.zeros((N, N))
    r = cr.coupled_riccati([a for a, _ in As], [b for _, b in As], [o[0] for o in outs],
                           [o[1] for o in outs], Pi, discrete=discrete)
    assert r.status == "feasible"
    for i in range(N):
        P = single_mode_are(As[i][0], As[i][1], *outs[i], discrete=discrete)
        np.testing.assert_allclose(r.P[i], P, rtol=0, atol=CLOSED_FORM_RTOL * np.abs(P).max())


# --- seeded random plants against the SDP -----------------------------------------------------

RANDOM_CASES = [
    # (seed, n, m, modes, discrete, per-mode plants)
    (11, 2, 1, 2, True, False),
    (12, 3, 2, 3, True, False),
    (13, 5, 1, 2, True, True),
    (14, 6, 1, 2, True, False),
    (15, 2, 1, 3, False, False),
    (16, 3, 1, 2, False, True),
    (17, 5, 2, 2, False, False),
    (18, 4, 1, 3, False, False),
]


def random_metzler(rng, N: int, *, discrete: bool) -> np.ndarray:
    if discrete:
        return rng.dirichlet(np.full(N, 0.7), size=N).T
    P = rng.uniform(0.0, 3.0, (N, N)) * (rng.uniform(size=(N, N)) < 0.7)
    np.fill_diagonal(P, 0.0)
    np.fill_diagonal(P, -P.sum(axis=0))
    return P


@pytest.mark.parametrize("seed,n,m,modes,discrete,per_mode", RANDOM_CASES)
def test_random_plants_agree_with_sdp(seed, n, m, modes, discrete, per_mode):
    """Wherever the SDP certifies a point: Riccati cost <= SDP cost (1 + 1e-4), never below it beyond
    the solver's tolerance, and the Riccati design passes the P-form check with the margin."""
    rng = np.random.default_rng(seed)
    plants = [random_plant(rng, n, m, discrete=discrete) for _ in range(modes if per_mode else 1)]
    A = [p[0] for p in plants] if per_mode else plants[0][0]
    B = [p[1] for p in plants] if per_mode else plants[0][1]
    outs = random_outputs(rng, n, m, modes)
    x0 = rng.standard_normal(n)
    points = [random_metzler(rng, modes, discrete=discrete) for _ in range(2)]
    sdp, margin = sdp_mode_costs(A, B, outs, x0, points, discrete=discrete)
    prob = cr.coupled_riccati_problem(A, B, [o[0] for o in outs], [o[1] for o in outs], modes=modes,
                                      discrete=discrete, margin=margin)
    for Pi, row in zip(points, sdp):
        r = prob.solve(Pi, x0=x0)
        assert r.status == "feasible", r.reason
        ok = np.isfinite(row)
        assert ok.any()
        costs = np.array(r.costs)
        assert np.all(costs[ok] <= row[ok] * (1 + SDP_RTOL))
        assert np.all(row[ok] >= costs[ok] * (1 - 1e-5))
        chk = check_lm_h2_lmi(np.array(A), np.array(B), outs, r.K, r.P, Pi, discrete=discrete, x0=x0)
        assert chk.passed, chk.checks
        assert min(chk.lyapunov_min_eig) > 0


@st.composite
def switched_problem(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    n = draw(st.integers(2, 6))
    modes = draw(st.integers(2, 3))
    discrete = draw(st.booleans())
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 3))
    A, B = random_plant(rng, n, m, discrete=discrete)
    outs = random_outputs(rng, n, m, modes)
    return A, B, outs, rng.standard_normal(n), random_metzler(rng, modes, discrete=discrete), discrete, rng


@settings(max_examples=10, deadline=None)
@given(switched_problem())
def test_property_minimal_certified_and_not_below_sdp(case):
    """Random controllable plants are feasible at every Pi; the design passes the check; P+ is below
    the closed-loop solution of any other stabilizing gains (it is the infimum); for small plants the
    SDP at that Pi does not go below it."""
    A, B, outs, x0, Pi, discrete, rng = case
    margin = lmp.MARGIN if discrete else continuous_margin(A)
    N = len(outs)
    prob = cr.coupled_riccati_problem(A, B, [o[0] for o in outs], [o[1] for o in outs], modes=N,
                                      discrete=discrete, margin=margin)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = prob.solve(Pi, x0=x0)
    assert r.status == "feasible", r.reason
    # The P-form check evaluates M_i from terms of size ||P|| ||Acl||; with gains of 1e4 and
    # cond(P_i) of 1e8 (a few draws) double precision cannot resolve delta lambda_min(P_i) there,
    # for any P, so such draws only check the cost properties below.
    if max(np.linalg.cond(P) for P in r.P) < 1e6:
        chk = check_lm_h2_lmi(A, B, outs, r.K, r.P, Pi, discrete=discrete)
        assert chk.passed, chk.checks
    # Other gains: perturbed optimal ones, kept if they still stabilize (warm start = one Stein solve).
    for _ in range(2):
        K = [k + 0.05 * np.abs(k).max() * rng.standard_normal(k.shape) for k in r.K]
        other = cr.coupled_riccati(A, B, [o[0] for o in outs], [o[1] for o in outs], Pi, discrete=discrete,
                                   margin=margin, start=K, max_newton=1, x0=x0)
        # One Newton step from K: its first iterate is the closed-loop solution at K, which dominates P+.
        assert all(c >= g * (1 - 1e-9) for c, g in zip(other.costs or r.costs, r.costs))
    if A.shape[0] <= 3:
        sdp, _ = sdp_mode_costs(A, B, outs, x0, [Pi], discrete=discrete)
        ok = np.isfinite(sdp[0])
        assert np.all(sdp[0][ok] >= np.array(r.costs)[ok] * (1 - 1e-5))
        assert np.all(sdp[0][ok] <= np.array(r.costs)[ok] * (1 + SDP_RTOL))


def test_unobserved_unstable_mode_gives_the_stabilizing_solution():
    """The costs do not see the unstable eigenvalue 2 (E_i x = x_2 only): the value iteration from 0
    converges to the minimal solution, whose gains leave it unstable (cost 0 from e_1).  The SDP's
    infimum is the stabilizing solution: reached by the regularized restart, equal to scipy's
    stabilizing DARE at Pi = I and to the SDP elsewhere."""
    A = np.diag([2.0, 0.5])
    B = np.array([[1.0], [1.0]])
    outs = [(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])),
            (np.array([[0.0, 2.0], [0.0, 0.0]]), np.array([[0.0], [0.5]]))]
    x0 = np.array([1.0, 0.0])
    E, F = [o[0] for o in outs], [o[1] for o in outs]
    # A common plant: Newton starts from a common stabilizing gain (no value iteration at all).
    r = cr.coupled_riccati(A, B, E, F, np.eye(2), discrete=True, x0=x0)
    assert r.status == "feasible" and r.iterations == r.newton_iterations
    for i in range(2):
        P = single_mode_are(A, B, E[i], F[i], discrete=True)
        np.testing.assert_allclose(r.P[i], P, rtol=CLOSED_FORM_RTOL)
    # Per-mode inputs (no common gain): the value iteration's minimal solution is not stabilizing,
    # the regularized restart reaches the stabilizing one.
    Bs = [B, np.array([[1.0], [2.0]])]
    r = cr.coupled_riccati(A, Bs, E, F, np.eye(2), discrete=True, x0=x0)
    assert r.status == "feasible" and "regularized start" in r.reason
    for i in range(2):
        P = single_mode_are(A, Bs[i], E[i], F[i], discrete=True)
        np.testing.assert_allclose(r.P[i], P, rtol=CLOSED_FORM_RTOL)
    Pi = np.array([[0.3, 0.6], [0.7, 0.4]])
    sdp, margin = sdp_mode_costs(A, B, outs, x0, [Pi], discrete=True)
    rm = cr.coupled_riccati(A, B, E, F, Pi, discrete=True, margin=margin, x0=x0)
    np.testing.assert_allclose(rm.costs, sdp[0], rtol=SDP_RTOL)


def test_zero_cost_mode_and_strict_certificate():
    """Mode 2 stays in mode 2 (pi_22 = 1) and its gain makes z_2 = 0 while stabilizing: P_2 = 0 is the
    infimum, which the SDP only approaches (2e-7).  P_2 is singular, so the P-form check fails on
    P_2 > 0; strict_lyapunov adds slack and passes it, at a cost of order eps."""
    A = np.diag([1.5, 0.5])
    B = [np.array([[0.0], [1.0]]), np.array([[1.0], [0.0]])]
    outs = [(np.eye(2), np.zeros((2, 1))), (np.array([[1.0, 1.0]]), np.array([[1.0]]))]
    Pi = metzler.pi_matrix(0.2, 1.0, discrete=True)
    x0 = np.ones(2)
    sdp, margin = sdp_mode_costs(A, B, outs, x0, [Pi], discrete=True)
    r = cr.coupled_riccati(A, B, [o[0] for o in outs], [o[1] for o in outs], Pi, discrete=True,
                           margin=margin, x0=x0)
    assert r.status == "feasible"
    assert abs(r.costs[1]) <= 1e-12 and 0 < sdp[0][1] < 1e-6
    assert r.costs[0] == pytest.approx(sdp[0][0], rel=SDP_RTOL)
    chk = check_lm_h2_lmi([A, A], B, outs, r.K, r.P, Pi, discrete=True)
    assert not chk.passed and chk.lyapunov_min_eig[1] == pytest.approx(0.0, abs=1e-12)
    P = r.strict_lyapunov(1e-9)
    chk = check_lm_h2_lmi([A, A], B, outs, r.K, P, Pi, discrete=True, x0=x0)
    assert chk.passed, chk.checks
    assert 0 < chk.guaranteed < 1e-6


# --- infeasibility ----------------------------------------------------------------------------


def test_necessary_condition_certificate():
    """An uncontrollable eigenvalue 1.5 in mode 1: infeasible exactly when pi_11 |lambda|^2 >= 1 - margin;
    the SDP agrees on both sides of the threshold (pi_11 = 4/9)."""
    A = np.diag([1.5, 0.5])
    B = [np.array([[0.0], [1.0]]), np.array([[1.0], [0.0]])]
    outs = [(np.eye(2), np.zeros((2, 1))), (np.array([[1.0, 1.0]]), np.array([[1.0]]))]
    x0 = np.array([1.0, 1.0])
    points = [metzler.pi_matrix(p, 0.5, discrete=True) for p in (0.5, 0.4)]
    sdp, margin = sdp_mode_costs(A, B, outs, x0, points, discrete=True)
    prob = cr.coupled_riccati_problem(A, B, [o[0] for o in outs], [o[1] for o in outs], discrete=True,
                                      margin=margin)
    bad = prob.solve(points[0], x0=x0)
    assert bad.status == "infeasible"
    assert "necessary condition fails: mode 1" in bad.reason and "uncontrollable eigenvalue" in bad.reason
    assert bad.iterations == 0 and bad.P == () and bad.guaranteed is None
    assert np.all(np.isnan(sdp[0]))
    good = prob.solve(points[1], x0=x0)
    assert good.status == "feasible"
    np.testing.assert_allclose(good.costs, sdp[1], rtol=SDP_RTOL)
    # The same test without a solve: the screen the Metzler search applies to its candidates.
    assert prob.necessary_condition(points[0]) == bad.reason
    assert prob.necessary_condition(points[1]) is None
    assert not prob.common_plant


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 6), modes=st.sampled_from([2, 3]), discrete=st.booleans(),
       decades=st.sampled_from([0.0, 1.5, 3.0]))
def test_common_plant_is_feasible_at_every_pi_by_newton_alone(seed, n, modes, discrete, decades):
    """One plant shared by the modes (the lm-h2 design): a gain common to the modes stabilizes the
    coupled loop at every Metzler matrix (rho = rho(Acl)^2, module docstring), so each random Pi is
    "feasible" from the cold start with Newton steps only (no value iteration), on unstable plants
    in coordinates scaled over up to six decades; the certificate verifies and the costs are the
    infimum (no feasible P below: the residual is at the rounding level)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    if discrete:
        A *= rng.uniform(1.05, 2.0) / max(abs(np.linalg.eigvals(A)))
    else:
        A -= (np.linalg.eigvals(A).real.max() - rng.uniform(0.1, 1.0)) * np.eye(n)
    B = rng.standard_normal((n, 1))
    d = 10 ** rng.uniform(-decades / 2, decades / 2, n)
    A, B = d[:, None] * A / d, d[:, None] * B
    outs = random_outputs(rng, n, 1, modes)
    outs = [(E / d, F) for E, F in outs]
    prob = cr.coupled_riccati_problem(A, B, [o[0] for o in outs], [o[1] for o in outs], modes=modes,
                                      discrete=discrete, margin=lmp.MARGIN)
    assert prob.common_plant and prob._common
    if discrete:
        Pi = rng.dirichlet(np.full(modes, 0.5), size=modes).T
    else:
        Pi = rng.uniform(0.0, 5.0, (modes, modes))
        np.fill_diagonal(Pi, 0.0)
        np.fill_diagonal(Pi, -Pi.sum(axis=0))
    x0 = d * rng.standard_normal(n)
    r = prob.solve(Pi, x0=x0)
    assert r.status == "feasible", r.reason
    # Newton alone (no value iteration); usually under 30 steps, 50 seen on a badly conditioned draw
    assert r.iterations == r.newton_iterations <= 100
    assert r.residual <= tolerances.RICCATI_RESIDUAL
    assert r.spectral_radius < (1.0 - prob.margin if discrete else -prob.margin)


@pytest.mark.parametrize("discrete", [True, False])
def test_shared_uncontrollable_eigenvalue(discrete):
    """A common (A, B) with an unstable uncontrollable eigenvalue that each mode alone tolerates at this
    Pi (pi_ii |lambda|^2 < 1; Re lambda + pi_ii/2 < 0) is still infeasible: every mode leaks into one
    that cannot damp it either (the Perron root of |lambda|^2 Pi' is |lambda|^2; the spectral abscissa
    of 2 Re lambda I + Pi' is 2 Re lambda).  The SDP agrees."""
    lam = 1.05 if discrete else 0.2
    A = np.diag([lam, 0.5 if discrete else -0.5])
    B = np.array([[0.0], [1.0]])
    outs = [(np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])),
            (np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]))]
    Pi = metzler.pi_matrix(0.5, 0.5, discrete=True) if discrete else \
        metzler.pi_matrix(1.0, 1.0, discrete=False)
    r = cr.coupled_riccati(A, B, [o[0] for o in outs], [o[1] for o in outs], Pi, discrete=discrete,
                           margin=lmp.MARGIN if discrete else continuous_margin(A))
    assert r.status == "infeasible"
    assert "modes 1, 2 share the uncontrollable eigenvalue" in r.reason
    sdp, _ = sdp_mode_costs(A, B, outs, np.ones(2), [Pi], discrete=discrete)
    assert np.all(np.isnan(sdp))


def nilpotent_switching(a: float):
    """Two nilpotent modes without input whose alternation has rho(L) = 4 a^2 (Pi = [[0, 1], [1, 0]])."""
    return [a * np.array([[0.0, 2.0], [0.0, 0.0]]), a * np.array([[0.0, 0.0], [2.0, 0.0]])]


def useless_input_switching(a: float):
    """Mode 1's input acts on x_2 only, which mode 1 does not propagate; the cycle grows by 4 a^2."""
    A = [np.array([[0.0, 2 * a], [0.0, 0.0]]), np.array([[0.0, 0.0], [2 * a, 0.0]])]
    B = [np.array([[0.0], [1.0]]), None]
    E = [np.vstack([np.eye(2), np.zeros((1, 2))]), np.eye(2)]
    F = [np.array([[0.0], [0.0], [1.0]]), None]
    return A, B, E, F


def test_switching_only_is_decided_by_the_spectral_radius():
    """No mode has an input: the closed loop is fixed, and rho(L) = 4 a^2 decides exactly (a = 0.6:
    1.44, infeasible; a = 0.4: 0.64, feasible).  The SDP agrees (B = 0, F = 0 there)."""
    Pi = np.array([[0.0, 1.0], [1.0, 0.0]])
    E = [np.eye(2), np.eye(2)]
    r = cr.coupled_riccati(nilpotent_switching(0.6), None, E, None, Pi, discrete=True)
    assert r.status == "infeasible" and "spectral radius 1.44 >= 1" in r.reason and r.iterations == 0
    outs = [(np.eye(2), np.zeros((2, 1)))] * 2
    sdp, _ = sdp_mode_costs(nilpotent_switching(0.6), [np.zeros((2, 1))] * 2, outs, np.ones(2), [Pi],
                            discrete=True)
    assert np.all(np.isnan(sdp))
    ok = cr.coupled_riccati(nilpotent_switching(0.4), None, E, None, Pi, discrete=True, x0=[1.0, 1.0])
    assert ok.status == "feasible"
    assert ok.spectral_radius == pytest.approx(0.64, rel=1e-12)


def test_cone_certificate_discrete():
    """Mode 1 has an input, but it only acts on x_2, which mode 1 does not propagate: the alternation
    x_2 -> 2a x_1 (mode 1) -> 2a x_2 (mode 2) grows by 4 a^2 = 1.44 per cycle whatever the gain.  No
    uncontrollable eigenvalue shows it (mode 1 is controllable, mode 2 nilpotent): the value iteration
    diverges and the cone certificate proves it; checked independently (Z >= 0 and, for every K,
    L_K(Z) >= R0(Z) >= c Z with c > 1), and the SDP agrees."""
    A, B, E, F = useless_input_switching(0.6)
    Pi = np.array([[0.0, 1.0], [1.0, 0.0]])
    r = cr.coupled_riccati(A, B, E, F, Pi, discrete=True)
    assert r.status == "infeasible", r.reason
    assert r.reason.startswith("diverged: the value iteration grows") and "cone certificate" in r.reason
    Z = r.certificate
    assert all(np.linalg.eigvalsh(z).min() >= -1e-12 for z in Z)
    # min_K Acl_1' X_1 Acl_1 with Acl_1 = A_1 - B_1 K: the input only moves row 2 of Acl_1.
    X = [sum(Pi[j, i] * Z[j] for j in range(2)) for i in range(2)]
    rng = np.random.default_rng(0)
    for _ in range(5):
        K1 = 10 * rng.standard_normal((1, 2))
        LZ = [(A[0] - B[0] @ K1).T @ X[0] @ (A[0] - B[0] @ K1), A[1].T @ X[1] @ A[1]]
        assert min(np.linalg.eigvalsh(LZ[i] - 1.2 * Z[i]).min() for i in range(2)) >= -1e-12
    outs = [(E[0], F[0]), (E[1], np.zeros((2, 1)))]
    sdp, _ = sdp_mode_costs(A, [B[0], np.zeros((2, 1))], outs, np.ones(2), [Pi], discrete=True)
    assert np.all(np.isnan(sdp))


def test_boundary_is_unresolved_not_feasible():
    """At the boundary (a = 0.5: the cycle neither grows nor decays whatever the gain) nothing can be
    proven by the iteration: "unresolved", with no design and no warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = cr.coupled_riccati(*useless_input_switching(0.5), np.array([[0.0, 1.0], [1.0, 0.0]]),
                               discrete=True, x0=[1.0, 0.0])
    assert r.status == "unresolved"
    assert "boundary" in r.reason
    assert r.P == () and r.costs is None and r.guaranteed is None and math.isnan(r.residual)


def test_cone_certificate_continuous():
    """Two stable modes whose fast switching is unstable (their average has eigenvalue +1), each with
    an input column that does nothing (B_i = 0, weighted): the Gauss-Seidel iteration diverges and a
    dual certificate proves it; the SDP agrees."""
    A = [np.array([[-1.0, 4.0], [0.0, -1.0]]), np.array([[-1.0, 0.0], [4.0, -1.0]])]
    Pi = metzler.pi_matrix(1.0, 1.0, discrete=False)
    Ew = np.vstack([np.eye(2), np.zeros((1, 2))])
    Fw = np.array([[0.0], [0.0], [1.0]])
    r = cr.coupled_riccati(A, np.zeros((2, 1)), [Ew] * 2, [Fw] * 2, Pi, discrete=False)
    assert r.status == "infeasible"
    assert "cone certificate" in r.reason
    Z = r.certificate
    LZ = [A[i].T @ Z[i] + Z[i] @ A[i] + sum(Pi[j, i] * Z[j] for j in range(2)) for i in range(2)]
    assert all(np.linalg.eigvalsh(z).min() >= -1e-12 for z in Z)
    assert all(np.linalg.eigvalsh(lz).min() >= -1e-10 for lz in LZ)
    sdp, _ = sdp_mode_costs(A, [np.zeros((2, 1))] * 2, [(Ew, Fw)] * 2, np.ones(2), [Pi], discrete=False)
    assert np.all(np.isnan(sdp))
    r_free = cr.coupled_riccati(A, None, [np.eye(2)] * 2, None, Pi, discrete=False)
    assert r_free.status == "infeasible" and "spectral abscissa" in r_free.reason
    # Without switching (Pi = 0) each stable mode has its Lyapunov cost.
    r0 = cr.coupled_riccati(A, None, [np.eye(2)] * 2, None, np.zeros((2, 2)), discrete=False, x0=[1.0, 0.0])
    P = scipy.linalg.solve_continuous_lyapunov(A[0].T, -np.eye(2))
    assert r0.costs[0] == pytest.approx(P[0, 0], rel=CLOSED_FORM_RTOL)


# --- gradients --------------------------------------------------------------------------------


def central(prob, Pi, D, k: int, x0, h: float) -> float:
    """Central difference of x0' P_k x0 along dPi = D."""
    return (prob.solve(Pi + h * D, x0=x0).costs[k] - prob.solve(Pi - h * D, x0=x0).costs[k]) / (2 * h)


def test_gradient_discrete_matches_finite_differences(ip02d):
    """d(x0' P_k x0)/dPi along the two grid directions of eq. (77), both objective modes."""
    _, _, _, prob = ip02d
    for p, q in ((0.3, 0.6), (0.7, 0.2)):
        Pi = metzler.pi_matrix(p, q, discrete=True)
        r = prob.solve(Pi, x0=IP02_X0)
        for k in (0, 1):
            g = r.gradient(IP02_X0, mode=k)
            assert g.mode == k and g.cost == pytest.approx(r.costs[k])
            for D in (np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([[0.0, -1.0], [0.0, 1.0]])):
                fd = central(prob, Pi, D, k, IP02_X0, 1e-5)
                assert g.directional(D) == pytest.approx(fd, rel=1e-5)


def test_gradient_three_modes_discrete():
    """N = 3, random directions keeping the column sums (the tangent space of the simplex)."""
    rng = np.random.default_rng(5)
    A, B = random_plant(rng, 3, 1, discrete=True)
    outs = random_outputs(rng, 3, 1, 3)
    x0 = rng.standard_normal(3)
    Pi = np.full((3, 3), 1 / 3)
    prob = cr.coupled_riccati_problem(A, B, [o[0] for o in outs], [o[1] for o in outs], modes=3,
                                      discrete=True, margin=lmp.MARGIN)
    r = prob.solve(Pi, x0=x0)
    g = cr.coupled_riccati_gradient(r, x0)
    assert g.mode == r.objective_mode
    for _ in range(3):
        D = rng.standard_normal((3, 3))
        D -= D.mean(axis=0)
        fd = central(prob, Pi, D, g.mode, x0, 1e-5)
        assert g.directional(D) == pytest.approx(fd, rel=1e-5)


def test_gradient_continuous_matches_finite_differences(ip02c):
    _, prob = ip02c
    rng = np.random.default_rng(3)
    Pi = metzler.pi_matrix(3.0, 2.0, discrete=False)
    r = prob.solve(Pi, x0=IP02_X0)
    for k in (0, 1):
        g = r.gradient(IP02_X0, mode=k)
        for _ in range(2):
            D = rng.standard_normal((2, 2))
            D -= D.mean(axis=0)
            fd = central(prob, Pi, D, k, IP02_X0, 1e-4)
            assert g.directional(D) == pytest.approx(fd, rel=1e-5)
    # At (3, 0) mode 2 is decoupled: its cost does not depend on mode 1's rate p.
    r30 = prob.solve(metzler.pi_matrix(3.0, 0.0, discrete=False), x0=IP02_X0)
    assert abs(r30.gradient(IP02_X0, mode=1).directional(np.array([[-1.0, 0.0], [1.0, 0.0]]))) < 1e-12


def test_gradient_needs_a_feasible_result():
    r = cr.coupled_riccati(nilpotent_switching(0.6), None, [np.eye(2)] * 2, None,
                           np.array([[0.0, 1.0], [1.0, 0.0]]), discrete=True)
    with pytest.raises(ArgumentError, match="expected a feasible result but found status 'infeasible'"):
        r.gradient(np.ones(2))


# --- modes without input, singular G ---------------------------------------------------------


@pytest.mark.parametrize("discrete", [True, False])
def test_mode_without_input(discrete):
    """Mode 2 has no input (B_2 with no columns): no gain, a Stein / Lyapunov recursion.  The SDP sees
    the same mode as an input that does nothing (B_2 = 0; in continuous time with a cost on it)."""
    rng = np.random.default_rng(8)
    n = 3
    A1, B1 = random_plant(rng, n, 1, discrete=discrete)
    A2 = rng.standard_normal((n, n))
    if discrete:
        A2 = 0.7 * A2 / max(abs(np.linalg.eigvals(A2)))
    else:
        A2 = A2 - (max(np.linalg.eigvals(A2).real) + 0.5) * np.eye(n)
    (E1, F1), (E2, _) = random_outputs(rng, n, 1, 2)
    x0 = rng.standard_normal(n)
    Pi = metzler.pi_matrix(0.6, 0.3, discrete=True) if discrete else \
        metzler.pi_matrix(1.0, 2.0, discrete=False)
    margin = lmp.MARGIN if discrete else continuous_margin([A1, A2])
    r = cr.coupled_riccati([A1, A2], [B1, None], [E1, E2], [F1, None], Pi, discrete=discrete, margin=margin,
                           x0=x0)
    assert r.status == "feasible", r.reason
    assert r.K[0].shape == (1, n) and r.K[1].shape == (0, n)
    F2 = np.zeros((E2.shape[0], 1))
    if not discrete:
        E2, F2 = np.vstack([E2, np.zeros((1, n))]), np.vstack([F2, [[1.0]]])
    outs = [(E1, F1), (E2, F2)]
    sdp, _ = sdp_mode_costs([A1, A2], [B1, np.zeros((n, 1))], outs, x0, [Pi], discrete=discrete)
    ok = np.isfinite(sdp[0])
    assert ok.any()
    np.testing.assert_allclose(np.array(r.costs)[ok], sdp[0][ok], rtol=SDP_RTOL)
    chk = check_lm_h2_lmi(np.array([A1, A2]), np.array([B1, np.zeros((n, 1))]), outs,
                          [r.K[0], np.zeros((1, n))], r.P, Pi, discrete=discrete)
    assert chk.passed, chk.checks


def test_singular_input_weight_discrete():
    """Two identical input columns make B'XB + F'F singular at every X: the pseudo-inverse gives the
    cost of the single input (their sum acts as one) and splits the gain evenly (minimum norm)."""
    rng = np.random.default_rng(9)
    A, b = random_plant(rng, 3, 1, discrete=True)
    outs = random_outputs(rng, 3, 1, 2)
    x0 = rng.standard_normal(3)
    Pi = metzler.pi_matrix(0.2, 0.7, discrete=True)
    one = cr.coupled_riccati(A, b, [o[0] for o in outs], [o[1] for o in outs], Pi, discrete=True, x0=x0)
    two = cr.coupled_riccati(A, np.hstack([b, b]), [o[0] for o in outs],
                             [np.hstack([o[1], o[1]]) for o in outs], Pi, discrete=True, x0=x0)
    assert two.status == "feasible"
    np.testing.assert_allclose(two.costs, one.costs, rtol=1e-10)
    for K2, K1 in zip(two.K, one.K):
        np.testing.assert_allclose(K2.sum(axis=0), K1[0], rtol=1e-8)
        np.testing.assert_allclose(K2[0], K2[1], rtol=1e-8)


def test_sampled_mode_with_zero_continuous_F(ip02d):
    """Seed 002's mode 2 has F = 0 in continuous time; its sampled factor F_d is not 0 (the held input
    acts on the state within the period), so G_2 > 0 and the discrete design is regular."""
    _, costs, factors, _ = ip02d
    assert np.abs(factors[1][1]).max() > 0
    assert np.linalg.eigvalsh(costs[1].R).min() > 0


# --- starts, arguments, robustness -------------------------------------------------------------


def test_start_from_a_neighbour(ip02d):
    """Gains of a neighbouring point start Newton: same solution, fewer steps; bad starts are ignored."""
    _, _, _, prob = ip02d
    Pi = metzler.pi_matrix(0.3, 0.4, discrete=True)
    cold = prob.solve(Pi, x0=IP02_X0)
    near = prob.solve(metzler.pi_matrix(0.3, 0.3, discrete=True), x0=IP02_X0)
    warm = prob.solve(Pi, x0=IP02_X0, start=near.K)
    assert warm.iterations < cold.iterations
    np.testing.assert_allclose(warm.costs, cold.costs, rtol=1e-10)
    zero = prob.solve(Pi, x0=IP02_X0, start=[np.zeros((1, 4))] * 2)  # open loop: IP02 is unstable
    assert zero.status == "feasible" and "start not stabilizing" in zero.reason
    np.testing.assert_allclose(zero.costs, cold.costs, rtol=1e-10)


@pytest.mark.parametrize("kwargs,argument,match", [
    ({"Pi": np.array([[0.5, 0.5], [0.6, 0.5]])}, "Pi", "expected columns summing to 1 but found"),
    ({"Pi": np.array([[1.2, 0.5], [-0.2, 0.5]])}, "Pi", "expected nonnegative entries but found -0.2"),
    ({"Pi": np.eye(3)}, "Pi", "expected a 2 x 2 Metzler matrix but found shape"),
    ({"x0": [1.0, 2.0]}, "x0", "expected 4 finite numbers but found 2"),
    ({"margin": 1.0}, "margin", r"expected a margin in \[0, 1\) but found 1.0"),
    ({"start": [np.zeros((2, 4))] * 2}, "start", "expected a finite 1 x 4 gain for mode 1 but found shape"),
    ({"tol": 0.0}, "tol", "expected a tolerance in"),
    ({"max_iter": 0}, "max_iter", "expected an integer >= 1 but found 0"),
])
def test_bad_arguments(ip02d, kwargs, argument, match):
    """Each bad argument is named, with what was expected and what was found."""
    dm, _, factors, _ = ip02d
    args = {"Pi": np.eye(2), "x0": IP02_X0}
    args.update(kwargs)
    Pi = args.pop("Pi")
    with pytest.raises(ArgumentError, match=match) as exc:
        cr.coupled_riccati(dm.A, dm.B, [f[0] for f in factors], [f[1] for f in factors], Pi,
                           discrete=True, **args)
    assert exc.value.argument == argument


def test_bad_data():
    with pytest.raises(ArgumentError, match=r"expected one number of modes but found \[2, 3\]"):
        cr.coupled_riccati([np.eye(2)] * 3, np.ones((2, 1)), [np.eye(2)] * 2, None, np.eye(2),
                           discrete=True)
    with pytest.raises(ArgumentError, match="positive definite") as exc:
        cr.coupled_riccati(IP02_A, IP02_B, [IP02_E1, IP02_E2], [IP02_F1, IP02_F2], np.zeros((2, 2)),
                           discrete=False)
    assert exc.value.argument == "F"  # continuous mode 2 with F = 0 is cheap control
    with pytest.raises(ArgumentError, match="expected 4 columns for mode 2") as exc:
        cr.coupled_riccati(IP02_A, IP02_B, [IP02_E1, np.eye(3)], [IP02_F1, np.zeros((3, 1))], np.eye(2),
                           discrete=True)
    assert exc.value.argument == "E"


def test_no_warnings_and_no_nan_on_hard_points():
    """Infeasible, boundary and divergent points leak no numpy warning and never return NaN as feasible."""
    swap = np.array([[0.0, 1.0], [1.0, 0.0]])
    fast = [np.array([[-1.0, 4.0], [0.0, -1.0]]), np.array([[-1.0, 0.0], [4.0, -1.0]])]
    cases = [
        (nilpotent_switching(0.9), swap, True),
        (nilpotent_switching(0.5), swap, True),
        (fast, metzler.pi_matrix(50.0, 50.0, discrete=False), False),
        ([np.diag([3.0, 0.5])] * 2, np.eye(2), True),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for A, Pi, discrete in cases:
            r = cr.coupled_riccati(A, None, [np.eye(2)] * 2, None, Pi, discrete=discrete, x0=[1.0, 1.0])
            assert r.status in ("infeasible", "unresolved")
            assert r.P == () and r.costs is None
