"""The artifact's JSON Schema is generated from the types that write the artifact: each controller
type carries the schema of its entry (JSON_SCHEMA), each method the block of its own artifacts
(artifact_schema), and synth/schema/artifact.schema.json is their assembly with the common part
(synth/schema/artifact.base.json), never edited by hand."""

from __future__ import annotations

import copy
import json

import jsonschema
import pytest
from conftest import ROOT
from test_controller_codec import CONTROLLERS, _same

from synth import methods
from synth.controllers import codec
from synth.errors import ArgumentError, ArtifactError
from synth.methods import schema as generated
from synth.schema import artifact_schema, assemble, controller_def, dumps, validate_artifact

SHIPPED = ROOT / "synth" / "schema" / "artifact.schema.json"


def test_the_shipped_schema_is_the_generated_one():
    """Regenerate with ``python -m synth.methods.schema`` after changing a fragment or the base."""
    assert SHIPPED.read_text() == dumps(generated.generate()), "run: python -m synth.methods.schema"
    assert generated.SHIPPED == SHIPPED
    schema = artifact_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    assert "do not edit by hand" in schema["$comment"]


def test_write_gives_the_shipped_text(tmp_path):
    assert generated.write(tmp_path / "s.json").read_text() == SHIPPED.read_text()


def test_every_builtin_controller_and_method_contributes_its_fragment():
    schema = artifact_schema()
    assert {name for name in schema["$defs"] if name.startswith("controller.")} == {
        controller_def(tag) for tag in codec.CODECS if codec.CODECS[tag].__module__.startswith("synth.")}
    assert set(codec.GAIN_TYPES) | {"pid"} <= {d.removeprefix("controller.") for d in schema["$defs"]}
    blocks = {(next(iter(b["if"]["properties"])), next(iter(b["if"]["properties"].values()))["const"]): b["then"]
              for b in schema["allOf"] if set(b["if"].get("properties", {})) & {"method", "method_tag"}}
    assert set(blocks) == {("method", "lqr"), ("method", "place"), ("method", "lm-h2"), ("method_tag", "lm-h2/network"),
                           ("method", "pid"), ("method", "pfl"), ("method", "sida-pbc")}
    assert blocks[("method", "lqr")] == methods.get("lqr").artifact_schema
    assert blocks[("method_tag", "lm-h2/network")] == methods.get("lm-h2/network").artifact_schema


def test_a_changed_fragment_changes_the_generated_schema(monkeypatch):
    """The test above is not a tautology: the file is compared with what the types say now."""
    lqr = type(methods.get("lqr"))
    monkeypatch.setattr(lqr, "artifact_schema", {**lqr.artifact_schema, "required": ["x0"]})
    assert dumps(generated.generate()) != SHIPPED.read_text()
    monkeypatch.undo()
    from synth.controllers.state_feedback import StateFeedback

    monkeypatch.setattr(StateFeedback, "JSON_SCHEMA", {**StateFeedback.JSON_SCHEMA, "required": ["gains", "P"]})
    assert generated.generate()["$defs"]["controller.state-feedback"]["required"] == ["gains", "P"]


def _fragment_validator(tag: str):
    schema = artifact_schema()
    return jsonschema.Draft202012Validator({"$ref": f"#/$defs/{controller_def(tag)}", "$defs": schema["$defs"]})


@pytest.mark.parametrize("tag", list(CONTROLLERS))
def test_each_controller_entry_validates_against_its_own_fragment_and_round_trips(tag):
    ctrl, context = CONTROLLERS[tag]
    entry = json.loads(json.dumps(codec.to_json(ctrl)))  # as a file holds it
    validator = _fragment_validator(tag)
    assert list(validator.iter_errors(entry)) == []
    _same(codec.from_json(entry, **context), ctrl)
    # the fragment is the type's: another type's tag, or a key the type reads taken away, violates it
    assert not validator.is_valid({**entry, "type": "state-feedback" if tag != "state-feedback" else "pid"})
    needed = "pendulum" if tag == "pid" else "gains"
    assert not validator.is_valid({k: v for k, v in entry.items() if k != needed})


