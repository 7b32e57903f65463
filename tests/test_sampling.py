"""Exact sampled-data discretization of plant and cost (seed 002, Theorem 2)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import IP02_A, IP02_B, IP02_E1, IP02_E2, IP02_F1, IP02_F2
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad_vec
from scipy.linalg import expm

from synth import tolerances
from synth.errors import ArgumentError, DimensionError
from synth.linear import LinearModel
from synth.sampling import QuadraticCost, discretize, discretize_cost

#: The seed prints 4 decimals.
PRINTED = 0.6e-4

#: Seed 002 eq. (67), with the leading 1 of the first row restored (docs/references.md).
AD_67 = np.array([[1, 0.0052, 0.0770, 0.0002], [0, 1.1283, -0.0545, 0.1041],
                  [0, 0.0979, 0.5767, 0.0051], [0, 2.5985, -1.0242, 1.1251]])
BD_67 = np.array([[0.0041], [0.0098], [0.0758], [0.1835]])
#: Seed 002 eq. (68) ([Ed1 Fd1]; its first two rows were printed above the equation) and (69).
EF_68 = np.array([[-3.1621, 1.9731, -0.1695, 0.0973, 0.0019], [-0.0348, -0.0445, 0.0982, -0.0555, -0.0017],
                  [0, -0.0001, 0.0004, -0.0002, 0.0316], [0.0055, 0.0094, 0.0045, -0.0030, -0.0001],
                  [0, 0, 0.0001, 0.0001, 0]])
EF_69 = np.array([[-3.1621, 1.9731, -0.1698, 0.0973, 0.0019], [-0.0161, -0.0020, 0.2651, -0.0213, 0.0102],
                  [-0.0316, -0.0487, 0.0061, -0.0506, -0.0070], [0.0034, 0.0058, -0.0007, -0.0084, -0.0059],
                  [-0.0012, -0.0021, -0.0001, 0.0020, 0.0056]])


def test_ip02_discretization_eq67():
    """Seed 002 eq. (67): expm of (59) with A, B of (47) and T = 0.1 s, to the 4 printed decimals."""
    d = discretize(LinearModel(IP02_A, IP02_B), 0.1)
    assert d.period == 0.1
    np.testing.assert_allclose(d.A, AD_67, atol=PRINTED)
    np.testing.assert_allclose(d.B, BD_67, atol=PRINTED)


@pytest.mark.parametrize("E, F, printed", [(IP02_E1, IP02_F1, EF_68), (IP02_E2, IP02_F2, EF_69)])
def test_ip02_sampled_outputs_eqs68_69(E, F, printed):
    """Seed 002 eqs. (68)-(69): the rank-trimmed eigen-factor of the sampled cost.

    The factor is unique up to the sign of each row (distinct eigenvalues), and the PDF
    conversion lost some signs, so rows are compared entrywise in absolute value, and the
    cost matrices [Ed Fd]'[Ed Fd] are compared too.
    """
    model = LinearModel(IP02_A, IP02_B)
    W = discretize_cost(model, QuadraticCost.from_output(E, F), 0.1)
    Ed, Fd = W.factor()
    EF = np.hstack([Ed, Fd])
    assert EF.shape == printed.shape == (5, 5)
    np.testing.assert_allclose(np.abs(EF), np.abs(printed), atol=PRINTED)
    np.testing.assert_allclose(EF.T @ EF, W.W, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(W.W, printed.T @ printed, atol=2e-3 * np.abs(W.W).max())


def test_van_loan_equals_quadrature(rng):
    """Eq. (62) by Van Loan's block exponential equals adaptive quadrature of the integrand."""
    n, m = 3, 2
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    E, F = rng.standard_normal((2, n)), rng.standard_normal((2, m))
    T = 0.37
    model = LinearModel(A, B)
    calA = np.block([[A, B], [np.zeros((m, n + m))]])
    EF = np.hstack([E, F])
    ref, _ = quad_vec(lambda t: expm(calA.T * t) @ EF.T @ EF @ expm(calA * t), 0.0, T, epsabs=1e-13,
                      epsrel=1e-12)
    Wd = discretize_cost(model, QuadraticCost.from_output(E, F), T).W
    np.testing.assert_allclose(Wd, ref, rtol=1e-9, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 5), m=st.integers(1, 3), T=st.floats(0.01, 1.0), seed=st.integers(0, 2**32 - 1))
