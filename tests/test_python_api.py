"""The object-first Python API beside the spec (issue 17): a python-control StateSpace wherever a
linear plant is, designs written and verified without a spec, the names exported from ``synth``."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import control
import numpy as np
import pytest
from conftest import PLANTS_DIR

import synth
from synth.artifact import PYTHON_SOURCE, build_artifact, check_schema, load_artifact
from synth.controllers.state_feedback import BudgetedSwitchedFeedback
from synth.errors import ArgumentError
from synth.linear import LinearModel, as_model
from synth.network import Member, NetworkModel
from synth.parallel import Execution
from synth.pipeline import solve_spec
from synth.spec import parse_spec
from synth.synthesis.search import SearchOptions
from synth.verify import verify_artifact

#: The double integrator x'' = u.
A2 = [[0.0, 1.0], [0.0, 0.0]]
B2 = [[0.0], [1.0]]


def _ss(dt=0, **kw):
    return control.ss(A2, B2, np.eye(2), np.zeros((2, 1)), dt, **kw)


def test_a_statespace_is_a_linear_plant_of_its_time_base():
    """dt = 0 is continuous time, a number the period of a discrete-time model; labels the user
    gave become the names, python-control's generic x[0], u[0] do not."""
    c = as_model(_ss())
    assert isinstance(c, LinearModel) and c.period is None and c.state_names == ("x1", "x2")
    d = as_model(_ss(0.1, states=["p", "v"], inputs=["F"]))
    assert d.period == 0.1 and d.state_names == ("p", "v") and d.input_names == ("F",)
    np.testing.assert_array_equal(d.A, A2)


def test_lqr_of_a_discrete_statespace_is_a_discrete_design():
    """The period of a discrete StateSpace is the design's: the discrete Riccati equation, and the same
    gain as control.dlqr on that system."""
    sysd = control.c2d(_ss(), 0.1, method="zoh")
    cost = synth.QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1)
    d = synth.lqr(sysd, cost)
    assert d.time == synth.TimeBase.given(0.1) and d.time.period is None  # given in discrete time: not sampled
    assert d.time.step == pytest.approx(0.1) and d.solver == "scipy.linalg.solve_discrete_are"
    K, _, _ = control.dlqr(sysd, np.eye(2), [[1.0]])
    np.testing.assert_allclose(d.controller.K, K, rtol=1e-9)
    assert np.max(np.abs(d.closed_loop_eigenvalues)) < 1


def test_every_linear_plant_argument_takes_a_statespace():
    """place, lm_h2, discretize, discretize_cost and a network member take one as they take a LinearModel."""
    sys_c = _ss()
    model = LinearModel(A2, B2)
    np.testing.assert_allclose(synth.discretize(sys_c, 0.1).A, synth.discretize(model, 0.1).A)
    cost = synth.QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1)
    np.testing.assert_allclose(synth.discretize_cost(sys_c, cost, 0.1).W, synth.discretize_cost(model, cost, 0.1).W)
    placed = synth.place(sys_c, [-1.0, -2.0])
    np.testing.assert_allclose(np.sort(placed.closed_loop_eigenvalues.real), [-2.0, -1.0], rtol=1e-9)
    outputs = [(np.vstack([np.eye(2), np.zeros((1, 2))]), [[0.0], [0.0], [1.0]]),
               (np.vstack([3 * np.eye(2), np.zeros((1, 2))]), [[0.0], [0.0], [0.5]])]
    a = synth.lm_h2(sys_c, outputs, [1.0, 0.0], period=0.1, step=0.5)
    b = synth.lm_h2(model, outputs, [1.0, 0.0], period=0.1, step=0.5)
    assert a.status == b.status == "optimal" and a.guaranteed == pytest.approx(b.guaranteed, rel=1e-12)
    m = Member(sys_c, np.eye(2), np.zeros((2, 1)), [1.0, 0.0])
    assert isinstance(m.model, LinearModel)


