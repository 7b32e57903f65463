"""lm-h2 through the spec, the artifact and ``synth verify``: the guarantee holds in
simulation on seeded random plants, and bad lm-h2 input is exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import PLANTS_DIR, matrix_toml

from synth import tolerances
from synth.artifact import build_artifact
from synth.cli import main
from synth.parallel import Execution
from synth.pipeline import solve_spec
from synth.spec import parse_spec
from synth.verify import verify_artifact


def _spec(A, B, outputs, x0, *, period=None, step=0.5, vmax=None, sim=""):
    text = f'name = "random-lm-h2"\n[plant]\nmodel = "linear"\nA = {matrix_toml(A)}\nB = {matrix_toml(B)}\n'
    if period is not None:
        text += f"[sampling]\nperiod = {period!r}\n"
    text += f'[design]\nmethod = "lm-h2"\nx0 = {list(map(float, x0))}\n'
    for E, F in outputs:
        text += f"[[design.outputs]]\nE = {matrix_toml(E)}\nF = {matrix_toml(F)}\n"
    text += f"[design.grid]\nstep = {step!r}\n" + (f"max = {vmax!r}\n" if vmax is not None else "")
    return text + sim


def _random(seed: int, n: int, modes: int):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 1.5 / max(abs(np.linalg.eigvals(A)))
    B = rng.standard_normal((n, 1))
    outs = []
    for _ in range(modes):
        E = np.vstack([rng.standard_normal((1, n)), np.zeros((1, n))])
        F = np.array([[0.0], [rng.uniform(0.2, 1.0)]])
        outs.append((E, F))
    return A, B, outs, rng.standard_normal(n)


@pytest.mark.parametrize(
    "seed, n, modes, period, step, vmax",
    [(1, 2, 2, 0.2, 0.5, None), (2, 3, 2, 0.3, 0.5, None), (3, 2, 3, 0.2, 1.0, None),
     (4, 2, 2, None, 1.0, 2.0), (5, 3, 2, None, 1.0, 2.0), (6, 2, 3, None, 2.0, 2.0)],
)
def test_random_plant_guarantee_holds_in_simulation(seed, n, modes, period, step, vmax):
    """Every verify check passes: LMI margins, P_i > 0, the guarantee below the best single mode,
    the simulated cost from x0 and from random initial states below min_i x' P_i x."""
    A, B, outs, x0 = _random(seed, n, modes)
    spec = parse_spec(_spec(A, B, outs, x0, period=period, step=step, vmax=vmax,
                            sim="[simulation]\nrandom_initial_states = 8\n"))
    solved = solve_spec(spec, execution=Execution(jobs=1))
    design = solved.design
    assert design.status == "optimal"
    assert design.guaranteed <= min(design.per_mode) * (1 + tolerances.SDP_COST)
    checks = verify_artifact(build_artifact(solved))
    failed = [c for c in checks if not c.passed]
    assert not failed, failed
    names = {c.name for c in checks}
    assert "linear plant: simulated cost <= guarantee" in names
    assert any(name.startswith("8 random x0") for name in names)
    # The figures behind the rows, for programs: the simulated cost is the row's ratio times the
    # guarantee, and the guarantee is the design's min_i x0'P_i x0.
    by = {c.name: c for c in checks}
    cost = by["linear plant: simulated cost <= guarantee"]
    assert cost.data["guaranteed"] == pytest.approx(design.guaranteed, rel=1e-12)
    assert cost.data["simulated_cost"] == pytest.approx(cost.value * design.guaranteed, rel=1e-12)
    run = by["linear plant: state converges"].data
    assert run["status"] == "converged" and run["switches"] >= 0
    assert cost.as_dict()["data"] == cost.data


LM_PLANT = '[plant]\nmodel = "linear"\nA = [[0.0, 1.0], [2.0, 0.0]]\nB = [[0.0], [1.0]]\n'
OUT_OK = '[[design.outputs]]\nE = [[1.0, 0.0], [0.0, 0.0]]\nF = [[0.0], [1.0]]\n'

