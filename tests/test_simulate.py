"""The closed-loop simulator: hold, saturation, noise, falls, plots."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PLANTS_DIR

import synth.simulate as simulate_mod
import synth.simulate.hold as hold_mod
import synth.simulate.interconnect as interconnect_mod
from synth.cli import main
from synth.controllers.state_feedback import BudgetedSwitchedFeedback, StateFeedback, SwitchedStateFeedback
from synth.linear import LinearModel, SwitchedModel
from synth.plants import CartPole, Furuta
from synth.sampling import QuadraticCost, sample
from synth.simulate import CONVERGED, DIVERGED, FELL, default_horizon, simulate
from synth.synthesis.lqr import lqr

DOUBLE_INT = LinearModel([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])


def _lqr(model):
    return lqr(model, QuadraticCost.from_weights(np.eye(model.n), np.eye(model.m), n=model.n, m=model.m))


def test_continuous_lqr_cost_equals_riccati():
    """integral of x'Qx + u'Ru along the simulated loop = x0' P x0 (the Riccati certificate)."""
    d = _lqr(DOUBLE_INT)
    c = QuadraticCost.from_weights(np.eye(2), np.eye(1), n=2, m=1)
    x0 = np.array([1.0, -0.5])
    T = default_horizon(d.closed_loop_eigenvalues, None)
    tr = simulate(DOUBLE_INT, d.controller, x0, t_final=T, cost=c)
    assert tr.status == CONVERGED
    assert tr.cost == pytest.approx(x0 @ d.P @ x0, rel=1e-7)


