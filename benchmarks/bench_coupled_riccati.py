"""Benchmark: a Lyapunov-Metzler grid point by coupled Riccati equations against the N SDPs.

For each case, every Metzler matrix is solved both ways:

* :mod:`synth.problems.coupled_riccati`: one fixed-point problem per point, cold
  (value iteration, then Newton) and in a warm sweep (Newton from the previous
  point's gains, :meth:`~synth.problems.coupled_riccati.CoupledRiccatiProblem.sweep`);
* the SDP path of the grid search: the ``N`` compiled problems of
  :mod:`synth.problems.lyapunov_metzler` (one per objective mode, each mode in the
  coordinates of its single-mode Riccati solution, as ``lm_h2`` does), solved and
  certified by :func:`synth.synthesis.grid.solve_point`; as in the grid, the other
  objectives are skipped where the first is infeasible.  Compilation is excluded
  (reported once per case).

Both use the SDP's margin (``MARGIN``, or ``MARGIN * max(1, ||A||)`` in continuous
time).  Cases: IP02 sampled at T = 0.1 s on the 11 x 11 grid of seed 002 (step
0.1); IP02 in continuous time (``plants/ip02-continuous-h2.toml``: max 10, step 1);
two constructed grids with infeasible points; seeded random plants (n = 3, 6, 10;
N = 2, 3; discrete and continuous) at a few random Metzler matrices.  One process
with one BLAS thread (set before numpy is imported, unless the environment says
otherwise); the machine may be shared, so compare rows of one run only.

"agree" is the largest relative difference of the per-mode costs where both
certify the point (relative to at least 1e-3 of the point's largest cost: a mode
that can drive its cost to 0 has an infimum the SDP only approaches); the last
columns count the points certified by only one side.

Run: ``PYTHONPATH=. python benchmarks/bench_coupled_riccati.py [--quick] [--points 4]``.
"""

from __future__ import annotations

import os

# One core: a multithreaded BLAS makes the small dense solves of both methods slower here (the
# Newton systems of n = 10, about 100 unknowns, twenty times slower on a shared two-core machine).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from synth.linear import LinearModel
from synth.problems import coupled_riccati as cr
from synth.problems import lyapunov_metzler as lmp
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.synthesis import grid as gridmod
from synth.synthesis import metzler

A47 = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 1.2139, -5.4713, -0.0015], [0, 25.5963, -12.7038, -0.0311]])
B47 = np.array([[0], [0], [0.9794], [2.2759]])
OUTPUTS_D = [
    (np.array([[10.0, -6, 0, 0], [0, 0, 0, 0]]), np.array([[0.0], [0.1]])),
    (np.array([[10.0, -6, 0, 0], [0, 0, 1, 0]]), np.array([[0.0], [0.0]])),
]
OUTPUTS_C = [
    OUTPUTS_D[0],
    (np.array([[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0]]),
     np.array([[0.0], [0.0], [0.02]])),
]
X0 = np.array([0.0, 4 * math.pi / 180, 0, 0])


@dataclass
class Row:
    case: str
    points: int
    ric_cold_ms: float
    ric_warm_ms: float
    sdp_ms: float
    compile_s: float
    agree: float
    both: int
    only_ric: int
    only_sdp: int
    ric_status: dict


def _single_mode(A, B, E, F, discrete):
    Q, R, S = E.T @ E, F.T @ F, E.T @ F
    try:
        solve = scipy.linalg.solve_discrete_are if discrete else scipy.linalg.solve_continuous_are
        P = solve(A, B, Q, R, s=S)
    except (np.linalg.LinAlgError, ValueError):
        return None
    return P if np.linalg.eigvalsh(P).min() > 1e-9 * np.abs(P).max() else None