LM_CASES = {
    "one output": (LM_PLANT + '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\nx0 = [1.0, 0.0]\n' + OUT_OK
                   + "[design.grid]\nstep = 0.5\n", "design.outputs: expected at least 2 outputs"),
    "E columns": (LM_PLANT + '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\nx0 = [1.0, 0.0]\n' + OUT_OK
                  + '[[design.outputs]]\nE = [[1.0, 0.0, 0.0]]\nF = [[1.0]]\n[design.grid]\nstep = 0.5\n',
                  "design.outputs[1].E: expected shape (1, 2) but found (1, 3)"),
    "F rows": (LM_PLANT + '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\nx0 = [1.0, 0.0]\n' + OUT_OK
               + '[[design.outputs]]\nE = [[1.0, 0.0]]\nF = [[1.0], [0.0]]\n[design.grid]\nstep = 0.5\n',
               "design.outputs[1].F: expected 1 rows (as E) but found 2"),
    "x0 length": (LM_PLANT + '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\nx0 = [1.0]\n' + OUT_OK * 2
                  + "[design.grid]\nstep = 0.5\n", "design.x0: expected length 2 but found 1"),
    "x0 zero": (LM_PLANT + '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\nx0 = [0.0, 0.0]\n' + OUT_OK * 2
                + "[design.grid]\nstep = 0.5\n", "design.x0: x0 must not be all zero"),
    "step above 1": (LM_PLANT + '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\nx0 = [1.0, 0.0]\n'
                     + OUT_OK * 2 + "[design.grid]\nstep = 1.5\n", "design.grid.step: expected a step in (0, 1]"),
    "step zero": (LM_PLANT + '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\nx0 = [1.0, 0.0]\n'
                  + OUT_OK * 2 + "[design.grid]\nstep = 0.0\n", "design.grid.step: expected a step in (0, 1]"),
    "continuous without max": (LM_PLANT + '[design]\nmethod = "lm-h2"\nx0 = [1.0, 0.0]\n' + OUT_OK * 2
                               + "[design.grid]\nstep = 0.5\n", "design.grid.max: missing key"),
    "cheap control": (LM_PLANT + '[design]\nmethod = "lm-h2"\nx0 = [1.0, 0.0]\n' + OUT_OK
                      + '[[design.outputs]]\nE = [[1.0, 0.0], [0.0, 1.0]]\nF = [[0.0], [0.0]]\n'
                      + "[design.grid]\nstep = 1.0\nmax = 2.0\n", "mode 2"),
    "missing grid": (LM_PLANT + '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\nx0 = [1.0, 0.0]\n'
                     + OUT_OK * 2, "design.grid: missing table"),
}


@pytest.mark.parametrize("case", sorted(LM_CASES))
def test_bad_lm_h2_input_exits_2(case, write_spec, tmp_path, capsys):
    text, expected = LM_CASES[case]
    spec = write_spec(text)
    out = tmp_path / "out.json"
    rc = main(["solve", str(spec), "--out", str(out), "--jobs", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and expected in err[0], err
    assert not out.exists()


def test_infeasible_grid_is_exit_1_with_the_grid(write_spec, tmp_path, capsys):
    """No feasible point (an unstable mode no input reaches): exit 1, status infeasible, grid kept."""
    text = ('[plant]\nmodel = "linear"\nA = [[1.5, 0.0], [0.0, 0.5]]\nB = [[0.0], [1.0]]\n'
            '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\nx0 = [1.0, 1.0]\n' + OUT_OK * 2
            + "[design.grid]\nstep = 0.5\n")
    spec = write_spec(text)
    out = tmp_path / "out.json"
    rc = main(["solve", str(spec), "--out", str(out), "--jobs", "1"])
    assert rc == 1
    art = json.loads(out.read_text())
    assert art["status"] == "infeasible" and art["controller"] is None
    assert len(art["grid"]["cost"]) == 3 and all(c is None for row in art["grid"]["cost"] for c in row)
    assert main(["verify", str(out)]) == 1
    assert "infeasible" in capsys.readouterr().out


def test_plot_command_draws_grid_and_trajectories(write_spec, tmp_path, capsys):
    """synth plot: Figure 8 (cost over the grid) and Figure 9 (switched vs single-mode) as PNGs."""
    A, B, outs, x0 = _random(1, 2, 2)
    spec = write_spec(_spec(A, B, outs, x0, period=0.2, step=0.5))
    art = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(art), "--jobs", "1", "-q"]) == 0
    grid, traj = tmp_path / "g.png", tmp_path / "t.png"
    assert main(["plot", str(art), "--grid", str(grid), "--trajectories", str(traj), "--t-final", "4"]) == 0
    for png in (grid, traj):
        assert png.read_bytes()[:4] == b"\x89PNG"
    out = capsys.readouterr().out
    assert "switched: cost" in out and "mode 2 own LQR: cost" in out
    assert main(["plot", str(art)]) == 2
    lqr_art = tmp_path / "l.json"
    lqr_spec = write_spec(LM_PLANT + '[design]\nmethod = "lqr"\nQ = [[1.0, 0.0], [0.0, 1.0]]\nR = [[1.0]]\n',
                          "l.toml")
    assert main(["solve", str(lqr_spec), "--out", str(lqr_art), "-q"]) == 0
    assert main(["plot", str(lqr_art), "--grid", str(grid)]) == 2
    assert "expected a switched design" in capsys.readouterr().err


