"""How a network design grows with its members: the scaling table of docs/network-scaling.md.

Families (seed 002 section 4 made larger):

* **IP02 carts** on one channel, the linearized cart-pole of the shipped specs (seed 002 eq. (47)),
  starts at angles 4, -2, 3, -3, 1, 2, -1, 5 degrees and positions 0.01 (k - 1) m, at T = 0.02 s
  and T = 0.1 s, M = 2, 3, 4, 6, 8;
* **random linear members** (seeded): two states, one input, one unstable pole each, T = 0.1 s.

For each network the spec is written to a temporary folder and run as a user runs it: the
whole-process ``synth solve`` and ``synth verify`` (subprocesses; wall time and the peak resident
memory of the process), then the artifact is read for the costs (dedicated channels, round robin,
best periodic schedule with the periods it searched, the Lyapunov-Metzler guarantee, each
coordinator's certified bound) and the time per Metzler point (the search's time over its
evaluations).  The growth of the solve time with M is fitted as ``t ~ M^k`` per family.

Run from the repository root::

    python benchmarks/network_scaling.py                 # every family, writes docs/network-scaling.md
    python benchmarks/network_scaling.py --quick --out /tmp/scaling.md   # M = 2, 3, 4 only

Timings are of this machine (printed in the header), never asserted by tests.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
#: Start angles [deg] of the carts, in order (the issue's eight-cart case).
ANGLES = (4.0, -2.0, 3.0, -3.0, 1.0, 2.0, -1.0, 5.0)
#: Members per network.
SIZES = (2, 3, 4, 6, 8)
QUICK_SIZES = (2, 3, 4)
#: Seconds a solve or verify may take before the row says "timed out".
TIMEOUT = 900.0
SEED = 20261221

# Runs the command given in argv and reports its peak resident memory (kB, Linux) on stderr's last line.
_LAUNCH = ("import resource, subprocess, sys\n"
           "r = subprocess.run(sys.argv[1:])\n"
           "print('peak_kb', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr)\n"
           "sys.exit(r.returncode)\n")


def cart_spec(M: int, period: float) -> str:
    """M IP02 carts on one channel (the members of plants/ip02-trio-network.toml, more of them)."""
    parts = [f'name = "ip02-{M}-carts-T{period:g}"\n'
             f'description = "{M} IP02 cart-poles on one channel at T = {period:g} s"\n\n[plant]\nmodel = "network"\n']
    for k in range(M):
        x0 = [0.01 * k, math.radians(ANGLES[k % len(ANGLES)]), 0.0, 0.0]
        parts.append(f'\n[[plant.members]]\nname = "cart {k + 1}"\nmodel = "cartpole"\nparam_set = "identified"\n'
                     'linearization = "printed"\nE = [[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]\n'
                     f'F = [[0.0], [0.1]]\nx0 = {x0!r}\n')
    parts.append(_design(M, period))
    return "".join(parts)


def _design(M: int, period: float) -> str:
    """``[sampling]`` and ``[design]``: the shipped pair's grid for two members, the search above."""
    grid = "\n[design.grid]\nstep = 0.1\n" if M == 2 else ""
    return f'\n[sampling]\nperiod = {period!r}\n\n[design]\nmethod = "lm-h2"\n{grid}'


def random_spec(M: int, period: float, seed: int = SEED) -> str:
    """M random two-state members (one unstable pole each, one input) on one channel."""
    rng = np.random.default_rng([seed, M])
    parts = [f'name = "random-{M}-members"\ndescription = "{M} random linear members"\n\n[plant]\nmodel = "network"\n']
    for k in range(M):
        while True:
            A = rng.standard_normal((2, 2))
            ev = np.linalg.eigvals(A).real
            if ev.max() > 0.1 and ev.min() < 0 and ev.max() < 1.5:
                break
        B = rng.standard_normal((2, 1))
        x0 = rng.standard_normal(2)
        x0 = x0 / np.linalg.norm(x0)
        parts.append(f'\n[[plant.members]]\nname = "m{k + 1}"\nmodel = "linear"\nA = {A.tolist()!r}\n'
                     f'B = {B.tolist()!r}\nE = [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]\nF = [[0.0], [0.0], [0.3]]\n'
                     f'x0 = {x0.tolist()!r}\n')
    parts.append(_design(M, period))
    return "".join(parts)


