"""The artifact's controller entry as a typed round trip: each controller writes itself and reads
itself back by its type tag (synth.controllers.codec); artifacts written before the tag are read
by inferring it from the keys, in one place."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import synth
from synth.checks.network import rebuild_network
from synth.checks.rebuild import rebuild
from synth.controllers import codec
from synth.controllers.network import NetworkCoordinator
from synth.controllers.reaction_wheel_pid import TABLE4_PENDULUM, TABLE4_WHEEL, ReactionWheelPID
from synth.controllers.state_feedback import BudgetedSwitchedFeedback, StateFeedback, SwitchedStateFeedback
from synth.errors import ArgumentError, ArtifactError
from synth.parallel import Execution
from synth.verify import verify_artifact

RNG = np.random.default_rng(17)
K1, K2 = RNG.normal(size=(1, 2)), RNG.normal(size=(1, 2))
P1, P2 = np.diag([2.0, 1.0]), np.diag([1.0, 3.0])
OUTPUTS = [(np.eye(2), np.zeros((2, 1))), (np.eye(2), np.ones((2, 1)))]

CONTROLLERS = {
    "state-feedback": (StateFeedback(K1), {"n": 2, "m": 1}),
    "switched-state-feedback": (SwitchedStateFeedback((K1, K2), (P1, P2)), {"n": 2, "m": 1}),
    "budgeted-switched-feedback": (BudgetedSwitchedFeedback((K1, K2), (P1, P2), OUTPUTS, hysteresis=0.5),
                                   {"n": 2, "m": 1, "outputs": OUTPUTS}),
    "network-coordinator": (NetworkCoordinator([RNG.normal(size=(1, 4)) for _ in range(2)], [np.eye(4)] * 2,
                                               [(0, 1), (1, 2)], [(2, 3), (3, 4)]),
                            {"states": [(0, 1), (1, 2)], "inputs": [(2, 3), (3, 4)]}),
    "pid": (ReactionWheelPID.from_tables(TABLE4_PENDULUM, TABLE4_WHEEL, saturation=12.0), {"period": 0.01}),
}


def _same(a, b) -> None:
    assert type(a) is type(b)
    if isinstance(a, ReactionWheelPID):
        assert a == b
        return
    for Ka, Kb in zip(a.gains, b.gains, strict=True):
        np.testing.assert_array_equal(Ka, Kb)
    for Pa, Pb in zip(getattr(a, "lyapunov", ()), getattr(b, "lyapunov", ()), strict=True):
        np.testing.assert_array_equal(Pa, Pb)
    assert getattr(a, "hysteresis", None) == getattr(b, "hysteresis", None)


@pytest.mark.parametrize("tag", list(CONTROLLERS))
def test_every_controller_reads_back_what_it_writes(tag):
    """to_json -> from_json is the identity, dispatched on the written type tag; the entry is the
    artifact's contract (gains, lyapunov, switching, rule) with the tag added."""
    ctrl, context = CONTROLLERS[tag]
    entry = codec.to_json(ctrl)
    assert entry["type"] == tag == type(ctrl).TAG and codec.controller_type(entry) == tag
    _same(codec.from_json(entry, **context), ctrl)
    if tag != "pid":
        assert {"gains"} <= set(entry)
    if "switched" in tag:
        assert entry["switching"] == "argmin_i x' P_i x" and len(entry["lyapunov"]) == 2
    assert entry.get("rule", {}).get("kind", "hysteresis") == "hysteresis"


@pytest.mark.parametrize("tag", [t for t in CONTROLLERS if t != "pid"])
def test_an_entry_without_the_tag_is_read_by_its_keys(tag):
    """Artifacts written before controller.type: the keys imply it (rule, switching on xi or x, gains)."""
    ctrl, context = CONTROLLERS[tag]
    entry = {k: v for k, v in codec.to_json(ctrl).items() if k != "type"}
    assert codec.controller_type(entry) == tag
    _same(codec.from_json(entry, **context), ctrl)
    assert codec.controller_type({"type": "pfl", "Kp": 10.0}) == "pfl" and codec.controller_type({"Kp": 1}) is None


def test_a_bad_entry_is_an_argument_error_naming_its_key():
    entry = codec.to_json(CONTROLLERS["switched-state-feedback"][0])
    with pytest.raises(ArgumentError) as exc:
        codec.from_json({**entry, "gains": [K1.tolist(), [[1.0, 2.0, 3.0]]]}, n=2, m=1)
    assert exc.value.argument == "gains[1]"
    with pytest.raises(ArgumentError) as exc:
        codec.from_json({**entry, "type": "lqr"}, n=2, m=1)
    assert exc.value.argument == "type"
    with pytest.raises(ArgumentError) as exc:
        codec.to_json(object())
    assert exc.value.argument == "controller"