@pytest.mark.parametrize("tag, mutate, message", [
    ("switched-state-feedback", lambda e: e.update(switching="argmin_i xi' P_i xi"), "controller.switching: expected"),
    ("budgeted-switched-feedback", lambda e: e["rule"].update(hysteresis=-1.0),
     "controller.rule.hysteresis: expected a number >= 0 but found -1.0 (when type is 'budgeted-switched-feedback')"),
    ("pid", lambda e: e.pop("period"), "controller.period: missing key in the artifact (when type is 'pid')"),
])
def test_the_schema_checks_a_controller_entry_by_its_type(tag, mutate, message):
    entry = json.loads(json.dumps(codec.to_json(CONTROLLERS[tag][0])))
    mutate(entry)
    art = {"controller": entry}
    errors = [e for e in jsonschema.Draft202012Validator(artifact_schema()).iter_errors(art)
              if e.absolute_path and e.absolute_path[0] == "controller"]
    assert errors
    with pytest.raises(ArtifactError) as exc:
        validate_artifact({**_minimal_artifact(), "controller": entry})
    assert message in str(exc.value), exc.value


def _minimal_artifact() -> dict:
    """A valid artifact of a method with no block of its own, so only the common part and the
    controller's type apply."""
    return {"schema": "synth-artifact/1", "schema_revision": 2, "name": "x", "method": "own-method",
            "method_tag": "own-method", "status": "optimal", "sampling_period": None,
            "model": {"A": [[0.0]], "B": [[1.0]], "state_names": ["x"], "input_names": ["u"]},
            "controller": {}, "costs": {"guaranteed": None}, "x0": None,
            "plant": {"model": "linear", "operating_point": {"x": [0.0], "u": [0.0]}},
            "design": {"method": "own-method"},
            "simulation": {"t_final": None, "x0": None, "saturation": None, "noise_std": None, "seed": 0,
                           "nonlinear": False, "random_initial_states": 0},
            "certificates": {}, "provenance": {k: "" for k in ("synth_version", "spec_sha256", "spec_path", "solver",
                                                               "created_utc", "python", "numpy", "scipy")}}


class _Own:
    TAG = "own-feedback-schema-test"

    def to_json(self):
        return {"type": self.TAG, "gains": [[[1.0, 2.0]]]}

    @classmethod
    def from_json(cls, entry, **context):
        return cls()


def test_a_controller_type_of_ones_own_without_a_fragment_is_any_object():
    try:
        codec.register(_Own)
        art = {**_minimal_artifact(), "controller": {"type": _Own.TAG, "anything": [1, "two"]}}
        validate_artifact(art)  # the shipped schema
        jsonschema.Draft202012Validator(generated.generate(builtin=False)).validate(art)
        assert controller_def(_Own.TAG) not in generated.generate(builtin=False)["$defs"]
    finally:
        codec.CODECS.pop(_Own.TAG, None)


def test_a_controller_type_of_ones_own_with_a_fragment_joins_the_generated_schema():
    class WithFragment(_Own):
        TAG = "own-feedback-with-schema-test"
        JSON_SCHEMA = {"title": "an own law", "type": "object", "required": ["gains"],
                       "properties": {"gains": {"description": "its gains", "$ref": "#/$defs/gains"}}}

    try:
        codec.register(WithFragment)
        schema = generated.generate(builtin=False)
        assert controller_def(WithFragment.TAG) in schema["$defs"]
        assert controller_def(WithFragment.TAG) not in generated.generate()["$defs"]  # synth's own file: unchanged
        good = {**_minimal_artifact(), "controller": WithFragment().to_json()}
        jsonschema.Draft202012Validator(schema).validate(good)
        bad = copy.deepcopy(good)
        bad["controller"]["gains"] = 3.0
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.Draft202012Validator(schema).validate(bad)
    finally:
        codec.CODECS.pop(WithFragment.TAG, None)