def _run(args: list[str], cwd: Path) -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-c", _LAUNCH, sys.executable, "-m", "synth", *args], cwd=cwd,
                           env=env, capture_output=True, text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        return {"code": None, "seconds": TIMEOUT, "peak_mb": None, "stderr": "timed out"}
    seconds = time.perf_counter() - t0
    peak = None
    lines = p.stderr.strip().splitlines()
    if lines and lines[-1].startswith("peak_kb"):
        peak = int(lines[-1].split()[1]) / 1024.0
        lines = lines[:-1]
    return {"code": p.returncode, "seconds": seconds, "peak_mb": peak, "stderr": "\n".join(lines[-3:]),
            "stdout": p.stdout}


def measure(name: str, text: str, folder: Path) -> dict[str, Any]:
    """Solve and verify one network spec; the row of the table."""
    spec, out = folder / f"{name}.toml", folder / f"{name}.json"
    spec.write_text(text)
    solve = _run(["solve", str(spec), "--out", str(out), "--quiet"], folder)
    row: dict[str, Any] = {"name": name, "solve": solve}
    if solve["code"] not in (0, 1) or not out.exists():
        return row
    row["verify"] = _run(["verify", str(out)], folder)
    tail = (row["verify"].get("stdout") or "").strip().splitlines()
    row["verify_summary"] = tail[-1] if tail else ""
    row["verify_failed"] = [line.split("  ")[0].strip() for line in tail if " FAIL " in line]
    art = json.loads(out.read_text())
    c, extra = art.get("costs") or {}, art.get("extra") or {}
    bp = c.get("best_periodic") or {}
    evals = extra.get("evaluations") or extra.get("grid_points")
    search_s = extra.get("search_time_s") or extra.get("grid_time_s")
    row.update({
        "M": len(art["network"]["members"]), "n": len(art["x0"]),
        "dedicated": c.get("dedicated"), "round_robin": c.get("round_robin"), "guaranteed": c.get("guaranteed"),
        "best_periodic": bp.get("cost"), "periods": _periods(bp),
        "relaxed_dp": (c.get("relaxed_dp") or {}).get("bound"),
        "rollout": (c.get("rollout") or {}).get("bound"),
        "evaluations": evals, "per_point_s": (search_s / evals) if evals and search_s is not None else None,
        "references_s": extra.get("references_time_s"),
    })
    return row


def _periods(bp: dict[str, Any]) -> str:
    lo, hi = bp.get("min_length", 1), bp.get("max_length")
    searched = bp.get("searched")
    text = "?" if hi is None else f"{lo}-{hi}"
    return text + (f" ({searched} schedules)" if searched else "")


def fitted_exponent(Ms: list[int], seconds: list[float]) -> float | None:
    """The least-squares ``k`` of ``t ~ M^k`` (log-log), over at least three sizes."""
    pts = [(m, s) for m, s in zip(Ms, seconds) if s and s > 0]
    if len(pts) < 3:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def _fmt(v: Any, digits: int = 7) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def _ratio(a: Any, b: Any) -> str:
    return "-" if a is None or b is None else f"{a / b - 1.0:+.2e}"


def _least(*vals: Any) -> float | None:
    got = [v for v in vals if v is not None]
    return min(got) if got else None


def scale_out(folder: Path, M: int = 8, period: float = 0.02, workers: int = 2) -> dict[str, Any]:
    """``synth solve`` of M carts in-process and on a local dask cluster of ``workers`` workers
    (``--scheduler ADDRESS``): times and the largest difference of the artifacts' numbers."""
    from distributed import LocalCluster

    spec = folder / f"scale-out-{M}.toml"
    spec.write_text(cart_spec(M, period))
    local, remote = folder / "in-process.json", folder / "cluster.json"
    row: dict[str, Any] = {"M": M, "period": period, "workers": workers}
    row["in_process"] = _run(["solve", str(spec), "--out", str(local), "--quiet"], folder)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        row["cluster"] = _run(["solve", str(spec), "--out", str(remote), "--quiet", "--scheduler",
                               cluster.scheduler_address], folder)
    if local.exists() and remote.exists():
        a, b = json.loads(local.read_text()), json.loads(remote.read_text())
        row["guaranteed"] = (a["costs"]["guaranteed"], b["costs"]["guaranteed"])
        diffs = [abs(x - y) / max(abs(y), 1e-300) for x, y in zip(_numbers(a["controller"]), _numbers(b["controller"]))]
        row["controller_rel_diff"] = max(diffs) if diffs else 0.0
        row["same_metzler"] = a["controller"]["metzler"] == b["controller"]["metzler"]
        row["backend"] = (a["extra"].get("backend"), b["extra"].get("backend"))
    return row


