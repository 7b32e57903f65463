"""Reference costs of switched systems without LMIs: periodic Riccati, schedules, relaxed DP.

Pinned numbers were measured by this module (synth.synthesis.schedules on the
networks of synth.network, IP02 of seed 002 eq. (47), T = 0.1 s, mode-1 output
for every cart) and agree with the figures quoted in the networked-control
issue where it gives them: best cyclic schedule of the trio 0.4359, the
schedule 1,3,1,3,2,2,1,3,1,2 then cyclic 0.4013, no tested Pi below 0.438.
"""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest
import scipy.linalg
from conftest import IP02_A, IP02_B, IP02_E1, IP02_F1, random_plant

from synth import tolerances
from synth.errors import ArgumentError
from synth.linear import DISCRETE_STEP, LinearModel, SwitchedModel
from synth.network import Member, network_model
from synth.problems import lyapunov_metzler as lmp
from synth.problems.lmi_check import check_lm_h2_lmi
from synth.sampling import QuadraticCost
from synth.synthesis import grid as gridmod
from synth.synthesis import schedules as sc

T = 0.1
DEG = np.pi / 180
#: Costs printed to 6 digits by benchmarks/explore_network.py: half a unit of the last one, relative.
PIN_RTOL = 2e-6
X4 = [0, 4 * DEG, 0, 0]
X5CM = [0.05, 0, 0, 0]
XM2 = [0, -2 * DEG, 0, 0]


def ip02(x0) -> Member:
    return Member(LinearModel(IP02_A, IP02_B), IP02_E1, IP02_F1, x0)


@pytest.fixture(scope="module")
def pair():
    return network_model([ip02(X4), ip02(X5CM)], T)


@pytest.fixture(scope="module")
def trio():
    return network_model([ip02(X4), ip02(X5CM), ip02(XM2)], T)


def _random_cost(rng: np.random.Generator, n: int, m: int) -> QuadraticCost:
    L = rng.standard_normal((n + m, n + m))
    return QuadraticCost(L @ L.T + 0.1 * np.eye(n + m), n)


# --- the modes' data ----------------------------------------------------------------------------------

def test_mode_data_hold_the_modes_as_one_model(pair, rng):
    """ModeData holds its modes as a SwitchedModel (a network's own, with its period), or the
    LinearModel of one mode; split_modes keeps the period; a continuous model is refused."""
    from synth.synthesis.schedules.modes import mode_data
    from synth.synthesis.schedules.periodic import split_modes

    d = mode_data(pair.switched, None, pair.costs)
    assert isinstance(d.plant, SwitchedModel) and d.plant.period == T
    assert d.A is d.plant.A and d.B is d.plant.B and (d.N, d.n, d.m) == (2, 10, 1)
    arrays = mode_data(list(pair.A), list(pair.B), pair.costs)
    assert arrays.plant.period == DISCRETE_STEP
    for i in range(2):
        np.testing.assert_array_equal(arrays.A[i], pair.A[i])
        np.testing.assert_array_equal(arrays.B[i], pair.B[i])
    parts = split_modes(d)
    assert [idx for idx, _ in parts] == [(0, 1, 2, 3, 8), (4, 5, 6, 7, 9)]
    for idx, part in parts:
        assert part.plant.period == T and (part.N, part.n, part.m) == (2, 5, 1)
        np.testing.assert_array_equal(part.A[1], pair.A[1][np.ix_(idx, idx)])
    A, B = random_plant(rng, 3, 1)
    one = mode_data([A], [B], [_random_cost(rng, 3, 1)])
    assert isinstance(one.plant, LinearModel) and one.N == 1
    np.testing.assert_array_equal(one.A[0], A)
    with pytest.raises(ArgumentError, match="A: expected the discrete-time modes"):
        mode_data(LinearModel(A, B), None, one.W)
    with pytest.raises(ArgumentError, match="B: expected B=None"):
        mode_data(pair.switched, pair.B, pair.costs)
    with pytest.raises(ArgumentError, match=r"A\[1\]: expected shape \(10, 10\)"):
        mode_data([pair.A[0], pair.A[1][:3, :3]], list(pair.B), pair.costs)


