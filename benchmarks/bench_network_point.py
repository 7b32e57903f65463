"""Benchmark: one Metzler point of an M-cart IP02 network, split by member against unsplit.

The networks (seed 002 section 4): ``M`` IP02 carts (identified parameters, printed
linearization, ``E = [10 -6 0 0; 0 0 0 0]``, ``F = [0; 0.1]``) on one channel sampled at
``T = 0.02 s``; each cart has 4 states and one held input, so ``n = 5 M`` and ``N = M`` modes.  The
spec text is parsed by the spec layer (:func:`synth.spec.parse_spec`,
:func:`synth.pipeline.build_model`) and the Lyapunov-Metzler data are built as
:func:`synth.synthesis.network_h2.network_h2` builds them (best round robin, its cost-to-go as
balance, its decay rate as margin).

Points: the cyclic permutation of the best round robin (``pi_ji = 1`` from each member to the
next one served) and an interior point ``0.85 cyclic + 0.1 I + 0.05 (ones/N)``.  At each point
the coupled Riccati problem is solved on each route, in one process:

* *cold*: no start (value iteration, then Newton);
* *warm*: Newton from the gains of a neighbouring point (``0.98 Pi + 0.02 ones/N``), plus the
  gradient of every mode's cost, as the Metzler search evaluates a point.

"split" is the route the design takes (:func:`synth.synthesis.grid.riccati_problem`: one block
of states per member, :mod:`synth.problems.riccati_blocks`, each on the dense Kronecker route of
``N n_c (n_c + 1)/2`` unknowns); "unsplit" is one problem of ``N n (n + 1)/2`` unknowns (dense up
to :data:`synth.problems.stein.DENSE_UNKNOWNS`, Krylov beyond).  The unsplit route of 8 carts
(6560 unknowns, seconds per point) is timed only with ``--unsplit-cold 8``; by default it is one
solve from the split route's converged gains (a Newton step and the polish), which gives the
cost to compare with.  "cost diff" is the largest relative difference of the per-mode costs
between the routes.  The targets of the network issue: a point of 4 carts under 30 ms, of 8 carts
under 0.5 s.

Run: ``PYTHONPATH=. python benchmarks/bench_network_point.py [--carts 2 4 8] [--repeat 3]``.
Prints a markdown table; writes nothing unless ``--out FILE`` (the table) is given.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import math
import sys
import time

import numpy as np

from synth.network import network_model
from synth.pipeline import build_model
from synth.problems import coupled_riccati as cr
from synth.problems import lyapunov_metzler as lmp
from synth.problems import riccati_blocks as blocks
from synth.problems import stein
from synth.spec import parse_spec
from synth.synthesis import grid as gridmod
from synth.synthesis import network_h2 as nh
from synth.synthesis import schedules as sc

#: Sampling period of the networks.
T = 0.02
#: Initial pendulum angles of the carts (degrees), as benchmarks/network_scaling.py.
ANGLES = [4, -2, 3, -3, 1, 2, -1, 5, -4, 2.5, -1.5, 3.5]


def spec_text(M: int, period: float = T) -> str:
    parts = [f'name = "ip02-{M}-carts"\ndescription = "{M} IP02 carts on one channel"\n\n[plant]\nmodel = "network"\n']
    for k in range(M):
        parts.append(f'''
[[plant.members]]
name = "cart {k + 1}"
model = "cartpole"
param_set = "identified"
linearization = "printed"
E = [[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]
F = [[0.0], [0.1]]
x0 = [{0.01 * k!r}, {math.radians(ANGLES[k % len(ANGLES)])!r}, 0.0, 0.0]
''')
    parts.append(f'\n[sampling]\nperiod = {period!r}\n\n[design]\nmethod = "lm-h2"\n')
    if M == 2:  # two members need a grid (the design table only; the data do not depend on it)
        parts.append('\n[design.grid]\nstep = 0.1\n')
    return "".join(parts)


def network_data(M: int):
    """The LM data of the M-cart network and the best round robin's schedule."""
    pm = build_model(parse_spec(spec_text(M)))
    net = network_model(pm.members, T)
    rr = sc.best_round_robin(net.A, net.B, net.costs, net.x0)
    data = lmp.lm_data(list(net.A), list(net.B), list(net.factors), net.x0, discrete=True,
                       balance=nh.balance(net, rr), rate=nh.margin_rate(rr))
    return data, tuple(rr.solution.schedule)