# --- ordinary plants: a fresh artifact passes its own verify; verify re-derives what it claims -----


def _family(seed: int, n: int, modes: int, decades: float):
    """Unstable plants with conflicting outputs (expensive / cheap input) in coordinates scaled over
    ``2 decades`` (as tests/test_lm_h2.py's family)."""
    rng = np.random.default_rng([7, seed])
    A = rng.standard_normal((n, n))
    A -= (np.linalg.eigvals(A).real.max() - rng.uniform(0.1, 1.0)) * np.eye(n)
    B = rng.standard_normal((n, 1))
    d = 10 ** rng.uniform(-decades, decades, n)
    outs = []
    for k in range(modes):
        r = 10 ** rng.uniform(0, 1) if k % 2 == 0 else 10 ** rng.uniform(-1.5, -0.5)
        E = np.vstack([np.diag(10 ** rng.uniform(-1, 1, n)), np.zeros((1, n))]) / d
        outs.append((E, np.vstack([np.zeros((n, 1)), [[r]]])))
    return d[:, None] * A / d, d[:, None] * B, outs, d * rng.standard_normal(n)


@pytest.mark.parametrize("seed, n, modes, period, step, vmax, decades", [
    (11, 3, 2, 0.1, 0.5, None, 1.0), (12, 4, 2, 0.1, 0.5, None, 2.0), (13, 3, 3, 0.1, 1.0, None, 1.5),
    (14, 3, 2, None, 2.0, 4.0, 1.0), pytest.param(15, 5, 2, None, 2.0, 4.0, 2.0, marks=pytest.mark.slow),
])
def test_ordinary_plants_fresh_artifact_verifies(seed, n, modes, period, step, vmax, decades):
    """Issue 11 section 3: on unstable plants scaled over several decades every grid point is
    reported (feasible / infeasible / unresolved), the guarantee is at most the best single mode,
    and every verify row of the fresh artifact passes."""
    A, B, outs, x0 = _family(seed, n, modes, decades)
    spec = parse_spec(_spec(A, B, outs, x0, period=period, step=step, vmax=vmax,
                            sim="[simulation]\nrandom_initial_states = 4\nt_final = 30.0\n"))
    solved = solve_spec(spec, execution=Execution(jobs=1))
    d = solved.design
    assert d.status == "optimal"
    assert set(d.grid.status) <= {"feasible", "infeasible", "unresolved"}
    assert d.guaranteed <= min(c for c in d.per_mode if c is not None) * (1 + 1e-4)
    checks = verify_artifact(build_artifact(solved))
    assert [c for c in checks if not c.passed] == []


AIRCRAFT = '''name = "aircraft-pitch-h2"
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
max = 4.0
'''


def test_aircraft_pitch_fresh_artifact_passes_its_verify(write_spec, tmp_path, capsys):
    """Issue 10 section 6: the classic aircraft pitch model (slowest single-mode closed-loop pole
    near -0.12, ||A|| = 80), continuous time: synth verify passes on the fresh artifact, the row
    "switched guarantee <= best single mode" included (before: 1.000348, above 1 + 1e-4)."""
    out = tmp_path / "a.json"
    assert main(["solve", str(write_spec(AIRCRAFT)), "--out", str(out), "--jobs", "1", "-q"]) == 0
    art = json.loads(out.read_text())
    assert art["costs"]["guaranteed"] <= min(art["costs"]["per_mode"]) * (1 + 1e-5)
    assert art["extra"]["margin"] == pytest.approx(1e-6 * art["extra"]["margin_rate"])
    assert main(["verify", str(out)]) == 0
    assert "switched guarantee <= best single mode" in capsys.readouterr().out


