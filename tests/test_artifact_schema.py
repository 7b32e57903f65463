"""The JSON Schema of the artifact (synth/schema/artifact.schema.json): every artifact synth
writes validates against it, and ``synth verify`` rejects one that violates it with exit 2,
one line on stderr naming the offending key, and no traceback."""

from __future__ import annotations

import copy
import json
import re
import tomllib

import jsonschema
import pytest
from conftest import PLANTS_DIR, ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

from synth.artifact import build_artifact, load_artifact, write_artifact
from synth.cli import main
from synth.errors import ArtifactError
from synth.parallel import Execution
from synth.pipeline import solve_spec
from synth.schema import artifact_schema, validate_artifact
from synth.spec import parse_spec

SCHEMA_FILE = ROOT / "synth" / "schema" / "artifact.schema.json"

#: Design specs (identification specs are run by `synth identify`).  The three- and mixed-member
#: networks write the pair's keys with more members and take seconds of references each: their
#: artifacts are validated when the slow tier writes them (write_artifact validates every artifact).
SPECS = sorted(p.name for p in PLANTS_DIR.glob("*.toml") if "identification" not in tomllib.loads(p.read_text())
               and p.name not in ("ip02-trio-network.toml", "ip02-wheel-network.toml"))

#: Smaller sweeps and grids for the slow shipped specs: the same keys and shapes of artifact in a
#: few seconds (the full specs are solved and verified in test_shipped_specs.py).
REDUCED = {
    "analysis": {"theta_u_max_deg": "2.0", "theta_u_step_deg": "2.0", "slice_theta_u_max_deg": "2.0",
                 "slice_theta_u_step_deg": "2.0", "slice_dtheta_u_max": "0.5", "slice_dtheta_u_step": "0.5",
                 "t_final": "0.5"},
    "design.grid": {"step": "0.5"},
}
#: Continuous-time grids (with a ``max``) are coarsened to the same 3 x 3 points.
REDUCED_CONTINUOUS_STEP = "5.0"

LINEAR = '[plant]\nmodel = "linear"\nA = [[0.0, 1.0], [2.0, 0.0]]\nB = [[0.0], [1.0]]\n'
OUT = '[[design.outputs]]\nE = [[1.0, 0.0], [0.0, 0.0]]\nF = [[0.0], [1.0]]\n'
#: Cases the shipped specs do not reach: an infeasible grid (no input reaches an unstable mode,
#: as in test_lm_h2_pipeline.py), three modes (the list-of-points grid), a continuous placement,
#: an lqr without x0 (no guaranteed cost).
EXTRA = {
    "lm-h2-infeasible": ('[plant]\nmodel = "linear"\nA = [[1.5, 0.0], [0.0, 0.5]]\nB = [[0.0], [1.0]]\n'
                         '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\nx0 = [1.0, 1.0]\n' + OUT * 2
                         + "[design.grid]\nstep = 0.5\n"),
    "lm-h2-three-modes": (LINEAR + '[sampling]\nperiod = 0.2\n[design]\nmethod = "lm-h2"\nx0 = [1.0, 0.5]\n'
                          + OUT * 2 + '[[design.outputs]]\nE = [[0.0, 1.0], [0.0, 0.0]]\nF = [[0.0], [0.5]]\n'
                          + "[design.grid]\nstep = 1.0\n"),
    "place-continuous": LINEAR + '[design]\nmethod = "place"\npoles = [[-1.0, 1.0], [-1.0, -1.0]]\n',
    "lqr-without-x0": LINEAR + '[design]\nmethod = "lqr"\nQ = [[1.0, 0.0], [0.0, 1.0]]\nR = [[1.0]]\n',
}


def _reduced(text: str) -> str:
    """The spec text with the sweeps of :data:`REDUCED` (only keys the spec sets are changed)."""
    out, table, continuous = [], "", "max =" in text
    for line in text.splitlines():
        head = re.match(r"\s*\[+([^\]]+)\]+", line)
        if head:
            table = head.group(1).strip()
        key = re.match(r"\s*([A-Za-z_]\w*)\s*=", line)
        if key and key.group(1) in REDUCED.get(table, {}):
            value = REDUCED[table][key.group(1)]
            if table == "design.grid" and continuous:
                value = REDUCED_CONTINUOUS_STEP
            line = f"{key.group(1)} = {value}"
        out.append(line)
    return "\n".join(out) + "\n"


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> dict[str, tuple]:
    """Every shipped spec (reduced) and every extra case, solved and written by write_artifact
    (which validates before writing): name -> (path, artifact as read back)."""
    folder = tmp_path_factory.mktemp("artifacts")
    texts = {name: _reduced((PLANTS_DIR / name).read_text()) for name in SPECS} | EXTRA
    out = {}
    for name, text in texts.items():
        spec = parse_spec(text, source=name)
        path = write_artifact(build_artifact(solve_spec(spec, execution=Execution(jobs=1))), folder / f"{name}.json")
        out[name] = (path, json.loads(path.read_text()))
    return out


