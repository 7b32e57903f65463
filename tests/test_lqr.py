"""LQR, continuous and discrete, with cross terms (seed 000 appendix C, seed 002 eqs. (78)-(79))."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest
from conftest import IP02_A, IP02_B, IP02_E1, IP02_E2, IP02_F1, IP02_F2, IP02_X0
from hypothesis import given, settings
from hypothesis import strategies as st

from synth.errors import ArgumentError
from synth.linear import LinearModel
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.synthesis.lqr import lqr, riccati_residual

#: Printed gains carry 4 decimals.
PRINTED = 0.6e-4

FURUTA_C5 = np.array([[0, 1, 0, 0], [0, -18.92, 33.92, -0.68], [0, 0, 0, 1], [0, -15.73, 71.78, -1.43]])
FURUTA_C6 = np.array([[0], [33.71], [0], [28.03]])


def test_furuta_appendix_c_gain():
    """Seed 000 eqs. (C.5)-(C.11): Q = diag(3.6, 0, 14.6, 0.25), R = 5 gives
    K = [-0.8485, -1.4512, 17.3252, 2.2973] (docs/references.md; (C.11) prints 2 decimals)."""
    d = lqr(LinearModel(FURUTA_C5, FURUTA_C6), QuadraticCost.from_weights(np.diag([3.6, 0, 14.6, 0.25]), [[5.0]],
                                                                           n=4, m=1))
    np.testing.assert_allclose(d.controller.K, [[-0.8485, -1.4512, 17.3252, 2.2973]], atol=PRINTED)
    assert d.riccati_residual < 1e-10
    assert np.all(np.linalg.eigvalsh(d.P) > 0)
    assert np.all(d.closed_loop_eigenvalues.real < 0)


@pytest.mark.parametrize(
    "E, F, K_paper, cost, rtol",
    [
        # eq. (78), to all printed digits; cost 0.1074 (the report's text swaps the two costs)
        (IP02_E1, IP02_F1, [45.8496, -81.0764, 25.1025, -15.7083], 0.1074, 2e-6),
        # eq. (79), to 0.03 % (docs/references.md); cost 0.0802
        (IP02_E2, IP02_F2, [82.1883, -124.9026, 38.9166, -23.7426], 0.0802, 3e-4),
    ],
)
def test_ip02_single_mode_h2(E, F, K_paper, cost, rtol):
    """Seed 002 eqs. (78)-(79): discrete H2 (LQR with the sampled cross term) per mode.

    The report writes u = K x; synth stores u = -K x, so K_synth = -K_paper.
    """
    model = LinearModel(IP02_A, IP02_B)
    dm = discretize(model, 0.1)
    dc = discretize_cost(model, QuadraticCost.from_output(E, F), 0.1)
    d = lqr(dm, dc, x0=IP02_X0)
    np.testing.assert_allclose(-d.controller.K.ravel(), K_paper, rtol=rtol)
    assert d.guaranteed == pytest.approx(cost, abs=0.6e-4)


@settings(max_examples=30, deadline=None)
@given(n=st.integers(1, 6), m=st.integers(1, 3), discrete=st.booleans(), seed=st.integers(0, 2**32 - 1))
def test_matches_python_control(n, m, discrete, seed):
    """Same K and P as python-control's lqr/dlqr (with cross term) on seeded random plants."""
    rng = np.random.default_rng(seed)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    L = rng.standard_normal((n + m, n + m))
    W = L @ L.T + 0.1 * np.eye(n + m)  # positive definite: Q, R > 0 and a valid cross term
    Q, R, N = W[:n, :n], W[n:, n:], W[:n, n:]
    T = 0.1 if discrete else None
    model = LinearModel(A, B, T)
    d = lqr(model, QuadraticCost.from_weights(Q, R, N, n=n, m=m))
    fn = control.dlqr if discrete else control.lqr
    K, P, _ = fn(A, B, Q, R, N)
    np.testing.assert_allclose(d.controller.K, K, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(d.P, P, rtol=1e-6, atol=1e-8)
    assert riccati_residual(model, QuadraticCost.from_weights(Q, R, N, n=n, m=m), d.P) < 1e-8
    cl = np.linalg.eigvals(A - B @ d.controller.K)
    assert np.all(np.abs(cl) < 1) if discrete else np.all(cl.real < 0)


def test_unstabilizable_names_the_eigenvalue():
    """An unstable mode the input cannot reach is reported with its eigenvalue."""
    A = np.diag([2.0, -1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(ArgumentError, match=r"not stabilizable: eigenvalue 2 \(Re\(s\) >= 0\)"):
        lqr(LinearModel(A, B), QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1))
    with pytest.raises(ArgumentError, match=r"eigenvalue 1.5 \(\|z\| >= 1\)"):
        lqr(LinearModel(np.diag([1.5, 0.2]), B, 0.1), QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1))


def test_stable_uncontrollable_mode_is_fine():
    """Stabilizable but not controllable: LQR still works."""
    A = np.diag([-2.0, 1.0])
    B = np.array([[0.0], [1.0]])
    d = lqr(LinearModel(A, B), QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1))
    assert np.all(d.closed_loop_eigenvalues.real < 0)


def test_undetectable_unstable_mode():
    """Q that ignores a marginal mode (an integrator) has no stabilizing Riccati solution: a clear error."""
    A = np.diag([0.0, -1.0])
    B = np.eye(2)
    with pytest.raises(ArgumentError, match="not penalized by Q"):
        lqr(LinearModel(A, B), QuadraticCost.from_weights(np.diag([0.0, 1.0]), np.eye(2), n=2, m=2))


