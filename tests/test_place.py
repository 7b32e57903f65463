"""Pole placement: placed poles come back, bad pole lists are rejected."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from synth.errors import ArgumentError
from synth.linear import LinearModel
from synth.synthesis.place import place

#: Requested and obtained poles may differ by this many machine epsilons times the
#: eigenvalue condition number of the closed loop (Bauer-Fike: a backward-stable gain
#: computation moves the eigenvalues by about eps * ||A - BK|| * cond(V)).
POLES_BACK_EPS = 1e4
#: ... and in any case this close (relative).
POLES_BACK_FLOOR = 1e-8


def _dist(a, b) -> float:
    C = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    r, c = linear_sum_assignment(C)
    return float(np.max(C[r, c] / np.maximum(1.0, np.abs(np.asarray(a)[r]))))


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 6), m=st.integers(1, 2), discrete=st.booleans(), seed=st.integers(0, 2**32 - 1))
def test_placed_poles_come_back(n, m, discrete, seed):
    """On seeded random plants the closed-loop eigenvalues are the requested ones (z = exp(sT) if sampled)."""
    rng = np.random.default_rng(seed)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    n_pairs = int(rng.integers(0, n // 2 + 1))
    poles = []
    for _ in range(n_pairs):
        re, im = -rng.uniform(0.5, 3.0), rng.uniform(0.2, 2.0)
        poles += [complex(re, im), complex(re, -im)]
    poles += list(-np.sort(rng.uniform(0.5, 4.0, n - len(poles))) - 0.3 * np.arange(n - len(poles)))
    T = 0.1 if discrete else None
    model = LinearModel(A, B, T)
    d = place(model, poles)
    cl = np.linalg.eigvals(model.A - model.B @ d.controller.K)
    target = np.exp(np.array(poles) * T) if discrete else np.array(poles)
    Acl = model.A - model.B @ d.controller.K
    cond = np.linalg.cond(np.linalg.eig(Acl)[1])
    bound = POLES_BACK_EPS * np.finfo(float).eps * cond * max(1.0, np.linalg.norm(Acl, 2))
    assert _dist(target, cl) <= max(bound, POLES_BACK_FLOOR)


def test_pole_list_errors():
    model = LinearModel(np.array([[0.0, 1.0], [2.0, 0.0]]), np.array([[0.0], [1.0]]))
    with pytest.raises(ArgumentError, match="expected 2 poles .* found 3"):
        place(model, [-1, -2, -3])
    with pytest.raises(ArgumentError, match="has no conjugate"):
        place(model, [complex(-1, 1), complex(-1, 2)])
    # one input: a repeated pole is placed (Ackermann: the gain is unique), several inputs keep the
    # rank rule (tests/test_reliability.py)
    d = place(model, [-1.0, -1.0])
    np.testing.assert_allclose(np.poly(model.A - model.B @ d.controller.K), [1.0, 2.0, 1.0], atol=1e-12)


def test_uncontrollable_plant_names_the_eigenvalue():
    A = np.diag([-3.0, 1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(ArgumentError, match="eigenvalue -3 is uncontrollable"):
        place(LinearModel(A, B), [-1.0, -2.0])


def test_poles_outside_the_unit_circle_are_placed_and_called_unstable(tmp_path, capsys):
    """Issue 16 section 7: a discrete placement with a pole at z = 2 was "optimal" (exit 0) and then
    failed verify; solve and verify now agree: status "unstable", exit 1 from both."""
    from synth.cli import main

    spec, out = tmp_path / "p.toml", tmp_path / "p.json"
    spec.write_text('name = "p"\n[plant]\nmodel = "linear"\ndiscrete = true\nA = [[1.0, 1.0], [0.0, 1.0]]\n'
                    'B = [[0.0], [1.0]]\n[design]\nmethod = "place"\npoles = [[2.0, 0.0], [0.5, 0.0]]\n')
    assert main(["solve", str(spec), "--out", str(out)]) == 1
    assert "status unstable" in capsys.readouterr().out
    assert json.loads(out.read_text())["status"] == "unstable"
    assert main(["verify", str(out)]) == 1
