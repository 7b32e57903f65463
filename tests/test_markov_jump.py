"""Markov-jump linear-quadratic problems as lm-h2 specs: a given transition matrix (``[design]
metzler``) and a discount factor (``[design] discount``), against QuantEcon's ``LQMarkov`` test suite.

The published figures are those of QuantEcon.py's ``quantecon/tests/test_lqcontrol.py``
(``TestLQMarkov``, after its issue #982: the expectation over the next Markov state inside the
Riccati recursion's inverse).  QuantEcon writes the transition matrix row-stochastic (``Pi[i, j]``
from ``i`` to ``j``) and the cost ``x'Rx + u'Qu + 2u'Nx`` with ``u = -F x``; a spec's ``metzler`` is
that matrix transposed (columns sum to 1) and its outputs factor the cost (``z = E x + F u``).

synth's P_i meet the Lyapunov-Metzler inequalities with a margin of ``MARGIN = 1e-6`` of the slowest
single-mode decay rate (docs/theory.md), so they lie above the exact Riccati solution by a relative
``O(1e-6)``: the figures are compared to ``REL`` of their largest entry, and the policy cost of the gains
is bounded by them.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from synth.cli import main
from synth.linear import LinearModel
from synth.sampling import QuadraticCost
from synth.synthesis.lqr import lqr

#: The margin's relative cost on these problems is at most about 1e-6 (7.7e-7 measured on the scalar case).
REL = 3e-6


def _modes_toml(As, Bs) -> str:
    return "".join(f"[[plant.modes]]\nA = {np.asarray(A).tolist()}\nB = {np.asarray(B).tolist()}\n"
                   for A, B in zip(As, Bs))


def _outputs_toml(outputs) -> str:
    return "".join(f"[[design.outputs]]\nE = {np.asarray(E).tolist()}\nF = {np.asarray(F).tolist()}\n"
                   for E, F in outputs)


def _spec(As, Bs, outputs, *, row_stochastic, beta, x0) -> str:
    """A two-mode Markov-jump spec from QuantEcon's data (``row_stochastic`` is their ``Pi``)."""
    metzler = np.asarray(row_stochastic, float).T.tolist()
    return (f'name = "markov-jump"\n[plant]\nmodel = "switched"\ndiscrete = true\n{_modes_toml(As, Bs)}'
            f'[design]\nmethod = "lm-h2"\nx0 = {list(map(float, x0))}\ndiscount = {beta}\nmetzler = {metzler}\n'
            f"{_outputs_toml(outputs)}")


def _solve_and_verify(tmp_path, text: str, capsys) -> tuple[dict, str]:
    spec, out = tmp_path / "mj.toml", tmp_path / "mj.json"
    spec.write_text(text)
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 0
    code = main(["verify", str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    return json.loads(out.read_text()), printed


def _policy_cost(As, Bs, Ws, Pi_rows, gains, beta) -> np.ndarray:
    """``V_i = S_i + beta Acl_i' (sum_j Pi[i, j] V_j) Acl_i`` for the gains ``u = -K_i x`` (a linear
    system, solved on its own: the cost of following the gains, not a Riccati equation)."""
    N, n = len(As), As[0].shape[0]
    M, b = np.eye(N * n * n), np.empty(N * n * n)
    for i in range(N):
        Acl = As[i] - Bs[i] @ gains[i]
        T = np.vstack([np.eye(n), -gains[i]])
        rows = slice(i * n * n, (i + 1) * n * n)
        for j in range(N):
            M[rows, j * n * n:(j + 1) * n * n] -= beta * Pi_rows[i][j] * np.kron(Acl.T, Acl.T)
        b[rows] = (T.T @ Ws[i] @ T).ravel()
    return np.linalg.solve(M, b).reshape(N, n, n)


#: QuantEcon's matrix case: a constant state (``x_2 = 1``), the same dynamics in both regimes, a
#: rank-one loss ``(x_1 + x_3 - f_i u)^2`` with ``f = 0.97, 0.933`` (their ``Q = f^2``, ``N = -f [1 0 1]``).
MATRIX_A = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 5.0, 0.8]])
MATRIX_B = np.array([[1.0], [0.0], [0.0]])
MATRIX_OUTPUTS = [(np.array([[1.0, 0.0, 1.0]]), np.array([[-0.97]])),
                  (np.array([[1.0, 0.0, 1.0]]), np.array([[-0.933]]))]