@pytest.mark.parametrize("bad, found", [(True, "dt=True"), ("tf", "TransferFunction"), (3, "int")])
def test_a_plant_that_is_not_one_is_an_argument_error_naming_the_argument(bad, found):
    value = {True: _ss(True), "tf": control.tf([1.0], [1.0, 1.0]), 3: 3}[bad]
    cost = synth.QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1)
    with pytest.raises(ArgumentError, match=found) as exc:
        synth.lqr(value, cost)
    assert exc.value.argument == "model"
    with pytest.raises(ArgumentError) as exc:
        synth.lqr(synth.discretize(LinearModel(A2, B2), 0.1), cost, continuous_model=value)
    assert exc.value.argument == "continuous_model"


# -- designs written and verified without a spec -------------------------------------------------

def _rows(checks) -> list[tuple]:
    return [(c.name, c.value, c.passed, c.detail) for c in checks]


def _spec_made(text: str):
    """The artifact of spec text and synth verify's rows of it."""
    art = build_artifact(solve_spec(parse_spec(text), execution=Execution(jobs=1)))
    return art, verify_artifact(art, execution=Execution(jobs=1))


def test_a_python_lqr_verifies_as_the_same_design_made_from_a_spec():
    """plants/double-integrator-lqr-sampled.toml made in Python (a sampled design, names, a cross
    weight): synth.verify(design) gives the spec-made artifact's rows, every one passing, from an
    artifact that equals the spec's but for what only a spec has (name, provenance)."""
    art_s, rows_s = _spec_made((PLANTS_DIR / "double-integrator-lqr-sampled.toml").read_text())
    model = synth.LinearModel(A2, B2, state_names=("position", "velocity"), input_names=("force",))
    cost = synth.QuadraticCost.from_weights([[1.0, 0.0], [0.0, 0.1]], [[0.5]], [[0.0], [0.05]], n=2, m=1)
    d = synth.lqr(synth.discretize(model, 0.2), synth.discretize_cost(model, cost, 0.2), x0=np.array([1.0, 0.0]),
                  continuous_model=model, continuous_cost=cost)
    rows = synth.verify(d)
    assert rows and all(c.passed for c in rows)
    assert _rows(rows) == _rows(rows_s)
    art = synth.to_artifact(d, name=art_s["name"])
    for key in set(art) | set(art_s):
        if key not in ("provenance",):
            assert art[key] == art_s[key], key
    assert art["provenance"]["spec_path"] == PYTHON_SOURCE and art["provenance"]["spec_sha256"] == ""


@pytest.mark.parametrize("hysteresis", [None, 1.0])
def test_a_python_lm_h2_on_a_built_in_plant_verifies_as_the_spec_made_one(hysteresis):
    """plants/ip02-networked-h2.toml (a coarser grid) made in Python on the cart-pole's printed model:
    plant= gives the plant entry the spec gives (parameter set, printed linearization, operating point),
    so verify also runs the nonlinear plant, and the rows are the spec-made artifact's.  With
    lm_h2(hysteresis=) the controller is the budgeted rule, written as the spec's switching =
    "hysteresis" writes it (controller.rule)."""
    text = (PLANTS_DIR / "ip02-networked-h2.toml").read_text().replace("step = 0.1 ", "step = 0.5 ")
    if hysteresis is not None:
        rule = f'switching = "hysteresis"\nhysteresis = {hysteresis}'
        text = text.replace('method = "lm-h2"', f'method = "lm-h2"\n{rule}')
    art_s, rows_s = _spec_made(text)
    plant = synth.build_plant("cartpole", "identified")
    outputs = [([[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]], [[0.0], [0.1]]),
               ([[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]], [[0.0], [0.0]])]
    d = synth.lm_h2(plant.printed_model(), outputs, [0.0, 0.06981317007977318, 0.0, 0.0], period=0.1, step=0.5,
                    execution=Execution(jobs=1), hysteresis=hysteresis)
    assert isinstance(d.controller, BudgetedSwitchedFeedback) == (hysteresis is not None)
    settings = {"t_final": 30.0}
    rows = synth.verify(d, plant=plant, simulation=settings, execution=Execution(jobs=1))
    assert all(c.passed for c in rows) and any("nonlinear" in c.name for c in rows)
    assert _rows(rows) == _rows(rows_s)
    art = synth.to_artifact(d, plant=plant, simulation=settings)
    for key in ("plant", "design", "simulation", "controller", "costs", "grid", "discretization", "model", "x0"):
        assert art[key] == art_s[key], key
    assert ("rule" in art["controller"]) == (hysteresis is not None)