def test_schema_file_is_valid_draft_2020_12():
    schema = json.loads(SCHEMA_FILE.read_text())
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(schema)
    assert artifact_schema() == schema


@pytest.mark.parametrize("name", SPECS + sorted(EXTRA))
def test_every_artifact_synth_writes_validates(name, written):
    path, art = written[name]
    jsonschema.validate(art, artifact_schema(), cls=jsonschema.Draft202012Validator)
    assert load_artifact(path) == art


def test_the_artifacts_cover_every_method_status_and_time_base(written):
    arts = [art for _, art in written.values()]
    assert {a["method"] for a in arts} == {"lqr", "place", "lm-h2", "pid", "pfl", "sida-pbc"}
    assert {a["status"] for a in arts} == {"optimal", "infeasible", "unstable"}
    assert {a["sampling_period"] is None for a in arts} == {True, False}
    assert any("analysis" in a and "basin_slice" in a["analysis"] for a in arts)
    assert any("modes" in a.get("grid", {}) for a in arts) and any("p" in a.get("grid", {}) for a in arts)
    infeasible = written["lm-h2-infeasible"][1]
    assert infeasible["controller"] is None
    assert all(c is None for row in infeasible["grid"]["cost"] for c in row)


def test_every_artifact_names_the_method_that_wrote_it(written):
    """``method_tag`` is the registered method (its variant for a network), and the migration of an
    artifact written without it infers the same tag from the artifact alone."""
    from synth import methods

    tags = set()
    for _, art in written.values():
        tag = art["method_tag"]
        assert methods.get(tag).name == art["method"]
        untagged = {k: v for k, v in art.items() if k != "method_tag"}
        assert methods.artifact_tag(untagged) == tag
        tags.add(tag)
    assert tags == {"lqr", "place", "lm-h2", "lm-h2/network", "pid", "pfl", "sida-pbc"}


def test_every_artifact_written_as_revision_1_is_migrated_back_to_itself(written):
    """Without what revision 2 added (schema_revision, method_tag, and the tag of a gain controller:
    the laws' entries always named their type), each artifact is migrated back to itself
    (synth.artifact.migrate), the network's tag and coordinator included, and validates."""
    from synth.artifact import migrate
    from synth.controllers.codec import GAIN_TYPES

    types = set()
    for _, art in written.values():
        old = {k: v for k, v in copy.deepcopy(art).items() if k not in ("schema_revision", "method_tag")}
        if (old["controller"] or {}).get("type") in GAIN_TYPES:
            del old["controller"]["type"]
        new = migrate(old)
        assert new == art
        validate_artifact(new)
        types.add((art["controller"] or {}).get("type"))
    assert types >= {"state-feedback", "switched-state-feedback", "network-coordinator", "pid", "pfl", "sida-pbc"}


def _set(path: list, value):
    def mutate(art):
        node = art
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = value
    return mutate


def _delete(path: list):
    def mutate(art):
        node = art
        for p in path[:-1]:
            node = node[p]
        del node[path[-1]]
    return mutate


