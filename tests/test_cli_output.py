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
    assert lam[0] == pytest.approx(0.82936 - 0.13585j, abs=1e-5) and lam[1] == pytest.approx(0.82936 + 0.13585j, abs=1e-5)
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