# --- periodic Riccati ------------------------------------------------------------------------------

def test_period_one_is_the_discrete_riccati_equation(rng):
    A, B = random_plant(rng, 5, 2)
    A = 1.3 * A  # some unstable eigenvalues
    W = _random_cost(rng, 5, 2)
    sol = sc.periodic_riccati([A], [B], [W], [0])
    P = scipy.linalg.solve_discrete_are(A, B, W.Q, W.R, s=W.N)
    assert sol.status == "optimal"
    assert np.abs(sol.P[0] - P).max() <= 1e-9 * np.abs(P).max()
    K = np.linalg.solve(W.R + B.T @ P @ B, B.T @ P @ A + W.N.T)
    assert np.abs(sol.K[0] - K).max() <= 1e-9 * np.abs(K).max()
    assert sol.residual < 1e-12


def test_periodic_cost_is_the_simulated_cost(rng):
    A = [1.2 * random_plant(rng, 4, 1)[0] for _ in range(3)]
    B = [random_plant(rng, 4, 1)[1] for _ in range(3)]
    W = [_random_cost(rng, 4, 1) for _ in range(3)]
    s = (0, 2, 2, 1)
    x0 = rng.standard_normal(4)
    sol = sc.periodic_riccati(A, B, W, s, x0=x0)
    x, J = x0.copy(), 0.0
    for k in range(4000):
        ph = k % len(s)
        u = -sol.K[ph] @ x
        J += W[s[ph]].stage(x, u)
        x = A[s[ph]] @ x + B[s[ph]] @ u
    assert sol.cost == pytest.approx(J, rel=1e-10)
    assert sol.cost_from(x0, 0) == sol.cost
    for ph in range(len(s)):
        nxt = sc.riccati_step(A[s[ph]], B[s[ph]], W[s[ph]], sol.P[(ph + 1) % len(s)]).P
        assert np.abs(nxt - sol.P[ph]).max() <= 1e-10 * np.abs(sol.P[ph]).max()


def test_a_schedule_that_leaves_an_unstable_member_alone_is_infeasible(pair):
    for s in [(0,), (1, 1)]:
        sol = sc.periodic_riccati(pair.A, pair.B, pair.costs, s, x0=pair.x0)
        assert sol.status == "infeasible" and sol.cost is None
        assert "does not stabilize" in sol.detail or "diverges" in sol.detail
        assert sol.cost_from(pair.x0) == np.inf


def test_schedule_errors(pair):
    with pytest.raises(ArgumentError, match=r"mode indices in 0..1 but found 2 at position 1") as e:
        sc.periodic_riccati(pair.A, pair.B, pair.costs, (0, 2))
    assert e.value.argument == "schedule"
    with pytest.raises(ArgumentError, match="empty schedule"):
        sc.periodic_riccati(pair.A, pair.B, pair.costs, ())
    with pytest.raises(ArgumentError, match="one A, B and cost per mode but found 2, 1 and 2"):
        sc.periodic_riccati(pair.A, pair.B[:1], pair.costs, (0,))
    zero_R = QuadraticCost(np.zeros((11, 11)), 10)
    with pytest.raises(ArgumentError, match="input weight R_1 > 0") as e:
        sc.periodic_riccati(pair.A, pair.B, [pair.costs[0], zero_R], (0, 1))
    assert e.value.argument == "costs[1]"


def test_lyndon_words_count_the_necklaces():
    # Aperiodic necklaces: 2 letters 2, 1, 2, 3, 6, 9; 3 letters 3, 3, 8, 18, 48, 116 (OEIS A001037, A027376).
    assert [len(sc.lyndon_words(L, 2)) for L in range(1, 7)] == [2, 1, 2, 3, 6, 9]
    assert [len(sc.lyndon_words(L, 3)) for L in range(1, 7)] == [3, 3, 8, 18, 48, 116]
    assert sc.lyndon_words(3, 2) == [(0, 0, 1), (0, 1, 1)]


