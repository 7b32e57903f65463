"""Plants beyond one continuous (A, B) in the spec (issue: switched and network plants): a plant
given in discrete time (``discrete = true``), a switched plant (``[[plant.modes]]``), several plants
on one channel (``[[plant.members]]``) -- their parsing, their errors, and the single-plant methods
on a discrete-time plant against python-control."""

from __future__ import annotations

import json
import tomllib

import control
import numpy as np
import pytest

from synth.cli import main
from synth.linear import SwitchedModel
from synth.network import Member
from synth.pipeline import plant_model
from synth.spec import parse_plant


def _plant(text: str):
    return plant_model(parse_plant(tomllib.loads(text)["plant"]))

DLQR = """
name = "dlqr"
[plant]
model = "linear"
discrete = true
A = [[1.0, 0.1], [0.0, 1.0]]
B = [[0.005], [0.1]]
[design]
method = "lqr"
Q = [[1.0, 0.0], [0.0, 0.0]]
R = [[0.1]]
x0 = [1.0, 0.0]
"""

DEADBEAT = """
name = "deadbeat"
[plant]
model = "linear"
discrete = true
A = [[1.0, 1.0], [0.0, 1.0]]
B = [[0.5], [1.0]]
[design]
method = "place"
poles = [0.0, 0.0]
x0 = [1.0, 0.0]
"""


def _solve(tmp_path, text: str, name: str = "s") -> tuple[int, dict | None]:
    spec = tmp_path / f"{name}.toml"
    spec.write_text(text)
    out = tmp_path / f"{name}.json"
    rc = main(["solve", str(spec), "--out", str(out), "--quiet"])
    return rc, json.loads(out.read_text()) if out.exists() else None


def test_discrete_lqr_is_python_controls_dlqr(tmp_path):
    rc, art = _solve(tmp_path, DLQR)
    assert rc == 0
    A, B = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005], [0.1]])
    K, S, _ = control.dlqr(A, B, np.diag([1.0, 0.0]), np.array([[0.1]]))
    np.testing.assert_allclose(art["controller"]["gains"][0], K, rtol=1e-9)
    np.testing.assert_allclose(art["controller"]["lyapunov"][0], S, rtol=1e-9)
    assert art["costs"]["guaranteed"] == pytest.approx(S[0, 0], rel=1e-9)
    # nothing was sampled: no period, the model marked discrete, the discretization is the model
    assert art["sampling_period"] is None and art["model"]["discrete"] is True
    assert art["discretization"]["Ad"] == art["model"]["A"]
    assert main(["verify", str(tmp_path / "s.json")]) == 0


def test_discrete_place_takes_z_plane_poles_deadbeat(tmp_path, capsys):
    rc, art = _solve(tmp_path, DEADBEAT)
    assert rc == 0
    # the deadbeat gain of the sampled double integrator (poles at z = 0): K = [1, 1.5]
    np.testing.assert_allclose(art["controller"]["gains"][0], [[1.0, 1.5]], atol=1e-12)
    assert art["design"]["plane"] == "z"
    assert main(["verify", str(tmp_path / "s.json")]) == 0
    assert "z-plane" in capsys.readouterr().out


def test_a_tampered_discrete_gain_fails_verify(tmp_path):
    rc, art = _solve(tmp_path, DLQR)
    art["controller"]["gains"][0][0][0] *= 1.01
    path = tmp_path / "t.json"
    path.write_text(json.dumps(art))
    assert main(["verify", str(path)]) == 1


def test_switched_plant_builds_a_switched_model():
    pm = _plant("""
[plant]
model = "switched"
discrete = true
[[plant.modes]]
A = [[2.0, 0.0], [0.0, 0.25]]
[[plant.modes]]
A = [[0.25, 0.0], [0.0, 2.0]]
""")
    assert isinstance(pm.model, SwitchedModel)
    assert (pm.model.modes, pm.model.n, pm.model.m, pm.model.is_discrete) == (2, 2, 0, True)


def test_network_members_are_built_with_their_own_plants():
    pm = _plant("""
[plant]
model = "network"
[[plant.members]]
name = "cart"
model = "cartpole"
E = [[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]
F = [[0.0], [0.1]]
x0 = [0.0, 0.07, 0.0, 0.0]
[[plant.members]]
name = "lag"
model = "linear"
A = [[-2.0]]
B = [[2.0]]
E = [[3.0], [0.0]]
F = [[0.0], [0.1]]
x0 = [5.0]
""")
    assert [m.name for m in pm.members] == ["cart", "lag"]
    assert type(pm.members[0].plant).NAME == "cartpole" and pm.members[1].plant is None
    assert all(isinstance(m, Member) for m in pm.members)
    np.testing.assert_array_equal(pm.members[1].x0, [5.0])  # absolute; a linear member's operating point is 0
    np.testing.assert_array_equal(pm.members[1].deviation, [5.0])
    np.testing.assert_array_equal(pm.members[1].E, [[3.0], [0.0]])
    assert (pm.model.n, pm.model.m) == (5, 2)
    np.testing.assert_allclose(pm.model.A[4:, 4:], [[-2.0]])


