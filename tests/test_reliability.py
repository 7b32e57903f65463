"""Every input gets a clean answer (issue: reliability): finite numbers that overflow and extreme
periods, output targets, stored claims re-checked by synth verify, process faults, methods on
plants they are not for, placement with repeated poles.  The command-line cases run through the
console script where it matters (one line on stderr, the exit code, no traceback)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import PLANTS_DIR

from synth.cli import main

SYNTH = [sys.executable, "-m", "synth"]
LINEAR = '[plant]\nmodel = "linear"\nA = {A}\nB = [[0.0], [1.0]]\n'
UNSTABLE = "[[0.0, 1.0], [2.0, 0.0]]"


def _lqr(A=UNSTABLE, Q="[[1.0, 0.0], [0.0, 1.0]]", R="[[1.0]]", period=None) -> str:
    text = LINEAR.format(A=A) + (f"[sampling]\nperiod = {period}\n" if period is not None else "")
    return text + f'[design]\nmethod = "lqr"\nQ = {Q}\nR = {R}\nx0 = [1.0, 0.0]\n'


def _run(args, **kw) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONWARNINGS="default")  # a warning leaking to stderr would show
    return subprocess.run([*SYNTH, *args], capture_output=True, text=True, timeout=120, env=env, **kw)


def _one_line(p: subprocess.CompletedProcess, code: int, *fragments: str) -> None:
    lines = p.stderr.strip().splitlines()
    assert p.returncode == code, p.stderr
    assert len(lines) == 1 and lines[0].startswith("synth: error: "), p.stderr
    assert "Traceback" not in p.stderr
    for f in fragments:
        assert f in lines[0], lines[0]


# -- 1. numbers that are finite but overflow, and extreme periods ---------------------------------

_IP02 = (PLANTS_DIR / "ip02-networked-h2.toml").read_text().replace("step = 0.1", "step = 0.5")

OVERFLOW = {
    "Q = 1e308 I": (_lqr(Q="[[1e308, 0.0], [0.0, 1e308]]"), "design.R", "largest weight (Q, 1e+308)"),
    "Q = 1e200 I, sampled": (_lqr(Q="[[1e200, 0.0], [0.0, 1e200]]", period=0.1), "design.R", "cheap control"),
    "A entries 1e10, sampled": (_lqr(A="[[0.0, 1e10], [2.0, 0.0]]", period=0.1), "sampling.period",
                                "exp(A T) overflows"),
    "A entries 1e308, sampled": (_lqr(A="[[0.0, 1e308], [2.0, 0.0]]", period=0.1), "sampling.period",
                                 "exp(A T) overflows"),
    "period = 1e6": (_lqr(period=1e6), "sampling.period", "exp(A T) overflows at T = 1e+06 s"),
    "period = 1e-12": (_lqr(period=1e-12), "sampling.period", "well posed in continuous time"),
    "R = 1e-300": (_lqr(R="[[1e-300]]"), "design.R", "numerically singular"),
    # lm-h2: a period where no loop decays measurably per step; an output whose z'z overflows
    "lm-h2, period = 1e-12": (_IP02.replace("period = 0.1", "period = 1e-12"), "sampling.period",
                              "too short for a sampled switched design"),
    "lm-h2, E = 1e300": (_IP02.replace("E = [[10.0, -6.0", "E = [[1e300, -6.0"), "design.outputs[0].E",
                         "overflows floating point"),
}


@pytest.mark.parametrize("case", sorted(OVERFLOW))
def test_overflow_names_the_key_and_why(case, tmp_path, capsys):
    text, key, why = OVERFLOW[case]
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    out = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{key}: " in err[0] and why in err[0], err
    assert not out.exists()


def test_overflow_through_the_console_script_prints_one_line_and_no_warning(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(OVERFLOW["A entries 1e308, sampled"][0])
    _one_line(_run(["solve", str(spec), "--out", str(tmp_path / "a.json")]), 2, "sampling.period")


def test_a_solver_failure_is_exit_3_in_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch):
    """No evaluated point certified again (here: every candidate refused) is neither bad input nor
    infeasibility: exit 3, one line naming the file, no artifact."""
    from synth.synthesis import lm_h2

    monkeypatch.setattr(lm_h2, "_certified", lambda *a, **k: None)
    spec = tmp_path / "s.toml"
    spec.write_text(_IP02)
    out = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"synth: error: {spec}: the solver failed: ") and \
        "a-posteriori check" in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("text, label", [
    # its verify simulates a 1e5 rad/s closed loop over the default horizon (9 s): slow tier
    pytest.param(_lqr(A="[[0.0, 1e10], [2.0, 0.0]]"), "a plant with entries over ten decades (balanced before the "
                 "PBH test)", marks=pytest.mark.slow),
    (_lqr(R="[[1e300]]"), "an expensive-control weight (solved on the scaled cost)"),
    (_lqr(period=1e-8), "a period eight decades below the plant's time constant"),
])
def test_legitimate_extremes_are_solved_and_verified(text, label, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    out = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 0, label
    assert main(["verify", str(out)]) == 0, label


# -- 2. output targets and files ---------------------------------------------------------------------

def test_out_targets_are_checked_before_solving(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(_lqr())
    (tmp_path / "sub").mkdir()
    before = spec.read_bytes()
    for out, why in [(str(tmp_path), "is a folder"), ("", "empty"), (str(spec), "is the input file"),
                     (str(tmp_path / "sub" / ".." / "spec.toml"), "is the input file"),
                     (str(tmp_path / "nope" / "a.json"), "does not exist")]:
        t0 = time.perf_counter()
        assert main(["solve", str(spec), "--out", out, "-q"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("synth: error: --out: ") and why in err[0], err
        assert time.perf_counter() - t0 < 1.0
    assert spec.read_bytes() == before


def test_verify_json_target_is_checked(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(_lqr())
    art = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(art), "-q"]) == 0
    assert main(["verify", str(art), "--json", str(tmp_path)]) == 2
    assert "--json: " in capsys.readouterr().err
    assert main(["verify", str(art), "--json", str(art)]) == 2
    assert "is the input file" in capsys.readouterr().err


def test_a_replaced_artifact_keeps_its_mode_and_a_new_one_follows_the_umask(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(_lqr())
    art = tmp_path / "a.json"
    old = os.umask(0o022)
    try:
        assert main(["solve", str(spec), "--out", str(art), "-q"]) == 0
        assert art.stat().st_mode & 0o777 == 0o644
        art.chmod(0o640)
        assert main(["solve", str(spec), "--out", str(art), "-q"]) == 0
        assert art.stat().st_mode & 0o777 == 0o640
    finally:
        os.umask(old)


def test_a_failing_write_is_one_line_and_keeps_the_old_file(tmp_path, monkeypatch, capsys):
    """ENOSPC at the end of a solve: exit 2, one line naming --out, the previous artifact intact."""
    spec = tmp_path / "spec.toml"
    spec.write_text(_lqr())
    art = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(art), "-q"]) == 0
    before = art.read_bytes()
    real = os.fsync

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    assert main(["solve", str(spec), "--out", str(art), "-q"]) == 2
    monkeypatch.setattr(os, "fsync", real)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out: " in err[0] and "No space left on device" in err[0]
    assert art.read_bytes() == before and [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


# -- 3. synth verify re-checks what the artifact claims ----------------------------------------------

@pytest.fixture(scope="module")
def lqr_artifacts(tmp_path_factory):
    d = tmp_path_factory.mktemp("lqr")
    out = {}
    for name, text in (("continuous", _lqr()), ("sampled", _lqr(period=0.1))):
        spec = d / f"{name}.toml"
        spec.write_text(text)
        main(["solve", str(spec), "--out", str(d / f"{name}.json"), "-q"])
        out[name] = json.loads((d / f"{name}.json").read_text())
    return out


@pytest.mark.parametrize("name", ["continuous", "sampled"])
@pytest.mark.parametrize("tamper", ["guaranteed", "x0", "per_mode", "eigenvalue"])
def test_verify_catches_a_changed_claim(lqr_artifacts, name, tamper, tmp_path, capsys):
    art = json.loads(json.dumps(lqr_artifacts[name]))
    if tamper == "guaranteed":
        art["costs"]["guaranteed"] *= 0.9
    elif tamper == "x0":
        art["x0"] = [0.5, 0.0]
    elif tamper == "per_mode":
        art["costs"]["per_mode"] = [art["costs"]["per_mode"][0] * 2]
    else:
        art["certificates"]["closed_loop_eigenvalues"][0][0] *= 1.01
    path = tmp_path / "t.json"
    path.write_text(json.dumps(art))
    assert main(["verify", str(path)]) == 1
    assert "FAIL" in capsys.readouterr().out


def test_verify_lists_what_it_does_not_recheck(lqr_artifacts, tmp_path, capsys):
    art = json.loads(json.dumps(lqr_artifacts["sampled"]))
    art["extra"] = {"wall_s": 3.0}
    path = tmp_path / "t.json"
    path.write_text(json.dumps(art))
    assert main(["verify", str(path)]) == 0
    row = next(li for li in capsys.readouterr().out.splitlines() if li.startswith("not re-checked"))
    assert "extra: wall_s" in row


def test_absurd_gains_fail_fast(lqr_artifacts, tmp_path, capsys):
    """Gains scaled by 1e300: a failing row within seconds (it ran for minutes inside solve_ivp)."""
    art = json.loads(json.dumps(lqr_artifacts["continuous"]))
    art["controller"]["gains"][0] = [[v * 1e300 for v in art["controller"]["gains"][0][0]]]
    path = tmp_path / "t.json"
    path.write_text(json.dumps(art))
    t0 = time.perf_counter()
    assert main(["verify", str(path)]) == 1
    assert time.perf_counter() - t0 < 10
    assert "closed loop can be simulated" in capsys.readouterr().out
    # --json writes the same rows; JSON has no inf: a non-finite figure is its string (was a ValueError)
    checks = tmp_path / "checks.json"
    assert main(["verify", str(path), "--json", str(checks)]) == 1
    rows = json.loads(checks.read_text())
    assert any(r["value"] in ("inf", "-inf", "nan") for r in rows) and not any(r["passed"] for r in rows
                                                                               if r["value"] == "inf")


def test_deeply_nested_json_is_unreadable_not_a_crash(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    _one_line(_run(["verify", str(path)]), 2, "nested too deeply")


# -- 4. process faults ----------------------------------------------------------------------------------

def _grid_spec(tmp_path: Path) -> Path:
    spec = tmp_path / "grid.toml"
    spec.write_text((PLANTS_DIR / "ip02-networked-h2.toml").read_text().replace("step = 0.1", "step = 0.02"))
    return spec


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = subprocess.run(["ps", "-o", "stat=", "-p", str(pid)], capture_output=True, text=True).stdout
    return bool(stat.strip()) and not stat.strip().startswith("Z")


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGKILL, -9), (signal.SIGINT, 130)])
def test_a_signal_to_the_solve_process_stops_its_workers(tmp_path, sig, code):
    """SIGTERM or Ctrl-C to the main process (not its group): one line, exit 143 / 130, the loky
    workers and resource trackers gone; SIGKILL: the workers notice their dead parent and exit."""
    out = tmp_path / "a.json"
    p = subprocess.Popen([*SYNTH, "solve", str(_grid_spec(tmp_path)), "--out", str(out), "--jobs", "2"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.default_int_handler))
    deadline = time.time() + 60
    kids: list[int] = []
    while time.time() < deadline and len(kids) < 2:
        time.sleep(0.5)
        kids = _children(p.pid)
    assert len(kids) >= 2, "no workers started"
    if sig == signal.SIGKILL:  # kill it while workers may still be starting: they must exit too
        time.sleep(0.2)
    else:
        time.sleep(1.0)
    kids = _children(p.pid)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == code
    if sig != signal.SIGKILL:
        assert err.strip().splitlines()[-1] in ("synth: terminated; nothing was written",
                                                 "synth: interrupted; nothing was written")
        assert "Traceback" not in err
    deadline = time.time() + 15
    while time.time() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.5)
    assert not any(_alive(k) for k in kids)
    assert not out.exists()


@pytest.mark.slow  # waits for a child process to be interrupted (3 s)
def test_ctrl_c_is_one_line_and_exit_130(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text((PLANTS_DIR / "furuta-sida-pbc.toml").read_text())   # a long sweep
    p = subprocess.Popen([*SYNTH, "solve", str(spec), "--out", str(tmp_path / "a.json"), "--jobs", "1"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.default_int_handler))
    time.sleep(3.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == "synth: interrupted; nothing was written"


@pytest.mark.slow  # five runs of a small grid with two workers (about 10 s)
def test_ctrl_c_while_the_interpreter_shuts_down_is_quiet(tmp_path):
    """Issue 16 section 4: a Ctrl-C after the summary, while the interpreter joins the worker pools'
    threads, printed "Exception ignored in: <module 'threading'>" and a traceback; now it ends the
    process quietly (the default action of SIGINT), or the process has already exited 0."""
    out = tmp_path / "a.json"
    for _ in range(5):
        p = subprocess.Popen([*SYNTH, "solve", str(PLANTS_DIR / "ip02-networked-h2.toml"), "--out", str(out),
                              "--jobs", "2"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.default_int_handler))
        for line in p.stdout:
            if "written to" in line:
                p.send_signal(signal.SIGINT)
                break
        _, err = p.communicate(timeout=60)
        assert "Traceback" not in err and "Exception ignored" not in err
        # done, or killed quietly while shutting down, or interrupted in the summary's last lines
        assert p.returncode in (0, -signal.SIGINT, 130)
        if p.returncode == 130 and err.strip():  # (130 and nothing said: after the command returned)
            assert err.strip().splitlines()[-1] == f"synth: interrupted; {out} was written whole"
        assert json.loads(out.read_text())["status"] == "optimal"   # written whole before the summary


def test_the_console_script_restores_the_default_ctrl_c_before_exiting(monkeypatch):
    """``synth.cli.run`` (the console script) exits with main()'s code, SIGINT at its default action."""
    from synth import cli

    monkeypatch.setattr(cli, "main", lambda: 3)
    before = signal.getsignal(signal.SIGINT)
    try:
        with pytest.raises(SystemExit) as stop:
            cli.run()
        assert stop.value.code == 3 and signal.getsignal(signal.SIGINT) is signal.SIG_DFL
    finally:
        signal.signal(signal.SIGINT, before)


