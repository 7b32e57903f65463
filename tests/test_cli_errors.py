"""Every user error is exit code 2 with one line on stderr, no traceback and no artifact."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from synth.cli import main

GOOD_PLANT = """
[plant]
model = "linear"
A = [[0.0, 1.0], [2.0, 0.0]]
B = [[0.0], [1.0]]
"""
GOOD_LQR = """
[design]
method = "lqr"
Q = [[1.0, 0.0], [0.0, 1.0]]
R = [[1.0]]
"""

CASES = {
    "malformed TOML": ("[plant\nmodel = 'linear'", "malformed TOML"),
    "unknown top-level key": ("nmae = 'x'\n" + GOOD_PLANT + GOOD_LQR, "nmae: unknown key (did you mean 'name'?)"),
    "unknown design key": (GOOD_PLANT + GOOD_LQR + "Qq = 1\n", "design.Qq: unknown key"),
    "unknown plant key": (GOOD_PLANT + "AA = 1\n" + GOOD_LQR, "plant.AA: unknown key"),
    "missing design": (GOOD_PLANT, "design: missing the [design] table"),
    "missing R": (GOOD_PLANT + "[design]\nmethod = 'lqr'\nQ = [[1.0, 0.0], [0.0, 1.0]]\n", "design.R: missing key"),
    "missing B": ("[plant]\nmodel = 'linear'\nA = [[0.0]]\n" + GOOD_LQR, "plant.B: missing key"),
    "non-square A": ("[plant]\nmodel = 'linear'\nA = [[0.0, 1.0, 0.0], [2.0, 0.0, 0.0]]\nB = [[0.0], [1.0]]\n"
                     + GOOD_LQR, "plant.A: expected a square matrix but found shape (2, 3)"),
    "B rows": ("[plant]\nmodel = 'linear'\nA = [[0.0, 1.0], [2.0, 0.0]]\nB = [[0.0], [1.0], [1.0]]\n" + GOOD_LQR,
               "plant.B: expected shape (2, 1) but found (3, 1)"),
    "Q size": (GOOD_PLANT + "[design]\nmethod = 'lqr'\nQ = [[1.0]]\nR = [[1.0]]\n",
               "design.Q: expected shape (2, 2) but found (1, 1)"),
    "R size": (GOOD_PLANT + "[design]\nmethod = 'lqr'\nQ = [[1.0, 0.0], [0.0, 1.0]]\nR = [[1.0, 0.0], [0.0, 1.0]]\n",
               "design.R: expected shape (1, 1) but found (2, 2)"),
    "N size": (GOOD_PLANT + GOOD_LQR + "N = [[1.0, 0.0]]\n", "design.N: expected shape (2, 1) but found (1, 2)"),
    "NaN entry": ("[plant]\nmodel = 'linear'\nA = [[0.0, nan], [2.0, 0.0]]\nB = [[0.0], [1.0]]\n" + GOOD_LQR,
                  "plant.A: entries must be finite numbers, found nan at row 0, column 1"),
    "infinite entry": (GOOD_PLANT + "[design]\nmethod = 'lqr'\nQ = [[inf, 0.0], [0.0, 1.0]]\nR = [[1.0]]\n",
                       "design.Q: entries must be finite"),
    "zero period": (GOOD_PLANT + "[sampling]\nperiod = 0.0\n" + GOOD_LQR,
                    "sampling.period: expected a sampling period > 0 seconds, found 0.0"),
    "negative period": (GOOD_PLANT + "[sampling]\nperiod = -0.1\n" + GOOD_LQR, "sampling.period: expected"),
    "indefinite Q": (GOOD_PLANT + "[design]\nmethod = 'lqr'\nQ = [[1.0, 0.0], [0.0, -1.0]]\nR = [[1.0]]\n",
                     "design.Q: must be positive semidefinite, found eigenvalue -1"),
    "asymmetric Q": (GOOD_PLANT + "[design]\nmethod = 'lqr'\nQ = [[1.0, 0.5], [0.0, 1.0]]\nR = [[1.0]]\n",
                     "design.Q: must be symmetric"),
    "R not positive definite": (GOOD_PLANT + "[design]\nmethod = 'lqr'\nQ = [[1.0, 0.0], [0.0, 1.0]]\nR = [[0.0]]\n",
                                "design.R: must be positive definite, found smallest eigenvalue 0"),
    "poles not conjugate": (GOOD_PLANT + "[design]\nmethod = 'place'\npoles = [[-1.0, 1.0], [-1.0, 2.0]]\n",
                            "design.poles: pole -1+1j has no conjugate -1-1j in the list"),
    "pole count": (GOOD_PLANT + "[design]\nmethod = 'place'\npoles = [[-1.0, 0.0]]\n",
                   "design.poles: expected 2 poles (one per state) but found 1"),
    "unknown model": ("[plant]\nmodel = 'cartpol'\n" + GOOD_LQR,
                      "plant.model: unknown value 'cartpol' (did you mean 'cartpole'?)"),
    "unknown method": (GOOD_PLANT + "[design]\nmethod = 'lqg'\n", "design.method: unknown value 'lqg'"),
    "unknown param set": ("[plant]\nmodel = 'cartpole'\nparam_set = 'nope'\n" + GOOD_LQR,
                          "plant.param_set: unknown parameter set 'nope' for model 'cartpole'"),
    "unknown parameter": ("[plant]\nmodel = 'cartpole'\n[plant.params]\nMq = 1.0\n" + GOOD_LQR,
                          "plant.params.Mq: unknown parameter 'Mq'"),
    "matrices for a built-in": ("[plant]\nmodel = 'furuta'\nA = [[0.0]]\n" + GOOD_LQR,
                                "plant.A: a built-in model builds"),
    "not stabilizable": ("[plant]\nmodel = 'linear'\nA = [[2.0, 0.0], [0.0, -1.0]]\nB = [[0.0], [1.0]]\n" + GOOD_LQR,
                         "plant: the plant is not stabilizable: eigenvalue 2 (Re(s) >= 0) is uncontrollable"),
    "wrong x0 length": (GOOD_PLANT + GOOD_LQR + "x0 = [1.0]\n", "design.x0: expected length 2 but found 1"),
    "string where number": (GOOD_PLANT + "[sampling]\nperiod = 'fast'\n" + GOOD_LQR,
                            "sampling.period: expected a number, found str"),
    "pid without sampling": ("[plant]\nmodel = 'reaction_wheel'\n[design]\nmethod = 'pid'\n",
                             "sampling.period: method 'pid' is a discrete-time law: it needs [sampling] period"),
    "pid gain typo": ("[plant]\nmodel = 'reaction_wheel'\n[sampling]\nperiod = 0.01\n[design]\nmethod = 'pid'\n"
                      "[design.pendulum]\nKp = 1.0\nKi = 0.0\nKdd = 1.0\n[design.wheel]\nKp = 1.0\n",
                      "design.pendulum.Kdd: unknown key (did you mean 'Kd'?)"),
    "pid negative filter": ("[plant]\nmodel = 'reaction_wheel'\n[sampling]\nperiod = 0.01\n[design]\nmethod = 'pid'\n"
                            "filter_time = -0.05\n[design.pendulum]\nKp = 1.0\nKi = 0.0\nKd = 0.0\n"
                            "[design.wheel]\nKp = 1.0\nKi = 0.0\nKd = 0.0\n",
                            "design.filter_time"),
    "sida gains violating (5.34)": ("[plant]\nmodel = 'furuta'\n[design]\nmethod = 'sida-pbc'\nk_e = 1.0\n"
                                    "k_a = 3.0\nK_k = 3.0\nk_u = -700.0\nK_p = 10.0\nK_I = 10.0\n", "design.k_u"),
    "sida with sampling": ("[plant]\nmodel = 'furuta'\n[sampling]\nperiod = 0.01\n[design]\nmethod = 'sida-pbc'\n",
                           "sampling: method 'sida-pbc' is a continuous-time law"),
    "sida on another plant": ("[plant]\nmodel = 'cartpole'\n[design]\nmethod = 'sida-pbc'\n", "plant.model"),
    "analysis typo": ("[plant]\nmodel = 'furuta'\n[design]\nmethod = 'sida-pbc'\n[analysis]\ntheta_max_deg = 40.0\n",
                      "analysis.theta_max_deg: unknown key"),
    "flat matrix": ("[plant]\nmodel = 'linear'\nA = [0.0, 1.0]\nB = [[0.0], [1.0]]\n" + GOOD_LQR,
                    "plant.A: expected a matrix (a list of rows)"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_spec_exits_2(case, write_spec, tmp_path, capsys):
    text, expected = CASES[case]
    spec = write_spec(text)
    out = tmp_path / "out.json"
    rc = main(["solve", str(spec), "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert str(spec) in lines[0]
    assert expected in lines[0], lines[0]
    assert captured.out == ""
    assert not out.exists()
    assert list(tmp_path.glob("*.tmp")) == []


def test_missing_spec_file(tmp_path, capsys):
    rc = main(["solve", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "a.json")])
    assert rc == 2
    assert "cannot read the spec file" in capsys.readouterr().err


def test_output_folder_missing(write_spec, tmp_path, capsys):
    spec = write_spec(GOOD_PLANT + GOOD_LQR)
    rc = main(["solve", str(spec), "--out", str(tmp_path / "no" / "such" / "a.json")])
    assert rc == 2
    assert "--out" in capsys.readouterr().err


def test_console_script_prints_no_traceback(write_spec, tmp_path):
    """The installed entry point (run as a module) maps errors to exit 2 without a traceback."""
    spec = write_spec(GOOD_PLANT + "[design]\nmethod = 'lqr'\nQ = [[1.0, 0.0], [0.0, -1.0]]\nR = [[1.0]]\n")
    out = tmp_path / "a.json"
    p = subprocess.run([sys.executable, "-m", "synth", "solve", str(spec), "--out", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_bad_command_line_is_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["solve"])
    assert exc.value.code == 2


@pytest.mark.parametrize(
    "content, expected",
    [
        ("not json", "not valid JSON"),
        ('{"schema": "other/9"}', "expected schema 'synth-artifact/1'"),
        ('[1, 2]', "expected a JSON object"),
        ('{"schema": "synth-artifact/1", "x": NaN}', "NaN"),
    ],
)
def test_unreadable_artifact_exits_2(content, expected, tmp_path, capsys):
    art = tmp_path / "a.json"
    art.write_text(content)
    rc = main(["verify", str(art)])
    err = capsys.readouterr().err
    assert rc == 2
    assert expected in err


def test_artifact_missing_key_exits_2(write_spec, tmp_path, capsys):
    spec = write_spec(GOOD_PLANT + GOOD_LQR)
    out = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(out), "--quiet"]) == 0
    art = json.loads(out.read_text())
    del art["model"]["B"]
    out.write_text(json.dumps(art))
    rc = main(["verify", str(out)])
    assert rc == 2
    assert "model.B" in capsys.readouterr().err


def test_verify_json_folder_missing_exits_2_before_verifying(write_spec, tmp_path, capsys):
    spec = write_spec(GOOD_PLANT + GOOD_LQR)
    out = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    rc = main(["verify", str(out), "--json", str(tmp_path / "no" / "checks.json")])
    captured = capsys.readouterr()
    assert rc == 2
    assert "--json" in captured.err and "does not exist" in captured.err
    assert captured.out == ""  # refused before any check ran
    # and to an existing folder: every row of the table, as JSON, atomically written
    rc = main(["verify", str(out), "--json", str(tmp_path / "checks.json")])
    rows = json.loads((tmp_path / "checks.json").read_text())
    assert rc == 0 and rows and all(r["passed"] for r in rows)
    assert {"name", "value", "limit", "passed", "detail"} <= set(rows[0])


def test_models_shows_one_plant_s_parameters_with_units_and_sources(capsys):
    """Issue 19: `synth models cartpole` lists the states with units and every parameter of both sets
    (seed 002 Tables 1 and 4) with its unit and source; an unknown name is one line, exit 2."""
    assert main(["models", "cartpole"]) == 0
    out = capsys.readouterr().out
    assert "cart position [m]" in out and "motor voltage [V]" in out
    line = next(li for li in out.splitlines() if li.strip().startswith("A_eq"))
    assert "1.0717" in line and "1.2923" in line and "[N / V]" in line and "Table 4" in line
    assert main(["models", "pendulum"]) == 2
    assert "cartpole, furuta, reaction_wheel" in capsys.readouterr().err


def test_models_linear_describes_the_plain_plant_and_a_misspelled_method_is_named(tmp_path, capsys):
    """Newcomer pass (issue 19): `synth models` lists `linear`, so `synth models linear` describes it
    rather than calling it unknown; a [design] without `method` but with a near miss names the miss."""
    assert main(["models", "linear"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("linear: ") and "A (n x n) and B (n x m)" in out and "state_names" in out
    spec = tmp_path / "m.toml"
    spec.write_text('name = "x"\n[plant]\nmodel = "cartpole"\n[design]\nmethd = "lqr"\n')
    assert main(["solve", str(spec), "--out", str(tmp_path / "m.json")]) == 2
    err = capsys.readouterr().err
    assert "design.method: missing key" in err and "found 'methd': did you mean 'method'?" in err