def run_case(name: str, A, B, outputs, x0, points, *, discrete: bool) -> Row:
    As = A if isinstance(A, list) else [A] * len(outputs)
    Bs = B if isinstance(B, list) else [B] * len(outputs)
    bal = [_single_mode(a, b, E, F, discrete) for a, b, (E, F) in zip(As, Bs, outputs)]
    bal = bal if any(b is not None for b in bal) else None
    A, B = np.array(As), np.array(Bs)
    data = lmp.lm_data(A, B, outputs, x0, discrete=discrete,
                       balance=bal)
    t0 = time.perf_counter()
    probs, _ = gridmod.compiled_problems(data, "compact")
    compile_s = time.perf_counter() - t0
    N = len(outputs)
    prob = cr.coupled_riccati_problem(list(A), list(B), [o[0] for o in outputs], [o[1] for o in outputs],
                                      modes=N, discrete=discrete, margin=data.margin)
    prob.solve(points[0], x0=x0)  # first-call overheads (imports, LAPACK setup) out of the timings

    cold, t_cold = [], []
    for Pi in points:
        t = time.perf_counter()
        cold.append(prob.solve(Pi, x0=x0))
        t_cold.append(time.perf_counter() - t)
    t = time.perf_counter()
    warm = prob.sweep(points, x0=x0)
    t_warm = time.perf_counter() - t

    sdp = np.full((len(points), N), np.nan)
    t_sdp = []
    for a, Pi in enumerate(points):
        t = time.perf_counter()
        for k, pr in enumerate(probs):
            out = gridmod.solve_point(data, "compact", pr, Pi)
            if out.accepted:
                sdp[a, k] = out.solution.cost
            elif k == 0 and not out.solution.feasible and out.solution.detail == "infeasible":
                break
        t_sdp.append(time.perf_counter() - t)

    ric = np.array([r.costs if r.feasible else [np.nan] * N for r in cold])
    ric_ok = np.array([r.feasible for r in cold])
    sdp_ok = np.isfinite(sdp).any(axis=1)
    both = ric_ok & sdp_ok
    agree = 0.0
    for a in np.flatnonzero(both):
        ok = np.isfinite(sdp[a])
        # A mode that can drive its cost to 0 has an infimum the SDP only approaches (P_i -> 0):
        # relative to 1e-3 of the point's largest cost there.
        denom = np.maximum(sdp[a, ok], 1e-3 * sdp[a, ok].max())
        agree = max(agree, float(np.max(np.abs(ric[a, ok] - sdp[a, ok]) / denom)))
    warm_costs = np.array([r.costs if r.feasible else [np.nan] * N for r in warm])
    both_sweeps = np.isfinite(ric) & np.isfinite(warm_costs)
    if both_sweeps.any():
        diff = 0.0
        for a in np.flatnonzero(both_sweeps.any(axis=1)):
            ok = both_sweeps[a]
            denom = np.maximum(ric[a, ok], 1e-3 * ric[a, ok].max())
            diff = max(diff, float(np.max(np.abs(warm_costs[a, ok] - ric[a, ok]) / denom)))
        if diff > 1e-8:
            print(f"  note: {name}: warm and cold sweeps differ by {diff:.2e}")
    if (np.isfinite(ric) != np.isfinite(warm_costs)).any():
        print(f"  note: {name}: warm and cold sweeps certify different points")
    status = {s: sum(r.status == s for r in cold) for s in ("feasible", "infeasible", "unresolved")}
    return Row(name, len(points), 1e3 * float(np.mean(t_cold)), 1e3 * t_warm / len(points),
               1e3 * float(np.mean(t_sdp)), compile_s, agree, int(both.sum()), int((ric_ok & ~sdp_ok).sum()),
               int((~ric_ok & sdp_ok).sum()), status)


def random_case(seed: int, n: int, N: int, *, discrete: bool):
    rng = np.random.default_rng(seed)
    m = 1 + seed % 2
    A = rng.standard_normal((n, n))
    if discrete:
        A *= 1.1 / max(abs(np.linalg.eigvals(A)))
    B = rng.standard_normal((n, m))
    outs = []
    for _ in range(N):
        p = int(rng.integers(1, n + 1))
        E = rng.standard_normal((p, n))
        F = np.vstack([rng.standard_normal((p, m)) * 0.1, np.eye(m) * rng.uniform(0.2, 1.0)])
        outs.append((np.vstack([E, np.zeros((m, n))]), F))
    return A, B, outs, rng.standard_normal(n), rng