def _solved_artifact(write_spec, tmp_path, name="a.json"):
    A, B, outs, x0 = _random(1, 2, 2)
    out = tmp_path / name
    assert main(["solve", str(write_spec(_spec(A, B, outs, x0, period=0.2, step=0.5))), "--out", str(out),
                 "--jobs", "1", "-q"]) == 0
    return out, json.loads(out.read_text())


@pytest.mark.parametrize("tamper, row", [
    (lambda a: a["controller"].__setitem__("gains", (np.array(a["controller"]["gains"]) * 1e298).tolist()),
     "closed loop simulated"),
    (lambda a: a["costs"].__setitem__("per_mode", [c * 0.99 for c in a["costs"]["per_mode"]]),
     "single-mode costs are the Riccati optima [seed 002 eqs. (78)-(79)]"),
    (lambda a: a["grid"]["cost"][2].__setitem__(1, a["grid"]["cost"][2][1] * 1.001),
     "grid points re-derived by coupled Riccati"),
    (lambda a: a["controller"].__setitem__("metzler", [[1.0, 0.0], [0.0, 1.0]]),
     "controller.metzler is the best of the grid points"),
])
def test_verify_rechecks_every_claim_and_never_raises(write_spec, tmp_path, capsys, tamper, row):
    """A tampered number fails its own row (exit 1), never a traceback: gains scaled by 1e298 (the
    LMI check used to raise LinAlgError), single-mode costs, a grid cost, the chosen Pi."""
    out, art = _solved_artifact(write_spec, tmp_path)
    assert main(["verify", str(out)]) == 0
    capsys.readouterr()
    tamper(art)
    out.write_text(json.dumps(art))
    assert main(["verify", str(out), "--json", str(tmp_path / "v.json")]) == 1
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    rows = {r["name"]: r for r in json.loads((tmp_path / "v.json").read_text())}
    assert rows[row]["passed"] is False


def test_sdp_evaluator_artifact_verifies(write_spec, tmp_path, capsys):
    """evaluator = "sdp" (the seed's route at every point): the artifact records it per point, its
    costs are certified upper bounds never below the Riccati infimum, and it passes its verify."""
    A, B, outs, x0 = _random(2, 3, 2)
    text = _spec(A, B, outs, x0, period=0.3, step=0.5).replace('method = "lm-h2"\n',
                                                               'method = "lm-h2"\nevaluator = "sdp"\n')
    out = tmp_path / "a.json"
    assert main(["solve", str(write_spec(text)), "--out", str(out), "--jobs", "1", "-q"]) == 0
    art = json.loads(out.read_text())
    assert art["design"]["evaluator"] == "sdp" and art["certificates"]["evaluator"] == "sdp"
    assert {e for row in art["grid"]["evaluator"] for e in row} == {"sdp"}
    assert main(["verify", str(out)]) == 0
    assert "grid points re-derived by coupled Riccati" in capsys.readouterr().out


@pytest.mark.slow  # a fresh interpreter per case (2.8 s)
def test_a_riccati_design_imports_no_cvxpy_unless_cross_checked(tmp_path):
    """The SDP stack (cvxpy, and scipy.stats through it: half a second of a command's start) is
    imported only by what solves SDPs: a Riccati design of the shipped IP02 spec does without it,
    and records the cross-check as not run; ``[design] cross_check = true`` runs it."""
    import subprocess
    import sys

    code = ("import json, sys; from synth.cli import main; "
            "rc = main(['solve', sys.argv[1], '--out', sys.argv[2], '-q']); "
            "print(json.dumps([rc, 'cvxpy' in sys.modules, "
            "json.load(open(sys.argv[2]))['certificates']['cross_check']['status']]))")
    spec = tmp_path / "s.toml"
    text = (PLANTS_DIR / "ip02-networked-h2.toml").read_text().replace("step = 0.1", "step = 0.5")
    for extra, expected in (("", [0, False, "not run"]), ("cross_check = true\n", [0, True, "optimal"])):
        spec.write_text(text.replace('method = "lm-h2"\n', 'method = "lm-h2"\n' + extra, 1))
        out = subprocess.run([sys.executable, "-c", code, str(spec), str(tmp_path / "a.json")],
                             capture_output=True, text=True, check=True).stdout
        assert json.loads(out.strip().splitlines()[-1]) == expected
