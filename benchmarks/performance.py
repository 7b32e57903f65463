"""Performance tables of ``python -m benchmarks``: ``performance.md`` and ``performance.json``.

Ten tables, each measured in this process against a baseline run in the same
process, each figure the median of ``repeat`` runs (the ``runs`` column), on
the machine named in the header (:func:`benchmarks.common.machine`):

1. **IP02 grid** (seed 002, section 3.3, Figure 8: T = 0.1 s, 11 x 11 grid of
   step 0.1): the naive loop (a fresh cvxpy problem built and solved at every
   point and objective mode, :func:`benchmarks.bench_lm_h2.naive`) against
   :func:`synth.synthesis.grid.solve_grid`, compact and printed formulations,
   1 and ``jobs`` workers, cold (compile and worker start included) and warm.
2. **N = 2 against N = 3 modes** (mode 3 of :data:`benchmarks.bench_lm_h2.MODE3`)
   at matching steps ``1/k``: grid sizes (:func:`~synth.synthesis.metzler.grid_size`)
   and time per point.
3. **Grid step**: the IP02 grid at steps 0.5 ... 0.05, wall against points.
4. **State dimension**: seeded random plants, n = 2 ... 12, m = 2, two modes
   with conflicting outputs, sampled exactly at T = 0.1 s; time per point and
   per SDP and the fitted exponent of ``time ~ n^k``.
5. **Where a grid point's time goes** (IP02): inside Clarabel, Clarabel's
   setup and the parameter map, the a-posteriori check, the rest.
6. **Region-of-attraction sweeps** of ``plants/furuta-lqr-appendix-c.toml`` and
   ``plants/furuta-sida-pbc.toml`` (their ``[analysis]`` 1-D sweep through
   :func:`synth.pipeline.region_of_attraction`, the function the pipeline calls),
   1 and ``jobs`` workers.

``quick``: one run per row and smaller grids and sweeps (the header and each
table say which); timings of a quick run are a smoke test, not figures.

7-10. **The Metzler evaluators, the search, unresolved points, the margin**
   (:mod:`benchmarks.search`): coupled Riccati against the SDPs per point; the search against
   the grid on four families of seeded random plants; unresolved shares of the SDP-only and the
   Riccati-with-fallback grids; the margin rule on the aircraft pitch model.  One run each
   (counts and ratios, the timings are indicative).

Run: ``python -m benchmarks --only performance`` (``--quick``, ``--repeat``, ``--jobs``).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks import bench_lm_h2 as lmb
from benchmarks.common import machine, progress, spec_path
from synth.parallel import Execution
from synth.synthesis.metzler import grid_size, metzler_grid

#: Seed 002 section 3.3: the guaranteed cost of the IP02 switched design (4 digits printed).
SEED_IP02_COST = 0.0619
#: Sampling period of the random plants [s] (the IP02 one).
RANDOM_PERIOD = 0.1
#: Seed of the random plants of the state-dimension table.
RANDOM_SEED = 20261213
#: Specs whose ``[analysis]`` sweep is timed.
ROA_SPECS = ("furuta-lqr-appendix-c", "furuta-sida-pbc")


# -- tables ------------------------------------------------------------------------------------
@dataclass
class Column:
    """One column: the row key, its header and how to print it (``"{:.2f}"``; ``None`` -> blank)."""

    key: str
    header: str
    fmt: str = "{}"


@dataclass
class Table:
    """A measured table: rows of figures, its columns and a sentence computed from the figures."""

    key: str
    title: str
    setup: str
    columns: list[Column]
    rows: list[dict[str, Any]] = field(default_factory=list)
    summary: list[str] = field(default_factory=list)
    seconds: float = 0.0
    #: Further figures for the JSON (fits).
    extra: dict[str, Any] = field(default_factory=dict)

    def markdown(self, machine_line: str) -> str:
        cols = self.columns
        runs = sorted({r["runs"] for r in self.rows})
        runs_txt = " / ".join(str(r) for r in runs)
        lines = [f"## {self.title}", "", self.setup, "",
                 (f"Measured on {machine_line}; each time is the median of {runs_txt} run(s) "
                 "(column *runs*)."), "",
                 "| " + " | ".join(c.header for c in cols) + " |",
                 "|" + "|".join("---" if i == 0 else "---:" for i in range(len(cols))) + "|"]
        for r in self.rows:
            cells = []
            for c in cols:
                v = r.get(c.key)
                cells.append("" if v is None or (isinstance(v, float) and not math.isfinite(v))
                             else c.fmt.format(v))
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        lines += [f"- {s}" for s in self.summary]
        lines.append(f"- this table took {self.seconds:.1f} s to measure")
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        return {"title": self.title, "setup": self.setup,
                "columns": [dataclasses.asdict(c) for c in self.columns],
                "rows": self.rows, "summary": self.summary, "seconds": self.seconds} | self.extra


# -- timing helpers ----------------------------------------------------------------------------
def _interleaved(cases: Sequence[tuple[str, Callable[[], dict[str, Any]]]],
                 repeat: int) -> dict[str, list[dict[str, Any]]]:
    """Run every case ``repeat`` times, run by run (a shared machine slows them alike)."""
    out: dict[str, list[dict[str, Any]]] = {name: [] for name, _ in cases}
    for _ in range(repeat):
        for name, fn in cases:
            out[name].append(fn())
    return out


_TIMES = ("wall_s", "clarabel_s", "compile_s")


def _median(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """One row from the runs of a case: the median of each time, the other figures of run 1."""
    row = dict(runs[0])
    for k in _TIMES:
        if k in row and row[k] is not None:
            row[k] = float(np.median([r[k] for r in runs]))
    row["wall_all_s"] = [r["wall_s"] for r in runs]
    row["runs"] = len(runs)
    return row


def _paired_ratio(base: list[dict[str, Any]], runs: list[dict[str, Any]]) -> float:
    """Median over repetitions of ``base wall / case wall`` (both from the same repetition)."""
    return float(np.median([b["wall_s"] / r["wall_s"] for b, r in zip(base, runs)]))


def _best(res) -> float | None:
    return None if res.best is None else float(res.costs[res.best])


def _grid_run(data, grid, **kw) -> dict[str, Any]:
    from synth.synthesis import grid as gridmod

    ex = Execution(jobs=kw.pop("jobs", None), progress=False)
    res = gridmod.solve_grid(data, grid, execution=ex, **kw)
    return {"points": len(grid), "solves": res.solves, "wall_s": res.wall_time,
            "clarabel_s": res.solve_time, "compile_s": res.compile_time, "workers": res.jobs,
            "best": _best(res), "feasible": int(res.feasible.sum()), "rejected": res.rejected,
            "refined": res.refined}


def _naive_run(data, grid) -> dict[str, Any]:
    r = lmb.naive(data, grid)
    return {"points": r.points, "solves": r.solves, "wall_s": r.wall_s, "clarabel_s": r.clarabel_s,
            "compile_s": None, "workers": 1, "best": r.guaranteed}


def _per_point(row: dict[str, Any]) -> None:
    row["per_point_ms"] = 1e3 * row["wall_s"] / row["points"]
    row["clarabel_per_solve_ms"] = 1e3 * row["clarabel_s"] / row["solves"] if row["solves"] else None
    row["share"] = row["clarabel_s"] / (row["wall_s"] * row["workers"])


def _warm_workers(data, grid, jobs: int, formulations: Sequence[str]) -> None:
    """Compile in this process and in every worker (the first few points of ``grid``, one per chunk)."""
    from synth import parallel
    from synth.synthesis import grid as gridmod

    few = dataclasses.replace(grid, points=grid.points[:parallel.CHUNKS_PER_JOB * jobs], p=None, q=None)
    for f in formulations:
        gridmod.compiled_problems(data, f)
        if jobs > 1:
            gridmod.solve_grid(data, few, formulation=f, execution=Execution(jobs=jobs, progress=False))


def _loglog_slope(x: Sequence[float], y: Sequence[float]) -> float:
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


# -- 1. the IP02 grid --------------------------------------------------------------------------
def ip02_grid(*, jobs: int, repeat: int, quick: bool) -> Table:
    """Table 1."""

    step = 0.25 if quick else 0.1
    data = lmb.ip02_data(lmb.OUTPUTS)
    grid = metzler_grid(2, discrete=True, step=step)
    J = jobs

    def cold(j: int, **kw) -> Callable[[], dict[str, Any]]:
        def run() -> dict[str, Any]:
            lmb.cold(j)
            return _grid_run(data, grid, jobs=j, **kw)
        return run

    def warm(j: int, **kw) -> Callable[[], dict[str, Any]]:
        return lambda: _grid_run(data, grid, jobs=j, **kw)

    def before_warm() -> dict[str, Any]:
        _warm_workers(data, grid, J, ("compact", "printed"))
        return _naive_run(data, grid)

    naive = "naive loop: fresh cvxpy problem per solve (baseline)"
    c1, w1, p1 = ("compact, 1 worker, cold (compile included)", "compact, 1 worker, warm",
                  "printed (J_i, T_ij), 1 worker, warm")
    cJ, wJ, pJ = (f"compact, {J} workers, cold (worker start and compile included)",
                  f"compact, {J} workers, warm", f"printed (J_i, T_ij), {J} workers, warm")
    r1 = "coupled Riccati (the default evaluator; SDP only where undecided), 1 worker"
    fns: dict[str, Callable[[], dict[str, Any]]] = {
        naive: before_warm, c1: cold(1), w1: warm(1), p1: warm(1, formulation="printed"),
        r1: warm(1, evaluator="riccati")}
    if J > 1:
        fns |= {cJ: cold(J), wJ: warm(J), pJ: warm(J, formulation="printed")}
    order = [n for n in (naive, c1, w1, cJ, wJ, p1, pJ, r1) if n in fns]
    # Each repetition: the cold rows, then (caches re-warmed) the naive loop and the warm rows.
    execution = [n for n in (c1, cJ) if n in fns] + [n for n in (naive, w1, p1, wJ, pJ, r1) if n in fns]
    runs = _interleaved([(n, fns[n]) for n in execution], repeat)
    rows = []
    for name in order:
        row = _median(runs[name])
        row["case"] = name
        row["speedup"] = _paired_ratio(runs[naive], runs[name])
        _per_point(row)
        rows.append(row)
    by = {r["case"]: r for r in rows}
    warm1 = by[w1]
    label = f"{len(grid)} points (step {step:g})" + (", quick: coarser than Figure 8's 11 x 11" if quick else "")
    t = Table(
        "ip02_grid", "1. IP02 grid: solve_grid against the naive loop",
        f"Seed 002 section 3.3 (Figure 8): IP02 (47) sampled at T = 0.1 s, two objective modes per "
        f"point, {label}. *speed-up* is the naive loop's wall over the row's, the median of the "
        f"per-repetition ratios; *Clarabel share* is the time inside Clarabel over wall x workers. "
        "Cold rows start from an empty problem cache (and, with several workers, new worker "
        "processes); warm rows reuse them.",
        [Column("case", "case"), Column("points", "points"), Column("solves", "solves"),
         Column("workers", "workers"), Column("wall_s", "wall [s]", "{:.2f}"),
         Column("per_point_ms", "per point [ms]", "{:.1f}"),
         Column("clarabel_s", "in Clarabel [s]", "{:.2f}"),
         Column("share", "Clarabel share", "{:.0%}"), Column("speedup", "speed-up vs naive", "{:.1f}x"),
         Column("best", "best cost", "{:.6f}"), Column("runs", "runs")],
        rows)
    target = by[wJ] if J > 1 else warm1
    x = target["speedup"]
    sdp_rows = [r for r in rows[1:] if r["case"] != r1]
    best_row = max(sdp_rows, key=lambda r: r["speedup"])
    t.summary.append(
        f"{target['case']}: {x:.1f}x the naive loop (the SDP route against a 10x target: "
        + ("met" if x >= 10 else f"not met, {10 / x:.2f}x short: Clarabel's own time is most of it") +
        f"); fastest SDP row: {best_row['case']}, {best_row['speedup']:.1f}x")
    ric = by[r1]
    t.summary.append(f"the default route, {r1}: {ric['speedup']:.0f}x the naive loop ({ric['per_point_ms']:.2f} ms a "
                     f"point, {ric['solves']} SDP solves), best cost {ric['best']:.6f}")
    if J > 1:
        rJ = by[wJ]
        t.summary.append(
            f"{J} workers against 1 (warm, compact): {_paired_ratio(runs[w1], runs[wJ]):.2f}x; "
            f"Clarabel share {warm1['share']:.0%} with 1 worker, {rJ['share']:.0%} with {J}")
    pr1 = by[p1]
    t.summary.append(f"printed formulation (with slacks) against compact, 1 worker warm: "
                     f"{pr1['wall_s'] / warm1['wall_s']:.2f}x the time")
    naive_row = by[naive]
    t.summary.append(f"naive loop: {naive_row['share']:.0%} of its time inside Clarabel, the rest is "
                     "cvxpy building and compiling a problem per solve")
    costs = {round(r["best"], 4) for r in rows if r["best"] is not None}
    t.summary.append("best guaranteed cost in every row: " + ", ".join(f"{c:.4f}" for c in sorted(costs))
                     + f" (seed 002 section 3.3: {SEED_IP02_COST})")
    return t


# -- 2. N = 2 against N = 3 --------------------------------------------------------------------
def modes_table(*, jobs: int, repeat: int, quick: bool) -> Table:

    steps = (1.0,) if quick else (1.0, 0.5)
    datas = {2: lmb.ip02_data(lmb.OUTPUTS), 3: lmb.ip02_data(lmb.OUTPUTS + [lmb.MODE3])}
    cases = []
    grids = {}
    for h in steps:
        for N in (2, 3):
            grids[(N, h)] = metzler_grid(N, discrete=True, step=h)
            cases.append(((N, h), lambda N=N, h=h: _grid_run(datas[N], grids[(N, h)], jobs=jobs)))
    for N in (2, 3):
        _warm_workers(datas[N], grids[(N, steps[-1])], jobs, ("compact",))
    runs = _interleaved([(f"N={N} step={h}", fn) for (N, h), fn in cases], repeat)
    rows = []
    for (N, h), _ in cases:
        row = _median(runs[f"N={N} step={h}"])
        row.update({"modes": N, "step": h, "grid_size": grid_size(N, discrete=True, step=h)})
        _per_point(row)
        rows.append(row)
    t = Table(
        "modes", "2. Two against three modes",
        f"IP02 with the outputs of section 3.3, and a third mode (E_3 = [[10, -6, 0, 0], [0, 0, 0, 1]], "
        f"F_3 = [[0], [0.05]]); discrete grids of step 1/k (N = 3: each column of Pi on the simplex, "
        f"C(k + 2, 2)^3 points); {jobs} worker(s), warm."
        + (" Quick: step 1 only." if quick else ""),
        [Column("modes", "N"), Column("step", "step", "{:g}"), Column("points", "points"),
         Column("grid_size", "grid_size()"), Column("solves", "solves"), Column("wall_s", "wall [s]", "{:.2f}"),
         Column("per_point_ms", "per point [ms]", "{:.1f}"),
         Column("clarabel_per_solve_ms", "Clarabel per SDP [ms]", "{:.1f}"),
         Column("best", "guaranteed cost", "{:.6f}"), Column("runs", "runs")],
        rows)
    for h in steps:
        r2, r3 = (next(r for r in rows if r["modes"] == N and r["step"] == h) for N in (2, 3))
        le = r3["best"] is not None and r2["best"] is not None and r3["best"] <= r2["best"] + 1e-6
        t.summary.append(
            f"step {h:g}: {r3['points']} points against {r2['points']}; a point costs "
            f"{r3['per_point_ms'] / r2['per_point_ms']:.1f}x, the grid {r3['wall_s'] / r2['wall_s']:.1f}x; "
            f"N = 3 cost {r3['best']:.6f} " + ("<=" if le else ">") + f" N = 2 cost {r2['best']:.6f}")
    sizes = {f"1/{k}": grid_size(3, discrete=True, step=1 / k) for k in (1, 2, 3, 4, 5, 10)}
    t.summary.append("N = 3 grid sizes by step: " + ", ".join(f"{h}: {n}" for h, n in sizes.items())
                     + " (N = 2: (1/h + 1)^2)")
    return t


# -- 3. grid step ------------------------------------------------------------------------------
def step_table(*, jobs: int, repeat: int, quick: bool) -> Table:

    steps = (0.5, 0.25, 0.1) if quick else (0.5, 0.25, 0.2, 0.1, 0.05)
    data = lmb.ip02_data(lmb.OUTPUTS)
    grids = {h: metzler_grid(2, discrete=True, step=h) for h in steps}
    _warm_workers(data, grids[steps[-1]], jobs, ("compact",))
    runs = _interleaved([(str(h), lambda h=h: _grid_run(data, grids[h], jobs=jobs)) for h in steps], repeat)
    rows = []
    for h in steps:
        row = _median(runs[str(h)])
        row.update({"step": h, "grid_size": grid_size(2, discrete=True, step=h)})
        _per_point(row)
        rows.append(row)
    P = np.array([r["points"] for r in rows], float)
    W = np.array([r["wall_s"] for r in rows])
    b, a = np.polyfit(P, W, 1)
    big = rows[-2:]
    k = _loglog_slope([r["points"] for r in big], [r["wall_s"] for r in big])
    t = Table(
        "grid_step", "3. Grid step (IP02)",
        f"The IP02 grid of table 1 at several steps, compact, {jobs} worker(s), warm."
        + (" Quick: steps 0.5, 0.25, 0.1." if quick else ""),
        [Column("step", "step", "{:g}"), Column("points", "points"), Column("grid_size", "grid_size()"),
         Column("solves", "solves"), Column("wall_s", "wall [s]", "{:.2f}"),
         Column("per_point_ms", "per point [ms]", "{:.1f}"), Column("share", "Clarabel share", "{:.0%}"),
         Column("best", "best cost", "{:.6f}"), Column("runs", "runs")],
        rows)
    t.summary.append(f"least squares: wall = {a:.2f} s + {1e3 * b:.1f} ms x points; log-log slope between "
                     f"the two finest grids {k:.2f} (1 = time proportional to points)")
    t.summary.append(f"per point: {rows[0]['per_point_ms']:.1f} ms at {rows[0]['points']} points, "
                     f"{rows[-1]['per_point_ms']:.1f} ms at {rows[-1]['points']} (the fixed cost of "
                     "dispatching chunks is spread over more points)")
    return t


# -- 4. state dimension ------------------------------------------------------------------------
def random_data(n: int, m: int = 2):
    """A seeded random plant with two conflicting outputs, sampled exactly at :data:`RANDOM_PERIOD`.

    ``A`` standard normal scaled to a spectral radius in [0.5, 2] (as ``tests/conftest.py``'s
    ``random_plant``), ``B`` standard normal; mode 1 weighs the input heavily
    (``z_1 = [0.1 x; 10 u]``), mode 2 the states (``z_2 = [x; 0.1 u]``); ``x0`` a random unit
    vector.  Two inputs: with one, plants of 10 states and more are so close to uncontrollable
    (single-mode costs of 1e5 to 1e7) that Clarabel fails at every point.  The costs are sampled
    by Van Loan's method (seed 002 eq. (62)) and each mode is solved in the coordinates of its
    Riccati solution, as :func:`synth.synthesis.lm_h2.lm_h2` does.
    """
    from synth.linear import LinearModel
    from synth.problems import lyapunov_metzler as lmp
    from synth.sampling import QuadraticCost, discretize, discretize_cost
    from synth.synthesis.lm_h2 import single_mode_riccati

    rng = np.random.default_rng([RANDOM_SEED, n, m])
    A = rng.standard_normal((n, n))
    A = A / max(1.0, np.abs(np.linalg.eigvals(A)).max()) * rng.uniform(0.5, 2.0)
    B = rng.standard_normal((n, m))
    x0 = rng.standard_normal(n)
    x0 /= np.linalg.norm(x0)
    model = LinearModel(A, B)
    d = discretize(model, RANDOM_PERIOD)
    Z = np.zeros
    outputs = [(np.vstack([0.1 * np.eye(n), Z((m, n))]), np.vstack([Z((n, m)), 10 * np.eye(m)])),
               (np.vstack([np.eye(n), Z((m, n))]), np.vstack([Z((n, m)), 0.1 * np.eye(m)]))]
    costs = [discretize_cost(model, QuadraticCost.from_output(E, F), RANDOM_PERIOD) for E, F in outputs]
    riccati = [single_mode_riccati(d, c) for c in costs]
    balance = riccati if any(P is not None for P in riccati) else None
    return lmp.lm_data(d.A, d.B, [c.factor() for c in costs], x0, discrete=True, balance=balance)


def dimension_table(*, repeat: int, quick: bool) -> Table:
    from synth.synthesis import grid as gridmod

    dims = (2, 4, 6) if quick else (2, 4, 6, 8, 10, 12)
    step = 1.0  # 4 points: an SDP of n = 12 takes about a second
    grid = metzler_grid(2, discrete=True, step=step)
    rows = []
    for n in dims:
        progress(f"[performance] random plant n = {n} ...")
        data = random_data(n)
        compile_s = gridmod.compiled_problems(data, "compact")[1]
        row = _median([_grid_run(data, grid, jobs=1) for _ in range(repeat)])
        row.update({"n": n, "compile_s": compile_s})
        _per_point(row)
        row["clarabel_per_point_ms"] = 1e3 * row["clarabel_s"] / row["points"]
        rows.append(row)
    fit = [r for r in rows if r["n"] >= 4] or rows
    k_sdp = _loglog_slope([r["n"] for r in fit], [r["clarabel_per_solve_ms"] for r in fit])
    k_pt = _loglog_slope([r["n"] for r in fit], [r["per_point_ms"] for r in fit])
    t = Table(
        "state_dimension", "4. State dimension (random plants)",
        f"Seeded random plants (seed {RANDOM_SEED}), m = 2, two modes with conflicting outputs "
        f"(z_1 = [0.1 x; 10 u], z_2 = [x; 0.1 u]), sampled exactly at T = {RANDOM_PERIOD:g} s; grid step "
        f"{step:g} ({len(grid)} points), compact, 1 worker (in this process), warm (the "
        "problems compiled first; *compile* is that time)." + (" Quick: n = 2, 4, 6." if quick else ""),
        [Column("n", "n"), Column("points", "points"), Column("feasible", "feasible"),
         Column("solves", "solves"), Column("wall_s", "wall [s]", "{:.2f}"),
         Column("per_point_ms", "per point [ms]", "{:.1f}"),
         Column("clarabel_per_solve_ms", "Clarabel per SDP [ms]", "{:.1f}"),
         Column("share", "Clarabel / per point", "{:.0%}"), Column("compile_s", "compile [s]", "{:.2f}"),
         Column("best", "best cost", "{:.4g}"), Column("runs", "runs")],
        rows)
    ns = ", ".join(str(r["n"]) for r in fit)
    t.summary.append(f"fitted over n = {ns}: Clarabel time per SDP ~ n^{k_sdp:.1f}, whole time per point "
                     f"~ n^{k_pt:.1f}")
    t.summary.append(f"Clarabel's share of a point grows from {rows[0]['share']:.0%} (n = {rows[0]['n']}) "
                     f"to {rows[-1]['share']:.0%} (n = {rows[-1]['n']}): beyond small plants the solver "
                     "is the whole cost")
    t.extra["fit"] = {"k_clarabel_per_sdp": k_sdp, "k_per_point": k_pt, "fit_n": [r["n"] for r in fit]}
    return t


# -- 5. where the time of a point goes ---------------------------------------------------------
def breakdown_table(*, repeat: int, quick: bool, naive: dict[str, Any] | None = None) -> Table:
    from synth.synthesis import grid as gridmod

    step = 0.25 if quick else 0.1
    data = lmb.ip02_data(lmb.OUTPUTS)
    grid = metzler_grid(2, discrete=True, step=step)
    probs, _ = gridmod.compiled_problems(data, "compact")
    opts = gridmod.GRID_SOLVER_OPTIONS

    def one() -> dict[str, Any]:
        whole = _grid_run(data, grid, jobs=1)["wall_s"]
        inside = call = check = cvx = 0.0
        solves = 0
        for Pi in grid.points:
            for pr in probs:
                sol = pr.solve(Pi, extract=True, **opts)
                t0 = time.perf_counter()
                gridmod.certify(data, Pi, sol)
                check += time.perf_counter() - t0
                inside += sol.solve_time
                call += sol.wall_time
                cvx += pr.solve(Pi, extract=True, path="cvxpy", **opts).wall_time
                solves += 1
        return {"inside": inside, "call": call, "check": check, "cvxpy": cvx, "solves": solves,
                "whole": whole}

    runs = [one() for _ in range(repeat)]
    med = {k: float(np.median([r[k] for r in runs])) for k in ("inside", "call", "check", "cvxpy", "whole")}
    S = runs[0]["solves"]
    P = len(grid)
    whole = med["whole"] / P
    per_pt = S / P  # solves per point in this loop (every objective mode is solved)
    rows = []

    def add(what: str, per_sdp: float | None, per_point: float, runs_: int) -> None:
        rows.append({"what": what, "per_sdp_ms": None if per_sdp is None else 1e3 * per_sdp,
                     "per_point_ms": 1e3 * per_point, "share": per_point / whole, "runs": runs_})

    add("inside Clarabel (its solve time)", med["inside"] / S, med["inside"] / P, repeat)
    setup = (med["call"] - med["inside"]) / S
    add("Clarabel setup, parameter map, solution recovery", setup, setup * per_pt, repeat)
    add("a-posteriori P-form check (certify)", med["check"] / S, med["check"] / P, repeat)
    rest = whole - (med["call"] + med["check"]) / P
    add("rest of the grid loop (by difference)", None, rest, repeat)
    add("whole point in solve_grid (1 worker, warm)", whole / per_pt, whole, repeat)
    add("for comparison: the same solve through cvxpy problem.solve", med["cvxpy"] / S,
        med["cvxpy"] / P, repeat)
    if naive is not None:
        add("for comparison: naive loop (fresh problem per solve; table 1)", naive["wall_s"] / naive["solves"],
            naive["wall_s"] / naive["points"], naive["runs"])
    t = Table(
        "per_sdp", "5. Time per SDP inside the solver against the whole per-point time (IP02)",
        f"The compiled IP02 problems of table 1 solved at each of its {P} points for both objective "
        f"modes ({S} solves) in a plain loop, timing each part, each repetition after a solve_grid run "
        "of the same grid (1 worker, warm); *share* is of that run's whole per-point time.",
        [Column("what", "part"), Column("per_sdp_ms", "per SDP [ms]", "{:.2f}"),
         Column("per_point_ms", "per point [ms]", "{:.2f}"), Column("share", "share of a point", "{:.0%}"),
         Column("runs", "runs")],
        rows)
    t.summary.append(f"Clarabel's own solve is {rows[0]['share']:.0%} of a grid point; the overhead "
                     f"around it {1 - rows[0]['share']:.0%} ({1e3 * (whole - med['inside'] / P):.1f} ms "
                     "per point)")
    t.summary.append(f"a solve through cvxpy's problem.solve costs {med['cvxpy'] / med['call']:.2f}x the "
                     "direct Clarabel call")
    return t


# -- 6. region-of-attraction sweeps -----------------------------------------------------------
def roa_table(*, jobs: int, repeat: int, quick: bool) -> Table:
    from synth import methods
    from synth.pipeline import region_of_attraction, solve_spec
    from synth.spec import load_spec

    step_quick = 4.0
    prepared = []
    for name in ROA_SPECS:
        spec = load_spec(spec_path(name))
        solved = solve_spec(dataclasses.replace(spec, analysis=None), execution=Execution(jobs=1, progress=False))
        pm, design = solved.plant, solved.design
        # The 1-D sweep of the spec's [analysis] (its 2-D slice, several hundred runs, is left out).
        a = {k: v for k, v in spec.analysis.items() if not k.startswith("slice_")}
        if quick:
            a["theta_u_step_deg"] = step_quick
        prepared.append((name, dataclasses.replace(spec, analysis=a), pm, design))

    def run(spec, pm, design, j: int) -> Callable[[], dict[str, Any]]:
        def f() -> dict[str, Any]:
            t0 = time.perf_counter()
            out = region_of_attraction(spec, pm, design, methods.get(design.method),
                                       execution=Execution(jobs=j, progress=False))
            wall = time.perf_counter() - t0
            roa = out["region_of_attraction"]
            return {"wall_s": wall, "simulations": len(roa["grid_deg"]), "theta_u_deg": roa["theta_u_deg"],
                    "workers": j}
        return f

    workers = (1, jobs) if jobs > 1 else (1,)
    cases = [((name, j), run(spec, pm, d, j)) for name, spec, pm, d in prepared for j in workers]
    if jobs > 1:  # start the workers (the pipeline's sweep follows its grid search, workers up)
        from joblib import Parallel, delayed

        Parallel(n_jobs=jobs)(delayed(abs)(i) for i in range(2 * jobs))
    runs = _interleaved([(f"{n}/{j}", fn) for (n, j), fn in cases], repeat)
    rows = []
    for (name, j), _ in cases:
        row = _median(runs[f"{name}/{j}"])
        row.update({"spec": name, "per_sim_ms": 1e3 * row["wall_s"] / row["simulations"],
                    "speedup": _paired_ratio(runs[f"{name}/1"], runs[f"{name}/{j}"])})
        rows.append(row)
    sweep = (f"theta_u(0) from rest on the spec's range at {step_quick:g} deg (quick; the specs ask for 1 deg)"
             if quick else "theta_u(0) from rest on the spec's range and step")
    t = Table(
        "roa", "6. Region-of-attraction sweeps",
        f"synth.pipeline.region_of_attraction (what the pipeline runs for an [analysis] table) on the "
        f"1-D sweep of {sweep}: the nonlinear Furuta pendulum, +-12 V, cut-off pi/4, 10 s per run; "
        "the time includes the sublevel-set certificate (a fraction of a second); the 2-D slice of "
        "the same tables is not timed.",
        [Column("spec", "spec"), Column("workers", "workers"), Column("simulations", "simulations"),
         Column("wall_s", "wall [s]", "{:.2f}"), Column("per_sim_ms", "per simulation [ms]", "{:.1f}"),
         Column("speedup", "speed-up vs 1 worker", "{:.2f}x"),
         Column("theta_u_deg", "region [deg]", "{:g}"), Column("runs", "runs")],
        rows)
    for name in ROA_SPECS:
        rs = [r for r in rows if r["spec"] == name]
        txt = f"{name}: {rs[0]['simulations']} simulations, {rs[0]['per_sim_ms']:.0f} ms each on 1 worker"
        if len(rs) > 1:
            txt += f"; {rs[1]['workers']} workers {rs[1]['speedup']:.2f}x faster"
        t.summary.append(txt)
    return t


# -- 7-10. the Metzler evaluators, the search, unresolved points, the margin ---------------------
def evaluator_table(*, quick: bool) -> Table:
    from benchmarks import search as sb

    rows = sb.evaluator_rows(quick=quick)
    t = Table(
        "evaluators", "7. Coupled Riccati against the SDPs, per Metzler matrix",
        "Every point of each grid evaluated both ways by synth.synthesis.grid.solve_grid in this process "
        f"(BLAS threads: {sb.blas_threads()}): evaluator \"riccati\" (coupled Riccati equations, Newton "
        "from the previous point's gains or a common stabilizing gain, the SDP at a point the iteration "
        "leaves undecided) and \"sdp\" (the N SDPs, each certified a posteriori); problems compiled "
        "before timing. *agree*: largest |SDP / Riccati - 1| over the mode costs both certify; *SDP below*: "
        "the least SDP / Riccati - 1 (the SDP's optimum may not be below the infimum beyond its accuracy); "
        "*lost a mode*: points the SDPs certify but where a mode the Riccati equations certify failed "
        "(Clarabel error or a rejected solution), so the SDP's guaranteed cost there is another mode's, "
        "higher; random plants: the families of table 8 (benchmarks/search.py)." + (
            " Quick: one random plant per family." if quick else ""),
        [Column("case", "case"), Column("points", "points"), Column("ric_ms", "Riccati per point [ms]", "{:.2f}"),
         Column("sdp_ms", "SDP per point [ms]", "{:.1f}"), Column("speedup", "SDP / Riccati time", "{:.0f}x"),
         Column("agree", "agree (max rel, per mode)", "{:.1e}"), Column("below", "SDP below", "{:.1e}"),
         Column("lost", "points where the SDP lost a mode"),
         Column("only_ric", "only Riccati certifies"), Column("only_sdp", "only SDP certifies"),
         Column("fallbacks", "SDP fallbacks"), Column("ric_best", "best (Riccati)", "{:.6g}"),
         Column("sdp_best", "best (SDP)", "{:.6g}"), Column("runs", "runs")],
        rows)
    sp = [r["speedup"] for r in rows]
    t.summary.append(f"Riccati is {min(sp):.0f}x to {max(sp):.0f}x faster per point (median "
                     f"{float(np.median(sp)):.0f}x); largest disagreement of a mode cost both certify "
                     f"{max(r['agree'] or 0 for r in rows):.1e}; points only the Riccati route certifies: "
                     f"{sum(r['only_ric'] for r in rows)}, only the SDPs: {sum(r['only_sdp'] for r in rows)}; "
                     f"points where the SDPs lost a mode: {sum(r['lost'] for r in rows)}")
    return t


def search_table(*, jobs: int, quick: bool) -> Table:
    from benchmarks import search as sb

    rows, per_plant = sb.search_rows(jobs=jobs, quick=quick)
    t = Table(
        "search", "8. The Metzler search against the grid",
        f"Seeded random plants (benchmarks/search.py, seed {sb.FAMILY_SEED}; n cycling over 2..6, "
        f"coordinates over 0, 1, 2 decades; the table-4 families: z_1 = [0.1 x; 10 u], z_2 = [x; 0.1 u], "
        f"A scaled to a spectral radius in [1.5, 6]), {rows[0]['plants']} per family: the grid (N = 2: step 0.1 "
        f"sampled, max/10 continuous; N = 3: step 1/4, max/4) by the Riccati evaluator, against "
        "synth.synthesis.search.search_metzler with its default budget (12 for N = 2, 100 for N = 3), "
        f"continuous rates up to {sb.VMAX:g}. *evaluations / grid*: Metzler matrices the search evaluated "
        "over grid points; *cost ratio*: the search's best over the grid's best (below 1: off the grid, "
        f"lower); *target*: every plant within {sb.TARGET_GAP:g} relative (or below) with at most 10 % "
        "(N = 2) / 3 % (N = 3) of the grid's points." + (" Quick: 3 plants, N = 3 grids at step 1/2, no table-4 "
                                                  "families." if quick else ""),
        [Column("family", "family"), Column("plants", "plants"), Column("grid_points", "grid points"),
         Column("budget", "budget"), Column("evals_median", "evaluations median", "{:g}"),
         Column("evals_worst", "evaluations worst"), Column("share_median", "evaluations / grid median", "{:.1%}"),
         Column("share_worst", "evaluations / grid worst", "{:.1%}"),
         Column("ratio_median", "cost ratio median", "{:.6f}"), Column("ratio_worst", "cost ratio worst", "{:.6f}"),
         Column("within", "within 1e-3", "{:.0%}"), Column("below", "below the grid", "{:.0%}"),
         Column("met", "target met"), Column("search_ms", "search [ms] median", "{:.0f}"),
         Column("grid_s", "grid [s] median", "{:.2f}"), Column("sdp_solves", "SDP solves (all plants)"),
         Column("runs", "runs")],
        rows)
    for r in rows:
        txt = (f"{r['family']}: worst cost ratio {r['ratio_worst']:.6f} with at most {r['evals_worst']} "
               f"evaluations ({r['share_worst']:.1%} of {r['grid_points']}); stopped: "
               + ", ".join(f"{k} {v}" for k, v in r["stopped"].items()))
        if not r["met"]:
            why = []
            if r["ratio_worst"] > 1 + sb.TARGET_GAP:
                why.append(f"the worst plant ends {r['ratio_worst'] - 1:.2%} above the grid's best (a narrow "
                           "valley the cover, the edge models and the descents miss within the budget; "
                           f"{1 - r['within']:.0%} of the plants are off by more than {sb.TARGET_GAP:g})")
            if r["share_worst"] > r["target_share"] + 1e-12:
                why.append(f"up to {r['share_worst']:.1%} of the grid's points evaluated (target "
                           f"{r['target_share']:.0%}" + ("; the quick run's grid is smaller than the target's)"
                                                          if quick else ")"))
            txt += "; target not met: " + "; ".join(why)
        t.summary.append(txt)
    t.extra["per_plant"] = per_plant
    return t


def unresolved_table(*, quick: bool) -> Table:
    from benchmarks import search as sb

    rows = sb.unresolved_rows(quick=quick)
    t = Table(
        "unresolved", "9. Unresolved points: SDPs alone against Riccati with the SDP fallback",
        "Share of grid points neither certified nor refuted (status \"unresolved\"), mean and worst over "
        "the plants of a family: the SDPs alone with the seed's margin rule (1e-6 per step; 1e-6 ||A|| "
        "continuous), the SDPs alone with the closed-loop margin, and Riccati with the per-point SDP "
        "fallback (closed-loop margin). *SolverError share*: SDP solves ending in a Clarabel failure "
        "(closed-loop margin, worst plant). *decoupled ok*: plants whose Pi = I (Pi = 0) reproduces the "
        "best single-mode cost to 1e-4." + (" Quick: 2 plants per family." if quick else ""),
        [Column("family", "family"), Column("plants", "plants"), Column("points", "points"),
         Column("old_unres_mean", "SDP, seed margin: mean", "{:.1%}"),
         Column("old_unres_max", "SDP, seed margin: worst", "{:.1%}"),
         Column("sdp_unres_mean", "SDP: mean", "{:.1%}"), Column("sdp_unres_max", "SDP: worst", "{:.1%}"),
         Column("sdp_err_max", "SolverError share, worst", "{:.1%}"),
         Column("ric_unres_mean", "Riccati + fallback: mean", "{:.1%}"),
         Column("ric_unres_max", "Riccati + fallback: worst", "{:.1%}"),
         Column("fallback_max", "SDP fallbacks, worst", "{:.1%}"),
         Column("old_dec", "decoupled ok (SDP, seed margin)"), Column("sdp_dec", "decoupled ok (SDP)"),
         Column("ric_dec", "decoupled ok (Riccati)"), Column("runs", "runs")],
        rows)
    total = sum(r["plants"] for r in rows)
    t.summary.append(f"unresolved after Riccati + fallback: worst {max(r['ric_unres_max'] for r in rows):.1%}; "
                     f"SDPs alone: worst {max(r['sdp_unres_max'] for r in rows):.1%} (seed margin "
                     f"{max(r['old_unres_max'] for r in rows):.1%}); decoupled point reproduces the best single "
                     f"mode on {sum(r['ric_dec'] for r in rows)}/{total} plants (Riccati), "
                     f"{sum(r['sdp_dec'] for r in rows)}/{total} (SDP), {sum(r['old_dec'] for r in rows)}/{total} "
                     "(SDP, seed margin)")
    return t


def margin_table() -> Table:
    from benchmarks import search as sb

    rows = sb.margin_rows()
    t = Table(
        "margin", "10. The margin of the strict inequalities",
        "The best grid point's guarantee over the best single-mode cost, with the seed's margin rule "
        "(1e-6 per step; 1e-6 max(1, ||A||) in continuous time; SDP grid, as before) and with the margin "
        "relative to the slowest single-mode closed loop (1e-6 times 1 - rho^2 per step, or -2 max Re "
        "lambda per second; the design's default route). synth verify's row \"switched guarantee <= best "
        "single mode\" allows 1 + 1e-4. *slowest*: -max Re lambda (continuous) or 1 - rho (sampled) of the "
        "slowest single-mode loop.",
        [Column("case", "case"), Column("norm_A", "||A||", "{:.3g}"), Column("slowest", "slowest", "{:.3g}"),
         Column("old_margin", "seed margin", "{:.2e}"), Column("old_ratio", "ratio (seed margin)", "{:.6f}"),
         Column("old_pass", "verify row (seed margin)"), Column("new_margin", "closed-loop margin", "{:.2e}"),
         Column("new_ratio", "ratio (closed-loop margin)", "{:.7f}"), Column("new_pass", "verify row"),
         Column("runs", "runs")],
        rows)
    for r in rows:
        t.summary.append(f"{r['case']}: {r['old_ratio']:.6f} -> {r['new_ratio']:.7f}")
    return t


def cli_table(*, repeat: int, quick: bool) -> Table:
    """Whole-process time of the command line (:mod:`benchmarks.cli_timing`); the before/after rows
    when ``SYNTH_CLI_BEFORE`` names a checkout of an earlier synth."""
    import os
    import subprocess

    from benchmarks import cli_timing

    before = os.environ.get("SYNTH_CLI_BEFORE")
    before_path = Path(before) if before else None
    r = cli_timing.measure(1 if quick else repeat, before_path, naive=True)
    m, q = r["median_s"], r["ratios"]
    label = ""
    if before_path is not None:
        rev = subprocess.run(["git", "-C", str(before_path), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, check=False).stdout.strip()
        label = f"before = commit {rev}" if rev else f"before = {before_path}"
    rows = []

    def add(what: str, key: str, ratio: str = "") -> None:
        rows.append({"what": what, "wall": m[key], "ratio": ratio, "runs": r["repeat"]})

    if "help_before" in m:
        add("`synth --help`, before", "help_before", f"{q['help_before_over_after']:.1f}x the time after")
    add("`synth --help`", "help")
    if "solve_before" in m:
        add(f"`synth solve {r['spec']}`, whole process, before", "solve_before",
            f"{q['solve_before_over_after']:.1f}x the time after")
    add(f"`synth solve {r['spec']}`, whole process", "solve")
    add("in process: `import synth.pipeline, synth.spec`", "in_process_import_s")
    add("in process: first `solve_spec` (lazy imports included)", "in_process_first_s",
        f"whole process / this = {q['solve_over_in_process_first']:.2f}; / (import + this) = "
        f"{q['solve_over_import_and_first']:.2f}")
    add("in process: second `solve_spec` (warm)", "in_process_warm_s",
        f"whole process / this = {q['solve_over_in_process_warm']:.1f}")
    add("naive per-point cvxpy loop of the same grid, as its own process", "naive_process",
        f"{q['naive_process_over_solve']:.1f}x the whole-process `synth solve`")
    t = Table(
        "cli", "11. Whole-process time of the command line",
        "Separate processes in one command, interleaved round by round (benchmarks/cli_timing.py): `synth "
        "--help`, `synth solve` of the shipped IP02 spec (121 Metzler points, interpreter start to artifact "
        "written), the same solve in a process that times its imports and two `solve_spec` calls, and the "
        "naive loop (a fresh cvxpy problem built and solved per point and objective mode) as its own process"
        + (f"; {label}" if label else "") + ".",
        [Column("what", "what"), Column("wall", "wall [s]", "{:.2f}"), Column("ratio", "ratio"),
         Column("runs", "runs")],
        rows, extra={"cli_timing": r})
    t.summary.append(f"whole-process synth solve {m['solve']:.2f} s = {q['solve_over_import_and_first']:.2f}x "
                     f"the in-process imports plus first solve ({m['in_process_import_s']:.2f} + "
                     f"{m['in_process_first_s']:.2f} s), {q['solve_over_in_process_first']:.2f}x the first solve "
                     f"alone; {q['naive_process_over_solve']:.1f}x faster than the naive loop's process")
    return t


# -- the part ----------------------------------------------------------------------------------
def run(out: Path, *, jobs: int, repeat: int, quick: bool) -> list[Path]:
    """Measure the tables and write ``out/performance.md`` and ``out/performance.json``.

    Parameters
    ----------
    out : Path
        Directory to write into (exists).
    jobs : int
        Workers of the parallel rows (their counterpart always runs on 1).
    repeat : int
        Runs per timed case; each figure is their median.
    quick : bool
        Smaller grids and sweeps (the tables say which).

    Returns
    -------
    list of Path
        The files written.
    """
    repeat = max(1, int(repeat))
    jobs = max(1, int(jobs))
    started = datetime.datetime.now().astimezone()
    t_all = time.perf_counter()
    mline = machine()
    tables: list[Table] = []

    def timed(label: str, fn: Callable[[], Table]) -> Table:
        progress(f"[performance] {label} ...")
        t0 = time.perf_counter()
        tab = fn()
        tab.seconds = time.perf_counter() - t0
        tables.append(tab)
        return tab

    t1 = timed("IP02 grid against the naive loop", lambda: ip02_grid(jobs=jobs, repeat=repeat, quick=quick))
    naive_row = t1.rows[0]
    timed("two against three modes", lambda: modes_table(jobs=jobs, repeat=repeat, quick=quick))
    timed("grid step", lambda: step_table(jobs=jobs, repeat=repeat, quick=quick))
    timed("state dimension", lambda: dimension_table(repeat=repeat, quick=quick))
    timed("time per SDP", lambda: breakdown_table(repeat=repeat, quick=quick, naive=naive_row))
    timed("region-of-attraction sweeps", lambda: roa_table(jobs=jobs, repeat=repeat, quick=quick))
    timed("Riccati against SDP", lambda: evaluator_table(quick=quick))
    timed("search against grid", lambda: search_table(jobs=jobs, quick=quick))
    timed("unresolved points", lambda: unresolved_table(quick=quick))
    timed("the margin", margin_table)
    timed("the command line", lambda: cli_table(repeat=repeat, quick=quick))
    total = time.perf_counter() - t_all

    cmd = "python -m benchmarks --only performance" + (" --quick" if quick else f" --repeat {repeat}") \
        + f" --jobs {jobs}"
    head = [
        "# Performance",
        "",
        (f"Generated by `{cmd}` (or `python -m benchmarks`, which also writes the other parts); "
        "do not edit by hand."),
        "",
        f"- machine: {mline}",
        f"- date: {started.isoformat(timespec='seconds')}",
        f"- repetitions: {repeat} per timed case (medians shown; column *runs*)",
        f"- workers of the parallel rows: {jobs}",
        f"- quick: {'yes: one run per row, smaller grids and sweeps; timings are a smoke test' if quick else 'no'}",
        f"- measured in {total:.0f} s",
        "",
        ("Every ratio compares rows measured in this one run (the machine may be shared: compare "
        "rows of a table, not runs of different days)."),
    ]
    md = "\n".join(head) + "\n\n" + "\n\n".join(t.markdown(mline) for t in tables) + "\n"
    doc = {
        "generated_by": cmd,
        "machine": mline,
        "date": started.isoformat(timespec="seconds"),
        "repeat": repeat,
        "jobs": jobs,
        "quick": quick,
        "seconds": total,
        "seed_ip02_cost": SEED_IP02_COST,
        "tables": {t.key: t.as_dict() for t in tables},
    }
    out.mkdir(parents=True, exist_ok=True)
    md_path, json_path = out / "performance.md", out / "performance.json"
    md_path.write_text(md)
    json_path.write_text(json.dumps(doc, indent=2, default=_json_default) + "\n")
    return [md_path, json_path]


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")