#: (base artifact, mutation, the one line on stderr must contain this)
MUTATIONS = {
    "missing required key": ("lqr-without-x0", _delete(["costs"]), "costs: missing key"),
    "missing nested key": ("lqr-without-x0", _delete(["model", "A"]), "model.A: missing key"),
    "missing conditional key": ("lm-h2-infeasible", _delete(["grid"]), "grid: missing key"),
    "wrong type": ("lqr-without-x0", _set(["name"], 3), "name: expected a string but found the number 3"),
    "gains not a matrix": ("lqr-without-x0", _set(["controller", "gains", 0], [1.0, 2.0]),
                           "controller.gains[0]: expected a matrix"),
    "gains a number": ("lqr-without-x0", _set(["controller", "gains"], 1.0), "controller.gains: expected"),
    "gain entry a string": ("lqr-without-x0", _set(["controller", "gains", 0, 0, 1], "1"),
                            "controller.gains[0][0][1]: expected a number but found the string '1'"),
    "two lqr gains": ("lqr-without-x0", lambda a: a["controller"]["gains"].append([[1.0, 2.0]]),
                      "controller.gains: expected at most 1 item but found 2"),
    "NaN as a string": ("double-integrator-lqr-sampled.toml", _set(["costs", "guaranteed"], "NaN"),
                        "costs.guaranteed: expected a number (or null where infeasible) but found the string 'NaN'"),
    "negative sampling period": ("double-integrator-lqr-sampled.toml", _set(["sampling_period"], -0.1),
                                 "sampling_period: expected a number > 0 but found -0.1"),
    "discretization without sampling": ("lqr-without-x0", _set(["discretization"], {"Ad": [[1.0]], "Bd": [[1.0]]}),
                                        "discretization: unexpected key"),
    "unknown method": ("lqr-without-x0", _set(["method"], "hinf"), "method: no verifier for method 'hinf'"),
    "tag of another method": ("lqr-without-x0", _set(["method_tag"], "lm-h2"),
                              "method_tag: expected a tag of method 'lqr' (lqr), found 'lm-h2'"),
    "status not in the enum": ("lqr-without-x0", _set(["status"], "solved"), "status: expected one of 'optimal'"),
    "optimal without controller": ("lqr-without-x0", _set(["controller"], None),
                                   "controller: expected an object but found null"),
    "grid cost a string": ("lm-h2-infeasible", _set(["grid", "cost", 1, 2], "0.5"),
                           "grid.cost[1][2]: expected a number (or null where infeasible) but found the string"),
    "grid cost infinite": ("lm-h2-three-modes", _set(["grid", "cost", 0], "Infinity"), "grid.cost[0]: expected"),
    "pid gain missing": ("rwp-pid-designed.toml", _delete(["controller", "pendulum", "Kd"]),
                         "controller.pendulum.Kd: missing key"),
}


