"""lm-h2 on switched plants (``model = "switched"``: one ``(A_i, B_i)`` per mode, continuous, sampled
or given in discrete time), and on switched plants without input, stabilized by the switching rule
alone (Geromel and Colaneri 2006, docs/references.md): the spec reproduces the Python API, two
hand-computable switching-only cases, properties on seeded random switched plants, and bad input."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from conftest import PLANTS_DIR, matrix_toml

from synth.artifact import build_artifact, write_artifact
from synth.checks.rebuild import rebuild
from synth.checks.switched import closed_loop_rows
from synth.cli import main
from synth.linear import SwitchedModel
from synth.parallel import Execution
from synth.pipeline import solve_spec
from synth.sampling import QuadraticCost
from synth.schema import validate_artifact
from synth.simulate import simulate_discrete, simulate_fast_hold
from synth.spec import parse_spec
from synth.synthesis import grid as gridmod
from synth.synthesis.lm_h2 import lm_h2, problem_data
from synth.verify import verify_artifact

#: Two modes with inputs (each unstable), and conflicting outputs.
A1 = np.array([[0.0, 1.0], [2.0, -1.0]])
A2 = np.array([[0.0, 1.0], [-1.0, 0.5]])
B1 = np.array([[0.0], [1.0]])
B2 = np.array([[1.0], [0.0]])
OUTS = [(np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])),
        (np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [0.5]]))]
X0 = np.array([1.0, 0.0])


def _spec(As, Bs, outputs, x0, *, discrete=False, period=None, grid="step = 0.25\n", sim=""):
    text = f'name = "switched"\n[plant]\nmodel = "switched"\n{"discrete = true" if discrete else ""}\n'
    for i, A in enumerate(As):
        text += f"[[plant.modes]]\nA = {matrix_toml(A)}\n" + ("" if Bs is None else f"B = {matrix_toml(Bs[i])}\n")
    if period is not None:
        text += f"[sampling]\nperiod = {period!r}\n"
    text += f'[design]\nmethod = "lm-h2"\nx0 = {list(map(float, x0))}\n'
    for E, F in outputs:
        text += f"[[design.outputs]]\nE = {matrix_toml(E)}\n" + ("" if F is None else f"F = {matrix_toml(F)}\n")
    return text + "[design.grid]\n" + grid + sim


def _solve_cli(tmp_path, text, name="s"):
    spec = tmp_path / f"{name}.toml"
    spec.write_text(text)
    out = tmp_path / f"{name}.json"
    rc = main(["solve", str(spec), "--out", str(out), "--jobs", "1", "--quiet"])
    return rc, out


# --- (a) the spec reproduces the Python API ---------------------------------------------------------


@pytest.mark.parametrize("case", ["continuous", "sampled", "discrete"])
def test_spec_reproduces_the_python_api(case):
    """The same design through the spec (and its artifact) and through ``lm_h2``: gains, P_i, the
    guarantee, the single-mode costs and every grid cost to 1e-10."""
    discrete, period = case == "discrete", 0.1 if case == "sampled" else None
    grid = "step = 1.0\nmax = 4.0\n" if case == "continuous" else "step = 0.25\n"
    solved = solve_spec(parse_spec(_spec((A1, A2), (B1, B2), OUTS, X0, discrete=discrete, period=period,
                                         grid=grid)), execution=Execution(jobs=1))
    art = json.loads(json.dumps(build_artifact(solved)))
    model = SwitchedModel((A1, A2), (B1, B2), period=1.0 if discrete else None)
    api = lm_h2(model, OUTS, X0, period=period, step=1.0 if case == "continuous" else 0.25,
                max=4.0 if case == "continuous" else None, execution=Execution(jobs=1))
    assert api.status == solved.design.status == art["status"] == "optimal"
    for spec_K, art_K, K in zip(solved.design.controller.gains, art["controller"]["gains"], api.controller.gains):
        np.testing.assert_allclose(spec_K, K, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(art_K, K, rtol=1e-10, atol=1e-12)
    for art_P, P in zip(art["controller"]["lyapunov"], api.controller.lyapunov):
        np.testing.assert_allclose(art_P, P, rtol=1e-10, atol=1e-12)
    assert art["costs"]["guaranteed"] == pytest.approx(api.guaranteed, rel=1e-10)
    assert art["costs"]["per_mode"] == pytest.approx(list(api.per_mode), rel=1e-10)
    np.testing.assert_allclose(np.array(art["grid"]["cost"], float).ravel(), api.grid.costs, rtol=1e-10)
    np.testing.assert_allclose(art["controller"]["metzler"], api.metzler, atol=0)
    # each mode with its own plant in the artifact, mode 1 also in model.A, model.B
    assert [m["A"] for m in art["model"]["modes"]] == [A1.tolist(), A2.tolist()]
    assert art["model"]["A"] == A1.tolist() and art["model"]["B"] == B1.tolist()
    if case == "sampled":
        np.testing.assert_allclose(art["discretization"]["modes"][1]["Ad"], api.design_model.A[1], rtol=1e-14)
        assert art["discretization"]["Ad"] == art["discretization"]["modes"][0]["Ad"]
    key = "closed_loop_spectral_abscissa" if case == "continuous" else "closed_loop_spectral_radius"
    assert art["certificates"][key] == pytest.approx(list(api.closed_loop), rel=1e-12)
    assert art["certificates"]["stable_alone"] == list(api.stable_alone)


# --- (b) hand-computable switching-only cases -------------------------------------------------------

#: Discrete time, each mode unstable alone (spectral radius 2), E_1 = E_2 = I, x0 = [1, 1].  At the
#: cyclic Pi = [[0, 1], [1, 0]] the coupled Lyapunov equations P_1 = A_1'P_2A_1 + I,
#: P_2 = A_2'P_1A_2 + I are diagonal: P_1 = diag(20/3, 17/12), P_2 = diag(17/12, 20/3), cost 97/12.
HAND_A = (np.diag([2.0, 0.25]), np.diag([0.25, 2.0]))
HAND = _spec(HAND_A, None, [(np.eye(2), None)] * 2, [1.0, 1.0], discrete=True, grid="step = 0.1\n")


def test_switching_only_discrete_hand_case(tmp_path, capsys):
    rc, out = _solve_cli(tmp_path, HAND)
    assert rc == 0
    art = json.loads(out.read_text())
    grid = art["grid"]
    assert grid["p"][0] == 0.0 and grid["q"][0] == 0.0
    # (p, q) = (0, 0) is the cyclic Pi; the margin raises the cost by a relative O(1e-6)
    c00 = grid["cost"][0][0]
    assert 0 < c00 / (97 / 12) - 1 < 1e-5
    finite = [c for row in grid["cost"] for c in row if c is not None]
    assert art["costs"]["guaranteed"] == pytest.approx(min(finite), rel=1e-12) == c00
    np.testing.assert_allclose(art["controller"]["metzler"], [[0.0, 1.0], [1.0, 0.0]])
    np.testing.assert_allclose(art["controller"]["lyapunov"][0], np.diag([20 / 3, 17 / 12]), rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(art["controller"]["lyapunov"][1], np.diag([17 / 12, 20 / 3]), rtol=1e-5, atol=1e-9)
    assert art["controller"]["gains"] == [[], []] and art["model"]["B"] == [[], []]
    assert art["design"]["outputs"][0]["F"] == [[], []]
    assert art["costs"]["per_mode"] == [None, None]                     # neither mode is stable alone
    assert art["certificates"]["closed_loop_spectral_radius"] == [2.0, 2.0]
    assert art["certificates"]["stable_alone"] == [False, False]
    # the argmin rule from x0: the simulated cost stays below the guarantee (here it is 97/12 itself)
    rb = rebuild(art)
    tr = simulate_discrete(rb.model, rb.controller, rb.x0, steps=60, cost=list(rb.sampled_costs))
    assert tr.status == "converged" and tr.cost <= art["costs"]["guaranteed"]
    assert tr.cost == pytest.approx(97 / 12, rel=1e-9)
    assert main(["verify", str(out)]) == 0
    text = capsys.readouterr().out
    assert "mode 2 alone: closed-loop spectral radius as stored, unstable [K_2 of (75)]" in text


def test_switching_only_continuous_hand_case(tmp_path):
    """A_1 = diag(1, -3), A_2 = diag(-3, 1) (each unstable alone), E_i = I, x0 = [1, 1].  At
    Pi = [[-l, l], [l, -l]] the coupled Lyapunov equations A_i'P_i + P_iA_i + sum_j pi_ji P_j + I = 0
    give P_1 = diag(a, b), P_2 = diag(b, a) with (2 - l) a + l b = -1, l a - (6 + l) b = -1, so the
    cost is a + b = (l + 1) / (l - 3) for l > 3: 5 at l = 4, 7/3 at 6, 9/5 at 8."""
    text = _spec((np.diag([1.0, -3.0]), np.diag([-3.0, 1.0])), None, [(np.eye(2), None)] * 2, [1.0, 1.0],
                 grid="step = 2.0\nmax = 8.0\n")
    rc, out = _solve_cli(tmp_path, text)
    assert rc == 0
    art = json.loads(out.read_text())
    cost = art["grid"]["cost"]
    for a, lam in ((2, 4.0), (3, 6.0), (4, 8.0)):
        assert art["grid"]["p"][a] == art["grid"]["q"][a] == lam
        assert 0 < cost[a][a] / ((lam + 1) / (lam - 3)) - 1 < 1e-4
    assert all(c is None for c in cost[0] + cost[1])          # no rate below 3 leaves mode 1 soon enough
    assert art["costs"]["guaranteed"] == min(c for row in cost for c in row if c is not None) == cost[4][4]
    assert art["certificates"]["closed_loop_spectral_abscissa"] == [1.0, 1.0]
    rb = rebuild(art)
    cost = [QuadraticCost.from_output(np.eye(2), np.zeros((2, 0)))] * 2
    tr = simulate_fast_hold(rb.model, rb.controller, rb.x0, t_final=10.0, hold=1e-3, cost=cost)
    # sliding along x1 = x2 the loop follows the averaged dynamics -I: cost integral 2 e^{-2t} = 1
    assert tr.status == "converged" and tr.cost <= art["costs"]["guaranteed"]
    assert tr.cost == pytest.approx(1.0, rel=1e-2)
    assert main(["verify", str(out)]) == 0


# --- (c) properties on seeded random switched plants -------------------------------------------------


def _random_switched(seed: int, *, kind: str, m: int):
    """Two random modes; without input (m = 0) each is ``M +- D`` around a stable ``M`` (a stable
    average), which the switching rule can often exploit although both may be unstable alone."""
    rng = np.random.default_rng(seed)
    n = 2
    As = []
    if m == 0:
        M = rng.standard_normal((n, n))
        M = M / np.abs(np.linalg.eigvals(M)).max() * 0.5
        M = M if kind == "discrete" else M - 1.0 * np.eye(n)
        D = rng.standard_normal((n, n)) * (0.6 if kind == "discrete" else 2.0)
        As = [M + D, M - D]
    for _ in range(2 if m else 0):
        A = rng.standard_normal((n, n))
        A = A / max(1.0, np.abs(np.linalg.eigvals(A)).max()) * rng.uniform(0.5, 1.5)
        As.append(np.eye(n) + 0.3 * A if kind == "discrete" else A)
    Bs = [rng.standard_normal((n, m)) for _ in range(2)] if m else None
    outs = [(rng.standard_normal((n, n)), rng.standard_normal((n, m)) if m else None) for _ in range(2)]
    return As, Bs, outs, rng.standard_normal(n)


@pytest.mark.parametrize("seed", range(12))
def test_decoupled_point_reproduces_the_best_single_mode(seed):
    """At Pi = I (discrete) / Pi = 0 (continuous) the modes decouple into their own single-mode H2
    problems, each with its own plant: the point's cost is the best single-mode cost within 1e-4."""
    kind = ("continuous", "sampled", "discrete")[seed % 3]
    As, Bs, outs, x0 = _random_switched(seed, kind=kind, m=1)
    model = SwitchedModel(As, Bs, period=1.0 if kind == "discrete" else None)
    pd = problem_data(model, outs, x0, period=0.1 if kind == "sampled" else None)
    assert all(c is not None for c in pd.per_mode)
    Pi = np.eye(2) if kind != "continuous" else np.zeros((2, 2))
    ev = gridmod.evaluate_point(pd.data, "compact", "riccati", Pi)
    assert ev.status == "feasible", ev.detail
    assert ev.cost == pytest.approx(min(pd.per_mode), rel=1e-4)
    assert ev.cost >= min(pd.per_mode) * (1 - 1e-12)


