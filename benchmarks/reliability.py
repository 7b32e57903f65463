"""Before/after table of issue 10 ("Reliability: every input gets a clean answer").

Runs a fixed list of hostile or unusual inputs through the command line of two checkouts
of synth, a "before" one (from before the reliability work) and an "after" one (default:
the repository this file is in), one case at a time, each in a fresh temporary
directory, and records for every case and version:

* the exit code (``killed after 60 s`` when the 60 s timeout had to kill the process group),
* the number of stderr lines, whether stderr holds a ``Traceback`` and whether Python
  warning text (``Warning:``) leaked onto it,
* the wall time in seconds,
* whether the intended artifact (the ``--out`` file, the ``--json`` file) was written,
* for the process-fault cases, the worker processes (``loky``, ``joblib``,
  ``resource_tracker`` in their arguments) that the case started and that are still
  alive 3 s (5 s after SIGKILL) after the main process ended; they are found by an
  environment tag the case's processes inherit, counted, then killed by pid.

The classes are those of the issue: overflow and extreme periods, output targets,
verify re-checking the claims of an edited artifact, process faults (SIGTERM, SIGINT,
SIGKILL during a parallel grid; progress on a pipe), ``pid`` on the cart-pole, a
continuous-time lm-h2 on the aircraft pitch model, and ``place`` with a repeated pole.
Specs a before version does not know are recorded with the first stderr line, so the
table says why it refused them.

Run from the repository root (it takes a few minutes)::

    PYTHONPATH=. python benchmarks/reliability.py --before /tmp/oldsynth --out docs/

It writes ``reliability.md`` and ``reliability.json`` to ``--out``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarks.common import machine
from benchmarks.network_scaling import cart_spec

ROOT = Path(__file__).resolve().parent.parent
TIMEOUT = 60.0
#: Address space of every case's process (bytes): allocations past it fail, the machine stays up.
MEMORY_LIMIT = 6 * 1024 ** 3
WORKER_WORDS = ("loky", "joblib", "resource_tracker")

LQR = """\
[plant]
model = "linear"
A = {A}
B = [[0.0], [1.0]]
{sampling}
[design]
method = "lqr"
Q = {Q}
R = [[1.0]]
x0 = [1.0, 0.0]
"""
A0 = "[[0.0, 1.0], [2.0, 0.0]]"
I2 = "[[1.0, 0.0], [0.0, 1.0]]"

PID_CARTPOLE = """\
[plant]
model = "cartpole"
param_set = "identified"

[sampling]
period = 0.01

[design]
method = "pid"
filter_time = 0.05
antiwindup = 0.0
saturation = 12.0

[design.pendulum]
Kp = 967.0
Ki = 6861.0
Kd = 33.89

[design.wheel]
Kp = 1.321
Ki = 6.01
Kd = -1.52
"""

PITCH_H2 = """\
[plant]
model = "linear"
A = [[-0.313, 56.7, 0.0], [-0.0139, -0.426, 0.0], [0.0, 56.7, 0.0]]
B = [[0.232], [0.0203], [0.0]]

[design]
method = "lm-h2"
x0 = [0.2, 0.0, 0.0]

[[design.outputs]]
E = [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]
F = [[0.0], [3.0]]