@pytest.mark.parametrize("case", sorted(MUTATIONS))
def test_verify_rejects_a_schema_violation_naming_the_key(case, written, tmp_path, capsys):
    base, mutate, expected = MUTATIONS[case]
    art = copy.deepcopy(written[base][1])
    mutate(art)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(art))
    capsys.readouterr()
    assert main(["verify", str(path)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    assert lines[0].startswith(f"synth: error: {path}: ") and expected in lines[0], lines[0]
    assert captured.out == ""


def test_the_schema_name_is_checked_first(written, tmp_path, capsys):
    art = copy.deepcopy(written["lqr-without-x0"][1])
    art["schema"] = "synth-artifact/2"
    del art["costs"]
    path = tmp_path / "a.json"
    path.write_text(json.dumps(art))
    assert main(["verify", str(path)]) == 2
    assert "schema: expected schema 'synth-artifact/1' but found 'synth-artifact/2'" in capsys.readouterr().err


def test_write_artifact_refuses_an_artifact_that_violates_the_schema(written, tmp_path):
    art = copy.deepcopy(written["lqr-without-x0"][1])
    art["status"] = "solved"
    with pytest.raises(RuntimeError, match="internal error.*status: expected one of"):
        write_artifact(art, tmp_path / "a.json")
    assert list(tmp_path.iterdir()) == []


def _required_paths(schema: dict, node: dict, inst: dict, prefix: tuple = ()) -> list[tuple]:
    """Keys the schema requires unconditionally, as paths, that ``inst`` holds (objects only)."""
    if "$ref" in node:
        node = {**schema["$defs"][node["$ref"].removeprefix("#/$defs/")], **node}
    out = [prefix + (k,) for k in node.get("required", []) if k in inst]
    for key, sub in node.get("properties", {}).items():
        if isinstance(inst.get(key), dict):
            out += _required_paths(schema, sub, inst[key], prefix + (key,))
    return out


def _dotted(path: tuple) -> str:
    return ".".join(path)


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_deleting_required_keys_is_rejected_naming_one_of_them(written, data):
    """Delete one to three required keys anywhere: the error names one of the deleted keys."""
    base = data.draw(st.sampled_from(["lqr-without-x0", "lm-h2-infeasible", "rwp-pid-designed.toml",
                                      "furuta-sida-pbc.toml"]))
    art = copy.deepcopy(written[base][1])
    paths = _required_paths(artifact_schema(), artifact_schema(), art)
    chosen = data.draw(st.lists(st.sampled_from(paths), min_size=1, max_size=3, unique=True))
    deleted = []
    for path in sorted(chosen, key=len):
        if any(path[:len(d)] == d for d in deleted):
            continue  # its parent is already gone
        _delete(list(path))(art)
        deleted.append(path)
    with pytest.raises(ArtifactError) as exc:
        validate_artifact(art)
    assert exc.value.key in {_dotted(d) for d in deleted}, (exc.value, deleted)
    assert "missing key" in exc.value.detail or exc.value.key == "schema"


# -- docs/artifact.md documents every key ------------------------------------------------------

DOC_FILE = ROOT / "docs" / "artifact.md"
#: Objects whose keys are data, not names of the format: a built-in plant's parameters (named in
#: docs/models.md), an analysis's settings and a sublevel certificate's details (the spec's
#: [analysis] keys), SIDA-PBC's conditions (named by equation).
DATA_KEYED = ("plant.params", "plant.members[].params", "analysis.region_of_attraction.settings",
              "analysis.basin_slice.settings", "analysis.sublevel_certificate.details",
              "certificates.sida_conditions")


def _schema_properties(node, out: set[str]) -> set[str]:
    """Every property name the schema names, anywhere (``$defs``, ``if``/``then``/``else``, ...)."""
    if isinstance(node, dict):
        for key, sub in node.get("properties", {}).items():
            out.add(key)
            _schema_properties(sub, out)
        for key, sub in node.items():
            if key != "properties":
                _schema_properties(sub, out)
    elif isinstance(node, list):
        for sub in node:
            _schema_properties(sub, out)
    return out


def _emitted_paths(value, path: str, out: set[str]) -> set[str]:
    """Every key path of an artifact, list indices as ``[]`` (``grid.best.p``, ``search.evaluations[].phase``)."""
    if isinstance(value, dict):
        for key, sub in value.items():
            p = f"{path}.{key}" if path else key
            out.add(p)
            if p not in DATA_KEYED:
                _emitted_paths(sub, p, out)
    elif isinstance(value, list):
        for sub in value:
            _emitted_paths(sub, path + "[]", out)
    return out


def _documented() -> set[str]:
    """Every key a backquoted key or dotted key path of docs/artifact.md names (each segment,
    indices dropped: `` `grid.best.p` `` documents ``grid``, ``best`` and ``p``)."""
    names: set[str] = set()
    for span in re.findall(r"`([^`\n]+)`", DOC_FILE.read_text()):
        if re.fullmatch(r"[A-Za-z_][\w-]*(\[\w*\])*(\.[A-Za-z_][\w-]*(\[\w*\])*)*", span):
            names.update(re.sub(r"\[\w*\]", "", seg) for seg in span.split("."))
    return names


def test_docs_artifact_md_names_every_key_the_schema_names():
    missing = sorted(_schema_properties(artifact_schema(), set()) - _documented())
    assert not missing, f"docs/artifact.md does not document these schema keys: {missing}"


def test_docs_artifact_md_names_every_key_synth_writes(written):
    paths: set[str] = set()
    for _, art in written.values():
        _emitted_paths(art, "", paths)
    documented = _documented()
    missing = sorted(p for p in paths if not {re.sub(r"\[\]", "", seg) for seg in p.split(".")} <= documented)
    assert not missing, f"docs/artifact.md does not document these keys of written artifacts: {missing}"


def test_the_completeness_check_sees_an_undocumented_key(written):
    """The two tests above would fail on a new key nobody documented."""
    art = copy.deepcopy(written["lqr-without-x0"][1])
    art["certificates"]["an_undocumented_key"] = 1.0
    assert "certificates.an_undocumented_key" in _emitted_paths(art, "", set())
    assert "an_undocumented_key" not in _documented()
    schema = copy.deepcopy(artifact_schema())
    schema["properties"]["certificates"]["properties"]["an_undocumented_key"] = {"type": "number"}
    assert "an_undocumented_key" in _schema_properties(schema, set()) - _documented()


def _applying(schema: dict, node) -> list[dict]:
    """The subschemas that apply where ``node`` does: itself, what it refers to, and the branches of
    its ``allOf``, ``anyOf``, ``oneOf`` and ``if``/``then``/``else``."""
    if not isinstance(node, dict):
        return []
    out = [node]
    ref = node.get("$ref")
    if isinstance(ref, str) and ref.startswith("#/$defs/"):
        out += _applying(schema, schema["$defs"][ref.removeprefix("#/$defs/")])
    for key in ("allOf", "anyOf", "oneOf"):
        for sub in node.get(key, []):
            out += _applying(schema, sub)
    for key in ("then", "else"):
        out += _applying(schema, node.get(key))
    return out


def _keys_without_description(schema: dict, value, nodes: list, path: str = "", out=None) -> set[str]:
    """The key paths of ``value`` (``[]`` for list items) that no subschema applying at their place
    describes (a property with a title or description); below :data:`DATA_KEYED`, keys are data."""
    out = set() if out is None else out
    nodes = [n for node in nodes for n in _applying(schema, node)]
    if isinstance(value, dict):
        for key, sub in value.items():
            p = f"{path}.{key}" if path else key
            subs = [n["properties"][key] for n in nodes if isinstance(n.get("properties"), dict)
                    and key in n["properties"]]
            if not any(isinstance(s, dict) and ("title" in s or "description" in s) for s in subs):
                out.add(p)
            if p not in DATA_KEYED:
                _keys_without_description(schema, sub, subs, p, out)
    elif isinstance(value, list):
        subs = [n["items"] for n in nodes if isinstance(n.get("items"), dict)]
        for sub in value:
            _keys_without_description(schema, sub, subs, path + "[]", out)
    return out


def test_the_schema_describes_every_key_synth_writes_where_it_writes_it(written):
    """Every key of every fresh artifact (its path, not only its name) has a description in the schema:
    the common part's, a controller type's, a certificate type's or a method's."""
    schema = artifact_schema()
    missing: set[str] = set()
    for _, art in written.values():
        _keys_without_description(schema, art, [schema], out=missing)
    assert not missing, f"keys of written artifacts the schema does not describe: {sorted(missing)}"


def test_the_description_check_sees_an_undescribed_key(written):
    schema = artifact_schema()
    art = copy.deepcopy(written["ip02-pair-network.toml"][1])
    assert _keys_without_description(schema, art, [schema]) == set()
    art["certificates"]["lift"]["an_undescribed_key"] = 1.0
    art["network"]["members"][1]["another"] = 2.0
    art["grid"]["best"]["third"] = 3.0
    art["plant"]["params_like"] = {"x": 1.0}
    art["controller"]["rule_like"] = 0
    assert _keys_without_description(schema, art, [schema]) == {
        "certificates.lift.an_undescribed_key", "network.members[].another", "grid.best.third", "plant.params_like",
        "plant.params_like.x", "controller.rule_like"}
    # a key named elsewhere in the schema is not described here: the check follows the path
    art = copy.deepcopy(written["lqr-without-x0"][1])
    art["design"]["lmi_margin"] = [1.0]
    assert _keys_without_description(schema, art, [schema]) == {"design.lmi_margin"}


def _undescribed(node, path: str = "") -> list[str]:
    """Properties the schema defines (not those an ``if`` tests or the top-level ``allOf``
    narrows) that have neither a title nor a description."""
    out = []
    if isinstance(node, dict):
        for key, sub in node.get("properties", {}).items():
            if isinstance(sub, dict) and "title" not in sub and "description" not in sub:
                out.append(f"{path}/{key}")
            out += _undescribed(sub, f"{path}/{key}")
        for key, sub in node.items():
            if key not in ("properties", "if") and not (key == "allOf" and path == ""):
                out += _undescribed(sub, f"{path}/{key}")
    elif isinstance(node, list):
        for i, sub in enumerate(node):
            out += _undescribed(sub, f"{path}[{i}]")
    return out


def test_every_property_the_schema_defines_has_a_title_or_description():
    assert not _undescribed(artifact_schema())


def test_a_network_artifacts_certificates_are_its_certificate_types_entry(written):
    """The network's certificate type describes every key of the entry it writes, and checks them."""
    from synth.certificates.network import NetworkCertificate

    entry = written["ip02-pair-network.toml"][1]["certificates"]
    assert set(entry) == set(NetworkCertificate.JSON_SCHEMA["properties"])
    validator = jsonschema.Draft202012Validator({**NetworkCertificate.JSON_SCHEMA, "$defs": artifact_schema()["$defs"]})
    assert list(validator.iter_errors(entry)) == []
    assert not validator.is_valid({**entry, "lift": {**entry["lift"], "method": "guess"}})
