"""Benchmark of the Lyapunov-Metzler grid search (seed 002, section 3.3).

Times the IP02 11 x 11 grid of Figure 8 (discrete Theorem 3, T = 0.1 s, step
0.1, two objective modes per point) in one run:

* the naive baseline: a fresh cvxpy problem built and solved at every point
  and objective mode, in one process (what a loop over ``cp.Problem(...)``
  does);
* :func:`synth.synthesis.grid.solve_grid`: one DPP problem per objective
  mode compiled once per worker and re-solved, with 1 and 2 workers (cold:
  including the start of the worker processes; warm: workers already up),
  each solve handing the compiled data to Clarabel directly (``path="direct"``,
  the default) or, for comparison, through cvxpy's ``problem.solve``
  (``path="cvxpy"``, the previous path);
* the printed (slacks) against the compact formulation;
* a three-mode variant of IP02 (mode 3: ``E_3 = [[10, -6, 0, 0], [0, 0, 0, 1]]``,
  ``F_3 = [[0], [0.05]]``), whose grid grows as ``C(1/h + 2, 2)^3``.

The machine may be shared: every timed case runs ``--repeat`` times (default
3) and the table shows the median wall and Clarabel times; compare rows of one
run only.  "Clarabel / workers" is the whole grid's time inside Clarabel
divided by the workers: the solve time the grid costs on that many cores.

Prints a Markdown table; ``--json PATH`` also writes the figures.

Run: ``PYTHONPATH=. python benchmarks/bench_lm_h2.py [--jobs 2] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np

from synth.linear import LinearModel
from synth.parallel import Execution
from synth.problems import lyapunov_metzler as lmp
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.synthesis import grid as gridmod
from synth.synthesis.lm_h2 import single_mode_riccati
from synth.synthesis.metzler import MetzlerGrid, metzler_grid

A47 = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 1.2139, -5.4713, -0.0015], [0, 25.5963, -12.7038, -0.0311]])
B47 = np.array([[0], [0], [0.9794], [2.2759]])
OUTPUTS = [
    (np.array([[10.0, -6, 0, 0], [0, 0, 0, 0]]), np.array([[0.0], [0.1]])),
    (np.array([[10.0, -6, 0, 0], [0, 0, 1, 0]]), np.array([[0.0], [0.0]])),
]
MODE3 = (np.array([[10.0, -6, 0, 0], [0, 0, 0, 1]]), np.array([[0.0], [0.05]]))
X0 = np.array([0.0, 4 * math.pi / 180, 0, 0])
PERIOD = 0.1


@dataclass
class Row:
    """One line of the table."""

    case: str
    points: int
    solves: int
    wall_s: float
    clarabel_s: float
    guaranteed: float | None
    workers: int = 1
    speedup: float | None = None
    repeats: int = 1
    wall_all_s: list[float] | None = None

    @property
    def clarabel_per_worker(self) -> float:
        """Seconds inside Clarabel divided by the workers."""
        return self.clarabel_s / self.workers

    @property
    def share(self) -> float:
        """Clarabel seconds over the seconds the workers had (wall x workers)."""
        return self.clarabel_s / (self.wall_s * self.workers) if self.wall_s > 0 else float("nan")


def ip02_data(outputs) -> lmp.LMData:
    """The sampled IP02 problem (eqs. (47), (61)-(62)) with one output per mode."""
    model = LinearModel(A47, B47)
    d = discretize(model, PERIOD)
    costs = [discretize_cost(model, QuadraticCost.from_output(E, F), PERIOD) for E, F in outputs]
    riccati = [single_mode_riccati(d, c) for c in costs]
    return lmp.lm_data(d.A, d.B, [c.factor() for c in costs], X0, discrete=True, balance=riccati)


def median(rows: list[Row]) -> Row:
    """The runs of one case as one row: median wall and Clarabel times."""
    r = rows[0]
    r.wall_all_s = [x.wall_s for x in rows]
    r.wall_s = float(np.median(r.wall_all_s))
    r.clarabel_s = float(np.median([x.clarabel_s for x in rows]))
    r.repeats = len(rows)
    return r


def naive(data: lmp.LMData, grid: MetzlerGrid) -> Row:
    """A fresh problem per point and objective mode, compiled and solved, one process."""
    t0 = time.perf_counter()
    stime = 0.0
    costs = []
    for Pi in grid.points:
        vals = []
        for k in range(data.modes):
            pr = lmp.build(data, objective_mode=k)
            sol = pr.solve(Pi, path="cvxpy", ignore_dpp=True, **gridmod.GRID_SOLVER_OPTIONS)
            stime += sol.solve_time
            vals.append(sol.cost if sol.feasible else math.inf)
        costs.append(min(vals))
    wall = time.perf_counter() - t0
    return Row("naive loop (fresh cvxpy problem per solve)", len(grid), len(grid) * data.modes, wall, stime,
               min(costs))


def grid_row(case: str, data: lmp.LMData, grid: MetzlerGrid, **kw) -> tuple[Row, gridmod.GridResult]:
    ex = Execution(jobs=kw.pop("jobs", None), progress=False)
    res = gridmod.solve_grid(data, grid, execution=ex, **kw)
    best = None if res.best is None else float(res.costs[res.best])
    return Row(case, len(grid), res.solves, res.wall_time, res.solve_time, best, res.jobs), res


def cold(kw_jobs: int) -> None:
    """Forget compiled problems and stop the loky workers, so the next run starts from nothing."""
    gridmod._PROBLEMS.clear()
    if kw_jobs > 1:
        from joblib.externals.loky import get_reusable_executor

        get_reusable_executor().shutdown(wait=True)


def markdown(rows: list[Row]) -> str:
    head = ("| case | points | solves | wall [s] | in Clarabel [s] | Clarabel / workers [s] "
            "| Clarabel / (wall x workers) | speed-up vs naive | best cost |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    lines = [head]
    for r in rows:
        sp = "" if r.speedup is None else f"{r.speedup:.1f}x"
        g = "" if r.guaranteed is None else f"{r.guaranteed:.6f}"
        lines.append(f"| {r.case} | {r.points} | {r.solves} | {r.wall_s:.2f} | {r.clarabel_s:.2f} | "
                     f"{r.clarabel_per_worker:.2f} | {100 * r.share:.0f} % | {sp} | {g} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2, help="workers of the parallel rows (default 2)")
    ap.add_argument("--step", type=float, default=0.1, help="grid step of the IP02 case (default 0.1)")
    ap.add_argument("--n3-step", type=float, default=0.5,
                    help="grid step of the three-mode case (default 0.5: 216 points; 1/3: 1000)")
    ap.add_argument("--skip-naive", action="store_true", help="skip the (slow) naive baseline")
    ap.add_argument("--repeat", type=int, default=3, help="runs per timed case, median shown (default 3)")
    ap.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = ap.parse_args(argv)

    data = ip02_data(OUTPUTS)
    grid = metzler_grid(2, discrete=True, step=args.step)
    rows: list[Row] = []

    R = max(1, args.repeat)
    J = args.jobs

    # Cold rows: one run each (compiling, starting the workers).
    cold(1)
    r1, res1 = grid_row("compact, 1 worker (in-process, compile included)", data, grid, jobs=1)
    cold(J)
    rp, resp = grid_row(f"compact, {J} workers loky (cold: worker start)", data, grid, jobs=J)
    rpr, resr = grid_row("printed (J_i, T_ij), 1 worker (compile included)", data, grid, jobs=1,
                         formulation="printed")
    grid_row("warm-up", data, grid, jobs=J, formulation="printed")
    # Warm rows, interleaved run by run with the naive loop (the machine may be shared).
    # "via cvxpy": the same compiled problems solved through cvxpy's problem.solve (the previous path).
    warm_cases = [
        ("compact via cvxpy problem.solve (previous path), 1 worker (warm)", {"jobs": 1, "via": "cvxpy"}),
        (f"compact via cvxpy problem.solve (previous path), {J} workers (warm)", {"jobs": J, "via": "cvxpy"}),
        ("compact, direct Clarabel, 1 worker (warm)", {"jobs": 1}),
        (f"compact, direct Clarabel, {J} workers loky (warm)", {"jobs": J}),
        (f"printed (J_i, T_ij), direct Clarabel, {J} workers (warm)", {"jobs": J, "formulation": "printed"}),
    ]
    runs: dict[str, list[Row]] = {c: [] for c, _ in warm_cases}
    naive_runs: list[Row] = []
    results: dict[str, gridmod.GridResult] = {}
    for _ in range(R):
        if not args.skip_naive:
            naive_runs.append(naive(data, grid))
        for case, kw in warm_cases:
            row, results[case] = grid_row(case, data, grid, **kw)
            runs[case].append(row)
    warm_rows = {c: median(v) for c, v in runs.items()}
    resc = results[warm_cases[0][0]]
    if naive_runs:
        rows.append(median(naive_runs))
    rows += [warm_rows[c] for c, _ in warm_cases[:2]]
    rows += [r1, warm_rows[warm_cases[2][0]], rp, warm_rows[warm_cases[3][0]], rpr, warm_rows[warm_cases[4][0]]]

    data3 = ip02_data(OUTPUTS + [MODE3])
    grid3 = metzler_grid(3, discrete=True, step=args.n3_step)
    r3, res3 = grid_row(f"N = 3, step {args.n3_step:.3g}, {args.jobs} workers (warm)", data3, grid3,
                        jobs=args.jobs)
    rows.append(r3)

    base = rows[0].wall_s if not args.skip_naive else None
    for r in rows:
        if base is not None:
            r.speedup = base / r.wall_s

    agree = float(np.nanmax(np.abs(res1.costs - resr.costs) / res1.costs))
    par = float(np.nanmax(np.abs(res1.costs - resp.costs) / res1.costs))
    via = float(np.nanmax(np.abs(res1.mode_costs - resc.mode_costs) / res1.mode_costs))
    sizes = {f"1/{k}": math.comb(k + 2, 2) ** 3 for k in (1, 2, 3, 4, 5, 10)}

    print(f"# lm-h2 grid benchmark ({platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()})\n")
    print(markdown(rows))
    print()
    print(f"- IP02 best: (p, q) = ({grid.p[res1.best // len(grid.q)]:g}, {grid.q[res1.best % len(grid.q)]:g}), "
          f"guaranteed cost {res1.costs[res1.best]:.6f}")
    print(f"- printed vs compact: max relative difference over the grid {agree:.1e}")
    print(f"- {args.jobs} workers vs 1: max relative difference {par:.1e}")
    print(f"- direct Clarabel vs cvxpy problem.solve: max relative difference of the {resc.mode_costs.size} "
          f"optimal values {via:.1e}")
    if not args.skip_naive:
        print(f"- median of {R} runs per timed case (naive walls: "
              + ", ".join(f"{w:.2f}" for w in rows[0].wall_all_s) + " s); 10x the naive loop is "
              f"{rows[0].wall_s / 10:.2f} s of wall")
    print(f"- Clarabel iterations dominate: {res1.solves} solves, "
          f"{1e3 * res1.solve_time / res1.solves:.1f} ms each inside Clarabel")
    print(f"- N = 3 ({len(grid3)} points): best cost {np.nanmin(res3.costs):.6f}, "
          f"{res3.refined} refined, {res3.rejected} rejected solutions")
    print("- N = 3 grid sizes C(1/h + 2, 2)^3 by step h: "
          + ", ".join(f"{h}: {n}" for h, n in sizes.items()))

    if args.json:
        out = {
            "rows": [asdict(r) | {"clarabel_share": r.share, "clarabel_per_worker_s": r.clarabel_per_worker}
                     for r in rows],
            "printed_vs_compact_max_rel": agree,
            "parallel_vs_serial_max_rel": par,
            "direct_vs_cvxpy_max_rel": via,
            "repeat": R,
            "n3_grid_sizes": sizes,
            "cores": os.cpu_count(),
            "python": platform.python_version(),
        }
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
        print(f"\nwrote {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