def random_points(rng, N: int, count: int, *, discrete: bool) -> list[np.ndarray]:
    out = []
    for _ in range(count):
        if discrete:
            out.append(rng.dirichlet(np.full(N, 0.7), size=N).T)
        else:
            P = rng.uniform(0.0, 3.0, (N, N)) * (rng.uniform(size=(N, N)) < 0.7)
            np.fill_diagonal(P, 0.0)
            np.fill_diagonal(P, -P.sum(axis=0))
            out.append(P)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="skip n = 10 and use 2 random points per plant")
    ap.add_argument("--points", type=int, default=4, help="random Metzler matrices per random plant")
    args = ap.parse_args()
    rows = []

    model = LinearModel(A47, B47)
    dm = discretize(model, 0.1)
    factors = [discretize_cost(model, QuadraticCost.from_output(E, F), 0.1).factor() for E, F in OUTPUTS_D]
    grid = metzler.metzler_grid(2, discrete=True, step=0.1)
    rows.append(run_case("IP02 discrete 11x11 (T = 0.1 s)", dm.A, dm.B, factors, X0, list(grid.points),
                         discrete=True))
    grid = metzler.metzler_grid(2, discrete=False, step=1.0, max=10.0)
    rows.append(run_case("IP02 continuous 11x11 (max 10)", A47, B47, OUTPUTS_C, X0, list(grid.points),
                         discrete=False))
    # Constructed grids with infeasible points: mode 1 cannot reach the unstable eigenvalue 1.5
    # (infeasible where pi_11 |1.5|^2 >= 1); two stable modes without input (B = 0) whose fast
    # switching is unstable.
    A = np.diag([1.5, 0.5])
    Bs = [np.array([[0.0], [1.0]]), np.array([[1.0], [0.0]])]
    outs = [(np.eye(2), np.zeros((2, 1))), (np.array([[1.0, 1.0]]), np.array([[1.0]]))]
    grid = metzler.metzler_grid(2, discrete=True, step=0.1)
    rows.append(run_case("uncontrollable mode 1, discrete 11x11", [A, A], Bs, outs, np.ones(2),
                         list(grid.points), discrete=True))
    As = [np.array([[-1.0, 4.0], [0.0, -1.0]]), np.array([[-1.0, 0.0], [4.0, -1.0]])]
    outs = [(np.vstack([np.eye(2), np.zeros((1, 2))]), np.array([[0.0], [0.0], [1.0]]))] * 2
    grid = metzler.metzler_grid(2, discrete=False, step=0.5, max=4.0)
    rows.append(run_case("switching only (B = 0), continuous 9x9", As, [np.zeros((2, 1))] * 2, outs,
                         np.ones(2), list(grid.points), discrete=False))
    count = 2 if args.quick else args.points
    sizes = [3, 6] if args.quick else [3, 6, 10]
    seed = 100
    for discrete in (True, False):
        for n in sizes:
            for N in (2, 3):
                seed += 1
                A, B, outs, x0, rng = random_case(seed, n, N, discrete=discrete)
                pts = random_points(rng, N, count, discrete=discrete)
                rows.append(run_case(f"random n={n} N={N} {'discrete' if discrete else 'continuous'} "
                                     f"(seed {seed})", A, B, outs, x0, pts, discrete=discrete))

    head = ("| case | points | Riccati cold ms/pt | Riccati warm ms/pt | SDP ms/pt (N solves) | "
            "speed-up cold | agree (max rel) | both | only Riccati | only SDP | Riccati status |")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for r in rows:
        st = ", ".join(f"{k} {v}" for k, v in r.ric_status.items() if v)
        print(f"| {r.case} | {r.points} | {r.ric_cold_ms:.2f} | {r.ric_warm_ms:.2f} | {r.sdp_ms:.1f} | "
              f"{r.sdp_ms / r.ric_cold_ms:.0f}x | {r.agree:.1e} | {r.both} | {r.only_ric} | {r.only_sdp} | {st} |")
    print("\nSDP compile times (excluded above): "
          + ", ".join(f"{r.case.split(' (')[0]}: {r.compile_s:.2f} s" for r in rows))


if __name__ == "__main__":
    main()
