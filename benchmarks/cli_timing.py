"""Whole-process time of the command line against the solve it runs (issue 11, item 4).

Everything runs as separate processes in one command, interleaved repetition by repetition
(the machine may be shared), for the shipped IP02 spec of seed 002 section 3.3
(``plants/ip02-networked-h2.toml``, 121 Metzler points):

* ``synth --help`` (what a new user runs first);
* ``synth solve SPEC --out ... -q``: the whole process, interpreter start to artifact written;
* the same solve **in process**: a process that imports synth, loads the spec, then times
  ``solve_spec`` twice: the first call (the lazy imports of the solver stack included) and the
  second (warm: everything imported and compiled);
* the naive baseline **as its own process**: a fresh cvxpy problem built and solved at every
  point and objective mode (:func:`benchmarks.bench_lm_h2.naive`), interpreter start included;
* with ``--before DIR`` (a checkout of an earlier synth; ``benchmarks/performance.py`` reads it
  from the environment variable ``SYNTH_CLI_BEFORE``), ``synth --help`` and ``synth solve`` of
  that checkout, for the before/after comparison.

Run: ``PYTHONPATH=. python benchmarks/cli_timing.py [--repeat 3] [--before /path/to/old] [--json out.json]``;
``benchmarks/performance.py`` includes the table in ``docs/performance.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "plants" / "ip02-networked-h2.toml"

IN_PROCESS = """
import json, sys, time
t0 = time.perf_counter()
from synth.pipeline import solve_spec
from synth.spec import load_spec
t1 = time.perf_counter()
from synth.parallel import Execution
spec = load_spec(sys.argv[1])
t2 = time.perf_counter(); solve_spec(spec, execution=Execution(progress=False)); t3 = time.perf_counter()
solve_spec(spec, execution=Execution(progress=False)); t4 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "first_s": t3 - t2, "warm_s": t4 - t3}))
"""

NAIVE = """
import time
t0 = time.perf_counter()
from benchmarks.bench_lm_h2 import OUTPUTS, ip02_data, naive
from synth.synthesis.metzler import metzler_grid
row = naive(ip02_data(OUTPUTS), metzler_grid(2, discrete=True, step=0.1))
print(row.guaranteed)
"""


def _env(path: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(path) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _wall(cmd: list[str], env: dict[str, str], cwd: Path) -> tuple[float, str]:
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()[-400:]}")
    return wall, p.stdout


def measure(repeat: int = 3, before: Path | None = None, naive: bool = True) -> dict:
    """The timings (seconds, medians over ``repeat`` interleaved rounds) and their ratios."""
    py = sys.executable
    runs: dict[str, list[float]] = {}
    inproc: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "a.json"
        for _ in range(repeat):
            cases = {
                "help": ([py, "-m", "synth", "--help"], ROOT),
                "solve": ([py, "-m", "synth", "solve", str(SPEC), "--out", str(out), "-q"], ROOT),
            }
            if before is not None:
                old_spec = before / "plants" / SPEC.name
                cases["help_before"] = ([py, "-m", "synth", "--help"], before)
                cases["solve_before"] = ([py, "-m", "synth", "solve", str(old_spec), "--out", str(out), "-q"],
                                         before)
            for name, (cmd, path) in cases.items():
                runs.setdefault(name, []).append(_wall(cmd, _env(path), Path(tmp))[0])
            wall, text = _wall([py, "-c", IN_PROCESS, str(SPEC)], _env(ROOT), Path(tmp))
            inproc.append({**json.loads(text), "process_s": wall})
            if naive:
                runs.setdefault("naive_process", []).append(_wall([py, "-c", NAIVE], _env(ROOT), ROOT)[0])
    med = {k: statistics.median(v) for k, v in runs.items()}
    for k in ("import_s", "first_s", "warm_s"):
        med[f"in_process_{k}"] = statistics.median(r[k] for r in inproc)
    out = {"spec": f"plants/{SPEC.name}", "repeat": repeat, "median_s": med, "runs_s": runs,
           "in_process_runs": inproc}
    ratios = {"solve_over_in_process_first": med["solve"] / med["in_process_first_s"],
              "solve_over_import_and_first": med["solve"] / (med["in_process_import_s"] + med["in_process_first_s"]),
              "solve_over_in_process_warm": med["solve"] / med["in_process_warm_s"]}
    if naive:
        ratios["naive_process_over_solve"] = med["naive_process"] / med["solve"]
    if before is not None:
        ratios["solve_before_over_after"] = med["solve_before"] / med["solve"]
        ratios["help_before_over_after"] = med["help_before"] / med["help"]
    out["ratios"] = ratios
    return out


def table(r: dict) -> str:
    """The Markdown table of :func:`measure`."""
    m, q = r["median_s"], r["ratios"]
    lines = ["| what | wall [s] | ratio |", "| --- | ---: | --- |"]
    if "help_before" in m:
        lines.append(f"| `synth --help`, before | {m['help_before']:.2f} | {q['help_before_over_after']:.1f}x "
                     "the time after |")
    lines.append(f"| `synth --help` | {m['help']:.2f} | |")
    if "solve_before" in m:
        lines.append(f"| `synth solve {r['spec']}`, whole process, before | {m['solve_before']:.2f} | "
                     f"{q['solve_before_over_after']:.1f}x the time after |")
    lines.append(f"| `synth solve {r['spec']}`, whole process | {m['solve']:.2f} | |")
    lines.append(f"| in process: first `solve_spec` (lazy imports of the solver stack included) | "
                 f"{m['in_process_first_s']:.2f} | whole process / this = {q['solve_over_in_process_first']:.2f} |")
    lines.append(f"| in process: second `solve_spec` (warm) | {m['in_process_warm_s']:.2f} | whole process / this = "
                 f"{q['solve_over_in_process_warm']:.1f} |")
    lines.append(f"| in process: `import synth.pipeline, synth.spec` | {m['in_process_import_s']:.2f} | whole process "
                 f"/ (this + first `solve_spec`) = {q['solve_over_import_and_first']:.2f} |")
    if "naive_process" in m:
        lines.append(f"| naive per-point cvxpy loop of the same grid, as its own process | {m['naive_process']:.2f} | "
                     f"{q['naive_process_over_solve']:.1f}x the whole-process `synth solve` |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--before", type=Path, default=None, help="a checkout of an earlier synth to time too")
    ap.add_argument("--no-naive", action="store_true", help="skip the naive baseline process")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    r = measure(args.repeat, args.before, naive=not args.no_naive)
    print(table(r))
    if args.json:
        args.json.write_text(json.dumps(r, indent=1))


if __name__ == "__main__":
    main()