# --- the IP02 pair -----------------------------------------------------------------------------------

def test_round_robin_of_identical_members_is_symmetric(pair):
    swapped = network_model([ip02(X5CM), ip02(X4)], T)
    a = sc.best_round_robin(pair.A, pair.B, pair.costs, pair.x0)
    b = sc.best_round_robin(swapped.A, swapped.B, swapped.costs, swapped.x0)
    assert a.cost == pytest.approx(b.cost, rel=1e-12)
    assert b.schedule == tuple(1 - i for i in a.schedule)


@pytest.fixture(scope="module")
def pair_costs(pair):
    ded = sc.dedicated_channels(pair.sampled, pair.member_costs, [m.x0 for m in pair.members])
    rr = sc.best_round_robin(pair.A, pair.B, pair.costs, pair.x0)
    bp = sc.best_periodic(pair.A, pair.B, pair.costs, pair.x0, max_length=4,
                          required=sc.required_members(pair.sampled, pair.member_costs))
    dp = sc.relaxed_dp(pair.A, pair.B, pair.costs, pair.x0, guides=(bp.schedule,))
    return ded, rr, bp, dp


def test_pair_reference_costs(pair_costs):
    ded, rr, bp, dp = pair_costs
    # Measured by this module (benchmarks/explore_network.py).
    assert ded.costs == pytest.approx((0.107372, 0.094042), rel=5e-6)
    assert ded.total == pytest.approx(0.201414, rel=PIN_RTOL)
    assert rr.cost == pytest.approx(0.255302, rel=PIN_RTOL) and rr.schedule == (0, 1)
    assert bp.schedule == (0, 1) and bp.cost == rr.cost
    assert dp.value == pytest.approx(0.255248, rel=PIN_RTOL)
    assert dp.bound == pytest.approx(0.255250, rel=PIN_RTOL)


def test_dedicated_below_round_robin_below_every_periodic_schedule(pair_costs, trio):
    ded, rr, bp, _ = pair_costs
    assert ded.total < rr.cost
    assert all(ded.total < c and bp.cost <= c for _, c in bp.evaluated)
    assert rr.cost == min(c for s, c in bp.evaluated if sorted(s) == [0, 1])
    # Trio: the six round robins and a few other schedules.
    ded3 = sc.dedicated_channels(trio.sampled, trio.member_costs, [m.x0 for m in trio.members])
    rr3 = sc.best_round_robin(trio.A, trio.B, trio.costs, trio.x0)
    assert ded3.total < rr3.cost
    for s in [(0, 1, 2), (0, 2, 1), (0, 0, 1, 2), (0, 1, 1, 2, 2)]:
        sol = sc.periodic_riccati(trio.A, trio.B, trio.costs, s)
        assert min(sol.cost_from(trio.x0, ph) for ph in range(len(s))) > ded3.total


def test_relaxed_dp_certificate_passes_the_check(pair, pair_costs):
    _, _, bp, dp = pair_costs
    assert dp.status == "optimal" and dp.converged
    c = dp.certificate
    assert c.metzler.shape == (dp.size, dp.size)
    np.testing.assert_allclose(c.metzler.sum(axis=0), 1.0)
    chk = check_lm_h2_lmi(np.array(c.A), np.array(c.B), c.outputs, c.gains, c.lyapunov, c.metzler,
                          discrete=True, x0=pair.x0)
    assert chk.passed
    assert chk.guaranteed == pytest.approx(dp.bound, rel=1e-12)
    # Bound <= best periodic up to the margin d = 1e-6 and the lift; the DP value below both.
    assert dp.value <= dp.bound <= bp.cost * (1 + 1e-5)
    sim = sc.simulate_coordinator(pair.A, pair.B, pair.costs, c.lyapunov, c.modes, c.gains, pair.x0, steps=600)
    assert sim.cost <= dp.bound
    assert sim.cost == pytest.approx(dp.value, rel=1e-8)
    first = dp.coordinator(pair.x0)
    assert first.mode == dp.modes[first.virtual] == sim.modes[0] and first.input.shape == (1,)


