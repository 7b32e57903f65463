"""Spec files: TOML in, a validated :class:`Spec` out.

Validation is strict: an unknown key is an error (with a suggestion when it
looks like a typo), so a misspelt weight never passes silently.  Checks that
need the plant's size (matrix shapes, pole counts) happen when the design is
built, with the same kind of message: the key, what was expected, what was
found.  See ``docs/spec.md`` for every key.
"""

from __future__ import annotations

import difflib
import hashlib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from synth.errors import SpecError
from synth.linear import as_matrix, as_vector

METHODS = ("lqr", "place", "lm-h2", "pid", "pfl", "sida-pbc")
BUILTIN_MODELS = ("cartpole", "furuta", "reaction_wheel")
MODELS = ("linear", *BUILTIN_MODELS)

# Allowed keys of each table. A value of dict means a sub-table with its own keys.
_TOP_KEYS = {"name", "description", "plant", "sampling", "design", "simulation", "analysis"}
_PLANT_KEYS = {"model", "A", "B", "param_set", "params", "linearization", "state_names", "input_names"}
_SAMPLING_KEYS = {"period"}
_DESIGN_KEYS = {
    "lqr": {"method", "Q", "R", "N", "x0"},
    "place": {"method", "poles", "x0"},
    "lm-h2": {"method", "x0", "outputs", "grid", "formulation"},
    "pid": {"method", "x0", "filter_time", "antiwindup", "saturation", "pendulum", "wheel"},
    "pfl": {"method", "x0", "collocated", "Kp", "Kd", "filter_time"},
    "sida-pbc": {"method", "x0", "k_e", "k_a", "K_k", "k_u", "K_p", "K_I", "filter_time"},
}
_ANALYSIS_KEYS = {"theta_u_max_deg", "theta_u_step_deg", "t_final", "filter_time", "slice_theta_u_max_deg",
                  "slice_theta_u_step_deg", "slice_dtheta_u_max", "slice_dtheta_u_step"}
_PID_LOOP_KEYS = {"Kp", "Ki", "Kd"}
_OUTPUT_KEYS = {"E", "F"}
_GRID_KEYS = {"step", "max"}
_SIM_KEYS = {"t_final", "x0", "saturation", "noise_std", "seed", "nonlinear", "random_initial_states", "cutoff"}


@dataclass(frozen=True)
class PlantSpec:
    """The ``[plant]`` table."""

    model: str
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    param_set: str | None = None
    params: dict[str, float] = field(default_factory=dict)
    linearization: str = "derived"
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()


@dataclass(frozen=True)
class OutputSpec:
    """One ``[[design.outputs]]`` table: ``z_i = E_i x + F_i u``."""

    E: np.ndarray
    F: np.ndarray


@dataclass(frozen=True)
class DesignSpec:
    """The ``[design]`` table (fields used depend on ``method``)."""

    method: str
    Q: np.ndarray | None = None
    R: np.ndarray | None = None
    N: np.ndarray | None = None
    poles: np.ndarray | None = None
    x0: np.ndarray | None = None
    outputs: tuple[OutputSpec, ...] = ()
    grid_step: float | None = None
    grid_max: float | None = None
    formulation: str = "compact"
    #: Method-specific settings of the controllers given by their gains (``pid``, ``pfl``,
    #: ``sida-pbc``), validated for keys and types here and for values by the controller.
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SimulationSpec:
    """The optional ``[simulation]`` table used by ``synth verify`` and ``synth simulate``."""

    t_final: float | None = None
    x0: np.ndarray | None = None
    saturation: float | None = None
    noise_std: np.ndarray | None = None
    seed: int = 0
    nonlinear: bool = True
    random_initial_states: int = 20
    cutoff: float | None = None


@dataclass(frozen=True)
class Spec:
    """A validated spec file."""

    name: str
    plant: PlantSpec
    period: float | None
    design: DesignSpec
    simulation: SimulationSpec
    description: str = ""
    #: The optional ``[analysis]`` table: a region-of-attraction sweep (built-in pendulums).
    analysis: dict[str, float] | None = None
    source: str = "<string>"
    sha256: str = ""
    raw: dict[str, Any] = field(default_factory=dict)


