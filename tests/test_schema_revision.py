"""The artifact's ``schema_revision``: the additive revision within synth-artifact/1.  A fresh artifact
carries the current one (2); a revision-1 file (written before ``method_tag`` and ``controller.type``)
is migrated when read, in one place (synth.artifact.migrate), and verifies as the fresh one; a
revision synth does not know is refused with one line and the artifact error exit code."""

from __future__ import annotations

import copy
import json

import pytest

import synth
from synth import artifact
from synth.artifact import MIGRATIONS, SCHEMA_REVISION, build_artifact, load_artifact, migrate
from synth.cli import main
from synth.errors import ArtifactError
from synth.parallel import Execution
from synth.pipeline import solve_spec
from synth.spec import parse_spec

LQR = """
[plant]
model = "linear"
A = [[0.0, 1.0], [2.0, 0.0]]
B = [[0.0], [1.0]]
[sampling]
period = 0.1
[design]
method = "lqr"
Q = [[1.0, 0.0], [0.0, 1.0]]
R = [[1.0]]
x0 = [1.0, 0.0]
"""
#: lm-h2 with the hysteresis rule: the controller type a revision-1 file implies by its ``rule``.
HYSTERESIS = """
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


@pytest.fixture(scope="module")
def fresh() -> dict[str, dict]:
    return {name: build_artifact(solve_spec(parse_spec(text), execution=Execution(jobs=1)))
            for name, text in {"lqr": LQR, "hysteresis": HYSTERESIS}.items()}


def _revision_1(art: dict) -> dict:
    """``art`` as synth wrote it before revision 2: no schema_revision, method_tag, controller.type."""
    old = copy.deepcopy(art)
    del old["schema_revision"], old["method_tag"], old["controller"]["type"]
    return old


def _write(tmp_path, art: dict, name: str = "a.json"):
    path = tmp_path / name
    path.write_text(json.dumps(art))
    return path


def _one_error_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    return lines[0]


def test_a_fresh_artifact_carries_the_current_revision(fresh, tmp_path):
    assert SCHEMA_REVISION == 2
    for art in fresh.values():
        assert art["schema"] == "synth-artifact/1" and art["schema_revision"] == 2
        assert list(art)[:2] == ["schema", "schema_revision"]
    written = synth.write(fresh["lqr"], tmp_path / "lqr.json")
    assert json.loads(written.read_text())["schema_revision"] == 2


def test_the_chain_has_one_step_per_earlier_revision():
    assert sorted(MIGRATIONS) == list(range(1, SCHEMA_REVISION))


@pytest.mark.parametrize("name, controller_type", [("lqr", "state-feedback"),
                                                   ("hysteresis", "budgeted-switched-feedback")])
def test_a_revision_1_artifact_is_migrated_and_verifies(name, controller_type, fresh, tmp_path, capsys):
    """Read, a revision-1 file is the fresh artifact again (the tags inferred from its keys), and
    ``synth verify`` passes it with the fresh artifact's rows."""
    art = fresh[name]
    assert art["controller"]["type"] == controller_type
    old = _revision_1(art)
    assert artifact.schema_revision(old) == 1
    path = _write(tmp_path, old)
    loaded = load_artifact(path)
    assert loaded == json.loads(json.dumps(art))
    assert loaded["method_tag"] == art["method"] and loaded["controller"]["type"] == controller_type
    assert "schema_revision" not in old and "type" not in old["controller"]  # migrate copies, never mutates
    rows = [(c.name, c.passed) for c in synth.verify(old)]  # the Python route migrates a dict as load does
    assert rows == [(c.name, c.passed) for c in synth.verify(art)]
    assert all(passed for _, passed in rows) and len(rows) >= 8, rows
    capsys.readouterr()
    assert main(["verify", str(path)]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name, _ in rows) and " passed, 0 failed" in out


def test_migration_leaves_what_it_cannot_infer_for_the_reader(fresh, tmp_path, capsys):
    old = _revision_1(fresh["lqr"])
    old["method"] = "hinf"
    with pytest.raises(ArtifactError) as exc:
        migrate(old)
    assert exc.value.key == "method"
    capsys.readouterr()
    assert main(["verify", str(_write(tmp_path, old))]) == 2
    assert "method: no verifier for method 'hinf'" in _one_error_line(capsys)
    law = migrate({"method": "pfl", "controller": {"type": "pfl", "Kp": 1.0}})
    assert law == {"method": "pfl", "method_tag": "pfl", "controller": {"type": "pfl", "Kp": 1.0}, "schema_revision": 2}
    assert migrate({"method": 3})["schema_revision"] == 2  # not a name: the schema check says so
    assert migrate({"method": "lqr", "controller": {"gains": "x"}})["controller"] == {"type": "state-feedback",
                                                                                      "gains": "x"}


@pytest.mark.parametrize("revision, found", [(99, "99; a newer synth wrote it"), ("two", "'two'"), (0, "0"),
                                             (True, "True"), (2.0, "2.0")])
def test_an_unknown_revision_is_refused_in_one_line(revision, found, fresh, tmp_path, capsys):
    path = _write(tmp_path, {**fresh["lqr"], "schema_revision": revision})
    with pytest.raises(ArtifactError) as exc:
        load_artifact(path)
    assert exc.value.key == "schema_revision"
    capsys.readouterr()
    for command in (["verify", str(path)], ["simulate", str(path)]):
        assert main(command) == 2
        line = _one_error_line(capsys)
        assert line == (f"synth: error: {path}: schema_revision: expected 1 or 2 (the revisions of synth-artifact/1 "
                        f"this synth reads) but found {found}"), line
    with pytest.raises(ArtifactError, match="schema_revision"):
        synth.verify({**fresh["lqr"], "schema_revision": revision})


def test_another_schema_is_still_refused_before_the_revision(fresh, tmp_path, capsys):
    path = _write(tmp_path, {**fresh["lqr"], "schema": "synth-artifact/2", "schema_revision": "two"})
    capsys.readouterr()
    assert main(["verify", str(path)]) == 2
    assert _one_error_line(capsys).endswith("schema: expected schema 'synth-artifact/1' but found 'synth-artifact/2'")


def test_a_revision_2_artifact_must_name_its_method(fresh):
    from synth.schema import validate_artifact

    art = copy.deepcopy(fresh["lqr"])
    del art["method_tag"]
    with pytest.raises(ArtifactError) as exc:
        validate_artifact(art)
    assert exc.value.key == "method_tag" and "missing key" in exc.value.detail
    del art["schema_revision"]
    validate_artifact(art)  # revision 1: no tag to require