BASE_NET = """
[plant]
model = "network"
{members}
{sampling}
[design]
method = "lm-h2"
"""
MEMBER = """[[plant.members]]
model = "linear"
A = [[0.0, 1.0], [2.0, 0.0]]
B = {B}
E = [[1.0, 0.0], [0.0, 0.0]]
F = {F}
x0 = [0.1, 0.0]
"""
ONE = MEMBER.format(B="[[0.0], [1.0]]", F="[[0.0], [0.1]]")
SAMPLING = "[sampling]\nperiod = 0.1"


@pytest.mark.parametrize("text, key, fragment", [
    ("[plant]\nmodel = \"linear\"\ndiscrete = true\nA = [[1.0]]\nB = [[1.0]]\n[sampling]\nperiod = 0.1\n"
     "[design]\nmethod = \"lqr\"\nQ = [[1.0]]\nR = [[1.0]]\n", "sampling", "remove [sampling]"),
    ("[plant]\nmodel = \"cartpole\"\ndiscrete = true\n[design]\nmethod = \"lqr\"\nQ = [[1.0]]\nR = [[1.0]]\n",
     "plant.discrete", "only a linear or switched plant"),
    ("[plant]\nmodel = \"switched\"\n[[plant.modes]]\nA = [[1.0]]\nB = [[1.0]]\n[[plant.modes]]\n"
     "A = [[1.0, 0.0], [0.0, 1.0]]\nB = [[1.0], [1.0]]\n[design]\nmethod = \"lm-h2\"\n",
     "plant.modes[1].A", "every mode has the same state"),
    ("[plant]\nmodel = \"switched\"\n[[plant.modes]]\nA = [[1.0]]\nB = [[1.0]]\n[[plant.modes]]\nA = [[1.0]]\n"
     "[design]\nmethod = \"lm-h2\"\n", "plant.modes[1]", "B in every mode or in none"),
    ("[plant]\nmodel = \"switched\"\n[[plant.modes]]\nA = [[1.0]]\n[design]\nmethod = \"lm-h2\"\n",
     "plant.modes", "at least 2 modes"),
    ("[plant]\nmodel = \"switched\"\nA = [[1.0]]\n[[plant.modes]]\nA = [[1.0]]\n[[plant.modes]]\nA = [[1.0]]\n"
     "[design]\nmethod = \"lm-h2\"\n", "plant.A", "in each [[plant.modes]]"),
    ("[plant]\nmodel = \"switched\"\n[[plant.modes]]\nA = [[1.0]]\nB = [[1.0]]\n[[plant.modes]]\nA = [[2.0]]\n"
     "B = [[1.0]]\n[design]\nmethod = \"lqr\"\nQ = [[1.0]]\nR = [[1.0]]\n", "plant.model", "designs for one plant"),
    ("[plant]\nmodel = \"linear\"\nA = [[1.0]]\nB = [[1.0]]\n[[plant.modes]]\nA = [[1.0]]\n"
     "[design]\nmethod = \"lqr\"\nQ = [[1.0]]\nR = [[1.0]]\n", "plant.modes", "only model = \"switched\""),
    (BASE_NET.format(members=ONE, sampling=SAMPLING), "plant.members", "at least 2 members"),
    (BASE_NET.format(members=ONE + ONE, sampling=""), "sampling", "[sampling] period is required"),
    (BASE_NET.format(members=ONE + ONE.replace("x0 = [0.1, 0.0]\n", ""), sampling=SAMPLING),
     "plant.members[1].x0", "initial state x0"),
    (BASE_NET.format(members=ONE + ONE.replace("E = [[1.0, 0.0], [0.0, 0.0]]\n", ""), sampling=SAMPLING),
     "plant.members[1].E", "cost output"),
    (BASE_NET.format(members=ONE + ONE.replace("model = \"linear\"", "model = \"network\""), sampling=SAMPLING),
     "plant.members[1].model", "one plant"),
    (BASE_NET.format(members=ONE + ONE.replace("model = \"linear\"", "model = \"linear\"\ndiscrete = true"),
                     sampling=SAMPLING), "plant.members[1].discrete", None),
    (BASE_NET.format(members=ONE + ONE.replace("x0 = [0.1, 0.0]", "x0 = [0.1, 0.0]\nQ = [[1.0]]"),
                     sampling=SAMPLING), "plant.members[1].Q", "unknown key"),
])
def test_bad_plant_tables_exit_2_naming_the_key(tmp_path, capsys, text, key, fragment):
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    out = tmp_path / "bad.json"
    assert main(["solve", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f": {key}: " in err[0], err
    if fragment:
        assert fragment in err[0], err[0]
    assert not out.exists()


def test_switched_model_refuses_mixed_sizes():
    from synth.errors import DimensionError

    with pytest.raises(DimensionError, match="as mode 1"):
        SwitchedModel((np.eye(2), np.eye(3)))
    with pytest.raises(DimensionError, match="for none"):
        SwitchedModel((np.eye(2), np.eye(2)), (np.ones((2, 1)),))
    sm = SwitchedModel((np.eye(2), 2 * np.eye(2)), (np.ones((2, 1)), np.zeros((2, 1))), period=0.5)
    assert sm.mode(1).period == 0.5 and np.allclose(sm.mode(1).A, 2 * np.eye(2))
