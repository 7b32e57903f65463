"""The closed-loop simulator: hold, saturation, noise, falls, plots."""

from __future__ import annotations

import numpy as np
import pytest

from synth.cli import main
from synth.controller import StateFeedback
from synth.linear import LinearModel
from synth.plants import Furuta
from synth.sampling import QuadraticCost
from synth.simulate import CONVERGED, DIVERGED, FELL, default_horizon, simulate
from synth.synthesis.lqr import lqr

from conftest import PLANTS_DIR

DOUBLE_INT = LinearModel([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])


def _lqr(model):
    return lqr(model, QuadraticCost.from_weights(np.eye(model.n), np.eye(model.m), n=model.n, m=model.m))


def test_continuous_lqr_cost_equals_riccati():
    """integral of x'Qx + u'Ru along the simulated loop = x0' P x0 (the Riccati certificate)."""
    d = _lqr(DOUBLE_INT)
    c = QuadraticCost.from_weights(np.eye(2), np.eye(1), n=2, m=1)
    x0 = np.array([1.0, -0.5])
    T = default_horizon(d.certificates["closed_loop_eigenvalues"], None)
    tr = simulate(DOUBLE_INT, d.controller, x0, t_final=T, cost=c)
    assert tr.status == CONVERGED
    assert tr.cost == pytest.approx(x0 @ d.certificates["P"] @ x0, rel=1e-7)


def test_fast_hold_approaches_continuous_loop():
    d = _lqr(DOUBLE_INT)
    c = QuadraticCost.from_weights(np.eye(2), np.eye(1), n=2, m=1)
    x0 = np.array([1.0, 0.0])
    cont = simulate(DOUBLE_INT, d.controller, x0, t_final=15, cost=c)
    held = simulate(DOUBLE_INT, d.controller, x0, t_final=15, period=1e-3, cost=c)
    assert held.cost == pytest.approx(cont.cost, rel=2e-3)


def test_saturation_clips_and_is_reported():
    ctrl = StateFeedback([[10.0, 5.0]])
    tr = simulate(DOUBLE_INT, ctrl, np.array([1.0, 0.0]), t_final=5, period=0.01, saturation=2.0)
    assert np.abs(tr.u).max() == pytest.approx(2.0)
    assert tr.saturated
    free = simulate(DOUBLE_INT, ctrl, np.array([0.01, 0.0]), t_final=1, period=0.01, saturation=2.0)
    assert not free.saturated


def test_noise_is_seeded():
    ctrl = StateFeedback([[1.0, 1.5]])
    a = simulate(DOUBLE_INT, ctrl, np.array([1.0, 0.0]), t_final=2, period=0.05, noise_std=0.01, seed=3)
    b = simulate(DOUBLE_INT, ctrl, np.array([1.0, 0.0]), t_final=2, period=0.05, noise_std=0.01, seed=3)
    c = simulate(DOUBLE_INT, ctrl, np.array([1.0, 0.0]), t_final=2, period=0.05, noise_std=0.01, seed=4)
    np.testing.assert_array_equal(a.u, b.u)
    assert np.abs(a.u - c.u).max() > 0


def test_unstable_loop_is_detected():
    tr = simulate(LinearModel([[1.0]], [[1.0]]), StateFeedback([[-1.0]]), np.array([1.0]), t_final=50)
    assert tr.status == DIVERGED


def test_pendulum_falls_without_control():
    """The upright Furuta pendulum falls (|theta_u| > pi/2) with zero input."""
    plant = Furuta.from_params()
    tr = simulate(plant.dynamics, StateFeedback(np.zeros((1, 4))), np.array([0, 0, 0.05, 0]), t_final=10,
                  angle_limits={2: np.pi / 2})
    assert tr.status == FELL
    assert abs(tr.x[-1, 2]) == pytest.approx(np.pi / 2, rel=1e-6)


def test_simulate_command_plots(tmp_path, capsys):
    art = tmp_path / "a.json"
    assert main(["solve", str(PLANTS_DIR / "furuta-lqr-appendix-c.toml"), "--out", str(art), "-q"]) == 0
    png = tmp_path / "a.png"
    csv = tmp_path / "a.csv"
    assert main(["simulate", str(art), "--plot", str(png), "--csv", str(csv), "--t-final", "3"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape[1] == 1 + 4 + 1 + 1
    assert "nonlinear furuta" in capsys.readouterr().out