def test_factor_reproduces_cost_and_is_rank_trimmed(n, m, T, seed):
    """[Ed Fd]'[Ed Fd] = W_d up to the trimmed eigenvalues (each below PSD_RANK * lambda_max),
    with as many rows as the numerical rank of W_d."""
    rng = np.random.default_rng(seed)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    p = int(rng.integers(1, n + m + 1))
    E, F = rng.standard_normal((p, n)), rng.standard_normal((p, m))
    Wd = discretize_cost(LinearModel(A, B), QuadraticCost.from_output(E, F), T)
    Ed, Fd = Wd.factor()
    EF = np.hstack([Ed, Fd])
    lam = np.linalg.eigvalsh(Wd.W)
    trimmed = (n + m) * tolerances.PSD_RANK * lam.max()
    np.testing.assert_allclose(EF.T @ EF, Wd.W, rtol=1e-9, atol=trimmed + 1e-14 * lam.max())
    assert Ed.shape[0] == int(np.sum(lam > 1e-10 * lam.max()))


def test_discretize_matches_python_control():
    """ZOH discretization equals python-control's c2d (interoperability of LinearModel)."""
    import control

    model = LinearModel(IP02_A, IP02_B)
    ref = control.c2d(model.to_control(), 0.1, method="zoh")
    d = discretize(model, 0.1)
    np.testing.assert_allclose(d.A, ref.A, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(d.B, ref.B, rtol=1e-12, atol=1e-14)
    back = LinearModel.from_control(ref)
    assert back.period == pytest.approx(0.1)


def test_lqr_cost_is_a_special_case():
    """A weight triple (Q, R, N) is the output cost of any factor of [[Q, N], [N', R]]."""
    Q = np.diag([2.0, 1.0])
    R = np.array([[0.5]])
    N = np.array([[0.1], [0.2]])
    c = QuadraticCost.from_weights(Q, R, N, n=2, m=1)
    E, F = c.factor()
    c2 = QuadraticCost.from_output(E, F)
    np.testing.assert_allclose(c2.W, c.W, atol=1e-14)


@pytest.mark.parametrize("period", [0.0, -0.1, float("nan"), float("inf")])
def test_bad_period(period):
    with pytest.raises(ArgumentError, match="period"):
        discretize(LinearModel([[0.0]], [[1.0]]), period)


def test_bad_cost_sizes():
    with pytest.raises(DimensionError, match=r"expected shape \(2, 2\) but found \(3, 3\)"):
        QuadraticCost.from_weights(np.eye(3), [[1.0]], n=2, m=1)
    with pytest.raises(ArgumentError, match="positive semidefinite"):
        QuadraticCost.from_weights(np.diag([1.0, -1.0]), [[1.0]], n=2, m=1)
    with pytest.raises(ArgumentError, match="R: must be positive definite"):
        QuadraticCost.from_weights(np.eye(2), [[0.0]], n=2, m=1)
    with pytest.raises(ArgumentError, match="cross term"):
        QuadraticCost.from_weights(np.eye(2), [[1.0]], [[5.0], [0.0]], n=2, m=1)


def test_linear_model_validation():
    with pytest.raises(DimensionError, match=r"square matrix but found shape \(2, 3\)"):
        LinearModel(np.zeros((2, 3)), np.zeros((2, 1)))
    with pytest.raises(DimensionError, match=r"expected shape \(2, 1\) but found \(3, 1\)"):
        LinearModel(np.zeros((2, 2)), np.zeros((3, 1)))
    with pytest.raises(ArgumentError, match="finite"):
        LinearModel([[np.nan, 0], [0, 0]], [[0], [1]])
    m = LinearModel([[0.0, 1], [0, 0]], [[0], [1]])
    with pytest.raises(ValueError):
        m.A[0, 0] = 5.0  # read-only