# -- 5. methods on plants they are not for ------------------------------------------------------------

@pytest.mark.parametrize("method, plant, extra", [
    ("pid", "cartpole", "[sampling]\nperiod = 0.01\n[design]\nmethod = 'pid'\n[design.pendulum]\nKp = 1\nKi = 0\n"
     "Kd = 0\n[design.wheel]\nKp = 0\nKi = 0\nKd = 0\n"),
    ("sida-pbc", "reaction_wheel", "[design]\nmethod = 'sida-pbc'\n"),
    ("pfl", "cartpole", "[design]\nmethod = 'pfl'\n"),
])
def test_a_method_on_a_plant_it_is_not_for(method, plant, extra, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(f"[plant]\nmodel = '{plant}'\n" + extra)
    _one_line(_run(["solve", str(spec), "--out", str(tmp_path / "a.json")]), 2, "plant.model",
              f"method '{method}' is for the")


# -- 7. placement with repeated poles and one input --------------------------------------------------

def test_repeated_poles_single_input_ackermann():
    """ControlSystems.jl's test: the double integrator with poles [-1, -1] has K = [1, 2]."""
    from synth.linear import LinearModel
    from synth.synthesis.place import place

    d = place(LinearModel([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]]), [-1.0, -1.0])
    np.testing.assert_allclose(d.controller.K, [[1.0, 2.0]], rtol=1e-12)
    assert d.controllability_condition == pytest.approx(1.0) and "Ackermann" in d.solver
    triple = place(LinearModel(np.diag([1.0, 2.0, 3.0]) + np.diag([1.0, 1.0], 1), [[0.0], [0.0], [1.0]]),
                   [-2.0, -2.0, -2.0])
    np.testing.assert_allclose(np.poly(triple.closed_loop_eigenvalues), np.poly([-2.0, -2.0, -2.0]), atol=1e-9)