RANDOM_CASES = [(s, kind, m) for s, (kind, m) in enumerate(
    [("continuous", 1), ("sampled", 1), ("discrete", 1), ("continuous", 0), ("sampled", 0), ("discrete", 0)])]


def _random_artifact_passes_verify(seed, kind, m):
    As, Bs, outs, x0 = _random_switched(100 + seed, kind=kind, m=m)
    grid = "step = 1.0\nmax = 4.0\n" if kind == "continuous" else "step = 0.25\n"
    spec = parse_spec(_spec(As, Bs, outs, x0, discrete=kind == "discrete", period=0.5 if kind == "sampled" else None,
                            grid=grid, sim="[simulation]\nrandom_initial_states = 6\n"))
    solved = solve_spec(spec, execution=Execution(jobs=1))
    art = json.loads(json.dumps(build_artifact(solved)))
    validate_artifact(art)
    if art["status"] == "infeasible":       # a switching-only plant no rule stabilizes: nothing to verify
        assert m == 0 and art["controller"] is None
        return art
    failed = [c for c in verify_artifact(art) if not c.passed]
    assert not failed, failed
    return art


def test_fresh_random_switched_artifact_passes_its_verify():
    """A sampled switched plant with input (the continuous and discrete ones, and those without input,
    are in the slow tier; the hand cases above verify switching-only artifacts of both time bases)."""
    _random_artifact_passes_verify(*RANDOM_CASES[1])


