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
