"""The networked model of synth.network: plants sharing one channel, held inputs.

Exactness is checked against an independent simulation of the continuous
members (``scipy.integrate.solve_ivp`` with the cost integral as an extra
state) under an arbitrary channel schedule and arbitrary fresh inputs; the
lifted certificate against ``synth.verify.lm_h2_lmi.check_lm_h2_lmi``.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import IP02_A, IP02_B, IP02_E1, IP02_F1, random_plant
from scipy.integrate import solve_ivp

from synth.errors import ArgumentError
from synth.linear import LinearModel, SwitchedModel
from synth.network import Member, network_model
from synth.problems.lmi_check import check_lm_h2_lmi
from synth.synthesis import schedules as sc

T = 0.1
DEG = np.pi / 180
#: The discrete sum against an ODE integration at rtol 1e-12 over 15 periods.
EXACT_RTOL = 1e-10


def ip02(x0) -> Member:
    return Member(LinearModel(IP02_A, IP02_B), IP02_E1, IP02_F1, x0)


@pytest.fixture(scope="module")
def pair():
    return network_model([ip02([0, 4 * DEG, 0, 0]), ip02([0.05, 0, 0, 0])], T)


def _members(rng: np.random.Generator, q: int) -> list[Member]:
    """IP02 (q = 1) or a random plant, a first-order lag and a random 3-state plant, all with q inputs."""
    out = []
    if q == 1:
        out.append(ip02([0.01, 2 * DEG, 0, 0]))
    else:
        A, B = random_plant(rng, 4, q)
        out.append(Member(LinearModel(A, B), rng.standard_normal((2, 4)), rng.standard_normal((2, q)),
                          rng.standard_normal(4)))
    out.append(Member(LinearModel([[-0.7]], rng.standard_normal((1, q))), [[2.0], [0.0]],
                      np.vstack([np.zeros((1, q)), 0.3 * np.ones((1, q))]), [1.5]))
    A, B = random_plant(rng, 3, q)
    out.append(Member(LinearModel(A, B), rng.standard_normal((3, 3)), rng.standard_normal((3, q)),
                      rng.standard_normal(3)))
    return out


def _continuous_run(members: list[Member], schedule, inputs) -> tuple[float, list[np.ndarray]]:
    """Integrate every member with its held input; return the total cost and the final states."""
    x = [m.x0.copy() for m in members]
    v = [np.zeros(m.q) for m in members]
    J = 0.0
    for i, w in zip(schedule, inputs):
        v[i] = np.array(w, float)
        for k, m in enumerate(members):
            A, B, E, F, u = m.model.A, m.model.B, m.E, m.F, v[k]

            def f(t, y, A=A, B=B, E=E, F=F, u=u):
                z = E @ y[:-1] + F @ u
                return np.concatenate([A @ y[:-1] + B @ u, [z @ z]])

            sol = solve_ivp(f, (0.0, T), np.concatenate([x[k], [0.0]]), method="DOP853", rtol=1e-12, atol=1e-14)
            x[k] = sol.y[:-1, -1]
            J += sol.y[-1, -1]
    return J, x


@pytest.mark.parametrize("q", [1, 2])
def test_stage_costs_sum_to_the_continuous_integral(rng, q):
    members = _members(rng, q)
    net = network_model(members, T)
    schedule = [0, 0, 2, 1, 2, 0, 1, 1, 1, 2, 0, 2, 2, 1, 0]
    inputs = rng.standard_normal((len(schedule), q))
    J, xs = _continuous_run(members, schedule, inputs)
    xi, Jd = net.x0.copy(), 0.0
    for i, w in zip(schedule, inputs):
        Jd += net.stage_cost(xi, w, i)
        xi = net.step(xi, w, i)
    assert Jd == pytest.approx(J, rel=EXACT_RTOL)
    for m in range(3):
        np.testing.assert_allclose(net.member_state(xi, m), xs[m], rtol=1e-9, atol=1e-12)
    # The held inputs are the last fresh input each member received.
    for m in range(3):
        last = max(k for k, i in enumerate(schedule) if i == m)
        np.testing.assert_array_equal(net.held_input(xi, m), inputs[last])


def test_sizes_blocks_and_factors(rng):
    net = network_model(_members(rng, 1), T)
    assert (net.modes, net.n, net.q) == (3, 4 + 1 + 3 + 3, 1)
    assert net.states == ((0, 4), (4, 5), (5, 8))
    assert net.inputs == ((8, 9), (9, 10), (10, 11))
    np.testing.assert_array_equal(net.x0[8:], 0.0)
    np.testing.assert_array_equal(net.x0[:4], net.members[0].x0)
    for i in range(3):
        a, b = net.inputs[i]
        A, B = net.A[i], net.B[i]
        # Mode i overwrites v_i(k-1): its columns vanish in A_i and in the cost.
        np.testing.assert_array_equal(A[:, a:b], 0.0)
        np.testing.assert_array_equal(net.costs[i].W[a:b, :], 0.0)
        np.testing.assert_array_equal(B[a:b], np.eye(1))
        for m in range(3):
            if m != i:
                c, d = net.inputs[m]
                np.testing.assert_array_equal(A[c:d, c:d], np.eye(1))
                np.testing.assert_array_equal(A[slice(*net.states[m]), c:d], net.sampled[m].B)
        E, F = net.factors[i]
        EF = np.hstack([E, F])
        np.testing.assert_allclose(EF.T @ EF, net.costs[i].W, rtol=0, atol=1e-12 * np.abs(net.costs[i].W).max())
        np.testing.assert_array_equal(E[:, a:b], 0.0)
        assert E.shape[0] == 5 + 2 + 4  # rank of each member's sampled cost: n_m + q
        V = net.overwritten(i)
        np.testing.assert_array_equal(V[a:b], np.eye(1))
        np.testing.assert_array_equal(np.delete(V, np.s_[a:b], axis=0), 0.0)


def test_the_modes_are_one_switched_model(pair):
    """The network holds its modes once, as a SwitchedModel sampled with T: A, B, period read it."""
    sw = pair.switched
    assert isinstance(sw, SwitchedModel)
    assert (sw.modes, sw.n, sw.m, sw.period) == (2, 10, 1, T)
    assert pair.A is sw.A and pair.B is sw.B and pair.period == T
    assert pair.factors is sw.outputs and len(sw.outputs) == 2  # the sampled cost's factors, per mode
    # Mode 0 serves member 0: its fresh input drives member 0's state block, member 1 keeps v_1.
    np.testing.assert_array_equal(sw.B[0][:4], pair.sampled[0].B)
    np.testing.assert_array_equal(sw.A[0][4:8, 9:10], pair.sampled[1].B)
    np.testing.assert_array_equal(sw.mode(1).closed_loop(np.zeros((1, 10))), sw.A[1])
    assert not sw.A[0].flags.writeable


def test_state_helpers_round_trip(pair):
    xi = np.arange(10.0)
    parts = pair.split(xi)
    np.testing.assert_array_equal(parts.states[1], [4, 5, 6, 7])
    np.testing.assert_array_equal(parts.held[0], [8])
    np.testing.assert_array_equal(pair.augment(parts.states, parts.held), xi)
    np.testing.assert_array_equal(pair.augment(parts.states)[8:], 0.0)
    with pytest.raises(ArgumentError, match="member: expected an index in 0..1 but found 2"):
        pair.member_state(xi, 2)
    with pytest.raises(ArgumentError, match="xi: expected 10 entries but found 9"):
        pair.split(xi[:-1])
    with pytest.raises(ArgumentError, match="mode"):
        pair.step(xi, [1.0], -1)


def test_errors_name_the_argument():
    ip = LinearModel(IP02_A, IP02_B)
    with pytest.raises(ArgumentError, match="at least 2 members") as e:
        network_model([ip02([0, 0, 0, 0])], T)
    assert e.value.argument == "members"
    two = Member(LinearModel(np.eye(2), np.ones((2, 2))), np.eye(2), np.zeros((2, 2)), [1, 0])
    with pytest.raises(ArgumentError, match=r"one input vector at a time\) but found 1 in members\[0\] "
                                            r"and 2 in members\[1\]") as e:
        network_model([ip02([0, 0, 0, 0]), two], T)
    assert e.value.argument == "members[1].model"
    with pytest.raises(ArgumentError, match=r"expected a Member but found dict") as e:
        network_model([ip02([0, 0, 0, 0]), {}], T)
    assert e.value.argument == "members[1]"
    with pytest.raises(ArgumentError, match=r"expected shape \(2, 4\) but found \(2, 3\)") as e:
        Member(ip, np.zeros((2, 3)), IP02_F1, [0, 0, 0, 0])
    assert e.value.argument == "E"
    with pytest.raises(ArgumentError, match=r"expected shape \(2, 1\) but found \(1, 1\)") as e:
        Member(ip, IP02_E1, [[0.1]], [0, 0, 0, 0])
    assert e.value.argument == "F"
    with pytest.raises(ArgumentError, match="expected 4 entries but found 3") as e:
        Member(ip, IP02_E1, IP02_F1, [0, 0, 0])
    assert e.value.argument == "x0"
    with pytest.raises(ArgumentError, match="continuous-time model") as e:
        Member(LinearModel(IP02_A, IP02_B, 0.1), IP02_E1, IP02_F1, [0, 0, 0, 0])
    with pytest.raises(ArgumentError, match="sampling period > 0") as e:
        network_model([ip02([0, 0, 0, 0]), ip02([0, 0, 0, 0])], 0.0)
    assert e.value.argument == "period"


def test_a_member_carries_its_operating_point_and_its_absolute_initial_state():
    """One member type: the plant (None for matrices), the operating point (zeros by default) and the
    absolute x0; the network's xi0 is the deviation x0 - x_eq."""
    ip = LinearModel(IP02_A, IP02_B)
    plain = Member(ip, IP02_E1, IP02_F1, [0.01, 0.02, 0, 0])
    assert plain.plant is None
    np.testing.assert_array_equal(plain.x_eq, np.zeros(4))
    np.testing.assert_array_equal(plain.u_eq, np.zeros(1))
    off = Member(ip, IP02_E1, IP02_F1, [0.5, 0.02, 0, 0], x_eq=[0.25, 0, 0, 0], u_eq=[0.3], name="off")
    np.testing.assert_array_equal(off.deviation, [0.25, 0.02, 0, 0])
    assert not off.x_eq.flags.writeable and not off.x0.flags.writeable
    net = network_model([plain, off], T)
    np.testing.assert_array_equal(net.x0, [0.01, 0.02, 0, 0, 0.25, 0.02, 0, 0, 0, 0])
    np.testing.assert_array_equal(net.members[1].x0, [0.5, 0.02, 0, 0])
    with pytest.raises(ArgumentError, match="expected 4 entries but found 2") as e:
        Member(ip, IP02_E1, IP02_F1, [0, 0, 0, 0], x_eq=[0, 0])
    assert e.value.argument == "x_eq"
    with pytest.raises(ArgumentError, match="expected 1 entries but found 2") as e:
        Member(ip, IP02_E1, IP02_F1, [0, 0, 0, 0], u_eq=[0, 0])
    assert e.value.argument == "u_eq"
    with pytest.raises(ArgumentError, match="finite entries") as e:
        Member(ip, IP02_E1, IP02_F1, [0, 0, 0, 0], x_eq=[0, np.nan, 0, 0])
    assert e.value.argument == "x_eq"