def cyclic(schedule: tuple[int, ...], N: int) -> np.ndarray:
    Pi = np.zeros((N, N))
    for ph, i in enumerate(schedule):
        Pi[schedule[(ph + 1) % len(schedule)], i] = 1.0
    return Pi


def problem(data, split: bool):
    """The design's route (``split``: :func:`synth.synthesis.grid.riccati_problem`) or one unsplit problem."""
    if split:
        return gridmod.riccati_problem(data)
    return blocks.riccati_problem(list(data.A), list(data.B), list(data.E), list(data.F), discrete=True,
                                  margin=data.margin, reference=gridmod.reference_scale(data), split=False)


def timed(fn, repeat: int):
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def warm(prob, Pi, x0, start):
    r = prob.solve(Pi, x0=x0, start=start)
    if r.status == cr.FEASIBLE:
        r.gradients(x0)
    return r


def diff(a, b) -> float:
    if a is None or b is None or a.status != cr.FEASIBLE or b.status != cr.FEASIBLE:
        return math.nan
    return max(abs(x / y - 1.0) for x, y in zip(a.costs, b.costs))


#: The per-point targets (seconds, cold or warm) of the network issue, by members.
TARGETS = {4: 0.030, 8: 0.5}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--carts", type=int, nargs="+", default=[2, 4, 8])
    ap.add_argument("--repeat", type=int, default=3, help="timings are the best of this many runs")
    ap.add_argument("--unsplit-cold", type=int, default=4,
                    help="largest M whose unsplit route is timed cold and warm (beyond: one unsplit solve "
                         "from the split route's own gains, no gradients)")
    ap.add_argument("--out", help="also write the table to this file")
    args = ap.parse_args(argv)
    rows = ["| M | n | N | unknowns split / unsplit | unsplit route | point | status | split cold [ms] "
            "| unsplit cold [ms] | ratio | split warm [ms] | unsplit warm [ms] | ratio | cost diff | target |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    notes = False
    met = True
    for M in args.carts:
        data, schedule = network_data(M)
        N, n = data.modes, data.n
        new, whole = problem(data, True), problem(data, False)
        unknowns = f"{new.unknowns} / {whole.unknowns}"
        route = "dense" if stein.dense_route(whole.unknowns) else "Krylov"
        cyc = cyclic(schedule, N)
        points = {"cyclic": cyc, "interior": 0.85 * cyc + 0.1 * np.eye(N) + 0.05 / N}
        for name, Pi in points.items():
            nb = 0.98 * Pi + 0.02 / N  # the neighbour whose gains start the warm solve
            start = new.solve(nb, x0=data.x0).K or None
            tc_new, r_new = timed(lambda: new.solve(Pi, x0=data.x0), args.repeat)
            tw_new, _ = timed(lambda: warm(new, Pi, data.x0, start), args.repeat)
            if M <= args.unsplit_cold:
                tc_d, r_d = timed(lambda: whole.solve(Pi, x0=data.x0), args.repeat)
                tw_d, _ = timed(lambda: warm(whole, Pi, data.x0, start), args.repeat)
                dc, dw, mark = f"{tc_d * 1e3:.1f}", f"{tw_d * 1e3:.1f}", ""
                rc, rw = f"{tc_d / tc_new:.1f}", f"{tw_d / tw_new:.1f}"
            else:
                own = r_new.K or None
                tw_d, r_d = timed(lambda: whole.solve(Pi, x0=data.x0, start=own), 1)
                dc, dw, mark, rc, rw = "-", f"{tw_d * 1e3:.0f}*", "*", "-", "-"
                notes = True
            target = TARGETS.get(M)
            verdict = "-"
            if target is not None:
                ok = max(tc_new, tw_new) < target
                met &= ok
                verdict = f"{'met' if ok else 'MISSED'} (< {target * 1e3:g} ms)"
            rows.append(f"| {M} | {n} | {N} | {unknowns} | {route} | {name} | {r_new.status} | {tc_new * 1e3:.1f} | "
                        f"{dc} | {rc} | {tw_new * 1e3:.1f} | {dw} | {rw} | {diff(r_new, r_d):.1e}{mark} | {verdict} |")
            print(rows[-1], file=sys.stderr)
    if notes:
        rows.append("")
        rows.append("\\* unsplit: one solve from the split route's converged gains (a Newton step and the polish, "
                    "no gradients); cost diff against it.")
    table = "\n".join(rows)
    print(table)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(table + "\n")
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