def test_a_switched_model_from_python_verifies_as_the_spec_made_one():
    """plants/switched-double-integrator.toml (a coarser grid): a synth.SwitchedModel given in discrete
    time, each mode its own B."""
    text = (PLANTS_DIR / "switched-double-integrator.toml").read_text().replace("step = 0.1", "step = 0.5")
    art_s, rows_s = _spec_made(text)
    model = synth.SwitchedModel(([[1.0, 1.0], [0.0, 1.0]],) * 2, ([[0.5], [1.0]], [[1.0], [0.0]]), 1.0,
                                state_names=("position", "velocity"), input_names=("actuator",))
    outputs = [([[1.0, 0.0], [0.0, 0.0]], [[0.0], [1.0]]), ([[1.0, 0.0], [0.0, 0.0]], [[0.0], [0.1]])]
    d = synth.lm_h2(model, outputs, [1.0, 0.0], period=None, step=0.5)
    art = synth.to_artifact(d)
    for key in ("plant", "design", "model", "discretization", "controller", "costs", "grid"):
        assert art[key] == art_s[key], key
    rows = synth.verify(d)
    assert all(c.passed for c in rows) and _rows(rows) == _rows(rows_s)
    with pytest.raises(ArgumentError) as exc:
        synth.lm_h2(synth.LinearModel(A2, B2), outputs, [1.0, 0.0], period=None, step=0.5, max=1.0, hysteresis=0.5)
    assert exc.value.argument == "hysteresis"


def test_a_discrete_statespace_design_round_trips_through_its_file(tmp_path):
    """A discrete StateSpace gives a design on a plant given in discrete time (model.discrete, no
    sampling period); write -> load -> verify passes and gives synth.verify(design)'s rows; place's
    s-plane poles are written as the z-plane poles they became (the plant's step is no period)."""
    sysd = control.c2d(_ss(), 0.1, method="zoh")
    cost = synth.QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1)
    for d in (synth.lqr(sysd, cost, x0=np.array([1.0, 0.0])), synth.place(sysd, [-1.0, -2.0], x0=np.array([1.0, 0.0]))):
        path = synth.write(d, tmp_path / f"{d.method}.json", name="discrete")
        art = load_artifact(path)
        assert art["model"]["discrete"] is True and art["sampling_period"] is None and art["name"] == "discrete"
        rows = synth.verify(art)
        assert rows and all(c.passed for c in rows), [c for c in rows if not c.passed]
        assert _rows(rows) == _rows(synth.verify(d))
    assert art["design"]["plane"] == "z"
    np.testing.assert_allclose(sorted(z[0] for z in art["design"]["poles"]), np.exp([-0.2, -0.1]), rtol=1e-12)


def test_a_furuta_law_carries_its_plant_into_the_artifact():
    """plants/furuta-pfl.toml made in Python: pfl_law records the nonlinear plant it is for
    (Design.plant), so the artifact describes it without plant= and verify simulates the nonlinear
    pendulum, with the spec-made artifact's rows."""
    from synth.controllers.furuta import PFLGains
    from synth.synthesis.furuta_laws import pfl_law

    art_s, rows_s = _spec_made((PLANTS_DIR / "furuta-pfl.toml").read_text())
    plant = synth.build_plant("furuta", "quanser")
    d = pfl_law(plant, plant.linearize(), PFLGains(Kp=10.0, Kd=4.0), filter_time=0.0, cutoff=1000.0,
                x0=np.array([-1.3089969389957472, 0.0, 0.0, 0.0]))
    settings = {"saturation": 12.0, "t_final": 10.0, "cutoff": 1000.0}
    art = synth.to_artifact(d, simulation=settings)
    for key in ("plant", "design", "controller", "simulation", "model", "x0"):
        assert art[key] == art_s[key], key
    rows = synth.verify(d, simulation=settings)
    assert all(c.passed for c in rows) and any(c.name.startswith("nonlinear furuta") for c in rows)
    assert _rows(rows) == _rows(rows_s)