@pytest.mark.slow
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
    assert main(["solve", str(PLANTS_DIR / "furuta-lqr.toml"), "--out", str(art), "-q"]) == 0
    png = tmp_path / "a.png"
    csv = tmp_path / "a.csv"
    assert main(["simulate", str(art), "--plot", str(png), "--csv", str(csv), "--t-final", "3"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape[1] == 1 + 4 + 1 + 1
    assert "nonlinear furuta" in capsys.readouterr().out


class _DiscretePI:
    """u[k] = -(kp e[k] + ki T sum e): a sampled controller with memory (reset/step)."""

    def __init__(self, kp: float, ki: float, T: float):
        self.kp, self.ki, self.T = kp, ki, T
        self.calls = 0

    def reset(self, dy0):
        self.acc = 0.0
        self.calls = 0

    def step(self, dy):
        self.calls += 1
        self.acc += self.T * dy[0]
        return np.array([-(self.kp * dy[0] + self.ki * self.acc)])


class _FilteredPD:
    """u = -(kp x + kd v_f), v_f = dirty derivative of x: s/(tau s + 1), a dynamic controller."""

    n_states = 1

    def __init__(self, kp: float, kd: float, tau: float):
        self.kp, self.kd, self.tau = kp, kd, tau

    def initial_state(self, dy0):
        return np.array([dy0[0]])  # filter state z with v_f = (x - z) / tau, starting at rest

    def output(self, xc, dy, t):
        vf = (dy[0] - xc[0]) / self.tau
        return np.array([-(self.kp * dy[0] + self.kd * vf)])

    def derivative(self, xc, dy, t):
        return np.array([(dy[0] - xc[0]) / self.tau])


def test_sampled_controller_with_memory_is_stepped_once_per_sample():
    plant = LinearModel([[-1.0]], [[1.0]])
    pi = _DiscretePI(2.0, 1.0, 0.1)
    tr = simulate(plant, pi, np.array([1.0]), t_final=20.0, period=0.1)
    assert pi.calls == 200
    assert tr.status == CONVERGED


def test_a_rule_with_memory_keeps_its_last_mode_at_the_horizon():
    """The point at t_final holds the last sample's input and mode (it used to be recorded in mode 0,
    a switch the rule never made, counted in Trajectory.switches)."""
    model = SwitchedModel(([[-0.2, 2.0], [-2.0, -0.2]], [[-0.1, 3.0], [-1.5, 0.0]]), ([[0.0], [1.0]], [[1.0], [0.5]]))
    outs = [(np.eye(2), np.zeros((2, 1))), (np.eye(2), np.ones((2, 1)))]
    rule = BudgetedSwitchedFeedback((np.array([[1.0, 2.0]]), np.array([[0.5, 1.0]])),
                                    (np.diag([1.0, 2.0]), np.diag([2.0, 1.0])), outs, hysteresis=0.5)
    tr = simulate(model, rule, np.array([1.0, -1.0]), t_final=3.0, period=0.1)
    assert tr.mode[-2] == rule.last_mode == 1
    assert tr.mode[-1] == tr.mode[-2]
    assert tr.switches == np.count_nonzero(np.diff(tr.mode[::4]))


def test_dynamic_controller_matches_its_exact_limit():
    """A dirty-derivative PD with a fast filter approaches the PD on the exact velocity."""
    plant = DOUBLE_INT
    exact = simulate(plant, StateFeedback([[4.0, 2.0]]), np.array([1.0, 0.0]), t_final=8.0)
    filt = simulate(plant, _FilteredPD(4.0, 2.0, 1e-3), np.array([1.0, 0.0]), t_final=8.0, n_inputs=1)
    assert filt.status == CONVERGED
    np.testing.assert_allclose(filt.x[-200:, 0], exact.x[-200:, 0], atol=5e-3)


def test_disturbance_pulse_moves_the_state():
    """A 0.1 s input pulse of the double integrator at rest: velocity jumps by amplitude x duration."""
    def pulse(t):
        return np.array([10.0 if t < 0.1 else 0.0])

    tr = simulate(DOUBLE_INT, StateFeedback([[0.0, 0.0]]), np.zeros(2), t_final=0.5, period=0.01,
                  disturbance=pulse)
    assert tr.x[-1, 1] == pytest.approx(1.0, rel=1e-6)


def test_fast_hold_stops_a_diverging_run_where_it_leaves_the_bound():
    """Regression: after the state overflowed, the batch returned uninitialized memory with t_end at
    the horizon.  Now each run stops at the divergence bound with finite states, the others go on."""
    from synth.simulate import DIVERGENCE_BOUND, simulate_fast_hold

    model = LinearModel(np.diag([-1.0, 5.0]), np.array([[1.0], [1.0]]))
    zero = StateFeedback(np.zeros((1, 2)))
    stable, unstable = simulate_fast_hold(model, zero, np.array([[1.0, 0.0], [0.0, 1.0]]), t_final=100.0,
                                          hold=0.1)
    assert stable.status == "converged" and stable.t_end == pytest.approx(100.0)
    assert unstable.status == "diverged" and unstable.t_end < 5.0
    assert unstable.t.size == unstable.x.shape[0] == unstable.u.shape[0] == unstable.mode.size
    assert np.isfinite(unstable.x).all() and np.isfinite(unstable.cost)
    assert np.linalg.norm(unstable.x[-1]) <= DIVERGENCE_BOUND
    huge = simulate_fast_hold(model, StateFeedback(np.array([[1e300, 1e300]])), np.array([1.0, 1.0]),
                              t_final=100.0, hold=0.1)
    assert huge.status == "diverged" and huge.t_end == 0.0 and np.isfinite(huge.x).all()


# --------------------------------------------------------------------------------------------
# Sample-and-hold without solve_ivp: exact steps of a linear plant, checked RK4 of a nonlinear
# one; the reference is the ODE path, forced by refusing the fast step
# --------------------------------------------------------------------------------------------


def _forced_ode(monkeypatch):
    monkeypatch.setattr(hold_mod.ExactHold, "step", lambda self, *a: None)
    monkeypatch.setattr(hold_mod.RK4Hold, "step", lambda self, *a: None)


def _random_loop(rng, n, m, shift):
    A = rng.standard_normal((n, n)) - shift * np.eye(n)
    return LinearModel(A, rng.standard_normal((n, m))), StateFeedback(0.3 * rng.standard_normal((m, n)))


def _agree(a, b, rtol=1e-8):
    assert a.status == b.status and a.x.shape == b.x.shape
    np.testing.assert_allclose(a.t, b.t, rtol=0, atol=1e-12)
    assert np.abs(a.x - b.x).max() <= rtol * np.abs(b.x).max()
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=rtol * np.abs(b.u).max())
    assert a.cost == pytest.approx(b.cost, rel=rtol)
    np.testing.assert_array_equal(a.mode, b.mode)


@pytest.mark.parametrize("shift", [1.5, 0.0])  # stable and unstable open loops
def test_held_linear_plant_is_stepped_exactly(monkeypatch, shift):
    """Exact propagation over each held period = the ODE path (points, inputs, cost), also off x_eq."""
    rng = np.random.default_rng(7)
    c = QuadraticCost.from_weights(np.eye(3), np.eye(2), 0.1 * np.ones((3, 2)), n=3, m=2)
    runs = []
    for _ in range(2):
        mdl, ctrl = _random_loop(rng, 3, 2, shift)
        x0, x_eq, u_eq = rng.standard_normal(3), rng.standard_normal(3), rng.standard_normal(2)
        kw = dict(t_final=1.5, period=0.05, cost=c, x_eq=x_eq, u_eq=u_eq, saturation=3.0, points_per_period=3)
        runs.append((mdl, ctrl, x0, kw))
    fast = [simulate(mdl, ctrl, x0, **kw) for mdl, ctrl, x0, kw in runs]
    _forced_ode(monkeypatch)
    for tr, (mdl, ctrl, x0, kw) in zip(fast, runs):
        _agree(tr, simulate(mdl, ctrl, x0, **kw))
        assert tr.x.shape == (3 * 30 + 1, 3)


def test_held_switched_plant_follows_the_controller_mode(monkeypatch):
    model = SwitchedModel(([[-0.2, 2.0], [-2.0, -0.2]], [[-0.1, 3.0], [-1.5, 0.0]]), ([[0.0], [1.0]], [[1.0], [0.5]]))
    ctrl = SwitchedStateFeedback((np.array([[1.0, 2.0]]), np.array([[0.5, 1.0]])),
                                 (np.diag([1.0, 2.0]), np.diag([2.0, 1.0])))
    costs = [QuadraticCost.from_weights(np.eye(2), w * np.eye(1), n=2, m=1) for w in (1.0, 3.0)]
    x0 = np.array([1.0, -1.0])
    fast = simulate(model, ctrl, x0, t_final=2.0, period=0.1, cost=costs)
    assert fast.switches > 0
    _forced_ode(monkeypatch)
    _agree(fast, simulate(model, ctrl, x0, t_final=2.0, period=0.1, cost=costs))


def test_held_lqr_cost_equals_riccati():
    """A discrete LQR on the exact sampled model and cost: integral of z'z along the held loop
    = sum of the sampled stage costs = x0' P x0 (Theorem 2 and the Riccati certificate)."""
    c = QuadraticCost.from_weights(np.eye(2), np.eye(1), n=2, m=1)
    T = 0.01
    sp = sample(DOUBLE_INT, T, [c])
    d = lqr(sp.discrete, sp.costs[0])
    x0 = np.array([1.0, -0.5])
    t_final = default_horizon(d.closed_loop_eigenvalues, T)
    tr = simulate(DOUBLE_INT, d.controller, x0, t_final=t_final, period=T, cost=c, sampled_cost=sp.costs[0])
    assert tr.status == CONVERGED
    assert tr.cost == pytest.approx(x0 @ d.P @ x0, rel=1e-9)
    assert tr.sampled_cost == pytest.approx(tr.cost, rel=1e-10)


def _furuta_lqr(T):
    plant = Furuta.from_params()
    x_eq, u_eq = plant.equilibrium()
    c = QuadraticCost.from_weights(np.eye(4), np.eye(1), n=4, m=1)
    sp = sample(plant.linearize(), T, [c])
    return plant, x_eq, u_eq, c, lqr(sp.discrete, sp.costs[0]).controller


def test_nonlinear_held_plant_by_checked_rk4(monkeypatch):
    """At a short period the RK4 steps (solve_ivp for a few periods only) agree with the ODE path."""
    T = 1e-3
    plant, x_eq, u_eq, c, ctrl = _furuta_lqr(T)
    x0 = x_eq + np.array([0.0, 0.0, 0.1, 0.0])
    kw = dict(t_final=0.25, period=T, x_eq=x_eq, u_eq=u_eq, cost=c, angle_limits={2: np.pi / 2})
    calls = []
    real = interconnect_mod.solve_ivp
    monkeypatch.setattr(interconnect_mod, "solve_ivp", lambda *a, **k: calls.append(1) or real(*a, **k))
    fast = simulate(plant.dynamics, ctrl, x0, **kw)
    assert len(calls) < 0.1 * 250
    _forced_ode(monkeypatch)
    _agree(fast, simulate(plant.dynamics, ctrl, x0, **kw), rtol=1e-8)


def test_nonlinear_long_period_falls_back_to_the_ode_path(monkeypatch):
    """Where the RK4 estimate fails (a period long for the plant) the run is the ODE path's."""
    T = 0.05
    plant, x_eq, u_eq, c, ctrl = _furuta_lqr(T)
    x0 = x_eq + np.array([0.0, 0.0, 0.1, 0.0])
    kw = dict(t_final=0.5, period=T, x_eq=x_eq, u_eq=u_eq, cost=c)
    fast = simulate(plant.dynamics, ctrl, x0, **kw)
    _forced_ode(monkeypatch)
    ode = simulate(plant.dynamics, ctrl, x0, **kw)
    np.testing.assert_array_equal(fast.x, ode.x)
    assert fast.cost == ode.cost


@pytest.mark.parametrize("linear", [False, True])
def test_events_end_a_held_run_at_the_same_point(monkeypatch, linear):
    """A pendulum falling (nonlinear) or a diverging loop (linear) at a short period: the run
    stops where the ODE path locates the event."""
    if linear:
        plant, ctrl, x0 = LinearModel([[50.0]], [[1.0]]), StateFeedback([[1.0]]), np.array([1.0])
        kw = dict(t_final=1.0, period=1e-3)
    else:
        plant, ctrl = Furuta.from_params().dynamics, StateFeedback(np.zeros((1, 4)))
        x0 = np.array([0, 0, 0.5, 0])
        kw = dict(t_final=1.0, period=1e-3, angle_limits={2: np.pi / 2})
    fast = simulate(plant, ctrl, x0, **kw)
    _forced_ode(monkeypatch)
    ode = simulate(plant, ctrl, x0, **kw)
    assert fast.status == ode.status == (DIVERGED if linear else FELL)
    assert fast.t_end == pytest.approx(ode.t_end, rel=1e-9)
    assert fast.t.size == ode.t.size
    if linear:
        assert np.linalg.norm(fast.x[-1]) == pytest.approx(simulate_mod.DIVERGENCE_BOUND, rel=1e-6)
    else:
        assert abs(fast.x[-1, 2]) == pytest.approx(np.pi / 2, rel=1e-6)


@pytest.mark.slow
def test_short_period_cartpole_agrees_with_the_ode_path(monkeypatch):
    """The IP02 cart-pole under a sampled LQR at T = 1e-4 (5000 periods): the linear model's exact
    steps and the nonlinear plant's RK4 steps agree with solve_ivp period by period."""
    plant = CartPole.from_params("identified")
    x_eq, u_eq = plant.equilibrium()
    T = 1e-4
    c = QuadraticCost.from_weights(np.diag([10.0, 10.0, 1.0, 1.0]), np.eye(1), n=4, m=1)
    model = plant.linearize()
    sp = sample(model, T, [c])
    ctrl = lqr(sp.discrete, sp.costs[0]).controller
    x0 = np.array([0.0, 4 * np.pi / 180, 0.0, 0.0])
    nl_kw = dict(t_final=0.5, period=T, x_eq=x_eq, u_eq=u_eq, cost=c, angle_limits={1: np.pi / 2})
    lin_kw = dict(t_final=0.5, period=T, cost=c, sampled_cost=sp.costs[0])
    fast = [simulate(plant.dynamics, ctrl, x0, **nl_kw), simulate(model, ctrl, x0, **lin_kw)]
    _forced_ode(monkeypatch)
    ode = [simulate(plant.dynamics, ctrl, x0, **nl_kw), simulate(model, ctrl, x0, **lin_kw)]
    for a, b in zip(fast, ode):
        _agree(a, b, rtol=1e-9)
    assert fast[1].cost == pytest.approx(fast[1].sampled_cost, rel=1e-12)