def test_repeated_poles_with_several_inputs_keep_the_rank_rule():
    from synth.errors import ArgumentError
    from synth.linear import LinearModel
    from synth.synthesis.place import place

    with pytest.raises(ArgumentError, match="with several inputs a pole cannot be placed more often than rank B"):
        place(LinearModel([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 2.0, 3.0]], [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
              [-1.0, -1.0, -1.0])


def test_repeated_poles_through_the_spec_verify_and_warn_when_ill_conditioned(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text("[plant]\nmodel = 'linear'\nA = [[0.0, 1.0], [0.0, 0.0]]\nB = [[0.0], [1.0]]\n"
                    "[design]\nmethod = 'place'\npoles = [-1, -1]\n")
    art = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(art)]) == 0
    assert "K = [[1, 2]]" in capsys.readouterr().out
    assert main(["verify", str(art)]) == 0
    ill = tmp_path / "ill.toml"
    ill.write_text("[plant]\nmodel = 'linear'\nA = [[0.0, 1e-5, 0.0], [0.0, 0.0, 1e-5], [0.0, 0.0, 0.0]]\n"
                   "B = [[0.0], [0.0], [1.0]]\n[design]\nmethod = 'place'\npoles = [-1, -1, -1]\n")
    assert main(["solve", str(ill), "--out", str(tmp_path / "b.json")]) == 0
    assert "warning: Ackermann's formula with cond" in capsys.readouterr().out
