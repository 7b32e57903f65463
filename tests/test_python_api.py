"""The object-first Python API beside the spec (issue 17): a python-control StateSpace wherever a
linear plant is, designs written and verified without a spec, the names exported from ``synth``."""

from __future__ import annotations

import control
import numpy as np
import pytest

import synth
from synth.errors import ArgumentError
from synth.linear import LinearModel, as_model
from synth.network import Member

#: The double integrator x'' = u.
A2 = [[0.0, 1.0], [0.0, 0.0]]
B2 = [[0.0], [1.0]]


def _ss(dt=0, **kw):
    return control.ss(A2, B2, np.eye(2), np.zeros((2, 1)), dt, **kw)


def test_a_statespace_is_a_linear_plant_of_its_time_base():
    """dt = 0 is continuous time, a number the period of a discrete-time model; labels the user
    gave become the names, python-control's generic x[0], u[0] do not."""
    c = as_model(_ss())
    assert isinstance(c, LinearModel) and c.period is None and c.state_names == ("x1", "x2")
    d = as_model(_ss(0.1, states=["p", "v"], inputs=["F"]))
    assert d.period == 0.1 and d.state_names == ("p", "v") and d.input_names == ("F",)
    np.testing.assert_array_equal(d.A, A2)


def test_lqr_of_a_discrete_statespace_is_a_discrete_design():
    """The period of a discrete StateSpace is the design's: the discrete Riccati equation, and the same
    gain as control.dlqr on that system."""
    sysd = control.c2d(_ss(), 0.1, method="zoh")
    cost = synth.QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1)
    d = synth.lqr(sysd, cost)
    assert d.sampled and d.period == pytest.approx(0.1) and d.solver == "scipy.linalg.solve_discrete_are"
    K, _, _ = control.dlqr(sysd, np.eye(2), [[1.0]])
    np.testing.assert_allclose(d.controller.K, K, rtol=1e-9)
    assert np.max(np.abs(d.closed_loop_eigenvalues)) < 1


def test_every_linear_plant_argument_takes_a_statespace():
    """place, lm_h2, discretize, discretize_cost and a network member take one as they take a LinearModel."""
    sys_c = _ss()
    model = LinearModel(A2, B2)
    np.testing.assert_allclose(synth.discretize(sys_c, 0.1).A, synth.discretize(model, 0.1).A)
    cost = synth.QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1)
    np.testing.assert_allclose(synth.discretize_cost(sys_c, cost, 0.1).W, synth.discretize_cost(model, cost, 0.1).W)
    placed = synth.place(sys_c, [-1.0, -2.0])
    np.testing.assert_allclose(np.sort(placed.closed_loop_eigenvalues.real), [-2.0, -1.0], rtol=1e-9)
    outputs = [(np.vstack([np.eye(2), np.zeros((1, 2))]), [[0.0], [0.0], [1.0]]),
               (np.vstack([3 * np.eye(2), np.zeros((1, 2))]), [[0.0], [0.0], [0.5]])]
    a = synth.lm_h2(sys_c, outputs, [1.0, 0.0], period=0.1, step=0.5)
    b = synth.lm_h2(model, outputs, [1.0, 0.0], period=0.1, step=0.5)
    assert a.status == b.status == "optimal" and a.guaranteed == pytest.approx(b.guaranteed, rel=1e-12)
    m = Member(sys_c, np.eye(2), np.zeros((2, 1)), [1.0, 0.0])
    assert isinstance(m.model, LinearModel)


@pytest.mark.parametrize("bad, found", [(True, "dt=True"), ("tf", "TransferFunction"), (3, "int")])
def test_a_plant_that_is_not_one_is_an_argument_error_naming_the_argument(bad, found):
    value = {True: _ss(True), "tf": control.tf([1.0], [1.0, 1.0]), 3: 3}[bad]
    cost = synth.QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1)
    with pytest.raises(ArgumentError, match=found) as exc:
        synth.lqr(value, cost)
    assert exc.value.argument == "model"
    with pytest.raises(ArgumentError) as exc:
        synth.lqr(synth.discretize(LinearModel(A2, B2), 0.1), cost, continuous_model=value)
    assert exc.value.argument == "continuous_model"
