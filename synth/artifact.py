"""The JSON artifact: what ``synth solve`` writes and ``synth verify`` reads.

The part other tools rely on is fixed (schema ``synth-artifact/1``, ``docs/artifact.md``);
this module adds provenance (package version, spec hash, solver), the plant description needed
to rebuild the nonlinear model, the design inputs, the simulation settings and the
certificates.  The method's own entries come from its module (:mod:`synth.methods`).  Files are
written atomically (:mod:`synth.jsonfile`).

Every artifact is checked against the JSON Schema (:mod:`synth.schema`): when it is read
(:func:`load_artifact`, hence ``synth verify``, ``simulate`` and ``plot``) and before it is
written (:func:`write_artifact`).
"""

from __future__ import annotations

import datetime as dt
import json
import platform
from pathlib import Path
from typing import Any

import numpy as np

from synth import methods
from synth.errors import ArtifactError
from synth.jsonfile import jsonable, read_json, write_json
from synth.linear import SwitchedModel
from synth.schema import SCHEMA_FILE, validate_artifact

SCHEMA = "synth-artifact/1"


def _mat(M) -> list:
    return np.asarray(M, float).tolist()


def build_artifact(solved) -> dict[str, Any]:
    """Assemble the artifact dict of a solved spec.

    Parameters
    ----------
    solved : synth.pipeline.Solved
    """
    import scipy

    import synth

    spec, pm, design = solved.spec, solved.plant, solved.design
    method = methods.get(design.method)
    parts = method.entries(design)
    model = design.model
    dm = design.design_model
    switched = isinstance(model, SwitchedModel)
    # a switched plant: mode 1 in A, B (what a reader of one plant expects), every mode in modes
    A, B = (model.A[0], model.B[0]) if switched else (model.A, model.B)
    art: dict[str, Any] = {
        "schema": SCHEMA,
        "name": spec.name,
        "method": design.method,
        "status": design.status,
        # a plant given in discrete time is not sampled: it has no period (model.discrete)
        "sampling_period": None if model.is_discrete else design.period,
        "model": {
            "A": _mat(A),
            "B": _mat(B),
            "state_names": list(model.state_names),
            "input_names": list(model.input_names),
        },
    }
    if switched:
        art["model"]["modes"] = [{"A": _mat(Ai), "B": _mat(Bi)} for Ai, Bi in zip(model.A, model.B)]
    if model.is_discrete:
        art["model"]["discrete"] = True
    if design.sampled:
        if switched:
            art["discretization"] = {"Ad": _mat(dm.A[0]), "Bd": _mat(dm.B[0]),
                                     "modes": [{"Ad": _mat(Ai), "Bd": _mat(Bi)} for Ai, Bi in zip(dm.A, dm.B)]}
        else:
            art["discretization"] = {"Ad": _mat(dm.A), "Bd": _mat(dm.B)}
        if parts.outputs is not None:
            art["discretization"]["outputs"] = parts.outputs
        if parts.discretization:
            art["discretization"].update(parts.discretization)
    art["controller"] = parts.controller
    art["costs"] = parts.costs
    if parts.grid is not None:
        art["grid"] = parts.grid
    if parts.search is not None:
        art["search"] = parts.search
    if parts.network is not None:
        art["network"] = parts.network
    art["x0"] = None if design.x0 is None else _mat(design.x0)
    art["plant"] = _plant_entry(spec, pm)
    art["design"] = {"method": design.method, **parts.design}
    art["simulation"] = _simulation_entry(spec)
    art["certificates"] = parts.certificates
    if solved.analysis is not None:
        art["analysis"] = solved.analysis
    if parts.extra:
        art["extra"] = parts.extra
    art["provenance"] = {
        "synth_version": synth.__version__,
        "spec_sha256": spec.sha256,
        "spec_path": spec.source,
        "solver": design.solver,
        "created_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }
    return jsonable(art)


def _plant_entry(spec, pm) -> dict[str, Any]:
    entry = _one_plant(spec.plant, pm)
    if pm.members:
        # a network: each member's own description, enough to rebuild its (nonlinear) plant
        entry["members"] = []
        for ms, mm in zip(spec.plant.members, pm.members):
            one = {"name": mm.name, **_one_plant(ms.plant, mm.plant)}
            if mm.plant.plant is None:
                one.update(A=_mat(mm.plant.model.A), B=_mat(mm.plant.model.B))
            one.update(state_names=list(mm.plant.model.state_names), input_names=list(mm.plant.model.input_names))
            entry["members"].append(one)
    return entry


def _one_plant(p, pm) -> dict[str, Any]:
    entry: dict[str, Any] = {"model": p.model}
    if pm.plant is not None:
        entry["param_set"] = p.param_set or type(pm.plant).DEFAULT_SET
        entry["params"] = pm.plant.params()
        entry["linearization"] = p.linearization
    entry["operating_point"] = {"x": _mat(pm.x_eq), "u": _mat(pm.u_eq)}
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


def write_artifact(art: dict[str, Any], path: str | Path) -> Path:
    """Validate ``art`` against the artifact's JSON Schema, then write it atomically.

    Raises
    ------
    ArgumentError
        If the target folder does not exist or is not writable (argument ``path``).
    ValueError
        If ``art`` holds NaN or infinity (the format forbids them).
    RuntimeError
        If ``art`` violates the artifact's JSON Schema: synth built an artifact
        its own readers would reject, which is a bug in synth, not bad input.
    """
    text = json.dumps(art, indent=1, allow_nan=False)
    try:
        validate_artifact(json.loads(text))
    except ArtifactError as exc:
        raise RuntimeError(f"internal error: synth built an artifact that violates its own schema "
                           f"({SCHEMA_FILE}): {exc}. Nothing was written; please report this.") from None
    return write_json(art, path)


def load_artifact(path: str | Path) -> dict[str, Any]:
    """Read an artifact and check it against the JSON Schema.

    Raises
    ------
    ArtifactError
        If the file is unreadable, not JSON, of another ``schema``, or violates
        the JSON Schema (``key`` is the offending key's JSON path).
    """
    path = Path(path)
    if path.is_dir():
        raise ArtifactError("expected an artifact file, found a folder", source=str(path))
    try:
        art = read_json(path)
    except OSError as exc:
        raise ArtifactError(f"cannot read the artifact: {exc.strerror}", source=str(path)) from None
    except UnicodeDecodeError:
        raise ArtifactError("the artifact is not UTF-8 text", source=str(path)) from None
    except json.JSONDecodeError as exc:
        raise ArtifactError(f"not valid JSON: {exc}", source=str(path)) from None
    except ValueError as exc:
        raise ArtifactError(f"the artifact holds {exc}" if "allowed" in str(exc) else str(exc),
                            source=str(path)) from None
    if not isinstance(art, dict):
        raise ArtifactError("expected a JSON object at the top level", source=str(path))
    schema = art.get("schema")
    if schema != SCHEMA:
        raise ArtifactError(f"expected schema {SCHEMA!r} but found {schema!r}", source=str(path), key="schema")
    try:
        validate_artifact(art)
    except ArtifactError as exc:
        raise exc.located(str(path)) from None
    except RecursionError:
        raise ArtifactError("the artifact nests too deeply to be checked", source=str(path)) from None
    return art


#: The ``schema`` of :func:`summary`'s dict (``synth solve --json``).
SUMMARY_SCHEMA = "synth-solve-summary/1"


def _number(v) -> float | None:
    return None if v is None else float(v)


def summary(art: dict[str, Any], path: str | Path | None = None) -> dict[str, Any]:
    """The design in brief, machine-readable (``synth solve --json`` prints it).

    Keys: ``schema`` (:data:`SUMMARY_SCHEMA`), ``name``, ``method``, ``status``, ``time``
    (``"continuous"``, ``"sampled"`` or ``"discrete"``), ``sampling_period`` (s or ``None``),
    ``guaranteed_cost`` (``None`` where the method certifies none), ``references`` (the costs the
    guarantee is compared with, by name: ``per_mode`` a list, ``round_robin``, ``best_periodic``,
    ``relaxed_dp`` (its bound), ``rollout`` (its bound), ``dedicated``; only those the design has),
    ``gains`` (each mode's ``K`` of ``u = u_eq - K (x - x_eq)``, or ``None``), ``metzler``,
    ``switching``, ``closed_loop_eigenvalues`` (lqr and place: of the design model, discrete for a
    sampled design, as ``[re, im]`` pairs; else ``None``),
    ``lines`` (the text summary, one string a line) and ``artifact`` (``path`` as given).
    """
    from synth.methods import get

    per = art.get("sampling_period")
    if (art.get("model") or {}).get("discrete"):
        time = "discrete"
    else:
        time = "continuous" if per is None else "sampled"
    costs = art.get("costs") or {}
    refs: dict[str, Any] = {}
    for key, value in costs.items():
        if key == "guaranteed" or value is None:
            continue
        if key == "per_mode":
            refs[key] = [_number(v) for v in value]
        elif isinstance(value, dict):
            found = value.get("cost", value.get("bound"))
            if found is not None:
                refs[key] = float(found)
        elif isinstance(value, (int, float)):
            refs[key] = float(value)
    ctrl = art.get("controller") or {}
    gains = ctrl.get("gains")
    eig = (art.get("certificates") or {}).get("closed_loop_eigenvalues")  # lqr, place: [re, im] pairs
    lines = get(art["method"]).summary_lines(art) if ctrl else []
    return {
        "schema": SUMMARY_SCHEMA, "name": art.get("name"), "method": art["method"], "status": art["status"],
        "time": time, "sampling_period": _number(per), "guaranteed_cost": _number(costs.get("guaranteed")),
        "references": refs, "gains": gains, "metzler": ctrl.get("metzler"), "switching": ctrl.get("switching"),
        "closed_loop_eigenvalues": eig, "lines": lines, "artifact": None if path is None else str(path),
    }


__all__ = ["SCHEMA", "SUMMARY_SCHEMA", "build_artifact", "jsonable", "load_artifact", "summary", "write_artifact"]