def test_lm_sdp_at_the_cyclic_permutation_is_the_round_robin(pair, pair_costs):
    """Theorem 3 on the networked modes, balanced with the round-robin P_l (singular, floored by lm_data)."""
    _, rr, _, _ = pair_costs
    data = lmp.lm_data(list(pair.A), list(pair.B), list(pair.factors), pair.x0, discrete=True,
                       balance=list(rr.solution.P))
    Pi = np.array([[0.0, 1.0], [1.0, 0.0]])
    out = gridmod.solve_point(data, "compact", lmp.build(data, objective_mode=0), Pi)
    assert out.accepted and not out.refined
    # The SDP margin 1e-6 over ~15 settling steps (measured: +1.4e-5 relative).
    assert rr.cost < out.solution.cost < rr.cost * (1 + 1e-4)


# --- the IP02 trio -----------------------------------------------------------------------------------

def test_trio_reference_costs(trio):
    rr = sc.best_round_robin(trio.A, trio.B, trio.costs, trio.x0)
    assert rr.cost == pytest.approx(0.435883, rel=PIN_RTOL)  # the issue: best cyclic schedule 0.4359
    assert rr.schedule == (0, 2, 1)
    bp = sc.best_periodic(trio.A, trio.B, trio.costs, trio.x0, max_length=6,
                          required=sc.required_members(trio.sampled, trio.member_costs))
    # Measured by this module: 1,3,1,3,2,2 repeated, the first six slots of the issue's schedule.
    assert bp.schedule == (0, 2, 0, 2, 1, 1)
    assert bp.cost == pytest.approx(0.402370, rel=PIN_RTOL)
    assert bp.pruned == 66  # the 3 + 3 + 8 + 18 + 48 + 116 = 196 words less those that omit a member
    # The issue's schedule, then the cycle 3, 2, 1 (its best continuation): 0.4013.
    pre = (0, 2, 0, 2, 1, 1, 0, 2, 0, 1)
    issue = sc.schedule_cost(trio.A, trio.B, trio.costs, pre, (0, 2, 1), trio.x0, phase=1)
    assert issue.cost == pytest.approx(0.401299, rel=PIN_RTOL)
    assert len(issue.gains) == len(pre)
    plain = sc.schedule_cost(trio.A, trio.B, trio.costs, (), bp.schedule, trio.x0)
    assert plain.cost == pytest.approx(bp.cost, rel=1e-12)
    dp = sc.relaxed_dp(trio.A, trio.B, trio.costs, trio.x0, guides=(bp.schedule,))
    assert dp.status == "optimal"
    assert dp.value == pytest.approx(0.401212, rel=PIN_RTOL)
    assert dp.bound == pytest.approx(0.401218, rel=PIN_RTOL)
    # Below the issue's enumeration (0.4013) and far below its random Pi (none under 0.438).
    assert dp.bound < issue.cost < bp.cost
    c = dp.certificate
    chk = check_lm_h2_lmi(np.array(c.A), np.array(c.B), c.outputs, c.gains, c.lyapunov, c.metzler, discrete=True)
    assert chk.passed


def test_relaxed_dp_errors(pair):
    with pytest.raises(ArgumentError, match=r"stabilizing periodic schedules but found \(0,\)") as e:
        sc.relaxed_dp(pair.A, pair.B, pair.costs, pair.x0, guides=[(0,)])
    assert e.value.argument == "guides[0]"
    with pytest.raises(ArgumentError, match="nonzero initial state"):
        sc.relaxed_dp(pair.A, pair.B, pair.costs, np.zeros(10))
    with pytest.raises(ArgumentError, match="expected 10 finite entries but found 4"):
        sc.relaxed_dp(pair.A, pair.B, pair.costs, X4)


# --- orders, budgets, caps, rollout (small scalar members) ------------------------------------------