def test_quantecon_s_scalar_markov_jump_lq(tmp_path, capsys):
    """QuantEcon ``test_stationary_scalar``: beta = 0.95, a = 0.95, 0.9, b = -1, -0.5, state weights 1,
    0.5, input weights 1, 0.5: P = 1.52007965, 1.07741061 and F = -0.54745226, -0.64156734."""
    r = np.sqrt(0.5)
    outputs = [([[1.0], [0.0]], [[0.0], [1.0]]), ([[r], [0.0]], [[0.0], [r]])]
    art, printed = _solve_and_verify(tmp_path, _spec([[[0.95]], [[0.9]]], [[[-1.0]], [[-0.5]]], outputs,
                                                     row_stochastic=[[0.8, 0.2], [0.2, 0.8]], beta=0.95, x0=[2.0]),
                                     capsys)
    P = [np.asarray(p)[0, 0] for p in art["controller"]["lyapunov"]]
    K = [np.asarray(k)[0, 0] for k in art["controller"]["gains"]]
    assert P == pytest.approx([1.52007965, 1.07741061], rel=REL)
    assert K == pytest.approx([-0.54745226, -0.64156734], rel=REL)
    assert art["design"]["discount"] == 0.95
    # the guarantee bounds the discounted cost from x0 = 2, min_i 4 P_i
    assert art["costs"]["guaranteed"] == pytest.approx(4 * min(P), rel=1e-9)
    assert "sum_k beta^k |z_k|^2, beta = 0.95" in printed


def test_quantecon_s_matrix_case_with_its_constant_state(tmp_path, capsys):
    """QuantEcon ``test_stationary_mat`` (beta = 0.95): F and P to ``REL`` of their largest entry (P spans
    eight decades, 2.7e-5 to 7.9e3).  The plant's own loop
    keeps its constant state: verify reports it, and checks the discounted cost the guarantee bounds."""
    art, printed = _solve_and_verify(tmp_path, _spec([MATRIX_A] * 2, [MATRIX_B] * 2, MATRIX_OUTPUTS,
                                                     row_stochastic=[[0.8, 0.2], [0.2, 0.8]], beta=0.95,
                                                     x0=[1000.0, 1.0, 25.0]), capsys)
    F = np.array([[[-0.98417975, 19.23774624, -0.83061122]], [[-1.01410488, 21.6197524, -0.83758363]]])
    P = np.array([[[4.5345640e-02, 1.8660614e+01, 1.9430712e-01],
                   [1.8660614e+01, 7.9402383e+03, 8.0190872e+01],
                   [1.9430712e-01, 8.0190872e+01, 8.3325640e-01]],
                  [[5.3840146e-02, 2.0171229e+01, 2.1853447e-01],
                   [2.0171229e+01, 7.8154682e+03, 8.2093814e+01],
                   [2.1853447e-01, 8.2093814e+01, 8.8762671e-01]]])
    K = np.array(art["controller"]["gains"])
    L = np.array(art["controller"]["lyapunov"])
    assert np.abs(K - F).max() <= REL * np.abs(F).max()
    assert np.abs(L - P).max() <= REL * np.abs(P).max()
    own = next(line for line in printed.splitlines() if line.startswith("plant's own loop (undiscounted)"))
    assert "running" in own and "info" in own