def test_an_infeasible_given_metzler_matrix_is_still_written():
    """A given Metzler matrix that is infeasible: the design keeps it (given_metzler), so its artifact
    has design.metzler and validates; verify says there is nothing to verify."""
    unstable = synth.LinearModel([[2.0, 0.0], [0.0, 2.0]], [[1.0], [0.0]])  # x2 grows, uncontrolled
    outputs = [(np.vstack([np.eye(2), [[0.0, 0.0]]]), [[0.0], [0.0], [1.0]])] * 2
    d = synth.lm_h2(unstable, outputs, [1.0, 1.0], period=None, metzler=[[-1.0, 1.0], [1.0, -1.0]])
    assert d.status == "infeasible" and d.metzler is None
    art = synth.to_artifact(d)
    check_schema(art)
    assert art["design"]["metzler"] == [[-1.0, 1.0], [1.0, -1.0]] and art["controller"] is None
    rows = synth.verify(d)
    assert [c.name for c in rows] == ["design status"] and not rows[0].passed


@pytest.mark.parametrize("call, argument", [
    (lambda d: synth.to_artifact("lqr"), "design"),
    (lambda d: synth.to_artifact(dataclasses.replace(d, method="nobody")), "design"),
    (lambda d: synth.to_artifact(d, name=3), "name"),
    (lambda d: synth.to_artifact(d, plant=synth.build_plant("furuta")), "plant"),
    (lambda d: synth.to_artifact(d, plant="furuta"), "plant"),
    (lambda d: synth.to_artifact(d, simulation=[1.0]), "simulation"),
    (lambda d: synth.to_artifact(d, simulation={"saturation": -1.0}), "simulation.saturation"),
    (lambda d: synth.to_artifact(d, simulation={"t_fnal": 1.0}), "simulation.t_fnal"),
    (lambda d: synth.to_artifact(d, simulation={"x0": [1.0, 2.0, 3.0]}), "simulation.x0"),
    (lambda d: synth.verify(d, simulation={"seed": -1}), "simulation.seed"),
])
def test_bad_arguments_are_argument_errors_naming_the_argument(call, argument):
    d = synth.lqr(LinearModel(A2, B2), synth.QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1))
    with pytest.raises(ArgumentError) as exc:
        call(d)
    assert exc.value.argument == argument


def test_simulation_settings_reach_the_artifact_and_verify():
    d = synth.lqr(LinearModel(A2, B2), synth.QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1),
                  x0=np.array([1.0, 0.0]))
    art = synth.to_artifact(d, simulation={"t_final": 25.0, "x0": [0.5, 0.0], "seed": 3})
    assert art["simulation"]["t_final"] == 25.0 and art["simulation"]["x0"] == [0.5, 0.0]
    assert art["simulation"]["seed"] == 3 and art["simulation"]["random_initial_states"] == 20
    rows = synth.verify(art)
    assert all(c.passed for c in rows) and any("x0 = [0.5, 0. ], 25 s" in c.detail for c in rows)


# -- the names synth exports ---------------------------------------------------------------------