def scalar(a: float, b: float, x0: float, r: float = 0.1) -> Member:
    """``x' = a x + b u`` with ``z = [x; r u]``."""
    return Member(LinearModel([[a]], [[b]]), [[1.0], [0.0]], [[0.0], [r]], [x0])


@pytest.fixture(scope="module")
def four():
    """Four scalar members whose natural order 1, 2, 3, 4 is not the best cyclic order."""
    return network_model([scalar(1.0, 1.0, 1.0), scalar(2.0, 1.0, -1.0), scalar(0.5, 1.0, 0.5),
                          scalar(1.5, 0.5, 0.8)], 0.2)


def _order_cost(net, order) -> float:
    sol = sc.periodic_riccati(net.A, net.B, net.costs, order)
    return min(sol.cost_from(net.x0, ph) for ph in range(len(order)))


def test_best_round_robin_enumerates_every_cyclic_order(four):
    rr = sc.best_round_robin(four.A, four.B, four.costs, four.x0)
    assert rr.method == "exhaustive" and rr.stopped_by == "complete" and len(rr.evaluated) == 6
    brute = {o: _order_cost(four, o) for o in itertools.permutations(range(4))}
    assert rr.cost == pytest.approx(min(brute.values()), rel=1e-10)
    assert rr.cost < 0.9 * brute[(0, 1, 2, 3)]  # the natural order is 1.53 times as costly
    assert rr.cost == pytest.approx(2.819510, rel=PIN_RTOL) and sorted(rr.schedule) == [0, 1, 2, 3]
    # a reversed order is another schedule, with another cost: both directions are enumerated
    assert abs(brute[(0, 1, 2, 3)] / brute[(0, 3, 2, 1)] - 1) > 0.1


def test_local_search_of_orders_keeps_its_budget_and_says_so(four):
    small = sc.best_round_robin(four.A, four.B, four.costs, four.x0, exact_up_to=3, budget=3)
    assert small.method == "local search" and small.stopped_by == "order budget" and len(small.evaluated) == 3
    full = sc.best_round_robin(four.A, four.B, four.costs, four.x0, exact_up_to=3, budget=50)
    assert full.stopped_by == "complete" and len(full.evaluated) == 6  # every order seen: it stops
    assert full.cost == pytest.approx(sc.best_round_robin(four.A, four.B, four.costs, four.x0).cost, rel=1e-12)
    with pytest.raises(ArgumentError) as e:
        sc.best_round_robin(four.A, four.B, four.costs, four.x0, budget=0)
    assert e.value.argument == "budget"


def test_periodic_enumeration_respects_its_count_budget_and_reports_it(four):
    req = sc.required_members(four.sampled, four.member_costs)
    bp = sc.best_periodic(four.A, four.B, four.costs, four.x0, max_length=12, budget=10, required=req)
    assert bp.stopped_by == "count budget" and len(bp.evaluated) == 10 and bp.seeded == 0
    assert bp.complete_length == 4 and bp.longest == 5  # the 6 round robins of period 4, then period 5
    assert bp.considered > 4 + 6 + 20 + 60 and bp.pruned == bp.considered - 10  # words omitting a member
    whole = sc.best_periodic(four.A, four.B, four.costs, four.x0, max_length=4, required=req)
    assert whole.stopped_by == "max_length" and whole.complete_length == whole.longest == 4
    assert len(whole.evaluated) == 6 and whole.cost == pytest.approx(2.819510, rel=PIN_RTOL)
    # a seed beyond the enumeration is evaluated on top of the budget
    seeded = sc.best_periodic(four.A, four.B, four.costs, four.x0, max_length=4, required=req,
                              seeds=[(0, 1, 2, 3, 0, 1, 2)])
    assert seeded.seeded == 1 and len(seeded.evaluated) == len(whole.evaluated) + 1
    assert seeded.cost <= whole.cost


