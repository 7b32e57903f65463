"""Coupled Riccati equations split into independent blocks of states (synth.problems.riccati_blocks).

The split must be exact: on networks of plants on one channel (seed 002 section 4: one block per
member) the assembled solution, gains, costs, gradients and spectral radius equal those of the
unsplit problem to the conditioning of the equations, a point infeasible for one member is
certified infeasible for the whole, and data that do not split are solved as one problem.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import IP02_A, IP02_B, IP02_E1, IP02_F1, random_plant

from synth import tolerances
from synth.linear import LinearModel
from synth.network import Member, network_model
from synth.problems import coupled_riccati as crmod
from synth.problems import riccati_blocks as rb
from synth.synthesis import schedules as sc

DEG = np.pi / 180
#: Relative agreement of the split and unsplit routes (both dense here; observed 1e-13).
MATCH = 1e-9


def _network(rng: np.random.Generator, q: int, T: float = 0.1):
    """An IP02 (q = 1) or random 4-state member, a first-order lag and a random 3-state member."""
    members = []
    if q == 1:
        members.append(Member(LinearModel(IP02_A, IP02_B), IP02_E1, IP02_F1, [0.01, 2 * DEG, 0, 0]))
    else:
        A, B = random_plant(rng, 4, q)
        members.append(Member(LinearModel(A, B), rng.standard_normal((2, 4)), rng.standard_normal((2, q)),
                              rng.standard_normal(4)))
    members.append(Member(LinearModel([[-0.7]], rng.standard_normal((1, q))), [[2.0], [0.0]],
                          np.vstack([np.zeros((1, q)), 0.3 * np.ones((1, q))]), [1.5]))
    A, B = random_plant(rng, 3, q)
    members.append(Member(LinearModel(A, B), rng.standard_normal((3, 3)), rng.standard_normal((3, q)),
                          rng.standard_normal(3)))
    return network_model(members, T)


def _problems(net, margin: float = 1e-4):
    E = [f[0] for f in net.factors]
    F = [f[1] for f in net.factors]
    kw = {"discrete": True, "margin": margin}
    return (rb.riccati_problem(list(net.A), list(net.B), E, F, **kw),
            rb.riccati_problem(list(net.A), list(net.B), E, F, split=False, **kw))


def _cyclic(order, N: int) -> np.ndarray:
    Pi = np.zeros((N, N))
    for a, i in enumerate(order):
        Pi[order[(a + 1) % len(order)], i] = 1.0
    return Pi


def _rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(np.asarray(b)).max(), 1e-300))


def test_a_network_splits_into_its_members_and_a_coupled_plant_does_not(rng):
    net = _network(rng, 2)
    split, whole = _problems(net)
    sizes = [b - a for a, b in net.states]
    # each member's block: its states and its held inputs (the augmented state xi)
    assert isinstance(split, rb.BlockRiccatiProblem)
    assert sorted(len(b) for b in split.blocks) == sorted(k + 2 for k in sizes)  # q = 2 held inputs each
    assert sorted(i for b in split.blocks for i in b) == list(range(net.n))
    assert isinstance(whole, crmod.CoupledRiccatiProblem)
    # mode i's inputs reach member i's block only
    for c, cols in enumerate(split.columns):
        assert sum(len(x) > 0 for x in cols) == 1
    # one entry coupling two members joins their blocks
    A = [a.copy() for a in net.A]
    b0, b1 = split.blocks[0], split.blocks[1]
    A[0][b0[0], b1[0]] = 1e-3
    joined = rb.state_blocks(A, list(net.B), [f[0] for f in net.factors], [f[1] for f in net.factors])
    assert len(joined) == len(split.blocks) - 1
    # the IP02 alone does not split
    one = rb.riccati_problem([IP02_A], [IP02_B], [IP02_E1], [IP02_F1], discrete=False)
    assert isinstance(one, crmod.CoupledRiccatiProblem)


@pytest.mark.parametrize("q", [1, 2])
def test_the_split_solution_is_the_unsplit_one(rng, q):
    net = _network(rng, q)
    split, whole = _problems(net)
    N = net.modes
    rr = sc.best_round_robin(net.A, net.B, net.costs, net.x0)
    cyc = _cyclic(tuple(rr.solution.schedule), N)
    for Pi in (cyc, 0.8 * cyc + 0.1 * np.eye(N) + 0.1 / N, np.full((N, N), 1.0 / N)):
        a = split.solve(Pi, x0=net.x0)
        b = whole.solve(Pi, x0=net.x0)
        assert a.status == b.status
        if not b.feasible:
            continue
        assert max(abs(x / y - 1) for x, y in zip(a.costs, b.costs)) < MATCH
        assert max(_rel(x, y) for x, y in zip(a.P, b.P)) < MATCH
        assert max(_rel(x, y) for x, y in zip(a.K, b.K)) < MATCH
        assert a.objective_mode == b.objective_mode
        assert abs(a.spectral_radius / b.spectral_radius - 1) < MATCH
        for k in range(N):
            assert _rel(a.gradient(net.x0, mode=k).gradient, b.gradient(net.x0, mode=k).gradient) < 1e-7
        # the strict lift is strictly feasible: P_i - Acl_i' X_i Acl_i - Ecl_i' Ecl_i > 0 at the margin
        S = a.strict_lyapunov(1e-6)
        X = np.einsum("ji,jab->iab", Pi, np.stack(S))
        for i in range(N):
            E, F = net.factors[i]
            Acl = net.A[i] - net.B[i] @ a.K[i]
            Ecl = E - F @ a.K[i]
            gap = (1 - split.margin) * S[i] - Acl.T @ X[i] @ Acl - Ecl.T @ Ecl
            assert np.linalg.eigvalsh(0.5 * (gap + gap.T)).min() > 0


def test_a_point_infeasible_for_one_member_is_certified_infeasible_for_the_whole(rng):
    net = _network(rng, 1)
    split, whole = _problems(net)
    N = net.modes
    # member 1 (the unstable IP02) is never served again once left: pi_{j,1} only to others, and no
    # mode returns to it
    Pi = np.zeros((N, N))
    Pi[1, 0] = 1.0
    Pi[2, 1] = Pi[1, 2] = 1.0
    a = split.solve(Pi, x0=net.x0)
    b = whole.solve(Pi, x0=net.x0)
    assert b.status == crmod.INFEASIBLE
    assert a.status == crmod.INFEASIBLE
    assert "block 1 of 3" in a.reason
    assert split.necessary_condition(Pi) is None or "block" in split.necessary_condition(Pi)
    if a.certificate:  # a cone certificate: padded with zeros to the full states
        Z = a.certificate
        assert all(z.shape == (net.n, net.n) for z in Z)
        assert all(np.linalg.eigvalsh(z).min() >= -1e-12 * np.abs(z).max() for z in Z)


@pytest.mark.parametrize("q", [1, 2])
def test_a_periodic_schedule_solved_member_by_member_is_the_whole_solution(rng, q):
    """The periodic Riccati equation of a schedule splits like the coupled one (schedules.periodic.split_modes):
    the blocks' solutions side by side are the whole one, cost, gains and monodromy radius."""
    from synth.synthesis.schedules import periodic
    from synth.synthesis.schedules.modes import mode_data

    net = _network(rng, q)
    d = mode_data(net.A, net.B, net.costs)
    parts = periodic.split_modes(d)
    assert len(parts) == net.modes
    for s in ((0, 1, 2), (0, 1, 0, 2), (2, 0, 1, 1, 0)):
        whole = periodic._periodic_riccati(d, s, net.x0, 20000, tolerances.PERIODIC_RICCATI, 8)
        split = [periodic._periodic_riccati(dc, s, net.x0[list(idx)], 20000, tolerances.PERIODIC_RICCATI, 8)
                 for idx, dc in parts]
        assert all(p.status == whole.status for p in split)
        if whole.status != sc.OPTIMAL:
            continue
        assert abs(sum(p.cost for p in split) / whole.cost - 1) < MATCH
        assert abs(max(p.monodromy_radius for p in split) / whole.monodromy_radius - 1) < MATCH
        for ph in range(len(s)):
            for (idx, _), p in zip(parts, split):
                assert _rel(p.P[ph], whole.P[ph][np.ix_(idx, idx)]) < MATCH
                # relative to the whole gain: a block the phase does not serve has zero gain, the whole
                # rounding-level entries there
                gap = np.abs(p.K[ph] - whole.K[ph][:, list(idx)]).max()
                assert gap <= MATCH * np.abs(whole.K[ph]).max()
        # the public route gives the same (the whole's lifted DARE here, the blocks when it fails)
        pub = sc.periodic_riccati(net.A, net.B, net.costs, s, x0=net.x0)
        assert abs(pub.cost / whole.cost - 1) < MATCH