# --- the singular Lyapunov matrices and the lifted certificate ---------------------------------------

@pytest.fixture(scope="module")
def round_robin_certificate(pair):
    """The round robin (1, 2) as two virtual modes with Pi the cyclic permutation, margin 1e-6, unlifted."""
    rr = sc.periodic_riccati(pair.A, pair.B, pair.costs, (0, 1), x0=pair.x0)
    Pi = np.array([[0.0, 1.0], [1.0, 0.0]])
    cert = sc.certify_switching(pair.A, pair.B, pair.costs, (0, 1), rr.K, Pi, x0=pair.x0)
    return rr, cert, Pi


def test_tight_lyapunov_matrices_are_singular_on_the_overwritten_input(pair, round_robin_certificate):
    rr, cert, Pi = round_robin_certificate
    # Zero up to rounding (a few 1e-16 of the matrix's size, depending on the BLAS kernel).
    def negligible(block, whole):
        return np.abs(block).max() <= 1e-12 * np.abs(whole).max()

    for ph in range(2):
        a, b = pair.inputs[ph]
        assert negligible(rr.P[ph][a:b, :], rr.P[ph])
        assert negligible(rr.K[ph][:, a:b], rr.K[ph])
        assert negligible(cert.unlifted[ph][a:b, :], cert.unlifted[ph])
    # The literal certificate fails the check on P_i > 0, though every inequality holds.
    chk = check_lm_h2_lmi(np.array(cert.A), np.array(cert.B), cert.outputs, cert.gains, cert.unlifted, Pi,
                          discrete=True, x0=pair.x0)
    assert not chk.passed
    assert max(chk.lyapunov_min_eig) <= 1e-12


