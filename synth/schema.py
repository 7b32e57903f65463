"""The JSON Schema of the artifact (``synth/schema/artifact.schema.json``, draft 2020-12):
validation, and a violation explained in one line (the key as a JSON path, what was expected,
what was found, and the condition it sits under)."""

from __future__ import annotations

import functools
import importlib.resources
import json
from typing import Any

from synth.errors import ArtifactError

#: Where the JSON Schema lives inside the package.
SCHEMA_FILE = "schema/artifact.schema.json"


def artifact_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the artifact, as shipped in ``synth/schema``."""
    return json.loads(_schema_text())


@functools.cache
def _schema_text() -> str:
    return importlib.resources.files("synth").joinpath(SCHEMA_FILE).read_text(encoding="utf-8")


@functools.cache
def _validator():
    from jsonschema import Draft202012Validator

    return Draft202012Validator(artifact_schema())


def validate_artifact(art: Any) -> None:
    """Check a parsed artifact against the JSON Schema.

    Only the most relevant violation is reported (``jsonschema.exceptions.best_match``).
    The schema cannot relate shapes to each other (``K`` is ``m x n``): ``synth verify``
    checks those when it rebuilds the models.

    Raises
    ------
    ArtifactError
        With ``key`` the JSON path of the offending key (``controller.gains[0]``,
        ``costs.guaranteed``) and a message saying what was expected and found.
    """
    from jsonschema.exceptions import best_match

    validator = _validator()
    error = best_match(validator.iter_errors(art), key=_relevance)
    if error is not None:
        key, message = _explain(error, art, validator.schema)
        raise ArtifactError(message, key=key or None)


def _relevance(error):
    """``best_match``'s ranking, after one rule: a key's own violation comes before what a
    condition on another key demands (a negative ``sampling_period`` is reported as such,
    not as the ``discretization`` that a sampled design must have)."""
    from jsonschema.exceptions import relevance

    conditional = any(step in ("then", "else") for step in error.absolute_schema_path)
    return (not conditional, *relevance(error))


def _json_path(parts) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


_TYPE_WORDS = {"number": "a number", "integer": "an integer", "string": "a string", "array": "a list",
               "object": "an object", "boolean": "true or false", "null": "null"}
_NON_FINITE = {"nan", "inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}


def _found(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, str):
        return f"the string {value!r:.60}"
    if isinstance(value, list):
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    if isinstance(value, dict):
        return "an object"
    return repr(value)


def _condition(node: dict) -> list[str]:
    """The ``if`` of an ``if``/``then``/``else`` in words: ``["method is 'lqr'"]``."""
    cond = node.get("if", {})
    parts = []
    for key, sub in cond.get("properties", {}).items():
        if "const" in sub:
            parts.append(f"{key} is {sub['const']!r}")
        elif "const" in sub.get("not", {}):
            parts.append(f"{key} is not {sub['not']['const']!r}")
        elif sub.get("type") == "number":
            parts.append(f"{key} is a number")
    return parts or [f"{k} is present" for k in cond.get("required", [])]


def _context(error, schema: dict) -> str:
    """The conditions of the ``if``/``then``/``else`` the failing keyword sits in, in words:
    ``when method is 'lm-h2' and sampling_period is a number``."""
    node: Any = schema
    when: list[str] = []
    unless: list[str] = []
    for step in error.absolute_schema_path:
        if isinstance(node, dict) and step in ("then", "else") and "if" in node:
            (when if step == "then" else unless).extend(_condition(node))
        if (isinstance(node, dict) and step in node) or (
                isinstance(node, list) and isinstance(step, int) and step < len(node)):
            node = node[step]
        elif isinstance(node, dict) and isinstance(node.get("$ref"), str) and node["$ref"].startswith("#/$defs/"):
            node = schema["$defs"].get(node["$ref"][len("#/$defs/"):], {})
            node = node.get(step) if isinstance(node, dict) else None
        else:
            break
    parts = ([f"when {' and '.join(when)}"] if when else []) + ([f"unless {' or '.join(unless)}"] if unless else [])
    return ", ".join(parts)


def _explain(error, art: Any, schema: dict) -> tuple[str, str]:
    """``(key, message)`` for a schema violation."""
    path = list(error.absolute_path)
    v, expected, inst = error.validator, error.validator_value, error.instance
    sub = error.schema if isinstance(error.schema, dict) else {}
    if v == "type" and sub == schema["$defs"]["row"] and path and isinstance(path[-1], int):
        # a row that is not a list: the enclosing value is not a matrix (say, a flat vector)
        row = path.pop()
        parent = _json_at(art, path)
        what = ("a flat list of numbers" if isinstance(parent, list) and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in parent)
            else f"{_found(parent)} whose item {row} is {_found(inst)}")
        message = f"expected {schema['$defs']['matrix']['title']} but found {what}"
    elif v == "required":
        missing = next((k for k in expected if isinstance(inst, dict) and k not in inst), expected[0])
        path.append(missing)
        message = "missing key in the artifact"
    elif v == "type":
        types = [expected] if isinstance(expected, str) else list(expected)
        want = sub.get("title") or " or ".join(_TYPE_WORDS.get(t, t) for t in types)
        message = f"expected {want} but found {_found(inst)}"
        if isinstance(inst, str) and inst.strip().lower() in _NON_FINITE:
            message += " (the format forbids NaN and infinities; an infeasible value is null)"
    elif v == "enum":
        message = f"expected one of {', '.join(repr(x) for x in expected)} but found {_found(inst)}"
    elif v == "const":
        message = f"expected {expected!r} but found {_found(inst)}"
    elif v in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"):
        op = {"minimum": ">=", "exclusiveMinimum": ">", "maximum": "<=", "exclusiveMaximum": "<"}[v]
        kind = "an integer" if sub.get("type") == "integer" else "a number"
        message = f"expected {kind} {op} {expected!r} but found {inst!r}"
    elif v in ("minItems", "maxItems"):
        bound = "at least" if v == "minItems" else "at most"
        items = f"{bound} {expected} item{'s' if expected != 1 else ''}"
        want = f"{sub['title']}, with {items}," if "title" in sub else items
        message = f"expected {want} but found {len(inst)}"
    elif v == "minLength":
        message = f"expected a non-empty string but found {_found(inst)}"
    elif v == "not" and "description" in sub:
        return _json_path(path), f"unexpected key: {sub['description']}"
    else:
        message = error.message
    context = _context(error, schema)
    if context:
        message += f" ({context})"
    return _json_path(path), message


def _json_at(doc: Any, path: list) -> Any:
    for p in path:
        doc = doc[p]
    return doc