def test_a_fragment_that_is_not_a_schema_is_refused():
    class Bad(_Own):
        JSON_SCHEMA = "gains"

    with pytest.raises(ArgumentError) as exc:
        assemble([Bad], [])
    assert exc.value.argument == "controllers" and "Bad.JSON_SCHEMA" in str(exc.value)
    with pytest.raises(ArgumentError) as exc:
        codec.register(Bad)
    assert exc.value.argument == "cls" and "JSON_SCHEMA" in str(exc.value) and Bad.TAG not in codec.CODECS


# -- a method's $defs and keys, a certificate's entry ------------------------------------------------

#: The keys and $defs only some methods' artifacts have: none of them is in the common part.
METHOD_SPECIFIC = {"": {"grid", "search", "network"}, "design": {"Q", "R", "N", "discount", "poles", "metzler",
                                                                  "outputs", "grid", "search", "filter_time"},
                   "costs": {"per_mode", "round_robin", "best_periodic", "relaxed_dp"},
                   "certificates": {"riccati_residual", "closed_loop_eigenvalues", "lmi_margin", "lift"},
                   "plant": {"members"}}


def _properties(schema: dict, path: str) -> dict:
    node = schema
    for part in path.split(".") if path else ():
        node = node["properties"][part]
    return node.get("properties", {})


def test_the_base_holds_only_what_every_artifact_has():
    from synth.schema import base_schema

    base = base_schema()
    assert set(_properties(base, "design")) == {"method"}
    assert set(_properties(base, "costs")) == {"guaranteed"}
    assert _properties(base, "certificates") == {}
    assert not {"grid", "search", "network", "member_plant", "block", "point_status", "point_evaluator"} & set(
        base["$defs"])
    schema = artifact_schema()
    for path, keys in METHOD_SPECIFIC.items():
        assert not keys & set(_properties(base, path)), path
        assert keys <= set(_properties(schema, path)), path   # the methods give them back


def test_the_methods_and_certificates_are_where_the_schema_comes_from():
    from synth.certificates import LyapunovMetzlerCertificate, RiccatiCertificate
    from synth.methods.lm_h2 import LM_H2_SCHEMA_DEFS
    from synth.methods.network import NETWORK_SCHEMA_DEFS

    schema = artifact_schema()
    for name, fragment in {**LM_H2_SCHEMA_DEFS, **NETWORK_SCHEMA_DEFS}.items():
        assert schema["$defs"][name] == fragment
    certificates = _properties(schema, "certificates")
    for cls in (RiccatiCertificate, LyapunovMetzlerCertificate):
        for key, fragment in cls.JSON_SCHEMA["properties"].items():
            assert certificates[key] == fragment
    assert _properties(schema, "design")["Q"] == methods.get("lqr").schema_properties["design"]["Q"]
    from synth.certificates.network import NetworkCertificate

    lift = NetworkCertificate.JSON_SCHEMA["properties"]["lift"]
    assert methods.get("lm-h2/network").schema_properties["certificates"]["lift"] == lift
    assert certificates["lift"] == lift and lift["required"] == ["method", "eps"]


def _certificate_validator(cls):
    return jsonschema.Draft202012Validator({**cls.JSON_SCHEMA, "$defs": artifact_schema()["$defs"]})