def _artifact(text: str) -> dict:
    from synth.artifact import build_artifact
    from synth.pipeline import solve_spec
    from synth.spec import parse_spec

    return build_artifact(solve_spec(parse_spec(text), execution=Execution(jobs=1)))


SAMPLED = """
[plant]
model = "linear"
A = [[0.0, 1.0], [0.0, 0.0]]
B = [[0.0], [1.0]]
[sampling]
period = 0.1
[design]
method = "lm-h2"
x0 = [1.0, 0.0]
switching = "hysteresis"
hysteresis = 1.0
[design.grid]
step = 0.5
[[design.outputs]]
E = [[1.0, 0.0], [0.0, 0.0]]
F = [[0.0], [1.0]]
[[design.outputs]]
E = [[3.0, 0.0], [0.0, 0.0]]
F = [[0.0], [0.5]]
"""


def test_an_artifact_without_the_tag_verifies_as_with_it():
    """The hysteresis design of a sampled plant: its artifact with controller.type removed (as written
    before the tag) rebuilds the same budgeted rule and verifies with the same rows; a tag that
    contradicts the keys' kind is refused naming controller.type."""
    art = _artifact(SAMPLED)
    assert art["controller"]["type"] == "budgeted-switched-feedback"
    old = copy.deepcopy(art)
    del old["controller"]["type"]
    _same(rebuild(old).controller, rebuild(art).controller)
    rows = [(c.name, c.value, c.passed) for c in verify_artifact(art)]
    assert rows == [(c.name, c.value, c.passed) for c in verify_artifact(old)] and all(r[2] for r in rows)
    bad = copy.deepcopy(art)
    bad["controller"]["type"] = "network-coordinator"
    with pytest.raises(ArtifactError) as exc:
        rebuild(bad)
    assert exc.value.key == "controller.type"
    bad["controller"].update(type="budgeted-switched-feedback", rule={"kind": "other"})
    with pytest.raises(ArtifactError) as exc:
        rebuild(bad)
    assert exc.value.key == "controller.rule"


def test_a_network_artifact_reads_its_coordinator_by_its_tag():
    """The coordinator's entry is its to_json, a network artifact's rebuild its from_json (with the
    network's blocks and the simulation's saturation); a switched law's tag in a network's artifact is
    refused, naming controller.type.  (The whole network design, written and verified: test_python_api.)"""
    m = synth.LinearModel([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])
    net = synth.network_model([synth.Member(m, [[1.0, 0.0]], [[0.0]], [1.0, 0.0], name="a"),
                               synth.Member(m, [[0.0, 1.0]], [[0.0]], [0.0, 1.0], name="b")], 0.2)
    # the parts of a network artifact the rebuild reads, without a design (its references take seconds)
    ctrl = NetworkCoordinator([RNG.normal(size=(1, 6)) for _ in range(2)], [np.eye(6)] * 2, net.states, net.inputs)
    art = {"method": "lm-h2", "status": "optimal", "sampling_period": 0.2,
           "model": {"A": np.zeros((4, 4)).tolist(), "B": np.zeros((4, 2)).tolist()},
           "controller": {**codec.to_json(ctrl), "metzler": [[0.5, 0.5], [0.5, 0.5]]},
           "plant": {"model": "network", "members": [{"model": "linear", "A": m.A.tolist(), "B": m.B.tolist()}] * 2},
           "network": {"members": [{"name": mem.name, "E": mem.E.tolist(), "F": mem.F.tolist(), "x0": mem.x0.tolist()}
                                   for mem in net.members]},
           "simulation": {"saturation": 5.0}}
    rb = rebuild_network(art)
    _same(rb.controller, ctrl)
    assert rb.controller.saturation == 5.0
    art["controller"]["type"] = "switched-state-feedback"
    with pytest.raises(ArtifactError) as exc:
        rebuild_network(art)
    assert exc.value.key == "controller.type"


def test_register_adds_a_controller_type_of_ones_own():
    """codec.register: a new tag joins CODECS (docs/architecture.md, the dwell-time example); a taken
    tag, a type without TAG or without from_json is refused, naming ``cls``."""

    class Own:
        TAG = "own-feedback-test"

        def to_json(self):
            return {"type": self.TAG, "gains": [[[1.0, 2.0]]]}

        @classmethod
        def from_json(cls, entry, **context):
            return cls()

    try:
        assert codec.register(Own) is Own and codec.CODECS["own-feedback-test"] is Own
        assert codec.to_json(Own())["type"] == Own.TAG and type(codec.from_json(Own().to_json())) is Own
        for bad in (Own, type("NoTag", (), {}), type("NoReader", (), {"TAG": "no-reader", "to_json": Own.to_json})):
            with pytest.raises(ArgumentError) as err:
                codec.register(bad)
            assert err.value.argument == "cls"
        assert "no-reader" not in codec.CODECS
    finally:
        codec.CODECS.pop("own-feedback-test", None)