SLOW_DISCRETE = """name = "slow-discrete-lqr"
[plant]
model = "linear"
discrete = true
A = [[1.0, 0.0], [0.0, 1.0]]
B = [[1.0, 0.0], [0.0, 1.0]]
[design]
method = "lqr"
Q = [[0.0027, 0.0], [0.0, 0.0027]]
R = [[1.0, 0.0], [0.0, 1.0]]
x0 = [1.0, -1.0]
"""


def test_a_slow_loop_is_simulated_until_it_settles(tmp_path, capsys):
    """Issue 16 section 2: a closed loop at 0.9494 I (as QuantEcon issue 356's discounted LQ, 0.9487 I)
    needs about 230 steps to decay by e^-12; verify's horizon was capped at 120 and its fresh artifact
    failed 'state converges'.  The horizon now follows the decay rate."""
    from synth.cli import main

    spec, out = tmp_path / "s.toml", tmp_path / "s.json"
    spec.write_text(SLOW_DISCRETE)
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 0
    assert main(["verify", str(out)]) == 0
    row = next(li for li in capsys.readouterr().out.splitlines() if li.startswith("linear plant: state converges"))
    steps = int(row.split(" steps")[0].split()[-1])
    radius = max(abs(complex(*z)) for z in json.loads(out.read_text())["certificates"]["closed_loop_eigenvalues"])
    assert steps == pytest.approx(12 / -np.log(radius), abs=1.0) and steps > 120


DISCOUNTED = """name = "discounted-lq"
[plant]
model = "linear"
discrete = true
A = [[{a}, 0.0], [0.0, {a}]]
B = [[1.0, 0.0], [0.0, 1.0]]
[design]
method = "lqr"
Q = [[{q}, 0.0], [0.0, {q}]]
R = [[1.0, 0.0], [0.0, 1.0]]
x0 = [1.0, -0.5]
discount = {beta}
"""


def _scalar_discounted(a: float, q: float, r: float, beta: float) -> tuple[float, float]:
    """QuantEcon's discounted LQ, scalar: p = q + beta a^2 p - beta^2 a^2 p^2 / (r + beta p),
    k = beta a p / (r + beta p)."""
    from scipy.optimize import brentq

    p = brentq(lambda p: q + beta * a * a * p - beta ** 2 * a * a * p * p / (r + beta * p) - p, q, 1e6)
    return p, beta * a * p / (r + beta * p)


@pytest.mark.parametrize("beta", [0.95, 0.5, 1.0])
def test_a_discounted_lq_is_quantecon_s_and_verifies(tmp_path, capsys, beta):
    """Issue 16: a discount factor in the spec; P, K of the discounted LQ (QuantEcon's recursion, by hand on
    a diagonal plant) and a fresh artifact that passes its own verify with the discounted cost re-derived."""
    from synth.cli import main

    spec, out = tmp_path / "d.toml", tmp_path / "d.json"
    spec.write_text(DISCOUNTED.format(a=0.95, q=1.0, beta=beta))
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 0
    art = json.loads(out.read_text())
    p, k = _scalar_discounted(0.95, 1.0, 1.0, beta)
    np.testing.assert_allclose(art["controller"]["lyapunov"][0], p * np.eye(2), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(art["controller"]["gains"][0], k * np.eye(2), rtol=1e-9, atol=1e-12)
    assert art["costs"]["guaranteed"] == pytest.approx(p * 1.25, rel=1e-9)
    assert ("discount" in art["design"]) is (beta != 1.0)
    assert main(["verify", str(out)]) == 0, capsys.readouterr().out
    table = capsys.readouterr().out
    assert ("discounted closed-loop cost = x0'Px0" in table) is (beta != 1.0)


def test_a_discount_that_leaves_the_loop_unstable_says_so(tmp_path, capsys):
    """beta a^2 < 1 makes the discounted cost finite without control: the cheap discounted optimum leaves
    the unstable plant (a = 1.02) unstable; status "unstable", exit 1, and verify fails its stability row."""
    from synth.cli import main

    spec, out = tmp_path / "d.toml", tmp_path / "d.json"
    spec.write_text(DISCOUNTED.format(a=1.02, q=0.001, beta=0.5))
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 1
    art = json.loads(out.read_text())
    assert art["status"] == "unstable"
    assert main(["verify", str(out)]) == 1
    assert "FAIL" in next(li for li in capsys.readouterr().out.splitlines() if li.startswith("closed loop stable"))


@pytest.mark.parametrize("text, fragment", [
    ('name = "c"\n[plant]\nmodel = "cartpole"\n[design]\nmethod = "lqr"\n'
     'Q = [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\nR = [[1.0]]\ndiscount = 0.9\n', "discrete-time design"),
    (DISCOUNTED.format(a=0.9, q=1.0, beta=1.5), "(0, 1]"),
    (DISCOUNTED.format(a=0.9, q=1.0, beta=0.0), "design.discount"),
])
def test_a_discount_needs_a_discrete_design_and_a_factor_in_0_1(tmp_path, capsys, text, fragment):
    from synth.cli import main

    spec, out = tmp_path / "d.toml", tmp_path / "d.json"
    spec.write_text(text)
    assert main(["solve", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "design.discount" in err and fragment in err, err
    assert not out.exists()
