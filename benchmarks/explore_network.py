"""Several plants on one network channel: the reference costs side by side.

Run from the repository root::

    PYTHONPATH=$PWD python benchmarks/explore_network.py            # everything (a few minutes)
    PYTHONPATH=$PWD python benchmarks/explore_network.py --no-grid  # without the SDP grids

For each network (two IP02 carts; three IP02 carts; IP02 next to a
reaction-wheel pendulum; IP02 next to a first-order lag), with the IP02 model of
seed 002 eq. (47), T = 0.1 s and the seed's mode-1 output for every cart:

* the dedicated-channel lower bound (:func:`synth.synthesis.schedules.dedicated_channels`);
* the best round robin and the best periodic schedule (periodic Riccati);
* the relaxed-DP coordinator: its DP value, its certified bound (re-checked by
  ``check_lm_h2_lmi``), and its simulated cost;
* for the pair (and the trio at the cyclic permutations), the Lyapunov-Metzler
  SDP of seed 002 Theorem 3 on the per-mode networked model, literal (no
  balancing, as ``synth.synthesis.lm_h2`` ends up doing: no mode has a
  single-mode Riccati solution) and balanced with the round-robin solutions.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from synth.linear import LinearModel
from synth.network import Member, NetworkModel, network_model
from synth.parallel import Execution
from synth.plants import build_plant
from synth.problems import lyapunov_metzler as lmp
from synth.problems.lmi_check import check_lm_h2_lmi
from synth.synthesis import grid as gridmod
from synth.synthesis import metzler
from synth.synthesis import schedules as sc

#: Seed 002 eq. (47) and the mode-1 output of section 3.3 (as in tests/conftest.py).
IP02_A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 1.2139, -5.4713, -0.0015], [0, 25.5963, -12.7038, -0.0311]])
IP02_B = np.array([[0], [0], [0.9794], [2.2759]])
IP02_E1 = np.array([[10.0, -6, 0, 0], [0, 0, 0, 0]])
IP02_F1 = np.array([[0.0], [0.1]])
T = 0.1
DEG = math.pi / 180


def ip02(x0) -> Member:
    return Member(LinearModel(IP02_A, IP02_B), IP02_E1, IP02_F1, x0, name="IP02")


def reaction_wheel() -> LinearModel:
    """The reaction-wheel linearization without the wheel angle (a pure integrator nothing depends on)."""
    rw = build_plant("reaction_wheel").linearize()
    keep = [0, 1, 3]
    return LinearModel(rw.A[np.ix_(keep, keep)], rw.B[keep], state_names=tuple(rw.state_names[k] for k in keep))


def networks() -> dict[str, NetworkModel]:
    lag = LinearModel([[-2.0]], [[2.0]], state_names=("y",))
    return {
        "pair": network_model([ip02([0, 4 * DEG, 0, 0]), ip02([0.05, 0, 0, 0])], T),
        "trio": network_model([ip02([0, 4 * DEG, 0, 0]), ip02([0.05, 0, 0, 0]), ip02([0, -2 * DEG, 0, 0])], T),
        "ip02+wheel": network_model([
            ip02([0, 4 * DEG, 0, 0]),
            Member(reaction_wheel(), [[10.0, 0, 0], [0, 0, 0]], [[0.0], [0.1]], [5 * DEG, 0, 0], name="wheel"),
        ], T),
        "ip02+lag": network_model([
            ip02([0, 4 * DEG, 0, 0]),
            Member(lag, [[3.0], [0.0]], [[0.0], [0.1]], [5.0], name="lag"),
        ], T),
    }


def letters(s) -> str:
    return "(" + ",".join(str(i + 1) for i in s) + ")"


def reference_costs(name: str, net: NetworkModel, max_length: int) -> dict:
    t0 = time.perf_counter()
    ded = sc.dedicated_channels(net.sampled, net.member_costs, [m.x0 for m in net.members])
    rr = sc.best_round_robin(net.A, net.B, net.costs, net.x0)
    bp = sc.best_periodic(net.A, net.B, net.costs, net.x0, max_length=max_length,
                          required=sc.required_members(net.sampled, net.member_costs))
    t1 = time.perf_counter()
    dp = sc.relaxed_dp(net.A, net.B, net.costs, net.x0, guides=(bp.schedule,))
    t2 = time.perf_counter()
    c = dp.certificate
    chk = check_lm_h2_lmi(np.array(c.A), np.array(c.B), c.outputs, c.gains, c.lyapunov, c.metzler,
                          discrete=True, x0=net.x0)
    sim = sc.simulate_coordinator(net.A, net.B, net.costs, c.lyapunov, c.modes, c.gains, net.x0, steps=800)
    unlifted = c.unlifted_bound
    print(f"\n== {name}: {len(net.members)} members, xi of dimension {net.n}")
    print(f"  dedicated channels (lower bound)  {ded.total:.6f}   "
          f"per member {', '.join(f'{v:.6f}' for v in ded.costs)}")
    print(f"  best round robin                  {rr.cost:.6f}   {letters(rr.schedule)}")
    print(f"  best periodic, length <= {max_length}      {bp.cost:.6f}   {letters(bp.schedule)}   "
          f"({len(bp.evaluated)} schedules solved, {bp.pruned} pruned, {bp.infeasible} not stabilizing; "
          f"{t1 - t0:.1f} s with the round robin)")
    print(f"  relaxed DP: value                 {dp.value:.6f}   |H| = {dp.size}, {dp.iterations} iterations, "
          f"pruned {dp.pruned_dominated} dominated + {dp.pruned_irrelevant} irrelevant; {t2 - t1:.1f} s")
    print(f"  relaxed DP: certified bound       {dp.bound:.6f}   check_lm_h2_lmi passed={chk.passed}, "
          f"min margin {min(chk.lmi_margin):.3g}, lift {c.lift.method} eps={c.lift.eps:.2g} "
          f"(+{c.lift.bound_increase:.2g}); unlifted {unlifted:.6f}")
    print(f"  relaxed DP: simulated coordinator {sim.cost:.6f}   "
          f"first 30 slots {''.join(str(i + 1) for i in sim.modes[:30])}")
    gain = (bp.cost - dp.bound) / bp.cost
    print(f"  coordinator vs best periodic: certified bound {100 * gain:+.3f} %, simulated "
          f"{100 * (bp.cost - sim.cost) / bp.cost:+.3f} %  ({'beats' if dp.bound < bp.cost else 'does not beat'} "
          f"the best periodic schedule)")
    print(f"  round robin vs dedicated: +{100 * (rr.cost - ded.total) / ded.total:.1f} %")
    return {"dedicated": ded, "rr": rr, "bp": bp, "dp": dp, "sim": sim, "check": chk}


def sdp_data(net: NetworkModel, balance):
    return lmp.lm_data(list(net.A), list(net.B), list(net.factors), net.x0, discrete=True, balance=balance)


def coupled_riccati(net: NetworkModel, Pi: np.ndarray, *, iterations: int = 50000) -> float:
    """``min_i x0' P_i x0`` of ``P_i = rho_i(sum_j pi_ji P_j)`` iterated from 0 (``inf`` if it diverges).

    For a fixed ``Pi`` the P-form Lyapunov-Metzler inequalities are those of a
    Markov jump linear system with ``Prob(j | i) = pi_ji``; their least
    solution is this coupled Riccati fixed point and they are feasible iff the
    iteration converges (O. L. V. Costa, M. D. Fragoso, R. P. Marques,
    *Discrete-time Markov jump linear systems*, Springer 2005, ch. 4).  An
    SDP-free cross-check of the grid, kept here rather than in the library.
    """
    N = net.modes
    P = [np.zeros((net.n, net.n)) for _ in range(N)]
    for _ in range(iterations):
        Pb = [sum(Pi[j, i] * P[j] for j in range(N)) for i in range(N)]
        new = [sc.riccati_step(net.A[i], net.B[i], net.costs[i], Pb[i]).P for i in range(N)]
        top = max(float(np.abs(Q).max()) for Q in new)
        if not np.isfinite(top) or top > 1e12:
            return math.inf
        change = max(float(np.abs(a - b).max()) for a, b in zip(new, P)) / top
        P = new
        if change < 1e-13:
            return min(float(net.x0 @ Q @ net.x0) for Q in P)
    return math.inf


def sdp_grid(net: NetworkModel, rr: sc.PeriodicSolution, jobs: int) -> None:
    lam_u = max(np.linalg.eigvals(IP02_A).real)
    thr = math.exp(-2 * lam_u * T)
    grid = metzler.metzler_grid(2, discrete=True, step=0.1)
    print(f"\n== pair: Lyapunov-Metzler SDP (Theorem 3) over the (p, q) grid, step 0.1 "
          f"(121 points); exp(-2 lambda_u T) = {thr:.4f}")
    for label, balance in (("literal (unbalanced)", None), ("balanced with the round-robin P_l", list(rr.P))):
        data = sdp_data(net, balance)
        t0 = time.perf_counter()
        res = gridmod.solve_grid(data, grid, execution=Execution(jobs=jobs, progress=False))
        feas = [(float(grid.p[k // 11]), float(grid.q[k % 11])) for k in range(len(grid)) if res.feasible[k]]
        print(f"  {label}: {len(feas)} feasible points, {res.refined} refined, {res.rejected} rejected, "
              f"{res.solver_errors} solver errors, {res.inaccurate.sum()} inaccurate; {time.perf_counter() - t0:.0f} s")
        if res.best is not None:
            bp_, bq_ = float(grid.p[res.best // 11]), float(grid.q[res.best % 11])
            print(f"    best: p = {bp_:.1f}, q = {bq_:.1f}, guarantee {res.costs[res.best]:.7f} "
                  f"(round robin {rr.cost:.7f}, relative {res.costs[res.best] / rr.cost - 1:+.2e})")
        ps = sorted({p for p, _ in feas})
        print(f"    feasible (p, q): {feas}")
        rule = [(float(grid.p[k // 11]), float(grid.q[k % 11])) for k in range(len(grid))
                if grid.p[k // 11] < thr and grid.q[k % 11] < thr]
        print(f"    points with p, q < exp(-2 lambda_u T): {len(rule)}; feasible set equal to them: "
              f"{sorted(rule) == sorted(feas)}; max feasible p: {max(ps) if ps else None}")
        table = res.cost_table()
        print("    cost table (rows p = 0..1, columns q = 0..1; '-' infeasible), first 5 x 5:")
        for a in range(5):
            print("      " + "  ".join("   -    " if v is None else f"{v:8.5f}" for v in table[a][:5]))
        if res.best is not None:
            # The SDP keeps P_i > 0 where the tight P_i is singular (the overwritten input v_i(k-1)).
            probs, _ = gridmod.compiled_problems(data, "compact")
            first = probs[res.best_mode].solve(grid.points[res.best], extract=True, **gridmod.GRID_SOLVER_OPTIONS)
            chk = gridmod._check(data, grid.points[res.best], first)
            for i, S in enumerate(first.S):
                P = np.linalg.inv(S)
                lam, U = np.linalg.eigh(0.5 * (P + P.T))
                a, b = net.inputs[i]
                print(f"    best point, first solve, P_{i + 1}: lambda_min {lam[0]:.3g}, lambda_max {lam[-1]:.3g}, "
                      f"weight of its eigenvector on v_{i + 1}(k-1) {float(np.sum(U[a:b, 0] ** 2)):.4f}")
            print(f"    best point, first solve: check passed={chk.passed}, margins "
                  f"{', '.join(f'{m:.3g}' for m in chk.lmi_margin)} (needs >= 1e-07)")
    print("  coupled Riccati at the same points (no SDP), rows p:")
    for p in (0.0, 0.1, 0.2, 0.3, 0.37, 0.38):
        row = [coupled_riccati(net, metzler.pi_matrix(p, q, discrete=True)) for q in (0.0, 0.1, 0.2, 0.3, 0.37, 0.38)]
        print(f"    p = {p:4.2f}: " + "  ".join(f"{v:10.5f}" if np.isfinite(v) else "   diverges" for v in row)
              + "   (q = 0, 0.1, 0.2, 0.3, 0.37, 0.38)")


def sdp_cyclic(net: NetworkModel, name: str, rr_all: sc.ScheduleSearch) -> None:
    """The SDP at the cyclic permutations (each = one round-robin order), balanced with its periodic solution."""
    N = net.modes
    print(f"\n== {name}: Lyapunov-Metzler SDP at the cyclic permutations")
    for order, _ in rr_all.evaluated:
        sol = sc.periodic_riccati(net.A, net.B, net.costs, order)
        nxt = {order[ph]: order[(ph + 1) % N] for ph in range(N)}
        Pi = np.zeros((N, N))
        for i, j in nxt.items():
            Pi[j, i] = 1.0
        P_by_mode = [None] * N
        for ph, i in enumerate(order):
            P_by_mode[i] = sol.P[ph]
        for label, bal in (("literal", None), ("balanced", P_by_mode)):
            data = sdp_data(net, bal)
            probs, _ = gridmod.compiled_problems(data, "compact")
            vals, marks = [], []
            for pr in probs:
                out = gridmod.solve_point(data, "compact", pr, Pi)
                vals.append(out.solution.cost if out.accepted else math.nan)
                marks.append("*" if out.refined else "")
            shown = ", ".join(f"{v:.6f}{m}" for v, m in zip(vals, marks))
            finite = [v for v in vals if np.isfinite(v)]
            guarantee = min(finite) if finite else math.nan
            rr_cost = min(sol.cost_from(net.x0, ph) for ph in range(N))
            print(f"  order {letters(order)}, {label}: per objective mode {shown} (* refined); "
                  f"guarantee {guarantee:.6f}; round robin {rr_cost:.6f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--no-grid", action="store_true", help="skip the SDP grid of the pair")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    nets = networks()
    out = {}
    for name, net in nets.items():
        out[name] = reference_costs(name, net, {"pair": 4, "trio": 6}.get(name, 6))
    # The trio schedule: ten assignments, then cyclic.
    trio = nets["trio"]
    pre = [0, 2, 0, 2, 1, 1, 0, 2, 0, 1]
    best = min((sc.schedule_cost(trio.A, trio.B, trio.costs, pre, cyc, trio.x0, phase=ph).cost, cyc, ph)
               for cyc in ((0, 1, 2), (0, 2, 1)) for ph in range(3))
    print("\n== trio: the schedule 1,3,1,3,2,2,1,3,1,2 then the cycle "
          f"{letters(best[1][best[2]:] + best[1][:best[2]])} with optimal inputs: {best[0]:.6f}")
    if not args.no_grid:
        sdp_grid(nets["pair"], out["pair"]["rr"].solution, args.jobs)
        sdp_cyclic(nets["trio"], "trio", out["trio"]["rr"])


if __name__ == "__main__":
    main()