def _numbers(v: Any):
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        yield float(v)
    elif isinstance(v, list):
        for x in v:
            yield from _numbers(x)
    elif isinstance(v, dict):
        for k in sorted(v):
            yield from _numbers(v[k])


def scale_out_lines(r: dict[str, Any]) -> list[str]:
    a, b = r["in_process"], r["cluster"]
    lines = [f"## Scale-out: {r['M']} carts at T = {r['period']:g} s on a local dask cluster", "",
             f"`synth solve` in one process against `synth solve --scheduler ADDRESS` on a "
             f"`distributed.LocalCluster` of {r['workers']} worker processes (one thread each) on this machine "
             "(the search's evaluations go to the workers; the references stay in the solving process).", "",
             "| run | solve [s] | exit |", "| --- | ---: | ---: |",
             f"| in-process | {a['seconds']:.1f} | {a['code']} |",
             f"| cluster ({r['workers']} workers) | {b['seconds']:.1f} | {b['code']} |", ""]
    if "guaranteed" in r:
        g1, g2 = r["guaranteed"]
        lines.append(f"Same result: guaranteed {g1:.10g} in-process and {g2:.10g} on the cluster; the same Metzler "
                     f"matrix: {'yes' if r['same_metzler'] else 'no'}; the largest relative difference of the "
                     f"controller's numbers (gains, Lyapunov matrices): {r['controller_rel_diff']:.1e}; "
                     f"cluster / in-process time {b['seconds'] / a['seconds']:.2f} (backends "
                     f"{r['backend'][0]}, {r['backend'][1]}).")
        if b["seconds"] > a["seconds"]:
            lines += ["", f"Slower on the cluster here: its {r['workers']} workers share this machine's "
                      f"{os.cpu_count()} cores with the solving process, and one search evaluation takes tens of "
                      "milliseconds since the members are solved one by one, so the round trips to the scheduler "
                      "cost more than they save. The route pays where workers have cores of their own and the "
                      "points cost more (the SDP evaluator, larger members)."]
    else:
        lines.append("One of the runs wrote no artifact: " + (a.get("stderr") or b.get("stderr") or ""))
    return lines + [""]


def point_table() -> str:
    """The per-point benchmark (benchmarks/bench_network_point.py: 2, 4 and 8 carts, best of 3)."""
    import contextlib
    import io

    sys.path.insert(0, str(ROOT))
    from benchmarks import bench_network_point as bench

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        bench.main(["--carts", "2", "4", "8", "--repeat", "3"])
    return buf.getvalue().strip()


