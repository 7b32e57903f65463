"""Seed 002 Theorem 2, end to end: the sampled cost stored in an artifact equals the
integral of z'z along the simulated continuous plant with the held input."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import matrix_toml, random_plant

from synth.artifact import build_artifact
from synth.checks.rebuild import rebuild
from synth.pipeline import solve_spec
from synth.sampling import QuadraticCost
from synth.simulate import simulate
from synth.spec import parse_spec

#: Relative agreement required between the ODE integral and the discrete sum (issue 2).
THEOREM2_MATCH = 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_artifact_sampled_cost_equals_continuous_integral(seed):
    rng = np.random.default_rng(1000 + seed)
    n, m = int(rng.integers(2, 5)), int(rng.integers(1, 3))
    A, B = random_plant(rng, n, m)
    L = rng.standard_normal((n + m, n + m))
    W = L @ L.T + 0.05 * np.eye(n + m)
    T = float(rng.uniform(0.05, 0.4))
    x0 = rng.standard_normal(n)
    text = f"""
name = "random-{seed}"
[plant]
model = "linear"
A = {matrix_toml(A)}
B = {matrix_toml(B)}
[sampling]
period = {T!r}
[design]
method = "lqr"
Q = {matrix_toml(W[:n, :n])}
R = {matrix_toml(W[n:, n:])}
N = {matrix_toml(W[:n, n:])}
x0 = {list(map(float, x0))}
"""
    spec = parse_spec(text)
    art = build_artifact(solve_spec(spec))
    rb = rebuild(art)
    Ed = np.array(art["discretization"]["outputs"][0]["Ed"])
    Fd = np.array(art["discretization"]["outputs"][0]["Fd"])
    sampled = QuadraticCost.from_output(Ed, Fd)
    continuous = QuadraticCost.from_weights(art["design"]["Q"], art["design"]["R"], art["design"]["N"], n=n, m=m)
    tr = simulate(rb.model, rb.controller, x0, t_final=40 * T, period=T, cost=continuous, sampled_cost=sampled,
                  rtol=1e-12, atol=1e-14)
    assert tr.cost > 0
    assert abs(tr.cost - tr.sampled_cost) <= THEOREM2_MATCH * tr.sampled_cost
    P = np.array(art["controller"]["lyapunov"][0])
    assert art["costs"]["guaranteed"] == pytest.approx(float(x0 @ P @ x0), rel=1e-12)


def test_open_loop_held_input_is_exact(rng):
    """Theorem 2 does not need a stabilizing controller: any held input sequence works."""
    n, m = 3, 2
    A, B = random_plant(rng, n, m)
    E, F = rng.standard_normal((2, n)), rng.standard_normal((2, m))
    T = 0.25
    from synth.linear import LinearModel
    from synth.sampling import discretize_cost

    model = LinearModel(A, B)
    c = QuadraticCost.from_output(E, F)
    Wd = discretize_cost(model, c, T)
    K = rng.standard_normal((m, n))  # arbitrary, possibly destabilizing
    tr = simulate(model, lambda x: -K @ x, rng.standard_normal(n), t_final=12 * T, period=T, cost=c,
                  sampled_cost=Wd, rtol=1e-12, atol=1e-14)
    assert abs(tr.cost - tr.sampled_cost) <= THEOREM2_MATCH * tr.sampled_cost