[[design.outputs]]
E = [[0.3, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]
F = [[0.0], [0.0], [1.0]]

[design.grid]
step = 1.0
max = 10.0
"""

PLACE_REPEATED = """\
[plant]
model = "linear"
A = [[0.0, 1.0], [0.0, 0.0]]
B = [[0.0], [1.0]]

[design]
method = "place"
poles = [-1.0, -1.0]
x0 = [1.0, 0.0]
"""


def lqr(A: str = A0, Q: str = I2, period: str | None = None) -> str:
    """An LQR spec on a two-state linear plant."""
    sampling = f"[sampling]\nperiod = {period}\n" if period is not None else ""
    return LQR.format(A=A, Q=Q, sampling=sampling)


def ip02(after: Path, step: str = "0.5", period: str | None = None, e_first: str | None = None) -> str:
    """The shipped ``ip02-networked-h2.toml`` of the after checkout, edited."""
    text = (after / "plants" / "ip02-networked-h2.toml").read_text()
    text = text.replace("step = 0.1 ", f"step = {step} ", 1)
    if period is not None:
        text = text.replace("period = 0.1", f"period = {period}", 1)
    if e_first is not None:
        text = text.replace("E = [[10.0, -6.0", f"E = [[{e_first}, -6.0", 1)
    return text


# --------------------------------------------------------------------------- processes

def _ps() -> dict[int, str]:
    """``pid -> args`` of every process (``ps -e -o pid=,ppid=,args=``)."""
    out = subprocess.run(["ps", "-e", "-o", "pid=,ppid=,args="], capture_output=True, text=True,
                         check=False).stdout
    procs = {}
    for line in out.splitlines():
        parts = line.split(None, 2)
        if len(parts) == 3 and parts[0].isdigit():
            procs[int(parts[0])] = parts[2]
    return procs


def _tagged(pid: int, tag: str) -> bool:
    """Whether process ``pid`` carries the case's environment tag."""
    try:
        return f"RELBENCH_TAG={tag}".encode() in Path(f"/proc/{pid}/environ").read_bytes()
    except OSError:
        return False


def _workers(before: set[int], tag: str) -> list[int]:
    """Worker processes of this case alive now and not alive before it began."""
    return sorted(pid for pid, args in _ps().items()
                  if pid not in before and any(w in args for w in WORKER_WORDS) and _tagged(pid, tag))


def _kill(pids: list[int]) -> None:
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


def run(checkout: Path, args: list[str], cwd: Path, *, send: signal.Signals | None = None,
        after_s: float = 3.0, sigint_handler: bool = False, workers: bool = False) -> dict[str, Any]:
    """Run ``python -m synth ARGS`` of ``checkout`` in ``cwd`` and measure it."""
    tag = uuid.uuid4().hex
    env = dict(os.environ, PYTHONPATH=str(checkout), PYTHONWARNINGS="default", RELBENCH_TAG=tag)
    env.pop("PYTHONSTARTUP", None)
    def pre() -> None:
        # every case is bounded in memory (a case that used to grow to 23 GB in a minute must not take the
        # machine with it): past MEMORY_LIMIT its allocations fail
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
        if sigint_handler:
            signal.signal(signal.SIGINT, signal.default_int_handler)
    alive_before = set(_ps())
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "synth", *args], cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=pre)  # noqa: PLW1509 (readers start after)
    # the pipes are drained by threads and the main process is waited for by pid: a worker that
    # outlives it keeps the pipes open, and waiting for their end would time the workers instead
    chunks: dict[str, list[bytes]] = {"out": [], "err": []}
    readers = [threading.Thread(target=_drain, args=(stream, chunks[key]), daemon=True)
               for stream, key in ((proc.stdout, "out"), (proc.stderr, "err"))]
    for t in readers:
        t.start()
    killed = False
    sent = False
    at_signal = None
    deadline = t0 + TIMEOUT
    usage: list[Any] = []
    try:
        if send is not None:
            try:
                _wait(proc, after_s, usage)
            except subprocess.TimeoutExpired:
                at_signal = len(_workers(alive_before, tag))
                os.kill(proc.pid, send)  # the main process only, not its group
                sent = True
        if proc.returncode is None:
            _wait(proc, max(deadline - time.perf_counter(), 0.1), usage)
    except subprocess.TimeoutExpired:
        killed = True
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except OSError:
            pass
        _wait(proc, None, usage)
    seconds = time.perf_counter() - t0
    left: list[int] = []
    if workers:
        wait = 5.0 if send == signal.SIGKILL else 3.0
        time.sleep(wait)
        left = _workers(alive_before, tag)
    # anything of this case still running (the leftover workers, orphans of a killed run) is
    # ended by pid; then the pipes close and the readers finish
    _kill(sorted(set(left) | {pid for pid in set(_ps()) - alive_before if _tagged(pid, tag)}))
    for t in readers:
        t.join(timeout=10)
    out, err = b"".join(chunks["out"]), b"".join(chunks["err"])
    stderr = err.decode(errors="replace")
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    row: dict[str, Any] = {
        "exit": "killed after 60 s" if killed else proc.returncode,
        "stderr_lines": len(lines),
        "traceback": "Traceback" in stderr,
        "warning": "Warning:" in stderr,
        "seconds": round(seconds, 2),
        "first_stderr": lines[0][:120] if lines else "",
        "last_stderr": lines[-1][:120] if lines else "",
        "progress_lines": sum(1 for seg in re.split(r"[\r\n]", stderr) if re.search(r"\d+/\d+ ", seg)),
        "stdout_lines": len(out.decode(errors="replace").splitlines()),
        # the main process's peak resident memory (Linux: ru_maxrss in kB)
        "peak_mb": round(usage[0].ru_maxrss / 1024.0, 1) if usage else None,
    }
    if send is not None:
        row["signal"] = send.name
        row["signal_sent"] = sent
        row["workers_at_signal"] = at_signal
    if workers:
        row["leftover_workers"] = len(left)
        row["leftover_after_s"] = wait
        row["leftover_note"] = "counted after the timeout killed the group" if killed else ""
    return row


