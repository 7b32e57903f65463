"""The JSON artifact: what ``synth solve`` writes and ``synth verify`` reads.

The part other tools rely on is fixed (schema ``synth-artifact/1``, ``docs/artifact.md``);
this module adds provenance (package version, spec hash, solver), the plant description needed
to rebuild the nonlinear model, the design inputs, the simulation settings and the
certificates.  The method's own entries come from its module (:mod:`synth.methods`), read from
the design alone.  One builder makes every artifact: :func:`build_artifact` gives it what a spec
says (name, plant, ``[simulation]``, ``[analysis]``), :func:`to_artifact` and :func:`write` what
Python arguments say of a design made without a spec.  Files are written atomically
(:mod:`synth.jsonfile`).

Every artifact is checked against the JSON Schema (:mod:`synth.schema`): when it is read
(:func:`load_artifact`, hence ``synth verify``, ``simulate`` and ``plot``) and before it is
written (:func:`write_artifact`).
"""

from __future__ import annotations

import datetime as dt
import json
import platform
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from synth import methods
from synth.controllers import codec
from synth.errors import ArgumentError, ArtifactError, DimensionError, SpecError
from synth.jsonfile import jsonable, read_json, write_json
from synth.linear import SwitchedModel
from synth.plants import PLANTS, Plant
from synth.schema import SCHEMA_FILE, validate_artifact
from synth.spec import SimulationSpec, parse_simulation
from synth.synthesis.result import Design

SCHEMA = "synth-artifact/1"
#: The key of the additive revision within :data:`SCHEMA`.
REVISION_KEY = "schema_revision"
#: The revision synth writes: 2 added ``method_tag`` and ``controller.type``; an artifact without
#: ``schema_revision`` is revision 1 (written before them), read through :data:`MIGRATIONS`.
SCHEMA_REVISION = 2


def _mat(M) -> list:
    return np.asarray(M, float).tolist()


#: ``provenance.spec_path`` of an artifact made from a design in Python (``spec_sha256`` is then empty).
PYTHON_SOURCE = "<python>"


def build_artifact(solved) -> dict[str, Any]:
    """Assemble the artifact dict of a solved spec: :func:`to_artifact`'s builder, with the name,
    the plant, the simulation settings and the analysis the spec gave.

    Parameters
    ----------
    solved : synth.pipeline.Solved
    """
    spec, pm = solved.spec, solved.plant
    plant = _plant_entry(spec.plant, pm)
    return _assemble(solved.design, name=spec.name, plant=plant, simulation=_simulation_entry(spec.simulation),
                     analysis=solved.analysis, spec_sha256=spec.sha256, spec_path=spec.source)


