"""The JSON artifact: what ``synth solve`` writes and ``synth verify`` reads.

The fixed part is in ``CONTRACT.md`` (schema ``synth-artifact/1``); this
module adds provenance (package version, spec hash, solver), the plant
description needed to rebuild the nonlinear model, the design inputs, the
simulation settings and the certificates.  Files are written atomically:
to a temporary file in the target folder, then renamed.

Every artifact is checked against the JSON Schema shipped as
``synth/schema/artifact.schema.json`` (:func:`artifact_schema`): when it is
read (:func:`load_artifact`, hence ``synth verify``, ``simulate`` and ``plot``)
and before it is written (:func:`write_artifact`).
"""

from __future__ import annotations

import datetime as _dt
import functools
import importlib.resources
import json
import math
import os
import platform
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from synth.errors import SpecError
from synth.sampling import QuadraticCost
from synth.synthesis.result import Design

SCHEMA = "synth-artifact/1"
#: Where the JSON Schema of :data:`SCHEMA` lives inside the package.
SCHEMA_FILE = "schema/artifact.schema.json"


def _mat(M) -> list:
    return np.asarray(M, float).tolist()


def _cplx(values) -> list[list[float]]:
    return [[float(np.real(z)), float(np.imag(z))] for z in np.asarray(values, complex).ravel()]


