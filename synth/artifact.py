"""The JSON artifact: what ``synth solve`` writes and ``synth verify`` reads.

The fixed part is in ``CONTRACT.md`` (schema ``synth-artifact/1``); this
module adds provenance (package version, spec hash, solver), the plant
description needed to rebuild the nonlinear model, the design inputs, the
simulation settings and the certificates.  Files are written atomically:
to a temporary file in the target folder, then renamed.
"""

from __future__ import annotations

import datetime as _dt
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
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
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
    """Write ``art`` as JSON to ``path`` atomically (temporary file, then rename).

    Raises
    ------
    SpecError
        If the target folder does not exist or is not writable.
    ValueError
        If ``art`` holds NaN or infinity (the format forbids them).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise SpecError(f"cannot write the artifact: folder {str(folder)!r} does not exist", key="--out")
    text = json.dumps(art, indent=1, allow_nan=False)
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
    """Read an artifact; :class:`SpecError` if unreadable, not JSON or of another schema."""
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
    return art


def _reject_constant(name: str):
    raise ValueError(f"the artifact holds {name}, which the format forbids (use null)")


def cost_from_artifact_outputs(outputs: list[dict], n: int) -> list[QuadraticCost]:
    """Sampled costs ``[Ed Fd]'[Ed Fd]`` from ``discretization.outputs``."""
    return [QuadraticCost.from_output(o["Ed"], o["Fd"]) for o in outputs]