def _wait(proc: subprocess.Popen, timeout: float | None, usage: list[Any]) -> None:
    """Wait for ``proc`` (``subprocess.TimeoutExpired`` after ``timeout``), reaping it with ``os.wait4``
    so that its resource usage (peak memory) is kept in ``usage``."""
    end = None if timeout is None else time.monotonic() + timeout
    while True:
        pid, status, ru = os.wait4(proc.pid, 0 if end is None else os.WNOHANG)
        if pid:
            proc.returncode = os.waitstatus_to_exitcode(status)
            usage.append(ru)
            return
        if time.monotonic() > end:
            raise subprocess.TimeoutExpired(proc.args, timeout)
        time.sleep(0.02)


def _drain(stream: Any, into: list[bytes]) -> None:
    """Read ``stream`` to its end into ``into``."""
    into.extend(iter(lambda: stream.read(65536), b""))
    stream.close()


def _is_json_file(path: Path) -> bool:
    try:
        json.loads(path.read_text())
    except (OSError, ValueError, RecursionError):
        return False
    return path.is_file()


def solve_into(checkout: Path, tmp: Path, spec_text: str, name: str = "a.json") -> Path | None:
    """Solve ``spec_text`` with ``checkout`` (untimed preparation); the artifact or ``None``."""
    spec = tmp / "prep.toml"
    spec.write_text(spec_text)
    env = dict(os.environ, PYTHONPATH=str(checkout), PYTHONWARNINGS="default")
    out = tmp / name
    subprocess.run([sys.executable, "-m", "synth", "solve", str(spec), "--out", str(out), "-q"], cwd=tmp, env=env,
                   capture_output=True, timeout=TIMEOUT, check=False)
    return out if _is_json_file(out) else None


# --------------------------------------------------------------------------- cases

Case = Callable[[Path, Path, Path], dict[str, Any]]  # (checkout, tmp, after) -> row


