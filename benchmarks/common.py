"""The shipped specs, solved once per ``python -m benchmarks`` run and shared by its parts.

Everything the report states is computed here from ``plants/*.toml`` through the
public pipeline (``load_spec`` -> ``solve_spec`` -> ``build_artifact``), the same
path as ``synth solve``; nothing is read back from files a previous run wrote.
"""

from __future__ import annotations

import functools
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from synth.parallel import Execution

ROOT = Path(__file__).resolve().parent.parent
PLANTS = ROOT / "plants"
DOCS = ROOT / "docs"


@dataclass(frozen=True)
class Solved:
    """One shipped spec through the pipeline."""

    name: str
    spec: Any
    plant_model: Any
    design: Any
    artifact: dict[str, Any]
    seconds: float
    analysis: dict[str, Any] | None = None


def spec_path(name: str) -> Path:
    """``plants/NAME.toml``; ``FileNotFoundError`` naming it if it is not shipped."""
    path = PLANTS / f"{name}.toml"
    if not path.is_file():
        raise FileNotFoundError(f"no shipped spec {path}")
    return path


@functools.cache
def solved(name: str, jobs: int | None = None) -> Solved:
    """Solve ``plants/NAME.toml`` (once per process and ``jobs``) and build its artifact."""
    from synth.artifact import build_artifact
    from synth.pipeline import solve_spec
    from synth.spec import load_spec

    spec = load_spec(spec_path(name))
    t0 = time.perf_counter()
    result = solve_spec(spec, execution=Execution(jobs=jobs, progress=False))
    seconds = time.perf_counter() - t0
    return Solved(name, spec, result.plant, result.design, build_artifact(result), seconds, result.analysis)


@functools.cache
def identified(name: str = "ip02-identification") -> dict[str, Any]:
    """The result of ``synth identify plants/NAME.toml`` (as a dict)."""
    from synth.identification.run import run_identification

    return run_identification(spec_path(name))


def machine() -> str:
    """One line naming the machine the figures were measured on."""
    import os

    cores = os.cpu_count() or 0
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {cores} cores, {platform.system()} {platform.release()}, Python {sys.version.split()[0]}"


def progress(message: str) -> None:
    """A line on stderr (stdout carries the summary)."""
    print(message, file=sys.stderr, flush=True)