def load_spec(path: str | Path) -> Spec:
    """Read and validate a spec file.

    Raises
    ------
    SpecError
        Unreadable file, malformed TOML, unknown or missing keys, values of
        the wrong type; the message starts with the file name.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SpecError(f"cannot read the spec file: {exc.strerror}", source=str(path)) from None
    return parse_spec(data, source=str(path))


def parse_spec(data: bytes | str, *, source: str = "<string>") -> Spec:
    """Validate spec text (TOML). See :func:`load_spec`."""
    raw_bytes = data.encode() if isinstance(data, str) else data
    try:
        text = raw_bytes.decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError("the spec file is not UTF-8 text", source=source) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"malformed TOML: {exc}", source=source) from None
    try:
        spec = _parse(raw)
    except SpecError as exc:
        raise exc.located(source) from None
    return Spec(
        name=spec.name,
        plant=spec.plant,
        period=spec.period,
        design=spec.design,
        simulation=spec.simulation,
        description=spec.description,
        analysis=spec.analysis,
        source=source,
        sha256=hashlib.sha256(raw_bytes).hexdigest(),
        raw=raw,
    )


# -- helpers -------------------------------------------------------------------------------

def _check_keys(table: dict, allowed: set[str], where: str) -> None:
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, sorted(allowed), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            full = f"{where}.{key}" if where else key
            raise SpecError(f"unknown key{hint}; expected one of: {', '.join(sorted(allowed))}", key=full)


def _table(value: Any, key: str) -> dict:
    if not isinstance(value, dict):
        raise SpecError(f"expected a table, found {type(value).__name__} {value!r:.40}", key=key)
    return value


def _number(value: Any, key: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"expected a number, found {type(value).__name__} {value!r:.40}", key=key)
    v = float(value)
    if not math.isfinite(v):
        raise SpecError(f"expected a finite number, found {value}", key=key)
    if positive and v <= 0:
        raise SpecError(f"expected a number > 0, found {value}", key=key)
    if nonnegative and v < 0:
        raise SpecError(f"expected a number >= 0, found {value}", key=key)
    return v


def _string(value: Any, key: str, choices: tuple[str, ...] | None = None) -> str:
    if not isinstance(value, str):
        raise SpecError(f"expected a string, found {type(value).__name__} {value!r:.40}", key=key)
    if choices is not None and value not in choices:
        close = difflib.get_close_matches(value, choices, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise SpecError(f"unknown value {value!r}{hint}; expected one of: {', '.join(choices)}", key=key)
    return value


def _names(value: Any, key: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise SpecError("expected a list of strings", key=key)
    return tuple(value)


def _parse(raw: dict) -> Spec:
    if "identification" in raw:
        raise SpecError("this is an identification spec: run `synth identify` on it, not `synth solve`",
                        key="identification")
    _check_keys(raw, _TOP_KEYS, "")
    for req in ("plant", "design"):
        if req not in raw:
            raise SpecError(f"missing the [{req}] table", key=req)
    name = raw.get("name", "unnamed")
    if not isinstance(name, str):
        raise SpecError("expected a string", key="name")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise SpecError("expected a string", key="description")
    plant = _parse_plant(_table(raw["plant"], "plant"))
    period = None
    if "sampling" in raw:
        samp = _table(raw["sampling"], "sampling")
        _check_keys(samp, _SAMPLING_KEYS, "sampling")
        if "period" not in samp:
            raise SpecError("missing key: the sampling period in seconds (omit [sampling] for a "
                            "continuous-time design)", key="sampling.period")
        period = _number(samp["period"], "sampling.period")
        if period <= 0:
            raise SpecError(f"expected a sampling period > 0 seconds, found {samp['period']}",
                            key="sampling.period")
    design = _parse_design(_table(raw["design"], "design"), continuous=period is None)
    simulation = _parse_simulation(_table(raw.get("simulation", {}), "simulation"))
    analysis = None
    if "analysis" in raw:
        a = _table(raw["analysis"], "analysis")
        _check_keys(a, _ANALYSIS_KEYS, "analysis")
        analysis = {}
        for k, v in a.items():
            analysis[k] = _number(v, f"analysis.{k}", nonnegative=k == "filter_time", positive=k != "filter_time")
    return Spec(name=name, plant=plant, period=period, design=design, simulation=simulation,
                description=description, analysis=analysis)


def _parse_plant(t: dict) -> PlantSpec:
    _check_keys(t, _PLANT_KEYS, "plant")
    if "model" not in t:
        raise SpecError(f"missing key; expected one of: {', '.join(MODELS)}", key="plant.model")
    model = _string(t["model"], "plant.model", MODELS)
    names = {k: _names(t[k], f"plant.{k}") for k in ("state_names", "input_names") if k in t}
    if model == "linear":
        for bad in ("param_set", "params", "linearization"):
            if bad in t:
                raise SpecError("only built-in models take this key; a linear plant is given by A and B",
                                key=f"plant.{bad}")
        for req in ("A", "B"):
            if req not in t:
                raise SpecError("missing key: model = \"linear\" needs the matrices A and B", key=f"plant.{req}")
        A = as_matrix(t["A"], "plant.A")
        B = as_matrix(t["B"], "plant.B", shape=(A.shape[0], None) if A.shape[0] == A.shape[1] else None)
        return PlantSpec(model=model, A=A, B=B, **names)
    for bad in ("A", "B"):
        if bad in t:
            raise SpecError(f"a built-in model builds its own {bad}; use model = \"linear\" to give matrices",
                            key=f"plant.{bad}")
    param_set = _string(t["param_set"], "plant.param_set") if "param_set" in t else None
    params = {}
    if "params" in t:
        for k, v in _table(t["params"], "plant.params").items():
            params[k] = _number(v, f"plant.params.{k}")
    lin = _string(t.get("linearization", "derived"), "plant.linearization", ("derived", "printed"))
    return PlantSpec(model=model, param_set=param_set, params=params, linearization=lin, **names)


def _parse_design(t: dict, *, continuous: bool) -> DesignSpec:
    if "method" not in t:
        raise SpecError(f"missing key; expected one of: {', '.join(METHODS)}", key="design.method")
    method = _string(t["method"], "design.method", METHODS)
    _check_keys(t, _DESIGN_KEYS[method], "design")
    x0 = as_vector(t["x0"], "design.x0") if "x0" in t else None
    if method == "lqr":
        for req in ("Q", "R"):
            if req not in t:
                raise SpecError("missing key: method \"lqr\" needs the weights Q and R (N is optional)",
                                key=f"design.{req}")
        return DesignSpec(
            method=method,
            Q=as_matrix(t["Q"], "design.Q"),
            R=as_matrix(t["R"], "design.R"),
            N=as_matrix(t["N"], "design.N") if "N" in t else None,
            x0=x0,
        )
    if method == "pid":
        if continuous:
            raise SpecError("the discrete PID of seed 003 needs [sampling] period (T_s = 0.01 s in the seed)",
                            key="sampling.period")
        params: dict[str, Any] = {}
        for key in ("filter_time", "antiwindup", "saturation"):
            if key in t:
                params[key] = _number(t[key], f"design.{key}")
        for loop in ("pendulum", "wheel"):
            if loop not in t:
                raise SpecError("missing table: the PID gains Kp, Ki, Kd of this loop", key=f"design.{loop}")
            g = _table(t[loop], f"design.{loop}")
            _check_keys(g, _PID_LOOP_KEYS, f"design.{loop}")
            params[loop] = {k: _number(v, f"design.{loop}.{k}") for k, v in g.items()}
        return DesignSpec(method=method, x0=x0, params=params)
    if method in ("pfl", "sida-pbc"):
        if not continuous:
            raise SpecError(f"method {method!r} is a continuous-time law (seed 000); remove [sampling]",
                            key="sampling")
        params = {"method": method}
        for key, val in t.items():
            if key in ("method", "x0"):
                continue
            if key == "collocated":
                if not isinstance(val, bool):
                    raise SpecError("expected true or false", key="design.collocated")
                params[key] = val
            else:
                params[key] = _number(val, f"design.{key}", nonnegative=key == "filter_time")
        return DesignSpec(method=method, x0=x0, params=params)
    if method == "place":
        if "poles" not in t:
            raise SpecError("missing key: method \"place\" needs poles = [[re, im], ...]", key="design.poles")
        return DesignSpec(method=method, poles=_parse_poles(t["poles"]), x0=x0)
    # lm-h2
    if x0 is None:
        raise SpecError("missing key: method \"lm-h2\" needs the initial state x0 (the H of the H2 problem)",
                        key="design.x0")
    if "outputs" not in t:
        raise SpecError("missing key: method \"lm-h2\" needs one [[design.outputs]] table per mode",
                        key="design.outputs")
    outs = t["outputs"]
    if not isinstance(outs, list) or not all(isinstance(o, dict) for o in outs):
        raise SpecError("expected an array of tables [[design.outputs]]", key="design.outputs")
    if len(outs) < 2:
        raise SpecError(f"expected at least 2 outputs (one per mode) but found {len(outs)}",
                        key="design.outputs")
    outputs = []
    for i, o in enumerate(outs):
        where = f"design.outputs[{i}]"
        _check_keys(o, _OUTPUT_KEYS, where)
        for req in ("E", "F"):
            if req not in o:
                raise SpecError("missing key: each output needs E and F (z = E x + F u)", key=f"{where}.{req}")
        E = as_matrix(o["E"], f"{where}.E")
        F = as_matrix(o["F"], f"{where}.F")
        if F.shape[0] != E.shape[0]:
            raise SpecError(f"expected {E.shape[0]} rows (as E) but found {F.shape[0]}", key=f"{where}.F")
        outputs.append(OutputSpec(E, F))
    if "grid" not in t:
        raise SpecError("missing table [design.grid] with the Metzler grid step", key="design.grid")
    g = _table(t["grid"], "design.grid")
    _check_keys(g, _GRID_KEYS, "design.grid")
    if "step" not in g:
        raise SpecError("missing key: the grid step", key="design.grid.step")
    step = _number(g["step"], "design.grid.step")
    gmax = None
    if continuous:
        if "max" not in g:
            raise SpecError("missing key: a continuous-time Metzler grid needs its maximum rate",
                            key="design.grid.max")
        gmax = _number(g["max"], "design.grid.max", positive=True)
        if not (0 < step <= gmax):
            raise SpecError(f"expected 0 < step <= max = {gmax}, found {step}", key="design.grid.step")
    else:
        if "max" in g:
            raise SpecError("a discrete-time Metzler grid spans [0, 1]; max applies only to continuous time",
                            key="design.grid.max")
        if not (0 < step <= 1):
            raise SpecError(f"expected a step in (0, 1], found {step}", key="design.grid.step")
    formulation = _string(t.get("formulation", "compact"), "design.formulation", ("compact", "printed"))
    return DesignSpec(method=method, x0=x0, outputs=tuple(outputs), grid_step=step, grid_max=gmax,
                      formulation=formulation)


def _parse_poles(value: Any) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise SpecError("expected a non-empty list of [re, im] pairs", key="design.poles")
    poles = []
    for i, p in enumerate(value):
        key = f"design.poles[{i}]"
        if isinstance(p, (int, float)) and not isinstance(p, bool):
            poles.append(complex(_number(p, key), 0.0))
            continue
        if not isinstance(p, list) or len(p) != 2:
            raise SpecError(f"expected a pair [re, im], found {p!r:.40}", key=key)
        poles.append(complex(_number(p[0], key), _number(p[1], key)))
    return np.array(poles, dtype=complex)


def _parse_simulation(t: dict) -> SimulationSpec:
    _check_keys(t, _SIM_KEYS, "simulation")
    kw: dict[str, Any] = {}
    if "t_final" in t:
        kw["t_final"] = _number(t["t_final"], "simulation.t_final", positive=True)
    if "x0" in t:
        kw["x0"] = as_vector(t["x0"], "simulation.x0")
    if "saturation" in t:
        kw["saturation"] = _number(t["saturation"], "simulation.saturation", positive=True)
    if "noise_std" in t:
        v = t["noise_std"]
        arr = as_vector([v] if isinstance(v, (int, float)) else v, "simulation.noise_std")
        if np.any(arr < 0):
            raise SpecError("expected standard deviations >= 0", key="simulation.noise_std")
        kw["noise_std"] = arr
    if "seed" in t:
        if isinstance(t["seed"], bool) or not isinstance(t["seed"], int):
            raise SpecError("expected an integer", key="simulation.seed")
        kw["seed"] = t["seed"]
    if "nonlinear" in t:
        if not isinstance(t["nonlinear"], bool):
            raise SpecError("expected true or false", key="simulation.nonlinear")
        kw["nonlinear"] = t["nonlinear"]
    if "cutoff" in t:
        kw["cutoff"] = _number(t["cutoff"], "simulation.cutoff", positive=True)
    if "random_initial_states" in t:
        v = t["random_initial_states"]
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise SpecError("expected an integer >= 0", key="simulation.random_initial_states")
        kw["random_initial_states"] = v
    return SimulationSpec(**kw)