@pytest.mark.slow
@pytest.mark.parametrize("seed, kind, m", [RANDOM_CASES[0]] + RANDOM_CASES[2:]
                         + [(s, ("continuous", "sampled", "discrete")[s % 3], s % 2) for s in range(6, 12)])
def test_fresh_random_switched_artifact_passes_its_verify_slow(seed, kind, m):
    _random_artifact_passes_verify(seed, kind, m)


@pytest.mark.parametrize("formulation", ["compact", pytest.param("printed", marks=pytest.mark.slow)])
def test_sdp_evaluator_without_input(formulation):
    """The SDPs without Y (m = 0) give the coupled Lyapunov infimum of the hand case."""
    model = SwitchedModel(HAND_A, None, period=1.0)
    d = lm_h2(model, [(np.eye(2), None)] * 2, np.ones(2), period=None, step=1.0, evaluator="sdp",
              formulation=formulation, execution=Execution(jobs=1))
    assert d.status == "optimal" and d.guaranteed == pytest.approx(97 / 12, rel=1e-4)
    assert all(K.shape == (0, 2) for K in d.controller.gains) and d.check.passed


def test_every_lm_h2_artifact_states_each_mode_alone(tmp_path):
    """The closed-loop spectral radius of each mode alone also on a common plant; tampering with it
    (or with stable_alone) fails its verify row."""
    text = ('name = "common"\n[plant]\nmodel = "linear"\nA = [[0.0, 1.0], [2.0, 0.0]]\nB = [[0.0], [1.0]]\n'
            '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\nx0 = [1.0, 0.0]\n'
            '[[design.outputs]]\nE = [[1.0, 0.0], [0.0, 0.0]]\nF = [[0.0], [1.0]]\n'
            '[[design.outputs]]\nE = [[0.0, 1.0], [0.0, 0.0]]\nF = [[0.0], [0.3]]\n'
            '[design.grid]\nstep = 0.5\n')
    art = build_artifact(solve_spec(parse_spec(text), execution=Execution(jobs=1)))
    radius = art["certificates"]["closed_loop_spectral_radius"]
    d = art["discretization"]
    for i, K in enumerate(art["controller"]["gains"]):
        ev = np.linalg.eigvals(np.array(d["Ad"]) - np.array(d["Bd"]) @ np.array(K))
        assert radius[i] == pytest.approx(np.abs(ev).max(), rel=1e-12)
    assert art["certificates"]["stable_alone"] == [r < 1 for r in radius]
    assert all(c.passed for c in closed_loop_rows(rebuild(art)))
    for mutate in (lambda a: a["certificates"]["closed_loop_spectral_radius"].__setitem__(0, radius[0] * 1.01),
                   lambda a: a["certificates"]["stable_alone"].__setitem__(
                       1, not a["certificates"]["stable_alone"][1])):
        bad = copy.deepcopy(art)
        mutate(bad)
        failed = [c.name for c in closed_loop_rows(rebuild(bad)) if not c.passed]
        assert len(failed) == 1 and "alone: closed-loop spectral radius as stored" in failed[0], failed
    write_artifact(art, tmp_path / "a.json")  # validates against the schema