def test_a_non_symmetric_chain_is_transposed_and_costs_what_its_gains_cost(tmp_path, capsys):
    """QuantEcon ``test_stationary_values_are_policy_costs``: Pi = [[0.5, 0.5], [0.3, 0.7]], beta = 0.95;
    x'P_i x bounds the discounted cost of following the gains (the policy cost, solved apart) and equals
    it up to the margin; the row-stochastic matrix untransposed is refused."""
    As = [np.array([[1.0, 0.1], [0.0, 0.9]]), np.array([[0.9, 0.3], [0.2, 1.0]])]
    Bs = [np.array([[1.0], [0.0]]), np.array([[0.2], [1.0]])]
    q, rs = [0.1, 5.0], [1.0, 2.0]
    outputs = [(np.vstack([np.sqrt(rs[i]) * np.eye(2), np.zeros((1, 2))]), np.array([[0.0], [0.0], [np.sqrt(q[i])]]))
               for i in range(2)]
    Ws = [QuadraticCost.from_output(E, F).W for E, F in outputs]
    Pi = [[0.5, 0.5], [0.3, 0.7]]
    art, _ = _solve_and_verify(tmp_path, _spec(As, Bs, outputs, row_stochastic=Pi, beta=0.95, x0=[1.0, 1.0]), capsys)
    K = [np.array(k) for k in art["controller"]["gains"]]
    L = np.array(art["controller"]["lyapunov"])
    V = _policy_cost(As, Bs, Ws, Pi, K, 0.95)
    for Li, Vi in zip(L, V):
        gap = np.linalg.eigvalsh(Li - Vi)
        assert gap.min() >= -1e-12 * np.abs(Vi).max() and gap.max() <= REL * np.abs(Vi).max()
    # QuantEcon's row-stochastic matrix as given is not a Metzler matrix of the discrete class
    bad = tmp_path / "rows.toml"
    bad.write_text(_spec(As, Bs, outputs, row_stochastic=np.transpose(Pi), beta=0.95, x0=[1.0, 1.0]))
    assert main(["solve", str(bad), "--out", str(tmp_path / "rows.json")]) == 2
    assert "design.metzler: expected columns summing to 1" in capsys.readouterr().err


def test_identical_regimes_are_the_discounted_lq(tmp_path, capsys):
    """QuantEcon ``test_identical_regimes_match_lq``: an unstable A, beta = 0.99, identical regimes:
    every P_i and K_i is the discounted LQ's (synth's own lqr with the discount)."""
    A = np.array([[1.5, 0.3], [0.1, 1.5]])
    B = np.array([[1.0], [1.0]])
    outputs = [(np.vstack([np.eye(2), np.zeros((1, 2))]), np.array([[0.0], [0.0], [1.0]]))] * 2
    art, _ = _solve_and_verify(tmp_path, _spec([A, A], [B, B], outputs, row_stochastic=[[0.9, 0.1], [0.2, 0.8]],
                                               beta=0.99, x0=[1.0, 0.0]), capsys)
    one = lqr(LinearModel(A, B, period=1.0), QuadraticCost.from_weights(np.eye(2), np.eye(1), n=2, m=1),
              discount=0.99)
    for P, K in zip(art["controller"]["lyapunov"], art["controller"]["gains"]):
        assert np.abs(np.array(P) - one.P).max() <= REL * np.abs(one.P).max()
        assert np.abs(np.array(K) - one.controller.K).max() <= REL * np.abs(one.controller.K).max()


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("discount = 0.95", "discount = 1.5"), "design.discount: expected a discount factor in (0, 1]"),
    (lambda t: t.replace("discrete = true\n", "").replace("metzler = [[0.8, 0.2], [0.2, 0.8]]",
                                                          "metzler = [[-1.0, 1.0], [1.0, -1.0]]"),
     "design.discount: a discount factor needs a plant given in discrete time"),
])
def test_a_bad_discount_is_exit_2_naming_the_key(tmp_path, capsys, edit, message):
    text = _spec([MATRIX_A] * 2, [MATRIX_B] * 2, MATRIX_OUTPUTS, row_stochastic=[[0.8, 0.2], [0.2, 0.8]],
                 beta=0.95, x0=[1.0, 1.0, 1.0])
    spec, out = tmp_path / "bad.toml", tmp_path / "bad.json"
    spec.write_text(edit(text))
    assert main(["solve", str(spec), "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