def test_counts_from_outside_are_capped_before_anything_is_built(pair):
    t0 = time.perf_counter()
    for call, arg in ((lambda: sc.lyndon_words(30, 2), "length"),
                      (lambda: sc.lyndon_words(65, 2), "length"),
                      (lambda: sc.best_periodic(pair.A, pair.B, pair.costs, pair.x0, max_length=65), "max_length"),
                      (lambda: sc.best_periodic(pair.A, pair.B, pair.costs, pair.x0, budget=10**7), "budget"),
                      (lambda: sc.best_periodic(pair.A, pair.B, pair.costs, pair.x0, max_length=True), "max_length"),
                      (lambda: sc.relaxed_dp(pair.A, pair.B, pair.costs, pair.x0, max_set=0), "max_set")):
        with pytest.raises(ArgumentError) as e:
            call()
        assert e.value.argument == arg
    assert time.perf_counter() - t0 < 0.5
    assert sc.lyndon_count(30, 2) == 35790267  # what the list would hold
    words = sc.iter_lyndon_words(30, 2)  # lazily: no list
    assert next(words) == (0,) * 29 + (1,)


def test_relaxed_dp_says_when_the_cap_on_quadratics_stopped_it(pair):
    dp = sc.relaxed_dp(pair.A, pair.B, pair.costs, pair.x0, max_set=3)
    assert dp.stopped_by == "max_set" and dp.max_set == 3 and dp.status == "infeasible"
    assert dp.certificate is None and "max_set=3" in dp.detail
    assert sc.MAX_QUADRATICS == 2000 and sc.relaxed_dp.__kwdefaults__["max_set"] == sc.MAX_QUADRATICS


def test_rollout_never_costs_more_than_its_base_and_its_certificate_holds(four, rng):
    base = sc.periodic_riccati(four.A, four.B, four.costs, (0, 1, 2, 3))  # a poor base: the natural order
    ro = sc.rollout(four.A, four.B, four.costs, base, four.x0)
    assert len(ro.modes) == 4 * 4 and ro.bound <= ro.base_cost
    run = sc.simulate_coordinator(four.A, four.B, four.costs, ro.lyapunov, ro.modes, ro.gains, four.x0, steps=300)
    assert run.cost <= ro.bound * (1 + 1e-12)
    assert run.cost < 0.8 * ro.base_cost  # well below the natural order
    # the certificate: V_base(x) >= Q(x) = stage + x+' P_l x+ >= stage + V_base(x+) at sampled states
    Pb = np.array(base.P)
    for _ in range(50):
        x = rng.standard_normal(four.n)
        vals = [x @ P @ x for P in ro.lyapunov]
        h = int(np.argmin(vals))
        i, K = ro.modes[h], ro.gains[h]
        u = -K @ x
        y = four.A[i] @ x + four.B[i] @ u
        stage = four.costs[i].stage(x, u)
        v_base = min(x @ P @ x for P in Pb)
        assert vals[h] <= v_base * (1 + 1e-12)
        assert vals[h] == pytest.approx(stage + y @ Pb[ro.phases[h]] @ y, rel=1e-10)
        assert stage + min(y @ P @ y for P in Pb) <= v_base * (1 + 1e-12)
    # many starts at once: the vectorized run, against the base and the bound from each start
    X = rng.standard_normal((40, four.n))
    runs = sc.simulate_rollout(four.A, four.B, four.costs, ro, X)
    assert np.all(runs.costs <= runs.bounds * (1 + 1e-12)) and np.all(runs.bounds <= runs.base * (1 + 1e-12))
    assert np.all(runs.tails <= tolerances.ROLLOUT_TAIL * runs.costs * (1 + 1e-9))
    one = sc.simulate_coordinator(four.A, four.B, four.costs, ro.lyapunov, ro.modes, ro.gains, X[0], steps=400)
    assert runs.costs[0] == pytest.approx(one.cost, rel=1e-9)
    with pytest.raises(ArgumentError) as e:
        sc.rollout(four.A, four.B, four.costs, (0, 1, 2), four.x0)  # member 4 unserved
    assert e.value.argument == "base"