def jsonable(value: Any) -> Any:
    """Convert numpy values to JSON types; NaN and infinities become ``None``."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        if np.iscomplexobj(value):
            return _cplx(value)
        return jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, complex):
        return [value.real, value.imag]
    return value


def build_artifact(spec, plant_model, design: Design) -> dict[str, Any]:
    """Assemble the artifact dict for a design made from ``spec``.

    Parameters
    ----------
    spec : synth.spec.Spec
    plant_model : synth.pipeline.PlantModel
    design : Design
    """
    import synth

    model = design.model
    art: dict[str, Any] = {
        "schema": SCHEMA,
        "name": spec.name,
        "method": design.method,
        "status": design.status,
        "sampling_period": design.period,
        "model": {
            "A": _mat(model.A),
            "B": _mat(model.B),
            "state_names": list(model.state_names),
            "input_names": list(model.input_names),
        },
    }
    if design.sampled:
        outputs = []
        for c in design.costs:
            Ed, Fd = c.factor()
            outputs.append({"Ed": _mat(Ed), "Fd": _mat(Fd)})
        art["discretization"] = {
            "Ad": _mat(design.design_model.A),
            "Bd": _mat(design.design_model.B),
            "outputs": outputs,
        }
    ctrl = design.controller
    if design.law is not None:
        art["controller"] = design.law
    elif ctrl is not None:
        c: dict[str, Any] = {"gains": [_mat(K) for K in ctrl.gains]}
        if design.method == "lm-h2":
            c["lyapunov"] = [_mat(P) for P in ctrl.lyapunov]
            c["metzler"] = _mat(design.metzler)
            c["switching"] = "argmin_i x' P_i x"
        elif "P" in design.certificates:
            c["lyapunov"] = [_mat(design.certificates["P"])]
        c["law"] = "u = u_eq - K (x - x_eq)"
        art["controller"] = c
    else:
        art["controller"] = None
    if design.sampled and not design.costs:
        del art["discretization"]["outputs"]
    costs: dict[str, Any] = {"guaranteed": design.guaranteed}
    if design.per_mode:
        costs["per_mode"] = [None if v is None else float(v) for v in design.per_mode]
    elif design.guaranteed is not None:
        costs["per_mode"] = [design.guaranteed]
    art["costs"] = costs
    if design.grid is not None:
        art["grid"] = design.grid
    art["x0"] = None if design.x0 is None else _mat(design.x0)
    art["plant"] = _plant_entry(spec, plant_model)
    art["design"] = _design_entry(spec, design)
    art["simulation"] = _simulation_entry(spec)
    art["certificates"] = _certificates(design)
    if design.analysis is not None:
        art["analysis"] = design.analysis
    if design.extra:
        art["extra"] = design.extra
    art["provenance"] = {
        "synth_version": synth.__version__,
        "spec_sha256": spec.sha256,
        "spec_path": spec.source,
        "solver": design.solver,
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": __import__("scipy").__version__,
    }
    return jsonable(art)


def _plant_entry(spec, pm) -> dict[str, Any]:
    p = spec.plant
    entry: dict[str, Any] = {"model": p.model}
    if pm.plant is not None:
        entry["param_set"] = p.param_set or type(pm.plant).DEFAULT_SET
        entry["params"] = pm.plant.params()
        entry["linearization"] = p.linearization
    entry["operating_point"] = {"x": _mat(pm.x_eq), "u": _mat(pm.u_eq)}
    return entry


def _design_entry(spec, design: Design) -> dict[str, Any]:
    d = spec.design
    entry: dict[str, Any] = {"method": d.method}
    if d.method == "lqr":
        c = design.continuous_costs[0]
        entry.update(Q=_mat(c.Q), R=_mat(c.R), N=_mat(c.N))
    elif d.method == "place":
        entry["poles"] = _cplx(d.poles)
    elif d.method in ("pid", "pfl", "sida-pbc"):
        entry.update(d.params)
    elif d.method == "lm-h2":
        entry["outputs"] = [{"E": _mat(o.E), "F": _mat(o.F)} for o in d.outputs]
        entry["grid"] = {"step": d.grid_step, "max": d.grid_max}
        entry["formulation"] = d.formulation
    return entry


def _simulation_entry(spec) -> dict[str, Any]:
    s = spec.simulation
    return {
        "t_final": s.t_final,
        "x0": None if s.x0 is None else _mat(s.x0),
        "saturation": s.saturation,
        "noise_std": None if s.noise_std is None else _mat(s.noise_std),
        "seed": s.seed,
        "nonlinear": s.nonlinear,
        "random_initial_states": s.random_initial_states,
        "cutoff": s.cutoff,
    }


def _certificates(design: Design) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, val in design.certificates.items():
        if key == "P":
            continue
        if isinstance(val, np.ndarray) and np.iscomplexobj(val):
            out[key] = _cplx(val)
        else:
            out[key] = val
    return out


def write_artifact(art: dict[str, Any], path: str | Path) -> Path:
    """Validate ``art`` against the artifact's JSON Schema, then write it atomically.

    Raises
    ------
    SpecError
        If the target folder does not exist or is not writable.
    ValueError
        If ``art`` holds NaN or infinity (the format forbids them).
    RuntimeError
        If ``art`` violates the artifact's JSON Schema: synth built an artifact
        its own readers would reject, which is a bug in synth, not bad input.
    """
    text = json.dumps(art, indent=1, allow_nan=False)
    try:
        validate_artifact(json.loads(text))
    except SpecError as exc:
        raise RuntimeError(f"internal error: synth built an artifact that violates its own schema "
                           f"({SCHEMA_FILE}): {exc}. Nothing was written; please report this.") from None
    return write_json(art, path)


def write_json(obj: Any, path: str | Path) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically (temporary file, then rename).

    Used for every JSON file synth writes (artifacts, identification results,
    check tables): a reader never sees a half-written file.

    Raises
    ------
    SpecError
        If the target folder does not exist or is not writable.
    ValueError
        If ``obj`` holds NaN or infinity (JSON forbids them).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise SpecError(f"cannot write {path.name}: folder {str(folder)!r} does not exist", key="--out")
    text = json.dumps(obj, indent=1, allow_nan=False)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise SpecError(f"cannot write the artifact in {str(folder)!r}: {exc.strerror}", key="--out") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def load_artifact(path: str | Path) -> dict[str, Any]:
    """Read an artifact and check it against the JSON Schema.

    Raises
    ------
    SpecError
        If the file is unreadable, not JSON, of another ``schema``, or violates
        the JSON Schema (:func:`validate_artifact`; ``key`` is the offending key).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(f"cannot read the artifact: {exc.strerror}", source=str(path)) from None
    except UnicodeDecodeError:
        raise SpecError("the artifact is not UTF-8 text", source=str(path)) from None
    try:
        art = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise SpecError(f"not valid JSON: {exc}", source=str(path)) from None
    except ValueError as exc:
        raise SpecError(str(exc), source=str(path)) from None
    if not isinstance(art, dict):
        raise SpecError("expected a JSON object at the top level", source=str(path))
    schema = art.get("schema")
    if schema != SCHEMA:
        raise SpecError(f"expected schema {SCHEMA!r} but found {schema!r}", source=str(path), key="schema")
    try:
        validate_artifact(art)
    except SpecError as exc:
        raise exc.located(str(path)) from None
    return art


def _reject_constant(name: str):
    raise ValueError(f"the artifact holds {name}, which the format forbids (use null)")


def artifact_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of :data:`SCHEMA`, as shipped in ``synth/schema``."""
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
    SpecError
        With ``key`` the JSON path of the offending key (``controller.gains[0]``,
        ``costs.guaranteed``) and a message saying what was expected and found.
    """
    from jsonschema.exceptions import best_match

    validator = _validator()
    error = best_match(validator.iter_errors(art), key=_relevance)
    if error is not None:
        key, message = _explain(error, art, validator.schema)
        raise SpecError(message, key=key or None)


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


def cost_from_artifact_outputs(outputs: list[dict], n: int) -> list[QuadraticCost]:
    """Sampled costs ``[Ed Fd]'[Ed Fd]`` from ``discretization.outputs``."""
    return [QuadraticCost.from_output(o["Ed"], o["Fd"]) for o in outputs]
