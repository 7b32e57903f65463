"""``python -m benchmarks``: regenerate the reproduction report, the performance tables and the figures.

Run from the repository root (a clean checkout is enough: everything is computed
from ``plants/*.toml`` and ``plants/data``)::

    python -m benchmarks                     # everything, into docs/
    python -m benchmarks --only reproduction # one part (repeatable)
    python -m benchmarks --quick --out /tmp/report   # fewer repetitions and smaller sweeps

Writes ``reproduction.md``, ``reproduction.csv``, ``reproduction.json``,
``performance.md``, ``performance.json``, ``figures/*.png`` (with
``figures.md``) and ``networks.md``, ``networks.json`` under ``--out``.  Progress goes to stderr, the list of written
files to stdout.  Exit 0 when every part ran, 1 when a part failed (its error
is printed and the other parts still run), 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time
import traceback
from pathlib import Path

from benchmarks.common import DOCS, progress

PARTS = ("reproduction", "performance", "figures", "networks")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m benchmarks",
        description=(
            "Regenerate docs/reproduction.md (every quantitative claim of the three seeds next to "
            "what synth computes, with CSV and JSON beside it), docs/performance.md (timings as "
            "ratios against baselines run in the same command) and the seeds' figures "
            "(docs/figures/*.png) and docs/networks.md (the coordinators of the shipped networks "
            "compared), from the shipped specs only."
        ),
        epilog="Timings are medians of --repeat runs on this machine; the tables name the machine.",
    )
    ap.add_argument("--out", type=Path, default=DOCS, help="directory to write into (default: docs/)")
    ap.add_argument("--only", action="append", choices=PARTS, metavar="PART",
                    help=f"run only this part ({', '.join(PARTS)}); repeatable")
    ap.add_argument("--jobs", type=int, default=None,
                    help="workers of grids and sweeps (default: all cores, at most 2 for the tables)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per timed case; the median is shown (default 3)")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: one repetition, smaller sweeps and grids (the tables say so)")
    return ap


def main(argv: list[str] | None = None) -> int:
    # one BLAS thread, as `synth` runs (synth.cli._one_blas_thread), unless the environment says otherwise
    if "numpy" not in sys.modules:
        from synth.cli import BLAS_THREAD_VARIABLES

        for var in BLAS_THREAD_VARIABLES:
            os.environ.setdefault(var, "1")
    args = _parser().parse_args(argv)
    if args.repeat < 1:
        print("python -m benchmarks: --repeat must be at least 1", file=sys.stderr)
        return 2
    jobs = args.jobs if args.jobs is not None else min(2, os.cpu_count() or 1)
    if jobs < 1:
        print("python -m benchmarks: --jobs must be at least 1", file=sys.stderr)
        return 2
    repeat = 1 if args.quick else args.repeat
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    failed = []
    for part in args.only or PARTS:
        t0 = time.perf_counter()
        progress(f"[benchmarks] {part} ...")
        try:
            module = importlib.import_module(f"benchmarks.{part}")
            written = module.run(out, jobs=jobs, repeat=repeat, quick=args.quick)
        except Exception:  # one part failing must not hide the others' results
            failed.append(part)
            print(f"python -m benchmarks: the {part} part failed:", file=sys.stderr)
            traceback.print_exc()
            continue
        progress(f"[benchmarks] {part} done in {time.perf_counter() - t0:.1f} s")
        for path in written:
            print(path)
    if failed:
        print(f"python -m benchmarks: failed parts: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
