"""Closed-loop coupled Stein / Lyapunov solves (synth.problems.stein): Krylov route against dense.

The two routes solve the same linear equations: they agree to the conditioning of the
equations (here 1e-9 relative, the operators' condition numbers are below 1e3), and a
coupled Riccati problem solved on either route gives the same costs.  The certificate
``Y`` of an iterative solve passes its own a-posteriori test; gains that do not stabilize
are refused by both routes.
"""

from __future__ import annotations

import numpy as np
import pytest

from synth import tolerances
from synth.errors import ArgumentError
from synth.linear import sym
from synth.problems import coupled_riccati as cr
from synth.problems import lyapunov_metzler as lmp
from synth.problems import stein

#: Agreement of the routes (the condition numbers of these operators are below 1e3).
ROUTE_RTOL = 1e-9


def random_metzler(rng, N: int, *, discrete: bool) -> np.ndarray:
    if discrete:
        return rng.dirichlet(np.full(N, 0.7), size=N).T
    P = rng.uniform(0.0, 3.0, (N, N))
    np.fill_diagonal(P, 0.0)
    np.fill_diagonal(P, -P.sum(axis=0))
    return P


def stable_loop(rng, n: int, N: int, *, discrete: bool) -> np.ndarray:
    """Closed-loop matrices whose coupled operator is stable for every Metzler matrix: discrete
    ``||Acl_i||_2 = 0.9`` (``rho(L) <= 0.81``), continuous log-norm ``-1``."""
    out = []
    for _ in range(N):
        A = rng.standard_normal((n, n))
        if discrete:
            A *= 0.9 / np.linalg.norm(A, 2)
        else:
            A -= (np.linalg.eigvalsh(0.5 * (A + A.T)).max() + 1.0) * np.eye(n)
        out.append(A)
    return np.stack(out)


def spd_stack(rng, n: int, N: int) -> np.ndarray:
    G = rng.standard_normal((N, n, n))
    return G @ np.swapaxes(G, 1, 2) + np.eye(n)


CASES = [(seed, discrete, N) for seed, (discrete, N) in enumerate(
    [(True, 2), (True, 3), (True, 4), (False, 2), (False, 3), (False, 4)])]


@pytest.mark.parametrize("seed,discrete,N", CASES)
def test_krylov_and_dense_solves_agree(seed, discrete, N):
    """T(P) = Q and T*(W) = C on both routes, and the certificate of the Krylov solve of T(Y) = I."""
    rng = np.random.default_rng(100 + seed)
    n = 3 + seed % 3
    Acl = stable_loop(rng, n, N, discrete=discrete)
    Pi = random_metzler(rng, N, discrete=discrete)
    Q = spd_stack(rng, n, N)
    margin = 0.0 if discrete else 0.05
    dense = stein.CoupledOperator(Acl, Pi, discrete=discrete, margin=margin)
    krylov = stein.CoupledOperator(Acl, Pi, discrete=discrete, margin=margin, dense_unknowns=0)
    assert dense.dense and not krylov.dense
    for adjoint in (False, True):
        Pd = dense.solve(Q, adjoint=adjoint)
        Pk = krylov.solve(Q, adjoint=adjoint)
        assert Pd is not None and Pk is not None, krylov.failure
        np.testing.assert_allclose(Pk, Pd, rtol=0, atol=ROUTE_RTOL * np.abs(Pd).max())
        # both solve the equation (the Krylov one to KRYLOV_ACCEPT, checked on its own residual)
        assert np.linalg.norm(Q - krylov.apply(Pk, adjoint=adjoint)) <= tolerances.KRYLOV_ACCEPT * np.linalg.norm(Q)
    Y = krylov.solve(np.broadcast_to(np.eye(n), (N, n, n)))
    assert Y is not None and krylov.certifies(Y)
    # its residual is far below the slack the certificate allows
    R = np.eye(n) - krylov.apply(Y)
    assert np.abs(np.linalg.eigvalsh(sym(R))).max() < 1e-9
    rd = stein.coupled_radius(Acl, Pi, discrete=discrete)
    rk = stein.coupled_radius(Acl, Pi, discrete=discrete, dense_unknowns=0)
    assert rk == pytest.approx(rd, rel=1e-8)


@pytest.mark.parametrize("discrete", [True, False])
def test_unstable_loop_is_refused_by_both_routes(discrete):
    """An unstable closed loop has no certificate on either route: the solve of T(Y) = I is either
    refused or gives a Y that fails the test (not positive definite)."""
    rng = np.random.default_rng(7)
    n, N = 4, 3
    # one matrix for every mode: rho(L) = rho(A)^2 = 1.44, alpha(Lambda) = 2 alpha(A) = 0.6
    A = rng.standard_normal((n, n))
    if discrete:
        A *= 1.2 / np.abs(np.linalg.eigvals(A)).max()
    else:
        A -= (np.linalg.eigvals(A).real.max() - 0.3) * np.eye(n)
    Acl = np.stack([A] * N)
    Pi = random_metzler(rng, N, discrete=discrete)
    eye = np.broadcast_to(np.eye(n), (N, n, n))
    for du in (None, 0):
        op = stein.CoupledOperator(Acl, Pi, discrete=discrete, dense_unknowns=du)
        assert stein.coupled_radius(Acl, Pi, discrete=discrete, dense_unknowns=du) > (1.0 if discrete else 0.0)
        Y = op.solve(eye, fallback=False)
        assert Y is None or not op.certifies(Y)