def test_lifted_certificate_passes_the_check(pair, round_robin_certificate):
    rr, cert, Pi = round_robin_certificate
    assert cert.status == "optimal" and cert.lift.method == "lyapunov"
    chk = check_lm_h2_lmi(np.array(cert.A), np.array(cert.B), cert.outputs, cert.gains, cert.lyapunov, Pi,
                          discrete=True, x0=pair.x0)
    assert chk.passed
    assert min(chk.lmi_margin) >= 1e-7
    assert min(cert.lift.min_eig) >= 2.9e-10
    # d = 1e-6 and the lift cost a few 1e-6 on the round-robin cost (measured by this module: 0.2553107).
    assert rr.cost < cert.bound < rr.cost * (1 + 5e-5)
    assert chk.guaranteed == pytest.approx(cert.bound, rel=1e-12)


def test_projector_lift_is_free_at_x0_but_too_small_for_the_check(pair, round_robin_certificate):
    _, cert, Pi = round_robin_certificate
    lift = sc.lift_certificate(np.array(cert.A), np.array(cert.B), cert.outputs, cert.gains, cert.unlifted, Pi,
                               method="projector", kernels=[pair.overwritten(0), pair.overwritten(1)], x0=pair.x0)
    # The proof sketch: margin delta' = delta / 2 after the lift, guarantee unchanged at x0 (zero held inputs).
    assert lift.margin_before == pytest.approx(1e-6 / (1 + 1e-6), rel=1e-4)
    assert min(lift.margins) >= 0.5 * lift.margin_before * (1 - 1e-6)
    assert lift.bound_increase == pytest.approx(0.0, abs=1e-15)
    # ... but eps = 2.5e-10 (measured by this module) is below the check's floor 1e-10 * ||P||.
    assert 1e-10 < lift.eps < 1e-9
    assert max(lift.min_eig) < 1e-10 and not lift.passed


def test_lift_rejects_inequalities_without_margin(pair):
    rr = sc.periodic_riccati(pair.A, pair.B, pair.costs, (0, 1))
    Pi = np.array([[0.0, 1.0], [1.0, 0.0]])
    factors = [pair.factors[0], pair.factors[1]]
    # The exact periodic Riccati solution satisfies the inequalities with equality (margin 0).
    with pytest.raises(ArgumentError, match="margin above 2e-07") as e:
        sc.lift_certificate(np.array(pair.A), np.array(pair.B), factors, rr.K, rr.P, Pi)
    assert e.value.argument == "lyapunov"
    with pytest.raises(ArgumentError, match="method"):
        sc.lift_certificate(np.array(pair.A), np.array(pair.B), factors, rr.K, rr.P, Pi, method="eps")