def test_each_certificate_entry_validates_against_its_own_fragment():
    """Each certificate type describes every key its entry holds, and its fragment checks them."""
    from test_certificates import _json, _lqr, _switched

    from synth.certificates import LyapunovMetzlerCertificate, RiccatiCertificate

    for cls, design in ((RiccatiCertificate, _lqr(0, "sampled")[0]), (LyapunovMetzlerCertificate,
                                                                        _switched("sampled"))):
        entry = _json(design.certificate.to_json())
        assert isinstance(design.certificate, cls)
        assert set(entry) <= set(cls.JSON_SCHEMA["properties"]), cls
        validator = _certificate_validator(cls)
        assert list(validator.iter_errors(entry)) == []
        key = "riccati_residual" if cls is RiccatiCertificate else "lmi_margin"
        assert not validator.is_valid({**entry, key: "small"})
    assert not _certificate_validator(RiccatiCertificate).is_valid({"riccati_residual": -1.0})


class _OwnMethod:
    """A method of one's own as assemble sees it (name, variant, tag and the schema attributes)."""

    name, variant, tag = "own-method", None, "own-method"

    def __init__(self, **attributes):
        self.__dict__.update(attributes)


def test_a_method_of_ones_own_adds_its_defs_and_keys_for_every_artifact():
    own = _OwnMethod(schema_defs={"own_gain": {"title": "a gain", "type": "number", "minimum": 0}},
                     schema_properties={"design": {"own_gain": {"description": "its gain", "$ref": "#/$defs/own_gain"}},
                                        "extra": {"own_time_s": {"description": "its time [s]"}}})
    schema = assemble(codec.CODECS.values(), [*methods.METHODS.values(), own])
    assert schema["$defs"]["own_gain"]["minimum"] == 0
    assert schema["properties"]["extra"]["properties"]["own_time_s"] == {"description": "its time [s]"}
    validator = jsonschema.Draft202012Validator(schema)
    good = {**_minimal_artifact(), "design": {"method": "own-method", "own_gain": 2.0}}
    assert list(validator.iter_errors(good)) == []
    bad = {**good, "design": {"method": "own-method", "own_gain": -1.0}}
    assert [list(e.absolute_path) for e in validator.iter_errors(bad)] == [["design", "own_gain"]]
    # a key keeps its type whatever method wrote it
    other = {**bad, "method": "another", "method_tag": "another", "design": {**bad["design"], "method": "another"}}
    assert not validator.is_valid(other)


def test_a_method_without_fragments_adds_nothing():
    class Bare:
        name, variant, tag = "bare", None, "bare"

    assert assemble([], [Bare()]) == assemble([], [])
    assert assemble([], [_OwnMethod(schema_defs={}, schema_properties={}, artifact_schema=None)]) == assemble([], [])


@pytest.mark.parametrize("attributes, words", [
    ({"schema_properties": {"design": {"Q": {"description": "another Q", "type": "string"}}}},
     ["'design.Q'", "'own-method'", "one key, one schema"]),
    ({"schema_defs": {"grid": {"type": "object"}}}, ["$defs['grid']", "'own-method'"]),
    ({"schema_defs": {"matrix": {"type": "object"}}}, ["$defs['matrix']"]),          # the common part's own
    ({"schema_properties": {"design.nowhere": {"k": {"description": "k"}}}}, ["'design.nowhere'", "no object"]),
    ({"schema_properties": {"design": {"k": "a number"}}}, ["'design.k'", "found str"]),
    ({"schema_defs": ["grid"]}, ["schema_defs", "found list"]),
])
def test_a_fragment_that_contradicts_another_or_names_no_object_is_refused(attributes, words):
    with pytest.raises(ArgumentError) as exc:
        assemble([], [*methods.METHODS.values(), _OwnMethod(**attributes)])
    assert exc.value.argument == "methods"
    assert all(w in str(exc.value) for w in words), exc.value


def test_the_same_schema_from_two_methods_is_one_key():
    lqr = methods.get("lqr")
    same = _OwnMethod(schema_properties={"design": {"Q": lqr.schema_properties["design"]["Q"]}},
                      schema_defs={"grid": methods.get("lm-h2").schema_defs["grid"]})
    assert assemble(codec.CODECS.values(), [*methods.METHODS.values(), same]) == generated.generate(builtin=False)