def to_artifact(design: Design, *, name: str = "unnamed", plant: Plant | None = None,
                simulation: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The artifact dict of a design made in Python, without a spec (``synth-artifact/1``).

    The same builder as :func:`build_artifact`'s: the method's entries come from the design
    itself, so the artifact validates against the schema and ``synth verify`` checks it as one a
    spec made.  What a spec would add is given here, or takes its default.

    Parameters
    ----------
    design : Design
        What a synthesis function returned (:func:`synth.lqr`, :func:`synth.lm_h2`,
        :func:`synth.network_h2`, ...).
    name : str
        The artifact's ``name``.
    plant : Plant, optional
        The built-in nonlinear plant the design model linearizes (:func:`synth.build_plant`):
        ``synth verify`` then also simulates it, around its operating point.  Default: the
        design's own (a Furuta law's), else none: a plant given by its matrices, at the origin.
    simulation : mapping, optional
        The ``[simulation]`` settings of ``synth verify`` by their spec names (``t_final``,
        ``x0``, ``saturation``, ``noise_std``, ``seed``, ``nonlinear``,
        ``random_initial_states``, ``cutoff``; ``docs/spec.md``); the spec's defaults otherwise.

    Returns
    -------
    dict
        JSON types only; ``provenance.spec_path`` is :data:`PYTHON_SOURCE`.

    Raises
    ------
    ArgumentError
        ``design`` is not a design of a registered method, ``plant`` is not a built-in plant of
        the design model's size, or a ``simulation`` setting is bad (argument ``simulation.<key>``).
    """
    if not isinstance(design, Design):
        raise ArgumentError(f"expected a design (the result of synth.lqr, synth.lm_h2, ...) but found "
                            f"{type(design).__name__}", argument="design")
    if design.method not in methods.METHODS:
        raise ArgumentError(f"expected a design of a registered method ({', '.join(methods.METHODS)}) but found "
                            f"method {design.method!r}", argument="design")
    if not isinstance(name, str):
        raise ArgumentError(f"expected a string but found {type(name).__name__}", argument="name")
    entry = _design_plant_entry(design, design.plant if plant is None else plant)
    return _assemble(design, name=name, plant=entry, simulation=_simulation_entry(_settings(design, simulation)),
                     analysis=None, spec_sha256="", spec_path=PYTHON_SOURCE)


def write(design: Design | Mapping[str, Any], path: str | Path, *, name: str = "unnamed",
          plant: Plant | None = None, simulation: Mapping[str, Any] | None = None) -> Path:
    """Write a design (or an artifact dict) as an artifact file: :func:`to_artifact`, then
    :func:`write_artifact` (validated, atomic).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ArgumentError
        As :func:`to_artifact`, or a target folder that does not exist or is not writable
        (argument ``path``).
    """
    art = dict(design) if isinstance(design, Mapping) else to_artifact(design, name=name, plant=plant,
                                                                        simulation=simulation)
    return write_artifact(art, path)


def _assemble(design: Design, *, name: str, plant: dict[str, Any], simulation: dict[str, Any],
              analysis: dict[str, Any] | None, spec_sha256: str, spec_path: str) -> dict[str, Any]:
    """The one builder: the design's own entries (through its method) and the given rest."""
    import scipy

    import synth

    method = methods.for_design(design)
    parts = method.entries(design)
    model = design.model
    dm = design.design_model
    switched = isinstance(model, SwitchedModel)
    # a switched plant: mode 1 in A, B (what a reader of one plant expects), every mode in modes
    A, B = (model.A[0], model.B[0]) if switched else (model.A, model.B)
    art: dict[str, Any] = {
        "schema": SCHEMA,
        REVISION_KEY: SCHEMA_REVISION,
        "name": name,
        "method": design.method,
        # the registered method that wrote it: what synth verify, simulate and export dispatch on
        methods.TAG_KEY: method.tag,
        "status": design.status,
        # a plant given in discrete time is not sampled: it has no period (model.discrete)
        "sampling_period": design.time.period,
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
    if design.time.discrete:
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
    art["plant"] = plant
    art["design"] = {"method": design.method, **parts.design}
    art["simulation"] = simulation
    art["certificates"] = parts.certificates
    if analysis is not None:
        art["analysis"] = analysis
    if parts.extra:
        art["extra"] = parts.extra
    art["provenance"] = {
        "synth_version": synth.__version__,
        "spec_sha256": spec_sha256,
        "spec_path": spec_path,
        "solver": design.solver,
        "created_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }
    return jsonable(art)


def _plant_entry(p, pm) -> dict[str, Any]:
    """The ``plant`` entry of a spec's ``[plant]`` table and its built plant."""
    entry = _one_plant(p.model, pm.plant, pm.x_eq, pm.u_eq, param_set=p.param_set, linearization=p.linearization)
    if pm.members:
        # a network: each member's own description, enough to rebuild its (nonlinear) plant
        entry["members"] = []
        for ms, mm in zip(p.members, pm.members):
            one = _one_plant(ms.plant.model, mm.plant, mm.x_eq, mm.u_eq, param_set=ms.plant.param_set,
                             linearization=ms.plant.linearization)
            entry["members"].append(_member_entry(mm.name, one, mm.model))
    return entry


def _member_entry(name: str, entry: dict[str, Any], model) -> dict[str, Any]:
    """A network member's ``plant.members`` item: its plant entry, the matrices of a linear one, its names."""
    one = {"name": name, **entry}
    if "params" not in entry:
        one.update(A=_mat(model.A), B=_mat(model.B))
    one.update(state_names=list(model.state_names), input_names=list(model.input_names))
    return one


def _one_plant(model: str, plant: Plant | None, x_eq, u_eq, *, param_set: str | None,
               linearization: str) -> dict[str, Any]:
    entry: dict[str, Any] = {"model": model}
    if plant is not None:
        entry["param_set"] = param_set or type(plant).DEFAULT_SET
        entry["params"] = plant.params()
        entry["linearization"] = linearization
    entry["operating_point"] = {"x": _mat(x_eq), "u": _mat(u_eq)}
    return entry


def _design_plant_entry(design: Design, plant: Plant | None) -> dict[str, Any]:
    """The ``plant`` entry of a design made in Python: its built-in plant, else its matrices at the origin
    (a network: each member's, as its :class:`~synth.network.Member` holds it)."""
    from synth.synthesis.network_h2 import NetworkH2Design

    model = design.model
    if isinstance(design, NetworkH2Design):
        if plant is not None:
            raise ArgumentError("a network's members are its plants (synth.Member): expected no plant",
                                argument="plant")
        entry = _one_plant("network", None, np.zeros(model.n), np.zeros(model.m), param_set=None,
                           linearization="derived")
        entry["members"] = [
            _member_entry(mem.name or f"member {i + 1}",
                          _one_plant("linear", None, mem.x_eq, mem.u_eq, param_set=None, linearization="derived")
                          if mem.plant is None else
                          _builtin_entry(mem.plant, mem.model, f"members[{i}].plant", (mem.x_eq, mem.u_eq)),
                          mem.model)
            for i, mem in enumerate(design.network.members)]
        return entry
    if plant is None:
        kind = "switched" if isinstance(model, SwitchedModel) else "linear"
        return _one_plant(kind, None, np.zeros(model.n), np.zeros(model.m), param_set=None, linearization="derived")
    return _builtin_entry(plant, model, "plant")


def _builtin_entry(plant: Plant, model, argument: str,
                   point: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, Any]:
    """The entry of a built-in ``plant`` whose linear model is ``model``: its parameter set, its parameters,
    its linearization (``printed`` when ``model`` is the seed's printed one), its operating point (``point``,
    or the plant's equilibrium)."""
    if not isinstance(plant, Plant) or type(plant).NAME not in PLANTS:
        raise ArgumentError(f"expected a built-in plant (synth.build_plant: {', '.join(PLANTS)}) but found "
                            f"{type(plant).__name__}", argument=argument)
    cls = type(plant)
    if (len(cls.STATE_NAMES), len(cls.INPUT_NAMES)) != (model.n, model.m) or isinstance(model, SwitchedModel):
        raise DimensionError(f"expected a plant of the design model's {model.n} states and {model.m} inputs but "
                             f"found the {cls.NAME} plant's {len(cls.STATE_NAMES)} and {len(cls.INPUT_NAMES)}",
                             argument=argument)
    params = plant.params()
    named = [k for k, values in cls.PARAM_SETS.items() if cls.from_params(k).params() == params]
    printed = plant.printed_model()
    same = printed is not None and np.array_equal(printed.A, model.A) and np.array_equal(printed.B, model.B)
    x_eq, u_eq = plant.equilibrium() if point is None else point
    return _one_plant(cls.NAME, plant, np.asarray(x_eq, float), np.atleast_1d(np.asarray(u_eq, float)),
                      param_set=cls.DEFAULT_SET if cls.DEFAULT_SET in named or not named else named[0],
                      linearization="printed" if same else "derived")


def _settings(design: Design, simulation: Mapping[str, Any] | None) -> SimulationSpec:
    """The ``simulation`` argument read as a spec's ``[simulation]`` table, its errors named by argument."""
    if simulation is None:
        return SimulationSpec()
    if not isinstance(simulation, Mapping):
        raise ArgumentError(f"expected a mapping of [simulation] settings but found {type(simulation).__name__}",
                            argument="simulation")
    try:
        out = parse_simulation(dict(simulation), period=design.time.step, discrete=design.time.is_given)
    except SpecError as exc:
        raise ArgumentError(exc.detail, argument=exc.key) from None
    if out.x0 is not None and len(out.x0) != design.model.n:
        raise DimensionError(f"expected length {design.model.n} but found {len(out.x0)}", argument="simulation.x0")
    return out


def _simulation_entry(s: SimulationSpec) -> dict[str, Any]:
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
    check_schema(art)
    return write_json(art, path)


def check_schema(art: dict[str, Any]) -> None:
    """Check an artifact synth built against the JSON Schema, as its file would be read.

    Raises
    ------
    ValueError
        If ``art`` holds NaN or infinity (the format forbids them).
    RuntimeError
        If ``art`` violates the schema: a bug in synth, not bad input.
    """
    text = json.dumps(art, indent=1, allow_nan=False)
    try:
        validate_artifact(json.loads(text))
    except ArtifactError as exc:
        raise RuntimeError(f"internal error: synth built an artifact that violates its own schema "
                           f"({SCHEMA_FILE}): {exc}. Please report this (no file was written).") from None


def _revision_1_to_2(art: dict[str, Any]) -> dict[str, Any]:
    """Revision 1 -> 2: the tags a revision-1 artifact lacks, inferred from its keys once, here:
    ``method_tag`` (:func:`synth.methods.artifact_tag`) and ``controller.type``
    (:func:`synth.controllers.codec.controller_type`; a law its method reads has none to infer).
    A method no registered one has is refused as the reader would (naming ``method``); what else
    cannot be inferred is left for the schema check to report, naming the key."""
    out = dict(art)
    if methods.TAG_KEY not in out and isinstance(out.get("method"), str):
        out[methods.TAG_KEY] = methods.artifact_tag(out)
    ctrl = out.get("controller")
    if isinstance(ctrl, Mapping) and "type" not in ctrl:
        try:
            tag = codec.controller_type(ctrl)
        except ArgumentError:
            tag = None
        if tag is not None:
            out["controller"] = {"type": tag, **ctrl}
    out[REVISION_KEY] = 2
    return out


#: The migration chain: revision k -> the function that turns a revision-k artifact into revision k + 1.
MIGRATIONS: dict[int, Callable[[dict[str, Any]], dict[str, Any]]] = {1: _revision_1_to_2}


def schema_revision(art: Mapping[str, Any]) -> int:
    """The revision of ``art`` within :data:`SCHEMA` (1 when it has no ``schema_revision``).

    Raises
    ------
    ArtifactError
        Naming ``schema_revision`` when it is not one this synth reads (a newer revision, or not
        an integer), with the revisions it reads.
    """
    rev = art.get(REVISION_KEY, 1)
    known = range(1, SCHEMA_REVISION + 1)
    if isinstance(rev, bool) or not isinstance(rev, int) or rev not in known:
        newer = isinstance(rev, int) and not isinstance(rev, bool) and rev > SCHEMA_REVISION
        which = " or ".join(map(str, known))
        raise ArtifactError(f"expected {which} (the revisions of {SCHEMA} this synth reads) but found {rev!r:.40}"
                            + ("; a newer synth wrote it" if newer else ""), key=REVISION_KEY)
    return rev


def migrate(art: dict[str, Any]) -> dict[str, Any]:
    """``art`` at the current revision (:data:`SCHEMA_REVISION`): the one place where an artifact of an
    earlier revision of :data:`SCHEMA` is read, through :data:`MIGRATIONS`, one step per revision.
    A current artifact is returned as it is.

    Raises
    ------
    ArtifactError
        As :func:`schema_revision`.
    """
    rev = schema_revision(art)
    while rev < SCHEMA_REVISION:
        art = MIGRATIONS[rev](art)
        rev += 1
    return art


def load_artifact(path: str | Path) -> dict[str, Any]:
    """Read an artifact, bring it to the current revision (:func:`migrate`) and check it against
    the JSON Schema.

    Raises
    ------
    ArtifactError
        If the file is unreadable, not JSON, of another ``schema`` or of a ``schema_revision`` this
        synth does not read, or violates the JSON Schema (``key`` is the offending key's JSON path).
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
        art = migrate(art)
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
    lines = methods.for_artifact(art).summary_lines(art) if ctrl else []
    return {
        "schema": SUMMARY_SCHEMA, "name": art.get("name"), "method": art["method"], "status": art["status"],
        "time": time, "sampling_period": _number(per), "guaranteed_cost": _number(costs.get("guaranteed")),
        "references": refs, "gains": gains, "metzler": ctrl.get("metzler"), "switching": ctrl.get("switching"),
        "closed_loop_eigenvalues": eig, "lines": lines, "artifact": None if path is None else str(path),
    }


__all__ = ["MIGRATIONS", "PYTHON_SOURCE", "REVISION_KEY", "SCHEMA", "SCHEMA_REVISION", "SUMMARY_SCHEMA",
           "build_artifact", "check_schema", "jsonable", "load_artifact", "migrate", "schema_revision", "summary",
           "to_artifact", "write", "write_artifact"]