def markdown(families: dict[str, list[dict[str, Any]]], header: str, scaled: dict[str, Any] | None = None,
             points: str | None = None) -> str:
    lines = ["# Networks at scale: time, memory and costs against the number of members", "",
             "Generated by `python benchmarks/network_scaling.py` (the module docstring says what each family is).",
             header, "",
             "Times are whole processes (`synth solve`, then `synth verify` of its artifact), as a user runs them; "
             "peak memory is the process's resident maximum. Costs are from x0; 'periods' is the range of schedule "
             "periods the best-periodic search covered. The coordinators' bounds are certified upper bounds of "
             "their own costs from x0.", ""]
    for fam, rows in families.items():
        lines += [f"## {fam}", "",
                  "| M | n | solve [s] | verify [s] | peak MB (solve) | per point [ms] | dedicated | round robin | "
                  "best periodic (periods) | Lyapunov-Metzler | relaxed DP | rollout | LM / round robin - 1 | "
                  "best coordinator / best periodic - 1 | verify |",
                  "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- "
                  "| ---: | ---: | ---: | ---: | ---: | --- |"]
        for r in rows:
            s, v = r["solve"], r.get("verify") or {}
            st = ("timed out" if s["code"] is None else f"{s['seconds']:.1f}") if s["code"] in (0, 1, None) else \
                f"exit {s['code']}"
            per = None if r.get("per_point_s") is None else 1e3 * r["per_point_s"]
            lines.append(
                f"| {r.get('M', '-')} | {r.get('n', '-')} | {st} | {_fmt(v.get('seconds'), 3)} | "
                f"{_fmt(s.get('peak_mb'), 4)} | {_fmt(per, 3)} | {_fmt(r.get('dedicated'))} | "
                f"{_fmt(r.get('round_robin'))} | {_fmt(r.get('best_periodic'))} ({r.get('periods', '-')}) | "
                f"{_fmt(r.get('guaranteed'))} | {_fmt(r.get('relaxed_dp'))} | {_fmt(r.get('rollout'))} | "
                f"{_ratio(r.get('guaranteed'), r.get('round_robin'))} | "
                f"{_ratio(_least(r.get('relaxed_dp'), r.get('rollout')), r.get('best_periodic'))} | "
                f"{r.get('verify_summary', '-')} |")
        ok = [r for r in rows if r["solve"]["code"] in (0, 1) and "M" in r]
        k = fitted_exponent([r["M"] for r in ok], [r["solve"]["seconds"] for r in ok])
        kv = fitted_exponent([r["M"] for r in ok], [(r.get("verify") or {}).get("seconds") for r in ok])
        lines += ["", f"Fitted growth of the whole-process time with the number of members: solve ~ M^{_fmt(k, 3)}, "
                  f"verify ~ M^{_fmt(kv, 3)} (least squares on log-log, {len(ok)} sizes).", ""]
        for r in rows:
            if r.get("verify_failed"):
                why = ""
                if all("nonlinear" in f for f in r["verify_failed"]):
                    why = (f" (every linear-model row passes: the guarantee holds for the members' linear models; "
                           f"their own nonlinear plants, each served once in {r['M']} samples, fall from their "
                           "starting angles)")
                lines.append(f"- M = {r.get('M')}: verify failed on: " + "; ".join(r["verify_failed"]) + why)
        over = [r for r in rows if r.get("guaranteed") and r.get("round_robin")
                and r["guaranteed"] > r["round_robin"] * (1 + 1e-6)]
        for r in over:
            lines.append(f"- M = {r['M']}: the guarantee is {r['guaranteed'] / r['round_robin'] - 1:.2e} above the "
                         "round robin (more than 1e-6)")
        if any(r.get("verify_failed") for r in rows) or over:
            lines.append("")
    if points is not None:
        lines += ["## One Metzler point", "",
                  "`benchmarks/bench_network_point.py`, in this process: IP02 carts at T = 0.02 s, the coupled "
                  "Riccati solve of one point cold (no start) and warm (from a neighbour's gains, with every "
                  "mode's gradient, as the search evaluates a point), split member by member (the design's route) "
                  "against one unsplit problem. Targets of the network issue: 4 carts under 30 ms, 8 carts under "
                  "0.5 s.", "", points, ""]
    if scaled is not None:
        lines += scale_out_lines(scaled)
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="M = 2, 3, 4 and the T = 0.1 s carts only")
    ap.add_argument("--out", default=str(ROOT / "docs" / "network-scaling.md"), help="markdown file to write")
    ap.add_argument("--carts-only", action="store_true", help="leave out the random-member family")
    ap.add_argument("--no-scale-out", action="store_true",
                    help="leave out the eight carts on a local dask cluster (needs the 'distributed' extra)")
    args = ap.parse_args(argv)
    sizes = QUICK_SIZES if args.quick else SIZES
    families: dict[str, list[dict[str, Any]]] = {}
    plan = [(f"IP02 carts, T = {T:g} s", (lambda M, T=T: cart_spec(M, T)), f"carts-T{T:g}")
            for T in ((0.1,) if args.quick else (0.02, 0.1))]
    if not args.carts_only:
        plan.append(("random linear members (2 states, 1 input), T = 0.1 s", lambda M: random_spec(M, 0.1), "random"))
    with tempfile.TemporaryDirectory(prefix="synth-scaling-") as tmp:
        for title, make, tag in plan:
            rows = []
            for M in sizes:
                print(f"[scaling] {title}: M = {M}", file=sys.stderr, flush=True)
                rows.append(measure(f"{tag}-{M}", make(M), Path(tmp)))
            families[title] = rows
        scaled = None
        print("[scaling] one Metzler point (bench_network_point.py)", file=sys.stderr, flush=True)
        points = point_table()
        if not (args.quick or args.no_scale_out):
            print("[scaling] scale-out: 8 carts on a local dask cluster", file=sys.stderr, flush=True)
            scaled = scale_out(Path(tmp))
    header = (f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
              f"{platform.python_version()}; {datetime.date.today().isoformat()}.")
    out = Path(args.out)
    out.write_text(markdown(families, header, scaled, points))
    out.with_suffix(".json").write_text(json.dumps({"families": families, "scale_out": scaled, "points": points},
                                                   indent=1, default=str))
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