def solve_case(text: Callable[[Path], str], **kw: Any) -> Case:
    """``synth solve spec.toml --out a.json``: artifact written?"""
    def case(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
        (tmp / "spec.toml").write_text(text(after))
        row = run(checkout, ["solve", "spec.toml", "--out", "a.json", *kw.get("extra", ["-q"])], tmp,
                  **kw.get("run", {}))
        row["artifact_written"] = _is_json_file(tmp / "a.json")
        return row
    return case


def out_folder(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
    (tmp / "spec.toml").write_text(lqr())
    (tmp / "dir").mkdir()
    row = run(checkout, ["solve", "spec.toml", "--out", "dir", "-q"], tmp)
    row["artifact_written"] = any((tmp / "dir").iterdir()) or not (tmp / "dir").is_dir()
    return row


def out_empty(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
    (tmp / "spec.toml").write_text(lqr())
    row = run(checkout, ["solve", "spec.toml", "--out", "", "-q"], tmp)
    row["artifact_written"] = sorted(p.name for p in tmp.iterdir()) != ["spec.toml"]
    return row


def out_spec(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
    text = lqr()
    (tmp / "spec.toml").write_text(text)
    row = run(checkout, ["solve", "spec.toml", "--out", "spec.toml", "-q"], tmp)
    row["artifact_written"] = _is_json_file(tmp / "spec.toml")
    row["spec_unchanged"] = (tmp / "spec.toml").read_text() == text
    return row


def verify_json_folder(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
    art = solve_into(checkout, tmp, lqr())
    if art is None:
        return {"exit": "preparation failed", "note": "the LQR artifact could not be solved"}
    (tmp / "dir").mkdir()
    row = run(checkout, ["verify", art.name, "--json", "dir"], tmp)
    row["artifact_written"] = any((tmp / "dir").iterdir())
    return row


SUMMARY = ("exit", "stderr_lines", "traceback", "warning", "seconds", "first_stderr", "last_stderr")


def verify_twice(checkout: Path, tmp: Path, name: str) -> dict[str, Any]:
    """``synth verify NAME`` (the row), then ``synth verify NAME --json checks.json`` (its ``with_json``)."""
    row = run(checkout, ["verify", name], tmp)
    j = run(checkout, ["verify", name, "--json", "checks.json"], tmp)
    row["with_json"] = {k: j[k] for k in SUMMARY}
    row["with_json"]["written"] = _is_json_file(tmp / "checks.json")
    return row


def edited_artifact(spec: Callable[[Path], str], edit: Callable[[dict[str, Any]], None]) -> Case:
    """Solve with the version under test, edit the artifact, ``synth verify`` it."""
    def case(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
        art = solve_into(checkout, tmp, spec(after))
        if art is None:
            return {"exit": "preparation failed", "note": "the artifact could not be solved"}
        data = json.loads(art.read_text())
        edit(data)
        art.write_text(json.dumps(data))
        return verify_twice(checkout, tmp, art.name)
    return case


def set_guaranteed(art: dict[str, Any]) -> None:
    art["costs"]["guaranteed"] = 1.0


def scale_gains(factor: float) -> Callable[[dict[str, Any]], None]:
    def edit(art: dict[str, Any]) -> None:
        art["controller"]["gains"] = [[[v * factor for v in row] for row in K] for K in art["controller"]["gains"]]
    return edit


def nested_brackets(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
    (tmp / "deep.json").write_text("[" * 100_000)
    return verify_twice(checkout, tmp, "deep.json")


def signal_case(sig: signal.Signals) -> Case:
    def case(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
        (tmp / "spec.toml").write_text(ip02(after, step="0.005"))
        row = run(checkout, ["solve", "spec.toml", "--out", "a.json", "--jobs", "2", "-q"], tmp, send=sig,
                  sigint_handler=sig == signal.SIGINT, workers=True)
        row["artifact_written"] = _is_json_file(tmp / "a.json")
        return row
    return case


def progress_pipe(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
    (tmp / "spec.toml").write_text(ip02(after, step="0.005"))
    row = run(checkout, ["solve", "spec.toml", "--out", "a.json", "--jobs", "2"], tmp, workers=True)
    row["artifact_written"] = _is_json_file(tmp / "a.json")
    row["note"] = f"{row['progress_lines']} progress lines on stderr in {row['seconds']:.0f} s"
    return row


def pitch_solve_verify(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
    (tmp / "spec.toml").write_text(PITCH_H2)
    row = run(checkout, ["solve", "spec.toml", "--out", "a.json", "-q"], tmp)
    row["artifact_written"] = _is_json_file(tmp / "a.json")
    if row["artifact_written"]:
        v = run(checkout, ["verify", "a.json"], tmp)
        row["verify"] = {k: v[k] for k in SUMMARY}
    return row


def place_repeated(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
    (tmp / "spec.toml").write_text(PLACE_REPEATED)
    row = run(checkout, ["solve", "spec.toml", "--out", "a.json", "-q"], tmp)
    row["artifact_written"] = _is_json_file(tmp / "a.json")
    if row["artifact_written"]:
        gains = json.loads((tmp / "a.json").read_text())["controller"].get("gains")
        row["gain"] = gains[0] if gains else None
    return row


SWITCHED_BIG_GRID = """\
[plant]
model = "switched"
[[plant.modes]]
A = [[-1.0, 0.0], [0.0, 1.0]]
[[plant.modes]]
A = [[1.0, 0.0], [0.0, -3.0]]
[design]
method = "lm-h2"
x0 = [1.0, 1.0]
[[design.outputs]]
E = [[1.0, 0.0], [0.0, 1.0]]
[[design.outputs]]
E = [[1.0, 0.0], [0.0, 1.0]]
[design.grid]
step = 1e-3
max = 1e6
"""


def sida(after: Path, old: str, new: str) -> str:
    """The shipped SIDA-PBC spec with one line changed."""
    text = (after / "plants" / "furuta-sida-pbc.toml").read_text()
    assert old in text, old
    return text.replace(old, new, 1)


def linear_members(k: int, *, step: str = "0.5", tiny: bool = False) -> str:
    """``k`` first-order members on one channel (the first with E, F of 1e-300 when ``tiny``)."""
    parts = ['[plant]\nmodel = "network"\n']
    for i in range(k):
        e, f = ("1e-300", "1e-300") if tiny and i == 0 else ("1.0", "0.1")
        parts.append(f'[[plant.members]]\nname = "m{i + 1}"\nmodel = "linear"\nA = [[{0.1 + 0.05 * i}]]\n'
                     f'B = [[1.0]]\nE = [[{e}], [0.0]]\nF = [[0.0], [{f}]]\nx0 = [1.0]\n')
    parts.append(f'[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\n[design.grid]\nstep = {step}\n')
    return "".join(parts)


def solve_verify_case(text: Callable[[Path], str]) -> Case:
    """``synth solve`` then, when it wrote an artifact, ``synth verify`` of it."""
    def case(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
        row = solve_case(text)(checkout, tmp, after)
        if row.get("artifact_written"):
            row["verify"] = run(checkout, ["verify", "a.json"], tmp)
            art = json.loads((tmp / "a.json").read_text())
            c = art.get("costs") or {}
            if c.get("guaranteed") and c.get("round_robin"):
                row["note"] = f"guarantee / round robin - 1 = {c['guaranteed'] / c['round_robin'] - 1:+.2e}"
        return row
    return case


#: QuantEcon's LQMarkov test problems (``quantecon/tests/test_lqcontrol.py``, ``TestLQMarkov``): beta = 0.95
#: and a given transition matrix; the matrix case has a constant state and a rank-one loss.
MARKOV_SCALAR = """\
[plant]
model = "switched"
discrete = true
[[plant.modes]]
A = [[0.95]]
B = [[-1.0]]
[[plant.modes]]
A = [[0.9]]
B = [[-0.5]]
[design]
method = "lm-h2"
x0 = [2.0]
discount = 0.95
metzler = [[0.8, 0.2], [0.2, 0.8]]
[[design.outputs]]
E = [[1.0], [0.0]]
F = [[0.0], [1.0]]
[[design.outputs]]
E = [[0.7071067811865476], [0.0]]
F = [[0.0], [0.7071067811865476]]
"""
MARKOV_MATRIX = """\
[plant]
model = "switched"
discrete = true
[[plant.modes]]
A = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 5.0, 0.8]]
B = [[1.0], [0.0], [0.0]]
[[plant.modes]]
A = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 5.0, 0.8]]
B = [[1.0], [0.0], [0.0]]
[design]
method = "lm-h2"
x0 = [1000.0, 1.0, 25.0]
discount = 0.95
metzler = [[0.8, 0.2], [0.2, 0.8]]
[[design.outputs]]
E = [[1.0, 0.0, 1.0]]
F = [[-0.97]]
[[design.outputs]]
E = [[1.0, 0.0, 1.0]]
F = [[-0.933]]
"""


def markov_case(text: str, F: list[float]) -> Case:
    """Solve and verify a QuantEcon Markov-jump problem; the note compares the gains with theirs."""
    def case(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
        row = solve_verify_case(lambda a: text)(checkout, tmp, after)
        if row.get("artifact_written"):
            gains = [g for K in json.loads((tmp / "a.json").read_text())["controller"]["gains"] for g in K[0]]
            row["note"] = f"largest gain deviation from QuantEcon's {max(abs(a - b) for a, b in zip(gains, F)):.1e}"
        return row
    return case


def tampered_case(spec: str, path: tuple, value: Any) -> Case:
    """Solve a shipped spec, set one stored field of its artifact, and verify it (exit 0: unnoticed)."""
    def case(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
        row = solve_case(lambda a: (a / "plants" / spec).read_text())(checkout, tmp, after)
        art = json.loads((tmp / "a.json").read_text())
        where = art
        for key in path[:-1]:
            where = where[key]
        where[path[-1]] = value
        (tmp / "a.json").write_text(json.dumps(art))
        row = run(checkout, ["verify", "a.json"], tmp)
        row["note"] = "unnoticed" if row["exit"] == 0 else "a row fails"
        return row
    return case


ROA_SMALL = "\n[analysis]\ntheta_u_max_deg = 10.0\ntheta_u_step_deg = 10.0\nt_final = 3.0\n"


def roa_tampered(checkout: Path, tmp: Path, after: Path) -> dict[str, Any]:
    """A Furuta LQR with a small region sweep, its region edited from 10 to 80 degrees, verified."""
    solve_case(lambda a: (a / "plants" / "furuta-lqr.toml").read_text() + ROA_SMALL)(checkout, tmp, after)
    art = json.loads((tmp / "a.json").read_text())
    art["analysis"]["region_of_attraction"]["theta_u_deg"] = 80.0
    (tmp / "a.json").write_text(json.dumps(art))
    row = run(checkout, ["verify", "a.json"], tmp)
    row["note"] = "unnoticed" if row["exit"] == 0 else "a row fails"
    return row


#: The classes of issue 16 (bounded work, tracebacks, networks at scale), compared with the checkout
#: before the session that took them on (``--classes 8,9``).
CLASSES_16: list[tuple[str, list[tuple[str, Case]]]] = [
    ("8. Bounded work: counts capped before they are used (issue 16)", [
        ("continuous grid step 1e-3, max 1e6", solve_case(lambda a: SWITCHED_BIG_GRID)),
        ("region sweep theta_u_step_deg = 1e-6",
         solve_case(lambda a: sida(a, "theta_u_step_deg = 1.0", "theta_u_step_deg = 1e-6"))),
        ("basin slice dtheta_u step 1e-6",
         solve_case(lambda a: sida(a, "slice_dtheta_u_step = 0.5", "slice_dtheta_u_step = 1e-6"))),
        ("twelve members on a step-0.5 grid", solve_case(lambda a: linear_members(12))),
        ("a member with E, F = 1e-300", solve_case(lambda a: linear_members(2, tiny=True))),
    ]),
    ("9. Networks at scale: IP02 carts on one channel (issue 15)", [
        ("4 carts, T = 0.05 s: solve, verify", solve_verify_case(lambda a: cart_spec(4, 0.05))),
        ("8 carts, T = 0.02 s: solve, verify", solve_verify_case(lambda a: cart_spec(8, 0.02))),
    ]),
    ("10. Published cases and claims verify must compare (issue 16 sections 2 and 5)", [
        ("QuantEcon LQMarkov scalar, beta 0.95: solve, verify",
         markov_case(MARKOV_SCALAR, [-0.54745226, -0.64156734])),
        ("QuantEcon LQMarkov matrix (constant state): solve, verify",
         markov_case(MARKOV_MATRIX, [-0.98417975, 19.23774624, -0.83061122, -1.01410488, 21.6197524, -0.83758363])),
        ("trio: costs.relaxed_dp.value x 1.1", tampered_case("ip02-trio-network.toml", ("costs", "relaxed_dp", "value"),
                                                              0.44)),
        ("trio: costs.relaxed_dp.virtual_modes + 3",
         tampered_case("ip02-trio-network.toml", ("costs", "relaxed_dp", "virtual_modes"), 89)),
        ("trio: network.dedicated.per_member edited",
         tampered_case("ip02-trio-network.toml", ("network", "dedicated", "per_member"), [0.2, 0.1, 0.03])),
        ("trio: costs.best_periodic.max_length + 1",
         tampered_case("ip02-trio-network.toml", ("costs", "best_periodic", "max_length"), 13)),
        ("trio: network.simulated.share edited",
         tampered_case("ip02-trio-network.toml", ("network", "simulated", "share"), [0.5, 0.25, 0.25])),
        ("trio: network.round_robin.monodromy_radius = 0.9",
         tampered_case("ip02-trio-network.toml", ("network", "round_robin", "monodromy_radius"), 0.9)),
        ("trio: costs.per_mode = [1, 1, 1]",
         tampered_case("ip02-trio-network.toml", ("costs", "per_mode"), [1.0, 1.0, 1.0])),
        ("Furuta region of attraction 10 -> 80 deg", roa_tampered),
        ("pair network sampled every 1e-9 s (section 7)",
         solve_case(lambda a: (a / "plants" / "ip02-pair-network.toml").read_text().replace("period = 0.1",
                                                                                           "period = 1e-9"))),
    ]),
]


CLASSES: list[tuple[str, list[tuple[str, Case]]]] = [
    ("1. Overflow and extreme periods", [
        ("LQR Q = 1e308 I", solve_case(lambda a: lqr(Q="[[1e308, 0.0], [0.0, 1e308]]"))),
        ("LQR A entries 1e10, sampled 0.1 s",
         solve_case(lambda a: lqr(A="[[1e10, 1e10], [1e10, 1e10]]", period="0.1"))),
        ("LQR period = 1e6", solve_case(lambda a: lqr(period="1e6"))),
        ("LQR period = 1e-12", solve_case(lambda a: lqr(period="1e-12"))),
        ("lm-h2 IP02 period = 1e-12", solve_case(lambda a: ip02(a, period="1e-12"))),
        ("lm-h2 IP02 output E entry 1e300", solve_case(lambda a: ip02(a, e_first="1e300"))),
    ]),
    ("2. Output targets", [
        ("solve --out an existing folder", out_folder),
        ("solve --out ''", out_empty),
        ("solve --out the spec itself", out_spec),
        ("verify --json a folder", verify_json_folder),
    ]),
    ("3. verify re-checks the claims", [
        ("LQR artifact, costs.guaranteed = 1.0", edited_artifact(lambda a: lqr(), set_guaranteed)),
        ("LQR artifact, gains x 1e300", edited_artifact(lambda a: lqr(), scale_gains(1e300))),
        ("lm-h2 IP02 artifact, gains x 1e298", edited_artifact(lambda a: ip02(a), scale_gains(1e298))),
        ("JSON of 100 000 nested [", nested_brackets),
    ]),
    ("4. Process faults (lm-h2 IP02, step 0.005: 40 401 points, --jobs 2)", [
        ("SIGTERM to the main process at 3 s", signal_case(signal.SIGTERM)),
        ("SIGINT (KeyboardInterrupt) at 3 s", signal_case(signal.SIGINT)),
        ("SIGKILL at 3 s (workers counted 5 s later)", signal_case(signal.SIGKILL)),
        ("stderr to a pipe, no -q: progress lines", progress_pipe),
    ]),
    ("5. pid on the cart-pole", [
        ("method = pid, model = cartpole", solve_case(lambda a: PID_CARTPOLE)),
    ]),
    ("6. Continuous-time lm-h2, aircraft pitch", [
        ("solve, then verify the fresh artifact", pitch_solve_verify),
    ]),
    ("7. place with a repeated pole", [
        ("double integrator, poles = [-1, -1]", place_repeated),
    ]),
]


# --------------------------------------------------------------------------- report

def short_hash(checkout: Path) -> str:
    try:
        return subprocess.run(["git", "-C", str(checkout), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _cells(row: dict[str, Any] | None) -> str:
    if not row or "stderr_lines" not in row:
        return f"{(row or {}).get('exit', '?')} | | | | "
    tb = "**yes**" if row["traceback"] else "no"
    mb = "" if row.get("peak_mb") is None else f"{row['peak_mb']:.0f}"
    return f"{row['exit']} | {row['stderr_lines']} | {tb} | {row['seconds']:.2f} | {mb}"


def _note(row: dict[str, Any] | None) -> str:
    if not row:
        return ""
    bits = []
    if row.get("warning"):
        bits.append("warning leaked")
    if "artifact_written" in row:
        bits.append("artifact written" if row["artifact_written"] else "no artifact")
    if "spec_unchanged" in row:
        bits.append("spec unchanged" if row["spec_unchanged"] else "**spec overwritten**")
    if "leftover_workers" in row:
        if row.get("workers_at_signal") is not None:
            bits.append(f"{row['workers_at_signal']} workers when signalled")
        bits.append(f"{row['leftover_workers']} leftover workers after {row['leftover_after_s']:.0f} s"
                    + (f" ({row['leftover_note']})" if row.get("leftover_note") else ""))
    if "verify" in row:
        v = row["verify"]
        bits.append(f"verify: exit {v['exit']}, {v['stderr_lines']} lines"
                    + (", **traceback**" if v["traceback"] else "") + f", {v['seconds']:.2f} s")
    if "with_json" in row:
        j = row["with_json"]
        bits.append(f"with --json: exit {j['exit']}" + (", **traceback**" if j["traceback"] else "")
                    + (", checks written" if j["written"] else ", no checks file"))
    if "gain" in row:
        bits.append(f"K = {row['gain']}")
    if row.get("note"):
        bits.append(row["note"])
    return ", ".join(bits)


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|").replace("`", "'")


def markdown(results: list[dict[str, Any]], header: dict[str, str], issue: str = "10") -> str:
    out = [
        f"# Reliability: before and after (issue {issue})",
        "",
        (f"Generated by `PYTHONPATH=. python benchmarks/reliability.py --before DIR"
         f"{header.get('classes', '')}`; "
         f"before = commit {header['before']}, after = commit {header['after']}."),
        "",
        f"Machine: {header['machine']}. Date: {header['date']}. Total run time {header['total_s']} s.",
        "",
        ("Each case ran once per version in a fresh temporary directory with `PYTHONWARNINGS=default`, "
         f"timeout {TIMEOUT:.0f} s. *exit*: exit code; *lines*: non-empty stderr lines; *tb*: a Python "
         "traceback on stderr; *time*: wall seconds; *MB*: the main process's peak resident memory (every "
         f"case's address space is capped at {MEMORY_LIMIT / 1024 ** 3:.0f} GiB). Leftover workers are "
         "processes with `loky`, `joblib` or `resource_tracker` in their arguments started by the case and "
         "alive after the main process ended."),
        "",
    ]
    for title in dict.fromkeys(r["class"] for r in results):
        out += [f"## {title}", "",
                "| case | before: exit | lines | tb | time | MB | after: exit | lines | tb | time | MB "
                "| note (before / after) |",
                "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        rows = [r for r in results if r["class"] == title]
        for r in rows:
            b, a = r["before"], r["after"]
            note = f"{_note(b)} / {_note(a)}"
            out.append(f"| {r['case']} | {_cells(b)} | {_cells(a)} | {_md_escape(note)} |")
        out += ["", "First stderr line (and the last one where it differs):", ""]
        for r in rows:
            for version in ("before", "after"):
                got = r[version] or {}
                first, last = got.get("first_stderr", ""), got.get("last_stderr", "")
                text = f"`{_md_escape(first)}`" if first else "(none)"
                if last and last != first:
                    text += f" ... last: `{_md_escape(last)}`"
                j = got.get("with_json")
                if j and j["last_stderr"] and j["last_stderr"] != last:
                    text += f"; with --json, last: `{_md_escape(j['last_stderr'])}`"
                out.append(f"- {r['case']}, {version}: {text}")
        out.append("")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("--before", type=Path, required=True, help="checkout from before the reliability work")
    p.add_argument("--after", type=Path, default=ROOT, help="checkout to compare (default: this repository)")
    p.add_argument("--out", type=Path, default=ROOT / "docs", help="folder for reliability.md and .json")
    p.add_argument("--only", help="run only the cases whose name contains this text")
    p.add_argument("--classes", help="comma-separated class numbers (1-7: issue 10, the default; 8-10: issue 16 "
                   "and the networks of issue 15, written to reliability-16.md)")
    args = p.parse_args(argv)
    wanted = None if not args.classes else {int(c) for c in args.classes.split(",")}
    classes = [c for c in CLASSES + CLASSES_16 if (wanted is None and c in CLASSES)
               or (wanted is not None and int(c[0].split(".")[0]) in wanted)]
    numbers = {int(c[0].split(".")[0]) for c in classes}
    # class 10 was measured against the start of a later session than 8 and 9: a page of its own
    stem = ("reliability" if all(c in CLASSES for c in classes) else
            "reliability-16-claims" if numbers == {10} else "reliability-16")
    before, after = args.before.resolve(), args.after.resolve()
    t0 = time.perf_counter()
    results = []
    for title, cases in classes:
        for name, case in cases:
            if args.only and args.only not in name:
                continue
            row: dict[str, Any] = {"class": title, "case": name}
            for version, checkout in (("before", before), ("after", after)):
                tmp = Path(tempfile.mkdtemp(prefix="relbench-"))
                try:
                    row[version] = case(checkout, tmp, after)
                finally:
                    shutil.rmtree(tmp, ignore_errors=True)
                print(f"{name} [{version}]: exit {row[version].get('exit')}, "
                      f"{row[version].get('seconds', 0)} s", flush=True)
            results.append(row)
    header = {
        "before": short_hash(before),
        "after": short_hash(after),
        "machine": machine(),
        "date": datetime.date.today().isoformat(),
        "total_s": f"{time.perf_counter() - t0:.0f}",
        "classes": f" --classes {args.classes}" if args.classes else "",
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{stem}.json").write_text(json.dumps({**header, "timeout_s": TIMEOUT, "cases": results},
                                                       indent=1) + "\n")
    (args.out / f"{stem}.md").write_text(markdown(results, header, issue="16" if stem != "reliability" else "10")
                                         + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