def test_certificate_rejects_a_large_residual():
    """A positive definite Y whose residual exceeds the slack is not a certificate."""
    rng = np.random.default_rng(3)
    n, N = 3, 2
    Acl = stable_loop(rng, n, N, discrete=True)
    Pi = random_metzler(rng, N, discrete=True)
    op = stein.CoupledOperator(Acl, Pi, discrete=True, dense_unknowns=0)
    Y = op.solve(np.broadcast_to(np.eye(n), (N, n, n)))
    assert op.certifies(Y)
    assert not op.certifies(0.2 * Y)  # T(0.2 Y) = 0.2 I: ||I - T|| = 0.8 > CERTIFICATE_SLACK
    assert not op.certifies(-Y)


def random_problem(rng, n: int, m: int, N: int, *, discrete: bool):
    A = rng.standard_normal((n, n))
    if discrete:
        A *= 1.1 / max(abs(np.linalg.eigvals(A)))  # mildly unstable
    else:
        A -= (np.linalg.eigvals(A).real.max() - 0.5) * np.eye(n)
    As = [A + 0.1 * rng.standard_normal((n, n)) for _ in range(N)]
    Bs = [rng.standard_normal((n, m)) for _ in range(N)]
    Es = [np.vstack([rng.standard_normal((2, n)), np.zeros((m, n))]) for _ in range(N)]
    Fs = [np.vstack([np.zeros((2, m)), np.eye(m) * rng.uniform(0.2, 1.0)]) for _ in range(N)]
    return As, Bs, Es, Fs


@pytest.mark.parametrize("discrete", [True, False])
@pytest.mark.parametrize("N", [2, 3, 4])
def test_coupled_riccati_same_on_both_routes(discrete, N):
    """Per-mode random plants solved with the default threshold (dense here) and with every solve on the
    Krylov route: same status, costs to 1e-9 relative, same radius; gradients agree; the Krylov
    design passes the same residual test."""
    rng = np.random.default_rng(60 + N + 10 * discrete)
    n, m = 4, 1
    As, Bs, Es, Fs = random_problem(rng, n, m, N, discrete=discrete)
    margin = lmp.MARGIN if discrete else lmp.MARGIN * max(1.0, max(np.linalg.norm(a, 2) for a in As))
    Pi = random_metzler(rng, N, discrete=discrete)
    x0 = rng.standard_normal(n)
    out = []
    for du in (None, 0):
        prob = cr.coupled_riccati_problem(As, Bs, Es, Fs, discrete=discrete, margin=margin, dense_unknowns=du)
        r = prob.solve(Pi, x0=x0)
        assert r.status == "feasible", r.reason
        assert r.residual <= tolerances.RICCATI_RESIDUAL
        out.append((r, r.gradient(x0).gradient))
    (rd, gd), (rk, gk) = out
    np.testing.assert_allclose(rk.costs, rd.costs, rtol=ROUTE_RTOL)
    assert rk.spectral_radius == pytest.approx(rd.spectral_radius, rel=1e-8)
    np.testing.assert_allclose(gk, gd, rtol=0, atol=1e-8 * np.abs(gd).max())


@pytest.mark.parametrize("du", [None, 0])
def test_non_stabilizing_start_is_refused(du):
    """A start that does not stabilize the coupled loop is refused (noted) on both routes; the
    result is the same stabilizing solution."""
    rng = np.random.default_rng(5)
    n, N = 4, 2
    As, Bs, Es, Fs = random_problem(rng, n, 1, N, discrete=True)
    Pi = random_metzler(rng, N, discrete=True)
    prob = cr.coupled_riccati_problem(As, Bs, Es, Fs, discrete=True, margin=lmp.MARGIN, dense_unknowns=du)
    ref = prob.solve(Pi, x0=np.ones(n))
    bad = [np.zeros((1, n))] * N  # the open loop (spectral radius 1.1 per mode): not stabilizing
    r = prob.solve(Pi, x0=np.ones(n), start=bad)
    assert r.status == "feasible" and "start not stabilizing" in r.reason
    np.testing.assert_allclose(r.costs, ref.costs, rtol=ROUTE_RTOL)


def test_dense_unknowns_is_validated():
    with pytest.raises(ArgumentError):
        cr.coupled_riccati_problem(np.eye(2), np.ones((2, 1)), np.eye(2), None, modes=2, discrete=True,
                                   dense_unknowns=-1)


def test_failed_krylov_solve_is_no_verdict(monkeypatch):
    """A Krylov solve that cannot converge, with no dense fallback allowed, leaves the point
    "unresolved" with the solver's failure in the reason (never "infeasible")."""
    monkeypatch.setattr(stein, "KRYLOV_MAXITER", 1)
    monkeypatch.setattr(stein, "KRYLOV_TEST_MAXITER", 1)
    monkeypatch.setattr(stein, "KRYLOV_RESTARTS", 1)
    monkeypatch.setattr(stein, "FALLBACK_UNKNOWNS", 0)
    rng = np.random.default_rng(5)
    n, N = 4, 2
    As, Bs, Es, Fs = random_problem(rng, n, 1, N, discrete=True)
    prob = cr.coupled_riccati_problem(As, Bs, Es, Fs, discrete=True, margin=lmp.MARGIN, dense_unknowns=0)
    r = prob.solve(random_metzler(rng, N, discrete=True), x0=np.ones(n), max_iter=30)
    assert r.status == "unresolved"
    assert "a linear solve failed: BiCGSTAB did not converge" in r.reason


def test_the_krylov_tolerance_keyword_is_the_installed_scipy_s():
    """scipy 1.12 renamed bicgstab's ``tol`` to ``rtol``; pyproject.toml allows scipy 1.11 (where the Krylov
    route failed with a TypeError): the keyword is read off the installed signature."""
    import inspect

    import scipy.sparse.linalg as spla

    from synth.problems import stein

    params = inspect.signature(spla.bicgstab).parameters
    assert stein._BICGSTAB_RTOL in params and stein._BICGSTAB_RTOL in ("rtol", "tol")