def test_import_synth_stays_light_and_exports_the_python_api():
    """``import synth`` loads neither numpy nor python-control; the names of the object-first API are
    there; ``synth.verify`` and ``synth.simulate`` call even when their module was imported first
    (the package attribute is then the module: verify imports the simulator's package)."""
    code = ("import sys, synth; heavy = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('numpy', 'scipy', 'control', 'cvxpy')); print(heavy); "
            "from synth.verify import verify_artifact; import numpy as np; "
            "d = synth.lqr(synth.LinearModel([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]]), "
            "synth.QuadraticCost.from_weights(np.eye(2), [[1.0]], n=2, m=1)); "
            "print(all(c.passed for c in synth.verify(d))); "
            "print(synth.simulate(d.model, d.controller, [1.0, 0.0], t_final=20.0).status)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[:3] == ["[]", "True", "converged"]
    for name in ("SwitchedModel", "NetworkModel", "Member", "network_model", "network_h2", "SearchOptions", "verify",
                 "write", "to_artifact", "Execution"):
        assert name in synth.__all__ and callable(getattr(synth, name)), name
    assert synth.SearchOptions is SearchOptions and synth.NetworkModel is NetworkModel
    assert synth.Execution is Execution


NETWORK = """
name = "double-integrator-pair"
[plant]
model = "network"
[[plant.members]]
name = "a"
model = "linear"
A = [[0.0, 1.0], [0.0, 0.0]]
B = [[0.0], [1.0]]
E = [[1.0, 0.0], [0.0, 0.0]]
F = [[0.0], [1.0]]
x0 = [1.0, 0.0]
[[plant.members]]
name = "b"
model = "linear"
A = [[0.0, 1.0], [0.0, 0.0]]
B = [[0.0], [1.0]]
E = [[1.0, 0.0], [0.0, 0.0]]
F = [[0.0], [1.0]]
x0 = [0.0, 1.0]
[sampling]
period = 0.2
[design]
method = "lm-h2"
[design.grid]
step = 0.5
"""


@pytest.mark.slow
def test_a_python_network_design_verifies_as_the_spec_made_one():
    """Two double integrators on one channel, by synth.Member, synth.network_model and synth.network_h2:
    the artifact is the spec's (members, network, costs, references) but for timings, and the rows equal."""
    art_s, rows_s = _spec_made(NETWORK)
    m = synth.LinearModel(A2, B2)
    net = synth.network_model([synth.Member(m, [[1.0, 0.0], [0.0, 0.0]], [[0.0], [1.0]], [1.0, 0.0], name="a"),
                               synth.Member(m, [[1.0, 0.0], [0.0, 0.0]], [[0.0], [1.0]], [0.0, 1.0], name="b")], 0.2)
    d = synth.network_h2(net, step=0.5, execution=Execution(jobs=1))
    art = synth.to_artifact(d, name="double-integrator-pair")
    for key in set(art) | set(art_s):
        if key not in ("provenance", "extra"):
            assert art[key] == art_s[key], key
    rows = synth.verify(d, execution=Execution(jobs=1))
    assert all(c.passed for c in rows) and _rows(rows) == _rows(rows_s)
    with pytest.raises(ArgumentError) as exc:
        synth.to_artifact(d, plant=synth.build_plant("cartpole"))
    assert exc.value.argument == "plant"


@pytest.mark.slow
def test_a_python_network_with_an_operating_point_writes_it_and_verifies():
    """A member off the origin (x_eq, u_eq): the artifact holds its operating point and its absolute x0,
    the rebuild subtracts it once (xi0 as the design's), and every row passes."""
    from synth.checks.network import rebuild_network

    def scalar(a, b, x0, name, **point):
        return synth.Member(synth.LinearModel([[a]], [[b]]), [[1.0], [0.0]], [[0.0], [0.1]], [x0], name=name, **point)

    net = synth.network_model([scalar(1.0, 1.0, 1.5, "a", x_eq=[0.5], u_eq=[-0.5]),
                               scalar(2.0, 1.5, -0.5, "b")], 0.2)
    d = synth.network_h2(net, step=0.25, execution=synth.Execution(jobs=1))
    art = synth.to_artifact(d)
    assert art["plant"]["members"][0]["operating_point"] == {"x": [0.5], "u": [-0.5]}
    assert art["network"]["members"][0]["x0"] == [1.5] and art["x0"] == [1.0, -0.5, 0.0, 0.0]
    np.testing.assert_array_equal(rebuild_network(art).xi0, net.x0)
    rows = synth.verify(d, execution=synth.Execution(jobs=1))
    assert len(rows) > 20 and all(c.passed for c in rows), [c for c in rows if not c.passed]