# --- (d) bad input ---------------------------------------------------------------------------------

BAD = {
    "mode sizes differ": (_spec((np.eye(2), np.eye(3)), None, [(np.eye(2), None)] * 2, [1.0, 1.0]),
                          "plant.modes[1].A", "every mode has the same state"),
    "outputs count differs": (_spec(HAND_A, None, [(np.eye(2), None)] * 3, [1.0, 1.0], discrete=True),
                              "design.outputs", "one [[design.outputs]] table per mode of the switched plant: 2"),
    "F without input": (_spec(HAND_A, None, [(np.eye(2), None), (np.eye(2), np.zeros((2, 1)))], [1.0, 1.0],
                              discrete=True), "design.outputs[1].F", "remove F"),
    "F missing with input": (_spec((A1, A2), (B1, B2), [OUTS[0], (OUTS[1][0], None)], X0, discrete=True),
                             "design.outputs[1].F", "each output needs E and F"),
    "discrete with sampling": (_spec(HAND_A, None, [(np.eye(2), None)] * 2, [1.0, 1.0], discrete=True, period=0.1),
                               "sampling", "remove [sampling]"),
    "F of the wrong width": (_spec((A1, A2), (B1, B2), [OUTS[0], (OUTS[1][0], np.zeros((2, 2)))], X0,
                                   discrete=True), "design.outputs[1].F", "expected shape (2, 1)"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_switched_input_exits_2_naming_the_key(case, tmp_path, capsys):
    text, key, fragment = BAD[case]
    rc, out = _solve_cli(tmp_path, text)
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f": {key}: " in err[0] and fragment in err[0], err
    assert not out.exists()


# --- the other commands on a switched artifact ----------------------------------------------------


def test_simulate_steps_a_switched_plant(tmp_path, capsys):
    """``synth simulate`` runs each mode with its own plant (here stepped as given), without input."""
    rc, out = _solve_cli(tmp_path, HAND)
    assert rc == 0
    csv = tmp_path / "run.csv"
    assert main(["simulate", str(out), "--csv", str(csv)]) == 0
    text = capsys.readouterr().out
    assert "discrete-time switched model" in text and "converged" in text and "no input" in text
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert set(data[:6, -1]) == {1.0, 2.0}          # the modes alternate (counted from 1)


@pytest.mark.slow
def test_plot_draws_a_switched_artifact(tmp_path, capsys):
    """``synth plot --grid --trajectories`` on switched plants: without single-mode costs (switching
    only), and with a mode that has no design alone (not stabilizable)."""
    for name, text in (("hand", HAND), ("dint", (PLANTS_DIR / "switched-double-integrator.toml").read_text())):
        rc, out = _solve_cli(tmp_path, text, name)
        assert rc == 0
        assert main(["plot", str(out), "--grid", str(tmp_path / f"{name}-g.png"),
                     "--trajectories", str(tmp_path / f"{name}-t.png")]) == 0
        assert (tmp_path / f"{name}-g.png").stat().st_size and (tmp_path / f"{name}-t.png").stat().st_size
    assert "mode 1 own LQR: cost 2," in capsys.readouterr().out


def _tamper_base() -> dict:
    solved = solve_spec(parse_spec(_spec((A1, A2), (B1, B2), OUTS, X0, period=0.1, grid="step = 0.5\n",
                                         sim="[simulation]\nrandom_initial_states = 0\n")), execution=Execution(jobs=1))
    return json.loads(json.dumps(build_artifact(solved)))


def test_verify_refuses_a_model_a_that_is_not_mode_1(tmp_path, capsys):
    bad = json.loads(json.dumps(build_artifact(solve_spec(parse_spec(HAND), execution=Execution(jobs=1)))))
    bad["model"]["A"][0][0] += 0.5
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    assert main(["verify", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "model.A: expected model.A, model.B to be mode 1 of model.modes" in err[0]


@pytest.mark.slow
def test_verify_catches_a_tampered_switched_plant():
    """A changed mode is caught: the stored discretization of that mode (and its LMI) fail."""
    art = _tamper_base()
    bad = copy.deepcopy(art)
    bad["discretization"]["modes"][1]["Ad"][0][0] += 1e-6
    assert [c.name for c in verify_artifact(bad) if not c.passed] == [
        "sampled model is the exact discretization [seed 002 eq. (59)]"]
    bad = copy.deepcopy(art)
    bad["model"]["modes"][1]["A"][0][0] += 0.1
    failed = {c.name for c in verify_artifact(bad) if not c.passed}
    assert {"sampled model is the exact discretization [seed 002 eq. (59)]",
            "Lyapunov-Metzler inequality, mode 2"} <= failed


# Issue 16 section 2: a Markov-jump problem in the manner of QuantEcon's LQMarkov tests: two discrete
# modes, a constant (uncontrollable, discounted) state, a rank-one loss that mode 1's dynamics keep
# apart from the other states, so mode 1's own Riccati solution (pi_11 = 1) is singular.
MARKOV_JUMP = """name = "markov-jump-constant-state"
[plant]
model = "switched"
discrete = true
[[plant.modes]]
A = [[0.7797, 0.0, 0.0], [0.0, 0.8772, 0.0975], [0.0, 0.0, 0.9747]]
B = [[1.0], [0.5], [0.0]]
[[plant.modes]]
A = [[1.0722, 0.0, 0.0975], [0.0975, 0.6823, 0.0], [0.0, 0.0, 0.9747]]
B = [[0.5], [1.0], [0.0]]
[design]
method = "lm-h2"
x0 = [1.0, 30.0, 30.0]
[[design.outputs]]
E = [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
F = [[0.0], [1.0]]
[[design.outputs]]
E = [[0.0, 1.0, 0.5], [0.0, 0.0, 0.0]]
F = [[0.0], [1.0]]
[design.grid]
step = 0.2
"""


def test_a_singular_mode_is_lifted_and_the_design_goes_down_its_candidates(monkeypatch):
    """The cheapest points have pi_11 = 1 and a singular P_1.  With the small strict lift refused (as
    the check refused it on QuantEcon's case) the Lyapunov lift certifies them; with the first eight
    candidates refused outright the design takes the ninth (it gave up after five)."""
    from synth.synthesis import lm_h2 as lmmod

    spec = parse_spec(MARKOV_JUMP)
    ref = solve_spec(spec, execution=Execution(jobs=1)).design
    assert ref.status == "optimal" and ref.metzler[0, 0] == 1.0
    monkeypatch.setattr(lmmod, "_strict", lambda r, x0v: None)
    lifted = solve_spec(spec, execution=Execution(jobs=1)).design
    assert lifted.status == "optimal" and lifted.check.passed and lifted.metzler[0, 0] == 1.0
    P1 = lifted.controller.lyapunov[0]
    assert np.linalg.eigvalsh(P1).min() >= 1e-10 * np.linalg.eigvalsh(P1).max()
    assert ref.guaranteed <= lifted.guaranteed <= ref.guaranteed * (1 + 1e-5)  # the lift costs eps x0'Z x0
    monkeypatch.undo()

    real, seen = lmmod._certified, []

    def refuse_the_first_eight(*args, **kw):
        seen.append(1)
        return real(*args, **kw) if len(seen) > 8 else None

    monkeypatch.setattr(lmmod, "_certified", refuse_the_first_eight)
    late = solve_spec(spec, execution=Execution(jobs=1)).design
    assert late.status == "optimal" and len(seen) == 9 and late.guaranteed >= ref.guaranteed


def test_a_given_metzler_matrix_is_the_markov_jump_design(tmp_path, capsys):
    """Issue 16 section 2: ``[design] metzler`` (a Markov-jump system's transition matrix) designs at
    that point, no grid and no search; verify checks the point and does not ask the guarantee to beat
    a single mode (Pi is not optimized); a Pi outside the class is exit 2 naming the key."""
    text = MARKOV_JUMP.replace("[design.grid]\nstep = 0.2\n", "").replace(
        'method = "lm-h2"', 'method = "lm-h2"\nmetzler = [[0.9, 0.2], [0.1, 0.8]]')
    spec, out = tmp_path / "m.toml", tmp_path / "m.json"
    spec.write_text(text)
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 0
    art = json.loads(out.read_text())
    assert "grid" not in art and "search" not in art and art["extra"]["given_metzler"] is True
    assert art["controller"]["metzler"] == [[0.9, 0.2], [0.1, 0.8]]
    # the coupled Riccati equations of the Markov-jump system at that Pi, solved directly
    d = solve_spec(parse_spec(text), execution=Execution(jobs=1)).design
    r = gridmod.riccati_problem(problem_data(d.model, list(d.factors), d.x0, period=None).data).solve(
        np.array([[0.9, 0.2], [0.1, 0.8]]), x0=d.x0)
    assert art["costs"]["guaranteed"] == pytest.approx(float(r.guaranteed), rel=1e-6)
    assert main(["verify", str(out)]) == 0
    assert "controller.metzler is the given design.metzler" in capsys.readouterr().out
    spec.write_text(text.replace("[0.1, 0.8]]", "[0.2, 0.8]]"))
    assert main(["solve", str(spec), "--out", str(out)]) == 2
    assert "design.metzler: expected columns summing to 1" in capsys.readouterr().err


def test_a_switched_model_holds_one_output_per_mode():
    """SwitchedModel.outputs: (E_i, F_i) per mode, validated and read-only, kept by discounted,
    none by default; the sizes and the count are checked naming outputs[i].E / .F."""
    from synth.errors import ArgumentError, DimensionError
    from synth.linear import discounted

    plain = SwitchedModel((A1, A2), (B1, B2), 0.1)
    assert plain.outputs == ()
    sw = SwitchedModel((A1, A2), (B1, B2), 0.1, outputs=OUTS)
    assert len(sw.outputs) == 2 and not sw.outputs[1][0].flags.writeable
    np.testing.assert_array_equal(sw.outputs[1][1], [[0.0], [0.5]])
    half = discounted(sw, 0.25)
    np.testing.assert_array_equal(half.A[0], 0.5 * A1)
    for (E, F), (E0, F0) in zip(half.outputs, OUTS):  # z = E x + F u: the same form along the scaled model
        np.testing.assert_array_equal(E, E0)
        np.testing.assert_array_equal(F, F0)
    none = SwitchedModel((A1, A2), None, outputs=[(OUTS[0][0], np.zeros((2, 0)))] * 2)
    assert none.outputs[0][1].shape == (2, 0)
    with pytest.raises(DimensionError, match="outputs: expected an output for each of the 2 modes"):
        SwitchedModel((A1, A2), (B1, B2), outputs=OUTS[:1])
    with pytest.raises(DimensionError, match=r"outputs\[1\]\.E: expected shape \(2, 2\)"):
        SwitchedModel((A1, A2), (B1, B2), outputs=[OUTS[0], (np.eye(3)[:2], OUTS[1][1])])
    with pytest.raises(DimensionError, match=r"outputs\[0\]\.F"):
        SwitchedModel((A1, A2), (B1, B2), outputs=[(OUTS[0][0], np.ones((2, 2))), OUTS[1]])
    with pytest.raises(ArgumentError, match=r"outputs\[0\]: expected a pair"):
        SwitchedModel((A1, A2), (B1, B2), outputs=[(OUTS[0][0],), OUTS[1]])
