"""What the command line prints for a reader and for a program (issue 19): the solve summary as
JSON, the verify table at the terminal's width, the python-control route of synth export,
the step-response figures of merit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from synth.cli import main

ROOT = Path(__file__).resolve().parent.parent
PLANTS_DIR = ROOT / "plants"


@pytest.fixture(scope="module")
def sampled_lqr(tmp_path_factory):
    """The shipped sampled double-integrator LQR, solved once (0.3 s)."""
    out = tmp_path_factory.mktemp("di") / "di.json"
    assert main(["solve", str(PLANTS_DIR / "double-integrator-lqr-sampled.toml"), "--out", str(out), "-q"]) == 0
    return out, json.loads(out.read_text())


def test_solve_json_is_the_summary_for_a_program(tmp_path, capsys):
    out = tmp_path / "di.json"
    assert main(["solve", str(PLANTS_DIR / "double-integrator-lqr-sampled.toml"), "--out", str(out), "--json"]) == 0
    text = capsys.readouterr().out
    got = json.loads(text)  # stdout is one JSON object and nothing else
    art = json.loads(out.read_text())
    assert got["schema"] == "synth-solve-summary/1" and got["exit_code"] == 0
    assert (got["name"], got["method"], got["status"], got["time"]) == ("double-integrator-lqr-sampled", "lqr",
                                                                        "optimal", "sampled")
    assert got["sampling_period"] == 0.2 and got["artifact"] == str(out)
    assert got["guaranteed_cost"] == art["costs"]["guaranteed"] == pytest.approx(1.23479, abs=1e-5)
    assert got["references"] == {"per_mode": [art["costs"]["guaranteed"]]}
    assert got["gains"] == art["controller"]["gains"]
    lam = sorted((complex(*v) for v in got["closed_loop_eigenvalues"]), key=lambda z: z.imag)
    assert lam[0] == pytest.approx(0.82936 - 0.13585j, abs=1e-5)
    assert lam[1] == pytest.approx(0.82936 + 0.13585j, abs=1e-5)
    assert any(line.startswith("guaranteed cost = 1.23479") for line in got["lines"])


def test_solve_json_of_a_network_names_its_references(tmp_path, capsys):
    from tests.test_network_specs import _pair_spec

    out = tmp_path / "pair.json"
    assert main(["solve", _pair_spec(tmp_path), "--out", str(out), "--json", "--jobs", "1"]) == 0
    got = json.loads(capsys.readouterr().out)
    art = json.loads(out.read_text())
    refs = got["references"]
    assert refs["round_robin"] == art["costs"]["round_robin"]
    assert refs["best_periodic"] == art["costs"]["best_periodic"]["cost"]
    assert refs["dedicated"] < got["guaranteed_cost"] <= refs["round_robin"] * (1 + 1e-4)
    assert got["switching"] == "argmin_i xi' P_i xi" == art["controller"]["switching"]
    assert got["closed_loop_eigenvalues"] is None and len(got["gains"]) == 2


def test_export_python_builds_the_gain_and_closed_loop_with_python_control(sampled_lqr, tmp_path, capsys):
    import runpy

    out, art = sampled_lqr
    script = tmp_path / "law.py"
    assert main(["export", str(out), "--python", str(script)]) == 0
    ns = runpy.run_path(str(script))  # not as __main__: defines, prints nothing
    K = np.asarray(art["controller"]["gains"][0])
    assert np.array_equal(ns["K"], K)  # 17 digits: the artifact's gain to the last bit
    assert ns["dt"] == 0.2 and ns["closed_loop"].dt == 0.2
    np.testing.assert_array_equal(ns["A"], art["discretization"]["Ad"])
    poles = np.sort_complex(ns["closed_loop"].poles())
    stored = np.sort_complex([complex(*v) for v in art["certificates"]["closed_loop_eigenvalues"]])
    np.testing.assert_allclose(poles, stored, rtol=1e-12)
    np.testing.assert_allclose(ns["law"]([1.0, -0.5]), -K @ [1.0, -0.5], rtol=1e-15)
    capsys.readouterr()
    assert main(["export", str(out), "--python", "-"]) == 0
    assert capsys.readouterr().out == script.read_text()


def test_export_python_of_a_continuous_design_and_a_refused_switched_law(tmp_path, capsys):
    import runpy

    spec = tmp_path / "lqr.toml"
    spec.write_text('[plant]\nmodel = "linear"\nA = [[0.0, 1.0], [2.0, 0.0]]\nB = [[0.0], [1.0]]\n'
                    '[design]\nmethod = "lqr"\nQ = [[1.0, 0.0], [0.0, 1.0]]\nR = [[1.0]]\n')
    out = tmp_path / "lqr.json"
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 0
    assert main(["export", str(out), "--python", str(tmp_path / "c.py")]) == 0
    ns = runpy.run_path(str(tmp_path / "c.py"))
    assert ns["dt"] == 0 and ns["closed_loop"].isctime()
    # A - B K of the unstable double pole: K = [2 + sqrt(5), sqrt(2 (2 + sqrt(5)) + 1)] (the ARE by hand)
    k1 = 2 + np.sqrt(5)
    np.testing.assert_allclose(ns["K"], [[k1, np.sqrt(2 * k1 + 1)]], rtol=1e-12)
    assert max(ns["closed_loop"].poles().real) < 0
    sw = tmp_path / "sw.json"
    assert main(["solve", str(PLANTS_DIR / "switched-double-integrator.toml"), "--out", str(sw), "-q"]) == 0
    capsys.readouterr()
    assert main(["export", str(sw), "--python", str(tmp_path / "s.py")]) == 2
    assert "only state feedback (lqr, place)" in capsys.readouterr().err and not (tmp_path / "s.py").exists()


def test_step_response_figures_of_a_first_and_a_second_order_loop():
    """Hand-checked: x' = -x from 1 (y = 1 - e^-t: settling ln 50, rise ln 9, no overshoot, peak
    input K x0 = 1), and the double integrator with K = [w^2, 2 zeta w] from (1, 0), whose
    1 - x is the standard second-order step: overshoot 100 exp(-pi zeta / sqrt(1 - zeta^2))."""
    from synth.analysis.response import initial_response_info

    (r,) = initial_response_info([[0.0]], [[1.0]], [[1.0]], [1.0])
    assert r.settling_time == pytest.approx(np.log(50.0), abs=5e-3)
    assert r.rise_time == pytest.approx(np.log(9.0), abs=5e-3)
    assert r.overshoot == 0.0 and r.peak_input == 1.0 and r.peak_input_time == 0.0
    w, zeta = 2.0, 0.5
    (r,) = initial_response_info([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[w * w, 2 * zeta * w]], [1.0, 0.0])
    assert r.overshoot == pytest.approx(100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), rel=1e-4)  # 16.30 %
    assert r.peak_input == pytest.approx(4.0) and r.state == 0
    # only displaced states are read; an unstable loop has no figures
    assert [i.state for i in initial_response_info(np.diag([-1.0, -2.0]), np.zeros((2, 1)), np.zeros((1, 2)),
                                                   [0.0, 3.0])] == [1]
    assert initial_response_info([[1.0]], [[1.0]], [[0.5]], [1.0]) == []


def test_verify_reports_step_response_figures_of_state_feedback(sampled_lqr, capsys):
    out, art = sampled_lqr
    # by hand: x[k+1] = (Ad - Bd K) x[k] from (1, 0); the last sample outside the 2 % band is k = 24
    Acl = np.array(art["discretization"]["Ad"]) - np.array(art["discretization"]["Bd"]) @ np.array(
        art["controller"]["gains"][0])
    xs = [np.array([1.0, 0.0])]
    for _ in range(70):
        xs.append(Acl @ xs[-1])
    outside = [k for k, x in enumerate(xs) if abs(x[0]) >= 0.02]
    assert (outside[-1] + 1) * 0.2 == pytest.approx(5.0)
    assert main(["verify", str(out)]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("step-response figures"))
    # at the samples of T = 0.2 s: the position is within 2 % of its start from the 25th sample on
    assert "position settling time [s]" in row and " info " in row
    assert "settling 5 s (2 % band), rise 1.8 s, overshoot past 0 3.44 % of x0, peak |u| 1.189" in row


@pytest.mark.parametrize("columns", [60, 100, 140])
def test_verify_fits_the_terminal_width(sampled_lqr, capsys, monkeypatch, columns):
    out, _ = sampled_lqr
    monkeypatch.setattr("synth.cli._stdout_is_terminal", lambda: True)  # as on a terminal of COLUMNS columns
    monkeypatch.setenv("COLUMNS", str(columns))
    assert main(["verify", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert max(len(line) for line in lines) <= columns
    assert any(line.startswith("12 passed, 0 failed") for line in lines[-2:])
    # no word of a detail is lost to the wrapping
    assert "overshoot past 0 3.44 % of x0" in " ".join(" ".join(lines).split())


def test_verify_into_a_pipe_keeps_one_line_per_row(sampled_lqr, capsys, monkeypatch):
    out, _ = sampled_lqr
    monkeypatch.setenv("COLUMNS", "60")  # not a terminal: COLUMNS does not change the format
    assert main(["verify", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3 + 13 + 1  # title, head, rule; 13 rows; the count
    assert max(len(line) for line in lines) > 140
    assert all(line.count("  ") >= 3 for line in lines[3:-1])  # every row has its columns


def test_sampled_lqr_is_matlab_lqrd(sampled_lqr):
    """docs/spec.md: a sampled lqr is lqrd(A, B, Q, R, N, Ts). The recipe, independently of synth:
    Van Loan's block exponential gives Ad, Bd and the sampled weights, then the discrete ARE with
    the cross term (scipy); dlqr with the continuous weights differs."""
    import scipy.linalg

    _, art = sampled_lqr
    A, B = np.array(art["model"]["A"]), np.array(art["model"]["B"])
    d = art["design"]
    Q, R, N = np.array(d["Q"]), np.array(d["R"]), np.array(d["N"])
    T = art["sampling_period"]
    n, m = B.shape
    W = np.block([[Q, N], [N.T, R]])
    F = np.zeros((n + m, n + m))
    F[:n, :n], F[:n, n:] = A, B
    # Van Loan: expm([[-F', W], [0, F]] T) = [[., G12], [0, G22]], Wd = G22' G12
    big = scipy.linalg.expm(np.block([[-F.T, W], [np.zeros_like(F), F]]) * T)
    G22 = big[n + m:, n + m:]
    Wd = G22.T @ big[:n + m, n + m:]
    Ad, Bd = G22[:n, :n], G22[:n, n:]
    Qd, Nd, Rd = Wd[:n, :n], Wd[:n, n:], Wd[n:, n:]
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Qd, Rd, s=Nd)
    K = np.linalg.solve(Rd + Bd.T @ P @ Bd, Bd.T @ P @ Ad + Nd.T)
    np.testing.assert_allclose(art["controller"]["gains"][0], K, rtol=1e-9)
    Pn = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R, s=N)
    naive = np.linalg.solve(R + Bd.T @ Pn @ Bd, Bd.T @ Pn @ Ad + N.T)
    assert np.max(np.abs(naive - K)) > 5e-3 * np.max(np.abs(K))  # 0.64 % here


def test_readme_and_spec_md_list_every_shipped_spec():
    """docs/spec.md's table of shipped specs is one table (a blank line split it), and it and the
    README's name every design spec in plants/ (the README left out the two switched plants)."""
    import re

    names = sorted(p.name for p in PLANTS_DIR.glob("*.toml"))
    spec_md = (ROOT / "docs" / "spec.md").read_text()
    section = spec_md.split("## Shipped specs", 1)[1].split("\n## ", 1)[0]
    table = [line for line in section.splitlines() if line.startswith("|")]
    first, last = section.index(table[0]), section.index(table[-1])
    assert "\n\n" not in section[first:last]
    readme = (ROOT / "README.md").read_text()
    for name in names:
        assert f"`{name}`" in "\n".join(table), name
        assert re.search(rf"`{re.escape(name)}`", readme), name


def test_verify_figures_keep_digits_that_decide_and_drop_rounding():
    """Issue 19: 1.0000014 must not print as 1 next to a limit of 1; a residual of 2.2502812e-16 is 2.25e-16
    (its last digits are rounding), as 2.309e-16 next to it."""
    from synth.cli import _figure

    assert _figure(1.0000014) == "1.0000014" and _figure(0.99999809) == "0.99999809"
    assert _figure(2.2502812e-16) == "2.25e-16" and _figure(2.309e-16) == "2.309e-16"
    assert _figure(1.234567) == "1.235"
